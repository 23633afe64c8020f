"""The study's example-episode figures (docs/task.md §6) as PNG files.

Each function takes named single-episode records, `{label: RolloutRecord}` with per-step
fields of shape (T, ...) holding only the episode's valid steps (see
`auvjax.evaluation.paired.select_episode`), and draws every controller in the same axes (PID, and
the SAC once it is added). The records of one figure must share their start and waypoint
(paired episodes). Figures are built on `matplotlib.figure.Figure` with the Agg canvas, so
no pyplot state or global backend is touched, and written with `results.atomic_write`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from auvjax import metrics
from auvjax.files.results import atomic_write
from auvjax.rollout import RolloutRecord

FIGURE_NAMES = ("trajectory_3d", "trajectory_xy_xz", "command_norm", "cross_track_error")


def check_records(records: Mapping[str, RolloutRecord]) -> tuple[np.ndarray, np.ndarray]:
    """(start (3,), waypoints (L, 3)) [m] shared by all records (L legs, 1 without a mission);
    raises if none given or not paired."""
    if not records:
        raise ValueError("plots need at least one record")
    first = next(iter(records.values()))
    start = np.asarray(first.start_position)
    waypoints = np.asarray(first.waypoints)[:int(first.num_legs)]
    for label, record in records.items():
        if np.asarray(record.position).ndim != 2:
            raise ValueError(f"record {label!r} must be one episode with position (T, 3), "
                             f"got {np.shape(record.position)}")
        other = np.asarray(record.waypoints)[:int(record.num_legs)]
        if not (other.shape == waypoints.shape and np.allclose(other, waypoints)
                and np.allclose(record.start_position, start)):
            raise ValueError(f"record {label!r} has another start or waypoint: figures compare paired episodes")
    return start, waypoints


def _path_label(waypoints: np.ndarray) -> str:
    return "start-waypoint line" if len(waypoints) == 1 else f"straight legs ({len(waypoints)})"


def path_with_start(record: RolloutRecord) -> np.ndarray:
    """(T + 1, 3) world positions [m], the start followed by the position after each step."""
    return np.concatenate([np.asarray(record.start_position)[None], np.asarray(record.position)], axis=0)


def save_figure(fig: Figure, path: str | os.PathLike) -> str:
    """Write `fig` as a PNG at `path` (atomically); the path."""
    with atomic_write(path, binary=True) as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")
    return os.fspath(path)


def controller_colours(records: Mapping[str, RolloutRecord]) -> dict[str, str]:
    return {label: f"C{i}" for i, label in enumerate(records)}


def plot_trajectory_3d(records: Mapping[str, RolloutRecord], path: str | os.PathLike, success_radius: float = 3.0,
                       title: str = "Trajectory") -> str:
    """3D world-frame path of each controller, the start, each waypoint and its success sphere [m]."""
    start, waypoints = check_records(records)
    fig = Figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    colours = controller_colours(records)
    for label, record in records.items():
        xyz = path_with_start(record)
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=colours[label], label=label, linewidth=1.5)
        ax.scatter(*xyz[-1], color=colours[label], marker="x", s=40)
    ax.plot(*np.concatenate([start[None], waypoints]).T, color="grey", linestyle="--", linewidth=1,
            label=_path_label(waypoints))
    azimuth, polar = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    for i, waypoint in enumerate(waypoints):
        ax.plot_wireframe(waypoint[0] + success_radius * np.cos(azimuth) * np.sin(polar),
                          waypoint[1] + success_radius * np.sin(azimuth) * np.sin(polar),
                          waypoint[2] + success_radius * np.cos(polar), color="tab:green", linewidth=0.4, alpha=0.6,
                          label=f"success sphere ({success_radius:g} m)" if i == 0 else None)
    ax.scatter(*start, color="black", marker="o", s=40, label="start")
    ax.scatter(*waypoints.T, color="tab:green", marker="*", s=120, label="waypoint" if len(waypoints) == 1 else
               "waypoints")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (up)", labelpad=12)
    ax.set_aspect("equal")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    return save_figure(fig, path)


def plot_projections(records: Mapping[str, RolloutRecord], path: str | os.PathLike, success_radius: float = 3.0,
                     title: str = "Trajectory projections") -> str:
    """XY (top view) and XZ (side view) panels with the 3 m circles and the straight start-waypoint line [m]."""
    start, waypoints = check_records(records)
    line = np.concatenate([start[None], waypoints])
    fig = Figure(figsize=(12, 5.5))
    axes = fig.subplots(1, 2)
    colours = controller_colours(records)
    circle_angle = np.linspace(0, 2 * np.pi, 100)
    for ax, (i, j), plane in zip(axes, ((0, 1), (0, 2)), ("XY (top view)", "XZ (side view)"), strict=True):
        for label, record in records.items():
            xyz = path_with_start(record)
            ax.plot(xyz[:, i], xyz[:, j], color=colours[label], label=label, linewidth=1.5)
            ax.plot(xyz[-1, i], xyz[-1, j], color=colours[label], marker="x")
        ax.plot(line[:, i], line[:, j], color="grey", linestyle="--", linewidth=1, label=_path_label(waypoints))
        for k, waypoint in enumerate(waypoints):
            ax.plot(waypoint[i] + success_radius * np.cos(circle_angle),
                    waypoint[j] + success_radius * np.sin(circle_angle),
                    color="tab:green", linewidth=1, label=f"success radius ({success_radius:g} m)" if k == 0 else None)
        ax.plot(start[i], start[j], "ko", label="start")
        ax.plot(waypoints[:, i], waypoints[:, j], marker="*", color="tab:green", markersize=12, linestyle="none",
                label="waypoint" if len(waypoints) == 1 else "waypoints")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]" if j == 1 else "z [m] (up)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.set_title(plane)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def _plot_over_time(records: Mapping[str, RolloutRecord], path: str | os.PathLike, control_dt: float,
                    values_of, first_step: int, ylabel: str, title: str, floor: float | None = None) -> str:
    """One per-step quantity of each record against time [s]; sample k is drawn at (k + first_step) dt."""
    check_records(records)
    fig = Figure(figsize=(9, 4.5))
    ax = fig.subplots()
    colours = controller_colours(records)
    for label, record in records.items():
        values = np.asarray(values_of(record))
        ax.plot(control_dt * np.arange(first_step, values.shape[0] + first_step), values, color=colours[label],
                label=label, linewidth=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    if floor is not None:
        ax.set_ylim(bottom=floor)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(title)
    return save_figure(fig, path)


def plot_command_norm(records: Mapping[str, RolloutRecord], path: str | os.PathLike, control_dt: float,
                      title: str = "Thruster command norm") -> str:
    """||u|| [rad/s] of the propeller commands against time [s]; the command of step k is issued at k dt."""
    return _plot_over_time(records, path, control_dt, metrics.command_norm, 0, "||u|| [rad/s]", title)


def plot_cross_track_error(records: Mapping[str, RolloutRecord], path: str | os.PathLike, control_dt: float,
                           title: str = "Cross-track error") -> str:
    """d_delta [m], distance to the straight start-waypoint line, against time [s] (after step k at (k+1) dt)."""
    return _plot_over_time(records, path, control_dt, metrics.cross_track_error, 1, "d_delta [m]", title, floor=0)


def plot_episode(records: Mapping[str, RolloutRecord], out_dir: str | os.PathLike, control_dt: float,
                 success_radius: float = 3.0, name: str = "episode") -> list[str]:
    """All four figures of one paired episode into `out_dir` as `{name}_{figure}.png`; returns their paths."""
    path = lambda figure: os.path.join(out_dir, f"{name}_{figure}.png")
    caption = f" ({name.replace('_', ' ')})"
    return [
        plot_trajectory_3d(records, path("trajectory_3d"), success_radius, "Trajectory" + caption),
        plot_projections(records, path("trajectory_xy_xz"), success_radius, "Trajectory projections" + caption),
        plot_command_norm(records, path("command_norm"), control_dt, "Thruster command norm ||u||" + caption),
        plot_cross_track_error(records, path("cross_track_error"), control_dt,
                               "Cross-track error d_delta" + caption),
    ]


def plot_training_curve(curves: Mapping[str, tuple[np.ndarray, np.ndarray]], path: str | os.PathLike, xlabel: str,
                        ylabel: str, title: str, smooth: int | None = None, marker: str | None = None,
                        shade: tuple[float, float, str] | None = None) -> str:
    """One training curve per label (a seed) from (x, y) arrays; `smooth` adds a trailing moving average [points].

    shade: (x from, x to, label) of a span to mark, such as the episodes the PID drove.
    """
    fig = Figure(figsize=(9, 4.5))
    ax = fig.subplots()
    if shade is not None:
        ax.axvspan(shade[0], shade[1], color="0.85", label=shade[2])
    for i, (label, (x, y)) in enumerate(curves.items()):
        x, y = np.asarray(x), np.asarray(y, float)
        colour = f"C{i}"
        if smooth and y.size >= 2:
            window = min(smooth, y.size)
            average = np.convolve(y, np.ones(window) / window, mode="valid")
            ax.plot(x, y, color=colour, linewidth=0.5, alpha=0.35)
            ax.plot(x[window - 1:], average, color=colour, linewidth=1.5, label=f"{label} ({window}-point mean)")
        else:
            ax.plot(x, y, color=colour, linewidth=1.2, marker=marker, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if curves or shade is not None:
        ax.legend(fontsize=8)
    ax.set_title(title)
    return save_figure(fig, path)


def plot_validation(curves: Mapping[str, Mapping[str, np.ndarray]], reference: Mapping[str, float],
                    path: str | os.PathLike, reference_label: str = "PID", unit: str = "rad/s") -> str:
    """Validation success [%] and mean sum ||u|| [`unit`, the commands'] per model (x: episodes), one line per seed.

    `curves` maps a label (a seed) to arrays "model", "success", "mean_sum_u"; `reference` (the
    baseline's row on the same episodes, `reference_label`) is drawn as a horizontal line in each panel.
    """
    fig = Figure(figsize=(12, 4.5))
    axes = fig.subplots(1, 2)
    labels = ("success [%]", f"mean sum ||u|| [{unit}]")
    for ax, name, label in zip(axes, ("success", "mean_sum_u"), labels, strict=True):
        for i, (seed, curve) in enumerate(curves.items()):
            ax.plot(curve["model"], curve[name], color=f"C{i}", marker="o", linewidth=1.2, label=seed)
        ax.axhline(float(reference[name]), color="black", linestyle="--", linewidth=1, label=reference_label)
        ax.set_xlabel("model [episodes]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title("Validation success (mean action)")
    axes[1].set_title("Validation mean sum ||u||")
    return save_figure(fig, path)
