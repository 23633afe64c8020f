"""evaluate.py and auvjax.evaluation.paired: chunked paired rollouts, run-folder outputs, figures, CLI."""

import csv
import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import matplotlib.image
import numpy as np
import pytest

from auvjax import metrics, rollout
from auvjax.cli import parse_config
from auvjax.config import (
    ConfigError,
    EnvConfig,
    EvalConfig,
    PidConfig,
    TrainConfig,
    from_dict,
    load_yaml,
    with_vehicle_defaults,
)
from auvjax.evaluation import episodes, paired, plots
from auvjax.files import results
from auvjax.policies.pid import PID_POLICY, make_pid_params
from auvjax.task.env import make_env_params

REPO = Path(__file__).resolve().parents[2]
MAX_STEPS = 50  # short episodes keep every test in seconds (all of them time out)
CHUNK = 2  # one chunk size for most tests here, so the chunked rollout compiles once
SHORT_ENV = EnvConfig(max_steps=MAX_STEPS)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def nan_equal(a, b):
    """Exact equality where NaN (or JSON null) equals NaN."""
    is_missing = lambda x: x is None or math.isnan(x)
    return is_missing(a) if is_missing(b) else a == b


@pytest.fixture(scope="module")
def env_and_pid():
    env_params = make_env_params(SHORT_ENV)
    return env_params, make_pid_params(PidConfig(), env_params.vehicle, env_params.control_dt)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One small evaluation run: 5 paired episodes of 50 steps in chunks of 2 (the last one padded)."""
    config = EvalConfig(episodes=5, chunk=CHUNK, example_episode=1, out_dir=str(tmp_path_factory.mktemp("run")),
                        env=SHORT_ENV)
    return config, paired.run_evaluation(config, progress=False)


ROLLOUT_BATCH = jax.jit(rollout.rollout_batch, static_argnums=(1, 4, 5))  # shares the compile cache of evaluation's


def assert_records_equal(ours, reference):
    for field in dataclasses.fields(rollout.RolloutRecord):
        if getattr(reference, field.name) is None:  # tick_commands of a policy that acts once a step
            assert getattr(ours, field.name) is None, field.name
            continue
        mine, theirs = getattr(ours, field.name), np.asarray(getattr(reference, field.name))
        assert isinstance(mine, np.ndarray) and mine.shape == theirs.shape, field.name
        np.testing.assert_array_equal(mine, theirs, err_msg=field.name)  # exact, not approximate


@pytest.mark.slow
def test_evaluate_policy__chunked_with_padding_equals_rollout_batch_of_each_chunk(env_and_pid):
    env_params, pid_params = env_and_pid
    keys = rollout.episode_keys(3, 5)  # 5 = 2 + 2 + 1: the last chunk is padded with one copy
    done = []
    chunked = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, keys, CHUNK, progress=done.append)
    assert done == [2, 2, 1]  # progress counts real episodes only, padding excluded
    chunks = [keys[0:2], keys[2:4], keys[np.array([4, 4])]]
    parts = [ROLLOUT_BATCH(env_params, PID_POLICY, pid_params, part, MAX_STEPS, None) for part in chunks]
    reference = jax.tree.map(lambda *x: np.concatenate(x)[:5], *parts)
    assert_records_equal(chunked, reference)
    assert chunked.position.dtype == np.float32 and chunked.command.dtype == np.float32
    assert not np.array_equal(chunked.waypoint[3], chunked.waypoint[4])  # the padded copy was dropped


@pytest.mark.slow
def test_evaluate_policy__one_chunk_equals_one_unchunked_rollout_batch(env_and_pid):
    env_params, pid_params = env_and_pid
    keys = rollout.episode_keys(3, 5)
    whole = ROLLOUT_BATCH(env_params, PID_POLICY, pid_params, keys, MAX_STEPS, None)
    assert_records_equal(episodes.evaluate_policy(env_params, PID_POLICY, pid_params, keys, 5), whole)
    # Another chunk size pairs the very same episodes: identical waypoints, starts and outcomes. XLA
    # vectorises each batch size its own way, so the float32 paths may differ in the last bits only.
    chunked = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, keys, CHUNK)
    for name in ("waypoint", "start_position", "valid", "terminated", "truncated", "is_success", "is_collision"):
        np.testing.assert_array_equal(getattr(chunked, name), np.asarray(getattr(whole, name)), err_msg=name)
    np.testing.assert_allclose(chunked.position, whole.position, rtol=0, atol=1e-4)  # [m] after 50 steps
    np.testing.assert_allclose(chunked.command, whole.command, rtol=0, atol=1e-2)  # [rad/s], of ~240


def test_evaluate_policy__an_episode_does_not_depend_on_the_episode_count(env_and_pid):
    env_params, pid_params = env_and_pid
    five = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, rollout.episode_keys(3, 5), CHUNK)
    three = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, rollout.episode_keys(3, 3), CHUNK)
    one = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, rollout.episode_keys(3, 1), CHUNK)
    assert_records_equal(three, jax.tree.map(lambda x: x[:3], five))
    assert_records_equal(one, jax.tree.map(lambda x: x[:1], five))  # a lone episode is padded to the chunk too


def test_evaluate_policy__fields_not_kept_are_nan_placeholders_without_memory(env_and_pid):
    env_params, pid_params = env_and_pid
    keys = rollout.episode_keys(3, 3)
    full = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, keys, CHUNK)
    lean = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, keys, CHUNK, fields=episodes.HOST_FIELDS)
    for name in episodes.HOST_FIELDS:
        np.testing.assert_array_equal(getattr(lean, name), getattr(full, name), err_msg=name)
    for name in ("euler", "reward"):
        placeholder = getattr(lean, name)
        assert placeholder.shape == getattr(full, name).shape and np.all(np.isnan(placeholder))
        assert all(s == 0 for s in placeholder.strides)  # a broadcast view: no host memory
    # Metrics never read the dropped fields (NaN == NaN).
    np.testing.assert_equal(metrics.summary(lean), metrics.summary(full))


def test_evaluate_policy__rejects_empty_keys_and_bad_chunk(env_and_pid):
    env_params, pid_params = env_and_pid
    with pytest.raises(ValueError):
        episodes.evaluate_policy(env_params, PID_POLICY, pid_params, rollout.episode_keys(0, 2), 0)


def test_run_evaluation__writes_every_file_of_the_run_folder(run):
    config, result = run
    names = sorted(os.path.basename(path) for path in result["files"])
    figures = sorted(f"episode_1_{figure}.png" for figure in plots.FIGURE_NAMES)
    assert names == sorted(["config.json", "versions.json", "metrics.json", "metrics.csv", "episodes.csv"] + figures)
    # No temporary files left behind; the folder says what it holds.
    assert sorted(os.listdir(config.out_dir)) == sorted(names + [results.RUN_KIND_FILE])
    assert results.run_kind(config.out_dir) == "evaluation"
    assert load_yaml(EvalConfig, os.path.join(config.out_dir, "config.json")) == config  # reloadable as a preset
    assert json.loads(Path(config.out_dir, "versions.json").read_text())["jax"] == jax.__version__


def test_run_evaluation__metrics_json_and_csv_round_trip_to_the_summary(run):
    config, result = run
    summary = result["metrics"]["PID"]
    rates = sum(summary[f"{cause} rate (%)"] for cause in ("success", "collision", "timeout"))
    assert summary["episodes"] == 5 and rates == pytest.approx(100.0) and summary["timeout rate (%)"] >= 60.0
    written = json.loads(Path(config.out_dir, "metrics.json").read_text())
    assert list(written) == ["PID"] and list(written["PID"]) == list(summary)
    for name, value in summary.items():
        assert nan_equal(written["PID"][name], value), name  # exact float round trip; NaN <-> null
    restored = {label: {k: math.nan if v is None else v for k, v in rows.items()} for label, rows in written.items()}
    assert results.format_table(restored) == result["table"]  # the printed table is the written metrics
    with open(Path(config.out_dir, "metrics.csv"), newline="") as f:
        csv_rows = list(csv.DictReader(f))
    assert [row["metric"] for row in csv_rows] == list(summary)
    assert all(nan_equal(float(row["PID"]), summary[row["metric"]]) for row in csv_rows)


def test_run_evaluation__episodes_csv_matches_the_metrics(run):
    config, result = run
    with open(Path(config.out_dir, "episodes.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(row["episode"]) for row in rows] == list(range(5))
    outcomes = [row["outcome"] for row in rows]
    assert set(outcomes) <= {"success", "collision", "timeout"}
    assert 100.0 * outcomes.count("timeout") / 5 == result["metrics"]["PID"]["timeout rate (%)"]
    assert all(int(row["steps"]) == MAX_STEPS for row in rows if row["outcome"] == "timeout")
    assert all(int(row["steps"]) <= MAX_STEPS for row in rows)
    mean_sum = np.mean([float(row["sum_command_norm_rad_s"]) for row in rows]) / 1e5
    assert mean_sum == pytest.approx(result["metrics"]["PID"]["mean sum ||u|| (1e5 rad/s)"], rel=1e-5)
    env_params = make_env_params(config.env)
    pid_params = make_pid_params(config.pid, env_params.vehicle, env_params.control_dt)
    record = episodes.evaluate_policy(env_params, PID_POLICY, pid_params,
                                        rollout.episode_keys(config.seed, config.episodes), CHUNK)
    waypoints = np.array([[float(row[f"waypoint_{axis}_m"]) for axis in "xyz"] for row in rows], np.float32)
    np.testing.assert_array_equal(waypoints, record.waypoint)
    final = [float(row["final_distance_m"]) for row in rows]
    last = np.array([int(row["steps"]) for row in rows]) - 1
    np.testing.assert_array_equal(np.asarray(final, np.float32), record.distance[np.arange(5), last])
    for outcome, distance in zip(outcomes, final, strict=True):
        assert (distance < config.env.success_radius) == (outcome == "success")


def _energy_fields(out_dir):
    """The Wh fields of an evaluation folder: metrics.json's rows, metrics.csv's rows, episodes.csv's columns."""
    written = json.loads(Path(out_dir, "metrics.json").read_text())
    with open(Path(out_dir, "metrics.csv"), newline="") as f:
        csv_metrics = [row["metric"] for row in csv.DictReader(f)]
    with open(Path(out_dir, "episodes.csv"), newline="") as f:
        columns = list(csv.DictReader(f).fieldnames or [])
    return ([name for name in written["PID"] if "Wh" in name], [name for name in csv_metrics if "Wh" in name],
            [name for name in columns if "wh" in name.lower()])


def test_run_evaluation__the_rexrov2_without_a_power_curve_has_no_energy_field(run):
    config, result = run
    assert _energy_fields(config.out_dir) == ([], [], [])
    assert "Wh" not in result["table"]


def test_run_evaluation__the_bluerov2s_pid_has_its_energy_in_wh_in_every_output(tmp_path):
    config = from_dict(EvalConfig, with_vehicle_defaults(EvalConfig, {
        "env": {"vehicle": "bluerov2_heavy", "max_steps": MAX_STEPS}, "episodes": 3, "chunk": 3,
        "out_dir": str(tmp_path / "blue")}))
    result = paired.run_evaluation(config, progress=False)
    rows = ["mean energy (Wh)", "mean energy (Wh) (S)"]
    assert _energy_fields(config.out_dir) == (rows, rows, ["energy_wh"])
    summary = result["metrics"]["PID"]
    names = list(summary)
    assert names.index("mean energy (Wh)") == names.index("mean sum ||u|| (1e5 rad/s)") + 1
    assert "mean energy (Wh)" in result["table"]
    with open(Path(config.out_dir, "episodes.csv"), newline="") as f:
        energy = np.array([float(row["energy_wh"]) for row in csv.DictReader(f)])
    # 50 steps (5 s) of eight T200s: well above zero, well below 8 x 388 W x 5 s = 4.3 Wh.
    assert np.all(np.isfinite(energy)) and np.all(energy > 0.0) and np.all(energy < 4.4)
    assert np.mean(energy) == pytest.approx(summary["mean energy (Wh)"], rel=1e-5)


def test_run_evaluation__figures_are_valid_non_empty_pngs(run):
    _, result = run
    pngs = [path for path in result["files"] if path.endswith(".png")]
    assert len(pngs) == 4
    for path in pngs:
        with open(path, "rb") as f:
            assert f.read(8) == PNG_SIGNATURE
        image = matplotlib.image.imread(path)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 200
        assert np.std(image[..., :3]) > 0.01  # something was drawn, not a blank canvas


def test_plots__reject_unpaired_records(env_and_pid, tmp_path):
    env_params, pid_params = env_and_pid
    record = episodes.evaluate_policy(env_params, PID_POLICY, pid_params, rollout.episode_keys(0, 2), CHUNK)
    first, second = episodes.select_episode(record, 0), episodes.select_episode(record, 1)
    assert first.position.shape == (MAX_STEPS, 3) and first.waypoint.shape == (3,)
    with pytest.raises(ValueError, match="paired"):
        plots.plot_command_norm({"A": first, "B": second}, tmp_path / "u.png", 0.1)
    assert plots.plot_command_norm({"A": first, "B": first}, tmp_path / "u.png", 0.1).endswith("u.png")


def test_atomic_writer__failed_serialisation_keeps_the_run_metrics(run):
    config, result = run
    path = Path(config.out_dir, "metrics.json")
    before = path.read_text()
    with pytest.raises(TypeError):
        results.write_json_atomic(path, {"PID": result["metrics"]["PID"], "SAC": object()})
    assert path.read_text() == before
    assert not [name for name in os.listdir(config.out_dir) if name.endswith(".tmp")]


def test_config__unknown_yaml_key_is_a_config_error_naming_it(tmp_path):
    preset = tmp_path / "bad.yaml"
    preset.write_text("episodes: 3\nenv:\n  taks: hard\n")
    with pytest.raises(ConfigError, match="taks"):
        load_yaml(EvalConfig, str(preset))
    with pytest.raises(ConfigError, match="epsiodes"):
        from_dict(EvalConfig, {"epsiodes": 3})


@pytest.mark.parametrize("text, message", [
    ("num_envs: 2.5\n", "train.num_envs must be an integer, got 2.5 (float)"),
    ("num_envs: four\n", "train.num_envs must be an integer, got 'four' (str)"),
    ("resume: 1\n", "train.resume must be true or false, got 1 (int)"),
    ("checkpoint_episodes: [100, 2.5e2]\n", "train.checkpoint_episodes must be a list of integers"),
    ("sac:\n  hidden_sizes: 16\n", "sac.hidden_sizes must be a list of integers, got 16 (int)"),
    ("env:\n  control_dt: fast\n", "env.control_dt must be a finite number, got 'fast' (str)"),
    ("env:\n  success_radius: .inf\n", "env.success_radius must be a finite number, got inf (float)"),
    ("env:\n  max_speed: .nan\n", "env.max_speed must be a finite number, got nan (float)"),
    ("max_minutes: soon\n", "train.max_minutes must be a finite number or null, got 'soon' (str)"),
    ("sac: 5\n", "sac must be a mapping, got int"),
])
def test_config__a_wrongly_typed_or_infinite_yaml_value_is_an_error_naming_the_field(tmp_path, text, message):
    preset = tmp_path / "bad.yaml"
    preset.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_yaml(TrainConfig, str(preset))


def test_config__every_choice_field_is_checked_whatever_its_class():
    with pytest.raises(ConfigError, match="unknown policy 'sac'; choose one of pid"):
        from_dict(EvalConfig, {"policy": "sac"})
    with pytest.raises(ConfigError, match="unknown pitch_error 'right'; choose one of faithful, corrected"):
        from_dict(EvalConfig, {"pid": {"pitch_error": "right"}})


def test_config__yaml_numbers_without_a_dot_are_numbers():
    # YAML 1.1 (PyYAML) reads 3e-4 as a string; a float field takes it as the number it spells.
    assert from_dict(TrainConfig, {"sac": {"learning_rate": "3e-4"}}).sac.learning_rate == 3e-4
    assert from_dict(TrainConfig, {"max_minutes": "2.5"}).max_minutes == 2.5


def test_configs__eval_yaml_is_the_defaults_and_eval_hard_the_hard_task():
    assert load_yaml(EvalConfig, str(REPO / "configs" / "eval.yaml")) == EvalConfig()
    hard = load_yaml(EvalConfig, str(REPO / "configs" / "eval_hard.yaml"))
    assert hard.env.task == "hard" and dataclasses.replace(hard, out_dir="runs/eval",
                                                           env=EnvConfig()) == EvalConfig()


def test_cli__flags_without_prefixes_override_the_preset(tmp_path):
    preset = tmp_path / "p.yaml"
    preset.write_text("episodes: 7\nseed: 4\nenv:\n  task: hard\n  max_steps: 300\npid:\n  max_thrust: 1200\n")
    config = parse_config(EvalConfig, ["--config", str(preset), "--episodes", "9", "--max-thrust", "1000",
                                       "--observation", "no_euler", "--out-dir", "runs/eval_x", "--policy", "pid"])
    assert (config.episodes, config.seed, config.out_dir) == (9, 4, "runs/eval_x")  # seed from the preset
    assert (config.env.task, config.env.max_steps, config.env.observation) == ("hard", 300, "no_euler")
    assert config.pid.max_thrust == 1000.0
    plain = parse_config(EvalConfig, ["--task", "hard", "--episodes", "500", "--seed", "0"])
    assert plain == EvalConfig(env=EnvConfig(task="hard"))


@pytest.mark.parametrize("argv, expected", [
    (["--episodes", "0"], "episodes"),
    (["--example-episode", "5", "--episodes", "5"], "example_episode"),
    (["--animate", "3", "--episodes", "4", "--example-episode", "2"], "= [0, 2], got 3"),
    (["--animate", "-1"], "eval.animate"),
    (["--observation", "sonar"], "sonar"),
    (["--max-thrust", "-1"], "max_thrust"),
    (["--all-seeds"], "all_seeds needs --model"),
    (["--success-radius", "inf"], "env.success_radius must be a finite number, got inf"),
    (["--control-dt", "inf"], "env.control_dt must be a finite number, got inf"),
    (["--max-thrust", "inf"], "pid.max_thrust must be a finite number, got inf"),
])
def test_cli__bad_value_is_one_line_and_exit_code_2(load_script, argv, expected, capsys):
    with pytest.raises(SystemExit) as exit_:
        load_script("evaluate.py").main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and expected in err and "\n" not in err and "Traceback" not in err


def test_cli__an_out_dir_that_is_a_file_or_cannot_be_created_exits_2_and_writes_nothing(load_script, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("keep")
    for out_dir, expected in ((afile, "is a file, not a folder"), (afile / "sub", "cannot create the run folder")):
        with pytest.raises(SystemExit) as exit_:
            load_script("evaluate.py").main(["--episodes", "2", "--out-dir", str(out_dir)])
        err = capsys.readouterr().err.strip()
        assert exit_.value.code == 2 and expected in err and "\n" not in err
    assert afile.read_text() == "keep" and os.listdir(tmp_path) == ["afile"]


def test_cli__unknown_preset_key_and_missing_preset_exit_2(load_script, tmp_path, capsys):
    preset = tmp_path / "bad.yaml"
    preset.write_text("pid:\n  max_thurst: 1000\n")
    for argv, expected in ((["--config", str(preset)], "max_thurst"),
                           (["--config", str(tmp_path / "no.yaml")], "no.yaml")):
        with pytest.raises(SystemExit) as exit_:
            load_script("evaluate.py").main(argv)
        err = capsys.readouterr().err.strip()
        assert exit_.value.code == 2 and expected in err and "\n" not in err


def test_cli__main_prints_the_table_it_writes(load_script, tmp_path, capsys):
    out_dir = tmp_path / "cli"
    code = load_script("evaluate.py").main(["--config", str(REPO / "configs" / "eval.yaml"), "--episodes", "3",
                                        "--chunk", str(CHUNK), "--max-steps", str(MAX_STEPS),
                                        "--out-dir", str(out_dir)])
    assert code == 0
    written = json.loads((out_dir / "metrics.json").read_text())
    restored = {label: {k: math.nan if v is None else v for k, v in rows.items()} for label, rows in written.items()}
    assert results.format_table(restored) in capsys.readouterr().out
    assert json.loads((out_dir / "config.json").read_text())["env"]["max_steps"] == MAX_STEPS


def test_cli__help_documents_every_option():
    completed = subprocess.run([sys.executable, str(REPO / "evaluate.py"), "--help"], capture_output=True, text=True,
                               cwd=REPO, env={**os.environ, "COLUMNS": "200"}, timeout=120)
    assert completed.returncode == 0, completed.stderr
    fields = [f.name for cls in (EvalConfig, EnvConfig, PidConfig) for f in dataclasses.fields(cls)
              if f.name not in ("env", "pid")]
    for name in fields + ["config"]:
        assert re.search(rf"--{name.replace('_', '-')}(?![\w-])", completed.stdout), name
    # Every field's docstring is shown (its first words), not only the flag.
    assert "Thruster-manager per-thruster clip [N]" in completed.stdout
    assert "Seed of the test episodes" in completed.stdout


def test_run_evaluation__a_run_that_dies_while_writing_leaves_the_previous_set_whole(run, tmp_path, monkeypatch):
    config, _ = run
    out = tmp_path / "eval"
    first = paired.run_evaluation(dataclasses.replace(config, out_dir=str(out), episodes=2), progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert len(before) == len(first["files"]) + 1

    def die(*args, **kwargs):
        raise KeyboardInterrupt  # after config.json, metrics.json and episodes.csv of the new run were written

    monkeypatch.setattr(paired, "write_example_figures", die)
    with pytest.raises(KeyboardInterrupt):
        paired.run_evaluation(dataclasses.replace(config, out_dir=str(out), episodes=3), progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # not one file of the new run
    assert os.listdir(tmp_path) == ["eval"]  # and no staging folder or temporary file


def test_evaluate__measures_without_writing_and_its_files_are_run_evaluations(run, tmp_path):
    config, published = run
    out = tmp_path / "later"
    evaluation = paired.evaluate(dataclasses.replace(config, out_dir=str(out)), progress=False)
    assert not out.exists()  # the records and the table, and not one file yet
    assert evaluation.result["metrics"] == published["metrics"]  # the same paired episodes, the same table
    files = paired.write_evaluation(dataclasses.replace(config, out_dir=str(out)), evaluation)
    assert sorted(os.path.basename(f) for f in files) == sorted(os.path.basename(f) for f in published["files"])
    for name in ("metrics.json", "metrics.csv", "episodes.csv"):
        assert (out / name).read_bytes() == (Path(config.out_dir) / name).read_bytes(), name
