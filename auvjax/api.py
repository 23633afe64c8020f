"""The top-level API (`import auvjax`): a vehicle's env, its classical controller, one rollout, training.

Every function takes a vehicle by name (a file of auvjax/vehicles) or by path, applies that vehicle's
defaults (its file's `config_defaults`) in the one place the command lines do
(`auvjax.config.with_vehicle_defaults`), and hands back the library's own values: `EnvParams`, a
`Policy` and its parameters, a `RolloutRecord`, a run's summary. Nothing here is a second
implementation; each call is a few lines over the modules that `train.py` and `evaluate.py` use.
"""

from __future__ import annotations

from typing import Any

import jax

from auvjax import metrics
from auvjax import rollout as rollout_lib
from auvjax.cli import layered_config, without_metadata
from auvjax.config import EnvConfig, TrainConfig, from_dict, read_yaml, with_vehicle_defaults
from auvjax.policies.base import Policy
from auvjax.policies.baseline import vehicle_baseline
from auvjax.rollout import RolloutRecord
from auvjax.task import env as env_lib
from auvjax.task.params import EnvParams, make_env_params
from auvjax.training.loop import run_training

reset = env_lib.reset  # (key, params) -> (obs, state): pure, jit and vmap it
step = env_lib.step  # (key, state, action, params) -> TimeStep: action is one command per actuator
summary = metrics.summary  # RolloutRecord -> the study's table (success, deviation, ||u||, energy)


def make_env(vehicle: str = "rexrov2", **fields: Any) -> EnvParams:
    """The env of `vehicle` (a name or a vehicle file's path): its defaults, then `fields` (EnvConfig's).

    `make_env("bluerov2_heavy", task="hard")` is the harder task at the BlueROV2 Heavy's scale; an
    unknown field or vehicle raises `auvjax.config.ConfigError` naming it.
    """
    data = with_vehicle_defaults(TrainConfig, {"env": {"vehicle": vehicle, **fields}})
    return make_env_params(from_dict(EnvConfig, data["env"], where="make_env"))


def baseline(params: EnvParams) -> tuple[Policy, Any]:
    """The vehicle's classical controller at its file's gains, as (policy, policy params) for `run_episodes`:
    the study's PID for a vehicle with PID gains, a fin vehicle's autopilot otherwise."""
    return vehicle_baseline(params)


_rollout_batch = jax.jit(rollout_lib.rollout_batch, static_argnums=(1, 4))


def run_episodes(params: EnvParams, policy: Policy, policy_params: Any, seed: int = 0,
                 episodes: int = 64) -> RolloutRecord:
    """`episodes` test episodes of seed `seed` (the keys `evaluate.py --seed` uses), batched and jitted."""
    keys = rollout_lib.episode_keys(seed, episodes)
    return _rollout_batch(params, policy, policy_params, keys, params.max_steps)


def train_config(preset: str | None = None, vehicle: str | None = None,
                 **fields: Any) -> TrainConfig:
    """The TrainConfig `train.py --config preset --vehicle vehicle` would start from, with `fields` over it.

    `fields` are TrainConfig's, sections as mappings: `train_config("configs/train.yaml", seed=3,
    sac={"learning_rate": 3e-4})`. The vehicle's defaults go under the preset, as on the command line.
    """
    data: dict[str, Any] = without_metadata(read_yaml(preset)) if preset is not None else {}
    layered = layered_config(TrainConfig, data, fields, vehicle)  # `fields` stand where the flags would
    return from_dict(TrainConfig, layered, where=preset or "train_config")


def train(config: TrainConfig | str = "configs/train.yaml", progress: bool = False, **fields: Any) -> dict[str, Any]:
    """Train (or resume) a run as `train.py` does and return its summary (summary.json plus the final state).

    `config` is a TrainConfig or a preset's path (then `fields` go over it, as in `train_config`).
    """
    if isinstance(config, str):
        config = train_config(config, **fields)
    elif fields:
        raise TypeError("train: fields go with a preset's path; change a TrainConfig with dataclasses.replace")
    return run_training(config, progress=progress)
