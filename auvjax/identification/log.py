"""A logged dive as identification reads it: one CSV file, one row per sample (docs/identification.md §1).

Columns (a header row names them; any order, other columns ignored):
- `time` [s], strictly increasing;
- the commands, named by the vehicle's actuator model (`command_names`), each held from its row to
  the next (a zero-order hold, as a controller sends it): a thruster vehicle's `thruster_0` ..
  `thruster_<n-1>`, each propeller-speed command [rad/s] in the file's thruster order; a fin vehicle's
  `rudder`, `stern_planes`, `propeller`, each a fraction of its full scale;
- `roll`, `pitch`, `yaw` [rad]: ZYX Euler angles of the body (FLU) in the world (ENU, z up);
- `u`, `v`, `w` [m/s], `p`, `q`, `r` [rad/s]: body-frame velocities (FLU), over ground;
- optional `x`, `y`, `z` [m]: world position (ENU, depth negative); fitted too when present.
The frames are the simulator's and docs/deploy.md's.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os

import numpy as np

ATTITUDE = ("roll", "pitch", "yaw")
VELOCITY = ("u", "v", "w", "p", "q", "r")
POSITION = ("x", "y", "z")


class LogError(ValueError):
    """A dive log that cannot be fitted; the message names the file and the problem."""


@dataclasses.dataclass(frozen=True)
class DiveLog:
    """A dive's samples as float64 arrays; `position` is None when the log has no x, y, z."""

    time: np.ndarray  # (T,) [s]
    commands: np.ndarray  # (T, n) the actuators' commands (thrusters: propeller speeds [rad/s]), held until the next
    #                       sample
    attitude: np.ndarray  # (T, 3) roll, pitch, yaw [rad]
    velocity: np.ndarray  # (T, 6) u, v, w [m/s], p, q, r [rad/s], body frame
    position: np.ndarray | None  # (T, 3) x, y, z [m], world ENU

    @property
    def num_thrusters(self) -> int:
        return int(self.commands.shape[1])

    def rows(self, start: int, stop: int) -> DiveLog:
        """The samples start..stop-1 as a log of their own."""
        cut = lambda a: None if a is None else a[start:stop]
        return DiveLog(self.time[start:stop], self.commands[start:stop], self.attitude[start:stop],
                       self.velocity[start:stop], cut(self.position), self.command_names)

    # The commands' column names (None: thruster_0 .. thruster_<n-1>), as the vehicle's actuator model names them.
    command_names: tuple[str, ...] | None = None

    @property
    def command_columns(self) -> tuple[str, ...]:
        return self.command_names if self.command_names is not None else thruster_columns(self.num_thrusters)


def thruster_columns(num_thrusters: int) -> tuple[str, ...]:
    return tuple(f"thruster_{i}" for i in range(num_thrusters))


def _command_columns(commands: int | tuple[str, ...]) -> tuple[str, ...]:
    return thruster_columns(commands) if isinstance(commands, int) else tuple(commands)


def columns(commands: int | tuple[str, ...], with_position: bool = True) -> tuple[str, ...]:
    """The header of a log of `commands` (a thruster count, or the commands' names), as `write_log` writes it."""
    return ("time",) + _command_columns(commands) + (POSITION if with_position else ()) + ATTITUDE + VELOCITY


def read_log(path: str, commands: int | tuple[str, ...]) -> DiveLog:
    """The dive of `path` for a vehicle of `commands` (a thruster count, or the commands' names, as its actuator
    model's `command_names` gives them); LogError naming what is wrong."""
    names = _command_columns(commands)
    num_thrusters = len(names) if all(name.startswith("thruster_") for name in names) else 0
    if not os.path.isfile(path):
        raise LogError(f"dive log {path} does not exist")
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = [name.strip() for name in next(reader, [])]
            body = [row for row in reader if row]
    except UnicodeDecodeError:
        raise LogError(f"dive log {path} is not a text CSV file (it is not UTF-8)") from None
    found = [name for name in header if name.startswith("thruster_")]
    if num_thrusters and found and len(found) != num_thrusters:
        raise LogError(f"dive log {path} has {len(found)} thruster columns ({found[0]} ..); the vehicle has "
                       f"{num_thrusters} (thruster_0 .. thruster_{num_thrusters - 1})")
    required = ("time",) + names + ATTITUDE + VELOCITY
    missing = [name for name in required if name not in header]
    if missing:
        raise LogError(f"dive log {path} lacks the column(s) {', '.join(missing)} (docs/identification.md §1)")
    if len(body) < 2:
        raise LogError(f"dive log {path} has {len(body)} sample(s); a fit needs a dive")
    table = _numbers(path, header, body)
    column = lambda names: table[:, [header.index(name) for name in names]]
    has_position = all(name in header for name in POSITION)
    log = DiveLog(time=table[:, header.index("time")], commands=column(names),
                  attitude=column(ATTITUDE), velocity=column(VELOCITY),
                  position=column(POSITION) if has_position else None,
                  command_names=None if num_thrusters else names)
    steps = np.diff(log.time)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 3  # the file's line of the later sample (header on line 1)
        raise LogError(f"dive log {path}: time does not increase at line {row} "
                       f"({log.time[row - 3]:g} s then {log.time[row - 2]:g} s); sort the samples and drop repeats")
    return log


def _numbers(path: str, header: list[str], body: list[list[str]]) -> np.ndarray:
    table = np.full((len(body), len(header)), np.nan)
    for line, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise LogError(f"dive log {path}: line {line} has {len(row)} values for {len(header)} columns")
        for index, text in enumerate(row):
            try:
                value = float(text)
            except ValueError:
                raise LogError(f"dive log {path}: line {line}, column {header[index]}: {text!r} is not a number"
                               ) from None
            if not math.isfinite(value):
                raise LogError(f"dive log {path}: line {line}, column {header[index]} is {text.strip()}; "
                               "drop or fill the sample (a fit needs every value)")
            table[line - 2, index] = value
    return table


def write_log(path: str, log: DiveLog) -> None:
    """Write `log` as `read_log` reads it, atomically (a temporary file renamed over `path`)."""
    parts = [log.time[:, None], log.commands] + ([log.position] if log.position is not None else [])
    table = np.concatenate(parts + [log.attitude, log.velocity], axis=1)
    temporary = f"{path}.tmp"
    with open(temporary, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns(log.command_columns, log.position is not None))
        writer.writerows([f"{value:.9g}" for value in row] for row in table)
    os.replace(temporary, path)
