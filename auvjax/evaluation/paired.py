"""Paired test episodes of one or more controllers: the library side of `evaluate.py`.

Every controller runs on the same episode keys (`rollout.episode_keys(seed, episodes)`), hence
the same waypoints, start yaws, currents and noise draws (docs/task.md §6). Episodes are simulated
in jitted chunks of a fixed size (the last chunk padded, so there is one compile) and brought
to the host as numpy. A controller is a label, a Policy and its params: the SAC from a
checkpoint becomes one more `Controller` in `make_controllers`, one more column everywhere.
`--model RUN_DIR` picks, per member (a seed, or a seed of a grid setting), the best model of the
run's validation (`selection.best_model` over RUN_DIR/validation.csv); `RUN_DIR:N` and
`RUN_DIR:latest` name a checkpoint. `all_seeds` evaluates every member's model on the same
episodes and adds the mean of each metric across seeds with its percentile-bootstrap interval
(`selection.bootstrap_interval`) next to the PID: one set of intervals per grid setting.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np
from tqdm import tqdm

from auvjax import metrics, rollout
from auvjax.config import EvalConfig, format_setting, members, to_dict
from auvjax.evaluation import plots, selection
from auvjax.evaluation.controllers import (
    load_ensemble_controller,
    load_sac_controller,
    make_controllers,
    mission_spec,
    parse_model_spec,
)
from auvjax.evaluation.episodes import (
    HOST_FIELDS,
    episode_rows,
    evaluate_policy,
    metric_rows,
    outcome_names,
    select_episode,
)
from auvjax.files import checkpoints, provenance, results
from auvjax.rollout import RolloutRecord
from auvjax.task.env import EnvParams, make_env_params
from auvjax.vehicles import CommandLabels

CONFIDENCE = 0.95  # of the across-seed bootstrap intervals of --all-seeds
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


def leg_text(legs: Mapping[str, Sequence[Mapping[str, float]]]) -> str:
    """The per-leg tables of a mission evaluation: per controller, one column per leg any mission has."""
    blocks = []
    for label, rows in legs.items():
        columns = {f"leg {int(row['leg'])}": {name: value for name, value in row.items() if name != "leg"}
                   for row in rows if row["missions"] > 0}
        blocks.append(f"{label}\n{results.format_table(columns)}")
    return "\n\n".join(blocks)


def labelled_episode(records: Mapping[str, RolloutRecord], index: int) -> dict[str, RolloutRecord]:
    """Episode `index` of every controller, labelled with its outcome and steps ("PID (success, 212 steps)")."""
    episodes = {}
    for label, record in records.items():
        episode = select_episode(record, index)
        outcome = outcome_names(jax.tree.map(lambda x: x[None], episode))[0]
        episodes[f"{label} ({outcome}, {episode.valid.shape[0]} steps)"] = episode
    return episodes


def write_example_figures(records: Mapping[str, RolloutRecord], index: int, out_dir: str, control_dt: float,
                          success_radius: float) -> list[str]:
    """The four figures of episode `index`, every controller in each, legends with outcome and steps."""
    return plots.plot_episode(labelled_episode(records, index), out_dir, control_dt, success_radius,
                              name=f"episode_{index}")


def write_animations(records: Mapping[str, RolloutRecord], first: int, count: int, out_dir: str,
                     control_dt: float, max_command: float, labels: CommandLabels,
                     success_radius: float) -> list[str]:
    """episode_N.gif of episodes first .. first + count - 1 (auvjax.evaluation.animation), its commands
    named by `labels` (the vehicle's actuators')."""
    from auvjax.evaluation.animation import animate_episode

    return [animate_episode(labelled_episode(records, index), os.path.join(out_dir, f"episode_{index}.gif"),
                            control_dt, max_command, labels, success_radius, title=f"Episode {index}")
            for index in range(first, first + count)]


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """What `evaluate` measured: each controller's episodes and the table, before any file is written."""

    records: dict[str, RolloutRecord]  # {controller label: its paired episodes (host arrays)}
    sources: list[dict[str, Any]]  # each SAC's source (run folder, model N, seed)
    result: dict[str, Any]  # what run_evaluation returns, but "files"
    env_params: EnvParams  # the env the episodes flew (control step, command scale, vehicle's power curve)
    ensemble: dict[str, Any] | None = None  # with --ensemble: its rule and its members' sources


def run_evaluation(config: EvalConfig, progress: bool = True) -> dict[str, Any]:
    """Evaluate the configured controllers on paired episodes and publish the run folder.

    Writes config.json, versions.json, metrics.json ({label: summary}), metrics.csv, episodes.csv,
    the example episode's four PNGs and `config.animate` GIFs into `config.out_dir`; with `config.model`
    also sac_model.json (run folder, resolved model N, seed); with `config.ensemble` the column "SAC ensemble"
    (the run's members as one controller, after the seeds' columns with all_seeds, left out of the seeds'
    intervals) and ensemble.json (its rule and members) instead of sac_model.json. With `config.all_seeds` the columns
    are PID and "SAC <member label>" for every member ("SAC seed 3", "SAC seed 3, sac.alpha=0.1"),
    and seeds.json / seeds.csv hold each metric's mean across seeds with its bootstrap interval, per
    grid setting (instead of sac_model.json; seeds.json names the models; "metrics" is the one
    setting's intervals, null with a grid, "settings" lists every setting's).
    The files are written into a staging folder that then replaces `config.out_dir` as a whole
    (`results.published_folder`): a reader never sees a mix of two evaluations' files.
    Returns {"metrics": {label: summary}, "table": str, "files": [paths], "seconds": {label: wall s}},
    plus "seeds" (the intervals; None with a grid), "settings" and "seeds_table" (str) with all_seeds.
    Raises results.RunDirError before anything is read or written if `config.out_dir` is a file,
    cannot be created, or holds another kind of run (a training run folder).
    """
    results.check_run_dir(config.out_dir, "evaluation")
    evaluation = evaluate(config, progress)
    files = write_evaluation(config, evaluation)
    return {**evaluation.result, "files": files}


def evaluate(config: EvalConfig, progress: bool = True) -> Evaluation:
    """The controllers of `config` on its paired episodes: records, tables and intervals (run_evaluation's)."""
    env_params = make_env_params(config.env)
    controllers = make_controllers(dataclasses.replace(config, model=None, all_seeds=False, ensemble=False),
                                   env_params)
    sources = []
    groups: dict[str, list[int]] = {}  # all_seeds: the members of each grid setting ("" without a grid)
    if config.all_seeds:
        assert config.model is not None  # EvalConfig requires --model with all_seeds
        for member in members(checkpoints.load_config(parse_model_spec(config.model)[0])):
            sac, source = load_sac_controller(dataclasses.replace(config, member=member.index), env_params)
            controllers.append(dataclasses.replace(sac, label=f"SAC {member.label}"))
            sources.append(source)
            groups.setdefault(format_setting(member.setting), []).append(member.index)
    elif config.model is not None and not config.ensemble:
        sac, source = load_sac_controller(config, env_params)
        controllers.append(sac)
        sources.append(source)
    ensemble = None
    if config.ensemble:
        sac, ensemble = load_ensemble_controller(config, env_params)
        controllers.append(sac)
    mission = mission_spec(config, env_params)
    keys = rollout.episode_keys(config.seed, config.episodes)
    records: dict[str, RolloutRecord] = {}
    seconds: dict[str, float] = {}
    for controller in controllers:
        started = time.perf_counter()
        with tqdm(total=config.episodes, desc=controller.label, unit="episode", disable=not progress) as bar:
            records[controller.label] = evaluate_policy(env_params, controller.policy, controller.params, keys,
                                                        config.chunk, fields=HOST_FIELDS, progress=bar.update,
                                                        mission=mission)
        seconds[controller.label] = time.perf_counter() - started
    columns = {label: metrics.summary(record, env_params) for label, record in records.items()}
    if mission is not None:
        for label, record in records.items():
            columns[label]["mean legs reached"] = float(np.mean(metrics.legs_reached(record)))
            columns[label]["mean legs"] = float(np.mean(record.num_legs))
    result: dict[str, Any] = {"metrics": columns, "table": results.format_table(columns), "seconds": seconds}
    if config.all_seeds:
        sac_columns = [columns[c.label] for c in controllers[1:1 + len(sources)]]  # the seeds, not the ensemble
        settings = [{"setting": sources[indices[0]]["setting"], "members": indices,
                     "metrics": seed_intervals(columns[controllers[0].label], [sac_columns[i] for i in indices],
                                                 controllers[0].label)}
                    for indices in groups.values()]
        tables = [(f"setting {format_setting(group['setting'])}\n" if group["setting"] else "")
                  + results.format_table(interval_columns(group["metrics"])) for group in settings]
        result.update(seeds=settings[0]["metrics"] if len(settings) == 1 else None, settings=settings,
                      seeds_table="\n\n".join(tables))
    if mission is not None:
        legs = {label: metrics.leg_table(record, env_params) for label, record in records.items()}
        result.update(legs=legs, legs_table=leg_text(legs))
    return Evaluation(records, sources, result, env_params, ensemble)


def write_evaluation(config: EvalConfig, evaluation: Evaluation) -> list[str]:
    """Publish an evaluation's files into `config.out_dir` as a whole (run_evaluation's docstring); their paths."""
    records, sources, result = evaluation.records, evaluation.sources, evaluation.result
    columns, has_legs = result["metrics"], "legs" in result
    with results.published_folder(config.out_dir, "evaluation") as folder:
        path = lambda name: os.path.join(folder, name)
        files = [
            results.write_json_atomic(path("config.json"), to_dict(config)),
            results.write_json_atomic(path("versions.json"), provenance.package_versions()),
            results.write_json_atomic(path("metrics.json"), columns),
            results.write_csv_atomic(path("metrics.csv"), metric_rows(columns)),
            results.write_csv_atomic(path("episodes.csv"),
                                     [row for label, record in records.items()
                                      for row in episode_rows(label, record, evaluation.env_params)]),
        ]
        if sources and not config.all_seeds:
            files.append(results.write_json_atomic(path("sac_model.json"), sources[0]))
        if evaluation.ensemble is not None:
            files.append(results.write_json_atomic(path("ensemble.json"), evaluation.ensemble))
        if has_legs:
            files.append(results.write_csv_atomic(path("legs.csv"), [
                {"controller": label, **row} for label, rows in result["legs"].items() for row in rows]))
        if config.all_seeds:
            files += [
                results.write_json_atomic(path("seeds.json"), {
                    "confidence": CONFIDENCE, "num_resamples": BOOTSTRAP_RESAMPLES, "bootstrap_seed": BOOTSTRAP_SEED,
                    "models": sources, "metrics": result["seeds"], "settings": result["settings"]}),
                results.write_csv_atomic(path("seeds.csv"), [
                    row for group in result["settings"]
                    for row in seed_rows(group["metrics"], [sources[i] for i in group["members"]])]),
            ]
        control_dt = evaluation.env_params.control_dt
        files += write_example_figures(records, config.example_episode, folder, control_dt, config.env.success_radius)
        files += write_animations(records, config.example_episode, config.animate, folder, control_dt,
                                  float(evaluation.env_params.max_command_rad_s),
                                  evaluation.env_params.vehicle.actuators.command_labels, config.env.success_radius)
    return [os.path.join(config.out_dir, os.path.relpath(f, folder)) for f in files]


def seed_intervals(reference: Mapping[str, float], per_seed: list[Mapping[str, float]],
                   reference_label: str = "PID") -> dict[str, dict[str, Any]]:
    """{metric: the baseline's value, the SAC's mean across seeds with its bootstrap interval, the per-seed values}.

    The baseline's value is each row's first entry, under its label (`reference_label`: "PID", or a fin
    vehicle's "autopilot").

    A seed whose value of a metric is NaN (an "(S)" row of a seed without successes) is left out of
    that metric's mean and interval; "seeds" counts the values used (mean, low, high NaN if none).
    """
    intervals = {}
    for name in reference:
        if name == "episodes":
            continue
        values = [summary[name] for summary in per_seed]
        finite = [value for value in values if np.isfinite(value)]
        mean, low, high = (selection.bootstrap_interval(finite, CONFIDENCE, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)
                           if finite else (np.nan, np.nan, np.nan))
        intervals[name] = {reference_label: reference[name], "mean": mean, "low": low, "high": high,
                           "seeds": len(finite), "per_seed": values}
    return intervals


def interval_columns(intervals: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Table columns baseline | SAC mean | 95% low | 95% high of `seed_intervals` (for `results.format_table`)."""
    percent = f"{100 * CONFIDENCE:g}%"
    reference = baseline_of(intervals)
    names = {reference: reference, "mean": "SAC mean", "low": f"{percent} low", "high": f"{percent} high"}
    return {label: {metric: row[key] for metric, row in intervals.items()} for key, label in names.items()}


def seed_rows(intervals: Mapping[str, Mapping[str, Any]], sources: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows of seeds.csv: (grid setting,) metric, baseline, mean, low, high, seeds used, then one column per seed.

    Without a grid a seed's column names its model (`seed 3 (model 2400)`); with one, the settings'
    rows share the columns `seed 3` and the models are in seeds.json.
    """
    setting = sources[0].get("setting") or {}
    reference = baseline_of(intervals)
    column = (lambda source: f"seed {source['seed']}") if setting else (
        lambda source: f"seed {source['seed']} (model {source['model']})")
    return [{**({"setting": format_setting(setting)} if setting else {}), "metric": metric, reference: row[reference],
             "mean": row["mean"], "low": row["low"], "high": row["high"], "seeds": row["seeds"],
             **{column(source): value for source, value in zip(sources, row["per_seed"], strict=True)}}
            for metric, row in intervals.items()]


def baseline_of(intervals: Mapping[str, Mapping[str, Any]]) -> str:
    """The baseline's label in `seed_intervals` rows: each row's first key."""
    return next(iter(next(iter(intervals.values()))))
