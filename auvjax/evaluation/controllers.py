"""The controllers an evaluation compares: the PID, and the SAC of a run folder's checkpoint, each a `Controller`.

`--model RUN_DIR` picks, per member, the best model of the run's validation
(`selection.best_model` over RUN_DIR/validation.csv); `RUN_DIR:N` and `RUN_DIR:latest` name a checkpoint.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from typing import Any

import jax
import numpy as np
import yaml

from auvjax.config import ConfigError, EvalConfig, TrainConfig, members, read_yaml
from auvjax.evaluation import selection
from auvjax.files import checkpoints
from auvjax.policies.autopilot import autopilot_policy, make_autopilot_params
from auvjax.policies.base import Policy
from auvjax.policies.pid import env_pid_params, pid_policy
from auvjax.sac.actor import (
    SacActorParams,
    make_ensemble_policy,
    make_sac_actor_params,
    make_sac_policy,
    stack_actor_params,
)
from auvjax.sac.networks import SacBatchStats, SacNetworks, SacParams
from auvjax.sac.update import acting_params
from auvjax.task import missions
from auvjax.task.env import EnvParams


@dataclasses.dataclass(frozen=True)
class Controller:
    """One column of the evaluation: a table label (PID, SAC), its Policy and the policy params."""

    label: str
    policy: Policy
    params: Any


def parse_model_spec(spec: str) -> tuple[str, int | str]:
    """`RUN_DIR` -> (RUN_DIR, "best"); `RUN_DIR:N` -> (RUN_DIR, N); `RUN_DIR:latest` -> (RUN_DIR, "latest")."""
    run_dir, sep, suffix = spec.rpartition(":")
    if sep and run_dir and suffix.isdigit():
        return run_dir, int(suffix)
    if sep and run_dir and suffix == "latest":
        return run_dir, "latest"
    return spec, "best"


def resolve_model(run_dir: str, selector: int | str, seed_index: int) -> int:
    """The checkpoint N that `selector` names for member `seed_index` (an index into the run's members).

    "best": the best model of that member by `selection.best_model` over the run's validation.csv;
    "latest": the newest checkpoint; an int: that model (or the checkpoint of that milestone).
    Raises CheckpointError (no run, no checkpoint, no validation rows) or ConfigError (member index).
    """
    _, meta = checkpoints.load_meta(run_dir)
    seeds = meta["seeds"]  # one per member
    if not 0 <= seed_index < len(seeds):
        raise ConfigError(f"--member {seed_index} is out of range: {run_dir} trained {len(seeds)} "
                          f"member(s) (seeds x grid settings)")
    if selector == "latest":
        return checkpoints.resolve(run_dir, None)
    if isinstance(selector, int):
        return checkpoints.resolve(run_dir, selector)
    path = os.path.join(run_dir, selection.VALIDATION_FILE)
    rows = selection.read_rows(path) if os.path.isfile(path) else []
    mine = [row for row in rows if row["member"] == seed_index]
    if not mine:
        raise checkpoints.CheckpointError(f"{run_dir!r} has no validation rows for member {seed_index} "
                                          f"(in {path}), so it has no best model: name one with {run_dir}:N or "
                                          f"{run_dir}:latest")
    return checkpoints.resolve(run_dir, int(selection.best_model(mine)["model"]))


@dataclasses.dataclass(frozen=True)
class SacModel:
    """One member's trained policy network of a run folder's checkpoint, and where it came from."""

    networks: SacNetworks  # the run's network shapes (every net; only the policy's params are restored)
    params: SacParams  # unbatched; only `policy` is filled
    batch_stats: SacBatchStats  # unbatched; only `policy` is filled ({} without batch norm)
    config: TrainConfig  # the run's config as stored with the checkpoint
    source: dict[str, Any]  # run_dir, model, selected_by, seed_index, seed, setting, episodes


def load_sac_model(model: str, member: int) -> SacModel:
    """Model `model` (`RUN_DIR[:N|latest]`, see `parse_model_spec`) of member `member` of a train.py run.

    Raises CheckpointError (no run folder, no such model, corrupt checkpoint) or ConfigError (a
    member index out of range).
    """
    run_dir, selector = parse_model_spec(model)
    number, meta = checkpoints.load_meta(run_dir, resolve_model(run_dir, selector, member))
    seeds = meta["seeds"]
    train_config, networks, batched = _restored_policies(os.path.abspath(run_dir), number, meta["sha256"],
                                                         tuple(seeds))
    sac = jax.tree.map(lambda leaf: leaf[member], batched)
    source = {"run_dir": run_dir, "model": number, "selected_by": selector if selector != "best" else
              f"best validation ({selection.BEST_MODEL_RULE})", "seed_index": member,
              "seed": seeds[member], "setting": members(train_config)[member].setting,
              "episodes": meta["episodes"][member]}
    return SacModel(networks, acting_params(sac), sac.batch_stats, train_config, source)


@functools.lru_cache(maxsize=4)
def _restored_policies(run_dir: str, number: int, checksum: str,
                       seeds: tuple[int, ...]) -> tuple[TrainConfig, SacNetworks, Any]:
    """Model `number` of a run (its members' `seeds`): its config, networks and member-batched SAC state with
    only the policy read.

    Cached per process, so the members of one model (an ensemble, `--all-seeds`) read it once; `checksum`
    (meta.json's SHA-256 of the whole state) keys it, so a model saved again is read again.
    """
    from auvjax.learning.demonstrations import make_study_trainer  # only needed to shape the checkpoint

    del checksum  # a key of the cache only
    train_config = checkpoints.load_config(run_dir, number)
    trainer = make_study_trainer(train_config)
    template = jax.eval_shape(jax.vmap(trainer.init), jax.numpy.asarray(seeds))
    # Only the policy network (parameters, batch statistics) is read, not the replay buffer.
    # With sac.actor_average the policy acts with its average (`acting_params`), read as well.
    state, _ = checkpoints.restore_part(run_dir, number, template,
                                        (".sac.params.policy", ".sac.batch_stats.policy", ".sac.policy_average"))
    return train_config, trainer.networks, state.sac


def load_checked_model(config: EvalConfig, env_params: EnvParams, member: int) -> SacModel:
    """Model `config.model` of member `member`, checked to fly the evaluation env (its vehicle, commands, observation).

    Raises CheckpointError (no run folder, no such model, corrupt checkpoint) or ConfigError (a
    member index out of range, another vehicle without `other_vehicle`, or another command or
    observation size than the evaluation env's).
    """
    if config.model is None:
        raise ConfigError("a SAC column needs config.model (--model RUN_DIR)")
    sac = load_sac_model(config.model, member)
    if sac.config.env.vehicle != env_params.vehicle.name and not config.other_vehicle:
        raise ConfigError(f"model {sac.source['model']} of {sac.source['run_dir']} was trained on the "
                          f"{sac.config.env.vehicle}; the evaluation env flies the {env_params.vehicle.name} "
                          f"(--vehicle {sac.config.env.vehicle}, or --other-vehicle to fly it there)")
    if sac.networks.action_dim != env_params.num_thrusters:
        raise ConfigError(f"model {sac.source['model']} of {sac.source['run_dir']} commands "
                          f"{sac.networks.action_dim} thrusters; the {env_params.vehicle.name} has "
                          f"{env_params.num_thrusters}")
    if sac.networks.obs_dim != env_params.obs_dim:
        raise ConfigError(f"model {sac.source['model']} of {sac.source['run_dir']} was trained on observation "
                          f"{sac.config.env.observation!r} ({sac.networks.obs_dim} values); the evaluation env "
                          f"gives {env_params.obs_dim}")
    return sac


def _actor_params(sac: SacModel, config: EvalConfig, env_params: EnvParams) -> SacActorParams:
    return make_sac_actor_params(sac.params, sac.batch_stats, env_params.max_command_rad_s,
                                 deterministic=not config.stochastic)


def load_sac_controller(config: EvalConfig, env_params: EnvParams) -> tuple[Controller, dict[str, Any]]:
    """The SAC column: model N of member `config.member` of a train.py run, and where it came from.

    Raises CheckpointError or ConfigError as `load_checked_model`.
    """
    sac = load_checked_model(config, env_params, config.member)
    source = {**sac.source, "stochastic": config.stochastic}
    return Controller("SAC", make_sac_policy(sac.networks), _actor_params(sac, config, env_params)), source


ENSEMBLE_LABEL = "SAC ensemble"


def ensemble_members(model: str) -> list[int]:
    """The member indices of run `model` (`RUN_DIR[:N|latest]`) an ensemble flies: all of them, the seeds of one
    setting. ConfigError for a run with a grid (its members are different settings); CheckpointError for no run."""
    run = members(checkpoints.load_config(parse_model_spec(model)[0]))
    if any(member.setting for member in run):
        raise ConfigError(f"an ensemble averages the seeds of one setting; {model} trained a --grid of "
                          f"settings: train the setting alone to fly its seeds as an ensemble")
    return [member.index for member in run]


def ensemble_spec(model: str) -> str:
    """The models an ensemble of run `model` flies: `RUN_DIR` (best) of a run validated as an ensemble
    (train.stop_on ensemble, validation_ensemble.csv) is `RUN_DIR:N`, N the ensemble's best model there by
    BEST_MODEL_RULE (one model for every member); otherwise `model` as given (`RUN_DIR`: each member's best)."""
    run_dir, selector = parse_model_spec(model)
    path = os.path.join(run_dir, selection.ENSEMBLE_VALIDATION_FILE)
    if selector != "best" or not os.path.isfile(path):
        return model
    rows = selection.read_rows(path)
    return f"{run_dir}:{selection.best_model(rows)['model']}" if rows else model


def load_ensemble_controller(config: EvalConfig, env_params: EnvParams) -> tuple[Controller, dict[str, Any]]:
    """The "SAC ensemble" column: every member of the run acting as one controller, and where it came from.

    Each member's model is the one `config.model` selects for it (`RUN_DIR`: each member's best
    validated model, or of a run validated as an ensemble its best model there: `ensemble_spec`). On each
    observation every member computes its command (its tanh(mean),
    or its own sample with `config.stochastic`) and the ensemble sends their mean
    (`auvjax.sac.actor.make_ensemble_policy`): one forward pass per member and step. The source
    lists the members' sources. ConfigError for a run with a grid (its members are different
    settings, not seeds of one) and as `load_checked_model`.
    """
    if config.model is None:
        raise ConfigError("an ensemble needs config.model (--model RUN_DIR)")
    spec = ensemble_spec(config.model)
    models = [load_checked_model(dataclasses.replace(config, model=spec), env_params, member)
              for member in ensemble_members(spec)]
    params = stack_actor_params([_actor_params(sac, config, env_params) for sac in models])
    source = {"rule": "the mean of the members' commands on each observation", "stochastic": config.stochastic,
              "selected_by": (f"best ensemble validation ({selection.BEST_MODEL_RULE})" if spec != config.model
                              else models[0].source["selected_by"]),
              "members": [sac.source for sac in models]}
    return Controller(ENSEMBLE_LABEL, make_ensemble_policy(models[0].networks), params), source


def make_controllers(config: EvalConfig, env_params: EnvParams) -> list[Controller]:
    """The controllers `config.policy` names, in table-column order (the baseline, then the SAC of --model, or with
    --ensemble the run's members as one controller).

    The baseline is the thruster vehicles' PID ("pid") or a fin vehicle's autopilot ("autopilot").
    """
    if config.policy == "autopilot":
        try:
            autopilot = make_autopilot_params(env_params.vehicle, env_params.control_dt)
        except ValueError as error:
            raise ConfigError(f"--policy autopilot: {error}") from None
        controllers = [Controller("autopilot", autopilot_policy(), autopilot)]
    elif config.policy == "pid":
        if env_params.vehicle.pid_gains is None:
            raise ConfigError(f"--policy pid: the {env_params.vehicle.name} has no PID gains (its file has no `pid`); "
                              "a fin vehicle's baseline is --policy autopilot")
        controllers = [Controller("PID", pid_policy(config.pid), env_pid_params(env_params, config.pid))]
    else:
        raise ConfigError(f"unknown policy {config.policy!r}; choose pid or autopilot")
    if config.model is not None:
        load = load_ensemble_controller if config.ensemble else load_sac_controller
        controllers.append(load(config, env_params)[0])
    return controllers


def mission_spec(config: EvalConfig, env_params: EnvParams) -> missions.MissionSpec | None:
    """The evaluation's MissionSpec (None for the direct task); ConfigError for unusable waypoints."""
    if config.mission == "none":
        return None
    limit = config.mission_max_steps
    if config.mission == "random":
        return missions.MissionSpec("random", max_legs=config.mission_legs, max_steps=limit)
    if config.mission == "decompose":
        legs = math.ceil(missions.max_distance_from_start(env_params) / config.leg_length)
        return missions.MissionSpec("decompose", max_legs=legs, leg_length=config.leg_length, max_steps=limit)
    if config.mission_file is not None:
        try:
            data = read_yaml(config.mission_file)
            if set(data) != {"waypoints"}:
                raise ValueError(f"it must hold the one key `waypoints: [[x, y, z], ...]`, got keys {sorted(data)}")
            waypoints = np.asarray(data["waypoints"], dtype=np.float64)
        except (OSError, yaml.YAMLError, TypeError, ValueError) as error:
            raise ConfigError(f"cannot read mission waypoints from {config.mission_file}: {error}") from error
    else:
        waypoints = np.asarray(config.mission_waypoints, dtype=np.float64).reshape(-1, 3)
    try:
        missions.check_waypoints(waypoints, env_params)
    except ValueError as error:
        raise ConfigError(f"{config.mission_file or '--mission-waypoints'}: {error}") from error
    listed = tuple((float(x), float(y), float(z)) for x, y, z in waypoints)
    return missions.MissionSpec("fixed", max_legs=len(listed), waypoints=listed, max_steps=limit)
