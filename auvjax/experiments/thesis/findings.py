"""The thesis's chapter-6 findings as rules over numbers, so a reproduction's status is computed, never hand-set.

Each rule reads a `Numbers` (every table's PID and SAC value per thesis row, every training curve's
successes per 100 episodes, one list per seed) and returns a status: "yes" (the finding holds),
"partly", "no", or None (an experiment the rule needs has not been run). auvjax.experiments.thesis.page
applies every rule to the thesis's own numbers (each should hold there: tests) and to auvjax's. The
thresholds are the constants below; `Finding.rule` states them in the page's words.
"""

import dataclasses
from collections.abc import Callable, Mapping, Sequence

import numpy as np

MATCH_POINTS = 2.0  # the SAC matches the PID: its success rate at most this many points below the PID's
NEAR_POINTS = 5.0  # "partly" matches: at most this many points below
FAIL_SUCCESS = 10.0  # the SAC fails the task: a success rate of at most this [%]
# A training learns once LEARNED_RUN blocks of 100 episodes in a row have at least LEARNED_SUCCESS successes:
# the thesis's rule of thumb (§6.3.2), "trained enough once training success exceeds 70 % several times in a row".
LEARNED_SUCCESS = 70
LEARNED_RUN = 3
MAJORITY = 0.75  # a finding over many tables holds where at least this share of them agree ...
MINORITY = 0.25  # ... and does not where at most this share do

SUCCESS = "Success rate (%)"
ENERGY_S = "(Success) Mean of Σ‖u‖ (·10^5)"
DEVIATION_S = "(Success) Mean of dδ (m)"

Status = str | None  # "yes", "partly", "no", "untestable" (run, but nothing to judge); None: not run yet


@dataclasses.dataclass(frozen=True)
class Numbers:
    """One source's numbers in the thesis's terms (units as the thesis prints them, Σ‖u‖ in 1e5)."""

    tables: Mapping[str, Mapping[str, tuple[float, float]]]  # "6.N" -> thesis row -> (PID, SAC); tables run only
    curves: Mapping[str, Sequence[Sequence[int]]]  # curve section -> successes per 100 episodes, one list per seed

    def gap(self, table: str) -> float:
        """SAC success minus PID success [points] of a table."""
        pid, sac = self.tables[table][SUCCESS]
        return sac - pid

    def sac(self, table: str, row: str = SUCCESS) -> float:
        return self.tables[table][row][1]


def _share(holds: Sequence[bool]) -> Status:
    """All cases hold: yes; none: no; some: partly; no case: None."""
    if not holds:
        return None
    return "yes" if all(holds) else "no" if not any(holds) else "partly"


def _matching(gap: float) -> str:
    return "yes" if gap >= -MATCH_POINTS else "partly" if gap >= -NEAR_POINTS else "no"


def learns(successes: Sequence[int]) -> bool:
    """LEARNED_RUN consecutive blocks with at least LEARNED_SUCCESS successes per 100 episodes."""
    run = 0
    for count in successes:
        run = run + 1 if count >= LEARNED_SUCCESS else 0
        if run >= LEARNED_RUN:
            return True
    return False


def best_matches_pid(*tables: str) -> Callable[[Numbers], Status]:
    """The best tested model matches the PID: yes within MATCH_POINTS, partly within NEAR_POINTS."""
    def rule(numbers: Numbers) -> Status:
        run = [t for t in tables if t in numbers.tables]
        return _matching(max(numbers.gap(t) for t in run)) if run else None
    return rule


def best_short_of_pid(*tables: str) -> Callable[[Numbers], Status]:
    """Even the best tested model falls short of the PID: yes beyond NEAR_POINTS below, partly beyond MATCH_POINTS."""
    def rule(numbers: Numbers) -> Status:
        run = [t for t in tables if t in numbers.tables]
        if not run:
            return None
        return {"no": "yes", "partly": "partly", "yes": "no"}[_matching(max(numbers.gap(t) for t in run))]
    return rule


def every_fails(*tables: str) -> Callable[[Numbers], Status]:
    """Every tested model fails (success at most FAIL_SUCCESS): yes if all, partly if some."""
    return lambda numbers: _share([numbers.sac(t) <= FAIL_SUCCESS for t in tables if t in numbers.tables])


def never_learns(curve: str) -> Callable[[Numbers], Status]:
    """No seed's training learns (`learns`): yes if none does, partly if some do, no if all do."""
    return lambda numbers: _share([not learns(seed) for seed in numbers.curves.get(curve, ())])


def smallest_vector(numbers: Numbers) -> Status:
    """Table 6.14 ([ψe, xe, u]) matches the PID and Table 6.15 ([ψe, xe]) does not (more than MATCH_POINTS below)."""
    if not {"6.14", "6.15"} <= set(numbers.tables):
        return None
    ten, four_short = _matching(numbers.gap("6.14")), numbers.gap("6.15") < -MATCH_POINTS
    return "yes" if ten == "yes" and four_short else "no" if ten == "no" or not four_short else "partly"


def _best(numbers: Numbers, tables: Sequence[str]) -> float | None:
    run = [numbers.sac(t) for t in tables if t in numbers.tables]
    return max(run) if run else None


def bootstrap_between(numbers: Numbers) -> Status:
    """The best bootstrap model (6.21-6.22) succeeds more than FAIL_SUCCESS, and less than the best plain one
    (6.16-6.17): yes both, partly one."""
    boot, plain = _best(numbers, ("6.21", "6.22")), _best(numbers, ("6.16", "6.17"))
    if boot is None or plain is None:
        return None
    return _share([boot > FAIL_SUCCESS, boot < plain])


def longer_is_worse(numbers: Numbers) -> Status:
    """Model 2500 (6.17) succeeds more than MATCH_POINTS less than model 1300 (6.16)."""
    if not {"6.16", "6.17"} <= set(numbers.tables):
        return None
    return "yes" if numbers.sac("6.16") - numbers.sac("6.17") > MATCH_POINTS else "no"


def second_half_spread(seeds: Sequence[Sequence[int]]) -> float:
    """Mean over seeds of the standard deviation of the successes per 100 over the second half of each training."""
    return float(np.mean([np.std(np.asarray(seed[len(seed) // 2:], float)) for seed in seeds]))


def batch_norm_steadies(numbers: Numbers) -> Status:
    """Batch norm's best model (6.23-6.24) beats the plain SAC's (6.16-6.17), and its training curve (§6.4.3) spreads
    less over its second half than the plain one's (§6.4.1): yes both, partly one."""
    norm, plain = _best(numbers, ("6.23", "6.24")), _best(numbers, ("6.16", "6.17"))
    curves = [[seed for seed in numbers.curves.get(c, ()) if len(seed) >= 2] for c in ("6.4.3", "6.4.1")]
    if norm is None or plain is None or not all(curves):
        return None
    return _share([norm > plain, second_half_spread(curves[0]) < second_half_spread(curves[1])])


def energy_for_deviation(numbers: Numbers) -> Status:
    """Of the tables whose SAC matches the PID, the share where its (Success) Σ‖u‖ is below the PID's and its
    (Success) dδ above: yes from MAJORITY, no up to MINORITY, partly between."""
    cases = [(sac_u < pid_u and sac_d > pid_d) for table, rows in numbers.tables.items()
             if numbers.gap(table) >= -MATCH_POINTS
             for (pid_u, sac_u), (pid_d, sac_d) in [(rows[ENERGY_S], rows[DEVIATION_S])]
             if np.all(np.isfinite([pid_u, sac_u, pid_d, sac_d]))]
    if not cases:
        return None if not numbers.tables else "untestable"  # tables run, none whose SAC matches the PID
    share = sum(cases) / len(cases)
    return "yes" if share >= MAJORITY else "no" if share <= MINORITY else "partly"


@dataclasses.dataclass(frozen=True)
class Finding:
    text: str  # the thesis's finding, one line
    evidence: str  # the tables or curves it rests on
    rule: str  # the rule, with its thresholds
    check: Callable[[Numbers], Status]
    tables: tuple[str, ...] = ()  # the tables the rule reads, where it judges what is run of them


def _on_tables(text: str, evidence: str, rule: str, make: Callable[..., Callable[[Numbers], Status]],
               *tables: str) -> Finding:
    """A finding whose rule `make(*tables)` judges the tables of `tables` that are run."""
    return Finding(text, evidence, rule, make(*tables), tables)


def not_run(finding: Finding, numbers: Numbers) -> list[str]:
    """The tables a finding's rule reads that `numbers` has not run (judged on the rest)."""
    return [table for table in finding.tables if table not in numbers.tables]


_MATCH = (f"the best tested model's success rate at most {MATCH_POINTS:g} points below the PID's "
          f"(partly: {NEAR_POINTS:g})")
_LEARN = (f"no seed has {LEARNED_RUN} blocks of 100 training episodes in a row with at least {LEARNED_SUCCESS} "
          "successes (partly: some seeds)")
FINDINGS = (
    _on_tables("With the full 23-value state the SAC matches the PID on the simpler task (§6.3.2.1)", "Tables 6.2-6.4",
            _MATCH, best_matches_pid, "6.2", "6.3", "6.4"),
    _on_tables("The SAC does without the global position x (§6.3.2.2)", "Tables 6.5-6.7", _MATCH,
            best_matches_pid, "6.5", "6.6", "6.7"),
    _on_tables("The SAC does without the Euler angles Θ and the pitch error θe (§6.3.2.3)", "Tables 6.8-6.10", _MATCH,
            best_matches_pid, "6.8", "6.9", "6.10"),
    _on_tables("The SAC does without the angular speeds ω (§6.3.2.4)", "Tables 6.11-6.13", _MATCH,
            best_matches_pid, "6.11", "6.12", "6.13"),
    _on_tables("The SAC does without the linear speeds v: [ψe, xe, u_{t-1}] is enough (§6.3.2.6)", "Table 6.14", _MATCH,
            best_matches_pid, "6.14"),
    Finding("[ψe, xe, u_{t-1}] (10 values) is the smallest state that matches the PID: without the past inputs "
            "([ψe, xe], 4 values) the SAC falls short (§6.3.2.8)", "Tables 6.14, 6.15",
            f"6.14 within {MATCH_POINTS:g} points of the PID's success and 6.15 more than {MATCH_POINTS:g} below "
            f"(partly: 6.14 within {NEAR_POINTS:g})", smallest_vector),
    Finding("The distance d_t alone, in place of the position error xe, does not learn (§6.3.2.5)",
            "training curve §6.3.2.5", _LEARN, never_learns("6.3.2.5")),
    Finding("Without the yaw error ψe the SAC does not learn (§6.3.2.7)", "training curve §6.3.2.7", _LEARN,
            never_learns("6.3.2.7")),
    Finding("The pitch error θe in place of xe does not learn (§6.3.2.9)", "training curve §6.3.2.9", _LEARN,
            never_learns("6.3.2.9")),
    _on_tables("In the initial trial (reward eq. 6.10, 4x real time) the PID beats the SAC (§6.2)", "Table 6.1",
            f"the SAC's success rate more than {NEAR_POINTS:g} points below the PID's (partly: {MATCH_POINTS:g})",
            best_short_of_pid, "6.1"),
    _on_tables("On the harder task the plain SAC falls short of the PID (§6.4.1)", "Tables 6.16-6.17",
            f"the best tested model more than {NEAR_POINTS:g} points below the PID's success (partly: "
            f"{MATCH_POINTS:g})", best_short_of_pid, "6.16", "6.17"),
    Finding("On the harder task training longer made the plain SAC worse (§6.4.1)", "Tables 6.16 vs 6.17",
            f"model 2500's success rate more than {MATCH_POINTS:g} points below model 1300's", longer_is_worse),
    _on_tables("Learning only from the PID's episodes fails, with the PID or the softer PID as teacher "
            "(§6.4.2.1, §6.4.2.3)", "Tables 6.18-6.20",
            f"every tested model's success rate at most {FAIL_SUCCESS:g} % (partly: some)",
            every_fails, "6.18", "6.19", "6.20"),
    Finding("A bootstrap of 600 PID episodes, then the SAC, does not converge (§6.4.2.2)", "training curve §6.4.2.2",
            _LEARN + "; the successes counted after the PID episodes", never_learns("6.4.2.2")),
    Finding("A bootstrap of 400 softer-PID episodes learns part of the task, less than the plain SAC (§6.4.2.4)",
            "Tables 6.21-6.22 vs 6.16-6.17",
            f"the best bootstrap model's success above {FAIL_SUCCESS:g} % and below the best plain model's "
            "(partly: one of the two)", bootstrap_between),
    Finding("Batch normalization steadies the harder task: a better tested model and a steadier training (§6.4.3)",
            "Tables 6.23-6.24 vs 6.16-6.17; curves §6.4.3 vs §6.4.1",
            "the best batch-norm model's success above the best plain model's, and the mean over seeds of the "
            "standard deviation of the successes per 100 over the second half of training below the plain SAC's "
            "(partly: one of the two)", batch_norm_steadies),
    _on_tables("Batch normalization does not rescue learning only from PID episodes (§6.4.4)", "Tables 6.25-6.28",
            f"every tested model's success rate at most {FAIL_SUCCESS:g} % (partly: some)",
            every_fails, "6.25", "6.26", "6.27", "6.28"),
    Finding("Where the SAC matches the PID it saves energy at the cost of deviation (§6.3.3, §6.4.5)",
            "every table whose SAC matches the PID",
            f"of the tables whose SAC is within {MATCH_POINTS:g} points of the PID's success, at least "
            f"{MAJORITY:.0%} have a lower (Success) Σ‖u‖ and a larger (Success) dδ than the PID (not: at most "
            f"{MINORITY:.0%}; partly between)", energy_for_deviation),
)
