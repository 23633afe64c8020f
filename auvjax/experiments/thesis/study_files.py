"""A thesis study's files as the page builder (auvjax.experiments.thesis.page) reads them, and the metric mapping.

study.py's layout: OUT/<preset>/train/ (config.json, summary.json, episodes.csv, validation.csv),
OUT/<preset>/test/seeds.json (each seed's validation-chosen model) and OUT/<preset>/test_<N>/seeds.json
(each seed's model N); the presets folder's YAMLs with their `thesis:` block. Every reader raises
InputError, one line, on a file it cannot use; a folder not written yet reads as None ("not run yet").
"""

from __future__ import annotations

import csv
import dataclasses
import decimal
import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from auvjax.config import ConfigError
from auvjax.evaluation import selection

THESIS_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "chapter6.json")  # the thesis's numbers

# The thesis's row (without its "(Success) " prefix) -> the metric of metrics.summary / seeds.json, and the
# decimals auvjax's values are shown with. The "(Success)" rows are the project's " (S)" metrics.
PROJECT_METRICS = {"Success rate (%)": ("success rate (%)", 1), "Collision rate (%)": ("collision rate (%)", 1),
                   "Timeout failure rate (%)": ("timeout rate (%)", 1), "Mean of dδ (m)": ("mean d_delta (m)", 2),
                   "SD of dδ (m)": ("SD d_delta (m)", 2), "Mean of ‖u‖": ("mean ||u|| (rad/s)", 2),
                   "Mean number of steps": ("mean steps", 1),
                   "Mean of Σ‖u‖ (·10^5)": ("mean sum ||u|| (1e5 rad/s)", 3)}
SUCCESS_PREFIX = "(Success) "
RATES = ("Success rate (%)", "Collision rate (%)", "Timeout failure rate (%)")  # no "(Success)" row of these
THESIS_ROWS = (*PROJECT_METRICS, *(SUCCESS_PREFIX + row for row in PROJECT_METRICS if row not in RATES))
BLOCK = 100  # episodes per block of the training metric (auvjax.training.run_files.BLOCK; not imported: it loads jax)


class InputError(ValueError):
    """A missing or unreadable input; main prints it as one line and exits 2."""


def project_metric(thesis_row: str) -> str:
    """The seeds.json metric that answers a thesis row ("(Success) Mean of dδ (m)" -> "mean d_delta (m) (S)")."""
    base = thesis_row.removeprefix(SUCCESS_PREFIX)
    return PROJECT_METRICS[base][0] + (" (S)" if thesis_row.startswith(SUCCESS_PREFIX) else "")


def decimals_of(thesis_row: str) -> int:
    return PROJECT_METRICS[thesis_row.removeprefix(SUCCESS_PREFIX)][1]


def read_json(path: str, what: str, parse_float: Any = float) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f, parse_float=parse_float)
    except (OSError, ValueError) as error:
        raise InputError(f"cannot read {what} {path}: {getattr(error, 'strerror', None) or error}") from None


def load_thesis(path: str) -> dict[str, Any]:
    """chapter6.json with its values as printed: Decimal("1.50") keeps the thesis's digits (float(...) for rules)."""
    thesis = read_json(path, "the thesis's numbers", parse_float=decimal.Decimal)
    if not isinstance(thesis, dict) or not {"tables", "curves"} <= set(thesis):
        raise InputError(f"{path} is not the thesis's numbers (no tables and curves)")
    return thesis


def as_float(value: Any) -> float:
    return math.nan if value is None else float(value)


@dataclasses.dataclass(frozen=True)
class Experiment:
    """A preset of the presets folder with its `thesis:` block (auvjax.experiments.presets.ThesisRef)."""

    preset: str
    training: str  # the preset whose training folder holds its models (its own, or its train_from)
    section: str  # the thesis's section, "6.3.2.1"
    tables: Mapping[int, str]  # auvjax's model N (its test_<N>/) -> the thesis's table "6.K"
    thesis_models: Mapping[str, int]  # the thesis's table -> the thesis's model (auvjax's N - model_offset)
    run_length: int | None  # the thesis's training episodes, None where not printed
    curve: str | None  # the section of the thesis's training curve it compares with


def read_presets(folder: str, thesis: Mapping[str, Any]) -> tuple[list[Experiment], list[str]]:
    """(experiments, names of the presets without a `thesis:` block) of a presets folder.

    The presets are read and checked by study.py's own reader (`study_presets.find_presets`); on top, every
    table and curve must be one of the thesis's, of the preset's section, and named by one preset only.
    InputError on any problem.
    """
    from auvjax.experiments.presets import find_presets

    if not os.path.isdir(folder):
        raise InputError(f"presets folder {folder!r} does not exist")
    try:
        presets = find_presets([], folder, all_presets=True) if any(n.endswith(".yaml") for n in os.listdir(folder)) \
            else []
    except (OSError, ConfigError, yaml.YAMLError) as error:
        raise InputError(f"cannot read the presets in {folder}: {' '.join(str(error).split())}") from None
    known_tables = {t["table"]: t for t in thesis["tables"]}
    known_curves = {c["section"] for c in thesis["curves"]}
    claimed: dict[str, str] = {}  # a table or curve -> the preset that names it
    experiments, skipped = [], []
    for preset in presets:
        ref = preset.thesis
        if ref is None:
            skipped.append(preset.name)
            continue
        where = f"{preset.path}: thesis"
        for key in [t for _, t in ref.tables] + ([f"curve §{ref.curve}"] if ref.curve else []):
            table = known_tables.get(key)
            if not key.startswith("curve") and (table is None or table["section"] != ref.section):
                raise InputError(f"{where}.tables: {key!r} is not a table of §{ref.section} (the thesis's tables of "
                                 f"it: {[t for t, v in known_tables.items() if v['section'] == ref.section]})")
            if key in claimed:
                raise InputError(f"{where}: {key} is named by {claimed[key]} too")
            claimed[key] = preset.name
        for model, key in ref.tables:
            if known_tables[key]["model_episodes"] != model:
                raise InputError(f"{where}.tables: table {key} is the thesis's model "
                                 f"{known_tables[key]['model_episodes']}, the preset names model {model}")
        if ref.curve is not None and ref.curve not in known_curves:
            raise InputError(f"{where}.curve must be null or a section of the thesis's training curves "
                             f"({', '.join(sorted(known_curves))}), got {ref.curve!r}")
        experiments.append(Experiment(
            preset=preset.name, training=preset.training_name, section=ref.section,
            tables={n + ref.model_offset: t for n, t in ref.tables}, thesis_models={t: n for n, t in ref.tables},
            run_length=ref.run_length, curve=ref.curve))
    return experiments, skipped


@dataclasses.dataclass(frozen=True)
class Tested:
    """One all-seeds evaluation: a test folder's seeds.json (and its config.json's episodes)."""

    folder: str
    models: list[dict[str, Any]]  # seeds.json "models": each seed's run_dir, model, seed_index, seed, ...
    metrics: dict[str, dict[str, Any]]  # seeds.json "metrics": {metric: {"PID", "per_seed", ...}}
    episodes: int | None  # paired test episodes per controller

    def pid(self, metric: str) -> float:
        return as_float(self.metrics[metric]["PID"])

    def per_seed(self, metric: str) -> list[float]:
        return [as_float(v) for v in self.metrics[metric]["per_seed"]]


def read_tested(folder: str) -> Tested | None:
    """The evaluation in `folder`, None if there is no such folder yet; InputError if it has no readable seeds.json.

    evaluate.py publishes its folder whole, so a folder without seeds.json is no all-seeds evaluation.
    """
    path = os.path.join(folder, "seeds.json")
    if not os.path.isdir(folder):
        return None
    if not os.path.isfile(path):
        raise InputError(f"{folder} holds no seeds.json: not an evaluate.py --all-seeds folder (move it away, or "
                         "rerun study.py to test the model again)")
    data = read_json(path, "the evaluation")
    models = data.get("models") if isinstance(data, dict) else None
    metrics = data.get("metrics") if isinstance(data, dict) else None
    if not isinstance(models, list) or not models or not all(isinstance(m, dict) and "model" in m for m in models):
        raise InputError(f"{path} is not an all-seeds evaluation's seeds.json: no list of models")
    if not isinstance(metrics, dict):
        raise InputError(f"{path} has no metrics of one setting (a grid evaluation, or not evaluate.py --all-seeds)")
    for metric in map(project_metric, THESIS_ROWS):
        entry = metrics.get(metric)
        if not isinstance(entry, dict) or "PID" not in entry or len(entry.get("per_seed") or []) != len(models):
            raise InputError(f"{path}: metric {metric!r} is missing or has no PID value and one value per seed")
    config = os.path.join(folder, "config.json")
    episodes = read_json(config, "the evaluation's config").get("episodes") if os.path.exists(config) else None
    return Tested(folder=folder, models=models, metrics=metrics, episodes=episodes)


@dataclasses.dataclass(frozen=True)
class Training:
    """What a training folder records: its config, summary, per-model counters and training curves."""

    folder: str
    config: dict[str, Any]
    summary: dict[str, Any]
    counters: dict[tuple[int, int], tuple[int, int]]  # (model, member) -> (grad_steps, env_steps), validation.csv
    curves: list[list[int]]  # per member: successes per 100 episodes (a bootstrap's after its PID episodes)

    def demonstration_offset(self) -> int:
        """Episodes of the PID before the SAC drives (a bootstrap), which the thesis's curve leaves out."""
        bootstrap = self.config.get("demonstrations") == "bootstrap"
        return int(self.config.get("demonstration_episodes", 0)) if bootstrap else 0

    def model_counters(self, model: Mapping[str, Any]) -> tuple[int | None, int | None]:
        """(gradient updates, env steps) of a seeds.json model: its validation.csv row, else its checkpoint's meta."""
        member = int(model.get("seed_index", 0))
        found = self.counters.get((int(model["model"]), member))
        if found is not None:
            return found
        meta = os.path.join(self.folder, "checkpoints", f"model_{int(model['model'])}", "meta.json")
        if os.path.exists(meta):
            data = read_json(meta, "the checkpoint's meta")
            return int(data["grad_steps"][member]), int(data["env_steps"][member])
        return None, None


def _blocks(successes: Sequence[int]) -> list[int]:
    complete = len(successes) // BLOCK * BLOCK
    return np.asarray(successes[:complete], int).reshape(-1, BLOCK).sum(axis=1).tolist()


def read_training(folder: str) -> Training | None:
    """The training in `folder`, None if it has no summary.json yet; InputError if its files are unreadable."""
    if not os.path.exists(os.path.join(folder, "summary.json")):
        return None
    summary = read_json(os.path.join(folder, "summary.json"), "the training summary")
    config = read_json(os.path.join(folder, "config.json"), "the training config")
    counters: dict[tuple[int, int], tuple[int, int]] = {}
    validation = os.path.join(folder, selection.VALIDATION_FILE)
    if os.path.exists(validation):
        try:
            rows = selection.read_rows(validation)
        except (OSError, KeyError, ValueError, TypeError) as error:
            raise InputError(f"cannot read {validation}: {error!r}") from None
        counters = {(r["model"], r["member"]): (r["grad_steps"], r["env_steps"]) for r in rows}
    training = Training(folder=folder, config=config, summary=summary, counters=counters, curves=[])
    offset, episodes = training.demonstration_offset(), os.path.join(folder, "episodes.csv")
    if os.path.exists(episodes):
        per_member: dict[int, list[tuple[int, int]]] = {}
        try:
            with open(episodes, newline="", encoding="utf-8") as f:
                for row in csv.DictReader(f):
                    per_member.setdefault(int(row["member"]), []).append((int(row["episode"]), int(row["success"])))
        except (OSError, KeyError, ValueError, TypeError) as error:
            raise InputError(f"cannot read {episodes}: {error!r}") from None
        curves = [_blocks([s for e, s in sorted(member) if e >= offset]) for _, member in sorted(per_member.items())]
    else:  # summary.json's blocks count every episode: drop the PID's whole blocks
        curves = [list(seed)[offset // BLOCK:] for seed in summary.get("successes_per_100", [])]
    return dataclasses.replace(training, curves=curves)


@dataclasses.dataclass(frozen=True)
class Measured:
    """auvjax's side of one experiment: its training and its evaluations."""

    experiment: Experiment
    training: Training | None
    chosen: Tested | None  # test/: each seed's validation-chosen model
    tested: Mapping[int, Tested]  # model N -> test_<N>/

    def model_of(self, table: str) -> int:
        """auvjax's model N that answers a thesis table of this experiment."""
        return next(n for n, t in self.experiment.tables.items() if t == table)


def read_study(study_dir: str, experiments: Sequence[Experiment]) -> list[Measured]:
    """Each experiment's training and tests: from the study's SUMMARY_FILE where it has one, else from its folders."""
    if os.path.isfile(os.path.join(study_dir, SUMMARY_FILE)):
        return read_summary(study_dir, experiments)
    out = []
    for e in experiments:
        root = os.path.join(study_dir, e.preset)
        tested = {n: t for n in e.tables if (t := read_tested(os.path.join(root, f"test_{n}"))) is not None}
        out.append(Measured(e, read_training(os.path.join(study_dir, e.training, "train")),
                            read_tested(os.path.join(root, "test")), tested))
    return out


# A study's summary: what the page reads of each training and test folder, in one file beside them (or alone).
SUMMARY_FILE = "study_summary.json"
SUMMARY_FORMAT = "auvjax thesis study summary 1"


def study_summary(study_dir: str, study: Sequence[Measured]) -> dict[str, Any]:
    """The summary of `study` (read from `study_dir`): per training its config, summary.json, the counters of every
    model (its tested models' from their checkpoints where validation.csv has no row) and its curves; per test
    folder its models, metrics and episodes. Folders are named relative to `study_dir`."""
    trainings: dict[str, Any] = {}
    tests: dict[str, Any] = {}
    for m in study:
        evaluations = {"test": m.chosen, **{f"test_{n}": t for n, t in m.tested.items()}}
        for name, t in evaluations.items():
            if t is not None:
                tests[f"{m.experiment.preset}/{name}"] = {"models": t.models, "metrics": t.metrics,
                                                          "episodes": t.episodes}
        if m.training is None:
            continue
        counters = dict(m.training.counters)
        for t in filter(None, evaluations.values()):
            for model in t.models:
                key = (int(model["model"]), int(model.get("seed_index", 0)))
                found = m.training.model_counters(model)
                if key not in counters and found[0] is not None:
                    counters[key] = (int(found[0]), int(found[1] or 0))
        trainings[m.experiment.training] = {
            "config": m.training.config, "summary": m.training.summary, "curves": m.training.curves,
            "counters": [[model, member, *counts] for (model, member), counts in sorted(counters.items())]}
    return {"format": SUMMARY_FORMAT, "trainings": trainings, "tests": tests}


def read_summary(study_dir: str, experiments: Sequence[Experiment]) -> list[Measured]:
    """`read_study` from the study's SUMMARY_FILE alone: the same values its folders gave when it was written."""
    path = os.path.join(study_dir, SUMMARY_FILE)
    data = read_json(path, "the study's summary")
    if not isinstance(data, dict) or data.get("format") != SUMMARY_FORMAT:
        raise InputError(f"{path} is not a study summary (format {SUMMARY_FORMAT!r})")
    try:
        tests = {name: Tested(folder=os.path.join(study_dir, name), models=t["models"], metrics=t["metrics"],
                              episodes=t["episodes"]) for name, t in data["tests"].items()}
        trainings = {name: Training(folder=os.path.join(study_dir, name, "train"), config=t["config"],
                                    summary=t["summary"], curves=t["curves"],
                                    counters={(m, s): (g, e) for m, s, g, e in t["counters"]})
                     for name, t in data["trainings"].items()}
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"{path} is not a study summary: {error!r}") from None
    return [Measured(e, trainings.get(e.training), tests.get(f"{e.preset}/test"),
                     {n: t for n in e.tables if (t := tests.get(f"{e.preset}/test_{n}")) is not None})
            for e in experiments]
