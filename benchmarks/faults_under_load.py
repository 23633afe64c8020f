"""Faults under load: `python benchmarks/faults_under_load.py` (or `faults.py --under-load`; the long runs).

Three tracks share the machine's cores at once, each hit by faults, each then checked for
nothing lost and nothing counted twice:

- training: `train.py --seeds 4` with the defaults, cut to `--load-episodes` episodes per seed,
  SIGKILLed once at a random moment after its first validated model and continued with
  `--resume`. Its validation.csv must equal, row for row (wall_time_s aside), the same models of
  an uninterrupted run of the defaults (`--load-reference`, by default the 4-seed run
  benchmarks/results/default4_study_pid/validation.csv, 5000 episodes, kept in git history: restore it
  with the command of benchmarks/results/index.json); with `--load-reference-run`
  (a local full run folder) its episodes.csv and losses.csv must also be that run's first rows.
  Its episodes.csv holds each (member, episode) once and summary.json counts them.
- sweep: two `sweep.py` workers on one SQLite study (configs/sweeps/bench_small.yaml trials,
  `--pruner none` so that a trial's result does not depend on the others' timing) for the whole
  training. One worker is SIGKILLed early in a trial (likely before its first checkpoint), the other
  after its trial's first checkpoint; each is restarted at once, and the heartbeat retry re-runs the
  killed trials. When a study reaches its --trials, both workers go on with 4 more (a rerun
  continues the study). When the training ends, both get Ctrl-C, and one last worker finishes the
  study. Then: no trial left RUNNING or WAITING; every FAIL trial is an interruption or a stale
  heartbeat with exactly one successor that finished in its folder; the study's finished count
  counts every training once; every killed or interrupted trial's folder equals an uninterrupted
  train.py run of its config (auvjax.files.run_compare.compare_training).
- study: `study.py` over three small presets (two trainings, one preset testing another's
  models), uninterrupted once, then a copy stopped by Ctrl-C, relaunched, SIGKILLed, relaunched to
  the end. Its report.json (training minutes aside), every training folder and every test folder
  must equal the uninterrupted study's.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import yaml

from auvjax.files import provenance
from auvjax.files.run_compare import compare_training, read_rows

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

DEFAULT_REFERENCE = "benchmarks/results/default4_study_pid/validation.csv"
SWEEP_ARGS = ["--space", "configs/sweeps/lr_alpha_small.yaml", "--config", "configs/sweeps/bench_small.yaml",
              "--pruner", "none"]
STUDY_ARGS = ["--seeds", "2", "--episodes", "40"]


def _start(args: list[str], log_path: str) -> subprocess.Popen:
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    with open(log_path, "a") as log:
        return subprocess.Popen([sys.executable, *args], cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)


def _tail(path: str, chars: int = 1500) -> str:
    with open(path, errors="replace") as f:
        return f.read()[-chars:]


def _count_rows(path: str) -> int:
    if not os.path.exists(path):
        return 0
    with open(path, newline="") as f:
        return sum(1 for _ in csv.DictReader(f))


# -- the training track -------------------------------------------------------------------------

def training_track(work: str, episodes: int, rng: random.Random, report: dict[str, Any],
                   config: str | None = None) -> None:
    run, log = os.path.join(work, "train_default4"), os.path.join(work, "train_default4.log")
    args = ["train.py", *(["--config", config] if config else []), "--seeds", "4", "--total-episodes", str(episodes),
            "--out-dir", run]
    tic = time.perf_counter()
    process = _start(args, log)
    while _count_rows(os.path.join(run, "validation.csv")) < 4 and process.poll() is None:
        time.sleep(2)
    delay = rng.uniform(0.0, 120.0)
    try:
        process.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGKILL)
        process.wait()
    killed = process.returncode == -signal.SIGKILL
    report["kill"] = {"after_first_validation_s": delay, "killed": killed,
                      "validated_models_before": _count_rows(os.path.join(run, "validation.csv")) // 4}
    if killed:
        process = _start([*args, "--resume"], log)
        process.wait()
    report["wall_s"] = time.perf_counter() - tic
    if process.returncode != 0:
        report["problems"] = [f"train.py failed ({process.returncode}): {_tail(log)}"]


def check_training(work: str, reference: str, reference_run: str | None) -> list[str]:
    run = os.path.join(work, "train_default4")
    problems = []
    drop = ("wall_time_s",)
    rows = read_rows(os.path.join(run, "validation.csv"), drop)
    expected = {(r["model"], r["member"]): r for r in read_rows(reference, drop)}
    missing = [(r["model"], r["member"]) for r in rows if (r["model"], r["member"]) not in expected]
    if missing or not rows:
        problems.append(f"validation.csv models missing from the reference: {missing[:4]} ({len(rows)} rows)")
    differing = [(r["model"], r["member"]) for r in rows if expected.get((r["model"], r["member"]), r) != r]
    if differing:
        problems.append(f"validation.csv rows differ from the reference: {differing[:4]}")
    episodes = read_rows(os.path.join(run, "episodes.csv"))
    keys = [(r["member"], r["episode"]) for r in episodes]
    if len(set(keys)) != len(keys):
        problems.append(f"episodes.csv counts {len(keys) - len(set(keys))} episode(s) twice")
    with open(os.path.join(run, "summary.json")) as f:
        summary = json.load(f)
    per_member = [sum(r["member"] == str(m) for r in episodes) for m in range(4)]
    if per_member != summary["episodes"] or not summary["finished"]:
        problems.append(f"summary.json episodes {summary['episodes']} (finished {summary['finished']}), "
                        f"episodes.csv {per_member}")
    if reference_run:
        for name in ("episodes.csv", "losses.csv"):
            ours, theirs = read_rows(os.path.join(run, name)), read_rows(os.path.join(reference_run, name))
            if ours != theirs[:len(ours)]:
                problems.append(f"{name} is not the first {len(ours)} rows of {reference_run}'s")
    return problems


# -- the sweep track ----------------------------------------------------------------------------

def _trial_lines(log: str) -> list[tuple[int, str, bool]]:
    """(trial number, folder, resumed) of each 'trial N: {...} -> FOLDER' line of a worker's log."""
    found = []
    with open(log, errors="replace") as f:
        for line in f:
            if line.startswith("trial ") and " -> " in line and ":" in line:
                folder = line.rsplit(" -> ", 1)[1].strip()
                resumed = folder.endswith("(resumed)")
                found.append((int(line.split(":")[0].split()[1]), folder.removesuffix(" (resumed)"), resumed))
    return found


def _models(folder: str) -> list[int]:
    """The finished checkpoints of a run folder (a model folder appears whole: it is renamed into place)."""
    from auvjax.files.checkpoints import list_models

    return list_models(folder) if os.path.isdir(folder) else []


def sweep_track(work: str, rng: random.Random, training_done: threading.Event, report: dict[str, Any]) -> None:
    out = os.path.join(work, "sweep")
    trials, launches, kills, problems = 6, [], [], []
    logs = [os.path.join(work, f"sweep_worker_{w}.log") for w in range(2)]
    command = lambda: ["sweep.py", *SWEEP_ARGS, "--out-dir", out, "--trials", str(trials)]  # noqa: E731
    workers = [_start(command(), log) for log in logs]
    launches += [{"worker": w, "trials": trials} for w in range(2)]
    # kill plan: worker 0 early in its 2nd trial, worker 1 once its 2nd trial has a checkpoint
    plan = [{"worker": 0, "nth_trial": 2, "when": "early", "delay_s": rng.uniform(1.0, 6.0)},
            {"worker": 1, "nth_trial": 2, "when": "after its first checkpoint", "delay_s": rng.uniform(0.0, 3.0)}]
    while not training_done.is_set():
        time.sleep(1)
        for step in [p for p in plan if "done" not in p]:
            w, lines = step["worker"], _trial_lines(logs[step["worker"]])
            if len(lines) < step["nth_trial"] or workers[w].poll() is not None:
                continue
            number, folder, _ = lines[step["nth_trial"] - 1]
            if step["when"] != "early" and not _models(folder):
                continue
            time.sleep(step["delay_s"])
            workers[w].send_signal(signal.SIGKILL)
            workers[w].wait()
            step.update(done=True, trial=number, folder=folder, models=_models(folder))
            kills.append(step)
            workers[w] = _start(command(), logs[w])
            launches.append({"worker": w, "trials": trials, "after_kill": True})
        codes = [p.poll() for p in workers]
        if any(code not in (None, 0) for code in codes):
            problems.append(f"a worker failed ({codes}): {_tail(logs[codes.index(next(c for c in codes if c))])}")
            break
        if all(code == 0 for code in codes):  # the study reached --trials while the training runs: 4 more
            trials += 4
            workers = [_start(command(), log) for log in logs]
            launches += [{"worker": w, "trials": trials} for w in range(2)]
    for process in workers:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    interrupted = [process.wait() for process in workers]
    final_log = os.path.join(work, "sweep_final.log")
    final = _start(command(), final_log)
    final.wait()
    if final.returncode != 0:
        problems.append(f"the last worker failed ({final.returncode}): {_tail(final_log)}")
    report.update(trials=trials, launches=launches, kills=kills, ctrl_c_exit_codes=interrupted, problems=problems)


def check_sweep(work: str, report: dict[str, Any]) -> list[str]:
    import optuna

    from auvjax.experiments.sweep import finished_count, storage_url

    out = os.path.join(work, "sweep")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name="auvjax", storage=storage_url(out, None))
    trials = study.get_trials(deepcopy=False)
    problems = []
    unfinished = [t.number for t in trials if t.state.name in ("RUNNING", "WAITING")]
    if unfinished:
        problems.append(f"trials left unfinished: {unfinished}")
    # Every trial names its run folder (user attr run_dir): one folder is one training, however often
    # it was started; it must end with exactly one result (COMPLETE, or FAIL for a diverged training),
    # all its other trials FAIL by an interruption or a stale heartbeat.
    groups: dict[str, list[Any]] = {}
    for t in trials:
        groups.setdefault(t.user_attrs.get("run_dir", f"<no folder: trial {t.number}>"), []).append(t)
    redone = []
    for folder, group in sorted(groups.items()):
        results = [t for t in group if t.state.name == "COMPLETE" or t.user_attrs.get("fail_reason")]
        if len(results) != 1:
            problems.append(f"{folder}: {len(results)} results from trials {[(t.number, t.state.name) for t in group]}")
        elif len(group) > 1:
            redone.append({"folder": folder, "trials": [(t.number, t.state.name, "interrupted" if
                           t.user_attrs.get("interrupted") else "") for t in group]})
    trainings = sum(1 for group in groups.values() if any(t.state.name == "COMPLETE" or t.user_attrs.get(
        "fail_reason") for t in group))
    if finished_count(study) != trainings:
        problems.append(f"the study counts {finished_count(study)} finished trials for {trainings} trainings")
    if trainings < report["trials"]:
        problems.append(f"{trainings} trainings, fewer than the --trials {report['trials']} asked")
    report.update(states={s: sum(t.state.name == s for t in trials) for s in ("COMPLETE", "PRUNED", "FAIL")},
                  redone=redone, trainings=trainings, finished_count=finished_count(study))
    compared = []
    for entry in redone:
        folder = entry["folder"]
        reference = os.path.join(work, "sweep_reference", os.path.basename(folder))
        shutil.rmtree(reference, ignore_errors=True)  # a reference of an earlier check (--load-check-only)
        with open(os.path.join(folder, "config.json")) as f:
            config = {**json.load(f), "out_dir": reference, "resume": False}
        config_path = reference + ".json"
        os.makedirs(os.path.dirname(reference), exist_ok=True)
        with open(config_path, "w") as f:
            json.dump(config, f)
        process = subprocess.run([sys.executable, "train.py", "--config", config_path], cwd=REPO,
                                 capture_output=True, text=True, env={**os.environ, "JAX_PLATFORMS": "cpu"})
        if process.returncode != 0:
            problems.append(f"reference of {folder} failed: {process.stderr[-1500:]}")
            continue
        problems.extend(f"{os.path.basename(folder)}: {p}" for p in compare_training(reference, folder))
        compared.append(os.path.basename(folder))
    report["compared_with_uninterrupted"] = compared
    return problems


# -- the study track ----------------------------------------------------------------------------

def write_presets(folder: str) -> None:
    """Three small presets: two trainings (the bench_small sweep base, with and without batch norm) and
    one preset that tests the first's models stochastically."""
    with open(os.path.join(REPO, "configs", "sweeps", "bench_small.yaml")) as f:
        base = yaml.safe_load(f)
    os.makedirs(folder, exist_ok=True)
    presets = {"small_a": ("the small training", base),
               "small_b": ("the small training with batch norm", {**base, "sac": {**base["sac"], "batch_norm": True}}),
               "small_a_stochastic": ("small_a's models, sampled actions",
                                      {"train_from": "small_a", "evaluate": {"stochastic": True}})}
    for name, (question, data) in presets.items():
        with open(os.path.join(folder, f"{name}.yaml"), "w") as f:
            f.write(f"# {question}\n" + yaml.safe_dump(data, sort_keys=False))


def _study_files(root: str) -> dict[str, bytes]:
    """Every file of a study folder but report.md/.png/.json (compared apart), with its own path made neutral."""
    files = {}
    for folder, _, names in os.walk(root):
        for name in names:
            path = os.path.join(folder, name)
            relative = os.path.relpath(path, root)
            if relative.startswith("report.") or "/train/" in f"/{relative}":
                continue  # trainings are compared by compare_training (wall times, checkpoints)
            files[relative] = open(path, "rb").read().replace(root.encode(), b"<study>")
    return files


def study_track(work: str, rng: random.Random, report: dict[str, Any]) -> None:
    presets = os.path.join(work, "study_presets")
    write_presets(presets)
    args = lambda out: ["study.py", "--all", "--presets-dir", presets, *STUDY_ARGS, "--out-dir", out]  # noqa: E731
    reference, run, log = os.path.join(work, "study_reference"), os.path.join(work, "study_faulted"), \
        os.path.join(work, "study.log")
    tic = time.perf_counter()
    process = _start(args(reference), log)
    process.wait()
    report["reference_s"] = time.perf_counter() - tic
    if process.returncode != 0:
        report["problems"] = [f"the uninterrupted study failed: {_tail(log)}"]
        return
    launches = []
    for sig, share in ((signal.SIGINT, rng.uniform(0.2, 0.5)), (signal.SIGKILL, rng.uniform(0.2, 0.6)), (None, 0)):
        process = _start(args(run), log)
        if sig is not None:
            try:
                process.wait(timeout=share * report["reference_s"])
            except subprocess.TimeoutExpired:
                process.send_signal(sig)
        process.wait()
        launches.append({"signal": sig.name if sig else None, "after_s": share * report["reference_s"] if sig else None,
                         "exit": process.returncode})
    report["launches"] = launches
    if process.returncode != 0:
        report["problems"] = [f"the last study launch failed ({process.returncode}): {_tail(log)}"]


def check_study(work: str) -> list[str]:
    reference, run = os.path.join(work, "study_reference"), os.path.join(work, "study_faulted")
    problems = []
    reports = []
    for root in (reference, run):
        with open(os.path.join(root, "report.json")) as f:
            data = json.load(f)
        reports.append([{k: v for k, v in row.items() if k != "training minutes"} for row in data["rows"]])
    if reports[0] != reports[1]:
        problems.append("report.json rows differ (training minutes aside)")
    for name in ("small_a", "small_b"):
        problems.extend(f"{name}: {p}" for p in compare_training(os.path.join(reference, name, "train"),
                                                                os.path.join(run, name, "train")))
    ours, theirs = _study_files(run), _study_files(reference)
    if ours != theirs:
        differing = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
        problems.append(f"test files differ: {differing}")
    return problems


def run_under_load(work: str, rng: random.Random, episodes: int, reference: str,
                   reference_run: str | None, config: str | None = None) -> dict[str, Any]:
    """Run the three tracks at once, then check each (module docstring)."""
    # The children must take Ctrl-C as a terminal's command does: a faults.py started in the background
    # (`... &`) has SIGINT ignored, and a child inherits that across exec (a Python handler it does not).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    report: dict[str, Any] = {"training": {"episodes": episodes, "reference": reference}, "sweep": {}, "study": {}}
    done = threading.Event()
    tic = time.perf_counter()

    def training() -> None:
        try:
            training_track(work, episodes, rng, report["training"], config)
        finally:
            done.set()

    threads = [threading.Thread(target=training),
               threading.Thread(target=sweep_track, args=(work, random.Random(rng.random()), done, report["sweep"])),
               threading.Thread(target=study_track, args=(work, random.Random(rng.random()), report["study"]))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    report["wall_s"] = time.perf_counter() - tic
    with open(os.path.join(work, "tracks.json"), "w") as f:  # for check_all alone (--load-check-only)
        json.dump(report, f, indent=1)
    return check_all(work, report, reference, reference_run)


def check_all(work: str, report: dict[str, Any], reference: str, reference_run: str | None) -> dict[str, Any]:
    """Check each track's files (module docstring); each part gains problems and identical."""
    for name, check in (("training", lambda: check_training(work, reference, reference_run)),
                        ("sweep", lambda: check_sweep(work, report["sweep"])),
                        ("study", lambda: check_study(work))):
        part = report[name]
        if not part.get("problems"):
            try:
                part["problems"] = check()
            except (OSError, KeyError, ValueError) as error:
                part["problems"] = [f"check failed: {error!r}"]
        part["identical"] = not part["problems"]
    return report

def _restore_command(folder: str) -> str:
    """The command of benchmarks/results/index.json that restores `folder` (a path from the repository root)."""
    with open(os.path.join(REPO, "benchmarks", "results", "index.json"), encoding="utf-8") as f:
        index = json.load(f)
    entry = next(e for e in index["entries"] if e["path"] == folder)
    return index["restore"].format(**entry)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill moments")
    parser.add_argument("--work-dir", default="runs/faults", help="scratch folder (emptied first)")
    parser.add_argument("--json", default=None, help="write the report here")
    parser.add_argument("--load-episodes", type=int, default=1000,
                        help="episodes per seed of the 4-seed default training (default 1000)")
    parser.add_argument("--load-config", default=None,
                        help="the training's preset instead of the defaults (needs --load-reference)")
    parser.add_argument("--load-reference", default=None,
                        help="validation.csv of an uninterrupted run of the same training "
                             "(default: the committed 4-seed default run's)")
    parser.add_argument("--load-reference-run", default=None,
                        help="that run's folder, to compare episodes.csv and losses.csv too")
    parser.add_argument("--load-check-only", action="store_true",
                        help="only check the tracks already run in --work-dir")
    return _under_load(parser.parse_args(argv))


def _under_load(args: argparse.Namespace) -> int:
    if args.load_config and not args.load_reference:
        raise SystemExit("--load-config needs --load-reference (the default reference is the default config's)")
    work = os.path.abspath(args.work_dir)
    reference = os.path.abspath(args.load_reference or os.path.join(REPO, DEFAULT_REFERENCE))
    if not os.path.isfile(reference):
        raise SystemExit(f"no reference validation.csv at {reference}: pass --load-reference, or restore the default "
                         f"run's files from git history ({_restore_command(os.path.dirname(DEFAULT_REFERENCE))})")
    if args.load_check_only:
        with open(os.path.join(work, "tracks.json")) as f:
            tracks = check_all(work, json.load(f), reference, args.load_reference_run)
    else:
        shutil.rmtree(work, ignore_errors=True)
        os.makedirs(work)
        tracks = run_under_load(work, random.Random(args.seed), args.load_episodes, reference,
                                args.load_reference_run, args.load_config)
    report = {"seed": args.seed, "cpu": provenance.cpu_info().get("model", "unknown"), "cores": os.cpu_count(),
              **tracks}
    for name in ("training", "sweep", "study"):
        part = report[name]
        print(f"{name}: {'nothing lost or counted twice' if part['identical'] else 'PROBLEMS'}"
              + "".join(f"\n  {p}" for p in part["problems"]))
    print(f"under load: {report['wall_s'] / 60:.1f} min")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0 if all(report[name]["identical"] for name in ("training", "sweep", "study")) else 1


if __name__ == "__main__":
    sys.exit(main())
