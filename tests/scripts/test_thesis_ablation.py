"""benchmarks/thesis_ablation.py: the ablation's table from a small fake study folder in study.py's layout."""

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

from auvjax.files import results

REPO = Path(__file__).resolve().parents[2]


def run_ablation(*args):
    """`python benchmarks/thesis_ablation.py args` from the repository root: (exit code, stderr)."""
    done = subprocess.run([sys.executable, str(REPO / "benchmarks" / "thesis_ablation.py"), *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    return done.returncode, done.stderr

METRICS = ("success rate (%)", "collision rate (%)", "timeout rate (%)", "mean steps", "mean ||u|| (rad/s)",
           "mean sum ||u|| (1e5 rad/s)")


def _write_preset(study, name, per_seed_success, model=646, trained=True):
    test = study / name / "test_600"
    metrics = {metric: {"PID": 100.0 if metric == "success rate (%)" else 1.0, "mean": 50.0, "low": 40.0,
                        "high": 60.0, "seeds": 2, "per_seed": [1.0, 2.0]} for metric in METRICS}
    metrics["success rate (%)"].update(per_seed=per_seed_success, mean=sum(per_seed_success) / 2, low=80.5,
                                       high=95.25)
    models = [{"model": model, "seed_index": i, "seed": i} for i in range(2)]
    results.write_json_atomic(test / "seeds.json", {"models": models, "metrics": metrics})
    if trained:
        train = study / name / "train"
        train.mkdir(parents=True)
        with open(train / "validation.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, ["model", "member", "grad_steps", "env_steps"])
            writer.writeheader()
            writer.writerows([{"model": model, "member": i, "grad_steps": 13844 + i, "env_steps": 443000}
                              for i in range(2)])
        results.write_json_atomic(train / "summary.json", {"wall_time_s": 600.0})


def test_thesis_ablation__writes_each_presets_seeds_interval_counters_and_the_thesiss_rows(tmp_path):
    _write_preset(tmp_path, "text", [81.0, 94.5])
    _write_preset(tmp_path, "sampled_test", [70.0, 90.0], trained=False)  # tests the text preset's training
    out = tmp_path / "page.md"
    code, err = run_ablation("--study-dir", tmp_path, "--out", out)
    assert code == 0, err
    page = out.read_text()
    text_row = next(line for line in page.splitlines() if line.startswith("| `text`"))
    assert "81.0 / 94.5; **87.8** [80.5, 95.2]" in text_row  # the seeds, the mean and the interval
    assert "13,844 / 13,845" in text_row and "443,000 / 443,000" in text_row and "| 10.0 |" in text_row
    sampled = next(line for line in page.splitlines() if line.startswith("| `sampled_test`"))
    assert "70.0 / 90.0" in sampled and "13,844 / 13,845" in sampled  # the text training's counters
    not_run = next(line for line in page.splitlines() if line.startswith("| `alpha_1`"))
    assert not_run.count("not run yet") == 1 and not_run.count("|") == text_row.count("|")
    pid = next(line for line in page.splitlines() if line.startswith("| auvjax's PID"))
    assert pid.startswith("| auvjax's PID | on the episodes of `text`, `sampled_test` | 100.0 | 1.0 |")
    thesis_sac = next(line for line in page.splitlines() if line.startswith("| the thesis's SAC"))
    assert thesis_sac.startswith("| the thesis's SAC | | 97.0 | 3.0 | 0.0 |")  # Table 6.2 as printed
    assert "### Model 1300 (Table 6.3)" in page and "at commit `" in page


def test_thesis_ablation__an_unreadable_evaluation_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "text" / "test_600").mkdir(parents=True)
    (tmp_path / "text" / "test_600" / "seeds.json").write_text("{not json")
    code, err = run_ablation("--study-dir", tmp_path, "--out", tmp_path / "p.md")
    assert code == 2
    err = err.strip().splitlines()
    assert len(err) == 1 and "seeds.json" in err[0] and not os.path.exists(tmp_path / "p.md")


def test_thesis_ablation__the_committed_page_is_what_the_committed_summaries_give(tmp_path):
    """docs/results/thesis-ablation.md from benchmarks/results/thesis_ablation (its study_summary.json: each test's
    models and metrics, each training's summary.json and validation counters), regenerated: the same page, its
    command and commit aside."""
    out = tmp_path / "thesis-ablation.md"
    code, err = run_ablation("--study-dir", "benchmarks/results/thesis_ablation", "--out", out)
    assert code == 0, err
    written_by = re.compile(r"Written by `[^`]*` at commit `[^`]*`")
    committed = (REPO / "docs" / "results" / "thesis-ablation.md").read_text(encoding="utf-8")
    assert written_by.sub("", out.read_text(encoding="utf-8")) == written_by.sub("", committed)
