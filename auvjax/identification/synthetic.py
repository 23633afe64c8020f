"""A synthetic dive: a vehicle flown by a documented excitation, with the task's noise (docs/identification.md §3).

The excitation is what a pilot's test dive does under an autopilot that holds the attitude: a
random staircase of body wrench on surge, sway, heave and yaw (each level held 1 to 4 s, a fifth
of the levels zero so that the vehicle also coasts; forces up to `FORCE_FRACTION` and moments up
to `MOMENT_FRACTION` of what the thrusters can give on that axis), small steps of roll and pitch
moment, and a PD loop on roll and pitch with the vehicle file's attitude gains (the weak righting
moment of a vehicle like the BlueROV2 Heavy, 1.3 N m per radian, would let the open-loop vehicle
roll over). The wrench goes to the thrusters by the allocation matrix's pseudo-inverse, scaled into
their limits, and each thrust to its propeller-speed command. The log records the commands as sent,
and every logged channel has the task's sensor noise (Gaussian, its scale drawn per sample from
[low, high], as the task draws it). Thrusters' command noise (`action_noise`) is off by default: it
is process noise inside the attitude loop, which makes the commands correlate with what the model
cannot predict, the classic bias of an output-error fit in closed loop (docs/identification.md §3).
The vehicle is integrated with RK4 substeps of `SUBSTEP_S`, finer than the fit's.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.dynamics.actuators import command_for_thrust
from auvjax.dynamics.vehicle import VehicleState, step_vehicle
from auvjax.identification.log import DiveLog
from auvjax.types import Array
from auvjax.vehicles.physics import vehicle_params_from_data

FORCE_FRACTION = 0.4
MOMENT_FRACTION = {"roll": 0.05, "pitch": 0.05, "yaw": 0.1}
HOLD_S = (1.0, 4.0)
START_DEPTH_M = -100.0  # far from the surface, where buoyancy is constant
SUBSTEP_S = 0.01  # RK4 substeps finer than the fit's (auvjax.identification.fit.MAX_SUBSTEP_S), as a real vehicle's are


def wrench_staircase(rng: np.random.Generator, num_samples: int, dt: float, scale: np.ndarray) -> np.ndarray:
    """(T, 6) piecewise-constant body wrench, each axis's level uniform in [-scale, scale] (a fifth zero)."""
    return np.stack([staircase(rng, num_samples, dt, HOLD_S, -scale[axis], scale[axis]) for axis in range(6)], axis=1)


def staircase(rng: np.random.Generator, num_samples: int, dt: float, hold_s: tuple[float, float], low: float,
              high: float, zero_share: float = 0.2) -> np.ndarray:
    """(T,) piecewise-constant levels, each held uniform in `hold_s` [s], uniform in [low, high] or, a
    `zero_share` of them, zero."""
    levels = np.zeros(num_samples)
    sample = 0
    while sample < num_samples:
        hold = max(1, round(rng.uniform(*hold_s) / dt))
        levels[sample:sample + hold] = 0.0 if rng.uniform() < zero_share else rng.uniform(low, high)
        sample += hold
    return levels


def noise(rng: np.random.Generator, low_high: tuple[float, float], shape: tuple[int, ...]) -> np.ndarray:
    """Gaussian noise whose scale is drawn per entry uniform in `low_high`, as the task draws it."""
    return rng.uniform(low_high[0], low_high[1], size=shape) * rng.standard_normal(shape)


def logged(rng: np.random.Generator, dt: float, commands: Array, states: Array, sensor_noise: tuple[float, float],
           command_names: tuple[str, ...] | None = None) -> DiveLog:
    """The dive log of the simulated `states` (T, 12: eta then nu) under `commands` (T, n), with sensor noise."""
    noisy = np.asarray(states, np.float64)
    noisy = noisy + noise(rng, sensor_noise, noisy.shape)
    attitude = (noisy[:, 3:6] + np.pi) % (2 * np.pi) - np.pi
    return DiveLog(time=np.arange(noisy.shape[0]) * dt, commands=np.asarray(commands, np.float64),
                   attitude=attitude, velocity=noisy[:, 6:12], position=noisy[:, 0:3], command_names=command_names)


def make_dive(data: dict, seconds: float = 600.0, rate_hz: float = 10.0, seed: int = 0,
              current: tuple[float, float, float] = (0.0, 0.0, 0.0), sensor_noise: tuple[float, float] = (0.05, 0.1),
              action_noise: tuple[float, float] = (0.0, 0.0), axes: str = "uvwpqr") -> DiveLog:
    """The dive of the vehicle of file `data` (see the module's docstring); `current` world ENU [m/s];
    `sensor_noise` [SI unit of each channel] and `action_noise` (fraction of the command limit) ranges;
    `axes` the body axes the staircase drives (u v w p q r; the others get no wrench of their own)."""
    params = vehicle_params_from_data(data)
    dt = 1.0 / rate_hz
    num_samples = int(round(seconds * rate_hz)) + 1
    rng = np.random.default_rng(seed)
    tam = np.asarray(params.tam, np.float64)
    max_thrust = float(min(data["max_thrust"]["value"], abs(data["max_thrust"].get("reverse_value", math.inf))))
    reach = np.abs(tam).sum(axis=1) * max_thrust  # each axis's wrench with every thruster at its limit
    fractions = np.asarray([FORCE_FRACTION] * 3 + [MOMENT_FRACTION[axis] for axis in ("roll", "pitch", "yaw")])
    driven = np.asarray([axis in axes for axis in "uvwpqr"], np.float64)
    wrench = wrench_staircase(rng, num_samples, dt, fractions * reach * driven)
    kp, kd = np.asarray(data["pid"]["kp"][3:5]), np.asarray(data["pid"]["kd"][3:5])
    allocation = np.linalg.pinv(tam)
    limit = float(params.max_propeller_command)
    actuator = noise(rng, action_noise, (num_samples, tam.shape[1])) * limit
    substeps = max(1, math.ceil(dt / SUBSTEP_S - 1e-9))
    f32 = lambda x: jnp.asarray(x, jnp.float32)

    def step(state, inputs):
        target, noise = inputs
        eta, nu, _ = state.arrays()
        stabilise = -f32(kp) * eta[3:5] - f32(kd) * nu[3:5]
        thrust = f32(allocation) @ target.at[3:5].add(stabilise)
        thrust = thrust / jnp.maximum(1.0, jnp.max(jnp.abs(thrust)) / max_thrust)
        command = jnp.clip(command_for_thrust(params.rotor_constant, params.reverse_rotor_constant, thrust),
                           -limit, limit)
        applied = jnp.clip(command + noise, -limit, limit)
        after = step_vehicle(params, state, applied, f32(current), dt, substeps, "rk4")
        return after, (command, jnp.concatenate(state.arrays()[:2]))

    start = VehicleState.from_arrays(jnp.asarray([0.0, 0.0, START_DEPTH_M, 0.0, 0.0, 0.0]), jnp.zeros(6),
                                     jnp.zeros(tam.shape[1]))
    _, (commands, states) = jax.jit(lambda s, x: jax.lax.scan(step, s, x))(start, (f32(wrench), f32(actuator)))
    return logged(rng, dt, commands, states, sensor_noise)
