"""The SAC actor network as a Policy: empty carry, action = tanh-squashed policy output x max command.

`policy_params` is a `SacActorParams` pytree (the policy network's parameters and batch-norm
statistics, the action scale and the deterministic flag), so a trained actor runs through the
same rollout as the PID. Deterministic (the default for evaluation) acts with tanh(mean); the
stochastic actor samples the squashed Gaussian with the step's policy key.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from auvjax.policies.base import Policy
from auvjax.sac.networks import SacBatchStats, SacNetworks, SacParams
from auvjax.sac.update import sac_policy_action
from auvjax.task.env import scale_action
from auvjax.task.observations import Observation
from auvjax.types import Array, Key


@struct.dataclass
class SacActorParams:
    """What the SAC actor needs at run time."""

    policy: Any  # flax params of pi_theta
    batch_stats: Any  # its batch-norm running statistics ({} without batch norm)
    max_command_rad_s: Array  # () action scale [rad/s]
    deterministic: Array  # () bool: tanh(mean) instead of a sample


def make_sac_actor_params(params: SacParams, batch_stats: SacBatchStats, max_command_rad_s: float | Array,
                          deterministic: bool = True) -> SacActorParams:
    """SacActorParams from a trained SAC state's params and batch statistics (unbatched, one seed)."""
    return SacActorParams(policy=params.policy, batch_stats=batch_stats.policy,
                          max_command_rad_s=jnp.asarray(max_command_rad_s, jnp.float32),
                          deterministic=jnp.asarray(deterministic))


def _init_carry(params: SacActorParams, obs: Observation) -> Array:
    return jnp.zeros((0,), jnp.float32)


def _act(networks: SacNetworks, params: SacActorParams, carry: Array, obs: Observation,
         key: Key) -> tuple[Array, Array]:
    sac_params = SacParams(policy=params.policy, q=None, value=None, target_value=None)
    stats = SacBatchStats(policy=params.batch_stats, q=None, value=None, target_value=None)
    action = sac_policy_action(networks, sac_params, stats, obs.vector, key, params.deterministic)
    return scale_action(action, params.max_command_rad_s), carry


@functools.lru_cache(maxsize=8)
def make_sac_policy(networks: SacNetworks) -> Policy:
    """The Policy of an actor network; cached so one network shape gives one (hashable) Policy and one compile."""
    return Policy(init_carry=_init_carry, act=functools.partial(_act, networks), reads_sensors=False)


def stack_actor_params(members: list[SacActorParams]) -> SacActorParams:
    """The actors of several members of one run (the same network shapes) stacked on a leading member axis."""
    if not members:
        raise ValueError("an ensemble needs at least one actor")
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *members)


def _act_ensemble(networks: SacNetworks, params: SacActorParams, carry: Array, obs: Observation,
                  key: Key) -> tuple[Array, Array]:
    keys = jax.random.split(key, params.max_command_rad_s.shape[0])
    commands = jax.vmap(lambda p, k: _act(networks, p, carry, obs, k)[0])(params, keys)
    return jnp.mean(commands, axis=0), carry


@functools.lru_cache(maxsize=8)
def make_ensemble_policy(networks: SacNetworks) -> Policy:
    """The Policy of an ensemble of actors (`stack_actor_params`): the mean of the members' commands on the same
    observation (each member's tanh(mean) when deterministic, else its own sample)."""
    return Policy(init_carry=_init_carry, act=functools.partial(_act_ensemble, networks), reads_sensors=False)
