"""The thesis's chapter 6 beside auvjax's reproduction: every table 6.1-6.28, the training curves and the findings.

Reads a thesis study folder (study.py's layout: OUT/<preset>/train/ with config.json, summary.json,
episodes.csv and validation.csv; OUT/<preset>/test/seeds.json, each seed's validation-chosen model;
OUT/<preset>/test_<N>/seeds.json, each seed's model N, the thesis's tested model N) and the presets
folder (each YAML's `thesis:` block: section, tables {model N: "6.K"}, run_length, curve, test_models),
and writes one page (default docs/results/study-reproduced.md) with, per table, the thesis's PID and
SAC beside auvjax's PID (the same paired episodes) and SAC (each seed, the mean with a 95 % bootstrap
interval over seeds), the updates and env steps of each tested model, one figure per experiment of
the training successes per 100 episodes beside it (study-reproduced/*.png), and the thesis's findings
with a status computed by the rules of auvjax/experiments/thesis/findings.py. The thesis's numbers are
auvjax/experiments/thesis/chapter6.json. A table whose experiment has not been run is listed, "not run yet".
Exit 0 when written; 2, with one line, on a missing or unreadable input.

    .venv/bin/python -m auvjax.experiments.thesis --study-dir runs/thesis
"""

import argparse
import math
import os
import shlex
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from auvjax.cli import fail
from auvjax.experiments.thesis.findings import FINDINGS, LEARNED_SUCCESS, Numbers, Status, not_run
from auvjax.experiments.thesis.study_files import (
    BLOCK,
    THESIS_FILE,
    THESIS_ROWS,
    InputError,
    Measured,
    Tested,
    as_float,
    decimals_of,
    load_thesis,
    project_metric,
    read_json,
    read_presets,
    read_study,
)
from auvjax.files import provenance, results

DIVERGED = "diverged rate (%)"  # auvjax's fourth outcome, which the thesis has not: an extra row
CONFIDENCE, RESAMPLES, BOOTSTRAP_SEED = 0.95, 10_000, 0
NOT_RUN = "not run yet"
STATUS_WORDS = {"auvjax": {"yes": "reproduced", "partly": "partly", "no": "not reproduced", None: NOT_RUN,
                           "untestable": "nothing to judge yet (no SAC run matches the PID)"},
                "thesis": {"yes": "holds", "partly": "partly", "no": "does not hold", None: "n/a",
                           "untestable": "nothing to judge"}}


def seed_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """(mean, low, high) of the finite `values`: the mean over seeds and its 95 % percentile-bootstrap interval.

    scipy.stats.bootstrap's percentile method with rng default_rng(0) draws the same resample indices and takes
    the same percentiles as auvjax.evaluation.selection.bootstrap_interval(seed=0), which evaluate.py --all-seeds
    uses: on the README's 4 seeds and on 10 normal draws (tests/scripts/test_study_reproduced.py) they agree to the last
    bit. Not BCa: it is NaN on constant data (every seed at 100 %), which these tables often hold. Fewer than 2
    values have no interval (NaN); none, no mean either.
    """
    from scipy import stats

    finite = np.asarray([v for v in values if math.isfinite(v)], np.float64)
    if finite.size < 2:
        return (float(finite[0]) if finite.size else math.nan), math.nan, math.nan
    interval = stats.bootstrap((finite,), np.mean, confidence_level=CONFIDENCE, n_resamples=RESAMPLES,
                               method="percentile", rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
    return float(finite.mean()), float(interval.low), float(interval.high)


def thesis_numbers(thesis: Mapping[str, Any]) -> Numbers:
    tables = {t["table"]: {r["metric"]: (as_float(r["pid"]), as_float(r["sac"])) for r in t["rows"]}
              for t in thesis["tables"]}
    return Numbers(tables=tables, curves={c["section"]: [c["successes"]] for c in thesis["curves"]})


def auvjax_numbers(thesis: Mapping[str, Any], study: Sequence[Measured]) -> Numbers:
    """auvjax's numbers in the thesis's rows: the PID's value and the SAC's mean over seeds, per table run."""
    rows = {t["table"]: [r["metric"] for r in t["rows"]] for t in thesis["tables"]}
    tables = {table: {row: (tested.pid(project_metric(row)), seed_interval(tested.per_seed(project_metric(row)))[0])
                      for row in rows[table]}
              for m in study for model, tested in m.tested.items() for table in [m.experiment.tables[model]]}
    curves = {m.experiment.curve: m.training.curves for m in study
              if m.experiment.curve and m.training is not None and m.training.curves}
    return Numbers(tables=tables, curves=curves)


def _cell(value: float, decimals: int) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:,.{decimals}f}"


def _interval_cell(values: Sequence[float], decimals: int) -> str:
    mean, low, high = seed_interval(values)
    if not math.isfinite(mean):
        return "n/a"
    band = f" [{_cell(low, decimals)}, {_cell(high, decimals)}]" if math.isfinite(low) else ""
    return _cell(mean, decimals) + band


def _code(metric: str) -> str:
    """A metric name as a markdown table cell: in backticks, its pipes escaped ("mean ||u||" has two)."""
    return "`" + metric.replace("|", "\\|") + "`"


def _printed(value: Any) -> str:
    return "X" if value is None else str(value)


# The PID alone on the default boxes (benchmarks/pid_table.py): the same 500 paired test episodes of
# seed 0 as the study's evaluations, so a table not run yet still has auvjax's PID beside the thesis's.
PID_TABLE = os.path.join("benchmarks", "results", "pid_table", "pid_table.json")  # from the repository root
PID_VARIANT = "trajectory, study noise (default)"
# The published code's SAC (configs/thesis_code/, one update per env step): its study's summary files.
CODE_STUDY = os.path.join("benchmarks", "results", "thesis_code")
PID_ALONE = "‡"


def read_pid_alone(path: str) -> dict[str, dict[str, float]]:
    """{task: the default PID's metrics} from a pid_table.json ({} where `path` does not exist)."""
    if not os.path.isfile(path):
        return {}
    data = read_json(path, "the PID's table")
    try:
        return {task: data["tasks"][task][PID_VARIANT]["metrics"] for task in ("simple", "hard")}
    except (KeyError, TypeError) as error:
        raise InputError(f"{path}: no {PID_VARIANT!r} row for the simple and hard tasks ({error})") from None


def _tested_of(table: Mapping[str, Any], measured: Measured | None) -> Tested | None:
    """The evaluation of a table's model in one study (None: no preset names the table, or not tested yet)."""
    return measured.tested.get(measured.model_of(table["table"])) if measured else None


def table_lines(table: Mapping[str, Any], measured: Measured | None,
                pid_alone: Mapping[str, Mapping[str, float]] | None = None,
                code: Measured | None = None) -> list[str]:
    """The page's block of one thesis table: its rows beside auvjax's (the text's SAC, the code's), or "not run yet"."""
    model = table["model_episodes"]
    ours = measured.model_of(table["table"]) if measured else model
    tested = measured.tested.get(ours) if measured else None
    code_tested = _tested_of(table, code)
    counted = f" (the thesis's model {model} + the {ours - model} PID episodes it does not count)" if ours != model \
        else ""
    lines = [f"### Table {table['table']} — {table['caption']}", "",
             f"§{table['section']}{' (inferred)' if table['section_inferred'] else ''}, {table['task']} task, "
             f"state {table['state_vector']}, {table['learning_variant']}; the thesis's model {model}, "
             f"{table['test_episodes']} test episodes per controller."]
    if measured is None:
        lines += ["auvjax: no preset of the presets folder names this table."]
    elif tested is None:
        lines += [f"auvjax: preset `{measured.experiment.preset}`, model {ours} not tested yet "
                  f"(no {measured.experiment.preset}/test_{ours}/seeds.json)."]
    else:
        lines += [f"auvjax: preset `{measured.experiment.preset}`, each seed's model {ours}{counted} "
                  f"(`{tested.folder}`), {tested.episodes or 'n/a'} paired test episodes per controller."]
    code_preset = f"preset `{code.experiment.preset}` of the code's presets, " if code else ""
    lines += [f"The published code's SAC ({code_preset}one update per env step): "
              + (f"each seed's model (`{code_tested.folder}`), mean [95 %] in the last column." if code_tested
                 else f"{NOT_RUN}.")]
    lines.append("")
    seeds = [f"seed {m.get('seed', i)}" for i, m in enumerate(tested.models)] if tested else []
    head = ["thesis row", "auvjax metric", "thesis PID", "thesis SAC", "auvjax PID"]
    head += [f"auvjax SAC {s}" for s in seeds] + ["auvjax SAC mean [95 %]"] if tested else ["auvjax SAC"]
    head += ["auvjax code's SAC mean [95 %]"]
    lines += ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    thesis_rows = [(r["metric"], project_metric(r["metric"]), _printed(r["pid"]), _printed(r["sac"]), decimals_of(
        r["metric"])) for r in table["rows"]] + [("(no thesis row)", DIVERGED, "—", "—", 1)]
    alone = (pid_alone or {}).get("hard" if table["task"] == "harder" else "simple")
    for label, metric, pid, sac, decimals in thesis_rows:
        if tested is None:
            pid_cell = f"{_cell(alone[metric], decimals)} {PID_ALONE}" if alone and metric in alone else NOT_RUN
            cells = [pid_cell, NOT_RUN]
        else:
            values = tested.per_seed(metric) if metric in tested.metrics else []
            pid_value = tested.pid(metric) if metric in tested.metrics else math.nan
            cells = [_cell(pid_value, decimals)] + [_cell(v, decimals) for v in values] + [
                _interval_cell(values, decimals)]
        code_values = code_tested.per_seed(metric) if code_tested and metric in code_tested.metrics else []
        cells.append(_interval_cell(code_values, decimals) if code_tested else NOT_RUN)
        lines.append(f"| {label} | {_code(metric)} | {pid} | {sac} | " + " | ".join(cells) + " |")
    if tested is not None and measured is not None:
        counters = [measured.training.model_counters(m) if measured.training else (None, None) for m in tested.models]
        rows = [("model tested (training episodes)", str(model), [float(m["model"]) for m in tested.models]),
                ("gradient updates at that model", "= its env steps", [as_float(c[0]) for c in counters]),
                ("env steps at that model", "not reported", [as_float(c[1]) for c in counters])]
        code_rows = _counter_means(code, code_tested)
        for (label, thesis_value, values), code_mean in zip(rows, code_rows, strict=True):
            mean = "" if label.startswith("model") else _cell(seed_interval(values)[0], 0)
            lines.append(f"| {label} | | — | {thesis_value} | — | " + " | ".join(_cell(v, 0) for v in values)
                         + f" | {mean} | {code_mean} |")
    else:
        lines.append(f"| model tested (training episodes) | | — | {model} | — | {NOT_RUN} | |")
    return lines + [""]


def _counter_means(code: Measured | None, tested: Tested | None) -> list[str]:
    """The code's SAC's cells of the three counter rows: models tested, mean updates and env steps ("" if none)."""
    if code is None or tested is None:
        return ["", "", ""]
    counters = [code.training.model_counters(m) if code.training else (None, None) for m in tested.models]
    models = ", ".join(f"{int(m['model']):,}" for m in tested.models)
    return [models] + [_cell(seed_interval([as_float(c[i]) for c in counters])[0], 0) for i in (0, 1)]


def experiment_lines(study: Sequence[Measured], skipped: Sequence[str]) -> list[str]:
    """The overview: one row per preset, its training and its validation-chosen models (test/)."""
    lines = ["| section | preset | tables (model N tested) | thesis run | seeds | training episodes per seed | "
             "updates per env step | "
             "validation-chosen models (test/) | their success, SAC mean (PID) | their Σ‖u‖ 1e5, SAC mean (PID) |",
             "|---|---|---|---:|---:|---|---:|---|---:|---:|"]
    for m in sorted(study, key=lambda m: _section_key(m.experiment.section)):
        e, training, chosen = m.experiment, m.training, m.chosen
        tables = ", ".join(f"{t} ({n}{'' if n == e.thesis_models[t] else f', the thesis: {e.thesis_models[t]}'})"
                           for n, t in sorted(e.tables.items())) or "none (a curve only)"
        head = f"| §{e.section} | `{e.preset}` | {tables} | {e.run_length or 'not stated'} |"
        if training is None:
            lines.append(f"{head} {NOT_RUN} | | | | | |")
            continue
        cfg = training.config
        rate = f"{cfg.get('updates_per_iteration', math.nan) / cfg.get('num_envs', math.nan):g}"
        episodes = ", ".join(str(n) for n in training.summary.get("episodes", []))
        if chosen is None:
            chosen_cells = [NOT_RUN, "", ""]
        else:
            chosen_cells = [", ".join(str(c["model"]) for c in chosen.models)] + [
                f"{_cell(seed_interval(chosen.per_seed(metric))[0], d)} ({_cell(chosen.pid(metric), d)})"
                for metric, d in (("success rate (%)", 1), ("mean sum ||u|| (1e5 rad/s)", 3))]
        lines.append(f"{head} {len(training.summary.get('seeds', []))} | {episodes} | {rate} | "
                     + " | ".join(chosen_cells) + " |")
    if skipped:
        lines += ["", "Presets without a `thesis:` block (not mapped to the thesis): "
                  + ", ".join(f"`{s}`" for s in skipped) + "."]
    return lines + [""]


def _section_key(section: str) -> tuple[int, ...]:
    return tuple(int(part) for part in section.split("."))


def curve_figure(path: str, title: str, xlabel: str, seeds: Sequence[Sequence[int]],
                 thesis_curve: Sequence[int] | None) -> str:
    """successes per 100 episodes: auvjax's seeds thin, their mean thick, the thesis's list dashed; returns the path."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 3.6))
    ax = fig.subplots()
    x = lambda n: BLOCK * np.arange(1, n + 1)
    for i, seed in enumerate(seeds):
        ax.plot(x(len(seed)), seed, color="C0", lw=0.8, alpha=0.55, label="auvjax, each seed" if i == 0 else None)
    if seeds:
        length = min(len(seed) for seed in seeds)
        ax.plot(x(length), np.mean([seed[:length] for seed in seeds], axis=0), color="C0", lw=2.5,
                label=f"auvjax, mean of {len(seeds)} seeds")
    if thesis_curve:
        ax.plot(x(len(thesis_curve)), thesis_curve, "k--", lw=1.5, label="thesis")
    ax.axhline(LEARNED_SUCCESS, color="0.6", lw=0.8, ls=":", label=f"{LEARNED_SUCCESS} (the findings' learning mark)")
    ax.set(title=title, xlabel=xlabel, ylabel="successes per 100 episodes", ylim=(-2, 102))
    ax.title.set_fontsize(9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    with results.atomic_write(path, binary=True) as f:
        fig.savefig(f, format="png", dpi=100)
    return path


def curve_lines(thesis: Mapping[str, Any], study: Sequence[Measured], page: str, figures_dir: str) -> list[str]:
    """One figure per experiment with a training curve (the thesis's or auvjax's), and its caption."""
    curves = {c["section"]: c for c in thesis["curves"]}
    by_curve = {m.experiment.curve or m.experiment.section: m for m in study}
    lines = []
    for section in sorted(set(curves) | set(by_curve), key=_section_key):
        curve, measured = curves.get(section), by_curve.get(section)
        seeds = measured.training.curves if measured and measured.training else []
        if curve is None and not seeds:
            continue
        offset = curve["after_pid_episodes"] if curve else 0
        name = curve["description"] if curve else f"§{section} (the thesis prints no training list)"
        xlabel = f"training episodes after the first {offset} PID episodes" if offset else "training episodes"
        path = curve_figure(os.path.join(figures_dir, f"training_{section}.png"), f"§{section}: {name}"[:110],
                            xlabel, seeds, curve["successes"] if curve else None)
        thesis_text = (f"thesis: successes of the {curve['produced_by']}, {len(curve['successes'])} blocks (stated run "
                       f"{curve['stated_run_length_note']})" if curve else "thesis: no list printed")
        auvjax_text = (f"auvjax: preset `{measured.experiment.preset}`, {len(seeds)} seed(s)"
                       + (f", counted after its {measured.training.demonstration_offset()} PID episodes"
                          if measured.training and measured.training.demonstration_offset() else "")
                       if seeds and measured else f"auvjax: {NOT_RUN}")
        lines += [f"**§{section}** — {thesis_text}; {auvjax_text}.", "",
                  f"![§{section} successes per 100 training episodes]({os.path.relpath(path, os.path.dirname(page))})",
                  ""]
    return lines


def _status_cell(finding: Any, numbers: Numbers) -> str:
    """auvjax's status of a finding on one study's numbers, and the tables it could not use yet."""
    status: Status = finding.check(numbers)
    missing = not_run(finding, numbers)
    partial = (f" (on {', '.join(t for t in finding.tables if t not in missing)}; {', '.join(missing)} not run yet)"
               if missing and status is not None else "")
    return f"**{STATUS_WORDS['auvjax'][status]}**{partial}"


def finding_lines(thesis: Mapping[str, Any], study: Sequence[Measured], code: Sequence[Measured] = ()) -> list[str]:
    ours, theirs, code_numbers = auvjax_numbers(thesis, study), thesis_numbers(thesis), auvjax_numbers(thesis, code)
    lines = ["| thesis's finding | evidence | rule (status \"yes\" when it holds) | the rule on the thesis's numbers | "
             "auvjax, the text's SAC | auvjax, the code's SAC |", "|---|---|---|---|---|---|"]
    for finding in FINDINGS:
        lines.append(f"| {finding.text} | {finding.evidence} | {finding.rule} | "
                     f"{STATUS_WORDS['thesis'][finding.check(theirs)]} | {_status_cell(finding, ours)} | "
                     f"{_status_cell(finding, code_numbers)} |")
    return lines + [""]


def build_page(thesis: Mapping[str, Any], study: Sequence[Measured], skipped: Sequence[str], page: str,
               figures_dir: str, command: str, study_dir: str, presets_dir: str,
               pid_alone: Mapping[str, Mapping[str, float]] | None = None, code: Sequence[Measured] = ()) -> str:
    """The page's markdown (writing its figures into `figures_dir`); `code`: the code's SAC's study, if run."""
    by_table = {t: m for m in study for t in m.experiment.tables.values()}
    code_by_table = {t: m for m in code for t in m.experiment.tables.values()}
    run = sum(1 for t, m in by_table.items() if m.model_of(t) in m.tested)
    cpu = provenance.cpu_info()
    mapping = [f"| {row} | {_code(project_metric(row))} |" for row in THESIS_ROWS]
    lines = [
        "# The thesis's chapter 6 beside auvjax", "",
        f"Written by `{command}` at commit `{provenance.git_commit(os.path.dirname(os.path.abspath(__file__)))}` on "
        f"{cpu.get('model') or cpu.get('processor') or 'unknown'} "
        f"({cpu.get('logical_cpus')} logical CPUs, {cpu.get('machine')}), from the study folder `{study_dir}` and "
        f"the presets `{presets_dir}`. The thesis's numbers (Y. Sola, ENSTA Bretagne, chapter 6) are "
        "`auvjax/experiments/thesis/chapter6.json`, as printed: \"X\" where the thesis has no value, Σ‖u‖ in units "
        "of 1e5.",
        "", f"**{run} of {len(thesis['tables'])} tables run.** Per table: the thesis's PID and SAC; auvjax's PID on "
        "the same paired test episodes as its SAC; auvjax's SAC per seed (each seed's model N, the thesis's tested "
        f"model N) and the mean over seeds with its 95 % percentile-bootstrap interval (scipy.stats.bootstrap, "
        f"{RESAMPLES:,} resamples, seed {BOOTSTRAP_SEED}; one seed: no interval).", "",
        "## Which auvjax metric answers which thesis row", "",
        "| thesis row | auvjax metric (`metrics.summary`, seeds.json) |", "|---|---|", *mapping,
        f"| (none: the thesis has no such outcome) | {_code(DIVERGED)} |", "",
        "\"(Success)\" rows are over the successful test episodes only, as auvjax's \" (S)\" metrics. ‖u‖ is the "
        "norm of the six thruster commands: the thesis's thruster inputs, auvjax's propeller-speed commands in rad/s. "
        f"auvjax counts a diverged episode (non-finite state or invalid action) apart from collisions (`{DIVERGED}`, "
        "an extra row), so its four rates sum to 100.", "",
        "**Gradient updates and env steps per tested model.** auvjax's are recorded, not computed: the counters at "
        "each checkpoint are the `grad_steps` and `env_steps` columns of the training's validation.csv (one row per "
        "model and seed; the checkpoint's meta.json where a row is missing). The thesis made one gradient update per "
        "env step and reports neither count (only episodes), so its updates equal its env steps, unknown.", "",
        "## The experiments", "", *experiment_lines(study, skipped),
        "## The tables", "",
        f"{PID_ALONE} A table whose SAC is not run yet has auvjax's PID alone (`benchmarks/pid_table.py "
        "--episodes 500 --seed 0`, its default variant on the table's task): the same paired test episodes as the "
        "study's evaluations, whose PID column it equals.", ""]
    for table in thesis["tables"]:
        lines += table_lines(table, by_table.get(table["table"]), pid_alone, code_by_table.get(table["table"]))
    lines += ["## Training: successes per 100 episodes", "",
              "auvjax's seeds thin, their mean thick, the thesis's list dashed (one entry per block of 100 episodes). "
              "Where the PID drives the training (learning from demonstration) the successes are the PID's, in the "
              "thesis as in auvjax.", "", *curve_lines(thesis, study, page, figures_dir),
              "## Findings", "",
              "Each status is computed from the numbers above by the rule beside it "
              "(auvjax/experiments/thesis/findings.py); "
              "the rule is also applied to the thesis's own numbers, where every rule should hold. A rule that needs "
              "an experiment not run yet says so. Each finding is judged on both of auvjax's SACs: the thesis text's "
              "(the presets above) and the published code's (its presets, at one update per env step).", "",
              *finding_lines(thesis, study, code)]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Exit 0 once the page and its figures are written; 2 with one line on a missing or unreadable input."""
    parser = argparse.ArgumentParser(prog="python -m auvjax.experiments.thesis",
                                     description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study-dir", default="runs/thesis", help="the thesis study folder study.py wrote")
    parser.add_argument("--presets-dir", default="configs/thesis", help="the presets with their thesis: blocks")
    parser.add_argument("--out", default="docs/results/study-reproduced.md", help="the page written")
    parser.add_argument("--figures-dir", default=None, help="where the figures go (default: beside the page, "
                        "in a folder of its name: docs/results/study-reproduced/)")
    parser.add_argument("--thesis", default=THESIS_FILE,
                        help="the thesis's numbers (auvjax/experiments/thesis/chapter6.json)")
    parser.add_argument("--code-study-dir", default=CODE_STUDY, help="the study folder of the published code's SAC "
                        "(study.py on --code-presets-dir); a missing folder: its column says not run yet")
    parser.add_argument("--code-presets-dir", default="configs/thesis_code", help="the code's SAC's presets")
    parser.add_argument("--pid-table", default=PID_TABLE, help="the PID alone on both tasks (benchmarks/pid_table.py's "
                        "pid_table.json), for the tables not run yet; a missing file: none")
    args = parser.parse_args(argv)
    figures_dir = args.figures_dir or os.path.splitext(args.out)[0]
    command = "python -m auvjax.experiments.thesis" + "".join(
        f" {shlex.quote(a)}" for a in (sys.argv[1:] if argv is None else argv))
    try:
        thesis = load_thesis(args.thesis)
        experiments, skipped = read_presets(args.presets_dir, thesis)
        if not os.path.isdir(args.study_dir):
            raise InputError(f"study folder {args.study_dir!r} does not exist (study.py writes it; an empty folder "
                             "gives the thesis's numbers alone)")
        study = read_study(args.study_dir, experiments)
        code: list[Measured] = []
        if os.path.isdir(args.code_study_dir):
            code = read_study(args.code_study_dir, read_presets(args.code_presets_dir, thesis)[0])
        text = build_page(thesis, study, skipped, args.out, figures_dir, command, args.study_dir, args.presets_dir,
                          read_pid_alone(args.pid_table), code)
        results.write_text_atomic(args.out, text)
    except (InputError, OSError) as error:
        fail(str(error))
    print(f"wrote {args.out} and its figures in {figures_dir}")
    return 0

