"""benchmarks/results/ keeps summaries; its index names, for the files that left, a commit holding them and the
commands that restore and rebuild them."""

import json
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
INDEX = REPO / "benchmarks" / "results" / "index.json"
# The per-episode and per-seed files that stay in git history (the thesis ablation's page reads its trainings'
# validation.csv, which stay beside their summaries).
RAW = re.compile(r"(^|/)(episodes\.csv|seeds\.csv|seeds_\w+\.csv|test_seeds\.\w+|losses\.csv|versions\.json|"
                 r"validation_pid\.json|seed\d+/.*)$")


def tracked(*paths):
    done = subprocess.run(["git", "ls-files", *paths], cwd=REPO, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip("not a git checkout")
    return done.stdout.split()


def test_results__no_per_episode_or_per_seed_file_is_tracked():
    raw = [path for path in tracked("benchmarks/results", "docs/results") if RAW.search(path)]
    assert not raw, f"per-episode or per-seed files on main (they live in git history: index.json): {raw[:10]}"


def test_results_index__every_entry_names_a_commit_that_holds_it_and_a_restore_command():
    index = json.loads(INDEX.read_text(encoding="utf-8"))
    assert "{commit}" in index["restore"] and "{path}" in index["restore"]
    paths = [entry["path"] for entry in index["entries"]]
    assert len(paths) == len(set(paths)) and all(path.startswith("benchmarks/results/") for path in paths)
    for entry in index["entries"]:
        if subprocess.run(["git", "cat-file", "-e", entry["commit"]], cwd=REPO, capture_output=True).returncode:
            pytest.skip(f"commit {entry['commit']} is not in this clone's history (a shallow clone)")
        held = subprocess.run(["git", "cat-file", "-e", f"{entry['commit']}:{entry['path']}"], cwd=REPO,
                              capture_output=True)
        assert held.returncode == 0, f"{entry['commit']} does not hold {entry['path']}"
