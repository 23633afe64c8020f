"""Configs from dicts and YAML files, unknown keys refused by name, and the migrations of old run folders."""

from __future__ import annotations

import dataclasses
import os
import typing
import warnings
from collections.abc import Mapping
from typing import Any

import yaml

from auvjax.config.checks import ConfigError, type_hints
from auvjax.config.env import PidConfig, config_vehicle
from auvjax.config.learning import TrainConfig
from auvjax.vehicles import Vehicle


def from_dict(cls: type, data: dict[str, Any], where: str = "config"):
    """Build a (nested) config dataclass from a dict, rejecting unknown keys by name."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    data = _without_retired_fields(cls, data, where)
    data = _renamed_keys(cls, data, where)
    data = _renamed_values(cls.__name__, data, where)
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
_ADDED_FIELDS: dict[str, dict[str, Any]] = {"sac": {"input_length_scale": 1.0, "critic_layer_norm": False,
                                                    "actor_average": 0.0},
                                            "env": {"controller_sensors": "channels", "vehicle": "rexrov2",
                                                    "waypoint_box": "text"}}


_SECTION_CLASSES = {"sac": "SacConfig", "env": "EnvConfig"}  # the config class of each _ADDED_FIELDS section
# TrainConfig's own fields added after run folders were first written (older runs trained every episode).
_ADDED_TRAIN_FIELDS: dict[str, Any] = {"stop_energy_ratio": None}


def run_config_from_dict(data: dict[str, Any], where: str) -> TrainConfig:
    """The TrainConfig of a run folder's config.json; fields it predates take the value it trained with."""
    if isinstance(data, dict):
        data = {**_ADDED_TRAIN_FIELDS, **data}
        for section, added in _ADDED_FIELDS.items():
            stored = data.get(section, {})
            if isinstance(stored, dict):  # anything else: from_dict names the problem
                # renamed values first: an old value may name a field it predates (published_box: the code box)
                stored = _renamed_values(_SECTION_CLASSES[section], stored, f"{where}: {section}")
                data[section] = {**added, **stored}
    return from_dict(TrainConfig, data, where=where)


def vehicle_config_defaults(vehicle: Vehicle, cls: type) -> dict[str, Any]:
    """The settings `vehicle` gives a `cls` config (TrainConfig, EvalConfig) as defaults, as a fresh dict.

    Its `config_defaults`: `env`, `pid` and `sac` sections and TrainConfig's own fields under
    `train`. `with_vehicle_defaults` puts these under a preset and the flags.
    """
    block = vehicle.config_defaults
    fields = {field.name for field in dataclasses.fields(cls)}
    out: dict[str, Any] = {key: block.section(key) for key in ("env", "pid", "sac")
                           if key in fields and block.section(key)}
    if cls is TrainConfig:
        out.update(block.section("train"))
    return out


def merge_nested(base: Mapping[str, Any], data: Mapping[str, Any]) -> dict[str, Any]:
    """`data` over `base`, nested mappings merged key by key."""
    merged = dict(base)
    for key, value in data.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge_nested(merged[key], value)
        else:
            merged[key] = value
    return merged


def with_vehicle_defaults(cls: type, data: Mapping[str, Any]) -> dict[str, Any]:
    """`data` (a partial `cls` config as a dict) over the defaults of the vehicle its `env.vehicle` names, if any.

    The one place a vehicle's defaults are applied: the command lines (auvjax.cli.parse_config, under
    the preset and the flags), study.py's presets, sweep.py's trials and the Gymnasium adapter.
    """
    env = data.get("env")
    vehicle = env.get("vehicle") if isinstance(env, Mapping) else None
    if not isinstance(vehicle, str):
        return dict(data)
    return merge_nested(vehicle_config_defaults(config_vehicle(vehicle), cls), data)


def vehicle_pid_config(vehicle: Vehicle) -> PidConfig:
    """The PID of `vehicle` at its defaults: its `config_defaults.pid` over PidConfig's own.

    The reference every training validates against and the demonstrator start from this one.
    """
    return from_dict(PidConfig, vehicle.config_defaults.section("pid"), where=f"{vehicle.name}: pid")


def _without_retired_fields(cls: type, data: dict[str, Any], where: str) -> dict[str, Any]:
    retired = _RETIRED_FIELDS.get(cls.__name__, {})
    for name in sorted(set(data) & set(retired)):
        if data[name]:
            raise ConfigError(f"{where}: {name} (one value per seed) is no longer supported; the grid "
                              f"`grid: [{retired[name]}=V1,V2,...]` trains every value with every seed")
    return {key: value for key, value in data.items() if key not in retired}


# Names users type that were renamed, still read, with a note naming the new one.
RENAMED_KEYS = {"EvalConfig": {"model_seed": "member"}}  # {class: {old key: new key}}
RENAMED_FLAGS = {"--model-seed": "--member"}
RENAMED_PRESETS = {  # {old path: new path}, relative to the repository
    "configs/study_sac_v1.yaml": "configs/thesis_protocol.yaml",
}


def _renamed(old: str, new: str, where: str) -> None:
    warnings.warn(f"{where}: {old} is now {new}; reading it as {new}", FutureWarning, stacklevel=3)


def _renamed_keys(cls: type, data: dict[str, Any], where: str) -> dict[str, Any]:
    for old, new in RENAMED_KEYS.get(cls.__name__, {}).items():
        if old in data:
            if new in data:
                raise ConfigError(f"{where}: {old} and {new} are the same setting ({old} is its old name); give one")
            _renamed(old, new, where)
            data = {(new if key == old else key): value for key, value in data.items()}
    return data


# Values that were renamed, still read: {class: {key: {old value: {key: new value, ...}}}}. The
# task `published_box` (the simpler task on the published code's box) is `task: simple` with
# `waypoint_box: code`, today's default.
RENAMED_VALUES = {"EnvConfig": {"task": {"published_box": {"task": "simple", "waypoint_box": "code"}}}}


def _renamed_values(class_name: str, data: dict[str, Any], where: str) -> dict[str, Any]:
    for key, values in RENAMED_VALUES.get(class_name, {}).items():
        value = data.get(key)
        new = values.get(value) if isinstance(value, str) else None
        if new is None:
            continue
        clash = {k: data[k] for k in new if k != key and k in data and data[k] != new[k]}
        if clash:
            raise ConfigError(f"{where}: {key} {data[key]} is {new}, which contradicts {clash}; give {key} {new[key]} "
                              "and the other keys")
        _renamed(f"{key} {data[key]}", ", ".join(f"{k} {v}" for k, v in new.items()), where)
        data = {**data, **new}
    return data


def renamed_flags(argv: list[str]) -> list[str]:
    """argv with each renamed flag (`--model-seed 1`, `--model-seed=1`) under its new name."""
    out = []
    for arg in argv:
        flag, sep, value = arg.partition("=")
        if flag in RENAMED_FLAGS:
            _renamed(flag, RENAMED_FLAGS[flag], "command line")
            arg = RENAMED_FLAGS[flag] + sep + value
        out.append(arg)
    return out


def preset_path(path: str) -> str:
    """`path`, or the new path of a renamed preset when `path` does not exist and ends with its old path."""
    if os.path.exists(path):
        return path
    posix = path.replace(os.sep, "/")
    for old, new in RENAMED_PRESETS.items():
        if posix == old or posix.endswith("/" + old):
            candidate = posix[: len(posix) - len(old)] + new
            if os.path.exists(candidate):
                _renamed(old, new, path)
                return candidate
    return path


def _number(text: str) -> float | str:
    """float(text) where it is one, else text unchanged (the type check then names the field)."""
    try:
        return float(text)
    except ValueError:
        return text


def read_yaml(path: str) -> dict[str, Any]:
    """The mapping in a YAML preset file (empty file: {}); OSError if unreadable, ConfigError if it is not YAML."""
    with open(preset_path(path), encoding="utf-8") as f:
        try:
            data = yaml.safe_load(f) or {}
        except UnicodeDecodeError as error:
            raise ConfigError(f"{path} is not a YAML text file (it is not UTF-8: {error.reason})") from None
        except yaml.YAMLError as error:
            mark, problem = getattr(error, "problem_mark", None), getattr(error, "problem", None)
            at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
            raise ConfigError(f"{path} is not valid YAML: {problem or ' '.join(str(error).split())}{at}") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path} must be a mapping, got {type(data).__name__}")
    return dict(data)


def load_yaml(cls: type, path: str):
    """Load a YAML preset into `cls`; unknown keys are an error."""
    return from_dict(cls, read_yaml(path), where=path)


def to_dict(config) -> dict[str, Any]:
    """Plain-dict form of a config, for writing the resolved config of a run."""
    return dataclasses.asdict(config)
