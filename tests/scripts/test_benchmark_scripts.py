"""Every script of benchmarks/ runs at a tiny size, as `python benchmarks/x.py` from a scratch folder (slow).

A script writes its files under tmp_path (never into benchmarks/results/), and each test reads back
what it printed or wrote: its numbers, or a JSON with its keys. These runs measure nothing; they
keep the scripts in step with the package. A script that is not run says why in NOT_RUN (its --help
still runs). Every file of benchmarks/ is a script (a benchmark imports the package, never another
benchmark: tests/test_architecture.py). The subprocesses share the suite's compile cache
(tests/conftest.py), so a rerun compiles only what changed.
"""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
BENCHMARKS = REPO / "benchmarks"
# tests/tiny_train.yaml with 10-step episodes: the trainings below (a sweep trial, time_to_parity's run).
TINY = (REPO / "tests" / "tiny_train.yaml").read_text() + "env: {max_steps: 10}\n"
SEED_SPACE = "seed: {type: int, low: 0, high: 100000}\n"  # one compile for every trial
SHARED_REFERENCE = REPO.parent / "shared" / "reference" / "study-tables.md"

NOT_RUN = {
    "peer_sac.py": "its peers (stable-baselines3, sbx-rl: the peer extra) are not in the test extra; "
                   "tests/training/test_peer_validation.py checks its validation path (auvjax.gym_validation)",
    "faults.py": "even with --kills 0 it trains and evaluates three times from scratch (minutes); "
                 "tests/scripts/test_faults.py runs its short form (slow) and its comparison",
    "faults_under_load.py": "a 4-seed training, a sweep and a study at once, each hit by faults (an hour or more); "
                            "its comparison is auvjax.files.run_compare's, tested in tests/scripts/test_faults.py",
    "failure_analysis.py": "it re-rolls an evaluation's failed episodes: tests/scripts/test_failure_analysis.py "
                           "runs it (slow) on a tiny evaluation and checks every episode's class",
    "identify_payload.py": "its fit of 28 parameters compiles for about 100 s whatever the dive's length; "
                           "tests/identification/test_fit.py fits a 120 s dive through the same identify.py code",
}


def run(script, *args, cwd):
    """stdout of `python benchmarks/<script> args` run in `cwd`, which must exit 0."""
    cache = jax.config.jax_compilation_cache_dir  # tests/conftest.py's, None when it is turned off
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    if cache:
        env.update(JAX_COMPILATION_CACHE_DIR=cache, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    done = subprocess.run([sys.executable, str(BENCHMARKS / script), *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{script}: {done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done.stdout


def read_json(path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


def numbers(pattern, text):
    """The floats of the first group of every match of `pattern` in `text`."""
    return [float(value) for value in re.findall(pattern, text, re.MULTILINE)]


def check_env_breakdown(out, tmp):
    parts = dict(re.findall(r"^(\S.*?)\s+([0-9.]+) ms/step", out, re.MULTILINE))
    assert set(parts) == {"full", "step from uniforms", "draws", "physics"} and all(float(v) > 0 for v in
                                                                                   parts.values()), out


def check_env_throughput(out, tmp):
    report = read_json(tmp / "env_throughput.json")
    assert {"meta", "rows", "numpy_baseline"} <= set(report) and (tmp / "env_throughput.png").is_file()
    assert [row["what"] for row in report["rows"]] == ["task", "task_sac", "physics"]
    assert all(row["env_steps_per_s"] > 0 and row["ratio_to_numpy"] > 0 for row in report["rows"])


def check_gym_throughput(out, tmp):
    rows = read_json(tmp / "gym_throughput.json")["rows"]
    assert [row["what"] for row in rows] == ["gym_single", "gym_vector", "native_scan"]
    assert all(row["env_steps_per_s_median"] > 0 for row in rows)


def check_loitering(out, tmp):
    rows = re.findall(r"^(v1|potential)\s+([-0-9. ]+?)\s+(arrives|gamed)$", out, re.MULTILINE)
    assert [name for name, _, _ in rows] == ["v1", "potential"], out
    assert all(len(values.split()) == 4 for _, values, _ in rows)


def check_matmul_peak(out, tmp):
    assert numbers(r"batch 256: ([0-9]+) MFLOP", out)[0] > 0
    assert len(numbers(r"([0-9]+) GFLOP/s", out)) == 3, out


def check_onnx_export(out, tmp):
    rows = read_json(tmp / "onnx.json")["rows"]
    assert [(row["hidden_sizes"], row["batch_norm"]) for row in rows] == [([16], True), ([256, 256], True)]
    assert all(row["onnx_full_scale"] <= 1e-5 for row in rows)  # check.TOLERANCE, on 8 observations
    assert rows[1]["timing"]["median_us"] > 0 and "timing" not in rows[0]


def check_pid_table(out, tmp):
    tasks = read_json(tmp / "pid_table.json")["tasks"]
    row = tasks["simple"]["trajectory, study noise (default)"]["metrics"]
    assert list(tasks) == ["simple"] and 0.0 <= row["success rate (%)"] <= 100.0 and row["mean steps"] > 0
    assert "| success rate (%) |" in (tmp / "pid_table.md").read_text(encoding="utf-8")


def check_failure_counts(out, tmp):
    rows = {row["controller"]: row for row in read_json(tmp / "failures.json")}
    assert (rows["PID"]["failures"], rows["SAC"]["failures"], rows["SAC"]["timeout"]) == (0, 1, 1)
    assert "| eval | SAC | 2 | 0 | 1 | 0 | 50.00 [" in out, out


def check_sac_throughput(out, tmp):
    report = read_json(tmp / "sac.json")
    assert [row["impl"] for row in report["update"]] == ["minimal", "auvjax v1"]
    assert all(row["updates_per_s_aggregate"] > 0 for row in report["update"])
    assert report["train"] == []  # --no-train (the module docstring says why)


def check_study_reproduced(out, tmp):
    page = (tmp / "page.md").read_text(encoding="utf-8")
    assert "**0 of 28 tables run.**" in page and "| Success rate (%) | `success rate (%)` |" in page


def check_thesis_ablation(out, tmp):
    page = (tmp / "ablation.md").read_text(encoding="utf-8")
    assert page.count("| not run yet |") == 14 and "| the thesis's SAC | | 97.0 | 3.0 | 0.0 |" in page


def check_sweep_throughput(out, tmp):
    report = read_json(tmp / "sweep.json")
    assert report["runs"][0]["finished_trials"] >= 1 and report["median_trials_per_hour"]["1"] > 0


def check_tune_pid(out, tmp):
    report = read_json(tmp / "tune.json")
    assert len(report["rows"]) == 1 and set(report["chosen"]["gains"]) == {"kp", "ki", "kd"}


def check_validation_cost(out, tmp):
    assert numbers(r"^1 seed\(s\): compile ([0-9.]+) s, validation median [0-9.]+ s", out), out
    assert numbers(r"^PID: ([0-9.]+) s", out), out


# script -> (its tiny arguments, {tmp}: the test's folder; the check of what it printed and wrote)
RUNS = {
    "env_breakdown.py": (["--envs", "4", "--steps", "2", "--repeats", "1"], check_env_breakdown),
    "failure_counts.py": (["eval", "--json", "{tmp}/failures.json"], check_failure_counts),
    "env_throughput.py": (["--envs", "2", "--steps", "2", "--repeats", "1", "--devices", "1", "--numpy-steps", "2",
                           "--out", "{tmp}"], check_env_throughput),
    "gym_throughput.py": (["--envs", "1", "--steps", "2", "--repeats", "1", "--out", "{tmp}"], check_gym_throughput),
    "loitering.py": (["--strategies", "--reward", "v1", "potential"], check_loitering),
    "matmul_peak.py": (["--chain", "2", "--repeats", "1"], check_matmul_peak),
    "onnx_export.py": (["--shapes", "16+bn", "256x256+bn", "--steps", "8", "--calls", "5", "--json",
                        "{tmp}/onnx.json"], check_onnx_export),
    "pid_table.py": (["--episodes", "2", "--chunk", "2", "--tasks", "simple", "--variants", "D", "--out-dir", "{tmp}"],
                     check_pid_table),
    # --no-train: the training rows compile the default trainer twice (its warm-up and the timed program), 1.5 min
    # more on 2 loaded cores; tests/sac/test_trainer.py runs the same run_chunk.
    "sac_throughput.py": (["--seeds", "1", "--updates", "2", "--repeats", "1", "--no-train", "--out",
                           "{tmp}/sac.json"], check_sac_throughput),
    "sweep_throughput.py": (["--trials", "1", "--processes", "1", "--space", "{tmp}/space.yaml", "--config",
                             "{tmp}/tiny.yaml", "--out", "{tmp}/sweep.json"], check_sweep_throughput),
    "thesis_ablation.py": (["--study-dir", "{tmp}", "--out", "{tmp}/ablation.md"], check_thesis_ablation),
    "tune_pid.py": (["--episodes", "2", "--scales", "1", "--out", "{tmp}/tune.json"], check_tune_pid),
    "validation_cost.py": (["--episodes", "2", "--seeds", "1", "--repeats", "1"], check_validation_cost),
}
# Run by the tests below them: time_to_parity.py trains, and selection.py, loitering.py --model, last_weights.py and
# ensemble.py, ensemble_curve.py and safety_filter.py read its run (last_weights.py a second one, with an averaged
# actor).
ON_A_TRAINING = {"time_to_parity.py", "selection.py", "loitering.py", "last_weights.py", "ensemble.py",
                 "ensemble_curve.py", "safety_filter.py"}


def test_benchmark_scripts__every_file_is_a_script_run_or_not_with_a_reason():
    found = {path.relative_to(BENCHMARKS).as_posix() for path in BENCHMARKS.rglob("*.py")}
    assert found == set(RUNS) | ON_A_TRAINING | set(NOT_RUN)
    for name in found:
        assert '__name__ == "__main__"' in (BENCHMARKS / name).read_text(encoding="utf-8"), name


def test_thesis_page__an_empty_study_gives_the_thesiss_numbers_alone(tmp_path):
    (tmp_path / "empty_study").mkdir()
    done = subprocess.run([sys.executable, "-m", "auvjax.experiments.thesis", "--study-dir", tmp_path / "empty_study",
                           "--presets-dir", REPO / "configs" / "thesis", "--out", tmp_path / "page.md"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    check_study_reproduced(done.stdout, tmp_path)


@pytest.mark.parametrize("script", sorted(RUNS))
def test_benchmark_script__runs_at_a_tiny_size(script, tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "space.yaml").write_text(SEED_SPACE)
    (tmp_path / "empty_study").mkdir()
    (tmp_path / "eval").mkdir()  # an evaluate.py folder's per-episode outcomes
    (tmp_path / "eval" / "episodes.csv").write_text(
        "controller,episode,outcome\nPID,0,success\nPID,1,success\nSAC,0,success\nSAC,1,timeout\n")
    args, check = RUNS[script]
    out = run(script, *[str(a).format(tmp=tmp_path) for a in args], cwd=tmp_path)
    check(out, tmp_path)


@pytest.mark.parametrize("script", sorted(NOT_RUN))
def test_benchmark_script__not_run_shows_its_help(script, tmp_path):
    assert "usage:" in run(script, "--help", cwd=tmp_path)


@pytest.fixture(scope="module")
def parity(tmp_path_factory):
    """(stdout, folder) of time_to_parity.py's tiny training: folder/ttp.json, and its run folder (models 4, 8)
    folder/runs/tiny."""
    tmp = tmp_path_factory.mktemp("time_to_parity")
    (tmp / "tiny.yaml").write_text(TINY)
    out = run("time_to_parity.py", "--configs", tmp / "tiny.yaml", "--seeds", "1", "--max-episodes", "8", "--every",
              "4", "--max-minutes", "10", "--out-dir", tmp / "runs", "--json", tmp / "ttp.json", cwd=tmp)
    return out, tmp


def test_time_to_parity__a_tiny_training_reports_its_seed_and_the_machine(parity):
    out, tmp = parity
    (measurement,) = read_json(tmp / "ttp.json")["measurements"]
    assert measurement["name"] == "tiny" and [seed["seed"] for seed in measurement["seeds"]] == [0]
    assert [point["model"] for point in measurement["seeds"][0]["curve"]] == [4, 8]
    assert measurement["pid"]["success"] >= 0 and measurement["updates_per_s"] > 0 and (tmp / "ttp.png").is_file()
    assert "seed 0: parity " in out and "; bar " in out and "; done " in out
    seed = measurement["seeds"][0]
    assert {"parity", "minus_25", "bar", "done"} <= set(seed) and "failures" in seed["curve"][0]
    if seed["done"] is not None:  # done asks for the bar twice in a row: never before the bar itself
        assert seed["bar"] is not None and seed["done"]["model"] > seed["bar"]["model"]
    # The cost table: one row per configuration, a cell per milestone ("0/1" where the seed never got there).
    assert re.search(r"^\| tiny \| \d+ \| (0/1|1/1, [\d,]+ / [\d,]+ / \d+) \| (0/1|1/1, .*) \| (0/1|1/1, .*) \|$",
                     out, re.MULTILINE), out


def test_selection__scores_the_models_of_a_run(parity, tmp_path):
    run_dir = parity[1] / "runs" / "tiny"
    run("selection.py", run_dir, "--validation-episodes", "2", "--test-episodes", "2", "--json",
        tmp_path / "selection.json", cwd=tmp_path)
    report = read_json(tmp_path / "selection.json")
    assert report["models"] == [4, 8] and len(report["rows"]["test"]) == 2
    (seed,) = report["per_seed"]
    assert {"the run's own validation", "2 other episodes", "oracle (best on test)"} < set(seed)


def test_ensemble__of_one_member_flies_the_tests_episodes_as_that_member(parity, tmp_path):
    done = subprocess.run([sys.executable, str(REPO / "evaluate.py"), "--model", parity[1] / "runs" / "tiny",
                           "--all-seeds", "--episodes", "4", "--chunk", "4", "--seed", "0", "--out-dir",
                           tmp_path / "eval"], cwd=tmp_path, capture_output=True, text=True, timeout=900,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert done.returncode == 0, done.stderr[-3000:]
    out = run("ensemble.py", tmp_path / "eval", "--json", tmp_path / "ensemble.json", cwd=tmp_path)
    ensemble, *tested = read_json(tmp_path / "ensemble.json")["rows"]
    assert ensemble["controller"].startswith("ensemble of seed 0 (model ") and ensemble["episodes"] == 4
    (alone,) = [row for row in tested if row["controller"].startswith("SAC")]
    assert [ensemble[k] for k in ("failures", "collisions", "timeouts")] == [alone[k] for k in
                                                                             ("failures", "collisions", "timeouts")]
    assert ensemble["mean_sum_u"] == pytest.approx(alone["mean_sum_u"], rel=1e-4)
    assert "| PID |" in out


def test_ensemble_curve__an_ensemble_of_one_validates_as_its_member_did(parity, tmp_path):
    run_dir = parity[1] / "runs" / "tiny"
    out = run("ensemble_curve.py", run_dir, "--json", tmp_path / "curve.json", cwd=tmp_path)
    curve = read_json(tmp_path / "curve.json")
    validated = {row["model"]: row for row in csv.DictReader((run_dir / "validation.csv").open())}
    assert [row["model"] for row in curve["rows"]] == [4, 8] == sorted(int(m) for m in validated)
    for row in curve["rows"]:  # the same episodes, the same reduction: the member's own validation row
        member = validated[str(row["model"])]
        assert [row[k] for k in ("episodes", "failures", "collisions", "timeouts")] == [
            int(member[k]) for k in ("episodes", "failures", "collisions", "timeouts")]
        assert row["mean_sum_u"] == pytest.approx(float(member["mean_sum_u"]), rel=1e-4)
        assert row["grad_steps"] == int(member["grad_steps"])
    assert (curve["done"]["ensemble"] is None) == (curve["done"]["member 0"] is None)
    assert "ensemble: " in out and "member 0: " in out


def test_safety_filter__hands_every_step_or_none_to_the_pid_at_the_margins_extremes(parity, tmp_path):
    done = subprocess.run([sys.executable, str(REPO / "evaluate.py"), "--model", parity[1] / "runs" / "tiny",
                           "--episodes", "4", "--chunk", "4", "--out-dir", tmp_path / "eval"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900, env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert done.returncode == 0, done.stderr[-3000:]
    for margin, flown_as in (("1000", "PID"), ("0", "SAC")):  # within 1 km of a plane from the start; never within 0
        run("safety_filter.py", tmp_path / "eval", "--margin", margin, "--json", tmp_path / "filter.json",
            cwd=tmp_path)
        filtered, *tested = read_json(tmp_path / "filter.json")["rows"]
        (alone,) = [row for row in tested if row["controller"] == flown_as]
        assert filtered["pid_share_of_steps"] == (1.0 if flown_as == "PID" else 0.0), margin
        assert [filtered[k] for k in ("failures", "collisions", "timeouts", "mean_steps")] == [
            alone[k] for k in ("failures", "collisions", "timeouts", "mean_steps")], margin
        assert filtered["mean_sum_u"] == pytest.approx(alone["mean_sum_u"], rel=1e-4), margin


def test_loitering__a_models_timeouts(parity, tmp_path):
    out = run("loitering.py", "--model", f"{parity[1] / 'runs' / 'tiny'}:8", "--episodes", "2", "--from-step", "5",
              cwd=tmp_path)
    assert re.search(r"^model 8 of .*: [0-2] of 2 episodes time out$", out, re.MULTILINE), out


def test_last_weights__validates_the_last_weights_beside_the_average(parity, tmp_path):
    averaged = TINY.replace("buffer_size: 512}", "buffer_size: 512, actor_average: 0.1}")
    assert averaged != TINY
    (tmp_path / "averaged.yaml").write_text(averaged)
    run("time_to_parity.py", "--configs", tmp_path / "averaged.yaml", "--seeds", "1", "--max-episodes", "8", "--every",
        "4", "--max-minutes", "10", "--out-dir", tmp_path / "runs", "--json", tmp_path / "ttp.json", cwd=tmp_path)
    run("last_weights.py", tmp_path / "runs" / "averaged", "--json", tmp_path / "last.json", cwd=tmp_path)
    report = read_json(tmp_path / "last.json")
    average, last = report["rows"]["average"], report["rows"]["last weights"]
    assert [row["model"] for row in last] == [row["model"] for row in average] == [4, 8]
    assert [row["grad_steps"] for row in last] == [row["grad_steps"] for row in average]
    assert [row["mean_sum_u"] for row in last] != [row["mean_sum_u"] for row in average]  # two actors
    assert set(report["per_seed"][0]) == {"member", "average", "last weights"}
    # selection.py scores the actor the run validated: on the run's own episodes, the average's rows.
    run("selection.py", tmp_path / "runs" / "averaged", "--validation-episodes", "4", "--validation-seed", "0",
        "--test-episodes", "2", "--json", tmp_path / "selection.json", cwd=tmp_path)
    rescored = read_json(tmp_path / "selection.json")["rows"]["large_validation"]
    assert [row["mean_sum_u"] for row in rescored] == [row["mean_sum_u"] for row in average]
    # A run without the average is refused in one line.
    plain = parity[1] / "runs" / "tiny"
    done = subprocess.run([sys.executable, str(BENCHMARKS / "last_weights.py"), str(plain)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 2 and "without sac.actor_average" in done.stderr


def test_transcribe__the_shared_reference_gives_the_shipped_file(tmp_path):
    if not SHARED_REFERENCE.is_file():
        pytest.skip(f"the shared reference {SHARED_REFERENCE} is absent")
    command = [sys.executable, "-m", "auvjax.experiments.thesis.transcribe", "--reference", SHARED_REFERENCE, "--out",
               tmp_path / "chapter6.json"]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    shipped = REPO / "auvjax" / "experiments" / "thesis" / "chapter6.json"
    assert read_json(tmp_path / "chapter6.json") == read_json(shipped)
