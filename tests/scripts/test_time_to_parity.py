"""Parity in validation rows (auvjax.evaluation.parity: parity, -25 %, and time_to_parity.py's --stop-at) and the
benchmarks' named configurations (auvjax.experiments.named_configs)."""

import dataclasses
import json

import pytest

from auvjax.config import TrainConfig
from auvjax.evaluation import parity
from auvjax.experiments import named_configs

PID = {"success": 100.0, "mean_sum_u": 1000.0}


def row(model, member, success, mean_sum_u):
    return {"model": model, "member": member, "success": success, "mean_sum_u": mean_sum_u}


def test_time_to_parity__the_first_row_at_the_pids_success_with_less_energy():
    rows = [row(300, 0, 100.0, 700.0), row(100, 0, 99.5, 500.0), row(200, 0, 100.0, 1000.0), row(250, 0, 100.0, 900.0)]
    assert parity.first_row(rows, PID, 1.0)["model"] == 250  # by model; 99.5 % and equal energy are not parity
    assert parity.first_row(rows, PID, 0.75)["model"] == 300
    assert parity.first_row(rows, PID, 0.5) is None


def failing(model, member, success, mean_sum_u, failures, episodes=2000):
    return {**row(model, member, success, mean_sum_u), "failures": failures, "episodes": episodes}


PID_FAILING = {**PID, "success": 99.95, "failures": 1, "episodes": 2000}


def test_time_to_parity__the_failure_bar_asks_for_no_more_failures_than_the_pid_and_done_for_two_in_a_row():
    rows = [failing(100, 0, 99.95, 700.0, 1), failing(200, 0, 99.9, 600.0, 2), failing(300, 0, 100.0, 740.0, 0),
            failing(400, 0, 99.95, 749.0, 1), failing(500, 0, 100.0, 760.0, 0)]
    assert parity.first_row(rows, PID_FAILING, 0.75, failure_bar=True)["model"] == 100  # 1 failure, as the PID's
    assert parity.first_row(rows, PID_FAILING, 0.75, failure_bar=True, patience=2)["model"] == 400  # 200 broke it
    assert parity.first_row(rows, PID_FAILING, 0.72, failure_bar=True, patience=2) is None  # 740 on: too costly
    # Parity without the bar takes the success rate alone: model 200's two failures pass there.
    assert parity.first_row(rows[1:], {**PID_FAILING, "success": 99.9}, 1.0)["model"] == 200
    assert parity.first_row(rows[1:], {**PID_FAILING, "success": 99.9}, 1.0, failure_bar=True)["model"] == 300


def test_time_to_parity__the_failure_bar_refuses_rows_without_counts_or_on_other_episodes():
    with pytest.raises(ValueError, match="failure counts"):
        parity.first_row([row(100, 0, 100.0, 1.0)], PID_FAILING, 0.75, failure_bar=True)
    with pytest.raises(ValueError, match="paired episodes: a row of 200 validation episodes against the PID's 2000"):
        parity.first_row([failing(100, 0, 100.0, 1.0, 0, episodes=200)], PID_FAILING, 0.75, failure_bar=True)


def test_time_to_parity__stop_at_ends_once_every_member_has_been_there_once(tmp_path):
    (tmp_path / "validation_pid.json").write_text(json.dumps({"row": PID}))
    stop = parity.stop_when_all_reach(1.0, str(tmp_path))
    assert not stop([row(1, 0, 100.0, 900.0), row(1, 1, 99.0, 900.0)])  # member 1 not yet
    assert not stop([row(2, 0, 98.0, 900.0), row(2, 1, 100.0, 1100.0)])  # member 0 was; member 1 too costly
    assert stop([row(3, 0, 97.0, 900.0), row(3, 1, 100.0, 950.0)])  # member 0 earlier, member 1 now
    never = parity.stop_when_all_reach(None, str(tmp_path))
    assert not never([row(1, 0, 100.0, 1.0)])
    (tmp_path / "validation_pid.json").write_text(json.dumps({"row": PID_FAILING}))
    bar = parity.stop_when_all_reach(0.75, str(tmp_path), failure_bar=True)
    assert not bar([failing(1, 0, 99.9, 500.0, 2)])  # cheap, but one failure more than the PID
    assert bar([failing(2, 0, 100.0, 500.0, 0)])


def test_time_to_parity__named_levers_are_the_earlier_defaults_with_one_change_and_a_preset_lays_over_base(
        tmp_path):
    before = named_configs.named_config("before")
    assert (before.num_envs, before.sac.learning_rate, before.sac.tau, before.sac.critic_layer_norm,
            before.stop_energy_ratio) == (128, 3e-4, 0.005, False, None)
    assert named_configs.named_config("default") == TrainConfig()
    layer_norm = named_configs.named_config("layer_norm")
    assert layer_norm == dataclasses.replace(before, sac=dataclasses.replace(before.sac, critic_layer_norm=True))
    preset = tmp_path / "envs256.yaml"
    preset.write_text("num_envs: 256\n")
    over_before = named_configs.named_config(str(preset), "before")
    assert over_before == dataclasses.replace(before, num_envs=256)
    assert named_configs.named_config(str(preset)) == dataclasses.replace(TrainConfig(), num_envs=256)


def test_cost_probes__each_is_the_default_with_the_one_change_its_name_says():
    from pathlib import Path

    probes = Path(__file__).resolve().parents[2] / "benchmarks" / "probes" / "cost"
    default = TrainConfig()
    sac = lambda **change: dataclasses.replace(default, sac=dataclasses.replace(default.sac, **change))
    expected = {"width64": sac(hidden_sizes=(64, 64)), "width128": sac(hidden_sizes=(128, 128)),
                "batch128": sac(batch_size=128), "batch256": sac(batch_size=256), "batch1024": sac(batch_size=1024),
                "updates2": dataclasses.replace(default, updates_per_iteration=2),
                "updates8": dataclasses.replace(default, updates_per_iteration=8),
                "lr3e-4": sac(learning_rate=3e-4), "lr3e-3": sac(learning_rate=3e-3)}
    found = {path.stem: named_configs.named_config(str(path)) for path in sorted(probes.glob("*.yaml"))}
    assert found == expected
