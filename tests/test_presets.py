"""Every preset in configs/study/ (one per experiment of the study) loads onto TrainConfig and builds its trainer."""

from pathlib import Path

import pytest

from auvjax.config import TrainConfig, load_yaml
from auvjax.sac.trainer import make_trainer

STUDY = sorted((Path(__file__).resolve().parents[1] / "configs" / "study").glob("*.yaml"))


def test_presets__the_study_has_one_preset_per_experiment():
    names = {path.stem for path in STUDY}
    observations = {"full", "no_position", "no_euler", "no_angular_speed", "distance_only", "no_linear_speed",
                    "no_yaw_error", "no_prev_action", "pitch_instead_of_position"}
    assert {f"obs_{name}" for name in observations} <= names
    assert {"reward_v1", "reward_v2", "batch_norm", "lfd_pid_only", "lfd_bootstrap", "sac_v2", "sac_v3",
            "hard_task"} <= names


@pytest.mark.parametrize("path", STUDY, ids=[path.stem for path in STUDY])
def test_presets__each_loads_and_builds_its_trainer(path):
    first_line = path.read_text().splitlines()[0]
    assert first_line.startswith("# Study §"), "each preset opens with what the study asked with it"
    config = load_yaml(TrainConfig, str(path))
    trainer = make_trainer(config)
    assert config.out_dir == f"runs/study/{path.stem}"
    assert trainer.networks.obs_dim == trainer.env_params.obs_dim
    if path.stem.startswith("obs_"):
        assert config.env.observation == path.stem.removeprefix("obs_")
