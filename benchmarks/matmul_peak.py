"""What the SAC update can reach on this machine: its FLOP count and the matmul rate at its shapes.

    .venv/bin/python benchmarks/matmul_peak.py

Prints XLA's FLOP count of one SAC v1 update (batch 256, default networks) and the GFLOP/s of
a chain of `--chain` (200) float32 matmuls at the update's layer shape (256 x 256 @ 256 x 256),
the same vmapped over 4 seeds (a batched matmul), and one large shape for reference (a tenth of
the chain). Median of `--repeats` (7) calls each. Never asserts.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp

from auvjax.config import TrainConfig
from auvjax.learning.replay_buffer import example_transition
from auvjax.sac.networks import make_networks
from auvjax.sac.update import default_hyperparams, init_sac_state, make_update

ACTION_DIM = 6  # the RexROV 2's thrusters: train.py's default vehicle


def update_flops(obs_dim: int = 23) -> float:
    config = TrainConfig().sac
    networks = make_networks(config, obs_dim, ACTION_DIM)
    update = make_update(config, networks)
    state = init_sac_state(jax.random.key(0), config, networks)
    batch = jax.tree.map(lambda x: jnp.zeros((config.batch_size, *x.shape), x.dtype),
                         example_transition(obs_dim, ACTION_DIM))
    cost = jax.jit(update).lower(state, batch, jax.random.key(1), default_hyperparams(config)).compile().cost_analysis()
    return (cost[0] if isinstance(cost, list) else cost)["flops"]


def matmul_gflops(rows: int, inner: int, cols: int, seeds: int | None = None, chain: int = 200,
                  repeats: int = 7) -> float:
    """GFLOP/s of `chain` dependent (rows x inner) @ (inner x cols) matmuls (inner == cols), per seed if batched."""
    shape = (rows, inner) if seeds is None else (seeds, rows, inner)
    # Entries 1 / inner keep every product at exactly 1.0 (no underflow to slow denormals).
    w = jnp.full(shape[:-2] + (inner, cols), 1.0 / inner)
    mm = (lambda x, w: x @ w) if seeds is None else (lambda x, w: jnp.einsum("sbi,sio->sbo", x, w))
    fn = jax.jit(lambda a, w: jax.lax.fori_loop(0, chain, lambda i, x: mm(x, w), a))
    a = jnp.ones(shape)
    fn(a, w).block_until_ready()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn(a, w).block_until_ready()
        times.append(time.perf_counter() - start)
    return chain * 2 * (seeds or 1) * rows * inner * cols / statistics.median(times) / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chain", type=int, default=200, help="dependent matmuls per timed call")
    parser.add_argument("--repeats", type=int, default=7, help="timed calls per shape (median reported)")
    args = parser.parse_args()
    chain, repeats = args.chain, args.repeats
    print(f"SAC v1 update, batch 256: {update_flops() / 1e6:.0f} MFLOP (XLA cost analysis)")
    print(f"256x256 @ 256x256:              {matmul_gflops(256, 256, 256, None, chain, repeats):6.0f} GFLOP/s")
    print(f"4 seeds x (256x256 @ 256x256):  {matmul_gflops(256, 256, 256, 4, chain, repeats):6.0f} GFLOP/s")
    print(f"2048x1024 @ 1024x1024:          {matmul_gflops(2048, 1024, 1024, None, max(1, chain // 10), repeats):6.0f} "
          "GFLOP/s")


if __name__ == "__main__":
    main()
