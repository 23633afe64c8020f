"""Fixed-capacity circular replay buffer as pure functions over a pytree state (flashbax style).

Storage is preallocated with a leading capacity axis for every leaf of the example item, so
the buffer works for `Transition` or any other pytree, under `jit` and `vmap` (for example
one buffer per seed). Sampling is uniform with replacement over the items written so far.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from auvjax.types import Array, Key, Transition


@struct.dataclass
class BufferState:
    """Replay storage and its write position."""

    storage: Any  # pytree like the example item, each leaf (capacity, ...)
    write_index: Array  # () int32 slot the next item goes to, in [0, capacity)
    size: Array  # () int32 number of valid items, min(items added, capacity)
    # Stored rather than derived from the storage shape, which gains seed axes under vmap.
    is_full: Array  # () bool: every slot holds an item; new items now overwrite the oldest


@dataclasses.dataclass(frozen=True)
class ReplayBuffer:
    """The buffer's pure functions; capacity and batch size are closed over (not a pytree)."""

    capacity: int
    batch_size: int
    min_size: int
    init: Callable[[Any], BufferState]
    add: Callable[[BufferState, Any], BufferState]
    sample: Callable[[BufferState, Key], Any]
    can_sample: Callable[[BufferState], Array]


def _check_positive_int(name: str, value: Any) -> None:
    # bool is an int subclass and a float like 5e6 from YAML would silently truncate.
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an int, got {value!r} of type {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be >= 1, got {value}")


def emptied(state: BufferState, when: Array) -> BufferState:
    """The buffer with no valid items where `when` (() bool) holds, else unchanged; the storage is kept
    (unreachable: sampling and writing restart from slot 0)."""
    return dataclasses.replace(state, write_index=jnp.where(when, 0, state.write_index),
                               size=jnp.where(when, 0, state.size), is_full=state.is_full & ~when)


def make_replay_buffer(capacity: int, batch_size: int, min_size: int | None = None) -> ReplayBuffer:
    """Build a buffer of `capacity` items that samples `batch_size` at a time.

    min_size: items needed before `can_sample` is true; None means batch_size. Must satisfy
    batch_size <= min_size <= capacity.
    """
    _check_positive_int("capacity", capacity)
    _check_positive_int("batch_size", batch_size)
    if batch_size > capacity:
        raise ValueError(f"batch_size ({batch_size}) must be <= capacity ({capacity})")
    min_size = batch_size if min_size is None else min_size
    _check_positive_int("min_size", min_size)
    if not batch_size <= min_size <= capacity:
        raise ValueError(f"min_size ({min_size}) must be in [batch_size, capacity] = [{batch_size}, {capacity}]")

    def init(example_item: Any) -> BufferState:
        """Empty buffer shaped after one unbatched item (e.g. a single Transition)."""
        storage = jax.tree.map(
            lambda leaf: jnp.zeros((capacity, *jnp.shape(leaf)), jnp.asarray(leaf).dtype), example_item
        )
        return BufferState(
            storage=storage,
            write_index=jnp.zeros((), jnp.int32),
            size=jnp.zeros((), jnp.int32),
            is_full=jnp.zeros((), bool),
        )

    def add(state: BufferState, batch: Any) -> BufferState:
        """Write N items (leading axis N <= capacity) at the write index, wrapping around."""
        num_items = _leading_size(batch)
        if num_items > capacity:
            # More than one lap would write some slots twice in one scatter (undefined order).
            raise ValueError(f"cannot add {num_items} items at once to a buffer of capacity {capacity}")
        slots = (state.write_index + jnp.arange(num_items, dtype=jnp.int32)) % capacity
        storage = jax.tree.map(
            lambda store, item: store.at[slots].set(jnp.asarray(item, store.dtype)), state.storage, batch
        )
        size = jnp.minimum(state.size + num_items, capacity)
        return BufferState(
            storage=storage,
            write_index=(state.write_index + num_items) % capacity,
            size=size,
            is_full=size == capacity,
        )

    def sample(state: BufferState, key: Key) -> Any:
        """Uniform draw, with replacement, of batch_size items from the slots written so far."""
        # The max guards the empty buffer (randint needs maxval > minval); callers check can_sample.
        indices = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
        return jax.tree.map(lambda store: store[indices], state.storage)

    def can_sample(state: BufferState) -> Array:
        """() bool: at least min_size items have been written."""
        return state.size >= min_size

    return ReplayBuffer(
        capacity=capacity,
        batch_size=batch_size,
        min_size=min_size,
        init=init,
        add=add,
        sample=sample,
        can_sample=can_sample,
    )


def _leading_size(batch: Any) -> int:
    sizes = {jnp.shape(leaf)[0] for leaf in jax.tree.leaves(batch)}
    if len(sizes) != 1:
        raise ValueError(f"all leaves of an added batch need the same leading size, got {sorted(sizes)}")
    return sizes.pop()


def example_transition(obs_dim: int, action_dim: int) -> Transition:
    """A zero Transition with the stored dtypes: float32 obs/action/reward, bool flags."""
    return Transition(
        obs=jnp.zeros((obs_dim,), jnp.float32),
        action=jnp.zeros((action_dim,), jnp.float32),
        reward=jnp.zeros((), jnp.float32),
        next_obs=jnp.zeros((obs_dim,), jnp.float32),
        terminated=jnp.zeros((), bool),
        truncated=jnp.zeros((), bool),
    )


def buffer_bytes(capacity: int, obs_dim: int, action_dim: int) -> int:
    """Memory of the storage of a Transition buffer of `capacity` items [bytes].

    Per item: 4 * (2 * obs_dim + action_dim + 1) bytes of float32 plus two 1-byte flags
    (obs and next_obs are both stored). Computed from shapes only; nothing is allocated.
    """
    _check_positive_int("capacity", capacity)
    buffer = make_replay_buffer(capacity, 1)
    shapes = jax.eval_shape(buffer.init, example_transition(obs_dim, action_dim))
    return sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(shapes.storage))
