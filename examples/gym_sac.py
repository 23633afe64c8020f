"""A CleanRL-style SAC (twin Q, fixed alpha) in plain JAX + optax, trained through auvjax's Gymnasium API.

Nothing here uses auvjax's own trainer: it is the loop a user of the Gymnasium API writes
(numpy replay buffer, `env.step` from Python, SAME_STEP auto-reset with `final_obs`), run on
`auvjax/Waypoint-v0`. It prints the mean return and success of the episodes that ended
in each block of steps.

    .venv/bin/python examples/gym_sac.py --num-envs 32 --total-steps 200000
"""

from __future__ import annotations

import argparse
import functools
import time

import flax.linen as nn
import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import optax

import auvjax.gym  # noqa: F401  (registers auvjax/Waypoint-v0)


class Critic(nn.Module):
    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([obs, action], -1)
        for _ in range(2):
            x = nn.relu(nn.Dense(256)(x))
        return nn.Dense(1)(x)[..., 0]


class Actor(nn.Module):
    @nn.compact
    def __call__(self, obs):
        x = obs
        for _ in range(2):
            x = nn.relu(nn.Dense(256)(x))
        return nn.Dense(6)(x), jnp.clip(nn.Dense(6)(x), -5.0, 2.0)  # mean, log std


def sample_action(actor_params, obs, key):
    """tanh-squashed Gaussian action in [-1, 1] and its log-probability."""
    mean, log_std = Actor().apply(actor_params, obs)
    pre_tanh = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    log_prob = jnp.sum(-0.5 * ((pre_tanh - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi), -1)
    action = jnp.tanh(pre_tanh)
    return action, log_prob - jnp.sum(jnp.log(1.0 - action**2 + 1e-6), -1)


@functools.partial(jax.jit, static_argnames=("optimizer",))
def update(state, batch, key, optimizer, gamma=0.99, alpha=0.025, tau=0.005):
    obs, action, reward, next_obs, terminated = batch
    next_action, next_log_prob = sample_action(state["actor"], next_obs, key)
    next_q = jnp.minimum(*(Critic().apply(p, next_obs, next_action) for p in state["target"]))
    target = reward + gamma * (1.0 - terminated) * (next_q - alpha * next_log_prob)

    def q_loss(critics):
        return sum(jnp.mean((Critic().apply(p, obs, action) - target) ** 2) for p in critics)

    def actor_loss(actor):
        new_action, log_prob = sample_action(actor, obs, jax.random.fold_in(key, 1))
        q = jnp.minimum(*(Critic().apply(p, obs, new_action) for p in state["critics"]))
        return jnp.mean(alpha * log_prob - q)

    new = dict(state)
    for name, loss in (("critics", q_loss), ("actor", actor_loss)):
        grads = jax.grad(loss)(state[name])
        updates, new[name + "_opt"] = optimizer.update(grads, state[name + "_opt"])
        new[name] = optax.apply_updates(state[name], updates)
    new["target"] = optax.incremental_update(new["critics"], state["target"], tau)
    return new


def main(args) -> None:
    envs = gymnasium.make_vec("auvjax/Waypoint-v0", num_envs=args.num_envs,
                              vectorization_mode="vector_entry_point")
    obs_dim = envs.single_observation_space.shape[0]
    key = jax.random.key(args.seed)
    key, k_actor, k1, k2 = jax.random.split(key, 4)
    obs0, act0 = jnp.zeros((1, obs_dim)), jnp.zeros((1, 6))
    critics = (Critic().init(k1, obs0, act0), Critic().init(k2, obs0, act0))
    actor = Actor().init(k_actor, obs0)
    optimizer = optax.adam(3e-4)
    state = dict(actor=actor, critics=critics, target=critics, actor_opt=optimizer.init(actor),
                 critics_opt=optimizer.init(critics))
    size = args.buffer_size
    buffer = dict(obs=np.zeros((size, obs_dim), np.float32), action=np.zeros((size, 6), np.float32),
                  reward=np.zeros(size, np.float32), next_obs=np.zeros((size, obs_dim), np.float32),
                  terminated=np.zeros(size, np.float32))
    act = jax.jit(sample_action)
    rng = np.random.default_rng(args.seed)
    obs, _ = envs.reset(seed=args.seed)
    returns, running, outcomes, written, started = [], np.zeros(args.num_envs), [], 0, time.perf_counter()
    for step in range(0, args.total_steps, args.num_envs):
        if step < args.random_steps:
            action = rng.uniform(-1.0, 1.0, (args.num_envs, 6)).astype(np.float32)
        else:
            key, k = jax.random.split(key)
            action = np.asarray(act(state["actor"], obs, k)[0])
        next_obs, reward, terminated, truncated, info = envs.step(action)
        real_next = next_obs.copy()
        for i in np.flatnonzero(terminated | truncated):  # SAME_STEP: the finished episode's last observation
            real_next[i] = info["final_obs"][i]
            returns.append(running[i] + reward[i])
            outcomes.append(bool(info["final_info"]["is_success"][i]))
            running[i] = -reward[i]
        running += reward
        rows = (np.arange(args.num_envs) + written) % size
        for name, value in (("obs", obs), ("action", action), ("reward", reward), ("next_obs", real_next),
                            ("terminated", terminated)):
            buffer[name][rows] = value
        written += args.num_envs
        obs = next_obs
        if step >= args.random_steps:
            for _ in range(args.updates_per_step):
                index = rng.integers(0, min(written, size), args.batch_size)
                batch = tuple(jnp.asarray(buffer[name][index]) for name in
                              ("obs", "action", "reward", "next_obs", "terminated"))
                key, k = jax.random.split(key)
                state = update(state, batch, k, optimizer)
        if (step // args.num_envs) % args.log_every == 0 and returns:
            print(f"step {step:>8}  {time.perf_counter() - started:7.1f} s  episodes {len(returns):>5}  "
                  f"mean return (last 50) {np.mean(returns[-50:]):9.1f}  success (last 50) "
                  f"{100 * np.mean(outcomes[-50:]):5.1f} %", flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--total-steps", type=int, default=200_000, help="env steps in all")
    parser.add_argument("--random-steps", type=int, default=5_000)
    parser.add_argument("--updates-per-step", type=int, default=1, help="gradient updates per vector step")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--buffer-size", type=int, default=300_000)
    parser.add_argument("--log-every", type=int, default=200, help="vector steps between prints")
    parser.add_argument("--seed", type=int, default=0)
    main(parser.parse_args())
