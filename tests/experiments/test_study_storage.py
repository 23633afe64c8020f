"""study.py --storage: the study's experiments as jobs on a shared Optuna storage (auvjax.experiments.jobs).

Fast: the claims (no job twice, however many workers look at once), the loop of two workers over
stub experiments, a stale job retried, Ctrl-C releasing its job, a failed experiment stopping the
study with its reason, and the bad inputs. Slow: two study.py workers on one SQLite file sharing
three tiny experiments, each trained once, the report a single process's; one worker SIGKILLed
mid-training, its experiment resumed by the other, the result an uninterrupted run's."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import optuna  # the sweep extra; the test extra installs it
import pytest

from auvjax.config import ConfigError
from auvjax.experiments import jobs as study_jobs
from auvjax.experiments import storage as job_storage
from auvjax.experiments import study
from auvjax.experiments import workers as study_workers
from auvjax.files.run_compare import compare_training
from auvjax.training.failures import TrainingDivergedError

REPO = Path(__file__).resolve().parents[2]
TINY = (REPO / "tests" / "tiny_train.yaml").read_text() + "env: {max_steps: 10}\n"
TINY_SEEDS = {"tiny_a": 0, "tiny_b": 10, "tiny_c": 20}  # the base seed shapes no program: one compile for all
DECOMPOSED = "# tiny_a's models on legs of 4 m?\ntrain_from: tiny_a\nevaluate: {mission: decompose, leg_length: 4.0}\n"
FLAGS = dict(seeds=2, episodes=4, seed=0)


def _write_presets(folder: Path, names=tuple(TINY_SEEDS), decomposed: bool = False) -> list[study.Preset]:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / f"{name}.yaml").write_text(f"# {name}?\n{TINY}seed: {TINY_SEEDS[name]}\n")
    if decomposed:
        (folder / "tiny_a_decomposed.yaml").write_text(DECOMPOSED)
    return study.find_presets([], str(folder), all_presets=True)


def _url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'jobs.db'}"


def _jobs(tmp_path, presets, url=None, **flags):
    flags = {**FLAGS, **flags}
    wanted = study_jobs.definition(presets, flags["seeds"], flags["episodes"], flags["seed"], None)
    return study_jobs.open_jobs(url or _url(tmp_path), "study", wanted, list(study_jobs.experiments(presets)))


@pytest.fixture
def stub_experiments(monkeypatch):
    """run_preset and write_report replaced by stubs: ran[i] is (preset, worker thread) of the i-th preset run."""
    ran, lock = [], threading.Lock()

    def run_preset(preset, *args, **kwargs):
        time.sleep(0.2)
        with lock:
            ran.append((preset.name, threading.current_thread().name))

    monkeypatch.setattr(study, "run_preset", run_preset)
    monkeypatch.setattr(study, "write_report", lambda presets, *args: {"rows": [p.name for p in presets]})
    monkeypatch.setattr(study_jobs, "POLL_S", 0.05)
    return ran


def _worker(presets, tmp_path, **kwargs):
    return study_workers.run_worker(presets, FLAGS["seeds"], FLAGS["episodes"], FLAGS["seed"], str(tmp_path / "study"),
                                 _url(tmp_path), "study", log=lambda message: None, progress=False, **kwargs)


def test_study_jobs__workers_claiming_at_once_never_claim_one_job_twice(tmp_path):
    names = [f"e{i}" for i in range(8)]
    jobs = study_jobs.open_jobs(_url(tmp_path), "study", {"presets": names}, names)
    claims, barrier = [], threading.Barrier(4)

    def worker(index):
        own = study_jobs.open_jobs(_url(tmp_path), "study", {"presets": names}, names)  # its own connection
        barrier.wait()
        while (job := study_jobs.claim(own, f"worker {index}")) is not None:
            claims.append(job.experiment)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(claims) == names  # every job once
    assert {held.state for held in study_jobs.states(jobs).values()} == {"running"}


def test_study_jobs__two_workers_share_the_experiments_and_each_writes_the_report(tmp_path, monkeypatch,
                                                                                  stub_experiments):
    presets = _write_presets(tmp_path / "presets", decomposed=True)
    # Each worker's first experiment waits until the other worker has one too, so that they share the study by
    # construction: without it, one worker took all three experiments while the other was still opening the
    # storage (a fresh-clone run of the suite on 2 cores loaded by two trainings).
    started, both, stub = set(), threading.Barrier(2), study.run_preset

    def run_preset(preset, *args, **kwargs):
        if threading.current_thread().name not in started:
            started.add(threading.current_thread().name)
            both.wait(timeout=120)
        stub(preset, *args, **kwargs)

    monkeypatch.setattr(study, "run_preset", run_preset)
    reports = {}
    threads = [threading.Thread(target=lambda i=i: reports.update({i: _worker(presets, tmp_path)}), name=f"w{i}")
               for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    # Three experiments: tiny_a's training with both its tests (the decomposed preset's too), tiny_b's, tiny_c's.
    assert sorted(name for name, _ in stub_experiments) == ["tiny_a", "tiny_a_decomposed", "tiny_b", "tiny_c"]
    by_worker = {name: worker for name, worker in stub_experiments}
    assert by_worker["tiny_a"] == by_worker["tiny_a_decomposed"] and len(set(by_worker.values())) == 2
    assert reports[0] == reports[1] == {"rows": ["tiny_a", "tiny_a_decomposed", "tiny_b", "tiny_c"]}
    jobs = _jobs(tmp_path, presets)
    assert [t.state.name for t in jobs.study.get_trials()] == ["COMPLETE"] * 3
    stub_experiments.clear()
    assert _worker(presets, tmp_path) == reports[0] and stub_experiments == []  # all done: the report alone


def test_study_jobs__a_dead_workers_job_is_retried_and_a_ctrl_c_releases_its_job(tmp_path, monkeypatch):
    monkeypatch.setattr(job_storage, "HEARTBEAT_S", 1)
    monkeypatch.setattr(job_storage, "GRACE_S", 1)
    presets = _write_presets(tmp_path / "presets", names=("tiny_a",))
    jobs = _jobs(tmp_path, presets)
    dead = study_jobs.claim(jobs, "dead")  # claimed, then no heartbeat: what a SIGKILLed worker leaves
    assert dead is not None and study_jobs.claim(jobs, "other") is None  # held while its heartbeat is fresh
    time.sleep(3)  # SQLite's clock counts whole seconds
    retry = study_jobs.claim(jobs, "other")
    assert retry is not None and retry.experiment == "tiny_a" and retry.number != dead.number
    trials = jobs.study.get_trials()
    assert trials[dead.number].state.name == "FAIL" and trials[retry.number].user_attrs["worker"] == "other"

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study_jobs.run_job(jobs, retry, interrupted)
    trials = jobs.study.get_trials()
    assert trials[retry.number].state.name == "FAIL" and trials[retry.number].user_attrs["interrupted"]
    assert trials[-1].state.name == "WAITING" and trials[-1].user_attrs == {"experiment": "tiny_a",
                                                                           "resume_of": retry.number}
    assert study_jobs.unfinished(jobs) == {"tiny_a": "waiting"}
    # An experiment with no job left (its worker killed between failing one and queueing the next) is queued again.
    jobs.storage.set_trial_state_values(jobs.storage.get_trial_id_from_study_id_trial_number(
        jobs.storage.get_study_id_from_name("study"), trials[-1].number), optuna.trial.TrialState.FAIL)
    assert study_jobs.unfinished(jobs) == {"tiny_a": "orphaned"}
    assert study_jobs.requeue_orphaned(jobs, ["tiny_a"]) == ["tiny_a"]
    assert study_jobs.requeue_orphaned(jobs, ["tiny_a"]) == []


def test_study_cli__ctrl_c_is_one_line_exit_130_and_the_same_command_resumes(
        tmp_path, monkeypatch, capsys, load_script, stub_experiments):
    presets_dir = tmp_path / "presets"
    _write_presets(presets_dir, names=("tiny_a", "tiny_b"))
    real = study.run_preset
    calls = []

    def interrupted_once(preset, *args, **kwargs):
        calls.append(preset.name)
        if len(calls) == 1:
            raise KeyboardInterrupt  # what run_preset raises for a training stopped at a checkpoint
        real(preset, *args, **kwargs)

    monkeypatch.setattr(study, "run_preset", interrupted_once)
    argv = ["--all", "--presets-dir", str(presets_dir), "--seeds", "2", "--episodes", "4", "--out-dir",
            str(tmp_path / "study"), "--storage", _url(tmp_path)]
    assert load_script("study.py").main(argv) == 130
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == (f"stopped; the experiment it ran is queued again for another worker; the same command "
                         f"resumes the study in {tmp_path / 'study'}")
    jobs = _jobs(tmp_path, study.find_presets([], str(presets_dir), all_presets=True))
    assert study_jobs.unfinished(jobs) == {"tiny_a": "waiting", "tiny_b": "waiting"}
    assert load_script("study.py").main(argv) == 0
    assert calls == ["tiny_a", "tiny_b", "tiny_a"] and study_jobs.unfinished(jobs) == {}


def test_study_jobs__a_failed_experiment_stops_the_study_naming_its_reason(tmp_path, monkeypatch, stub_experiments):
    presets = _write_presets(tmp_path / "presets", names=("tiny_a", "tiny_b"))
    real = study.run_preset

    def diverging(preset, *args, **kwargs):
        if preset.name == "tiny_a":
            raise TrainingDivergedError("non-finite losses at chunk 3")
        real(preset, *args, **kwargs)

    monkeypatch.setattr(study, "run_preset", diverging)
    with pytest.raises(TrainingDivergedError):
        _worker(presets, tmp_path)  # its worker stops with the error itself
    # The next worker runs what is left, then stops naming the failure: never retried.
    with pytest.raises(study_jobs.ExperimentFailedError, match="tiny_a failed: TrainingDivergedError: non-finite"):
        _worker(presets, tmp_path)
    assert [name for name, _ in stub_experiments] == ["tiny_b"]


def test_study_jobs__a_storage_of_other_presets_seeds_or_episodes_is_refused_naming_what_differs(tmp_path):
    presets = _write_presets(tmp_path / "presets")
    _jobs(tmp_path, presets)
    with pytest.raises(ConfigError, match=r"--seeds 2 in the storage, 3 here"):
        _jobs(tmp_path, presets, seeds=3)
    with pytest.raises(ConfigError, match=r"--episodes 4 in the storage, 8 here; --seed 0 in the storage, 1 here"):
        _jobs(tmp_path, presets, episodes=8, seed=1)
    with pytest.raises(ConfigError, match=r"presets tiny_a, tiny_b, tiny_c in the storage, tiny_a, tiny_b here"):
        _jobs(tmp_path, presets[:2])
    # --report-only on a study not done, and on a storage without the study.
    with pytest.raises(ConfigError, match=r"not every experiment is done: tiny_a \(waiting\)"):
        study_workers.report_only(presets, 2, 4, 0, str(tmp_path / "study"), _url(tmp_path), "study")
    with pytest.raises(ConfigError, match="holds no study 'other'"):
        study_workers.report_only(presets, 2, 4, 0, str(tmp_path / "study"), _url(tmp_path), "other")
    with pytest.raises(ConfigError, match="no finished test in"):
        study_workers.report_only(presets, 2, 4, 0, str(tmp_path / "study"), None, "study")
    (tmp_path / "presets" / "tiny_b.yaml").write_text((tmp_path / "presets" / "tiny_b.yaml").read_text()
                                                      + "num_envs: 4\n")
    edited = study.find_presets([], str(tmp_path / "presets"), all_presets=True)
    with pytest.raises(ConfigError, match=r"the YAML of preset\(s\) tiny_b is not the one"):
        _jobs(tmp_path, edited)
    with pytest.raises(ConfigError, match="pick another --study-name"):
        _jobs(tmp_path, edited)


@pytest.mark.parametrize("url, expected", [
    ("notaurl", "'notaurl' is not a database URL: give sqlite:///PATH.db"),
    ("foo://host/db", "unknown database 'foo'"),
    ("postgres://user@host/db", "unknown database 'postgres'"),
    ("sqlite://", "an in-memory SQLite database lives in one process"),
    ("sqlite:////no/such/folder/jobs.db", "the folder of the SQLite file, /no/such/folder, does not exist"),
    ("postgresql://user:secret@127.0.0.1:1/db", "cannot open --storage postgresql://user:***@127.0.0.1:1/db: "),
])
def test_study_cli__a_bad_storage_url_is_one_line_and_exit_2(tmp_path, capsys, load_script, url, expected):
    _write_presets(tmp_path / "presets", names=("tiny_a",))
    with pytest.raises(SystemExit) as exit_:
        load_script("study.py").main(["tiny_a", "--presets-dir", str(tmp_path / "presets"), "--out-dir",
                                      str(tmp_path / "study"), "--storage", url])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and err.startswith("error: ") and "\n" not in err and expected in err, err
    assert "secret" not in err and not (tmp_path / "study").exists()


# -- the slow tests: study.py workers in processes ------------------------------------------------

# A worker: study.py run as __main__ with the job settings of AUVJAX_TEST_JOBS ("HEARTBEAT_S,GRACE_S,POLL_S"),
# and with AUVJAX_TEST_KILL_AT a path ending: the worker SIGKILLs itself just before a rename onto it.
_WORKER = r"""
import os, runpy, signal, sys
from auvjax.experiments import jobs as study_jobs, storage as job_storage
heartbeat_s, grace_s, poll_s = os.environ["AUVJAX_TEST_JOBS"].split(",")
job_storage.HEARTBEAT_S, job_storage.GRACE_S, study_jobs.POLL_S = int(heartbeat_s), int(grace_s), float(poll_s)
kill_at = os.environ.get("AUVJAX_TEST_KILL_AT")
def _wrap(function):
    def wrapped(source, target, *args, **kwargs):
        if kill_at and os.fspath(target).endswith(kill_at):
            os.kill(os.getpid(), signal.SIGKILL)
        return function(source, target, *args, **kwargs)
    return wrapped
os.rename, os.replace = _wrap(os.rename), _wrap(os.replace)
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def _start_worker(presets_dir, out, url, log, jobs="30,90,0.5", kill_at=""):
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1", "AUVJAX_TEST_JOBS": jobs,
           "AUVJAX_TEST_KILL_AT": kill_at}
    cache = os.environ.get("AUVJAX_TEST_JAX_CACHE", str(REPO / ".jax_cache"))
    if cache:  # the suite's compile cache (tests/conftest.py), so that a worker compiles only what changed
        env.update(JAX_COMPILATION_CACHE_DIR=os.path.abspath(cache), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    command = [sys.executable, "-c", _WORKER, str(REPO / "study.py"), "--all", "--presets-dir", str(presets_dir),
               "--seeds", "2", "--episodes", "4", "--out-dir", str(out), "--storage", url]
    return subprocess.Popen(command, cwd=REPO, env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT)


def _rows(out: Path) -> list[dict]:
    """The report's rows, the wall clock aside."""
    rows = json.loads((out / "report.json").read_text())["rows"]
    return [{k: v for k, v in row.items() if k != "training minutes"} for row in rows]


@pytest.fixture(scope="module")
def single_process(tmp_path_factory):
    """The three tiny experiments (and tiny_a's decomposed test) run by one study.py process without storage."""
    root = tmp_path_factory.mktemp("single")
    presets = _write_presets(root / "presets", decomposed=True)
    study.run_study(presets, 2, 4, 0, str(root / "study"), log=lambda message: None, progress=False)
    return root / "study"


@pytest.fixture(params=["sqlite", "postgresql"])
def storage(request, tmp_path):
    """The jobs' storage: a SQLite file, or a fresh database on the suite's throwaway PostgreSQL server."""
    return _url(tmp_path) if request.param == "sqlite" else request.getfixturevalue("postgresql").database()


@pytest.mark.slow
def test_study_storage__two_workers_share_three_experiments_each_trained_once_the_report_a_single_processs(
        tmp_path, single_process, storage):
    presets = _write_presets(tmp_path / "presets", decomposed=True)
    out, logs = tmp_path / "study", [tmp_path / f"worker_{i}.log" for i in range(2)]
    workers = [_start_worker(tmp_path / "presets", out, storage, log) for log in logs]
    codes = [worker.wait(timeout=900) for worker in workers]
    texts = [log.read_text() for log in logs]
    assert codes == [0, 0], [text[-2000:] for text in texts]
    # Each experiment claimed once, its training run once, from the start; both workers took a share.
    claimed = [line.split(":")[0] for text in texts for line in text.splitlines() if ": claimed by " in line]
    assert sorted(claimed) == ["tiny_a", "tiny_b", "tiny_c"] and all(": claimed by " in text for text in texts)
    trainings = [line.split(":")[0] for text in texts for line in text.splitlines() if ": training 2 seed(s)" in line]
    assert sorted(trainings) == ["tiny_a", "tiny_b", "tiny_c"] and "resuming" not in "".join(texts)
    jobs = _jobs(tmp_path, presets, storage)
    assert [t.state.name for t in jobs.study.get_trials()] == ["COMPLETE"] * 3
    for name in TINY_SEEDS:
        episodes = (out / name / "train" / "episodes.csv").read_text().splitlines()[1:]
        assert len(episodes) == 2 * 12 == len({tuple(row.split(",")[:3]) for row in episodes})
    assert _rows(out) == _rows(single_process)
    # Later, from anywhere: the report alone, equal to the workers'.
    before = (out / "report.json").read_text()
    (out / "report.json").unlink()
    study_workers.report_only(presets, 2, 4, 0, str(out), storage, "study")
    assert (out / "report.json").read_text() == before


@pytest.mark.slow
def test_study_storage__a_worker_killed_mid_training_is_retried_by_the_other_as_an_uninterrupted_run(
        tmp_path, single_process, storage):
    presets = _write_presets(tmp_path / "presets", names=("tiny_a", "tiny_b"))
    out, logs = tmp_path / "study", [tmp_path / "killed.log", tmp_path / "survivor.log"]
    # The first worker dies just before its training's second checkpoint lands (model_4 saved, model_8 not).
    killed = _start_worker(tmp_path / "presets", out, storage, logs[0], jobs="1,6,0.5",
                           kill_at=os.path.join("checkpoints", "model_8"))
    deadline = time.monotonic() + 600
    while ": claimed by " not in logs[0].read_text() and killed.poll() is None and time.monotonic() < deadline:
        time.sleep(0.5)
    survivor = _start_worker(tmp_path / "presets", out, storage, logs[1], jobs="1,6,0.5")
    assert killed.wait(timeout=600) == -signal.SIGKILL, logs[0].read_text()[-2000:]
    assert survivor.wait(timeout=900) == 0, logs[1].read_text()[-2000:]
    first = logs[0].read_text().split(": claimed by ")[0].splitlines()[-1]
    assert first == "tiny_a"  # the oldest job; its run folder holds model_4 from the killed worker
    survivor_log = logs[1].read_text()
    assert "tiny_b: training 2 seed(s)" in survivor_log and "tiny_a: resuming 2 seed(s)" in survivor_log
    # The storage: the killed worker's job failed by its stale heartbeat, its retry done; tiny_b's done once.
    jobs = _jobs(tmp_path, presets, storage)
    trials = {(t.user_attrs["experiment"], t.state.name) for t in jobs.study.get_trials()}
    assert trials == {("tiny_a", "FAIL"), ("tiny_a", "COMPLETE"), ("tiny_b", "COMPLETE")}
    assert len(jobs.study.get_trials()) == 3
    for name in ("tiny_a", "tiny_b"):
        assert compare_training(str(single_process / name / "train"), str(out / name / "train")) == [], name
    assert _rows(out) == [row for row in _rows(single_process) if row["preset"] in ("tiny_a", "tiny_b")]
