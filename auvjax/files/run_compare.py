"""Two run folders that an exact resume must leave equal: what a fault check compares.

`compare_training(reference, run)` lists the differences between two train.py run folders
(checkpoint state checksums, episodes.csv, losses.csv, validation.csv without its wall clock,
summary.json's counts); `read_rows` reads a CSV without the named columns.
"""

from __future__ import annotations

import csv
import glob
import json
import os
from typing import Any


def read_rows(path: str, drop: tuple[str, ...] = ()) -> list[dict[str, str]]:
    """The rows of a CSV file, without the columns named in `drop`."""
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(f)]


def checkpoint_sums(run_dir: str) -> dict[str, Any]:
    """{model folder: (state sha256, leaf sha256s)} of a run folder's checkpoints (their meta.json)."""
    sums = {}
    for meta_path in sorted(glob.glob(os.path.join(run_dir, "checkpoints", "model_*", "meta.json"))):
        with open(meta_path) as f:
            meta = json.load(f)
        sums[os.path.basename(os.path.dirname(meta_path))] = (meta["sha256"], meta["leaf_sha256"])
    return sums


def compare_training(reference: str, run: str) -> list[str]:
    """The differences between two training run folders that an exact resume must not have."""
    problems = []
    if checkpoint_sums(reference) != checkpoint_sums(run):
        problems.append("checkpoint states differ (or their models do)")
    for name, drop in (("episodes.csv", ()), ("losses.csv", ()), ("validation.csv", ("wall_time_s",))):
        if read_rows(os.path.join(reference, name), drop) != read_rows(os.path.join(run, name), drop):
            problems.append(f"{name} differs")
    with open(os.path.join(reference, "summary.json")) as f, open(os.path.join(run, "summary.json")) as g:
        a, b = json.load(f), json.load(g)
    for key in ("successes_per_100", "episodes", "env_steps", "grad_steps", "chunks", "models", "finished"):
        if a[key] != b[key]:
            problems.append(f"summary.json {key} differs")
    return problems
