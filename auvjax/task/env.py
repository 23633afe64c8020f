"""The waypoint task of the study as pure functions (docs/task.md §2-§4): reset, step, termination.

Action at the env boundary: one propeller angular-velocity command [rad/s] per thruster
(`EnvParams.num_thrusters`, the vehicle's `actuators.count`: the RexROV 2's six, the BlueROV2
Heavy's eight): the SAC's tanh output times `max_command_rad_s` (see `scale_action`), the PID's
thruster-manager output, any policy's. The env clips each to the thrusters' limit
(`VehicleParams.max_propeller_command`, the RexROV 2's about 240.85 rad/s: the thruster
manager's 1540 N), whoever sends it; actuator noise
is added to the clipped commands, then each propeller follows its command through its
first-order lag (the RexROV 2's 0.05 s). `step` never resets: `auvjax.task.autoreset` does, and
`auvjax.task.random_numbers` says which random numbers a step and a reset draw. The state is
measured twice (`auvjax.task.sensors`): `Observation.sensors`, what the PID reads, is its
odometry where measured, else the channel sensors. The parameters are `auvjax.task.params`
(re-exported here with the observation types, the module's whole API).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp
from flax import struct

from auvjax.dynamics import hydrodynamics, kinematics
from auvjax.dynamics.vehicle import VehicleParams, VehicleState, step_vehicle
from auvjax.task import observations, random_numbers, randomization, rewards, sampling, sensors
from auvjax.task.observations import Observation, Sensors
from auvjax.task.params import EnvParams, make_env_params
from auvjax.task.random_numbers import NUM_SENSORS
from auvjax.types import Array, Key

__all__ = ["NUM_SENSORS", "EnvParams", "EnvState", "Observation", "Sensors",
           "StepInfo", "StepResult", "check_termination", "controller_sensors", "make_env_params", "observe", "reset",
           "reset_from_uniforms", "scale_action", "step", "step_from_uniforms", "step_ticked"]


@struct.dataclass
class EnvState:
    """Everything that evolves during an episode."""

    vehicle: VehicleState
    waypoint: Array  # (3,) world ENU [m]
    start_position: Array  # (3,) [m]
    distance: Array  # () true distance to the waypoint after the last step [m]
    prev_command: Array  # (n,) last commanded propeller speeds, before noise [rad/s]
    current: Array  # (3,) speed [m/s], horizontal and vertical angle [rad] of the current in the next step
    sensor_noise_scale: Array  # (12,) for the next step's measurement
    action_noise_scale: Array  # (n,) fraction of max_command_rad_s, for the next step's command
    sensors: Sensors  # channel measurements of the current state (the observation vector's source)
    step: Array  # () int32, steps taken in this episode
    vehicle_params: VehicleParams | None = None  # this episode's vehicle (domain randomisation), else None: nominal
    odometry: Sensors | None = None  # the controller's odometry of the current state; None: it reads `sensors`
    arrivals: Array | None = None  # () int32 steps ended inside the success sphere (success_end second_arrival)
    applied_history: Array | None = None  # (2, n) the last two applied commands / max_command (prev_action delayed)


@struct.dataclass
class StepInfo:
    """Why an episode ended, and what was applied."""

    is_success: Array  # () bool
    is_collision: Array  # () bool: left the depth (or x/y) envelope
    is_diverged: Array  # () bool: non-finite state or body speed above max_speed
    is_invalid_action: Array  # () bool: a non-finite command (treated as zero, episode ends)
    command: Array  # (n,) the command as the thrusters took it: clipped to their limit, zero if invalid [rad/s]
    applied_command: Array  # (n,) that command after actuator noise [rad/s]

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
    terminated: Array  # () bool: success, collision, divergence or invalid action (no bootstrap; but see
    # auvjax.learning.trainer.learner_terminated)
    truncated: Array  # () bool: time limit, and not terminated (bootstrap through it)
    info: StepInfo


def scale_action(action: Array, max_command_rad_s: Array) -> Array:
    """Propeller-speed commands [rad/s] of a normalised action in [-1, 1] (the SAC's tanh output)."""
    return action * max_command_rad_s

def controller_sensors(state: EnvState) -> Sensors:
    """What a controller reads of a state (`Observation.sensors`): its odometry if measured, else the channels."""
    return state.sensors if state.odometry is None else state.odometry


def without_unread_odometry(params: EnvParams, reads_sensors: bool) -> EnvParams:
    """`params` for a controller that reads `Observation.sensors` (`reads_sensors`), else without the odometry.

    The odometry's draws come from counters of their own (`random_numbers`), so leaving it out
    changes none of the task's numbers (observation vector, reward, state): a policy that reads
    only the vector (the SAC) flies the same episodes at about 0.6 of the step's cost (4096 envs).
    """
    return params if reads_sensors else dataclasses.replace(params, controller_sensors="channels")


def observe(state: EnvState, params: EnvParams) -> Observation:
    """The observation of a state: its sensors, waypoint and previous command, and their vector."""
    prev = (state.prev_command / params.max_command_rad_s if state.applied_history is None
            else (state.applied_history[1] + 1.0) / 2.0)  # the published code's (pa + 1) / 2 of a(t-1)
    vector = observations.observation_vector(params.observation, state.sensors, state.waypoint, prev,
                                             start=state.start_position)
    return Observation(vector=vector, sensors=controller_sensors(state), waypoint=state.waypoint,
                       prev_command=state.prev_command)


def reset_from_uniforms(uniforms: Array, params: EnvParams) -> tuple[Observation, EnvState]:
    """`reset` with its random numbers given: (layout(n).reset,) uniforms in [0, 1), plus the odometry's."""
    n, draws = params.num_thrusters, random_numbers.layout(params.num_thrusters).reset
    drawn = random_numbers.split_reset_draws(uniforms[:draws], n)
    if params.waypoint_box == "code":
        waypoint = sampling.code_box_waypoint(drawn.waypoint, params)
    else:
        unit = drawn.waypoint.at[2].set(sampling.edge_weighted(drawn.waypoint[2], params))
        waypoint = params.waypoint_low + (params.waypoint_high - params.waypoint_low) * unit
    yaw = kinematics.wrap_angle(2.0 * jnp.pi * drawn.yaw[0])
    sensor_scale, action_scale = sensors.draw_noise_scales(drawn.noise_scales, params)
    current = sampling.piecewise_current(drawn.current, params)
    zero = jnp.zeros((), jnp.float32)
    start = params.start_position
    vehicle = VehicleState(eta=(start[0], start[1], start[2], zero, zero, yaw), nu=(zero,) * 6,
                           propeller_speed=(zero,) * n)
    state = EnvState(
        vehicle=vehicle,
        waypoint=waypoint,
        start_position=params.start_position,
        distance=jnp.linalg.norm(waypoint - params.start_position),
        prev_command=jnp.zeros(n, jnp.float32),
        current=current,
        sensor_noise_scale=sensor_scale,
        action_noise_scale=action_scale,
        sensors=sensors.measure_channels(vehicle, sensor_scale, drawn.sensor, params),
        step=jnp.zeros((), jnp.int32),
        vehicle_params=(randomization.perturbed_vehicle(params.vehicle.physics, randomization.draw_factors(
            drawn.waypoint[:2], params.vehicle_ranges)) if params.randomize_vehicle else None),
        odometry=sensors.odometry(vehicle, uniforms, draws, params),
        arrivals=jnp.zeros((), jnp.int32) if params.success_end == "second_arrival" else None,
        applied_history=jnp.zeros((2, n), jnp.float32) if params.prev_action == "delayed_applied" else None,
    )
    return observe(state, params), state


def reset(key: Key, params: EnvParams) -> tuple[Observation, EnvState]:
    """Start an episode: a waypoint of the task's box, start yaw uniform, fresh noise and current."""
    uniforms = random_numbers.reset_uniforms(key, params.controller_sensors == "odometry", params.num_thrusters)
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


def _check_action(action: Array, params: EnvParams) -> None:
    if action.shape != (params.num_thrusters,):
        labels = params.vehicle.actuators.command_labels
        raise ValueError(f"action must have shape ({params.num_thrusters},) per env (one command per {labels.group} "
                         f"of the {params.vehicle.name}) [{labels.unit}], got {action.shape}")


def _actuate(state: EnvState, action: Array, action_uniforms: Array, params: EnvParams) -> tuple[Array, Array, Array]:
    """(is_invalid, command, applied): the command clipped to the thrusters' limit (zero if not finite), plus noise."""
    is_invalid = ~jnp.all(jnp.isfinite(action))
    limit = params.vehicle.physics.max_propeller_command
    command = jnp.clip(jnp.where(is_invalid, 0.0, action).astype(jnp.float32), -limit, limit)
    applied = command + sensors.noise(action_uniforms, state.action_noise_scale * params.max_command_rad_s, params)
    return is_invalid, command, applied


def _integrate(state: EnvState, vehicle: VehicleState, applied: Array, dt: float, params: EnvParams) -> VehicleState:
    """The hull and propellers `dt` [s] on from `vehicle` under the applied commands, in this step's current."""
    current_world = hydrodynamics.current_vector(state.current[0], state.current[1], state.current[2])
    vehicle_params = params.vehicle.physics if state.vehicle_params is None else state.vehicle_params
    return step_vehicle(vehicle_params, vehicle, applied, current_world, dt, params.substeps, params.integrator)


def _finish_step(uniforms: Array, state: EnvState, vehicle: VehicleState, command: Array, applied: Array,
                 is_invalid: Array, params: EnvParams) -> StepResult:
    """The step's outcome once the vehicle has moved: termination, reward, redraws, measurements."""
    draws = random_numbers.layout(params.num_thrusters).step
    drawn = random_numbers.split_step_draws(uniforms[:draws], params.num_thrusters)
    eta, nu = vehicle.eta, vehicle.nu
    distance = jnp.sqrt(sum((state.waypoint[i] - eta[i]) ** 2 for i in range(3)))
    is_arrival, is_collision, is_diverged = check_termination(eta, nu, distance, params)
    arrivals = None if state.arrivals is None else state.arrivals + is_arrival.astype(jnp.int32)
    is_success = is_arrival if arrivals is None else is_arrival & (arrivals >= 2)
    measured = sensors.measure_channels(vehicle, state.sensor_noise_scale, drawn.sensor, params)
    step = state.step + 1
    # Redraws for the steps from `step` on (the measurement above used the old scales).
    is_new_noise_period = step % params.noise_period == 0
    new_sensor_scale, new_action_scale = sensors.draw_noise_scales(drawn.noise_scales, params)
    sensor_scale = jnp.where(is_new_noise_period, new_sensor_scale, state.sensor_noise_scale)
    action_scale = jnp.where(is_new_noise_period, new_action_scale, state.action_noise_scale)
    if params.current_model == "gauss_markov":
        current = sampling.gauss_markov_current(state.current, drawn.current, params)
    else:
        redrawn = sampling.piecewise_current(drawn.current, params)
        current = jnp.where(step % params.current_period == 0, redrawn, state.current)
    terminated = is_success | is_collision | is_diverged | is_invalid
    truncated = (step >= params.max_steps) & ~terminated
    reward_distance, reward_prev_distance = rewards.reward_distances(
        distance, state.distance, measured.position, state.sensors.position, state.waypoint, state.step, params)
    reward = rewards.compute_reward(reward_distance, reward_prev_distance, jnp.stack(nu[3:]), command, is_arrival,
                                    is_collision | is_diverged | is_invalid, params,
                                    depth=eta[2], prev_depth=state.vehicle.eta[2])
    next_state = EnvState(vehicle=vehicle, waypoint=state.waypoint, start_position=state.start_position,
                          distance=distance, prev_command=command, current=current, sensor_noise_scale=sensor_scale,
                          action_noise_scale=action_scale, sensors=measured, step=step,
                          vehicle_params=state.vehicle_params, arrivals=arrivals, applied_history=None if
                          state.applied_history is None else jnp.stack([applied / params.max_command_rad_s,
                                                                        state.applied_history[0]]),
                          odometry=sensors.odometry(vehicle, uniforms, draws, params))
    info = StepInfo(is_success=is_success, is_collision=is_collision, is_diverged=is_diverged,
                    is_invalid_action=is_invalid, command=command, applied_command=applied)
    return StepResult(obs=observe(next_state, params), state=next_state, reward=reward, terminated=terminated,
                      truncated=truncated, info=info)


def _action_draws(uniforms: Array, params: EnvParams) -> Array:
    """The (n,) actuator-noise uniforms of a step's (layout(n).step + ...,) uniforms."""
    n = params.num_thrusters
    return random_numbers.split_step_draws(uniforms[:random_numbers.layout(n).step], n).action


def step_from_uniforms(uniforms: Array, state: EnvState, action: Array, params: EnvParams) -> StepResult:
    """`step` with its random numbers given: (layout(n).step,) uniforms in [0, 1), plus the odometry's."""
    _check_action(action, params)
    is_invalid, command, applied = _actuate(state, action, _action_draws(uniforms, params), params)
    vehicle = _integrate(state, state.vehicle, applied, params.control_dt, params)
    return _finish_step(uniforms, state, vehicle, command, applied, is_invalid, params)


def _measure_mid_step(vehicle: VehicleState, state: EnvState, uniforms: Array, params: EnvParams) -> Sensors:
    """What a controller ticking inside a step reads: the odometry, or the channels (fresh draws)."""
    if params.controller_sensors == "odometry":
        return sensors.measure_odometry(vehicle, uniforms, params)
    return sensors.measure_channels(vehicle, state.sensor_noise_scale, uniforms[:NUM_SENSORS], params)


def step_ticked(key: Key, state: EnvState, obs: Observation, act: Callable[[Any, Observation, int], tuple[Array, Any]],
                carry: Any, ticks: int, params: EnvParams) -> tuple[StepResult, Any, Array]:
    """One control step in which a controller acts `ticks` times, each on a fresh measurement.

    The study's PID ran in its pose callback at 20 Hz while its env stepped at 10 Hz: tick 0 acts
    on `obs` (the step's start), tick i > 0 on the sensors measured after i / ticks of the step
    (its odometry, or its channels, with their own draws; the observation vector is not rebuilt
    mid-step). Each command holds for control_dt / ticks with its own actuator noise. `act(carry,
    observation, tick) -> (command, carry)`. Termination, reward (on the last command), redraws
    and the step's end measurement are those of `step`, with the same draws. Returns the step's
    result, the controller's carry and the ticks' commands (ticks, n) as the thrusters took them.
    """
    n = params.num_thrusters
    uniforms = random_numbers.step_uniforms(key, params.controller_sensors == "odometry", n)
    vehicle, any_invalid = state.vehicle, jnp.asarray(False)
    commands: list[Array] = []
    for tick in range(ticks):
        if tick == 0:
            measured, action_uniforms = obs.sensors, _action_draws(uniforms, params)
        else:
            tick_uniforms = random_numbers.tick_uniforms(key, tick, n)
            action_uniforms = tick_uniforms[:n]
            measured = _measure_mid_step(vehicle, state, tick_uniforms[n:], params)
        action, carry = act(carry, dataclasses.replace(obs, sensors=measured), tick)
        _check_action(action, params)
        is_invalid, command, applied = _actuate(state, action, action_uniforms, params)
        vehicle = _integrate(state, vehicle, applied, params.control_dt / ticks, params)
        any_invalid, commands = any_invalid | is_invalid, [*commands, command]
    result = _finish_step(uniforms, state, vehicle, command, applied, any_invalid, params)
    return result, carry, jnp.stack(commands)


def step(key: Key, state: EnvState, action: Array, params: EnvParams) -> StepResult:
    """One control step; never resets.

    `action` (n,) propeller-speed commands [rad/s], one per thruster, clipped to the thrusters' limit. A non-finite
    command is replaced by zero and ends the episode (terminated, info.is_invalid_action, reward -550).
    """
    uniforms = random_numbers.step_uniforms(key, params.controller_sensors == "odometry", params.num_thrusters)
    return step_from_uniforms(uniforms, state, action, params)

