"""What ends a training before its time, each as one line a user can act on: a full disk, a diverged chunk.

`is_disk_full` and `disk_full_message` turn "no space left on device" anywhere in an error's chain into
`DiskFullError` with what is safe on disk; `divergence_report` and `check_divergence` turn a chunk's
non-finite or blown-up losses or parameters into `TrainingDivergedError`, naming the member, the
chunk and the last good checkpoint. The run folder is as the last good chunk left it in both cases.
"""

from __future__ import annotations

import errno
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

from auvjax.files import checkpoints
from auvjax.learning.trainer import IterationMetrics, TrainerState
from auvjax.training.chunk_log import member_word
from auvjax.training.run_files import LOSS_NAMES
from auvjax.training.run_state import Run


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


def check_divergence(run: Run, metrics: IterationMetrics, state: TrainerState) -> None:
    """Raise TrainingDivergedError naming the chunk, the episodes and the last good checkpoint."""
    report = divergence_report(metrics, jax.device_get(state.sac.params), [m.label for m in run.members])
    if report is None:
        return
    last = checkpoints.latest(run.config.out_dir)
    kept = (f"the last checkpoint, model {last}, is intact (evaluate.py --model {run.config.out_dir}:{last})"
            if last is not None else "no checkpoint was written yet, so a plain rerun may reuse the folder")
    raise TrainingDivergedError(
        f"training stopped: {report} in chunk {run.chunk + 1} (episodes per "
        f"{member_word(run.config.grid)} before it {run.counts}); nothing of that chunk was written and {kept}; "
        "lower the learning rate or change the run's settings in a new --out-dir")
