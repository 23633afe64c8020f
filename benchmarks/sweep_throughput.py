"""Sweep throughput: finished trials per hour of one fixed small sweep, with 1 and with 2 worker processes.

    .venv/bin/python benchmarks/sweep_throughput.py --trials 6 --processes 1 2 --repeats 1

Each measurement starts a fresh sweep folder and launches P copies of `sweep.py --space SPACE
--trials N --config BASE --pruner none` at once against that folder's one SQLite study (Optuna's
way to share a study between processes; PostgreSQL is the same for many machines). Every worker
runs trials until the study holds N finished ones, so P workers finish N or a few more; the
figure is the finished trials the study holds over the wall clock from launch to the last
worker's exit, per hour. Each worker process compiles its own trainer once (the trial
hyperparameters of the default space are traced arrays), so a trial's compile is part of its
cost. Writes benchmarks/results/sweep_throughput.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
RESULTS = os.path.join(REPO, "benchmarks", "results")


def finished_trials(folder: str) -> int:
    """Trials of the folder's study that count towards --trials, as sweep.py counts them."""
    import optuna

    from auvjax.experiments.sweep import finished_count, storage_url

    return finished_count(optuna.load_study(study_name="auvjax", storage=storage_url(folder, None)))


def measure(processes: int, trials: int, space: str, base: str, root: str) -> dict:
    folder = tempfile.mkdtemp(prefix=f"sweep_{processes}p_", dir=root)
    command = [sys.executable, os.path.join(REPO, "sweep.py"), "--space", space, "--trials", str(trials),
               "--config", base, "--pruner", "none", "--out-dir", folder]
    started = time.perf_counter()
    workers = []
    for i in range(processes):
        log = open(os.path.join(root, f"worker_{processes}p_{i}.log"), "w")  # noqa: SIM115 (closed below)
        workers.append((subprocess.Popen(command, cwd=REPO, stdout=log, stderr=subprocess.STDOUT), log))
        if i == 0 and processes > 1:
            time.sleep(2.0)  # the first worker creates the study; the others load it (creation races are retried too)
    codes = []
    for worker, log in workers:
        codes.append(worker.wait())
        log.close()
    seconds = time.perf_counter() - started
    if any(codes):
        raise SystemExit(f"a worker failed (exit codes {codes}); logs in {root}")
    done = finished_trials(folder)
    return {"processes": processes, "finished_trials": done, "wall_s": seconds,
            "trials_per_hour": 3600 * done / seconds}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=6, help="finished trials each measurement's study reaches")
    parser.add_argument("--processes", type=int, nargs="+", default=[1, 2], help="worker counts to measure")
    parser.add_argument("--repeats", type=int, default=1, help="measurements per worker count (median reported)")
    parser.add_argument("--space", default=os.path.join(REPO, "configs", "sweeps", "lr_alpha_small.yaml"))
    parser.add_argument("--config", default=os.path.join(REPO, "configs", "sweeps", "bench_small.yaml"))
    parser.add_argument("--out", default=os.path.join(RESULTS, "sweep_throughput.json"))
    args = parser.parse_args()
    root = tempfile.mkdtemp(prefix="auvjax_sweep_bench_")
    runs = []
    for _ in range(args.repeats):
        for processes in args.processes:  # interleaved, so a change of machine speed hits every count alike
            run = measure(processes, args.trials, args.space, args.config, root)
            print(f"{processes} process(es): {run['finished_trials']} trials in {run['wall_s']:.1f} s = "
                  f"{run['trials_per_hour']:.0f} trials/hour", flush=True)
            runs.append(run)
    medians = {str(p): statistics.median(r["trials_per_hour"] for r in runs if r["processes"] == p)
               for p in args.processes}
    report = {"trials": args.trials, "space": os.path.relpath(args.space, REPO),
              "config": os.path.relpath(args.config, REPO), "cpus": os.cpu_count(), "runs": runs,
              "median_trials_per_hour": medians}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(report, f, indent=2)
    os.replace(tmp, args.out)
    print(f"median trials/hour: {medians}; wrote {args.out}")
    shutil.rmtree(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
