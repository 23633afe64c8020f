"""The study's demonstrator: the PID that drives the training episodes it is asked to (docs/task.md §5).

`make_trainer` takes any `Demonstrator` (a Policy and its params); `demonstrator_for(config)` is
the study's: the PID at PidConfig's defaults with `config.demonstration_max_thrust` (the softer
PID's 1000 N, or 1540), or None where the config asks for no demonstrations.
"""

from __future__ import annotations

from auvjax.config import TrainConfig
from auvjax.learning.trainer import Demonstrator, Trainer, make_trainer
from auvjax.policies.pid import pid_demonstrator
from auvjax.task.env import make_env_params


def demonstrator_for(config: TrainConfig) -> Demonstrator | None:
    """The study's PID as the demonstrator of a config with demonstrations, else None."""
    if config.demonstrations == "none":
        return None
    env_params = make_env_params(config.env)
    policy, params = pid_demonstrator(config.demonstration_max_thrust, env_params.vehicle, env_params.control_dt)
    return Demonstrator(policy=policy, params=params)


def make_study_trainer(config: TrainConfig) -> Trainer:
    """`make_trainer(config)` with the study's demonstrator where the config asks for demonstrations."""
    return make_trainer(config, demonstrator_for(config))
