"""Paired episodes on the host: one controller's episodes in jitted chunks, and their rows for episodes.csv.

Every controller runs on the same episode keys (`rollout.episode_keys(seed, episodes)`), hence the
same waypoints, start yaws, currents and noise draws (docs/task.md §6).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Collection, Mapping
from typing import Any

import jax
import numpy as np

from auvjax import metrics, rollout
from auvjax.policies.base import Policy
from auvjax.rollout import RolloutRecord
from auvjax.task import missions
from auvjax.task.env import EnvParams
from auvjax.types import Key

# What the metrics, episodes.csv and the figures read; the other per-step fields (euler, reward)
# are not copied to the host (see `evaluate_policy`).
HOST_FIELDS = ("position", "command", "terminated", "truncated", "is_success", "is_collision", "is_diverged",
               "distance", "valid", "leg", "waypoint", "start_position", "waypoints", "num_legs", "tick_commands")
_PER_EPISODE_FIELDS = ("waypoint", "start_position", "waypoints", "num_legs")

_rollout_chunk = jax.jit(rollout.rollout_batch, static_argnums=(1, 4, 5))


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


def episode_rows(label: str, record: RolloutRecord, env_params: EnvParams) -> list[dict[str, Any]]:
    """Rows of episodes.csv for one controller: outcome, steps, sum ||u||, final distance, waypoint.

    A vehicle with a thruster power curve (`Vehicle.power_curve`) also has each episode's energy_wh [Wh].
    """
    steps = np.asarray(metrics.episode_length(record))
    command_sum = np.sum(np.where(record.valid, np.asarray(metrics.command_norm(record)), 0.0), axis=-1)
    curve = env_params.vehicle.power_curve
    energy = np.asarray(metrics.episode_energy(record, env_params, curve)) if metrics.has_energy(env_params) else None
    final_distance = record.distance[np.arange(steps.shape[0]), np.maximum(steps - 1, 0)]
    reached = np.asarray(metrics.legs_reached(record))
    return [
        {
            "controller": label,
            "episode": i,
            "outcome": outcome,
            "steps": int(steps[i]),
            "sum_command_norm_rad_s": float(command_sum[i]),
            **({} if energy is None else {"energy_wh": float(energy[i])}),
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
