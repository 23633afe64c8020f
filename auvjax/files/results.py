"""Run outputs: atomic file writers, the environment's package versions and the metric table.

Every writer goes through `atomic_write`: the content goes to a temporary file in the target's
folder, is flushed and fsynced, then `os.replace`d onto the target. A reader (or a crash) sees
either the old file or the complete new one, never a half-written file; if writing fails the
temporary file is removed and the old file is left as it was.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from typing import IO, Any

from auvjax.config import ConfigError

RUN_KIND_FILE = ".auvjax-run"  # the kind of run a folder holds ("training", "evaluation"), written when it is claimed


class RunDirError(ConfigError):
    """An --out-dir that is not a folder, cannot be created, or holds another kind of run."""


def run_kind(path: str) -> str | None:
    """The kind of run folder `path` holds: its RUN_KIND_FILE, "training" for a folder with checkpoints, else None."""
    try:
        with open(os.path.join(path, RUN_KIND_FILE)) as f:
            return f.read().strip()
    except OSError:
        return "training" if os.path.isdir(os.path.join(path, "checkpoints")) else None


def check_run_dir(path: str, kind: str) -> None:
    """Raise RunDirError unless `path` can be (or already is) a run folder of `kind`; changes nothing.

    A folder holds one kind of run: another command pointed at it is refused before it writes
    anything (an evaluation never overwrites a training run's config.json or episodes.csv).
    """
    if os.path.exists(path) and not os.path.isdir(path):
        raise RunDirError(f"--out-dir {path!r} is a file, not a folder")
    held = run_kind(path) if os.path.isdir(path) else None
    if held is not None and held != kind:
        article = lambda word: "an" if word[0] in "aeiou" else "a"
        raise RunDirError(f"--out-dir {path!r} holds {article(held)} {held} run; {article(kind)} {kind} run "
                          "writes only into its own folder: pick another --out-dir")
    ancestor = os.path.abspath(path)
    while not os.path.exists(ancestor):
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        raise RunDirError(f"cannot create the run folder {path!r}: {ancestor!r} is a file")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise RunDirError(f"cannot create the run folder {path!r}: {ancestor!r} is not writable")


def claim_run_dir(path: str, kind: str) -> None:
    """Make `path` a run folder of `kind` (creating it), or raise RunDirError naming the problem (`check_run_dir`)."""
    check_run_dir(path, kind)
    try:
        os.makedirs(path, exist_ok=True)
        if run_kind(path) is None:
            with atomic_write(os.path.join(path, RUN_KIND_FILE)) as f:
                f.write(kind + "\n")
    except OSError as error:
        raise RunDirError(f"cannot create the run folder {path!r}: {error.strerror or error}") from error


@contextlib.contextmanager
def published_folder(path: str, kind: str) -> Iterator[str]:
    """Yield a new hidden staging folder beside `path`; on a clean exit it replaces `path` as a whole.

    The set of result files of one command is published together: a reader (or a crash) sees the
    old folder complete or the new one complete, never a mix, and no stray temporary file. Swap:
    `path` -> `.NAME.old-PID-*`, staging -> `path`, then the old one is deleted. Leftovers of a
    command that died (its PID gone) are cleaned up first; if it died between the two renames,
    its old folder is put back. Raises RunDirError (before anything is written) as `check_run_dir`.
    """
    check_run_dir(path, kind)
    parent, name = os.path.split(os.path.abspath(path))
    try:
        os.makedirs(parent, exist_ok=True)
        _recover_leftovers(parent, name)
        staging = tempfile.mkdtemp(dir=parent, prefix=f".{name}.partial-{os.getpid()}-")
    except OSError as error:
        raise RunDirError(f"cannot create the run folder {path!r}: {error.strerror or error}") from error
    try:
        os.chmod(staging, 0o777 & ~_umask())
        with atomic_write(os.path.join(staging, RUN_KIND_FILE)) as f:
            f.write(kind + "\n")
        yield staging
        old = None
        if os.path.isdir(path):
            old = tempfile.mkdtemp(dir=parent, prefix=f".{name}.old-{os.getpid()}-")
            os.rename(path, os.path.join(old, name))
        os.rename(staging, path)
        _fsync_folder(parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _recover_leftovers(parent: str, name: str) -> None:
    """Remove the staging folders of dead commands; put back an old folder a dead swap left."""
    for entry in sorted(os.listdir(parent)):
        for stage in ("partial", "old"):
            prefix = f".{name}.{stage}-"
            if not entry.startswith(prefix) or _alive(entry[len(prefix):].split("-")[0]):
                continue
            leftover = os.path.join(parent, entry)
            kept = os.path.join(leftover, name)
            target = os.path.join(parent, name)
            if stage == "old" and os.path.isdir(kept) and not os.path.exists(target):
                os.rename(kept, target)
            shutil.rmtree(leftover, ignore_errors=True)


def _alive(pid: str) -> bool:
    if not pid.isdigit():
        return False
    if int(pid) == os.getpid():
        return False  # a leftover of this process is an earlier, finished or failed, publish
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, binary: bool = False) -> Iterator[IO]:
    """Open a temporary file beside `path`; on a clean exit it replaces `path` atomically."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp_path = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        # mkstemp makes the file owner-only; give it the mode a plain open() would have.
        os.chmod(tmp_path, _new_file_mode(path))
        stream: IO[Any] = os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="")
        with stream as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_path)
        raise
    _fsync_folder(folder)


def _new_file_mode(path: str) -> int:
    try:
        return os.stat(path).st_mode & 0o777
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _fsync_folder(folder: str) -> None:
    # Makes the rename itself durable; not every platform can open a folder, so it is best effort.
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_text_atomic(path: str | os.PathLike, text: str) -> str:
    """Write `text` (UTF-8) to `path` atomically; returns the path."""
    with atomic_write(path) as f:
        f.write(text)
    return os.fspath(path)


def to_jsonable(obj: Any) -> Any:
    """Plain-JSON form: NaN/inf -> None, numpy scalars/arrays -> Python, tuples -> lists; others unchanged."""
    if isinstance(obj, Mapping):
        return {str(key): to_jsonable(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(value) for value in obj]
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):  # numpy (or jax) scalar or array
        return to_jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json_atomic(path: str | os.PathLike, obj: Any) -> str:
    """Write `obj` as indented strict JSON (NaN and inf become null) atomically; returns the path."""
    with atomic_write(path) as f:
        # Streamed, so an unserialisable object fails part-way: atomic_write then keeps the old file.
        json.dump(to_jsonable(obj), f, indent=2, allow_nan=False)
        f.write("\n")
    return os.fspath(path)


def write_csv_atomic(path: str | os.PathLike, rows: Sequence[Mapping[str, Any]]) -> str:
    """Write dict rows as CSV atomically; the header is the union of keys in first-seen order."""
    fieldnames: list[str] = []
    for row in rows:
        fieldnames.extend(key for key in row if key not in fieldnames)
    with atomic_write(path) as f:
        writer = csv.DictWriter(f, fieldnames=fieldnames, lineterminator="\n")
        if fieldnames:
            writer.writeheader()
        writer.writerows(rows)
    return os.fspath(path)


def format_value(row: str, value: float | None) -> str:
    """One table cell: counts as integers, percentages with 1 decimal, others with 3; n/a if missing or NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if row in ("episodes", "missions"):
        return str(int(value))
    return f"{value:.1f}" if "(%)" in row else f"{value:.3f}"


def format_table(columns: Mapping[str, Mapping[str, float]]) -> str:
    """The study's metric table, one column per controller, rows in `metrics.summary` order.

    `columns` maps a controller label (PID, SAC) to its `metrics.summary` dict. A row missing
    from a column prints as n/a; "(S)" rows are over successful episodes only.
    """
    rows: list[str] = []
    for summary in columns.values():
        rows.extend(name for name in summary if name not in rows)
    labels = list(columns)
    cells = [[format_value(row, columns[label].get(row)) for label in labels] for row in rows]
    row_width = max([len("metric")] + [len(row) for row in rows])
    widths = [max([len(label)] + [len(line[i]) for line in cells]) for i, label in enumerate(labels)]
    header = " | ".join(["metric".ljust(row_width)] + [label.rjust(w) for label, w in zip(labels, widths, strict=True)])
    rule = "-+-".join(["-" * row_width] + ["-" * w for w in widths])
    body = [
        " | ".join([row.ljust(row_width)] + [cell.rjust(w) for cell, w in zip(line, widths, strict=True)])
        for row, line in zip(rows, cells, strict=True)
    ]
    return "\n".join([header, rule, *body])
