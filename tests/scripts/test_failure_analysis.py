"""benchmarks/failure_analysis.py on a tiny evaluation: every failed episode re-rolled as recorded and classified."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from auvjax.config import EnvConfig, EvalConfig
from auvjax.evaluation.paired import run_evaluation


@pytest.mark.slow
def test_failure_analysis__classifies_every_failed_episode_of_an_evaluation(tmp_path):
    folder = tmp_path / "eval"
    # 20-step episodes: the PID times out in every one, most far from their waypoints.
    run_evaluation(EvalConfig(episodes=6, chunk=4, out_dir=str(folder), env=EnvConfig(max_steps=20)), progress=False)
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "failure_analysis.py"
    done = subprocess.run([sys.executable, str(script), str(folder), "--out-dir", str(tmp_path / "out"),
                           "--successes", "2"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    with open(tmp_path / "out" / "failures.json") as f:
        report = json.load(f)
    pid = report["controllers"]["PID"]
    assert (pid["episodes"], pid["failures"], pid["timeouts"]) == (6, 6, 6)
    assert pid["rerun_outcome_differs"] == [] and [row["episode"] for row in pid["failed"]] == list(range(6))
    for row in pid["failed"]:  # came within 2 success radii (6 m) of the waypoint: "near"
        assert row["steps"] == 20 and row["class"] == ("timeout near the sphere" if row["closest_m"] < 6.0
                                                       else "timeout away from the sphere")
    assert pid["classes"]["timeout away from the sphere"] >= 3
