"""What a run leaves for its reader: the study's training figures and summary.json."""

from __future__ import annotations

import json
import os
from typing import Any

import jax
import numpy as np

from auvjax.config import (
    TrainConfig,
    members,
    run_config_from_dict,
)
from auvjax.evaluation import plots, selection
from auvjax.evaluation.selection import PID_VALIDATION_FILE, VALIDATION_FILE
from auvjax.files import checkpoints
from auvjax.learning.trainer import TrainerState
from auvjax.policies.baseline import baseline_label
from auvjax.training.run_files import BLOCK, EPISODE_FIELDS, LOSS_FIELDS, MetricFile, successes_per_block
from auvjax.training.run_state import Run
from auvjax.vehicles import load_vehicle

TRAINING_FIGURES = ("reward_per_episode", "q_loss", "value_loss", "policy_loss", "successes_per_100", "validation")


def demonstration_span(config: TrainConfig, num_episodes: int) -> tuple[float, float, str] | None:
    """The episodes the PID drove (the run config's demonstrations), as a span for the episode-axis figures."""
    if config.demonstrations == "pid_only":
        return (0.0, float(max(num_episodes, 1)), "the PID drove every episode")
    if config.demonstrations == "bootstrap":
        return (0.0, float(config.demonstration_episodes), "the PID drove (bootstrap)")
    return None


def write_figures(out_dir: str) -> list[str]:
    """The study's training figures from a run's episodes.csv and losses.csv, and the validation figure, as PNGs."""
    episodes = MetricFile(os.path.join(out_dir, "episodes.csv"), EPISODE_FIELDS).read()
    losses = MetricFile(os.path.join(out_dir, "losses.csv"), LOSS_FIELDS).read()
    with open(os.path.join(out_dir, "config.json"), encoding="utf-8") as f:
        config = run_config_from_dict(json.load(f), where="config.json")
    labels = [m.label for m in members(config)]
    folder = os.path.join(out_dir, "figures")
    path = lambda name: os.path.join(folder, f"{name}.png")
    by_member = lambda rows, m: [row for row in rows if int(row["member"]) == m]
    returns = {label: np.array([float(r["return"]) for r in by_member(episodes, m)]) for m, label in enumerate(labels)}
    blocks = {label: np.array(successes_per_block([int(r["success"]) for r in by_member(episodes, m)]))
              for m, label in enumerate(labels)}
    shade = demonstration_span(config, max((len(v) for v in returns.values()), default=0))
    files = [plots.plot_training_curve({k: (np.arange(1, len(v) + 1), v) for k, v in returns.items()},
                                       path("reward_per_episode"), "episode", "total reward",
                                       "Total reward per episode", smooth=BLOCK, shade=shade)]
    for name, label in (("q_loss", "Q loss J_Q"), ("value_loss", "V loss J_V"), ("policy_loss", "policy loss J_pi")):
        curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for m, label in enumerate(labels):
            rows = [r for r in by_member(losses, m) if r[name] != ""]
            curves[label] = (np.array([int(r["env_steps"]) for r in rows]), np.array([float(r[name]) for r in rows]))
        files.append(plots.plot_training_curve(curves, path(name), "environment steps", label,
                                               f"{label} (mean per chunk)"))
    files.append(plots.plot_training_curve({k: (BLOCK * np.arange(1, len(v) + 1), v) for k, v in blocks.items()},
                                           path("successes_per_100"), "episodes", f"successes per {BLOCK} episodes",
                                           f"Successes per {BLOCK} episodes", marker="o", shade=shade))
    rows = selection.read_rows(os.path.join(out_dir, VALIDATION_FILE))
    with open(os.path.join(out_dir, PID_VALIDATION_FILE), encoding="utf-8") as f:
        reference = json.load(f)
    vehicle = load_vehicle(config.env.vehicle)
    validation_curves: dict[str, dict[str, np.ndarray]] = {}
    for m, label in enumerate(labels):
        mine = sorted((row for row in rows if row["member"] == m), key=lambda row: row["model"])
        validation_curves[label] = {name: np.array([row[name] for row in mine])
                                    for name in ("model", "success", "mean_sum_u")}
    files.append(plots.plot_validation(validation_curves, reference["row"], path("validation"),
                                       baseline_label(vehicle), vehicle.actuators.command_labels.unit))
    return files


def run_summary(run: Run, state: TrainerState, compile_s: dict[str, float], finished: bool,
             stopped_by_time_limit: bool) -> dict[str, Any]:
    """summary.json of a run after this command: counts, times, the best model of each member, figures."""
    config = run.config
    figures = write_figures(config.out_dir)
    host = jax.device_get(state)
    rows = selection.read_rows(run.validation_file.path)
    best = [selection.best_model([row for row in rows if row["member"] == m.index]) for m in run.members]
    wall_time = run.wall_time()
    return {
        "seeds": run.seeds,
        "members": [{"member": m.index, "seed": m.seed, "setting": m.setting, "label": m.label} for m in run.members],
        "successes_per_100": [successes_per_block(s) for s in run.successes],
        "episodes": list(run.counts),
        "env_steps": np.asarray(host.env_steps).tolist(),
        "grad_steps": np.asarray(host.grad_steps).tolist(),
        "chunks": run.chunk,
        "wall_time_s": wall_time,
        "compile_s": compile_s["trainer"],
        "validation_compile_s": compile_s["validation"],
        "validation_s": run.validation_s,
        "validation_share": run.validation_s / wall_time,
        "validation": {
            "episodes": config.validation_episodes, "validation_seed": config.validation_seed,
            "rule": selection.BEST_MODEL_RULE, "pid": run.pid_row,
            "best": [{"member": m.index, "seed": m.seed, "setting": m.setting, "model": row["model"], "row": row}
                     for m, row in zip(run.members, best, strict=True)],
        },
        "finished": finished,
        "stopped_by_time_limit": stopped_by_time_limit,
        "stopped_by_callback": run.stop_after_validation,
        "stopped_when_done": run.done,
        "stop_rule": run.stop_rule.summary() if run.stop_rule is not None else None,
        "models": checkpoints.list_models(config.out_dir),
        "figures": [os.path.relpath(path, config.out_dir) for path in figures],
    }
