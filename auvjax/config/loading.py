"""Configs from dicts and YAML files, unknown keys refused by name, and the migrations of old run folders."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any

import yaml

from auvjax.config.checks import ConfigError, type_hints
from auvjax.config.learning import TrainConfig


def from_dict(cls: type, data: dict[str, Any], where: str = "config"):
    """Build a (nested) config dataclass from a dict, rejecting unknown keys by name."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    data = _without_retired_fields(cls, data, where)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"unknown key(s) in {where}: {', '.join(unknown)}; valid keys: {', '.join(fields)}")
    kwargs = {}
    hints = type_hints(cls)
    for name, value in data.items():
        factory = fields[name].default_factory
        default = factory() if callable(factory) else None
        if dataclasses.is_dataclass(default):
            kwargs[name] = from_dict(type(default), value, f"{where}.{name}")
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        elif isinstance(value, str) and float in (hints[name], *typing.get_args(hints[name])):
            kwargs[name] = _number(value)  # YAML 1.1 reads 3e-4 (no dot) as a string
        else:
            kwargs[name] = value
    return cls(**kwargs)


# Fields older run folders' config.json may hold: read while at their default (empty), else a
# clear error. Their values varied with the seed (member i: seed + i and value i); TrainConfig.grid
# replaced them with settings x seeds.
_RETIRED_FIELDS = {"TrainConfig": {"alpha_per_seed": "sac.alpha", "learning_rate_per_seed": "sac.learning_rate"}}


# Fields added after run folders were first written, with the value the older runs trained with:
# a run's config.json without one reads as that value, not today's default (a preset reads the default).
_ADDED_FIELDS: dict[str, dict[str, Any]] = {"sac": {"input_length_scale": 1.0},
                                            "env": {"controller_sensors": "channels"}}


def run_config_from_dict(data: dict[str, Any], where: str) -> TrainConfig:
    """The TrainConfig of a run folder's config.json; fields it predates take the value it trained with."""
    if isinstance(data, dict):
        data = dict(data)
        for section, added in _ADDED_FIELDS.items():
            stored = data.get(section, {})
            if isinstance(stored, dict):  # anything else: from_dict names the problem
                data[section] = {**added, **stored}
    return from_dict(TrainConfig, data, where=where)


def _without_retired_fields(cls: type, data: dict[str, Any], where: str) -> dict[str, Any]:
    retired = _RETIRED_FIELDS.get(cls.__name__, {})
    for name in sorted(set(data) & set(retired)):
        if data[name]:
            raise ConfigError(f"{where}: {name} (one value per seed) is no longer supported; the grid "
                              f"`grid: [{retired[name]}=V1,V2,...]` trains every value with every seed")
    return {key: value for key, value in data.items() if key not in retired}


def _number(text: str) -> float | str:
    """float(text) where it is one, else text unchanged (the type check then names the field)."""
    try:
        return float(text)
    except ValueError:
        return text


def read_yaml(path: str) -> dict[str, Any]:
    """The mapping in a YAML preset file (empty file: {}); OSError / yaml.YAMLError if unreadable."""
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path} must be a mapping, got {type(data).__name__}")
    return dict(data)


def load_yaml(cls: type, path: str):
    """Load a YAML preset into `cls`; unknown keys are an error."""
    return from_dict(cls, read_yaml(path), where=path)


def to_dict(config) -> dict[str, Any]:
    """Plain-dict form of a config, for writing the resolved config of a run."""
    return dataclasses.asdict(config)
