"""The figures of the README and the result pages, generated from the committed summaries: `python -m auvjax.pages`.

A page holds generated blocks, each between `<!-- generated: NAME [ARGUMENT] -->` and
`<!-- end generated -->`. The generators:
- `headline` and `thesis` (the README's: `auvjax.readme`);
- `seeds_table RUN`: the test table of a multi-seed run, from RUN/test.json (an `evaluate.py --all-seeds`
  evaluation's metrics.json and seeds.json in one file: `--test-summary EVAL_DIR RUN` writes it) and
  RUN/summary.json (its training's), with the evaluation's config.json for the vehicle's command unit: one
  column for the baseline, one per seed with its model, then the mean across seeds with its
  bootstrap interval, Σ‖u‖ (and the energy) against the baseline, and the training's cost.
- `failure_classes RUN`: where and how the baseline and each seed's tested model failed, from
  RUN/test_failure_classes.json (`benchmarks/failure_analysis.py --summary-into`);
- the tables of other shapes (several runs side by side, the PID variants, failure counts, the study's
  table, the throughput): `auvjax.page_tables`.
Run from the repository's root, it rewrites the blocks of README.md, benchmarks/README.md and of
every page under docs/ that has one; `--check` writes nothing and exits 1 when a page differs from
what the summaries give (tests/test_pages.py runs it). A new result is a new summary file and a rerun of this command.
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from auvjax import page_tables, readme
from auvjax.evaluation.paired import baseline_of
from auvjax.experiments.thesis.study_files import read_json
from auvjax.files import results
from auvjax.vehicles import load_vehicle

BLOCK = re.compile(r"(<!-- generated: (\w+)(?: ([^>]*?))? -->\n)(.*?)(<!-- end generated -->)", re.S)
PERCENT_METRICS = ("success rate (%)", "collision rate (%)", "timeout rate (%)", "diverged rate (%)")
TABLE_METRICS = (*PERCENT_METRICS, "mean steps", "mean d_delta (m)", "mean ||u|| (rad/s)",
                 "mean sum ||u|| (1e5 rad/s)", "mean energy (Wh)")


COMMAND_METRICS = {"mean ||u|| (rad/s)": ("mean ‖u‖", 1.0), "mean sum ||u|| (1e5 rad/s)": ("mean Σ‖u‖", 1e5)}
AGAINST_BASELINE = {"mean sum ||u|| (1e5 rad/s)": "mean Σ‖u‖", "mean energy (Wh)": "mean energy"}  # a row each in %


def _number(metric: str, value: Any, scale: float = 1.0, mean: bool = False) -> str:
    """A table's cell: a rate with one decimal (a mean across seeds with two where it needs them), else 4 digits."""
    if value is None or not math.isfinite(float(value)):
        return "n/a"
    if metric in PERCENT_METRICS:
        return f"{float(value):.2f}".removesuffix("0") if mean else f"{float(value):.1f}"
    return f"{float(value) * scale:.4g}"


def _row_names(run: str) -> dict[str, tuple[str, float]]:
    """{metric: (the row's name, the factor on its values)}: the command rows in the unit of the run's vehicle.

    A summary's ‖u‖ columns are named in rad/s, a thruster's unit; a vehicle whose commands are another
    unit (a fin vehicle's fractions of full scale) gets its rows named in that unit, read from RUN/config.json.
    """
    names = {metric: (metric.replace("sum ||u||", "Σ‖u‖").replace("||", "‖"), 1.0) for metric in TABLE_METRICS}
    config_path = os.path.join(run, "config.json")
    if not os.path.isfile(config_path):
        return names
    vehicle = load_vehicle(read_json(config_path, "the evaluation's config")["env"]["vehicle"])
    unit = vehicle.actuators.command_labels.unit
    if unit != "rad/s":
        names.update({metric: (f"{name} ({unit})", 1.0 if scale == 1.0 else 1e5)
                      for metric, (name, scale) in COMMAND_METRICS.items()})
    return names


def _savings(row: Mapping[str, Any], baseline: str) -> list[str]:
    """Each seed's and the mean's value against the baseline's, in % ("-29": 29 % below it)."""
    base = float(row[baseline])
    against = lambda value: f"{100.0 * (float(value) / base - 1.0):+.0f}" if base else "n/a"
    return [against(value) for value in row["per_seed"]] + [against(row["mean"])]


def _training_line(run: str, summary: Mapping[str, Any]) -> str:
    """The training's cost: updates and env steps per seed, wall time, and where the stop found each seed done."""
    cost = list(zip(summary["grad_steps"], summary["env_steps"], strict=True))
    costs = (f"each of the {len(cost)} seeds {cost[0][0]:,} updates and {cost[0][1]:,} env steps" if len(set(cost)) == 1
             else "; ".join(f"seed {seed}: {updates:,} updates, {steps:,} env steps"
                            for seed, (updates, steps) in zip(summary["seeds"], cost, strict=True)))
    if "wall_time_s" in summary:
        costs += (f", {summary['wall_time_s']:.0f} s for the {len(cost)}-seed program "
                  f"({summary['compile_s']:.0f} s of it compile)")
    done = (summary.get("stop_rule") or {}).get("done_at")
    if done:
        judged = "the seeds as one controller (--stop-on ensemble) done at model" if (
            len(done) == 1 and len(cost) > 1) else "seeds done at models"
        costs += f"; {judged} {' / '.join(str(model) for model in done)}"
    return f"Training ({run}/summary.json): {costs}.\n"


def seeds_table(run: str) -> str:
    """The markdown test table of the multi-seed run folder `run` (module docstring)."""
    test = readme.read_test(run)
    columns, seeds = test["metrics"], test["intervals"]
    summary = read_json(os.path.join(run, "summary.json"), "the training summary")
    intervals, models = seeds["metrics"], seeds["models"]
    baseline = baseline_of(intervals)
    percent = f"{100 * seeds['confidence']:g} %"
    header = [f"{int(columns[baseline]['episodes'])} paired test episodes", baseline,
              *[f"seed {m['seed']} (model {m['model']})" for m in models], f"SAC mean [{percent} bootstrap]"]
    lines = ["| " + " | ".join(header) + " |", "|---|" + "---:|" * (len(header) - 1)]
    names = _row_names(run)
    for metric in (m for m in TABLE_METRICS if m in intervals):
        row, (name, scale) = intervals[metric], names[metric]
        number = lambda value, mean=False: _number(metric, value, scale, mean)  # noqa: B023 (this iteration only)
        cells = [number(row[baseline]), *[number(v) for v in row["per_seed"]],
                 f"{number(row['mean'], True)} [{number(row['low'], True)}, {number(row['high'], True)}]"]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        if metric in AGAINST_BASELINE:
            lines.append(f"| {AGAINST_BASELINE[metric]} against the {baseline} (%) | | "
                         + " | ".join(_savings(row, baseline)) + " |")
    return "\n".join(lines) + "\n\n" + _training_line(run, summary)


def failure_classes(run: str) -> str:
    """The markdown table of where and how each seed's tested model and the baseline failed, from
    RUN/test_failure_classes.json (`benchmarks/failure_analysis.py --summary-into`, one entry per seed)."""
    seeds = read_json(os.path.join(run, "test_failure_classes.json"), "the failure classes")["seeds"]
    if not seeds:
        raise ValueError(f"{run}/test_failure_classes.json holds no seed")
    baseline = seeds[0]["baseline"]
    columns = [(baseline, seeds[0]["controllers"][baseline])] + [
        (f"SAC seed {entry['seed']} (model {entry['model']})", entry["controllers"]["SAC"]) for entry in seeds]
    header = [f"failed test episodes (of {columns[0][1]['episodes']}), by class", *[name for name, _ in columns]]
    lines = ["| " + " | ".join(header) + " |", "|---|" + "---:|" * len(columns),
             "| all failures | " + " | ".join(str(c["failures"]) for _, c in columns) + " |"]
    label = lambda name: "of which it came to the sphere first (overshoot)" if name == "overshoot" else name
    lines += [f"| {label(name)} | " + " | ".join(str(c["classes"][name]) for _, c in columns) + " |"
              for name in columns[0][1]["classes"] if any(c["classes"][name] for _, c in columns)]
    return "\n".join(lines) + "\n"


GENERATORS: dict[str, Callable[..., str]] = {"headline": readme.headline, "thesis": readme.thesis_block,
                                             "seeds_table": seeds_table, "failure_classes": failure_classes,
                                             **page_tables.GENERATORS}


def write_test_summary(evaluation: str, run: str, name: str = readme.TEST_FILE) -> str:
    """RUN/test.json (`readme.read_test`, or RUN/`name`) from the evaluation folder's metrics.json and seeds.json
    (null for an evaluation of one SAC column, without --all-seeds), with its test episodes' count and seed."""
    config = read_json(os.path.join(evaluation, "config.json"), "the evaluation's config")
    seeds = os.path.join(evaluation, "seeds.json")
    test = {"metrics": read_json(os.path.join(evaluation, "metrics.json"), "the evaluation's metrics"),
            "intervals": read_json(seeds, "the evaluation's seed intervals") if os.path.isfile(seeds) else None,
            "episodes": config["episodes"], "seed": config["seed"]}
    return results.write_json_atomic(os.path.join(run, name), test)


def blocks_of(text: str) -> list[tuple[str, str | None]]:
    """The (generator, argument) of each generated block of `text`, in order."""
    return [(match.group(2), match.group(3)) for match in BLOCK.finditer(text)]


def render(text: str, generators: Mapping[str, Callable[..., str]] = GENERATORS) -> str:
    """`text` with each generated block's body made again by its generator; an unknown generator: KeyError."""
    def body(match: re.Match[str]) -> str:
        name, argument = match.group(2), match.group(3)
        if name not in generators:
            raise KeyError(f"generated block {name!r} has no generator (known: {sorted(generators)})")
        made = generators[name](argument) if argument is not None else generators[name]()
        return match.group(1) + made + match.group(5)
    return BLOCK.sub(body, text)


def generated_pages(root: str = ".") -> list[str]:
    """README.md, benchmarks/README.md and every page under docs/ with a generated block."""
    candidates = [os.path.join(root, "README.md"), os.path.join(root, "benchmarks", "README.md"),
                  *sorted(glob.glob(os.path.join(root, "docs", "**", "*.md"), recursive=True))]
    pages = []
    for path in candidates:
        with open(path, encoding="utf-8") as f:
            if BLOCK.search(f.read()):
                pages.append(path)
    return pages


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auvjax.pages", description=__doc__.split("\n\n")[0])
    parser.add_argument("pages", nargs="*", help="pages to rewrite (default: README.md, docs/ pages with blocks)")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a page is not up to date")
    parser.add_argument("--test-summary", nargs=2, metavar=("EVAL_DIR", "RUN"),
                        help="write RUN/test.json from an evaluate.py --all-seeds folder's metrics.json and seeds.json")
    parser.add_argument("--test-name", default=readme.TEST_FILE,
                        help=f"with --test-summary: the file's name in RUN (default {readme.TEST_FILE})")
    args = parser.parse_args(argv)
    if args.test_summary:
        evaluation, run = args.test_summary
        print(f"wrote {write_test_summary(evaluation, run, name=args.test_name)}")
        return 0
    stale = []
    for page in args.pages or generated_pages():
        with open(page, encoding="utf-8") as f:
            current = f.read()
        fresh = render(current)
        if fresh == current:
            continue
        stale.append(page)
        if not args.check:
            results.write_text_atomic(page, fresh)
            print(f"wrote {page}'s blocks: {', '.join(name for name, _ in blocks_of(current))}")
    if args.check and stale:
        print(f"generated blocks out of date in {', '.join(stale)}; run python -m auvjax.pages")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
