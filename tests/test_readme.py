"""The README's Python example runs as it stands, and what it prints is the study's PID at work."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def readme_example() -> str:
    """The first ```python block under the README's "## In Python" heading."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## In Python\n", 1)[1].split("\n## ", 1)[0]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README.md's '## In Python' section has no ```python block"
    return match.group(1)


@pytest.mark.slow
def test_readme__the_python_example_runs_and_its_pid_reaches_its_waypoints(tmp_path):
    (tmp_path / "configs").symlink_to(REPO / "configs")  # the example runs from the repository's root
    script = tmp_path / "example.py"
    script.write_text(readme_example(), encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=900, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    reward, obs_shape = lines[0].split(" ", 1)
    assert obs_shape == "(26,)"  # the default observation, full_sin_cos: 26 values (docs/task.md §4)
    assert float(reward) == float(reward)  # a finite number, not NaN
    success, energy = map(float, lines[1].split())
    # The study's PID on the published code's box reaches every waypoint of 500 test episodes
    # (docs/study-pid.md); on 64 episodes of another seed it may not miss more than a few.
    assert success >= 95.0, success
    assert 0.5 < energy < 2.0, energy  # 1e5 rad/s: the PID's Σ‖u‖ per episode is about 1.1e5
    assert (tmp_path / "runs" / "train_smoke" / "summary.json").is_file()


def test_docs__every_relative_link_of_the_readme_and_the_docs_names_a_file_that_exists():
    link = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")
    broken = []
    for page in [REPO / "README.md", REPO / "CHANGELOG.md", REPO / "benchmarks" / "README.md",
                 *sorted((REPO / "docs").rglob("*.md"))]:
        for target in link.findall(page.read_text(encoding="utf-8")):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(REPO)}: {target}")
    assert not broken, broken


def test_readme__the_findings_table_marks_each_finding_under_both_sacs():
    from auvjax import readme
    from auvjax.experiments.thesis.findings import FINDINGS

    marks = {"text": [("yes", [])] * len(FINDINGS), "code": [(None, ["6.2"])] * len(FINDINGS)}
    marks["text"][0], marks["code"][0] = ("no", []), ("partly", ["6.3", "6.4"])
    marks["code"][-1] = ("untestable", [])  # run, but no table whose SAC matches the PID
    rows = [line for line in readme.thesis_block(marks).splitlines() if line.startswith("| ") and "§" in line]
    assert len(rows) == len(FINDINGS)
    assert rows[0].endswith("| **not reproduced** | partly (on part: 6.3, 6.4 not run yet) |")
    assert rows[1].endswith("| reproduced | not run yet |")  # a finding not run names no tables
    assert rows[-1].endswith("| reproduced | nothing to judge yet (no SAC run matches the PID) |")
