"""Parity with the PID in a run's validation rows: the first model as good as the PID and cheaper.

A member reaches parity at its first validated model (by model number) whose success is at least
the PID's and whose mean sum ||u|| is below `energy_ratio` x the PID's on the same validation
episodes (`validation_pid.json`); STOP_RATIOS names the two ratios the benchmarks report (parity,
and -25 %: 0.75). The rows are `selection.read_rows`'s (or `run_training`'s on_validation rows).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from auvjax.evaluation import selection

STOP_RATIOS = {"parity": 1.0, "minus_25": 0.75}


def first_row(rows: Sequence[Mapping[str, Any]], pid: Mapping[str, Any],
              energy_ratio: float) -> Mapping[str, Any] | None:
    """The first validation row (by model) with success >= the PID's and sum ||u|| < energy_ratio x the PID's."""
    for row in sorted(rows, key=lambda r: r["model"]):
        if row["success"] >= pid["success"] and row["mean_sum_u"] < energy_ratio * pid["mean_sum_u"]:
            return row
    return None


def reached(row: Mapping[str, Any] | None, compile_s: float) -> dict[str, Any] | None:
    """A row at parity as the benchmarks report it (its wall clock also without `compile_s`); None stays None."""
    if row is None:
        return None
    return {"model": row["model"], "wall_s": row["wall_time_s"],
            "wall_s_without_compile": row["wall_time_s"] - compile_s, "env_steps": row["env_steps"],
            "grad_steps": row["grad_steps"], "success": row["success"],
            "mean_sum_u": row["mean_sum_u"]}


def stop_when_all_reach(energy_ratio: float | None, out_dir: str) -> Callable[[list[dict]], bool]:
    """A `run_training` on_validation callback: True once every member has had a row at `energy_ratio` (None: never).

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
        reached_members.update(row["member"] for row in rows if first_row([row], pid, energy_ratio) is not None)
        return len(reached_members) == len(rows)

    return on_validation
