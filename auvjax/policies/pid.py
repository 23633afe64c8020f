"""The UUV Simulator's MIMO PID and thruster manager, for any vehicle file's gains and thrusters, as a jittable Policy.

Faithful to `dp_pid_controller_base.py`, `dp_controller_base.py` and the thruster manager
(docs/vehicle.md §4-§5): body-frame pose errors, the velocity error (not the derivative of the
pose error) in the D term, a trapezoid integral without anti-windup, a +-5000 clip per wrench
component, then f = TAM^-1 wrench, a per-thruster clip at max_thrust and the propeller-speed
command sign(f) sqrt(|f| / k_r).

Guidance (`PidParams.guidance`):
- "trajectory", the study's: at the start of an episode its RL env (`rl_control_uuv/scripts/
  envRexRov.py`, `reset`) called the controller's `go_to` service with the goal and the `lipb`
  interpolator; `dp_controller_local_planner.py` `go_to` made a two-waypoint path from the
  vehicle's (measured) position to the goal at min(2.5, ~max_forward_speed) = 1.0 m/s, and the
  LIPB interpolator of two waypoints is one line (`lipb_interpolator.py`): the reference point
  moves along it at that speed, the reference velocity is the speed times the line's direction
  (world frame; the D term's error is R^T v_ref - v), the reference heading is the line's
  (`path_generator.py` `_compute_rot_quat`; the goal's heading offset is 0), roll and pitch
  references are 0 (a 4-DOF planner), and after length / speed the reference stays at the goal
  with zero velocity (`wp_trajectory_generator.py`). A new waypoint (a mission's next leg)
  starts a new line from where the vehicle is, as another `go_to` would; the integral runs on.
  Reference time t = k dt at the controller's k-th tick of the line: at t = 0 the reference is
  the start with zero velocity, as the interpolator's before its start time. (In ROS the first
  tick after `go_to` comes up to one pose period later; the heading reference is the line's
  from the first tick here, where the interpolator's is the vehicle's own at exactly t = 0.)
  After the end time ROS holds the last point it interpolated, at most one tick (5 cm at
  20 Hz) short of the goal; here the goal itself.
- "setpoint": the position reference is the waypoint, the yaw reference points the vehicle at
  it (pitch too with `point_pitch`): the project's PID before the trajectory (kept so earlier
  numbers reproduce bit for bit).

Measurements (`Sensors`): with the study's odometry (`Sensors.quaternion` set) the errors are
computed as `dp_controller_base.py` `update_errors` does, from the noisy quaternion as it is:
position and velocity errors rotated by the transpose of its (unnormalised) matrix, the
orientation error from q^-1 q_ref; with the channel sensors (Euler angles), from the rotation
matrix of the measured angles.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax.config import PidConfig, vehicle_pid_config
from auvjax.dynamics import actuators, kinematics
from auvjax.policies.base import Policy
from auvjax.task.observations import Observation, Sensors, pointing_angles
from auvjax.task.params import EnvParams
from auvjax.types import Array, Key
from auvjax.vehicles import Vehicle

MIN_HEADING_LENGTH = 1e-3  # [m] a line shorter than this horizontally keeps the start heading (a vertical line)


@struct.dataclass
class PidParams:
    """Gains and thruster-manager constants (traced, so gain sweeps can vmap over them)."""

    kp: Array  # (6,) [N/m, N m/rad]
    ki: Array  # (6,) [N/(m s), N m/(rad s)]
    kd: Array  # (6,) [N s/m, N m s/rad]
    wrench_saturation: Array  # () per-component clip [N, N m]
    max_thrust: Array  # () per-thruster clip [N]
    tam_inverse: Array  # (n, 6) allocation: thrusts = TAM^-1 wrench (the pseudo-inverse for n != 6)
    rotor_constant: Array  # () k_r [N/(rad/s)^2]
    reverse_rotor_constant: Array  # () k_r of negative thrust [N/(rad/s)^2]
    dt: Array  # () controller period = env control step [s]
    max_forward_speed: Array  # () trajectory: speed of the reference point along the line [m/s]
    pitch_error: str = struct.field(pytree_node=False, default="faithful")
    point_pitch: bool = struct.field(pytree_node=False, default=False)
    guidance: str = struct.field(pytree_node=False, default="trajectory")


@struct.dataclass
class PidCarry:
    """Controller memory: the integrator and, for the trajectory, the line being flown."""

    integral: Array  # (6,) trapezoid integral of the pose error [m s, rad s]
    prev_error: Array  # (6,) pose error of the previous call [m, rad]
    line_start: Array  # (3,) world ENU, the measured position where the line began [m]
    line_end: Array  # (3,) world ENU, the waypoint it goes to [m]
    line_yaw: Array  # () heading of the line (the start heading for a vertical one) [rad]
    line_ticks: Array  # () int32, controller ticks since the line began


@struct.dataclass
class Reference:
    """What the PID tracks at one tick (world frame)."""

    position: Array  # (3,) [m]
    velocity: Array  # (3,) [m/s]
    pitch: Array  # () [rad]
    yaw: Array  # () [rad]


def make_pid_params(config: PidConfig, vehicle: Vehicle, control_dt: float) -> PidParams:
    """PidParams with the vehicle's gains (`Vehicle.pid_gains`) and its nominal TAM and rotor constants.

    The RexROV 2's gains are its start_pid_controller.launch's. The thruster manager allocates
    with TAM^-1, or for a TAM that is not square (the BlueROV2 Heavy's 6 x 8) with its
    Moore-Penrose pseudo-inverse: the least-norm thrusts that give the wrench. The controller's
    period is control_dt / config.ticks_per_step (run it with `pid_policy(config)`).
    """
    gains, physics = vehicle.pid_gains, vehicle.physics
    if gains is None:
        raise ValueError(f"the {vehicle.name} has no PID gains (its file has no `pid`; a fin vehicle's baseline is "
                         "--policy autopilot)")
    tam = np.asarray(physics.tam, np.float64)
    tam_inverse = np.linalg.inv(tam) if tam.shape[0] == tam.shape[1] else np.linalg.pinv(tam)
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    return PidParams(
        kp=f32(gains.kp),
        ki=f32(gains.ki),
        kd=f32(gains.kd),
        wrench_saturation=f32(config.wrench_saturation),
        max_thrust=f32(config.max_thrust),
        tam_inverse=f32(tam_inverse),
        rotor_constant=physics.rotor_constant,
        reverse_rotor_constant=physics.reverse_rotor_constant,
        dt=f32(control_dt / config.ticks_per_step),
        max_forward_speed=f32(config.max_forward_speed),
        pitch_error=config.pitch_error,
        point_pitch=config.point_pitch,
        guidance=config.guidance,
    )


def env_pid_params(env_params: EnvParams, config: PidConfig | None = None) -> PidParams:
    """`make_pid_params` for the nominal vehicle of an env, with its gains; `config` defaults to the vehicle's
    default PID (`vehicle_pid_config`: the reference every validation and the export check fly)."""
    config = vehicle_pid_config(env_params.vehicle) if config is None else config
    return make_pid_params(config, env_params.vehicle, env_params.control_dt)


def _euler_error(r_e: Array, pitch_formula: str) -> Array:
    """(roll, pitch, yaw) error [rad] of an error rotation matrix R_e, as the UUV Simulator extracts it.

    The faithful pitch is -atan(R_e32 / max(0.001, sqrt(1 - R_e32^2))), which uses the roll
    element R32 (docs/vehicle.md §5.2); the corrected one uses R31: -asin(R_e31).
    """
    roll = jnp.arctan2(r_e[2, 1], r_e[2, 2])
    if pitch_formula == "faithful":
        pitch = -jnp.arctan(r_e[2, 1] / jnp.maximum(0.001, jnp.sqrt(jnp.maximum(1.0 - r_e[2, 1] ** 2, 0.0))))
    else:
        pitch = -jnp.arcsin(jnp.clip(r_e[2, 0], -1.0, 1.0))
    yaw = jnp.arctan2(r_e[1, 0], r_e[0, 0])
    return jnp.stack([roll, pitch, yaw])


def orientation_error(rotation: Array, rotation_ref: Array, pitch_formula: str) -> Array:
    """(roll, pitch, yaw) error [rad] from R_e = R^T R_ref (rotations body -> world)."""
    return _euler_error(rotation.T @ rotation_ref, pitch_formula)


def quaternion_orientation_error(quaternion: Array, quaternion_ref: Array, pitch_formula: str) -> Array:
    """(roll, pitch, yaw) error [rad] from q^-1 q_ref, q as measured (`dp_controller_base.py` `update_errors`,
    `error_orientation_rpy`: the matrix of the error quaternion by the unit formula, not renormalised)."""
    error = kinematics.quaternion_multiply(kinematics.quaternion_inverse(quaternion), quaternion_ref)
    return _euler_error(kinematics.quaternion_matrix(error), pitch_formula)


def line_reference(start: Array, end: Array, yaw: Array, speed: Array, t: Array, point_pitch: bool) -> Reference:
    """The LIPB reference of the two-waypoint line start -> end (3,) [m] at `t` [s] after its start.

    The point moves from `start` at `speed` [m/s] and reaches `end` at t = |end - start| / speed;
    the velocity is speed times the direction while 0 < t <= that time and zero before and after.
    Heading `yaw` [rad]; pitch 0, or with `point_pitch` the line's (a full-DOF planner's).
    """
    delta = end - start
    length = jnp.linalg.norm(delta)
    duration = length / speed
    fraction = jnp.where(t < duration, t / jnp.maximum(duration, 1e-12), 1.0)
    is_moving = (t > 0.0) & (t <= duration)
    velocity = jnp.where(is_moving, speed / jnp.maximum(length, 1e-12), 0.0) * delta
    pitch = -jnp.arctan2(delta[2], jnp.hypot(delta[0], delta[1])) if point_pitch else jnp.zeros((), jnp.float32)
    return Reference(position=start + fraction * delta, velocity=velocity, pitch=pitch, yaw=yaw)


def _line_heading(start: Array, end: Array, yaw_now: Array) -> Array:
    delta = end - start
    horizontal = jnp.hypot(delta[0], delta[1])
    return jnp.where(horizontal > MIN_HEADING_LENGTH, jnp.arctan2(delta[1], delta[0]), yaw_now)


def _new_line(carry: PidCarry, sensors: Sensors, waypoint: Array) -> PidCarry:
    """`carry` flying a new line from the measured position to `waypoint` (go_to)."""
    return dataclasses.replace(carry, line_start=sensors.position, line_end=waypoint,
                         line_yaw=_line_heading(sensors.position, waypoint, sensors.euler[2]),
                         line_ticks=jnp.zeros((), jnp.int32))


def _trajectory_reference(params: PidParams, carry: PidCarry, obs: Observation) -> tuple[Reference, PidCarry]:
    """The line's reference at this tick; a waypoint other than the line's end starts a new line first."""
    is_new = jnp.any(obs.waypoint != carry.line_end)
    fresh = _new_line(carry, obs.sensors, obs.waypoint)
    carry = dataclasses.replace(carry, **{name: jnp.where(is_new, getattr(fresh, name), getattr(carry, name))
                             for name in ("line_start", "line_end", "line_yaw", "line_ticks")})
    t = carry.line_ticks.astype(jnp.float32) * params.dt
    reference = line_reference(carry.line_start, carry.line_end, carry.line_yaw, params.max_forward_speed, t,
                               params.point_pitch)
    return reference, dataclasses.replace(carry, line_ticks=carry.line_ticks + 1)


def _setpoint_wrench_error(params: PidParams, sensors: Sensors, waypoint: Array) -> tuple[Array, Array]:
    """Pose error (6,) and velocity error (6,) with the waypoint as the reference, as before the trajectory."""
    rotation = kinematics.rotation_matrix(sensors.euler)
    delta = waypoint - sensors.position
    pointing_pitch, yaw_ref = pointing_angles(sensors.position, waypoint)
    pitch_ref = pointing_pitch if params.point_pitch else 0.0
    rotation_ref = kinematics.rotation_matrix(jnp.stack([0.0, pitch_ref, yaw_ref]))
    error = jnp.concatenate([rotation.T @ delta, orientation_error(rotation, rotation_ref, params.pitch_error)])
    # Reference velocities are zero (a waypoint), so the velocity error is minus the body velocity.
    velocity_error = -jnp.concatenate([sensors.linear_velocity, sensors.angular_velocity])
    return error, velocity_error


def tracking_errors(params: PidParams, sensors: Sensors, reference: Reference) -> tuple[Array, Array]:
    """Pose error (6,) [m, rad] and velocity error (6,) [m/s, rad/s] in the body frame of a reference."""
    euler_ref = jnp.stack([jnp.zeros_like(reference.yaw), reference.pitch, reference.yaw])
    if sensors.quaternion is None:
        rotation = kinematics.rotation_matrix(sensors.euler)
        attitude_error = orientation_error(rotation, kinematics.rotation_matrix(euler_ref), params.pitch_error)
    else:
        rotation = kinematics.quaternion_matrix(sensors.quaternion)
        attitude_error = quaternion_orientation_error(sensors.quaternion, kinematics.quaternion_from_euler(euler_ref),
                                                      params.pitch_error)
    error = jnp.concatenate([rotation.T @ (reference.position - sensors.position), attitude_error])
    # The reference's angular velocity is zero: its heading is constant along the line.
    velocity_error = jnp.concatenate([rotation.T @ reference.velocity - sensors.linear_velocity,
                                      -sensors.angular_velocity])
    return error, velocity_error


def pid_wrench(params: PidParams, carry: PidCarry, obs: Observation) -> tuple[Array, PidCarry]:
    """Body-frame wrench (6,) [N, N m] of the PID law, before allocation, and the new carry."""
    if params.guidance == "setpoint" and obs.sensors.quaternion is None:
        error, velocity_error = _setpoint_wrench_error(params, obs.sensors, obs.waypoint)
    else:
        if params.guidance == "setpoint":
            pointing_pitch, yaw_ref = pointing_angles(obs.sensors.position, obs.waypoint)
            reference = Reference(position=obs.waypoint, velocity=jnp.zeros(3, jnp.float32),
                                  pitch=pointing_pitch if params.point_pitch else jnp.zeros((), jnp.float32),
                                  yaw=yaw_ref)
        else:
            reference, carry = _trajectory_reference(params, carry, obs)
        error, velocity_error = tracking_errors(params, obs.sensors, reference)
    integral = carry.integral + 0.5 * (error + carry.prev_error) * params.dt
    wrench = params.kp * error + params.kd * velocity_error + params.ki * integral
    wrench = jnp.clip(wrench, -params.wrench_saturation, params.wrench_saturation)
    return wrench, dataclasses.replace(carry, integral=integral, prev_error=error)


def allocate(params: PidParams, wrench: Array) -> Array:
    """Thruster manager: thrusts TAM^-1 wrench, clipped per thruster, to propeller commands [rad/s]."""
    thrusts = jnp.clip(params.tam_inverse @ wrench, -params.max_thrust, params.max_thrust)
    return actuators.command_for_thrust(params.rotor_constant, params.reverse_rotor_constant, thrusts)


def _init_carry(params: PidParams, obs: Observation) -> PidCarry:
    zeros = jnp.zeros(6, jnp.float32)
    carry = PidCarry(integral=zeros, prev_error=zeros, line_start=obs.sensors.position, line_end=obs.waypoint,
                     line_yaw=jnp.zeros((), jnp.float32), line_ticks=jnp.zeros((), jnp.int32))
    return _new_line(carry, obs.sensors, obs.waypoint)  # the episode's go_to, after reset_controller


def _act(params: PidParams, carry: PidCarry, obs: Observation, key: Key) -> tuple[Array, PidCarry]:
    del key  # deterministic
    wrench, carry = pid_wrench(params, carry, obs)
    return allocate(params, wrench), carry


PID_POLICY = Policy(init_carry=_init_carry, act=_act)


def pid_policy(config: PidConfig) -> Policy:
    """The PID as a Policy acting config.ticks_per_step times per env step (PID_POLICY for one)."""
    return PID_POLICY if config.ticks_per_step == 1 else Policy(_init_carry, _act, ticks_per_step=config.ticks_per_step)


def pid_demonstrator(max_thrust: float, vehicle: Vehicle, control_dt: float) -> tuple[Policy, PidParams]:
    """The study's demonstrating PID (learning from demonstrations): the vehicle's default PID at `max_thrust` [N]."""
    config = dataclasses.replace(vehicle_pid_config(vehicle), max_thrust=max_thrust)
    return PID_POLICY, make_pid_params(config, vehicle, control_dt)
