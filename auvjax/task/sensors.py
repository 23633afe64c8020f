"""The two measurements of the true state: the channel sensors and the PID's odometry (docs/study-pid.md).

As in the study's software, where the RL environment and the PID node each added their own noise
to the vehicle's ground-truth odometry:
- the channel sensors (`EnvState.sensors`): position, Euler angles and body velocities, each
  channel with additive noise of its own scale (the observation vector is built from them;
  the study's RL env, `rl_control_uuv/scripts/envRexRov.py` `getState`, noised each entry of
  its state with N(0, s^2), s ~ U[0.05, 0.1] drawn per entry and step);
- the controller's odometry (`EnvState.odometry`, `controller_sensors = "odometry"`), what the
  study's PID read (`uuv_trajectory_control/.../dp_controller_base_rl.py`,
  `_odometry_callback`): every one of the 13 odometry values (world position, the orientation
  quaternion's four raw components, the world-frame linear and angular velocity) gets
  N(0, s^2) with its own s ~ U[sensor_noise_low, sensor_noise_high] drawn for that value at
  every measurement; then, as the UUV Simulator's `Vehicle.update_odometry` does, the
  velocities are turned into the body frame with the rotation matrix of the noisy,
  unnormalised quaternion.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from auvjax.dynamics import kinematics
from auvjax.dynamics.vehicle import VehicleState
from auvjax.materialize import materialize
from auvjax.task import random_numbers
from auvjax.task.observations import Sensors
from auvjax.task.params import EnvParams
from auvjax.task.random_numbers import NUM_SENSORS
from auvjax.types import Array


def noise(uniforms: Array, scale: Array, params: EnvParams) -> Array:
    """Zero-mean noise of the given scale from U[0, 1) draws: U[-s, s] or N(0, s^2)."""
    if params.noise_distribution == "gaussian":
        centred = jnp.sqrt(2.0) * jax.scipy.special.erfinv(jnp.clip(2.0 * uniforms - 1.0, -0.999999, 0.999999))
    else:
        centred = 2.0 * uniforms - 1.0
    return scale * centred


def draw_noise_scales(uniforms: Array, params: EnvParams) -> tuple[Array, Array]:
    sensor = params.sensor_noise_low + (params.sensor_noise_high - params.sensor_noise_low) * uniforms[:NUM_SENSORS]
    action = params.action_noise_low + (params.action_noise_high - params.action_noise_low) * uniforms[NUM_SENSORS:]
    return sensor, action


def measure_channels(vehicle: VehicleState, scale: Array, uniforms: Array, params: EnvParams) -> Sensors:
    """Noisy sensors of the true state: additive noise on each of the 12 channels."""
    added = noise(uniforms, scale, params)
    noisy = [x + added[i] for i, x in enumerate((*vehicle.eta, *vehicle.nu))]
    return Sensors(
        position=jnp.stack(noisy[:3]),
        euler=jnp.stack([kinematics.wrap_angle(x) for x in noisy[3:6]]),
        linear_velocity=jnp.stack(noisy[6:9]),
        angular_velocity=jnp.stack(noisy[9:]),
    )


def measure_odometry(vehicle: VehicleState, uniforms: Array, params: EnvParams) -> Sensors:
    """The study's PID odometry of the true state from (random_numbers.ODOMETRY_DRAWS,) uniforms.

    `dp_controller_base_rl.py` `_odometry_callback`: x + N(0, s^2) with s = random.uniform(.1, .05)
    drawn anew for each of the 13 values (world position, the quaternion's raw x, y, z, w, the
    world-frame twist) at each message; `vehicle.py` `update_odometry` then rotates the twist into
    the body frame with the matrix of that quaternion as it is (`q_to_matrix`, not renormalised).
    """
    n = random_numbers.ODOMETRY_CHANNELS
    scale = params.sensor_noise_low + (params.sensor_noise_high - params.sensor_noise_low) * uniforms[:n]
    gaussian = jnp.sqrt(2.0) * jax.scipy.special.erfinv(jnp.clip(2.0 * uniforms[n:] - 1.0, -0.999999, 0.999999))
    values = kinematics.components(scale * gaussian)
    # Written over components (kinematics.matvec), as the dynamics are: elementwise under vmap, so
    # a batch of any size computes the same numbers (a reset of a few gathered envs included).
    rotation = kinematics.rotation_rows(vehicle.eta[3:])
    twist = kinematics.add((*kinematics.matvec(rotation, vehicle.nu[:3]), *kinematics.matvec(rotation, vehicle.nu[3:])),
                           values[7:])
    quaternion = jnp.stack(kinematics.add(kinematics.components(kinematics.quaternion_from_euler(
        jnp.stack(vehicle.eta[3:]))), values[3:7]))
    measured = kinematics.quaternion_matrix(quaternion)
    # Computed once into memory: fused into each consumer XLA may contract the products differently.
    twist, measured_rows = materialize((jnp.stack(twist), measured))
    twist = kinematics.components(twist)
    measured_t = kinematics.transpose(tuple(kinematics.components(row) for row in measured_rows))
    return Sensors(
        position=jnp.stack(kinematics.add(vehicle.eta[:3], values[:3])),
        euler=kinematics.euler_from_quaternion(quaternion),
        linear_velocity=jnp.stack(kinematics.matvec(measured_t, twist[:3])),
        angular_velocity=jnp.stack(kinematics.matvec(measured_t, twist[3:])),
        quaternion=quaternion,
    )


def odometry(vehicle: VehicleState, uniforms: Array, own_draws: int, params: EnvParams) -> Sensors | None:
    """The controller's odometry from the draws past `own_draws` (None unless controller_sensors is odometry)."""
    if params.controller_sensors != "odometry":
        return None
    if uniforms.shape[-1] != own_draws + random_numbers.ODOMETRY_DRAWS:
        raise ValueError(f"controller_sensors 'odometry' needs {own_draws} + {random_numbers.ODOMETRY_DRAWS} uniforms "
                         f"(random_numbers.odometry_draws), got {uniforms.shape[-1]}")
    return measure_odometry(vehicle, uniforms[own_draws:], params)


