"""The UUV Simulator's MIMO PID and thruster manager for the RexROV 2 as a jittable Policy.

Faithful to `dp_pid_controller_base.py`, `dp_controller_base.py` and the thruster manager
(rexrov2.md §4-§5): body-frame pose errors, the velocity error (not the derivative of the
pose error) in the D term, a trapezoid integral without anti-windup, a +-5000 clip per wrench
component, then f = TAM^-1 wrench, a per-thruster clip at max_thrust and the propeller-speed
command sign(f) sqrt(|f| / k_r). Guidance: the position reference is the waypoint and the yaw
reference points the vehicle at it (roll reference 0; pitch reference 0 unless `point_pitch`).
The PID reads the same noisy sensors the SAC's observation is built from.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax.config import PidConfig
from auvjax.dynamics import actuators, kinematics
from auvjax.dynamics.vehicle import VehicleParams, load_rexrov2_data
from auvjax.observations import Observation, pointing_angles
from auvjax.policies.base import Policy
from auvjax.types import Array, Key


@struct.dataclass
class PidParams:
    """Gains and thruster-manager constants (traced, so gain sweeps can vmap over them)."""

    kp: Array  # (6,) [N/m, N m/rad]
    ki: Array  # (6,) [N/(m s), N m/(rad s)]
    kd: Array  # (6,) [N s/m, N m s/rad]
    wrench_saturation: Array  # () per-component clip [N, N m]
    max_thrust: Array  # () per-thruster clip [N]
    tam_inverse: Array  # (6,6) allocation: thrusts = TAM^-1 wrench
    rotor_constant: Array  # () k_r [N/(rad/s)^2]
    dt: Array  # () controller period = env control step [s]
    pitch_error: str = struct.field(pytree_node=False, default="faithful")
    point_pitch: bool = struct.field(pytree_node=False, default=False)


@struct.dataclass
class PidCarry:
    """Controller memory."""

    integral: Array  # (6,) trapezoid integral of the pose error [m s, rad s]
    prev_error: Array  # (6,) pose error of the previous call [m, rad]


def make_pid_params(config: PidConfig, vehicle: VehicleParams, control_dt: float) -> PidParams:
    """PidParams with the RexROV 2 gains (start_pid_controller.launch) and the vehicle's TAM."""
    gains = load_rexrov2_data()["pid"]
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    return PidParams(
        kp=f32(gains["kp"]),
        ki=f32(gains["ki"]),
        kd=f32(gains["kd"]),
        wrench_saturation=f32(config.wrench_saturation),
        max_thrust=f32(config.max_thrust),
        tam_inverse=f32(np.linalg.inv(np.asarray(vehicle.tam, np.float64))),
        rotor_constant=vehicle.rotor_constant,
        dt=f32(control_dt),
        pitch_error=config.pitch_error,
        point_pitch=config.point_pitch,
    )


def orientation_error(rotation: Array, rotation_ref: Array, pitch_formula: str) -> Array:
    """(roll, pitch, yaw) error [rad] from R_e = R^T R_ref, as the UUV Simulator extracts it.

    The faithful pitch is -atan(R_e32 / max(0.001, sqrt(1 - R_e32^2))), which uses the roll
    element R32 (rexrov2.md §5.2); the corrected one uses R31: -asin(R_e31).
    """
    r_e = rotation.T @ rotation_ref
    roll = jnp.arctan2(r_e[2, 1], r_e[2, 2])
    if pitch_formula == "faithful":
        pitch = -jnp.arctan(r_e[2, 1] / jnp.maximum(0.001, jnp.sqrt(jnp.maximum(1.0 - r_e[2, 1] ** 2, 0.0))))
    else:
        pitch = -jnp.arcsin(jnp.clip(r_e[2, 0], -1.0, 1.0))
    yaw = jnp.arctan2(r_e[1, 0], r_e[0, 0])
    return jnp.stack([roll, pitch, yaw])


def pid_wrench(params: PidParams, carry: PidCarry, obs: Observation) -> tuple[Array, PidCarry]:
    """Body-frame wrench (6,) [N, N m] of the PID law, before allocation, and the new carry."""
    sensors = obs.sensors
    rotation = kinematics.rotation_matrix(sensors.euler)
    delta = obs.waypoint - sensors.position
    pointing_pitch, yaw_ref = pointing_angles(sensors.position, obs.waypoint)
    pitch_ref = pointing_pitch if params.point_pitch else 0.0
    rotation_ref = kinematics.rotation_matrix(jnp.stack([0.0, pitch_ref, yaw_ref]))
    error = jnp.concatenate([rotation.T @ delta, orientation_error(rotation, rotation_ref, params.pitch_error)])
    # Reference velocities are zero (a waypoint), so the velocity error is minus the body velocity.
    velocity_error = -jnp.concatenate([sensors.linear_velocity, sensors.angular_velocity])
    integral = carry.integral + 0.5 * (error + carry.prev_error) * params.dt
    wrench = params.kp * error + params.kd * velocity_error + params.ki * integral
    wrench = jnp.clip(wrench, -params.wrench_saturation, params.wrench_saturation)
    return wrench, PidCarry(integral=integral, prev_error=error)


def allocate(params: PidParams, wrench: Array) -> Array:
    """Thruster manager: thrusts TAM^-1 wrench, clipped per thruster, to propeller commands [rad/s]."""
    thrusts = jnp.clip(params.tam_inverse @ wrench, -params.max_thrust, params.max_thrust)
    return actuators.command_for_thrust(params.rotor_constant, thrusts)


def _init_carry(params: PidParams, obs: Observation) -> PidCarry:
    zeros = jnp.zeros(6, jnp.float32)
    return PidCarry(integral=zeros, prev_error=zeros)


def _act(params: PidParams, carry: PidCarry, obs: Observation, key: Key) -> tuple[Array, PidCarry]:
    del key  # deterministic
    wrench, carry = pid_wrench(params, carry, obs)
    return allocate(params, wrench), carry


PID_POLICY = Policy(init_carry=_init_carry, act=_act)
