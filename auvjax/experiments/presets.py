"""A study preset read and checked: its question, its study keys and the training it names (`auvjax.experiments.study`).

A preset is a train.py YAML of its differences from the defaults. Its study keys are not
TrainConfig fields: `train_from` and `evaluate` (it tests another preset's training in another
way), `test_models` (the model counts the thesis tested, each tested beside the validated choice)
and `thesis` (where the thesis reports the experiment: metadata, never read for training).
`train.py --config` reads a preset with `test_models` and `thesis` and ignores those two.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from auvjax.cli import METADATA_KEYS
from auvjax.config import ConfigError, TrainConfig, from_dict, read_yaml, with_vehicle_defaults

STUDY_KEYS = ("train_from", "evaluate", *METADATA_KEYS)  # a preset's keys that are not TrainConfig fields
THESIS_KEYS = ("section", "tables", "run_length", "curve")  # every `thesis:` block gives these
THESIS_OPTIONAL_KEYS = ("model_offset",)


@dataclasses.dataclass(frozen=True)
class ThesisRef:
    """Where the thesis reports an experiment (a preset's `thesis:` block; docs/configuration.md)."""

    section: str  # "6.3.2.1"
    tables: tuple[tuple[int, str], ...]  # (the thesis's model N, its table "6.2"), for each tested model with a table
    run_length: int | None  # the thesis's stated training length [episodes], None where not printed
    curve: str | None  # the section whose training curve the run matches, None where none is printed
    model_offset: int = 0  # PID bootstrap episodes before the thesis's count starts: our model N is its N - offset

    def table(self, model: int) -> str | None:
        """The thesis's table of our model `model` (None: no table)."""
        return dict(self.tables).get(model - self.model_offset)


@dataclasses.dataclass(frozen=True)
class Preset:
    name: str
    path: str
    question: str  # the preset's first comment line
    train_from: str | None = None  # the preset whose training this one tests (None: its own)
    evaluate: tuple[tuple[str, Any], ...] = ()  # EvalConfig fields of its test, as (key, value) pairs
    test_models: tuple[int, ...] = ()  # models N tested beside the validated choice, in OUT_DIR/<preset>/test_<N>
    thesis: ThesisRef | None = None

    @property
    def training_name(self) -> str:
        """The preset whose training folder holds this preset's models."""
        return self.train_from or self.name

    def model_label(self, model: int) -> str:
        """"1300", or "1400 (thesis model 1000)" where the thesis counts models after its PID episodes."""
        offset = self.thesis.model_offset if self.thesis else 0
        return f"{model} (thesis model {model - offset})" if offset else str(model)

    @property
    def training_path(self) -> Path:
        """The YAML of that preset."""
        path = Path(self.path)
        return path.with_name(f"{self.train_from}.yaml") if self.train_from else path


def preset_train_config(path: Path) -> TrainConfig:
    """The TrainConfig a training preset's YAML gives (its study keys left out); a grid is refused."""
    data = {key: value for key, value in read_yaml(str(path)).items() if key not in STUDY_KEYS}
    config = from_dict(TrainConfig, with_vehicle_defaults(TrainConfig, data), where=str(path))
    if config.grid:
        raise ConfigError(f"{path}: a study preset trains one setting over its seeds; its grid {list(config.grid)} "
                          "belongs in a train.py run (train.py --grid) or a sweep")
    return config


def check_test_models(preset: Preset, config: TrainConfig, where: str = "") -> None:
    """ConfigError naming the preset and the count unless every test model is a checkpoint within the training."""
    schedule = set(config.checkpoint_episodes)
    for model in preset.test_models:
        if model not in schedule:
            raise ConfigError(f"preset {preset.name} ({preset.path}): test model {model} is not in its training's "
                              f"checkpoint_episodes ({', '.join(map(str, sorted(schedule)))})")
        if model > config.total_episodes:
            raise ConfigError(f"preset {preset.name} ({preset.path}): test model {model} is beyond its training's "
                              f"{config.total_episodes} episodes{where}")


def _test_models(value: Any, path: Path) -> tuple[int, ...]:
    if not isinstance(value, list) or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                              for n in value):
        raise ConfigError(f"{path}: test_models must be a list of model counts (integers >= 1), got {value!r}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{path}: test_models names a model twice: {value}")
    return tuple(value)


def _optional(value: Any, kind: type, what: str, path: Path) -> Any:
    if value is not None and (not isinstance(value, kind) or isinstance(value, bool)):
        raise ConfigError(f"{path}: thesis.{what} must be {kind.__name__} or null, got {value!r}")
    return value


def _thesis(value: Any, test_models: Sequence[int], path: Path) -> ThesisRef:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path}: thesis must be a mapping ({', '.join(THESIS_KEYS)}), got {value!r}")
    unknown = sorted(set(value) - {*THESIS_KEYS, *THESIS_OPTIONAL_KEYS})
    missing = [key for key in THESIS_KEYS if key not in value]
    if unknown or missing:
        raise ConfigError(f"{path}: thesis has unknown key(s) {unknown} or lacks {missing}; its keys: "
                          f"{', '.join((*THESIS_KEYS, *THESIS_OPTIONAL_KEYS))}")
    section, tables, offset = value["section"], value["tables"], value.get("model_offset", 0)
    if not isinstance(section, str):
        raise ConfigError(f"{path}: thesis.section must be a string such as \"6.3.2.1\" (quoted), got {section!r}")
    if not isinstance(tables, Mapping) or not all(isinstance(k, int) and isinstance(t, str) for k, t in tables.items()):
        raise ConfigError(f"{path}: thesis.tables must map model counts to table numbers ({{600: \"6.2\"}}, "
                          f"quoted), got {tables!r}")
    if not isinstance(offset, int) or isinstance(offset, bool) or offset < 0:
        raise ConfigError(f"{path}: thesis.model_offset must be an integer >= 0, got {offset!r}")
    untested = sorted(n for n in tables if n + offset not in test_models)
    if untested:
        raise ConfigError(f"{path}: thesis.tables names model(s) {untested} (+ model_offset {offset}) that "
                          f"test_models {list(test_models)} does not test")
    return ThesisRef(section=section, tables=tuple(sorted(tables.items())),
                     run_length=_optional(value["run_length"], int, "run_length", path),
                     curve=_optional(value["curve"], str, "curve", path), model_offset=offset)


def read_preset(path: Path) -> Preset:
    """The preset in `path`, its study keys checked (test models against its training's schedule)."""
    data = read_yaml(str(path))
    first = path.read_text(encoding="utf-8").splitlines()[:1]
    question = first[0].lstrip("# ").strip() if first and first[0].startswith("#") else ""
    evaluate = data.get("evaluate", {})
    if not isinstance(evaluate, dict):
        raise ConfigError(f"{path}: evaluate must be a mapping of EvalConfig fields, got {evaluate!r}")
    train_from = data.get("train_from")
    if train_from is not None:
        training_keys = sorted(set(data) - {*STUDY_KEYS, "out_dir"})
        if training_keys:
            raise ConfigError(f"{path}: a preset with train_from has no training keys of its own, got "
                              f"{', '.join(training_keys)}")
        source = path.with_name(f"{train_from}.yaml")
        if not source.is_file():
            raise ConfigError(f"{path}: train_from {train_from!r} names no preset ({source} does not exist)")
        if "train_from" in read_yaml(str(source)):
            raise ConfigError(f"{path}: train_from {train_from!r} must name a preset that trains itself")
    test_models = _test_models(data.get("test_models", []), path)
    thesis = _thesis(data["thesis"], test_models, path) if "thesis" in data else None
    preset = Preset(name=path.stem, path=str(path), question=question, train_from=train_from,
                    evaluate=tuple(evaluate.items()), test_models=test_models, thesis=thesis)
    if test_models:
        check_test_models(preset, preset_train_config(preset.training_path))
    return preset


def find_presets(names: Sequence[str], folder: str, all_presets: bool = False) -> list[Preset]:
    """Presets by name (a stem in `folder`) or path; all of `folder` with `all_presets`."""
    paths = sorted(Path(folder).glob("*.yaml")) if all_presets else []
    for name in names:
        path = Path(name) if name.endswith(".yaml") else Path(folder, f"{name}.yaml")
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in Path(folder).glob("*.yaml")))
            raise ConfigError(f"unknown preset {name!r}: no {path}; presets in {folder}: {known}")
        paths.append(path)
    if not paths:
        raise ConfigError("name one or more presets, or pass --all")
    return [read_preset(path) for path in dict.fromkeys(paths)]
