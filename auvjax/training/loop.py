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

import errno
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np
from tqdm import tqdm

from auvjax.cli import parse_config
from auvjax.config import (
    ConfigError,
    TrainConfig,
    format_setting,
    members,
    resumable_fields,
    to_dict,
)
from auvjax.files import checkpoints, results
from auvjax.learning.replay_buffer import buffer_bytes
from auvjax.learning.trainer import IterationMetrics, TrainerState
from auvjax.training import resources
from auvjax.training.compile_cache import Executables, compile_run, compiled_trainer, stacked_member_params
from auvjax.training.report import run_summary
from auvjax.training.run_files import BLOCK, LOSS_NAMES, chunk_rows, run_lock, stop_on_interrupt, successes_per_block
from auvjax.training.run_state import Counters, Run, counters, start_run
from auvjax.training.stopping import StopRule


def parse_train_config(argv: Sequence[str] | None = None, description: str | None = None) -> TrainConfig:
    """TrainConfig of a command line; with --resume the run's stored config is the base the flags override."""
    config = parse_config(TrainConfig, argv, prog="train.py", description=description)
    if not config.resume or not os.path.isdir(config.out_dir) or not checkpoints.list_models(config.out_dir):
        return config
    stored = checkpoints.load_config(config.out_dir)
    resumed = parse_config(TrainConfig, argv, prog="train.py", description=description, base=to_dict(stored))
    check_resume_config(stored, resumed)
    return resumed


def check_resume_config(stored: TrainConfig, config: TrainConfig) -> None:
    """Raise ConfigError naming every field (other than `resumable_fields()`) that differs from the stored run."""
    def flat(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in data.items():
            out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
        return out

    resumable = resumable_fields()
    old, new = flat(to_dict(stored)), flat(to_dict(config))
    changed = [f"{name} ({old[name]!r} -> {new[name]!r})" for name in old
               if name not in resumable and old[name] != new[name]]
    if changed:
        raise ConfigError(f"--resume cannot change the run's config: {', '.join(changed)}; only "
                          f"{', '.join(resumable[:2])} may change")


class DiskFullError(RuntimeError):
    """The disk filled while the run wrote a file; what is on disk is consistent and `--resume` continues it."""


def is_disk_full(error: BaseException | None) -> bool:
    """Whether `error` or an exception in its chain is "no space left on device" (errno ENOSPC, or orbax's
    tensorstore RESOURCE_EXHAUSTED message)."""
    while error is not None:
        if (isinstance(error, OSError) and error.errno == errno.ENOSPC) or "No space left on device" in str(error):
            return True
        error = error.__cause__ or error.__context__
    return False


def disk_full_message(out_dir: str) -> str:
    """One line: what happened, what is safe on disk, what to do."""
    latest = checkpoints.latest(out_dir)
    kept = (f"any partial checkpoint was removed and model {latest}, the latest, is intact (a resume cuts the "
            "metric files back to it)" if latest is not None else "no checkpoint was complete yet")
    again = (f"python train.py --resume --out-dir {out_dir}" if latest is not None
             else f"python train.py with the same flags (--out-dir {out_dir})")
    return f"training stopped: no space left on device under {out_dir!r}; {kept}; free space and run {again}"


class TrainingDivergedError(RuntimeError):
    """A chunk gave non-finite or blown-up losses, or non-finite parameters; the run folder is as the last good chunk
    left it."""


# A critic beyond any return the task's rewards can give (each step's reward is of order 1, an
# episode's end +500 or -550: |Q| stays below about 1e4) has blown up, though its numbers are finite.
BLOWN_UP_Q = 1e6  # |mean_q| of a chunk above this [reward units]
BLOWN_UP_LOSS = BLOWN_UP_Q**2  # a Q or V loss (a squared error) above this


def divergence_report(metrics: IterationMetrics, params: Any, labels: Sequence[str]) -> str | None:
    """'<what> of <member label>' for the first member whose chunk losses (where it learned) or parameters are not
    finite, or whose critic blew up (finite losses beyond any return the rewards give: BLOWN_UP_Q).

    labels: each member's label (`Member.label`: "seed 3", "seed 3, sac.alpha=0.1").
    """
    for s, label in enumerate(labels):
        learned = np.asarray(metrics.did_learn[s], bool)
        losses = {name: np.asarray(getattr(metrics.losses, name)[s])[learned] for name in LOSS_NAMES}
        bad = [name for name, values in losses.items() if not np.all(np.isfinite(values))]
        nets = [net for net in ("policy", "q", "value", "target_value", "target_q", "log_alpha")
                if not all(np.all(np.isfinite(np.asarray(leaf)[s])) for leaf in jax.tree.leaves(getattr(params, net)))]
        if nets:
            bad.append(f"{'/'.join(nets)} parameters")
        if bad:
            return f"non-finite {', '.join(bad)} of {label}"
        peaks = {name: float(np.max(np.abs(values))) if values.size else 0.0 for name, values in losses.items()}
        if peaks["mean_q"] > BLOWN_UP_Q or max(peaks["q_loss"], peaks["value_loss"]) > BLOWN_UP_LOSS:
            return (f"blown-up losses of {label} (q_loss {peaks['q_loss']:.1e}, value_loss {peaks['value_loss']:.1e}, "
                    f"|mean_q| {peaks['mean_q']:.1e}: beyond any return the rewards give, |Q| > {BLOWN_UP_Q:.0e})")
    return None


def _record_chunk(run: Run, metrics: IterationMetrics, before: Counters, host: Counters, seconds: float) -> None:
    """Append one chunk's episodes and losses to the metric files (and TensorBoard) and the success lists."""
    run.chunk += 1
    episode_rows, loss_rows = chunk_rows(metrics, run.chunk, run.seeds, run.counts, np.asarray(before.env_steps),
                                         run.config.num_envs)
    for row, grad_steps in zip(loss_rows, np.asarray(host.grad_steps).tolist(), strict=True):
        row["grad_steps"] = grad_steps
    if run.counts != np.asarray(host.episodes).tolist():
        raise RuntimeError(f"episode bookkeeping diverged: rows {run.counts}, state {host.episodes}")
    run.episodes_file.append(episode_rows)
    run.losses_file.append(loss_rows)
    env_rates = (np.asarray(host.env_steps) - np.asarray(before.env_steps)) / seconds
    update_rates = (np.asarray(host.grad_steps) - np.asarray(before.grad_steps)) / seconds
    run.tensorboard.episodes(episode_rows)
    run.tensorboard.chunk(loss_rows, LOSS_NAMES, [(float(env), float(update))
                                                  for env, update in zip(env_rates, update_rates, strict=True)])
    for row in episode_rows:
        run.successes[row["member"]].append(row["success"])


def _log_blocks(run: Run, printed_blocks: int, log: Callable[[str], Any]) -> int:
    """Log each newly completed block of 100 episodes (successes per member); returns the blocks printed."""
    while min(len(s) for s in run.successes) >= (printed_blocks + 1) * BLOCK:
        block = [int(sum(s[printed_blocks * BLOCK:(printed_blocks + 1) * BLOCK])) for s in run.successes]
        log(f"episodes {printed_blocks * BLOCK + 1}-{(printed_blocks + 1) * BLOCK}: successes per "
            f"{member_word(run.config)} {block}")
        printed_blocks += 1
    return printed_blocks


def member_word(config: TrainConfig) -> str:
    """How logs name a member: "seed" without a grid (members are the seeds), else "member"."""
    return "member" if config.grid else "seed"


def _show_progress(bar: tqdm, run: Run, before: Counters, host: Counters, seconds: float) -> None:
    recent = [np.mean(s[-BLOCK:]) for s in run.successes if s]
    env_steps = int(np.sum(host.env_steps - before.env_steps))
    updates = int(np.sum(host.grad_steps - before.grad_steps))
    bar.update(min(min(run.counts), run.config.total_episodes) - bar.n)
    bar.set_postfix(success=f"{100 * np.mean(recent):.0f}%" if recent else "n/a",
                    env_steps_s=f"{env_steps / seconds:.0f}", updates_s=f"{updates / seconds:.0f}")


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
    if not config.resume and os.path.isdir(config.out_dir) and checkpoints.list_models(config.out_dir):
        raise ConfigError(f"{config.out_dir!r} already holds a training run; pass --resume to continue it "
                          "or pick another --out-dir")
    compiled = compiled_trainer(config)
    if config.check_resources:  # before any compile: a run that cannot fit fails in seconds
        need, note = resources.check_resources(config, compiled)
        log(note or f"memory: about {need.memory_bytes / resources.GIB:.2f} GiB ({resources.describe(need)})")
    else:
        log("resources not checked (--no-check-resources)")
    executables, compile_s = compile_run(config, compiled)
    log(f"compiled init and chunk in {compile_s['trainer']:.1f} s, the validation in {compile_s['validation']:.1f} s")
    num_members = len(members(config))
    obs_dim = compiled.trainer.env_params.obs_dim
    per_member = buffer_bytes(config.sac.buffer_size, obs_dim, compiled.trainer.env_params.num_thrusters)
    log(f"replay buffer: {per_member * num_members / 2**20:.1f} MiB ({num_members} {member_word(config)}(s) x "
        f"{per_member / 2**20:.1f} MiB: {config.sac.buffer_size} transitions, obs_dim {obs_dim})")
    results.claim_run_dir(config.out_dir, "training")  # before anything is read or written: not a file or another kind
    try:
        with run_lock(config.out_dir):
            run, state = start_run(config, compiled, executables, log, started)
            run.on_validation = on_validation
            if config.stop_energy_ratio is not None and not run.done:
                run.stop_rule = StopRule(config.stop_energy_ratio, config.stop_patience, run.pid_row,
                                         [m.label for m in run.members])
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
        log(f"successes per {BLOCK} episodes so far, per {member_word(config)}: "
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
            _check_divergence(run, metrics, state)
            host = counters(state)
            chunks_this_call += 1
            _record_chunk(run, metrics, before, host, seconds)
            printed_blocks = _log_blocks(run, printed_blocks, log)
            _show_progress(bar, run, before, host, seconds)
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


def _check_divergence(run: Run, metrics: IterationMetrics, state: TrainerState) -> None:
    """Raise TrainingDivergedError naming the chunk, the episodes and the last good checkpoint."""
    report = divergence_report(metrics, jax.device_get(state.sac.params), [m.label for m in run.members])
    if report is None:
        return
    last = checkpoints.latest(run.config.out_dir)
    kept = (f"the last checkpoint, model {last}, is intact (evaluate.py --model {run.config.out_dir}:{last})"
            if last is not None else "no checkpoint was written yet, so a plain rerun may reuse the folder")
    raise TrainingDivergedError(
        f"training stopped: {report} in chunk {run.chunk + 1} (episodes per "
        f"{member_word(run.config)} before it {run.counts}); nothing of that chunk was written and {kept}; "
        "lower the learning rate or change the run's settings in a new --out-dir")
