"""TensorBoard event files of a training run (`train.py --tensorboard`), next to its CSVs.

One TensorBoard run per member, `OUT_DIR/tensorboard/seed_N` (`member_M` for the members of
a grid, whose seeds repeat), every scalar on one step axis: the member's env steps. Logged:
each finished episode (`episode/return`, `episode/length`, and
`episode/success`, `episode/collision`, `episode/timeout`, `episode/diverged` as 0/1), each
chunk's mean losses (`loss/...`) and rates (`rate/env_steps_per_s`, `rate/updates_per_s`),
each validation (`validation/success`, `validation/collision`, `validation/timeout`,
`validation/mean_steps`, `validation/mean_sum_u`, `validation/model`, and the PID's success and
sum ||u|| on the same episodes as `validation/pid_success`, `validation/pid_mean_sum_u`), and the
run's config as text. A run that stops on the ensemble (`--stop-on ensemble`) also has a run
`ensemble`: the seeds flown as one controller, its validation scalars on member 0's env steps. A
resume opens the writers with `purge_step` just after the checkpoint's env steps, so TensorBoard
drops what the interrupted command logged after the checkpoint (the CSVs are cut back the same
way); the provisional validation of a Ctrl-C checkpoint is not logged.
Open with `tensorboard --logdir OUT_DIR/tensorboard`.
The writer is tensorboardX; the extra `[tensorboard]` installs it and TensorBoard itself.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

from auvjax.config import ConfigError, Member
from auvjax.evaluation.selection import ENSEMBLE_MEMBER

TENSORBOARD_DIR = "tensorboard"
ENSEMBLE_RUN = "ensemble"  # the run of the validation rows of the seeds as one controller
OUTCOMES = ("success", "collision", "timeout", "diverged")
VALIDATION_SCALARS = ("success", "collision", "timeout", "mean_steps", "mean_sum_u")


def _summary_writer():
    try:
        from tensorboardX import SummaryWriter
    except ImportError as error:
        raise ConfigError("--tensorboard needs tensorboardX: pip install -e '.[tensorboard]'") from error
    return SummaryWriter


class TensorBoardLog:
    """One tensorboardX writer per member (config.Member), and one for the ensemble's rows (member ENSEMBLE_MEMBER)
    when `ensemble`; with no writers (tensorboard off) it does nothing."""

    def __init__(self, out_dir: str | None, members: Sequence[Member], purge_steps: Sequence[int] | None = None,
                 ensemble: bool = False):
        self.writers: dict[int, Any] = {}
        if out_dir is None:
            return
        writer_class = _summary_writer()
        # The event file is named by the second it opens in: a resume opening within the same second as the
        # run's writer would truncate its file. The nanoseconds make each name new, in the order they opened.
        suffix = f".{time.time_ns()}"
        for member in members:
            purge = None if purge_steps is None else int(purge_steps[member.index])
            name = f"member_{member.index}" if member.setting else f"seed_{member.seed}"
            self.writers[member.index] = writer_class(os.path.join(out_dir, TENSORBOARD_DIR, name), purge_step=purge,
                                                      filename_suffix=suffix)
        if ensemble:  # its rows count member 0's env steps
            purge = None if purge_steps is None else int(purge_steps[0])
            self.writers[ENSEMBLE_MEMBER] = writer_class(os.path.join(out_dir, TENSORBOARD_DIR, ENSEMBLE_RUN),
                                                         purge_step=purge, filename_suffix=suffix)

    def config(self, config: Mapping[str, Any]) -> None:
        text = "```\n" + json.dumps(config, indent=2, default=str) + "\n```"
        for writer in self.writers.values():
            writer.add_text("config", text, 0)

    def episodes(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Rows of episodes.csv: member, return, length, cause, env_steps."""
        for row in rows:
            writer = self.writers.get(int(row["member"]))
            if writer is None:
                continue
            step = int(row["env_steps"])
            writer.add_scalar("episode/return", float(row["return"]), step)
            writer.add_scalar("episode/length", int(row["length"]), step)
            for outcome in OUTCOMES:
                writer.add_scalar(f"episode/{outcome}", float(row["cause"] == outcome), step)

    def chunk(self, loss_rows: Sequence[Mapping[str, Any]], loss_names: Sequence[str],
              rates: Sequence[tuple[float, float]]) -> None:
        """Rows of losses.csv (an empty loss: no update yet), their loss columns, (env steps/s, updates/s) by member."""
        for row in loss_rows:
            member = int(row["member"])
            writer = self.writers.get(member)
            if writer is None:
                continue
            step = int(row["env_steps"])
            for name in loss_names:
                if row[name] != "":
                    writer.add_scalar(f"loss/{name}", float(row[name]), step)
            env_rate, update_rate = rates[member]
            writer.add_scalar("rate/env_steps_per_s", env_rate, step)
            writer.add_scalar("rate/updates_per_s", update_rate, step)
            writer.flush()

    def validation(self, rows: Sequence[Mapping[str, Any]], pid: Mapping[str, float]) -> None:
        """Rows of validation.csv or validation_ensemble.csv (model, member, metrics, env_steps) and the PID's row."""
        for row in rows:
            writer = self.writers.get(int(row["member"]))
            if writer is None:
                continue
            step = int(row["env_steps"])
            for name in VALIDATION_SCALARS:
                writer.add_scalar(f"validation/{name}", float(row[name]), step)
            writer.add_scalar("validation/model", int(row["model"]), step)
            writer.add_scalar("validation/pid_success", float(pid["success"]), step)
            writer.add_scalar("validation/pid_mean_sum_u", float(pid["mean_sum_u"]), step)
            writer.flush()

    def close(self) -> None:
        for writer in self.writers.values():
            writer.close()
