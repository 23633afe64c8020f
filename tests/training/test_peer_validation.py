"""auvjax.gym_validation (benchmarks/peer_sac.py's) validates a peer through the gym adapter on exactly the project's
validation episodes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import gym_validation as peer
from auvjax import metrics
from auvjax.config import TrainConfig
from auvjax.policies.pid import PID_POLICY, env_pid_params
from auvjax.task import env as env_lib
from auvjax.task import observations
from auvjax.training import validation

EPISODES = 16


def test_peer_validation__gym_episode_minus_one_minus_i_is_validation_episode_i():
    n = 5
    base = jax.random.key(0)
    gym_keys = jax.vmap(lambda e: jax.random.fold_in(base, e))(jnp.int32(-n) + jnp.arange(n, dtype=jnp.int32))
    np.testing.assert_array_equal(jax.random.key_data(gym_keys)[::-1],
                                  jax.random.key_data(validation.validation_keys(n, 0)))


def test_peer_validation__pid_through_the_gym_path_matches_the_projects_validation():
    """The same episodes and outcomes; lengths and sum ||u|| up to float32 rounding of two XLA programs.

    Exact equality is not possible: the project's validation is one scan-based program (`rollout`),
    the gym path one jitted `step_envs` per step, and XLA rounds the two differently in float32
    (as it does the project's own rollout jitted and op by op). Rounding of the dynamics grows
    over hundreds of steps (the median episode's sum ||u|| agrees to ~1e-7, a few to ~1e-3), so an
    episode can cross the success sphere a step or two earlier or later. On the 200 episodes of the
    default: 100 % both, mean sum ||u|| 158807.844 (project) and 158861.587 (gym path), 10 episodes'
    lengths differ, by 3 steps at most.
    """
    config = TrainConfig().env
    params = env_lib.make_env_params(config)
    keys = validation.validation_keys(EPISODES, 0)
    record = jax.jit(lambda k: validation.validation_record(params, PID_POLICY, env_pid_params(params), k))(keys)
    # validation.baseline_stats_row's reduction (episode_stats, stats_rows) of the same record
    expected = validation.stats_rows(jax.tree.map(lambda leaf: leaf[None], validation.episode_stats(record)))[0]
    outcomes = jax.device_get(metrics.episode_outcomes(record))
    sum_u = np.asarray(jnp.sum(jnp.where(record.valid, metrics.command_norm(record), 0.0), axis=-1))

    row, per_episode = peer.GymPathValidation(config, EPISODES).run(peer.PidActor(params))

    for name in metrics.OUTCOMES:  # the same outcome, episode by episode
        np.testing.assert_array_equal(per_episode[name], outcomes[name], err_msg=name)
        assert row[name] == expected[name], name
    assert expected["success"] > 50.0  # a meaningful check: the PID mostly arrives
    lengths = np.asarray(metrics.episode_length(record))
    assert np.max(np.abs(per_episode["steps"] - lengths)) <= 3
    assert np.mean(per_episode["steps"] == lengths) >= 0.75
    np.testing.assert_allclose(per_episode["sum_u"], sum_u, rtol=1e-2)  # a few steps' ||u|| at most
    assert np.median(np.abs(per_episode["sum_u"] / sum_u - 1.0)) < 1e-5  # float32 rounding
    assert row["mean_steps"] == pytest.approx(expected["mean_steps"], abs=1.0)
    assert row["mean_sum_u"] == pytest.approx(expected["mean_sum_u"], rel=1e-3)


def test_peer_validation__scaled_observation_divides_the_lengths_by_the_input_length_scale():
    config = TrainConfig()
    scale = peer.input_scale(config)
    parts = observations.entry_parts(config.env.observation, 6)
    assert scale.shape == (env_lib.make_env_params(config.env).obs_dim,) == (len(parts),)
    for part, factor in zip(parts, scale, strict=True):
        expected = 1.0 / config.sac.input_length_scale if part in observations.LENGTH_PARTS else 1.0
        assert factor == pytest.approx(expected), part
    assert any(part in observations.LENGTH_PARTS for part in parts)
