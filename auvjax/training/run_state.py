"""The host-side record of a run between chunks (`Run`): its files, counts and validation, how it starts or resumes.

A checkpoint is always validated first (all members at once, mean action, on the run's held-out
episodes) and its rows appended to validation.csv; the PID's row on the same episodes is
validation_pid.json, measured once per run and again only for another PID.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.config import (
    ConfigError,
    Member,
    TrainConfig,
    to_dict,
    vehicle_pid_config,
)
from auvjax.evaluation import selection
from auvjax.evaluation.selection import (
    ENSEMBLE_MEMBER,
    ENSEMBLE_VALIDATION_FILE,
    PID_VALIDATION_FILE,
    VALIDATION_FIELDS,
    VALIDATION_FIELDS_BEFORE_COUNTS,
    VALIDATION_FILE,
    with_failure_columns,
)
from auvjax.files import checkpoints, provenance, results
from auvjax.learning.trainer import Trainer, TrainerState
from auvjax.policies.baseline import baseline_label
from auvjax.sac.update import acting_params
from auvjax.training import validation
from auvjax.training.compile_cache import CompiledTrainer, Executables
from auvjax.training.run_files import EPISODE_FIELDS, LOSS_FIELDS, MetricFile
from auvjax.training.stopping import StopRule
from auvjax.training.tensorboard import TensorBoardLog


@dataclasses.dataclass(frozen=True)
class Counters:
    """Host copies of the trainer's counters, each (num_seeds,)."""

    env_steps: np.ndarray
    grad_steps: np.ndarray
    episodes: np.ndarray


@dataclasses.dataclass
class Run:
    """Host-side bookkeeping of a run between chunks (not part of the pure trainer)."""

    config: TrainConfig
    config_dict: dict[str, Any]  # `to_dict(config)`, made once: config.json, TensorBoard and every checkpoint's copy
    trainer: Trainer
    members: list[Member]
    episodes_file: MetricFile
    losses_file: MetricFile
    validation_file: MetricFile
    validate: Callable[[Any, Any], validation.ValidationStats]  # (seed-batched SAC params, batch stats)
    # train.stop_on ensemble: the members as one controller, and its rows' file (validation_ensemble.csv)
    validate_ensemble: Callable[[Any, Any], validation.ValidationStats] | None
    ensemble_file: MetricFile | None
    log: Callable[[str], Any]
    started: float  # perf_counter at the start of this command [s]
    chunk: int = 0
    counts: list[int] = dataclasses.field(default_factory=list)
    successes: list[list[int]] = dataclasses.field(default_factory=list)
    wall_time_before: float = 0.0  # wall time of the run before this command (resumes) [s]
    validation_s: float = 0.0  # wall time spent validating checkpoints, all commands of the run [s]
    pid_row: dict[str, float] = dataclasses.field(default_factory=dict)
    saved_chunk: int = -1
    tensorboard: TensorBoardLog = dataclasses.field(default_factory=lambda: TensorBoardLog(None, []))
    # Called with each kept validation's rows (one per seed); True stops the run there (a sweep's pruner).
    on_validation: Callable[[list[dict[str, Any]]], bool] | None = None
    stop_after_validation: bool = False
    stop_rule: StopRule | None = None  # stop when done (config.stop_energy_ratio), over this command's validations
    done: bool = False  # every member done: by this command's stop rule, or the resumed checkpoint's

    @property
    def seeds(self) -> list[int]:
        """Each member's seed (repeated across the grid's settings)."""
        return [member.seed for member in self.members]

    def wall_time(self) -> float:
        return self.wall_time_before + time.perf_counter() - self.started

    def validate_checkpoint(self, state: TrainerState, host: TrainerState,
                            is_resume_point: bool = False) -> list[dict[str, Any]]:
        """Validate the state about to be saved as model min(counts) for every seed; append and log its rows.

        A resume point's rows are provisional (its resume cuts them off): they are not sent to TensorBoard.
        """
        wall_time = self.wall_time()
        tic = time.perf_counter()
        params = acting_params(state.sac)
        stats = validation.stats_rows(self.validate(params, state.sac.batch_stats))  # blocks
        model = min(self.counts)
        counts = lambda s: {"env_steps": int(np.asarray(host.env_steps)[s]),
                            "grad_steps": int(np.asarray(host.grad_steps)[s]), "wall_time_s": round(wall_time, 3)}
        rows = [{"model": model, "member": s, "seed": seed, **row, **counts(s)}
                for s, (seed, row) in enumerate(zip(self.seeds, stats, strict=True))]
        ensemble = None
        if self.validate_ensemble is not None and self.ensemble_file is not None:
            (row,) = validation.stats_rows(self.validate_ensemble(params, state.sac.batch_stats))
            ensemble = {"model": model, "member": ENSEMBLE_MEMBER, "seed": ENSEMBLE_MEMBER, **row, **counts(0)}
            self.ensemble_file.append([ensemble])
        seconds = time.perf_counter() - tic
        self.validation_s += seconds
        self.validation_file.append(rows)
        if not is_resume_point:
            self.tensorboard.validation(rows if ensemble is None else [*rows, ensemble], self.pid_row)
            if self.on_validation is not None and self.on_validation(rows):
                self.stop_after_validation = True
            judged = rows if ensemble is None else [ensemble]
            if self.stop_rule is not None and self.stop_rule.update(judged, self.log):
                self.done = True
        self.log(f"validation of model {model} ({self.config.validation_episodes} episodes, {seconds:.1f} s): "
                 + "; ".join(f"{m.label} {selection.format_row(row)}"
                             for m, row in zip(self.members, rows, strict=True))
                 + ("" if ensemble is None else f"; the ensemble {selection.format_row(ensemble)}")
                 + f"; PID {selection.format_row(self.pid_row)}")
        return rows

    def save(self, state: TrainerState, milestones: Sequence[int] = (), is_resume_point: bool = False) -> str:
        """Validate, then checkpoint `state`; a resume point's validation rows are cut off by its resume."""
        host = jax.device_get(state)
        before = self.validation_file.position()
        ensemble_before = None if self.ensemble_file is None else self.ensemble_file.position()
        self.validate_checkpoint(state, host, is_resume_point)
        meta = {
            "chunk": self.chunk, "seeds": self.seeds, "episodes": list(self.counts),
            "episodes_min": min(self.counts), "env_steps": np.asarray(host.env_steps).tolist(),
            "grad_steps": np.asarray(host.grad_steps).tolist(), "wall_time_s": self.wall_time(),
            "validation_s": self.validation_s, "milestones": list(milestones),
            "done": {"total_episodes": self.config.total_episodes} if self.done else None,
            "files": {"episodes.csv": self.episodes_file.position(), "losses.csv": self.losses_file.position(),
                      VALIDATION_FILE: before if is_resume_point else self.validation_file.position(),
                      **({} if self.ensemble_file is None else {ENSEMBLE_VALIDATION_FILE: (
                          ensemble_before if is_resume_point else self.ensemble_file.position())})},
        }
        path = checkpoints.save(self.config.out_dir, host, meta, self.config_dict, prunable=(".buffer",))
        checkpoints.prune(self.config.out_dir, keep=int(meta["episodes_min"]))  # older models keep their networks
        self.saved_chunk = self.chunk
        return path


def start_run(config: TrainConfig, run_members: list[Member], compiled: CompiledTrainer, executables: Executables,
              log: Callable[[str], Any], started: float) -> tuple[Run, Any]:
    """A fresh run folder and initial state, or the latest checkpoint's state and cut-back metric files, for the
    program's members (`config.members(config)`, computed once by the loop)."""
    out = config.out_dir
    trainer = compiled.trainer
    run = Run(config=config, config_dict=to_dict(config), trainer=trainer, members=run_members,
               episodes_file=MetricFile(os.path.join(out, "episodes.csv"), EPISODE_FIELDS),
               losses_file=MetricFile(os.path.join(out, "losses.csv"), LOSS_FIELDS),
               validation_file=MetricFile(os.path.join(out, VALIDATION_FILE), VALIDATION_FIELDS),
               validate=executables.validate, validate_ensemble=executables.validate_ensemble,
               ensemble_file=None if executables.validate_ensemble is None else
               MetricFile(os.path.join(out, ENSEMBLE_VALIDATION_FILE), VALIDATION_FIELDS),
               log=log, started=started)
    seeds = run.seeds
    seed_array = jnp.asarray(seeds, jnp.int32)
    has_models = bool(checkpoints.list_models(out))
    if config.resume and has_models:
        template = jax.eval_shape(jax.vmap(trainer.init), seed_array)
        state, meta = checkpoints.restore(out, None, template)
        if meta["seeds"] != seeds:
            raise ConfigError(f"--resume: the checkpoint trained seeds {meta['seeds']}, the config names {seeds}")
        if VALIDATION_FILE not in meta["files"]:
            raise checkpoints.CheckpointError(f"--resume: the checkpoint of {out!r} predates validation.csv "
                                              f"and cannot be resumed exactly")
        if run.validation_file.header() == list(VALIDATION_FIELDS_BEFORE_COUNTS):
            # A run of before the failure counts keeps its file's columns (the counts are in the log), so the
            # size its checkpoints recorded still holds.
            run.validation_file = MetricFile(run.validation_file.path, VALIDATION_FIELDS_BEFORE_COUNTS,
                                             drop_extra=True)
            log(f"{VALIDATION_FILE} of {out} predates the failure counts: its new rows keep its columns")
        metric_files = [(run.episodes_file, "episodes.csv"), (run.losses_file, "losses.csv"),
                        (run.validation_file, VALIDATION_FILE)]
        if run.ensemble_file is not None and ENSEMBLE_VALIDATION_FILE in meta["files"]:
            metric_files.append((run.ensemble_file, ENSEMBLE_VALIDATION_FILE))
        elif run.ensemble_file is not None:  # a run that stopped on its members until this command
            run.ensemble_file.create()
        for metric_file, name in metric_files:  # every file checked before any is cut back
            metric_file.check(meta["files"][name])
        for metric_file, name in metric_files:
            metric_file.truncate(meta["files"][name])
        run.chunk, run.counts, run.wall_time_before = meta["chunk"], list(meta["episodes"]), meta["wall_time_s"]
        run.validation_s = meta["validation_s"]
        run.pid_row = measure_pid_row(run)
        done = meta.get("done")  # the run ended when done: only a larger --total-episodes trains on
        if done is not None and config.total_episodes <= done["total_episodes"]:
            run.done = True
            log(f"{out} ended when done at model {meta['episodes_min']} (stop_energy_ratio); nothing to train: "
                f"pass a --total-episodes above {done['total_episodes']} to train on")
        elif min(run.counts) >= config.total_episodes:  # asked for no more than it has: exit 0, saying so
            at = min(run.counts)
            log(f"the run is at {at} episodes, {'past' if at > config.total_episodes else 'at'} --total-episodes "
                f"{config.total_episodes}; nothing to train: pass a --total-episodes above {at} to train on")
        run.saved_chunk = run.chunk
        run.successes = [[] for _ in seeds]
        for row in run.episodes_file.read():
            run.successes[int(row["member"])].append(int(row["success"]))
        if config.tensorboard:  # drop what was logged after the checkpoint, as the CSVs were cut back
            run.tensorboard = TensorBoardLog(out, run.members, purge_steps=[n + 1 for n in meta["env_steps"]],
                                             ensemble=run.ensemble_file is not None)
        log(f"resumed {out} from model {meta['episodes_min']} (chunk {run.chunk}, episodes per seed {run.counts})")
        return run, state
    if os.path.exists(run.episodes_file.path):  # a run that stopped before its first checkpoint: nothing to keep
        log(f"{out} has no checkpoint yet (a run stopped before its first one): starting it from scratch")
    results.write_json_atomic(os.path.join(out, "config.json"), run.config_dict)
    results.write_json_atomic(os.path.join(out, "versions.json"), provenance.package_versions())
    run.episodes_file.create()
    run.losses_file.create()
    run.validation_file.create()
    if run.ensemble_file is not None:
        run.ensemble_file.create()
    if config.tensorboard:
        run.tensorboard = TensorBoardLog(out, run.members, ensemble=run.ensemble_file is not None)
        run.tensorboard.config(run.config_dict)
    run.pid_row = measure_pid_row(run)
    run.counts, run.successes = [0] * len(seeds), [[] for _ in seeds]
    return run, executables.init(seed_array)


def measure_pid_row(run: Run) -> dict[str, float]:
    """The PID's validation row of the run: read from validation_pid.json, or computed once and written there.

    The file names the PID it was measured with (`pid`, PidConfig's fields); one of another PID
    (a run folder from before the trajectory guidance, whose file names none) is measured again.
    """
    config, trainer, log = run.config, run.trainer, run.log
    path = os.path.join(config.out_dir, PID_VALIDATION_FILE)
    pid_config = to_dict(vehicle_pid_config(trainer.env_params.vehicle))
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            stored = json.load(f)
        if stored.get("pid") == pid_config:  # a file of before the failure counts gets them from its rates
            return with_failure_columns(stored["row"], stored.get("episodes", config.validation_episodes))
        log(f"{PID_VALIDATION_FILE} holds another PID ({stored.get('pid', 'the setpoint PID of older runs')}): "
            "measuring today's")
    tic = time.perf_counter()
    keys = validation.validation_keys(config.validation_episodes, config.validation_seed)
    row = validation.baseline_stats_row(trainer.env_params, keys)
    seconds = time.perf_counter() - tic
    baseline = baseline_label(trainer.env_params.vehicle)
    results.write_json_atomic(path, {"controller": f"{baseline} (the vehicle's defaults)", "pid": pid_config,
                                     "episodes": config.validation_episodes,
                                     "validation_seed": config.validation_seed, "seconds": seconds, "row": row})
    log(f"validation of the {baseline} ({config.validation_episodes} episodes, {seconds:.1f} s incl. compile): "
        f"{selection.format_row(row)}")
    return row


def counters(state: TrainerState) -> Counters:
    return Counters(*jax.device_get((state.env_steps, state.grad_steps, state.episodes)))
