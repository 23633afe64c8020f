"""After each chunk, on the host: its episodes and losses to the metric files and TensorBoard, every completed
block of 100 episodes' successes to the log, the progress bar's episodes, success and rates."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

from auvjax.learning.trainer import IterationMetrics
from auvjax.training.run_files import BLOCK, LOSS_NAMES, chunk_rows
from auvjax.training.run_state import Counters, Run


def record_chunk(run: Run, metrics: IterationMetrics, before: Counters, host: Counters, seconds: float) -> None:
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


def log_blocks(run: Run, printed_blocks: int, log: Callable[[str], Any]) -> int:
    """Log each newly completed block of 100 episodes (successes per member); returns the blocks printed."""
    while min(len(s) for s in run.successes) >= (printed_blocks + 1) * BLOCK:
        block = [int(sum(s[printed_blocks * BLOCK:(printed_blocks + 1) * BLOCK])) for s in run.successes]
        log(f"episodes {printed_blocks * BLOCK + 1}-{(printed_blocks + 1) * BLOCK}: successes per "
            f"{member_word(run.config.grid)} {block}")
        printed_blocks += 1
    return printed_blocks


def member_word(grid: Sequence[str]) -> str:
    """How logs name a member: "seed" without a grid (`train.grid`; members are the seeds), else "member"."""
    return "member" if grid else "seed"


def show_progress(bar: tqdm, run: Run, before: Counters, host: Counters, seconds: float) -> None:
    recent = [np.mean(s[-BLOCK:]) for s in run.successes if s]
    env_steps = int(np.sum(host.env_steps - before.env_steps))
    updates = int(np.sum(host.grad_steps - before.grad_steps))
    bar.update(min(min(run.counts), run.config.total_episodes) - bar.n)
    bar.set_postfix(success=f"{100 * np.mean(recent):.0f}%" if recent else "n/a",
                    env_steps_s=f"{env_steps / seconds:.0f}", updates_s=f"{updates / seconds:.0f}")
