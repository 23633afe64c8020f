"""The trainer's programs compiled ahead of time, and cached per process so a resume or a test reuses them.

Compiling init and a chunk is most of a short run on CPU; `compile_run` reports the seconds it
spent apart from the steady-state throughput.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp

from auvjax.config import Member, TrainConfig, program_key
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import IterationMetrics, MemberParams, Trainer, TrainerState, member_params
from auvjax.training import validation


@dataclasses.dataclass(frozen=True, eq=False)  # hashed by identity: a key of the ahead-of-time caches
class CompiledTrainer:
    """A trainer and its jitted, seed-vmapped init and chunk functions (lowered ahead of time by compile_run)."""

    trainer: Trainer
    init: jax.stages.Wrapped  # (M,) int32 seeds -> member-batched TrainerState
    run_chunk: jax.stages.Wrapped  # (TrainerState, MemberParams) -> (TrainerState, IterationMetrics), member-batched


@functools.lru_cache(maxsize=4)
def _compile_cached(config: TrainConfig) -> CompiledTrainer:
    trainer = make_study_trainer(config)
    return CompiledTrainer(trainer, jax.jit(jax.vmap(trainer.init)), jax.jit(jax.vmap(trainer.run_chunk)))


def compiled_trainer(config: TrainConfig) -> CompiledTrainer:
    """The jitted trainer of a config, shared by runs that differ only in fields of role "run" or "resumable"."""
    # Compiling init and a chunk takes most of a short run on CPU; a process training the same
    # config again (a resume, the tests) reuses the compiled programs instead.
    return _compile_cached(program_key(config))


@dataclasses.dataclass(frozen=True)
class Executables:
    """Ahead-of-time compiled programs of a run: member-vmapped init, chunk and validation."""

    init: Callable[[jax.Array], TrainerState]
    run_chunk: Callable[[TrainerState, MemberParams], tuple[TrainerState, IterationMetrics]]
    validate: Callable[[Any, Any], validation.ValidationStats]
    validate_ensemble: Callable[[Any, Any], validation.ValidationStats] | None = None  # train.stop_on ensemble


@functools.lru_cache(maxsize=4)
def _compile_trainer(compiled: CompiledTrainer, num_members: int) -> tuple[Callable, Callable]:
    seeds = jax.ShapeDtypeStruct((num_members,), jnp.int32)
    state = jax.eval_shape(compiled.init, seeds)
    # Abstract (shape, dtype) leaves stand in for the members' values only to lower the program.
    abstract_member = jax.tree.map(lambda leaf: jax.ShapeDtypeStruct((num_members, *leaf.shape), leaf.dtype),
                                   member_params(compiled.trainer.config))
    run_chunk = compiled.run_chunk.lower(state, abstract_member).compile()
    return compiled.init.lower(seeds).compile(), run_chunk


@functools.lru_cache(maxsize=4)
def _compile_validation(compiled: CompiledTrainer, num_members: int, num_episodes: int, seed: int,
                        ensemble: bool = False) -> Callable:
    trainer = compiled.trainer
    state = jax.eval_shape(compiled.init, jax.ShapeDtypeStruct((num_members,), jnp.int32))
    make = validation.make_ensemble_validate if ensemble else validation.make_sac_validate
    validate = make(trainer.env_params, trainer.networks, validation.validation_keys(num_episodes, seed))
    return jax.jit(validate).lower(state.sac.params, state.sac.batch_stats).compile()


def compile_run(config: TrainConfig, compiled: CompiledTrainer,
                num_members: int) -> tuple[Executables, dict[str, float]]:
    """The run's programs for `num_members` members (`config.members(config)`), compiled ahead of time, and the
    seconds this call spent compiling each part.

    A process that already compiled them for the same config and member count reuses them (then ~0 s).
    """
    tic = time.perf_counter()
    init, run_chunk = _compile_trainer(compiled, num_members)
    trainer_s = time.perf_counter() - tic
    tic = time.perf_counter()
    validate = _compile_validation(compiled, num_members, config.validation_episodes, config.validation_seed)
    ensemble = (_compile_validation(compiled, num_members, config.validation_episodes, config.validation_seed, True)
                if config.stop_on == "ensemble" else None)
    return (Executables(init, run_chunk, validate, ensemble),
            {"trainer": trainer_s, "validation": time.perf_counter() - tic})


def stacked_member_params(run_members: Sequence[Member]) -> MemberParams:
    """The members' MemberParams stacked on a leading member axis (M, ...): the chunk's second input."""
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *(member_params(m.config) for m in run_members))
