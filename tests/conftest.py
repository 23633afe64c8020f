import importlib.util
import os
import shutil
import subprocess
import tempfile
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


def postgresql_binaries() -> Path:
    """The folder of PostgreSQL's initdb and pg_ctl: the test extra's pgserver wheel, else a system install."""
    try:
        import pgserver  # the test extra's; its bundled server, whatever the machine has
    except ImportError:
        folders = []
    else:
        folders = [Path(pgserver.__file__).parent / "pginstall" / "bin"]
    folders += [Path(f"/usr/lib/postgresql/{version}/bin") for version in ("16", "15", "14")]
    for folder in folders:
        if (folder / "initdb").exists() and (folder / "pg_ctl").exists():
            return folder
    pytest.fail("no PostgreSQL server to test on: install the test extra (pip install -e '.[test]': pgserver)")


class PostgreSQL:
    """A throwaway PostgreSQL cluster on a Unix socket in a temporary folder; `database()` a fresh database's URL.

    PostgreSQL refuses to run as root: as root the cluster runs as the user nobody (runuser)."""

    def __init__(self):
        self.binaries = postgresql_binaries()
        self.as_user = ["runuser", "-u", "nobody", "--"] if os.geteuid() == 0 else []
        self.folder = Path(tempfile.mkdtemp(prefix="auvjax-pg-"))  # outside pytest's root-only tmp folder
        self.data, self.sockets = self.folder / "data", self.folder / "sock"
        for folder in (self.data, self.sockets):
            folder.mkdir()
        if self.as_user:
            for folder in (self.folder, self.data, self.sockets):
                shutil.chown(folder, "nobody")
        self.count = 0

    def run(self, tool, *args):
        return subprocess.run([*self.as_user, str(self.binaries / tool), *args], check=True, capture_output=True,
                              text=True, timeout=120, cwd=self.folder)

    def start(self):
        self.run("initdb", "-D", str(self.data), "-A", "trust", "-U", "postgres")
        self.run("pg_ctl", "-D", str(self.data), "-w", "-l", str(self.folder / "server.log"), "-o",
                 f"-p 5432 -k {self.sockets} -c listen_addresses=''", "start")

    def stop(self):
        self.run("pg_ctl", "-D", str(self.data), "-w", "-m", "fast", "stop")
        shutil.rmtree(self.folder, ignore_errors=True)

    def database(self) -> str:
        """A new empty database's URL, in the form study.py and sweep.py document."""
        self.count += 1
        name = f"test_{self.count}"
        self.run("createdb", "-h", str(self.sockets), "-p", "5432", "-U", "postgres", name)
        return f"postgresql://postgres@/{name}?host={self.sockets}&port=5432"


@pytest.fixture(scope="session")
def postgresql():
    """A PostgreSQL server for the session's tests (`postgresql.database()`: a fresh database's URL); a machine
    without one fails the tests that ask for it (the test extra installs one)."""
    server = PostgreSQL()
    server.start()
    yield server
    server.stop()
