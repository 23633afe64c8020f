"""Resume, stops and faults of train.py: an exact resume, --max-minutes, a non-finite or blown-up training, Ctrl-C, a
full disk, the run lock."""

import dataclasses
import errno
import json
import os
import re
import shutil
from pathlib import Path

import chex
import pytest
from tiny_run import REPO, TINY, read_rows

from auvjax import cli
from auvjax.config import (
    ConfigError,
    EnvConfig,
    EvalConfig,
    run_config_from_dict,
)
from auvjax.evaluation import controllers, selection
from auvjax.files import checkpoints
from auvjax.task.env import make_env_params
from auvjax.training import failures, loop, run_files

pytestmark = pytest.mark.slow  # whole train.py runs (the session's `full_run` trains one: conftest.py)


def test_resume__a_run_stopped_and_resumed_equals_the_uninterrupted_run(full_run, tmp_path):
    config, full = full_run
    part = dataclasses.replace(config, out_dir=str(tmp_path / "part"))
    # Chunk 4 is no checkpoint of the schedule (chunk 3 is model 6): the stop makes an extra one.
    stopped = loop.run_training(part, progress=False, stop_after_chunks=4, log=lambda message: None)
    assert not stopped["finished"] and stopped["chunks"] == 4 and min(stopped["episodes"]) < TINY.total_episodes
    stop_model, meta = checkpoints.load_meta(part.out_dir)
    assert meta["chunk"] == 4 and stop_model not in full["models"]  # the stop saved its state
    # Its validation is provisional: its rows are in validation.csv but not in the size its meta records.
    assert [int(row["model"]) for row in read_rows(Path(part.out_dir, "validation.csv"))][-2:] == [stop_model] * 2
    assert Path(part.out_dir, "validation.csv").stat().st_size > meta["files"]["validation.csv"]["bytes"]
    assert stopped["validation"]["best"][0]["model"] in stopped["models"]
    # A crash after a chunk's rows were appended but before its checkpoint: resume cuts them off.
    for name in ("episodes.csv", "losses.csv", "validation.csv"):
        with open(Path(part.out_dir, name), "a") as f:
            f.write("0,999,1.0,10,0,timeout,4,80\n")
    resumed = loop.run_training(dataclasses.replace(part, resume=True), progress=False, log=lambda message: None)
    assert resumed["finished"] and resumed["chunks"] == full["chunks"]
    chex.assert_trees_all_equal(resumed["state"], full["state"])  # params, optimisers, buffer, envs, keys, counters
    for name in ("episodes.csv", "losses.csv"):
        assert Path(part.out_dir, name).read_bytes() == Path(config.out_dir, name).read_bytes(), name
    # validation.csv too, but for the wall clock, which a resume cannot reproduce.
    without_clock = lambda path: [{k: v for k, v in row.items() if k != "wall_time_s"} for row in read_rows(path)]
    assert without_clock(Path(part.out_dir, "validation.csv")) == without_clock(Path(config.out_dir, "validation.csv"))
    assert Path(part.out_dir, "validation_pid.json").read_text() != ""
    best_pairs = zip(full["validation"]["best"], resumed["validation"]["best"], strict=True)
    assert resumed["validation"]["best"] == [{**b, "row": {**b["row"], "wall_time_s": r["row"]["wall_time_s"]}}
                                             for b, r in best_pairs]
    assert resumed["successes_per_100"] == full["successes_per_100"]
    assert resumed["env_steps"] == full["env_steps"] and resumed["grad_steps"] == full["grad_steps"]


def test_run__max_minutes_stops_after_the_running_chunk_with_a_checkpoint_and_exit_0(
        load_script, full_run, tmp_path, capsys):
    config, full = full_run
    limited = dataclasses.replace(config, out_dir=str(tmp_path / "limited"), max_minutes=1e-6)
    code = load_script("train.py").main(["--config", str(REPO / "configs" / "train_smoke.yaml"), "--seeds", "2",
                                          "--max-minutes", "1e-6", "--out-dir", limited.out_dir])
    summary = json.loads(Path(limited.out_dir, "summary.json").read_text())
    assert code == 0 and not summary["finished"] and summary["stopped_by_time_limit"] and summary["chunks"] == 1
    assert checkpoints.list_models(limited.out_dir) == summary["models"] and summary["models"]
    assert "time limit of 1e-06 min reached" in capsys.readouterr().out  # logged through tqdm.write
    with pytest.raises(ConfigError, match="max_minutes"):
        dataclasses.replace(config, max_minutes=0.0)


def test_run__non_finite_training_stops_naming_the_chunk_and_seed_and_keeps_the_last_checkpoint(
        load_script, tmp_path, capsys):
    # Member 1's Adam steps of 1e30 overflow its networks in its first learning chunk (after model 6).
    out = tmp_path / "nan"
    code = None
    with pytest.raises(SystemExit) as exit_:
        load_script("train.py").main(["--config", str(REPO / "configs" / "train_smoke.yaml"), "--seeds", "1",
                                      "--num-envs", "2", "--learning-starts", "160", "--iterations-per-chunk", "10",
                                      "--checkpoint-episodes", "6", "--grid", "sac.learning_rate=3e-4,1e30",
                                      "--out-dir", str(out)])
        code = 0
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar: the one-line error
    assert code is None and exit_.value.code == 1 and err.startswith("error: training stopped: ")
    failed = int(re.search(r"in chunk (\d+)", err).group(1))
    # non-finite numbers, or finite ones beyond any return the rewards give (the chunk that gets there first)
    assert re.search(r"(non-finite .*q_loss.* of seed 0, sac.learning_rate=1e\+30|blown-up losses of seed 0, "
                     r"sac.learning_rate=1e\+30 \(.*\)) in chunk \d+ .*the last checkpoint, model 6, is intact", err)
    assert checkpoints.list_models(str(out)) == [6]
    model, meta = checkpoints.load_meta(str(out))
    assert model == 6 and meta["chunk"] < failed
    assert max(int(row["chunk"]) for row in read_rows(out / "episodes.csv")) == failed - 1  # nothing of that chunk
    assert max(int(row["chunk"]) for row in read_rows(out / "losses.csv")) == failed - 1
    evaluated = controllers.load_sac_controller(EvalConfig(model=f"{out}:6", member=1),
                                                make_env_params(EnvConfig()))
    chex.assert_tree_all_finite(evaluated[0].params)  # the last good checkpoint loads, finite


def test_run__a_run_that_failed_before_its_first_checkpoint_does_not_block_a_plain_rerun(full_run, tmp_path):
    config, _ = full_run
    out = str(tmp_path / "early")
    diverging = dataclasses.replace(config, out_dir=out, sac=dataclasses.replace(config.sac, learning_rate=1e30))
    with pytest.raises(failures.TrainingDivergedError, match="no checkpoint was written yet"):
        loop.run_training(diverging, progress=False, log=lambda message: None)
    assert checkpoints.list_models(out) == [] and Path(out, "episodes.csv").exists()
    messages = []
    rerun = loop.run_training(dataclasses.replace(config, out_dir=out), progress=False, stop_after_chunks=1,
                                  log=messages.append)
    assert rerun["chunks"] == 1 and any("starting it from scratch" in m for m in messages)
    assert {int(row["chunk"]) for row in read_rows(Path(out, "episodes.csv"))} == {1}  # the failed run's rows are gone


def test_run__a_second_train_py_on_a_folder_being_written_is_refused(full_run, tmp_path):
    import fcntl

    config, _ = full_run
    out = tmp_path / "busy"
    out.mkdir()
    with open(out / run_files.LOCK_FILE, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running train.py holds it
        with pytest.raises(ConfigError, match="another train.py is writing"):
            loop.run_training(dataclasses.replace(config, out_dir=str(out)), progress=False,
                                  log=lambda message: None)
    assert sorted(os.listdir(out)) == [".auvjax-run", run_files.LOCK_FILE]  # nothing else was written


def test_resume__changing_the_run_config_is_refused_and_a_used_folder_needs_resume(full_run):
    config, _ = full_run
    with pytest.raises(ConfigError, match=r"num_envs \(2 -> 4\)"):
        cli.check_resume_config(config, dataclasses.replace(config, num_envs=4))
    with pytest.raises(ConfigError, match="learning_rate"):
        cli.check_resume_config(config, dataclasses.replace(config, sac=dataclasses.replace(config.sac,
                                                                                                 learning_rate=1.0)))
    cli.check_resume_config(config, dataclasses.replace(config, total_episodes=99, resume=True))
    with pytest.raises(ConfigError, match="already holds a training run"):
        loop.run_training(config, progress=False, log=lambda message: None)
    # --resume reads the stored config as defaults: only the flags given change it.
    resumed = cli.parse_train_config(["--resume", "--out-dir", config.out_dir, "--total-episodes", "30"])
    assert resumed == dataclasses.replace(config, resume=True, total_episodes=30)


def test_resume__to_fewer_episodes_than_the_run_has_says_there_is_nothing_to_train(full_run, tmp_path):
    config, full = full_run
    out = tmp_path / "copy"
    shutil.copytree(config.out_dir, out)
    said = []
    again = loop.run_training(dataclasses.replace(config, out_dir=str(out), resume=True, total_episodes=5),
                              progress=False, log=said.append)
    at = min(full["episodes"])
    assert again["episodes"] == full["episodes"] and again["grad_steps"] == full["grad_steps"]  # nothing trained
    assert f"the run is at {at} episodes, past --total-episodes 5; nothing to train" in "\n".join(said)


def test_resume__checks_every_metric_file_before_it_cuts_any_back(full_run, tmp_path):
    config, _ = full_run
    copy = tmp_path / "copy"
    shutil.copytree(config.out_dir, copy)
    losses = copy / "losses.csv"
    losses.write_bytes(losses.read_bytes()[:40])  # shorter than the latest checkpoint recorded
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    resumed = dataclasses.replace(config, out_dir=str(copy), resume=True)
    with pytest.raises(checkpoints.CheckpointError, match="losses.csv is missing or shorter than the checkpoint"):
        loop.run_training(resumed, progress=False, log=lambda message: None)
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before  # episodes.csv not cut either


def test_ctrl_c__first_press_requests_a_stop_second_press_aborts():
    import signal

    before = signal.getsignal(signal.SIGINT)  # SIG_IGN where the suite runs as a background job
    with run_files.stop_on_interrupt() as stop_requested:
        assert not stop_requested()
        signal.raise_signal(signal.SIGINT)
        assert stop_requested()  # the loop finishes its chunk, saves a checkpoint and returns
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before


def test_disk_full__one_line_the_latest_checkpoint_intact_and_resume_equals_the_uninterrupted_run(
        full_run, tmp_path, monkeypatch):
    config, _ = full_run
    run = dataclasses.replace(config, out_dir=str(tmp_path / "run"))
    real_save, calls = checkpoints.save, []

    def save_until_the_disk_fills(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # the second checkpoint: as the OS reports a full disk
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(*args, **kwargs)

    monkeypatch.setattr(checkpoints, "save", save_until_the_disk_fills)
    with pytest.raises(failures.DiskFullError) as error:
        loop.run_training(run, progress=False, log=lambda message: None)
    message = str(error.value)
    assert "\n" not in message and "no space left on device" in message
    assert "model 6, the latest, is intact" in message and f"--resume --out-dir {run.out_dir}" in message
    assert checkpoints.list_models(run.out_dir) == [6] and not any(
        name.startswith(".tmp") for name in os.listdir(os.path.join(run.out_dir, "checkpoints")))
    monkeypatch.setattr(checkpoints, "save", real_save)  # space freed
    loop.run_training(dataclasses.replace(run, resume=True), progress=False, log=lambda message: None)
    for name in ("episodes.csv", "losses.csv"):
        assert (tmp_path / "run" / name).read_bytes() == (Path(config.out_dir) / name).read_bytes(), name


def test_resume__a_run_folder_from_before_the_failure_counts_resumes_in_its_own_columns(tmp_path):
    # tests/training/fixtures/run_before_failure_counts: TINY with one seed to model 6, written by auvjax before
    # validation.csv had the failure counts (its validation_pid.json row has rates only).
    out = tmp_path / "old"
    shutil.copytree(Path(__file__).parent / "fixtures" / "run_before_failure_counts", out)
    header = (out / "validation.csv").read_text().splitlines()[0]
    with open(out / "config.json") as f:
        stored = run_config_from_dict(json.load(f), "config.json")
    config = dataclasses.replace(stored, out_dir=str(out), resume=True, total_episodes=12, checkpoint_episodes=(6, 12),
                                 stop_energy_ratio=0.75, stop_patience=1)
    said = []
    resumed = loop.run_training(config, progress=False, log=said.append)
    assert resumed["finished"] and resumed["models"] == [6, 12]
    assert (out / "validation.csv").read_text().splitlines()[0] == header  # the file keeps its columns
    rows = selection.read_rows(str(out / "validation.csv"))
    assert [row["model"] for row in rows] == [6, 12] and "failures" not in rows[1]
    assert resumed["validation"]["best"][0]["model"] in (6, 12)
    # The stop rule reads the PID's failures from the old file's rates: 4 timeouts of its 4 episodes, as the SAC's.
    assert any(line.startswith("seed 0 is done at model 12") and "4 failures (timeout 4) of 4" in line
               for line in said), said
