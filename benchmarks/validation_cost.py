"""Wall-clock cost of one validation (train.py's per-checkpoint check) at the default network size.

Usage: .venv/bin/python benchmarks/validation_cost.py [--episodes 2000] [--seeds 1 4] [--repeats 3]

--episodes defaults to train.py's validation_episodes. For each seed count S, the seed-vmapped
validator (`auvjax.training.validation.make_sac_validate`, mean action, the default env's 1000-step
episodes, each scanned to its end whatever its outcome) is compiled ahead of time, then run `--repeats`
times on freshly initialised SAC params of S seeds; compile and the median steady-state time are
printed separately (block_until_ready through the host copy of the stats). The PID's row on the
same episodes is timed once (compile included). Never asserts.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax

from auvjax.config import EnvConfig, SacConfig, TrainConfig
from auvjax.sac.networks import init_variables, make_networks
from auvjax.task.env import make_env_params
from auvjax.training import validation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=TrainConfig().validation_episodes)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    env_params = make_env_params(EnvConfig())
    networks = make_networks(SacConfig(), env_params.obs_dim, env_params.num_thrusters)
    keys = validation.validation_keys(args.episodes)
    print(f"jax {jax.__version__}, {jax.devices()}, {args.episodes} episodes of {env_params.max_steps} steps")
    tic = time.perf_counter()
    validation.baseline_stats_row(env_params, keys)
    print(f"PID: {time.perf_counter() - tic:.1f} s (compile included)")
    for num_seeds in args.seeds:
        params, stats = jax.vmap(lambda key: init_variables(key, networks))(
            jax.random.split(jax.random.key(0), num_seeds))
        tic = time.perf_counter()
        validate = jax.jit(validation.make_sac_validate(env_params, networks, keys)).lower(params, stats).compile()
        compile_s = time.perf_counter() - tic
        times = []
        for _ in range(args.repeats):
            tic = time.perf_counter()
            validation.stats_rows(validate(params, stats))
            times.append(time.perf_counter() - tic)
        print(f"{num_seeds} seed(s): compile {compile_s:.1f} s, validation median {statistics.median(times):.2f} s "
              f"(runs {', '.join(f'{t:.2f}' for t in times)}), {statistics.median(times) / num_seeds:.2f} s per seed")


if __name__ == "__main__":
    main()
