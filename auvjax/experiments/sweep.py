"""Hyperparameter sweeps on Optuna (`sweep.py`): each trial one `train.py` run of K seeds in one program.

Search space (`--space SPACE.yaml`): one entry per TrainConfig field, nested names dotted as in
the YAML presets, each `{type: float, low, high, log}`, `{type: int, low, high, log}` or
`{type: categorical, choices: [...]}`. A trial is the base config (`--config`, default
TrainConfig()) with the sampled values, trained in `OUT_DIR/trials/trial_<number>`.

Objective (maximised): the mean over seeds of each seed's best validated model's score,
success [%] - 0.1 x (its mean sum ||u|| / the PID's on the same episodes), the model chosen by
train.py's own rule (highest validation success, then lower sum ||u||). The energy term is
below 0.5 points for any controller within 5x the PID's energy, less than one validation episode
in 200, so it only breaks ties of success: success first, then energy. Every validation reports
the same score of that checkpoint (mean over seeds) to Optuna, so its pruner (median by
default) stops poor trials early; a pruned trial keeps its run folder.

Storage: `sqlite:///OUT_DIR/optuna.db` by default; `--storage postgresql://...` lets any number
of machines run `sweep.py` against one study at once, each pulling the next trial (Optuna's
documented way to distribute). `--trials N` is the number of finished trials the study should
reach (complete, pruned or failed); each worker stops when it sees them, so with W workers the
study can end with up to W - 1 more. Failures: a trial whose training diverges (non-finite losses
or parameters) is recorded FAIL with the reason (user attr `fail_reason`) and not retried. A
worker killed mid-trial leaves it RUNNING until its heartbeat is stale (`job_storage.HEARTBEAT_S`,
then `GRACE_S`); the next worker marks it FAIL and re-runs it once, resuming its run folder. Ctrl-C
stops the trial at its next chunk (a checkpoint; during the compile, at once), marks it FAIL with
`interrupted`, and the next `sweep.py` on the study re-runs it first, resuming that folder.
Neither an interrupted trial nor a retried one counts towards N: each training counts once, in
the folder of the trial that started it (a retry or a requeue carries its `run_dir`). Several
workers may share the default SQLite file on one machine as well (a worker that loses the race to
create its tables retries). The storage, its heartbeat and that race are `auvjax.experiments.storage`'s,
which study.py's experiments share (`auvjax.experiments.jobs`).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from auvjax.config import ConfigError, TrainConfig, from_dict, read_yaml, to_dict, with_vehicle_defaults
from auvjax.experiments.storage import open_storage, quiet_experimental, retry_race
from auvjax.experiments.sweep_report import write_report
from auvjax.files import checkpoints

ENERGY_WEIGHT = 0.1  # points of success per PID's sum ||u|| (module docstring)
TYPES = ("float", "int", "categorical")


def read_sweep_yaml(path: str, flag: str) -> dict[str, Any]:
    """The mapping of the YAML file given as `flag`; a file that is not valid YAML is a ConfigError saying where."""
    try:
        return read_yaml(path)
    except ConfigError as error:
        raise ConfigError(f"{flag} {error}") from None


def load_space(path: str) -> dict[str, dict[str, Any]]:
    """The search space of a YAML file, checked entry by entry (ConfigError naming the entry)."""
    space = read_sweep_yaml(path, "--space")
    if not space:
        raise ConfigError(f"{path}: the search space is empty")
    for name, spec in space.items():
        where = f"{path}: {name}"
        if not isinstance(spec, Mapping) or spec.get("type") not in TYPES:
            raise ConfigError(f"{where}: give a mapping with type one of {', '.join(TYPES)}, got {spec!r}")
        keys = {"float": {"type", "low", "high", "log"}, "int": {"type", "low", "high", "log"},
                "categorical": {"type", "choices"}}[spec["type"]]
        unknown = sorted(set(spec) - keys)
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(sorted(keys))}")
        if spec["type"] == "categorical":
            if not isinstance(spec.get("choices"), list) or not spec["choices"]:
                raise ConfigError(f"{where}: categorical needs a non-empty list of choices")
        elif not (isinstance(spec.get("low"), (int, float)) and isinstance(spec.get("high"), (int, float))
                  and spec["low"] < spec["high"]) or (spec.get("log") and spec["low"] <= 0):
            raise ConfigError(f"{where}: needs numbers low < high (and low > 0 with log: true), got {spec!r}")
        trial_config({}, {name: spec["low"] if "low" in spec else spec["choices"][0]})  # the name is a field
    return space


def trial_config(base: Mapping[str, Any], values: Mapping[str, Any]) -> TrainConfig:
    """TrainConfig of `base` (a nested dict, possibly empty) with each dotted name of `values` set."""
    data: dict[str, Any] = json.loads(json.dumps(dict(base)))  # a deep copy
    for name, value in values.items():
        *parents, leaf = name.split(".")
        node = data
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"search space: {name!r} names no nested config field")
        node[leaf] = value
    config = from_dict(TrainConfig, with_vehicle_defaults(TrainConfig, data), where="search space / base config")
    if config.grid:
        raise ConfigError(f"a sweep trial trains one setting over its seeds; the base config's grid "
                          f"{list(config.grid)} would mix settings in its objective: put those fields in the space")
    return config


def suggest(trial: Any, space: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The trial's values for every entry of the space (Optuna's suggest_* by type)."""
    values = {}
    for name, spec in space.items():
        if spec["type"] == "float":
            values[name] = trial.suggest_float(name, spec["low"], spec["high"], log=bool(spec.get("log")))
        elif spec["type"] == "int":
            values[name] = trial.suggest_int(name, int(spec["low"]), int(spec["high"]), log=bool(spec.get("log")))
        else:
            values[name] = trial.suggest_categorical(name, spec["choices"])
    return values


def score(rows: Sequence[Mapping[str, Any]], pid_sum_u: float) -> float:
    """Mean over the rows (one per seed) of success - ENERGY_WEIGHT x mean_sum_u / the PID's."""
    return sum(float(r["success"]) - ENERGY_WEIGHT * float(r["mean_sum_u"]) / pid_sum_u for r in rows) / len(rows)


def storage_url(out_dir: str, storage: str | None) -> str:
    return storage if storage else f"sqlite:///{os.path.abspath(os.path.join(out_dir, 'optuna.db'))}"


def make_study(out_dir: str, storage: str | None, study_name: str, pruner: str):
    """Create or load the study on its storage (`job_storage`: the heartbeat, one retry of a killed
    worker's trial); workers started at once on a fresh database race to create it, the loser retries."""
    import optuna

    pruners = {"median": lambda: optuna.pruners.MedianPruner(n_startup_trials=2), "none": optuna.pruners.NopPruner}
    if pruner not in pruners:
        raise ConfigError(f"unknown pruner {pruner!r}; choose one of {', '.join(pruners)}")
    rdb = open_storage(storage_url(out_dir, storage), max_retry=1)
    return retry_race(lambda: optuna.create_study(study_name=study_name, storage=rdb, direction="maximize",
                                                  load_if_exists=True, pruner=pruners[pruner]()))


def finished_count(study) -> int:
    """Trials that count towards --trials: complete, pruned, or failed for a reason other than an
    interruption (Ctrl-C) or a stale heartbeat that was retried (a killed worker): each training once."""
    from optuna.storages import RetryHeartbeatStaleTrialCallback
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    with quiet_experimental():
        retried = {n for t in trials for n in RetryHeartbeatStaleTrialCallback.retry_history(t)}
    done = (TrialState.COMPLETE, TrialState.PRUNED)
    return sum(t.state in done or (t.state == TrialState.FAIL and not t.user_attrs.get("interrupted")
                                   and t.number not in retried) for t in trials)


def requeue_interrupted(study) -> list[int]:
    """Enqueue once each trial a Ctrl-C interrupted, to resume its run folder; the numbers requeued."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    resumed = {t.user_attrs.get("resume_of") for t in trials}
    todo = [t for t in trials if t.state == TrialState.FAIL and t.user_attrs.get("interrupted")
            and t.number not in resumed]
    for t in todo:  # the folder it trained in (a retried or resumed trial's is an earlier trial's)
        folder = {"run_dir": t.user_attrs["run_dir"]} if "run_dir" in t.user_attrs else {}
        study.enqueue_trial(t.params, user_attrs={"resume_of": t.number, **folder})
    return [t.number for t in todo]


def trial_folder(out_dir: str, trial) -> tuple[str, bool]:
    """(run folder, whether the trial restarts an earlier one's training) of a frozen trial.

    A retry (stale heartbeat) or a requeue (Ctrl-C) carries its trial's run_dir, so however often a
    training is restarted it goes on in the folder of the trial that started it."""
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    with quiet_experimental():
        origin = trial.user_attrs.get("resume_of", RetryHeartbeatStaleTrialCallback.retried_trial_number(trial))
    folder = trial.user_attrs.get("run_dir") or os.path.join(
        out_dir, "trials", f"trial_{trial.number if origin is None else origin}")
    return folder, origin is not None


def make_objective(out_dir: str, space: Mapping[str, Mapping[str, Any]], base: Mapping[str, Any], seeds: int,
                   log: Callable[[str], Any], progress: bool = False) -> Callable[[Any], float]:
    """Optuna's objective: one training of `seeds` seeds per trial (module docstring)."""
    import optuna

    from auvjax.evaluation.selection import PID_VALIDATION_FILE
    from auvjax.training.failures import TrainingDivergedError
    from auvjax.training.loop import run_training

    def objective(trial) -> float:
        values = suggest(trial, space)
        frozen = next(t for t in trial.study.get_trials(deepcopy=False) if t.number == trial.number)
        folder, restarted = trial_folder(out_dir, frozen)
        resume = restarted and bool(checkpoints.list_models(folder) if os.path.isdir(folder) else [])
        config = dataclasses.replace(trial_config(base, values), num_seeds=seeds, out_dir=folder, resume=resume)
        trial.set_user_attr("run_dir", folder)
        log(f"trial {trial.number}: {values} -> {folder}{' (resumed)' if resume else ''}")

        def report(rows: list[dict[str, Any]]) -> bool:
            with open(os.path.join(folder, PID_VALIDATION_FILE), encoding="utf-8") as f:
                pid = json.load(f)["row"]
            trial.report(score(rows, float(pid["mean_sum_u"])), step=int(rows[0]["model"]))
            return trial.should_prune()

        try:
            summary = run_training(config, progress=progress, log=log, on_validation=report)
        except TrainingDivergedError as error:
            trial.set_user_attr("fail_reason", str(error))
            raise
        except KeyboardInterrupt:  # Ctrl-C before the first chunk (the compile): nothing trained, re-run it
            trial.set_user_attr("interrupted", True)
            raise
        if summary["stopped_by_callback"]:
            raise optuna.TrialPruned(f"pruned after model {min(summary['episodes'])}")
        if not summary["finished"]:  # Ctrl-C (or a time limit): resumable, not a result
            trial.set_user_attr("interrupted", True)
            raise KeyboardInterrupt
        pid_sum_u = float(summary["validation"]["pid"]["mean_sum_u"])
        best = [b["row"] for b in summary["validation"]["best"]]
        trial.set_user_attr("best_models", [b["model"] for b in summary["validation"]["best"]])
        trial.set_user_attr("success", sum(float(r["success"]) for r in best) / len(best))
        trial.set_user_attr("mean_sum_u", sum(float(r["mean_sum_u"]) for r in best) / len(best))
        trial.set_user_attr("pid_mean_sum_u", pid_sum_u)
        trial.set_user_attr("wall_time_s", summary["wall_time_s"])
        return score(best, pid_sum_u)

    return objective


def run_sweep(space_path: str, trials: int, seeds: int, out_dir: str, storage: str | None = None,
              study_name: str = "auvjax", base_config: str | None = None, pruner: str = "median",
              log: Callable[[str], Any] = print, progress: bool = False) -> dict[str, Any]:
    """Run trials until the study holds `trials` finished ones; write trials.csv, best.json, figures."""
    from auvjax.training.failures import TrainingDivergedError

    space = load_space(space_path)
    base = (to_dict(TrainConfig()) if base_config is None
            else to_dict(trial_config(read_sweep_yaml(base_config, "--config"), {})))
    if trials < 1 or seeds < 1:
        raise ConfigError(f"--trials and --seeds must be >= 1, got {trials} and {seeds}")
    if storage is None:
        os.makedirs(out_dir, exist_ok=True)  # the default SQLite file's folder
    study = make_study(out_dir, storage, study_name, pruner)  # a storage that cannot be opened leaves no folder
    os.makedirs(out_dir, exist_ok=True)
    requeued = requeue_interrupted(study)
    if requeued:
        log(f"re-running interrupted trial(s) {requeued} from their run folders")
    objective = make_objective(out_dir, space, base, seeds, log, progress)
    while finished_count(study) < trials:
        study.optimize(objective, n_trials=1, catch=(TrainingDivergedError,))
    return write_report(study, out_dir)
