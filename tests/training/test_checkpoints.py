"""Checkpoints of a training: exact round trips, partial restores, what each model keeps, and missing, corrupt or
mismatched ones refused."""

import dataclasses
import json
import os
import re
import shutil
from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import pytest
from tiny_run import template_of

from auvjax.config import to_dict
from auvjax.files import checkpoints

pytestmark = pytest.mark.slow  # whole train.py runs (the session's `full_run` trains one: conftest.py)


def test_checkpoint__save_restore_round_trip_is_exact(full_run, tmp_path):
    config, summary = full_run
    state = jax.tree.map(lambda leaf: leaf + 1 if jnp.issubdtype(leaf.dtype, jnp.floating) else leaf, summary["state"])
    path = checkpoints.save(str(tmp_path), state, {"episodes_min": 7, "seeds": [0, 1]}, to_dict(config))
    assert path.endswith("model_7") and not [name for name in os.listdir(tmp_path / "checkpoints") if name != "model_7"]
    restored, meta = checkpoints.restore(str(tmp_path), 7, template_of(config))
    chex.assert_trees_all_equal(restored, state)
    assert jax.tree.structure(restored) == jax.tree.structure(state) and meta["seeds"] == [0, 1]
    assert restored.key.dtype == jnp.uint32 and restored.buffer.is_full.dtype == jnp.bool_


def test_checkpoint__restore_part_reads_only_the_named_leaves_and_checks_each(full_run, tmp_path):
    config, summary = full_run
    state = jax.tree.map(lambda leaf: leaf + 1 if jnp.issubdtype(leaf.dtype, jnp.floating) else leaf, summary["state"])
    folder = Path(checkpoints.save(str(tmp_path), state, {"episodes_min": 7, "seeds": [0, 1]}, to_dict(config)))
    prefixes = (".sac.params.policy", ".sac.batch_stats.policy")
    part, _ = checkpoints.restore_part(str(tmp_path), 7, template_of(config), prefixes)
    chex.assert_trees_all_equal(part.sac.params.policy, state.sac.params.policy)
    assert part.buffer.storage.obs is None and part.sac.params.q["hidden_0"]["kernel"] is None
    meta = json.loads((folder / "meta.json").read_text())
    with pytest.raises(ValueError, match="no leaf"):
        checkpoints.restore_part(str(tmp_path), 7, template_of(config), (".nothing",))
    # A policy leaf whose bytes do not match its own checksum.
    index = next(i for i, entry in enumerate(meta["leaves"]) if entry["path"].startswith(".sac.params.policy"))
    edited = dict(meta, leaf_sha256=[("0" * 64 if i == index else h) for i, h in enumerate(meta["leaf_sha256"])])
    (folder / "meta.json").write_text(json.dumps(edited))
    with pytest.raises(checkpoints.CheckpointError, match=r"corrupt: \.sac\.params\.policy"):
        checkpoints.restore_part(str(tmp_path), 7, template_of(config), prefixes)
    # A checkpoint from before per-leaf checksums is read (and checked) whole.
    (folder / "meta.json").write_text(json.dumps({k: v for k, v in meta.items() if k != "leaf_sha256"}))
    old, _ = checkpoints.restore_part(str(tmp_path), 7, template_of(config), prefixes)
    chex.assert_trees_all_equal(old.sac.params.policy, state.sac.params.policy)
    assert old.buffer.storage.obs is None


def test_checkpoint__only_the_latest_keeps_the_replay_buffer_older_models_keep_their_networks(full_run):
    config, summary = full_run
    models = summary["models"]
    assert len(models) >= 2
    template = template_of(config)
    for n in models[:-1]:
        folder = Path(checkpoints.model_dir(config.out_dir, n))
        assert (folder / "state").is_dir() and not (folder / "prunable").exists()
        assert json.loads((folder / "meta.json").read_text())["pruned"] is True
        with pytest.raises(checkpoints.CheckpointError, match="no longer holds its prunable/ part"):
            checkpoints.restore(config.out_dir, n, template)
        part, _ = checkpoints.restore_part(config.out_dir, n, template, (".sac.params.policy",))
        assert part.sac.params.policy["hidden_0"]["kernel"].shape[0] == config.num_seeds
    latest = Path(checkpoints.model_dir(config.out_dir, models[-1]))
    assert (latest / "prunable").is_dir()
    restored, _ = checkpoints.restore(config.out_dir, models[-1], template)
    chex.assert_trees_all_equal(restored.buffer, summary["state"].buffer)
    meta = json.loads((latest / "meta.json").read_text())  # the prunable part is the replay buffer, all of it
    assert [entry["path"].startswith(".buffer") for entry in meta["leaves"]] == \
        [part == "prunable" for part in meta["leaf_parts"]]


def test_checkpoint__missing_run_dir_and_missing_model_are_clear_errors(full_run, tmp_path):
    config, _ = full_run
    with pytest.raises(checkpoints.CheckpointError, match="does not exist"):
        checkpoints.restore(str(tmp_path / "nowhere"), None, template_of(config))
    with pytest.raises(checkpoints.CheckpointError, match="no checkpoints"):
        checkpoints.latest(str(tmp_path)) or checkpoints.resolve(str(tmp_path))
    models = ", ".join(map(str, checkpoints.list_models(config.out_dir)))
    with pytest.raises(checkpoints.CheckpointError, match=re.escape(f"no model 7; available models: {models}")):
        checkpoints.restore(config.out_dir, 7, template_of(config))


def test_checkpoint__corrupt_partial_or_mismatched_checkpoints_never_load(full_run, tmp_path):
    config, _ = full_run
    n = checkpoints.latest(config.out_dir)
    template = template_of(config)

    def copy():
        run = tmp_path / f"run{len(os.listdir(tmp_path))}"
        shutil.copytree(checkpoints.model_dir(config.out_dir, n), checkpoints.model_dir(str(run), n))
        return str(run), Path(checkpoints.model_dir(str(run), n))

    run, folder = copy()  # a data file cut short
    data = max((p for p in (folder / "state").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(checkpoints.CheckpointError, match=r"corrupt: state/.* has \d+ bytes, \d+ were written"):
        checkpoints.restore(run, n, template)
    run, folder = copy()  # a data file deleted
    for path in (folder / "state").rglob("manifest.ocdbt"):
        path.unlink()
    with pytest.raises(checkpoints.CheckpointError, match=r"incomplete or corrupt: state/.*manifest.ocdbt is missing"):
        checkpoints.restore(run, n, template)
    run, folder = copy()  # bytes flipped in place (same size): only the checksum can tell
    data = max((p for p in (folder / "state").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))
    with pytest.raises(checkpoints.CheckpointError, match=r"corrupt: state/.* does not match its stored SHA-256"):
        checkpoints.restore(run, n, template)
    with pytest.raises(checkpoints.CheckpointError, match="does not match its stored SHA-256"):  # the actor alone too
        checkpoints.restore_part(run, n, template, (".sac.params.policy",))
    run, folder = copy()  # meta.json missing
    (folder / "meta.json").unlink()
    with pytest.raises(checkpoints.CheckpointError, match="incomplete or corrupt"):
        checkpoints.restore(run, n, template)
    other = template_of(dataclasses.replace(config, sac=dataclasses.replace(config.sac, hidden_sizes=(8, 8))))
    with pytest.raises(checkpoints.CheckpointError, match="does not fit"):
        checkpoints.restore(config.out_dir, n, other)
    # A save killed before its rename leaves only a hidden temporary folder: never listed, removed by the next save.
    stale = Path(config.out_dir, "checkpoints", f".tmp-model_{n + 5}-x")
    stale.mkdir()
    assert checkpoints.list_models(config.out_dir)[-1] == n
