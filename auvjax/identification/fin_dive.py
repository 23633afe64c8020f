"""A synthetic dive of a torpedo AUV steered by fins (docs/identification.md §6), and each kind's dive.

A fin vehicle must move to steer: its rudder and stern planes give nothing at rest. So the excitation
keeps the propeller forward and varies its speed, and moves the fins on top:
- the propeller: a staircase of levels uniform in `PROPELLER_LEVELS` of its full scale, each held
  `PROPELLER_HOLD_S` (the vehicle's speed follows with its surge time constant of seconds);
- the rudder: a staircase of steps uniform in +-`RUDDER_LEVEL` of its full scale (15 deg for the
  REMUS 100), each held `FIN_HOLD_S`, a fifth of them zero, so the vehicle turns both ways and coasts
  straight; the heading is free (a turn costs no depth);
- the stern planes: the vehicle file's depth and pitch autopilot gains (`autopilot`: Kp_z, Kp_theta,
  Kd_theta) hold a depth target that steps uniform in `DEPTH_TARGETS_M` every `DEPTH_HOLD_S`, with the
  pitch reference limited to the file's `max_pitch`, plus steps uniform in +-`STERN_LEVEL` of full
  scale held `FIN_HOLD_S` (a fifth zero), so that the stern planes' own lift is seen beside the loop's.
  The loop reads the true state (no sensor noise enters the commands), so the log stays within its
  depth band without the closed-loop bias of docs/identification.md §3.
Every command stays within +-1 (the full scales). The vehicle starts at its first depth target,
level, at `START_SPEED_M_S`, its actuators at their first commands (as a fit assumes of a log's
start). The log records the commands as sent, with the task's sensor noise on every channel and
`action_noise` on the commands applied.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.dynamics.vehicle import VehicleState, step_vehicle
from auvjax.identification.log import DiveLog
from auvjax.identification.synthetic import SUBSTEP_S, logged, make_dive, noise, staircase
from auvjax.vehicles.fins import fin_set_from_data
from auvjax.vehicles.physics import vehicle_params_from_data
from auvjax.vehicles.vehicle import actuators_from_data

PROPELLER_LEVELS = (0.5, 1.0)  # fraction of the propeller's full scale: always ahead, at varying speed
PROPELLER_HOLD_S = (5.0, 15.0)
RUDDER_LEVEL = 1.0  # +- the rudder's full scale (15 deg)
STERN_LEVEL = 0.3  # +- the stern planes' full scale added to the depth loop's command
FIN_HOLD_S = (1.0, 4.0)
DEPTH_TARGETS_M = (-30.0, -10.0)  # world z [m]: inside the REMUS 100's task box (docs/vehicles.md §9)
DEPTH_HOLD_S = (10.0, 30.0)
START_SPEED_M_S = 1.5


def make_fin_dive(data: dict, seconds: float = 600.0, rate_hz: float = 10.0, seed: int = 0,
                  current: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  sensor_noise: tuple[float, float] = (0.05, 0.1),
                  action_noise: tuple[float, float] = (0.0, 0.0)) -> DiveLog:
    """The dive of the fin vehicle of file `data` (see the module's docstring); `current` world ENU [m/s];
    `sensor_noise` [SI unit of each channel] and `action_noise` (fraction of each full scale) ranges."""
    params, actuators = vehicle_params_from_data(data), fin_set_from_data(data)
    dt = 1.0 / rate_hz
    num_samples = int(round(seconds * rate_hz)) + 1
    rng = np.random.default_rng(seed)
    open_loop = np.stack([
        staircase(rng, num_samples, dt, FIN_HOLD_S, -RUDDER_LEVEL, RUDDER_LEVEL),
        staircase(rng, num_samples, dt, FIN_HOLD_S, -STERN_LEVEL, STERN_LEVEL),
        staircase(rng, num_samples, dt, PROPELLER_HOLD_S, *PROPELLER_LEVELS, zero_share=0.0)], axis=1)
    depth_target = staircase(rng, num_samples, dt, DEPTH_HOLD_S, *DEPTH_TARGETS_M, zero_share=0.0)
    applied_noise = noise(rng, action_noise, (num_samples, actuators.count))
    gain = lambda key: float(data["autopilot"][key]["value"])
    kp_z, kp_theta, kd_theta, max_pitch = (gain(key) for key in ("kp_z", "kp_theta", "kd_theta", "max_pitch"))
    stern_full_scale = float(actuators.full_scale[1])
    substeps = max(1, math.ceil(dt / SUBSTEP_S - 1e-9))
    f32 = lambda x: jnp.asarray(x, jnp.float32)

    def step(state, inputs):
        command, target, disturbance = inputs
        eta, nu, _ = state.arrays()
        # FLU pitch > 0 is nose down, which a positive stern plane gives (Fossen's signs, auvjax.dynamics.fins);
        # deeper than the target (z below it) asks for the nose up.
        pitch_reference = jnp.clip(kp_z * (eta[2] - target), -max_pitch, max_pitch)
        stern = -(kp_theta * (eta[4] - pitch_reference) + kd_theta * nu[4]) / stern_full_scale
        command = jnp.clip(command.at[1].add(stern), -1.0, 1.0)
        after = step_vehicle(params, state, jnp.clip(command + disturbance, -1.0, 1.0), f32(current), dt,
                             substeps, "rk4")
        return after, (command, jnp.concatenate(state.arrays()[:2]))

    start = VehicleState.from_arrays(jnp.asarray([0.0, 0.0, depth_target[0], 0.0, 0.0, 0.0]),
                                     jnp.asarray([START_SPEED_M_S, 0.0, 0.0, 0.0, 0.0, 0.0]),
                                     f32(open_loop[0]) * f32(actuators.full_scale))
    run = jax.jit(lambda s, x: jax.lax.scan(step, s, x))
    _, (commands, states) = run(start, (f32(open_loop), f32(depth_target), f32(applied_noise)))
    return logged(rng, dt, commands, states, sensor_noise, actuators.command_names)


DIVES: dict[str, Callable[..., DiveLog]] = {"thrusters": make_dive, "fins": make_fin_dive}  # by actuator kind


def make_vehicle_dive(data: dict, **options) -> DiveLog:
    """The synthetic dive of the vehicle of file `data`, by its actuator model's kind (`DIVES`); `options` are
    the dive's (seconds, rate_hz, seed, current, sensor_noise, action_noise)."""
    kind = actuators_from_data(data).kind
    if kind not in DIVES:
        raise ValueError(f"no synthetic dive for a vehicle of {kind}; the kinds with one: {', '.join(DIVES)}")
    return DIVES[kind](data, **options)
