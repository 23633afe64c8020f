"""Will a training run fit? Its memory and disk, estimated from shapes before anything compiles.

Nothing is allocated: the trainer state's bytes come from `jax.eval_shape` of the member-vmapped
`init` (replay buffers, networks, optimiser states, envs, keys: exact), the validation's from the
shape of one episode's rollout record. The peak memory of a run is about `STATE_COPIES` copies of
the state (a chunk's input and output are both alive, and a checkpoint copies the state to the
host and serialises it), plus the validation's records, plus `RUNTIME_BYTES` for JAX, XLA and the
compiled programs. Measured (AMD EPYC, 2 cores): the smoke preset with a 908 MiB replay buffer
peaked at 4.27 GiB resident, 0.85 GiB with a 0.1 MiB one, so 3.8 state copies on top of the
runtime (docs/configuration.md "Resources"). Disk: the latest checkpoint holds the whole state,
every older one the state without its replay buffers, and a save writes the new one before the
previous buffer is pruned; orbax compresses, so a buffer that is not yet full takes less.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import shutil

import jax
import jax.numpy as jnp

from auvjax.config import ConfigError, TrainConfig
from auvjax.sac.actor import make_sac_policy
from auvjax.sac.update import acting_params
from auvjax.training import validation
from auvjax.training.compile_cache import CompiledTrainer

STATE_COPIES = 4  # copies of the trainer state alive at the peak of a run (measured 3.8, module docstring)
RUNTIME_BYTES = 1 << 30  # JAX, XLA and the compiled programs (measured 0.85 GiB for the smoke preset)
TIGHT = 0.8  # a run whose estimate exceeds this share of what is available is told it fits tightly
GIB = float(1 << 30)


class ResourceError(ConfigError):
    """A run that would not fit in the machine's memory or disk (refused before it compiles)."""


@dataclasses.dataclass(frozen=True)
class ResourceEstimate:
    """A run's memory and disk needs [bytes], from shapes only."""

    members: int
    state_bytes: int  # the member-batched TrainerState
    buffer_bytes: int  # its replay buffers (part of state_bytes)
    validation_bytes: int  # the validation's rollout records, all members at once
    memory_bytes: int  # the estimated peak
    disk_bytes: int  # every checkpoint of the schedule, at most


def _nbytes(tree) -> int:
    return sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(tree))


@functools.lru_cache(maxsize=8)
def _episode_record_bytes(compiled: CompiledTrainer) -> int:
    """Bytes of one validation episode's rollout record (traced once per compiled trainer and process)."""
    trainer = compiled.trainer
    env_params, policy = trainer.env_params, make_sac_policy(trainer.networks)

    def validation_episode(member_state, key):  # the record training/validation.py makes of one episode
        actor = validation.mean_action_actor(env_params, acting_params(member_state.sac),
                                             member_state.sac.batch_stats)
        return validation.validation_record(env_params, policy, actor, key[None])

    member_state = jax.eval_shape(trainer.init, jax.ShapeDtypeStruct((), jnp.int32))
    return _nbytes(jax.eval_shape(validation_episode, member_state, jax.random.key(0)))


def estimate(config: TrainConfig, compiled: CompiledTrainer, num_members: int) -> ResourceEstimate:
    """The needs of the run of `num_members` members (`config.members(config)`), from `jax.eval_shape`
    (nothing is compiled or allocated).

    The state's shapes come from the jitted, member-vmapped init that `compile_run` lowers next, so
    tracing it here costs that compile nothing more.
    """
    state = jax.eval_shape(compiled.init, jax.ShapeDtypeStruct((num_members,), jnp.int32))
    state_bytes, buffer_bytes = _nbytes(state), _nbytes(state.buffer)
    validation_bytes = _episode_record_bytes(compiled) * config.validation_episodes * num_members
    memory = STATE_COPIES * state_bytes + validation_bytes + RUNTIME_BYTES
    checkpoints = max(len(config.checkpoint_episodes), 1) + 1  # the schedule and the final one
    disk = 2 * state_bytes + checkpoints * (state_bytes - buffer_bytes)
    return ResourceEstimate(num_members, state_bytes, buffer_bytes, validation_bytes, memory, disk)


def available_memory() -> int | None:
    """Bytes of memory the machine can give a new process (Linux MemAvailable; else physical), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def free_disk(path: str) -> int:
    """Free bytes on the file system that holds `path` (or its nearest existing parent)."""
    path = os.path.abspath(path)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    return shutil.disk_usage(path).free


def describe(need: ResourceEstimate) -> str:
    return (f"state {need.state_bytes / GIB:.2f} GiB for {need.members} member(s), of which replay buffers "
            f"{need.buffer_bytes / GIB:.2f} GiB, held about {STATE_COPIES}x; validation "
            f"{need.validation_bytes / GIB:.2f} GiB")


def check_resources(config: TrainConfig, compiled: CompiledTrainer, num_members: int, memory: int | None = None,
                    disk: int | None = None) -> tuple[ResourceEstimate, str | None]:
    """(the estimate, a note if it fits tightly); raise ResourceError if the run would not fit.

    memory, disk: what is available [bytes] (default: this machine's, `available_memory`, `free_disk`).
    """
    need = estimate(config, compiled, num_members)
    memory = available_memory() if memory is None else memory
    disk = free_disk(config.out_dir) if disk is None else disk
    advice = ("lower --seeds, --buffer-size or --validation-episodes (or the grid), or pass --no-check-resources "
              "if you know better")
    if memory is not None and need.memory_bytes > memory:
        raise ResourceError(f"this run needs about {need.memory_bytes / GIB:.1f} GiB of memory ({describe(need)}) and "
                            f"the machine has {memory / GIB:.1f} GiB available; {advice}")
    if need.disk_bytes > disk:
        raise ResourceError(f"this run's checkpoints may take up to {need.disk_bytes / GIB:.1f} GiB and "
                            f"{os.path.abspath(config.out_dir)!r} has {disk / GIB:.1f} GiB free; free space, pick "
                            f"another --out-dir or fewer --checkpoint-episodes, or pass --no-check-resources")
    note = None
    if memory is not None and need.memory_bytes > TIGHT * memory:
        note = (f"this run fits tightly: about {need.memory_bytes / GIB:.1f} GiB of the {memory / GIB:.1f} GiB "
                f"available ({describe(need)})")
    return need, note
