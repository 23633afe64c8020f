"""A training run's files on the host: the metric CSVs a checkpoint can cut back, their rows, the lock, Ctrl-C.

episodes.csv, losses.csv and validation.csv are append-only; a checkpoint records each one's size
(`MetricFile.position`), so `--resume` checks every file and cuts it back to that point.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

from auvjax.cli import raise_ignored_ctrl_c
from auvjax.files import checkpoints, results
from auvjax.learning.trainer import IterationMetrics
from auvjax.metrics import outcome_name

EPISODE_FIELDS = ("member", "seed", "episode", "return", "length", "success", "cause", "chunk", "env_steps")
LOSS_FIELDS = ("chunk", "member", "seed", "env_steps", "grad_steps", "episodes", "q_loss", "value_loss", "policy_loss",
               "mean_log_pi", "mean_q")
LOSS_NAMES = ("q_loss", "value_loss", "policy_loss", "mean_log_pi", "mean_q")
BLOCK = 100  # episodes per block of the study's training metric
LOCK_FILE = ".auvjax-run.lock"  # held (flock) by the train.py writing a run folder


class MetricFile:
    """An append-only CSV whose size a checkpoint records, so a resume can cut it back.

    drop_extra: rows may hold keys beyond `fields` (an older run's file, written in its own columns).
    """

    def __init__(self, path: str, fields: Sequence[str], drop_extra: bool = False):
        self.path, self.fields, self.drop_extra = path, tuple(fields), drop_extra

    def create(self) -> None:
        with results.atomic_write(self.path) as f:
            csv.DictWriter(f, fieldnames=self.fields, lineterminator="\n").writeheader()

    def append(self, rows: list[dict[str, Any]]) -> None:
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields, lineterminator="\n",
                           extrasaction="ignore" if self.drop_extra else "raise").writerows(rows)
            f.flush()
            os.fsync(f.fileno())

    def position(self) -> dict[str, int]:
        with open(self.path, "rb") as f:
            data = f.read()
        return {"bytes": len(data), "lines": data.count(b"\n")}

    def header(self) -> list[str] | None:
        """The file's columns, None when it does not exist."""
        if not os.path.isfile(self.path):
            return None
        with open(self.path, encoding="utf-8") as f:
            return f.readline().rstrip("\n").split(",")

    def check(self, position: dict[str, int]) -> None:
        """Raise CheckpointError unless the file begins with the `position` a checkpoint recorded; changes nothing."""
        if not os.path.isfile(self.path) or os.path.getsize(self.path) < position["bytes"]:
            raise checkpoints.CheckpointError(f"{self.path} is missing or shorter than the checkpoint recorded "
                                              f"({position['bytes']} bytes): cannot resume consistently")
        header = self.header()
        if header != list(self.fields):
            raise checkpoints.CheckpointError(f"{self.path} has the columns {header}, this version writes "
                                              f"{list(self.fields)} (a run of an older auvjax): it cannot be resumed; "
                                              "its models still evaluate")
        with open(self.path, "rb") as f:
            lines = f.read(position["bytes"]).count(b"\n")
        if lines != position["lines"]:
            raise checkpoints.CheckpointError(f"{self.path} does not match the checkpoint's line count "
                                              f"({lines} lines where it recorded {position['lines']})")

    def truncate(self, position: dict[str, int]) -> None:
        """Cut the file back to `position`; `check` it first (a resume checks every file before it cuts any)."""
        with open(self.path, "r+b") as f:
            f.truncate(position["bytes"])

    def read(self) -> list[dict[str, str]]:
        with open(self.path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))


def chunk_rows(metrics: IterationMetrics, chunk: int, seeds: Sequence[int], counts: list[int],
               env_steps_before: np.ndarray, num_envs: int) -> tuple[list[dict], list[dict]]:
    """(episode rows, loss rows) of one chunk's host metrics (M, K, ...); advances `counts` per member.

    seeds: each member's seed (member s of the program is row "member" s).
    """
    episode_rows, loss_rows = [], []
    for s, seed in enumerate(seeds):
        iterations, envs = np.nonzero(metrics.is_done[s])  # row-major: in time order, then env order
        for k, e in zip(iterations, envs, strict=True):
            episode_rows.append({
                "member": s, "seed": seed, "episode": counts[s], "return": float(metrics.episode_return[s, k, e]),
                "length": int(metrics.episode_length[s, k, e]), "success": int(metrics.is_success[s, k, e]),
                "cause": outcome_name(bool(metrics.is_success[s, k, e]), bool(metrics.is_collision[s, k, e]),
                                      bool(metrics.is_diverged[s, k, e]), bool(metrics.is_timeout[s, k, e])),
                "chunk": chunk, "env_steps": int(env_steps_before[s]) + (int(k) + 1) * num_envs,
            })
            counts[s] += 1
        learned = np.asarray(metrics.did_learn[s], bool)
        losses = {name: float(np.mean(getattr(metrics.losses, name)[s][learned])) if learned.any() else ""
                  for name in LOSS_NAMES}
        loss_rows.append({"chunk": chunk, "member": s, "seed": seed, "episodes": counts[s],
                          "env_steps": int(env_steps_before[s]) + metrics.is_done.shape[1] * num_envs,
                          "grad_steps": "", **losses})
    return episode_rows, loss_rows


def successes_per_block(successes: Sequence[int]) -> list[int]:
    """Successes in each complete block of 100 episodes, in episode order."""
    complete = len(successes) // BLOCK * BLOCK
    return np.asarray(successes[:complete], int).reshape(-1, BLOCK).sum(axis=1).tolist()


@contextlib.contextmanager
def stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """Turn the first Ctrl-C into a stop request honoured after the running chunk; a second one aborts.

    A Ctrl-C that came before (during the compile or the PID's validation) and that Python ignored
    raises its KeyboardInterrupt here, before the first chunk (auvjax.cli.raise_ignored_ctrl_c)."""
    requested: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    raise_ignored_ctrl_c()

    def handler(signum, frame):
        if requested:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt
        requested.append(True)
        tqdm.write("Ctrl-C: stopping after this chunk and saving a checkpoint (Ctrl-C again to abort)")

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(requested)
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def run_lock(out_dir: str) -> Iterator[None]:
    """Hold the run folder's lock for the duration of a train.py; a second writer is a clear error.

    The kernel drops the lock when the process dies (kill -9 included), so it never blocks a resume.
    """
    with open(os.path.join(out_dir, LOCK_FILE), "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise results.RunDirError(f"another train.py is writing {out_dir!r}; wait for it or pick another "
                                      "--out-dir") from None
        yield
