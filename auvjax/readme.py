"""The README's generated blocks, made from the committed results summaries by `python -m auvjax.pages`.

`headline`: the default SAC against the PID on the paired test episodes of its 4-seed run, and its
failures on fresh episodes; `thesis`: each of the thesis's findings marked under both of auvjax's
SACs, as docs/results/study-reproduced.md marks them. Nothing in the blocks is typed by hand.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from auvjax.evaluation.selection import clopper_pearson
from auvjax.experiments.thesis.findings import FINDINGS, not_run
from auvjax.experiments.thesis.page import CODE_STUDY, STATUS_WORDS, auvjax_numbers
from auvjax.experiments.thesis.study_files import (
    THESIS_FILE,
    InputError,
    load_thesis,
    read_json,
    read_presets,
    read_study,
)

RESULTS = os.path.join("benchmarks", "results")
HEADLINE_RUN = os.path.join(RESULTS, "default4_tail")  # train.py --seeds 4, then evaluate.py --all-seeds
FRESH_TAIL = os.path.join(RESULTS, "failures", "model_2966_test10000_seed4242.json")  # a fresh seed's tail
ENSEMBLE_RUN = os.path.join(RESULTS, "ensemble4")  # train.py --seeds 4 --stop-on ensemble, tested as an ensemble
ENSEMBLE_TESTS = ("test.json", "test_seed7.json")
STUDIES = {"text": (os.path.join(RESULTS, "thesis"), "configs/thesis"),
           "code": (CODE_STUDY, "configs/thesis_code")}
SUCCESS, ENERGY, STEPS = "success rate (%)", "mean sum ||u|| (1e5 rad/s)", "mean steps"
TEST_FILE = "test.json"  # a run's test: {"metrics": the evaluation's metrics.json, "intervals": its seeds.json}


def read_test(run: str) -> dict[str, Any]:
    """RUN/test.json: the `evaluate.py --all-seeds` evaluation of the run's seeds, its two summaries in one file."""
    test = read_json(os.path.join(run, TEST_FILE), "the run's test summary")
    if not isinstance(test, dict) or not {"metrics", "intervals"} <= set(test):
        raise InputError(f"{run}/{TEST_FILE} is not a test summary (no metrics and intervals)")
    return test


FAILURE_RATES = {"collision": "collision rate (%)", "timeout": "timeout rate (%)", "diverged": "diverged rate (%)"}


def column_failures(row: Mapping[str, float]) -> dict[str, int]:
    """{kind: episodes} of a metrics.json column: each rate's whole number of the column's episodes (the rates
    were counts / episodes)."""
    return {kind: round(float(row["episodes"]) * float(row[metric]) / 100.0) for kind, metric in FAILURE_RATES.items()}


def test_failures(metrics: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
    """The failures of a test's seeds (its "SAC seed ..." columns of metrics.json), each seed's and pooled with the
    exact 95 % interval, by kind, and the baseline's (its first other column) on the same episodes
    (`column_failures`)."""
    sacs = [column_failures(row) for name, row in metrics.items() if name.startswith("SAC seed")]
    episodes_per_seed = [int(row["episodes"]) for name, row in metrics.items() if name.startswith("SAC seed")]
    baseline = next(name for name in metrics if not name.startswith("SAC"))
    per_seed = [sum(counts.values()) for counts in sacs]
    episodes = sum(episodes_per_seed)
    low, high = clopper_pearson(sum(per_seed), episodes)
    return {"per_seed": per_seed, "episodes_per_seed": episodes_per_seed[0], "episodes": episodes,
            "kinds": {kind: sum(counts[kind] for counts in sacs) for kind in FAILURE_RATES},
            "low": low, "high": high, "baseline": baseline,
            "baseline_failures": sum(column_failures(metrics[baseline]).values())}


def _span(values: Sequence[float], fmt: str) -> str:
    low, high = min(values), max(values)
    return format(low, fmt) if format(low, fmt) == format(high, fmt) else f"{format(low, fmt)} to {format(high, fmt)}"


def ensemble_sentence(run: str = ENSEMBLE_RUN, tests: Sequence[str] = ENSEMBLE_TESTS) -> str:
    """The seeds as one controller: its failures and energy on each test of the run (the "SAC ensemble" column
    against the PID), and its training's cost."""
    summary = read_json(os.path.join(run, "summary.json"), "the ensemble's training summary")
    rows = [(test["metrics"]["SAC ensemble"], test["metrics"]["PID"])
            for test in (read_json(os.path.join(run, name), "the ensemble's test") for name in tests)]
    count = lambda row: sum(column_failures(row).values())
    failed, episodes = sum(count(mine) for mine, _ in rows), int(sum(mine["episodes"] for mine, _ in rows))
    low, high = clopper_pearson(failed, episodes)
    saving = [100.0 * (1.0 - mine[ENERGY] / pid[ENERGY]) for mine, pid in rows]
    return (f"The {len(summary['seeds'])} seeds flown as one controller, the mean of their commands (`train.py --seeds "
            f"{len(summary['seeds'])} --stop-on ensemble`, then `evaluate.py --model runs/train --ensemble`; "
            f"`{run}/`): {failed} failures in {episodes:,} fresh test episodes ({100.0 * failed / episodes:.2f} % "
            f"[{100 * low:.2f}, {100 * high:.2f}]), the PID {sum(count(pid) for _, pid in rows)}, with "
            f"**{_span(saving, '.0f')} % less energy**, after {_span(summary['grad_steps'], ',')} updates and "
            f"{_span(summary['env_steps'], ',')} env steps per seed.")


def headline(run: str = HEADLINE_RUN, fresh_tail: str = FRESH_TAIL) -> str:
    """The headline paragraph: the 4-seed run's test table in words, its failures there with their exact interval,
    its cost and its stop, and the failures of a model nobody tuned on, on fresh episodes."""
    table = read_test(run)["metrics"]
    summary = read_json(os.path.join(run, "summary.json"), "the headline's training summary")
    pid = table["PID"]
    sacs = [row for name, row in table.items() if name.startswith("SAC seed")]
    saving = [100.0 * (1.0 - row[ENERGY] / pid[ENERGY]) for row in sacs]
    fewer = [100.0 * (1.0 - row[STEPS] / pid[STEPS]) for row in sacs]
    failures = test_failures(table)
    failed, pid_failed, tested = failures["per_seed"], failures["baseline_failures"], failures["episodes"]
    low, high = failures["low"], failures["high"]
    done = summary["stop_rule"]["done_at"]
    stop = (f"train.py's stop (no more failures than the PID's on {summary['validation']['episodes']:,} validation "
            f"episodes, at most {summary['stop_rule']['energy_ratio']:g} x its Σ‖u‖, "
            f"{summary['stop_rule']['patience']} validations in a row) "
            + ("ended every seed" if all(m is not None for m in done) else
               f"had ended {sum(m is not None for m in done)} of the {len(done)} seeds when the program hit its "
               f"episode limit (at {min(summary['episodes']):,} episodes)"))
    fresh = read_json(fresh_tail, "the fresh seed's failures")["controllers"]
    sac, pid_fresh = fresh["SAC"], fresh["PID"]
    return (
        f"**Headline** ({len(sacs)} seeds of `python train.py`, each tested on {int(pid['episodes']):,} paired "
        f"episodes of an unused seed on the published code's waypoint box with the study's noise; `{run}/`): "
        f"the SAC reaches {_span([r[SUCCESS] for r in sacs], '.1f')} % "
        f"success against the study's PID's {pid[SUCCESS]:.1f} % with **{_span(saving, '.0f')} % less energy** "
        f"(Σ‖u‖) in {_span(fewer, '.0f')} % fewer steps, after {_span(summary['grad_steps'], ',')} updates and "
        f"{_span(summary['env_steps'], ',')} env steps per seed; {stop}. How often it fails: "
        f"{' / '.join(map(str, failed))} of each seed's {int(sacs[0]['episodes']):,} test episodes, "
        f"{100.0 * sum(failed) / tested:.2f} % [{100 * low:.2f}, {100 * high:.2f}] at 95 %, where the PID failed "
        f"{pid_failed}; an earlier training's model, of a training seed and a test seed nobody tuned on: "
        f"{sac['failures']} in "
        f"{sac['episodes']:,} ({100 * sac['failures'] / sac['episodes']:.2f} % [{sac['failure_low_pct']:.2f}, "
        f"{sac['failure_high_pct']:.2f}]), the PID {pid_fresh['failures']} "
        f"([docs/results/failures.md](docs/results/failures.md): where and how it fails). {ensemble_sentence()} "
        f"The tables, the harder task and the BlueROV2 Heavy: [docs/results/headline.md](docs/results/headline.md).\n")


Mark = tuple[str | None, Sequence[str]]  # a finding's status (yes, partly, no, untestable, None: not run), and
# the thesis tables it rests on that have not run yet


def finding_statuses(studies: Mapping[str, tuple[str, str]] = STUDIES,
                     thesis_file: str = THESIS_FILE) -> dict[str, list[Mark]]:
    """{SAC: [each finding's mark]} in FINDINGS' order."""
    thesis = load_thesis(thesis_file)
    out: dict[str, list[Mark]] = {}
    for name, (study_dir, presets_dir) in studies.items():
        measured = read_study(study_dir, read_presets(presets_dir, thesis)[0]) if os.path.isdir(study_dir) else []
        numbers = auvjax_numbers(thesis, measured)
        out[name] = [(finding.check(numbers), not_run(finding, numbers)) for finding in FINDINGS]
    return out


def _mark_words(mark: Mark) -> str:
    status, missing = mark
    words = {**STATUS_WORDS["auvjax"], "no": "**not reproduced**"}  # the page's words, a failure in bold
    return words[status] + (f" (on part: {', '.join(missing)} not run yet)" if missing and status is not None else "")


def thesis_block(statuses: Mapping[str, Sequence[Mark]] | None = None) -> str:
    """The findings as a table: each of the thesis's findings, marked under the text's SAC and the code's."""
    statuses = finding_statuses() if statuses is None else statuses
    rows = [f"| {finding.text} | {_mark_words(statuses['text'][i])} | {_mark_words(statuses['code'][i])} |"
            for i, finding in enumerate(FINDINGS)]
    return ("[docs/results/study-reproduced.md](docs/results/study-reproduced.md) sets every table of the thesis's "
            "chapter 6 beside auvjax's (its PID on the same paired episodes, 4 seeds of each SAC with intervals) and "
            "marks each finding by a stated rule, under the SAC as the thesis's text describes it (`configs/thesis/`) "
            "and as its author's published code ran it (`configs/thesis_code/`, one update per env step: "
            "[docs/task.md](docs/task.md) §5):\n\n| the thesis's finding | the text's SAC | the code's SAC |\n"
            "|---|---|---|\n" + "\n".join(rows) + "\n")
