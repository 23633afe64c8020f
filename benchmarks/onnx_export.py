"""How close the exported ONNX actor is to the JAX actor, and how long one onnxruntime inference takes.

Usage: .venv/bin/python benchmarks/onnx_export.py [--json benchmarks/results/onnx_export.json]

For each network shape (hidden sizes, batch norm, algorithm; `--shapes` names a subset) a run folder
of random weights is built by `make_run`, exported with `auvjax.export.to_onnx`, and compared on
1000 observations the PID met in real episodes (4 envs, 1000 steps, every 4th; `--steps`) with
evaluate.py's actor; beside it, how far a second XLA program of the same actor (export.py's batched
call) is from evaluate.py's. Differences are fractions of max_command_rad_s (the tolerance's
measure) and, elementwise, relative to |u| >= 1 % of it. Then one single-observation inference of
the 256 x 256 exports is timed (`check.time_inference`: median of `--calls` 2000 calls after a
tenth as many). Never asserts.

`make_run`'s run folder is the cheapest one evaluate.py reads: the trainer's state shape of a tiny
config (zeros), its policy network replaced by random weights (N(0, 2/fan_in): commands spread over
tens of rad/s, some near the limit) and, with batch norm, running statistics as training leaves them
(each norm's input mean and variance over the recorded observations, perturbed a little), saved by
`checkpoints.save` as models 4 and 8 with a validation.csv that makes model 4 member 0's best and
model 8 member 1's. tests/export/test_export.py builds its run folders with it, and `evaluate_commands`
is the reference there too.
"""

from __future__ import annotations

import argparse
import dataclasses
import operator
import os
import tempfile

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.config import EnvConfig, EvalConfig, SacConfig, TrainConfig
from auvjax.evaluation import controllers, selection
from auvjax.export import check, to_onnx
from auvjax.files import checkpoints, results
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.task import observations
from auvjax.task.env import make_env_params
from auvjax.task.observations import Observation

ENV = EnvConfig(max_steps=200)
MODELS = (4, 8)
SHAPES = [((), False, "v1"), ((), True, "v1"), ((16,), False, "v1"), ((16,), True, "v1"), ((24, 24, 24), False, "v1"),
          ((24, 24, 24), True, "v1"), ((256, 256), False, "v1"), ((256, 256), True, "v1"), ((16, 16), True, "v3")]


def _random_policy(policy, rng):
    """Weights ~ N(0, 2/fan_in), biases ~ N(0, 0.01), batch-norm scales U[0.5, 2] (leading axis: the members)."""
    def fill(path, leaf):
        name = jax.tree_util.keystr(path)
        if "kernel" in name:
            value = rng.standard_normal(leaf.shape) * np.sqrt(2.0 / leaf.shape[1])
        elif "scale" in name:
            value = rng.uniform(0.5, 2.0, leaf.shape)
        else:
            value = 0.1 * rng.standard_normal(leaf.shape)
        return value.astype(np.float32)

    return jax.tree_util.tree_map_with_path(fill, policy)


def _running_statistics(policy, layers, slope, obs, rng):
    """Batch-norm statistics as training leaves them: each norm's input mean and variance over `obs` (float64
    forward pass of one member), each perturbed a little (mean + 0.1 std N(0, 1), var x U[0.8, 1.25])."""
    stats, x = {}, obs.astype(np.float64)

    def normalise(h, layer):
        mean, var = h.mean(axis=0), h.var(axis=0)
        stats[layer] = {"mean": (mean + 0.1 * np.sqrt(var) * rng.standard_normal(mean.shape)).astype(np.float32),
                        "var": (var * rng.uniform(0.8, 1.25, var.shape)).astype(np.float32)}
        return (h - mean) / np.sqrt(var + 1e-5) * policy[layer]["scale"] + policy[layer]["bias"]

    x = normalise(x, "input_norm")
    for i in range(layers):
        x = normalise(x @ policy[f"hidden_{i}"]["kernel"] + policy[f"hidden_{i}"]["bias"], f"hidden_norm_{i}")
        x = np.where(x >= 0, x, slope * x)
    return stats


def make_run(out, sac, obs=None, env=ENV, seed=0):
    """A two-member run folder of random weights with models 4 and 8 (module docstring); returns its TrainConfig.

    With batch norm the running statistics come from `obs` (observations of `env`).
    """
    config = TrainConfig(num_seeds=2, num_envs=2, updates_per_iteration=1, learning_starts=32, random_steps=32,
                         total_episodes=8, iterations_per_chunk=10, checkpoint_episodes=MODELS, validation_episodes=4,
                         env=env, sac=dataclasses.replace(sac, batch_size=32, buffer_size=512), out_dir=str(out))
    trainer = make_study_trainer(config)
    state = jax.tree.map(lambda s: np.zeros(s.shape, s.dtype), jax.eval_shape(jax.vmap(trainer.init), jnp.arange(2)))
    rng = np.random.default_rng(seed)
    thrusters = make_env_params(env).num_thrusters
    scale = np.asarray(observations.input_scale(env.observation, sac.input_length_scale, thrusters))
    for n in MODELS:
        policy = _random_policy(state.sac.params.policy, rng)
        stats = state.sac.batch_stats.policy
        if sac.batch_norm:
            members = [jax.tree.map(operator.itemgetter(m), policy) for m in range(2)]
            per_member = [_running_statistics(member, len(sac.hidden_sizes), sac.leaky_relu_slope, obs * scale, rng)
                          for member in members]
            stats = jax.tree.map(lambda *leaves: np.stack(leaves), *per_member)
        sac_state = state.sac.replace(params=state.sac.params.replace(policy=policy),
                                      batch_stats=state.sac.batch_stats.replace(policy=stats))
        checkpoints.save(str(out), state.replace(sac=sac_state), {"episodes_min": n, "seeds": [0, 1],
                                                                  "episodes": [n, n]}, config)
    rows = [{"model": n, "member": m, "seed": m, "success": 100.0 if (n == 4) == (m == 0) else 50.0,
             "collision": 0.0, "diverged": 0.0, "timeout": 0.0, "mean_steps": 100.0, "mean_sum_u": 1.0,
             "env_steps": 0, "grad_steps": 0, "wall_time_s": 0.0} for n in MODELS for m in (0, 1)]
    results.write_csv_atomic(os.path.join(out, selection.VALIDATION_FILE), rows)
    return config


def evaluate_commands(model, member, obs, env=ENV):
    """What evaluate.py's SAC commands [rad/s] for each observation: its Controller's act, vmapped."""
    env_params = make_env_params(env)
    sac, _ = controllers.load_sac_controller(EvalConfig(model=model, member=member, env=env), env_params)
    # The SAC reads only the vector of an Observation (sac/actor.py).
    act = lambda vector: sac.policy.act(sac.params, None, Observation(vector, None, None, None), jax.random.key(0))[0]
    return np.asarray(jax.jit(jax.vmap(act))(jnp.asarray(obs)))



def shape_name(hidden: tuple[int, ...], batch_norm: bool, algorithm: str) -> str:
    """A shape's name for --shapes: '24x24x24', '256x256+bn', '16x16+bn-v3', 'linear' (no hidden layer)."""
    return ("x".join(map(str, hidden)) or "linear") + ("+bn" if batch_norm else "") + (
        "" if algorithm == "v1" else f"-{algorithm}")


def main() -> None:
    names = [shape_name(*shape) for shape in SHAPES]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shapes", nargs="+", choices=names, default=names, metavar="SHAPE",
                        help=f"the network shapes compared (default all: {', '.join(names)})")
    parser.add_argument("--steps", type=int, default=1000, help="steps of the 4 PID envs whose every 4th "
                                                                "observation is compared")
    parser.add_argument("--calls", type=int, default=2000, help="timed inferences of each 256 x 256 export")
    parser.add_argument("--json", default=None, help="also write the rows and the machine to this file")
    args = parser.parse_args()
    obs = check.pid_observations(make_env_params(ENV), jax.random.key(7), 4, args.steps, every=4)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for i, (hidden, batch_norm, algorithm) in enumerate(SHAPES):
            if shape_name(hidden, batch_norm, algorithm) not in args.shapes:
                continue
            run = os.path.join(folder, f"run{i}")
            env = EnvConfig() if hidden == (256, 256) else ENV
            make_run(run, SacConfig(hidden_sizes=hidden, batch_norm=batch_norm, algorithm=algorithm), obs, env=env)
            model, path, _ = to_onnx.export_actor(f"{run}:8", 1, os.path.join(folder, f"actor{i}.onnx"))
            session = check.make_session(path)
            reference = evaluate_commands(f"{run}:8", 1, obs)
            ours = check.command_errors(check.onnx_commands(session, obs), reference, 240.0)
            jax_again = check.command_errors(check.jax_commands(model, obs), reference, 240.0)
            row = {"hidden_sizes": list(hidden), "batch_norm": batch_norm, "algorithm": algorithm,
                   "onnx_full_scale": ours["full_scale"], "onnx_relative": ours["relative"],
                   "jax_program_full_scale": jax_again["full_scale"], "jax_program_relative": jax_again["relative"]}
            if hidden == (256, 256):
                row["timing"] = check.time_inference(session, obs[0], args.calls, max(1, args.calls // 10))
            rows.append(row)
            timing = f", median {row['timing']['median_us']:.1f} us" if "timing" in row else ""
            print(f"{list(hidden)!s:14} bn={batch_norm!s:5} {algorithm}: onnx {ours['full_scale']:.1e} of full scale "
                  f"(relative {ours['relative']:.1e}), second JAX program {jax_again['full_scale']:.1e} "
                  f"(relative {jax_again['relative']:.1e}){timing}")
    if args.json:
        results.write_json_atomic(args.json, {"rows": rows, "versions": to_onnx.export_versions(),
                                              "load_average": os.getloadavg()})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
