"""The vehicle files: one JSON file per vehicle in this folder, `<name>.json`, found by name.

Each file holds a vehicle's numbers with their sources (docs/vehicles.md): its physics (`mass`,
added mass, damping, buoyancy, thrusters and rotor constants), its PID's gains (`pid`), its task's
geometry (`task`) and its command-line defaults (`config_defaults`). This module is the only
reader of those files: `load_vehicle(name)` builds the `Vehicle` value (auvjax.vehicles.vehicle)
once, and every layer is handed that value from then on. A vehicle is added by adding its file
here: `names()` lists the files present. A vehicle file elsewhere (one that `identify.py` wrote, say) is named by its
path, ending in `.json`, wherever a name is asked for. Every file is checked as it is read (`schema`:
the published `vehicle.schema.json` and the physical rules; docs/vehicle-file.md), a bad one refused with a
`VehicleFileError` of one line.
"""

from __future__ import annotations

import copy
import functools
import json
import os
from importlib import resources
from typing import Any

from auvjax.vehicles.commands import CommandLabels
from auvjax.vehicles.physics import VehicleParams
from auvjax.vehicles.schema import SCHEMA_FILE, VehicleFileError, VehicleFileWarning, check_data
from auvjax.vehicles.vehicle import Actuators, PowerCurve, ThrusterSet, Vehicle, vehicle_from_data

__all__ = ["Actuators", "CommandLabels", "PowerCurve", "ThrusterSet", "Vehicle", "VehicleFileError",
           "VehicleFileWarning", "VehicleParams", "check", "is_path", "load", "load_vehicle", "names"]


@functools.cache  # the files present: package data, listed once
def names() -> tuple[str, ...]:
    """The vehicles shipped with auvjax, by name (the stems of this folder's JSON files), sorted."""
    folder = resources.files(__name__)
    return tuple(sorted(entry.name[: -len(".json")] for entry in folder.iterdir()
                         if entry.name.endswith(".json") and entry.name != SCHEMA_FILE))


@functools.cache  # package data: read and parsed once
def _data(name: str) -> dict[str, Any]:
    if name not in names():
        raise ValueError(f"unknown vehicle {name!r}; choose one of {', '.join(names())}")
    data = json.loads(resources.files(__name__).joinpath(f"{name}.json").read_text(encoding="utf-8"))
    check_data(data, f"vehicle {name}")
    return data


def is_path(name: str) -> bool:
    """Whether `name` names a vehicle file by its path (it ends in .json) rather than a shipped vehicle."""
    return name.endswith(".json")


def _file_data(path: str) -> dict[str, Any]:
    if not os.path.isfile(path):
        raise VehicleFileError(f"vehicle file {path} does not exist")
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise VehicleFileError(f"vehicle file {path} is not readable JSON: {error}") from None
    check_data(data, f"vehicle file {path}")
    return data


def load(name: str) -> dict[str, Any]:
    """The numbers of vehicle `name` (a shipped vehicle, or a file's path ending in .json) as a fresh dict
    (the caller may change it); ValueError naming the choices, or VehicleFileError the file's problem."""
    return _file_data(name) if is_path(name) else copy.deepcopy(_data(name))


@functools.cache  # package data: one value per shipped vehicle
def _shipped_vehicle(name: str) -> Vehicle:
    return vehicle_from_data(_data(name), name)


@functools.lru_cache(maxsize=64)  # a file by its path, once per version of it (the key holds its stat)
def _file_vehicle(path: str, stamp: tuple[int, int]) -> Vehicle:
    return vehicle_from_data(_file_data(path), path)


def load_vehicle(name: str) -> Vehicle:
    """The `Vehicle` of `name` (a shipped vehicle, or a file's path ending in .json); `load`'s errors.

    Built once per process and file version (a rewritten file is read again); equal files give equal values.
    """
    if not is_path(name):
        return _shipped_vehicle(name)
    try:
        stat = os.stat(name)
    except OSError:
        _file_data(name)  # its error names the file
        raise
    return _file_vehicle(name, (stat.st_mtime_ns, stat.st_size))


def check(name: str) -> None:
    """ValueError unless `name` is a shipped vehicle or a readable vehicle file (`load`'s errors)."""
    if is_path(name):
        _file_data(name)
    else:
        _data(name)
