"""configs/thesis_code/: each preset is its configs/thesis twin with the published code's options and nothing else;
configs/thesis_ablation/: the §6.3.2.1 twin with one option (or all) switched."""

import dataclasses
from pathlib import Path

import pytest

from auvjax.config import TrainConfig
from auvjax.experiments import study
from auvjax.experiments.presets import preset_train_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
THESIS = sorted((CONFIGS / "thesis").glob("*.yaml"))
CODE_ENV = dict(success_end="second_arrival", reward_distance="observed", xy_collisions=False,
                prev_action="delayed_applied")
CODE_SAC = dict(alpha=1.0, policy_gradient="likelihood_ratio", policy_mean_penalty=1e-3, policy_log_std_penalty=1e-3)
CODE_RATE = dict(num_envs=1, updates_per_iteration=1, learning_starts=2000, random_steps=0, iterations_per_chunk=1000,
                 stored_action="applied")


def _with_code(config: TrainConfig) -> TrainConfig:
    """`config` with the published code's options at its update rate (docs/task.md §5)."""
    env = dataclasses.replace(config.env, **CODE_ENV)
    sac = dataclasses.replace(config.sac, **CODE_SAC)
    return dataclasses.replace(config, env=env, sac=sac, **CODE_RATE,
                               out_dir=config.out_dir.replace("runs/thesis/", "runs/thesis_code/"))


def test_thesis_code__one_preset_per_thesis_experiment():
    assert [p.name for p in sorted((CONFIGS / "thesis_code").glob("*.yaml"))] == [p.name for p in THESIS]


@pytest.mark.parametrize("path", THESIS, ids=lambda p: p.stem)
def test_thesis_code__differs_from_the_thesis_preset_only_in_the_published_codes_options(path):
    text = preset_train_config(path)
    code = preset_train_config(CONFIGS / "thesis_code" / path.name)
    assert code == _with_code(text)
    (text_preset,) = study.find_presets([str(path)], str(path.parent))
    (code_preset,) = study.find_presets([str(CONFIGS / "thesis_code" / path.name)], str(path.parent))
    assert code_preset.test_models == text_preset.test_models and code_preset.thesis == text_preset.thesis
    assert dict(code_preset.evaluate) == {**dict(text_preset.evaluate), "stochastic": True}


ABLATION = {  # preset: (env changes, sac changes, tested with sampled actions)
    "text": ({}, {}, False),
    "alpha_1": ({}, {"alpha": 1.0}, False),
    "likelihood_ratio": ({}, {k: v for k, v in CODE_SAC.items() if k != "alpha"}, False),
    "second_arrival": ({"success_end": "second_arrival"}, {}, False),
    "observed_distance": ({"reward_distance": "observed"}, {}, False),
    "code_batched": ({"success_end": "second_arrival", "reward_distance": "observed"}, CODE_SAC, True),
}


@pytest.mark.parametrize("name", sorted(ABLATION))
def test_thesis_ablation__each_preset_switches_its_options_on_the_thesis_preset_and_no_other(name):
    env_changes, sac_changes, sampled = ABLATION[name]
    base = preset_train_config(CONFIGS / "thesis" / "s6_3_2_1_full.yaml")
    config = preset_train_config(CONFIGS / "thesis_ablation" / f"{name}.yaml")
    schedule = dict(total_episodes=config.total_episodes, checkpoint_episodes=config.checkpoint_episodes,
                    out_dir=f"runs/thesis_ablation/{name}")
    expected = dataclasses.replace(base, env=dataclasses.replace(base.env, **env_changes),
                                   sac=dataclasses.replace(base.sac, **sac_changes), **schedule)
    assert config == expected and config.checkpoint_episodes[-1] == config.total_episodes in (600, 1300)
    (preset,) = study.find_presets([name], str(CONFIGS / "thesis_ablation"))
    assert dict(preset.evaluate).get("stochastic", False) == sampled


def test_thesis_ablation__sampled_test_tests_the_text_training_with_sampled_actions():
    (preset,) = study.find_presets(["sampled_test"], str(CONFIGS / "thesis_ablation"))
    assert preset.train_from == "text" and dict(preset.evaluate) == {"stochastic": True}
