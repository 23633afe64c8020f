"""The vehicle files: one JSON file per vehicle in this folder, `<name>.json`, found by name.

Each file holds a vehicle's numbers with their sources (docs/vehicles.md): its physics (`mass`,
added mass, damping, buoyancy, thrusters and rotor constants: auvjax.dynamics.vehicle), its PID's
gains (`pid`: auvjax.policies.pid), its task's geometry (`task`: auvjax.task.params) and its
command-line defaults (`config_defaults`: auvjax.config). This module is the only reader of
those files; every layer asks it. A vehicle is added by adding its file here: `names()` lists
the files present.
"""

from __future__ import annotations

import copy
import functools
import json
from importlib import resources
from typing import Any


@functools.cache  # the files present: package data, listed once
def names() -> tuple[str, ...]:
    """The vehicles shipped with auvjax, by name (the stems of this folder's JSON files), sorted."""
    folder = resources.files(__name__)
    return tuple(sorted(entry.name[: -len(".json")] for entry in folder.iterdir() if entry.name.endswith(".json")))


@functools.cache  # package data: read and parsed once
def _data(name: str) -> dict[str, Any]:
    if name not in names():
        raise ValueError(f"unknown vehicle {name!r}; choose one of {', '.join(names())}")
    return json.loads(resources.files(__name__).joinpath(f"{name}.json").read_text(encoding="utf-8"))


def load(name: str) -> dict[str, Any]:
    """The numbers of vehicle `name` as a fresh dict (the caller may change it); ValueError naming the choices."""
    return copy.deepcopy(_data(name))
