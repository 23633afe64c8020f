"""Model selection from validation rows, and the intervals across seeds (host side).

`validation.csv` (VALIDATION_FIELDS) holds one row per checkpoint and member; `best_model` is the
one selection rule (BEST_MODEL_RULE), used by training's summary and by `evaluate.py --model
RUN_DIR`; `bootstrap_interval` gives the across-seed confidence intervals of `evaluate.py
--all-seeds`.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

VALIDATION_FILE = "validation.csv"
PID_VALIDATION_FILE = "validation_pid.json"
# Columns of validation.csv. Rates are % of the validation episodes; "diverged" (non-finite state,
# speed guard or invalid action) is its own outcome, as in the test table, so the four rates sum to 100.
# "member" is the row's member of the training program (auvjax.config.members; without a grid member i
# trains seed seed + i), "seed" that member's seed.
VALIDATION_FIELDS = ("model", "member", "seed", "success", "collision", "diverged", "timeout", "mean_steps",
                     "mean_sum_u", "env_steps", "grad_steps", "wall_time_s")
BEST_MODEL_RULE = ("highest validation success rate; ties broken by the lower mean sum ||u|| over all validation "
                   "episodes, then by the earlier model")

def read_rows(path: str) -> list[dict[str, Any]]:
    """Rows of a validation.csv with numeric fields parsed; a model validated twice keeps its last row.

    A checkpoint `model_<N>` saved again by a later chunk (same N) replaces the earlier state, so
    the later row is the one that describes the model on disk. A file of an older auvjax, without
    the member column, gets member = the rank of the row's seed (its members were its seeds, in order).
    """
    with open(path, newline="", encoding="utf-8") as f:
        raw = list(csv.DictReader(f))
    if raw and "member" not in raw[0]:
        ranks = {seed: rank for rank, seed in enumerate(sorted({int(row["seed"]) for row in raw}))}
        raw = [{**row, "member": ranks[int(row["seed"])]} for row in raw]
    latest: dict[tuple[int, int], dict[str, Any]] = {}
    for row in raw:
        parsed: dict[str, Any] = {
            name: int(row[name]) if name in ("model", "member", "seed", "env_steps", "grad_steps") else float(row[name])
            for name in VALIDATION_FIELDS}
        latest.pop((parsed["model"], parsed["member"]), None)
        latest[(parsed["model"], parsed["member"])] = parsed
    return list(latest.values())


def best_model(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The row of the best model by BEST_MODEL_RULE among one member's validation rows.

    Highest `success` [%]; among equal success the lower `mean_sum_u` [rad/s]; then the smaller
    `model` (episodes). Raises ValueError for no rows or rows of more than one member.
    """
    if not rows:
        raise ValueError("best_model needs at least one validation row")
    owners = {int(row["member"]) for row in rows}
    if len(owners) != 1:
        raise ValueError(f"best_model ranks the models of one member, got rows of members {sorted(owners)}")
    return min(rows, key=lambda row: (-float(row["success"]), float(row["mean_sum_u"]), int(row["model"])))


def bootstrap_interval(values: Sequence[float], confidence: float = 0.95, num_resamples: int = 10_000,
                       seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the mean of `values` and its percentile-bootstrap interval.

    Draws `num_resamples` resamples of len(values) with replacement (numpy generator of `seed`),
    takes each one's mean, and returns the (1 - confidence) / 2 and (1 + confidence) / 2
    percentiles (linear interpolation) of those means. Values are in their own unit.
    """
    data = np.asarray(values, np.float64)
    if data.ndim != 1 or data.size < 1 or not np.all(np.isfinite(data)):
        raise ValueError(f"bootstrap_interval needs a 1-D array of finite values, got {values!r}")
    if not 0 < confidence < 1 or num_resamples < 1:
        raise ValueError(f"need 0 < confidence < 1 and num_resamples >= 1, got {confidence}, {num_resamples}")
    indices = np.random.default_rng(seed).integers(0, data.size, size=(num_resamples, data.size))
    means = data[indices].mean(axis=1)
    low, high = np.percentile(means, [50 * (1 - confidence), 50 * (1 + confidence)])
    return float(data.mean()), float(low), float(high)


def format_row(row: Mapping[str, Any]) -> str:
    """Short log text of one validation row: success [%] and mean sum ||u|| [rad/s]."""
    return f"{float(row['success']):.1f} % success, sum||u|| {float(row['mean_sum_u']):.3e}"
