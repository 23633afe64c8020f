"""sweep.py on Optuna: the search space, a bad storage or YAML file (one line, exit 2), trials that are trainings,
resuming a study from a second process (SQLite), two workers sharing one PostgreSQL study, and a diverging trial
recorded as failed."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import optuna  # the sweep extra; the test extra installs it
import pytest

from auvjax.config import ConfigError
from auvjax.experiments import sweep

REPO = Path(__file__).resolve().parents[2]
# A tiny training per trial (tests/tiny_train.yaml, 10-step episodes).
TINY_BASE = (REPO / "tests" / "tiny_train.yaml").read_text() + "env: {max_steps: 10}\n"
# The seed shapes no program, so every trial reuses one compile.
SEED_SPACE = "seed: {type: int, low: 0, high: 100000}\n"


def _write(folder, name, text):
    path = Path(folder, name)
    path.write_text(text)
    return str(path)


def _sweep_command(space, base, out_dir, trials, *extra):
    return [sys.executable, str(REPO / "sweep.py"), "--space", space, "--config", base, "--trials", str(trials),
            "--out-dir", str(out_dir), "--pruner", "none", *extra]


def test_sweep__search_space_errors_name_the_entry(tmp_path):
    bad = {
        "lr: {type: float, low: 1.0e-4, high: 1.0e-3}\n": "lr",  # no such field
        "sac.alpha: {type: normal, low: 0.1, high: 1}\n": "type",
        "sac.alpha: {type: float, low: 0.1, high: 0.01}\n": "low < high",
        "sac.alpha: {type: float, low: 0.0, high: 0.1, log: true}\n": "low > 0",
        "num_envs: {type: categorical, choices: []}\n": "choices",
        "sac.alpha: {type: float, low: 0.1, high: 1, step: 2}\n": "step",
        "env.nope: {type: int, low: 1, high: 2}\n": "nope",
    }
    for text, match in bad.items():
        with pytest.raises(ConfigError, match=match):
            sweep.load_space(_write(tmp_path, "space.yaml", text))
    space = sweep.load_space(_write(tmp_path, "ok.yaml", "sac.alpha: {type: float, low: 0.01, high: 0.1, log: true}\n"
                                                         "num_envs: {type: categorical, choices: [2, 4]}\n"))
    config = sweep.trial_config({}, {"sac.alpha": 0.05, "num_envs": 4})
    assert set(space) == {"sac.alpha", "num_envs"} and config.sac.alpha == 0.05 and config.num_envs == 4
    # The score: success first, energy (relative to the PID's) only as a tie-break of < 0.5 points.
    rows = [{"success": 100.0, "mean_sum_u": 1.2e5}, {"success": 99.5, "mean_sum_u": 1.0e5}]
    assert sweep.score(rows, 1.0e5) == pytest.approx((100.0 - 0.12 + 99.5 - 0.1) / 2)


@pytest.mark.parametrize("flags, expected", [
    (["--storage", "postgresql://user:secret@127.0.0.1:1/db"],
     "cannot open --storage postgresql://user:***@127.0.0.1:1/db: "),
    (["--storage", "sqlite:////nonexistent/dir/x.db"],
     "the folder of the SQLite file, /nonexistent/dir, does not exist"),
    (["--space", "{tmp}/bad.yaml"],
     "--space {tmp}/bad.yaml is not valid YAML: expected ',' or ']', but got '<stream end>' (line 2, column 1)"),
    (["--config", "{tmp}/bad.yaml"], "--config {tmp}/bad.yaml is not valid YAML: expected ',' or ']'"),
], ids=["postgresql_unreachable", "sqlite_folder_missing", "space_not_yaml", "config_not_yaml"])
def test_sweep_cli__a_bad_storage_or_yaml_file_is_one_line_and_exit_2_before_any_training(
        tmp_path, capsys, load_script, flags, expected):
    _write(tmp_path, "bad.yaml", "sac: {alpha: [0.1, 0.2\n")
    space = _write(tmp_path, "space.yaml", SEED_SPACE)
    flags = [flag.format(tmp=tmp_path) for flag in flags]
    with pytest.raises(SystemExit) as exit_:
        load_script("sweep.py").main(["--space", space, "--trials", "1", "--out-dir", str(tmp_path / "sweep"), *flags])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and err.startswith("error: ") and "\n" not in err, err
    assert expected.format(tmp=tmp_path) in err and "secret" not in err
    assert not (tmp_path / "sweep").exists()  # nothing written, nothing trained


@pytest.mark.slow
def test_sweep__three_trials_then_a_second_process_continues_the_study_to_six(tmp_path):
    space, base = _write(tmp_path, "space.yaml", SEED_SPACE), _write(tmp_path, "base.yaml", TINY_BASE)
    out = tmp_path / "sweep"
    report = sweep.run_sweep(space, 3, 1, str(out), base_config=base, pruner="none", log=lambda message: None)
    assert report["counts"]["COMPLETE"] == 3
    done = subprocess.run(_sweep_command(space, base, out, 6), capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    study = optuna.load_study(study_name="auvjax", storage=sweep.storage_url(str(out), None))
    trials = study.get_trials()
    assert [t.state.name for t in trials] == ["COMPLETE"] * 6 and len({t.params["seed"] for t in trials}) == 6
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert [int(r["number"]) for r in rows] == list(range(6))
    # Each trial's value is what its run folder says: the score of each seed's best validated model.
    for t in trials:
        summary = json.loads(Path(t.user_attrs["run_dir"], "summary.json").read_text())
        best = [b["row"] for b in summary["validation"]["best"]]
        assert t.value == pytest.approx(sweep.score(best, summary["validation"]["pid"]["mean_sum_u"]))
        assert summary["finished"] and summary["seeds"] == [t.params["seed"]]
    assert json.loads((out / "best.json").read_text())["best"][0]["value"] == max(t.value for t in trials)
    assert (out / "figures" / "optimization_history.png").stat().st_size > 0


@pytest.mark.slow
def test_sweep__a_diverging_trial_is_failed_with_its_reason_and_not_retried(tmp_path):
    space = _write(tmp_path, "space.yaml", "sac.learning_rate: {type: float, low: 1.0e+29, high: 1.0e+30}\n")
    base = _write(tmp_path, "base.yaml", TINY_BASE)
    report = sweep.run_sweep(space, 1, 1, str(tmp_path / "sweep"), base_config=base, pruner="none",
                             log=lambda message: None)
    assert report["counts"]["FAIL"] == 1 and report["counts"]["COMPLETE"] == 0
    study = optuna.load_study(study_name="auvjax", storage=sweep.storage_url(str(tmp_path / "sweep"), None))
    (trial,) = study.get_trials()
    assert "non-finite" in trial.user_attrs["fail_reason"]
    # An interrupted trial (Ctrl-C) is requeued once to resume its folder; a diverged one never is.
    assert sweep.requeue_interrupted(study) == []
    interrupted = study.ask()  # what a Ctrl-C leaves: a failed trial marked interrupted
    interrupted.set_user_attr("interrupted", True)
    study.tell(interrupted, state=optuna.trial.TrialState.FAIL)
    assert sweep.requeue_interrupted(study) == [interrupted.number]
    assert sweep.requeue_interrupted(study) == []  # once
    assert sweep.finished_count(study) == 1  # the interrupted trial does not count


@pytest.mark.slow
def test_sweep__two_workers_share_one_postgresql_study_and_no_trial_runs_twice(tmp_path, postgresql):
    url = postgresql.database()  # a throwaway server (tests/conftest.py), as root or not
    space, base = _write(tmp_path, "space.yaml", SEED_SPACE), _write(tmp_path, "base.yaml", TINY_BASE)
    out = tmp_path / "sweep"
    workers = [subprocess.Popen(_sweep_command(space, base, out, 4, "--storage", url), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True) for _ in range(2)]
    outputs = [w.communicate(timeout=900)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], [o[-2000:] for o in outputs]
    trials = optuna.load_study(study_name="auvjax", storage=url).get_trials()
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    # Both workers pulled trials (each ran at least one), no trial ran twice, no folder was shared.
    assert 4 <= len(complete) <= 5 and len(trials) == len(complete)
    ran = [line for o in outputs for line in o.splitlines() if line.startswith("trial ") and " -> " in line]
    assert all(any(line.startswith("trial ") and " -> " in line for line in o.splitlines()) for o in outputs)
    numbers = [int(line.split(":")[0].split()[1]) for line in ran]
    assert sorted(numbers) == sorted(t.number for t in trials) and len(set(numbers)) == len(numbers)
    assert len({t.user_attrs["run_dir"] for t in complete}) == len(complete)


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning", "ignore:Heartbeat of storage")
def test_sweep__a_killed_workers_trial_its_retry_and_its_resume_are_one_training_in_one_folder(tmp_path):
    # What a worker killed mid-trial leaves: its trial FAIL by a stale heartbeat, then the retry
    # (Optuna's RetryHeartbeatStaleTrialCallback, as make_study installs it); here the retry is
    # interrupted in turn (Ctrl-C) and requeued, and the requeue finishes the training.
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    out = str(tmp_path)
    study = sweep.make_study(out, None, "auvjax", "none")
    first = study.ask()
    folder, restarted = sweep.trial_folder(out, study.get_trials()[first.number])
    assert folder == os.path.join(out, "trials", "trial_0") and not restarted
    first.set_user_attr("run_dir", folder)  # as the objective does
    study.tell(first, state=optuna.trial.TrialState.FAIL)
    RetryHeartbeatStaleTrialCallback(max_retry=1)(study, study.get_trials()[first.number])
    retry = study.ask()
    assert sweep.trial_folder(out, study.get_trials()[retry.number]) == (folder, True)
    retry.set_user_attr("interrupted", True)
    study.tell(retry, state=optuna.trial.TrialState.FAIL)
    assert sweep.finished_count(study) == 0  # a stale trial that was retried, and an interruption
    assert sweep.requeue_interrupted(study) == [retry.number]
    requeued = study.ask()
    assert sweep.trial_folder(out, study.get_trials()[requeued.number]) == (folder, True)  # not trial_1's
    study.tell(requeued, 1.0)
    study.tell(study.ask(), 2.0)  # another training
    assert sweep.finished_count(study) == 2 and sweep.requeue_interrupted(study) == []


def test_sweep__ctrl_c_during_the_compile_marks_the_trial_interrupted(tmp_path, monkeypatch):
    from auvjax.training import loop

    def interrupted_compile(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(loop, "run_training", interrupted_compile)
    space = sweep.load_space(_write(tmp_path, "space.yaml", SEED_SPACE))
    study = sweep.make_study(str(tmp_path), None, "auvjax", "none")
    objective = sweep.make_objective(str(tmp_path), space, {}, 1, log=lambda message: None)
    with pytest.raises(KeyboardInterrupt):
        study.optimize(objective, n_trials=1)
    (trial,) = study.get_trials()
    assert trial.state.name == "FAIL" and trial.user_attrs["interrupted"]
    assert sweep.finished_count(study) == 0 and sweep.requeue_interrupted(study) == [0]


def test_sweep__a_worker_that_loses_the_sqlite_table_race_retries(tmp_path, monkeypatch):
    import sqlalchemy.exc

    real, calls = optuna.create_study, []

    def racing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:  # what the second of two workers started at once on a fresh SQLite file gets
            raise sqlalchemy.exc.OperationalError("CREATE TABLE alembic_version", {},
                                                  Exception("table alembic_version already exists"))
        return real(*args, **kwargs)

    monkeypatch.setattr(optuna, "create_study", racing)
    assert sweep.make_study(str(tmp_path), None, "auvjax", "none").study_name == "auvjax" and len(calls) == 2
    calls.clear()

    def broken(*args, **kwargs):
        raise sqlalchemy.exc.OperationalError("SELECT", {}, Exception("unable to open database file"))

    monkeypatch.setattr(optuna, "create_study", broken)
    with pytest.raises(sqlalchemy.exc.OperationalError, match="unable to open"):  # not a race: raised at once
        sweep.make_study(str(tmp_path), None, "auvjax", "none")
