"""A fin vehicle's autopilot: line-of-sight guidance with Fossen's heading and depth autopilots, as a jittable Policy.

The baseline a torpedo AUV flies (Fossen 2021; the REMUS 100's depthHeadingAutopilot of
PythonVehicleSimulator), with the gains of the vehicle file's `autopilot` group:

- Guidance: line of sight along the line from where the leg starts to the waypoint. The aim
  point is `lookahead` metres further along the line than the vehicle's projection on it (held
  at the waypoint at the line's end); the heading reference points at it, and the depth
  reference is the line's depth there (Fossen 2021, §12.4: LOS guidance with a lookahead
  distance). A new waypoint starts a new line from the vehicle.
- Heading: integral sliding-mode control on a first-order Nomoto model (Fossen 2021,
  eq. 16.479), its reference from a third-order reference model with the yaw rate limited to
  r_max (the reference model's error the smallest signed angle, as the line turns freely).
- Depth: a cascade: a PI law on the depth error gives the pitch reference (limited to
  +-max_pitch), a PID on the pitch error with heave velocity feedback gives the stern planes.
- Propeller: `cruise_command` of its full speed.

The laws are written in Fossen's frames (NED, FRD body: depth down, pitch nose up, yaw
clockwise from north): the env's ENU/FLU measurements are turned into them first. The
commands are fractions of each actuator's full scale, clipped to [-1, 1] (auvjax.vehicles.fins).
The autopilot reads the channel sensors (Euler angles and body-frame velocities).
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from auvjax.dynamics.kinematics import wrap_angle
from auvjax.policies.base import Policy
from auvjax.task.observations import Observation
from auvjax.types import Array, Key
from auvjax.vehicles import Vehicle
from auvjax.vehicles.fins import FinSet

MIN_LINE_LENGTH = 1e-3  # [m] a leg shorter than this horizontally points at the waypoint (a vertical leg)
GAINS = ("kp_z", "t_z", "kp_theta", "kd_theta", "ki_theta", "k_w", "lam", "phi_b", "k_d", "k_sigma", "k_nomoto",
         "t_nomoto", "wn_d", "zeta_d", "r_max", "lookahead", "max_pitch", "cruise_command")


@struct.dataclass
class AutopilotParams:
    """The autopilot's gains (the vehicle file's `autopilot` group, units there) and its actuators' scales (traced)."""

    gains: dict[str, Array]  # name -> () gain, the names of GAINS
    rudder_max: Array  # () rudder angle of command 1 [rad]
    stern_max: Array  # () stern-plane angle of command 1 [rad]
    dt: Array  # () the controller's period [s]


@struct.dataclass
class AutopilotCarry:
    """The line, the heading reference model's states and the three integrators."""

    start: Array  # (3,) where the line starts, world ENU [m]
    waypoint: Array  # (3,) the line's end [m]
    psi_d: Array  # () reference heading, NED [rad]
    r_d: Array  # () reference yaw rate, FRD [rad/s]
    a_d: Array  # () reference yaw acceleration [rad/s^2]
    heading_integral: Array  # () integral of the heading error [rad s]
    depth_integral: Array  # () integral of the depth error [m s]
    pitch_integral: Array  # () integral of the pitch error [rad s]


def make_autopilot_params(vehicle: Vehicle, control_dt: float) -> AutopilotParams:
    """The autopilot of `vehicle` (its `autopilot_gains`, its fins' full scale); ValueError if it has none."""
    if vehicle.autopilot_gains is None or not isinstance(vehicle.actuators, FinSet):
        raise ValueError(f"the {vehicle.name} has no autopilot (its file has no `autopilot` group; "
                         "a thruster vehicle's baseline is --policy pid)")
    gains = dict(vehicle.autopilot_gains)
    full_scale = vehicle.actuators.full_scale
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    return AutopilotParams(gains={name: f32(gains[name]) for name in GAINS}, rudder_max=f32(full_scale[0]),
                           stern_max=f32(full_scale[1]), dt=f32(control_dt))


def _ned_heading(yaw_enu: Array) -> Array:
    """Heading clockwise from north [rad] of a yaw counter-clockwise from east."""
    return wrap_angle(0.5 * jnp.pi - yaw_enu)


def init_carry(params: AutopilotParams, obs: Observation) -> AutopilotCarry:
    zero = jnp.zeros((), jnp.float32)
    return AutopilotCarry(start=obs.sensors.position, waypoint=obs.waypoint,
                          psi_d=_ned_heading(obs.sensors.euler[2]), r_d=zero, a_d=zero, heading_integral=zero,
                          depth_integral=zero, pitch_integral=zero)


def line_of_sight(start: Array, waypoint: Array, position: Array, lookahead: Array) -> tuple[Array, Array]:
    """(heading reference ENU [rad], depth reference z ENU [m]) of the aim point `lookahead` along the line."""
    line = waypoint[:2] - start[:2]
    length = jnp.sqrt(jnp.sum(line**2))
    is_line = length > MIN_LINE_LENGTH
    tangent = jnp.where(is_line, line / jnp.where(is_line, length, 1.0), 0.0)
    ahead = jnp.clip(jnp.dot(position[:2] - start[:2], tangent) + lookahead, 0.0, length)
    aim = jnp.where(is_line, start[:2] + ahead * tangent, waypoint[:2])
    fraction = jnp.where(is_line, ahead / jnp.where(is_line, length, 1.0), 1.0)
    heading = jnp.arctan2(aim[1] - position[1], aim[0] - position[0])
    return heading, start[2] + fraction * (waypoint[2] - start[2])


def _depth_pitch(g: dict[str, Array], carry: AutopilotCarry, depth_error: Array, pitch: Array, pitch_rate: Array,
                 heave: Array) -> tuple[Array, Array, Array]:
    """(stern-plane angle [rad] in the model's sign, depth error's and pitch error's rates for the integrals)."""
    pitch_d = jnp.clip(g["kp_z"] * (depth_error + carry.depth_integral / g["t_z"]), -g["max_pitch"], g["max_pitch"])
    pitch_error = wrap_angle(pitch - pitch_d)
    delta_s = (-g["kp_theta"] * pitch_error - g["kd_theta"] * pitch_rate - g["ki_theta"] * carry.pitch_integral
               - g["k_w"] * heave)
    return -delta_s, depth_error, pitch_error  # the source's autopilot sends -delta_s to its stern planes


def _heading_smc(g: dict[str, Array], carry: AutopilotCarry, heading: Array, yaw_rate: Array) -> tuple[Array, Array]:
    """(rudder angle [rad], heading error [rad]): integral sliding mode on a Nomoto model (Fossen 2021, eq. 16.479)."""
    e_psi, e_r = wrap_angle(heading - carry.psi_d), yaw_rate - carry.r_d
    lam = g["lam"]
    r_r_dot = carry.a_d - 2.0 * lam * e_r - lam**2 * e_psi
    r_r = carry.r_d - 2.0 * lam * e_psi - lam**2 * carry.heading_integral
    sigma = e_r + 2.0 * lam * e_psi + lam**2 * carry.heading_integral
    switching = g["k_sigma"] * jnp.clip(sigma / g["phi_b"], -1.0, 1.0)
    return (g["t_nomoto"] * r_r_dot + r_r - g["k_d"] * sigma - switching) / g["k_nomoto"], e_psi


def _reference_model(g: dict[str, Array], carry: AutopilotCarry, heading_ref: Array, dt: Array) -> tuple:
    """(psi_d, r_d, a_d) one step on: a third-order reference model, its rate limited to r_max (forward Euler)."""
    wn, zeta = g["wn_d"], g["zeta_d"]
    jerk = (wn**3 * wrap_angle(heading_ref - carry.psi_d) - (2 * zeta + 1) * wn**2 * carry.r_d
            - (2 * zeta + 1) * wn * carry.a_d)
    return (wrap_angle(carry.psi_d + dt * carry.r_d), jnp.clip(carry.r_d + dt * carry.a_d, -g["r_max"], g["r_max"]),
            carry.a_d + dt * jerk)


def act(params: AutopilotParams, carry: AutopilotCarry, obs: Observation, key: Key) -> tuple[Array, AutopilotCarry]:
    """(rudder, stern planes, propeller) as fractions of their full scale, and the carry one period on."""
    del key  # deterministic
    g, dt, sensors = params.gains, params.dt, obs.sensors
    position = sensors.position
    new_leg = jnp.any(obs.waypoint != carry.waypoint)
    start = jnp.where(new_leg, position, carry.start)
    heading_enu, z_ref = line_of_sight(start, obs.waypoint, position, g["lookahead"])
    # ENU / FLU -> NED / FRD: depth = -z, pitch and the rates of y and z flip, heading from north.
    depth_error = -position[2] + z_ref
    stern, depth_rate, pitch_rate = _depth_pitch(g, carry, depth_error, -sensors.euler[1],
                                                 -sensors.angular_velocity[1], -sensors.linear_velocity[2])
    rudder, e_psi = _heading_smc(g, carry, _ned_heading(sensors.euler[2]), -sensors.angular_velocity[2])
    psi_d, r_d, a_d = _reference_model(g, carry, _ned_heading(heading_enu), dt)
    command = jnp.stack([jnp.clip(rudder / params.rudder_max, -1.0, 1.0),
                         jnp.clip(stern / params.stern_max, -1.0, 1.0), g["cruise_command"]])
    next_carry = AutopilotCarry(start=start, waypoint=obs.waypoint, psi_d=psi_d, r_d=r_d, a_d=a_d,
                                heading_integral=carry.heading_integral + dt * e_psi,
                                depth_integral=carry.depth_integral + dt * depth_rate,
                                pitch_integral=carry.pitch_integral + dt * pitch_rate)
    return command, next_carry


def autopilot_policy() -> Policy:
    """The autopilot as a Policy (its params: `make_autopilot_params`); it reads the sensors."""
    return Policy(init_carry=init_carry, act=act)


AUTOPILOT_POLICY = autopilot_policy()  # one value, so jitted callers that take the policy as static share a program
