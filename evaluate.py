"""Evaluate controllers on paired test episodes of the waypoint task (any vehicle file) (docs/task.md §6).

Runs the PID and, with `--model`, a SAC of a train.py run (seed `--member`, mean action unless
`--stochastic`) on `--episodes` episodes sharing waypoints, start yaws, currents and noise, prints
the study's metric table (PID | SAC) and writes config.json, versions.json, metrics.json,
metrics.csv, episodes.csv and the example episode's figures (all controllers in each) into
`--out-dir`. `--model RUN_DIR` loads the seed's best model on the run's validation (highest
validation success, ties broken by the lower mean sum ||u||, then the earlier model; read from
RUN_DIR/validation.csv), `RUN_DIR:N` model N and `RUN_DIR:latest` the newest checkpoint.
`--all-seeds` evaluates every member's model on the same episodes (a member is a seed, or a seed
of a `--grid` setting; `--member I` picks member I), prints one column per member and each
metric's mean across seeds with its 95 % bootstrap interval next to the PID (per grid setting),
and writes them to seeds.json and seeds.csv. `--ensemble` flies the run's seeds as one controller, one
more column "SAC ensemble": on each observation every seed's model (as --model selects it for each)
computes its command and the mean is sent (a forward pass per seed and step); ensemble.json names the
models. `--mission fixed|random|decompose` flies every episode as a mission of several waypoints (a
list, random legs, or the episode's waypoint split every --leg-length m, thesis §6.5, docs/task.md §7):
the table is then per mission (success = last waypoint reached), a per-leg table follows, legs.csv
holds it, and the figures draw every waypoint's sphere. With --model the env defaults to the training
run's env; `--config PRESET.yaml` (when given) and then flags override it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from auvjax.cli import fail, parse_config, run_script
from auvjax.config import ConfigError, EvalConfig


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line, run the evaluation, print the table; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    base = None
    model = _model_flag(argv)
    if model is not None and "-h" not in argv and "--help" not in argv:
        from auvjax.config import to_dict
        from auvjax.evaluation.controllers import parse_model_spec
        from auvjax.files import checkpoints

        try:  # the training env (the same for every model of a run) is the default env of the evaluation
            run_dir, selector = parse_model_spec(model)
            stored = checkpoints.load_config(run_dir, selector if isinstance(selector, int) else None)
            base = {"env": to_dict(stored.env)}
        except (ConfigError, checkpoints.CheckpointError) as error:
            fail(str(error))
    config = parse_config(EvalConfig, argv, prog="evaluate.py", description=__doc__, base=base)
    from auvjax.evaluation.paired import CONFIDENCE, run_evaluation  # after parsing, so --help does not wait for JAX
    from auvjax.files.checkpoints import CheckpointError

    try:
        result = run_evaluation(config)
    except (ConfigError, CheckpointError) as error:
        fail(str(error))
    print(result["table"])
    if "legs_table" in result:
        print(f"\nPer leg ({config.mission} missions)\n{result['legs_table']}")
    if config.all_seeds:
        seeds = len(result["settings"][0]["members"])
        per = " per grid setting" if len(result["settings"]) > 1 else ""
        print(f"\nSAC across {seeds} seeds{per}: mean and {100 * CONFIDENCE:g} % percentile-bootstrap interval\n"
              f"{result['seeds_table']}")
    timing = ", ".join(f"{label} {seconds:.1f} s" for label, seconds in result["seconds"].items())
    print(f"\n{config.episodes} paired episodes ({timing}); wrote {len(result['files'])} files to {config.out_dir}")
    return 0


def _model_flag(argv: Sequence[str]) -> str | None:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--model", default=None)
    return pre.parse_known_args(list(argv))[0].model


if __name__ == "__main__":
    run_script(main, "stopped (Ctrl-C): nothing was published (an evaluation folder appears whole or not at all)")
