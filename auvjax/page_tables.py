"""The result pages' tables of other shapes than a run's test table, for `python -m auvjax.pages`.

- `seeds_overview RUN [RUN ...]`: one row per multi-seed run (RUN/test.json): the baseline's success, each
  seed's success, the baseline's Σ‖u‖ and each seed's against it, the spans of d_delta and of the energy
  where it was measured;
- `runs_side_by_side RUN [RUN ...]`: multi-seed runs tested on the same episodes, a column each (RUN/test.json,
  or an evaluation's metrics.json alone as RUN/test_metrics.json: its means then without an interval);
- `evaluations_table FOLDER [FOLDER ...]`: evaluations of the same seeds' models (direct, as missions, ...), a
  group of rows each, the seeds in columns;
- `baseline_table FOLDER [FOLDER ...]`: the baseline's every metric in each test folder, a column each;
- `throughput ENV_JSON SAC_JSON ENVS`: the kept runs of the env and SAC throughput benchmarks, in sentences;
- `validation_failures VALIDATION_CSV PID_JSON`: each validated model's failures and Σ‖u‖ against the PID's;
- `fresh_failures RUN`: a sentence, how often RUN's tested models and the PID failed on further episodes
  (benchmarks/results/failure_counts_2000.json, `benchmarks/failure_counts.py`), with the pooled interval;
- `pid_table`: the PID variants of `benchmarks/pid_table.py` (benchmarks/results/pid_table/pid_table.json) on
  both tasks and both boxes, with the thesis's PID's span over its tables (auvjax/experiments/thesis/chapter6.json);
- `failure_rates PATH [PATH ...]`: each controller's failures, kinds and exact interval (and its energy and the
  PID's share of a safety filter's steps, where the file holds them);
- `failed_episodes PATH`: the SAC's failed episodes of a failures.json, where each came closest and ended;
- `study_table STUDY_DIR PRESETS_DIR`: `study.py`'s table (STUDY_DIR/report.json), each preset's SAC against the PID.
"""

from __future__ import annotations

import csv
import os
import statistics
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from auvjax import readme
from auvjax.evaluation.controllers import ENSEMBLE_LABEL
from auvjax.evaluation.paired import baseline_of
from auvjax.evaluation.selection import clopper_pearson, failure_columns, format_failures
from auvjax.experiments.presets import read_preset
from auvjax.experiments.thesis.study_files import THESIS_FILE, load_thesis, read_json

FAILURE_COUNTS = os.path.join(readme.RESULTS, "failure_counts_2000.json")
PID_TABLE = os.path.join(readme.RESULTS, "pid_table", "pid_table.json")
ENERGY_1E5, ENERGY_WH = "mean sum ||u|| (1e5 rad/s)", "mean energy (Wh)"
SUCCESS, COLLISION, TIMEOUT = "success rate (%)", "collision rate (%)", "timeout rate (%)"
STEPS, COMMAND = "mean steps", "mean ||u|| (rad/s)"


def _span(values: Sequence[float], fmt: str, joiner: str = " to ") -> str:
    low, high = format(min(values), fmt), format(max(values), fmt)
    return low if low == high else f"{low}{joiner}{high}"


def seeds_overview(runs: str) -> str:
    """The markdown table of the space-separated run folders `runs`, one row each (module docstring)."""
    header = ["4 seeds, paired test episodes", "episodes", "baseline success (%)", "SAC success (per seed)",
              "baseline Σ‖u‖ (1e5)", "SAC Σ‖u‖ against the baseline (per seed)", "d_delta baseline / SAC (m)",
              "energy baseline / SAC (Wh)"]
    lines = ["| " + " | ".join(header) + " |", "|---|" + "---:|" * (len(header) - 1)]
    for run in runs.split():
        test = readme.read_test(run)
        intervals = test["intervals"]["metrics"]
        baseline = baseline_of(intervals)
        success, energy, delta = intervals["success rate (%)"], intervals[ENERGY_1E5], intervals["mean d_delta (m)"]
        saving = ", ".join(f"{100.0 * (value / energy[baseline] - 1.0):+.0f}" for value in energy["per_seed"])
        wh = intervals.get(ENERGY_WH)
        cells = [f"`{run}` ({baseline})", str(int(test["metrics"][baseline]["episodes"])), f"{success[baseline]:.1f}",
                 ", ".join(f"{value:.1f}" for value in success["per_seed"]), f"{energy[baseline]:.3f}", f"{saving} %",
                 f"{delta[baseline]:.2f} / {_span(delta['per_seed'], '.2f')}",
                 f"{wh[baseline]:.2f} / {_span(wh['per_seed'], '.2f')}" if wh else "n/a"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seed_columns(run: str) -> tuple[Mapping[str, Any], list[Mapping[str, Any]], Mapping[str, Any]]:
    """(the baseline's metrics, each seed's, the intervals or {}) of RUN/test.json, else RUN/test_metrics.json
    (an evaluation's metrics.json alone: the means across seeds are then made here, without an interval)."""
    if os.path.isfile(os.path.join(run, readme.TEST_FILE)):
        test = readme.read_test(run)
        columns, intervals = test["metrics"], test["intervals"]["metrics"]
    else:
        columns, intervals = read_json(os.path.join(run, "test_metrics.json"), "the test table"), {}
    seeds = [row for name, row in columns.items() if name.startswith("SAC seed")]
    baseline = next(name for name in columns if not name.startswith("SAC"))
    return columns[baseline], seeds, intervals


def runs_side_by_side(runs: str) -> str:
    """The space-separated multi-seed runs `runs`, a column each, tested on the same paired episodes."""
    names = runs.split()
    read = [_seed_columns(run) for run in names]
    baseline = read[0][0]
    if any(pid != baseline for pid, _, _ in read):
        raise ValueError(f"{runs}: the runs were not tested on the same episodes (their baselines differ)")

    def mean(seeds: Sequence[Mapping[str, Any]], metric: str, fmt: str) -> str:
        return format(sum(row[metric] for row in seeds) / len(seeds), fmt)

    def interval(intervals: Mapping[str, Any], metric: str, fmt: str) -> str:
        row = intervals.get(metric)
        return f" [{row['low']:{fmt}}, {row['high']:{fmt}}]" if row else ""

    def against(value: float) -> str:
        return f"{100.0 * (value / baseline[ENERGY_1E5] - 1.0):+.0f} %"

    rows = {
        "success (%), per seed": (f"{baseline[SUCCESS]:.1f}", [" / ".join(f"{r[SUCCESS]:.1f}" for r in seeds)
                                                              for _, seeds, _ in read]),
        "success (%), mean [95 % bootstrap]": ("", [mean(seeds, SUCCESS, ".2f") + interval(iv, SUCCESS, ".2f")
                                                    for _, seeds, iv in read]),
        "collision / timeout (%), per seed": (
            f"{baseline[COLLISION]:.1f} / {baseline[TIMEOUT]:.1f}",
            [", ".join(f"{r[COLLISION]:.1f} / {r[TIMEOUT]:.1f}" for r in seeds) for _, seeds, _ in read]),
        "failed test episodes, all seeds": (
            "", [f"{round(sum(r['episodes'] * (100.0 - r[SUCCESS]) / 100.0 for r in seeds))} of "
                 f"{int(sum(r['episodes'] for r in seeds)):,}" for _, seeds, _ in read]),
        "collision / timeout (%), mean": (f"{baseline[COLLISION]:.1f} / {baseline[TIMEOUT]:.1f}",
                                          [f"{mean(seeds, COLLISION, '.2f')} / {mean(seeds, TIMEOUT, '.2f')}"
                                           for _, seeds, _ in read]),
        "mean ‖u‖ (rad/s), mean": (f"{baseline[COMMAND]:.1f}", [mean(seeds, COMMAND, ".1f") for _, seeds, _ in read]),
        "mean steps, mean": (f"{baseline[STEPS]:.1f}", [mean(seeds, STEPS, ".1f") for _, seeds, _ in read]),
        "mean Σ‖u‖ (1e5 rad/s), mean [95 % bootstrap]": (
            f"{baseline[ENERGY_1E5]:.3f}", [f"{mean(seeds, ENERGY_1E5, '.3f')} "
                                            f"({against(sum(r[ENERGY_1E5] for r in seeds) / len(seeds))})"
                                            + interval(iv, ENERGY_1E5, ".3f") for _, seeds, iv in read]),
        "mean Σ‖u‖ (1e5 rad/s), per seed": ("", [" / ".join(f"{r[ENERGY_1E5]:.3f}" for r in seeds)
                                                 for _, seeds, _ in read]),
        "Σ‖u‖ against the PID, per seed": ("", [" / ".join(against(r[ENERGY_1E5]) for r in seeds)
                                                for _, seeds, _ in read])}
    summaries = [os.path.join(run, "summary.json") for run in names]
    if all(os.path.isfile(path) for path in summaries):
        rows["training wall clock (min)"] = ("", [f"{read_json(path, 'the training summary')['wall_time_s'] / 60:.1f}"
                                                  for path in summaries])
    lines = [f"| {int(baseline['episodes'])} paired test episodes | PID | " + " | ".join(f"`{n}`" for n in names)
             + " |", "|---|" + "---:|" * (len(names) + 1)]
    lines += [f"| {name} | {pid} | " + " | ".join(cells) + " |" for name, (pid, cells) in rows.items()]
    return "\n".join(lines) + "\n"


EVALUATION_ROWS = ((SUCCESS, "success (%)", ".1f"), (f"{COLLISION} / {TIMEOUT}", "collision / timeout (%)", ".2f"),
                   (STEPS, "mean steps", ".1f"), (ENERGY_1E5, "mean Σ‖u‖ (1e5 rad/s)", ".3f"))


def evaluations_table(folders: str) -> str:
    """The space-separated evaluation folders `folders` (each a test.json or test_metrics.json), a group of rows
    each named by its folder: the baseline, each seed and the mean across seeds with its interval where kept."""
    lines: list[str] = []
    for folder in folders.split():
        baseline, seeds, intervals = _seed_columns(folder)
        if not lines:
            lines = [f"| {int(baseline['episodes'])} paired episodes | PID | "
                     + " | ".join(f"seed {i}" for i in range(len(seeds))) + " | SAC mean [95 % bootstrap] |",
                     "|---|" + "---:|" * (len(seeds) + 2)]
        for metric, name, fmt in EVALUATION_ROWS:
            parts = metric.split(" / ")
            cell = lambda row: " / ".join(format(row[part], fmt) for part in parts)  # noqa: B023 (this row only)
            mean = {part: sum(row[part] for row in seeds) / len(seeds) for part in parts}
            kept = intervals.get(metric)
            spread = f" [{kept['low']:{fmt}}, {kept['high']:{fmt}}]" if kept else ""
            lines.append(f"| `{os.path.basename(folder)}`: {name} | {cell(baseline)} | "
                         + " | ".join(cell(row) for row in seeds) + f" | {cell(mean)}{spread} |")
        against = [f"{100.0 * (row[ENERGY_1E5] / baseline[ENERGY_1E5] - 1.0):+.0f}"
                   for row in [*seeds, {ENERGY_1E5: sum(row[ENERGY_1E5] for row in seeds) / len(seeds)}]]
        lines.append(f"| `{os.path.basename(folder)}`: Σ‖u‖ against the PID (%) | | " + " | ".join(against) + " |")
    return "\n".join(lines) + "\n"


def baseline_table(folders: str) -> str:
    """The baseline's every metric in each of the space-separated test folders `folders` (a column each)."""
    baselines = [(os.path.basename(folder), _seed_columns(folder)[0]) for folder in folders.split()]
    lines = ["| metric | " + " | ".join(f"`{name}`" for name, _ in baselines) + " |",
             "|---|" + "---:|" * len(baselines)]
    for metric in (m for m in baselines[0][1] if m != "episodes"):
        fmt = ".1f" if metric.endswith("rate (%)") else ".3f"
        name = metric.replace("sum ||u||", "Σ‖u‖").replace("||", "‖")
        lines.append(f"| {name} | " + " | ".join(format(row[metric], fmt) for _, row in baselines) + " |")
    return f"{int(baselines[0][1]['episodes'])} paired episodes each:\n\n" + "\n".join(lines) + "\n"


def throughput(files: str) -> str:
    """`ENV_JSON SAC_JSON ENVS`: the kept run of `benchmarks/env_throughput.py` and of `benchmarks/sac_throughput.py`,
    in two sentences (the task step at ENVS envs on each number of devices; the SAC update and iteration)."""
    env_path, sac_path, count = files.split()
    envs = int(count)
    env, sac = read_json(env_path, "the env throughput"), read_json(sac_path, "the SAC throughput")
    task = [row for row in env["rows"] if row["what"] == "task"]
    by_devices = {row["devices"]: row["env_steps_per_s"] for row in task if row["num_envs"] == envs}
    update = {(row["impl"], row["seeds"]): row["updates_per_s_aggregate"] for row in sac["update"]}
    train = {row["seeds"]: row for row in sac["train"]}
    return (f"The kept run ({env_path}: `{env['meta']['command']}` at `{env['meta']['git_commit'][:7]}`, "
            f"{env['meta']['cpu']['model']}): at {envs} envs the task step ran at "
            + ", ".join(f"{steps / 1e6:.2f} M env-steps/s on {n} core{'s' if n > 1 else ''}"
                        for n, steps in sorted(by_devices.items()))
            + f", the NumPy loop at {env['numpy_baseline']['env_steps_per_s']:,.0f} steps/s. "
            f"{sac_path} (`{sac['command']}`): the update at {update[('auvjax', 1)]:.0f} updates/s for one seed "
            f"({update[('auvjax', 1)] / update[('minimal', 1)]:.2f}x the minimal SAC's {update[('minimal', 1)]:.0f}), "
            + ", ".join(f"{update[('auvjax', n)]:.0f} in aggregate for {n} seeds" for n in sorted(train) if n > 1)
            + f"; a training iteration ({train[1]['num_envs']} envs, {train[1]['updates_per_iteration']} updates) at "
            + ", ".join(f"{row['env_steps_per_s_aggregate']:.0f} env-steps/s for {n} seed{'s' if n > 1 else ''}"
                        for n, row in sorted(train.items())) + ".\n")


def validation_failures(files: str) -> str:
    """`VALIDATION_CSV PID_JSON`: each validated model's failures on a run's validation episodes and its Σ‖u‖
    against the PID's on the same episodes (a training's validation.csv and validation_pid.json)."""
    csv_path, pid_path = files.split()
    try:
        with open(csv_path, encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as error:
        raise ValueError(f"cannot read the validation rows {csv_path}: {error.strerror}") from None
    pid = read_json(pid_path, "the PID's validation")["row"]
    lines = [f"{pid['episodes']} validation episodes ({csv_path}; the PID: {pid['failures']} failures, {pid_path}):",
             "", "| model | failures (collision / timeout) | Σ‖u‖ / PID's |", "|---:|---|---:|"]
    for row in rows:
        failures = int(row["failures"])
        kinds = f" ({row['collisions']} / {row['timeouts']})" if failures else ""
        lines.append(f"| {row['model']} | {failures}{kinds} | {float(row['mean_sum_u']) / pid['mean_sum_u']:.2f} |")
    return "\n".join(lines) + "\n"


def fresh_failures(run: str, counts: str = FAILURE_COUNTS) -> str:
    """How often the run's tested models and the PID failed on the further episodes of `counts` (a sentence).

    A run of one seed per program (`main_command seed 0` ...) is named by its folder: its rows are pooled."""
    data = read_json(counts, "the failure counts")
    name = os.path.basename(run)
    rows = [row for row in data["rows"] if row["training"] == name or row["training"].startswith(f"{name} seed ")]
    sacs = [row for row in rows if row["controller"].startswith("SAC")]
    if not sacs:
        raise ValueError(f"{counts} holds no SAC row of training {name!r}")
    failures, episodes = sum(row["failures"] for row in sacs), sum(row["episodes"] for row in sacs)
    low, high = clopper_pearson(failures, episodes)
    kinds = ", ".join(f"{count} {kind}{'s' if count > 1 else ''}" for kind in ("collision", "timeout", "diverged")
                      if (count := sum(row[kind] for row in sacs)))
    baseline = [row for row in rows if not row["controller"].startswith("SAC")]
    against = f"; the {baseline[0]['controller']} {sum(row['failures'] for row in baseline)}" if baseline else ""
    return (f"On {sacs[0]['episodes']:,} further episodes per seed (`{data['command']}`, {counts}) the models of "
            f"`{name}` fail {' / '.join(str(row['failures']) for row in sacs)} times{f' ({kinds})' if kinds else ''}: "
            f"{100.0 * failures / episodes:.2f} % [{100 * low:.2f}, {100 * high:.2f}] over the seeds{against}.\n")


PID_ROWS = (("**trajectory, the study's noise (the default)**", "trajectory, study noise (default)", ""),
            ("the default on the thesis text's box (`--waypoint-box text`)", "trajectory, study noise (default)",
             ", text box"),
            ("trajectory, 20 Hz (`--ticks-per-step 2`)", "trajectory, study noise, 20 Hz", ""),
            ("trajectory, the earlier noise", "trajectory, earlier noise", ""),
            ("setpoint, the study's noise", "setpoint, study noise", ""),
            ("setpoint, the earlier noise (the earlier baseline)", "setpoint, earlier noise", ""))
# The thesis's PID: each column's span over the tables of one task (the thesis's Tables 6.2-6.15 simple,
# 6.16-6.28 harder), metric names as chapter6.json prints them.
THESIS_TABLES = {"simple": (2, 15), "hard": (16, 28)}
PID_COLUMNS = {"simple": (("success rate (%)", "Success rate (%)", ".1f"),
                          ("mean d_delta (m)", "Mean of dδ (m)", ".2f"),
                          ("mean steps", "Mean number of steps", ".1f"),
                          (ENERGY_1E5, "Mean of Σ‖u‖ (·10^5)", ".3f")),
               "hard": (("success rate (%)", "Success rate (%)", ".1f"),
                        ("timeout rate (%)", "Timeout failure rate (%)", ".1f"),
                        ("mean d_delta (m)", "Mean of dδ (m)", ".2f"), ("mean steps", "Mean number of steps", ".1f"),
                        (ENERGY_1E5, "Mean of Σ‖u‖ (·10^5)", ".3f"))}

PID_HEADER = ("| PID | simple: success (%) | d_delta (m) | steps | Σ‖u‖ (1e5) | hard: success (%) | timeout (%) "
              "| d_delta (m) | steps | Σ‖u‖ (1e5) |")


def test_failures(run: str) -> str:
    """How often each seed's tested model failed on the run's own paired test episodes (RUN/test.json), pooled over
    the seeds with its exact interval, beside the baseline's failures on the same episodes (a sentence)."""
    tail = readme.test_failures(readme.read_test(run)["metrics"])
    failures, episodes, baseline = tail["per_seed"], tail["episodes"], tail["baseline"]
    theirs, low, high = tail["baseline_failures"], tail["low"], tail["high"]
    kinds = ", ".join(f"{n} {kind}{'s' if n > 1 else ''}" for kind, n in tail["kinds"].items() if n)
    as_few = sum(f <= theirs for f in failures)
    return (f"On its {tail['episodes_per_seed']:,} paired test episodes per seed the tested models fail "
            f"{' / '.join(map(str, failures))} times{f' ({kinds})' if kinds else ''}: "
            f"{100.0 * sum(failures) / episodes:.2f} % [{100 * low:.2f}, {100 * high:.2f}] of the {episodes:,} "
            f"(exact 95 %); the {baseline} {theirs} times. {as_few} of the {len(failures)} seeds fail no more often "
            f"than the {baseline} there.\n")


def cost_table(measurements: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: per configuration of a time_to_parity.py file's measurements, the seeds that got to each milestone
    (parity, the failure bar, done) and the median updates, env steps and seconds (without compile) over the seeds
    that did; the machine's steady updates/s over all members."""
    keys = [key for key in ("parity", "bar", "done") if any(key in seed for m in measurements for seed in m["seeds"])]
    header = ["configuration", "updates/s", *[f"{key}: seeds, median updates / env steps / s" for key in keys]]
    lines = ["| " + " | ".join(header) + " |", "|---|" + "---:|" * (len(header) - 1)]
    for m in measurements:
        cells = [m["name"], f"{m['updates_per_s']:.0f}"]
        for key in keys:
            got = [seed[key] for seed in m["seeds"] if seed.get(key) is not None]
            if not got:
                cells.append(f"0/{len(m['seeds'])}")
                continue
            median = lambda field: statistics.median(r[field] for r in got)  # noqa: B023 (used in this cell)
            cells.append(f"{len(got)}/{len(m['seeds'])}, {median('grad_steps'):,.0f} / {median('env_steps'):,.0f} / "
                         f"{median('wall_s_without_compile'):.0f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cost_of_parity(paths: str) -> str:
    """The cost table of one or more time_to_parity.py JSON files (space-separated), their rows in one table, then
    the machine each file records (and its commit, if it does). A configuration a later file measures again takes
    the earlier row's place, and the earlier file's line says so."""
    rows: dict[str, Mapping[str, Any]] = {}  # by configuration name, in the order first measured
    measured_by: dict[str, int] = {}  # configuration name -> the file (its index) whose row is shown
    machines = []
    for index, path in enumerate(paths.split()):
        data = read_json(path, "the time-to-parity measurements")
        cpu = data.get("cpu", {})
        machine = f"{cpu.get('model') or cpu.get('processor') or 'an unnamed CPU'}" + (
            " with AVX-512" if cpu.get("avx512f") else "") + f", {cpu.get('logical_cpus', '?')} logical CPUs"
        commit = f" at `{data['commit']}`" if data.get("commit") else ""
        for measurement in data["measurements"]:
            rows[measurement["name"]], measured_by[measurement["name"]] = measurement, index
        machines.append((path, f"measured on {machine}{commit}", [m["name"] for m in data["measurements"]]))
    sources = []
    for index, (path, measured, names) in enumerate(machines):
        replaced = [name for name in names if measured_by[name] != index]
        later = ("" if not replaced else " (" + ", ".join(f"`{name}`" for name in replaced)
                 + " measured again by a later file: the table shows that row)")
        sources.append(f"`{path}`: {measured}{later}.\n")
    return cost_table(list(rows.values())) + "\n" + "".join(sources)


def ensemble(paths: str) -> str:
    """Markdown: benchmarks/ensemble.py's rows (the ensemble, the baseline, each member) of each file, on its test
    episodes: failures by kind with the exact interval, mean Σ‖u‖ and its change against the PID, mean steps."""
    lines = ["| test episodes | controller | failures | rate (%) [exact 95 %] | mean Σ‖u‖ (1e5 rad/s) | "
             "against the PID | mean steps |", "|---|---|---|---:|---:|---:|---:|"]
    for path in paths.split():
        data = read_json(path, "the ensemble's rows")
        pid = next(row for row in data["rows"] if row["controller"] == "PID")
        for row in data["rows"]:
            name = "ensemble of the seeds" if row["controller"].startswith("ensemble") else row["controller"]
            change = "" if row is pid else f"{100.0 * (row['mean_sum_u'] / pid['mean_sum_u'] - 1.0):+.0f} %"
            lines.append(f"| {data['episodes']:,} of seed {data['seed']} | {name} | {format_failures(row)} | "
                         f"{100.0 * row['failures'] / row['episodes']:.2f} [{row['failure_low_pct']:.2f}, "
                         f"{row['failure_high_pct']:.2f}] | {row['mean_sum_u'] / 1e5:.3f} | {change} | "
                         f"{row['mean_steps']:.1f} |")
    return "\n".join(lines) + "\n"


def ensemble_curves(path: str) -> str:
    """Markdown: per run of a benchmarks/ensemble_curve.py collection, where the ensemble and each member first met
    the stop rule (patience validations in a row), with its updates and env steps per seed, then each checkpoint's
    failures on the validation episodes (the ensemble's, with its Σ‖u‖ against the PID's, and each member's)."""
    data = read_json(path, "the ensemble curves")
    lines = ["| run | judged | done at model | updates per seed | env steps per seed |", "|---|---|---:|---:|---:|"]
    for name, run in data["runs"].items():
        for judged, row in run["done"].items():
            cells = ("never", "", "") if row is None else (
                str(row["model"]), f"{row['grad_steps']:,}", f"{row['env_steps']:,}")
            lines.append(f"| {name} | {judged} | " + " | ".join(cells) + " |")
    lines += ["", "| run | model | updates | the ensemble's failures | its Σ‖u‖ / the PID's | the members' failures |",
              "|---|---:|---:|---|---:|---|"]
    for name, run in data["runs"].items():
        for row in run["rows"]:
            alone = " / ".join(map(str, row["member_failures"]))
            lines.append(f"| {name} | {row['model']} | {row['grad_steps']:,} | {format_failures(row)}"
                         f"{' (meets the rule)' if row['meets'] else ''} | "
                         f"{row['mean_sum_u'] / run['pid']['mean_sum_u']:.3f} | {alone} |")
    return "\n".join(lines) + f"\n\n`{path}`, at `{data['commit']}`: {data['machine']}.\n"


def ensemble_tests(paths: str) -> str:
    """Markdown: the "SAC ensemble" column of each test summary (`python -m auvjax.pages --test-summary`) against
    its baseline on the same episodes: failures by kind with the exact interval, mean Σ‖u‖ and steps."""
    lines = ["| test episodes | controller | failures | rate (%) [exact 95 %] | mean Σ‖u‖ (1e5 rad/s) | "
             "against the baseline | mean steps |", "|---|---|---|---:|---:|---:|---:|"]
    for path in paths.split():
        test = read_json(path, "the test summary")
        metrics = test["metrics"]
        baseline = next(name for name in metrics if not name.startswith("SAC"))
        for name in (ENSEMBLE_LABEL, baseline):
            row = metrics[name]
            failed = failure_columns(readme.column_failures(row), int(row["episodes"]))
            change = ("" if name == baseline else
                      f"{100.0 * (row[readme.ENERGY] / metrics[baseline][readme.ENERGY] - 1.0):+.0f} %")
            lines.append(f"| {int(row['episodes']):,} of seed {test['seed']} | {name} | {format_failures(failed)} | "
                         f"{100.0 * failed['failures'] / failed['episodes']:.2f} [{failed['failure_low_pct']:.2f}, "
                         f"{failed['failure_high_pct']:.2f}] | {row[readme.ENERGY]:.3f} | {change} | "
                         f"{row[readme.STEPS]:.1f} |")
    return "\n".join(lines) + "\n"


def _thesis_spans(thesis: Mapping[str, Any], task: str) -> list[str]:
    first, last = THESIS_TABLES[task]
    tables = [t for t in thesis["tables"] if t["table"].startswith("6.") and first <= int(t["table"][2:]) <= last]
    spans = []
    for _, row_name, _ in PID_COLUMNS[task]:
        values = [row["pid"] for t in tables for row in t["rows"] if row["metric"] == row_name]
        low, high = min(values), max(values)
        spans.append(str(low) if low == high else f"{low}-{high}")
    return spans


def pid_table(source: str = PID_TABLE, thesis_file: str = THESIS_FILE) -> str:
    """The markdown table of the PID variants on both tasks (module docstring)."""
    data = read_json(source, "the PID table")
    thesis = load_thesis(thesis_file)
    lines = [PID_HEADER, "|---|" + "---:|" * sum(len(columns) for columns in PID_COLUMNS.values())]
    for label, variant, box in PID_ROWS:
        cells = [format(data["tasks"][task + box][variant]["metrics"][metric], fmt)
                 for task in PID_COLUMNS for metric, _, fmt in PID_COLUMNS[task]]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
        if variant.endswith("(default)") and not box:
            lines.append(f"| the thesis's PID (Tables {'-'.join(f'6.{n}' for n in THESIS_TABLES['simple'])} / "
                         f"{'-'.join(f'6.{n}' for n in THESIS_TABLES['hard'])}) | "
                         + " | ".join(cell for task in PID_COLUMNS for cell in _thesis_spans(thesis, task)) + " |")
    return (f"{data['episodes']} paired episodes of seed {data['seed']} per task ({source}):\n\n"
            + "\n".join(lines) + "\n")


FAILURE_HEADER = ("controller", "episodes", "failures (kind)", "failure rate [exact 95 %]", "mean Σ‖u‖ (1e5 rad/s)",
                  "PID's share of the steps")


def _failure_cells(label: str, row: Mapping[str, Any]) -> list[str]:
    named = (("collision", "collisions"), ("timeout", "timeouts"), ("diverged", "divergences"))
    kinds = ", ".join(f"{kind} {row[plural]}" for kind, plural in named if row[plural])
    rate = 100.0 * row["failures"] / row["episodes"]
    share = row.get("pid_share_of_steps")
    return [label, f"{row['episodes']:,}", f"{row['failures']} ({kinds})" if kinds else "0",
            f"{rate:.2f} % [{row['failure_low_pct']:.2f}, {row['failure_high_pct']:.2f}]",
            f"{row['mean_sum_u'] / 1e5:.3f}" if "mean_sum_u" in row else "",
            "" if share is None else f"{100.0 * share:.2f} % ({row['episodes_handed']} episodes handed over)"]


def failure_rates(paths: str) -> str:
    """The failures of each controller in the space-separated `paths`: `benchmarks/failure_analysis.py`'s
    failures.json (its `controllers`) or `benchmarks/safety_filter.py --json` (its `rows`); a row met twice once,
    a column no file holds left out."""
    rows: list[list[str]] = []
    for path in paths.split():
        data = read_json(path, "the failure counts")
        model = f"model {data['model'].rsplit(':', 1)[-1]}"
        named = data["controllers"].items() if "controllers" in data else [(r["controller"], r) for r in data["rows"]]
        for name, row in named:
            cells = _failure_cells(name if name == "PID" else f"{model}: {name}", row)
            if cells not in rows:
                rows.append(cells)
    keep = [i for i in range(len(FAILURE_HEADER)) if any(cells[i] for cells in rows)]
    lines = ["| " + " | ".join(FAILURE_HEADER[i] for i in keep) + " |",
             "|---|" + "".join("---|" if i == 2 else "---:|" for i in keep[1:])]
    lines += ["| " + " | ".join(cells[i] for i in keep) + " |" for cells in rows]
    return f"From {', '.join(paths.split())}:\n\n" + "\n".join(lines) + "\n"


def failed_episodes(path: str) -> str:
    """The SAC's failed episodes in `benchmarks/failure_analysis.py`'s failures.json `path`, one row each."""
    failed = read_json(path, "the failure analysis")["controllers"]["SAC"]["failed"]
    lines = ["| episode | class | came within [m] (step) | ended [m] from the waypoint | from the start [m] | PID |",
             "|---:|---|---:|---:|---:|---|"]
    lines += [f"| {row['episode']} | {row['class']}{', overshoot' if row['overshoot'] else ''} "
              f"| {row['closest_m']:.1f} ({row['closest_step']}) | {row['final_distance_m']:.1f} "
              f"| {row['start_distance_m']:.1f} | {row['pid_outcome']}, {row['pid_steps']} steps |" for row in failed]
    return f"From {path}:\n\n" + "\n".join(lines) + "\n"


STUDY_HEADER = ("| experiment | min | success (%) [95 %] | PID | collision / timeout (%) | PID "
                "| Σ‖u‖ (1e5 rad/s) [95 %] | PID | Δ Σ‖u‖ |")


def _study_cells(row: Mapping[str, Any], train_from: str | None) -> list[str]:
    def value(metric: str, what: str, fmt: str) -> str:
        return format(row[f"{metric} {what}"], fmt)

    def interval(metric: str, fmt: str) -> str:
        return f"{value(metric, 'mean', fmt)} [{value(metric, 'low', fmt)}, {value(metric, 'high', fmt)}]"

    saving = 100.0 * (row[f"{ENERGY_1E5} mean"] / row[f"{ENERGY_1E5} PID"] - 1.0)
    return [f"`{row['preset']}`", f"({train_from}'s)" if train_from else f"{row['training minutes']:.1f}",
            interval("success rate (%)", ".2f"), value("success rate (%)", "PID", ".1f"),
            f"{value('collision rate (%)', 'mean', '.2f')} / {value('timeout rate (%)', 'mean', '.2f')}",
            f"{value('collision rate (%)', 'PID', '.1f')} / {value('timeout rate (%)', 'PID', '.1f')}",
            interval(ENERGY_1E5, ".3f"), value(ENERGY_1E5, "PID", ".3f"), f"{saving:+.0f} %"]


def study_table(arguments: str) -> str:
    """`STUDY_DIR PRESETS_DIR`: the study's table from STUDY_DIR/report.json (`study.py`), one row per preset;
    a preset that tests another's training (its `train_from` in PRESETS_DIR) names that training for its minutes."""
    study_dir, presets_dir = arguments.split()
    report = read_json(os.path.join(study_dir, "report.json"), "the study's report")
    lines = [STUDY_HEADER, "|---|" + "---:|" * 8]
    for row in report["rows"]:
        preset = read_preset(Path(presets_dir, f"{row['preset']}.yaml"))
        lines.append("| " + " | ".join(_study_cells(row, preset.train_from)) + " |")
    return (f"{report['seeds']} seeds per experiment, each tested on {report['episodes']} paired episodes of seed "
            f"{report['test_seed']} ({study_dir}/report.json):\n\n" + "\n".join(lines) + "\n")


GENERATORS: dict[str, Callable[..., str]] = {
    "seeds_overview": seeds_overview, "runs_side_by_side": runs_side_by_side, "fresh_failures": fresh_failures,
    "pid_table": pid_table, "study_table": study_table, "failure_rates": failure_rates,
    "failed_episodes": failed_episodes, "evaluations_table": evaluations_table,
    "baseline_table": baseline_table, "throughput": throughput,
    "validation_failures": validation_failures, "test_failures": test_failures,
    "cost_of_parity": cost_of_parity, "ensemble": ensemble, "ensemble_curves": ensemble_curves,
    "ensemble_tests": ensemble_tests}
