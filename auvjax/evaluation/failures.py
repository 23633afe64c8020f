"""Where and how a controller's test episodes fail: each failed episode's place and manner, and a figure of them.

`rerun_episodes` rolls chosen test episodes of an evaluation again through the same chunked
rollout (`episodes.evaluate_policy`), a whole chunk at a time, so every episode's record is the
test's own (a record depends on its key, the chunk size and its place in the chunk, never on the
other chunks). `classify` names where a failed episode ended (FAILURE_CLASSES: a wall, the
surface, the floor, a timeout near or away from the waypoint's sphere, a divergence) and whether
it came to the sphere first (an overshoot), from its recorded path; `plot_failures` draws the
failed paths beside typical successes, with the box's collision planes. `record_row` (of a record) and
`recorded_rows` (of an evaluation's episodes.csv) count a controller's failures by kind with their
exact interval, and `row_table` prints them.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import jax
import numpy as np
from matplotlib.figure import Figure

from auvjax import metrics, rollout
from auvjax.config import ConfigError, EvalConfig, from_dict
from auvjax.evaluation import selection
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy, outcome_names, select_episode
from auvjax.evaluation.plots import path_with_start, save_figure
from auvjax.policies.base import Policy
from auvjax.rollout import RolloutRecord
from auvjax.task import missions
from auvjax.task.env import EnvParams

# A path that came within this many success radii of the waypoint came to the sphere: a collision after
# it is an overshoot, a timeout after it one "near the sphere".
NEAR_SPHERE_RADII = 2.0
FAILURE_CLASSES = ("wall", "surface", "floor", "timeout near the sphere", "timeout away from the sphere", "diverged")
CLASS_COLOURS = dict(zip(FAILURE_CLASSES, ("tab:red", "tab:blue", "tab:brown", "tab:orange", "tab:purple",
                                           "black"), strict=True))


def folder_config(folder: str) -> EvalConfig:
    """The EvalConfig of an evaluate.py folder, its SAC pinned to the model number it tested (sac_model.json)."""
    with open(os.path.join(folder, "config.json"), encoding="utf-8") as f:
        config = from_dict(EvalConfig, json.load(f), where=f"{folder}/config.json")
    if config.all_seeds:
        raise ConfigError(f"{folder} is an --all-seeds evaluation: evaluate one --member to re-roll its episodes")
    source = os.path.join(folder, "sac_model.json")
    if config.model is not None and os.path.isfile(source):
        with open(source, encoding="utf-8") as f:
            model = json.load(f)
        config = dataclasses.replace(config, model=f"{model['run_dir']}:{model['model']}")
    return config


def rerun_episodes(env_params: EnvParams, policy: Policy, policy_params: Any, seed: int, num_episodes: int,
                   chunk: int, indices: Iterable[int],
                   mission: missions.MissionSpec | None = None) -> dict[int, RolloutRecord]:
    """{index: single-episode host record} of test episodes `indices` of (seed, num_episodes, chunk).

    Only the chunks that hold an index are rolled out, each whole and padded as the test padded it.
    """
    wanted = sorted(set(int(i) for i in indices))
    if any(not 0 <= i < num_episodes for i in wanted):
        raise ValueError(f"episode indices must lie in [0, {num_episodes}), got {wanted}")
    keys = rollout.episode_keys(seed, num_episodes)
    episodes: dict[int, RolloutRecord] = {}
    for start in sorted({i - i % chunk for i in wanted}):
        stop = min(start + chunk, num_episodes)
        record = evaluate_policy(env_params, policy, policy_params, keys[start:stop], chunk, fields=HOST_FIELDS,
                                 mission=mission)
        episodes.update({i: select_episode(record, i - start) for i in wanted if start <= i < stop})
    return episodes


def episode_outcome(episode: RolloutRecord) -> str:
    """The outcome name (metrics.OUTCOMES, or 'unfinished') of a single-episode record."""
    return str(outcome_names(jax.tree.map(lambda x: x[None], episode))[0])


def _where(outcome: str, last: np.ndarray, closest: float, near: float, env_params: EnvParams) -> str:
    if outcome == "collision":
        if last[2] > float(env_params.z_max):
            return "surface"
        return "floor" if last[2] < float(env_params.z_min) else "wall"
    if outcome == "timeout":  # near: it came to the sphere and did not get in (loitered, orbited, was pushed off)
        return "timeout near the sphere" if closest < near else "timeout away from the sphere"
    return outcome


def classify(episode: RolloutRecord, env_params: EnvParams) -> dict[str, Any]:
    """Where and how one episode (a single-episode host record, valid steps only) ended, from its path.

    Returns its outcome, `class` (FAILURE_CLASSES, or the outcome of a success; a timeout is near
    the sphere when it came within NEAR_SPHERE_RADII success radii of the waypoint), `overshoot` (a
    collision after coming that close), its closest
    approach [m] and step, final distance [m], last speed over ground [m/s], steps, the waypoint's
    clearance [m] to the surface, the floor and the nearest wall with the nearest of them, its
    distance from the start [m] and from the nearest face of the waypoint box [m] (0: on its edge).
    """
    position, distance = np.asarray(episode.position), np.asarray(episode.distance)
    waypoint = np.asarray(episode.waypoint)
    outcome = episode_outcome(episode)
    near = NEAR_SPHERE_RADII * float(env_params.success_radius)
    closest_step = int(np.argmin(distance))
    path = path_with_start(episode)
    clearance = {"surface": float(env_params.z_max) - float(waypoint[2]),
                 "floor": float(waypoint[2]) - float(env_params.z_min),
                 "wall": float(env_params.xy_limit) - float(np.max(np.abs(waypoint[:2])))}
    return {
        "outcome": outcome,
        "class": _where(outcome, position[-1], float(distance[closest_step]), near, env_params),
        "overshoot": outcome == "collision" and float(distance[closest_step]) < near,
        "closest_m": float(distance[closest_step]), "closest_step": closest_step + 1,
        "final_distance_m": float(distance[-1]),
        "final_speed_m_s": float(np.linalg.norm(path[-1] - path[-2]) / float(env_params.control_dt)),
        "steps": int(position.shape[0]),
        **{f"waypoint_{bound}_clearance_m": value for bound, value in clearance.items()},
        "nearest_bound": min(clearance, key=lambda bound: clearance[bound]),
        "start_distance_m": float(np.linalg.norm(waypoint - np.asarray(episode.start_position))),
        "waypoint_box_edge_m": float(np.min(np.minimum(waypoint - np.asarray(env_params.waypoint_low),
                                                       np.asarray(env_params.waypoint_high) - waypoint))),
    }


def _draw_bounds(ax: Any, env_params: EnvParams, vertical: bool) -> None:
    """The collision planes in a panel: the walls at +-xy_limit; in the side view the surface and the floor."""
    style = {"color": "grey", "linewidth": 1, "linestyle": ":"}
    limit = float(env_params.xy_limit)
    if np.isfinite(limit):
        ax.axvline(-limit, **style)
        ax.axvline(limit, **style)
        if not vertical:
            ax.axhline(-limit, **style)
            ax.axhline(limit, **style)
    if vertical:
        ax.axhline(float(env_params.z_max), **style)
        ax.axhline(float(env_params.z_min), **style)


def plot_failures(failed: Mapping[int, tuple[RolloutRecord, str]], successes: Mapping[int, RolloutRecord],
                  env_params: EnvParams, path: str | os.PathLike, title: str) -> str:
    """Top view, side view and distance over time of the failed episodes (coloured by class) beside successes.

    failed: {episode: (record, class)}; successes: {episode: record}; records as `rerun_episodes` gives them.
    Each failed path ends in an x, its waypoint is a star of its colour; successes are grey.
    """
    fig = Figure(figsize=(16, 5.5))
    top, side, over_time = fig.subplots(1, 3)
    labelled: set[str] = set()
    for episode in successes.values():
        xyz = path_with_start(episode)
        label = None if "success" in labelled else "typical successes"
        labelled.add("success")
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.plot(xyz[:, i], xyz[:, j], color="0.6", linewidth=0.8, label=label)
        over_time.plot(np.arange(1, len(episode.distance) + 1) * float(env_params.control_dt),
                       np.asarray(episode.distance), color="0.6", linewidth=0.8, label=label)
    for index, (episode, where) in failed.items():
        xyz, colour = path_with_start(episode), CLASS_COLOURS[where]
        label = None if where in labelled else where
        labelled.add(where)
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.plot(xyz[:, i], xyz[:, j], color=colour, linewidth=1.4, label=label)
            ax.plot(xyz[-1, i], xyz[-1, j], color=colour, marker="x", markersize=8)
            ax.plot(episode.waypoint[i], episode.waypoint[j], color=colour, marker="*", markersize=11)
            ax.annotate(str(index), (xyz[-1, i], xyz[-1, j]), fontsize=7, color=colour)
        over_time.plot(np.arange(1, len(episode.distance) + 1) * float(env_params.control_dt),
                       np.asarray(episode.distance), color=colour, linewidth=1.4, label=label)
    for ax, vertical, name in ((top, False, "XY (top view)"), (side, True, "XZ (side view)")):
        _draw_bounds(ax, env_params, vertical)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m] (up)" if vertical else "y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{name}; dotted: collision planes")
    over_time.axhline(float(env_params.success_radius), color="tab:green", linewidth=1, label="success radius")
    over_time.set_xlabel("time [s]")
    over_time.set_ylabel("distance to the waypoint [m]")
    over_time.set_yscale("log")
    over_time.grid(True, alpha=0.3)
    over_time.legend(fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def class_counts(classes: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """{class: episodes} over FAILURE_CLASSES (zeros kept), plus "overshoot" (collisions after the sphere)."""
    counts = {name: sum(1 for row in classes if row["class"] == name) for name in FAILURE_CLASSES}
    return {**counts, "overshoot": sum(1 for row in classes if row["overshoot"])}


def record_row(label: str, record: RolloutRecord) -> dict[str, Any]:
    """A controller's failures by kind with their exact interval, mean Σ‖u‖ and mean steps, from its episodes."""
    outcomes = {name: int(np.sum(flags)) for name, flags in metrics.episode_outcomes(record).items()}
    steps = np.asarray(metrics.episode_length(record))
    sum_u = np.sum(np.where(record.valid, metrics.command_norm(record), 0.0), axis=-1)
    return {"controller": label, **selection.failure_columns(outcomes, len(steps)),
            "mean_sum_u": float(np.mean(sum_u)), "mean_steps": float(np.mean(steps))}


def recorded_rows(folder: str, labels: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """`record_row`'s row of each controller of an evaluate.py folder (all, or `labels`), from its episodes.csv."""
    with open(os.path.join(folder, "episodes.csv"), newline="", encoding="utf-8") as f:
        recorded = list(csv.DictReader(f))
    rows = []
    for label in labels or list(dict.fromkeys(r["controller"] for r in recorded)):
        mine = [r for r in recorded if r["controller"] == label]
        if not mine:
            raise ConfigError(f"{folder}/episodes.csv has no episodes of {label!r}")
        counts = {name: sum(1 for r in mine if r["outcome"] == name) for name in metrics.OUTCOMES}
        rows.append({"controller": label, **selection.failure_columns(counts, len(mine)),
                     "mean_sum_u": float(np.mean([float(r["sum_command_norm_rad_s"]) for r in mine])),
                     "mean_steps": float(np.mean([int(r["steps"]) for r in mine]))})
    return rows


def row_table(rows: Sequence[Mapping[str, Any]], extra: tuple[str, Callable[[Mapping[str, Any]], str]] | None = None
              ) -> str:
    """A Markdown table of `record_row` rows: failures by kind, the rate with its exact 95 % interval, mean Σ‖u‖
    and steps; `extra` = (header, cell of a row) adds a last column."""
    head, cell = extra or ("", lambda row: "")
    lines = ["| controller | failures (kind) | rate [exact 95 %] | mean Σ‖u‖ (1e5 rad/s) | mean steps |"
             + (f" {head} |" if extra else ""), "|---|---|---:|---:|---:|" + ("---:|" if extra else "")]
    for row in rows:
        lines.append(f"| {row['controller']} | {selection.format_failures(row)} | "
                     f"{100 * row['failures'] / row['episodes']:.2f} % [{row['failure_low_pct']:.2f}, "
                     f"{row['failure_high_pct']:.2f}] | {row['mean_sum_u'] / 1e5:.3f} | {row['mean_steps']:.1f} |"
                     + (f" {cell(row)} |" if extra else ""))
    return "\n".join(lines)
