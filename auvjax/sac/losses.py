"""The SAC objectives and the Polyak average.

v1 (Haarnoja et al., 2018, section 4.2): J_V and J_pi share one fresh policy action per
replayed state (`policy_and_value_loss`), as the authors' implementation does; J_Q is `q_loss`.
v2 and v3 (Haarnoja et al., 2018b, "Soft Actor-Critic Algorithms and Applications", section 5):
twin soft Qs trained towards the minimum of the two target Qs at a fresh next action
(`twin_q_loss`), a policy against the minimum of the two Qs (`twin_policy_loss`), and for v3
the temperature loss of eq. 18 on log alpha (`temperature_loss`).

The paper scales rewards instead of weighting the entropy; here the temperature is explicit
(alpha = 1 / reward scale), so every log pi term carries a factor alpha.

Batch norm: the net a loss trains runs in training mode on its batch (batch moments; the loss
returns its updated running statistics); every other net in that loss (Q in the policy loss, the
target V or target Qs and the next-state policy in the Q targets) runs in inference mode, with its
running statistics, as the fixed function it currently is. In training mode Q would normalise its
input with the moments of the batch it is shown: on the policy's own actions that removes any
shift common to the batch, so J_pi has no gradient towards moving every action the same way
(more forward thrust, say), and Q is read on inputs scaled unlike the replayed ones it was fitted
on. With every net in training mode (earlier versions; docs/results/variants-before-trajectory.md) the variant
learned to 5.7 % success over 4 seeds.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from auvjax.sac import distributions
from auvjax.sac.networks import SacBatchStats, SacNetworks
from auvjax.types import Array, Key, Transition


@struct.dataclass
class QAux:
    """What `q_loss` returns beside its value."""

    batch_stats: Any  # new batch-norm statistics of Q ({} without batch norm)
    mean_q: Array  # () mean Q(s, a) over the replayed (s, a)


@struct.dataclass
class ActorValueAux:
    """What `policy_and_value_loss` returns beside its value: both losses and diagnostics."""

    value_loss: Array  # () J_V
    policy_loss: Array  # () J_pi
    policy_stats: Any  # new batch-norm statistics of the policy ({} without batch norm)
    value_stats: Any  # new batch-norm statistics of V
    mean_log_pi: Array  # () mean log pi of the fresh policy actions


@dataclasses.dataclass(frozen=True)
class PolicyObjective:
    """How J_pi's gradient is estimated (SacConfig.policy_gradient and its two penalties); static, not a pytree."""

    gradient: str = "reparameterised"  # or "likelihood_ratio"
    mean_penalty: float = 0.0  # x mean(mu^2)
    log_std_penalty: float = 0.0  # x mean(log sigma^2), clamped


REPARAMETERISED = PolicyObjective()  # the SAC paper's estimator, no penalties: the default


def policy_penalty(mean: Array, log_std: Array, networks: SacNetworks, objective: PolicyObjective) -> Array:
    """() lambda_mu mean(mu^2) + lambda_sigma mean(log sigma^2), over the batch and the action's entries.

    The published code's regularisers (`mainRexRov.py` `soft_q_update`: `mean_lambda` and
    `std_lambda`, 1e-3 each, on the pre-tanh mean and the clamped log std); zero by default.
    """
    clamped = distributions.clip_log_std(log_std, networks.log_std_min, networks.log_std_max)
    return objective.mean_penalty * jnp.mean(mean**2) + objective.log_std_penalty * jnp.mean(clamped**2)


def policy_and_value_loss(
    policy_params: Any,
    value_params: Any,
    q_params: Any,
    batch_stats: SacBatchStats,
    obs: Array,
    key: Key,
    networks: SacNetworks,
    alpha: Array | float,
    objective: PolicyObjective = REPARAMETERISED,
) -> tuple[Array, ActorValueAux]:
    """J_pi(theta) + J_V(psi) on one shared fresh action per state (eqs. 5 and 11-12).

    a = tanh(mu + sigma eps) ~ pi(.|s) is drawn once, reparameterised, as in the reference
    implementation of Haarnoja et al. (2018), and feeds both objectives:
      J_V(psi)   = E_s[1/2 (V(s) - stop_grad(Q(s, a) - alpha log pi(a|s)))^2],
      J_pi(theta) = E_s[alpha log pi(a|s) - Q(s, a)].
    J_V does not depend on theta (its target is held constant) and J_pi not on psi, so the
    gradient of the sum with respect to (theta, psi) is each net's own gradient. Q's params
    are an input only (wrapped in stop_gradient): Q is trained by `q_loss`.
    objective.gradient likelihood_ratio (the published code's `soft_q_update`): a is drawn without
    a gradient path and J_pi is replaced by its score-function surrogate
      E_s[log pi(a|s) stop_grad(alpha log pi(a|s) - Q(s, a) + V(s))],
    whose gradient is an unbiased estimate of J_pi's (V(s) a baseline: E[grad log pi] = 0).
    objective's penalties add `policy_penalty` to J_pi under either estimator.
    obs: (B, obs_dim); key draws eps; alpha: the temperature (may be traced, to vmap over it).
    Returns the summed loss and `ActorValueAux`.
    """
    (mean, log_std), policy_stats = networks.policy_apply(policy_params, batch_stats.policy, obs, True)
    draw = distributions.sample if objective.gradient == "reparameterised" else distributions.sample_without_path
    action, log_pi = draw(mean, log_std, key, log_std_min=networks.log_std_min, log_std_max=networks.log_std_max)
    q, _ = networks.q_apply(jax.lax.stop_gradient(q_params), batch_stats.q, obs, action, False)
    soft_q = q - alpha * log_pi
    value, value_stats = networks.value_apply(value_params, batch_stats.value, obs, True)
    v_loss = 0.5 * jnp.mean((value - jax.lax.stop_gradient(soft_q)) ** 2)
    if objective.gradient == "reparameterised":
        pi_loss = -jnp.mean(soft_q)
    else:
        pi_loss = jnp.mean(log_pi * jax.lax.stop_gradient(value - soft_q))
    pi_loss = pi_loss + policy_penalty(mean, log_std, networks, objective)
    aux = ActorValueAux(value_loss=v_loss, policy_loss=pi_loss, policy_stats=policy_stats,
                        value_stats=value_stats, mean_log_pi=jnp.mean(log_pi))
    return v_loss + pi_loss, aux


def q_loss(
    q_params: Any,
    target_value_params: Any,
    batch_stats: SacBatchStats,
    batch: Transition,
    networks: SacNetworks,
    gamma: Array | float,
) -> tuple[Array, QAux]:
    """J_Q(w) = E[1/2 (Q(s, a) - (r + gamma (1 - terminated) V_target(s')))^2] (eqs. 7-8).

    batch: Transition with leading axis B. Only `terminated` stops the bootstrap: a time-limit
    truncation still bootstraps from V_target(s'), since the state itself did not end.
    """
    next_value, _ = networks.value_apply(target_value_params, batch_stats.target_value, batch.next_obs, False)
    not_terminated = 1.0 - batch.terminated.astype(jnp.float32)
    target = jax.lax.stop_gradient(batch.reward + gamma * not_terminated * next_value)
    q, new_stats = networks.q_apply(q_params, batch_stats.q, batch.obs, batch.action, True)
    loss = 0.5 * jnp.mean((q - target) ** 2)
    return loss, QAux(batch_stats=new_stats, mean_q=jnp.mean(q))


@struct.dataclass
class PolicyAux:
    """What `twin_policy_loss` returns beside its value."""

    policy_stats: Any  # new batch-norm statistics of the policy ({} without batch norm)
    mean_log_pi: Array  # () mean log pi of the fresh policy actions


def twin_q_loss(
    q_params: Any,
    target_q_params: Any,
    policy_params: Any,
    batch_stats: SacBatchStats,
    batch: Transition,
    key: Key,
    networks: SacNetworks,
    gamma: float,
    alpha: Array | float,
) -> tuple[Array, QAux]:
    """J_Q = sum_i E[1/2 (Q_i(s, a) - y)^2] with one target for both (eqs. 5-6 of the 2018b paper),

    y = r + gamma (1 - terminated) (min_j Qbar_j(s', a') - alpha log pi(a'|s')); a' ~ pi(.|s') is
    drawn fresh (key); the target is held constant. Truncations bootstrap, as in v1.
    q_params, target_q_params: the twin nets stacked on a leading axis of 2. mean_q is Q_1's mean.
    """
    (mean, log_std), _ = networks.policy_apply(jax.lax.stop_gradient(policy_params), batch_stats.policy,
                                               batch.next_obs, False)
    next_action, next_log_pi = distributions.sample(
        mean, log_std, key, log_std_min=networks.log_std_min, log_std_max=networks.log_std_max
    )
    next_q, _ = networks.twin_q_apply(target_q_params, batch_stats.target_q, batch.next_obs, next_action, False)
    not_terminated = 1.0 - batch.terminated.astype(jnp.float32)
    soft_next = jnp.min(next_q, axis=0) - alpha * next_log_pi
    target = jax.lax.stop_gradient(batch.reward + gamma * not_terminated * soft_next)
    q, new_stats = networks.twin_q_apply(q_params, batch_stats.q, batch.obs, batch.action, True)
    loss = jnp.sum(0.5 * jnp.mean((q - target) ** 2, axis=-1))
    return loss, QAux(batch_stats=new_stats, mean_q=jnp.mean(q[0]))


def twin_policy_loss(
    policy_params: Any,
    q_params: Any,
    batch_stats: SacBatchStats,
    obs: Array,
    key: Key,
    networks: SacNetworks,
    alpha: Array | float,
) -> tuple[Array, PolicyAux]:
    """J_pi(theta) = E_s[alpha log pi(a|s) - min_i Q_i(s, a)], a = tanh(mu + sigma eps) reparameterised (eq. 7)."""
    (mean, log_std), policy_stats = networks.policy_apply(policy_params, batch_stats.policy, obs, True)
    action, log_pi = distributions.sample(
        mean, log_std, key, log_std_min=networks.log_std_min, log_std_max=networks.log_std_max
    )
    q, _ = networks.twin_q_apply(jax.lax.stop_gradient(q_params), batch_stats.q, obs, action, False)
    loss = jnp.mean(alpha * log_pi - jnp.min(q, axis=0))
    return loss, PolicyAux(policy_stats=policy_stats, mean_log_pi=jnp.mean(log_pi))


def temperature_loss(log_alpha: Array, mean_log_pi: Array, target_entropy: Array | float) -> Array:
    """J(alpha) = -log alpha (E[log pi] + target entropy) (eq. 18 on log alpha, as the authors' code).

    Its gradient -(E[log pi] + H_target) raises alpha while the policy's entropy -E[log pi] is
    below the target and lowers it above; it vanishes where the entropy equals the target.
    """
    return -log_alpha * jax.lax.stop_gradient(mean_log_pi + target_entropy)


def polyak_update(target: Any, online: Any, tau: Array | float) -> Any:
    """Target-network average tau * online + (1 - tau) * target, leaf by leaf (Algorithm 1)."""
    return optax.incremental_update(online, target, tau)
