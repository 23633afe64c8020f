"""Env-steps/s through the Gymnasium adapter (auvjax.gym) against the native jitted step, in one process.

Rows, for each N of --envs (fixed actions per env; the policy is not timed):
- gym_vector: `WaypointVectorEnv.step` called from Python, N envs per call (one jitted call,
  then the host copies of obs, rewards, flags and infos, and the SAME_STEP info dicts).
- gym_single (N = 1 only): `WaypointEnv.step`, with `reset()` where an episode ends.
- native_scan: the adapter's own jitted step (`auvjax.gym.step_envs`, the same numbers) run
  --steps times inside one `lax.scan`: no Python, no host copies. The ratio gym / native is
  the cost of the Gymnasium API.
Compile time is reported apart (the first call); throughput is the median of --repeats timed
blocks of --steps steps.

    .venv/bin/python benchmarks/gym_throughput.py --envs 1 64 1024

Writes benchmarks/results/gym_throughput.json. Never asserts.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from auvjax import gym as auvjax_gym
from auvjax.files.provenance import package_versions
from auvjax.files.results import write_json_atomic


def _parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024], help="env batch sizes N")
    parser.add_argument("--steps", type=int, default=200, help="steps per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per row (median reported)")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results"),
                        help="output folder for gym_throughput.json")
    return parser.parse_args(argv)


def _row(what: str, num_envs: int, steps: int, compile_s: float, seconds: list[float]) -> dict:
    rates = [num_envs * steps / s for s in seconds]
    row = dict(what=what, num_envs=num_envs, steps=steps, compile_s=round(compile_s, 3),
               env_steps_per_s_median=statistics.median(rates), env_steps_per_s_all=rates)
    rate = row["env_steps_per_s_median"]
    print(f"{what:<12} N={num_envs:<5} compile {compile_s:6.2f} s   {rate:>12,.0f} env-steps/s")
    return row


def _time_python(what: str, env, action, steps: int, repeats: int) -> dict:
    """Compile (first reset and step) apart, then `repeats` blocks of `steps` Python calls of env.step."""
    is_single = isinstance(env, auvjax_gym.WaypointEnv)
    start = time.perf_counter()
    env.reset(seed=0)
    env.step(action)
    compile_s = time.perf_counter() - start
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if is_single and (terminated or truncated):  # the vector env resets itself
                env.reset()
        seconds.append(time.perf_counter() - start)
    return _row(what, 1 if is_single else env.num_envs, steps, compile_s, seconds)


def bench_vector(num_envs: int, steps: int, repeats: int) -> dict:
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (num_envs, 6)).astype(np.float32)
    return _time_python("gym_vector", auvjax_gym.WaypointVectorEnv(num_envs), actions, steps, repeats)


def bench_single(steps: int, repeats: int) -> dict:
    return _time_python("gym_single", auvjax_gym.WaypointEnv(), np.full(6, 0.2, np.float32), steps, repeats)


def bench_native(num_envs: int, steps: int, repeats: int) -> dict:
    vec = auvjax_gym.WaypointVectorEnv(num_envs)
    vec.reset(seed=0)
    actions = jnp.asarray(np.random.default_rng(0).uniform(-0.3, 0.3, (num_envs, 6)), jnp.float32)

    @functools.partial(jax.jit, donate_argnums=(0,))
    def run(envs):
        def one(carry, _):
            envs, total = carry
            envs, reward, terminated, truncated, info, final = auvjax_gym.step_envs(envs, actions, vec.params, True)
            # Everything the Python API hands out feeds the carry, so none of it is dead code.
            total = total + reward + terminated + truncated + info["distance"] + final.sum(-1)
            return (envs, total), None
        (envs, total), _ = jax.lax.scan(one, (envs, jnp.zeros(num_envs)), None, length=steps)
        return envs, total

    start = time.perf_counter()
    compiled = run.lower(vec._envs).compile()
    compile_s = time.perf_counter() - start
    envs = vec._envs
    envs, total = compiled(envs)
    jax.block_until_ready(total)
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        envs, total = compiled(envs)
        jax.block_until_ready(total)
        seconds.append(time.perf_counter() - start)
    return _row("native_scan", num_envs, steps, compile_s, seconds)


def main(args) -> None:
    rows = []
    for num_envs in args.envs:
        if num_envs == 1:
            rows.append(bench_single(args.steps, args.repeats))
        rows.append(bench_vector(num_envs, args.steps, args.repeats))
        rows.append(bench_native(num_envs, args.steps, args.repeats))
        gym_rate, native_rate = rows[-2]["env_steps_per_s_median"], rows[-1]["env_steps_per_s_median"]
        print(f"  N={num_envs}: gym_vector / native_scan = {gym_rate / native_rate:.2f}")
    os.makedirs(args.out, exist_ok=True)
    path = write_json_atomic(os.path.join(args.out, "gym_throughput.json"),
                             dict(rows=rows, args=vars(args), versions=package_versions(),
                                  cpu_count=os.cpu_count()))
    print(f"wrote {path}")


if __name__ == "__main__":
    main(_parse_args())
