"""ConfigError and the type checks every config runs when it is built (from flags, YAML or a run folder).

A value must be of its field's declared type: integers integers (bool is not one), numbers
finite, lists lists of their type, a `Literal` field one of its choices; the message names the
field, what it must be and what it got, in one line.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from typing import Any, Literal


class ConfigError(ValueError):
    """A configuration value or key is invalid."""


def _describe(hint: Any) -> str:
    """What a value of type `hint` must be, in words (for error messages)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        return f"a list of {_describe(args[0]).removeprefix('a ').removeprefix('an ')}s"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(arg) if arg is not type(None) else "null" for arg in args)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return f"a mapping of {hint.__name__} fields"
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}[hint]


def _fits(value: Any, hint: Any) -> bool:
    """Whether `value` is of the config type `hint` (bool is not an int; floats must be finite)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:  # tuple[X, ...]
        return isinstance(value, tuple) and all(_fits(item, args[0]) for item in value)
    if origin in (typing.Union, types.UnionType):
        return any(value is None if arg is type(None) else _fits(value, arg) for arg in args)
    if origin is Literal:
        return True  # the value itself is checked by _check_choices (from _check_types), which lists the choices
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


def check_types(config: Any, prefix: str) -> None:
    """Raise ConfigError naming the first field of `config` whose value is not of its declared type or choices."""
    hints = type_hints(type(config))  # type: ignore[arg-type]  # a class is hashable
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if not _fits(value, hints[field.name]):
            raise ConfigError(f"{prefix}.{field.name} must be {_describe(hints[field.name])}, "
                              f"got {value!r} ({type(value).__name__})")
    check_choices(config)


@functools.cache
def type_hints(cls: Any) -> dict[str, Any]:  # cached: every config built checks its types
    return typing.get_type_hints(cls)


@functools.cache
def choice_fields(cls: Any) -> dict[str, tuple[Any, ...]]:
    """{field name: allowed values} of a config class's `Literal` fields, read from the annotations."""
    hints = type_hints(cls)
    return {f.name: typing.get_args(hints[f.name]) for f in dataclasses.fields(cls)
            if typing.get_origin(hints[f.name]) is Literal}


def check_choices(config: Any) -> None:
    for name, choices in choice_fields(type(config)).items():  # type: ignore[arg-type]
        value = getattr(config, name)
        if value not in choices:
            raise ConfigError(f"unknown {name} {value!r}; choose one of {', '.join(map(str, choices))}")
