"""The waypoint task of the study as pure functions (task-spec §2-§4).

Action at the env boundary: six propeller angular-velocity commands [rad/s], one per
thruster (the SAC's tanh output times `max_command_rad_s`; the PID's thruster-manager output).
Actuator noise is added to them, then each propeller follows its command through the 0.05 s lag.

All random numbers of one step are drawn by one `jax.random.uniform` call (cheap under vmap);
`uniform` computes that call's exact numbers with an unrolled Threefry (jax's CPU lowering runs
the rounds as a loop over memory, ~4x slower under vmap). Noise scales and currents are redrawn every
`noise_period` / `current_period` steps of the episode. Those redraws are made at the end of a
step, for the steps that follow; so when the episode ends at that step they are unused, and
`step_autoreset` gives the same uniforms to the fresh episode as its initial noise scales and
current. Every number any one episode uses is then still a distinct draw, at 55 uniforms
per auto-reset step instead of 76.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import jax
import jax.numpy as jnp
from flax import struct

from auvjax import observations, rewards
from auvjax.config import EnvConfig
from auvjax.dynamics import hydrodynamics, kinematics
from auvjax.dynamics.vehicle import VehicleParams, VehicleState, rexrov2_params, step_vehicle
from auvjax.types import Array, Key

NUM_SENSORS = 12  # position (3), Euler angles (3), body linear (3) and angular (3) velocity
NUM_ACTIONS = 6
# Layout of the uniforms drawn per step / per reset:
#   step:  [sensor noise 12 | action noise 6 | noise scales 18 | current 3]
#   reset:                                   [noise scales 18 | current 3 | waypoint 3 | yaw 1 | sensor noise 12]
# An auto-reset step draws _STEP_DRAWS + _RESET_OWN_DRAWS and the reset reads the tail from
# _STEP_FRESH_START: the redraws for the following steps double as the fresh episode's first draws.
_REDRAWS = NUM_SENSORS + NUM_ACTIONS + 3  # noise scales and current
_STEP_DRAWS = NUM_SENSORS + NUM_ACTIONS + _REDRAWS
_RESET_DRAWS = _REDRAWS + 3 + 1 + NUM_SENSORS
_STEP_FRESH_START = NUM_SENSORS + NUM_ACTIONS
_RESET_OWN_DRAWS = _RESET_DRAWS - _REDRAWS


_THREEFRY_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _rotate_left(x: Array, bits: int) -> Array:
    return (x << np.uint32(bits)) | (x >> np.uint32(32 - bits))


def uniform(key: Key, n: int, start: int = 0) -> Array:
    """`jax.random.uniform(key, (start + n,))[start:]`, bit for bit, with the Threefry-2x32 rounds unrolled.

    jax lowers Threefry on CPU as a rolled loop whose (batch, n) state round-trips memory every
    round; unrolled, XLA fuses the 20 rounds and the float conversion into one loop. `start`
    computes only the tail of a longer draw (each output is its own counter). Keys of
    another PRNG implementation, or jax_threefry_partitionable off, use jax.random.uniform.
    """
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    impl = str(jax.random.key_impl(key)) if typed else jax.config.jax_default_prng_impl
    if "threefry2x32" not in impl or not jax.config.jax_threefry_partitionable:
        return jax.random.uniform(key, (start + n,))[start:]
    data = jax.random.key_data(key) if typed else key
    k1, k2 = data[0], data[1]
    ks = (k1, k2, k1 ^ k2 ^ np.uint32(0x1BD11BDA))
    # Counter i of a flat (m,) draw is the 64-bit pair (0, i) (jax's partitionable layout).
    x0 = jnp.zeros((n,), jnp.uint32) + ks[0]
    x1 = jnp.arange(start, start + n, dtype=jnp.uint32) + ks[1]
    for block in range(5):
        for rotation in _THREEFRY_ROTATIONS[block % 2]:
            x0 = x0 + x1
            x1 = _rotate_left(x1, rotation) ^ x0
        x0 = x0 + ks[(block + 1) % 3]
        x1 = x1 + ks[(block + 2) % 3] + np.uint32(block + 1)
    mantissa = ((x0 ^ x1) >> np.uint32(9)) | np.uint32(0x3F800000)  # 23 random bits in [1, 2)
    # Many outputs read the draws: computed once, not inside each output's fused loop.
    return kinematics.materialize((jax.lax.bitcast_convert_type(mantissa, jnp.float32) - 1.0,))[0]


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
    observation: str = struct.field(pytree_node=False, default="full")
    reward: str = struct.field(pytree_node=False, default="v2")
    control_dt: float = struct.field(pytree_node=False, default=0.1)
    substeps: int = struct.field(pytree_node=False, default=1)
    integrator: str = struct.field(pytree_node=False, default="rk4")
    max_steps: int = struct.field(pytree_node=False, default=1000)
    noise_distribution: str = struct.field(pytree_node=False, default="uniform")
    noise_period: int = struct.field(pytree_node=False, default=100)
    current_model: str = struct.field(pytree_node=False, default="piecewise")
    current_period: int = struct.field(pytree_node=False, default=100)

    @property
    def obs_dim(self) -> int:
        return observations.observation_size(self.observation)


@struct.dataclass
class Sensors:
    """Noisy measurements, the only view of the vehicle a controller gets."""

    position: Array  # (3,) world ENU [m]
    euler: Array  # (3,) roll, pitch, yaw [rad]
    linear_velocity: Array  # (3,) body FLU [m/s]
    angular_velocity: Array  # (3,) body FLU [rad/s]


@struct.dataclass
class Observation:
    """What a policy sees: the observation vector of the chosen variant and its sources."""

    vector: Array  # (obs_dim,) the variant of task-spec §4
    sensors: Sensors
    waypoint: Array  # (3,) world ENU [m]
    prev_command: Array  # (6,) previous command [rad/s]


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


@struct.dataclass
class StepInfo:
    """Why an episode ended, and what was applied."""

    is_success: Array  # () bool
    is_collision: Array  # () bool: left the depth (or x/y) envelope
    is_diverged: Array  # () bool: non-finite state or body speed above max_speed
    is_invalid_action: Array  # () bool: a non-finite command (treated as zero, episode ends)
    applied_command: Array  # (6,) command after actuator noise [rad/s]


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


def _observe(state: EnvState, params: EnvParams) -> Observation:
    vector = observations.observation_vector(
        params.observation, state.sensors, state.waypoint, state.prev_command / params.max_command_rad_s
    )
    return Observation(vector=vector, sensors=state.sensors, waypoint=state.waypoint, prev_command=state.prev_command)


def reset_from_uniforms(uniforms: Array, params: EnvParams) -> tuple[Observation, EnvState]:
    """`reset` with its random numbers given: (_RESET_DRAWS,) uniforms in [0, 1)."""
    draws_scales, draws_current, draws_waypoint, draws_yaw, draws_sensor = jnp.split(
        uniforms, np.cumsum([NUM_SENSORS + NUM_ACTIONS, 3, 3, 1]))
    waypoint = params.waypoint_low + (params.waypoint_high - params.waypoint_low) * draws_waypoint
    yaw = kinematics.wrap_angle(2.0 * jnp.pi * draws_yaw[0])
    sensor_scale, action_scale = _draw_noise_scales(draws_scales, params)
    current = _draw_current(draws_current, params)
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
        sensors=_measure(vehicle, sensor_scale, draws_sensor, params),
        step=jnp.zeros((), jnp.int32),
    )
    return _observe(state, params), state


def reset(key: Key, params: EnvParams) -> tuple[Observation, EnvState]:
    """Start an episode: waypoint uniform in the task box, start yaw uniform, fresh noise and current."""
    return reset_from_uniforms(uniform(key, _RESET_DRAWS), params)


def check_termination(eta, nu, distance: Array, params: EnvParams) -> tuple[Array, Array, Array]:
    """(is_success, is_collision, is_diverged) of a true state; eta, nu: (6,) arrays or 6 components."""
    is_success = distance < params.success_radius
    out_of_depth = (eta[2] < params.z_min) | (eta[2] > params.z_max)
    out_of_box = (jnp.abs(eta[0]) > params.xy_limit) | (jnp.abs(eta[1]) > params.xy_limit)
    is_finite = functools.reduce(jnp.logical_and, [jnp.isfinite(x) for x in (*eta, *nu)])
    speed_squared = nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2
    is_diverged = ~is_finite | (speed_squared > params.max_speed**2)
    return is_success & ~is_diverged, (out_of_depth | out_of_box) & ~is_diverged, is_diverged


def step_from_uniforms(uniforms: Array, state: EnvState, action: Array, params: EnvParams):
    """`step` with its random numbers given: (_STEP_DRAWS,) uniforms in [0, 1)."""
    if action.shape != (NUM_ACTIONS,):
        raise ValueError(f"action must have shape ({NUM_ACTIONS},) per env [rad/s], got {action.shape}")
    n = NUM_SENSORS + NUM_ACTIONS
    draws_sensor, draws_action, draws_scales, draws_current = jnp.split(uniforms, [NUM_SENSORS, n, 2 * n])
    is_invalid = ~jnp.all(jnp.isfinite(action))
    command = jnp.where(is_invalid, 0.0, action).astype(jnp.float32)

    applied = command + _noise(draws_action, state.action_noise_scale * params.max_command_rad_s, params)
    current_world = hydrodynamics.current_vector(state.current[0], state.current[1], state.current[2])
    vehicle = step_vehicle(params.vehicle, state.vehicle, applied, current_world,
                           params.control_dt, params.substeps, params.integrator)
    eta, nu = vehicle.eta, vehicle.nu
    distance = jnp.sqrt(sum((state.waypoint[i] - eta[i]) ** 2 for i in range(3)))
    is_success, is_collision, is_diverged = check_termination(eta, nu, distance, params)
    step = state.step + 1
    # Redraws for the steps from `step` on (the measurement below still uses the old scales).
    is_new_noise_period = step % params.noise_period == 0
    new_sensor_scale, new_action_scale = _draw_noise_scales(draws_scales, params)
    sensor_scale = jnp.where(is_new_noise_period, new_sensor_scale, state.sensor_noise_scale)
    action_scale = jnp.where(is_new_noise_period, new_action_scale, state.action_noise_scale)
    if params.current_model == "gauss_markov":
        current = _gauss_markov_current(state.current, draws_current, params)
    else:
        current = jnp.where(step % params.current_period == 0, _draw_current(draws_current, params), state.current)
    terminated = is_success | is_collision | is_diverged | is_invalid
    truncated = (step >= params.max_steps) & ~terminated
    reward = rewards.compute_reward(distance, state.distance, jnp.stack(nu[3:]), command, is_success,
                                    is_collision | is_diverged | is_invalid, params)
    next_state = EnvState(
        vehicle=vehicle,
        waypoint=state.waypoint,
        start_position=state.start_position,
        distance=distance,
        prev_command=command,
        current=current,
        sensor_noise_scale=sensor_scale,
        action_noise_scale=action_scale,
        sensors=_measure(vehicle, state.sensor_noise_scale, draws_sensor, params),
        step=step,
    )
    info = StepInfo(is_success=is_success, is_collision=is_collision, is_diverged=is_diverged,
                    is_invalid_action=is_invalid, applied_command=applied)
    return _observe(next_state, params), next_state, reward, terminated, truncated, info


def step(key: Key, state: EnvState, action: Array, params: EnvParams):
    """One control step -> (obs, state, reward, terminated, truncated, info); never resets.

    `action` (6,) propeller-speed commands [rad/s]. A non-finite command is replaced by zero
    and ends the episode (terminated, info.is_invalid_action, reward -550).
    """
    return step_from_uniforms(uniform(key, _STEP_DRAWS), state, action, params)


def step_autoreset(key: Key, state: EnvState, action: Array, params: EnvParams):
    """`step`, then a fresh episode where it ended; info gains the pre-reset `final_obs`.

    Returns (obs, state, reward, terminated, truncated, info, final_obs): `obs`/`state` are
    those of the new episode where one ended; `final_obs` is the true next observation
    (what the replay buffer stores as next_obs).
    """
    uniforms = uniform(key, _STEP_DRAWS + _RESET_OWN_DRAWS)
    obs, next_state, reward, terminated, truncated, info = step_from_uniforms(
        uniforms[:_STEP_DRAWS], state, action, params
    )
    # The step's redraws (noise scales, current) serve only the steps after this one, so where
    # the episode ends here they are unused by it and become the fresh episode's first draws.
    reset_obs, reset_state = reset_from_uniforms(uniforms[_STEP_FRESH_START:], params)
    # Every state leaf selects on `done`: computed once rather than inside each leaf's loop.
    (done,) = kinematics.materialize((terminated | truncated,))
    pick = lambda new, old: jax.tree.map(lambda a, b: jnp.where(done, a, b), new, old)
    state = pick(reset_state, next_state)
    # The observation's sources are state fields: only its vector needs a select of its own.
    new_obs = Observation(vector=pick(reset_obs.vector, obs.vector), sensors=state.sensors, waypoint=state.waypoint,
                          prev_command=state.prev_command)
    return new_obs, state, reward, terminated, truncated, info, obs


def default_max_resets(num_envs: int) -> int:
    """Fresh episodes `step_autoreset_batch` builds per pass: all envs below 512, else 1/64 of them.

    An episode lasts about 100 to 1000 steps, so fewer than 1 % of the envs end at a typical
    step; a step where more end takes one more pass per `default_max_resets` of them. (At 4096
    envs on the 2-core machine, 1/64 measured best of 1/128 to 1/16: benchmarks/README.md.)
    """
    return num_envs if num_envs < 512 else num_envs // 64


def step_autoreset_batch(keys: Key, state: EnvState, action: Array, params: EnvParams, max_resets: int | None = None):
    """`step_autoreset` over a batch of envs (leading axis B), building fresh episodes only where one ended.

    Same inputs (keys (B,), state and action (B, ...)) and outputs as
    `jax.vmap(step_autoreset, in_axes=(0, 0, 0, None))`, number for number. Instead of a reset
    candidate for every env, the envs whose episode ended are gathered, `max_resets` at a time
    (a `lax.while_loop`, one pass unless more ended), reset from the same uniforms (the tail of
    each env's own draw, see `uniform(start=...)`) and scattered back. `max_resets` defaults to
    `default_max_resets(B)`; with max_resets >= B this is the plain vmap.
    """
    num_envs = keys.shape[0]
    chunk = default_max_resets(num_envs) if max_resets is None else int(max_resets)
    if chunk < 1:
        raise ValueError(f"max_resets must be >= 1, got {max_resets}")
    if chunk >= num_envs:
        return jax.vmap(step_autoreset, in_axes=(0, 0, 0, None))(keys, state, action, params)
    step_uniforms = jax.vmap(uniform, in_axes=(0, None))(keys, _STEP_DRAWS)
    obs, next_state, reward, terminated, truncated, info = jax.vmap(step_from_uniforms, in_axes=(0, 0, 0, None))(
        step_uniforms, state, action, params)

    def reset_some(carry):
        env_state, vector, pending = carry
        (index,) = jnp.nonzero(pending, size=chunk, fill_value=num_envs)  # num_envs: an unused slot
        rows = jnp.minimum(index, num_envs - 1)
        own = jax.vmap(uniform, in_axes=(0, None, None))(keys[rows], _RESET_OWN_DRAWS, _STEP_DRAWS)
        uniforms = jnp.concatenate([step_uniforms[rows, _STEP_FRESH_START:], own], axis=1)
        reset_obs, reset_state = jax.vmap(reset_from_uniforms, in_axes=(0, None))(uniforms, params)
        put = lambda full, part: full.at[index].set(part, mode="drop")
        return jax.tree.map(put, env_state, reset_state), put(vector, reset_obs.vector), put(pending, False)

    env_state, vector, _ = jax.lax.while_loop(lambda carry: jnp.any(carry[2]), reset_some,
                                              (next_state, obs.vector, terminated | truncated))
    new_obs = Observation(vector=vector, sensors=env_state.sensors, waypoint=env_state.waypoint,
                          prev_command=env_state.prev_command)
    return new_obs, env_state, reward, terminated, truncated, info, obs
