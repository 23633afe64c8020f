"""SAC throughput: gradient updates/s of v1, v2 and v3 at the default batch and training iterations/s.

    .venv/bin/python benchmarks/sac_throughput.py --seeds 1 4 --updates 200 --repeats 7
    .venv/bin/python benchmarks/sac_throughput.py --seeds 1 --algorithms v1 v2 v3 --no-train
    .venv/bin/python benchmarks/sac_throughput.py --config configs/thesis_code/s6_3_2_1_full.yaml --seeds 1 4

Measures, each with compile time reported apart and the median of `--repeats` timed calls:
- `update`: `--updates` jitted SAC v1 updates (value, Q, policy, Polyak) in one `lax.scan`
  on a fixed replay batch of 256, for 1 seed and vmapped over `--seeds` seeds (aggregate
  updates/s = seeds x updates / time), for auvjax's update of each of `--algorithms` (v1: Q, V,
  policy; v2: twin Q, policy; v3: v2 plus the temperature) and for the minimal hand-written v1
  in `minimal_sac.py` (the in-process baseline);
- `train`: full training iterations (env step of num_envs envs, buffer write, updates) of
  the default TrainConfig via `run_chunk`, vmapped over seeds.
All configurations of a kind are compiled first, then their timed calls take turns (round
robin), so the ratios between them are measured at the same moments of a noisy machine.
`--config` times another training config (a train.py YAML or a study preset) instead of the defaults:
its nets, batch, SAC options and, for `train`, its envs and updates per iteration (the published
code's SAC of `configs/thesis_code/`: 1 env x 1 update per iteration, batch 256).
Writes `benchmarks/results/sac_throughput.json` (`--out`). Never asserts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import minimal_sac  # benchmarks/minimal_sac.py, a sibling

from auvjax.config import TrainConfig
from auvjax.experiments.presets import preset_train_config
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.replay_buffer import example_transition
from auvjax.learning.trainer import member_params
from auvjax.sac.networks import make_networks
from auvjax.sac.update import default_hyperparams, init_sac_state, make_update
from auvjax.task.params import make_env_params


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
    """`updates` updates in one scan, vmapped over seeds; `minimal` uses benchmarks/minimal_sac.py instead."""
    env_params = make_env_params(config.env)  # the sizes of the config's vehicle
    obs_dim, action_dim = env_params.obs_dim, env_params.num_thrusters
    config = dataclasses.replace(config, sac=dataclasses.replace(config.sac, algorithm=algorithm))
    key = jax.random.key(0)
    batch = jax.tree.map(
        lambda x: jax.random.uniform(key, (config.sac.batch_size, *x.shape), minval=-1, maxval=1).astype(x.dtype),
        example_transition(obs_dim, action_dim),
    )
    if minimal:
        init, step = (lambda k: minimal_sac.init(k, obs_dim, action_dim)), minimal_sac.update
    else:
        networks = make_networks(config.sac, obs_dim, action_dim)
        update, hyperparams = make_update(config.sac, networks), default_hyperparams(config.sac)
        init = lambda k: init_sac_state(k, config.sac, obs_dim, action_dim)  # noqa: E731

        def step(state, batch, key):  # same outputs as minimal_sac.update: (state, J_Q)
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
