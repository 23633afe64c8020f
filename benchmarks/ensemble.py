"""An ensemble of a run's seeds measured: the mean of the members' commands, on the test episodes of an evaluation.

    .venv/bin/python benchmarks/ensemble.py runs/test_default4_tail [--json out.json]

Reads an `evaluate.py --all-seeds` folder (config.json, seeds.json, episodes.csv): the models each member
was tested with (seeds.json) act together, the command the mean of their deterministic commands on the
same observation (`auvjax.sac.actor.make_ensemble_policy`), and the ensemble flies the folder's test
episodes again (same keys, same chunks). Prints the ensemble's, each member's and the PID's failures
by kind with their exact 95 % intervals, mean Σ‖u‖ and mean steps (the members' and the PID's rows
are the test's own). The ensemble costs its member count in forward passes per step. Never asserts.
"""

from __future__ import annotations

import argparse
import csv
import json
import os

import numpy as np

from auvjax import metrics, rollout
from auvjax.config import EvalConfig, from_dict
from auvjax.evaluation import selection
from auvjax.evaluation.controllers import load_sac_model
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy
from auvjax.files import results
from auvjax.sac.actor import make_ensemble_policy, make_sac_actor_params, stack_actor_params
from auvjax.task.env import make_env_params


def recorded_row(label: str, rows: list[dict]) -> dict:
    """A controller's failures, mean sum ||u|| and steps from an evaluation's episodes.csv rows."""
    counts = {name: sum(1 for r in rows if r["outcome"] == name) for name in metrics.OUTCOMES}
    return {"controller": label, **selection.failure_columns(counts, len(rows)),
            "mean_sum_u": float(np.mean([float(r["sum_command_norm_rad_s"]) for r in rows])),
            "mean_steps": float(np.mean([int(r["steps"]) for r in rows]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="an evaluate.py --all-seeds output folder")
    parser.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    with open(os.path.join(args.folder, "config.json"), encoding="utf-8") as f:
        config = from_dict(EvalConfig, json.load(f), where=f"{args.folder}/config.json")
    with open(os.path.join(args.folder, "seeds.json"), encoding="utf-8") as f:
        tested = json.load(f)["models"]
    env_params = make_env_params(config.env)
    models = [load_sac_model(f"{m['run_dir']}:{m['model']}", m["seed_index"]) for m in tested]
    actor = stack_actor_params([make_sac_actor_params(m.params, m.batch_stats, env_params.max_command_rad_s)
                                for m in models])
    keys = rollout.episode_keys(config.seed, config.episodes)
    record = evaluate_policy(env_params, make_ensemble_policy(models[0].networks), actor, keys, config.chunk,
                             fields=HOST_FIELDS)
    outcomes = {name: int(np.sum(flags)) for name, flags in metrics.episode_outcomes(record).items()}
    steps = np.asarray(metrics.episode_length(record))
    label = "ensemble of " + ", ".join(f"seed {m['seed']} (model {m['model']})" for m in tested)
    rows = [{"controller": label, **selection.failure_columns(outcomes, len(steps)),
             "mean_sum_u": float(np.mean(np.sum(np.where(record.valid, metrics.command_norm(record), 0.0), axis=-1))),
             "mean_steps": float(np.mean(steps))}]
    with open(os.path.join(args.folder, "episodes.csv"), newline="", encoding="utf-8") as f:
        recorded = list(csv.DictReader(f))
    for name in dict.fromkeys(r["controller"] for r in recorded):  # the test's own rows, the same episodes
        rows.append(recorded_row(name, [r for r in recorded if r["controller"] == name]))
    print(f"{config.model}, {config.episodes} test episodes of seed {config.seed}")
    print("| controller | failures (kind) | rate [exact 95 %] | mean Σ‖u‖ (1e5 rad/s) | mean steps |")
    print("|---|---|---:|---:|---:|")
    for row in rows:
        print(f"| {row['controller']} | {selection.format_failures(row)} | "
              f"{100 * row['failures'] / row['episodes']:.2f} % [{row['failure_low_pct']:.2f}, "
              f"{row['failure_high_pct']:.2f}] | {row['mean_sum_u'] / 1e5:.3f} | {row['mean_steps']:.1f} |")
    if args.json:
        results.write_json_atomic(args.json, {"folder": args.folder, "model": config.model,
                                              "episodes": config.episodes, "seed": config.seed, "rows": rows})


if __name__ == "__main__":
    main()
