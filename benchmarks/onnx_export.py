"""How close the exported ONNX actor is to the JAX actor, and how long one onnxruntime inference takes.

Usage: .venv/bin/python benchmarks/onnx_export.py [--json benchmarks/results/onnx_export.json]

For each network shape (hidden sizes, batch norm, algorithm; `--shapes` names a subset) a run folder
of random weights is built by `auvjax.export.random_run.make_run`, exported with
`auvjax.export.to_onnx`, and compared on 1000 observations the PID met in real episodes (4 envs,
1000 steps, every 4th; `--steps`) with evaluate.py's actor; beside it, how far a second XLA program
of the same actor (export.py's batched call) is from evaluate.py's. Differences are fractions of
max_command_rad_s (the tolerance's measure) and, elementwise, relative to |u| >= 1 % of it. Then one
single-observation inference of the 256 x 256 exports is timed (`check.time_inference`: median of
`--calls` 2000 calls after a tenth as many). Never asserts.

`make_run`'s run folder (its module docstring) is the cheapest one evaluate.py reads;
tests/export/test_export.py builds its run folders with it, and `random_run.evaluate_commands` is the
reference there too.
"""

from __future__ import annotations

import argparse
import os
import tempfile

import jax

from auvjax.config import EnvConfig, SacConfig
from auvjax.export import check, to_onnx
from auvjax.export.random_run import ENV, evaluate_commands, make_run
from auvjax.files import results
from auvjax.task.env import make_env_params

SHAPES = [((), False, "v1"), ((), True, "v1"), ((16,), False, "v1"), ((16,), True, "v1"), ((24, 24, 24), False, "v1"),
          ((24, 24, 24), True, "v1"), ((256, 256), False, "v1"), ((256, 256), True, "v1"), ((16, 16), True, "v3")]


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
    obs = check.baseline_observations(make_env_params(ENV), jax.random.key(7), 4, args.steps, every=4)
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
