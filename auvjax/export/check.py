"""Checks of an exported actor: observations met in real episodes, onnxruntime against JAX, one inference's time.

`record_observations` steps a batch of envs (auto-reset, the policy's carry reset where an episode
ends) under any Policy and keeps the observation vectors it acted on; `check_observations` is
export.py's batch: half met by the vehicle's baseline controller (the study's PID, or a fin vehicle's
autopilot: `auvjax.policies.baseline`), half by the exported actor itself. `jax_commands` is
the reference, the function evaluate.py's SAC acts with (`sac_policy_action`, deterministic, then
`scale_action`). `command_errors` measures the difference (`TOLERANCE` bounds it) and `time_inference` the median time
of one single-observation call of an onnxruntime session.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.evaluation.controllers import SacModel
from auvjax.export.to_onnx import INPUT_NAME, as_members, require
from auvjax.policies.base import Policy
from auvjax.policies.baseline import vehicle_baseline
from auvjax.sac.actor import make_ensemble_policy, make_sac_actor_params, make_sac_policy, stack_actor_params
from auvjax.sac.update import sac_policy_action
from auvjax.task import autoreset
from auvjax.task import env as env_lib
from auvjax.types import Array, Key

# onnxruntime against JAX: |u_onnx - u_jax| <= TOLERANCE * max_command_rad_s on every entry, i.e. the
# normalised actions in [-1, 1] agree to 1e-5 (2.4 mrad/s at 240 rad/s, a thousandth of the smallest
# actuator noise the task draws, 0.01 x 240 rad/s). Both run the same float32 graph in another order.
TOLERANCE = 1e-5


@functools.partial(jax.jit, static_argnums=(1, 4, 5, 6))
def _record(env_params: env_lib.EnvParams, policy: Policy, params: Any, key: Key, num_envs: int, num_steps: int,
            every: int) -> Array:
    key_reset, key_steps = jax.random.split(key)
    obs, state = jax.vmap(env_lib.reset, in_axes=(0, None))(jax.random.split(key_reset, num_envs), env_params)
    init = jax.vmap(policy.init_carry, in_axes=(None, 0))
    act = jax.vmap(policy.act, in_axes=(None, 0, 0, 0))

    def one_step(carry: tuple[Any, Any, Any], key_step: Key) -> tuple[tuple[Any, Any, Any], Array]:
        state, obs, policy_carry = carry
        key_policy, key_env = jax.random.split(key_step)
        command, policy_carry = act(params, policy_carry, obs, jax.random.split(key_policy, num_envs))
        stepped = autoreset.step_autoreset_batch(jax.random.split(key_env, num_envs), state, command, env_params)
        done = stepped.terminated | stepped.truncated
        where_done = lambda new, old: jnp.where(done.reshape(done.shape + (1,) * (new.ndim - 1)), new, old)
        policy_carry = jax.tree.map(where_done, init(params, stepped.obs), policy_carry)
        return (stepped.state, stepped.obs, policy_carry), obs.vector

    _, vectors = jax.lax.scan(one_step, (state, obs, init(params, obs)), jax.random.split(key_steps, num_steps))
    return vectors[::every].reshape(-1, vectors.shape[-1])


def record_observations(env_params: env_lib.EnvParams, policy: Policy, params: Any, key: Key, num_envs: int,
                        num_steps: int, every: int = 1) -> np.ndarray:
    """(num_envs * ceil(num_steps / every), obs_dim) float32: the vectors `policy` acted on, every `every`-th step.

    `num_envs` envs run `num_steps` steps from `key`; an episode that ends is followed by a fresh
    one (`autoreset`) and the policy's carry is reset there, as the trainer does for its demonstrator.
    """
    return np.asarray(_record(env_params, policy, params, key, num_envs, num_steps, every), np.float32)


def baseline_observations(env_params: env_lib.EnvParams, key: Key, num_envs: int, num_steps: int,
                          every: int = 1) -> np.ndarray:
    """`record_observations` of the vehicle's baseline at its file's gains (`vehicle_baseline`: validation's
    reference)."""
    policy, params = vehicle_baseline(env_params)
    return record_observations(env_params, policy, params, key, num_envs, num_steps, every)


def check_observations(model: SacModel | Sequence[SacModel], count: int = 1000, seed: int = 0) -> np.ndarray:
    """`count` (even) observations of the model's training env: half met by the baseline, half by the actor itself
    (an ensemble's members: by the ensemble).

    Four envs each, over one episode's max_steps, a vector kept every max_steps * 8 / count-th step.
    """
    models = as_members(model)
    env_params = env_lib.make_env_params(models[0].config.env)
    num_envs, steps = 4, env_params.max_steps
    every = max(1, steps * 2 * num_envs // count)
    key_baseline, key_sac = jax.random.split(jax.random.key(seed))
    actors = [make_sac_actor_params(m.params, m.batch_stats, env_params.max_command_rad_s) for m in models]
    policy, actor = ((make_sac_policy(models[0].networks), actors[0]) if len(models) == 1 else
                     (make_ensemble_policy(models[0].networks), stack_actor_params(actors)))
    by_baseline = baseline_observations(env_params, key_baseline, num_envs, steps, every)
    by_sac = record_observations(env_params, policy, actor, key_sac, num_envs, steps, every)
    return np.concatenate([by_baseline[: count // 2], by_sac[: count - count // 2]])


@functools.partial(jax.jit, static_argnums=0)
def _commands(networks: Any, params: Any, batch_stats: Any, max_command_rad_s: Array, obs: Array) -> Array:
    action = sac_policy_action(networks, params, batch_stats, obs, jax.random.key(0), True)
    return env_lib.scale_action(action, max_command_rad_s)


def jax_commands(model: SacModel | Sequence[SacModel], obs: np.ndarray) -> np.ndarray:
    """(B, commands) the JAX actor's deterministic commands [the command's unit] for observations (B, obs_dim);
    an ensemble's members': the mean of their commands (as `make_ensemble_policy`)."""
    models = as_members(model)
    scale, vectors = jnp.float32(models[0].config.env.max_command_rad_s), jnp.asarray(obs, jnp.float32)
    commands = [_commands(m.networks, m.params, m.batch_stats, scale, vectors) for m in models]
    return np.asarray(commands[0] if len(commands) == 1 else jnp.mean(jnp.stack(commands), axis=0))


def make_session(onnx_path: str, threads: int = 1) -> Any:
    """An onnxruntime CPU session of an exported actor, `threads` intra-op threads (1: a 10 Hz loop needs no more)."""
    ort = require("onnxruntime")
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    return ort.InferenceSession(onnx_path, sess_options=options, providers=["CPUExecutionProvider"])


def onnx_commands(session: Any, obs: np.ndarray) -> np.ndarray:
    """(B, commands) the session's commands [the command's unit] for observations (B, obs_dim)."""
    return session.run(None, {INPUT_NAME: np.asarray(obs, np.float32)})[0]


def command_errors(value: np.ndarray, reference: np.ndarray, max_command_rad_s: float) -> dict[str, float]:
    """How far commands `value` are from `reference` (both (B, commands) in the command's unit), against `TOLERANCE`.

    max_abs_rad_s: max |value - reference| (named for thrusters; a fin vehicle's is a fraction of full
    scale); full_scale: that over max_command_rad_s, the largest difference of the normalised actions
    u / max_command_rad_s in [-1, 1] (the measure TOLERANCE bounds); relative: max |value - reference| /
    |reference| over the entries with |reference| >= 1 % of max_command_rad_s (near u = 0 an
    elementwise ratio measures float32 rounding of the pre-tanh mean, which does not shrink with u,
    rather than the export).
    """
    value, reference = np.asarray(value, np.float64), np.asarray(reference, np.float64)
    difference = np.abs(value - reference)
    large = np.abs(reference) >= 0.01 * max_command_rad_s
    relative = float(np.max(difference[large] / np.abs(reference[large]))) if large.any() else 0.0
    return {"max_abs_rad_s": float(np.max(difference)), "full_scale": float(np.max(difference)) / max_command_rad_s,
            "relative": relative}


def time_inference(session: Any, obs: np.ndarray, calls: int = 2000, warmup: int = 200) -> dict[str, float]:
    """Wall time of one `session.run` on one observation (1, obs_dim) [us]: median, 99th percentile, min.

    `warmup` calls first (allocations, caches), then `calls` timed one by one with perf_counter_ns.
    """
    feed = {INPUT_NAME: np.asarray(obs, np.float32).reshape(1, -1)}
    for _ in range(warmup):
        session.run(None, feed)
    times = np.empty(calls)
    for i in range(calls):
        start = time.perf_counter_ns()
        session.run(None, feed)
        times[i] = time.perf_counter_ns() - start
    times /= 1e3
    return {"median_us": float(np.median(times)), "p99_us": float(np.percentile(times, 99)),
            "min_us": float(np.min(times)), "calls": calls}
