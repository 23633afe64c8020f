"""The waypoint task of the study as pure functions (docs/task.md §2-§4).

Action at the env boundary: six propeller angular-velocity commands [rad/s], one per
thruster (the SAC's tanh output times `max_command_rad_s`, see `scale_action`; the PID's
thruster-manager output; any policy's). The env clips each to the thrusters' limit
(`VehicleParams.max_propeller_command`, about 240.85 rad/s: the thruster manager's 1540 N),
whoever sends it; actuator noise is added to the clipped commands, then each propeller follows
its command through the 0.05 s lag. `step` never resets: `auvjax.autoreset` does, and
`auvjax.draws` says which random numbers a step and a reset draw.

Two measurements of the true state, as in the study's software, where the RL environment and
the PID node each added their own noise to the vehicle's ground-truth odometry:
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
  unnormalised quaternion. `Observation.sensors` (what the PID reads) is the odometry then,
  else the channel sensors.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from auvjax import draws, observations, randomization, rewards
from auvjax.config import RANDOMIZE_FIELDS, EnvConfig
from auvjax.draws import NUM_ACTIONS, NUM_SENSORS
from auvjax.dynamics import hydrodynamics, kinematics
from auvjax.dynamics.vehicle import VehicleParams, VehicleState, rexrov2_params, step_vehicle
from auvjax.fusion import materialize
from auvjax.observations import Observation, Sensors
from auvjax.types import Array, Key

__all__ = ["NUM_ACTIONS", "NUM_SENSORS", "PUBLISHED_BOX", "EnvParams", "EnvState", "Observation", "Sensors",
           "StepInfo", "StepResult", "check_termination", "controller_sensors", "make_env_params", "observe", "reset",
           "reset_from_uniforms", "scale_action", "step", "step_from_uniforms", "step_ticked"]


@struct.dataclass
class EnvParams:
    """Task parameters: traced numbers plus the static (shape- or branch-changing) choices."""

    vehicle: VehicleParams
    start_position: Array  # (3,) world ENU [m]
    waypoint_low: Array  # (3,) lower corner of the waypoint box [m]
    waypoint_high: Array  # (3,) upper corner [m]
    z_min: Array  # () collision below this depth [m]
    z_max: Array  # () collision above this [m]
    xy_limit: Array  # () collision if |x| or |y| exceeds this (inf on the hard task) [m]
    success_radius: Array  # () [m]
    sensor_noise_low: Array  # () [channel unit]
    sensor_noise_high: Array
    action_noise_low: Array  # () fraction of max_command_rad_s
    action_noise_high: Array
    current_speed_max: Array  # () [m/s]
    current_angle_max: Array  # () [rad]
    gm_speed_mu: Array  # () Gauss-Markov decay [1/s]
    gm_speed_noise: Array  # () per control step [m/s]
    gm_angle_mu: Array
    gm_angle_noise: Array  # () per control step [rad]
    max_command_rad_s: Array  # () action scale [rad/s]
    max_speed: Array  # () divergence guard [m/s]
    potential_scale: Array  # () c of the potential reward's Phi = -c d [reward per m]
    shaping_gamma: Array  # () gamma of the potential reward's shaping (the learner's discount)
    energy_weight: Array  # () potential reward's cost per unit of ||u|| [reward per rad/s]
    failure_penalty: Array  # () potential reward's cost of a collision, divergence or invalid action
    boundary_scale: Array  # () k of the potential reward's depth potential -k max(0, m - h) [reward per m]
    boundary_margin: Array  # () m of the depth potential [m]
    vehicle_ranges: Array  # (7,) relative ranges of the domain randomisation (auvjax.randomization.GROUPS)
    edge_waypoint_fraction: Array  # () share of resets with the waypoint's z within success_radius of the box's top
    # or bottom (a training distribution, TrainConfig.edge_waypoint_fraction; 0: uniform in the box, the task's)
    observation: str = struct.field(pytree_node=False)
    reward: str = struct.field(pytree_node=False)
    control_dt: float = struct.field(pytree_node=False)
    substeps: int = struct.field(pytree_node=False)
    integrator: str = struct.field(pytree_node=False)
    max_steps: int = struct.field(pytree_node=False)
    noise_distribution: str = struct.field(pytree_node=False)
    noise_period: int = struct.field(pytree_node=False)
    current_model: str = struct.field(pytree_node=False)
    current_period: int = struct.field(pytree_node=False)
    randomize_vehicle: bool = struct.field(pytree_node=False)  # any range > 0: every episode draws its vehicle
    controller_sensors: str = struct.field(pytree_node=False, default="channels")  # "odometry" | "channels"
    waypoint_box: str = struct.field(pytree_node=False, default="uniform")  # "uniform" | "published" (integers)

    @property
    def obs_dim(self) -> int:
        return observations.observation_size(self.observation)


@struct.dataclass
class EnvState:
    """Everything that evolves during an episode."""

    vehicle: VehicleState
    waypoint: Array  # (3,) world ENU [m]
    start_position: Array  # (3,) [m]
    distance: Array  # () true distance to the waypoint after the last step [m]
    prev_command: Array  # (6,) last commanded propeller speeds, before noise [rad/s]
    current: Array  # (3,) speed [m/s], horizontal and vertical angle [rad] of the current in the next step
    sensor_noise_scale: Array  # (12,) for the next step's measurement
    action_noise_scale: Array  # (6,) fraction of max_command_rad_s, for the next step's command
    sensors: Sensors  # channel measurements of the current state (the observation vector's source)
    step: Array  # () int32, steps taken in this episode
    vehicle_params: VehicleParams | None = None  # this episode's vehicle (domain randomisation), else None: nominal
    odometry: Sensors | None = None  # the controller's odometry of the current state; None: it reads `sensors`


@struct.dataclass
class StepInfo:
    """Why an episode ended, and what was applied."""

    is_success: Array  # () bool
    is_collision: Array  # () bool: left the depth (or x/y) envelope
    is_diverged: Array  # () bool: non-finite state or body speed above max_speed
    is_invalid_action: Array  # () bool: a non-finite command (treated as zero, episode ends)
    command: Array  # (6,) the command as the thrusters took it: clipped to their limit, zero if invalid [rad/s]
    applied_command: Array  # (6,) that command after actuator noise [rad/s]

    @property
    def is_failed(self) -> Array:
        """() bool: the outcome "diverged" of every report: a diverged state or an invalid action."""
        return self.is_diverged | self.is_invalid_action


@struct.dataclass
class StepResult:
    """What `step` returns."""

    obs: Observation  # observation after the step
    state: EnvState  # state after the step (never reset here)
    reward: Array  # ()
    terminated: Array  # () bool: success, collision, divergence or invalid action (no bootstrap)
    truncated: Array  # () bool: time limit, and not terminated (bootstrap through it)
    info: StepInfo


# The published code's waypoint box (rl_control_uuv/scripts/multiStageRespawn.py, getPosition):
# integer coordinates, x = randint(-20, 20), y = randint(-20, -5) or randint(5, 20) (alternating
# between goals; here each band with probability 1/2), z = randint(-40, -10) [m]. The thesis text's
# box, x, y in [-20, 20] and z in [-60, -1] uniformly, is the task; this one is a variant.
PUBLISHED_BOX = ([-20.0, -20.0, -40.0], [20.0, 20.0, -10.0])


def scale_action(action: Array, max_command_rad_s: Array) -> Array:
    """Propeller-speed commands [rad/s] of a normalised action in [-1, 1] (the SAC's tanh output)."""
    return action * max_command_rad_s


def make_env_params(config: EnvConfig, vehicle: VehicleParams | None = None) -> EnvParams:
    """EnvParams of a config; `vehicle` defaults to the RexROV 2 preset."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    half = 50.0 if config.task == "hard" else 20.0
    low, high = ([-half, -half, -60.0], [half, half, -1.0]) if config.task != "published_box" else PUBLISHED_BOX
    return EnvParams(
        vehicle=rexrov2_params() if vehicle is None else vehicle,
        start_position=f32([0.0, 0.0, -20.0]),
        waypoint_low=f32(low),
        waypoint_high=f32(high),
        z_min=f32(-60.0),
        z_max=f32(-1.0),
        xy_limit=f32(math.inf if config.task == "hard" else 30.0),
        success_radius=f32(config.success_radius),
        sensor_noise_low=f32(config.sensor_noise_low),
        sensor_noise_high=f32(config.sensor_noise_high),
        action_noise_low=f32(config.action_noise_low),
        action_noise_high=f32(config.action_noise_high),
        current_speed_max=f32(config.current_speed_max if config.current_model != "none" else 0.0),
        current_angle_max=f32(config.current_angle_max),
        gm_speed_mu=f32(config.gm_speed_mu),
        gm_speed_noise=f32(config.gm_speed_noise),
        gm_angle_mu=f32(config.gm_angle_mu),
        gm_angle_noise=f32(config.gm_angle_noise),
        max_command_rad_s=f32(config.max_command_rad_s),
        max_speed=f32(config.max_speed),
        potential_scale=f32(config.potential_scale),
        shaping_gamma=f32(config.shaping_gamma),
        energy_weight=f32(config.energy_weight),
        failure_penalty=f32(config.failure_penalty),
        boundary_scale=f32(config.boundary_scale),
        boundary_margin=f32(config.boundary_margin),
        vehicle_ranges=f32([getattr(config, name) for name in RANDOMIZE_FIELDS]),
        edge_waypoint_fraction=f32(0.0),
        observation=config.observation,
        reward=config.reward,
        control_dt=float(config.control_dt),
        substeps=int(config.substeps),
        integrator=config.integrator,
        max_steps=int(config.max_steps),
        noise_distribution=config.noise_distribution,
        noise_period=int(config.noise_period),
        current_model=config.current_model,
        current_period=int(config.current_period),
        randomize_vehicle=any(getattr(config, name) > 0 for name in RANDOMIZE_FIELDS),
        controller_sensors=config.controller_sensors,
        waypoint_box="published" if config.task == "published_box" else "uniform",
    )


def _noise(uniforms: Array, scale: Array, params: EnvParams) -> Array:
    """Zero-mean noise of the given scale from U[0, 1) draws: U[-s, s] or N(0, s^2)."""
    if params.noise_distribution == "gaussian":
        centred = jnp.sqrt(2.0) * jax.scipy.special.erfinv(jnp.clip(2.0 * uniforms - 1.0, -0.999999, 0.999999))
    else:
        centred = 2.0 * uniforms - 1.0
    return scale * centred


def _draw_noise_scales(uniforms: Array, params: EnvParams) -> tuple[Array, Array]:
    sensor = params.sensor_noise_low + (params.sensor_noise_high - params.sensor_noise_low) * uniforms[:NUM_SENSORS]
    action = params.action_noise_low + (params.action_noise_high - params.action_noise_low) * uniforms[NUM_SENSORS:]
    return sensor, action


def _draw_current(uniforms: Array, params: EnvParams) -> Array:
    """Piecewise current (docs/task.md §2): speed U[0, max], both angles U[-max, max]."""
    angles = params.current_angle_max * (2.0 * uniforms[1:] - 1.0)
    return jnp.concatenate([params.current_speed_max * uniforms[:1], angles])


def _gauss_markov_current(current: Array, uniforms: Array, params: EnvParams) -> Array:
    """One UUV Simulator Gauss-Markov update x <- (1 - dt mu) x + A (U - 0.5), clamped (GaussMarkovProcess.cc)."""
    mu = jnp.stack([params.gm_speed_mu, params.gm_angle_mu, params.gm_angle_mu])
    amplitude = jnp.stack([params.gm_speed_noise, params.gm_angle_noise, params.gm_angle_noise])
    low = jnp.stack([0.0, -params.current_angle_max, -params.current_angle_max])
    high = jnp.stack([params.current_speed_max, params.current_angle_max, params.current_angle_max])
    updated = (1.0 - params.control_dt * mu) * current + amplitude * (uniforms - 0.5)
    return jnp.clip(updated, low, high)


def _measure(vehicle: VehicleState, scale: Array, uniforms: Array, params: EnvParams) -> Sensors:
    """Noisy sensors of the true state: additive noise on each of the 12 channels."""
    noise = _noise(uniforms, scale, params)
    noisy = [x + noise[i] for i, x in enumerate((*vehicle.eta, *vehicle.nu))]
    return Sensors(
        position=jnp.stack(noisy[:3]),
        euler=jnp.stack([kinematics.wrap_angle(x) for x in noisy[3:6]]),
        linear_velocity=jnp.stack(noisy[6:9]),
        angular_velocity=jnp.stack(noisy[9:]),
    )


def _measure_odometry(vehicle: VehicleState, uniforms: Array, params: EnvParams) -> Sensors:
    """The study's PID odometry of the true state from (draws.ODOMETRY_DRAWS,) uniforms.

    `dp_controller_base_rl.py` `_odometry_callback`: x + N(0, s^2) with s = random.uniform(.1, .05)
    drawn anew for each of the 13 values (world position, the quaternion's raw x, y, z, w, the
    world-frame twist) at each message; `vehicle.py` `update_odometry` then rotates the twist into
    the body frame with the matrix of that quaternion as it is (`q_to_matrix`, not renormalised).
    """
    n = draws.ODOMETRY_CHANNELS
    scale = params.sensor_noise_low + (params.sensor_noise_high - params.sensor_noise_low) * uniforms[:n]
    gaussian = jnp.sqrt(2.0) * jax.scipy.special.erfinv(jnp.clip(2.0 * uniforms[n:] - 1.0, -0.999999, 0.999999))
    noise = kinematics.components(scale * gaussian)
    # Written over components (kinematics.matvec), as the dynamics are: elementwise under vmap, so
    # a batch of any size computes the same numbers (a reset of a few gathered envs included).
    rotation = kinematics.rotation_rows(vehicle.eta[3:])
    twist = kinematics.add((*kinematics.matvec(rotation, vehicle.nu[:3]), *kinematics.matvec(rotation, vehicle.nu[3:])),
                           noise[7:])
    quaternion = jnp.stack(kinematics.add(kinematics.components(kinematics.quaternion_from_euler(
        jnp.stack(vehicle.eta[3:]))), noise[3:7]))
    measured = kinematics.quaternion_matrix(quaternion)
    # Computed once into memory: fused into each consumer XLA may contract the products differently.
    twist, measured_rows = materialize((jnp.stack(twist), measured))
    twist = kinematics.components(twist)
    measured_t = kinematics.transpose(tuple(kinematics.components(row) for row in measured_rows))
    return Sensors(
        position=jnp.stack(kinematics.add(vehicle.eta[:3], noise[:3])),
        euler=kinematics.euler_from_quaternion(quaternion),
        linear_velocity=jnp.stack(kinematics.matvec(measured_t, twist[:3])),
        angular_velocity=jnp.stack(kinematics.matvec(measured_t, twist[3:])),
        quaternion=quaternion,
    )


def _odometry(vehicle: VehicleState, uniforms: Array, own_draws: int, params: EnvParams) -> Sensors | None:
    """The controller's odometry from the draws past `own_draws` (None unless controller_sensors is odometry)."""
    if params.controller_sensors != "odometry":
        return None
    if uniforms.shape[-1] != own_draws + draws.ODOMETRY_DRAWS:
        raise ValueError(f"controller_sensors 'odometry' needs {own_draws} + {draws.ODOMETRY_DRAWS} uniforms "
                         f"(draws.odometry_draws), got {uniforms.shape[-1]}")
    return _measure_odometry(vehicle, uniforms[own_draws:], params)


def controller_sensors(state: EnvState) -> Sensors:
    """What a controller reads of a state (`Observation.sensors`): its odometry if measured, else the channels."""
    return state.sensors if state.odometry is None else state.odometry


def observe(state: EnvState, params: EnvParams) -> Observation:
    """The observation of a state: its sensors, waypoint and previous command, and their vector."""
    vector = observations.observation_vector(
        params.observation, state.sensors, state.waypoint, state.prev_command / params.max_command_rad_s
    )
    return Observation(vector=vector, sensors=controller_sensors(state), waypoint=state.waypoint,
                       prev_command=state.prev_command)


def _edge_weighted(u: Array, params: EnvParams) -> Array:
    """The waypoint's z as a fraction of the box's height, from its uniform draw u in [0, 1).

    A share p = edge_waypoint_fraction of the draws lands within success_radius of the bottom
    (u < p/2) or the top (u >= 1 - p/2), uniformly there; the rest spreads uniformly over the
    whole height. u itself (bit for bit) when p = 0.
    """
    half = params.edge_waypoint_fraction / 2.0
    band = params.success_radius / (params.waypoint_high[2] - params.waypoint_low[2])
    safe_half = jnp.maximum(half, 1e-12)
    bottom = u / safe_half * band
    top = 1.0 - (1.0 - u) / safe_half * band
    middle = (u - half) / (1.0 - params.edge_waypoint_fraction)
    return jnp.where(u < half, bottom, jnp.where(u >= 1.0 - half, top, middle))


def _published_waypoint(u: Array) -> Array:
    """A waypoint (3,) [m] of PUBLISHED_BOX from three uniforms: x in -20..20, y in -20..-5 or 5..20, z in -40..-10."""
    x = jnp.floor(u[0] * 41.0) - 20.0
    k = jnp.floor(u[1] * 32.0)  # 16 values in each band
    y = jnp.where(k < 16.0, k - 20.0, k - 11.0)
    z = jnp.floor(u[2] * 31.0) - 40.0
    return jnp.stack([x, y, z])


def reset_from_uniforms(uniforms: Array, params: EnvParams) -> tuple[Observation, EnvState]:
    """`reset` with its random numbers given: (draws.RESET_DRAWS,) uniforms in [0, 1), plus the odometry's."""
    drawn = draws.split_reset_draws(uniforms[:draws.RESET_DRAWS])
    if params.waypoint_box == "published":
        waypoint = _published_waypoint(drawn.waypoint)
    else:
        unit = drawn.waypoint.at[2].set(_edge_weighted(drawn.waypoint[2], params))
        waypoint = params.waypoint_low + (params.waypoint_high - params.waypoint_low) * unit
    yaw = kinematics.wrap_angle(2.0 * jnp.pi * drawn.yaw[0])
    sensor_scale, action_scale = _draw_noise_scales(drawn.noise_scales, params)
    current = _draw_current(drawn.current, params)
    zero = jnp.zeros((), jnp.float32)
    start = params.start_position
    vehicle = VehicleState(eta=(start[0], start[1], start[2], zero, zero, yaw), nu=(zero,) * 6,
                           propeller_speed=(zero,) * 6)
    state = EnvState(
        vehicle=vehicle,
        waypoint=waypoint,
        start_position=params.start_position,
        distance=jnp.linalg.norm(waypoint - params.start_position),
        prev_command=jnp.zeros(NUM_ACTIONS, jnp.float32),
        current=current,
        sensor_noise_scale=sensor_scale,
        action_noise_scale=action_scale,
        sensors=_measure(vehicle, sensor_scale, drawn.sensor, params),
        step=jnp.zeros((), jnp.int32),
        vehicle_params=(randomization.perturbed_vehicle(params.vehicle, randomization.draw_factors(
            drawn.waypoint[:2], params.vehicle_ranges)) if params.randomize_vehicle else None),
        odometry=_odometry(vehicle, uniforms, draws.RESET_DRAWS, params),
    )
    return observe(state, params), state


def reset(key: Key, params: EnvParams) -> tuple[Observation, EnvState]:
    """Start an episode: waypoint uniform in the task box, start yaw uniform, fresh noise and current."""
    uniforms = draws.odometry_draws(key, draws.uniform(key, draws.RESET_DRAWS), params.controller_sensors == "odometry")
    return reset_from_uniforms(uniforms, params)


def check_termination(eta: Array | kinematics.Vec, nu: Array | kinematics.Vec, distance: Array,
                      params: EnvParams) -> tuple[Array, Array, Array]:
    """(is_success, is_collision, is_diverged) of a true state; eta, nu: (6,) arrays or 6 components."""
    is_success = distance < params.success_radius
    out_of_depth = (eta[2] < params.z_min) | (eta[2] > params.z_max)
    out_of_box = (jnp.abs(eta[0]) > params.xy_limit) | (jnp.abs(eta[1]) > params.xy_limit)
    is_finite = functools.reduce(jnp.logical_and, [jnp.isfinite(x) for x in (*eta, *nu)])
    speed_squared = nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2
    is_diverged = ~is_finite | (speed_squared > params.max_speed**2)
    return is_success & ~is_diverged, (out_of_depth | out_of_box) & ~is_diverged, is_diverged


def _check_action(action: Array) -> None:
    if action.shape != (NUM_ACTIONS,):
        raise ValueError(f"action must have shape ({NUM_ACTIONS},) per env [rad/s], got {action.shape}")


def _actuate(state: EnvState, action: Array, action_uniforms: Array, params: EnvParams) -> tuple[Array, Array, Array]:
    """(is_invalid, command, applied): the command clipped to the thrusters' limit (zero if not finite), plus noise."""
    is_invalid = ~jnp.all(jnp.isfinite(action))
    limit = params.vehicle.max_propeller_command
    command = jnp.clip(jnp.where(is_invalid, 0.0, action).astype(jnp.float32), -limit, limit)
    applied = command + _noise(action_uniforms, state.action_noise_scale * params.max_command_rad_s, params)
    return is_invalid, command, applied


def _integrate(state: EnvState, vehicle: VehicleState, applied: Array, dt: float, params: EnvParams) -> VehicleState:
    """The hull and propellers `dt` [s] on from `vehicle` under the applied commands, in this step's current."""
    current_world = hydrodynamics.current_vector(state.current[0], state.current[1], state.current[2])
    vehicle_params = params.vehicle if state.vehicle_params is None else state.vehicle_params
    return step_vehicle(vehicle_params, vehicle, applied, current_world, dt, params.substeps, params.integrator)


def _finish_step(uniforms: Array, state: EnvState, vehicle: VehicleState, command: Array, applied: Array,
                 is_invalid: Array, params: EnvParams) -> StepResult:
    """The step's outcome once the vehicle has moved: termination, reward, redraws, measurements."""
    drawn = draws.split_step_draws(uniforms[:draws.STEP_DRAWS])
    eta, nu = vehicle.eta, vehicle.nu
    distance = jnp.sqrt(sum((state.waypoint[i] - eta[i]) ** 2 for i in range(3)))
    is_success, is_collision, is_diverged = check_termination(eta, nu, distance, params)
    step = state.step + 1
    # Redraws for the steps from `step` on (the measurement below still uses the old scales).
    is_new_noise_period = step % params.noise_period == 0
    new_sensor_scale, new_action_scale = _draw_noise_scales(drawn.noise_scales, params)
    sensor_scale = jnp.where(is_new_noise_period, new_sensor_scale, state.sensor_noise_scale)
    action_scale = jnp.where(is_new_noise_period, new_action_scale, state.action_noise_scale)
    if params.current_model == "gauss_markov":
        current = _gauss_markov_current(state.current, drawn.current, params)
    else:
        current = jnp.where(step % params.current_period == 0, _draw_current(drawn.current, params), state.current)
    terminated = is_success | is_collision | is_diverged | is_invalid
    truncated = (step >= params.max_steps) & ~terminated
    reward = rewards.compute_reward(distance, state.distance, jnp.stack(nu[3:]), command, is_success,
                                    is_collision | is_diverged | is_invalid, params,
                                    depth=eta[2], prev_depth=state.vehicle.eta[2])
    next_state = EnvState(
        vehicle=vehicle,
        waypoint=state.waypoint,
        start_position=state.start_position,
        distance=distance,
        prev_command=command,
        current=current,
        sensor_noise_scale=sensor_scale,
        action_noise_scale=action_scale,
        sensors=_measure(vehicle, state.sensor_noise_scale, drawn.sensor, params),
        step=step,
        vehicle_params=state.vehicle_params,
        odometry=_odometry(vehicle, uniforms, draws.STEP_DRAWS, params),
    )
    info = StepInfo(is_success=is_success, is_collision=is_collision, is_diverged=is_diverged,
                    is_invalid_action=is_invalid, command=command, applied_command=applied)
    return StepResult(obs=observe(next_state, params), state=next_state, reward=reward, terminated=terminated,
                      truncated=truncated, info=info)


def step_from_uniforms(uniforms: Array, state: EnvState, action: Array, params: EnvParams) -> StepResult:
    """`step` with its random numbers given: (draws.STEP_DRAWS,) uniforms in [0, 1), plus the odometry's."""
    _check_action(action)
    is_invalid, command, applied = _actuate(state, action, draws.split_step_draws(uniforms[:draws.STEP_DRAWS]).action,
                                            params)
    vehicle = _integrate(state, state.vehicle, applied, params.control_dt, params)
    return _finish_step(uniforms, state, vehicle, command, applied, is_invalid, params)


def step_ticked(key: Key, state: EnvState, obs: Observation, act: Callable[[Any, Observation, int], tuple[Array, Any]],
                carry: Any, ticks: int, params: EnvParams) -> tuple[StepResult, Any, Array]:
    """One control step in which a controller acts `ticks` times, each on a fresh measurement.

    The study's PID ran in its pose callback at 20 Hz while its env stepped at 10 Hz: tick 0 acts
    on `obs` (the step's start), tick i > 0 on the sensors measured after i / ticks of the step
    (its odometry, or its channels, with their own draws; the observation vector is not rebuilt
    mid-step). Each command holds for control_dt / ticks with its own actuator noise. `act(carry,
    observation, tick) -> (command, carry)`. Termination, reward (on the last command), redraws
    and the step's end measurement are those of `step`, with the same draws. Returns the step's
    result, the controller's carry and the ticks' commands (ticks, 6) as the thrusters took them.
    """
    is_odometry = params.controller_sensors == "odometry"
    uniforms = draws.odometry_draws(key, draws.uniform(key, draws.STEP_DRAWS), is_odometry)
    vehicle, any_invalid = state.vehicle, jnp.asarray(False)
    commands: list[Array] = []
    for tick in range(ticks):
        if tick == 0:
            sensors, action_uniforms = obs.sensors, draws.split_step_draws(uniforms[:draws.STEP_DRAWS]).action
        else:
            tick_uniforms = draws.uniform(key, draws.TICK_DRAWS, draws.TICK_START + (tick - 1) * draws.TICK_DRAWS)
            action_uniforms, sensor_uniforms = tick_uniforms[:NUM_ACTIONS], tick_uniforms[NUM_ACTIONS:]
            sensors = (_measure_odometry(vehicle, sensor_uniforms, params) if is_odometry
                       else _measure(vehicle, state.sensor_noise_scale, sensor_uniforms[:NUM_SENSORS], params))
        action, carry = act(carry, dataclasses.replace(obs, sensors=sensors), tick)
        _check_action(action)
        is_invalid, command, applied = _actuate(state, action, action_uniforms, params)
        vehicle = _integrate(state, vehicle, applied, params.control_dt / ticks, params)
        any_invalid, commands = any_invalid | is_invalid, [*commands, command]
    result = _finish_step(uniforms, state, vehicle, command, applied, any_invalid, params)
    return result, carry, jnp.stack(commands)


def step(key: Key, state: EnvState, action: Array, params: EnvParams) -> StepResult:
    """One control step; never resets.

    `action` (6,) propeller-speed commands [rad/s], clipped to the thrusters' limit. A non-finite
    command is replaced by zero and ends the episode (terminated, info.is_invalid_action, reward -550).
    """
    uniforms = draws.odometry_draws(key, draws.uniform(key, draws.STEP_DRAWS), params.controller_sensors == "odometry")
    return step_from_uniforms(uniforms, state, action, params)
