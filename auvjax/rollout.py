"""The one rollout: a `lax.scan` of an env and a policy, vmapped over episodes.

SAC, the PID, `evaluate.py` and the benchmarks all use it. Steps after an episode ended are
still computed (fixed shapes) but the env state is frozen there and `valid` is False.
Two policies rolled out with the same key see the same waypoints, start yaws, currents and
noise draws: every random number of a step comes from that step's key alone (paired episodes).
With a `missions.MissionSpec` an episode is a mission of several waypoints (`auvjax.task.missions`);
without one it is the direct task, a mission of one leg.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from auvjax.policies.base import Policy
from auvjax.task import env as env_lib
from auvjax.task import missions
from auvjax.types import Array, Key


@struct.dataclass
class RolloutRecord:
    """Per-step record of one episode [T, ...] (or a batch [B, T, ...])."""

    position: Array  # (T, 3) true world position after each step [m]
    euler: Array  # (T, 3) true roll, pitch, yaw after each step [rad]
    command: Array  # (T, 6) the controller's command as the thrusters took it (env-clipped) [rad/s]
    reward: Array  # (T,)
    terminated: Array  # (T,) bool
    truncated: Array  # (T,) bool
    is_success: Array  # (T,) bool: the active waypoint was reached (the mission's last: the episode succeeded)
    is_collision: Array  # (T,) bool
    is_diverged: Array  # (T,) bool
    distance: Array  # (T,) true distance to the waypoint after each step [m]
    valid: Array  # (T,) bool: the step belongs to the episode (not after its end)
    leg: Array  # (T,) int32: index of the waypoint the step flew to (0 without a mission)
    waypoint: Array  # (3,) the last (the episode's) waypoint [m]
    start_position: Array  # (3,) [m]
    waypoints: Array  # (M, 3) the mission's waypoints, padded with the last ((1, 3) without a mission) [m]
    num_legs: Array  # () int32: legs of the mission (1 without one)
    tick_commands: Array | None = None  # (T, K, 6) of a policy acting K > 1 times a step (`command`: the last) [rad/s]


@struct.dataclass
class _Carry:
    env_state: env_lib.EnvState
    obs: env_lib.Observation
    policy_carry: object
    is_alive: Array  # () bool
    leg: Array  # () int32: the active waypoint's index


def rollout(env_params: env_lib.EnvParams, policy: Policy, policy_params: Any, key: Key,
            num_steps: int, mission: missions.MissionSpec | None = None) -> RolloutRecord:
    """Run one episode of at most `num_steps` steps from `reset(key_reset)`; a mission if one is given.

    A policy that does not read `obs.sensors` runs without the controller's odometry (the same numbers, a
    cheaper step: `env.without_unread_odometry`)."""
    env_params = env_lib.without_unread_odometry(env_params, policy.reads_sensors)
    key_reset, key_steps = jax.random.split(key)
    obs, state = env_lib.reset(key_reset, env_params)
    if mission is None:
        plan = missions.single(state.waypoint)
    else:
        plan = missions.build(mission, key_reset, state, env_params)
        state = missions.start(state, plan)
        obs = env_lib.observe(state, env_params)
    step_keys = jax.random.split(key_steps, (num_steps, 2))

    def one_step(carry: _Carry, xs: tuple[Array, Array]):
        keys, step = xs
        key_policy, key_env = keys[0], keys[1]
        if policy.ticks_per_step == 1:
            command, policy_carry = policy.act(policy_params, carry.policy_carry, carry.obs, key_policy)
            stepped = env_lib.step(key_env, carry.env_state, command, env_params)
        else:
            act = lambda c, o, tick: policy.act(policy_params, c, o, jax.random.fold_in(key_policy, tick))
            stepped, policy_carry, tick_commands = env_lib.step_ticked(
                key_env, carry.env_state, carry.obs, act, carry.policy_carry, policy.ticks_per_step, env_params)
        leg = carry.leg
        if mission is not None:
            stepped, leg = missions.advance(stepped, carry.leg, plan, env_params)
            stepped = missions.out_of_time(stepped, step, mission)
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(carry.is_alive, a, b), new, old)
        eta, _, _ = stepped.state.vehicle.arrays()
        info = stepped.info
        record = dict(
            position=eta[:3], euler=eta[3:], command=info.command, reward=stepped.reward, terminated=stepped.terminated,
            truncated=stepped.truncated, is_success=info.is_success, is_collision=info.is_collision,
            is_diverged=info.is_failed, distance=stepped.state.distance,
            valid=carry.is_alive, leg=carry.leg,
        )
        if policy.ticks_per_step > 1:
            record["tick_commands"] = tick_commands
        next_carry = _Carry(
            env_state=keep(stepped.state, carry.env_state),
            obs=keep(stepped.obs, carry.obs),
            policy_carry=keep(policy_carry, carry.policy_carry),
            is_alive=carry.is_alive & ~(stepped.terminated | stepped.truncated),
            leg=jnp.where(carry.is_alive, leg, carry.leg),
        )
        return next_carry, record

    carry = _Carry(env_state=state, obs=obs, policy_carry=policy.init_carry(policy_params, obs),
                   is_alive=jnp.asarray(True), leg=jnp.zeros((), jnp.int32))
    _, steps = jax.lax.scan(one_step, carry, (step_keys, jnp.arange(num_steps)))
    return RolloutRecord(waypoint=plan.waypoints[plan.num_legs - 1], start_position=state.start_position,
                         waypoints=plan.waypoints, num_legs=plan.num_legs, **steps)


def rollout_batch(env_params: env_lib.EnvParams, policy: Policy, policy_params: Any, keys: Key,
                  num_steps: int, mission: missions.MissionSpec | None = None) -> RolloutRecord:
    """`rollout` vmapped over a batch of episode keys -> record with leading axis B."""
    return jax.vmap(rollout, in_axes=(None, None, None, 0, None, None))(env_params, policy, policy_params, keys,
                                                                        num_steps, mission)


def episode_keys(seed: int, num_episodes: int) -> Key:
    """The keys of test episodes 0..N-1 of a seed; episode i's key does not depend on N."""
    base = jax.random.key(seed)
    return jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.arange(num_episodes))
