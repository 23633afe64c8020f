"""train.py's config and command line: every field's role, flags without prefixes, a grid's members, --help."""

import dataclasses
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from tiny_run import REPO, TINY

from auvjax import cli
from auvjax.config import (
    FIELD_ROLES,
    ConfigError,
    EnvConfig,
    SacConfig,
    TrainConfig,
    from_dict,
    load_yaml,
    members,
    program_key,
    resumable_fields,
)
from auvjax.training import compile_cache, loop, run_files

pytestmark = pytest.mark.slow  # whole train.py runs (the session's `full_run` trains one: conftest.py)


def test_config__every_train_field_has_a_role_and_run_fields_share_the_compiled_program():
    roles = {f.name: f.metadata.get("role") for f in dataclasses.fields(TrainConfig)}
    assert all(role in FIELD_ROLES for role in roles.values()), roles
    assert resumable_fields() == ("total_episodes", "checkpoint_episodes", "max_minutes", "stop_energy_ratio",
                                  "stop_patience", "stop_on", "out_dir", "resume", "check_resources", "tensorboard")
    # Every field that is not of role "program" changed at once: the same compiled programs.
    run_only = dataclasses.replace(TINY, seed=7, num_seeds=3, grid=("sac.alpha=0.1,0.2,0.3", "sac.tau=0.01"),
                                   validation_episodes=9, validation_seed=5,
                                   total_episodes=99, checkpoint_episodes=(), max_minutes=1.5, stop_energy_ratio=0.5,
                                   stop_patience=3, stop_on="ensemble", out_dir="elsewhere",
                                   resume=True, check_resources=False, tensorboard=True)
    assert {name for name in roles if getattr(run_only, name) != getattr(TINY, name)} == {
        name for name, role in roles.items() if role != "program"}
    assert program_key(run_only) == program_key(TINY)
    assert loop.compiled_trainer(run_only) is loop.compiled_trainer(TINY)
    for changed in (dataclasses.replace(TINY, num_envs=3), dataclasses.replace(TINY, env=EnvConfig(max_steps=11))):
        assert program_key(changed) != program_key(TINY)


def test_cli__flags_without_prefixes_seeds_alias_and_presets():
    config = cli.parse_train_config(["--config", str(REPO / "configs" / "train_smoke.yaml"), "--seeds", "3",
                                          "--learning-rate", "0.001", "--observation", "no_euler", "--task", "hard"])
    assert config.num_seeds == 3 and config.sac.learning_rate == 0.001 and config.env.task == "hard"
    assert config.env.observation == "no_euler" and config.num_envs == 4  # the rest from the preset
    assert load_yaml(TrainConfig, str(REPO / "configs" / "train.yaml")) == TrainConfig()
    names = [f.name for cls in (TrainConfig, EnvConfig, SacConfig) for f in dataclasses.fields(cls)]
    assert len(names) == len(set(names))  # no clashes, so no prefixes are needed
    assert run_files.successes_per_block([1] * 150 + [0] * 50 + [1] * 99) == [100, 50]


def test_config__a_grid_gives_settings_times_seeds_members_setting_major():
    config = cli.parse_train_config(["--seeds", "2", "--seed", "5", "--grid", "sac.alpha=0.01,0.1",
                                          "env.energy_weight=0,0.001,0.003"])
    found = members(config)
    assert [(m.index, m.seed) for m in found] == [(i, 5 + i % 2) for i in range(12)]
    assert [m.setting for m in found[::2]] == [{"sac.alpha": a, "env.energy_weight": w}
                                               for a in (0.01, 0.1) for w in (0.0, 0.001, 0.003)]
    assert found[3].label == "seed 6, sac.alpha=0.01 env.energy_weight=0.001"
    assert found[3].config == dataclasses.replace(
        config, seed=6, num_seeds=1, grid=(), sac=dataclasses.replace(config.sac, alpha=0.01),
        env=dataclasses.replace(config.env, energy_weight=0.001))
    stacked = compile_cache.stacked_member_params(found)
    np.testing.assert_allclose(np.asarray(stacked.sac.alpha), [0.01] * 6 + [0.1] * 6)
    np.testing.assert_allclose(np.asarray(stacked.env["energy_weight"]), [0, 0, 0.001, 0.001, 0.003, 0.003] * 2)
    own = config.sac.learning_rate  # the config's own elsewhere
    np.testing.assert_allclose(np.asarray(stacked.sac.learning_rate), [own] * 12)
    # Without a grid the members are the seeds, as before.
    assert [(m.index, m.seed, m.setting, m.label) for m in members(TrainConfig(num_seeds=3, seed=2))] == [
        (i, 2 + i, {}, f"seed {2 + i}") for i in range(3)]
    # The retired per-seed lists: an old run's empty ones still load, given ones are a clear error.
    assert from_dict(TrainConfig, {"alpha_per_seed": [], "learning_rate_per_seed": []}) == TrainConfig()
    with pytest.raises(ConfigError, match="alpha_per_seed .* is no longer supported.*sac.alpha=V1,V2"):
        from_dict(TrainConfig, {"num_seeds": 2, "alpha_per_seed": [0.1, 0.2]}, where="config.json")


def test_cli__help_lists_the_options():
    completed = subprocess.run([sys.executable, str(REPO / "train.py"), "--help"], capture_output=True, text=True,
                               cwd=REPO, env={**os.environ, "COLUMNS": "200"}, timeout=120)
    assert completed.returncode == 0, completed.stderr
    for flag in ("--seeds", "--num-seeds", "--num-envs", "--total-episodes", "--out-dir", "--resume", "--config",
                 "--observation", "--task", "--learning-rate", "--checkpoint-episodes", "--batch-norm"):
        assert re.search(rf"{flag}(?![\w-])", completed.stdout), flag
    assert "Stop after this many completed episodes" in completed.stdout
