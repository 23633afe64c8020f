"""Shared pytrees and aliases."""

from __future__ import annotations

import jax
from flax import struct

Array = jax.Array
Key = jax.Array


@struct.dataclass
class Transition:
    """One environment transition as stored in the replay buffer (leading batch axes allowed)."""

    obs: Array  # (obs_dim,) observation before the step
    action: Array  # (n,) policy action, one per actuator, normalised to [-1, 1] (x max_command_rad_s at the env)
    reward: Array  # () reward of the step
    next_obs: Array  # (obs_dim,) observation after the step, before any auto-reset
    terminated: Array  # () bool: success, collision or divergence (no bootstrap)
    truncated: Array  # () bool: time limit (bootstrap through it)
