"""Every preset in configs/study/ (one per experiment of the study) loads onto TrainConfig and builds its trainer."""

from pathlib import Path

import pytest

from auvjax.config import TrainConfig, load_yaml
from auvjax.evaluation.controllers import mission_spec
from auvjax.experiments import study
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.task.env import make_env_params

STUDY = sorted((Path(__file__).resolve().parents[2] / "configs" / "study").glob("*.yaml"))


def test_presets__the_study_has_one_preset_per_experiment():
    names = {path.stem for path in STUDY}
    observations = {"full", "no_position", "no_euler", "no_angular_speed", "distance_only", "no_linear_speed",
                    "no_yaw_error", "no_prev_action", "pitch_instead_of_position"}
    assert {f"obs_{name}" for name in observations} <= names
    assert {"reward_v1", "reward_v2", "batch_norm", "lfd_pid_only", "lfd_bootstrap", "sac_v2", "sac_v3",
            "hard_task", "hard_task_decomposed"} <= names


TRAINING = [path for path in STUDY if "train_from" not in path.read_text()]
TESTING = [path for path in STUDY if path not in TRAINING]


@pytest.mark.parametrize("path", TRAINING, ids=[path.stem for path in TRAINING])
def test_presets__each_loads_and_builds_its_trainer(path):
    first_line = path.read_text().splitlines()[0]
    assert first_line.startswith("# Study §"), "each preset opens with what the study asked with it"
    config = load_yaml(TrainConfig, str(path))
    trainer = make_study_trainer(config)
    assert config.out_dir == f"runs/study/{path.stem}"
    assert trainer.networks.obs_dim == trainer.env_params.obs_dim
    if path.stem.startswith("obs_"):
        assert config.env.observation == path.stem.removeprefix("obs_")


@pytest.mark.parametrize("path", TESTING, ids=[path.stem for path in TESTING])
def test_presets__a_preset_testing_another_s_training_shares_its_folder_and_builds_its_mission(path, tmp_path):
    assert path.read_text().startswith("# Study §6.5")
    (preset,) = study.find_presets([path.stem], str(path.parent))
    config = study.train_config(preset, 4, str(tmp_path))
    assert config.out_dir == str(tmp_path / preset.train_from / "train")  # trained once, for both presets
    assert config == study.train_config(study.find_presets([preset.train_from], str(path.parent))[0], 4,
                                        str(tmp_path))
    evaluation = study.eval_config(preset, config, 500, 0, str(tmp_path))
    assert evaluation.out_dir == str(tmp_path / path.stem / "test") and evaluation.model == config.out_dir
    spec = mission_spec(evaluation, make_env_params(evaluation.env))
    assert spec is not None and spec.kind == "decompose" and spec.leg_length == evaluation.leg_length


def test_presets__train_from_must_name_a_training_preset_and_bring_no_training_keys(tmp_path):
    (tmp_path / "base.yaml").write_text("# Study §0: base\nenv: {observation: full}\n")
    (tmp_path / "bad_name.yaml").write_text("# Study §0\ntrain_from: nowhere\n")
    (tmp_path / "extra_keys.yaml").write_text("# Study §0\ntrain_from: base\nnum_envs: 8\n")
    with pytest.raises(study.ConfigError, match="names no preset"):
        study.find_presets(["bad_name"], str(tmp_path))
    with pytest.raises(study.ConfigError, match="no training keys of its own, got num_envs"):
        study.find_presets(["extra_keys"], str(tmp_path))


def test_presets__study_py_lists_and_plans_them_in_aligned_columns(load_script, tmp_path, capsys):
    script = load_script("study.py")
    folder = str(STUDY[0].parent)
    assert script.main(["--all", "--list", "--presets-dir", folder]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [path.stem for path in STUDY]
    assert len({line.index("  Study §") for line in lines}) == 1  # every question starts in one column
    argv = ["--all", "--dry-run", "--presets-dir", folder, "--out-dir", str(tmp_path), "--total-episodes", "7"]
    assert script.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(STUDY) and all("x 7 episodes), evaluate run" in line for line in lines)
    assert len({line.index("train ") for line in lines}) == 1 and len({line.index("(4 seeds") for line in lines}) == 1
    assert not any(tmp_path.iterdir())  # a dry run writes nothing
