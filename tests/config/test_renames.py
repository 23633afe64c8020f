"""Names users type that were renamed still work, with a note naming the new one; clashes are errors."""

import os
from pathlib import Path

import pytest

from auvjax.cli import parse_config
from auvjax.config import (
    ConfigError,
    EvalConfig,
    TrainConfig,
    from_dict,
    load_yaml,
    preset_path,
    renamed_flags,
    run_config_from_dict,
)
from auvjax.config.loading import RENAMED_PRESETS

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("old", sorted(RENAMED_PRESETS))
def test_renamed_preset__its_old_path_reads_the_new_file(old, monkeypatch):
    monkeypatch.chdir(REPO)
    assert not os.path.exists(old) and os.path.exists(RENAMED_PRESETS[old])
    with pytest.warns(FutureWarning, match=f"{old} is now {RENAMED_PRESETS[old]}"):
        assert preset_path(old) == RENAMED_PRESETS[old]
    with pytest.warns(FutureWarning):
        assert load_yaml(TrainConfig, str(REPO / old)) == load_yaml(TrainConfig, str(REPO / RENAMED_PRESETS[old]))


def test_renamed_preset__a_path_that_exists_or_was_never_renamed_is_left_alone(tmp_path):
    existing = tmp_path / "configs" / "study_sac_v1.yaml"  # a user's own file of the old name wins
    existing.parent.mkdir()
    existing.write_text("num_envs: 3\n")
    assert preset_path(str(existing)) == str(existing)
    assert load_yaml(TrainConfig, str(existing)).num_envs == 3
    assert preset_path(str(tmp_path / "nosuch.yaml")) == str(tmp_path / "nosuch.yaml")


def test_thesis_protocol__is_the_study_s_protocol():
    config = load_yaml(TrainConfig, str(REPO / "configs" / "thesis_protocol.yaml"))
    assert (config.num_envs, config.updates_per_iteration, config.total_episodes) == (1, 1, 5000)
    assert (config.env.reward, config.sac.batch_size) == ("v2", 256)


def test_member__the_old_flag_and_key_read_as_member():
    with pytest.warns(FutureWarning, match="--model-seed is now --member"):
        assert renamed_flags(["--model-seed", "2", "--model-seed=3", "--seed", "1"]) == [
            "--member", "2", "--member=3", "--seed", "1"]
    with pytest.warns(FutureWarning):
        assert parse_config(EvalConfig, ["--model-seed", "2"]).member == 2
    assert parse_config(EvalConfig, ["--member", "4"]).member == 4
    with pytest.warns(FutureWarning, match="model_seed is now member"):
        assert from_dict(EvalConfig, {"model_seed": 1}).member == 1
    with pytest.raises(ConfigError, match="model_seed and member are the same setting"):
        from_dict(EvalConfig, {"model_seed": 1, "member": 2})


def test_published_box__the_old_task_reads_as_the_simple_task_on_the_code_box():
    with pytest.warns(FutureWarning, match="task published_box is now task simple, waypoint_box code"):
        config = from_dict(TrainConfig, {"env": {"task": "published_box"}})
    assert (config.env.task, config.env.waypoint_box) == ("simple", "code")
    with pytest.raises(ConfigError, match="contradicts"):
        from_dict(TrainConfig, {"env": {"task": "published_box", "waypoint_box": "text"}})


def test_waypoint_box__an_old_run_folder_keeps_the_box_it_was_trained_on():
    # a config.json from before the code box was the default: the thesis text's box, as it trained on
    assert run_config_from_dict({"env": {"task": "hard"}}, "old run").env.waypoint_box == "text"
    with pytest.warns(FutureWarning):  # its published_box runs trained on the code box
        old = run_config_from_dict({"env": {"task": "published_box"}}, "old run")
    assert (old.env.task, old.env.waypoint_box) == ("simple", "code")
    assert run_config_from_dict({"env": {"waypoint_box": "code"}}, "new run").env.waypoint_box == "code"
    assert from_dict(TrainConfig, {}).env.waypoint_box == "code"  # a preset or a new run: today's default
