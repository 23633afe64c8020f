"""benchmarks/failure_counts.py: outcome counts per controller with their exact interval (selection.clopper_pearson)."""

import csv
import importlib

import pytest


@pytest.fixture(scope="module")
def fc():
    return importlib.import_module("failure_counts")  # benchmarks/ is on the tests' path (pyproject.toml)


def test_failure_counts__counts_each_controllers_outcomes(fc, tmp_path):
    outcomes = {"PID": ["success"] * 4, "SAC seed 0": ["success", "collision", "timeout", "success"]}
    with open(tmp_path / "episodes.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["controller", "episode", "outcome", "steps"])
        for controller, results in outcomes.items():
            writer.writerows([controller, i, outcome, 10] for i, outcome in enumerate(results))
    rows = {row["controller"]: row for row in fc.count(str(tmp_path))}
    assert (rows["PID"]["episodes"], rows["PID"]["failures"], rows["PID"]["failure_rate_pct"]) == (4, 0, 0.0)
    sac = rows["SAC seed 0"]
    assert (sac["collision"], sac["timeout"], sac["diverged"], sac["failures"]) == (1, 1, 0, 2)
    assert sac["failure_rate_pct"] == 50.0 and sac["low_pct"] < 50.0 < sac["high_pct"]


def test_failure_counts__a_folder_without_episodes_is_named(fc, tmp_path):
    with pytest.raises(SystemExit, match="episodes.csv"):
        fc.count(str(tmp_path))
