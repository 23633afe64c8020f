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
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auvjax.config import ConfigError, EvalConfig, TrainConfig, from_dict, read_yaml, to_dict, with_vehicle_defaults
from auvjax.host import checkpoints, results

REPORT_METRICS = ("success rate (%)", "collision rate (%)", "timeout rate (%)", "mean d_delta (m)",
                  "mean sum ||u|| (1e5 rad/s)", "mean steps")


STUDY_KEYS = ("train_from", "evaluate")  # a preset's keys that are not TrainConfig fields


@dataclasses.dataclass(frozen=True)
class Preset:
    name: str
    path: str
    question: str  # the preset's first comment line
    train_from: str | None = None  # the preset whose training this one tests (None: its own)
    evaluate: tuple[tuple[str, Any], ...] = ()  # EvalConfig fields of its test, as (key, value) pairs

    @property
    def training_name(self) -> str:
        """The preset whose training folder holds this preset's models."""
        return self.train_from or self.name


def _read_preset(path: Path) -> Preset:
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
    return Preset(name=path.stem, path=str(path), question=question, train_from=train_from,
                  evaluate=tuple(evaluate.items()))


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
    return [_read_preset(path) for path in dict.fromkeys(paths)]


def train_config(preset: Preset, seeds: int, out_dir: str, total_episodes: int | None = None) -> TrainConfig:
    """The training of a preset (of its train_from preset if it names one), in OUT_DIR/<that preset>/train.

    `total_episodes` (None: the preset's own) trains every preset for that many episodes per seed; a finished
    shorter training in the same folder then resumes to the longer one."""
    path = Path(preset.path).with_name(f"{preset.train_from}.yaml") if preset.train_from else Path(preset.path)
    data = {key: value for key, value in read_yaml(str(path)).items() if key not in STUDY_KEYS}
    config = from_dict(TrainConfig, with_vehicle_defaults(TrainConfig, data), where=str(path))
    if config.grid:
        raise ConfigError(f"{path}: a study preset trains one setting over its seeds; its grid {list(config.grid)} "
                          "belongs in a train.py run (train.py --grid) or a sweep")
    if total_episodes is not None:
        config = dataclasses.replace(config, total_episodes=total_episodes)
    return dataclasses.replace(config, num_seeds=seeds, out_dir=os.path.join(out_dir, preset.training_name, "train"))


def eval_config(preset: Preset, config: TrainConfig, episodes: int, seed: int, out_dir: str) -> EvalConfig:
    """Every seed's best model on the paired test episodes, in the training env with the preset's `evaluate` over it."""
    evaluate = dict(preset.evaluate)
    env = {**to_dict(config.env), **evaluate.pop("env", {})}
    data = {**evaluate, "episodes": episodes, "seed": seed, "out_dir": os.path.join(out_dir, preset.name, "test"),
            "model": config.out_dir, "all_seeds": True, "env": env}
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


def evaluation_done(config: EvalConfig) -> bool:
    """The test folder holds an all-seeds evaluation with the same config (the env and the mission included)
    of the models its training chose last (a longer training may have chosen others)."""
    try:
        stored = _read_json(config.out_dir, "config.json")
        tested = [m["model"] for m in _read_json(config.out_dir, "seeds.json")["models"]]
        chosen = [b["model"] for b in _read_json(str(config.model), "summary.json")["validation"]["best"]]
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return False
    return stored == json.loads(json.dumps(to_dict(config))) and tested == chosen


def plan(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str,
         total_episodes: int | None = None) -> list[dict[str, Any]]:
    """What a run would do for each preset: train (new / resume / done) and evaluate (run / done)."""
    rows = []
    for preset in presets:
        config = train_config(preset, seeds, out_dir, total_episodes)
        evaluation = eval_config(preset, config, episodes, seed, out_dir)
        status = training_status(config)
        shown = f"{status} ({preset.train_from}'s)" if preset.train_from else status
        rows.append({"preset": preset.name, "question": preset.question, "train": shown,
                     "evaluate": "done" if status == "done" and evaluation_done(evaluation) else "run",
                     "episodes": config.total_episodes, "seeds": seeds})
    return rows


def run_study(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str,
              log: Callable[[str], Any] = print, progress: bool = True,
              total_episodes: int | None = None) -> dict[str, Any]:
    """Train and test every preset (skipping what the run folders hold), then write the report."""
    from auvjax.host.evaluation import run_evaluation
    from auvjax.host.training import run_training

    for preset in presets:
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
        evaluation = eval_config(preset, config, episodes, seed, out_dir)
        if evaluation_done(evaluation):
            log(f"{preset.name}: evaluation done ({evaluation.out_dir}), skipped")
        else:
            log(f"{preset.name}: testing each seed's best model on {episodes} paired episodes")
            run_evaluation(evaluation, progress=progress)
    return write_report(presets, seeds, episodes, seed, out_dir)


def write_report(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str) -> dict[str, Any]:
    """report.json/.csv/.md and report.png from each preset's test/seeds.json."""
    rows = []
    for preset in presets:
        data = _read_json(out_dir, preset.name, "test", "seeds.json")
        summary = _read_json(out_dir, preset.training_name, "train", "summary.json")
        row: dict[str, Any] = {"preset": preset.name, "question": preset.question, "seeds": len(data["models"]),
                               "models": [m["model"] for m in data["models"]],
                               "training episodes": min(summary["episodes"]),
                               "training minutes": round(summary["wall_time_s"] / 60, 2)}
        for metric in REPORT_METRICS:
            values = data["metrics"][metric]
            row.update({f"{metric} mean": values["mean"], f"{metric} low": values["low"],
                        f"{metric} high": values["high"], f"{metric} PID": values["PID"]})
        rows.append(row)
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
    lines = [f"# The study: each experiment's SAC (mean over seeds [95 % bootstrap]) against the PID, "
             f"{episodes} paired test episodes of seed {seed}", "",
             "| experiment | seeds | episodes | training min | " + " | ".join(REPORT_METRICS) + " |",
             "|---|---:|---:|---:|" + "---:|" * len(REPORT_METRICS)]
    for r in rows:
        lines.append(f"| {r['preset']} | {r['seeds']} | {r['training episodes']} | {r['training minutes']:.1f} | "
                     + " | ".join(cell(r, m) for m in REPORT_METRICS) + " |")
    lines += ["", "What each experiment asks:", ""] + [f"- `{r['preset']}`: {r['question']}" for r in rows]
    return "\n".join(lines) + "\n"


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
    axes[1].set_xticks(x, [r["preset"] for r in rows], rotation=45, ha="right")
    fig.tight_layout()
    with results.atomic_write(path, binary=True) as f:  # a temporary file of its own, as the sweep's figures
        fig.savefig(f, format="png", dpi=110)
    return path
