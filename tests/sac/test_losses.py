"""SAC v1 losses against hand computations (independent numpy forward passes), and the update."""

import dataclasses
import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import SacConfig
from auvjax.sac import distributions, losses
from auvjax.sac.networks import init_params, init_variables, make_networks
from auvjax.sac.update import SacHyperparams, default_hyperparams, init_sac_state, make_update, sac_policy_action
from auvjax.types import Transition

OBS_DIM, ACTION_DIM, BATCH = 3, 2, 5
# A large init scale makes the network outputs matter next to the rewards in the checks; the
# larger learning rate lets a few dozen updates show progress on a fixed batch. The study's plain
# critics (the layer-normalised ones: tests/sac/test_layer_norm.py).
CONFIG = SacConfig(
    hidden_sizes=(8, 8), init_scale=0.5, learning_rate=3e-3, batch_size=4, buffer_size=16, alpha=0.2, gamma=0.9,
    critic_layer_norm=False,
)


def np_mlp(params, x, slope, batch_norm, running=None):
    """Independent float64 forward pass; batch norm, if on, in training mode (batch moments), or in
    inference mode with the `running` statistics ({layer: {"mean", "var"}}) when given."""

    def norm(h, name):
        if not batch_norm:
            return h
        if running is None:
            mean, var = h.mean(axis=0), h.var(axis=0)
        else:
            mean, var = (np.asarray(running[name][k], np.float64) for k in ("mean", "var"))
        p = {k: np.asarray(v, np.float64) for k, v in params[name].items()}
        return (h - mean) / np.sqrt(var + 1e-5) * p["scale"] + p["bias"]

    h = norm(np.asarray(x, np.float64), "input_norm")
    num_hidden = sum(name.startswith("hidden_") and "norm" not in name for name in params)
    for i in range(num_hidden):
        layer = params[f"hidden_{i}"]
        h = h @ np.asarray(layer["kernel"], np.float64) + np.asarray(layer["bias"], np.float64)
        h = norm(h, f"hidden_norm_{i}")
        h = np.where(h > 0, h, slope * h)
    out = params["output"]
    return h @ np.asarray(out["kernel"], np.float64) + np.asarray(out["bias"], np.float64)


def make_batch(key, terminated=None, truncated=None):
    key_obs, key_action, key_reward, key_next = jax.random.split(key, 4)
    return Transition(
        obs=jax.random.normal(key_obs, (BATCH, OBS_DIM)),
        action=jax.random.uniform(key_action, (BATCH, ACTION_DIM), minval=-1.0, maxval=1.0),
        reward=jax.random.uniform(key_reward, (BATCH,), minval=-2.0, maxval=2.0),
        next_obs=jax.random.normal(key_next, (BATCH, OBS_DIM)),
        terminated=jnp.zeros(BATCH, bool) if terminated is None else terminated,
        truncated=jnp.zeros(BATCH, bool) if truncated is None else truncated,
    )


@functools.cache
def build(batch_norm):
    """Tiny config, networks, params and stats; cached, as eager init compiles every op shape."""
    config = dataclasses.replace(CONFIG, batch_norm=batch_norm)
    networks = make_networks(config, OBS_DIM, ACTION_DIM)
    params, stats = init_variables(jax.random.key(0), networks)
    return config, networks, params, stats


@pytest.fixture(scope="module", params=[False, True], ids=["plain", "batch_norm"])
def setup(request):
    return build(request.param)


@pytest.fixture(scope="module")
def jitted_update(setup):
    """One compiled update per config, shared by the tests below; it must trace only once."""
    config, networks, *_ = setup
    chex.clear_trace_counter()
    update, hyperparams = make_update(config, networks), default_hyperparams(config)

    def update_with_the_config_hyperparams(state, batch, key):
        return update(state, batch, key, hyperparams)

    return jax.jit(chex.assert_max_traces(update_with_the_config_hyperparams, n=1))


def np_policy_sample(params, obs, key, config):
    out = np_mlp(params.policy, obs, config.leaky_relu_slope, config.batch_norm)
    mean, log_std = np.split(out, 2, axis=-1)
    action, log_pi = distributions.sample(
        jnp.float32(mean), jnp.float32(log_std), key, log_std_min=config.log_std_min, log_std_max=config.log_std_max
    )
    return np.asarray(action, np.float64), np.asarray(log_pi, np.float64)


def np_q(params, obs, action, config, running=None):
    return np_mlp(params.q, np.concatenate([obs, action], -1), config.leaky_relu_slope, config.batch_norm,
                  running)[:, 0]


def test_losses__policy_and_value_loss_match_hand_computation_on_one_shared_action(setup):
    config, networks, params, stats = setup
    batch, key = make_batch(jax.random.key(1)), jax.random.key(2)
    obs = np.asarray(batch.obs, np.float64)
    action, log_pi = np_policy_sample(params, obs, key, config)
    # Q, not trained by this loss, in inference mode (its running statistics); policy and V on the batch.
    soft_q = np_q(params, obs, action, config, stats.q) - config.alpha * log_pi
    value = np_mlp(params.value, obs, config.leaky_relu_slope, config.batch_norm)[:, 0]
    expected_value = 0.5 * np.mean((value - soft_q) ** 2)
    expected_policy = np.mean(-soft_q)
    total, aux = losses.policy_and_value_loss(
        params.policy, params.value, params.q, stats, batch.obs, key, networks, config.alpha
    )
    np.testing.assert_allclose(aux.value_loss, expected_value, rtol=1e-4)
    np.testing.assert_allclose(aux.policy_loss, expected_policy, rtol=1e-4)
    np.testing.assert_allclose(total, expected_value + expected_policy, rtol=1e-4)
    np.testing.assert_allclose(aux.mean_log_pi, log_pi.mean(), rtol=1e-4)
    if config.batch_norm:  # Q in training mode (batch moments of these policy actions) would read them otherwise
        assert not np.allclose(np_q(params, obs, action, config), np_q(params, obs, action, config, stats.q), rtol=1e-2)


def test_losses__q_loss_matches_hand_computation(setup):
    config, networks, params, stats = setup
    batch = make_batch(jax.random.key(3), terminated=jnp.array([True, False, False, True, False]))
    obs, next_obs = np.asarray(batch.obs, np.float64), np.asarray(batch.next_obs, np.float64)
    next_value = np_mlp(params.target_value, next_obs, config.leaky_relu_slope, config.batch_norm,
                        stats.target_value)[:, 0]  # the target V in inference mode
    done = np.array([1.0, 0.0, 0.0, 1.0, 0.0])
    target = np.asarray(batch.reward, np.float64) + config.gamma * (1 - done) * next_value
    q = np_q(params, obs, np.asarray(batch.action, np.float64), config)
    expected = 0.5 * np.mean((q - target) ** 2)
    loss, aux = losses.q_loss(params.q, params.target_value, stats, batch, networks, config.gamma)
    np.testing.assert_allclose(loss, expected, rtol=1e-4)
    np.testing.assert_allclose(aux.mean_q, q.mean(), rtol=1e-4, atol=1e-6)


def test_losses__terminated_stops_bootstrap_truncated_does_not(setup):
    config, networks, params, stats = setup
    key = jax.random.key(6)
    base = make_batch(key)
    all_true = jnp.ones(BATCH, bool)
    q, _ = networks.q_apply(params.q, stats.q, base.obs, base.action, True)

    def loss(**flags):
        return losses.q_loss(params.q, params.target_value, stats, make_batch(key, **flags), networks,
                             config.gamma)[0]

    np.testing.assert_allclose(loss(terminated=all_true), 0.5 * jnp.mean((q - base.reward) ** 2), rtol=1e-5)
    np.testing.assert_allclose(loss(truncated=all_true), loss(), rtol=1e-6)
    assert abs(float(loss(terminated=all_true)) - float(loss())) > 1e-4, "bootstrap term too small to tell"


@pytest.mark.slow
def test_losses__targets_carry_no_gradient():
    config, networks, params, stats = build(False)
    batch, key = make_batch(jax.random.key(7)), jax.random.key(8)

    def actor_value(part, policy, value, q):
        return getattr(losses.policy_and_value_loss(policy, value, q, stats, batch.obs, key, networks, config.alpha)[1],
                       part)

    def is_zero(grads):
        return all(float(jnp.max(jnp.abs(g))) == 0.0 for g in jax.tree.leaves(grads))

    # J_V's target is constant: no gradient to the policy or Q; J_pi reaches only the policy.
    v_to_policy, v_to_q = jax.grad(functools.partial(actor_value, "value_loss"), (0, 2))(
        params.policy, params.value, params.q)
    pi_to_policy, pi_to_value, pi_to_q = jax.grad(functools.partial(actor_value, "policy_loss"), (0, 1, 2))(
        params.policy, params.value, params.q)
    assert is_zero(v_to_policy) and is_zero(v_to_q) and is_zero(pi_to_value) and is_zero(pi_to_q)
    assert not is_zero(pi_to_policy)
    target_grads = jax.grad(lambda t: losses.q_loss(params.q, t, stats, batch, networks, config.gamma)[0])(
        params.target_value
    )
    assert is_zero(target_grads)


def test_losses__polyak_update_matches_formula():
    target = {"w": jnp.array([1.0, -2.0, 3.0]), "b": jnp.array(0.5)}
    online = {"w": jnp.array([0.0, 4.0, -1.0]), "b": jnp.array(-1.5)}
    tau = 0.005
    mixed = losses.polyak_update(target, online, tau)
    for name in target:
        np.testing.assert_allclose(mixed[name], tau * online[name] + (1 - tau) * target[name], rtol=1e-6)
    chex.assert_trees_all_equal(losses.polyak_update(target, online, 1.0), online)
    chex.assert_trees_all_equal(losses.polyak_update(target, online, 0.0), target)


def test_update__target_value_follows_new_value_by_polyak(setup, jitted_update):
    config, networks, *_ = setup
    state = init_sac_state(jax.random.key(10), config, networks)
    new_state, _ = jitted_update(state, make_batch(jax.random.key(11)), jax.random.key(12))
    expected = losses.polyak_update(state.params.target_value, new_state.params.value, config.tau)
    chex.assert_trees_all_close(new_state.params.target_value, expected, rtol=1e-6)
    assert not jax.tree.all(jax.tree.map(jnp.array_equal, new_state.params.value, state.params.value))


def test_update__repeated_steps_decrease_q_loss(setup, jitted_update):
    config, networks, *_ = setup
    state = init_sac_state(jax.random.key(13), config, networks)
    batch = make_batch(jax.random.key(14))
    first = None
    for key in jax.random.split(jax.random.key(15), 60):
        state, metrics = jitted_update(state, batch, key)
        first = metrics.q_loss if first is None else first
    assert float(metrics.q_loss) < 0.5 * float(first)


def test_update__jits_once_with_finite_metrics(setup, jitted_update):
    config, networks, *_ = setup
    state = init_sac_state(jax.random.key(16), config, networks)
    flags = dict(
        terminated=jnp.array([False, True, False, False, True]), truncated=jnp.array([False, False, True, False, False])
    )
    for i in range(2):  # new values of the same shapes must reuse the trace
        new_state, metrics = jitted_update(state, make_batch(jax.random.key(17 + i), **flags), jax.random.key(19 + i))
        chex.assert_tree_all_finite((new_state, metrics))
    chex.assert_trees_all_equal_shapes_and_dtypes(new_state, state)
    assert all(
        float(m) != 0.0
        for m in (metrics.q_loss, metrics.value_loss, metrics.policy_loss, metrics.mean_log_pi, metrics.mean_q)
    )
    if config.batch_norm:  # training-mode passes must have moved the running statistics
        for stats in (new_state.batch_stats.value, new_state.batch_stats.policy, new_state.batch_stats.q):
            assert not jnp.allclose(stats["input_norm"]["mean"], 0.0)
        # The target statistics trail the value net's by Polyak averaging, like its params.
        chex.assert_trees_all_close(
            new_state.batch_stats.target_value,
            losses.polyak_update(state.batch_stats.target_value, new_state.batch_stats.value, config.tau),
            rtol=1e-6,
        )


@pytest.mark.slow
def test_update__hyperparams_act_as_a_config_with_those_values_and_vmap_over_settings():
    config, networks, *_ = build(False)
    state = init_sac_state(jax.random.key(30), config, networks)
    batch, key = make_batch(jax.random.key(31)), jax.random.key(32)
    update = make_update(config, networks)
    # Each setting, vmapped: the same as that setting alone (alpha, the learning rate, tau and gamma all matter).
    settings = [(0.0, 1e-2, 0.005, 0.99), (1.0, 1e-4, 0.5, 0.5)]
    configs = [dataclasses.replace(config, alpha=a, learning_rate=lr, tau=tau, gamma=gamma)
               for a, lr, tau, gamma in settings]
    expected = [jax.jit(update)(state, batch, key, default_hyperparams(c)) for c in configs]
    sweep = jax.tree.map(lambda *leaves: jnp.stack(leaves), *(default_hyperparams(c) for c in configs))
    assert isinstance(sweep, SacHyperparams)
    swept = jax.jit(jax.vmap(update, in_axes=(None, None, None, 0)))(state, batch, key, sweep)
    for i, reference in enumerate(expected):
        chex.assert_trees_all_close(jax.tree.map(lambda x, i=i: x[i], swept), reference, rtol=1e-5, atol=1e-6)
    assert not np.isclose(float(expected[0][1].policy_loss), float(expected[1][1].policy_loss))
    assert not np.allclose(np.asarray(expected[0][0].params.q["output"]["kernel"]),
                           np.asarray(expected[1][0].params.q["output"]["kernel"]))
    # tau and gamma reach the update: the target V moves by tau x (V' - V_target), and J_Q uses gamma.
    for (_, _, tau, gamma), (new, metrics) in zip(settings, expected, strict=True):
        chex.assert_trees_all_close(new.params.target_value,
                                    losses.polyak_update(state.params.target_value, new.params.value, tau), rtol=1e-6)
        reference = losses.q_loss(state.params.q, state.params.target_value, state.batch_stats, batch, networks,
                                  gamma)[0]
        np.testing.assert_allclose(float(metrics.q_loss), float(reference), rtol=1e-5)


def test_init__default_config_is_uniform_one_mean_and_log_std_per_action_and_target_copies_value():
    config = SacConfig(hidden_sizes=(8, 8), batch_size=4, buffer_size=16)  # the default init scale, plain nets
    networks = make_networks(config, OBS_DIM, ACTION_DIM)
    state = init_sac_state(jax.random.key(9), config, networks)
    params = state.params
    chex.assert_trees_all_equal(params.target_value, params.value)
    leaves = jax.tree.leaves(params)
    assert all(leaf.dtype == jnp.float32 for leaf in leaves)
    assert max(float(jnp.max(jnp.abs(leaf))) for leaf in leaves) <= config.init_scale
    assert min(float(jnp.min(leaf)) for leaf in leaves) < -0.5 * config.init_scale  # symmetric, not [0, s)
    # (the layer-normalised critics' init: tests/sac/test_layer_norm.py)
    assert params.policy["output"]["kernel"].shape == (8, 2 * ACTION_DIM)  # mean and log-std per action
    assert params.q["hidden_0"]["kernel"].shape == (OBS_DIM + ACTION_DIM, 8)
    chex.assert_trees_all_equal(init_params(jax.random.key(9), networks), params)
    action = sac_policy_action(networks, params, state.batch_stats, jnp.zeros(OBS_DIM), jax.random.key(24), False)
    assert action.shape == (ACTION_DIM,) and action.dtype == jnp.float32


def test_sac_policy_action__deterministic_is_tanh_mean_and_sample_in_range(setup):
    config, networks, params, stats = setup
    obs = make_batch(jax.random.key(19)).obs
    (mean, _), _ = networks.policy_apply(params.policy, stats.policy, obs, False)
    greedy = sac_policy_action(networks, params, stats, obs, jax.random.key(20), True)
    np.testing.assert_allclose(greedy, np.tanh(np.asarray(mean)), rtol=1e-6)
    # A traced flag works too (jnp.where), so evaluation can switch without retracing.
    first = sac_policy_action(networks, params, stats, obs, jax.random.key(21), jnp.array(False))
    second = sac_policy_action(networks, params, stats, obs, jax.random.key(22), jnp.array(False))
    assert first.shape == (BATCH, ACTION_DIM) and jnp.all(jnp.abs(first) <= 1.0)
    assert not jnp.allclose(first, second)
    single = sac_policy_action(networks, params, stats, obs[0], jax.random.key(20), True)
    np.testing.assert_allclose(single, greedy[0], rtol=1e-5)
