"""Model selection from validation rows, and the intervals across seeds (host side).

`validation.csv` (VALIDATION_FIELDS) holds one row per checkpoint and member; `best_model` is the
one selection rule (BEST_MODEL_RULE), used by training's summary and by `evaluate.py --model
RUN_DIR`; `bootstrap_interval` gives the across-seed confidence intervals of `evaluate.py
--all-seeds`; `clopper_pearson` the exact interval of a failure rate, and `failure_columns` a
row's failure counts by kind with it.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

VALIDATION_FILE = "validation.csv"
PID_VALIDATION_FILE = "validation_pid.json"
# train.stop_on ensemble: the members as one controller (the mean of their commands), one row per checkpoint with
# validation.csv's columns, its member and seed ENSEMBLE_MEMBER (none of the members alone).
ENSEMBLE_VALIDATION_FILE = "validation_ensemble.csv"
ENSEMBLE_MEMBER = -1
# Columns of validation.csv. Rates are % of the validation episodes; "diverged" (non-finite state,
# speed guard or invalid action) is its own outcome, as in the test table, so the four rates sum to 100.
# "member" is the row's member of the training program (auvjax.config.members; without a grid member i
# trains seed seed + i), "seed" that member's seed.
# The failure counts follow: the episodes validated, the failures, each kind's count (FAILURE_KINDS) and the
# failure rate's exact 95 % interval [%] (clopper_pearson).
VALIDATION_FIELDS_BEFORE_COUNTS = ("model", "member", "seed", "success", "collision", "diverged", "timeout",
                                   "mean_steps", "mean_sum_u", "env_steps", "grad_steps", "wall_time_s")
FAILURE_KINDS = {"collision": "collisions", "diverged": "divergences", "timeout": "timeouts"}  # outcome: count column
FAILURE_FIELDS = ("episodes", "failures", *FAILURE_KINDS.values(), "failure_low_pct", "failure_high_pct")
VALIDATION_FIELDS = (*VALIDATION_FIELDS_BEFORE_COUNTS, *FAILURE_FIELDS)
_INTEGER_FIELDS = ("model", "member", "seed", "env_steps", "grad_steps", "episodes", "failures",
                   *FAILURE_KINDS.values())
CONFIDENCE = 0.95  # of the failure rate's interval
BEST_MODEL_RULE = ("highest validation success rate; ties broken by the lower mean sum ||u|| over all validation "
                   "episodes, then by the earlier model")

def read_rows(path: str) -> list[dict[str, Any]]:
    """Rows of a validation.csv with numeric fields parsed; a model validated twice keeps its last row.

    A checkpoint `model_<N>` saved again by a later chunk (same N) replaces the earlier state, so
    the later row is the one that describes the model on disk. A file of an older auvjax, without
    the member column, gets member = the rank of the row's seed (its members were its seeds, in order);
    one without the failure counts (FAILURE_FIELDS, or with them empty) gives rows without them.
    """
    with open(path, newline="", encoding="utf-8") as f:
        raw = list(csv.DictReader(f))
    if raw and "member" not in raw[0]:
        ranks = {seed: rank for rank, seed in enumerate(sorted({int(row["seed"]) for row in raw}))}
        raw = [{**row, "member": ranks[int(row["seed"])]} for row in raw]
    latest: dict[tuple[int, int], dict[str, Any]] = {}
    for row in raw:
        parsed: dict[str, Any] = {
            name: int(row[name]) if name in _INTEGER_FIELDS else float(row[name])
            for name in VALIDATION_FIELDS if name in VALIDATION_FIELDS_BEFORE_COUNTS or row.get(name, "") != ""}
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


def clopper_pearson(failures: int, episodes: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Exact two-sided interval [low, high] (fractions) of a binomial rate seen as `failures` of `episodes`.

    Clopper and Pearson (1934): the beta quantiles of (1 - confidence) / 2 and (1 + confidence) / 2;
    with no failure the upper end is 1 - ((1 - confidence) / 2) ** (1 / episodes), about 3.7 / n at 95 %.
    """
    if not 0 <= failures <= episodes or episodes < 1 or not 0 < confidence < 1:
        raise ValueError(f"clopper_pearson needs 0 <= failures <= episodes, episodes >= 1 and 0 < confidence < 1, "
                         f"got {failures}, {episodes}, {confidence}")
    alpha = 1.0 - confidence
    low = 0.0 if failures == 0 else float(stats.beta.ppf(alpha / 2, failures, episodes - failures + 1))
    high = 1.0 if failures == episodes else float(stats.beta.ppf(1 - alpha / 2, failures + 1, episodes - failures))
    return low, high


def failure_columns(outcome_counts: Mapping[str, int], episodes: int) -> dict[str, Any]:
    """A row's FAILURE_FIELDS from its episodes' counts per outcome (metrics.OUTCOMES names; success not read)."""
    kinds = {column: int(outcome_counts[outcome]) for outcome, column in FAILURE_KINDS.items()}
    failures = sum(kinds.values())
    low, high = clopper_pearson(failures, episodes)
    # Rounded so the value read back from validation.csv is the one in memory.
    return {"episodes": int(episodes), "failures": failures, **kinds, "failure_low_pct": round(100.0 * low, 4),
            "failure_high_pct": round(100.0 * high, 4)}


def with_failure_columns(row: Mapping[str, Any], episodes: int) -> dict[str, Any]:
    """`row` with its FAILURE_FIELDS; a row without them (an older file's) gets them from its rates [%] of `episodes`.

    The rates were counts / episodes, so each count is the rate's nearest whole number of episodes.
    """
    if all(name in row for name in FAILURE_FIELDS):
        return dict(row)
    counts = {outcome: round(float(row[outcome]) * episodes / 100.0) for outcome in FAILURE_KINDS}
    return {**row, **failure_columns(counts, episodes)}


def format_failures(row: Mapping[str, Any]) -> str:
    """Log text of a row's failures by kind, e.g. "3 failures (collision 2, timeout 1) of 2000"."""
    kinds = ", ".join(f"{outcome} {row[column]}" for outcome, column in FAILURE_KINDS.items() if row[column])
    return f"{row['failures']} failures{f' ({kinds})' if kinds else ''} of {row['episodes']}"


def format_row(row: Mapping[str, Any]) -> str:
    """Short log text of one validation row: success [%], the failures by kind when it has them, mean sum ||u||."""
    failures = f" ({format_failures(row)})" if "failures" in row else ""
    return f"{float(row['success']):.1f} % success{failures}, sum||u|| {float(row['mean_sum_u']):.3e}"
