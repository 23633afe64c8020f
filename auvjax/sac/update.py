"""One SAC gradient step: v1's value, Q and policy networks, or v2/v3's twin Qs, policy (and temperature).

v1: as in the reference implementation of Haarnoja et al. (2018), the three gradients are all
taken at the same (pre-step) parameters, and V and the policy share one fresh action per
state; the target value net then follows the new V by Polyak averaging (Algorithm 1).
v2 / v3 (Haarnoja et al. 2018b, Algorithm 1): the twin Qs, the policy and (v3) log alpha are
stepped from the same pre-step parameters too, then both target Qs follow by Polyak averaging.
v3's temperature exp(log alpha) starts at `alpha` and is learned with the same Adam settings;
v1 and v2 use `hyperparams.alpha` throughout. v2/v3 have no value network: their `value_loss`
metric is 0.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from auvjax.config import SacConfig
from auvjax.sac import distributions
from auvjax.sac.losses import (
    PolicyObjective,
    policy_and_value_loss,
    polyak_update,
    q_loss,
    temperature_loss,
    twin_policy_loss,
    twin_q_loss,
)
from auvjax.sac.networks import SacBatchStats, SacNetworks, SacParams, init_variables
from auvjax.types import Array, Key, Transition


@struct.dataclass
class SacState:
    """Everything one SAC v1 update reads and writes."""

    params: SacParams
    policy_opt_state: optax.OptState  # Adam moments of the policy
    q_opt_state: optax.OptState  # Adam moments of Q
    value_opt_state: optax.OptState  # Adam moments of V (the target net is not optimised); v2, v3: ()
    batch_stats: SacBatchStats  # batch-norm running statistics; empty dicts when disabled
    alpha_opt_state: optax.OptState = ()  # v3: Adam moments of log alpha; v1, v2: () (no leaves)
    policy_average: Any = None  # SacConfig.actor_average > 0: a Polyak average of the policy's params; else None


@struct.dataclass
class SacMetrics:
    """Diagnostics of one update, each a scalar taken before the step."""

    q_loss: Array  # J_Q
    value_loss: Array  # J_V
    policy_loss: Array  # J_pi
    mean_log_pi: Array  # mean log pi(a|s) of the reparameterised policy actions [nats]
    mean_q: Array  # mean Q(s, a) over the replayed (s, a)


@struct.dataclass
class SacHyperparams:
    """The hyperparameters an update takes as arrays, so that one program can vmap over them."""

    alpha: Array  # () entropy temperature (v3: unused, it learns log alpha)
    learning_rate: Array  # () Adam step size of every network (and of v3's log alpha)
    tau: Array  # () Polyak rate of the target networks
    gamma: Array  # () discount
    target_entropy: Array  # () v3: the entropy the temperature steers to [nats]


def default_hyperparams(config: SacConfig) -> SacHyperparams:
    """The config's alpha, learning rate, tau, gamma and target entropy as float32 scalars."""
    value = lambda x: jnp.asarray(x, jnp.float32)
    return SacHyperparams(alpha=value(config.alpha), learning_rate=value(config.learning_rate),
                          tau=value(config.tau), gamma=value(config.gamma), target_entropy=value(config.target_entropy))


def acting_params(state: SacState) -> SacParams:
    """The params a trained SAC acts with (validation, saved models, evaluation): the policy's average if kept."""
    return state.params if state.policy_average is None else dataclasses.replace(state.params,
                                                                                 policy=state.policy_average)


def _average_policy(config: SacConfig, state: SacState, policy: Any) -> Any:
    """The policy's running average after an update that gave `policy` (None unless config.actor_average > 0)."""
    return None if state.policy_average is None else polyak_update(state.policy_average, policy, config.actor_average)


def make_optimizer(learning_rate: Array | float) -> optax.GradientTransformation:
    """Adam with this learning rate (may be traced); each network gets its own state.

    The learning rate is not part of Adam's state, so every learning rate gives the same state layout.
    """
    return optax.adam(learning_rate)


def init_sac_state(key: Key, config: SacConfig, networks: SacNetworks) -> SacState:
    """Fresh parameters of `networks` (targets = their nets), zeroed optimiser states; v3: log alpha =
    log(config.alpha)."""
    params, batch_stats = init_variables(key, networks)
    optimizer = make_optimizer(config.learning_rate)
    average = jax.tree.map(jnp.copy, params.policy) if config.actor_average > 0 else None
    if config.algorithm != "v1":
        alpha_opt_state: optax.OptState = ()
        if config.algorithm == "v3":
            params = dataclasses.replace(params, log_alpha=jnp.log(jnp.asarray(config.alpha, jnp.float32)))
            alpha_opt_state = optimizer.init(params.log_alpha)
        return SacState(params=params, policy_opt_state=optimizer.init(params.policy),
                        q_opt_state=optimizer.init(params.q), value_opt_state=(), batch_stats=batch_stats,
                        alpha_opt_state=alpha_opt_state, policy_average=average)
    return SacState(
        params=params,
        policy_opt_state=optimizer.init(params.policy),
        q_opt_state=optimizer.init(params.q),
        value_opt_state=optimizer.init(params.value),
        batch_stats=batch_stats,
        policy_average=average,
    )


def _gradient_step(learning_rate: Array) -> Callable[[Any, Any, optax.OptState], tuple[Any, optax.OptState]]:
    """`(params, grads, opt_state) -> (params, opt_state)`: one Adam step at this (maybe traced) learning rate."""
    optimizer = make_optimizer(learning_rate)

    def apply_gradient(params: Any, grads: Any, opt_state: optax.OptState) -> tuple[Any, optax.OptState]:
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    return apply_gradient


def make_update(
    config: SacConfig, networks: SacNetworks
) -> Callable[[SacState, Transition, Key, SacHyperparams], tuple[SacState, SacMetrics]]:
    """Return the pure `update(state, batch, key, hyperparams) -> (state, metrics)`; batch has leading axis B.

    hyperparams: a `SacHyperparams` (alpha, learning rate, tau, gamma, target entropy;
    `default_hyperparams(config)` for the config's); its leaves may be traced, so `vmap` over it
    trains several settings in one program. The config gives the rest (algorithm, sizes); its own
    values of the hyperparameters' fields are not read here.
    """
    if config.algorithm != "v1":
        return _make_twin_update(config, networks)
    objective = PolicyObjective(gradient=config.policy_gradient, mean_penalty=config.policy_mean_penalty,
                                log_std_penalty=config.policy_log_std_penalty)
    actor_value_grad = jax.value_and_grad(functools.partial(policy_and_value_loss, objective=objective),
                                          argnums=(0, 1), has_aux=True)
    q_grad = jax.value_and_grad(q_loss, has_aux=True)

    def update(state: SacState, batch: Transition, key: Key,
               hyperparams: SacHyperparams) -> tuple[SacState, SacMetrics]:
        apply_gradient = _gradient_step(hyperparams.learning_rate)
        params, stats = state.params, state.batch_stats
        (_, pv_aux), (pi_grads, v_grads) = actor_value_grad(
            params.policy, params.value, params.q, stats, batch.obs, key, networks, hyperparams.alpha
        )
        (q_value_loss, q_aux), q_grads = q_grad(params.q, params.target_value, stats, batch, networks,
                                         hyperparams.gamma)

        value, value_opt_state = apply_gradient(params.value, v_grads, state.value_opt_state)
        q, q_opt_state = apply_gradient(params.q, q_grads, state.q_opt_state)
        policy, policy_opt_state = apply_gradient(params.policy, pi_grads, state.policy_opt_state)
        new_params = SacParams(
            policy=policy,
            q=q,
            value=value,
            target_value=polyak_update(params.target_value, value, hyperparams.tau),
        )
        new_stats = SacBatchStats(
            policy=pv_aux.policy_stats,
            q=q_aux.batch_stats,
            value=pv_aux.value_stats,
            target_value=polyak_update(stats.target_value, pv_aux.value_stats, hyperparams.tau),
        )
        new_state = SacState(
            params=new_params,
            policy_opt_state=policy_opt_state,
            q_opt_state=q_opt_state,
            value_opt_state=value_opt_state,
            batch_stats=new_stats,
            policy_average=_average_policy(config, state, policy),
        )
        metrics = SacMetrics(
            q_loss=q_value_loss,
            value_loss=pv_aux.value_loss,
            policy_loss=pv_aux.policy_loss,
            mean_log_pi=pv_aux.mean_log_pi,
            mean_q=q_aux.mean_q,
        )
        return new_state, metrics

    return update


def _make_twin_update(
    config: SacConfig, networks: SacNetworks
) -> Callable[[SacState, Transition, Key, SacHyperparams], tuple[SacState, SacMetrics]]:
    """`make_update` of v2 and v3 (module docstring)."""
    q_grad = jax.value_and_grad(twin_q_loss, has_aux=True)
    policy_grad = jax.value_and_grad(twin_policy_loss, has_aux=True)
    alpha_grad = jax.grad(temperature_loss)
    learns_alpha = config.algorithm == "v3"

    def update(state: SacState, batch: Transition, key: Key,
               hyperparams: SacHyperparams) -> tuple[SacState, SacMetrics]:
        apply_gradient = _gradient_step(hyperparams.learning_rate)
        params, stats = state.params, state.batch_stats
        alpha = jnp.exp(params.log_alpha) if learns_alpha else hyperparams.alpha
        key_next, key_policy = jax.random.split(key)
        (q_value_loss, q_aux), q_grads = q_grad(params.q, params.target_q, params.policy, stats, batch, key_next,
                                                networks, hyperparams.gamma, alpha)
        (pi_loss, pi_aux), pi_grads = policy_grad(params.policy, params.q, stats, batch.obs, key_policy, networks,
                                                  alpha)
        q, q_opt_state = apply_gradient(params.q, q_grads, state.q_opt_state)
        policy, policy_opt_state = apply_gradient(params.policy, pi_grads, state.policy_opt_state)
        log_alpha, alpha_opt_state = params.log_alpha, state.alpha_opt_state
        if learns_alpha:
            grads = alpha_grad(params.log_alpha, pi_aux.mean_log_pi, hyperparams.target_entropy)
            log_alpha, alpha_opt_state = apply_gradient(params.log_alpha, grads, state.alpha_opt_state)
        new_params = dataclasses.replace(params, policy=policy, q=q, log_alpha=log_alpha,
                                         target_q=polyak_update(params.target_q, q, hyperparams.tau))
        new_stats = dataclasses.replace(stats, policy=pi_aux.policy_stats, q=q_aux.batch_stats,
                                        target_q=polyak_update(stats.target_q, q_aux.batch_stats, hyperparams.tau))
        new_state = dataclasses.replace(state, params=new_params, policy_opt_state=policy_opt_state,
                                        q_opt_state=q_opt_state, batch_stats=new_stats, alpha_opt_state=alpha_opt_state,
                                        policy_average=_average_policy(config, state, policy))
        metrics = SacMetrics(q_loss=q_value_loss, value_loss=jnp.zeros((), jnp.float32), policy_loss=pi_loss,
                             mean_log_pi=pi_aux.mean_log_pi, mean_q=q_aux.mean_q)
        return new_state, metrics

    return update


def sac_policy_action(
    networks: SacNetworks,
    params: SacParams,
    batch_stats: SacBatchStats,
    obs: Array,
    key: Key,
    deterministic: bool | Array,
) -> Array:
    """Normalised action in [-1, 1], (..., action_dim), for obs (..., obs_dim).

    deterministic: tanh(mean) (evaluation); otherwise a sample of the squashed Gaussian
    (exploration). Batch norm, if any, uses the running averages. May be a traced bool.
    """
    (mean, log_std), _ = networks.policy_apply(params.policy, batch_stats.policy, obs, False)
    sampled, _ = distributions.sample(
        mean, log_std, key, log_std_min=networks.log_std_min, log_std_max=networks.log_std_max
    )
    return jnp.where(deterministic, distributions.mode(mean), sampled)
