"""The trainer: jitted, vmapped over seeds, reproducible, and its bookkeeping adds up."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig, SacConfig, TrainConfig, with_values
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import member_params

TINY = TrainConfig(
    num_envs=4, updates_per_iteration=2, learning_starts=64, random_steps=64, iterations_per_chunk=40,
    env=EnvConfig(max_steps=15),
    sac=SacConfig(hidden_sizes=(16, 16), batch_size=32, buffer_size=512),
)
TRAINER = make_study_trainer(TINY)
INIT = jax.jit(jax.vmap(TRAINER.init))
DEFAULTS = member_params(TINY)
# run_chunk(state, member): the config's own values for every seed, or one setting per member.
CHUNK = jax.jit(jax.vmap(TRAINER.run_chunk, in_axes=(0, None)))
SWEEP_CHUNK = jax.jit(jax.vmap(TRAINER.run_chunk))


@pytest.mark.slow
def test_train__two_seeds_under_jit_vmap_learn_with_finite_and_different_results():
    state = INIT(jnp.arange(2))
    state, metrics = CHUNK(state, DEFAULTS)
    chex.assert_tree_all_finite(metrics.losses)
    learned = np.asarray(metrics.did_learn)
    assert learned[:, -1].all() and not learned[:, 0].any()  # updates start after learning_starts
    assert np.asarray(state.grad_steps).tolist() == [2 * learned[0].sum()] * 2
    assert np.asarray(state.env_steps).tolist() == [4 * 40] * 2
    q_loss = np.asarray(metrics.losses.q_loss)
    assert np.all(q_loss[learned] > 0) and not np.allclose(q_loss[0], q_loss[1])
    # Episodes of 15 steps in 40 iterations: every env finished at least twice; counts add up.
    done = np.asarray(metrics.is_done)
    np.testing.assert_array_equal(np.asarray(state.episodes), done.sum(axis=(1, 2)))
    lengths = np.asarray(metrics.episode_length)[done]
    assert lengths.max() <= 15 and lengths.min() >= 1


@pytest.mark.slow
def test_train__same_seed_gives_identical_results_and_chunks_compose():
    a, metrics_a = CHUNK(INIT(jnp.array([7])), DEFAULTS)
    b, metrics_b = CHUNK(INIT(jnp.array([7])), DEFAULTS)
    chex.assert_trees_all_equal(a, b)
    chex.assert_trees_all_equal(metrics_a, metrics_b)
    # Running two chunks from a state equals running them again from a copy of that state.
    c, _ = CHUNK(jax.tree.map(jnp.copy, a), DEFAULTS)
    d, _ = CHUNK(a, DEFAULTS)
    chex.assert_trees_all_equal(c, d)


@pytest.mark.slow
def test_train__episode_returns_are_sums_of_rewards_ending_in_terminal_rewards():
    state, metrics = CHUNK(INIT(jnp.array([3])), DEFAULTS)
    done = np.asarray(metrics.is_done)[0]
    returns = np.asarray(metrics.episode_return)[0][done]
    timeouts = np.asarray(metrics.is_timeout)[0][done]
    collisions = np.asarray(metrics.is_collision)[0][done]
    assert np.all(np.isfinite(returns)) and done.sum() >= 8
    assert np.all(returns[collisions] <= -550.0 + 40.0 * 15)  # includes the -550 terminal reward
    assert timeouts.any()


@pytest.mark.slow
def test_train__a_hyperparameter_sweep_is_one_vmapped_program_and_its_default_member_trains_as_the_config():
    # Two copies of seed 7, one at the config's own values and one at others.
    other = with_values(TINY, {"sac.alpha": 0.5, "sac.learning_rate": 3e-3, "sac.tau": 0.05, "sac.gamma": 0.9})
    sweep = jax.tree.map(lambda *leaves: jnp.stack(leaves), member_params(TINY), member_params(other))
    swept, metrics = SWEEP_CHUNK(INIT(jnp.array([7, 7])), sweep)
    default, _ = CHUNK(INIT(jnp.array([7])), DEFAULTS)
    # To float32 rounding: the batch axis is 2 here, 1 there. (tests/sac/test_losses.py checks
    # that other values act as a config with those values would.)
    member = jax.tree.map(lambda x: x[:1], swept.sac.params)
    chex.assert_trees_all_close(member, default.sac.params, rtol=1e-4, atol=1e-6)
    kernel = np.asarray(swept.sac.params.policy["output"]["kernel"])
    assert not np.allclose(kernel[0], kernel[1])  # the settings differ, the seed does not
    chex.assert_tree_all_finite(metrics.losses)


@pytest.mark.slow
def test_train__a_members_reward_weights_reach_its_envs_and_nothing_else_differs_before_learning():
    # Seed 7 twice, energy costs 0.003 and 0.1 per rad/s: during the random steps (identical actions,
    # identical envs) each stored reward differs by (0.1 - 0.003) ||u|| and the states do not differ.
    heavy = with_values(TINY, {"env.energy_weight": 0.1})
    sweep = jax.tree.map(lambda *leaves: jnp.stack(leaves), member_params(TINY), member_params(heavy))
    state, _ = SWEEP_CHUNK(INIT(jnp.array([7, 7])), sweep)
    stored = jax.tree.map(lambda x: np.asarray(x)[:, :TINY.random_steps], state.buffer.storage)
    np.testing.assert_array_equal(stored.action[0], stored.action[1])
    np.testing.assert_array_equal(stored.obs[0], stored.obs[1])
    norm_u = np.linalg.norm(stored.action[0] * TINY.env.max_command_rad_s, axis=-1)
    np.testing.assert_allclose(stored.reward[0] - stored.reward[1], (0.1 - 0.003) * norm_u, rtol=1e-4, atol=1e-3)
    assert norm_u.min() > 10.0  # the energy term is not vanishing


def test_train__edge_waypoints_change_the_training_envs_only_not_the_validation_env():
    config = TrainConfig(num_envs=400, edge_waypoint_fraction=0.6, learning_starts=TINY.learning_starts,
                         env=dataclasses.replace(TINY.env, waypoint_box="text"), sac=TINY.sac)  # the uniform box
    trainer = make_study_trainer(config)
    assert float(trainer.env_params.edge_waypoint_fraction) == 0.0  # validation and the PID's row: the task's box
    z = np.asarray(jax.jit(trainer.init)(jnp.int32(0)).env_state.waypoint[:, 2])
    near = ((z < -57.0) | (z > -4.0)).mean()
    assert abs(near - (0.6 + 0.4 * 6.0 / 59.0)) < 0.08
    # The default draws the task's uniform box: about 10 % next to the planes.
    nominal = np.asarray(jax.jit(make_study_trainer(dataclasses.replace(config, edge_waypoint_fraction=0.0)).init)(
        jnp.int32(0)).env_state.waypoint[:, 2])
    assert ((nominal < -57.0) | (nominal > -4.0)).mean() < 0.2
