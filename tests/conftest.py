import importlib.util
import os
from pathlib import Path

import jax
import pytest

REPO = Path(__file__).resolve().parents[1]

# XLA's compiles are most of the suite's time: keep them in a persistent cache, so a rerun of the
# tests compiles only what changed (the cache key is the compiled program itself). Tests only;
# the library never sets JAX flags. AUVJAX_TEST_JAX_CACHE="" turns it off.
_CACHE = os.environ.get("AUVJAX_TEST_JAX_CACHE", os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))
if _CACHE:
    jax.config.update("jax_compilation_cache_dir", os.path.abspath(_CACHE))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip_slow = pytest.mark.skip(reason="slow: opt in with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip_slow)


def _load_script(name):
    spec = importlib.util.spec_from_file_location(Path(name).stem + "_script", REPO / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script():
    """load_script("train.py") (a path from the repository root): the script imported as a fresh module."""
    return _load_script
