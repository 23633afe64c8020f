"""benchmarks/failure_counts.py: outcome counts per controller, and the exact binomial interval it reports
(auvjax.evaluation.selection.clopper_pearson). The script runs as its own process."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from auvjax.evaluation.selection import clopper_pearson

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "failure_counts.py"


def count(*args):
    """`python benchmarks/failure_counts.py args`: (exit code, stderr)."""
    done = subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=300)
    return done.returncode, done.stderr


def test_failure_counts__zero_failures_give_the_rule_of_three_bound():
    # 0 of n: the upper end solves (1 - p)^n = 0.025 exactly, about 3.69 / n for large n.
    low, high = clopper_pearson(0, 2000)
    assert low == 0.0
    assert high == pytest.approx(1.0 - 0.025 ** (1 / 2000), rel=1e-9)
    assert 3.6 / 2000 < high < 3.8 / 2000


def test_failure_counts__the_interval_holds_the_rate_and_mirrors_for_successes():
    low, high = clopper_pearson(5, 500)
    assert low < 5 / 500 < high
    # The interval of k failures is one minus the interval of k successes (the beta quantiles are symmetric).
    mirror_low, mirror_high = clopper_pearson(495, 500)
    assert (low, high) == pytest.approx((1 - mirror_high, 1 - mirror_low), rel=1e-9)
    assert clopper_pearson(500, 500)[1] == 1.0


def test_failure_counts__counts_each_controllers_outcomes(tmp_path):
    outcomes = {"PID": ["success"] * 4, "SAC seed 0": ["success", "collision", "timeout", "success"]}
    with open(tmp_path / "episodes.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["controller", "episode", "outcome", "steps"])
        for controller, results in outcomes.items():
            writer.writerows([controller, i, outcome, 10] for i, outcome in enumerate(results))
    code, err = count(tmp_path, "--json", tmp_path / "rows.json")
    assert code == 0, err
    rows = {row["controller"]: row for row in json.loads((tmp_path / "rows.json").read_text())}
    assert (rows["PID"]["episodes"], rows["PID"]["failures"], rows["PID"]["failure_rate_pct"]) == (4, 0, 0.0)
    sac = rows["SAC seed 0"]
    assert (sac["collision"], sac["timeout"], sac["diverged"], sac["failures"]) == (1, 1, 0, 2)
    assert sac["failure_rate_pct"] == 50.0 and sac["low_pct"] < 50.0 < sac["high_pct"]


def test_failure_counts__a_folder_without_episodes_is_named(tmp_path):
    code, err = count(tmp_path)
    assert code != 0 and "episodes.csv" in err
