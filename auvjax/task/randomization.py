"""Domain randomisation of the vehicle: each episode flies its own copy of the vehicle, drawn at reset.

Seven groups of the vehicle's parameters are scaled by a factor drawn uniform in [1 - r, 1 + r]
per episode, r the group's relative range (`EnvConfig.randomize_*`; 0 = the nominal value):

- mass: rigid-body mass and inertia (M_RB, C_RB); the weight stays nominal, so that the net
  buoyancy is set by `buoyancy` alone (at 1863 kg, 10 % of the mass is 1800 N of weight, more
  than one thruster's 1540 N);
- added_mass: M_A (and C_A); damping: linear and quadratic damping;
- buoyancy: B (1 % of B is about 180 N, so small ranges are the realistic ones);
- center_of_buoyancy: the vector r_b (the metacentric height that rights roll and pitch);
- thruster_gain: the rotor constants k_r (thrust = k_r |x| x, both signs; the controllers' thrust
  limit stays the nominal one, 240.85 rad/s on the RexROV 2, as a thruster manager that does not
  know the true k_r);
- thruster_lag: the propeller time constant.

M = M_RB + M_A is inverted per episode. The controllers keep the nominal model (the PID's
allocation and gains are those of the nominal vehicle). The factors come from a Threefry draw
keyed by the bits of the episode's own first two waypoint uniforms, so randomisation adds no
draw to the task's layout (`auvjax.task.random_numbers`) and, with every range 0, the env is the nominal one
exactly (the state then carries no vehicle of its own).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from auvjax.config import RANDOMIZE_FIELDS
from auvjax.dynamics import rigid_body
from auvjax.dynamics.vehicle import VehicleParams
from auvjax.task import random_numbers
from auvjax.types import Array

GROUPS = tuple(name.removeprefix("randomize_") for name in RANDOMIZE_FIELDS)


def draw_factors(key_uniforms: Array, ranges: Array) -> Array:
    """(7,) factors 1 + r (2 u - 1), u from a Threefry draw keyed by the bits of two uniforms (2,)."""
    key = jax.lax.bitcast_convert_type(key_uniforms.astype(jnp.float32), jnp.uint32)
    return 1.0 + ranges * (2.0 * random_numbers.uniform(key, len(GROUPS)) - 1.0)


def perturbed_vehicle(nominal: VehicleParams, factors: Array) -> VehicleParams:
    """The vehicle with each group of GROUPS scaled by its factor (7,); the mass matrix re-inverted."""
    mass_f, added_f, damping_f, buoyancy_f, cob_f, gain_f, lag_f = (factors[i] for i in range(len(GROUPS)))
    mass, inertia, added_mass = nominal.mass * mass_f, nominal.inertia * mass_f, nominal.added_mass * added_f
    mass_matrix = jnp.asarray(rigid_body.rigid_body_mass_matrix(mass, inertia)) + added_mass
    return dataclasses.replace(
        nominal,
        mass=mass, inertia=inertia, added_mass=added_mass, mass_matrix_inv=jnp.linalg.inv(mass_matrix),
        linear_damping=nominal.linear_damping * damping_f, quadratic_damping=nominal.quadratic_damping * damping_f,
        buoyancy=nominal.buoyancy * buoyancy_f, center_of_buoyancy=nominal.center_of_buoyancy * cob_f,
        rotor_constant=nominal.rotor_constant * gain_f, reverse_rotor_constant=nominal.reverse_rotor_constant * gain_f,
        thruster_time_constant=nominal.thruster_time_constant * lag_f,
    )
