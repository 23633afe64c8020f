"""Thrusters: thrust curve, first-order propeller lag (their geometry: `auvjax.vehicles.geometry`).

A thruster command is a propeller angular-velocity setpoint [rad/s]; the propeller speed x
follows it through a first-order lag (the RexROV 2's time constant 0.05 s) and produces thrust
k_r |x| x [N] along the thruster axis (UUV Simulator ThrusterPlugin.cc, Dynamics.cc,
ThrusterConversionFcn.cc), with its own k_r for x < 0 where a propeller is weaker in reverse
(the BlueROV2 Heavy's T200: docs/vehicles.md).
"""

from __future__ import annotations

import jax.numpy as jnp

from auvjax.types import Array


def thrust(rotor_constant: Array, reverse_rotor_constant: Array, propeller_speed: Array) -> Array:
    """Thrust k_r |x| x [N] of propeller speed x [rad/s] (UUV Simulator 'Basic' conversion), k_r by x's sign."""
    k = jnp.where(propeller_speed >= 0, rotor_constant, reverse_rotor_constant)
    return k * jnp.abs(propeller_speed) * propeller_speed


def propeller_speed_after(propeller_speed: Array, command: Array, time_constant: Array, t: Array) -> Array:
    """Exact solution of the first-order lag x' = (c - x) / T_p after time t under a held command.

    x(t) = c + (x0 - c) exp(-t / T_p) [rad/s].
    """
    return command + (propeller_speed - command) * jnp.exp(-t / time_constant)


def command_for_thrust(rotor_constant: Array, reverse_rotor_constant: Array, force: Array) -> Array:
    """Propeller-speed command sign(f) sqrt(|f| / k_r) [rad/s] that gives thrust f in steady state, k_r by f's sign."""
    # One expression per sign, then a select: with equal constants (the RexROV 2) each is the single-k
    # expression, which XLA may fold (the demonstrator's constant k) exactly as before the reverse k existed.
    magnitude = jnp.where(force >= 0, jnp.sqrt(jnp.abs(force) / rotor_constant),
                          jnp.sqrt(jnp.abs(force) / reverse_rotor_constant))
    return jnp.sign(force) * magnitude
