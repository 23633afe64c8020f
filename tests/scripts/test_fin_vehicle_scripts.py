"""The REMUS 100 from the command line: evaluate.py with its autopilot and a tiny train.py, as a user runs them."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

from auvjax import pages

REPO = Path(__file__).resolve().parents[2]


def _run(*args):
    return subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True, timeout=900)


def test_evaluate__the_autopilot_flies_the_remus100_and_reports_its_energy(tmp_path):
    done = _run("evaluate.py", "--policy", "autopilot", "--vehicle", "remus100", "--episodes", "2", "--chunk", "2",
                "--max-steps", "50", "--out-dir", str(tmp_path))
    assert done.returncode == 0, done.stderr
    row = json.loads((tmp_path / "metrics.json").read_text())["autopilot"]
    assert row["episodes"] == 2 and row["timeout rate (%)"] == 100.0  # 5 s: no waypoint is that close
    assert row["mean energy (Wh)"] > 0.0 and json.loads((tmp_path / "config.json").read_text())["env"][
        "success_radius"] == 20.0


def test_evaluate__the_pid_is_refused_on_a_fin_vehicle_in_one_line(tmp_path):
    done = _run("evaluate.py", "--policy", "pid", "--vehicle", "remus100", "--episodes", "2", "--out-dir",
                str(tmp_path / "out"))
    assert done.returncode == 2 and "--policy autopilot" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_train__a_tiny_sac_on_the_remus100_validates_against_its_autopilot_and_its_seeds_face_it(tmp_path):
    run = tmp_path / "run"
    done = _run("train.py", "--vehicle", "remus100", "--config", "tests/tiny_train.yaml", "--max-steps", "10",
                "--seeds", "2", "--out-dir", str(run))
    assert done.returncode == 0, done.stderr
    reference = json.loads((run / "validation_pid.json").read_text())
    assert reference["controller"].startswith("autopilot") and reference["row"]["mean_steps"] == 10.0
    config = json.loads((run / "config.json").read_text())
    assert config["env"]["vehicle"] == "remus100" and config["env"]["max_command_rad_s"] == 1.0
    assert len(list((run / "checkpoints").iterdir())) >= 3

    done = _run("evaluate.py", "--policy", "autopilot", "--vehicle", "remus100", "--model", str(run), "--all-seeds",
                "--episodes", "3", "--chunk", "3", "--max-steps", "10", "--out-dir", str(tmp_path / "eval"))
    assert done.returncode == 0, done.stderr
    columns = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    intervals = json.loads((tmp_path / "eval" / "seeds.json").read_text())["metrics"]
    energy = intervals["mean energy (Wh)"]  # the seeds' intervals sit beside the autopilot's own value
    assert list(energy)[0] == "autopilot" and energy["autopilot"] == columns["autopilot"]["mean energy (Wh)"]
    assert energy["per_seed"] == [columns["SAC seed 0"]["mean energy (Wh)"], columns["SAC seed 1"]["mean energy (Wh)"]]
    header = (tmp_path / "eval" / "seeds.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["metric", "autopilot", "mean"]

    summaries = tmp_path / "summaries"  # what a results folder keeps, and the page's table made from it
    summaries.mkdir()
    assert pages.main(["--test-summary", str(tmp_path / "eval"), str(summaries)]) == 0
    for source, name in (("run/summary.json", "summary.json"), ("eval/config.json", "config.json")):
        shutil.copy(tmp_path / source, summaries / name)
    table = pages.seeds_table(str(summaries)).splitlines()
    assert table[0].startswith("| 3 paired test episodes | autopilot | seed 0 (model ") and "seed 1 (model " in table[0]
    energy_row = next(line for line in table if line.startswith("| mean energy (Wh) |")).split(" | ")
    assert energy_row[1] == f"{columns['autopilot']['mean energy (Wh)']:.4g}"
    assert "updates" in table[-1] and "env steps" in table[-1]
    assert any(line.startswith("| mean ‖u‖ (fraction of full scale) |") for line in table)  # the fins' unit
