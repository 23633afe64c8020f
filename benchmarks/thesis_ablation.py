"""The published code's SAC, one difference at a time: §6.3.2.1's Tables 6.2 and 6.3, per ablation preset.

Reads a study folder of `configs/thesis_ablation/` (study.py's layout: OUT/<preset>/test_<N>/seeds.json, each seed's
model N against the PID on the same paired test episodes; OUT/<preset>/train/validation.csv, the updates and env steps
at each model) and writes one page (default docs/results/thesis-ablation.md): per tested model, one row per preset
with every seed's success, collision and timeout rates, steps, mean ||u|| and sum ||u||, the mean over seeds with its
95 % bootstrap interval (study.py's), the PID's value on the same episodes, the updates and env steps per seed at that
model and the training's minutes; the thesis's own SAC and PID of the table beside them
(auvjax/experiments/thesis/chapter6.json). A preset not run yet is listed as such. Exit 0 when written; 2, with
one line, on an unreadable input.

    .venv/bin/python benchmarks/thesis_ablation.py --study-dir runs/thesis_ablation

`--write-summary DIR/study_summary.json` also writes the numbers the page reads (each test's models and
metrics, each training's summary.json and validation.csv counters) as one file, the format of
`python -m auvjax.experiments.thesis.summary`; a study folder holding that file is read from it alone
(benchmarks/results/thesis_ablation/ holds the committed study's).
"""

import argparse
import csv
import json
import os
import shlex
import sys

from auvjax.cli import fail, run_script
from auvjax.experiments.thesis.study_files import SUMMARY_FILE, SUMMARY_FORMAT, THESIS_FILE
from auvjax.files import provenance, results

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# preset -> what it switches to the published code's (docs/task.md §5's numbers), in the page's order
PRESETS = {
    "text": "none (configs/thesis, the text's SAC)",
    "alpha_1": "2: alpha 1",
    "likelihood_ratio": "3: likelihood-ratio gradient + penalties",
    "second_arrival": "4: bootstrapped second-arrival success",
    "observed_distance": "5: reward on the observed distance",
    "sampled_test": "6: sampled test actions (text's models)",
    "code_batched": "2-6 together",
}
MODELS = {600: "6.2", 1300: "6.3"}
COLUMNS = (("success rate (%)", "Success rate (%)", 1), ("collision rate (%)", "Collision rate (%)", 1),
           ("timeout rate (%)", "Timeout failure rate (%)", 1), ("mean steps", "Mean number of steps", 0),
           ("mean ||u|| (rad/s)", "Mean of ‖u‖", 0), ("mean sum ||u|| (1e5 rad/s)", "Mean of Σ‖u‖ (·10^5)", 3))


def read_json(path: str):
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read {path}: {error}") from None


def read_counters(path: str) -> dict[tuple[int, int], tuple[int, int]]:
    """{(model, member): (updates, env steps)} of a training's validation.csv."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            return {(int(r["model"]), int(r["member"])): (int(r["grad_steps"]), int(r["env_steps"]))
                    for r in csv.DictReader(f)}
    except (OSError, KeyError, ValueError) as error:
        raise ValueError(f"cannot read {path}: {error}") from None


class Study:
    """The study's tests and trainings as the page reads them: its study_summary.json where it has one (the files
    below, in one file: `--write-summary`), else its folders: each test's seeds.json, each training's summary.json
    and validation.csv."""

    def __init__(self, study_dir: str):
        self.study_dir = study_dir
        path = os.path.join(study_dir, SUMMARY_FILE)
        self.packed = read_json(path) if os.path.isfile(path) else None
        if self.packed is not None and self.packed.get("format") != SUMMARY_FORMAT:
            raise ValueError(f"{path} is not a study summary (format {SUMMARY_FORMAT!r})")

    def tested(self, name: str, model: int) -> dict | None:
        """The seeds.json of preset `name`'s test of model `model` (models, metrics), None if not run."""
        if self.packed is not None:
            return self.packed["tests"].get(f"{name}/test_{model}")
        path = os.path.join(self.study_dir, name, f"test_{model}", "seeds.json")
        return read_json(path) if os.path.isfile(path) else None

    def training(self, name: str) -> tuple[dict, dict[tuple[int, int], tuple[int, int]]]:
        """(summary.json, validation.csv's counters) of the training `name`."""
        if self.packed is not None:
            entry = self.packed["trainings"][name]
            return entry["summary"], {(m, s): (g, e) for m, s, g, e in entry["counters"]}
        train = os.path.join(self.study_dir, name, "train")
        return read_json(os.path.join(train, "summary.json")), read_counters(os.path.join(train, "validation.csv"))

    def summary(self) -> dict:
        """The study's summary (the format of auvjax.experiments.thesis's): every test and training the page reads."""
        tests = {f"{name}/test_{model}": {"models": t["models"], "metrics": t["metrics"], "episodes": None}
                 for name in PRESETS for model in MODELS if (t := self.tested(name, model)) is not None}
        trainings = {}
        for name in sorted({training_of(name) for name in PRESETS}):
            if os.path.isfile(os.path.join(self.study_dir, name, "train", "summary.json")):
                summary, counts = self.training(name)
                trainings[name] = {"config": {}, "summary": summary, "curves": [],
                                   "counters": [[m, s, *c] for (m, s), c in sorted(counts.items())]}
        return {"format": SUMMARY_FORMAT, "trainings": trainings, "tests": tests}


def training_of(name: str) -> str:
    return "text" if name == "sampled_test" else name  # sampled_test tests the text preset's training


def counters(study: Study, name: str, tested_models: list[dict]) -> tuple[list[int], list[int]]:
    """(updates, env steps) per seed at each seed's tested model, from the training's validation.csv."""
    _, rows = study.training(name)
    keys = [(int(m["model"]), int(m["seed_index"])) for m in tested_models]
    if any(key not in rows for key in keys):
        raise ValueError(f"{name}'s training has no validation row for a tested model: "
                         f"{[m['model'] for m in tested_models]}")
    return [rows[key][0] for key in keys], [rows[key][1] for key in keys]


def cell(entry: dict, decimals: int) -> str:
    seeds = " / ".join(f"{v:.{decimals}f}" for v in entry["per_seed"])
    return f"{seeds}; **{entry['mean']:.{decimals}f}** [{entry['low']:.{decimals}f}, {entry['high']:.{decimals}f}]"


def table(study: Study, model: int, thesis: dict) -> list[str]:
    rows = {r["metric"]: r for r in thesis["rows"]}
    head = ["preset", "the code's", *(label for _, label, _ in COLUMNS), "updates per seed", "env steps per seed",
            "training min"]
    lines = [f"### Model {model} (Table {MODELS[model]})", "",
             "Each cell: the 4 seeds; **mean** [95 % bootstrap interval over seeds].", "",
             "| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    pids: dict[tuple[str, ...], list[str]] = {}  # the PID's cells on a preset's episodes -> the presets with them
    for name, switched in PRESETS.items():
        tested = study.tested(name, model)
        if tested is None:
            lines.append(f"| `{name}` | {switched} | not run yet |" + " |" * (len(head) - 3))
            continue
        metrics = tested["metrics"]
        pid = tuple(f"{metrics[metric]['PID']:.{decimals}f}" for metric, _, decimals in COLUMNS)
        pids.setdefault(pid, []).append(f"`{name}`")
        updates, env_steps = counters(study, training_of(name), tested["models"])
        summary, _ = study.training(training_of(name))
        minutes = summary.get("wall_time_s", float("nan")) / 60
        values = [cell(metrics[metric], decimals) for metric, _, decimals in COLUMNS]
        lines.append(f"| `{name}` | {switched} | " + " | ".join(values) + " | "
                     + " / ".join(f"{u:,}" for u in updates) + " | " + " / ".join(f"{s:,}" for s in env_steps)
                     + f" | {minutes:.1f} |")
    for pid, names in pids.items():  # the second-arrival end adds the PID a step too: its episodes differ
        lines.append(f"| auvjax's PID | on the episodes of {', '.join(names)} | " + " | ".join(pid) + " | | | |")
    lines.append("| the thesis's SAC | | " + " | ".join(str(rows[label]["sac"]) for _, label, _ in COLUMNS)
                 + " | = env steps | not reported | |")
    lines.append("| the thesis's PID | | " + " | ".join(str(rows[label]["pid"]) for _, label, _ in COLUMNS)
                 + " | | | |")
    return lines + [""]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study-dir", default="runs/thesis_ablation", help="study.py's folder of the presets")
    parser.add_argument("--out", default=os.path.join(REPO, "docs", "results", "thesis-ablation.md"))
    parser.add_argument("--write-summary", default=None, metavar="PATH",
                        help=f"also write the study's {SUMMARY_FILE}: the numbers the page reads, in one file")
    args = parser.parse_args()
    thesis = {t["table"]: t for t in read_json(THESIS_FILE)["tables"]}
    try:
        study = Study(args.study_dir)
        body = [line for model in MODELS for line in table(study, model, thesis[MODELS[model]])]
        if args.write_summary:
            results.write_json_atomic(args.write_summary, study.summary())
    except (ValueError, KeyError) as error:
        fail(str(error))
    command = "python " + " ".join(shlex.quote(a) for a in [os.path.relpath(__file__, REPO), *sys.argv[1:]])
    cpu = provenance.cpu_info()
    machine = (f"{cpu.get('model') or cpu.get('processor') or 'unknown'} ({cpu.get('logical_cpus')} logical CPUs, "
               f"{cpu.get('machine')})")
    header = [
        "# The published code's SAC, one difference at a time (§6.3.2.1)", "",
        f"Written by `{command}` at commit `{provenance.git_commit(REPO)}` on {machine}, from "
        f"the study folder `{args.study_dir}` and the presets `configs/thesis_ablation/` "
        "(`python study.py --presets-dir configs/thesis_ablation PRESET --seeds 4 --out-dir DIR`).", "",
        "Each preset is `configs/thesis/s6_3_2_1_full.yaml` (the text's SAC at auvjax's batched rate: 128 envs x 4 "
        "updates per vector step, 5000 random warm-up transitions) with the published code's options named in its "
        "row switched on (docs/task.md §5 gives each one's line of the code). 500 paired test episodes (seed 0) per "
        "seed's model N against auvjax's PID; the thesis's numbers are its Tables 6.2 and 6.3.", "",
    ]
    results.write_text_atomic(args.out, "\n".join(header + body))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_script(main)
