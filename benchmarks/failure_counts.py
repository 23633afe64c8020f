"""How often does a controller fail? Counts of an evaluation's failed episodes, with exact intervals.

    .venv/bin/python evaluate.py --model runs/train --episodes 2000 --seed 7 --out-dir runs/tail_train
    .venv/bin/python benchmarks/failure_counts.py runs/tail_train [more evaluation folders ...]

A test table's success rate of 99.8 % on 500 episodes is one failure; whether a controller
fails once in 500 or once in 5000 is what decides if "at the PID's success" holds on another
500. This reads each folder's `episodes.csv` (evaluate.py's per-episode outcomes), and prints,
per controller, the episodes, the collisions, timeouts and divergences, and the failure rate
with its exact 95 % (Clopper-Pearson) interval: with 0 failures in n episodes the upper end
is about 3.7 / n. `--json` writes the rows. Never asserts.
"""

from __future__ import annotations

import argparse
import csv
import os

from scipy import stats

from auvjax.files import results
from auvjax.metrics import OUTCOMES

FAILURES = tuple(name for name in OUTCOMES if name != "success")


def clopper_pearson(failures: int, episodes: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact two-sided interval [low, high] of a binomial rate from `failures` of `episodes`."""
    alpha = 1.0 - confidence
    low = 0.0 if failures == 0 else float(stats.beta.ppf(alpha / 2, failures, episodes - failures + 1))
    high = 1.0 if failures == episodes else float(stats.beta.ppf(1 - alpha / 2, failures + 1, episodes - failures))
    return low, high


def count(folder: str) -> list[dict]:
    """One row per controller of `folder`/episodes.csv: episodes, outcome counts, failure rate and interval."""
    path = os.path.join(folder, "episodes.csv")
    if not os.path.isfile(path):
        raise SystemExit(f"error: {path} not found (an evaluate.py --out-dir folder has an episodes.csv)")
    outcomes: dict[str, dict[str, int]] = {}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            tally = outcomes.setdefault(row["controller"], {"episodes": 0, **dict.fromkeys(OUTCOMES, 0)})
            tally["episodes"] += 1
            tally[row["outcome"]] += 1
    rows = []
    for controller, tally in outcomes.items():
        failed = sum(tally[name] for name in FAILURES)
        low, high = clopper_pearson(failed, tally["episodes"])
        rows.append({"folder": folder, "controller": controller, **tally, "failures": failed,
                     "failure_rate_pct": 100.0 * failed / tally["episodes"], "low_pct": 100.0 * low,
                     "high_pct": 100.0 * high})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", help="evaluate.py output folders (each with episodes.csv)")
    parser.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    rows = [row for folder in args.folders for row in count(folder)]
    print("| folder | controller | episodes | collisions | timeouts | diverged | failure rate (%) [95 % exact] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for row in rows:
        print(f"| {row['folder']} | {row['controller']} | {row['episodes']} | {row['collision']} | {row['timeout']} "
              f"| {row['diverged']} | {row['failure_rate_pct']:.2f} [{row['low_pct']:.2f}, {row['high_pct']:.2f}] |")
    if args.json:
        results.write_json_atomic(args.json, rows)


if __name__ == "__main__":
    main()
