"""A worker of `study.py --storage URL`: it claims the study's experiments one by one and runs them.

`run_worker` is the loop of `auvjax.experiments.jobs`'s docstring (fail the stale jobs, claim a
waiting one, run it with a heartbeat, wait, write the report when every experiment is done);
`report_only` writes the report from the run folders once the storage says every experiment is
done (`study.py --report-only`), on any machine that mounts the study's folder.
"""

from __future__ import annotations

import functools
import os
import socket
import time
from collections.abc import Callable, Sequence
from typing import Any

from auvjax.config import ConfigError
from auvjax.experiments import jobs, study
from auvjax.experiments.jobs import (
    ExperimentFailedError,
    claim,
    definition,
    experiments,
    open_jobs,
    requeue_orphaned,
    run_job,
    unfinished,
)
from auvjax.experiments.presets import Preset


def run_worker(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str, url: str,
               study_name: str, log: Callable[[str], Any] = print, progress: bool = True,
               total_episodes: int | None = None) -> dict[str, Any]:
    """Claim and run the study's experiments until every one is done, then write the report (module docstring)."""
    for preset in presets:  # a preset's bad config is an error here, not a failed job in the storage
        study.evaluations(preset, study.train_config(preset, seeds, out_dir, total_episodes), episodes, seed, out_dir)
    groups = experiments(presets)
    held = open_jobs(url, study_name, definition(presets, seeds, episodes, seed, total_episodes), list(groups))
    worker = f"{socket.gethostname()}:{os.getpid()}"

    def run_experiment(name: str) -> None:
        for preset in groups[name]:
            study.run_preset(preset, seeds, episodes, seed, out_dir, log, progress, total_episodes)

    seen: dict[str, str] = {}
    while True:
        job = claim(held, worker)
        if job is not None:
            log(f"{job.experiment}: claimed by {worker} (trial {job.number} of study {study_name!r})")
            run_job(held, job, functools.partial(run_experiment, job.experiment))
            continue
        left = unfinished(held)
        if not left:
            log(f"every experiment of study {study_name!r} is done; writing the report")
            return study.write_report(presets, seeds, episodes, seed, out_dir)
        # Orphaned at two looks in a row (one look could fall between another worker's failing of a
        # stale job and its queueing of the retry): queued again, to resume from the run folders.
        stuck = [name for name, state in left.items() if state == "orphaned" and seen.get(name) == "orphaned"]
        if stuck and requeue_orphaned(held, stuck):
            log(f"queued again, to resume from their run folders: {', '.join(stuck)}")
            seen = {}
            continue
        if all(state.startswith("failed") for state in left.values()):
            raise ExperimentFailedError("the study cannot finish: " + "; ".join(f"{name} {state}" for name, state
                                                                                 in left.items()))
        if left != seen:
            log("nothing to claim; waiting for " + ", ".join(f"{name} ({state})" for name, state in left.items()))
        seen = left
        time.sleep(jobs.POLL_S)


def report_only(presets: Sequence[Preset], seeds: int, episodes: int, seed: int, out_dir: str, url: str | None,
                study_name: str, total_episodes: int | None = None) -> dict[str, Any]:
    """The report from the run folders, training and testing nothing; a ConfigError naming what is not done."""
    if url is not None:
        groups = experiments(presets)
        held = open_jobs(url, study_name, definition(presets, seeds, episodes, seed, total_episodes), list(groups),
                         create=False)
        left = unfinished(held)
        if left:
            raise ConfigError(f"study {study_name!r}: not every experiment is done: "
                              + "; ".join(f"{name} ({state})" for name, state in left.items()))
    missing = study.missing_tests(presets, out_dir)
    if missing:
        raise ConfigError(f"no finished test in {', '.join(missing)}: run the study first")
    return study.write_report(presets, seeds, episodes, seed, out_dir)
