"""The `train.py` run: jitted chunks of the pure trainer in a Python loop that logs, plots and checkpoints.

The loop is the one place outside the library's pure functions (STYLE.md "Trainer"): it calls
`jax.jit(jax.vmap(trainer.run_chunk))` over the run's members (`config.members`: each grid setting
with each seed; without a grid the members are the seeds), compiled ahead of time, so compile time
is reported apart; then on the host appends each finished episode to `episodes.csv` and each
chunk's mean losses to `losses.csv` (one `member` column, and its `seed`), prints every completed
block of 100 episodes' success count per member (the study's training metric), updates a progress
bar and saves checkpoints on the configured schedule, at the end and on Ctrl-C. Every checkpoint
is first validated (`auvjax.training.validation`: all members at once, mean action, on
`validation_episodes` held-out episodes) and its rows appended to
`validation.csv`; the PID's row on the same episodes is `validation_pid.json`, computed once per run.
A checkpoint stores the metric files' sizes, so `--resume` cuts them back to that point: a resumed
run writes exactly the files (validation.csv up to its wall_time_s column), and ends in exactly the
state, of the run that was never interrupted. The validation of a Ctrl-C (or stop) checkpoint is
provisional: its rows stay in validation.csv until a resume, which cuts them off and continues.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import jax
from tqdm import tqdm

from auvjax.cli import raise_ignored_ctrl_c
from auvjax.config import ConfigError, TrainConfig, format_setting, members
from auvjax.files import checkpoints, results
from auvjax.learning.replay_buffer import buffer_bytes
from auvjax.learning.trainer import TrainerState
from auvjax.training import resources
from auvjax.training.chunk_log import log_blocks, member_word, record_chunk, show_progress
from auvjax.training.compile_cache import Executables, compile_run, compiled_trainer, stacked_member_params
from auvjax.training.failures import DiskFullError, check_divergence, disk_full_message, is_disk_full
from auvjax.training.report import run_summary
from auvjax.training.run_files import BLOCK, run_lock, stop_on_interrupt, successes_per_block
from auvjax.training.run_state import Run, counters, start_run
from auvjax.training.stopping import StopRule


def run_training(config: TrainConfig, progress: bool = True, stop_after_chunks: int | None = None,
                 log: Callable[[str], Any] = tqdm.write,
                 on_validation: Callable[[list[dict[str, Any]]], bool] | None = None) -> dict[str, Any]:
    """Train (or resume) the run of `config` in config.out_dir; returns the summary written to summary.json.

    stop_after_chunks: stop (as Ctrl-C does: checkpoint, figures, summary) after this many chunks of
    this call, for tests of interruption and resume. on_validation: called with the rows of every
    scheduled checkpoint's validation; returning True stops the run after that checkpoint (summary
    "stopped_by_callback"). Returns the summary plus "state", the final (seed-batched) TrainerState.
    """
    started = time.perf_counter()
    if config.resume and not os.path.isdir(config.out_dir):  # before the compile: a typo fails at once
        raise checkpoints.CheckpointError(f"--resume: run folder {config.out_dir!r} does not exist")
    results.check_run_dir(config.out_dir, "training")
    if config.stop_on == "ensemble" and config.grid:
        raise ConfigError("train.stop_on ensemble flies the seeds of one setting as one controller; a --grid "
                          "trains several settings (stop on members, or train the setting alone)")
    if not config.resume and os.path.isdir(config.out_dir) and checkpoints.list_models(config.out_dir):
        raise ConfigError(f"{config.out_dir!r} already holds a training run; pass --resume to continue it "
                          "or pick another --out-dir")
    run_members = members(config)  # the program's members: one list for the compile, the logs and the run
    num_members = len(run_members)
    compiled = compiled_trainer(config)
    if config.check_resources:  # before any compile: a run that cannot fit fails in seconds
        need, note = resources.check_resources(config, compiled, num_members)
        log(note or f"memory: about {need.memory_bytes / resources.GIB:.2f} GiB ({resources.describe(need)})")
    else:
        log("resources not checked (--no-check-resources)")
    executables, compile_s = compile_run(config, compiled, num_members)
    raise_ignored_ctrl_c()  # a Ctrl-C during the compile that Python ignored: stop before anything is written
    log(f"compiled init and chunk in {compile_s['trainer']:.1f} s, the validation in {compile_s['validation']:.1f} s")
    obs_dim = compiled.trainer.env_params.obs_dim
    per_member = buffer_bytes(config.sac.buffer_size, obs_dim, compiled.trainer.env_params.num_thrusters)
    log(f"replay buffer: {per_member * num_members / 2**20:.1f} MiB ({num_members} {member_word(config.grid)}(s) x "
        f"{per_member / 2**20:.1f} MiB: {config.sac.buffer_size} transitions, obs_dim {obs_dim})")
    results.claim_run_dir(config.out_dir, "training")  # before anything is read or written: not a file or another kind
    try:
        with run_lock(config.out_dir):
            run, state = start_run(config, run_members, compiled, executables, log, started)
            run.on_validation = on_validation
            if config.stop_energy_ratio is not None and not run.done:
                judged = ["the ensemble"] if config.stop_on == "ensemble" else [m.label for m in run.members]
                run.stop_rule = StopRule(config.stop_energy_ratio, config.stop_patience, run.pid_row, judged)
            try:
                state, interrupted, stopped_by_time_limit = _train_chunks(run, state, executables, stop_after_chunks,
                                                                          progress)
                if run.saved_chunk != run.chunk:
                    run.save(state, is_resume_point=interrupted)
            finally:
                run.tensorboard.close()
            summary = run_summary(run, state, compile_s, finished=not interrupted,
                                  stopped_by_time_limit=stopped_by_time_limit)
            results.write_json_atomic(os.path.join(config.out_dir, "summary.json"), summary)
    except Exception as error:  # orbax reports a full disk as its own error types; their chain names ENOSPC
        if not is_disk_full(error):
            raise
        raise DiskFullError(disk_full_message(config.out_dir)) from error
    return {**summary, "state": state}


def _train_chunks(run: Run, state: TrainerState, executables: Executables, stop_after_chunks: int | None,
                  progress: bool) -> tuple[TrainerState, bool, bool]:
    """Run chunks until the episode budget, a stop request, the time limit or `stop_after_chunks`.

    Returns (state, interrupted, stopped_by_time_limit). Raises TrainingDivergedError, before the
    chunk is recorded or saved, when a chunk ends with non-finite losses or parameters.
    """
    config, log = run.config, run.log
    member_values = stacked_member_params(run.members)
    if config.grid:
        settings = list(dict.fromkeys(format_setting(m.setting) for m in run.members))
        log(f"grid: {len(settings)} setting(s) x {config.num_seeds} seed(s) = {len(run.members)} members in one "
            f"program; member m trains setting m // {config.num_seeds}: " + "; ".join(settings))
    pending = sorted(n for n in config.checkpoint_episodes if n > min(run.counts))
    printed_blocks = min(len(s) for s in run.successes) // BLOCK
    if printed_blocks:
        log(f"successes per {BLOCK} episodes so far, per {member_word(config.grid)}: "
            f"{[successes_per_block(s) for s in run.successes]}")
    chunks_this_call, interrupted, stopped_by_time_limit = 0, False, False
    bar = tqdm(total=config.total_episodes, initial=min(min(run.counts), config.total_episodes), unit="episode",
               desc="train", disable=not progress, dynamic_ncols=True)
    with bar, stop_on_interrupt() as stop_requested:
        while min(run.counts) < config.total_episodes and not run.done:
            before = counters(state)
            tic = time.perf_counter()
            state, metrics = executables.run_chunk(state, member_values)
            metrics = jax.device_get(metrics)
            seconds = time.perf_counter() - tic
            check_divergence(run, metrics, state)
            host = counters(state)
            chunks_this_call += 1
            record_chunk(run, metrics, before, host, seconds)
            printed_blocks = log_blocks(run, printed_blocks, log)
            show_progress(bar, run, before, host, seconds)
            crossed = [n for n in pending if n <= min(run.counts)]
            if crossed:
                pending = [n for n in pending if n > min(run.counts)]
                run.save(state, crossed)
            elapsed = time.perf_counter() - run.started
            out_of_time = config.max_minutes is not None and elapsed >= 60.0 * config.max_minutes
            if stop_requested() or out_of_time or run.stop_after_validation or run.done or (
                    stop_after_chunks is not None and chunks_this_call >= stop_after_chunks):
                interrupted = min(run.counts) < config.total_episodes and not run.done
                stopped_by_time_limit = out_of_time and not stop_requested()
                if stopped_by_time_limit and interrupted:
                    log(f"time limit of {config.max_minutes:g} min reached; continue with --resume")
                break
    return state, interrupted, stopped_by_time_limit


