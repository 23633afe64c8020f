"""When the seeds of a run, flown as one controller, meet train.py's stop rule: the ensemble at every checkpoint.

    .venv/bin/python benchmarks/ensemble_curve.py runs/default4_tail [--json out.json]

For every checkpoint of a train.py run (each milestone's models of all members), the ensemble of
`evaluate.py --ensemble` (the mean of the members' deterministic commands) flies the run's own
validation episodes (`train.validation_episodes` of `train.validation_seed`, the ones the stop
rule reads) and is reduced as a member's validation is (`auvjax.training.validation`). Prints per
model the ensemble's failures by kind, its mean Σ‖u‖ against the PID's (validation_pid.json) and
whether it meets the failure bar (`parity.meets`: no more failures than the PID, at most
`train.stop_energy_ratio` of its Σ‖u‖), next to each member's row from validation.csv; then the
model at which the ensemble, and each member, first met the bar `train.stop_patience` times in a
row, with its updates and env steps per seed. Validation episodes choose nothing here: this is
the cost at which an ensemble-based stop would have ended the run. Never asserts.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import jax

from auvjax.config import EvalConfig
from auvjax.evaluation import parity, selection
from auvjax.evaluation.controllers import load_ensemble_controller
from auvjax.files import checkpoints, provenance, results
from auvjax.task.env import make_env_params
from auvjax.training import validation

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="a train.py run folder with several seeds")
    parser.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    config = checkpoints.load_config(args.run_dir)
    env_params = make_env_params(config.env)
    keys = validation.validation_keys(config.validation_episodes, config.validation_seed)
    with open(os.path.join(args.run_dir, selection.PID_VALIDATION_FILE), encoding="utf-8") as f:
        pid = selection.with_failure_columns(json.load(f)["row"], config.validation_episodes)
    members = selection.read_rows(os.path.join(args.run_dir, selection.VALIDATION_FILE))
    ratio = config.stop_energy_ratio or parity.BAR_RATIO
    validate = jax.jit(validation.validate_policy, static_argnums=1)  # one compile: the policy is cached
    rows = []
    for model in checkpoints.list_models(args.run_dir):
        ensemble, _ = load_ensemble_controller(EvalConfig(model=f"{args.run_dir}:{model}", env=config.env),
                                               env_params)
        stats = validate(env_params, ensemble.policy, jax.tree.map(lambda x: x[None], ensemble.params), keys)
        mine = [r for r in members if r["model"] == model]
        row = {"model": model, **validation.stats_rows(stats)[0], "grad_steps": mine[0]["grad_steps"] if mine else None,
               "env_steps": mine[0]["env_steps"] if mine else None,
               "member_failures": [r["failures"] for r in sorted(mine, key=lambda r: r["member"])]}
        row["meets"] = parity.meets(row, pid, ratio, failure_bar=True)
        rows.append(row)
        alone = ", ".join(f"{r['failures']} ({r['mean_sum_u'] / pid['mean_sum_u']:.2f} x)" for r in mine)
        energy = row["mean_sum_u"] / pid["mean_sum_u"]
        verdict = " (meets the bar)" if row["meets"] else ""
        print(f"model {model}: ensemble {selection.format_failures(row)}, {energy:.3f} x the PID's sum||u||{verdict}; "
              f"members {alone}", flush=True)
    patience = config.stop_patience
    done = {"ensemble": parity.first_row(rows, pid, ratio, failure_bar=True, patience=patience)}
    for member in sorted({r["member"] for r in members}):
        done[f"member {member}"] = parity.first_row([r for r in members if r["member"] == member], pid, ratio,
                                                    failure_bar=True, patience=patience)
    print(f"\nPID: {selection.format_failures(pid)}, sum||u|| {pid['mean_sum_u']:.4g}; the bar: at most its failures "
          f"and {ratio:g} x its sum||u||, {patience} validation(s) in a row")
    for name, row in done.items():
        print(f"{name}: " + ("never" if row is None else
                             f"model {row['model']}, {row['grad_steps']:,} updates, {row['env_steps']:,} env steps"))
    if args.json:
        results.write_json_atomic(args.json, {"run_dir": args.run_dir, "commit": provenance.git_commit(REPO),
                                              "cpu": provenance.cpu_info(), "pid": pid, "energy_ratio": ratio,
                                              "patience": patience, "rows": rows,
                                              "done": {k: v and dict(v) for k, v in done.items()}})


if __name__ == "__main__":
    main()
