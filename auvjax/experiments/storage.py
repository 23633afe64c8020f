"""Optuna's RDB storage as a queue of jobs shared by workers: sweep.py's trials, study.py's experiments.

A job is an Optuna trial. Every worker opens the same storage (`sqlite:///PATH.db` on one
machine, `postgresql://USER:PASSWORD@HOST/DB` across several) with a heartbeat: the worker of a
running job records one every `HEARTBEAT_S`, and a job whose last heartbeat is older than
`GRACE_S` (its worker was killed) is failed by the next worker that looks and retried as a new
waiting trial with the same attributes (Optuna's RetryHeartbeatStaleTrialCallback; the retried
trial's number in its system attrs). Workers started at once on a fresh database race to create
its tables; the loser retries (`retry_race`). A bad URL or a database that cannot be opened is a
ConfigError that says which (the password hidden).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from auvjax.config import ConfigError

HEARTBEAT_S = 30  # seconds between a running job's heartbeats
GRACE_S = 90  # seconds without a heartbeat after which a running job's worker counts as dead
BACKENDS = ("sqlite", "postgresql", "mysql")  # Optuna's RDB storages
URL_FORMS = "sqlite:///PATH.db (workers on one machine) or postgresql://USER:PASSWORD@HOST/DB (across machines)"

T = TypeVar("T")


@contextlib.contextmanager
def quiet_experimental() -> Iterator[None]:
    """Optuna marks the heartbeat retry and its matplotlib figures experimental: say it once, in the docs."""
    from optuna.exceptions import ExperimentalWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)
        yield


def shown_url(url: str) -> str:
    """The URL as an error message shows it: its password hidden."""
    import sqlalchemy.engine
    import sqlalchemy.exc

    try:
        return sqlalchemy.engine.make_url(url).render_as_string(hide_password=True)
    except sqlalchemy.exc.ArgumentError:
        return url


def check_storage_url(url: str) -> str:
    """`url` if it names a database Optuna can hold jobs in, else a ConfigError saying what is wrong with it."""
    try:
        import optuna  # noqa: F401 (the extra that brings SQLAlchemy)
        import sqlalchemy.engine
        import sqlalchemy.exc
    except ImportError:
        raise ConfigError("--storage needs Optuna: pip install -e '.[sweep]'") from None

    try:
        parsed = sqlalchemy.engine.make_url(url)
    except sqlalchemy.exc.ArgumentError:
        raise ConfigError(f"--storage {url!r} is not a database URL: give {URL_FORMS}") from None
    backend = parsed.get_backend_name()
    if backend not in BACKENDS:
        raise ConfigError(f"--storage {shown_url(url)}: unknown database {backend!r}; give {URL_FORMS}")
    if backend == "sqlite":
        if parsed.database in (None, "", ":memory:"):
            raise ConfigError(f"--storage {url}: an in-memory SQLite database lives in one process; "
                              "give a file, sqlite:///PATH.db")
        folder = os.path.dirname(os.path.abspath(parsed.database))
        if not os.path.isdir(folder):
            raise ConfigError(f"--storage {url}: the folder of the SQLite file, {folder}, does not exist")
    return url


def retry_race(make: Callable[[], T], attempts: int = 6) -> T:
    """make(), again after a pause while it loses the race to create a fresh database's tables or study.

    PostgreSQL's side: 'type studydirection already exists' (IntegrityError, ProgrammingError);
    SQLite's: 'table alembic_version already exists' or 'database is locked'. Any other error, or
    the last attempt's, is raised."""
    import optuna
    import sqlalchemy.exc

    for attempt in range(attempts):
        try:
            return make()
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError, sqlalchemy.exc.OperationalError,
                optuna.exceptions.DuplicatedStudyError) as error:
            racing = not isinstance(error, sqlalchemy.exc.OperationalError) or any(
                words in str(error) for words in ("already exists", "database is locked"))
            if not racing or attempt == attempts - 1:
                raise
            time.sleep(0.5 * (attempt + 1))
    raise AssertionError("unreachable")


def open_storage(url: str, max_retry: int | None) -> Any:
    """The RDBStorage of `url` with the heartbeat; a job of a killed worker is retried `max_retry` times
    (None: as long as workers look). A database that cannot be opened is a ConfigError naming it."""
    check_storage_url(url)
    import sqlalchemy.exc
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    def make() -> Any:
        with quiet_experimental():
            return RDBStorage(url, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
                              heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=max_retry))

    try:
        return retry_race(make)
    except (sqlalchemy.exc.SQLAlchemyError, ImportError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ConfigError(f"cannot open --storage {shown_url(url)}: {reason}") from None


@contextlib.contextmanager
def transition_lock(url: str) -> Iterator[None]:
    """Held while a worker changes jobs' states. PostgreSQL (and MySQL) lock the trial's row for each change;
    SQLite has no row locks (Optuna's FOR UPDATE is ignored there), so two workers could both move one
    waiting job to running: on SQLite (one machine) a file lock beside the database serialises them."""
    import sqlalchemy.engine

    parsed = sqlalchemy.engine.make_url(url)
    if parsed.get_backend_name() != "sqlite":
        yield
        return
    with open(os.path.abspath(str(parsed.database)) + ".lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@contextlib.contextmanager
def heartbeat(storage: Any, trial_id: int) -> Iterator[None]:
    """Record the job's heartbeat every HEARTBEAT_S, from a thread, while the body runs.

    A write that fails (a busy or unreachable database) is tried again at the next beat instead of
    ending the thread: a live job must not look dead for one bad moment of the database."""
    import sqlalchemy.exc

    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(HEARTBEAT_S):
            with contextlib.suppress(sqlalchemy.exc.SQLAlchemyError):
                storage.record_heartbeat(trial_id)

    storage.record_heartbeat(trial_id)
    thread = threading.Thread(target=beat, name=f"heartbeat of trial id {trial_id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
