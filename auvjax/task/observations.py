"""The nine observation vectors of the study (docs/task.md §4) and one of ours, built from noisy sensors.

`full_sin_cos` is the study's `full` with each Euler angle as its sine and cosine: the measured
yaw jumps by 2 pi where the heading crosses +-pi (any waypoint to the west), a jump the nets
would otherwise have to learn to ignore; the errors are wrapped to [-pi, pi] and stay as they are.

Every variant is a concatenation of named parts, all computed from the same noisy channel
sensors (`auvjax.task.env`: each of position, Euler angles, body velocities measured with its own
noise), as the study's RL environment built its state from its own noisy copy of the vehicle's
odometry. The previous action enters normalised by the action scale (u_prev /
max_command_rad_s, in [-1, 1] for the SAC's own actions).
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from auvjax.config import OBSERVATION_NAMES
from auvjax.dynamics.kinematics import wrap_angle
from auvjax.types import Array


@struct.dataclass
class Sensors:
    """Noisy measurements, the only view of the vehicle a controller gets."""

    position: Array  # (3,) world ENU [m]
    euler: Array  # (3,) roll, pitch, yaw [rad]
    linear_velocity: Array  # (3,) body FLU [m/s]
    angular_velocity: Array  # (3,) body FLU [rad/s]
    quaternion: Array | None = None  # (4,) x, y, z, w as the odometry measured it (noisy, not renormalised);
    # None: the channel sensors, measured as Euler angles (auvjax.task.env, `controller_sensors`)


@struct.dataclass
class Observation:
    """What a policy sees: the observation vector of the chosen variant and its sources."""

    vector: Array  # (obs_dim,) the variant of docs/task.md §4, built from the channel sensors
    sensors: Sensors  # what a controller such as the PID reads (env.controller_sensors: odometry or channels)
    waypoint: Array  # (3,) world ENU [m]
    prev_command: Array  # (n,) previous command, one per thruster [rad/s]


# name -> parts, in order (docs/task.md §4 table). The one list of variant names (config reads it).
VARIANTS: dict[str, tuple[str, ...]] = {
    "full": ("position", "euler", "linear_velocity", "angular_velocity", "pitch_error", "yaw_error",
             "position_error", "prev_action"),
    "no_position": ("euler", "linear_velocity", "angular_velocity", "pitch_error", "yaw_error",
                    "position_error", "prev_action"),
    "no_euler": ("linear_velocity", "angular_velocity", "yaw_error", "position_error", "prev_action"),
    "no_angular_speed": ("linear_velocity", "yaw_error", "position_error", "prev_action"),
    "distance_only": ("linear_velocity", "yaw_error", "distance", "prev_action"),
    "no_linear_speed": ("yaw_error", "position_error", "prev_action"),
    "no_yaw_error": ("position_error", "prev_action"),
    "no_prev_action": ("yaw_error", "position_error"),
    "pitch_instead_of_position": ("pitch_error", "yaw_error", "prev_action"),
    "full_sin_cos": ("position", "euler_sin_cos", "linear_velocity", "angular_velocity", "pitch_error", "yaw_error",
                     "position_error", "prev_action"),  # not the study's: the angles as (sin, cos)
    "full_sin_cos_cross_track": ("position", "euler_sin_cos", "linear_velocity", "angular_velocity", "pitch_error",
                                 "yaw_error", "position_error", "cross_track", "prev_action"),  # not the study's
}
# part -> (its entries' names in the order `observation_vector` writes them, unit, what it is). The
# exported actor's input description (auvjax.export.to_onnx) is built from this table.
PARTS: dict[str, tuple[tuple[str, ...], str, str]] = {
    "position": (("x", "y", "z"), "m", "measured position, world ENU (z up, depth negative)"),
    "euler": (("roll", "pitch", "yaw"), "rad", "measured ZYX Euler angles, body FLU w.r.t. world ENU"),
    "euler_sin_cos": (("sin_roll", "sin_pitch", "sin_yaw", "cos_roll", "cos_pitch", "cos_yaw"), "1",
                      "sines, then cosines, of the measured Euler angles"),
    "linear_velocity": (("u", "v", "w"), "m/s", "measured linear velocity, body FLU"),
    "angular_velocity": (("p", "q", "r"), "rad/s", "measured angular velocity, body FLU"),
    "pitch_error": (("pitch_error",), "rad", "pitch that would point the nose at the waypoint minus the measured "
                    "pitch, wrapped to [-pi, pi] (positive pitch: nose down)"),
    "yaw_error": (("yaw_error",), "rad", "yaw that would point the nose at the waypoint minus the measured yaw, "
                  "wrapped to [-pi, pi]"),
    "position_error": (("x", "y", "z"), "m", "waypoint minus measured position, world ENU"),
    "distance": (("distance",), "m", "norm of the position error"),
    "cross_track": (("x", "y", "z"), "m", "measured position minus its projection onto the line from the episode's "
                    "start to the waypoint (the trajectory PID's guidance line), world ENU"),
    "prev_action": ((), "1",  # one entry per actuator of the vehicle: `part_entries`
                    "previous step's command (after the env's clip to the thrusters' limit, before actuator noise) "
                    "divided by max_command_rad_s"),
}
if tuple(VARIANTS) != OBSERVATION_NAMES:  # the config's list of names and this table must be the same
    raise RuntimeError(f"observation variants {tuple(VARIANTS)} differ from the config's {OBSERVATION_NAMES}")
# the parts in metres; the others are O(1) (rad, m/s, rad/s, [-1, 1])
LENGTH_PARTS = ("position", "position_error", "distance", "cross_track")


def _check_name(name: str) -> None:
    if name not in VARIANTS:
        raise ValueError(f"unknown observation variant {name!r}; choose one of {', '.join(VARIANTS)}")


def part_entries(part: str, num_thrusters: int) -> tuple[str, ...]:
    """The entries' names of `part` on a vehicle of `num_thrusters` thrusters (prev_action has one per thruster)."""
    return tuple(f"thruster_{i}" for i in range(num_thrusters)) if part == "prev_action" else PARTS[part][0]


def observation_size(name: str, num_thrusters: int) -> int:
    """Length of the observation vector of a variant, on a vehicle of `num_thrusters` thrusters."""
    _check_name(name)
    return sum(len(part_entries(part, num_thrusters)) for part in VARIANTS[name])


def entry_names(name: str, num_thrusters: int) -> tuple[str, ...]:
    """`part.entry` name of every value of variant `name`'s vector, in order (`position.x`, `euler_sin_cos.sin_yaw`)."""
    _check_name(name)
    return tuple(f"{part}.{entry}" for part in VARIANTS[name] for entry in part_entries(part, num_thrusters))


def entry_parts(name: str, num_thrusters: int) -> tuple[str, ...]:
    """The part of every value of variant `name`'s vector, in order."""
    _check_name(name)
    return tuple(part for part in VARIANTS[name] for _ in part_entries(part, num_thrusters))


def input_scale(name: str, length_scale: float, num_thrusters: int) -> tuple[float, ...]:
    """Per-entry factor a network applies to variant `name`'s vector: 1 / length_scale on the parts in metres.

    The lengths run to tens of metres (the simple task's positions have a std of about 10 m and its
    position errors reach 45 m) while every other part is of order 1, so unscaled they dominate the
    first layer of a net initialised in [-3e-3, 3e-3]. length_scale 1 leaves the vector as it is.
    """
    return tuple(1.0 / length_scale if part in LENGTH_PARTS else 1.0 for part in entry_parts(name, num_thrusters))


def pointing_angles(position: Array, waypoint: Array) -> tuple[Array, Array]:
    """(pitch, yaw) [rad] that point the vehicle's nose from `position` at `waypoint` (3,) [m], world ENU.

    Body FLU: a positive pitch turns the nose down, so pointing up at a waypoint above needs
    pitch -atan2(dz, horizontal distance).
    """
    delta = waypoint - position
    yaw = jnp.arctan2(delta[1], delta[0])
    pitch = -jnp.arctan2(delta[2], jnp.hypot(delta[0], delta[1]))
    return pitch, yaw


def pointing_errors(position: Array, euler: Array, waypoint: Array) -> tuple[Array, Array]:
    """(pitch_error, yaw_error) [rad]: the pitch and yaw the vehicle lacks to point at the waypoint."""
    pitch_ref, yaw_ref = pointing_angles(position, waypoint)
    return wrap_angle(pitch_ref - euler[1]), wrap_angle(yaw_ref - euler[2])


def cross_track_error(position: Array, start: Array, waypoint: Array) -> Array:
    """(3,) [m]: `position` minus its orthogonal projection onto the line through `start` and `waypoint`.

    Zero on the line (anywhere along it, before the start or past the waypoint too); where the
    start and the waypoint coincide the line is a point and the error is position - start.
    """
    line = waypoint - start
    length_sq = jnp.dot(line, line)
    offset = position - start
    along = jnp.dot(offset, line) / jnp.where(length_sq > 0, length_sq, 1.0)  # a point line: 0 / 1
    return offset - along * line


def observation_vector(name: str, sensors: Sensors, waypoint: Array, prev_action: Array,
                       start: Array | None = None) -> Array:
    """(observation_size(name, n),) vector of variant `name` from `Sensors`, waypoint (3,) and prev action (n,).

    `start` (3,), the episode's start position [m], is needed by the variants with `cross_track` only.
    """
    _check_name(name)
    if "cross_track" in VARIANTS[name] and start is None:
        raise ValueError(f"observation variant {name!r} has the cross-track error: pass the episode's start position")
    pitch_error, yaw_error = pointing_errors(sensors.position, sensors.euler, waypoint)
    position_error = waypoint - sensors.position
    parts = {
        "position": sensors.position,
        "euler": sensors.euler,
        "euler_sin_cos": jnp.concatenate([jnp.sin(sensors.euler), jnp.cos(sensors.euler)]),
        "linear_velocity": sensors.linear_velocity,
        "angular_velocity": sensors.angular_velocity,
        "pitch_error": pitch_error[None],
        "yaw_error": yaw_error[None],
        "position_error": position_error,
        "distance": jnp.linalg.norm(position_error)[None],
        "prev_action": prev_action,
    }
    if start is not None:
        parts["cross_track"] = cross_track_error(sensors.position, start, waypoint)
    return jnp.concatenate([parts[part] for part in VARIANTS[name]])
