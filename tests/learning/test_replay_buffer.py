"""Replay buffer: circular writes, can_sample threshold, sampling support, vmap, argument checks."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.learning.replay_buffer import buffer_bytes, emptied, example_transition, make_replay_buffer
from auvjax.types import Transition

OBS_DIM, ACTION_DIM = 3, 6  # any sizes: the buffer knows no vehicle


def jitted(buffer):
    """The buffer's functions under jit: one compile each beats many eager op compiles."""
    return jax.jit(buffer.init), jax.jit(buffer.add), jax.jit(buffer.sample)


def numbered_transitions(start, count):
    """Transitions whose every field encodes its serial number, so samples can be traced back."""
    # Built in numpy: eager jax ops would each compile, and these tests should stay quick.
    ids = np.arange(start, start + count, dtype=np.float32)
    return Transition(
        obs=np.repeat(ids[:, None], OBS_DIM, axis=1),
        action=np.repeat(ids[:, None], ACTION_DIM, axis=1) / np.float32(100.0),
        reward=ids,
        next_obs=jnp.repeat(ids[:, None], OBS_DIM, axis=1) + 0.5,
        terminated=ids % 2 == 1,
        truncated=ids % 3 == 2,
    )


def test_replay_buffer__write_index_wraps_around_and_overwrites_oldest():
    init, add, _ = jitted(make_replay_buffer(capacity=5, batch_size=2))
    state = add(init(example_transition(OBS_DIM, ACTION_DIM)), numbered_transitions(0, 3))
    assert int(state.write_index) == 3 and int(state.size) == 3 and not bool(state.is_full)
    state = add(state, numbered_transitions(3, 4))  # items 5 and 6 wrap to slots 0 and 1
    assert int(state.write_index) == 2 and int(state.size) == 5 and bool(state.is_full)
    np.testing.assert_array_equal(state.storage.reward, [5.0, 6.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(state.storage.obs[:, 0], [5.0, 6.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(state.storage.terminated, [True, False, False, True, False])
    state = add(state, numbered_transitions(7, 5))  # exactly one lap
    assert int(state.write_index) == 2 and int(state.size) == 5
    np.testing.assert_array_equal(state.storage.reward, [10.0, 11.0, 7.0, 8.0, 9.0])


def test_replay_buffer__can_sample_threshold():
    buffer = make_replay_buffer(capacity=10, batch_size=3, min_size=4)
    init, add, _ = jitted(buffer)
    state = init(example_transition(OBS_DIM, ACTION_DIM))
    assert not bool(buffer.can_sample(state))
    state = add(state, numbered_transitions(0, 3))
    assert not bool(buffer.can_sample(state))
    state = add(state, numbered_transitions(3, 1))
    assert bool(buffer.can_sample(state))
    default = make_replay_buffer(capacity=10, batch_size=3)  # min_size defaults to batch_size
    state = add(init(example_transition(OBS_DIM, ACTION_DIM)), numbered_transitions(0, 2))
    assert not bool(default.can_sample(state))
    assert bool(default.can_sample(add(state, numbered_transitions(2, 1))))


def test_replay_buffer__samples_only_written_items_and_keeps_them_whole():
    init, add, sample_fn = jitted(make_replay_buffer(capacity=256, batch_size=256))
    state = add(init(example_transition(OBS_DIM, ACTION_DIM)), numbered_transitions(0, 7))
    sample = sample_fn(state, jax.random.key(0))
    chex.assert_shape(sample.obs, (256, OBS_DIM))
    ids = np.asarray(sample.reward)
    assert set(ids.tolist()) == set(range(7))  # 256 draws over 7 items hit all of them
    # Each sampled row is one stored transition, not a mix of slots.
    np.testing.assert_array_equal(sample.obs, np.repeat(ids[:, None], OBS_DIM, axis=1))
    np.testing.assert_array_equal(sample.next_obs[:, 0], ids + 0.5)
    np.testing.assert_array_equal(sample.terminated, ids % 2 == 1)
    np.testing.assert_array_equal(sample.truncated, ids % 3 == 2)


def test_replay_buffer__sampling_is_uniform_over_written_slots():
    buffer = make_replay_buffer(capacity=8, batch_size=4)
    init, add, _ = jitted(buffer)
    state = add(init(example_transition(OBS_DIM, ACTION_DIM)), numbered_transitions(0, 4))
    sample_many = jax.jit(jax.vmap(buffer.sample, in_axes=(None, 0)))
    draws = sample_many(state, jax.random.split(jax.random.key(1), 2000))
    counts = np.bincount(np.asarray(draws.reward, int).ravel(), minlength=8)
    assert counts[4:].sum() == 0
    np.testing.assert_allclose(counts[:4] / counts.sum(), 0.25, atol=0.02)


def test_replay_buffer__jit_vmap_over_seeds_keeps_buffers_separate():
    buffer = make_replay_buffer(capacity=6, batch_size=5)

    def fill_and_sample(offset, key):
        state = buffer.init(example_transition(OBS_DIM, ACTION_DIM))
        for start in (0, 4):  # the second add wraps: 8 items into 6 slots
            batch = numbered_transitions(start, 4)
            state = buffer.add(state, batch.replace(reward=batch.reward + offset))
        return state, buffer.sample(state, key)

    offsets = jnp.array([0.0, 100.0])
    states, samples = jax.jit(jax.vmap(fill_and_sample))(offsets, jax.random.split(jax.random.key(2), 2))
    np.testing.assert_array_equal(states.write_index, [2, 2])
    np.testing.assert_array_equal(states.is_full, [True, True])
    np.testing.assert_array_equal(states.storage.reward, [[6, 7, 2, 3, 4, 5], [106, 107, 102, 103, 104, 105]])
    assert np.all(np.isin(samples.reward[0], np.arange(2, 8)))
    assert np.all(np.isin(samples.reward[1], np.arange(102, 108)))


def test_replay_buffer__add_rejects_batches_larger_than_capacity():
    buffer = make_replay_buffer(capacity=4, batch_size=2)
    state = buffer.init(example_transition(OBS_DIM, ACTION_DIM))
    with pytest.raises(ValueError, match="capacity 4"):
        buffer.add(state, numbered_transitions(0, 5))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(capacity=0, batch_size=1), "capacity must be >= 1"),
        (dict(capacity=5e6, batch_size=1), "capacity must be an int"),
        (dict(capacity=True, batch_size=1), "capacity must be an int"),
        (dict(capacity=10, batch_size=0), "batch_size must be >= 1"),
        (dict(capacity=10, batch_size=11), r"batch_size \(11\) must be <= capacity \(10\)"),
        (dict(capacity=10, batch_size=4, min_size=3), r"min_size \(3\) must be in \[batch_size, capacity\]"),
        (dict(capacity=10, batch_size=4, min_size=11), r"min_size \(11\)"),
    ],
)
def test_replay_buffer__factory_checks_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_replay_buffer(**kwargs)


def test_replay_buffer__buffer_bytes_matches_allocated_storage():
    buffer = make_replay_buffer(capacity=7, batch_size=1)
    state = buffer.init(example_transition(OBS_DIM, ACTION_DIM))
    allocated = sum(leaf.nbytes for leaf in jax.tree.leaves(state.storage))
    assert buffer_bytes(7, OBS_DIM, ACTION_DIM) == allocated
    # 4 * (2 * obs_dim + action_dim + 1) float32 bytes + 2 bool bytes per transition.
    assert buffer_bytes(1_000_000, 20, 6) == 1_000_000 * (4 * (2 * 20 + 6 + 1) + 2)


def test_replay_buffer__emptied_forgets_every_item_only_when_told():
    buffer = make_replay_buffer(capacity=8, batch_size=2, min_size=4)
    init, add, sample = jitted(buffer)
    state = init(example_transition(OBS_DIM, ACTION_DIM))
    state = add(add(state, numbered_transitions(0, 6)), numbered_transitions(6, 4))
    assert int(state.size) == 8 and bool(state.is_full)
    chex.assert_trees_all_equal(emptied(state, jnp.asarray(False)), state)
    empty = emptied(state, jnp.asarray(True))
    assert int(empty.size) == 0 and int(empty.write_index) == 0 and not bool(empty.is_full)
    assert not bool(buffer.can_sample(empty))
    # New items go to slot 0 on, and only they are sampled.
    refilled = add(empty, numbered_transitions(100, 4))
    drawn = np.asarray(sample(refilled, jax.random.key(0)).reward)
    assert set(drawn.tolist()) <= {100.0, 101.0, 102.0, 103.0} and int(refilled.size) == 4
