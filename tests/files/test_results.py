"""Run outputs: the metric table layout, atomic JSON/CSV/text writers and the version record."""

import csv
import json
import math
import os
import shutil
import stat
import subprocess

import numpy as np
import pytest

from auvjax.files import provenance, results

PID = {"episodes": 500.0, "success rate (%)": 91.4, "mean d_delta (m)": 1.23456, "mean steps (S)": float("nan")}
SAC = {"episodes": 500.0, "success rate (%)": 75.0, "mean d_delta (m)": 0.5, "mean steps (S)": 312.25,
       "extra row": 2.0}


def test_format_table__one_column_per_controller_rows_in_summary_order():
    lines = results.format_table({"PID": PID, "SAC": SAC}).splitlines()
    header, rule, *body = lines
    assert header.split("|")[1].strip() == "PID" and header.split("|")[2].strip() == "SAC"
    assert set(rule) <= {"-", "+"}
    assert [line.split("|")[0].strip() for line in body] == list(SAC)  # PID's order, then rows only SAC has
    cells = {line.split("|")[0].strip(): [c.strip() for c in line.split("|")[1:]] for line in body}
    assert cells["episodes"] == ["500", "500"]
    assert cells["success rate (%)"] == ["91.4", "75.0"]
    assert cells["mean d_delta (m)"] == ["1.235", "0.500"]
    assert cells["mean steps (S)"] == ["n/a", "312.250"]  # NaN: no successful episode
    assert cells["extra row"] == ["n/a", "2.000"]  # missing from the PID column
    assert len({len(line) for line in lines}) == 1  # aligned columns


def test_write_json_atomic__round_trips_and_writes_strict_json(tmp_path):
    path = tmp_path / "sub" / "metrics.json"
    data = {"PID": {"a": np.float32(1.5), "b": float("nan"), "c": (1, 2)}, "n": np.int64(3), "arr": np.arange(3)}
    assert results.write_json_atomic(path, data) == str(path)
    text = path.read_text()
    assert "NaN" not in text  # strict JSON: NaN -> null
    assert json.loads(text) == {"PID": {"a": 1.5, "b": None, "c": [1, 2]}, "n": 3, "arr": [0, 1, 2]}


def test_write_json_atomic__failed_serialisation_keeps_the_old_file(tmp_path):
    path = tmp_path / "metrics.json"
    results.write_json_atomic(path, {"old": 1})
    with pytest.raises(TypeError):
        # The first key serialises, the object after it cannot: the failure is midway through the dump.
        results.write_json_atomic(path, {"new": list(range(1000)), "bad": object()})
    assert json.loads(path.read_text()) == {"old": 1}
    assert os.listdir(tmp_path) == ["metrics.json"]  # the temporary file was removed


def test_atomic_write__new_file_has_the_usual_mode_and_keeps_an_existing_mode(tmp_path):
    path = tmp_path / "a.txt"
    results.write_text_atomic(path, "one")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~umask  # not mkstemp's owner-only 0600
    os.chmod(path, 0o640)
    results.write_text_atomic(path, "two")
    assert path.read_text() == "two" and stat.S_IMODE(os.stat(path).st_mode) == 0o640


def test_write_csv_atomic__header_is_union_of_keys_and_values_round_trip(tmp_path):
    rows = [{"metric": "success rate (%)", "PID": 90.0}, {"metric": "mean steps", "PID": 1.0, "SAC": 2.5}]
    path = results.write_csv_atomic(tmp_path / "m.csv", rows)
    with open(path, newline="") as f:
        read = list(csv.DictReader(f))
    assert list(read[0]) == ["metric", "PID", "SAC"]
    assert [float(r["PID"]) for r in read] == [90.0, 1.0]
    assert read[0]["SAC"] == "" and float(read[1]["SAC"]) == 2.5


def test_atomic_write__binary_and_exception_in_body_keeps_old_content(tmp_path):
    path = tmp_path / "f.bin"
    with results.atomic_write(path, binary=True) as f:
        f.write(b"\x89PNG")
    with pytest.raises(RuntimeError):
        with results.atomic_write(path, binary=True) as f:
            f.write(b"partial")
            raise RuntimeError("crash while writing")
    assert path.read_bytes() == b"\x89PNG" and os.listdir(tmp_path) == ["f.bin"]


def test_package_versions__names_python_jax_and_the_machine():
    versions = provenance.package_versions()
    for key in ("python", "jax", "jaxlib", "flax", "optax", "chex", "orbax-checkpoint", "numpy", "platform",
                "cpu_count", "jax_backend"):
        assert key in versions
    assert versions["jax"] and versions["cpu_count"] >= 1
    json.dumps(versions)  # serialisable as is


def test_format_value__counts_rates_and_missing():
    assert results.format_value("episodes", 20.0) == "20"
    assert results.format_value("timeout rate (%)", 12.345) == "12.3"
    assert results.format_value("mean ||u|| (rad/s)", math.nan) == "n/a"
    assert results.format_value("mean ||u|| (rad/s)", None) == "n/a"


def _snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_published_folder__replaces_the_old_set_whole_or_leaves_it_untouched(tmp_path):
    out = tmp_path / "eval"
    with results.published_folder(str(out), "evaluation") as folder:
        results.write_json_atomic(os.path.join(folder, "metrics.json"), {"run": 1})
        results.write_json_atomic(os.path.join(folder, "config.json"), {"run": 1})
        assert not out.exists()  # nothing is visible before the set is complete
    first = _snapshot(out)
    assert set(first) == {".auvjax-run", "metrics.json", "config.json"}
    with pytest.raises(KeyboardInterrupt), results.published_folder(str(out), "evaluation") as folder:
        results.write_json_atomic(os.path.join(folder, "config.json"), {"run": 2})
        raise KeyboardInterrupt  # killed between the files of run 2
    assert _snapshot(out) == first and os.listdir(tmp_path) == ["eval"]  # run 1 whole, no stray folder or file
    with results.published_folder(str(out), "evaluation") as folder:
        results.write_json_atomic(os.path.join(folder, "episodes.csv"), [])
    assert set(_snapshot(out)) == {".auvjax-run", "episodes.csv"} and os.listdir(tmp_path) == ["eval"]


def test_published_folder__leftovers_of_a_dead_command_are_cleaned_and_a_half_swap_is_undone(tmp_path):
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    partial = tmp_path / f".eval.partial-{pid}-abc"
    partial.mkdir()
    (partial / "config.json").write_text("{}")  # a staging folder of an evaluation killed mid-write
    old = tmp_path / f".eval.old-{pid}-def" / "eval"
    old.mkdir(parents=True)
    (old / ".auvjax-run").write_text("evaluation\n")
    (old / "metrics.json").write_text('{"run": 1}')  # killed between its two renames: eval/ is missing
    with pytest.raises(RuntimeError), results.published_folder(str(tmp_path / "eval"), "evaluation"):
        raise RuntimeError("the new evaluation fails")
    assert os.listdir(tmp_path) == ["eval"] and (tmp_path / "eval" / "metrics.json").read_text() == '{"run": 1}'


def test_published_folder__a_file_or_another_kind_is_refused_before_anything_is_written(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(results.RunDirError, match="is a file"), results.published_folder(str(tmp_path / "file"),
                                                                                         "evaluation"):
        pass
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / ".auvjax-run").write_text("training\n")
    with pytest.raises(results.RunDirError, match="holds a training run"), results.published_folder(
            str(tmp_path / "train"), "evaluation"):
        pass
    assert sorted(os.listdir(tmp_path)) == ["file", "train"]


def test_git_commit_names_the_commit_and_says_when_the_tree_differs_from_it(tmp_path):
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    assert provenance.git_commit(tmp_path) == "unknown"  # not a checkout
    git = lambda *args: subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path,
                                       check=True, capture_output=True, text=True).stdout.strip()
    git("init", "-q")
    (tmp_path / "a.txt").write_text("1\n")
    git("add", "a.txt")
    git("commit", "-q", "-m", "one")
    head = git("rev-parse", "--short", "HEAD")
    assert provenance.git_commit(tmp_path) == head
    (tmp_path / "a.txt").write_text("2\n")
    assert provenance.git_commit(tmp_path) == f"{head} with uncommitted changes"
