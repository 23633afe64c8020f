"""The actor's average against its last weights, on one training: parity per seed for both.

A run trained with `sac.actor_average` > 0 validated the average of the actor's weights; its training
is the default's number for number (the average changes no update: tests/training/test_actor_average.py),
so its saved models also hold the last weights the default would have validated. This validates
those last weights at every saved model on the run's own validation episodes and reports, per seed,
the first model at the PID's validation parity (success >= the PID's, mean sum ||u|| < its) and at
-25 % (sum ||u|| < 0.75x) for both actors, with the updates and env steps each had.

    python benchmarks/last_weights.py runs/time_to_parity/actor_average --json benchmarks/results/last_weights.json

Never asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from auvjax.evaluation import selection
from auvjax.evaluation.parity import first_row
from auvjax.files import checkpoints, results
from auvjax.training import validation
from auvjax.training.rescoring import score_models


def last_weight_rows(run_dir: str) -> list[dict]:
    """Validation rows (model, member, success, mean_sum_u, env_steps, grad_steps) of each model's last weights."""
    config = checkpoints.load_config(run_dir)
    keys = validation.validation_keys(config.validation_episodes, config.validation_seed)
    scored = score_models(run_dir, checkpoints.list_models(run_dir), {"last weights": keys}, last_weights=True)
    own = {(row["model"], row["member"]): row
           for row in selection.read_rows(os.path.join(run_dir, selection.VALIDATION_FILE))}
    return [{**row, **{k: own[(row["model"], row["member"])][k] for k in ("env_steps", "grad_steps")}}
            for row in scored["last weights"]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="a train.py run folder trained with sac.actor_average > 0")
    parser.add_argument("--json", default=None, help="write the rows and the per-seed figures here")
    args = parser.parse_args(argv)
    if checkpoints.load_config(args.run_dir).sac.actor_average <= 0:
        print(f"error: {args.run_dir} was trained without sac.actor_average: its models hold no average",
              file=sys.stderr)
        return 2
    pid = json.load(open(os.path.join(args.run_dir, selection.PID_VALIDATION_FILE)))["row"]
    actors = {"average": selection.read_rows(os.path.join(args.run_dir, selection.VALIDATION_FILE)),
              "last weights": last_weight_rows(args.run_dir)}
    report = {"run_dir": args.run_dir, "pid": pid, "rows": actors, "per_seed": []}
    print(f"\n{'seed':>4} | {'actor':<12} | parity: model, updates, env steps | -25 %: model, updates, env steps")
    show = lambda r: "not reached" if r is None else f"{r['model']}, {r['grad_steps']}, {r['env_steps']}"
    for member in sorted({row["member"] for row in actors["average"]}):
        entry: dict = {"member": member}
        for name, rows in actors.items():
            mine = [row for row in rows if row["member"] == member]
            entry[name] = {"parity": first_row(mine, pid, 1.0), "minus_25": first_row(mine, pid, 0.75)}
            print(f"{member:>4} | {name:<12} | {show(entry[name]['parity']):<33} | {show(entry[name]['minus_25'])}")
        report["per_seed"].append(entry)
    if args.json:
        results.write_json_atomic(args.json, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
