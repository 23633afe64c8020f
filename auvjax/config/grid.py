"""Per-member settings of one training program (`TrainConfig.grid`): fields, parsing, settings.

Generic over the config (any frozen dataclass with `grid`, `sac` and `env` sections), so the
schema module can check its grid without an import cycle.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any

from auvjax.config.checks import ConfigError

# The float fields a member of one program may set apart from the others (`TrainConfig.grid`):
# none changes a shape or a branch of the compiled trainer, so all are traced inputs of its chunk
# (`auvjax.learning.trainer.MemberParams`). The env fields are the potential reward's weights; they
# shape training only (validation and tests measure success and energy, not reward).
GRID_FIELDS = ("sac.alpha", "sac.learning_rate", "sac.tau", "sac.gamma", "sac.target_entropy",
               "env.potential_scale", "env.shaping_gamma", "env.energy_weight", "env.failure_penalty",
               "env.boundary_scale", "env.boundary_margin")


def parse_grid(entries: tuple[str, ...]) -> tuple[tuple[str, tuple[float, ...]], ...]:
    """((field, values), ...) of TrainConfig.grid's `FIELD=V1,V2,...` entries; ConfigError naming a bad one."""
    parsed: list[tuple[str, tuple[float, ...]]] = []
    for entry in entries:
        name, sep, text = (part.strip() for part in str(entry).partition("="))
        if not sep or not name:
            raise ConfigError(f"train.grid entry {entry!r} must read FIELD=V1,V2,... (e.g. sac.alpha=0.01,0.1)")
        if name not in GRID_FIELDS:
            raise ConfigError(f"train.grid: {name!r} cannot differ between the members of one program; "
                              f"choose from {', '.join(GRID_FIELDS)}")
        if name in dict(parsed):
            raise ConfigError(f"train.grid names {name} twice; give all its values in one entry")
        try:
            values = tuple(float(value) for value in text.split(","))
        except ValueError:
            raise ConfigError(f"train.grid: the values of {name} must be numbers separated by commas, "
                              f"got {text!r}") from None
        if not all(math.isfinite(value) for value in values):
            raise ConfigError(f"train.grid: the values of {name} must be finite, got {text!r}")
        parsed.append((name, values))
    return tuple(parsed)


def grid_settings(config: Any) -> list[dict[str, float]]:
    """The settings of config.grid: every combination of its lists, the last varying fastest ([{}] without one)."""
    grid = parse_grid(config.grid)
    names = [name for name, _ in grid]
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*(values for _, values in grid))]


def format_setting(setting: Mapping[str, float]) -> str:
    """`sac.alpha=0.01 env.energy_weight=0.003` ('' for the config's own values)."""
    return " ".join(f"{name}={value:g}" for name, value in setting.items())


def with_values(config: Any, setting: Mapping[str, float]) -> Any:
    """`config` with a grid setting's values in place ({"sac.alpha": 0.1} sets config.sac.alpha) and no grid."""
    groups: dict[str, dict[str, float]] = {}
    for name, value in setting.items():
        group, field = name.split(".")
        groups.setdefault(group, {})[field] = value
    nested = {group: dataclasses.replace(getattr(config, group), **fields) for group, fields in groups.items()}
    return dataclasses.replace(config, grid=(), **nested)
