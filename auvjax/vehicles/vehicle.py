"""The `Vehicle` value: everything a vehicle file says, built once (`auvjax.vehicles.load_vehicle`) and carried.

A pytree: its physics (`VehicleParams`) are traced, so `EnvParams` carries the vehicle into jitted
code and the domain randomisation can replace them; the rest is static and hashable (tuples and
floats), compared by value, so two loads of one file are equal and share a compiled program. Its
parts are typed: the actuators (an `Actuators` model: a `ThrusterSet`, or a fin vehicle's `FinSet`),
the task's geometry at its scale, the PID's gains, the command lines' defaults, the thrusters'
power curve and every field's source. Nothing needs the file again once it is built; `numbers()`
gives its parsed numbers back for the one job that writes a new file from them (`identify.py`).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, Protocol

import numpy as np
from flax import struct

from auvjax.vehicles.commands import CommandLabels
from auvjax.vehicles.fins import FinSet, fin_set_from_data
from auvjax.vehicles.physics import VehicleParams, max_propeller_command, vehicle_params_from_data

CONFIG_SECTIONS = ("env", "pid", "sac", "train")  # the sections of a file's config_defaults


class Actuators(Protocol):
    """What every actuator model tells the layers above: its kind, its action dimension, its command limit and
    how its commands are named and described (a figure's labels, a message's words, the ONNX contract).

    A model is a frozen dataclass of its static description (`ThrusterSet`, `FinSet`); its traced
    constants live in `VehicleParams` beside the hull's, where the dynamics' term for it reads them.
    A feature that needs to say something about the commands asks the model, never its kind.
    """

    @property
    def kind(self) -> str:
        """The model's name ("thrusters", "fins")."""

    @property
    def count(self) -> int:
        """The action dimension: one command per actuator."""

    @property
    def command_limit(self) -> float:
        """The env clips every command to +-this [the command's unit]."""

    @property
    def command_names(self) -> tuple[str, ...]:
        """One identifier per command, in the action's order ("thruster_0", "rudder"): the ONNX contract's
        and a dive log's command columns (auvjax.identification.log)."""

    @property
    def command_labels(self) -> CommandLabels:
        """How a figure or a message names the commands."""

    def output_contract(self, vehicle: str, max_command: float) -> dict[str, Any]:
        """The ONNX contract's description of the actor's output (`auvjax.export.to_onnx.sidecar`), JSON-able:
        its unit, meaning, limits and signs for `vehicle` (a name) at the action scale `max_command`.
        Its `limit_key` entry holds the limit the env clips a command to."""


@dataclasses.dataclass(frozen=True)
class ThrusterSet:
    """Propeller thrusters: each one's place and axis, the thrust model k_r |x| x and its limits (static)."""

    ids: tuple[str | None, ...]  # (n,) each thruster's name in its source (None: the file names none)
    positions: tuple[tuple[float, float, float], ...]  # (n, 3) body FLU [m]
    rpys: tuple[tuple[float, float, float], ...]  # (n, 3) URDF roll, pitch, yaw of the thrust axis [rad]
    frame: str | None  # the frame the positions are given in (the file's words)
    source: str | None  # where the layout comes from
    rotor_constant: float  # k_r of forward thrust [N/(rad/s)^2]
    reverse_rotor_constant: float  # k_r of reverse thrust [N/(rad/s)^2]
    time_constant: float  # first-order propeller lag [s]
    max_thrust: float  # per-thruster thrust at the command limit [N]
    command_limit: float  # sqrt(max_thrust / k_r), the propeller-speed limit [rad/s]
    kind: str = "thrusters"

    @property
    def count(self) -> int:
        return len(self.ids)

    # What identification may fit besides the hull groups every kind shares (auvjax.identification.parameters):
    # the thruster vehicles' quadratic damping, the rotor constants, a moved centre of gravity (it moves every
    # thruster); no coefficient groups of their own.
    fit_groups: tuple[str, ...] = ("quadratic_damping", "rotor_constant", "center_of_gravity")
    fit_coefficients: tuple[tuple[str, tuple[str, ...]], ...] = ()
    coefficient_file_group: str | None = None

    @property
    def command_names(self) -> tuple[str, ...]:
        """The commands' names in a dive log's header (auvjax.identification.log): thruster_0 .. thruster_<n-1>."""
        return tuple(f"thruster_{i}" for i in range(self.count))

    def with_coefficients(self, params: Any, values: dict[str, Any]) -> Any:
        """No coefficient groups: `params` unchanged."""
        return params

    @property
    def command_labels(self) -> CommandLabels:
        return CommandLabels(ticks=tuple(str(i) for i in range(self.count)), group="thruster", unit="rad/s",
                             action="normalised propeller commands in [-1, 1]", limit_key="thruster_limit_rad_s",
                             output_name="thruster_command")

    def output_contract(self, vehicle: str, max_command: float) -> dict[str, Any]:
        return {
            "unit": "rad/s",
            "meaning": "propeller angular-velocity command of each thruster, max_command_rad_s * tanh(mean): the "
                       "SAC's deterministic (mean) action; the propeller speed x follows it with a first-order lag "
                       "and gives the thrust k_r |x| x along the thruster's axis (k_r: reverse_rotor_constant_k_r for "
                       "x < 0)",
            "vehicle": vehicle,
            "rotor_constant_k_r": self.rotor_constant,
            "reverse_rotor_constant_k_r": self.reverse_rotor_constant,
            "propeller_time_constant_s": self.time_constant,
            "max_command_rad_s": max_command,
            "thruster_limit_rad_s": self.command_limit,
            "limit": "|u| <= max_command_rad_s by construction; the env clips every command to thruster_limit_rad_s",
            "thrusters": [{"index": i, "id": self.ids[i], "position_m": list(self.positions[i]),
                           "rpy_rad": list(self.rpys[i])} for i in range(self.count)],
            "thruster_frame": self.frame, "thruster_source": self.source,
        }


@dataclasses.dataclass(frozen=True)
class TaskGeometry:
    """The waypoint task at the vehicle's scale (world ENU [m]; docs/task.md §2, docs/vehicles.md §3)."""

    start_position: tuple[float, float, float]  # (3,) where every episode starts [m]
    half_width_simple: float  # the simple task's waypoint box half width in x and y [m]
    half_width_hard: float  # the hard task's [m]
    depth_range: tuple[float, float]  # z of the bottom and the surface collision planes, the text box's z [m]
    xy_limit_simple: float  # the simple task's |x|, |y| collision limit [m]
    code_box_step: float  # the published code's box: its grid [m]
    code_box_y_min_abs: float  # its |y| >= this [m]
    code_box_z_range: tuple[float, float]  # its z range [m]

    def half_width(self, task: str) -> float:
        """The waypoint box's half width of `task` ("simple" or "hard") [m]."""
        return {"simple": self.half_width_simple, "hard": self.half_width_hard}[task]


@dataclasses.dataclass(frozen=True)
class PidGains:
    """The MIMO PID's gains, x, y, z, roll, pitch, yaw (auvjax.policies.pid)."""

    kp: tuple[float, ...]  # (6,) [N/m, N m/rad]
    ki: tuple[float, ...]  # (6,) [N/(m s), N m/(rad s)]
    kd: tuple[float, ...]  # (6,) [N s/m, N m s/rad]


@dataclasses.dataclass(frozen=True)
class ConfigDefaults:
    """The settings the vehicle's command lines take unless a preset or a flag gives them, by config section."""

    env: tuple[tuple[str, Any], ...]  # (field, value) of EnvConfig
    pid: tuple[tuple[str, Any], ...]  # of PidConfig
    sac: tuple[tuple[str, Any], ...]  # of SacConfig
    train: tuple[tuple[str, Any], ...]  # of TrainConfig's own fields

    def section(self, name: str) -> dict[str, Any]:
        """One section ("env", "pid", "sac", "train") as a fresh dict."""
        return {key: list(value) if isinstance(value, tuple) else value for key, value in getattr(self, name)}


@dataclasses.dataclass(frozen=True)
class PowerCurve:
    """Electrical power of one thruster against its steady thrust (a file's `power_curve_16V`), one row per force."""

    force: tuple[float, ...]  # (N,) thrust along the thruster axis, strictly ascending [N]
    power: tuple[float, ...]  # (N,) electrical power drawn at that thrust [W]


@struct.dataclass
class Vehicle:
    """One vehicle: its traced physics and, static, everything else its file says."""

    physics: VehicleParams  # the dynamics' constants (traced; auvjax.dynamics.vehicle)
    name: str = struct.field(pytree_node=False)  # for messages: a shipped vehicle's name or the file's path
    actuators: Actuators = struct.field(pytree_node=False)  # a `ThrusterSet`, or a fin vehicle's `FinSet`
    task: TaskGeometry = struct.field(pytree_node=False)
    pid_gains: PidGains | None = struct.field(pytree_node=False)  # None: the file has no `pid` (a fin vehicle)
    config_defaults: ConfigDefaults = struct.field(pytree_node=False)
    power_curve: PowerCurve | None = struct.field(pytree_node=False)  # None: the file publishes none
    sources: tuple[tuple[str, str], ...] = struct.field(pytree_node=False)  # (field, its source) of every number
    document: str = struct.field(pytree_node=False, repr=False)  # the file's numbers as JSON text (`numbers`)
    autopilot_gains: tuple[tuple[str, float], ...] | None = struct.field(pytree_node=False, default=None)
    # (name, value) of a fin vehicle's depth and heading autopilot (auvjax.policies.autopilot); None: no autopilot

    def numbers(self) -> dict[str, Any]:
        """The file's parsed numbers as a fresh dict (the caller may change it)."""
        return json.loads(self.document)


def _frozen(value: Any) -> Any:
    """`value` with every list a tuple (hashable, as a static pytree field must be)."""
    return tuple(_frozen(item) for item in value) if isinstance(value, list) else value


def _thrusters(data: dict[str, Any]) -> ThrusterSet:
    thrusters, rotor = data["thrusters"], data["rotor_constant"]
    return ThrusterSet(
        ids=tuple(t.get("id") for t in thrusters["value"]),
        positions=tuple(_frozen(t["position"]) for t in thrusters["value"]),
        rpys=tuple(_frozen(t["rpy_rad"]) for t in thrusters["value"]),
        frame=thrusters.get("frame"), source=thrusters.get("source"),
        rotor_constant=rotor["value"], reverse_rotor_constant=rotor.get("reverse_value", rotor["value"]),
        time_constant=data["thruster_time_constant"]["value"], max_thrust=data["max_thrust"]["value"],
        command_limit=max_propeller_command(data))


def _task(task: dict[str, Any]) -> TaskGeometry:
    box = task["code_box"]
    return TaskGeometry(start_position=_frozen(task["start_position"]), half_width_simple=task["half_width"]["simple"],
                        half_width_hard=task["half_width"]["hard"], depth_range=_frozen(task["depth_range"]),
                        xy_limit_simple=task["xy_limit_simple"], code_box_step=box["step"],
                        code_box_y_min_abs=box["y_min_abs"], code_box_z_range=_frozen(box["z_range"]))


def _power_curve(data: dict[str, Any] | None, name: str) -> PowerCurve | None:
    """The curve sorted by force; rows of equal force (the dead band's zero-thrust rows) become one point,
    ValueError if they disagree on power."""
    if data is None:
        return None
    table = np.asarray(data["value"], np.float64)
    force, power = (table[:, data["columns"].index(column)] for column in ("force_N", "power_W"))
    unique, first, inverse = np.unique(force, return_index=True, return_inverse=True)
    if not np.array_equal(power[first][inverse], power):
        raise ValueError(f"{name}: power_curve_16V has rows of equal force_N with different power_W")
    return PowerCurve(force=tuple(map(float, unique)), power=tuple(map(float, power[first])))


def vehicle_from_data(data: dict[str, Any], name: str) -> Vehicle:
    """The `Vehicle` of a checked vehicle file's numbers `data`; `name` says which in messages."""
    block = data["config_defaults"]
    defaults = ConfigDefaults(**{section: tuple((key, _frozen(value)) for key, value in block.get(section, {}).items())
                                 for section in CONFIG_SECTIONS})
    gains = data.get("pid")
    autopilot = data.get("autopilot")
    sources = tuple((key, entry["source"]) for key, entry in data.items()
                    if isinstance(entry, dict) and isinstance(entry.get("source"), str))
    pid_gains = None if gains is None else PidGains(kp=_frozen(gains["kp"]), ki=_frozen(gains["ki"]),
                                                    kd=_frozen(gains["kd"]))
    actuators = actuators_from_data(data)
    return Vehicle(physics=vehicle_params_from_data(data, name), name=name, actuators=actuators,
                   task=_task(data["task"]), pid_gains=pid_gains,
                   config_defaults=defaults, power_curve=_power_curve(data.get("power_curve_16V"), name),
                   sources=sources, document=json.dumps(data),
                   autopilot_gains=None if autopilot is None else tuple(
                       (key, float(entry["value"])) for key, entry in autopilot.items() if isinstance(entry, dict)))


def actuators_from_data(data: dict[str, Any]) -> ThrusterSet | FinSet:
    """The actuator model of a vehicle file's numbers `data`: fins if it has a `fins` group, else thrusters."""
    return fin_set_from_data(data) if "fins" in data else _thrusters(data)
