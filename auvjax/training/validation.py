"""Validation during training: held-out episodes and per-seed scores, as pure jitted programs.

Validation episodes come from their own key stream (`validation_keys`), disjoint by construction
from the test episodes of `evaluate.py`, so choosing a model never looks at the test set. The
frozen policy (mean action) of every seed of a run is rolled out on them through the one rollout
(`rollout.rollout_batch`) in one jitted program, vmapped over the seed axis of the parameters,
and reduced on the device to per-seed counts and means (`ValidationStats`); `stats_rows` turns
those into the rows of `validation.csv`. `make_ensemble_validate` validates the members as one
controller, the mean of their commands (train.stop_on ensemble: validation_ensemble.csv). Choosing
a model from those rows, and the intervals across seeds, are `auvjax.evaluation.selection`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax import metrics, rollout
from auvjax.evaluation.selection import failure_columns
from auvjax.policies.base import Policy
from auvjax.policies.baseline import vehicle_baseline
from auvjax.sac.actor import make_ensemble_policy, make_sac_actor_params, make_sac_policy
from auvjax.sac.networks import SacBatchStats, SacNetworks, SacParams
from auvjax.task.env import EnvParams
from auvjax.types import Array, Key

_UINT32_TOP = 2**32 - 1


def validation_keys(num_episodes: int, seed: int = 0) -> Key:
    """Keys of validation episodes 0..N-1: episode i is `fold_in(key(seed), 2**32 - 1 - i)`.

    Test episodes (`rollout.episode_keys`) are `fold_in(key(seed), i)` counting up from 0, these
    count down from the top of the uint32 range, so for the same seed the fold-in data never meet
    while tests plus validation use fewer than 2**32 episodes; threefry's fold-in is a bijection of
    its data for a fixed key, so distinct data give distinct keys. Across different seeds the base
    keys differ and a shared key would be a 64-bit collision. Episode i's key does not depend on N.
    """
    if not 1 <= num_episodes <= 2**31:
        raise ValueError(f"num_episodes must be in [1, 2**31], got {num_episodes}")
    base = jax.random.key(seed)
    data = jnp.uint32(_UINT32_TOP) - jnp.arange(num_episodes, dtype=jnp.uint32)
    return jax.vmap(lambda d: jax.random.fold_in(base, d))(data)


@struct.dataclass
class ValidationStats:
    """Reductions of one policy's validation episodes; each field (S,) when batched over seeds."""

    episodes: Array  # () int32 episodes validated
    success: Array  # () int32 episodes that reached the waypoint
    collision: Array  # () int32 episodes that hit the box's walls
    diverged: Array  # () int32 episodes ended by divergence or an invalid action
    timeout: Array  # () int32 episodes truncated at max_steps
    steps: Array  # () int32 valid steps summed over the episodes [steps]
    mean_sum_u: Array  # () float32 mean over episodes of sum_t ||u_t|| [rad/s]


def episode_stats(record: rollout.RolloutRecord) -> ValidationStats:
    """ValidationStats of a batch record [B, T, ...] with `metrics`' outcome, length and ||u|| definitions."""
    outcomes = metrics.episode_outcomes(record)
    count = lambda name: jnp.sum(outcomes[name], dtype=jnp.int32)
    sum_u = jnp.sum(jnp.where(record.valid, metrics.command_norm(record), 0.0), axis=-1)
    return ValidationStats(
        episodes=jnp.asarray(record.valid.shape[0], jnp.int32), success=count("success"),
        collision=count("collision"), diverged=count("diverged"), timeout=count("timeout"),
        steps=jnp.sum(metrics.episode_length(record), dtype=jnp.int32), mean_sum_u=jnp.mean(sum_u),
    )


def validation_record(env_params: EnvParams, policy: Policy, params: Any, keys: Key) -> rollout.RolloutRecord:
    """One policy's record [B, T, ...] of the validation episodes of `keys`, each up to the task's max_steps."""
    return rollout.rollout_batch(env_params, policy, params, keys, env_params.max_steps)


def mean_action_actor(env_params: EnvParams, params: SacParams, batch_stats: SacBatchStats) -> Any:
    """One member's SAC as the validation runs it: its mean action, scaled to the env's command range."""
    return make_sac_actor_params(params, batch_stats, env_params.max_command_rad_s, deterministic=True)


def validate_policy(env_params: EnvParams, policy: Policy, params_per_seed: Any, keys: Key) -> ValidationStats:
    """Per-seed ValidationStats (S,): `policy` with each seed's params (leading axis S) on the episodes of `keys`."""
    def one_seed(params: Any) -> ValidationStats:
        return episode_stats(validation_record(env_params, policy, params, keys))

    return jax.vmap(one_seed)(params_per_seed)


_validate_policy_jit = jax.jit(validate_policy, static_argnums=1)


def baseline_stats_row(env_params: EnvParams, keys: Key) -> dict[str, float]:
    """The reference row of the vehicle's baseline on the validation episodes of `keys`: its default PID
    (`vehicle_pid_config`), or a fin vehicle's autopilot (a vehicle without PID gains)."""
    policy, params = vehicle_baseline(env_params)
    per_seed = jax.tree.map(lambda leaf: leaf[None], params)  # one "seed": the same reduction as the SAC's
    return stats_rows(_validate_policy_jit(env_params, policy, per_seed, keys))[0]


def make_sac_validate(env_params: EnvParams, networks: SacNetworks,
                      keys: Key) -> Callable[[SacParams, SacBatchStats], ValidationStats]:
    """Pure `validate(params, batch_stats) -> ValidationStats (S,)` of seed-batched SAC params (mean action).

    Jit it (or lower and compile it ahead of time) once per run; env params and keys are constants of it.
    """
    policy = make_sac_policy(networks)

    def validate(params: SacParams, batch_stats: SacBatchStats) -> ValidationStats:
        actors = jax.vmap(lambda p, b: mean_action_actor(env_params, p, b))(params, batch_stats)
        return validate_policy(env_params, policy, actors, keys)

    return validate


def make_ensemble_validate(env_params: EnvParams, networks: SacNetworks,
                           keys: Key) -> Callable[[SacParams, SacBatchStats], ValidationStats]:
    """Pure `validate(params, batch_stats) -> ValidationStats (1,)`: the members of seed-batched SAC params as one
    controller (`make_ensemble_policy`: the mean of their mean-action commands) on the episodes of `keys`."""
    policy = make_ensemble_policy(networks)

    def validate(params: SacParams, batch_stats: SacBatchStats) -> ValidationStats:
        actors = jax.vmap(lambda p, b: mean_action_actor(env_params, p, b))(params, batch_stats)
        return validate_policy(env_params, policy, jax.tree.map(lambda leaf: leaf[None], actors), keys)

    return validate


def stats_rows(stats: ValidationStats) -> list[dict[str, float]]:
    """Host rows (one per seed) of batched stats: rates [%], mean_steps [steps], mean_sum_u [rad/s, 3 decimals],
    and the failure counts by kind with their rate's exact interval (`selection.failure_columns`)."""
    host = jax.device_get(stats)
    rows = []
    for s in range(np.shape(host.episodes)[0]):
        n = int(host.episodes[s])
        counts = {name: int(getattr(host, name)[s]) for name in metrics.OUTCOMES}
        rates = {name: 100.0 * count / n for name, count in counts.items()}
        rows.append({**rates, "mean_steps": int(host.steps[s]) / n,
                     # Rounded so the value read back from validation.csv is the one ranked in memory.
                     "mean_sum_u": round(float(host.mean_sum_u[s]), 3), **failure_columns(counts, n)})
    return rows
