"""The study's test metrics (docs/task.md §6) as pure functions over a batched RolloutRecord.

Every function respects the `valid` mask; `successful_only=True` restricts it to the
episodes that reached the waypoint (the study's "(S)" rows). SAC and PID are scored by
exactly these functions. A vehicle whose file publishes its thrusters' power curve
(`power_curve_16V`, the BlueROV2 Heavy's T200) also has its energy per episode in Wh
(docs/vehicles.md), and so does a fin vehicle, from its propeller's shaft power; the tables of the
others are as they were.
"""

from __future__ import annotations

import jax.numpy as jnp

from auvjax.dynamics import actuators, fins
from auvjax.rollout import RolloutRecord
from auvjax.task.params import EnvParams
from auvjax.types import Array
from auvjax.vehicles import PowerCurve

SECONDS_PER_HOUR = 3600.0

# How an episode can end, in the priority that names it when several flags are set (success first).
# A record's is_diverged holds env.StepInfo.is_failed (divergence or an invalid action).
OUTCOMES = ("success", "collision", "diverged", "timeout")


def outcome_name(is_success: bool, is_collision: bool, is_diverged: bool, is_timeout: bool) -> str:
    """The one name of an ended episode's outcome (OUTCOMES order), "unfinished" if no flag is set."""
    flags = (is_success, is_collision, is_diverged, is_timeout)
    return next((name for name, flag in zip(OUTCOMES, flags, strict=True) if flag), "unfinished")


def last_leg_reached(record: RolloutRecord) -> Array:
    """(B, T) bool: the step reached the episode's last waypoint (its only one without a mission)."""
    return record.is_success & (record.leg == record.num_legs[..., None] - 1)


def episode_outcomes(record: RolloutRecord) -> dict[str, Array]:
    """Per-episode bool arrays (B,), one outcome per ended episode: success, collision, diverged, timeout.

    A step can raise two flags at once (it reaches the sphere as it crosses a collision plane);
    the episode then has the first outcome in OUTCOMES order, as `outcome_name` and the env's
    reward (success first) have it, so the rates add up to 100 %. Of a mission: success = its
    last waypoint reached; a leg's timeout or collision ends it.
    """
    ended = lambda flag: jnp.any(flag & record.valid, axis=-1)
    flags = {"success": ended(last_leg_reached(record)), "collision": ended(record.is_collision),
             "diverged": ended(record.is_diverged), "timeout": ended(record.truncated)}
    outcomes, taken = {}, jnp.zeros_like(flags["success"])
    for name in OUTCOMES:
        outcomes[name] = flags[name] & ~taken
        taken = taken | flags[name]
    return outcomes


def episode_length(record: RolloutRecord) -> Array:
    """Steps of each episode (B,)."""
    return jnp.sum(record.valid, axis=-1)


def cross_track_error(record: RolloutRecord) -> Array:
    """d_delta (B, T) [m]: distance from the vehicle to the straight line start -> waypoint.

    Of a mission: to the line of the step's leg, from the previous waypoint (the start for the
    first leg) to the active one.
    """
    legs = record.leg[..., None]  # (B, T, 1)
    begins = jnp.concatenate([record.start_position[..., None, :], record.waypoints[..., :-1, :]], axis=-2)
    begin = jnp.take_along_axis(begins, legs, axis=-2)  # (B, T, 3)
    direction = jnp.take_along_axis(record.waypoints, legs, axis=-2) - begin
    direction = direction / jnp.maximum(jnp.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    offset = record.position - begin
    along = jnp.sum(offset * direction, axis=-1, keepdims=True)
    return jnp.linalg.norm(offset - along * direction, axis=-1)


def command_norm(record: RolloutRecord) -> Array:
    """||u|| (B, T) [rad/s]: Euclidean norm of the thruster commands (of a step's ticks: their mean)."""
    if record.tick_commands is not None:
        return jnp.mean(jnp.linalg.norm(record.tick_commands, axis=-1), axis=-1)
    return jnp.linalg.norm(record.command, axis=-1)


def power_at_thrust(force: Array, curve: PowerCurve) -> Array:
    """Electrical power (...) [W] at thrust `force` (...) [N]: linear between the curve's points, held past its ends."""
    return jnp.interp(force, jnp.asarray(curve.force, jnp.float32), jnp.asarray(curve.power, jnp.float32))


def shaft_power(record: RolloutRecord, env_params: EnvParams) -> Array:
    """P (B, T) [W]: a fin vehicle's propeller shaft power Q n at its commanded speed n (no lag) and the step's speed.

    Q from `auvjax.dynamics.fins.propeller_thrust_torque` with the advance speed from the speed over
    ground of each step (the position's change over the control step; the current is not in the
    record); a propeller turning astern draws |Q n| too. The fins' actuation is not counted (the
    sources give no figure for it).
    """
    params = env_params.vehicle.physics.fins
    assert params is not None
    start = jnp.broadcast_to(record.start_position[..., None, :], record.position[..., :1, :].shape)
    previous = jnp.concatenate([start, record.position[..., :-1, :]], axis=-2)
    speed = jnp.sqrt(jnp.sum((record.position - previous) ** 2, axis=-1)) / env_params.control_dt
    commands = record.command if record.tick_commands is None else record.tick_commands
    shaft = commands[..., 2] * params.full_scale[2]  # [rad/s]
    speed = speed if record.tick_commands is None else speed[..., None]
    power = jnp.abs(fins.propeller_thrust_torque(params, shaft, speed)[1] * shaft)
    return power if record.tick_commands is None else jnp.mean(power, axis=-1)


def has_energy(env_params: EnvParams | None) -> bool:
    """Whether the episodes of `env_params` have an energy in Wh: a thruster power curve, or a fin vehicle."""
    return env_params is not None and (env_params.vehicle.power_curve is not None
                                       or env_params.vehicle.physics.fins is not None)


def thruster_power(record: RolloutRecord, env_params: EnvParams, curve: PowerCurve | None) -> Array:
    """P (B, T) [W]: the thrusters' summed power at the steady thrust of their commands (of a step's ticks: the mean).

    Thrust k_r |x| x of each propeller-speed command x (auvjax.dynamics.actuators.thrust, the nominal
    vehicle's k_r: an episode's randomised thruster gain is not in the record), no propeller lag.
    """
    vehicle = env_params.vehicle.physics
    if vehicle.fins is not None:
        return shaft_power(record, env_params)
    assert curve is not None
    power = lambda command: jnp.sum(power_at_thrust(actuators.thrust(
        vehicle.rotor_constant, vehicle.reverse_rotor_constant, command), curve), axis=-1)
    if record.tick_commands is not None:
        return jnp.mean(power(record.tick_commands), axis=-1)
    return power(record.command)


def step_energy(record: RolloutRecord, env_params: EnvParams, curve: PowerCurve | None) -> Array:
    """(B, T) [Wh]: each step's thruster power P held for the control step, P x control_dt / (3600 s/h)."""
    return thruster_power(record, env_params, curve) * (env_params.control_dt / SECONDS_PER_HOUR)


def episode_energy(record: RolloutRecord, env_params: EnvParams, curve: PowerCurve | None) -> Array:
    """E (B,) [Wh]: the thrusters' electrical energy over each episode's valid steps (`step_energy` summed)."""
    return jnp.sum(jnp.where(record.valid, step_energy(record, env_params, curve), 0.0), axis=-1)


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


def _mean_where(values: Array, mask: Array) -> Array:
    """Mean of `values` (B,) over the episodes where `mask` (B,) holds; NaN if none."""
    count = jnp.sum(mask)
    return jnp.where(count > 0, jnp.sum(jnp.where(mask, values, 0.0)) / jnp.maximum(count, 1), jnp.nan)


def _episode_mean(values: Array, record: RolloutRecord, successful_only: bool) -> Array:
    return _mean_where(values, _episode_mask(record, successful_only))


def rate(record: RolloutRecord, outcome: str) -> Array:
    """Percentage of episodes that ended with `outcome` (success, collision, diverged, timeout)."""
    return 100.0 * jnp.mean(episode_outcomes(record)[outcome])


def _power_curve_of(env_params: EnvParams | None) -> PowerCurve | None:
    """The power curve of `env_params`' vehicle; None without env_params or without a curve."""
    return None if env_params is None else env_params.vehicle.power_curve


def summary(record: RolloutRecord, env_params: EnvParams | None = None) -> dict[str, float]:
    """The study's table as {row name: value}; "(S)" rows are over successful episodes.

    Given the episodes' `env_params` and their vehicle has a power curve (`power_curve`), the mean
    energy (Wh) follows each mean sum ||u||; otherwise the table has no energy rows.
    """
    u = command_norm(record)
    d_delta = cross_track_error(record)
    u_sum = jnp.sum(jnp.where(record.valid, u, 0.0), axis=-1)
    curve = _power_curve_of(env_params)
    energy = episode_energy(record, env_params, curve) if env_params is not None and has_energy(env_params) else None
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
        if energy is not None:
            rows[f"mean energy (Wh){tag}"] = _episode_mean(energy, record, successful_only)
    return {name: float(value) for name, value in rows.items()}  # type: ignore[arg-type]


def _percent_of(mask: Array, among: Array) -> Array:
    """Percentage of the episodes `among` (B,) for which `mask` (B,) holds."""
    return 100.0 * jnp.sum(mask & among) / jnp.maximum(jnp.sum(among), 1)


def leg_table(record: RolloutRecord, env_params: EnvParams | None = None) -> list[dict[str, float]]:
    """One row per leg i of a batch of missions (B episodes of M padded legs).

    missions: episodes whose mission has leg i; reached (%): of those, how many reached its
    waypoint; collision or divergence / timeout (%): of those, how many ended during leg i that
    way; mean steps and mean sum ||u|| (and mean energy, as in `summary`) of the leg over the
    missions that reached it (NaN if none).
    """
    u = command_norm(record)
    curve = _power_curve_of(env_params)
    energy = step_energy(record, env_params, curve) if env_params is not None and has_energy(env_params) else None
    outcomes = episode_outcomes(record)
    crashed = outcomes["collision"] | outcomes["diverged"]
    rows = []
    for i in range(record.waypoints.shape[-2]):
        in_leg = record.valid & (record.leg == i)  # (B, T)
        has_leg = record.num_legs > i  # (B,)
        reached = jnp.any(in_leg & record.is_success, axis=-1)
        ended_here = jnp.any(in_leg, axis=-1) & ~reached
        row = {
            "leg": i + 1,
            "missions": jnp.sum(has_leg),
            "reached (%)": _percent_of(reached, has_leg),
            "collision or divergence (%)": _percent_of(ended_here & crashed, has_leg),
            "timeout (%)": _percent_of(ended_here & outcomes["timeout"], has_leg),
            "mean steps": _mean_where(jnp.sum(in_leg, axis=-1), reached),
            "mean sum ||u|| (1e5 rad/s)": _mean_where(jnp.sum(jnp.where(in_leg, u, 0.0), axis=-1), reached) / 1e5,
        }
        if energy is not None:
            row["mean energy (Wh)"] = _mean_where(jnp.sum(jnp.where(in_leg, energy, 0.0), axis=-1), reached)
        rows.append(row)
    return [{name: float(value) for name, value in row.items()} for row in rows]  # type: ignore[arg-type]


def legs_reached(record: RolloutRecord) -> Array:
    """(B,) number of waypoints each mission reached (0 or 1 without a mission)."""
    return jnp.sum(record.is_success & record.valid, axis=-1)
