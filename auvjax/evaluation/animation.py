"""Animated test episodes (`evaluate.py --animate K`): one GIF per paired episode, every controller in it.

Left panel: each controller's world-frame path (ENU, z up) drawn up to the frame's time, the
vehicle's position as a dot, the straight start-waypoint line (the PID's guidance line) and the
waypoint's success sphere. Right panel: each controller's commands at that time, one group of bars
per command, on the action scale, labelled as the vehicle's actuator model names them
(`Actuators.command_labels`): a thruster vehicle's thrusters 0..n-1 [rad/s], a fin vehicle's
rudder, stern planes and propeller [fraction of full scale]. The records are those of
`auvjax.evaluation.plots` (single episodes, valid steps only, paired). Frames are drawn on an Agg canvas
(no pyplot state), at most `max_frames` of them (every `stride`-th step, the last step always
included), and written as a looping GIF with Pillow (matplotlib's own dependency) through
`results.atomic_write`: a reader never sees a partial file.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from auvjax.evaluation.plots import check_records, controller_colours, path_with_start
from auvjax.files.results import atomic_write
from auvjax.rollout import RolloutRecord
from auvjax.vehicles import CommandLabels

MAX_FRAMES = 150  # a 1000-step episode becomes about 150 frames: a GIF of a few MB at most
FRAMES_PER_SECOND = 10


def frame_steps(num_steps: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """The steps drawn, 0 (the start) to `num_steps` (after the last step), at most `max_frames` + 1 of them."""
    if num_steps < 0 or max_frames < 1:
        raise ValueError(f"need num_steps >= 0 and max_frames >= 1, got {num_steps} and {max_frames}")
    stride = max(1, math.ceil(num_steps / max_frames))
    steps = np.arange(0, num_steps + 1, stride)
    return steps if steps[-1] == num_steps else np.append(steps, num_steps)


def command_panel(ax: Any, labels: CommandLabels, controllers: Mapping[str, str], max_command: float) -> dict[str, Any]:
    """Draw the empty command bars on `ax`: one group per command named by `labels`, one bar per controller
    of `controllers` ({label: colour}), on +-`max_command`; returns {controller: its bars}."""
    count = len(labels.ticks)
    width = 0.8 / len(controllers)
    bars = {label: ax.bar(np.arange(count) + (i - (len(controllers) - 1) / 2) * width, np.zeros(count), width,
                          color=colour, label=label) for i, (label, colour) in enumerate(controllers.items())}
    ax.set_xticks(np.arange(count), list(labels.ticks))
    ax.set_xlabel(labels.group)
    ax.set_ylabel(f"command [{labels.unit}]")
    ax.set_ylim(-1.05 * max_command, 1.05 * max_command)
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.grid(True, axis="y", alpha=0.3)
    return bars


def animate_episode(records: Mapping[str, RolloutRecord], path: str | os.PathLike, control_dt: float,
                    max_command: float, labels: CommandLabels, success_radius: float = 3.0, title: str = "Episode",
                    max_frames: int = MAX_FRAMES) -> str:
    """Write the GIF of one paired episode (module docstring); returns its path.

    `labels` names the commands (the vehicle's `actuators.command_labels`); ValueError if a record's
    commands are not one per label.
    Frame k shows the state after `frame_steps(T)[k]` steps of the longest record; a record that
    ended earlier stays at its last position, its bars at zero. Playback is FRAMES_PER_SECOND
    frames per second, so a frame's stride of s steps plays at s * control_dt * FRAMES_PER_SECOND
    times real time (said in the title).
    """
    from PIL import Image

    start, waypoints = check_records(records)
    colours = controller_colours(records)
    paths = {label: path_with_start(record) for label, record in records.items()}
    commands = {label: np.asarray(record.command) for label, record in records.items()}
    count = len(labels.ticks)
    if any(c.shape[1] != count for c in commands.values()):
        raise ValueError(f"the records' commands have {sorted({c.shape[1] for c in commands.values()})} entries, "
                         f"the labels name {count} ({', '.join(labels.ticks)})")
    num_steps = max(len(p) - 1 for p in paths.values())
    steps = frame_steps(num_steps, max_frames)
    speed = (steps[1] - steps[0] if len(steps) > 1 else 1) * control_dt * FRAMES_PER_SECOND

    fig = Figure(figsize=(11, 5), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    bars_ax = fig.add_subplot(1, 2, 2)
    every = np.concatenate([start[None], waypoints, *paths.values()])
    centre = 0.5 * (every.min(axis=0) + every.max(axis=0))
    half = 0.5 * float(np.max(every.max(axis=0) - every.min(axis=0))) + success_radius  # a cube: equal scales
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (up)")
    ax.plot(*np.concatenate([start[None], waypoints]).T, color="grey", linestyle="--", linewidth=1)
    azimuth, polar = np.meshgrid(np.linspace(0, 2 * np.pi, 17), np.linspace(0, np.pi, 9))
    for waypoint in waypoints:
        ax.plot_wireframe(waypoint[0] + success_radius * np.cos(azimuth) * np.sin(polar),
                          waypoint[1] + success_radius * np.sin(azimuth) * np.sin(polar),
                          waypoint[2] + success_radius * np.cos(polar), color="tab:green", linewidth=0.4, alpha=0.5)
    ax.scatter(*start, color="black", marker="o", s=25)
    lines = {label: ax.plot([], [], [], color=colours[label], linewidth=1.5, label=label)[0] for label in records}
    dots = {label: ax.plot([], [], [], color=colours[label], marker="o", markersize=6)[0] for label in records}
    ax.legend(loc="upper left", fontsize=7)

    bars = command_panel(bars_ax, labels, colours, max_command)

    frames = []
    for step in steps:
        for label in records:
            shown = paths[label][:step + 1]
            lines[label].set_data_3d(shown[:, 0], shown[:, 1], shown[:, 2])
            dots[label].set_data_3d(shown[-1:, 0], shown[-1:, 1], shown[-1:, 2])
            # the command issued at step k moves the vehicle from position k to k + 1
            issued = commands[label][step] if step < len(commands[label]) else np.zeros(count)
            for bar, value in zip(bars[label], issued, strict=False):
                bar.set_height(value)
        fig.suptitle(f"{title}: t = {step * control_dt:5.1f} s ({speed:g}x real time)")
        canvas.draw()
        frames.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3]))
    with atomic_write(path, binary=True) as f:
        frames[0].save(f, format="GIF", save_all=True, append_images=frames[1:], loop=0,
                       duration=round(1000 / FRAMES_PER_SECOND))
    return os.fspath(path)
