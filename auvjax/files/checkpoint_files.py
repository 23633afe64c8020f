"""The bytes behind a checkpoint: leaf layouts, SHA-256s of arrays and files, the check of a part against them, fsync.

`checkpoints.save` records a part's file manifest in meta.json; `check_files` holds every file
against it before orbax opens any, so a missing or damaged file is reported by name.
"""

from __future__ import annotations

import hashlib
import os
from typing import Any

import jax
import numpy as np


class CheckpointError(RuntimeError):
    """A run folder or checkpoint is missing, incomplete, corrupt or does not fit the config."""


def leaf_layout(tree: Any) -> list[dict[str, Any]]:
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return [{"path": jax.tree_util.keystr(path), "shape": list(np.shape(leaf)), "dtype": str(np.dtype(leaf.dtype))}
            for path, leaf in leaves]


def checksum(leaves: list[np.ndarray]) -> str:
    digest = hashlib.sha256()
    for leaf in leaves:
        digest.update(np.ascontiguousarray(leaf).tobytes())
    return digest.hexdigest()


def file_sha256(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def files_under(folder: str) -> list[str]:
    """Sorted paths, relative to `folder`, of every file under it."""
    return sorted(os.path.relpath(os.path.join(root, name), folder)
                  for root, _, files in os.walk(folder) for name in files)


def file_manifest(folder: str) -> dict[str, dict[str, Any]]:
    """{path relative to `folder`: {size [bytes], sha256}} of every file under `folder`."""
    return {name: {"size": os.path.getsize(os.path.join(folder, name)),
                   "sha256": file_sha256(os.path.join(folder, name))} for name in files_under(folder)}


def check_files(folder: str, meta: dict[str, Any], part: str) -> None:
    """Raise CheckpointError if a file of `folder/part` is missing or differs from meta's manifest."""
    if "stored_files" not in meta:  # saved before file manifests existed: orbax and the array checksums check it
        return
    if part not in meta["stored_files"]:
        raise CheckpointError(f"checkpoint {folder!r} no longer holds its {part}/ part (its replay buffer): "
                              "only the latest checkpoint of a run keeps it (resume continues from the latest)")
    manifest = meta["stored_files"][part]
    root = os.path.join(folder, part)
    missing = sorted(set(manifest) - set(files_under(root)))
    if missing:
        raise CheckpointError(f"checkpoint {folder!r} is incomplete or corrupt: {part}/{missing[0]} is missing"
                              + (f" (and {len(missing) - 1} more files)" if len(missing) > 1 else ""))
    for name, entry in manifest.items():
        path = os.path.join(root, name)
        size = os.path.getsize(path)
        if size != entry["size"]:
            raise CheckpointError(f"checkpoint {folder!r} is corrupt: {part}/{name} has {size} bytes, "
                                  f"{entry['size']} were written")
        if file_sha256(path) != entry["sha256"]:
            raise CheckpointError(f"checkpoint {folder!r} is corrupt: {part}/{name} does not match its stored SHA-256")


def leaf_name(index: int) -> str:
    return f"leaf_{index:05d}"


def fsync_path(path: str) -> None:
    # Best effort: not every platform can open (or fsync) a folder.
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_tree(folder: str) -> None:
    for root, _, files in os.walk(folder):
        for name in files + ["."]:
            fsync_path(os.path.join(root, name))
