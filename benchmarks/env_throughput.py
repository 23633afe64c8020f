"""Env-steps/s of the full task step under jit + vmap, on 1 and 2 host CPU devices.

What is timed: `--steps` control steps of `autoreset.step_autoreset_batch` (dynamics rk4 x 1 at
0.1 s, actuator and sensor noise, currents, reward, observation, auto-reset of the envs whose
episode ended) over the env batch, inside one `lax.scan` in one jit. `--compare-vmap` also
times `autoreset.step_autoreset` vmapped over the envs (a reset candidate for every env, selected
where one ended: same numbers, row "task_vmap") in the same process. The scan carry holds everything a training loop
would use (state, obs, final_obs, reward, flags, info), so nothing is dead code. Per-step
keys are split before the clock starts; actions are fixed per env (the policy is not timed).
With 2 devices the env batch is split over a mesh of the host devices (`jax.shard_map`: each
device steps and resets its own envs; there is no communication). Compile time is reported apart;
throughput is the median over `--repeats` calls, each ending with block_until_ready.

Row "task_sac": the same step without the PID's odometry, as every rollout of a policy that reads only
the observation vector runs it (the SAC's validation and test episodes; the same numbers).
Also timed: the physics alone (vmapped `vehicle.step_vehicle`) and, as the baseline, the same
physics in plain NumPy one vehicle per Python iteration (the tests' oracle
tests/oracles/numpy_reference.py, run as its own process between this one's measurements).

    .venv/bin/python benchmarks/env_throughput.py --envs 1 64 1024 4096 16384 --devices 1 2

Writes benchmarks/results/env_throughput.json and .png. Never asserts.
"""

from __future__ import annotations

import argparse
import os
import sys


def _parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024, 4096, 16384], help="env batch sizes")
    parser.add_argument("--steps", type=int, default=100, help="control steps per timed call (one lax.scan)")
    parser.add_argument("--repeats", type=int, default=7, help="timed calls per configuration (median reported)")
    parser.add_argument("--devices", type=int, nargs="+", default=[1, 2], help="host CPU device counts to shard over")
    parser.add_argument("--no-physics", action="store_true", help="skip the physics-only JAX rows")
    parser.add_argument("--compare-vmap", action="store_true",
                        help="also time the vmapped per-env autoreset.step_autoreset (row task_vmap)")
    parser.add_argument("--numpy-steps", type=int, default=300, help="steps of the NumPy baseline")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results"),
                        help="output folder for env_throughput.json / .png")
    return parser.parse_args(argv)


ARGS = _parse_args() if __name__ == "__main__" else None
# Host devices must be requested before jax is imported (benchmark scripts only, never library code).
_NUM_HOST_DEVICES = max(ARGS.devices) if ARGS else 2
_DEVICE_FLAG = f" --xla_force_host_platform_device_count={_NUM_HOST_DEVICES}"
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + _DEVICE_FLAG).strip()

import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax.sharding import Mesh, NamedSharding, PartitionSpec  # noqa: E402

from auvjax.config import EnvConfig  # noqa: E402
from auvjax.dynamics import vehicle  # noqa: E402
from auvjax.files import provenance  # noqa: E402
from auvjax.task import autoreset  # noqa: E402
from auvjax.task import env as env_lib  # noqa: E402
from auvjax.vehicles import load_vehicle  # noqa: E402

TARGET = 2e6  # env-steps/s at 4096 envs on this 2-core machine (issue); aim 1e7


def _load() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def _shardings(num_devices: int):
    """(sharded, replicated) shardings over the first `num_devices` host devices, or (None, None)."""
    if num_devices == 1:
        return None, None
    mesh = Mesh(np.array(jax.devices()[:num_devices]), ("envs",))
    return NamedSharding(mesh, PartitionSpec("envs")), NamedSharding(mesh, PartitionSpec())


def _time_calls(compiled, make_args, repeats: int) -> list[float]:
    times = []
    for i in range(repeats):
        args = make_args(i)
        jax.block_until_ready(args)
        start = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - start)
    return times


def bench_task(num_envs: int, num_devices: int, steps: int, repeats: int, per_env_vmap: bool = False,
               reads_sensors: bool = True) -> dict:
    """The full task step scanned over `steps` steps: autoreset.step_autoreset_batch, or the vmapped per-env one.

    `reads_sensors` False: the step as a policy that reads only the observation vector has it (the SAC's
    rollouts: without the PID's odometry, `env.without_unread_odometry`; row "task_sac")."""
    params = env_lib.without_unread_odometry(env_lib.make_env_params(EnvConfig()), reads_sensors)
    sharded, replicated = _shardings(num_devices)
    put = (lambda x: jax.device_put(x, sharded)) if sharded else (lambda x: x)
    vmapped = jax.vmap(autoreset.step_autoreset, in_axes=(0, 0, 0, None))
    step = vmapped if per_env_vmap else autoreset.step_autoreset_batch

    def run(carry, keys, actions, params):
        # The carry is the whole AutoResetResult, so that XLA cannot drop any of the work.
        def body(carry, step_keys):
            return step(step_keys, carry.state, actions, params), None
        return jax.lax.scan(body, carry, keys)[0]

    reset_keys = jax.random.split(jax.random.key(0), num_envs)
    obs, state = jax.vmap(env_lib.reset, in_axes=(0, None))(reset_keys, params)
    actions = jax.random.uniform(jax.random.key(1), (num_envs, 6), minval=-240.0, maxval=240.0)
    # One step outside the timing gives the carry its structure.
    first = vmapped(jax.random.split(jax.random.key(2), num_envs), state, actions, params)
    carry = put(first)
    actions = put(actions)
    step_keys = lambda i: put_keys(jax.random.split(jax.random.key(100 + i), (steps, num_envs)))
    if sharded:
        keys_sharding = NamedSharding(sharded.mesh, PartitionSpec(None, "envs"))
        put_keys = lambda k: jax.device_put(k, keys_sharding)
        params = jax.device_put(params, replicated)
        envs, keys_spec = PartitionSpec("envs"), PartitionSpec(None, "envs")
        fn = jax.jit(jax.shard_map(run, mesh=sharded.mesh, in_specs=(envs, keys_spec, envs, PartitionSpec()),
                                   out_specs=envs))
    else:
        put_keys = lambda k: k
        fn = jax.jit(run)

    start = time.perf_counter()
    compiled = fn.lower(carry, step_keys(0), actions, params).compile()
    compile_s = time.perf_counter() - start
    carry = compiled(carry, step_keys(0), actions, params)  # warm-up
    jax.block_until_ready(carry)
    keys = [step_keys(i + 1) for i in range(repeats)]
    times = _time_calls(compiled, lambda i: (carry, keys[i], actions, params), repeats)
    what = "task_vmap" if per_env_vmap else "task" if reads_sensors else "task_sac"
    return _record(what, num_envs, num_devices, steps, compile_s, times)


def bench_physics(num_envs: int, num_devices: int, steps: int, repeats: int) -> dict:
    """The physics alone: vmapped vehicle.step_vehicle (rk4 x 1, 0.1 s) with a fixed current."""
    params = load_vehicle("rexrov2").physics
    sharded, replicated = _shardings(num_devices)
    step = jax.vmap(vehicle.step_vehicle, in_axes=(None, 0, 0, None, None, None, None))

    def run(state, actions, current, params):
        body = lambda s, _: (step(params, s, actions, current, 0.1, 1, "rk4"), None)
        return jax.lax.scan(body, state, None, length=steps)[0]

    z = np.zeros((num_envs, 6), np.float32)
    state = vehicle.VehicleState.from_arrays(z + np.array([0, 0, -20, 0, 0, 0], np.float32), z, z)
    actions = jax.random.uniform(jax.random.key(1), (num_envs, 6), minval=-240.0, maxval=240.0)
    current = jnp.array([0.3, 0.1, 0.0])
    if sharded:
        state, actions = jax.device_put((state, actions), sharded)
        current, params = jax.device_put((current, params), replicated)
        fn = jax.jit(run, out_shardings=sharded)
    else:
        fn = jax.jit(run)
    start = time.perf_counter()
    compiled = fn.lower(state, actions, current, params).compile()
    compile_s = time.perf_counter() - start
    state = compiled(state, actions, current, params)
    jax.block_until_ready(state)
    times = _time_calls(compiled, lambda i: (state, actions, current, params), repeats)
    return _record("physics", num_envs, num_devices, steps, compile_s, times)


def _record(what, num_envs, num_devices, steps, compile_s, times) -> dict:
    median = statistics.median(times)
    return {
        "what": what, "num_envs": num_envs, "devices": num_devices, "steps": steps,
        "compile_s": round(compile_s, 3), "median_s": median, "min_s": min(times), "times_s": times,
        "env_steps_per_s": num_envs * steps / median, "env_steps_per_s_best": num_envs * steps / min(times),
    }


def bench_numpy(steps: int, repeats: int = 3) -> dict:
    """The same physics in plain float64 NumPy, one vehicle per Python iteration (the oracle's own timing)."""
    oracle = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "oracles", "numpy_reference.py")
    done = subprocess.run([sys.executable, oracle, "--steps", str(steps), "--repeats", str(repeats)],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def _plot(rows, numpy_row, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    styles = {("task", 1): "o-", ("task", 2): "s-", ("task_sac", 1): "^-", ("task_sac", 2): "v-",
              ("task_vmap", 1): "o-.", ("task_vmap", 2): "s-.",
              ("physics", 1): "o--", ("physics", 2): "s--"}
    labels = {"task": "full task step", "task_sac": "full task step without the PID's odometry (the SAC's)",
              "task_vmap": "full task step, per-env vmap reset", "physics": "physics only"}
    for (what, devices), style in styles.items():
        sel = sorted((r for r in rows if r["what"] == what and r["devices"] == devices), key=lambda r: r["num_envs"])
        if sel:
            ax.plot([r["num_envs"] for r in sel], [r["env_steps_per_s"] for r in sel], style,
                    label=f"{labels[what]}, {devices} device{'s' * (devices > 1)}")
    ax.axhline(numpy_row["env_steps_per_s"], color="gray", ls=":", label="NumPy physics, 1 vehicle/iteration")
    ax.axhline(TARGET, color="red", ls=":", lw=1, label="target 2 M/s at 4096 envs")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("parallel envs")
    ax.set_ylabel("env-steps / s (median)")
    ax.set_title(f"auvjax env throughput, rk4 x 1 @ 0.1 s, float32, jax {jax.__version__}, {os.cpu_count()} CPU cores")
    ax.title.set_fontsize(9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(args) -> None:
    os.makedirs(args.out, exist_ok=True)
    meta = {
        "jax": jax.__version__, "jaxlib": getattr(jax.lib, "__version__", None) or jax.__version__,
        "backend": jax.default_backend(), "devices": [str(d) for d in jax.devices()],
        "dtype": str(jnp.zeros(()).dtype), "x64": bool(jax.config.jax_enable_x64),
        "python": platform.python_version(), "numpy": np.__version__, "cpu": provenance.cpu_info(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""), "load_average_start": _load(),
        "integrator": "rk4", "substeps": 1, "control_dt": 0.1,
        "command": "python " + " ".join([os.path.relpath(__file__)] + sys.argv[1:]),
    }
    try:
        meta["git_commit"] = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                            cwd=os.path.dirname(__file__)).stdout.strip()
    except OSError:
        pass
    print(f"jax {meta['jax']} on {meta['cpu'].get('model')} ({os.cpu_count()} cores), devices {meta['devices']}")
    rows = []
    for num_envs in args.envs:
        for num_devices in args.devices:
            if num_envs % num_devices:
                continue
            kinds = [bench_task, lambda *a: bench_task(*a, reads_sensors=False)]
            kinds += [lambda *a: bench_task(*a, per_env_vmap=True)] if args.compare_vmap else []
            kinds += [] if args.no_physics else [bench_physics]
            for bench in kinds:
                row = bench(num_envs, num_devices, args.steps, args.repeats)
                rows.append(row)
                print(f"{row['what']:8s} envs={num_envs:6d} devices={num_devices} compile={row['compile_s']:6.2f}s "
                      f"median={row['median_s'] * 1e3:9.2f}ms  {row['env_steps_per_s'] / 1e6:8.3f} M env-steps/s "
                      f"(best {row['env_steps_per_s_best'] / 1e6:.3f})", flush=True)
    numpy_row = bench_numpy(args.numpy_steps)
    print(f"numpy    1 vehicle per iteration: {numpy_row['env_steps_per_s']:.0f} steps/s")
    for row in rows:
        row["ratio_to_numpy"] = row["env_steps_per_s"] / numpy_row["env_steps_per_s"]
    meta["load_average_end"] = _load()
    result = {"meta": meta, "rows": rows, "numpy_baseline": numpy_row, "target_env_steps_per_s_at_4096": TARGET}
    with open(os.path.join(args.out, "env_throughput.json"), "w") as f:
        json.dump(result, f, indent=1)
    _plot(rows, numpy_row, os.path.join(args.out, "env_throughput.png"))
    print(f"wrote {os.path.join(args.out, 'env_throughput.json')} and .png")


if __name__ == "__main__":
    main(ARGS)
