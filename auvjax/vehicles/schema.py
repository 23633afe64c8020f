"""What a vehicle file must hold (`vehicle.schema.json`, shipped beside the files) and its physical checks.

`check_data(data, where)` raises `VehicleFileError`, one line naming the file, the key path and the
rule (`vehicle file my.json: mass.value must be > 0 [kg], got -5`). It reads the published JSON
Schema itself, a small subset of it (type, required, properties, items, minItems, maxItems and the
four bounds; `x-unit` names a number's unit), so the schema is the one statement of the types,
shapes and bounds; every number must be finite. Then what a schema cannot say: inertia and the mass
matrix M_RB + M_A symmetric positive definite, added mass symmetric, the body origin at the CoG,
and an allocation matrix of rank 6 (a file with `"fully_actuated": false` gets a warning instead); a
fin vehicle (a `fins` group) has one thruster, its propeller, and says `"fully_actuated": false`.
docs/vehicle-file.md describes every field.
"""

from __future__ import annotations

import functools
import json
import math
import warnings
from importlib import resources
from typing import Any

import numpy as np

from auvjax.vehicles.geometry import allocation_matrix
from auvjax.vehicles.physics import FRD_TO_FLU, rigid_body_mass_matrix

SCHEMA_FILE = "vehicle.schema.json"
SYMMETRY_TOLERANCE = 1e-4  # of the matrix's largest entry: the RexROV 2's source rounds (Z, r) and (N, w) apart
_BOUNDS = {"exclusiveMinimum": (">", float.__gt__), "minimum": (">=", float.__ge__),
           "exclusiveMaximum": ("<", float.__lt__), "maximum": ("<=", float.__le__)}


class VehicleFileError(ValueError):
    """A vehicle file breaks its schema or a physical rule (the message names the file, the key and the rule)."""


class VehicleFileWarning(UserWarning):
    """A vehicle file is accepted with a caveat (an underactuated vehicle that says it is)."""


@functools.cache  # package data: read and parsed once
def schema() -> dict[str, Any]:
    """The published JSON Schema of a vehicle file (auvjax/vehicles/vehicle.schema.json)."""
    return json.loads(resources.files(__package__).joinpath(SCHEMA_FILE).read_text(encoding="utf-8"))


def _describe(node: dict[str, Any], plural: bool = False) -> str:
    """What a value of schema `node` must be, in words ("a list of 3 finite numbers")."""
    kind, s = node.get("type"), "s" if plural else ""
    if kind == "array":
        count = node.get("minItems") if node.get("minItems") == node.get("maxItems") else None
        return f"list{s} of {count or 'one or more'} {_describe(node['items'], plural=True)}"
    if kind == "object":
        if "value" in node.get("properties", {}):
            return f"{{value, unit, source}} group{s}"
        return f"mapping{s} of {', '.join(node['required'])}" if node.get("required") else f"mapping{s}"
    words = {"number": f"finite number{s}", "integer": f"integer{s}", "string": f"string{s}",
             "boolean": "true or false"}
    return words[str(kind)]


def _article(words: str) -> str:
    return words if words.startswith("true") else f"a {words}"


def _fits(value: Any, kind: str) -> bool:
    if kind == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    types = {"integer": int, "string": str, "boolean": bool, "array": list, "object": dict}
    return isinstance(value, types[kind]) and (kind != "integer" or not isinstance(value, bool))


def _shown(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return "NaN" if isinstance(value, float) and math.isnan(value) else repr(value)


def _check(value: Any, node: dict[str, Any], path: str) -> None:
    """VehicleFileError at the first place where `value` breaks schema `node` (`path` its key path)."""
    kind, label = node["type"], path or "the file"
    unit = f" [{node['x-unit']}]" if node.get("x-unit") else ""
    if not _fits(value, kind):
        raise VehicleFileError(f"{label} must be {_article(_describe(node))}{unit}, got {_shown(value)}")
    for keyword, (sign, holds) in _BOUNDS.items():
        if keyword in node and not holds(float(value), float(node[keyword])):
            raise VehicleFileError(f"{path} must be {sign} {node[keyword]}{unit}, got {_shown(value)}")
    if kind == "array":
        low, high = node.get("minItems", 0), node.get("maxItems", math.inf)
        if not low <= len(value) <= high:
            raise VehicleFileError(f"{path} must be {_article(_describe(node))}, got {_shown(value)}")
        for index, item in enumerate(value):
            _check(item, node["items"], f"{path}[{index}]")
    if kind == "object":
        missing = [key for key in node.get("required", ()) if key not in value]
        if missing:
            raise VehicleFileError(f"{path + ' ' if path else ''}lacks {', '.join(missing)}"
                                   + ("" if path else "; start from a shipped vehicle's file"))
        for key, child in node.get("properties", {}).items():
            if key in value:
                _check(value[key], child, f"{path}.{key}" if path else key)


def _check_symmetric(matrix: np.ndarray, path: str) -> None:
    gap = np.abs(matrix - matrix.T)
    if gap.max() > SYMMETRY_TOLERANCE * np.abs(matrix).max():
        i, j = np.unravel_index(int(np.argmax(gap)), gap.shape)
        raise VehicleFileError(f"{path} must be symmetric, got [{i}][{j}] = {matrix[i, j]:g} and "
                               f"[{j}][{i}] = {matrix[j, i]:g}")


def _check_positive_definite(matrix: np.ndarray, path: str, unit: str) -> None:
    smallest = float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min())
    if not smallest > 0.0:
        raise VehicleFileError(f"{path} must be positive definite, its smallest eigenvalue is {smallest:g} [{unit}]")


def _check_physics(data: dict[str, Any], where: str) -> None:
    """The rules a schema cannot state (see the module's docstring); `where` names the file in a warning."""
    value = lambda field: np.asarray(data[field]["value"], dtype=np.float64)
    if np.any(value("center_of_gravity") != 0.0):
        raise VehicleFileError("center_of_gravity.value must be [0, 0, 0] (the rigid-body terms take the body "
                               f"origin at the CoG), got {data['center_of_gravity']['value']}")
    inertia, added_mass = value("inertia"), value("added_mass")
    _check_symmetric(inertia, "inertia.value")
    _check_positive_definite(inertia, "inertia.value", "kg m^2")
    _check_symmetric(added_mass, "added_mass.value")
    mass_matrix = rigid_body_mass_matrix(float(value("mass")), inertia) + FRD_TO_FLU @ added_mass @ FRD_TO_FLU
    _check_positive_definite(mass_matrix,
                             "added_mass.value: the mass matrix M_RB + M_A", "kg, kg m, kg m^2")
    thrusters = data["thrusters"]["value"]
    if "fins" in data:  # steered by its fins (auvjax.vehicles.fins): the thrusters group is its propeller alone
        if len(thrusters) != 1 or data.get("fully_actuated", True):
            raise VehicleFileError("fins: a fin vehicle has one thruster, its propeller, and says "
                                   "\"fully_actuated\": false")
        return
    tam = allocation_matrix([t["position"] for t in thrusters], [t["rpy_rad"] for t in thrusters])
    rank = int(np.linalg.matrix_rank(tam))
    if rank < 6:
        what = (f"thrusters.value: the allocation matrix has rank {rank} < 6, the thrusters cannot push on every "
                "axis")
        if data.get("fully_actuated", True):
            raise VehicleFileError(f"{what} (a vehicle meant to be underactuated says \"fully_actuated\": false)")
        warnings.warn(f"{where}: {what}; the PID allocates by the pseudo-inverse", VehicleFileWarning, stacklevel=4)


def check_data(data: Any, where: str) -> None:
    """VehicleFileError `<where>: <key path> <rule>` unless `data` (a parsed vehicle file) passes the schema
    and the physical checks."""
    try:
        _check(data, schema(), "")
        _check_physics(data, where)
    except VehicleFileError as error:
        raise VehicleFileError(f"{where}: {error}") from None
