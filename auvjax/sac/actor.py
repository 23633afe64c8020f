"""The SAC actor network as a Policy: empty carry, action = tanh-squashed policy output x max command.

`policy_params` is a `SacActorParams` pytree (the policy network's parameters and batch-norm
statistics, the action scale and the deterministic flag), so a trained actor runs through the
same rollout as the PID. Deterministic (the default for evaluation) acts with tanh(mean); the
stochastic actor samples the squashed Gaussian with the step's policy key.
"""

from __future__ import annotations

import functools
from typing import Any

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
