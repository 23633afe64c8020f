"""The study's test metrics (task-spec §6) as pure functions over a batched RolloutRecord.

Every function respects the `valid` mask; `successful_only=True` restricts it to the
episodes that reached the waypoint (the study's "(S)" rows). SAC and PID are scored by
exactly these functions.
"""

from __future__ import annotations

import jax.numpy as jnp

from auvjax.rollout import RolloutRecord
from auvjax.types import Array

# How an episode can end, in the priority that names it when several flags are set (success first).
# A record's is_diverged holds env.StepInfo.is_failed (divergence or an invalid action).
OUTCOMES = ("success", "collision", "diverged", "timeout")


def outcome_name(is_success: bool, is_collision: bool, is_diverged: bool, is_timeout: bool) -> str:
    """The one name of an ended episode's outcome (OUTCOMES order), "unfinished" if no flag is set."""
    flags = (is_success, is_collision, is_diverged, is_timeout)
    return next((name for name, flag in zip(OUTCOMES, flags, strict=True) if flag), "unfinished")


def episode_outcomes(record: RolloutRecord) -> dict[str, Array]:
    """Per-episode bool arrays (B,): success, collision (incl. divergence flagged apart), timeout."""
    ended = lambda flag: jnp.any(flag & record.valid, axis=-1)
    return {
        "success": ended(record.is_success),
        "collision": ended(record.is_collision),
        "diverged": ended(record.is_diverged),
        "timeout": ended(record.truncated),
    }


def episode_length(record: RolloutRecord) -> Array:
    """Steps of each episode (B,)."""
    return jnp.sum(record.valid, axis=-1)


def cross_track_error(record: RolloutRecord) -> Array:
    """d_delta (B, T) [m]: distance from the vehicle to the straight line start -> waypoint."""
    direction = record.waypoint - record.start_position
    direction = direction / jnp.maximum(jnp.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    offset = record.position - record.start_position[..., None, :]
    along = jnp.sum(offset * direction[..., None, :], axis=-1, keepdims=True)
    return jnp.linalg.norm(offset - along * direction[..., None, :], axis=-1)


def command_norm(record: RolloutRecord) -> Array:
    """||u|| (B, T) [rad/s]: Euclidean norm of the six thruster commands."""
    return jnp.linalg.norm(record.command, axis=-1)


def _episode_mask(record: RolloutRecord, successful_only: bool) -> Array:
    mask = jnp.ones(record.valid.shape[:-1], bool)
    return mask & episode_outcomes(record)["success"] if successful_only else mask


def _step_mean_std(values: Array, record: RolloutRecord, successful_only: bool) -> tuple[Array, Array]:
    mask = record.valid & _episode_mask(record, successful_only)[..., None]
    count = jnp.sum(mask)
    mean = jnp.sum(jnp.where(mask, values, 0.0)) / jnp.maximum(count, 1)
    var = jnp.sum(jnp.where(mask, (values - mean) ** 2, 0.0)) / jnp.maximum(count, 1)
    nan_if_empty = lambda x: jnp.where(count > 0, x, jnp.nan)
    return nan_if_empty(mean), nan_if_empty(jnp.sqrt(var))


def _episode_mean(values: Array, record: RolloutRecord, successful_only: bool) -> Array:
    mask = _episode_mask(record, successful_only)
    count = jnp.sum(mask)
    return jnp.where(count > 0, jnp.sum(jnp.where(mask, values, 0.0)) / jnp.maximum(count, 1), jnp.nan)


def rate(record: RolloutRecord, outcome: str) -> Array:
    """Percentage of episodes that ended with `outcome` (success, collision, diverged, timeout)."""
    return 100.0 * jnp.mean(episode_outcomes(record)[outcome])


def summary(record: RolloutRecord) -> dict[str, float]:
    """The study's table as {row name: value}; "(S)" rows are over successful episodes."""
    u = command_norm(record)
    d_delta = cross_track_error(record)
    u_sum = jnp.sum(jnp.where(record.valid, u, 0.0), axis=-1)
    length = episode_length(record)
    rows = {
        "episodes": record.valid.shape[0],
        "success rate (%)": rate(record, "success"),
        "collision rate (%)": rate(record, "collision"),
        "timeout rate (%)": rate(record, "timeout"),
        "diverged rate (%)": rate(record, "diverged"),
    }
    for successful_only, tag in ((False, ""), (True, " (S)")):
        mean, std = _step_mean_std(d_delta, record, successful_only)
        rows[f"mean d_delta (m){tag}"] = mean
        rows[f"SD d_delta (m){tag}"] = std
        rows[f"mean ||u|| (rad/s){tag}"] = _step_mean_std(u, record, successful_only)[0]
        rows[f"mean steps{tag}"] = _episode_mean(length, record, successful_only)
        rows[f"mean sum ||u|| (1e5 rad/s){tag}"] = _episode_mean(u_sum, record, successful_only) / 1e5
    return {name: float(value) for name, value in rows.items()}  # type: ignore[arg-type]
