"""The waypoint task of the study as pure functions (task-spec §2-§4).

Action at the env boundary: six propeller angular-velocity commands [rad/s], one per
thruster (the SAC's tanh output times `max_command_rad_s`, see `scale_action`; the PID's
thruster-manager output; any policy's). The env clips each to the thrusters' limit
(`VehicleParams.max_propeller_command`, about 240.85 rad/s: the thruster manager's 1540 N),
whoever sends it; actuator noise is added to the clipped commands, then each propeller follows
its command through the 0.05 s lag. `step` never resets: `auvjax.autoreset` does, and
`auvjax.draws` says which random numbers a step and a reset draw.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
from flax import struct

from auvjax import draws, observations, randomization, rewards
from auvjax.config import RANDOMIZE_FIELDS, EnvConfig
from auvjax.draws import NUM_ACTIONS, NUM_SENSORS
from auvjax.dynamics import hydrodynamics, kinematics
from auvjax.dynamics.vehicle import VehicleParams, VehicleState, rexrov2_params, step_vehicle
from auvjax.observations import Observation, Sensors
from auvjax.types import Array, Key

__all__ = ["NUM_ACTIONS", "NUM_SENSORS", "EnvParams", "EnvState", "Observation", "Sensors", "StepInfo",
           "StepResult", "check_termination", "make_env_params", "observe", "reset", "reset_from_uniforms",
           "scale_action", "step", "step_from_uniforms"]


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
    sensors: Sensors  # measurements of the current state
    step: Array  # () int32, steps taken in this episode
    vehicle_params: VehicleParams | None = None  # this episode's vehicle (domain randomisation), else None: nominal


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


def scale_action(action: Array, max_command_rad_s: Array) -> Array:
    """Propeller-speed commands [rad/s] of a normalised action in [-1, 1] (the SAC's tanh output)."""
    return action * max_command_rad_s


def make_env_params(config: EnvConfig, vehicle: VehicleParams | None = None) -> EnvParams:
    """EnvParams of a config; `vehicle` defaults to the RexROV 2 preset."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    half = 20.0 if config.task == "simple" else 50.0
    return EnvParams(
        vehicle=rexrov2_params() if vehicle is None else vehicle,
        start_position=f32([0.0, 0.0, -20.0]),
        waypoint_low=f32([-half, -half, -60.0]),
        waypoint_high=f32([half, half, -1.0]),
        z_min=f32(-60.0),
        z_max=f32(-1.0),
        xy_limit=f32(30.0 if config.task == "simple" else math.inf),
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
    """Piecewise current (task-spec §2): speed U[0, max], both angles U[-max, max]."""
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


def observe(state: EnvState, params: EnvParams) -> Observation:
    """The observation of a state: its sensors, waypoint and previous command, and their vector."""
    vector = observations.observation_vector(
        params.observation, state.sensors, state.waypoint, state.prev_command / params.max_command_rad_s
    )
    return Observation(vector=vector, sensors=state.sensors, waypoint=state.waypoint, prev_command=state.prev_command)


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


def reset_from_uniforms(uniforms: Array, params: EnvParams) -> tuple[Observation, EnvState]:
    """`reset` with its random numbers given: (draws.RESET_DRAWS,) uniforms in [0, 1)."""
    drawn = draws.split_reset_draws(uniforms)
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
    )
    return observe(state, params), state


def reset(key: Key, params: EnvParams) -> tuple[Observation, EnvState]:
    """Start an episode: waypoint uniform in the task box, start yaw uniform, fresh noise and current."""
    return reset_from_uniforms(draws.uniform(key, draws.RESET_DRAWS), params)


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


def step_from_uniforms(uniforms: Array, state: EnvState, action: Array, params: EnvParams) -> StepResult:
    """`step` with its random numbers given: (draws.STEP_DRAWS,) uniforms in [0, 1)."""
    if action.shape != (NUM_ACTIONS,):
        raise ValueError(f"action must have shape ({NUM_ACTIONS},) per env [rad/s], got {action.shape}")
    drawn = draws.split_step_draws(uniforms)
    is_invalid = ~jnp.all(jnp.isfinite(action))
    limit = params.vehicle.max_propeller_command
    command = jnp.clip(jnp.where(is_invalid, 0.0, action).astype(jnp.float32), -limit, limit)

    applied = command + _noise(drawn.action, state.action_noise_scale * params.max_command_rad_s, params)
    current_world = hydrodynamics.current_vector(state.current[0], state.current[1], state.current[2])
    vehicle_params = params.vehicle if state.vehicle_params is None else state.vehicle_params
    vehicle = step_vehicle(vehicle_params, state.vehicle, applied, current_world,
                           params.control_dt, params.substeps, params.integrator)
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
    )
    info = StepInfo(is_success=is_success, is_collision=is_collision, is_diverged=is_diverged,
                    is_invalid_action=is_invalid, command=command, applied_command=applied)
    return StepResult(obs=observe(next_state, params), state=next_state, reward=reward, terminated=terminated,
                      truncated=truncated, info=info)


def step(key: Key, state: EnvState, action: Array, params: EnvParams) -> StepResult:
    """One control step; never resets.

    `action` (6,) propeller-speed commands [rad/s], clipped to the thrusters' limit. A non-finite
    command is replaced by zero and ends the episode (terminated, info.is_invalid_action, reward -550).
    """
    return step_from_uniforms(draws.uniform(key, draws.STEP_DRAWS), state, action, params)
