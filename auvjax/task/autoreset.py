"""Auto-reset: `env.step`, then a fresh episode wherever one ended, keeping the pre-reset observation.

The fresh episode reuses the step's redraws (noise scales, current) as its first draws, see
`auvjax.task.random_numbers`; `step_autoreset_batch` builds fresh episodes only for the envs whose episode
ended, with the same numbers as the vmapped per-env `step_autoreset`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from auvjax.materialize import materialize
from auvjax.task import random_numbers
from auvjax.task.env import (
    EnvParams,
    EnvState,
    Observation,
    StepInfo,
    controller_sensors,
    reset_from_uniforms,
    step_from_uniforms,
)
from auvjax.types import Array, Key


@struct.dataclass
class AutoResetResult:
    """What `step_autoreset` returns: `env.StepResult` with a fresh episode where one ended, plus `final_obs`."""

    obs: Observation  # observation of the new episode where one ended, else after the step
    state: EnvState  # likewise
    reward: Array  # ()
    terminated: Array  # () bool
    truncated: Array  # () bool
    info: StepInfo
    final_obs: Observation  # the true next observation, before any reset (the replay buffer's next_obs)


def _with_vector(state: EnvState, vector: Array) -> Observation:
    # The observation's sources are state fields: only its vector needs a select of its own.
    return Observation(vector=vector, sensors=controller_sensors(state), waypoint=state.waypoint,
                       prev_command=state.prev_command)


def step_autoreset(key: Key, state: EnvState, action: Array, params: EnvParams) -> AutoResetResult:
    """`env.step`, then a fresh episode where it ended; `final_obs` is the pre-reset next observation."""
    n = params.num_thrusters
    uniforms = random_numbers.uniform(key, random_numbers.layout(n).autoreset)
    is_odometry = params.controller_sensors == "odometry"
    step_part = random_numbers.odometry_draws(key, random_numbers.autoreset_step_part(uniforms, n), is_odometry)
    stepped = step_from_uniforms(step_part, state, action, params)
    # The step's redraws (noise scales, current) serve only the steps after this one, so where
    # the episode ends here they are unused by it and become the fresh episode's first draws.
    reset_part = random_numbers.autoreset_reset_part(uniforms, n)
    reset_uniforms = random_numbers.odometry_draws(key, reset_part, is_odometry, block=1)
    reset_obs, reset_state = reset_from_uniforms(reset_uniforms, params)
    # Every state leaf selects on `done`: computed once rather than inside each leaf's loop.
    (done,) = materialize((stepped.terminated | stepped.truncated,))
    pick = lambda new, old: jax.tree.map(lambda a, b: jnp.where(done, a, b), new, old)
    new_state = pick(reset_state, stepped.state)
    return AutoResetResult(obs=_with_vector(new_state, pick(reset_obs.vector, stepped.obs.vector)), state=new_state,
                           reward=stepped.reward, terminated=stepped.terminated, truncated=stepped.truncated,
                           info=stepped.info, final_obs=stepped.obs)


def default_max_resets(num_envs: int) -> int:
    """Fresh episodes `step_autoreset_batch` builds per pass: all envs below 512, else 1/64 of them.

    An episode lasts about 100 to 1000 steps, so fewer than 1 % of the envs end at a typical
    step; a step where more end takes one more pass per `default_max_resets` of them. (At 4096
    envs on the 2-core machine, 1/64 measured best of 1/128 to 1/16: benchmarks/README.md.)
    """
    return num_envs if num_envs < 512 else num_envs // 64


@struct.dataclass
class _ResetLoopCarry:
    state: EnvState  # (B, ...) states, fresh where reset so far
    vector: Array  # (B, obs_dim) observation vectors, likewise
    is_pending: Array  # (B,) bool: the episode ended and is not reset yet


def step_autoreset_batch(keys: Key, state: EnvState, action: Array, params: EnvParams,
                         max_resets: int | None = None) -> AutoResetResult:
    """`step_autoreset` over a batch of envs (leading axis B), building fresh episodes only where one ended.

    Same inputs (keys (B,), state and action (B, ...)) and outputs as
    `jax.vmap(step_autoreset, in_axes=(0, 0, 0, None))`, number for number (the PID's odometry of
    a fresh episode to float32 rounding: XLA vectorises its products by the reset batch's width). Instead of a reset
    candidate for every env, the envs whose episode ended are gathered, `max_resets` at a time
    (a `lax.while_loop`, one pass unless more ended), reset from the same uniforms (the tail of
    each env's own draw, see `random_numbers.uniform(start=...)`) and scattered back. `max_resets`
    (None: `default_max_resets(B)`); with max_resets >= B this is the plain vmap.
    """
    num_envs = keys.shape[0]
    chunk = default_max_resets(num_envs) if max_resets is None else int(max_resets)
    if chunk < 1:
        raise ValueError(f"max_resets must be >= 1, got {max_resets}")
    if chunk >= num_envs:
        return jax.vmap(step_autoreset, in_axes=(0, 0, 0, None))(keys, state, action, params)
    is_odometry = params.controller_sensors == "odometry"
    n, layout = params.num_thrusters, random_numbers.layout(params.num_thrusters)
    with_odometry = jax.vmap(random_numbers.odometry_draws, in_axes=(0, 0, None, None))
    step_uniforms = jax.vmap(random_numbers.uniform, in_axes=(0, None))(keys, layout.step)
    stepped = jax.vmap(step_from_uniforms, in_axes=(0, 0, 0, None))(with_odometry(keys, step_uniforms, is_odometry, 0),
                                                                    state, action, params)

    def reset_some(carry: _ResetLoopCarry) -> _ResetLoopCarry:
        (index,) = jnp.nonzero(carry.is_pending, size=chunk, fill_value=num_envs)  # num_envs: an unused slot
        rows = jnp.minimum(index, num_envs - 1)
        own_draws = jax.vmap(random_numbers.uniform, in_axes=(0, None, None))
        own = own_draws(keys[rows], layout.reset_own, layout.step)
        uniforms = jnp.concatenate([random_numbers.autoreset_reset_part(step_uniforms[rows], n), own], axis=1)
        uniforms = with_odometry(keys[rows], uniforms, is_odometry, 1)
        reset_obs, reset_state = jax.vmap(reset_from_uniforms, in_axes=(0, None))(uniforms, params)
        put = lambda full, part: full.at[index].set(part, mode="drop")
        return _ResetLoopCarry(state=jax.tree.map(put, carry.state, reset_state),
                               vector=put(carry.vector, reset_obs.vector), is_pending=put(carry.is_pending, False))

    start = _ResetLoopCarry(state=stepped.state, vector=stepped.obs.vector,
                            is_pending=stepped.terminated | stepped.truncated)
    done = jax.lax.while_loop(lambda carry: jnp.any(carry.is_pending), reset_some, start)
    return AutoResetResult(obs=_with_vector(done.state, done.vector), state=done.state, reward=stepped.reward,
                           terminated=stepped.terminated, truncated=stepped.truncated, info=stepped.info,
                           final_obs=stepped.obs)
