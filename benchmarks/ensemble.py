"""An ensemble of a run's seeds measured again on the test episodes of an earlier evaluation.

    .venv/bin/python benchmarks/ensemble.py runs/test_default4_tail [--json out.json]

Reads an `evaluate.py --all-seeds` folder (config.json, seeds.json, episodes.csv) and flies its
test episodes again (same keys, same chunks) with the seeds' models as one controller, the one
`evaluate.py --ensemble` flies (`auvjax.evaluation.controllers.load_ensemble_controller`: the
mean of the members' deterministic commands on the same observation), each member at the
model the folder tested (seeds.json). Prints the ensemble's, each member's and the PID's
failures by kind with their exact 95 % intervals, mean Σ‖u‖ and mean steps (the members' and
the PID's rows are the test's own). The ensemble costs its member count in forward passes per
step. Never asserts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

from auvjax import rollout
from auvjax.config import EvalConfig, from_dict
from auvjax.evaluation import failures
from auvjax.evaluation.controllers import load_ensemble_controller
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy
from auvjax.files import results
from auvjax.task.env import make_env_params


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
    ensemble, source = load_ensemble_controller(dataclasses.replace(config, ensemble=True), env_params)
    chosen = [(m["seed"], m["model"]) for m in source["members"]]
    if chosen != [(m["seed"], m["model"]) for m in tested]:
        raise SystemExit(f"{config.model} now selects the models {chosen}, the folder tested {tested}")
    record = evaluate_policy(env_params, ensemble.policy, ensemble.params,
                             rollout.episode_keys(config.seed, config.episodes), config.chunk, fields=HOST_FIELDS)
    label = "ensemble of " + ", ".join(f"seed {seed} (model {model})" for seed, model in chosen)
    rows = [failures.record_row(label, record), *failures.recorded_rows(args.folder)]  # then the test's own rows
    print(f"{config.model}, {config.episodes} test episodes of seed {config.seed}")
    print(failures.row_table(rows))
    if args.json:
        results.write_json_atomic(args.json, {"folder": args.folder, "model": config.model,
                                              "episodes": config.episodes, "seed": config.seed, "rows": rows})


if __name__ == "__main__":
    main()
