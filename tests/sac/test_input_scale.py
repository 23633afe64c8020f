"""The networks' input scaling: the observation's lengths in units of sac.input_length_scale metres.

Scaling is the nets' own first step (the env, the replay buffer and the PID keep metres), it is
exactly a change of units (the scaled net on obs equals the plain net on the scaled obs), it is
tied to the model's own training config, and run folders written before it read as raw metres.
"""

import json
import os

import jax
import numpy as np
import pytest

from auvjax.config import ConfigError, SacConfig, TrainConfig, from_dict, run_config_from_dict, to_dict
from auvjax.files import checkpoints
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.sac.networks import init_params, make_networks
from auvjax.task import observations
from auvjax.task.observations import OBSERVATION_NAMES

CONFIG = SacConfig(hidden_sizes=(16, 16), init_scale=0.3, batch_size=4, buffer_size=16)


def test_input_scale__divides_exactly_the_metre_parts_of_every_variant():
    full = np.asarray(observations.input_scale("full", 10.0, 6))
    # full: position (0-2), euler, velocities, pitch and yaw errors, position error (14-16), previous action
    expected = np.ones(23)
    expected[0:3] = expected[14:17] = 0.1
    np.testing.assert_allclose(full, expected)
    distance_only = np.asarray(observations.input_scale("distance_only", 4.0, 6))
    np.testing.assert_allclose(distance_only, [1, 1, 1, 1, 0.25, 1, 1, 1, 1, 1, 1])  # velocity, yaw error, distance
    np.testing.assert_array_equal(observations.input_scale("pitch_instead_of_position", 10.0, 6), 1.0)  # no lengths
    for name in OBSERVATION_NAMES:
        assert len(observations.input_scale(name, 10.0, 6)) == observations.observation_size(name, 6)
        np.testing.assert_array_equal(observations.input_scale(name, 1.0, 6), 1.0)
    with pytest.raises(ValueError, match="unknown observation variant 'sonar'"):
        observations.input_scale("sonar", 10.0, 6)


def test_input_scale__the_scaled_nets_are_the_plain_nets_on_the_scaled_observation():
    scale = observations.input_scale("full", 10.0, 6)
    scaled, plain = make_networks(CONFIG, 23, 6, input_scale=scale), make_networks(CONFIG, 23, 6)
    params = init_params(jax.random.key(0), plain)
    obs = jax.random.normal(jax.random.key(1), (5, 23)) * 20.0
    action = jax.random.uniform(jax.random.key(2), (5, 6), minval=-1, maxval=1)
    obs_scaled = obs * np.asarray(scale, np.float32)
    pairs = [
        (scaled.policy_apply(params.policy, {}, obs, False)[0][0],
         plain.policy_apply(params.policy, {}, obs_scaled, False)[0][0]),
        (scaled.q_apply(params.q, {}, obs, action, False)[0],
         plain.q_apply(params.q, {}, obs_scaled, action, False)[0]),
        (scaled.value_apply(params.value, {}, obs, False)[0],
         plain.value_apply(params.value, {}, obs_scaled, False)[0]),
    ]
    for with_scale, on_scaled in pairs:
        np.testing.assert_allclose(np.asarray(with_scale), np.asarray(on_scaled), rtol=1e-6, atol=1e-6)
    unscaled_mean = plain.policy_apply(params.policy, {}, obs, False)[0][0]
    assert np.abs(np.asarray(pairs[0][0] - unscaled_mean)).max() > 1e-3  # it does change what the net sees
    with pytest.raises(ValueError, match="input_scale has 22 entries, the observation 23"):
        make_networks(CONFIG, 23, 6, input_scale=scale[:-1])


def test_input_scale__the_trainer_takes_the_config_s_scale_and_bad_scales_are_errors():
    sac = SacConfig(hidden_sizes=(8,), batch_size=4, buffer_size=16, input_length_scale=5.0)
    config = TrainConfig(num_envs=2, learning_starts=8, random_steps=8, sac=sac)
    default = observations.input_scale("full_sin_cos", 5.0, 6)  # the default variant
    assert make_study_trainer(config).networks.input_scale == default
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="sac.input_length_scale must be a finite number"):
            SacConfig(input_length_scale=bad)


def test_input_scale__a_run_folder_written_before_it_reads_as_raw_metres_a_preset_as_the_default(tmp_path):
    data = to_dict(TrainConfig())
    assert data["sac"]["input_length_scale"] == 10.0
    old = json.loads(json.dumps(data))
    del old["sac"]["input_length_scale"]
    assert run_config_from_dict(old, "old config.json").sac.input_length_scale == 1.0
    assert run_config_from_dict(data, "new config.json").sac.input_length_scale == 10.0
    assert from_dict(TrainConfig, old, "a preset").sac.input_length_scale == 10.0
    # through the loader evaluate.py and --resume use
    folder = checkpoints.model_dir(str(tmp_path), 100)
    os.makedirs(folder)
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump(old, f)
    assert checkpoints.load_config(str(tmp_path), 100).sac.input_length_scale == 1.0
