"""A training's models in evaluate.py and grids: --model against the PID, the deterministic actor, each seed's best
model, --all-seeds intervals, grid settings in one run."""

import dataclasses
import json
import os
import re
import shutil
from pathlib import Path

import chex
import numpy as np
import pytest
from tiny_run import TINY, read_rows

from auvjax import rollout, vehicles
from auvjax.config import (
    ConfigError,
    EvalConfig,
)
from auvjax.evaluation import controllers, episodes, paired, selection
from auvjax.files import checkpoints
from auvjax.files.results import write_json_atomic
from auvjax.task.env import make_env_params
from auvjax.training import loop

pytestmark = pytest.mark.slow  # whole train.py runs (the session's `full_run` trains one: conftest.py)


def test_evaluate__model_runs_sac_against_pid_on_paired_episodes(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    n = checkpoints.list_models(config.out_dir)[1]
    out = tmp_path / "eval"
    code = load_script("evaluate.py").main(["--model", f"{config.out_dir}:{n}", "--model-seed", "1", "--episodes",
                                            "3", "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    header = next(line for line in printed.splitlines() if line.startswith("metric"))
    assert re.fullmatch(r"metric\s+\|\s+PID \|\s+SAC", header)  # the two-column table
    written = json.loads((out / "metrics.json").read_text())
    assert list(written) == ["PID", "SAC"] and written["SAC"]["episodes"] == 3
    assert json.loads((out / "sac_model.json").read_text())["model"] == n
    assert json.loads((out / "config.json").read_text())["env"]["max_steps"] == 10  # the training env by default
    rows = read_rows(out / "episodes.csv")
    by = {label: [[row[f"waypoint_{a}_m"] for a in "xyz"] for row in rows if row["controller"] == label]
          for label in ("PID", "SAC")}
    assert len(by["PID"]) == 3 and by["PID"] == by["SAC"]  # paired: identical waypoints
    assert len([name for name in os.listdir(out) if name.endswith(".png")]) == 4


def test_evaluate__sac_actor_is_deterministic_by_default_and_samples_with_stochastic(full_run):
    config, _ = full_run
    eval_config = EvalConfig(model=f"{config.out_dir}:latest", episodes=2, env=config.env)
    env_params = make_env_params(config.env)
    keys = rollout.episode_keys(0, 2)
    records = {}
    for stochastic in (False, True):
        sac, source = controllers.load_sac_controller(dataclasses.replace(eval_config, stochastic=stochastic),
                                                     env_params)
        assert source["model"] == checkpoints.latest(config.out_dir) and source["stochastic"] == stochastic
        records[stochastic] = episodes.evaluate_policy(env_params, sac.policy, sac.params, keys, 3)
        command = records[stochastic].command[records[stochastic].valid]
        assert np.all(np.abs(command) <= config.env.max_command_rad_s)
    again = episodes.evaluate_policy(env_params, sac.policy, sac.params, keys, 3)
    np.testing.assert_array_equal(again.command, records[True].command)  # same keys, same samples
    assert not np.allclose(records[False].command[:, 0], records[True].command[:, 0])
    np.testing.assert_array_equal(records[False].waypoint, records[True].waypoint)


def test_evaluate__model_run_dir_loads_each_seeds_best_validated_model(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    rows = selection.read_rows(str(Path(config.out_dir, "validation.csv")))
    for index, seed in enumerate((0, 1)):
        mine = [row for row in rows if row["seed"] == seed]
        best = sorted(mine, key=lambda row: (-row["success"], row["mean_sum_u"], row["model"]))[0]["model"]
        assert controllers.resolve_model(config.out_dir, "best", index) == best
    assert controllers.parse_model_spec(config.out_dir) == (config.out_dir, "best")
    assert controllers.parse_model_spec(f"{config.out_dir}:latest") == (config.out_dir, "latest")
    assert controllers.resolve_model(config.out_dir, "latest", 0) == checkpoints.latest(config.out_dir)
    out = tmp_path / "eval"
    code = load_script("evaluate.py").main(["--model", config.out_dir, "--member", "1", "--episodes", "2",
                                            "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    source = json.loads((out / "sac_model.json").read_text())
    assert source["model"] == controllers.resolve_model(config.out_dir, "best", 1) and source["seed"] == 1
    assert source["selected_by"].startswith("best validation")
    # A run without validation rows has no best model: a clear error, the explicit forms still work.
    bare = tmp_path / "bare"
    n = checkpoints.latest(config.out_dir)
    shutil.copytree(checkpoints.model_dir(config.out_dir, n), checkpoints.model_dir(str(bare), n))
    with pytest.raises(checkpoints.CheckpointError, match="no validation rows for member 0"):
        controllers.resolve_model(str(bare), "best", 0)
    assert controllers.resolve_model(str(bare), "latest", 0) == n
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        load_script("evaluate.py").main(["--model", str(bare), "--out-dir", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "has no best model" in err and "\n" not in err
    with pytest.raises(ConfigError, match="out of range"):
        controllers.resolve_model(config.out_dir, "best", 2)


def test_grid__a_grid_of_the_configs_own_values_trains_bit_identically_to_no_grid(full_run, tmp_path):
    config, full = full_run
    grid = (f"sac.alpha={config.sac.alpha!r}", f"env.energy_weight={config.env.energy_weight!r}")
    own = dataclasses.replace(config, out_dir=str(tmp_path / "own"), grid=grid)
    summary = loop.run_training(own, progress=False, log=lambda message: None)
    chex.assert_trees_all_equal(summary["state"], full["state"])
    for name in ("episodes.csv", "losses.csv"):
        assert Path(own.out_dir, name).read_bytes() == Path(config.out_dir, name).read_bytes(), name


def test_grid__settings_times_seeds_train_in_one_run_and_evaluate_with_intervals_per_setting(
        load_script, tmp_path, capsys):
    out = tmp_path / "grid"
    config = dataclasses.replace(TINY, out_dir=str(out), total_episodes=6, checkpoint_episodes=(6,),
                                 grid=("sac.alpha=0.01,0.2",))
    summary = loop.run_training(config, progress=False, log=lambda message: None)
    assert summary["seeds"] == [0, 1, 0, 1]
    assert [(m["member"], m["seed"], m["setting"]) for m in summary["members"]] == [
        (0, 0, {"sac.alpha": 0.01}), (1, 1, {"sac.alpha": 0.01}), (2, 0, {"sac.alpha": 0.2}),
        (3, 1, {"sac.alpha": 0.2})]
    rows = selection.read_rows(str(out / "validation.csv"))
    assert sorted((row["member"], row["seed"]) for row in rows if row["model"] == rows[-1]["model"]) == [
        (0, 0), (1, 1), (2, 0), (3, 1)]
    assert [b["member"] for b in summary["validation"]["best"]] == [0, 1, 2, 3]
    episodes = read_rows(out / "episodes.csv")
    assert {(row["member"], row["seed"]) for row in episodes} == {("0", "0"), ("1", "1"), ("2", "0"), ("3", "1")}
    # Same seed, same first (random) actions: each setting's first episode ends alike; then the settings differ.
    first = {m: next(row for row in episodes if row["member"] == str(m)) for m in range(4)}
    assert first[0]["length"] == first[2]["length"] and first[1]["length"] == first[3]["length"]
    assert len({row["mean_sum_u"] for row in rows}) == len(rows)
    capsys.readouterr()
    test = tmp_path / "grid_test"
    code = load_script("evaluate.py").main(["--model", str(out), "--all-seeds", "--episodes", "3", "--chunk", "3",
                                            "--out-dir", str(test)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "SAC across 2 seeds per grid setting" in printed
    assert printed.count("setting sac.alpha=0.01\n") == 1 and printed.count("setting sac.alpha=0.2\n") == 1
    columns = json.loads((test / "metrics.json").read_text())
    assert list(columns) == ["PID", "SAC seed 0, sac.alpha=0.01", "SAC seed 1, sac.alpha=0.01",
                             "SAC seed 0, sac.alpha=0.2", "SAC seed 1, sac.alpha=0.2"]
    written = json.loads((test / "seeds.json").read_text())
    assert written["metrics"] is None and [g["members"] for g in written["settings"]] == [[0, 1], [2, 3]]
    for group, labels in zip(written["settings"], (list(columns)[1:3], list(columns)[3:]), strict=True):
        metric = "success rate (%)"
        assert group["metrics"][metric]["per_seed"] == [columns[label][metric] for label in labels]
    assert [m["setting"] for m in written["models"]] == [{"sac.alpha": a} for a in (0.01, 0.01, 0.2, 0.2)]
    csv_rows = read_rows(test / "seeds.csv")
    assert {row["setting"] for row in csv_rows} == {"sac.alpha=0.01", "sac.alpha=0.2"}
    assert controllers.resolve_model(str(out), "best", 3) == summary["validation"]["best"][3]["model"]
    with pytest.raises(ConfigError, match="averages the seeds of one setting"):
        controllers.load_ensemble_controller(EvalConfig(model=str(out), ensemble=True, env=config.env),
                                             make_env_params(config.env))


def test_evaluate__all_seeds_gives_per_seed_columns_and_bootstrap_intervals(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    out = tmp_path / "seeds"
    code = load_script("evaluate.py").main(["--model", config.out_dir, "--all-seeds", "--episodes", "3",
                                            "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert re.search(r"^metric\s+\|\s+PID \|\s+SAC seed 0 \|\s+SAC seed 1$", printed, re.M)
    assert re.search(r"^metric\s+\|\s+PID \|\s+SAC mean \|\s+95% low \|\s+95% high$", printed, re.M)
    columns = json.loads((out / "metrics.json").read_text())
    assert list(columns) == ["PID", "SAC seed 0", "SAC seed 1"]
    written = json.loads((out / "seeds.json").read_text())
    assert [m["model"] for m in written["models"]] == [controllers.resolve_model(config.out_dir, "best", i)
                                                       for i in (0, 1)]
    assert written["confidence"] == 0.95 and "episodes" not in written["metrics"]
    for name, row in written["metrics"].items():
        values = [columns[f"SAC seed {s}"][name] for s in (0, 1)]
        assert row["per_seed"] == values and row["PID"] == columns["PID"][name], name
        if None in values:
            continue
        assert row["mean"] == pytest.approx(np.mean(values)) and row["seeds"] == 2
        assert row["low"] == pytest.approx(min(values)) and row["high"] == pytest.approx(max(values))  # 2 seeds
    csv_rows = read_rows(out / "seeds.csv")
    assert [row["metric"] for row in csv_rows] == list(written["metrics"])
    success = next(row for row in csv_rows if row["metric"] == "success rate (%)")
    assert float(success["mean"]) == pytest.approx(written["metrics"]["success rate (%)"]["mean"])
    assert not (out / "sac_model.json").exists()


def test_evaluate__ensemble_flies_the_seeds_as_one_controller_sending_the_mean_of_their_commands(
        load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    out = tmp_path / "ensemble"
    code = load_script("evaluate.py").main(["--model", config.out_dir, "--all-seeds", "--ensemble", "--episodes",
                                            "3", "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    columns = json.loads((out / "metrics.json").read_text())
    assert list(columns) == ["PID", "SAC seed 0", "SAC seed 1", "SAC ensemble"]
    written = json.loads((out / "seeds.json").read_text())
    success = written["metrics"]["success rate (%)"]
    assert success["per_seed"] == [columns[f"SAC seed {s}"]["success rate (%)"] for s in (0, 1)]  # seeds alone
    ensemble = json.loads((out / "ensemble.json").read_text())
    assert [m["model"] for m in ensemble["members"]] == [m["model"] for m in written["models"]]
    assert {row["controller"] for row in read_rows(out / "episodes.csv")} == set(columns)
    # The first step of an episode sees the same observation under every controller (the same reset and noise
    # keys, no previous action yet): the ensemble's command there is the mean of the seeds' commands.
    evaluation = paired.evaluate(EvalConfig(model=config.out_dir, all_seeds=True, ensemble=True, episodes=3,
                                            chunk=3, env=config.env), progress=False)
    first = {label: record.command[:, 0] for label, record in evaluation.records.items()}
    assert not np.allclose(first["SAC seed 0"], first["SAC seed 1"], atol=1e-3)  # two different seeds
    np.testing.assert_allclose(first["SAC ensemble"], (first["SAC seed 0"] + first["SAC seed 1"]) / 2,
                               rtol=1e-5, atol=1e-3)
    alone = paired.evaluate(EvalConfig(model=config.out_dir, ensemble=True, episodes=3, chunk=3, env=config.env),
                            progress=False)
    assert list(alone.records) == ["PID", "SAC ensemble"] and alone.sources == []
    np.testing.assert_array_equal(alone.records["SAC ensemble"].command, evaluation.records["SAC ensemble"].command)
    with pytest.raises(ConfigError, match="ensemble needs --model"):
        EvalConfig(ensemble=True)


def test_evaluate__missing_model_is_one_line_exit_2(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    with pytest.raises(SystemExit) as exit_:
        load_script("evaluate.py").main(["--model", f"{config.out_dir}:7", "--out-dir", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "no model 7; available models" in err and "\n" not in err


def test_evaluate__a_model_of_another_vehicle_file_is_refused_unless_asked_and_never_with_other_thrusters(
        full_run, tmp_path):
    config, _ = full_run
    heavier = vehicles.load("rexrov2")  # the same vehicle 10 % heavier: as many thrusters, another file
    heavier["mass"]["value"] *= 1.1
    path = str(tmp_path / "heavier.json")
    write_json_atomic(path, heavier)
    model = f"{config.out_dir}:latest"
    for env, message in ((dataclasses.replace(config.env, vehicle=path), "was trained on the rexrov2.*--other-vehicle"),
                         (dataclasses.replace(config.env, vehicle="bluerov2_heavy"), "commands 6 thrusters.* has 8")):
        allowed = message.startswith("commands")
        with pytest.raises(ConfigError, match=message):
            controllers.load_sac_controller(EvalConfig(model=model, env=env, other_vehicle=allowed),
                                            make_env_params(env))
    env = dataclasses.replace(config.env, vehicle=path)
    sac, source = controllers.load_sac_controller(EvalConfig(model=model, env=env, other_vehicle=True),
                                                  make_env_params(env))
    record = episodes.evaluate_policy(make_env_params(env), sac.policy, sac.params, rollout.episode_keys(0, 2), 3)
    assert np.all(np.isfinite(record.command[record.valid])) and source["model"] == checkpoints.latest(config.out_dir)
