"""Where the time of one auto-reset step goes: each part timed alone in its own `lax.scan`.

    .venv/bin/python benchmarks/env_breakdown.py --envs 4096 --steps 100 --repeats 7

Parts (1 device, default task config, fixed random actions):
- full: `autoreset.step_autoreset_batch` (what env_throughput.py times);
- step from uniforms: the vmapped `env.step_from_uniforms` on precomputed uniforms (no draws, no reset);
- draws: the step's uniforms alone (`random_numbers.step_uniforms`: 39 per env, and the odometry's 26
  more with the default controller_sensors "odometry");
- physics: the vmapped `vehicle.step_vehicle` alone (rk4 x 1, 0.1 s, fixed current).
Prints the median ms per control step of each part. Never asserts.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import jax
import jax.numpy as jnp

from auvjax.config import EnvConfig
from auvjax.dynamics import vehicle
from auvjax.task import autoreset, env, random_numbers


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=4096, help="env batch size")
    parser.add_argument("--steps", type=int, default=100, help="control steps per timed call")
    parser.add_argument("--repeats", type=int, default=7, help="timed calls per part (median reported)")
    args = parser.parse_args()
    n, params = args.envs, env.make_env_params(EnvConfig())
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)
    actions = jax.random.uniform(jax.random.key(1), (n, 6), minval=-240.0, maxval=240.0)
    # A step's uniforms as env.step draws them: with the odometry's own when the controller reads it.
    draw = jax.vmap(functools.partial(random_numbers.step_uniforms, is_odometry=params.controller_sensors == "odometry",
                                      num_actions=params.num_thrusters))
    uniforms = draw(jax.random.split(jax.random.key(2), n))
    current = jnp.array([0.3, 0.1, 0.0])

    # Each body returns a carry that depends on all of its work, so nothing is dead code.
    def full(carry, keys):
        out = autoreset.step_autoreset_batch(keys, carry[0], actions, params)
        return (out.state, out.obs.vector + out.final_obs.vector, out.reward), None

    def step_from_uniforms(carry, keys):
        out = jax.vmap(env.step_from_uniforms, in_axes=(0, 0, 0, None))(uniforms, carry[0], actions, params)
        return (out.state, out.obs.vector, out.reward), None

    def draws_only(carry, keys):
        u = draw(keys)
        return (carry[0], carry[1] + u[:, :carry[1].shape[1]], carry[2] + u[:, -1]), None

    def physics(carry, keys):
        moved = jax.vmap(vehicle.step_vehicle, in_axes=(None, 0, 0, None, None, None, None))(
            params.vehicle.physics, carry[0].vehicle, actions, current, params.control_dt, 1, "rk4")
        return (carry[0].replace(vehicle=moved), carry[1], carry[2]), None

    parts = {"full": full, "step from uniforms": step_from_uniforms, "draws": draws_only, "physics": physics}
    compiled = {name: jax.jit(lambda c, k, body=body: jax.lax.scan(body, c, k)[0]) for name, body in parts.items()}
    start = (state, obs.vector, jnp.zeros(n))
    carries = {name: jax.block_until_ready(fn(start, jax.random.split(jax.random.key(3), (args.steps, n))))
               for name, fn in compiled.items()}
    times = {name: [] for name in parts}
    for repeat in range(args.repeats):  # parts alternate, so a change of machine load hits all alike
        keys = jax.block_until_ready(jax.random.split(jax.random.key(10 + repeat), (args.steps, n)))
        for name, fn in compiled.items():
            tic = time.perf_counter()
            carries[name] = jax.block_until_ready(fn(carries[name], keys))
            times[name].append(time.perf_counter() - tic)
    for name, t in times.items():
        median = statistics.median(t)
        rate = n * args.steps / median / 1e6
        print(f"{name:20s} {median / args.steps * 1e3:7.3f} ms/step  ({rate:.2f} M env-steps/s)")


if __name__ == "__main__":
    main()
