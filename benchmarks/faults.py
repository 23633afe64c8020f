"""Fault injection: SIGKILL train.py and evaluate.py at random moments, rerun, compare bit for bit.

Training: one uninterrupted reference run, then the same run killed again and again, continued
each time with `--resume` (the first launch without it), until `--kills` kills have landed (a
launch that outlives its kill finishes its copy, which is compared, and a fresh copy goes on). Half the kills come from
outside at a random moment of the launch (start-up and compile, a chunk, a metric-file append,
a validation, a checkpoint); the other half inside a file write: the launch kills itself just
before its k-th `os.rename`/`os.replace` (orbax's and auvjax's checkpoint renames, the atomic
JSON/CSV writers, the checkpoint pruning), with k drawn over about one checkpoint's worth of
renames. The killed run must then end with exactly the reference's files and states: every
checkpoint's state checksum (meta.json sha256 of every array), episodes.csv, losses.csv,
validation.csv (its wall_time_s column aside) and summary.json's counts
(`auvjax.files.run_compare.compare_training`, which the under-load tracks use too).

Evaluation: a reference `evaluate.py`, then evaluations into another folder killed the same
way; after every kill the folder must be absent or the complete reference set (never a mix),
and the final rerun must equal the reference file for file (config.json's out_dir aside).

    python benchmarks/faults.py --kills 20 --json benchmarks/results/faults.json

Under load (`--under-load` runs benchmarks/faults_under_load.py with the other options): a 4-seed default training, a
2-worker sweep with a worker killed mid-trial, and a study.py run interrupted and restarted, all at
once on the same cores; each checked for nothing lost and nothing counted twice.

    python benchmarks/faults.py --under-load --json benchmarks/results/faults_under_load.json

Exit code 0 when every comparison holds, 1 otherwise. Runs on CPU; a launch's JAX start-up and
compile (about 10-20 s) dominates its cost.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

from auvjax.files.run_compare import checkpoint_sums, compare_training

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Runs a script as __main__ after wrapping os.rename / os.replace: with AUVJAX_FAULT_AT_WRITE=k
# the process SIGKILLs itself just before its k-th call; AUVJAX_FAULT_COUNT_FILE receives the
# number of calls at exit (for the reference run).
_WRAPPER = r"""
import atexit, os, runpy, signal, sys
kill_at = int(os.environ.get("AUVJAX_FAULT_AT_WRITE", "0"))
calls = [0]
def _wrap(function):
    def wrapped(*args, **kwargs):
        calls[0] += 1
        if calls[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return function(*args, **kwargs)
    return wrapped
os.rename, os.replace = _wrap(os.rename), _wrap(os.replace)
count_file = os.environ.get("AUVJAX_FAULT_COUNT_FILE")
if count_file:
    atexit.register(lambda: open(count_file, "w").write(str(calls[0])))
script, sys.argv = sys.argv[1], sys.argv[1:]
runpy.run_path(script, run_name="__main__")
"""

TRAIN_ARGS = ["--config", "configs/train_smoke.yaml", "--total-episodes", "60", "--checkpoint-episodes",
              *[str(n) for n in range(10, 61, 10)], "--validation-episodes", "8"]
EVAL_ARGS = ["--episodes", "24", "--chunk", "8", "--max-steps", "100"]


def _launch(script: str, args: list[str], kill_at_write: int = 0, count_file: str | None = None) -> subprocess.Popen:
    env = {**os.environ, "AUVJAX_FAULT_AT_WRITE": str(kill_at_write), "JAX_PLATFORMS": "cpu"}
    if count_file:
        env["AUVJAX_FAULT_COUNT_FILE"] = count_file
    return subprocess.Popen([sys.executable, "-c", _WRAPPER, script, *args], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _reference(script: str, args: list[str], count_file: str) -> tuple[float, int]:
    """(wall seconds, renames) of one uninterrupted launch."""
    tic = time.perf_counter()
    process = _launch(script, args, count_file=count_file)
    _, err = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"reference {script} failed ({process.returncode}): {err.strip()[-2000:]}")
    return time.perf_counter() - tic, int(open(count_file).read())


def _kill_once(script: str, args: list[str], mode: str, rng: random.Random, seconds: float,
               writes: int) -> dict[str, Any]:
    """One launch killed by `mode` ('time': from outside after a random delay; 'write': at its k-th rename)."""
    kill_at = rng.randint(1, max(1, writes)) if mode == "write" else 0
    delay = rng.uniform(0.0, seconds) if mode == "time" else None
    process = _launch(script, args, kill_at_write=kill_at)
    if delay is not None:
        try:
            process.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGKILL)
    _, err = process.communicate()
    killed = process.returncode == -signal.SIGKILL
    if not killed and process.returncode != 0:
        raise SystemExit(f"{script} {' '.join(args)} failed ({process.returncode}): {err.strip()[-2000:]}")
    return {"mode": mode, "delay_s": delay, "kill_at_write": kill_at or None, "killed": killed}


def _eval_files(folder: str) -> dict[str, bytes]:
    files = {}
    for root, _, names in os.walk(folder):
        for name in names:
            path = os.path.join(root, name)
            data = open(path, "rb").read()
            if name == "config.json":  # names its own out_dir
                data = json.dumps({k: v for k, v in json.loads(data).items() if k != "out_dir"}).encode()
            files[os.path.relpath(path, folder)] = data
    return files


def run_training_faults(work: str, kills: int, rng: random.Random) -> dict[str, Any]:
    """Kill faulted copies of the reference run until `kills` kills have landed; compare every finished copy.

    A launch that is not killed (a time kill drawn after the launch's end, or a k beyond its
    renames) finishes its run: that copy is compared with the reference and the next kills go to
    a fresh copy; after the last kill the copy in progress is resumed to its end and compared.
    """
    reference = os.path.join(work, "train_reference")
    ref_seconds, writes = _reference("train.py", [*TRAIN_ARGS, "--out-dir", reference],
                                     os.path.join(work, "train_writes"))
    models = len(checkpoint_sums(reference))
    per_checkpoint = max(1, round(1.5 * writes / max(1, models)))
    log, copies, problems = [], [], []
    run = os.path.join(work, "train_faulted_0")
    tic = time.perf_counter()

    def finish(copy: str) -> None:
        copies.append(copy)
        problems.extend(f"{os.path.basename(copy)}: {p}" for p in compare_training(reference, copy))

    while sum(k["killed"] for k in log) < kills:
        resume = ["--resume"] if os.path.isdir(run) else []
        mode = "time" if sum(k["killed"] for k in log) % 2 == 0 else "write"
        log.append({"copy": len(copies), **_kill_once("train.py", [*TRAIN_ARGS, "--out-dir", run, *resume], mode,
                                                      rng, ref_seconds, per_checkpoint)})
        print(f"train launch {len(log)}: {log[-1]}", flush=True)
        if not log[-1]["killed"]:  # the launch ran the copy to its end
            finish(run)
            run = os.path.join(work, f"train_faulted_{len(copies)}")
    if os.path.isdir(run):
        final = _launch("train.py", [*TRAIN_ARGS, "--out-dir", run, "--resume"])
        _, err = final.communicate()
        if final.returncode != 0:
            raise SystemExit(f"the final resume failed ({final.returncode}): {err.strip()[-2000:]}")
        finish(run)
    return {"reference_s": ref_seconds, "reference_renames": writes, "checkpoints": models,
            "kills": log, "killed": sum(k["killed"] for k in log), "copies_compared": len(copies),
            "faulted_s": time.perf_counter() - tic, "identical": not problems, "problems": problems}


def run_evaluation_faults(work: str, kills: int, rng: random.Random) -> dict[str, Any]:
    reference, run = os.path.join(work, "eval_reference"), os.path.join(work, "eval_faulted")
    ref_seconds, writes = _reference("evaluate.py", [*EVAL_ARGS, "--out-dir", reference],
                                     os.path.join(work, "eval_writes"))
    expected = _eval_files(reference)
    log, problems = [], []
    tic = time.perf_counter()
    while sum(k["killed"] for k in log) < kills:
        mode = "time" if sum(k["killed"] for k in log) % 2 == 0 else "write"
        log.append(_kill_once("evaluate.py", [*EVAL_ARGS, "--out-dir", run], mode, rng, ref_seconds, writes))
        seen = _eval_files(run) if os.path.isdir(run) else None
        if seen is not None and seen != expected:
            problems.append(f"after launch {len(log)} the folder held a mixed or partial set: {sorted(seen)}")
        print(f"eval launch {len(log)}: {log[-1]}", flush=True)
    final = _launch("evaluate.py", [*EVAL_ARGS, "--out-dir", run])
    _, err = final.communicate()
    if final.returncode != 0:
        raise SystemExit(f"the final evaluation failed ({final.returncode}): {err.strip()[-2000:]}")
    if _eval_files(run) != expected:
        problems.append("the final evaluation differs from the reference")
    leftovers = [name for name in os.listdir(work) if name.startswith(".eval_faulted.")]
    if leftovers:
        problems.append(f"leftover staging folders: {leftovers}")
    return {"reference_s": ref_seconds, "reference_renames": writes, "kills": log,
            "killed": sum(k["killed"] for k in log), "faulted_s": time.perf_counter() - tic,
            "identical": not problems, "problems": problems}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=20, help="SIGKILLs of the training run (default 20)")
    parser.add_argument("--eval-kills", type=int, default=None, help="SIGKILLs of the evaluation (default: --kills)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill moments")
    parser.add_argument("--work-dir", default="runs/faults", help="scratch folder (emptied first)")
    parser.add_argument("--json", default=None, help="write the report here")
    parser.add_argument("--under-load", action="store_true",
                        help="instead: the training, sweep and study faults at once: benchmarks/faults_under_load.py "
                             "with the other options (--seed, --work-dir, --json and its --load-* options)")
    arguments = sys.argv[1:] if argv is None else list(argv)
    if "--under-load" in arguments:  # its own script (a benchmark imports no other), in a process of its own
        script = os.path.join(REPO, "benchmarks", "faults_under_load.py")
        return subprocess.call([sys.executable, script, *(a for a in arguments if a != "--under-load")])
    args = parser.parse_args(arguments)
    if args.kills < 0 or (args.eval_kills is not None and args.eval_kills < 0):
        parser.error("--kills and --eval-kills must be >= 0")
    work = os.path.abspath(args.work_dir)
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    rng = random.Random(args.seed)
    eval_kills = args.kills if args.eval_kills is None else args.eval_kills
    tic = time.perf_counter()
    report = {"seed": args.seed, "train_args": TRAIN_ARGS, "eval_args": EVAL_ARGS,
              "training": run_training_faults(work, args.kills, rng),
              "evaluation": run_evaluation_faults(work, eval_kills, rng)}
    report["wall_s"] = time.perf_counter() - tic
    for name in ("training", "evaluation"):
        part = report[name]
        print(f"{name}: {part['killed']} of {len(part['kills'])} launches killed, "
              f"{'identical to' if part['identical'] else 'DIFFERENT from'} the uninterrupted run "
              f"(reference {part['reference_s']:.0f} s, faulted launches {part['faulted_s']:.0f} s)"
              + "".join(f"\n  {p}" for p in part["problems"]))
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0 if report["training"]["identical"] and report["evaluation"]["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
