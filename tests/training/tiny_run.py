"""The tiny training the tests of train.py share (`conftest.full_run` trains it once per test process)."""

import csv
from pathlib import Path

import jax
import jax.numpy as jnp

from auvjax.config import EnvConfig, SacConfig, TrainConfig
from auvjax.training import loop

REPO = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Two seeds, two envs, 10-step episodes, 10 iterations per chunk: about two episodes per seed per chunk.
TINY = TrainConfig(
    num_seeds=2, num_envs=2, updates_per_iteration=1, learning_starts=32, random_steps=32, total_episodes=20,
    iterations_per_chunk=10, checkpoint_episodes=(6, 12), resume=False, validation_episodes=4,
    stop_energy_ratio=None,  # every episode (the stop when done: tests/training/test_stopping.py)
    env=EnvConfig(max_steps=10),
    sac=SacConfig(hidden_sizes=(16, 16), batch_size=32, buffer_size=512),
)


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def template_of(config):
    compiled = loop.compiled_trainer(config)
    return jax.eval_shape(compiled.init, jnp.arange(config.num_seeds))
