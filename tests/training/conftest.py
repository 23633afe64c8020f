"""The training the tests of train.py share: `full_run`, the tiny run of `tiny_run.TINY`, trained once per test
process (pytest-xdist gives each file to one worker; the tests copy what they change)."""

import dataclasses

import pytest
from tiny_run import TINY

from auvjax.training import loop


@pytest.fixture(scope="session")
def full_run(tmp_path_factory):
    config = dataclasses.replace(TINY, out_dir=str(tmp_path_factory.mktemp("full") / "run"))
    return config, loop.run_training(config, progress=False, log=lambda message: None)
