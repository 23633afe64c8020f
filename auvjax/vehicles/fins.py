"""Control surfaces and a propeller: the actuator model of a torpedo AUV (the REMUS 100), static and traced parts.

A vehicle file with a `fins` group is steered by a rudder and stern planes and driven by one
propeller (Fossen 2021, §8.4.2). Its action is three commands, each a fraction in [-1, 1] of its
actuator's full scale: the rudder angle (of `rudder_max`), the stern-plane angle (of
`stern_max`) and the propeller speed (of `propeller_max`). Every command therefore shares one
limit (1) and one action scale, as a thruster's does; `FinSet.full_scale` turns an action into
physical units (rad, rad, rad/s) and the dynamics (auvjax.dynamics.fins) do the same. Each
actuator follows its command through a first-order lag (`time_constants`), so a deflection never
leaves its +-limit. The traced constants are `FinParams`, which `VehicleParams.fins` carries.
`FinSet` also tells the layers above how to name the commands (`command_names`, `command_labels`)
and what the exported actor's output is (`output_contract`: units, full scales, signs).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax.types import Array
from auvjax.vehicles.commands import CommandLabels

ACTUATOR_NAMES = ("rudder", "stern_planes", "propeller")  # the order of a fin vehicle's commands
ACTUATOR_UNITS = ("rad", "rad", "rad/s")  # each command times its full scale is in this unit
ACTUATOR_SIGNS = (  # Fossen (2021) §8.4.2's signs, as auvjax.dynamics.fins applies them (tests/dynamics/test_fins.py)
    "positive pushes the tail to port and turns the vehicle to starboard (clockwise seen from above)",
    "positive lifts the tail and pitches the nose down",
    "positive turns the propeller ahead: thrust forward",
)
COMMAND_UNIT = "fraction of full scale"  # a command is this; times its actuator's full scale, ACTUATOR_UNITS


@struct.dataclass
class FinParams:
    """A fin vehicle's actuator and hull-lift constants (body FRD as in Fossen 2021, SI units; all traced)."""

    full_scale: Array  # (3,) rudder and stern-plane limits [rad], propeller speed limit [rad/s]
    time_constants: Array  # (3,) first-order lags of rudder, stern planes, propeller [s]
    fluid_density: Array  # () rho [kg/m^3]
    rudder_area: Array  # () A_r, both rudder fins [m^2]
    rudder_lift_slope: Array  # () CL_delta_r [1/rad]
    rudder_x: Array  # () x of the rudder's centre of pressure, body [m]
    stern_area: Array  # () A_s, both stern planes [m^2]
    stern_lift_slope: Array  # () CL_delta_s [1/rad]
    stern_x: Array  # () x of the stern planes [m]
    hull_area: Array  # () S, the hull's lift and drag reference area [m^2]
    hull_drag_coefficient: Array  # () CD_0 on S at zero angle of attack [-]
    hull_lift_slope: Array  # () CL_alpha of the hull as a low-aspect wing [1/rad]
    hull_induced_drag: Array  # () 1 / (pi e AR): induced drag CL^2 times this [-]
    length: Array  # () L, the hull's length for the cross-flow strips [m]
    crossflow_draft: Array  # () T, the strips' height (the diameter) [m]
    crossflow_drag_coefficient: Array  # () the 2-D cross-flow drag coefficient Cd_2D [-]
    damping_fade: Array  # () surge and sway linear damping scale by exp(-this * U_r) [s/m]
    propeller_diameter: Array  # () D [m]
    kt_zero: Array  # () K_T at advance ratio 0 [-]
    kt_max: Array  # () K_T at advance_max [-]
    kq_zero: Array  # () K_Q at advance ratio 0 [-]
    kq_max: Array  # () K_Q at advance_max [-]
    advance_max: Array  # () J_a at full speed, the end of the linear K_T, K_Q fit [-]
    wake_fraction: Array  # () w: the advance speed is (1 - w) U_r [-]
    thrust_deduction: Array  # () t: the hull feels (1 - t) of the thrust [-]
    roll_torque_fraction: Array  # () the share of the shaft torque that rolls the hull [-]


@dataclasses.dataclass(frozen=True)
class FinSet:
    """The static description of a rudder, stern planes and a propeller (the `Actuators` of a fin vehicle)."""

    full_scale: tuple[float, float, float]  # command 1 is this: rudder, stern planes [rad], propeller [rad/s]
    time_constants: tuple[float, float, float]  # their first-order lags [s]
    source: str | None  # where the model comes from
    names: tuple[str, ...] = ACTUATOR_NAMES
    units: tuple[str, ...] = ACTUATOR_UNITS
    kind: str = "fins"
    command_limit: float = 1.0  # every command is a fraction of its full scale

    @property
    def count(self) -> int:
        return len(self.names)

    # What identification may fit (auvjax.identification.parameters, docs/identification.md §6): the hull groups
    # every kind shares, besides these, and the fins group's coefficients by group (each positive). The
    # thruster model's groups (quadratic damping, rotor constant, a moved CoG) are not this model's terms.
    fit_groups: tuple[str, ...] = ()
    fit_coefficients: tuple[tuple[str, tuple[str, ...]], ...] = (
        ("fin_lift", ("rudder_lift_slope", "stern_lift_slope")),
        ("hull_drag", ("hull_drag_coefficient", "crossflow_drag_coefficient")),
        ("hull_lift", ("hull_lift_slope",)),
    )
    coefficient_file_group: str | None = "fins"  # the vehicle file's group that holds the coefficients

    @property
    def command_names(self) -> tuple[str, ...]:
        """The commands' names in a dive log's header (auvjax.identification.log)."""
        return self.names

    def with_coefficients(self, params: Any, values: dict[str, Any]) -> Any:
        """`params` (a `VehicleParams` with fins) with the fins' coefficients `values` (by FinParams field)."""
        return dataclasses.replace(params, fins=dataclasses.replace(params.fins, **values))

    @property
    def command_labels(self) -> CommandLabels:
        ticks = tuple(name.replace("_", " ") for name in self.names)
        return CommandLabels(ticks=ticks, group="actuator", unit=COMMAND_UNIT, limit_key="command_limit",
                             output_name="actuator_command",
                             action=f"{', '.join(ticks)} commands, each a fraction in [-1, 1] of its full scale")

    def output_contract(self, vehicle: str, max_command: float) -> dict[str, Any]:
        return {
            "unit": COMMAND_UNIT,
            "meaning": "each actuator's command as a fraction of its full scale, max_command_rad_s * tanh(mean): the "
                       "SAC's deterministic (mean) action; the actuator's setpoint is the command times its "
                       "full_scale (in its unit), which the rudder angle, the stern-plane angle and the propeller "
                       "speed each follow with a first-order lag",
            "vehicle": vehicle,
            "max_command_rad_s": max_command,
            "command_limit": self.command_limit,
            "limit": "|u| <= max_command_rad_s by construction; the env clips every command to command_limit (the "
                     "actuator's full scale), so no setpoint leaves +-full_scale",
            "actuators": [{"index": i, "name": name, "unit": unit, "full_scale": scale,
                           "full_scale_readable": _readable(scale, unit), "time_constant_s": lag, "sign": sign}
                          for i, (name, unit, scale, lag, sign) in enumerate(zip(
                              self.names, self.units, self.full_scale, self.time_constants, ACTUATOR_SIGNS,
                              strict=True))],
            "actuator_source": self.source,
        }


def _readable(value: float, unit: str) -> str:
    """A full scale in the unit people quote it in: an angle in degrees, a propeller speed in rpm."""
    if unit == "rad":
        return f"{math.degrees(value):.4g} deg"
    if unit == "rad/s":
        return f"{value * 60.0 / (2.0 * math.pi):.4g} rpm"
    return f"{value:.4g} {unit}"


def _number(group: dict[str, Any], key: str) -> float:
    return float(group[key]["value"])


def fin_set_from_data(data: dict[str, Any]) -> FinSet:
    """The `FinSet` of a vehicle file's numbers `data` (it has a `fins` group)."""
    fins = data["fins"]
    full = (_number(fins, "rudder_max"), _number(fins, "stern_max"), _number(fins, "propeller_max"))
    lags = (_number(fins, "fin_time_constant"),) * 2 + (_number(fins, "propeller_time_constant"),)
    return FinSet(full_scale=full, time_constants=lags, source=fins.get("source"))


def fin_params_from_data(data: dict[str, Any]) -> FinParams:
    """The traced `FinParams` of a vehicle file's numbers `data` (it has a `fins` group)."""
    fins, static = data["fins"], fin_set_from_data(data)
    f32 = lambda x: jnp.asarray(x, dtype=jnp.float32)
    keys = [field.name for field in dataclasses.fields(FinParams)
            if field.name not in ("full_scale", "time_constants", "fluid_density")]
    return FinParams(full_scale=f32(np.asarray(static.full_scale)),
                     time_constants=f32(np.asarray(static.time_constants)),
                     fluid_density=f32(data["fluid_density"]["value"]),
                     **{key: f32(_number(fins, key)) for key in keys})
