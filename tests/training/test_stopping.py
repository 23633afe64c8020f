"""Stop when done: the rule over validations, and a training that ends at it, resumes past it only when asked."""

import dataclasses
import os

import pytest
from tiny_run import TINY

from auvjax.config import ConfigError, TrainConfig, from_dict, run_config_from_dict, to_dict, vehicle_pid_config
from auvjax.evaluation import controllers, selection
from auvjax.evaluation.selection import ENSEMBLE_VALIDATION_FILE, PID_VALIDATION_FILE, with_failure_columns
from auvjax.files import results
from auvjax.training import loop
from auvjax.training.stopping import StopRule
from auvjax.vehicles import load_vehicle

EPISODES = 2000
PID = {"success": 99.95, "mean_sum_u": 100.0, "episodes": EPISODES, "failures": 1, "collisions": 0,
       "divergences": 0, "timeouts": 1}


def _row(model, failures, sum_u, kind="collisions"):
    return {"model": model, "success": 100.0 * (EPISODES - failures) / EPISODES, "mean_sum_u": sum_u,
            "episodes": EPISODES, "failures": failures, "collisions": 0, "divergences": 0, "timeouts": 0,
            kind: failures}


def _rows(model, *members):
    return [_row(model, failures, sum_u) for failures, sum_u in members]


def test_a_member_is_done_after_patience_validations_in_a_row_and_the_rule_when_all_are():
    said = []
    rule = StopRule(energy_ratio=0.75, patience=2, pid_row=PID, labels=["seed 0", "seed 1"])
    assert not rule.update(_rows(100, (1, 75.0), (0, 60.0)), said.append)  # both meet it once
    assert not rule.update(_rows(200, (2, 70.0), (0, 74.0)), said.append)  # seed 0 fails more than the PID
    assert rule.done_at == [None, 200] and rule.streaks == [0, 2]
    assert not rule.update(_rows(300, (1, 76.0), (40, 500.0)), said.append)  # 76 > 0.75 x 100; seed 1 stays done
    assert not rule.update(_rows(400, (1, 74.0), (40, 500.0)), said.append)
    assert rule.update(_rows(500, (0, 50.0), (40, 500.0)), said.append)
    assert rule.done_at == [500, 200] and rule.summary()["all_done"]
    assert said[0].startswith("seed 1 is done at model 200") and "1 failures (timeout 1) of 2000" in said[0]
    assert said[-1].startswith("every member is done")


def test_a_model_that_fails_more_often_than_the_pid_is_refused_whatever_its_energy():
    rule = StopRule(energy_ratio=0.75, patience=1, pid_row=PID, labels=["seed 0"])
    for kind in ("collisions", "divergences", "timeouts"):  # 99.9 % success: one failure more than the PID's
        assert not rule.meets(_row(100, 2, 1.0, kind)), kind
    assert not rule.update([_row(100, 2, 1.0)], lambda line: None) and rule.done_at == [None]


def test_a_model_with_the_pid_s_failures_and_energy_below_ratio_times_the_pid_s_is_accepted():
    rule = StopRule(energy_ratio=0.75, patience=1, pid_row=PID, labels=["seed 0"])
    assert rule.meets(_row(100, 1, 74.9, "collisions"))  # another kind of failure, as many: the same count
    assert rule.meets(_row(100, 0, 75.0))
    assert not rule.meets(_row(100, 1, 75.1))
    with pytest.raises(ValueError, match="paired episodes"):
        rule.meets({**_row(100, 0, 1.0), "episodes": 200})


def test_an_older_pid_row_without_counts_gets_them_from_its_rates():
    old = {"success": 99.5, "collision": 0.5, "diverged": 0.0, "timeout": 0.0, "mean_sum_u": 100.0}
    row = with_failure_columns(old, 200)
    assert (row["episodes"], row["failures"], row["collisions"], row["timeouts"]) == (200, 1, 1, 0)
    assert with_failure_columns(row, 999) == row  # a row with counts keeps them


@pytest.mark.parametrize("ratio", [0.0, -1.0, float("inf"), float("nan")])
def test_a_stop_ratio_outside_zero_to_infinity_is_refused(ratio):
    with pytest.raises(ConfigError, match="stop_energy_ratio"):
        dataclasses.replace(TINY, stop_energy_ratio=ratio)


def test_the_default_stops_when_done_and_a_run_folder_older_than_the_rule_reads_as_trained_to_its_end():
    data = to_dict(TrainConfig())
    assert data["stop_energy_ratio"] == 0.75 and data["stop_patience"] == 2 and data["validation_episodes"] == 2000
    old = {key: value for key, value in data.items() if key != "stop_energy_ratio"}
    assert run_config_from_dict(old, "old config.json").stop_energy_ratio is None
    assert run_config_from_dict(data, "new config.json").stop_energy_ratio == 0.75
    assert from_dict(TrainConfig, old, "a preset").stop_energy_ratio == 0.75  # a preset reads today's default


@pytest.mark.slow
def test_a_training_ends_when_done_and_resumes_past_it_only_with_more_episodes(tmp_path):
    # A PID row every validation beats (the stop's plumbing under test, not the learner): done at the first one.
    easy = {"success": 0.0, "collision": 0.0, "diverged": 0.0, "timeout": 100.0, "mean_steps": 10.0,
            "mean_sum_u": 1e12}
    config = dataclasses.replace(TINY, out_dir=str(tmp_path / "run"), stop_energy_ratio=0.75, stop_patience=1)
    os.makedirs(config.out_dir)  # the run reads the PID's row from its file when it names today's PID
    results.write_json_atomic(os.path.join(config.out_dir, PID_VALIDATION_FILE),
                              {"pid": to_dict(vehicle_pid_config(load_vehicle(config.env.vehicle))), "row": easy})
    said = []
    first = loop.run_training(config, progress=False, log=said.append)
    assert first["stopped_when_done"] and first["finished"] and first["stop_rule"]["done_at"] == [6, 6]
    assert 6 <= min(first["episodes"]) < TINY.total_episodes and first["models"] == [6]
    assert any(line.startswith("every member is done") for line in said)
    again = loop.run_training(dataclasses.replace(config, resume=True), progress=False, log=said.append)
    assert again["episodes"] == first["episodes"] and again["grad_steps"] == first["grad_steps"]  # nothing trained
    assert again["stopped_when_done"] and any("nothing to train" in line for line in said)
    more = loop.run_training(dataclasses.replace(config, resume=True, total_episodes=40), progress=False,
                             log=said.append)
    assert min(more["episodes"]) >= 12 and more["stop_rule"]["done_at"] == [12, 12] and more["models"] == [6, 12]


def _easy_pid_run(tmp_path, **changes):
    """TINY in a fresh folder whose stored PID row every validation beats (the stop's plumbing, not the learner)."""
    easy = {"success": 0.0, "collision": 0.0, "diverged": 0.0, "timeout": 100.0, "mean_steps": 10.0,
            "mean_sum_u": 1e12}
    config = dataclasses.replace(TINY, out_dir=str(tmp_path / "run"), **{"stop_energy_ratio": 0.75, **changes})
    os.makedirs(config.out_dir)
    results.write_json_atomic(os.path.join(config.out_dir, PID_VALIDATION_FILE),
                              {"pid": to_dict(vehicle_pid_config(load_vehicle(config.env.vehicle))), "row": easy})
    return config


@pytest.mark.slow
def test_a_training_that_stops_on_the_ensemble_validates_it_ends_when_it_is_done_and_resumes_its_file(tmp_path):
    config = _easy_pid_run(tmp_path, stop_patience=2, stop_on="ensemble", tensorboard=True)
    said = []
    first = loop.run_training(config, progress=False, log=said.append)
    assert first["stopped_when_done"] and first["stop_rule"]["done_at"] == [12] and first["models"] == [6, 12]
    assert any(line.startswith("the ensemble is done at model 12") for line in said)
    assert any(line.startswith("the ensemble is done (models [12])") for line in said)
    ensemble = selection.read_rows(os.path.join(config.out_dir, ENSEMBLE_VALIDATION_FILE))
    members = selection.read_rows(os.path.join(config.out_dir, selection.VALIDATION_FILE))
    assert [(row["model"], row["member"], row["episodes"]) for row in ensemble] == [(6, -1, 4), (12, -1, 4)]
    assert [row["model"] for row in members] == [6, 6, 12, 12]  # the members are validated as before
    assert all(row["grad_steps"] == members[2 * i]["grad_steps"] for i, row in enumerate(ensemble))
    # Resumed with more episodes: the ensemble's file is cut back to the checkpoint and goes on.
    more = loop.run_training(dataclasses.replace(config, resume=True, total_episodes=30,
                                                 checkpoint_episodes=(6, 12, 18, 24)), progress=False,
                             log=said.append)
    assert more["stop_rule"]["done_at"] == [24] and more["models"] == [6, 12, 18, 24]
    again = selection.read_rows(os.path.join(config.out_dir, ENSEMBLE_VALIDATION_FILE))
    assert [row["model"] for row in again] == [6, 12, 18, 24] and again[:2] == ensemble
    # TensorBoard has the ensemble as a run of its own, each kept row once (the resume purged nothing kept).
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    events = EventAccumulator(os.path.join(config.out_dir, "tensorboard", "ensemble"))
    events.Reload()
    logged = events.Scalars("validation/success")
    assert [(e.step, e.value) for e in logged] == [(row["env_steps"], pytest.approx(row["success"])) for row in again]
    assert sorted(os.listdir(os.path.join(config.out_dir, "tensorboard"))) == ["ensemble", "seed_0", "seed_1"]
    # evaluate.py --ensemble of this run flies its best ensemble model, the same for every member.
    best = selection.best_model(again)["model"]
    assert controllers.ensemble_spec(config.out_dir) == f"{config.out_dir}:{best}"
    assert controllers.ensemble_spec(f"{config.out_dir}:6") == f"{config.out_dir}:6"


@pytest.mark.slow
def test_an_ensemble_of_one_seed_validates_as_that_seed(tmp_path):
    config = _easy_pid_run(tmp_path, num_seeds=1, stop_energy_ratio=None, stop_on="ensemble")
    loop.run_training(dataclasses.replace(config, total_episodes=12), progress=False, log=lambda line: None)
    ensemble = selection.read_rows(os.path.join(config.out_dir, ENSEMBLE_VALIDATION_FILE))
    members = selection.read_rows(os.path.join(config.out_dir, selection.VALIDATION_FILE))
    assert len(ensemble) == len(members) == 2
    for one, alone in zip(ensemble, members, strict=True):
        assert [one[k] for k in ("model", "episodes", "failures", "timeouts", "collisions", "mean_steps")] == [
            alone[k] for k in ("model", "episodes", "failures", "timeouts", "collisions", "mean_steps")]
        assert one["mean_sum_u"] == pytest.approx(alone["mean_sum_u"], rel=1e-5)


def test_stop_on_ensemble_is_refused_with_a_grid(tmp_path):
    config = dataclasses.replace(TINY, out_dir=str(tmp_path / "grid"), grid=("sac.alpha=0.1,0.2",),
                                 stop_on="ensemble")
    with pytest.raises(ConfigError, match="stop_on ensemble flies the seeds of one setting"):
        loop.run_training(config, progress=False, log=lambda line: None)
    assert not os.path.exists(config.out_dir)
