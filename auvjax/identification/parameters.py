"""The parameter groups a fit can free, and a parametrisation that keeps every model physical.

A fit works on one unconstrained vector theta, zero at the start (docs/identification.md §2):
- damping (linear, quadratic) and added mass, rotor constants, buoyancy and mass are positive:
  value = start x exp(theta), so damping only ever removes energy and M = M_RB + M_A stays
  symmetric positive definite (M_A = S M_A0 S with S = diag(exp(theta)), a congruence of the file's
  M_A0: each axis's added mass scales by exp(2 theta), a coupling between two axes by both axes'
  factors; a diagonal M_A is fitted entry by entry);
- the centre of buoyancy, the centre of gravity's move and the current are free: value = start +
  scale x theta.
A positive parameter whose file value is 0 (the BlueROV2 Heavy's sway, roll and yaw linear damping)
starts at 1 % of its group's largest value on the same kind of axis (a zero cannot be scaled).
The body origin is the CoG (auvjax.dynamics), so a centre of gravity moved by d (a payload) moves
every thruster and the centre of buoyancy by -d relative to it: the thrusters' moments lose d x F
(F each thruster's force), and the restoring moment sees the centre of buoyancy at r_B - d (r_B the
fitted or the file's, in the file's frame). The inertia about the new CoG is not refitted.

Which groups a vehicle allows comes from its actuator model (auvjax.vehicles: `ThrusterSet`,
`FinSet`): the hull groups every kind shares (`SHARED_GROUPS`), the model's own of this module's
(`fit_groups`: the thrusters' quadratic damping, rotor constants and moved centre of gravity) and
its coefficient groups (`fit_coefficients`: positive numbers of its file group, such as a fin
vehicle's lift slopes, put back into its traced constants by its `with_coefficients`), and the current.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

from auvjax.dynamics import rigid_body
from auvjax.types import Array
from auvjax.vehicles.physics import FRD_TO_FLU, VehicleParams, vehicle_params_from_data
from auvjax.vehicles.vehicle import FinSet, ThrusterSet, actuators_from_data

AXES = ("u", "v", "w", "p", "q", "r")
GROUPS = ("linear_damping", "quadratic_damping", "added_mass", "rotor_constant", "center_of_buoyancy",
          "center_of_gravity", "buoyancy", "mass", "current")
SHARED_GROUPS = ("linear_damping", "added_mass", "center_of_buoyancy", "buoyancy", "mass", "current")  # every kind's
GROUP_UNITS = {"linear_damping": "N s/m, N m s/rad", "quadratic_damping": "N s^2/m^2, N m s^2/rad^2",
               "added_mass": "kg, kg m^2", "rotor_constant": "N/(rad/s)^2", "center_of_buoyancy": "m",
               "center_of_gravity": "m",
               "buoyancy": "N", "mass": "kg", "current": "m/s"}
POSITION_LABELS = ("x", "y", "z")
FREE_SCALE = {"center_of_buoyancy": 0.01, "center_of_gravity": 0.01, "current": 0.1}  # [m], [m], [m/s] per theta
ZERO_START_FRACTION = 0.01


@dataclasses.dataclass(frozen=True)
class Parameter:
    group: str
    label: str  # e.g. "linear_damping[u]"
    file_value: float  # the vehicle file's value (positive magnitudes for damping; FLU)
    start: float  # where the fit starts (file_value, or a small positive value for a zero)


def _positive_starts(values: np.ndarray) -> np.ndarray:
    starts = values.copy()
    for axes in (slice(0, 3), slice(3, 6)) if values.size == 6 else (slice(None),):
        half = starts[axes]
        floor = ZERO_START_FRACTION * (np.max(half) if np.max(half) > 0 else np.max(values))
        half[half <= 0] = floor
    return starts


def _check_positive_definite(added_mass_flu: np.ndarray) -> None:
    if np.linalg.eigvalsh(added_mass_flu).min() <= 0:
        raise ValueError("the vehicle file's added mass is not positive definite; its fit needs one that is")


def allowed_groups(actuators: ThrusterSet | FinSet) -> tuple[str, ...]:
    """The groups a vehicle of actuator model `actuators` can fit, in the order a fit frees them."""
    native = tuple(group for group in GROUPS[:-1] if group in SHARED_GROUPS or group in actuators.fit_groups)
    return native + tuple(group for group, _ in actuators.fit_coefficients) + ("current",)


def _rotor_values(data: dict) -> np.ndarray:
    rotor = data["rotor_constant"]
    return np.asarray([rotor["value"]] + ([rotor["reverse_value"]] if "reverse_value" in rotor else []))


def _coefficient_values(group: dict, keys: tuple[str, ...]) -> np.ndarray:
    return np.asarray([float(group[key]["value"]) for key in keys])


class Parametrisation:
    """theta (p,) <-> the vehicle of a file with the `groups` freed (the rest as in the file)."""

    def __init__(self, data: dict, groups: tuple[str, ...]):
        self.actuators = actuators_from_data(data)
        allowed = allowed_groups(self.actuators)
        unknown = [group for group in groups if group not in allowed]
        if unknown:
            raise ValueError(f"unknown parameter group(s) {', '.join(unknown)} for a vehicle of "
                             f"{self.actuators.kind}; choose from {', '.join(allowed)}")
        self.groups = tuple(group for group in allowed if group in groups)
        self.coefficients = dict(self.actuators.fit_coefficients)  # group -> the actuator file group's keys
        self.base = vehicle_params_from_data(data)
        self.gravity = float(data["gravity"]["value"])
        base = self.base
        _check_positive_definite(np.asarray(base.added_mass, np.float64))
        coefficient_group = data.get(self.actuators.coefficient_file_group or "", {})
        file_values: dict[str, Callable[[], np.ndarray]] = {
            "linear_damping": lambda: np.asarray(base.linear_damping, np.float64),
            "quadratic_damping": lambda: np.asarray(base.quadratic_damping, np.float64),
            "added_mass": lambda: np.diag(np.asarray(base.added_mass, np.float64)),
            "rotor_constant": lambda: _rotor_values(data),
            "center_of_buoyancy": lambda: np.asarray(base.center_of_buoyancy, np.float64),
            "center_of_gravity": lambda: np.zeros(3),  # the move from the file's body origin
            "buoyancy": lambda: np.asarray([float(base.buoyancy)]),
            "mass": lambda: np.asarray([float(base.mass)]),
            "current": lambda: np.zeros(3),
        }
        for group, keys in self.coefficients.items():
            file_values[group] = functools.partial(_coefficient_values, coefficient_group, keys)
        labels = {"rotor_constant": ("forward", "reverse"),
                  "center_of_buoyancy": POSITION_LABELS, "center_of_gravity": POSITION_LABELS,
                  "current": POSITION_LABELS, "buoyancy": ("B",), "mass": ("m",), **self.coefficients}
        self.parameters: list[Parameter] = []
        self.slices: dict[str, slice] = {}
        for group in self.groups:
            values = file_values[group]()
            starts = values if group in FREE_SCALE else _positive_starts(values)
            first = len(self.parameters)
            for label, value, start in zip(labels.get(group, AXES)[: values.size], values, starts, strict=True):
                self.parameters.append(Parameter(group, f"{group}[{label}]", float(value), float(start)))
            self.slices[group] = slice(first, len(self.parameters))
        self.starts = np.asarray([parameter.start for parameter in self.parameters])

    @property
    def size(self) -> int:
        return len(self.parameters)

    def values(self, theta: Array) -> Array:
        """The parameters' physical values (p,) at theta, in `parameters` order."""
        out = []
        for group in self.groups:
            piece, start = theta[self.slices[group]], jnp.asarray(self.starts[self.slices[group]], jnp.float32)
            if group in FREE_SCALE:
                out.append(start + FREE_SCALE[group] * piece)
            elif group == "added_mass":
                out.append(jnp.diag(self._added_mass(piece)))
            else:
                out.append(start * jnp.exp(piece))
        return jnp.concatenate(out) if out else jnp.zeros((0,), jnp.float32)

    def _added_mass(self, piece: Array) -> Array:
        scale = jnp.exp(piece)  # M_A = S M_A0 S, S = diag(scale): a congruence, so M_A stays positive definite
        return scale[:, None] * self.base.added_mass * scale[None, :]

    def vehicle(self, theta: Array) -> tuple[VehicleParams, Array]:
        """(the vehicle at theta, the world-frame current (3,) [m/s]) for the dynamics."""
        params, current = self.base, jnp.zeros(3, jnp.float32)
        values = self.values(theta)
        get = lambda group: values[self.slices[group]]
        for group in self.groups:
            if group == "linear_damping":
                params = dataclasses.replace(params, linear_damping=get(group))
            elif group == "quadratic_damping":
                params = dataclasses.replace(params, quadratic_damping=get(group))
            elif group == "added_mass":
                params = dataclasses.replace(params, added_mass=self._added_mass(theta[self.slices[group]]))
            elif group == "rotor_constant":
                k = get(group)
                params = dataclasses.replace(params, rotor_constant=k[0], reverse_rotor_constant=k[-1])
            elif group == "center_of_buoyancy":
                params = dataclasses.replace(params, center_of_buoyancy=get(group))
            elif group == "center_of_gravity":  # after center_of_buoyancy (GROUPS' order): both move by -d
                params = moved_center_of_gravity(params, get(group))
            elif group == "buoyancy":
                params = dataclasses.replace(params, buoyancy=get(group)[0])
            elif group == "mass":
                mass = get(group)[0]
                params = dataclasses.replace(params, mass=mass, weight=mass * self.gravity)
            elif group in self.coefficients:
                params = self.actuators.with_coefficients(params, dict(zip(self.coefficients[group], get(group),
                                                                           strict=True)))
            else:
                current = get(group)
        mass_matrix = rigid_body.rigid_body_mass_matrix(params.mass, params.inertia) + params.added_mass
        return dataclasses.replace(params, mass_matrix_inv=jnp.linalg.inv(mass_matrix)), current


    def file_fields(self, theta: np.ndarray, data: dict, groups: tuple[str, ...] | None = None) -> dict[str, object]:
        """The vehicle file's stored `value`s of the fitted `groups` (default: all) at theta, by field, in the
        file's conventions (damping stored negative, added mass in the FRD frame, buoyancy as a volume, a moved
        centre of gravity as the thrusters' and the centre of buoyancy's positions about it); the current is
        not a property of the vehicle and is left out; an actuator model's coefficient is keyed by its path,
        GROUP.KEY (the file's `fins` group's `rudder_lift_slope`: fins.rudder_lift_slope)."""
        values = np.asarray(self.values(jnp.asarray(theta, jnp.float32)), np.float64)
        groups = self.groups if groups is None else tuple(group for group in self.groups if group in groups)
        fields: dict[str, object] = {}
        for group in groups:
            piece = values[self.slices[group]]
            if group in ("linear_damping", "quadratic_damping"):
                fields[group] = [-float(v) for v in piece]
            elif group == "added_mass":
                flu = np.asarray(self._added_mass(jnp.asarray(theta[self.slices[group]], jnp.float32)), np.float64)
                fields[group] = np.round(FRD_TO_FLU @ flu @ FRD_TO_FLU, 6).tolist()
            elif group == "rotor_constant":  # the file's keys: value (x >= 0), reverse_value (x < 0)
                fields[group] = dict(zip(("value", "reverse_value"), (float(v) for v in piece), strict=False))
            elif group == "center_of_buoyancy":
                fields[group] = [float(v) for v in piece]
            elif group == "center_of_gravity":
                center_of_buoyancy = np.asarray(fields.get("center_of_buoyancy", data["center_of_buoyancy"]["value"]))
                fields["center_of_buoyancy"] = [float(v) for v in center_of_buoyancy - piece]
                fields["thrusters"] = [{**t, "position": [float(v) for v in np.asarray(t["position"]) - piece]}
                                       for t in data["thrusters"]["value"]]
            elif group == "buoyancy":
                density, gravity = float(data["fluid_density"]["value"]), float(data["gravity"]["value"])
                fields["volume"] = float(piece[0]) / (density * gravity)
            elif group == "mass":
                fields[group] = float(piece[0])
            elif group in self.coefficients:
                for key, value in zip(self.coefficients[group], piece, strict=True):
                    fields[f"{self.actuators.coefficient_file_group}.{key}"] = float(value)
        return fields

    def fields_of(self, group: str) -> tuple[str, ...]:
        """The file fields (`file_fields`' keys) that fitting `group` writes."""
        if group in self.coefficients:
            return tuple(f"{self.actuators.coefficient_file_group}.{key}" for key in self.coefficients[group])
        return {"buoyancy": ("volume",), "center_of_gravity": ("thrusters", "center_of_buoyancy")}.get(group, (group,))


def moved_center_of_gravity(params: VehicleParams, move: Array) -> VehicleParams:
    """`params` about a centre of gravity moved by `move` (3,) [m, body FLU]: every thruster and the centre of
    buoyancy sit `move` nearer (TAM column [a; (p - d) x a] = [a; p x a - d x a]); mass and inertia unchanged."""
    force = params.tam[:3]
    moment = params.tam[3:] - jnp.cross(move, force.T).T
    return dataclasses.replace(params, tam=jnp.concatenate([force, moment]),
                               center_of_buoyancy=params.center_of_buoyancy - move)
