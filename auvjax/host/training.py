"""The `train.py` run: jitted chunks of the pure trainer in a Python loop that logs, plots and checkpoints.

The loop is the one place outside the library's pure functions (STYLE.md "Trainer"): it calls
`jax.jit(jax.vmap(trainer.run_chunk))` over the run's members (`config.members`: each grid setting
with each seed; without a grid the members are the seeds), compiled ahead of time, so compile time
is reported apart; then on the host appends each finished episode to `episodes.csv` and each
chunk's mean losses to `losses.csv` (one `member` column, and its `seed`), prints every completed
block of 100 episodes' success count per member (the study's training metric), updates a progress
bar and saves checkpoints on the configured schedule, at the end and on Ctrl-C. Every checkpoint
is first validated (`auvjax.validation`: all members at once, mean action, on
`validation_episodes` held-out episodes) and its rows appended to
`validation.csv`; the PID's row on the same episodes is `validation_pid.json`, computed once per run.
A checkpoint stores the metric files' sizes, so `--resume` cuts them back to that point: a resumed
run writes exactly the files (validation.csv up to its wall_time_s column), and ends in exactly the
state, of the run that was never interrupted. The validation of a Ctrl-C (or stop) checkpoint is
provisional: its rows stay in validation.csv until a resume, which cuts them off and continues.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import fcntl
import functools
import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from auvjax import validation
from auvjax.config import (
    ConfigError,
    Member,
    PidConfig,
    TrainConfig,
    format_setting,
    members,
    program_key,
    resumable_fields,
    run_config_from_dict,
    to_dict,
)
from auvjax.host import checkpoints, plots, results, selection
from auvjax.host.cli import parse_config
from auvjax.host.selection import PID_VALIDATION_FILE, VALIDATION_FIELDS, VALIDATION_FILE
from auvjax.host.tensorboard import TensorBoardLog
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.replay_buffer import buffer_bytes
from auvjax.learning.trainer import IterationMetrics, MemberParams, Trainer, TrainerState, member_params
from auvjax.metrics import outcome_name

EPISODE_FIELDS = ("member", "seed", "episode", "return", "length", "success", "cause", "chunk", "env_steps")
LOSS_FIELDS = ("chunk", "member", "seed", "env_steps", "grad_steps", "episodes", "q_loss", "value_loss", "policy_loss",
               "mean_log_pi", "mean_q")
LOSS_NAMES = ("q_loss", "value_loss", "policy_loss", "mean_log_pi", "mean_q")
BLOCK = 100  # episodes per block of the study's training metric
LOCK_FILE = ".auvjax-run.lock"  # held (flock) by the train.py writing a run folder
TRAINING_FIGURES = ("reward_per_episode", "q_loss", "value_loss", "policy_loss", "successes_per_100", "validation")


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


class _MetricFile:
    """An append-only CSV whose size a checkpoint records, so a resume can cut it back."""

    def __init__(self, path: str, fields: Sequence[str]):
        self.path, self.fields = path, tuple(fields)

    def create(self) -> None:
        with results.atomic_write(self.path) as f:
            csv.DictWriter(f, fieldnames=self.fields, lineterminator="\n").writeheader()

    def append(self, rows: list[dict[str, Any]]) -> None:
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields, lineterminator="\n").writerows(rows)
            f.flush()
            os.fsync(f.fileno())

    def position(self) -> dict[str, int]:
        with open(self.path, "rb") as f:
            data = f.read()
        return {"bytes": len(data), "lines": data.count(b"\n")}

    def check(self, position: dict[str, int]) -> None:
        """Raise CheckpointError unless the file begins with the `position` a checkpoint recorded; changes nothing."""
        if not os.path.isfile(self.path) or os.path.getsize(self.path) < position["bytes"]:
            raise checkpoints.CheckpointError(f"{self.path} is missing or shorter than the checkpoint recorded "
                                              f"({position['bytes']} bytes): cannot resume consistently")
        with open(self.path, encoding="utf-8") as f:
            header = f.readline().rstrip("\n").split(",")
        if header != list(self.fields):
            raise checkpoints.CheckpointError(f"{self.path} has the columns {header}, this version writes "
                                              f"{list(self.fields)} (a run of an older auvjax): it cannot be resumed; "
                                              "its models still evaluate")
        with open(self.path, "rb") as f:
            lines = f.read(position["bytes"]).count(b"\n")
        if lines != position["lines"]:
            raise checkpoints.CheckpointError(f"{self.path} does not match the checkpoint's line count "
                                              f"({lines} lines where it recorded {position['lines']})")

    def truncate(self, position: dict[str, int]) -> None:
        """Cut the file back to `position`; `check` it first (a resume checks every file before it cuts any)."""
        with open(self.path, "r+b") as f:
            f.truncate(position["bytes"])

    def read(self) -> list[dict[str, str]]:
        with open(self.path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))


def chunk_rows(metrics: IterationMetrics, chunk: int, seeds: Sequence[int], counts: list[int],
               env_steps_before: np.ndarray, num_envs: int) -> tuple[list[dict], list[dict]]:
    """(episode rows, loss rows) of one chunk's host metrics (M, K, ...); advances `counts` per member.

    seeds: each member's seed (member s of the program is row "member" s).
    """
    episode_rows, loss_rows = [], []
    for s, seed in enumerate(seeds):
        iterations, envs = np.nonzero(metrics.is_done[s])  # row-major: in time order, then env order
        for k, e in zip(iterations, envs, strict=True):
            episode_rows.append({
                "member": s, "seed": seed, "episode": counts[s], "return": float(metrics.episode_return[s, k, e]),
                "length": int(metrics.episode_length[s, k, e]), "success": int(metrics.is_success[s, k, e]),
                "cause": outcome_name(bool(metrics.is_success[s, k, e]), bool(metrics.is_collision[s, k, e]),
                                      bool(metrics.is_diverged[s, k, e]), bool(metrics.is_timeout[s, k, e])),
                "chunk": chunk, "env_steps": int(env_steps_before[s]) + (int(k) + 1) * num_envs,
            })
            counts[s] += 1
        learned = np.asarray(metrics.did_learn[s], bool)
        losses = {name: float(np.mean(getattr(metrics.losses, name)[s][learned])) if learned.any() else ""
                  for name in LOSS_NAMES}
        loss_rows.append({"chunk": chunk, "member": s, "seed": seed, "episodes": counts[s],
                          "env_steps": int(env_steps_before[s]) + metrics.is_done.shape[1] * num_envs,
                          "grad_steps": "", **losses})
    return episode_rows, loss_rows


def successes_per_block(successes: Sequence[int]) -> list[int]:
    """Successes in each complete block of 100 episodes, in episode order."""
    complete = len(successes) // BLOCK * BLOCK
    return np.asarray(successes[:complete], int).reshape(-1, BLOCK).sum(axis=1).tolist()


@contextlib.contextmanager
def _stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """Turn the first Ctrl-C into a stop request honoured after the running chunk; a second one aborts."""
    requested: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return

    def handler(signum, frame):
        if requested:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt
        requested.append(True)
        tqdm.write("Ctrl-C: stopping after this chunk and saving a checkpoint (Ctrl-C again to abort)")

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(requested)
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclasses.dataclass(frozen=True)
class _Counters:
    """Host copies of the trainer's counters, each (num_seeds,)."""

    env_steps: np.ndarray
    grad_steps: np.ndarray
    episodes: np.ndarray


class TrainingDivergedError(RuntimeError):
    """A chunk gave non-finite losses or parameters; the run folder is as the last good chunk left it."""


def non_finite_report(metrics: IterationMetrics, params: Any, labels: Sequence[str]) -> str | None:
    """'<what> of <member label>' for the first member whose chunk losses (where it learned) or parameters are not
    finite.

    labels: each member's label (`Member.label`: "seed 3", "seed 3, sac.alpha=0.1").
    """
    for s, label in enumerate(labels):
        learned = np.asarray(metrics.did_learn[s], bool)
        bad = [name for name in LOSS_NAMES if not np.all(np.isfinite(getattr(metrics.losses, name)[s][learned]))]
        nets = [net for net in ("policy", "q", "value", "target_value", "target_q", "log_alpha")
                if not all(np.all(np.isfinite(np.asarray(leaf)[s])) for leaf in jax.tree.leaves(getattr(params, net)))]
        if nets:
            bad.append(f"{'/'.join(nets)} parameters")
        if bad:
            return f"{', '.join(bad)} of {label}"
    return None


@contextlib.contextmanager
def _run_lock(out_dir: str) -> Iterator[None]:
    """Hold the run folder's lock for the duration of a train.py; a second writer is a clear error.

    The kernel drops the lock when the process dies (kill -9 included), so it never blocks a resume.
    """
    with open(os.path.join(out_dir, LOCK_FILE), "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise results.RunDirError(f"another train.py is writing {out_dir!r}; wait for it or pick another "
                                      "--out-dir") from None
        yield


@dataclasses.dataclass
class _Run:
    """Host-side bookkeeping of a run between chunks (not part of the pure trainer)."""

    config: TrainConfig
    trainer: Trainer
    members: list[Member]
    episodes_file: _MetricFile
    losses_file: _MetricFile
    validation_file: _MetricFile
    validate: Callable[[Any, Any], validation.ValidationStats]  # (seed-batched SAC params, batch stats)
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
        stats = validation.stats_rows(self.validate(state.sac.params, state.sac.batch_stats))  # blocks
        seconds = time.perf_counter() - tic
        self.validation_s += seconds
        model = min(self.counts)
        rows = [{"model": model, "member": s, "seed": seed, **row, "env_steps": int(np.asarray(host.env_steps)[s]),
                 "grad_steps": int(np.asarray(host.grad_steps)[s]), "wall_time_s": round(wall_time, 3)}
                for s, (seed, row) in enumerate(zip(self.seeds, stats, strict=True))]
        self.validation_file.append(rows)
        if not is_resume_point:
            self.tensorboard.validation(rows, self.pid_row)
            if self.on_validation is not None and self.on_validation(rows):
                self.stop_after_validation = True
        self.log(f"validation of model {model} ({self.config.validation_episodes} episodes, {seconds:.1f} s): "
                 + "; ".join(f"{m.label} {selection.format_row(row)}"
                             for m, row in zip(self.members, rows, strict=True))
                 + f"; PID {selection.format_row(self.pid_row)}")
        return rows

    def save(self, state: TrainerState, milestones: Sequence[int] = (), is_resume_point: bool = False) -> str:
        """Validate, then checkpoint `state`; a resume point's validation rows are cut off by its resume."""
        host = jax.device_get(state)
        before = self.validation_file.position()
        self.validate_checkpoint(state, host, is_resume_point)
        meta = {
            "chunk": self.chunk, "seeds": self.seeds, "episodes": list(self.counts),
            "episodes_min": min(self.counts), "env_steps": np.asarray(host.env_steps).tolist(),
            "grad_steps": np.asarray(host.grad_steps).tolist(), "wall_time_s": self.wall_time(),
            "validation_s": self.validation_s, "milestones": list(milestones),
            "files": {"episodes.csv": self.episodes_file.position(), "losses.csv": self.losses_file.position(),
                      VALIDATION_FILE: before if is_resume_point else self.validation_file.position()},
        }
        path = checkpoints.save(self.config.out_dir, host, meta, self.config, prunable=(".buffer",))
        checkpoints.prune(self.config.out_dir, keep=int(meta["episodes_min"]))  # older models keep their networks
        self.saved_chunk = self.chunk
        return path


@dataclasses.dataclass(frozen=True, eq=False)  # hashed by identity: a key of the ahead-of-time caches
class _Compiled:
    """A trainer and its jitted, seed-vmapped init and chunk functions (lowered ahead of time by compile_run)."""

    trainer: Trainer
    init: jax.stages.Wrapped  # (M,) int32 seeds -> member-batched TrainerState
    run_chunk: jax.stages.Wrapped  # (TrainerState, MemberParams) -> (TrainerState, IterationMetrics), member-batched


@functools.lru_cache(maxsize=4)
def _compile_cached(config: TrainConfig) -> _Compiled:
    trainer = make_study_trainer(config)
    return _Compiled(trainer, jax.jit(jax.vmap(trainer.init)), jax.jit(jax.vmap(trainer.run_chunk)))


def compiled_trainer(config: TrainConfig) -> _Compiled:
    """The jitted trainer of a config, shared by runs that differ only in fields of role "run" or "resumable"."""
    # Compiling init and a chunk takes most of a short run on CPU; a process training the same
    # config again (a resume, the tests) reuses the compiled programs instead.
    return _compile_cached(program_key(config))


@dataclasses.dataclass(frozen=True)
class _Executables:
    """Ahead-of-time compiled programs of a run: member-vmapped init, chunk and validation."""

    init: Callable[[jax.Array], TrainerState]
    run_chunk: Callable[[TrainerState, MemberParams], tuple[TrainerState, IterationMetrics]]
    validate: Callable[[Any, Any], validation.ValidationStats]


@functools.lru_cache(maxsize=4)
def _compile_trainer(compiled: _Compiled, num_members: int) -> tuple[Callable, Callable]:
    seeds = jax.ShapeDtypeStruct((num_members,), jnp.int32)
    state = jax.eval_shape(compiled.init, seeds)
    # Abstract (shape, dtype) leaves stand in for the members' values only to lower the program.
    abstract_member = jax.tree.map(lambda leaf: jax.ShapeDtypeStruct((num_members, *leaf.shape), leaf.dtype),
                                   member_params(compiled.trainer.config))
    run_chunk = compiled.run_chunk.lower(state, abstract_member).compile()
    return compiled.init.lower(seeds).compile(), run_chunk


@functools.lru_cache(maxsize=4)
def _compile_validation(compiled: _Compiled, num_members: int, num_episodes: int, seed: int) -> Callable:
    trainer = compiled.trainer
    state = jax.eval_shape(compiled.init, jax.ShapeDtypeStruct((num_members,), jnp.int32))
    validate = validation.make_sac_validate(trainer.env_params, trainer.networks,
                                            validation.validation_keys(num_episodes, seed))
    return jax.jit(validate).lower(state.sac.params, state.sac.batch_stats).compile()


def compile_run(config: TrainConfig, compiled: _Compiled) -> tuple[_Executables, dict[str, float]]:
    """The run's programs compiled ahead of time and the seconds this call spent compiling each part.

    A process that already compiled them for the same config and member count reuses them (then ~0 s).
    """
    num_members = len(members(config))
    tic = time.perf_counter()
    init, run_chunk = _compile_trainer(compiled, num_members)
    trainer_s = time.perf_counter() - tic
    tic = time.perf_counter()
    validate = _compile_validation(compiled, num_members, config.validation_episodes, config.validation_seed)
    return _Executables(init, run_chunk, validate), {"trainer": trainer_s, "validation": time.perf_counter() - tic}


def stacked_member_params(run_members: Sequence[Member]) -> MemberParams:
    """The members' MemberParams stacked on a leading member axis (M, ...): the chunk's second input."""
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *(member_params(m.config) for m in run_members))


def _start(config: TrainConfig, compiled: _Compiled, executables: _Executables, log: Callable[[str], Any],
           started: float) -> tuple[_Run, Any]:
    """A fresh run folder and initial state, or the latest checkpoint's state and cut-back metric files."""
    out = config.out_dir
    trainer = compiled.trainer
    run = _Run(config=config, trainer=trainer, members=members(config),
               episodes_file=_MetricFile(os.path.join(out, "episodes.csv"), EPISODE_FIELDS),
               losses_file=_MetricFile(os.path.join(out, "losses.csv"), LOSS_FIELDS),
               validation_file=_MetricFile(os.path.join(out, VALIDATION_FILE), VALIDATION_FIELDS),
               validate=executables.validate, log=log, started=started)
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
        metric_files = ((run.episodes_file, "episodes.csv"), (run.losses_file, "losses.csv"),
                        (run.validation_file, VALIDATION_FILE))
        for metric_file, name in metric_files:  # every file checked before any is cut back
            metric_file.check(meta["files"][name])
        for metric_file, name in metric_files:
            metric_file.truncate(meta["files"][name])
        run.chunk, run.counts, run.wall_time_before = meta["chunk"], list(meta["episodes"]), meta["wall_time_s"]
        run.validation_s = meta["validation_s"]
        run.pid_row = _pid_row(config, trainer, log)
        run.saved_chunk = run.chunk
        run.successes = [[] for _ in seeds]
        for row in run.episodes_file.read():
            run.successes[int(row["member"])].append(int(row["success"]))
        if config.tensorboard:  # drop what was logged after the checkpoint, as the CSVs were cut back
            run.tensorboard = TensorBoardLog(out, run.members, purge_steps=[n + 1 for n in meta["env_steps"]])
        log(f"resumed {out} from model {meta['episodes_min']} (chunk {run.chunk}, episodes per seed {run.counts})")
        return run, state
    if os.path.exists(run.episodes_file.path):  # a run that stopped before its first checkpoint: nothing to keep
        log(f"{out} has no checkpoint yet (a run stopped before its first one): starting it from scratch")
    results.write_json_atomic(os.path.join(out, "config.json"), to_dict(config))
    results.write_json_atomic(os.path.join(out, "versions.json"), results.package_versions())
    run.episodes_file.create()
    run.losses_file.create()
    run.validation_file.create()
    if config.tensorboard:
        run.tensorboard = TensorBoardLog(out, run.members)
        run.tensorboard.config(to_dict(config))
    run.pid_row = _pid_row(config, trainer, log)
    run.counts, run.successes = [0] * len(seeds), [[] for _ in seeds]
    return run, executables.init(seed_array)


def _pid_row(config: TrainConfig, trainer: Trainer, log: Callable[[str], Any]) -> dict[str, float]:
    """The PID's validation row of the run: read from validation_pid.json, or computed once and written there.

    The file names the PID it was measured with (`pid`, PidConfig's fields); one of another PID
    (a run folder from before the trajectory guidance, whose file names none) is measured again.
    """
    path = os.path.join(config.out_dir, PID_VALIDATION_FILE)
    pid_config = to_dict(PidConfig())
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            stored = json.load(f)
        if stored.get("pid") == pid_config:
            return stored["row"]
        log(f"{PID_VALIDATION_FILE} holds another PID ({stored.get('pid', 'the setpoint PID of older runs')}): "
            "measuring today's")
    tic = time.perf_counter()
    keys = validation.validation_keys(config.validation_episodes, config.validation_seed)
    row = validation.pid_stats_row(trainer.env_params, keys)
    seconds = time.perf_counter() - tic
    results.write_json_atomic(path, {"controller": "PID (PidConfig defaults)", "pid": pid_config,
                                     "episodes": config.validation_episodes,
                                     "validation_seed": config.validation_seed, "seconds": seconds, "row": row})
    log(f"validation of the PID ({config.validation_episodes} episodes, {seconds:.1f} s incl. compile): "
        f"{selection.format_row(row)}")
    return row


def _demonstration_span(config: TrainConfig, num_episodes: int) -> tuple[float, float, str] | None:
    """The episodes the PID drove (the run config's demonstrations), as a span for the episode-axis figures."""
    if config.demonstrations == "pid_only":
        return (0.0, float(max(num_episodes, 1)), "the PID drove every episode")
    if config.demonstrations == "bootstrap":
        return (0.0, float(config.demonstration_episodes), "the PID drove (bootstrap)")
    return None


def write_figures(out_dir: str) -> list[str]:
    """The study's training figures from a run's episodes.csv and losses.csv, and the validation figure, as PNGs."""
    episodes = _MetricFile(os.path.join(out_dir, "episodes.csv"), EPISODE_FIELDS).read()
    losses = _MetricFile(os.path.join(out_dir, "losses.csv"), LOSS_FIELDS).read()
    with open(os.path.join(out_dir, "config.json"), encoding="utf-8") as f:
        config = run_config_from_dict(json.load(f), where="config.json")
    labels = [m.label for m in members(config)]
    folder = os.path.join(out_dir, "figures")
    path = lambda name: os.path.join(folder, f"{name}.png")
    by_member = lambda rows, m: [row for row in rows if int(row["member"]) == m]
    returns = {label: np.array([float(r["return"]) for r in by_member(episodes, m)]) for m, label in enumerate(labels)}
    blocks = {label: np.array(successes_per_block([int(r["success"]) for r in by_member(episodes, m)]))
              for m, label in enumerate(labels)}
    shade = _demonstration_span(config, max((len(v) for v in returns.values()), default=0))
    files = [plots.plot_training_curve({k: (np.arange(1, len(v) + 1), v) for k, v in returns.items()},
                                       path("reward_per_episode"), "episode", "total reward",
                                       "Total reward per episode", smooth=BLOCK, shade=shade)]
    for name, label in (("q_loss", "Q loss J_Q"), ("value_loss", "V loss J_V"), ("policy_loss", "policy loss J_pi")):
        curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for m, label in enumerate(labels):
            rows = [r for r in by_member(losses, m) if r[name] != ""]
            curves[label] = (np.array([int(r["env_steps"]) for r in rows]), np.array([float(r[name]) for r in rows]))
        files.append(plots.plot_training_curve(curves, path(name), "environment steps", label,
                                               f"{label} (mean per chunk)"))
    files.append(plots.plot_training_curve({k: (BLOCK * np.arange(1, len(v) + 1), v) for k, v in blocks.items()},
                                           path("successes_per_100"), "episodes", f"successes per {BLOCK} episodes",
                                           f"Successes per {BLOCK} episodes", marker="o", shade=shade))
    rows = selection.read_rows(os.path.join(out_dir, VALIDATION_FILE))
    with open(os.path.join(out_dir, PID_VALIDATION_FILE), encoding="utf-8") as f:
        pid = json.load(f)["row"]
    validation_curves: dict[str, dict[str, np.ndarray]] = {}
    for m, label in enumerate(labels):
        mine = sorted((row for row in rows if row["member"] == m), key=lambda row: row["model"])
        validation_curves[label] = {name: np.array([row[name] for row in mine])
                                    for name in ("model", "success", "mean_sum_u")}
    files.append(plots.plot_validation(validation_curves, pid, path("validation")))
    return files


def _counters(state: TrainerState) -> _Counters:
    return _Counters(*jax.device_get((state.env_steps, state.grad_steps, state.episodes)))


def _record_chunk(run: _Run, metrics: IterationMetrics, before: _Counters, host: _Counters, seconds: float) -> None:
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


def _log_blocks(run: _Run, printed_blocks: int, log: Callable[[str], Any]) -> int:
    """Log each newly completed block of 100 episodes (successes per member); returns the blocks printed."""
    while min(len(s) for s in run.successes) >= (printed_blocks + 1) * BLOCK:
        block = [int(sum(s[printed_blocks * BLOCK:(printed_blocks + 1) * BLOCK])) for s in run.successes]
        log(f"episodes {printed_blocks * BLOCK + 1}-{(printed_blocks + 1) * BLOCK}: successes per "
            f"{_member_word(run.config)} {block}")
        printed_blocks += 1
    return printed_blocks


def _member_word(config: TrainConfig) -> str:
    """How logs name a member: "seed" without a grid (members are the seeds), else "member"."""
    return "member" if config.grid else "seed"


def _show_progress(bar: tqdm, run: _Run, before: _Counters, host: _Counters, seconds: float) -> None:
    recent = [np.mean(s[-BLOCK:]) for s in run.successes if s]
    env_steps = int(np.sum(host.env_steps - before.env_steps))
    updates = int(np.sum(host.grad_steps - before.grad_steps))
    bar.update(min(min(run.counts), run.config.total_episodes) - bar.n)
    bar.set_postfix(success=f"{100 * np.mean(recent):.0f}%" if recent else "n/a",
                    env_steps_s=f"{env_steps / seconds:.0f}", updates_s=f"{updates / seconds:.0f}")


def _summary(run: _Run, state: TrainerState, compile_s: dict[str, float], finished: bool,
             stopped_by_time_limit: bool) -> dict[str, Any]:
    """summary.json of a run after this command: counts, times, the best model of each member, figures."""
    config = run.config
    figures = write_figures(config.out_dir)
    host = jax.device_get(state)
    rows = selection.read_rows(run.validation_file.path)
    best = [selection.best_model([row for row in rows if row["member"] == m.index]) for m in run.members]
    wall_time = run.wall_time()
    return {
        "seeds": run.seeds,
        "members": [{"member": m.index, "seed": m.seed, "setting": m.setting, "label": m.label} for m in run.members],
        "successes_per_100": [successes_per_block(s) for s in run.successes],
        "episodes": list(run.counts),
        "env_steps": np.asarray(host.env_steps).tolist(),
        "grad_steps": np.asarray(host.grad_steps).tolist(),
        "chunks": run.chunk,
        "wall_time_s": wall_time,
        "compile_s": compile_s["trainer"],
        "validation_compile_s": compile_s["validation"],
        "validation_s": run.validation_s,
        "validation_share": run.validation_s / wall_time,
        "validation": {
            "episodes": config.validation_episodes, "validation_seed": config.validation_seed,
            "rule": selection.BEST_MODEL_RULE, "pid": run.pid_row,
            "best": [{"member": m.index, "seed": m.seed, "setting": m.setting, "model": row["model"], "row": row}
                     for m, row in zip(run.members, best, strict=True)],
        },
        "finished": finished,
        "stopped_by_time_limit": stopped_by_time_limit,
        "stopped_by_callback": run.stop_after_validation,
        "models": checkpoints.list_models(config.out_dir),
        "figures": [os.path.relpath(path, config.out_dir) for path in figures],
    }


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
    executables, compile_s = compile_run(config, compiled)
    log(f"compiled init and chunk in {compile_s['trainer']:.1f} s, the validation in {compile_s['validation']:.1f} s")
    num_members = len(members(config))
    obs_dim = compiled.trainer.env_params.obs_dim
    per_member = buffer_bytes(config.sac.buffer_size, obs_dim)
    log(f"replay buffer: {per_member * num_members / 2**20:.1f} MiB ({num_members} {_member_word(config)}(s) x "
        f"{per_member / 2**20:.1f} MiB: {config.sac.buffer_size} transitions, obs_dim {obs_dim})")
    results.claim_run_dir(config.out_dir, "training")  # before anything is read or written: not a file or another kind
    with _run_lock(config.out_dir):
        run, state = _start(config, compiled, executables, log, started)
        run.on_validation = on_validation
        try:
            state, interrupted, stopped_by_time_limit = _train_chunks(run, state, executables, stop_after_chunks,
                                                                      progress)
            if run.saved_chunk != run.chunk:
                run.save(state, is_resume_point=interrupted)
        finally:
            run.tensorboard.close()
        summary = _summary(run, state, compile_s, finished=not interrupted, stopped_by_time_limit=stopped_by_time_limit)
        results.write_json_atomic(os.path.join(config.out_dir, "summary.json"), summary)
    return {**summary, "state": state}


def _train_chunks(run: _Run, state: TrainerState, executables: _Executables, stop_after_chunks: int | None,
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
        log(f"successes per {BLOCK} episodes so far, per {_member_word(config)}: "
            f"{[successes_per_block(s) for s in run.successes]}")
    chunks_this_call, interrupted, stopped_by_time_limit = 0, False, False
    bar = tqdm(total=config.total_episodes, initial=min(min(run.counts), config.total_episodes), unit="episode",
               desc="train", disable=not progress, dynamic_ncols=True)
    with bar, _stop_on_interrupt() as stop_requested:
        while min(run.counts) < config.total_episodes:
            before = _counters(state)
            tic = time.perf_counter()
            state, metrics = executables.run_chunk(state, member_values)
            metrics = jax.device_get(metrics)
            seconds = time.perf_counter() - tic
            _check_finite(run, metrics, state)
            host = _counters(state)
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
            if stop_requested() or out_of_time or run.stop_after_validation or (
                    stop_after_chunks is not None and chunks_this_call >= stop_after_chunks):
                interrupted = min(run.counts) < config.total_episodes
                stopped_by_time_limit = out_of_time and not stop_requested()
                if stopped_by_time_limit and interrupted:
                    log(f"time limit of {config.max_minutes:g} min reached; continue with --resume")
                break
    return state, interrupted, stopped_by_time_limit


def _check_finite(run: _Run, metrics: IterationMetrics, state: TrainerState) -> None:
    """Raise TrainingDivergedError naming the chunk, the episodes and the last good checkpoint."""
    report = non_finite_report(metrics, jax.device_get(state.sac.params), [m.label for m in run.members])
    if report is None:
        return
    last = checkpoints.latest(run.config.out_dir)
    kept = (f"the last checkpoint, model {last}, is intact (evaluate.py --model {run.config.out_dir}:{last})"
            if last is not None else "no checkpoint was written yet, so a plain rerun may reuse the folder")
    raise TrainingDivergedError(
        f"training stopped: non-finite {report} in chunk {run.chunk + 1} (episodes per "
        f"{_member_word(run.config)} before it {run.counts}); nothing of that chunk was written and {kept}; "
        "lower the learning rate or change the run's settings in a new --out-dir")
