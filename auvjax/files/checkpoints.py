"""Checkpoints of a training run with orbax: `RUN_DIR/checkpoints/model_<N>/`, N = completed episodes.

A checkpoint holds the full (seed-batched) `TrainerState` (parameters, optimiser states, replay
buffer, env states, keys, counters) as orbax arrays in `state/` and, for the replay buffer,
`prunable/`; the run's resolved config in
`config.json` and the Python-side counters (chunk index, episodes per seed, wall time, metric
file sizes) plus the state's leaf layout and SHA-256s of its bytes (all, and per leaf) in `meta.json`.
`restore_part` reads only some leaves (evaluate.py needs the actor, not the replay buffer).
The trainer `prune`s the replay buffer (114 MiB per seed at the defaults) from every checkpoint
but the latest after each save: resume needs it only there, and the older models stay
validatable and loadable by evaluate.py, so a 20-checkpoint run does not hold 20 buffers.

Atomicity: everything is written into a hidden temporary folder beside the final one, fsynced
and then renamed onto `model_<N>` in one `os.rename`, so a folder named `model_<N>` is only ever
complete; a run killed mid-save leaves a hidden `.tmp-*` folder that listing ignores and the next
save removes. On restore the leaf layout is checked against the template, then every file of
a part against the size and SHA-256 that `meta.json` lists for it (before orbax opens any of
them: a missing or damaged file is reported here, not as failing background reads inside orbax),
then the checksum against the restored bytes, so a truncated or edited checkpoint raises
`CheckpointError`, never loads wrong.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from auvjax.config import ConfigError, TrainConfig, run_config_from_dict
from auvjax.files import results
from auvjax.files.checkpoint_files import (
    CheckpointError,
    check_files,
    checksum,
    file_manifest,
    fsync_path,
    fsync_tree,
    leaf_layout,
    leaf_name,
)

CHECKPOINT_FOLDER = "checkpoints"
_MODEL_PATTERN = re.compile(r"^model_(\d+)$")
_FORMAT_VERSION = 1
STATE_PART = "state"  # a checkpoint's folder of every leaf that is not prunable
PRUNABLE_PART = "prunable"  # its folder of the leaves `prune` may delete once a newer checkpoint exists


def model_dir(run_dir: str, episodes: int) -> str:
    """Folder of `model <episodes>` in a run."""
    return os.path.join(run_dir, CHECKPOINT_FOLDER, f"model_{int(episodes)}")


def _check_run_dir(run_dir: str) -> None:
    if not os.path.isdir(run_dir):
        raise CheckpointError(f"run folder {run_dir!r} does not exist")


def list_models(run_dir: str) -> list[int]:
    """Sorted episode counts N of the complete checkpoints `model_<N>` of a run."""
    _check_run_dir(run_dir)
    folder = os.path.join(run_dir, CHECKPOINT_FOLDER)
    if not os.path.isdir(folder):
        return []
    return sorted(int(m.group(1)) for name in os.listdir(folder) if (m := _MODEL_PATTERN.match(name)))


def latest(run_dir: str) -> int | None:
    """N of the newest checkpoint of a run, or None if it has none yet."""
    models = list_models(run_dir)
    return models[-1] if models else None


def resolve(run_dir: str, model: int | None = None) -> int:
    """The N to load: `model` itself, the checkpoint saved for schedule milestone `model`, or the latest."""
    models = list_models(run_dir)
    if not models:
        raise CheckpointError(f"run folder {run_dir!r} has no checkpoints (no {CHECKPOINT_FOLDER}/model_<N>/)")
    if model is None:
        return models[-1]
    if int(model) in models:
        return int(model)
    for n in models:  # "model 1300" may have been saved a few episodes after the milestone
        meta_path = os.path.join(model_dir(run_dir, n), "meta.json")
        try:
            with open(meta_path) as f:
                if int(model) in json.load(f).get("milestones", []):
                    return n
        except (OSError, ValueError):
            continue
    raise CheckpointError(f"run folder {run_dir!r} has no model {model}; available models: "
                          f"{', '.join(map(str, models))}")


def _remove_stale_temporaries(folder: str) -> None:
    for name in os.listdir(folder):
        if name.startswith(".tmp-") or name.startswith(".old-"):
            shutil.rmtree(os.path.join(folder, name), ignore_errors=True)


def save(run_dir: str, state: Any, meta: dict[str, Any], config: dict[str, Any],
         prunable: tuple[str, ...] = ()) -> str:
    """Save `state` (any pytree of arrays) as model <meta['episodes_min']> atomically; returns its folder.

    `meta` is JSON-able and must hold `episodes_min` [episodes]; `config` is the run's config as
    `to_dict` gives it (written as the checkpoint's config.json). An existing `model_<N>` (the same
    N reached again by a later chunk) is replaced by the newer state; its milestones are kept.
    Leaves whose path starts with one of `prunable` (the trainer: its replay buffer) are stored in
    their own part, `prunable/`, which `prune` can later delete without touching the rest.
    """
    episodes = int(meta["episodes_min"])
    folder = os.path.join(run_dir, CHECKPOINT_FOLDER)
    os.makedirs(folder, exist_ok=True)
    _remove_stale_temporaries(folder)
    final = model_dir(run_dir, episodes)
    leaves = [np.asarray(leaf) for leaf in jax.tree.leaves(jax.device_get(state))]
    layout = leaf_layout(state)
    meta = dict(meta)
    if os.path.isdir(final):
        try:
            with open(os.path.join(final, "meta.json")) as f:
                old = json.load(f).get("milestones", [])
        except (OSError, ValueError):
            old = []
        meta["milestones"] = sorted(set(old) | set(meta.get("milestones", [])))
    parts = [PRUNABLE_PART if prunable and entry["path"].startswith(prunable) else STATE_PART for entry in layout]
    meta.update(format_version=_FORMAT_VERSION, leaves=layout, sha256=checksum(leaves),
                leaf_sha256=[checksum([leaf]) for leaf in leaves], leaf_parts=parts)
    tmp = tempfile.mkdtemp(dir=folder, prefix=f".tmp-model_{episodes}-")
    try:
        for part in sorted(set(parts)):
            checkpointer = ocp.StandardCheckpointer()  # orbax writes into its own temporary folder, then renames
            checkpointer.save(os.path.abspath(os.path.join(tmp, part)),
                              {leaf_name(i): leaf for i, leaf in enumerate(leaves) if parts[i] == part})
            checkpointer.wait_until_finished()
            checkpointer.close()
        meta["stored_files"] = {part: file_manifest(os.path.join(tmp, part)) for part in sorted(set(parts))}
        results.write_json_atomic(os.path.join(tmp, "config.json"), config)
        results.write_json_atomic(os.path.join(tmp, "meta.json"), meta)  # written last: its presence marks completion
        fsync_tree(tmp)
        if os.path.isdir(final):
            old = tempfile.mkdtemp(dir=folder, prefix=f".old-model_{episodes}-")
            os.rename(final, os.path.join(old, "model"))
            os.rename(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    fsync_path(folder)
    return final


def prune(run_dir: str, keep: int) -> list[int]:
    """Delete the `prunable/` part of every checkpoint older than model `keep`; returns the models pruned.

    meta.json is rewritten (atomically) before the part is deleted, so a kill in between leaves
    a checkpoint whose meta no longer lists the part: still loadable, never half-listed.
    """
    pruned = []
    for n in list_models(run_dir):
        part = os.path.join(model_dir(run_dir, n), PRUNABLE_PART)
        if n >= keep or not os.path.isdir(part):
            continue
        _, meta = load_meta(run_dir, n)
        meta["stored_files"] = {k: v for k, v in meta.get("stored_files", {}).items() if k != PRUNABLE_PART}
        meta["pruned"] = True
        results.write_json_atomic(os.path.join(model_dir(run_dir, n), "meta.json"), meta)
        shutil.rmtree(part)
        pruned.append(n)
    return pruned


def load_meta(run_dir: str, model: int | None = None) -> tuple[int, dict[str, Any]]:
    """(N, meta) of model `model` (None: the latest) of a run."""
    n = resolve(run_dir, model)
    path = os.path.join(model_dir(run_dir, n), "meta.json")
    try:
        with open(path) as f:
            meta = json.load(f)
    except (OSError, ValueError) as error:
        raise CheckpointError(f"checkpoint {model_dir(run_dir, n)!r} is incomplete or corrupt: "
                              f"cannot read meta.json ({error})") from error
    if meta.get("format_version") != _FORMAT_VERSION or "sha256" not in meta:
        raise CheckpointError(f"checkpoint {model_dir(run_dir, n)!r} is corrupt: meta.json lacks its format fields")
    return n, meta


def load_config(run_dir: str, model: int | None = None) -> TrainConfig:
    """The resolved TrainConfig stored with model `model` (None: the latest)."""
    n = resolve(run_dir, model)
    path = os.path.join(model_dir(run_dir, n), "config.json")
    try:
        with open(path) as f:
            data = json.load(f)
        return run_config_from_dict(data, where=path)
    except (OSError, ValueError) as error:
        if isinstance(error, ConfigError):
            raise
        raise CheckpointError(f"checkpoint {model_dir(run_dir, n)!r} is corrupt: cannot read config.json ({error})") \
            from error


def _checked_meta(run_dir: str, model: int | None, template_state: Any) -> tuple[str, dict[str, Any]]:
    """(folder, meta) of model `model`, after checking that its leaf layout fits `template_state`."""
    n, meta = load_meta(run_dir, model)
    folder = model_dir(run_dir, n)
    layout = leaf_layout(template_state)
    if meta["leaves"] != layout:
        mismatch = next((f"{b['path']}: stored {b['shape']} {b['dtype']}, expected {a['shape']} {a['dtype']}"
                         for a, b in zip(layout, meta["leaves"], strict=False) if a != b),  # lengths may differ
                        f"{len(meta['leaves'])} stored leaves, {len(layout)} expected")
        raise CheckpointError(f"checkpoint {folder!r} does not fit this config's state ({mismatch})")
    return folder, meta


def _read_leaves(folder: str, meta: dict[str, Any], leaves: dict[int, Any]) -> dict[int, np.ndarray]:
    """The stored arrays of the leaf indices in `leaves` (index -> template leaf), as numpy."""
    parts = meta.get("leaf_parts", [STATE_PART] * len(meta["leaves"]))
    read: dict[int, np.ndarray] = {}
    for part in sorted({parts[i] for i in leaves}):
        check_files(folder, meta, part)
        wanted = {i: leaf for i, leaf in leaves.items() if parts[i] == part}
        target = {leaf_name(i): np.zeros(np.shape(leaf), leaf.dtype) for i, leaf in wanted.items()}
        restore_args = jax.tree.map(lambda _: ocp.RestoreArgs(restore_type=np.ndarray), target)
        args = ocp.args.PyTreeRestore(item=target, restore_args=restore_args,
                                      partial_restore=len(wanted) < parts.count(part))
        checkpointer = ocp.PyTreeCheckpointer()
        try:
            restored = checkpointer.restore(os.path.abspath(os.path.join(folder, part)), args=args)
        except Exception as error:  # orbax/tensorstore raise many types for missing or truncated files
            raise CheckpointError(f"checkpoint {folder!r} is incomplete or corrupt: {type(error).__name__}: "
                                  f"{str(error).splitlines()[0] if str(error) else ''}") from error
        finally:
            checkpointer.close()
        read.update({i: np.asarray(restored[leaf_name(i)]) for i in wanted})
    return read


def _read_all_checked(folder: str, meta: dict[str, Any], leaves: list[Any]) -> dict[int, np.ndarray]:
    """Every stored array, checked against the checksum of the whole state."""
    read = _read_leaves(folder, meta, dict(enumerate(leaves)))
    if checksum([read[i] for i in range(len(leaves))]) != meta["sha256"]:
        raise CheckpointError(f"checkpoint {folder!r} is corrupt: its arrays do not match the stored checksum")
    return read


def restore(run_dir: str, model: int | None, template_state: Any) -> tuple[Any, dict[str, Any]]:
    """(state, meta) of model `model` (None: the latest), shaped like `template_state` (arrays or ShapeDtypeStructs).

    Raises CheckpointError naming the problem: no run folder, no such model (listing the available
    ones), a layout that does not fit the template, or missing/corrupt files (checksum mismatch).
    """
    folder, meta = _checked_meta(run_dir, model, template_state)
    leaves, treedef = jax.tree.flatten(template_state)
    read = _read_all_checked(folder, meta, leaves)
    return jax.tree.unflatten(treedef, [jax.numpy.asarray(read[i]) for i in range(len(leaves))]), meta


def restore_part(run_dir: str, model: int | None, template_state: Any,
                 prefixes: tuple[str, ...]) -> tuple[Any, dict[str, Any]]:
    """`restore`, reading only the leaves whose path starts with one of `prefixes` (e.g. ".sac.params").

    Returns the template's structure with those leaves restored and every other leaf None. Each
    leaf read is checked against its own stored checksum. Checkpoints saved before per-leaf
    checksums existed are read whole (and checked whole) instead.
    """
    folder, meta = _checked_meta(run_dir, model, template_state)
    leaves, treedef = jax.tree.flatten(template_state)
    wanted = {i: leaf for i, (entry, leaf) in enumerate(zip(meta["leaves"], leaves, strict=True))
              if entry["path"].startswith(prefixes)}
    if not wanted:
        raise ValueError(f"no leaf of the checkpointed state starts with any of {prefixes}")
    if "leaf_sha256" in meta:
        read = _read_leaves(folder, meta, wanted)
        for i, array in read.items():
            if checksum([array]) != meta["leaf_sha256"][i]:
                raise CheckpointError(f"checkpoint {folder!r} is corrupt: {meta['leaves'][i]['path']} does not "
                                      f"match its stored checksum")
    else:
        read = _read_all_checked(folder, meta, leaves)
    return jax.tree.unflatten(treedef, [jax.numpy.asarray(read[i]) if i in wanted else None
                                        for i in range(len(leaves))]), meta
