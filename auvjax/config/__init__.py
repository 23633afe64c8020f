"""Frozen configuration dataclasses: the single source of truth for every option.

Each field's docstring (one line, with its unit) becomes the `--help` text of the command-line
tools through tyro. YAML presets in `configs/` map field-for-field onto these classes;
`load_yaml` rejects unknown keys with a message naming them. The package: `checks` (ConfigError,
the type checks), `env` (EnvConfig, PidConfig), `learning` (SacConfig, TrainConfig, members),
`grid` (per-member settings), `evaluation` (EvalConfig), `loading` (dicts, YAML, old run
folders); everything is importable from `auvjax.config` itself. It imports no other part of
auvjax but the vehicle files' loader (`auvjax.vehicles`, the layer below): every layer may use it.
"""

from auvjax.config.checks import ConfigError, choice_fields
from auvjax.config.env import (
    OBSERVATION_NAMES,
    RANDOMIZE_FIELDS,
    VEHICLE_NAMES,
    EnvConfig,
    PidConfig,
    check_vehicle,
    config_vehicle,
)
from auvjax.config.evaluation import EvalConfig
from auvjax.config.grid import GRID_FIELDS, format_setting, grid_settings, parse_grid, with_values
from auvjax.config.learning import (
    DEFAULT_CHECKPOINTS,
    FIELD_ROLES,
    PROGRAM,
    RESUMABLE,
    RUN,
    Member,
    SacConfig,
    TrainConfig,
    members,
    program_key,
    resumable_fields,
)
from auvjax.config.loading import (
    from_dict,
    load_yaml,
    merge_nested,
    preset_path,
    read_yaml,
    renamed_flags,
    run_config_from_dict,
    to_dict,
    vehicle_config_defaults,
    vehicle_pid_config,
    with_vehicle_defaults,
)

__all__ = ["DEFAULT_CHECKPOINTS", "FIELD_ROLES", "GRID_FIELDS", "OBSERVATION_NAMES", "PROGRAM", "RANDOMIZE_FIELDS",
           "RESUMABLE", "RUN", "ConfigError", "EnvConfig", "EvalConfig", "Member", "PidConfig", "SacConfig",
           "TrainConfig", "VEHICLE_NAMES", "check_vehicle", "choice_fields", "config_vehicle", "format_setting",
           "from_dict", "grid_settings", "load_yaml", "members", "merge_nested", "parse_grid", "preset_path",
           "program_key", "read_yaml", "renamed_flags", "resumable_fields", "run_config_from_dict", "to_dict",
           "vehicle_config_defaults", "vehicle_pid_config", "with_values", "with_vehicle_defaults"]
