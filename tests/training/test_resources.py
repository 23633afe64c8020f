"""The resource check: the estimate from shapes equals what the trainer allocates, and a run that cannot fit is
refused (memory, disk) before it compiles, with one line naming the estimate and what the machine has."""

import dataclasses
import errno

import jax
import jax.numpy as jnp
import pytest

from auvjax.config import EnvConfig, SacConfig, TrainConfig
from auvjax.learning.replay_buffer import buffer_bytes
from auvjax.training import resources
from auvjax.training.compile_cache import compiled_trainer
from auvjax.training.failures import is_disk_full

GIB = 1 << 30
SMALL = TrainConfig(num_seeds=2, num_envs=2, updates_per_iteration=1, learning_starts=32, random_steps=32,
                    total_episodes=4, iterations_per_chunk=5, checkpoint_episodes=(2, 4), validation_episodes=3,
                    env=EnvConfig(max_steps=10), sac=SacConfig(hidden_sizes=(8,), batch_size=32, buffer_size=256))


def nbytes(tree):
    return sum(leaf.nbytes for leaf in jax.tree.leaves(tree))


def test_estimate__the_state_and_buffers_are_the_bytes_the_trainer_allocates():
    compiled = compiled_trainer(SMALL)
    need = resources.estimate(SMALL, compiled, 2)
    state = compiled.init(jnp.arange(SMALL.num_seeds, dtype=jnp.int32))
    assert need.members == 2
    assert need.state_bytes == nbytes(state) and need.buffer_bytes == nbytes(state.buffer)
    assert nbytes(state.buffer.storage) == 2 * buffer_bytes(256, compiled.trainer.env_params.obs_dim,
                                                        compiled.trainer.env_params.num_thrusters)  # + counters
    assert need.memory_bytes == (resources.STATE_COPIES * need.state_bytes + need.validation_bytes
                                 + resources.RUNTIME_BYTES)
    # The validation's records: members x episodes x one episode, which grows with the episode's steps.
    longer = dataclasses.replace(SMALL, env=EnvConfig(max_steps=20))
    assert resources.estimate(longer, compiled_trainer(longer), 2).validation_bytes > need.validation_bytes
    assert need.validation_bytes % (2 * 3) == 0


def test_estimate__scales_with_members_and_the_buffer_without_allocating_them():
    many = dataclasses.replace(SMALL, num_seeds=100_000)  # 100,000 replay buffers: shapes only
    need = resources.estimate(many, compiled_trainer(many), 100_000)
    one = resources.estimate(SMALL, compiled_trainer(SMALL), 2)
    assert need.members == 100_000 and need.buffer_bytes == 50_000 * one.buffer_bytes


def test_check_resources__refuses_what_does_not_fit_and_says_when_it_fits_tightly():
    compiled = compiled_trainer(SMALL)
    need = resources.estimate(SMALL, compiled, 2)
    roomy = resources.check_resources(SMALL, compiled, 2, memory=10 * need.memory_bytes, disk=10 * need.disk_bytes)
    assert roomy[1] is None
    _, note = resources.check_resources(SMALL, compiled, 2, memory=int(need.memory_bytes / 0.9),
                                        disk=need.disk_bytes)
    assert note is not None and note.startswith("this run fits tightly") and "\n" not in note
    with pytest.raises(resources.ResourceError, match=r"needs about \d+\.\d GiB of memory .* the machine has 0\.5 GiB "
                                                      r"available; lower --seeds.*--no-check-resources"):
        resources.check_resources(SMALL, compiled, 2, memory=GIB // 2, disk=10 * need.disk_bytes)
    with pytest.raises(resources.ResourceError, match="checkpoints may take up to .* GiB free; free space"):
        resources.check_resources(SMALL, compiled, 2, memory=10 * need.memory_bytes, disk=need.disk_bytes - 1)


def test_check_resources__the_machine_s_memory_and_disk_are_read():
    memory = resources.available_memory()
    assert memory is None or memory > 0
    assert resources.free_disk("/no/such/folder/below/root") > 0  # its nearest existing parent


def test_is_disk_full__finds_enospc_or_orbax_s_message_anywhere_in_the_chain():
    assert is_disk_full(OSError(errno.ENOSPC, "No space left on device"))
    assert not is_disk_full(OSError(errno.EACCES, "Permission denied"))
    try:
        try:
            raise ValueError("RESOURCE_EXHAUSTED: Error writing local file: No space left on device")
        except ValueError as inner:
            raise RuntimeError("orbax: save failed") from inner
    except RuntimeError as outer:
        assert is_disk_full(outer)
