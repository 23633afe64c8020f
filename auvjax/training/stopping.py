"""Stop when done: the rule that ends a training once every member's validated models match the PID.

A member is done once `patience` validations in a row (train.py validates every checkpoint on the
same held-out episodes, the PID's row is on those episodes too) each have no more failed episodes
than the PID's, of any kind (collisions, divergences, timeouts: `selection.FAILURE_KINDS`), with a
mean sum ||u|| of at most `energy_ratio` times the PID's. The episodes are paired, so the counts
compare directly; the PID fails so rarely that only enough of them (train.validation_episodes,
2000 by default) tell a rate of 1 in 1000 from none. The program ends at the validation where its
last member is done: the members train in one vmapped program, so a done member's lanes would cost the same
whether its results were kept or masked, and only ending the program saves time. Each member's
model is still the one the validation chooses (auvjax.evaluation.selection), which may be an
earlier model than the stop's.

With train.stop_on ensemble the rule judges one row instead, the members flown as one controller
(the mean of their commands, `validation.make_ensemble_validate`, validation_ensemble.csv): the
training ends when the ensemble is done, whatever each member alone would have scored.

The rule counts the validations of one command: a resumed run starts its streaks afresh.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from auvjax.evaluation import parity
from auvjax.evaluation.selection import format_failures


@dataclasses.dataclass
class StopRule:
    """The state of the rule over one command's validations (`streaks`, `done_at`: one entry per member)."""

    energy_ratio: float
    patience: int
    pid_row: dict[str, Any]  # the PID's validation row, with its failure counts (selection.with_failure_columns)
    labels: Sequence[str]
    streaks: list[int] = dataclasses.field(init=False)  # validations in a row that met the rule, per member
    done_at: list[int | None] = dataclasses.field(init=False)  # the model at which each member was done

    def __post_init__(self):
        self.streaks = [0] * len(self.labels)
        self.done_at = [None] * len(self.labels)

    def meets(self, row: dict[str, Any]) -> bool:
        """Whether one validation row has at most the PID's failures and energy_ratio of its mean sum ||u||."""
        return parity.meets(row, self.pid_row, self.energy_ratio, failure_bar=True)

    @property
    def all_done(self) -> bool:
        return all(model is not None for model in self.done_at)

    def update(self, rows: Sequence[dict[str, Any]], log: Callable[[str], Any]) -> bool:
        """Count one validation's rows (one per member, in member order); True when every member is done."""
        for member, row in enumerate(rows):
            self.streaks[member] = parity.streak(self.streaks[member], row, self.pid_row, self.energy_ratio,
                                                 failure_bar=True)
            if self.done_at[member] is None and self.streaks[member] >= self.patience:
                self.done_at[member] = int(row["model"])
                log(f"{self.labels[member]} is done at model {row['model']}: {self.patience} validation(s) in a row "
                    f"with at most the PID's failures ({format_failures(self.pid_row)}) and at most "
                    f"{self.energy_ratio:g} x its mean sum||u|| ({format_failures(row)}, "
                    f"{row['mean_sum_u'] / self.pid_row['mean_sum_u']:.2f} x)")
        if self.all_done:
            judged = "every member is" if len(self.labels) > 1 else f"{self.labels[0]} is"
            log(f"{judged} done (models {self.done_at}): the training ends here, before its total episodes; "
                "--resume with --stop-energy-ratio None and a larger --total-episodes trains on")
        return self.all_done

    def summary(self) -> dict[str, Any]:
        return {"energy_ratio": self.energy_ratio, "patience": self.patience, "done_at": list(self.done_at),
                "all_done": self.all_done}
