"""Parity with the PID in a run's validation rows: the first model as good as the PID and cheaper.

A member reaches parity at its first validated model (by model number) whose success is at least
the PID's and whose mean sum ||u|| is below `energy_ratio` x the PID's on the same validation
episodes (`validation_pid.json`); STOP_RATIOS names the two ratios the benchmarks report (parity,
and -25 %: 0.75). The failure bar is train.py's stop rule on one validation: no more failed episodes
than the PID's on the same episodes, at most 0.75 x its mean sum ||u|| (`training.stopping`); a member
is done where the bar has held `patience` validations in a row (where train.py's default stop ends).
The rows are `selection.read_rows`'s (or `run_training`'s on_validation rows).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from auvjax.evaluation import selection

STOP_RATIOS = {"parity": 1.0, "minus_25": 0.75}
BAR_RATIO = 0.75  # train.py's --stop-energy-ratio default


def meets(row: Mapping[str, Any], pid: Mapping[str, Any], energy_ratio: float, failure_bar: bool = False) -> bool:
    """Parity: success >= the PID's and sum ||u|| < energy_ratio x the PID's. The failure bar (train.py's stop
    rule on one validation): no more failed episodes than the PID's on the same episodes and sum ||u|| at most
    energy_ratio x the PID's (rows with selection's failure columns)."""
    if not failure_bar:
        return row["success"] >= pid["success"] and row["mean_sum_u"] < energy_ratio * pid["mean_sum_u"]
    if "failures" not in row or "failures" not in pid:
        raise ValueError("the failure bar needs validation rows with failure counts (validation.csv of a run "
                         "trained since they were added; older rows hold only success and sum ||u||)")
    if row["episodes"] != pid["episodes"]:
        raise ValueError(f"the failure bar compares paired episodes: a row of {row['episodes']} validation "
                         f"episodes against the PID's {pid['episodes']}")
    return row["failures"] <= pid["failures"] and row["mean_sum_u"] <= energy_ratio * pid["mean_sum_u"]


def first_row(rows: Sequence[Mapping[str, Any]], pid: Mapping[str, Any], energy_ratio: float,
              failure_bar: bool = False, patience: int = 1) -> Mapping[str, Any] | None:
    """The first validation row (by model) that ends `patience` rows in a row which each `meets` the condition."""
    count = 0
    for row in sorted(rows, key=lambda r: r["model"]):
        count = streak(count, row, pid, energy_ratio, failure_bar)
        if count >= patience:
            return row
    return None


def streak(previous: int, row: Mapping[str, Any], pid: Mapping[str, Any], energy_ratio: float,
           failure_bar: bool = False) -> int:
    """The validations in a row that `meets` the condition, after `row`: one more than `previous`, or 0."""
    return previous + 1 if meets(row, pid, energy_ratio, failure_bar) else 0


def reached(row: Mapping[str, Any] | None, compile_s: float) -> dict[str, Any] | None:
    """A row at parity as the benchmarks report it (its wall clock also without `compile_s`); None stays None."""
    if row is None:
        return None
    return {"model": row["model"], "wall_s": row["wall_time_s"],
            "wall_s_without_compile": row["wall_time_s"] - compile_s, "env_steps": row["env_steps"],
            "grad_steps": row["grad_steps"], "success": row["success"],
            "mean_sum_u": row["mean_sum_u"]}


def stop_when_all_reach(energy_ratio: float | None, out_dir: str,
                        failure_bar: bool = False) -> Callable[[list[dict]], bool]:
    """A `run_training` on_validation callback: True once every member has had a row that `meets` the condition
    at `energy_ratio` (None: never).

    The PID's row is the run folder's validation_pid.json, written before the first validation.
    """
    reached_members: set[int] = set()
    pid: dict = {}

    def on_validation(rows: list[dict]) -> bool:
        if energy_ratio is None:
            return False
        if not pid:  # read once: the file is written before the first validation and not after
            with open(os.path.join(out_dir, selection.PID_VALIDATION_FILE), encoding="utf-8") as f:
                pid.update(json.load(f)["row"])
        reached_members.update(row["member"] for row in rows if meets(row, pid, energy_ratio, failure_bar))
        return len(reached_members) == len(rows)

    return on_validation
