"""The SAC v1 trainer as pure functions: `make_trainer(config)` -> `init(seed)`, `run_chunk(state, member)`.

One iteration steps `num_envs` envs once (`autoreset.step_autoreset_batch`), writes the transitions to
the replay buffer and then runs `updates_per_iteration` SAC v1 updates (once the buffer holds
`learning_starts` transitions). `run_chunk` scans `iterations_per_chunk` iterations under jit;
both functions are pure, so `jax.jit(jax.vmap(run_chunk))` trains many members in one program:
`member` (`MemberParams`, from `member_params(config)`) carries the traced values a member may
set apart from the others (TrainConfig.grid: the SAC's alpha, learning rate, tau, gamma, target
entropy and the potential reward's weights), so seeds and settings share one compile.
The per-iteration outputs (episode ends, returns, outcomes, losses) are the training metrics;
`train.py` only logs, checkpoints and shows progress between chunks.

Learning from demonstrations (`config.demonstrations`, thesis §6.4.2 and §6.4.4, docs/task.md §5):
a `Demonstrator` (any jittable Policy with its params; the study's is the PID,
`auvjax.policies.pid.pid_demonstrator`) runs batched over the training envs (its carry reset
wherever an episode ends) and drives them: in every episode (pid_only) or until `demonstration_episodes` episodes
have ended (bootstrap; the buffer is then emptied at that iteration and the SAC drives from the
next one on, keeping its parameters and optimiser). Its command enters the buffer mapped to the
SAC's action space, command / max_command_rad_s clipped to [-1, 1], and that clipped action is
what the env executes: a PID command beyond +-max_command_rad_s (240 rad/s; the thrusters' own
limit is 240.85) is cut to it, so every stored action is exactly the one that moved the vehicle.
The SAC learns from the PID's transitions as from its own while the PID drives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from auvjax.config import GRID_FIELDS, TrainConfig
from auvjax.learning.replay_buffer import BufferState, ReplayBuffer, emptied, example_transition, make_replay_buffer
from auvjax.policies.base import Policy
from auvjax.sac.networks import SacNetworks, make_networks
from auvjax.sac.update import (
    SacHyperparams,
    SacMetrics,
    SacState,
    default_hyperparams,
    init_sac_state,
    make_update,
    sac_policy_action,
)
from auvjax.task import autoreset, observations
from auvjax.task import env as env_lib
from auvjax.types import Array, Transition


@struct.dataclass
class TrainerState:
    """Everything a training run needs to continue exactly where it stopped."""

    sac: SacState
    buffer: BufferState
    env_state: env_lib.EnvState  # batched over num_envs
    obs: env_lib.Observation  # batched over num_envs
    episode_return: Array  # (num_envs,) return of the running episodes
    key: Array  # (2,) uint32 raw key data (checkpoint-friendly)
    env_steps: Array  # () int32 transitions collected
    grad_steps: Array  # () int32 gradient updates done
    episodes: Array  # () int32 completed episodes
    demonstrator_carry: Any = None  # (num_envs, ...) the demonstrator's carry; None without demonstrations


@struct.dataclass
class IterationMetrics:
    """Outputs of one iteration; stacked over a chunk to (K, ...)."""

    is_done: Array  # (num_envs,) an episode ended at this step
    episode_return: Array  # (num_envs,) its return (valid where is_done)
    episode_length: Array  # (num_envs,) its length [steps]
    is_success: Array  # (num_envs,)
    is_collision: Array  # (num_envs,) left the depth (or x/y) envelope
    is_diverged: Array  # (num_envs,) env.StepInfo.is_failed: diverged or an invalid action
    is_timeout: Array  # (num_envs,)
    did_learn: Array  # () updates ran in this iteration
    losses: SacMetrics  # means over this iteration's updates (zeros where did_learn is False)


# The EnvParams fields a member may set (TrainConfig.grid's env fields: the reward's weights).
MEMBER_ENV_FIELDS = tuple(name.split(".")[1] for name in GRID_FIELDS if name.startswith("env."))


@struct.dataclass
class MemberParams:
    """The traced inputs of `run_chunk` that may differ between the members of one program."""

    sac: SacHyperparams
    env: dict[str, Array]  # MEMBER_ENV_FIELDS of the training envs' EnvParams; the rest stay compile-time constants


def learner_terminated(terminated: Array, info: env_lib.StepInfo, params: env_lib.EnvParams) -> Array:
    """() bool: a step with these `terminated` and `info` ends the learner's bootstrap (a Transition's `terminated`).

    Every terminal step does, except a success where `params.success_end` is second_arrival: the
    published code stores each arrival with done = 0 (`envRexRov.py`: `reached` never sets `done`),
    so its Q bootstraps through the +500 steps and the episode's last state.
    """
    if params.success_end == "second_arrival":
        return terminated & ~info.is_success
    return terminated


def training_env_params(config: TrainConfig) -> env_lib.EnvParams:
    """The training envs' parameters: the task's, with config.edge_waypoint_fraction of edge waypoints."""
    return dataclasses.replace(env_lib.make_env_params(config.env),
                               edge_waypoint_fraction=jnp.asarray(config.edge_waypoint_fraction, jnp.float32))


def member_params(config: TrainConfig) -> MemberParams:
    """A config's own MemberParams (float32 scalars, as `env.make_env_params` makes them); stack several configs'
    for a vmapped program."""
    return MemberParams(sac=default_hyperparams(config.sac),
                        env={name: jnp.asarray(getattr(config.env, name), jnp.float32) for name in MEMBER_ENV_FIELDS})


@dataclasses.dataclass(frozen=True)
class Demonstrator:
    """The policy that drives while `config.demonstrations` says so, with its params."""

    policy: Policy
    params: Any


@dataclasses.dataclass(frozen=True)
class Trainer:
    """The pure pieces of a training run and the static objects they close over."""

    config: TrainConfig
    env_params: env_lib.EnvParams
    networks: SacNetworks
    buffer: ReplayBuffer
    init: Callable[[Array], TrainerState]  # seed (int array) -> fresh state
    # (state, member) -> (state, IterationMetrics stacked (K, ...)) after iterations_per_chunk iterations
    run_chunk: Callable[[TrainerState, MemberParams], tuple[TrainerState, IterationMetrics]]


def make_trainer(config: TrainConfig, demonstrator: Demonstrator | None = None) -> Trainer:
    """Build the trainer of a config; sizes are static, closed over.

    The training envs draw their waypoints with config.edge_waypoint_fraction; `Trainer.env_params`
    (validation, the PID's row) keeps the task's own distribution. The config's values of the
    fields in MemberParams are not read here: `run_chunk` takes them (`member_params(config)`).
    `demonstrator` drives where `config.demonstrations` says (required then, unused otherwise).
    """
    env_params = env_lib.make_env_params(config.env)
    train_env_params = training_env_params(config)  # reset only (the reward weights come with `member`)
    obs_dim = env_params.obs_dim
    num_thrusters = env_params.num_thrusters
    input_scale = observations.input_scale(config.env.observation, config.sac.input_length_scale, num_thrusters)
    networks = make_networks(config.sac, obs_dim, num_thrusters, input_scale=input_scale)
    buffer = make_replay_buffer(config.sac.buffer_size, config.sac.batch_size, config.learning_starts)
    update = make_update(config.sac, networks)
    num_envs = config.num_envs
    max_command = env_params.max_command_rad_s
    batched_reset = jax.vmap(env_lib.reset, in_axes=(0, None))
    demonstrates = config.demonstrations != "none"
    if demonstrates and demonstrator is None:
        raise ValueError(f"demonstrations {config.demonstrations!r} need a demonstrator "
                         "(auvjax.policies.pid.pid_demonstrator for the study's PID)")
    if demonstrates:
        assert demonstrator is not None
        demonstrator_params = demonstrator.params
        demonstrator_init = jax.vmap(demonstrator.policy.init_carry, in_axes=(None, 0))
        demonstrator_act = jax.vmap(demonstrator.policy.act, in_axes=(None, 0, 0, None))

    def demonstrator_drives(episodes: Array) -> Array:
        """() bool: the demonstrator drives this iteration (every one for pid_only; bootstrap: before its N)."""
        if config.demonstrations == "pid_only":
            return jnp.asarray(True)
        return episodes < config.demonstration_episodes

    def init(seed: Array) -> TrainerState:
        key = jax.random.key(seed)
        key_sac, key_reset, key_run = jax.random.split(key, 3)
        obs, env_state = batched_reset(jax.random.split(key_reset, num_envs), train_env_params)
        zero = jnp.zeros((), jnp.int32)
        return TrainerState(
            sac=init_sac_state(key_sac, config.sac, networks),
            buffer=buffer.init(example_transition(obs_dim, num_thrusters)),
            env_state=env_state,
            obs=obs,
            episode_return=jnp.zeros(num_envs),
            key=jax.random.key_data(key_run),
            env_steps=zero,
            grad_steps=zero,
            episodes=zero,
            demonstrator_carry=demonstrator_init(demonstrator_params, obs) if demonstrates else None,
        )

    def learn(sac: SacState, batches: Transition, keys: Array,
              hyperparams: SacHyperparams) -> tuple[SacState, SacMetrics]:
        sac, metrics = jax.lax.scan(lambda s, xs: update(s, *xs, hyperparams), sac, (batches, keys))
        return sac, jax.tree.map(jnp.mean, metrics)

    def skip(sac: SacState, batches: Transition, keys: Array,
             hyperparams: SacHyperparams) -> tuple[SacState, SacMetrics]:
        zero = jnp.zeros((), jnp.float32)
        return sac, SacMetrics(q_loss=zero, value_loss=zero, policy_loss=zero, mean_log_pi=zero, mean_q=zero)

    def iteration(state: TrainerState, member: MemberParams) -> tuple[TrainerState, IterationMetrics]:
        key, key_act, key_random, key_env, key_learn = jax.random.split(jax.random.wrap_key_data(state.key), 5)
        policy_action = sac_policy_action(networks, state.sac.params, state.sac.batch_stats, state.obs.vector,
                                          key_act, False)
        random_action = jax.random.uniform(key_random, policy_action.shape, minval=-1.0, maxval=1.0)
        action = jnp.where(state.env_steps < config.random_steps, random_action, policy_action)
        demonstrator_carry = state.demonstrator_carry
        if demonstrates:
            command, demonstrator_carry = demonstrator_act(demonstrator_params, state.demonstrator_carry, state.obs,
                                                           key_act)
            demonstrated = jnp.clip(command / max_command, -1.0, 1.0)
            action = jnp.where(demonstrator_drives(state.episodes), demonstrated, action)
        stepped = autoreset.step_autoreset_batch(jax.random.split(key_env, num_envs), state.env_state,
                                                 env_lib.scale_action(action, max_command),
                                                 dataclasses.replace(train_env_params, **member.env))  # type: ignore[arg-type]
        reward, terminated, truncated, info = stepped.reward, stepped.terminated, stepped.truncated, stepped.info
        stored = info.applied_command / max_command if config.stored_action == "applied" else action
        transition = Transition(obs=state.obs.vector, action=stored, reward=reward, next_obs=stepped.final_obs.vector,
                                terminated=learner_terminated(terminated, info, train_env_params),
                                truncated=truncated)
        buffer_state = buffer.add(state.buffer, transition)
        is_done = terminated | truncated
        episodes = state.episodes + jnp.sum(is_done)
        if demonstrates:  # a fresh carry for each fresh episode
            fresh = demonstrator_init(demonstrator_params, stepped.obs)
            reset_where = lambda new, old: jnp.where(is_done.reshape(is_done.shape + (1,) * (new.ndim - 1)), new, old)
            demonstrator_carry = jax.tree.map(reset_where, fresh, demonstrator_carry)
        env_steps = state.env_steps + num_envs
        can_learn = buffer.can_sample(buffer_state)  # min_size = learning_starts
        # The minibatches are drawn outside the conditional so the (large) buffer is not one of
        # its operands, which XLA would copy.
        key_sample, key_update = jax.random.split(key_learn)
        sample_keys = jax.random.split(key_sample, config.updates_per_iteration)
        batches = jax.vmap(buffer.sample, in_axes=(None, 0))(buffer_state, sample_keys)
        update_keys = jax.random.split(key_update, config.updates_per_iteration)
        sac, losses = jax.lax.cond(can_learn, learn, skip, state.sac, batches, update_keys, member.sac)
        if config.demonstrations == "bootstrap":  # the demonstrations end here: the SAC starts from an empty buffer
            buffer_state = emptied(buffer_state, demonstrator_drives(state.episodes) & ~demonstrator_drives(episodes))

        episode_return = state.episode_return + reward
        metrics = IterationMetrics(
            is_done=is_done,
            episode_return=episode_return,
            episode_length=state.env_state.step + 1,
            is_success=info.is_success,
            is_collision=info.is_collision,
            is_diverged=info.is_failed,
            is_timeout=truncated,
            did_learn=can_learn,
            losses=losses,
        )
        next_state = TrainerState(
            sac=sac,
            buffer=buffer_state,
            env_state=stepped.state,
            obs=stepped.obs,
            episode_return=jnp.where(is_done, 0.0, episode_return),
            key=jax.random.key_data(key),
            env_steps=env_steps,
            grad_steps=state.grad_steps + jnp.where(can_learn, config.updates_per_iteration, 0),
            episodes=episodes,
            demonstrator_carry=demonstrator_carry,
        )
        return next_state, metrics

    def run_chunk(state: TrainerState, member: MemberParams) -> tuple[TrainerState, IterationMetrics]:
        """`iterations_per_chunk` iterations with this member's values (`member_params`)."""
        return jax.lax.scan(lambda s, _: iteration(s, member), state, None, length=config.iterations_per_chunk)

    return Trainer(config=config, env_params=env_params, networks=networks, buffer=buffer,
                   init=init, run_chunk=run_chunk)
