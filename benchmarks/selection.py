"""Model selection against the test set: how good is the best-validated model, would more validation do better?

For every checkpoint of a train.py run from `--from-model` on, and every seed, this scores the
frozen policy (mean action) on (a) `--validation-episodes` episodes of another validation stream
(`--validation-seed`, disjoint from the run's own and from the test episodes) and (b) the test
episodes `evaluate.py` uses (`--test-episodes` of `--test-seed`). It then reports per seed the
model the run's own validation.csv picks, the one the larger validation picks (same rule,
`selection.best_model`), and the best test row over all checkpoints (an oracle no selection may
use), each with its test success and mean sum ||u||.

    python benchmarks/selection.py runs/default4 --from-model 2000 --json benchmarks/results/selection.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from auvjax import rollout
from auvjax.evaluation import selection
from auvjax.files import checkpoints
from auvjax.training import validation
from auvjax.training.rescoring import score_models


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("--from-model", type=int, default=0, help="score the checkpoints from this model on")
    parser.add_argument("--validation-episodes", type=int, default=1000)
    parser.add_argument("--validation-seed", type=int, default=1, help="another stream than the run's own (0)")
    parser.add_argument("--test-episodes", type=int, default=500)
    parser.add_argument("--test-seed", type=int, default=0, help="evaluate.py's default test episodes")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    models = [n for n in checkpoints.list_models(args.run_dir) if n >= args.from_model]
    tic = time.perf_counter()
    rows = score_models(args.run_dir, models, {
        "large_validation": validation.validation_keys(args.validation_episodes, args.validation_seed),
        "test": rollout.episode_keys(args.test_seed, args.test_episodes)})
    own = [row for row in selection.read_rows(os.path.join(args.run_dir, selection.VALIDATION_FILE))
           if row["model"] in models]
    test = {(row["model"], row["member"]): row for row in rows["test"]}
    report = {"run_dir": args.run_dir, "models": models, "args": vars(args), "rows": rows, "per_seed": []}
    print(f"\n{'seed':>4} | {'picked by':<28} | model | test success | test sum||u||")
    for member in sorted({row["member"] for row in own}):
        seed = next(row["seed"] for row in own if row["member"] == member)
        picks = {
            "the run's own validation": selection.best_model([r for r in own if r["member"] == member]),
            f"{args.validation_episodes} other episodes": selection.best_model(
                [r for r in rows["large_validation"] if r["member"] == member]),
            "oracle (best on test)": selection.best_model([r for r in rows["test"] if r["member"] == member]),
        }
        entry = {"seed": seed}
        for label, row in picks.items():
            scored = test[(row["model"], member)]
            entry[label] = {"model": row["model"], "test_success": scored["success"],
                            "test_mean_sum_u": scored["mean_sum_u"]}
            print(f"{seed:>4} | {label:<28} | {row['model']:>5} | {scored['success']:>11.1f}% | "
                  f"{scored['mean_sum_u']:.4e}")
        report["per_seed"].append(entry)
    report["wall_s"] = time.perf_counter() - tic
    print(f"\n{len(models)} models scored in {report['wall_s']:.0f} s; test success of all models per seed: "
          + "; ".join(f"seed {s}: max {max(r['success'] for r in rows['test'] if r['seed'] == s):.1f}%, "
                      f"median {np.median([r['success'] for r in rows['test'] if r['seed'] == s]):.1f}%"
                      for s in sorted({r['seed'] for r in rows['test']})))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
