"""SAC v2 / v3 (twin Q, learned temperature) against hand computations, and their update and trainer."""

import dataclasses
import functools
import importlib.util
from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig, SacConfig, TrainConfig
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import member_params
from auvjax.sac import distributions, losses
from auvjax.sac.networks import init_variables, make_networks
from auvjax.sac.update import default_hyperparams, init_sac_state, make_update

# The v1 tests' tiny sizes and independent float64 forward pass.
_spec = importlib.util.spec_from_file_location("v1_losses", Path(__file__).with_name("test_losses.py"))
v1 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(v1)
OBS_DIM, ACTION_DIM, BATCH = v1.OBS_DIM, v1.ACTION_DIM, v1.BATCH


@functools.cache
def build(algorithm, batch_norm=False):
    config = dataclasses.replace(v1.CONFIG, algorithm=algorithm, batch_norm=batch_norm, target_entropy=-2.0)
    networks = make_networks(config, OBS_DIM, ACTION_DIM)
    params, stats = init_variables(jax.random.key(0), networks)
    return config, networks, params, stats


def np_twin_q(q_params, i, obs, action, config, running=None):
    one = jax.tree.map(lambda leaf: leaf[i], q_params)
    mine = None if running is None else jax.tree.map(lambda leaf: leaf[i], running)
    return v1.np_mlp(one, np.concatenate([obs, action], -1), config.leaky_relu_slope, config.batch_norm, mine)[:, 0]


def np_sample(policy_params, obs, key, config, running=None):
    out = v1.np_mlp(policy_params, obs, config.leaky_relu_slope, config.batch_norm, running)
    mean, log_std = np.split(out, 2, axis=-1)
    action, log_pi = distributions.sample(jnp.float32(mean), jnp.float32(log_std), key,
                                          log_std_min=config.log_std_min, log_std_max=config.log_std_max)
    return np.asarray(action, np.float64), np.asarray(log_pi, np.float64)


@pytest.mark.parametrize("batch_norm", [False, True], ids=["plain", "batch_norm"])
def test_twin__q_loss_uses_the_minimum_of_the_two_target_qs_at_a_fresh_next_action(batch_norm):
    config, networks, params, stats = build("v2", batch_norm)
    # Targets apart from the nets (a Polyak step towards other nets), so that the loss can tell them apart.
    target_q = losses.polyak_update(params.q, init_variables(jax.random.key(1), networks)[0].q, 0.5)
    batch = v1.make_batch(jax.random.key(3), terminated=jnp.array([True, False, False, True, False]))
    key = jax.random.key(4)
    obs, next_obs = np.asarray(batch.obs, np.float64), np.asarray(batch.next_obs, np.float64)
    # The next action and the target Qs, which this loss does not train: inference mode (running statistics).
    next_action, next_log_pi = np_sample(params.policy, next_obs, key, config, stats.policy)
    # Shift the second target's output so that the two cross on this batch: the minimum picks each.
    gap = np.median(np_twin_q(target_q, 0, next_obs, next_action, config, stats.target_q)
                    - np_twin_q(target_q, 1, next_obs, next_action, config, stats.target_q))
    target_q["output"]["bias"] = target_q["output"]["bias"].at[1].add(jnp.float32(gap))
    first, second = (np_twin_q(target_q, i, next_obs, next_action, config, stats.target_q) for i in range(2))
    assert np.any(first < second) and np.any(second < first)
    next_q = np.minimum(first, second)
    done = np.array([1.0, 0.0, 0.0, 1.0, 0.0])
    target = np.asarray(batch.reward, np.float64) + config.gamma * (1 - done) * (next_q - config.alpha * next_log_pi)
    action = np.asarray(batch.action, np.float64)
    q = [np_twin_q(params.q, i, obs, action, config) for i in range(2)]
    expected = sum(0.5 * np.mean((qi - target) ** 2) for qi in q)
    loss, aux = losses.twin_q_loss(params.q, target_q, params.policy, stats, batch, key, networks, config.gamma,
                                   config.alpha)
    np.testing.assert_allclose(loss, expected, rtol=1e-4)
    np.testing.assert_allclose(aux.mean_q, q[0].mean(), rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("batch_norm", [False, True], ids=["plain", "batch_norm"])
def test_twin__policy_loss_is_alpha_log_pi_minus_the_smaller_q(batch_norm):
    config, networks, params, stats = build("v2", batch_norm)
    batch, key = v1.make_batch(jax.random.key(5)), jax.random.key(6)
    obs = np.asarray(batch.obs, np.float64)
    action, log_pi = np_sample(params.policy, obs, key, config)  # the trained policy: training mode
    smaller = np.minimum(*(np_twin_q(params.q, i, obs, action, config, stats.q) for i in range(2)))  # Qs: inference
    loss, aux = losses.twin_policy_loss(params.policy, params.q, stats, batch.obs, key, networks, config.alpha)
    np.testing.assert_allclose(loss, np.mean(config.alpha * log_pi - smaller), rtol=1e-4)
    if batch_norm:  # the Qs in training mode (batch moments) would read these actions otherwise
        in_training_mode = np.minimum(*(np_twin_q(params.q, i, obs, action, config) for i in range(2)))
        assert not np.allclose(in_training_mode, smaller, rtol=1e-2)
    np.testing.assert_allclose(aux.mean_log_pi, log_pi.mean(), rtol=1e-4)
    # The Qs are an input only: no gradient reaches them from the policy loss.
    grads = jax.grad(lambda q: losses.twin_policy_loss(params.policy, q, stats, batch.obs, key, networks, 0.2)[0])(
        params.q)
    assert all(float(jnp.max(jnp.abs(g))) == 0.0 for g in jax.tree.leaves(grads))


def test_twin__temperature_gradient_sign_and_fixed_point():
    grad = jax.grad(losses.temperature_loss)
    target = -6.0
    # Entropy -E[log pi] = 3 nats, above the target -6: alpha must fall (gradient > 0 on log alpha);
    # entropy -8, below the target: alpha must rise.
    assert float(grad(jnp.float32(0.0), jnp.float32(-3.0), target)) > 0
    assert float(grad(jnp.float32(0.0), jnp.float32(8.0), target)) < 0
    assert float(grad(jnp.float32(-1.0), jnp.float32(6.0), target)) == 0.0  # E[log pi] = -H_target: fixed point
    np.testing.assert_allclose(float(grad(jnp.float32(0.5), jnp.float32(2.0), target)), 4.0)  # -(2 - 6)


def test_twin__v3_learns_log_alpha_in_the_right_direction_and_v2_keeps_alpha():
    results = {}
    for algorithm in ("v2", "v3"):
        config, networks, *_ = build(algorithm)
        state = init_sac_state(jax.random.key(10), config, networks)
        chex.clear_trace_counter()  # v2 and v3 share the update's code: count each one's traces
        update = jax.jit(chex.assert_max_traces(make_update(config, networks), n=1))
        hyperparams = default_hyperparams(config)
        batch = v1.make_batch(jax.random.key(11))
        first_log_pi = None
        for key in jax.random.split(jax.random.key(12), 40):
            state, metrics = update(state, batch, key, hyperparams)
            chex.assert_tree_all_finite((state, metrics))
            first_log_pi = float(metrics.mean_log_pi) if first_log_pi is None else first_log_pi
        results[algorithm] = (state, first_log_pi, metrics)
    v2_state, _, v2_metrics = results["v2"]
    assert v2_state.params.log_alpha == {} and v2_state.alpha_opt_state == ()
    assert float(v2_metrics.value_loss) == 0.0 and v2_state.params.value == {}
    v3_state, log_pi, _ = results["v3"]
    config = build("v3")[0]
    # log alpha starts at log(0.2) and descends its gradient -(E[log pi] + H_target): here the entropy
    # -E[log pi] (about 1.6 nats) is above the target (-2), so alpha falls.
    moved = float(v3_state.params.log_alpha) - np.log(config.alpha)
    assert -log_pi > config.target_entropy and moved < -1e-3
    # Both target Qs trail their nets by Polyak averaging.
    assert not jax.tree.all(jax.tree.map(jnp.array_equal, v3_state.params.target_q, v3_state.params.q))


@pytest.mark.slow
def test_twin__v3_trains_inside_the_jitted_trainer():  # v3 runs every line of v2's update, and the temperature's
    for algorithm in ("v3",):
        config = TrainConfig(num_envs=4, updates_per_iteration=2, learning_starts=64, random_steps=64,
                             iterations_per_chunk=40, env=EnvConfig(max_steps=15),
                             sac=SacConfig(algorithm=algorithm, hidden_sizes=(16, 16), batch_size=32, buffer_size=512))
        trainer = make_study_trainer(config)
        state = jax.jit(jax.vmap(trainer.init))(jnp.arange(2))
        state, metrics = jax.jit(jax.vmap(trainer.run_chunk, in_axes=(0, None)))(state, member_params(config))
        chex.assert_tree_all_finite((state.sac, metrics.losses))
        learned = np.asarray(metrics.did_learn)
        assert learned[:, -1].all() and np.all(np.asarray(metrics.losses.q_loss)[learned] > 0)
        assert state.sac.params.q["output"]["kernel"].shape[:2] == (2, 2)  # 2 seeds x twin Qs
        if algorithm == "v3":
            assert state.sac.params.log_alpha.shape == (2,)
