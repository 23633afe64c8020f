"""SAC throughput: gradient updates/s of v1, v2 and v3 at the default batch and training iterations/s.

    .venv/bin/python benchmarks/sac_throughput.py --seeds 1 4 --updates 200 --repeats 7
    .venv/bin/python benchmarks/sac_throughput.py --seeds 1 --algorithms v1 v2 v3 --no-train
    .venv/bin/python benchmarks/sac_throughput.py --config configs/thesis_code/s6_3_2_1_full.yaml --seeds 1 4

Measures, each with compile time reported apart and the median of `--repeats` timed calls:
- `update`: `--updates` jitted SAC v1 updates (value, Q, policy, Polyak) in one `lax.scan`
  on a fixed replay batch of 256, for 1 seed and vmapped over `--seeds` seeds (aggregate
  updates/s = seeds x updates / time), for auvjax's update of each of `--algorithms` (v1: Q, V,
  policy; v2: twin Q, policy; v3: v2 plus the temperature) and for the minimal hand-written v1
  below (`minimal_update`, the in-process baseline);
- `train`: full training iterations (env step of num_envs envs, buffer write, updates) of
  the default TrainConfig via `run_chunk`, vmapped over seeds.
All configurations of a kind are compiled first, then their timed calls take turns (round
robin), so the ratios between them are measured at the same moments of a noisy machine.
`--config` times another training config (a train.py YAML or a study preset) instead of the defaults:
its nets, batch, SAC options and, for `train`, its envs and updates per iteration (the published
code's SAC of `configs/thesis_code/`: 1 env x 1 update per iteration, batch 256).
Writes `benchmarks/results/sac_throughput.json` (`--out`). Never asserts.

The minimal SAC v1 update is plain jax.numpy: no flax, no config, no diagnostics: weights are (W, b)
tuples, and the three gradients are taken separately, each loss drawing its own fresh policy action
(the textbook reading of Haarnoja et al., 2018, Algorithm 1). Same sizes and hyperparameters as
auvjax's defaults (2 x 256 leaky-ReLU hidden layers, Adam 3e-4, gamma 0.99,
alpha 0.025, tau 0.005), so `updates/s(auvjax) / updates/s(minimal)` measured in one process is the
overhead, or gain, of the library's update.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import optax

from auvjax.config import TrainConfig
from auvjax.experiments.presets import preset_train_config
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.replay_buffer import example_transition
from auvjax.learning.trainer import member_params
from auvjax.sac.networks import make_networks
from auvjax.sac.update import default_hyperparams, init_sac_state, make_update
from auvjax.task.params import make_env_params

# -- the minimal hand-written SAC v1 (module docstring) --------------------------------------------

HIDDEN, INIT, SLOPE = 256, 3e-3, 0.01
LR, GAMMA, ALPHA, TAU = 3e-4, 0.99, 0.025, 0.005
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_LOG_SQRT_2PI, _LOG_2 = 0.5 * math.log(2 * math.pi), math.log(2.0)
_adam = optax.adam(LR)


def _mlp_init(key, sizes):
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
        key, kw, kb = jax.random.split(key, 3)
        layers.append((jax.random.uniform(kw, (fan_in, fan_out), minval=-INIT, maxval=INIT),
                       jax.random.uniform(kb, (fan_out,), minval=-INIT, maxval=INIT)))
    return layers


def _mlp(layers, x):
    for w, b in layers[:-1]:
        x = jax.nn.leaky_relu(x @ w + b, SLOPE)
    w, b = layers[-1]
    return x @ w + b


def minimal_init(key, obs_dim: int, action_dim: int) -> dict:
    """Policy, Q, V, target V (= V) and three Adam states."""
    k_pi, k_q, k_v = jax.random.split(key, 3)
    pi = _mlp_init(k_pi, [obs_dim, HIDDEN, HIDDEN, 2 * action_dim])
    q = _mlp_init(k_q, [obs_dim + action_dim, HIDDEN, HIDDEN, 1])
    v = _mlp_init(k_v, [obs_dim, HIDDEN, HIDDEN, 1])
    return {"pi": pi, "q": q, "v": v, "v_target": v,
            "opt_pi": _adam.init(pi), "opt_q": _adam.init(q), "opt_v": _adam.init(v)}


def _sample(pi, obs, key):
    mean, log_std = jnp.split(_mlp(pi, obs), 2, axis=-1)
    log_std = jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)
    x = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    log_prob = jnp.sum(-0.5 * ((x - mean) * jnp.exp(-log_std)) ** 2 - log_std - _LOG_SQRT_2PI, -1)
    log_prob -= jnp.sum(2.0 * (_LOG_2 - x - jax.nn.softplus(-2.0 * x)), -1)
    return jnp.tanh(x), log_prob


def _q(q, obs, action):
    return _mlp(q, jnp.concatenate([obs, action], -1))[:, 0]


def minimal_update(state: dict, batch, key) -> tuple[dict, jax.Array]:
    """One SAC v1 step on a Transition batch; returns the new state and J_Q."""
    key_v, key_pi = jax.random.split(key)

    def value_loss(v):
        action, log_pi = _sample(state["pi"], batch.obs, key_v)
        target = jax.lax.stop_gradient(_q(state["q"], batch.obs, action) - ALPHA * log_pi)
        return 0.5 * jnp.mean((_mlp(v, batch.obs)[:, 0] - target) ** 2)

    def q_loss(q):
        not_done = 1.0 - batch.terminated.astype(jnp.float32)
        target = batch.reward + GAMMA * not_done * _mlp(state["v_target"], batch.next_obs)[:, 0]
        return 0.5 * jnp.mean((_q(q, batch.obs, batch.action) - target) ** 2)

    def policy_loss(pi):
        action, log_pi = _sample(pi, batch.obs, key_pi)
        return jnp.mean(ALPHA * log_pi - _q(state["q"], batch.obs, action))

    def step(params, loss, opt_state):
        value, grads = jax.value_and_grad(loss)(params)
        updates, opt_state = _adam.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, value

    v, opt_v, _ = step(state["v"], value_loss, state["opt_v"])
    q, opt_q, j_q = step(state["q"], q_loss, state["opt_q"])
    pi, opt_pi, _ = step(state["pi"], policy_loss, state["opt_pi"])
    v_target = optax.incremental_update(v, state["v_target"], TAU)
    return {"pi": pi, "q": q, "v": v, "v_target": v_target, "opt_pi": opt_pi, "opt_q": opt_q, "opt_v": opt_v}, j_q


# -- the measurements ------------------------------------------------------------------------------


def _compile(fn, args):
    """(compiled, compile seconds) of a jitted fn, run once as a warm-up."""
    start = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(*args))
    return compiled, compile_s


def _round_robin(prepared: list[tuple], repeats: int) -> list[list[float]]:
    """Times `repeats` calls of each (compiled, args, row) in turn, so a change of machine load hits all alike."""
    times = [[] for _ in prepared]
    for _ in range(repeats):
        for i, (compiled, args, _) in enumerate(prepared):
            start = time.perf_counter()
            jax.block_until_ready(compiled(*args))
            times[i].append(time.perf_counter() - start)
    return times


def prepare_update(config: TrainConfig, seeds: int, updates: int, minimal: bool = False,
                   algorithm: str = "v1") -> tuple:
    """`updates` updates in one scan, vmapped over seeds; `minimal` uses `minimal_update` instead."""
    env_params = make_env_params(config.env)  # the sizes of the config's vehicle
    obs_dim, action_dim = env_params.obs_dim, env_params.num_thrusters
    config = dataclasses.replace(config, sac=dataclasses.replace(config.sac, algorithm=algorithm))
    key = jax.random.key(0)
    batch = jax.tree.map(
        lambda x: jax.random.uniform(key, (config.sac.batch_size, *x.shape), minval=-1, maxval=1).astype(x.dtype),
        example_transition(obs_dim, action_dim),
    )
    if minimal:
        init, step = (lambda k: minimal_init(k, obs_dim, action_dim)), minimal_update
    else:
        networks = make_networks(config.sac, obs_dim, action_dim)
        update, hyperparams = make_update(config.sac, networks), default_hyperparams(config.sac)
        init = lambda k: init_sac_state(k, config.sac, networks)  # noqa: E731

        def step(state, batch, key):  # same outputs as minimal_update: (state, J_Q)
            state, metrics = update(state, batch, key, hyperparams)
            return state, metrics.q_loss
    states = jax.vmap(init)(jax.random.split(key, seeds))

    def run(state, keys):
        return jax.lax.scan(lambda s, k: step(s, batch, k), state, keys)[1]

    keys = jax.vmap(lambda k: jax.random.split(k, updates))(jax.random.split(jax.random.key(1), seeds))
    compiled, compile_s = _compile(jax.jit(jax.vmap(run)), (states, keys))
    row = {"impl": "minimal" if minimal else f"auvjax {algorithm}", "algorithm": algorithm, "seeds": seeds,
           "updates_per_call": updates, "batch_size": config.sac.batch_size, "compile_s": compile_s}
    if not minimal:
        row.update(hidden_sizes=list(config.sac.hidden_sizes), policy_gradient=config.sac.policy_gradient)
    return compiled, (states, keys), row


def update_row(row: dict, times: list[float]) -> dict:
    median = statistics.median(times)
    return dict(row, times_s=times, updates_per_s_aggregate=row["seeds"] * row["updates_per_call"] / median,
                updates_per_s_per_seed=row["updates_per_call"] / median)


def prepare_train(config: TrainConfig, seeds: int) -> tuple:
    """`run_chunk` of the trainer, vmapped over seeds, from a state past learning_starts."""
    trainer = make_study_trainer(config)
    states = jax.jit(jax.vmap(trainer.init))(jnp.arange(seeds))
    # One MemberParams per seed, as train.py passes them.
    hyperparams = jax.tree.map(lambda x: jnp.broadcast_to(x, (seeds,)), member_params(config))
    # Past learning_starts, so every timed iteration runs its updates.
    warm = jax.jit(jax.vmap(trainer.run_chunk))
    while int(jnp.min(states.env_steps)) < config.learning_starts:
        states, _ = warm(states, hyperparams)
    # The whole (state, metrics) is returned so that XLA cannot drop any of the work.
    compiled, compile_s = _compile(jax.jit(jax.vmap(trainer.run_chunk)), (states, hyperparams))
    row = {"seeds": seeds, "num_envs": config.num_envs, "updates_per_iteration": config.updates_per_iteration,
           "iterations_per_call": config.iterations_per_chunk, "compile_s": compile_s}
    return compiled, (states, hyperparams), row


def train_row(row: dict, times: list[float]) -> dict:
    median = statistics.median(times)
    iterations, seeds = row["iterations_per_call"], row["seeds"]
    return dict(row, times_s=times, iterations_per_s_per_seed=iterations / median,
                env_steps_per_s_aggregate=seeds * iterations * row["num_envs"] / median,
                updates_per_s_aggregate=seeds * iterations * row["updates_per_iteration"] / median)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 4], help="seed counts to vmap over")
    parser.add_argument("--updates", type=int, default=200, help="updates per timed call")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per figure (median reported)")
    parser.add_argument("--iterations", type=int, default=100, help="training iterations per timed call")
    parser.add_argument("--algorithms", nargs="+", default=["v1"], choices=["v1", "v2", "v3"],
                        help="auvjax SAC variants whose updates are timed (sac.algorithm)")
    parser.add_argument("--no-train", action="store_true", help="skip the training-iteration rows")
    parser.add_argument("--config", default=None, help="a train.py YAML or study preset to time instead of the "
                        "defaults (e.g. configs/thesis_code/s6_3_2_1_full.yaml)")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "sac_throughput.json"))
    args = parser.parse_args()
    base = TrainConfig() if args.config is None else preset_train_config(Path(args.config))
    train_config = dataclasses.replace(base, iterations_per_chunk=args.iterations,
                                       sac=dataclasses.replace(base.sac, buffer_size=100_000))
    results = {"jax": jax.__version__, "device": str(jax.devices()[0]), "platform": platform.platform(),
               "cpu_count": os.cpu_count(), "dtype": "float32", "batch_size": base.sac.batch_size,
               "config": args.config,
               "command": "python " + " ".join([os.path.relpath(__file__)] + sys.argv[1:]),
               "load_average_start": list(os.getloadavg()), "update": [], "train": []}
    # All configurations of a kind are compiled first and then timed in turn (round robin), so
    # the ratios (auvjax / minimal, 4 seeds / 1 seed) compare calls made at the same moments.
    variants = [(True, "v1")] + [(False, algorithm) for algorithm in args.algorithms]
    prepared = [prepare_update(base, seeds, args.updates, minimal, algorithm)
                for seeds in args.seeds for minimal, algorithm in variants]
    for (_, _, row), times in zip(prepared, _round_robin(prepared, args.repeats), strict=True):
        row = update_row(row, times)
        results["update"].append(row)
        print(f"update  {row['impl']:10s} seeds={row['seeds']}: {row['updates_per_s_aggregate']:8.1f} updates/s "
              f"aggregate ({row['updates_per_s_per_seed']:.1f} per seed), compile {row['compile_s']:.1f} s", flush=True)
    del prepared
    prepared = [] if args.no_train else [prepare_train(train_config, seeds) for seeds in args.seeds]
    for (_, _, row), times in zip(prepared, _round_robin(prepared, args.repeats), strict=True):
        row = train_row(row, times)
        results["train"].append(row)
        print(f"train   seeds={row['seeds']}: {row['iterations_per_s_per_seed']:8.1f} iterations/s per seed, "
              f"{row['env_steps_per_s_aggregate']:.0f} env-steps/s and {row['updates_per_s_aggregate']:.0f} "
              f"updates/s aggregate, compile {row['compile_s']:.1f} s", flush=True)
    results["load_average_end"] = list(os.getloadavg())
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(results, f, indent=1)
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
