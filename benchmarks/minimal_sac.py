"""A minimal hand-written SAC v1 update in plain jax.numpy: the in-process baseline of sac_throughput.py.

No flax, no config, no diagnostics: weights are (W, b) tuples, and the three gradients are
taken separately, each loss drawing its own fresh policy action (the textbook reading of
Haarnoja et al., 2018, Algorithm 1). Same sizes and hyperparameters as auvjax's defaults
(2 x 256 leaky-ReLU hidden layers, Adam 3e-4, gamma 0.99, alpha 0.025, tau 0.005), so
`updates/s(auvjax) / updates/s(minimal)` measured in one process is the overhead, or gain, of
the library's update. Never imported by the library or the tests.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import optax

HIDDEN, INIT, SLOPE = 256, 3e-3, 0.01
LR, GAMMA, ALPHA, TAU = 3e-4, 0.99, 0.025, 0.005
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_LOG_SQRT_2PI, _LOG_2 = 0.5 * math.log(2 * math.pi), math.log(2.0)
_adam = optax.adam(LR)


def _mlp_init(key, sizes):
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
        key, kw, kb = jax.random.split(key, 3)
        layers.append((jax.random.uniform(kw, (fan_in, fan_out), minval=-INIT, maxval=INIT),
                       jax.random.uniform(kb, (fan_out,), minval=-INIT, maxval=INIT)))
    return layers


def _mlp(layers, x):
    for w, b in layers[:-1]:
        x = jax.nn.leaky_relu(x @ w + b, SLOPE)
    w, b = layers[-1]
    return x @ w + b


def init(key, obs_dim: int, action_dim: int) -> dict:
    """Policy, Q, V, target V (= V) and three Adam states."""
    k_pi, k_q, k_v = jax.random.split(key, 3)
    pi = _mlp_init(k_pi, [obs_dim, HIDDEN, HIDDEN, 2 * action_dim])
    q = _mlp_init(k_q, [obs_dim + action_dim, HIDDEN, HIDDEN, 1])
    v = _mlp_init(k_v, [obs_dim, HIDDEN, HIDDEN, 1])
    return {"pi": pi, "q": q, "v": v, "v_target": v,
            "opt_pi": _adam.init(pi), "opt_q": _adam.init(q), "opt_v": _adam.init(v)}


def _sample(pi, obs, key):
    mean, log_std = jnp.split(_mlp(pi, obs), 2, axis=-1)
    log_std = jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)
    x = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    log_prob = jnp.sum(-0.5 * ((x - mean) * jnp.exp(-log_std)) ** 2 - log_std - _LOG_SQRT_2PI, -1)
    log_prob -= jnp.sum(2.0 * (_LOG_2 - x - jax.nn.softplus(-2.0 * x)), -1)
    return jnp.tanh(x), log_prob


def _q(q, obs, action):
    return _mlp(q, jnp.concatenate([obs, action], -1))[:, 0]


def update(state: dict, batch, key) -> tuple[dict, jax.Array]:
    """One SAC v1 step on a Transition batch; returns the new state and J_Q."""
    key_v, key_pi = jax.random.split(key)

    def value_loss(v):
        action, log_pi = _sample(state["pi"], batch.obs, key_v)
        target = jax.lax.stop_gradient(_q(state["q"], batch.obs, action) - ALPHA * log_pi)
        return 0.5 * jnp.mean((_mlp(v, batch.obs)[:, 0] - target) ** 2)

    def q_loss(q):
        not_done = 1.0 - batch.terminated.astype(jnp.float32)
        target = batch.reward + GAMMA * not_done * _mlp(state["v_target"], batch.next_obs)[:, 0]
        return 0.5 * jnp.mean((_q(q, batch.obs, batch.action) - target) ** 2)

    def policy_loss(pi):
        action, log_pi = _sample(pi, batch.obs, key_pi)
        return jnp.mean(ALPHA * log_pi - _q(state["q"], batch.obs, action))

    def step(params, loss, opt_state):
        value, grads = jax.value_and_grad(loss)(params)
        updates, opt_state = _adam.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, value

    v, opt_v, _ = step(state["v"], value_loss, state["opt_v"])
    q, opt_q, j_q = step(state["q"], q_loss, state["opt_q"])
    pi, opt_pi, _ = step(state["pi"], policy_loss, state["opt_pi"])
    v_target = optax.incremental_update(v, state["v_target"], TAU)
    return {"pi": pi, "q": q, "v": v, "v_target": v_target, "opt_pi": opt_pi, "opt_q": opt_q, "opt_v": opt_v}, j_q
