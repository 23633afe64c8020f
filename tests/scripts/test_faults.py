"""Faults as a routine: the short form of benchmarks/faults.py (SIGKILLs at random moments and inside writes)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from auvjax.files import run_compare

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_faults__killed_training_and_evaluation_end_identical_to_uninterrupted_runs(tmp_path):
    # One kill from outside at a random moment and one inside a rename, for each command.
    report_path = tmp_path / "faults.json"
    code = subprocess.run([sys.executable, str(REPO / "benchmarks" / "faults.py"), "--kills", "2", "--eval-kills", "2",
                           "--seed", "3", "--work-dir", str(tmp_path / "work"), "--json", str(report_path)],
                          cwd=REPO, timeout=3600).returncode
    report = json.loads(report_path.read_text())
    for part in ("training", "evaluation"):
        assert report[part]["problems"] == [] and report[part]["identical"], part
        assert report[part]["killed"] == 2  # launches that outlived their kill finished a copy (compared too)
        assert [kill["mode"] for kill in report[part]["kills"] if kill["killed"]] == ["time", "write"]
    assert report["training"]["copies_compared"] >= 1 and code == 0


def test_faults__the_comparison_sees_a_changed_file_or_state(tmp_path):
    for name in ("a", "b"):
        folder = tmp_path / name / "checkpoints" / "model_10"
        folder.mkdir(parents=True)
        (folder / "meta.json").write_text(json.dumps({"sha256": "x", "leaf_sha256": ["x"]}))
        for csv_name, header in (("episodes.csv", "seed,episode\n0,1\n"), ("losses.csv", "chunk\n1\n"),
                                 ("validation.csv", "model,wall_time_s\n10,1.5\n")):
            (tmp_path / name / csv_name).write_text(header)
        (tmp_path / name / "summary.json").write_text(json.dumps(
            {key: 1 for key in ("successes_per_100", "episodes", "env_steps", "grad_steps", "chunks", "models",
                                "finished")}))
    (tmp_path / "b" / "validation.csv").write_text("model,wall_time_s\n10,9.9\n")  # only the wall clock differs
    assert run_compare.compare_training(str(tmp_path / "a"), str(tmp_path / "b")) == []
    (tmp_path / "b" / "episodes.csv").write_text("seed,episode\n0,2\n")
    (tmp_path / "b" / "checkpoints" / "model_10" / "meta.json").write_text(
        json.dumps({"sha256": "y", "leaf_sha256": ["y"]}))
    assert run_compare.compare_training(str(tmp_path / "a"), str(tmp_path / "b")) == [
        "checkpoint states differ (or their models do)", "episodes.csv differs"]


def _popen_with_ctrl_c(args, cwd, niceness=0):
    """A child as a shell starts a foreground command: SIGINT not ignored (a test runner started in the
    background has it ignored, and a child inherits that across exec; a Python handler it does not), and
    unbuffered output. Set in this process, not by a preexec_fn: forking a multithreaded JAX process to run
    Python code before exec can deadlock. `niceness` > 0 starts it under `nice` (which execs it: same pid)."""
    import os
    import signal
    import subprocess
    import sys

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        prefix = ["nice", "-n", str(niceness)] if niceness else []
        return subprocess.Popen([*prefix, sys.executable, *args], cwd=cwd, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True,
                                env={**os.environ, "PYTHONUNBUFFERED": "1", "JAX_PLATFORMS": "cpu"})
    finally:
        signal.signal(signal.SIGINT, previous)


def test_run_script__a_ctrl_c_anywhere_is_one_line_and_exit_130(tmp_path):
    code = ("import time\nfrom auvjax.cli import run_script\n"
            "def main():\n    print('ready', flush=True)\n    time.sleep(60)\n    return 0\n"
            "run_script(main, 'stopped (Ctrl-C): test')\n")
    process = _popen_with_ctrl_c(["-c", code], str(tmp_path))
    assert process.stdout.readline().strip() == "ready"
    process.send_signal(2)
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 130 and output.strip() == "stopped (Ctrl-C): test"


def test_run_script__a_ctrl_c_that_python_ignores_is_kept_and_raised_where_the_command_asks(tmp_path):
    # A fresh-clone CI run saw train.py's Ctrl-C land in jax's garbage-collector callback mid-compile:
    # Python printed "Exception ignored ... KeyboardInterrupt", and the training ran to its end with exit 0.
    code = ("import time\nfrom auvjax.cli import raise_ignored_ctrl_c, run_script\n"
            "class Slow:\n    def __del__(self):\n        print('ready', flush=True)\n        time.sleep(60)\n"
            "def main():\n    Slow()\n"
            "    print('went on', flush=True)\n    raise_ignored_ctrl_c()\n    print('not stopped', flush=True)\n"
            "    return 0\n"
            "run_script(main, 'stopped (Ctrl-C): test')\n")
    process = _popen_with_ctrl_c(["-c", code], str(tmp_path))
    assert process.stdout.readline().strip() == "ready"
    process.send_signal(2)  # lands in __del__ (it printed "ready" there), where Python ignores what is raised
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 130, output
    assert output.split() == ["went", "on", "stopped", "(Ctrl-C):", "test"], output  # no "Exception ignored"


@pytest.mark.slow
def test_train__ctrl_c_during_the_compile_is_one_line_and_exit_130_not_a_traceback_or_a_crash(tmp_path):
    # Measured before run_script: a KeyboardInterrupt traceback, then SIGSEGV in the interpreter's teardown.
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    out = tmp_path / "run"
    # Niced, so that on loaded cores this process reads the memory line and signals while the child still
    # compiles (a fresh-clone CI run beside a 4-seed benchmark once saw the child run to its end, exit 0).
    process = _popen_with_ctrl_c(["train.py", "--config", str(repo / "tests" / "tiny_train.yaml"), "--out-dir",
                                  str(out)], str(repo), niceness=10)
    lines = []
    for line in process.stdout:  # the memory line comes just before the compile
        lines.append(line)
        if line.startswith("memory:"):
            break
    process.send_signal(2)
    output, _ = process.communicate(timeout=300)
    text = "".join(lines) + output
    assert process.returncode == 130, "".join(lines)[-1000:] + " ... " + output[:1500]
    assert "Traceback" not in text and "stopped" in text
    assert (list(out.glob("checkpoints/.tmp*")) if out.exists() else []) == []  # no partial checkpoint left


def test_run_script__a_reader_that_closes_the_pipe_ends_it_quietly_with_exit_141(tmp_path):
    # Measured before: `train.py --help | head` printed a BrokenPipeError traceback from tyro's help text.
    import subprocess
    import sys

    code = ("from auvjax.cli import run_script\n"
            "def main():\n    for i in range(200000):\n        print('line', i)\n    return 0\n"
            "run_script(main)\n")
    process = subprocess.Popen([sys.executable, "-c", code], cwd=str(tmp_path), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    assert process.stdout.readline().strip() == b"line 0"
    process.stdout.close()  # the reader goes away with the writer mid-stream
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 141 and stderr == b""
