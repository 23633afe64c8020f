"""The study as configs (`study.py`): train K seeds of each preset, test each seed's best model, one report.

A preset is a train.py YAML in `configs/study/` (only its differences from train.py's defaults),
opening with a comment line that says what the study asked with it. For each preset the runner
trains `seeds` seeds in one vmapped program in `OUT_DIR/<preset>/train`, then evaluates every
seed's best validated model against the PID on the paired test episodes (`evaluate.py --model
RUN --all-seeds`, on the preset's own task, observation and reward) in `OUT_DIR/<preset>/test`.
The run folders are the cache: a finished training or a finished evaluation with the same
episodes is skipped, a training with a checkpoint resumes (`--resume`), so an interrupted study
continues where it stopped. Then `OUT_DIR/report.md`, `report.csv` and `report.json` hold one row
per experiment with the mean and 95 % bootstrap interval over seeds of every metric of the
study's table, next to the PID's value on the same episodes, and `report.png` compares the
experiments' success and sum ||u||.

A preset may also test another preset's training in another way (the study's §6.5 decomposition):
`train_from: PRESET` (that preset's training folder, trained once for both) and `evaluate:` (the
EvalConfig fields of its test, e.g. `mission: decompose`, `leg_length: 25`, `env: {task: hard}`;
the test env is the training env with those fields over it). Such a preset has no training keys
of its own and is not a train.py config.

The thesis's test protocol (`configs/thesis/`): a preset's `test_models: [600, 1300, 2500]` also
tests model N of every seed (`evaluate.py --model RUN:N --all-seeds`) for each N, on the same paired
episodes, in `OUT_DIR/<preset>/test_<N>`, one report row each ("<preset> @ N"); its `thesis:`
block (section, tables, run length, curve) labels those rows and changes nothing else
(`auvjax.experiments.presets`).

`study.py --storage URL` runs the same step per preset (`run_preset`) as jobs that workers on one
machine or many share, each experiment claimed by one of them (`auvjax.experiments.jobs`).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from auvjax.config import ConfigError, EvalConfig, TrainConfig, from_dict, to_dict, with_vehicle_defaults  # noqa: F401
from auvjax.experiments.presets import (  # noqa: F401 (re-exported: study.py and the tests import this module)
    STUDY_KEYS,
    Preset,
    check_test_models,
    find_presets,
    preset_train_config,
)
from auvjax.files import checkpoints, results

REPORT_METRICS = ("success rate (%)", "collision rate (%)", "timeout rate (%)", "mean d_delta (m)",
                  "mean sum ||u|| (1e5 rad/s)", "mean steps")


def train_config(preset: Preset, seeds: int, out_dir: str, total_episodes: int | None = None) -> TrainConfig:
    """The training of a preset (of its train_from preset if it names one), in OUT_DIR/<that preset>/train.

    `total_episodes` (None: the preset's own) trains every preset for that many episodes per seed; a finished
    shorter training in the same folder then resumes to the longer one. A test model beyond it is a ConfigError."""
    config = preset_train_config(preset.training_path)
    if total_episodes is not None:
        config = dataclasses.replace(config, total_episodes=total_episodes)
        check_test_models(preset, config, f" (--total-episodes {total_episodes})")
    return dataclasses.replace(config, num_seeds=seeds, out_dir=os.path.join(out_dir, preset.training_name, "train"))


def evaluation_folder(preset: Preset, out_dir: str, model: int | None = None) -> str:
    """OUT_DIR/<preset>/test (the validated choice, model None) or OUT_DIR/<preset>/test_<N>."""
    return os.path.join(out_dir, preset.name, "test" if model is None else f"test_{model}")


def eval_config(preset: Preset, config: TrainConfig, episodes: int, seed: int, out_dir: str,
                model: int | None = None) -> EvalConfig:
    """Every seed's best model (or model N of every seed) on the paired test episodes, in the training env with
    the preset's `evaluate` over it."""
    evaluate = dict(preset.evaluate)
    env = {**to_dict(config.env), **evaluate.pop("env", {})}
    data = {**evaluate, "episodes": episodes, "seed": seed, "out_dir": evaluation_folder(preset, out_dir, model),
            "model": config.out_dir if model is None else f"{config.out_dir}:{model}", "all_seeds": True, "env": env}
    return from_dict(EvalConfig, with_vehicle_defaults(EvalConfig, data), where=f"{preset.path} evaluate")


def _read_json(*parts: str) -> Any:
    with open(os.path.join(*parts), encoding="utf-8") as f:
        return json.load(f)


def training_status(config: TrainConfig) -> str:
    """'done' (a finished run of these episodes), 'resume' (a checkpoint to continue from), or 'new'."""
    summary = os.path.join(config.out_dir, "summary.json")
    if os.path.isfile(summary):
        data = _read_json(summary)
        if data["finished"] and min(data["episodes"]) >= config.total_episodes:
            return "done"
    has_models = os.path.isdir(config.out_dir) and bool(checkpoints.list_models(config.out_dir))
    return "resume" if has_models else "new"


def _models_to_test(model: str) -> list[int]:
    """The checkpoint of every member that `model` (RUN_DIR: the validated choices; RUN_DIR:N: model N) names."""
    run_dir, _, suffix = model.rpartition(":")
    chosen = [b["model"] for b in _read_json(run_dir if suffix.isdigit() else model, "summary.json")["validation"]
              ["best"]]
    return [checkpoints.resolve(run_dir, int(suffix))] * len(chosen) if suffix.isdigit() else chosen


def evaluation_done(config: EvalConfig) -> bool:
    """The test folder holds an all-seeds evaluation with the same config (the env and the mission included)
    of the models its training chose last (a longer training may have chosen others), or of model N."""
    try:
        stored = _read_json(config.out_dir, "config.json")
        tested = [m["model"] for m in _read_json(config.out_dir, "seeds.json")["models"]]
        chosen = _models_to_test(str(config.model))
    except (OSError, json.JSONDecodeError, KeyError, TypeError, checkpoints.CheckpointError):
        return False
    return stored == json.loads(json.dumps(to_dict(config))) and tested == chosen


def evaluations(preset: Preset, config: TrainConfig, episodes: int, seed: int,
                out_dir: str) -> list[tuple[int | None, EvalConfig]]:
    """(None, the validated choices' test), then (N, model N's test) for each of the preset's test models."""
    return [(model, eval_config(preset, config, episodes, seed, out_dir, model))
            for model in (None, *preset.test_models)]


def plan(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str,
         total_episodes: int | None = None) -> list[dict[str, Any]]:
    """What a run would do for each preset: train (new / resume / done) and evaluate (run / done), and each
    test model's evaluation ("tests": {N: run / done})."""
    rows = []
    for preset in presets:
        config = train_config(preset, seeds, out_dir, total_episodes)
        status = training_status(config)
        shown = f"{status} ({preset.train_from}'s)" if preset.train_from else status
        done = {model: "done" if status == "done" and evaluation_done(evaluation) else "run"
                for model, evaluation in evaluations(preset, config, episodes, seed, out_dir)}
        rows.append({"preset": preset.name, "question": preset.question, "train": shown, "evaluate": done.pop(None),
                     "tests": done, "episodes": config.total_episodes, "seeds": seeds})
    return rows


def run_study(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str,
              log: Callable[[str], Any] = print, progress: bool = True,
              total_episodes: int | None = None) -> dict[str, Any]:
    """Train and test every preset (skipping what the run folders hold), then write the report."""
    for preset in presets:
        run_preset(preset, seeds, episodes, seed, out_dir, log, progress, total_episodes)
    return write_report(presets, seeds, episodes, seed, out_dir)


def run_preset(preset: Preset, seeds: int, episodes: int, seed: int, out_dir: str,
               log: Callable[[str], Any] = print, progress: bool = True, total_episodes: int | None = None) -> None:
    """Train the preset's training (resume it, or skip it when done) and run its tests that are not done.

    A Ctrl-C inside the training (which stops at a checkpoint) is raised again as KeyboardInterrupt."""
    from auvjax.evaluation.paired import run_evaluation
    from auvjax.training.loop import run_training

    config = train_config(preset, seeds, out_dir, total_episodes)
    status = training_status(config)
    if status == "done":
        log(f"{preset.name}: training done ({config.out_dir}), skipped")
    else:
        verb = "resuming" if status == "resume" else "training"
        log(f"{preset.name}: {verb} {seeds} seed(s) in {config.out_dir}")
        summary = run_training(dataclasses.replace(config, resume=status == "resume"), progress=progress)
        if not summary["finished"]:
            raise KeyboardInterrupt  # Ctrl-C inside the training: the rerun resumes it
    for model, evaluation in evaluations(preset, config, episodes, seed, out_dir):
        if evaluation_done(evaluation):
            log(f"{preset.name}: evaluation done ({evaluation.out_dir}), skipped")
        else:
            which = "each seed's best model" if model is None else f"model {model} of each seed"
            log(f"{preset.name}: testing {which} on {episodes} paired episodes")
            run_evaluation(evaluation, progress=progress)


def missing_tests(presets: Sequence[Preset], out_dir: str) -> list[str]:
    """The test folders of the report's rows (OUT_DIR/<preset>/test, test_<N>) that hold no finished test."""
    folders = [evaluation_folder(preset, out_dir, model) for preset in presets for model in (None, *preset.test_models)]
    return [folder for folder in folders if not os.path.isfile(os.path.join(folder, "seeds.json"))]


def row_label(preset: Preset, model: int | None) -> str:
    """A report row's experiment: the preset's name, "<preset> @ N" for its test model N."""
    return preset.name if model is None else f"{preset.name} @ {model}"


def _report_row(preset: Preset, model: int | None, out_dir: str) -> dict[str, Any]:
    data = _read_json(evaluation_folder(preset, out_dir, model), "seeds.json")
    summary = _read_json(out_dir, preset.training_name, "train", "summary.json")
    thesis = preset.thesis
    row: dict[str, Any] = {"experiment": row_label(preset, model), "preset": preset.name, "question": preset.question,
                           "test model": model, "seeds": len(data["models"]),
                           "models": [m["model"] for m in data["models"]],
                           "training episodes": min(summary["episodes"]),
                           "training minutes": round(summary["wall_time_s"] / 60, 2),
                           "thesis section": thesis.section if thesis else None,
                           "thesis model": model - thesis.model_offset if thesis and model is not None else None,
                           "thesis table": thesis.table(model) if thesis and model is not None else None}
    for metric in REPORT_METRICS:
        values = data["metrics"][metric]
        row.update({f"{metric} mean": values["mean"], f"{metric} low": values["low"],
                    f"{metric} high": values["high"], f"{metric} PID": values["PID"]})
    return row


def write_report(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str) -> dict[str, Any]:
    """report.json/.csv/.md and report.png from each preset's test/seeds.json and test_<N>/seeds.json.

    One row per preset (its validated choices) and one per test model N ("<preset> @ N")."""
    rows = [_report_row(preset, model, out_dir) for preset in presets for model in (None, *preset.test_models)]
    report = {"episodes": episodes, "test_seed": seed, "seeds": seeds, "rows": rows}
    os.makedirs(out_dir, exist_ok=True)
    results.write_json_atomic(os.path.join(out_dir, "report.json"), report)
    results.write_csv_atomic(os.path.join(out_dir, "report.csv"),
                             [{k: json.dumps(v) if isinstance(v, list) else v for k, v in r.items()} for r in rows])
    results.write_text_atomic(os.path.join(out_dir, "report.md"), _markdown(rows, episodes, seed))
    _figure(rows, os.path.join(out_dir, "report.png"))
    return report


def _markdown(rows: Sequence[dict[str, Any]], episodes: int, seed: int) -> str:
    cell = lambda r, m: f"{r[f'{m} mean']:.3g} [{r[f'{m} low']:.3g}, {r[f'{m} high']:.3g}] (PID {r[f'{m} PID']:.3g})"
    thesis = any(r["thesis section"] for r in rows)  # the thesis's presets: its section, model and table
    lines = [f"# The study: each experiment's SAC (mean over seeds [95 % bootstrap]) against the PID, "
             f"{episodes} paired test episodes of seed {seed}", "",
             "`<preset>` tests each seed's best validated model; `<preset> @ N` tests model N of every seed.", "",
             "| experiment | seeds | episodes | training min | " + " | ".join(REPORT_METRICS) + " |"
             + (" thesis |" if thesis else ""),
             "|---|---:|---:|---:|" + "---:|" * len(REPORT_METRICS) + ("---|" if thesis else "")]
    for r in rows:
        lines.append(f"| {r['experiment']} | {r['seeds']} | {r['training episodes']} | {r['training minutes']:.1f} | "
                     + " | ".join(cell(r, m) for m in REPORT_METRICS) + " |"
                     + (f" {_thesis_cell(r)} |" if thesis else ""))
    questions = {r["preset"]: r["question"] for r in rows}
    lines += ["", "What each experiment asks:", ""] + [f"- `{name}`: {q}" for name, q in questions.items()]
    return "\n".join(lines) + "\n"


def _thesis_cell(row: dict[str, Any]) -> str:
    """"§6.3.2.1, model 600, Table 6.2" (what the thesis has of the row), "" for a preset without a thesis block."""
    if not row["thesis section"]:
        return ""
    model = f", model {row['thesis model']}" if row["thesis model"] is not None else ""
    return f"§{row['thesis section']}{model}" + (f", Table {row['thesis table']}" if row["thesis table"] else "")


def _figure(rows: Sequence[dict[str, Any]], path: str) -> str:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(6.0, 0.8 * len(rows) + 3), 6))
    axes = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(rows))
    for ax, metric in zip(axes, ("success rate (%)", "mean sum ||u|| (1e5 rad/s)"), strict=True):
        mean = np.array([r[f"{metric} mean"] for r in rows])
        err = np.array([[m - r[f"{metric} low"], r[f"{metric} high"] - m] for r, m in zip(rows, mean, strict=True)]).T
        ax.errorbar(x, mean, yerr=err, fmt="o", capsize=4, label="SAC (mean, 95 % interval over seeds)")
        ax.plot(x, [r[f"{metric} PID"] for r in rows], "k_", markersize=18, label="PID")
        ax.set_ylabel(metric)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xticks(x, [r["experiment"] for r in rows], rotation=45, ha="right")
    fig.tight_layout()
    with results.atomic_write(path, binary=True) as f:  # a temporary file of its own, as the sweep's figures
        fig.savefig(f, format="png", dpi=110)
    return path
