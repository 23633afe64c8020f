"""`VehicleParams`: a vehicle's physical constants as a pytree, built from a vehicle file's numbers.

Here, beside the files, because the `Vehicle` value (auvjax.vehicles.vehicle) carries them; the
dynamics (auvjax.dynamics.vehicle) integrate them. Frames: body FLU, SI units. Every constant is a
traced field, so `vmap` over `VehicleParams` randomises the vehicle without recompiling.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax.types import Array
from auvjax.vehicles.fins import FinParams, fin_params_from_data
from auvjax.vehicles.geometry import allocation_matrix

# FRD (SNAME) <-> FLU conversion of a 6-vector: y and z axes flip (docs/vehicle.md §0).
FRD_TO_FLU = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


@struct.dataclass
class VehicleParams:
    """Physical constants of one vehicle (body frame FLU, SI units)."""

    mass: Array  # () rigid-body mass [kg]
    inertia: Array  # (3,3) inertia about the CoG [kg m^2]
    added_mass: Array  # (6,6) M_A, symmetrised [kg, kg m, kg m^2]
    mass_matrix_inv: Array  # (6,6) (M_RB + M_A)^-1
    linear_damping: Array  # (6,) positive linear damping coefficients [N s/m, N m s/rad]
    quadratic_damping: Array  # (6,) positive quadratic coefficients [N s^2/m^2, N m s^2/rad^2]
    weight: Array  # () m g [N]
    buoyancy: Array  # () rho g V when fully submerged [N]
    center_of_buoyancy: Array  # (3,) r_b [m]
    buoyancy_box_height: Array  # () height used for partial submergence [m]
    tam: Array  # (6, n) thruster allocation matrix, per newton, n thrusters
    rotor_constant: Array  # () k_r, thrust = k_r |x| x for x >= 0 [N/(rad/s)^2]
    reverse_rotor_constant: Array  # () k_r for x < 0 (a propeller weaker in reverse; = rotor_constant if not)
    thruster_time_constant: Array  # () first-order propeller lag [s]
    max_propeller_command: Array  # () thrusters' limit on a propeller-speed command [rad/s]; a fin vehicle's 1
    fins: FinParams | None = None  # a fin vehicle's rudder, stern planes, propeller and hull lift; None: thrusters


def rigid_body_mass_matrix(mass: float, inertia: np.ndarray) -> np.ndarray:
    """M_RB (6,6) about the CoG (r_g = 0) in the body frame, float64 (Fossen 2021, eq. 3.44)."""
    matrix = np.zeros((6, 6))
    matrix[:3, :3], matrix[3:, 3:] = mass * np.eye(3), inertia
    return matrix


def max_propeller_command(data: dict[str, Any]) -> float:
    """The thrusters' limit on a propeller-speed command of a vehicle file's numbers, sqrt(max_thrust / k_r) [rad/s].

    The RexROV 2 (about 240.85): the UUV Simulator's only limit on its thrusters is its thruster
    manager's per-thruster max_thrust of 1540 N (docs/vehicle.md §3-4: Gazebo's thruster plugin
    clamps nothing); as a command that is the propeller speed whose steady thrust k_r x|x| is 1540 N.
    The BlueROV2 Heavy (about 372.2): the T200's forward thrust at full command (docs/vehicles.md).
    """
    return float(np.sqrt(data["max_thrust"]["value"] / data["rotor_constant"]["value"]))


def vehicle_params_from_data(data: dict[str, Any], name: str = "vehicle") -> VehicleParams:
    """`VehicleParams` of a vehicle file's numbers `data` (`vehicles.load`'s dict), `name` for errors.

    Added mass and damping are given in the FRD (SNAME) frame, damping with SNAME's negative sign
    (docs/vehicles.md). M_A is symmetrised: the RexROV 2's source has (Z, r) = 10.774 against
    (N, w) = 10.775, and a symmetric M_A is what Fossen's energy arguments need.
    """
    value = lambda field: np.asarray(data[field]["value"], dtype=np.float64)
    mass, inertia = float(value("mass")), value("inertia")
    if np.any(value("center_of_gravity") != 0.0):
        raise ValueError(f"{name}: the rigid-body terms assume the body origin at the CoG (r_g = 0)")
    added_mass_frd = value("added_mass")
    added_mass = FRD_TO_FLU @ (0.5 * (added_mass_frd + added_mass_frd.T)) @ FRD_TO_FLU
    mass_matrix = rigid_body_mass_matrix(mass, inertia) + added_mass
    gravity = float(value("gravity"))
    weight = mass * gravity
    buoyancy = float(value("fluid_density")) * gravity * float(value("volume"))
    thrusters = data["thrusters"]["value"]
    tam = allocation_matrix([t["position"] for t in thrusters], [t["rpy_rad"] for t in thrusters])
    rotor = data["rotor_constant"]
    f32 = lambda x: jnp.asarray(x, dtype=jnp.float32)
    return VehicleParams(
        mass=f32(mass),
        inertia=f32(inertia),
        added_mass=f32(added_mass),
        mass_matrix_inv=f32(np.linalg.inv(mass_matrix)),
        # Source coefficients are stored negative (D = -D_lin - ...); diagonal, so T D T = D.
        linear_damping=f32(-value("linear_damping")),
        quadratic_damping=f32(-value("quadratic_damping")),
        weight=f32(weight),
        buoyancy=f32(buoyancy),
        center_of_buoyancy=f32(value("center_of_buoyancy")),
        buoyancy_box_height=f32(value("buoyancy_box_height")),
        tam=f32(tam),
        rotor_constant=f32(rotor["value"]),
        reverse_rotor_constant=f32(rotor.get("reverse_value", rotor["value"])),
        thruster_time_constant=f32(value("thruster_time_constant")),
        # A fin vehicle's commands are fractions of each actuator's full scale (auvjax.vehicles.fins).
        max_propeller_command=f32(1.0 if "fins" in data else max_propeller_command(data)),
        fins=fin_params_from_data(data) if "fins" in data else None,
    )


def neutrally_buoyant(params: VehicleParams) -> VehicleParams:
    """The same vehicle with its buoyancy equal to its weight (B = W): at rest and upright it stays at rest."""
    return dataclasses.replace(params, buoyancy=params.weight)
