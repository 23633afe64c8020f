"""Parity in validation rows (auvjax.evaluation.parity: parity, -25 %, and time_to_parity.py's --stop-at) and the
benchmarks' named configurations (auvjax.experiments.named_configs)."""

import dataclasses
import json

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


def test_time_to_parity__stop_at_ends_once_every_member_has_been_there_once(tmp_path):
    (tmp_path / "validation_pid.json").write_text(json.dumps({"row": PID}))
    stop = parity.stop_when_all_reach(1.0, str(tmp_path))
    assert not stop([row(1, 0, 100.0, 900.0), row(1, 1, 99.0, 900.0)])  # member 1 not yet
    assert not stop([row(2, 0, 98.0, 900.0), row(2, 1, 100.0, 1100.0)])  # member 0 was; member 1 too costly
    assert stop([row(3, 0, 97.0, 900.0), row(3, 1, 100.0, 950.0)])  # member 0 earlier, member 1 now
    never = parity.stop_when_all_reach(None, str(tmp_path))
    assert not never([row(1, 0, 100.0, 1.0)])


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
