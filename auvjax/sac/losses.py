"""The three SAC v1 objectives and the Polyak average (Haarnoja et al., 2018, section 4.2).

The paper scales rewards instead of weighting the entropy; here the temperature is explicit
(alpha = 1 / reward scale), so every log pi term carries a factor alpha.

Batch norm: every forward pass inside a loss runs in training mode, so all nets normalise
with the statistics of the batch they see; running averages lag far behind early in training
and would make the targets inconsistent with the function being fitted. Each loss returns
the updated running statistics only for the net it trains.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from auvjax.config import SacConfig
from auvjax.sac import distributions
from auvjax.sac.networks import SacBatchStats, SacNetworks
from auvjax.types import Array, Key, Transition


@struct.dataclass
class LossAux:
    """What a loss returns beside its value: new running statistics and batch diagnostics."""

    batch_stats: Any  # batch-norm statistics of the trained net ({} without batch norm)
    mean_q: Array  # () mean Q over the batch as the loss saw it
    mean_log_pi: Array  # () mean log pi of the loss's policy actions (0 for q_loss)


def value_loss(
    value_params: Any,
    policy_params: Any,
    q_params: Any,
    batch_stats: SacBatchStats,
    obs: Array,
    key: Key,
    networks: SacNetworks,
    config: SacConfig,
) -> tuple[Array, LossAux]:
    """J_V(psi) = E_s[1/2 (V(s) - (Q(s, a) - alpha log pi(a|s)))^2], a ~ pi(.|s) fresh (eq. 5).

    obs: (B, obs_dim); key draws the fresh actions. The regression target is held constant
    (stop_gradient), so only psi receives gradients. Returns the scalar loss and `LossAux`.
    """
    (mean, log_std), _ = networks.policy_apply(policy_params, batch_stats.policy, obs, True)
    action, log_pi = distributions.sample(
        mean, log_std, key, log_std_min=networks.log_std_min, log_std_max=networks.log_std_max
    )
    q, _ = networks.q_apply(q_params, batch_stats.q, obs, action, True)
    target = jax.lax.stop_gradient(q - config.alpha * log_pi)
    value, new_stats = networks.value_apply(value_params, batch_stats.value, obs, True)
    loss = 0.5 * jnp.mean((value - target) ** 2)
    return loss, LossAux(batch_stats=new_stats, mean_q=jnp.mean(q), mean_log_pi=jnp.mean(log_pi))


def q_loss(
    q_params: Any,
    target_value_params: Any,
    batch_stats: SacBatchStats,
    batch: Transition,
    networks: SacNetworks,
    config: SacConfig,
) -> tuple[Array, LossAux]:
    """J_Q(w) = E[1/2 (Q(s, a) - (r + gamma (1 - terminated) V_target(s')))^2] (eqs. 7-8).

    batch: Transition with leading axis B. Only `terminated` stops the bootstrap: a time-limit
    truncation still bootstraps from V_target(s'), since the state itself did not end.
    """
    next_value, _ = networks.value_apply(target_value_params, batch_stats.target_value, batch.next_obs, True)
    not_terminated = 1.0 - batch.terminated.astype(jnp.float32)
    target = jax.lax.stop_gradient(batch.reward + config.gamma * not_terminated * next_value)
    q, new_stats = networks.q_apply(q_params, batch_stats.q, batch.obs, batch.action, True)
    loss = 0.5 * jnp.mean((q - target) ** 2)
    return loss, LossAux(batch_stats=new_stats, mean_q=jnp.mean(q), mean_log_pi=jnp.zeros(()))


def policy_loss(
    policy_params: Any,
    q_params: Any,
    batch_stats: SacBatchStats,
    obs: Array,
    key: Key,
    networks: SacNetworks,
    config: SacConfig,
) -> tuple[Array, LossAux]:
    """J_pi(theta) = E_s[alpha log pi(a|s) - Q(s, a)], a = tanh(mu + sigma eps) (eqs. 11-12).

    The action is reparameterised, so the gradient flows through Q into the policy; Q's
    params are an argument here only, never differentiated. key draws eps.
    """
    (mean, log_std), new_stats = networks.policy_apply(policy_params, batch_stats.policy, obs, True)
    action, log_pi = distributions.sample(
        mean, log_std, key, log_std_min=networks.log_std_min, log_std_max=networks.log_std_max
    )
    q, _ = networks.q_apply(q_params, batch_stats.q, obs, action, True)
    loss = jnp.mean(config.alpha * log_pi - q)
    return loss, LossAux(batch_stats=new_stats, mean_q=jnp.mean(q), mean_log_pi=jnp.mean(log_pi))


def polyak_update(target: Any, online: Any, tau: float) -> Any:
    """Target-network average tau * online + (1 - tau) * target, leaf by leaf (Algorithm 1)."""
    return optax.incremental_update(online, target, tau)
