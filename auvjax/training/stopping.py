"""Stop when done: the rule that ends a training once every member's validated models match the PID.

A member is done once `patience` validations in a row (train.py validates every checkpoint on the
same held-out episodes) each have at least the PID's validation success with a mean sum ||u|| of at
most `energy_ratio` times the PID's. The program ends at the validation where its last member is
done: the members train in one vmapped program, so a done member's lanes would cost the same
whether its results were kept or masked, and only ending the program saves time. Each member's
model is still the one the validation chooses (auvjax.evaluation.selection), which may be an
earlier model than the stop's.

The rule counts the validations of one command: a resumed run starts its streaks afresh.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any


@dataclasses.dataclass
class StopRule:
    """The state of the rule over one command's validations (`streaks`, `done_at`: one entry per member)."""

    energy_ratio: float
    patience: int
    pid_row: dict[str, float]
    labels: Sequence[str]
    streaks: list[int] = dataclasses.field(init=False)  # validations in a row that met the rule, per member
    done_at: list[int | None] = dataclasses.field(init=False)  # the model at which each member was done

    def __post_init__(self):
        self.streaks = [0] * len(self.labels)
        self.done_at = [None] * len(self.labels)

    def meets(self, row: dict[str, Any]) -> bool:
        """Whether one validation row has the PID's success at most energy_ratio of its mean sum ||u||."""
        pid = self.pid_row
        return row["success"] >= pid["success"] and row["mean_sum_u"] <= self.energy_ratio * pid["mean_sum_u"]

    @property
    def all_done(self) -> bool:
        return all(model is not None for model in self.done_at)

    def update(self, rows: Sequence[dict[str, Any]], log: Callable[[str], Any]) -> bool:
        """Count one validation's rows (one per member, in member order); True when every member is done."""
        for member, row in enumerate(rows):
            self.streaks[member] = self.streaks[member] + 1 if self.meets(row) else 0
            if self.done_at[member] is None and self.streaks[member] >= self.patience:
                self.done_at[member] = int(row["model"])
                log(f"{self.labels[member]} is done at model {row['model']}: {self.patience} validation(s) in a row "
                    f"at the PID's success ({self.pid_row['success']:.1f} %) with at most {self.energy_ratio:g} x its "
                    f"mean sum||u|| ({row['success']:.1f} %, {row['mean_sum_u'] / self.pid_row['mean_sum_u']:.2f} x)")
        if self.all_done:
            log(f"every member is done (models {self.done_at}): the training ends here, before its "
                "total episodes; --resume with --stop-energy-ratio None and a larger --total-episodes trains on")
        return self.all_done

    def summary(self) -> dict[str, Any]:
        return {"energy_ratio": self.energy_ratio, "patience": self.patience, "done_at": list(self.done_at),
                "all_done": self.all_done}
