"""Paired test episodes of one or more controllers: the library side of `evaluate.py`.

Every controller runs on the same episode keys (`rollout.episode_keys(seed, episodes)`), hence
the same waypoints, start yaws, currents and noise draws (docs/task.md §6). Episodes are simulated
in jitted chunks of a fixed size (the last chunk padded, so there is one compile) and brought
to the host as numpy. A controller is a label, a Policy and its params: the SAC from a
checkpoint becomes one more `Controller` in `make_controllers`, one more column everywhere.
`--model RUN_DIR` picks, per member (a seed, or a seed of a grid setting), the best model of the
run's validation (`selection.best_model` over RUN_DIR/validation.csv); `RUN_DIR:N` and
`RUN_DIR:latest` name a checkpoint. `all_seeds` evaluates every member's model on the same
episodes and adds the mean of each metric across seeds with its percentile-bootstrap interval
(`selection.bootstrap_interval`) next to the PID: one set of intervals per grid setting.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

import jax
import numpy as np
import yaml
from tqdm import tqdm

from auvjax import metrics, rollout
from auvjax.config import ConfigError, EvalConfig, format_setting, members, read_yaml, to_dict
from auvjax.host import checkpoints, plots, results, selection
from auvjax.policies.base import Policy
from auvjax.policies.pid import make_pid_params, pid_policy
from auvjax.rollout import RolloutRecord
from auvjax.sac.actor import make_sac_actor_params, make_sac_policy
from auvjax.task import missions
from auvjax.task.env import EnvParams, make_env_params
from auvjax.types import Key

# What the metrics, episodes.csv and the figures read; the other per-step fields (euler, reward)
# are not copied to the host (see `evaluate_policy`).
HOST_FIELDS = ("position", "command", "terminated", "truncated", "is_success", "is_collision", "is_diverged",
               "distance", "valid", "leg", "waypoint", "start_position", "waypoints", "num_legs", "tick_commands")
_PER_EPISODE_FIELDS = ("waypoint", "start_position", "waypoints", "num_legs")

_rollout_chunk = jax.jit(rollout.rollout_batch, static_argnums=(1, 4, 5))


@dataclasses.dataclass(frozen=True)
class Controller:
    """One column of the evaluation: a table label (PID, SAC), its Policy and the policy params."""

    label: str
    policy: Policy
    params: Any


CONFIDENCE = 0.95  # of the across-seed bootstrap intervals of --all-seeds
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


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
        raise ConfigError(f"--model-seed {seed_index} is out of range: {run_dir} trained {len(seeds)} "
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


def load_sac_controller(config: EvalConfig, env_params: EnvParams) -> tuple[Controller, dict[str, Any]]:
    """The SAC column: model N of member `config.model_seed` of a train.py run, and where it came from.

    Raises CheckpointError (no run folder, no such model, corrupt checkpoint) or ConfigError (a
    member index out of range, or an observation variant other than the one the actor was trained on).
    """
    from auvjax.learning.demonstrations import make_study_trainer  # only needed to shape the checkpoint

    if config.model is None:
        raise ConfigError("load_sac_controller needs config.model (--model RUN_DIR)")
    run_dir, selector = parse_model_spec(config.model)
    number, meta = checkpoints.load_meta(run_dir, resolve_model(run_dir, selector, config.model_seed))
    train_config = checkpoints.load_config(run_dir, number)
    seeds = meta["seeds"]
    trainer = make_study_trainer(train_config)
    if trainer.networks.obs_dim != env_params.obs_dim:
        raise ConfigError(f"model {number} of {run_dir} was trained on observation {train_config.env.observation!r} "
                          f"({trainer.networks.obs_dim} values); the evaluation env gives {env_params.obs_dim}")
    template = jax.eval_shape(jax.vmap(trainer.init), jax.numpy.asarray(seeds))
    # Only the policy network (parameters, batch statistics) is read, not the replay buffer.
    state, _ = checkpoints.restore_part(run_dir, number, template, (".sac.params.policy", ".sac.batch_stats.policy"))
    sac = jax.tree.map(lambda leaf: leaf[config.model_seed], state.sac)
    params = make_sac_actor_params(sac.params, sac.batch_stats, env_params.max_command_rad_s,
                                   deterministic=not config.stochastic)
    source = {"run_dir": run_dir, "model": number, "selected_by": selector if selector != "best" else
              f"best validation ({selection.BEST_MODEL_RULE})", "seed_index": config.model_seed,
              "seed": seeds[config.model_seed], "setting": members(train_config)[config.model_seed].setting,
              "episodes": meta["episodes"][config.model_seed],
              "stochastic": config.stochastic}
    return Controller("SAC", make_sac_policy(trainer.networks), params), source


def make_controllers(config: EvalConfig, env_params: EnvParams) -> list[Controller]:
    """The controllers `config.policy` names, in table-column order (PID, then the SAC of --model)."""
    if config.policy != "pid":
        raise ConfigError(f"unknown policy {config.policy!r}; choose pid")
    params = make_pid_params(config.pid, env_params.vehicle, env_params.control_dt)
    controllers = [Controller("PID", pid_policy(config.pid), params)]
    if config.model is not None:
        controllers.append(load_sac_controller(config, env_params)[0])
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


def _placeholder(value: np.ndarray, num_episodes: int) -> np.ndarray:
    """Zero-stride (B, ...) stand-in for a field not copied to the host: NaN (or False), no memory."""
    fill = np.array(np.nan if np.issubdtype(value.dtype, np.floating) else False, value.dtype)
    return np.broadcast_to(fill, (num_episodes,) + value.shape[1:])


def evaluate_policy(env_params: EnvParams, policy: Policy, policy_params: Any, keys: Key, chunk: int,
                    fields: Collection[str] | None = None, progress: Callable[[int], Any] | None = None,
                    mission: missions.MissionSpec | None = None) -> RolloutRecord:
    """Roll out one episode per key in jitted chunks of `chunk` episodes -> host (numpy) record [B, T, ...].

    Each chunk is `rollout_batch(env_params, policy, policy_params, chunk_keys, steps, mission)`, with
    steps = `missions.rollout_steps(mission, env_params.max_steps)`.
    Every call has `chunk` episodes (one compile): the last chunk, or a single chunk larger than
    the key count, is padded with copies of the last key and the padding is dropped. So episode
    i's record depends only on its key, `chunk` and i mod chunk, never on the number of episodes.
    (XLA vectorises a batch by its size, so float32 trajectories of different chunk sizes differ
    in the last bits; the closed loop can grow that into a step more or less in an episode.)
    `fields` names the record fields to copy to the host (None: all); the others become
    read-only zero-stride placeholders of the right shape filled with NaN (False for bools), so
    host memory is only spent on what is used. `progress(n)` is called with the number of real
    episodes after each chunk (a tqdm bar's `update`).
    """
    num_episodes = int(keys.shape[0])
    if num_episodes < 1 or chunk < 1:
        raise ValueError(f"need at least one key and chunk >= 1, got {num_episodes} keys and chunk {chunk}")
    names = [f.name for f in dataclasses.fields(RolloutRecord)]
    kept = names if fields is None else [name for name in names if name in fields or name in _PER_EPISODE_FIELDS]
    host: dict[str, Any] = {}  # host numpy arrays in place of the record's Array fields
    steps = missions.rollout_steps(mission, env_params.max_steps)
    for start in range(0, num_episodes, chunk):
        real = min(chunk, num_episodes - start)
        chunk_keys = keys[np.minimum(np.arange(start, start + chunk), num_episodes - 1)]
        record = _rollout_chunk(env_params, policy, policy_params, chunk_keys, steps, mission)
        # Fields a policy's record does not have (tick_commands of one acting once a step) stay None.
        absent: dict[str, Any] = {name: None for name in names if getattr(record, name) is None}
        values = jax.device_get({name: getattr(record, name) for name in kept if name not in absent})
        if not host:
            host = {name: np.empty((num_episodes,) + value.shape[1:], value.dtype) for name, value in values.items()}
            shapes = {name: getattr(record, name) for name in names if name not in kept and name not in absent}
            host.update({name: _placeholder(value, num_episodes) for name, value in shapes.items()})
        for name, value in values.items():
            host[name][start:start + real] = value[:real]
        if progress is not None:
            progress(real)
    return RolloutRecord(**host, **absent)


def leg_text(legs: Mapping[str, Sequence[Mapping[str, float]]]) -> str:
    """The per-leg tables of a mission evaluation: per controller, one column per leg any mission has."""
    blocks = []
    for label, rows in legs.items():
        columns = {f"leg {int(row['leg'])}": {name: value for name, value in row.items() if name != "leg"}
                   for row in rows if row["missions"] > 0}
        blocks.append(f"{label}\n{results.format_table(columns)}")
    return "\n\n".join(blocks)


def select_episode(record: RolloutRecord, index: int) -> RolloutRecord:
    """Episode `index` of a host batch record, per-step fields cut to its valid steps (a prefix)."""
    steps = int(np.sum(record.valid[index]))
    episode: dict[str, Any] = {  # host numpy arrays in place of the record's Array fields
        f.name: None if getattr(record, f.name) is None else np.asarray(getattr(record, f.name)[index])
        if f.name in _PER_EPISODE_FIELDS else np.asarray(getattr(record, f.name)[index, :steps])
        for f in dataclasses.fields(RolloutRecord)
    }
    return RolloutRecord(**episode)


def outcome_names(record: RolloutRecord) -> np.ndarray:
    """(B,) outcome of each episode: success, collision, diverged or timeout ('unfinished' if none)."""
    outcomes = {name: np.asarray(flag) for name, flag in metrics.episode_outcomes(record).items()}
    flags = zip(*(outcomes[name] for name in metrics.OUTCOMES), strict=True)
    return np.array([metrics.outcome_name(*map(bool, episode)) for episode in flags], dtype=object)


def episode_rows(label: str, record: RolloutRecord) -> list[dict[str, Any]]:
    """Rows of episodes.csv for one controller: outcome, steps, sum ||u||, final distance, waypoint."""
    steps = np.asarray(metrics.episode_length(record))
    command_sum = np.sum(np.where(record.valid, np.asarray(metrics.command_norm(record)), 0.0), axis=-1)
    final_distance = record.distance[np.arange(steps.shape[0]), np.maximum(steps - 1, 0)]
    reached = np.asarray(metrics.legs_reached(record))
    return [
        {
            "controller": label,
            "episode": i,
            "outcome": outcome,
            "steps": int(steps[i]),
            "sum_command_norm_rad_s": float(command_sum[i]),
            "final_distance_m": float(final_distance[i]),
            "waypoint_x_m": float(record.waypoint[i, 0]),
            "waypoint_y_m": float(record.waypoint[i, 1]),
            "waypoint_z_m": float(record.waypoint[i, 2]),
            "legs": int(record.num_legs[i]),
            "legs_reached": int(reached[i]),
        }
        for i, outcome in enumerate(outcome_names(record))
    ]


def metric_rows(columns: Mapping[str, Mapping[str, float]]) -> list[dict[str, Any]]:
    """Rows of metrics.csv: one per metric, one value column per controller."""
    names: list[str] = []
    for summary in columns.values():
        names.extend(name for name in summary if name not in names)
    return [{"metric": name, **{label: summary.get(name) for label, summary in columns.items()}} for name in names]


def write_example_figures(records: Mapping[str, RolloutRecord], index: int, out_dir: str, control_dt: float,
                          success_radius: float) -> list[str]:
    """The four figures of episode `index`, every controller in each, legends with outcome and steps."""
    episodes = {}
    for label, record in records.items():
        episode = select_episode(record, index)
        outcome = outcome_names(jax.tree.map(lambda x: x[None], episode))[0]
        episodes[f"{label} ({outcome}, {episode.valid.shape[0]} steps)"] = episode
    return plots.plot_episode(episodes, out_dir, control_dt, success_radius, name=f"episode_{index}")


def run_evaluation(config: EvalConfig, progress: bool = True) -> dict[str, Any]:
    """Evaluate the configured controllers on paired episodes and publish the run folder.

    Writes config.json, versions.json, metrics.json ({label: summary}), metrics.csv,
    episodes.csv and the example episode's four PNGs into `config.out_dir`; with `config.model`
    also sac_model.json (run folder, resolved model N, seed). With `config.all_seeds` the columns
    are PID and "SAC <member label>" for every member ("SAC seed 3", "SAC seed 3, sac.alpha=0.1"),
    and seeds.json / seeds.csv hold each metric's mean across seeds with its bootstrap interval, per
    grid setting (instead of sac_model.json; seeds.json names the models; "metrics" is the one
    setting's intervals, null with a grid, "settings" lists every setting's).
    The files are written into a staging folder that then replaces `config.out_dir` as a whole
    (`results.published_folder`): a reader never sees a mix of two evaluations' files.
    Returns {"metrics": {label: summary}, "table": str, "files": [paths], "seconds": {label: wall s}},
    plus "seeds" (the intervals; None with a grid), "settings" and "seeds_table" (str) with all_seeds.
    Raises results.RunDirError before anything is read or written if `config.out_dir` is a file,
    cannot be created, or holds another kind of run (a training run folder).
    """
    results.check_run_dir(config.out_dir, "evaluation")
    env_params = make_env_params(config.env)
    controllers = make_controllers(dataclasses.replace(config, model=None, all_seeds=False), env_params)
    sources = []
    groups: dict[str, list[int]] = {}  # all_seeds: the members of each grid setting ("" without a grid)
    if config.all_seeds:
        assert config.model is not None  # EvalConfig requires --model with all_seeds
        for member in members(checkpoints.load_config(parse_model_spec(config.model)[0])):
            sac, source = load_sac_controller(dataclasses.replace(config, model_seed=member.index), env_params)
            controllers.append(dataclasses.replace(sac, label=f"SAC {member.label}"))
            sources.append(source)
            groups.setdefault(format_setting(member.setting), []).append(member.index)
    elif config.model is not None:
        sac, source = load_sac_controller(config, env_params)
        controllers.append(sac)
        sources.append(source)
    mission = mission_spec(config, env_params)
    keys = rollout.episode_keys(config.seed, config.episodes)
    records: dict[str, RolloutRecord] = {}
    seconds: dict[str, float] = {}
    for controller in controllers:
        started = time.perf_counter()
        with tqdm(total=config.episodes, desc=controller.label, unit="episode", disable=not progress) as bar:
            records[controller.label] = evaluate_policy(env_params, controller.policy, controller.params, keys,
                                                        config.chunk, fields=HOST_FIELDS, progress=bar.update,
                                                        mission=mission)
        seconds[controller.label] = time.perf_counter() - started
    columns = {label: metrics.summary(record) for label, record in records.items()}
    if mission is not None:
        for label, record in records.items():
            columns[label]["mean legs reached"] = float(np.mean(metrics.legs_reached(record)))
            columns[label]["mean legs"] = float(np.mean(record.num_legs))
    result: dict[str, Any] = {"metrics": columns, "table": results.format_table(columns), "seconds": seconds}
    if config.all_seeds:
        sac_columns = [columns[c.label] for c in controllers[1:]]
        settings = [{"setting": sources[indices[0]]["setting"], "members": indices,
                     "metrics": seed_intervals(columns["PID"], [sac_columns[i] for i in indices])}
                    for indices in groups.values()]
        tables = [(f"setting {format_setting(group['setting'])}\n" if group["setting"] else "")
                  + results.format_table(interval_columns(group["metrics"])) for group in settings]
        result.update(seeds=settings[0]["metrics"] if len(settings) == 1 else None, settings=settings,
                      seeds_table="\n\n".join(tables))
    if mission is not None:
        legs = {label: metrics.leg_table(record) for label, record in records.items()}
        result.update(legs=legs, legs_table=leg_text(legs))
    with results.published_folder(config.out_dir, "evaluation") as folder:
        path = lambda name: os.path.join(folder, name)
        files = [
            results.write_json_atomic(path("config.json"), to_dict(config)),
            results.write_json_atomic(path("versions.json"), results.package_versions()),
            results.write_json_atomic(path("metrics.json"), columns),
            results.write_csv_atomic(path("metrics.csv"), metric_rows(columns)),
            results.write_csv_atomic(path("episodes.csv"),
                                     [row for label, record in records.items() for row in episode_rows(label, record)]),
        ]
        if sources and not config.all_seeds:
            files.append(results.write_json_atomic(path("sac_model.json"), sources[0]))
        if mission is not None:
            files.append(results.write_csv_atomic(path("legs.csv"), [
                {"controller": label, **row} for label, rows in result["legs"].items() for row in rows]))
        if config.all_seeds:
            files += [
                results.write_json_atomic(path("seeds.json"), {
                    "confidence": CONFIDENCE, "num_resamples": BOOTSTRAP_RESAMPLES, "bootstrap_seed": BOOTSTRAP_SEED,
                    "models": sources, "metrics": result["seeds"], "settings": result["settings"]}),
                results.write_csv_atomic(path("seeds.csv"), [
                    row for group in result["settings"]
                    for row in seed_rows(group["metrics"], [sources[i] for i in group["members"]])]),
            ]
        files += write_example_figures(records, config.example_episode, folder, env_params.control_dt,
                                       config.env.success_radius)
    result["files"] = [os.path.join(config.out_dir, os.path.relpath(f, folder)) for f in files]
    return result


def seed_intervals(pid: Mapping[str, float], per_seed: list[Mapping[str, float]]) -> dict[str, dict[str, Any]]:
    """{metric: PID value, the SAC's mean across seeds with its bootstrap interval, the per-seed values}.

    A seed whose value of a metric is NaN (an "(S)" row of a seed without successes) is left out of
    that metric's mean and interval; "seeds" counts the values used (mean, low, high NaN if none).
    """
    intervals = {}
    for name in pid:
        if name == "episodes":
            continue
        values = [summary[name] for summary in per_seed]
        finite = [value for value in values if np.isfinite(value)]
        mean, low, high = (selection.bootstrap_interval(finite, CONFIDENCE, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)
                           if finite else (np.nan, np.nan, np.nan))
        intervals[name] = {"PID": pid[name], "mean": mean, "low": low, "high": high, "seeds": len(finite),
                           "per_seed": values}
    return intervals


def interval_columns(intervals: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Table columns PID | SAC mean | 95% low | 95% high of `seed_intervals` (for `results.format_table`)."""
    percent = f"{100 * CONFIDENCE:g}%"
    names = {"PID": "PID", "mean": "SAC mean", "low": f"{percent} low", "high": f"{percent} high"}
    return {label: {metric: row[key] for metric, row in intervals.items()} for key, label in names.items()}


def seed_rows(intervals: Mapping[str, Mapping[str, Any]], sources: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows of seeds.csv: (grid setting,) metric, PID, mean, low, high, seeds used, then one column per seed.

    Without a grid a seed's column names its model (`seed 3 (model 2400)`); with one, the settings'
    rows share the columns `seed 3` and the models are in seeds.json.
    """
    setting = sources[0].get("setting") or {}
    column = (lambda source: f"seed {source['seed']}") if setting else (
        lambda source: f"seed {source['seed']} (model {source['model']})")
    return [{**({"setting": format_setting(setting)} if setting else {}), "metric": metric, "PID": row["PID"],
             "mean": row["mean"], "low": row["low"], "high": row["high"], "seeds": row["seeds"],
             **{column(source): value for source, value in zip(sources, row["per_seed"], strict=True)}}
            for metric, row in intervals.items()]
