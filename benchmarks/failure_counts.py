"""How often does a controller fail? Counts of an evaluation's failed episodes, with exact intervals.

    .venv/bin/python evaluate.py --model runs/train --episodes 2000 --seed 7 --out-dir runs/tail_train
    .venv/bin/python benchmarks/failure_counts.py runs/tail_train [more evaluation folders ...]

A test table's success rate of 99.8 % on 500 episodes is one failure; whether a controller
fails once in 500 or once in 5000 is what decides if "at the PID's success" holds on another
500. This reads each folder's `episodes.csv` (evaluate.py's per-episode outcomes), and prints,
per controller, the episodes, the collisions, timeouts and divergences, and the failure rate
with its exact 95 % (Clopper-Pearson) interval (`auvjax.evaluation.selection.clopper_pearson`, the
one train.py's validation rows carry): with 0 failures in n episodes the upper end is about 3.7 / n.
`--json` writes the rows. Never asserts.
"""

from __future__ import annotations

import argparse
import csv
import os

from auvjax.evaluation.selection import failure_columns
from auvjax.files import results
from auvjax.metrics import OUTCOMES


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
        columns = failure_columns(tally, tally["episodes"])
        rows.append({"folder": folder, "controller": controller, **tally, "failures": columns["failures"],
                     "failure_rate_pct": 100.0 * columns["failures"] / tally["episodes"],
                     "low_pct": columns["failure_low_pct"], "high_pct": columns["failure_high_pct"]})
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
