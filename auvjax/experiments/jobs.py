"""study.py --storage URL: the study's experiments as jobs that any number of workers share (`job_storage`).

An experiment is one training folder and every test of it: a training preset, with each preset of
the command that tests its models (`train_from`), so no two workers ever train one folder. The
first worker to open the storage creates an Optuna study (`--study-name`) holding one waiting
trial per experiment (user attr `experiment`: the training preset's name), then the study's
definition (the presets, a digest of each one's YAML, --seeds, --episodes, --seed,
--total-episodes); a worker that finds the study compares that definition with its own command
and refuses one that differs, naming what. Then each worker loops:

1. fail the jobs whose heartbeat is stale (a killed worker's): each is retried as a new waiting
   trial of the same experiment, for as long as workers look;
2. claim a waiting job (WAITING -> RUNNING, atomic: PostgreSQL's row lock; on SQLite, one
   machine, `job_storage.transition_lock`), run its experiment in the shared run folders with
   a heartbeat, and mark it COMPLETE. The run folders are the cache, as without --storage: a
   retried training resumes from its last checkpoint and a finished test is skipped;
3. with nothing to claim, wait (`POLL_S`) for the running ones, and once every experiment is
   COMPLETE write the report and exit. The last worker to finish writes it, as does any later
   worker (the same command) or `study.py --report-only`, on any machine that mounts OUT_DIR.

Ctrl-C marks the job FAIL (`interrupted`) and queues its experiment again at once, for another
worker or the same command. An experiment that raises (a diverged training) is FAIL with its
`fail_reason` and never retried: its worker stops with the error, and the others stop naming it
once nothing else runs. An experiment left with no job at all (its worker killed between failing
its job and queueing the successor) is queued again by a worker that sees it so at two looks.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from auvjax.config import ConfigError
from auvjax.experiments import storage
from auvjax.experiments.presets import Preset
from auvjax.experiments.storage import (
    heartbeat,
    open_storage,
    quiet_experimental,
    retry_race,
    shown_url,
    transition_lock,
)

POLL_S = 10.0  # seconds an idle worker waits before it looks at the running jobs again
ORDER = ("done", "running", "waiting", "failed", "orphaned")  # an experiment's state: its first trial's in this order


class ExperimentFailedError(RuntimeError):
    """An experiment raised on a worker (its reason stored with its job): the study cannot finish."""


@dataclasses.dataclass(frozen=True)
class Jobs:
    """The study's jobs on one storage."""

    url: str
    study: Any  # optuna.Study
    storage: Any  # optuna.storages.RDBStorage (the heartbeat, the state changes)
    names: tuple[str, ...]  # the experiments, by training preset


@dataclasses.dataclass(frozen=True)
class Claim:
    """A job this worker holds (RUNNING, its heartbeat recorded)."""

    experiment: str
    number: int  # the Optuna trial's number
    trial_id: int


def experiments(presets: Sequence[Preset]) -> dict[str, list[Preset]]:
    """The presets of each experiment, keyed by the training they test (their training_name), in order."""
    groups: dict[str, list[Preset]] = {}
    for preset in presets:
        groups.setdefault(preset.training_name, []).append(preset)
    return groups


def definition(presets: Sequence[Preset], seeds: int, episodes: int, seed: int,
               total_episodes: int | None) -> dict[str, Any]:
    """What a study's jobs are made of, as the storage holds it (the flags by their names)."""
    digest = lambda preset: hashlib.sha256(b"".join(Path(path).read_bytes() for path in dict.fromkeys(
        (preset.path, str(preset.training_path))))).hexdigest()[:16]
    return {"presets": [preset.name for preset in presets],
            "preset files": {preset.name: digest(preset) for preset in presets},
            "--seeds": seeds, "--episodes": episodes, "--seed": seed, "--total-episodes": total_episodes}


def differences(stored: Mapping[str, Any], wanted: Mapping[str, Any]) -> list[str]:
    """What differs between the storage's definition and this command's, one phrase each."""
    found = []
    for key, value in wanted.items():
        held: Any = stored.get(key)
        if held == value:
            continue
        if key == "presets":
            found.append(f"presets {', '.join(held or [])} in the storage, {', '.join(value)} here")
        elif key == "preset files":
            held = held or {}
            changed = sorted(name for name in set(held) & set(value) if held[name] != value[name])
            if changed:
                found.append(f"the YAML of preset(s) {', '.join(changed)} is not the one its experiments were made "
                             "with")
        else:
            shown = lambda flag: "not given" if flag is None else flag
            found.append(f"{key} {shown(held)} in the storage, {shown(value)} here")
    return found


def _wait_for_definition(study: Any, url: str) -> dict[str, Any]:
    """The definition its creator writes after the jobs; a study without one after GRACE_S is an error."""
    deadline = time.monotonic() + storage.GRACE_S
    while "definition" not in study.user_attrs:
        if time.monotonic() > deadline:
            raise ConfigError(f"--storage {shown_url(url)}: study {study.study_name!r} holds no experiments (its "
                              "creator stopped while making them): delete it (optuna delete-study) or pick another "
                              "--study-name")
        time.sleep(0.5)
    return study.user_attrs["definition"]


def open_jobs(url: str, study_name: str, wanted: Mapping[str, Any], names: Sequence[str],
              create: bool = True) -> Jobs:
    """The study's jobs on `url`: created (one waiting trial per experiment) by the first worker, checked
    against `wanted` by every other; `create` False (the report) refuses a storage without them."""
    import optuna

    storage = open_storage(url, max_retry=None)

    def create_or_load() -> tuple[Any, bool]:
        try:
            return optuna.create_study(study_name=study_name, storage=storage), True
        except optuna.exceptions.DuplicatedStudyError:
            return optuna.load_study(study_name=study_name, storage=storage), False

    if create:
        study, created = retry_race(create_or_load)
    else:
        try:
            study, created = optuna.load_study(study_name=study_name, storage=storage), False
        except KeyError:
            raise ConfigError(f"--storage {shown_url(url)} holds no study {study_name!r}: run the study first (the "
                              "same command without --report-only)") from None
    if created:
        for name in names:
            study.enqueue_trial({}, user_attrs={"experiment": name})
        study.set_user_attr("definition", dict(wanted))  # last: the sign that the jobs are all there
    found = differences(_wait_for_definition(study, url), wanted)
    if found:
        raise ConfigError(f"--storage {shown_url(url)}: study {study_name!r} holds the experiments of another "
                          f"command: {'; '.join(found)} (run the same presets and flags, or pick another "
                          "--study-name)")
    return Jobs(url=url, study=study, storage=storage, names=tuple(names))


@dataclasses.dataclass(frozen=True)
class Held:
    """An experiment's state (ORDER) and the trial that gives it (None: it has none)."""

    state: str
    trial: Any


def states(jobs: Jobs) -> dict[str, Held]:
    """Each experiment's state: that of its trial first in ORDER (done, running, waiting, failed, orphaned),
    the latest of those."""
    trials = jobs.study.get_trials(deepcopy=False)
    found = {}
    for name in jobs.names:
        own = sorted((t for t in trials if t.user_attrs.get("experiment") == name),
                     key=lambda t: (ORDER.index(_state(t)), -t.number))
        found[name] = Held(_state(own[0]), own[0]) if own else Held("orphaned", None)
    return found


def _state(trial: Any) -> str:
    name = trial.state.name
    if name == "COMPLETE":
        return "done"
    if name in ("RUNNING", "WAITING"):
        return name.lower()
    return "failed" if "fail_reason" in trial.user_attrs else "orphaned"  # FAIL: raised, or stale / interrupted


def requeue_orphaned(jobs: Jobs, names: Sequence[str]) -> list[str]:
    """Queue again each of `names` that is still orphaned (every job of it failed by a kill or a Ctrl-C,
    none queued after); the names queued."""
    with transition_lock(jobs.url):
        held = states(jobs)
        orphaned = [name for name in names if held[name].state == "orphaned"]
        for name in orphaned:
            trial = held[name].trial
            origin = {} if trial is None else {"resume_of": trial.number}
            jobs.study.enqueue_trial({}, user_attrs={"experiment": name, **origin})
    return orphaned


def claim(jobs: Jobs, worker: str) -> Claim | None:
    """Move the oldest waiting job of an experiment nobody runs to RUNNING for this worker; None if none."""
    import optuna
    from optuna.storages import fail_stale_trials
    from optuna.trial import TrialState

    with transition_lock(jobs.url):
        with quiet_experimental():
            fail_stale_trials(jobs.study)  # a dead worker's job: FAIL, and its retry waits
        held = states(jobs)
        study_id = jobs.storage.get_study_id_from_name(jobs.study.study_name)
        for trial in jobs.study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
            name = trial.user_attrs.get("experiment")
            if name not in held or held[name].state in ("done", "running"):
                continue  # a second queued job of one experiment waits until that one ends
            trial_id = jobs.storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
            try:
                moved = jobs.storage.set_trial_state_values(trial_id, TrialState.RUNNING)
            except optuna.exceptions.UpdateFinishedTrialError:
                moved = False
            if moved:  # the first heartbeat at once: a running job without one is never found stale
                jobs.storage.record_heartbeat(trial_id)
                jobs.storage.set_trial_user_attr(trial_id, "worker", worker)
                return Claim(experiment=name, number=trial.number, trial_id=trial_id)
    return None


def _finish(jobs: Jobs, job: Claim, state: str, values: Sequence[float] | None = None) -> None:
    """End the job; one already failed as stale (its worker was too slow to beat) keeps that end."""
    import optuna
    from optuna.trial import TrialState

    with transition_lock(jobs.url):
        try:
            jobs.storage.set_trial_state_values(job.trial_id, TrialState[state], values=values)
        except optuna.exceptions.UpdateFinishedTrialError:
            pass  # its retry finds the run folders done and ends at once


def run_job(jobs: Jobs, job: Claim, run: Callable[[], Any]) -> None:
    """run() the claimed experiment with its heartbeat; COMPLETE, or FAIL (a Ctrl-C: queued again; an error:
    its reason stored, raised again)."""
    started = time.monotonic()
    with heartbeat(jobs.storage, job.trial_id):
        try:
            run()
        except KeyboardInterrupt:
            jobs.storage.set_trial_user_attr(job.trial_id, "interrupted", True)
            _finish(jobs, job, "FAIL")
            requeue_orphaned(jobs, [job.experiment])  # released: another worker resumes it from its run folder
            raise
        except Exception as error:
            jobs.storage.set_trial_user_attr(job.trial_id, "fail_reason", f"{type(error).__name__}: {error}")
            _finish(jobs, job, "FAIL")
            raise
    _finish(jobs, job, "COMPLETE", [time.monotonic() - started])  # its value: the worker's seconds


def unfinished(jobs: Jobs) -> dict[str, str]:
    """The experiments not done, each with its state (the worker of a running one, the reason of a failed one)."""
    found = {}
    for name, held in states(jobs).items():
        if held.state == "running":
            found[name] = f"running on {held.trial.user_attrs.get('worker', 'a worker')}"
        elif held.state == "failed":
            found[name] = f"failed: {held.trial.user_attrs['fail_reason']}"
        elif held.state != "done":
            found[name] = held.state
    return found
