"""Where and how a held-out test's episodes fail: each failed episode re-rolled, classified, and drawn.

    .venv/bin/python evaluate.py --model runs/train --episodes 2000 --seed 7 --out-dir runs/test_seed7
    .venv/bin/python benchmarks/failure_analysis.py runs/test_seed7 [--out-dir runs/test_seed7/failures]

Reads the evaluate.py folder's config.json, sac_model.json (the model it tested, pinned by number)
and episodes.csv (each controller's outcome per episode), re-rolls every failed episode and a few
typical successes through the same rollout on the same keys and chunks
(`auvjax.evaluation.failures.rerun_episodes`; a re-rolled outcome that differs from episodes.csv
is reported), and classifies where and how each failed (`failures.classify`: a wall, the surface,
the floor, a timeout near or away from the sphere, a divergence; overshoots). Writes
failures.json (per controller: the failure counts with their exact 95 % interval, the classes, one
row per failed episode with the baseline's outcome on it: the PID's, or a fin vehicle's autopilot's)
and failures.png (the SAC's failed paths beside typical successes), and prints the table. Never asserts.
"""

from __future__ import annotations

import argparse
import csv
import json
import os

import numpy as np

from auvjax.evaluation import failures, selection
from auvjax.evaluation.controllers import make_controllers, mission_spec
from auvjax.files import results
from auvjax.metrics import OUTCOMES
from auvjax.task.env import make_env_params


def read_episodes(folder: str) -> dict[str, list[dict[str, str]]]:
    """episodes.csv's rows per controller label, in episode order."""
    path = os.path.join(folder, "episodes.csv")
    if not os.path.isfile(path):
        raise SystemExit(f"error: {path} not found (an evaluate.py --out-dir folder has an episodes.csv)")
    rows: dict[str, list[dict[str, str]]] = {}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            rows.setdefault(row["controller"], []).append(row)
    return rows


def typical_successes(rows: list[dict[str, str]], count: int) -> list[int]:
    """`count` successful episodes spread over the quantiles of their length (10 % to 90 %)."""
    done = sorted((int(row["steps"]), int(row["episode"])) for row in rows if row["outcome"] == "success")
    if not done:
        return []
    picks = np.linspace(0.1, 0.9, count) * (len(done) - 1)
    return sorted({done[int(round(q))][1] for q in picks})


def analyse(folder: str, out_dir: str, successes: int) -> dict:
    config = failures.folder_config(folder)
    env_params = make_env_params(config.env)
    mission = mission_spec(config, env_params)
    outcomes = read_episodes(folder)
    report: dict = {"folder": folder, "model": config.model, "seed": config.seed, "episodes": config.episodes,
                    "near_sphere_radii": failures.NEAR_SPHERE_RADII, "controllers": {}}
    figure = None
    controllers = make_controllers(config, env_params)
    baseline = controllers[0].label  # the vehicle's PID, or a fin vehicle's autopilot
    report["baseline"] = baseline
    for controller in controllers:
        rows = outcomes[controller.label]
        failed = [int(row["episode"]) for row in rows if row["outcome"] != "success"]
        shown = typical_successes(rows, successes) if controller.label != baseline else []
        records = failures.rerun_episodes(env_params, controller.policy, controller.params, config.seed,
                                          config.episodes, config.chunk, failed + shown, mission)
        counts = {name: sum(1 for row in rows if row["outcome"] == name) for name in OUTCOMES}
        classified = []
        for index in failed:
            row = {"episode": index, **failures.classify(records[index], env_params),
                   "recorded_outcome": rows[index]["outcome"],
                   **{f"baseline_{k}": outcomes[baseline][index][k] for k in ("outcome", "steps")}}
            classified.append(row)
        mismatched = [row["episode"] for row in classified if row["outcome"] != row["recorded_outcome"]]
        report["controllers"][controller.label] = {
            **selection.failure_columns(counts, len(rows)), "classes": failures.class_counts(classified),
            "rerun_outcome_differs": mismatched, "typical_successes": shown, "failed": classified}
        if controller.label != baseline:
            figure = failures.plot_failures(
                {row["episode"]: (records[row["episode"]], row["class"]) for row in classified},
                {index: records[index] for index in shown}, env_params, os.path.join(out_dir, "failures.png"),
                f"{controller.label} ({config.model}): {len(failed)} failures of {len(rows)} test episodes "
                f"(seed {config.seed}) beside {len(shown)} typical successes")
    report["figure"] = figure
    results.write_json_atomic(os.path.join(out_dir, "failures.json"), report)
    return report


def print_report(report: dict) -> None:
    baseline = report.get("baseline", "PID")
    for label, entry in report["controllers"].items():
        print(f"{label}: {selection.format_failures(entry)}, rate {100 * entry['failures'] / entry['episodes']:.2f} % "
              f"[{entry['failure_low_pct']:.2f}, {entry['failure_high_pct']:.2f}] (exact 95 %); classes "
              + ", ".join(f"{name} {n}" for name, n in entry["classes"].items() if n)
              + (f"; re-rolled outcome differs in episodes {entry['rerun_outcome_differs']}"
                 if entry["rerun_outcome_differs"] else ""))
        if not entry["failed"]:
            continue
        print("| episode | class | overshoot | closest [m] (step) | final distance [m] | last speed [m/s] | steps "
              f"| waypoint clearance surface / floor / wall [m] | from start / box edge [m] | {baseline} |")
        print("|---:|---|---|---:|---:|---:|---:|---|---|---|")
        for row in entry["failed"]:
            print(f"| {row['episode']} | {row['class']} | {'yes' if row['overshoot'] else 'no'} "
                  f"| {row['closest_m']:.1f} ({row['closest_step']}) | {row['final_distance_m']:.1f} "
                  f"| {row['final_speed_m_s']:.2f} | {row['steps']} | {row['waypoint_surface_clearance_m']:.1f} / "
                  f"{row['waypoint_floor_clearance_m']:.1f} / {row['waypoint_wall_clearance_m']:.1f} "
                  f"| {row['start_distance_m']:.1f} / {row['waypoint_box_edge_m']:.1f} "
                  f"| {row['baseline_outcome']} ({row['baseline_steps']} steps) |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="an evaluate.py output folder (config.json, episodes.csv, sac_model.json)")
    parser.add_argument("--out-dir", default=None, help="where failures.json and failures.png go (FOLDER/failures)")
    parser.add_argument("--successes", type=int, default=8, help="typical successes drawn beside the failures")
    parser.add_argument("--summary-into", metavar="FILE.json", default=None,
                        help="also put this folder's counts and classes into FILE.json, one entry per tested model "
                             "(a results summary: python -m auvjax.pages draws its failure_classes table)")
    args = parser.parse_args()
    out_dir = args.out_dir or os.path.join(args.folder, "failures")
    os.makedirs(out_dir, exist_ok=True)
    report = analyse(args.folder, out_dir, args.successes)
    print_report(report)
    print(f"wrote {os.path.join(out_dir, 'failures.json')} and {report['figure']}")
    if args.summary_into:
        summarise_into(args.summary_into, args.folder, report)
        print(f"wrote {args.summary_into}")


def summarise_into(path: str, folder: str, report: dict) -> None:
    """Put `report`'s counts and classes into the summary `path` under the model it tested (replacing its entry)."""
    with open(os.path.join(folder, "sac_model.json"), encoding="utf-8") as f:
        model = json.load(f)
    summary = {"about": "benchmarks/failure_analysis.py --summary-into on evaluate.py folders of one --member each: "
                        "every failed test episode re-rolled and classified (auvjax.evaluation.failures.classify)",
               "seeds": []}
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            summary = json.load(f)
    entry = {"seed": model["seed"], "model": model["model"], "test_seed": report["seed"],
             "baseline": report["baseline"],
             "controllers": {label: {key: value[key] for key in ("episodes", "failures", "classes",
                                                                 "rerun_outcome_differs")}
                             for label, value in report["controllers"].items()}}
    summary["seeds"] = sorted([e for e in summary["seeds"] if e["seed"] != entry["seed"]] + [entry],
                              key=lambda e: e["seed"])
    results.write_json_atomic(path, summary)


if __name__ == "__main__":
    main()
