"""train.py and auvjax.training.loop/checkpoints: exact resume, atomic checkpoints, run folder, evaluate --model."""

import csv
import dataclasses
import errno
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import matplotlib.image
import numpy as np
import pytest

from auvjax import rollout
from auvjax.config import (
    FIELD_ROLES,
    ConfigError,
    EnvConfig,
    EvalConfig,
    SacConfig,
    TrainConfig,
    from_dict,
    load_yaml,
    members,
    program_key,
    resumable_fields,
)
from auvjax.evaluation import controllers, episodes, selection
from auvjax.files import checkpoints
from auvjax.task.env import make_env_params
from auvjax.training import compile_cache, loop, report, run_files

# Whole train.py runs (the module fixture trains one): the slow path, which CI runs (--runslow).
pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Two seeds, two envs, 10-step episodes, 10 iterations per chunk: about two episodes per seed per chunk.
TINY = TrainConfig(
    num_seeds=2, num_envs=2, updates_per_iteration=1, learning_starts=32, random_steps=32, total_episodes=20,
    iterations_per_chunk=10, checkpoint_episodes=(6, 12), resume=False, validation_episodes=4,
    env=EnvConfig(max_steps=10),
    sac=SacConfig(hidden_sizes=(16, 16), batch_size=32, buffer_size=512),
)


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    config = dataclasses.replace(TINY, out_dir=str(tmp_path_factory.mktemp("full") / "run"))
    return config, loop.run_training(config, progress=False, log=lambda message: None)


def template_of(config):
    compiled = loop.compiled_trainer(config)
    return jax.eval_shape(compiled.init, jnp.arange(config.num_seeds))


def test_resume__a_run_stopped_and_resumed_equals_the_uninterrupted_run(full_run, tmp_path):
    config, full = full_run
    part = dataclasses.replace(config, out_dir=str(tmp_path / "part"))
    # Chunk 4 is no checkpoint of the schedule (chunk 3 is model 6): the stop makes an extra one.
    stopped = loop.run_training(part, progress=False, stop_after_chunks=4, log=lambda message: None)
    assert not stopped["finished"] and stopped["chunks"] == 4 and min(stopped["episodes"]) < TINY.total_episodes
    stop_model, meta = checkpoints.load_meta(part.out_dir)
    assert meta["chunk"] == 4 and stop_model not in full["models"]  # the stop saved its state
    # Its validation is provisional: its rows are in validation.csv but not in the size its meta records.
    assert [int(row["model"]) for row in read_rows(Path(part.out_dir, "validation.csv"))][-2:] == [stop_model] * 2
    assert Path(part.out_dir, "validation.csv").stat().st_size > meta["files"]["validation.csv"]["bytes"]
    assert stopped["validation"]["best"][0]["model"] in stopped["models"]
    # A crash after a chunk's rows were appended but before its checkpoint: resume cuts them off.
    for name in ("episodes.csv", "losses.csv", "validation.csv"):
        with open(Path(part.out_dir, name), "a") as f:
            f.write("0,999,1.0,10,0,timeout,4,80\n")
    resumed = loop.run_training(dataclasses.replace(part, resume=True), progress=False, log=lambda message: None)
    assert resumed["finished"] and resumed["chunks"] == full["chunks"]
    chex.assert_trees_all_equal(resumed["state"], full["state"])  # params, optimisers, buffer, envs, keys, counters
    for name in ("episodes.csv", "losses.csv"):
        assert Path(part.out_dir, name).read_bytes() == Path(config.out_dir, name).read_bytes(), name
    # validation.csv too, but for the wall clock, which a resume cannot reproduce.
    without_clock = lambda path: [{k: v for k, v in row.items() if k != "wall_time_s"} for row in read_rows(path)]
    assert without_clock(Path(part.out_dir, "validation.csv")) == without_clock(Path(config.out_dir, "validation.csv"))
    assert Path(part.out_dir, "validation_pid.json").read_text() != ""
    best_pairs = zip(full["validation"]["best"], resumed["validation"]["best"], strict=True)
    assert resumed["validation"]["best"] == [{**b, "row": {**b["row"], "wall_time_s": r["row"]["wall_time_s"]}}
                                             for b, r in best_pairs]
    assert resumed["successes_per_100"] == full["successes_per_100"]
    assert resumed["env_steps"] == full["env_steps"] and resumed["grad_steps"] == full["grad_steps"]


def test_run__max_minutes_stops_after_the_running_chunk_with_a_checkpoint_and_exit_0(
        load_script, full_run, tmp_path, capsys):
    config, full = full_run
    limited = dataclasses.replace(config, out_dir=str(tmp_path / "limited"), max_minutes=1e-6)
    code = load_script("train.py").main(["--config", str(REPO / "configs" / "train_smoke.yaml"), "--seeds", "2",
                                          "--max-minutes", "1e-6", "--out-dir", limited.out_dir])
    summary = json.loads(Path(limited.out_dir, "summary.json").read_text())
    assert code == 0 and not summary["finished"] and summary["stopped_by_time_limit"] and summary["chunks"] == 1
    assert checkpoints.list_models(limited.out_dir) == summary["models"] and summary["models"]
    assert "time limit of 1e-06 min reached" in capsys.readouterr().out  # logged through tqdm.write
    with pytest.raises(ConfigError, match="max_minutes"):
        dataclasses.replace(config, max_minutes=0.0)


def _tensorboard_scalars(run_dir, seed):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(Path(run_dir, "tensorboard", f"seed_{seed}")))
    accumulator.Reload()
    return accumulator


def test_tensorboard__event_files_hold_the_csv_numbers_and_a_resume_drops_what_came_after_its_checkpoint(
        full_run, tmp_path):
    from auvjax.training.tensorboard import TensorBoardLog

    config, full = full_run
    run = dataclasses.replace(config, out_dir=str(tmp_path / "tb"), tensorboard=True)
    loop.run_training(run, progress=False, stop_after_chunks=4, log=lambda message: None)
    _, meta = checkpoints.load_meta(run.out_dir)
    # What a command killed after its checkpoint would have logged: purged by the resume.
    stray = TensorBoardLog(run.out_dir, members(run))  # TINY: seeds 0 and 1
    stray.episodes([{"member": 0, "seed": 0, "return": 12345.0, "length": 3, "cause": "success",
                     "env_steps": meta["env_steps"][0] + 2}])
    stray.close()
    loop.run_training(dataclasses.replace(run, resume=True), progress=False, log=lambda message: None)
    episodes = [row for row in read_rows(Path(run.out_dir, "episodes.csv")) if row["seed"] == "0"]
    assert Path(run.out_dir, "episodes.csv").read_bytes() == Path(config.out_dir, "episodes.csv").read_bytes()
    events = _tensorboard_scalars(run.out_dir, 0)
    returns = events.Scalars("episode/return")
    assert [e.step for e in returns] == [int(row["env_steps"]) for row in episodes]
    np.testing.assert_allclose([e.value for e in returns], [float(row["return"]) for row in episodes], rtol=1e-6)
    assert 12345.0 not in [e.value for e in returns]
    successes = [e.value for e in events.Scalars("episode/success")]
    assert successes == [float(row["cause"] == "success") for row in episodes]
    # Validation: every kept row of validation.csv (the stop's provisional one is not logged), and the PID's line.
    validation_rows = [row for row in read_rows(Path(run.out_dir, "validation.csv")) if row["seed"] == "0"]
    logged = events.Scalars("validation/success")
    assert [e.step for e in logged] == [int(row["env_steps"]) for row in validation_rows]
    assert [e.value for e in logged] == pytest.approx([float(row["success"]) for row in validation_rows])
    pid = json.loads(Path(run.out_dir, "validation_pid.json").read_text())["row"]
    assert [e.value for e in events.Scalars("validation/pid_success")] == pytest.approx([pid["success"]] * len(logged))
    losses = [row for row in read_rows(Path(run.out_dir, "losses.csv")) if row["seed"] == "0" and row["q_loss"]]
    assert [e.value for e in events.Scalars("loss/q_loss")] == pytest.approx([float(r["q_loss"]) for r in losses])
    assert len(events.Scalars("rate/updates_per_s")) == full["chunks"]
    assert "config" in events.Tags()["tensors"] or "config/text_summary" in events.Tags()["tensors"]
    assert set(os.listdir(Path(run.out_dir, "tensorboard"))) == {"seed_0", "seed_1"}


def test_run__two_seeds_write_every_file_and_the_counts_add_up(full_run):
    config, summary = full_run
    out = Path(config.out_dir)
    assert {"config.json", "versions.json", "episodes.csv", "losses.csv", "summary.json", "figures",
            "checkpoints"} <= set(os.listdir(out))
    assert load_yaml(TrainConfig, str(out / "config.json")) == config  # the resolved config, reloadable
    assert json.loads((out / "versions.json").read_text())["orbax-checkpoint"] is not None
    rows = read_rows(out / "episodes.csv")
    for s, seed in enumerate(summary["seeds"]):
        mine = [row for row in rows if int(row["member"]) == s]
        assert {int(row["seed"]) for row in mine} == {seed}
        assert [int(row["episode"]) for row in mine] == list(range(summary["episodes"][s]))
        assert summary["episodes"][s] >= TINY.total_episodes
        assert all(1 <= int(row["length"]) <= 10 for row in mine)
        assert all(row["cause"] in ("success", "collision", "diverged", "timeout") for row in mine)
        assert all((row["cause"] == "timeout") == (int(row["length"]) == 10) for row in mine)
    steps = summary["chunks"] * TINY.iterations_per_chunk * TINY.num_envs
    assert summary["env_steps"] == [steps, steps]
    losses = read_rows(out / "losses.csv")
    assert len(losses) == 2 * summary["chunks"] and losses[-1]["grad_steps"] == str(summary["grad_steps"][1])
    learned = [row for row in losses if row["q_loss"] != ""]
    assert learned and all(np.isfinite(float(row["q_loss"])) and float(row["q_loss"]) > 0 for row in learned)
    assert learned[0]["seed"] != learned[1]["seed"] and learned[0]["q_loss"] != learned[1]["q_loss"]
    written = json.loads((out / "summary.json").read_text())
    assert written["models"] == checkpoints.list_models(config.out_dir) == summary["models"]
    assert written["successes_per_100"] == [[], []] and written["finished"]


def test_run__every_checkpoint_is_validated_for_every_seed_and_the_summary_names_the_best(full_run):
    config, summary = full_run
    out = Path(config.out_dir)
    rows = read_rows(out / "validation.csv")
    assert list(rows[0]) == list(selection.VALIDATION_FIELDS)
    models = checkpoints.list_models(config.out_dir)
    assert [(int(row["model"]), int(row["member"]), int(row["seed"])) for row in rows] == [
        (n, member, seed) for n in models for member, seed in enumerate((0, 1))]
    for row in rows:
        meta = checkpoints.load_meta(config.out_dir, int(row["model"]))[1]
        s = int(row["member"])
        assert (int(row["env_steps"]), int(row["grad_steps"])) == (meta["env_steps"][s], meta["grad_steps"][s])
        rates = [float(row[name]) for name in ("success", "collision", "diverged", "timeout")]
        assert sum(rates) == pytest.approx(100.0) and all(r % 25 == 0 for r in rates)  # counts of 4 episodes
        assert 1 <= float(row["mean_steps"]) <= 10 and float(row["mean_sum_u"]) > 0
        assert 0 < float(row["wall_time_s"]) <= summary["wall_time_s"]
    assert len({row["mean_sum_u"] for row in rows}) == len(rows)  # each model and seed its own policy
    pid = json.loads((out / "validation_pid.json").read_text())
    assert pid["episodes"] == 4 and sum(pid["row"][k] for k in ("success", "collision", "diverged", "timeout")) == 100
    written = json.loads((out / "summary.json").read_text())
    parsed = selection.read_rows(str(out / "validation.csv"))
    for s, seed in enumerate((0, 1)):
        mine = [row for row in parsed if row["seed"] == seed]
        # The rule by hand: most successes, then the least sum ||u||, then the earliest model.
        expected = sorted(mine, key=lambda row: (-row["success"], row["mean_sum_u"], row["model"]))[0]
        assert written["validation"]["best"][s] == {"member": s, "seed": seed, "setting": {},
                                                    "model": expected["model"], "row": expected}
    assert written["validation"]["pid"] == pid["row"] and "ties broken" in written["validation"]["rule"]
    assert 0 < written["validation_s"] < written["wall_time_s"]
    assert written["validation_share"] == pytest.approx(written["validation_s"] / written["wall_time_s"])
    assert written["compile_s"] >= 0 and written["validation_compile_s"] >= 0


def test_run__figures_are_the_five_training_curves_as_pngs(full_run):
    config, summary = full_run
    figures = sorted(os.listdir(Path(config.out_dir, "figures")))
    assert figures == sorted(f"{name}.png" for name in report.TRAINING_FIGURES)
    for name in figures:
        path = Path(config.out_dir, "figures", name)
        assert path.read_bytes()[:8] == PNG_SIGNATURE
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 200 and np.std(image[..., :3]) > 0.01


def test_run__checkpoints_follow_the_schedule_and_the_end(full_run):
    config, summary = full_run
    models = checkpoints.list_models(config.out_dir)
    metas = {n: checkpoints.load_meta(config.out_dir, n)[1] for n in models}
    # One checkpoint at the first chunk boundary after 6 and after 12 episodes (min over seeds), one at the end.
    assert len(models) == 3 and models[0] >= 6 and models[1] >= 12 and models[2] == min(summary["episodes"])
    assert metas[models[0]]["milestones"] == [6] and metas[models[1]]["milestones"] == [12]
    assert all(metas[n]["episodes_min"] == n == min(metas[n]["episodes"]) for n in models)
    assert checkpoints.resolve(config.out_dir, 12) == models[1]  # "model 12" names the milestone's checkpoint
    assert checkpoints.latest(config.out_dir) == models[-1]
    assert checkpoints.load_config(config.out_dir, models[0]) == config


def test_checkpoint__save_restore_round_trip_is_exact(full_run, tmp_path):
    config, summary = full_run
    state = jax.tree.map(lambda leaf: leaf + 1 if jnp.issubdtype(leaf.dtype, jnp.floating) else leaf, summary["state"])
    path = checkpoints.save(str(tmp_path), state, {"episodes_min": 7, "seeds": [0, 1]}, config)
    assert path.endswith("model_7") and not [name for name in os.listdir(tmp_path / "checkpoints") if name != "model_7"]
    restored, meta = checkpoints.restore(str(tmp_path), 7, template_of(config))
    chex.assert_trees_all_equal(restored, state)
    assert jax.tree.structure(restored) == jax.tree.structure(state) and meta["seeds"] == [0, 1]
    assert restored.key.dtype == jnp.uint32 and restored.buffer.is_full.dtype == jnp.bool_


def test_checkpoint__restore_part_reads_only_the_named_leaves_and_checks_each(full_run, tmp_path):
    config, summary = full_run
    state = jax.tree.map(lambda leaf: leaf + 1 if jnp.issubdtype(leaf.dtype, jnp.floating) else leaf, summary["state"])
    folder = Path(checkpoints.save(str(tmp_path), state, {"episodes_min": 7, "seeds": [0, 1]}, config))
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


def test_run_dir__evaluate_into_a_training_run_and_train_into_an_evaluation_are_refused_unchanged(load_script, full_run,
                                                                                                    tmp_path, capsys):
    config, _ = full_run
    before = {p: p.read_bytes() for p in Path(config.out_dir).rglob("*") if p.is_file()}
    with pytest.raises(SystemExit) as exit_:
        load_script("evaluate.py").main(["--model", config.out_dir, "--episodes", "2", "--out-dir", config.out_dir])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "holds a training run" in err and "\n" not in err
    assert {p: p.read_bytes() for p in Path(config.out_dir).rglob("*") if p.is_file()} == before
    evaluation_dir = tmp_path / "eval"
    evaluation_dir.mkdir()
    (evaluation_dir / ".auvjax-run").write_text("evaluation\n")
    with pytest.raises(ConfigError, match="holds an evaluation run; a training run writes only into its own folder"):
        loop.run_training(dataclasses.replace(config, out_dir=str(evaluation_dir)), progress=False,
                              log=lambda message: None)
    assert os.listdir(evaluation_dir) == [".auvjax-run"]


def test_run__non_finite_training_stops_naming_the_chunk_and_seed_and_keeps_the_last_checkpoint(
        load_script, tmp_path, capsys):
    # Member 1's Adam steps of 1e30 overflow its networks in its first learning chunk (after model 6).
    out = tmp_path / "nan"
    code = None
    with pytest.raises(SystemExit) as exit_:
        load_script("train.py").main(["--config", str(REPO / "configs" / "train_smoke.yaml"), "--seeds", "1",
                                      "--num-envs", "2", "--learning-starts", "160", "--iterations-per-chunk", "10",
                                      "--checkpoint-episodes", "6", "--grid", "sac.learning_rate=3e-4,1e30",
                                      "--out-dir", str(out)])
        code = 0
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar: the one-line error
    assert code is None and exit_.value.code == 1 and err.startswith("error: training stopped: ")
    failed = int(re.search(r"in chunk (\d+)", err).group(1))
    # non-finite numbers, or finite ones beyond any return the rewards give (the chunk that gets there first)
    assert re.search(r"(non-finite .*q_loss.* of seed 0, sac.learning_rate=1e\+30|blown-up losses of seed 0, "
                     r"sac.learning_rate=1e\+30 \(.*\)) in chunk \d+ .*the last checkpoint, model 6, is intact", err)
    assert checkpoints.list_models(str(out)) == [6]
    model, meta = checkpoints.load_meta(str(out))
    assert model == 6 and meta["chunk"] < failed
    assert max(int(row["chunk"]) for row in read_rows(out / "episodes.csv")) == failed - 1  # nothing of that chunk
    assert max(int(row["chunk"]) for row in read_rows(out / "losses.csv")) == failed - 1
    evaluated = controllers.load_sac_controller(EvalConfig(model=f"{out}:6", member=1),
                                                make_env_params(EnvConfig()))
    chex.assert_tree_all_finite(evaluated[0].params)  # the last good checkpoint loads, finite


def test_run__a_run_that_failed_before_its_first_checkpoint_does_not_block_a_plain_rerun(full_run, tmp_path):
    config, _ = full_run
    out = str(tmp_path / "early")
    diverging = dataclasses.replace(config, out_dir=out, sac=dataclasses.replace(config.sac, learning_rate=1e30))
    with pytest.raises(loop.TrainingDivergedError, match="no checkpoint was written yet"):
        loop.run_training(diverging, progress=False, log=lambda message: None)
    assert checkpoints.list_models(out) == [] and Path(out, "episodes.csv").exists()
    messages = []
    rerun = loop.run_training(dataclasses.replace(config, out_dir=out), progress=False, stop_after_chunks=1,
                                  log=messages.append)
    assert rerun["chunks"] == 1 and any("starting it from scratch" in m for m in messages)
    assert {int(row["chunk"]) for row in read_rows(Path(out, "episodes.csv"))} == {1}  # the failed run's rows are gone


def test_run__a_second_train_py_on_a_folder_being_written_is_refused(full_run, tmp_path):
    import fcntl

    config, _ = full_run
    out = tmp_path / "busy"
    out.mkdir()
    with open(out / run_files.LOCK_FILE, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running train.py holds it
        with pytest.raises(ConfigError, match="another train.py is writing"):
            loop.run_training(dataclasses.replace(config, out_dir=str(out)), progress=False,
                                  log=lambda message: None)
    assert sorted(os.listdir(out)) == [".auvjax-run", run_files.LOCK_FILE]  # nothing else was written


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


def test_resume__changing_the_run_config_is_refused_and_a_used_folder_needs_resume(full_run):
    config, _ = full_run
    with pytest.raises(ConfigError, match=r"num_envs \(2 -> 4\)"):
        loop.check_resume_config(config, dataclasses.replace(config, num_envs=4))
    with pytest.raises(ConfigError, match="learning_rate"):
        loop.check_resume_config(config, dataclasses.replace(config, sac=dataclasses.replace(config.sac,
                                                                                                 learning_rate=1.0)))
    loop.check_resume_config(config, dataclasses.replace(config, total_episodes=99, resume=True))
    with pytest.raises(ConfigError, match="already holds a training run"):
        loop.run_training(config, progress=False, log=lambda message: None)
    # --resume reads the stored config as defaults: only the flags given change it.
    resumed = loop.parse_train_config(["--resume", "--out-dir", config.out_dir, "--total-episodes", "30"])
    assert resumed == dataclasses.replace(config, resume=True, total_episodes=30)


def test_resume__checks_every_metric_file_before_it_cuts_any_back(full_run, tmp_path):
    config, _ = full_run
    copy = tmp_path / "copy"
    shutil.copytree(config.out_dir, copy)
    losses = copy / "losses.csv"
    losses.write_bytes(losses.read_bytes()[:40])  # shorter than the latest checkpoint recorded
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    resumed = dataclasses.replace(config, out_dir=str(copy), resume=True)
    with pytest.raises(checkpoints.CheckpointError, match="losses.csv is missing or shorter than the checkpoint"):
        loop.run_training(resumed, progress=False, log=lambda message: None)
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before  # episodes.csv not cut either


def test_config__every_train_field_has_a_role_and_run_fields_share_the_compiled_program():
    roles = {f.name: f.metadata.get("role") for f in dataclasses.fields(TrainConfig)}
    assert all(role in FIELD_ROLES for role in roles.values()), roles
    assert resumable_fields() == ("total_episodes", "checkpoint_episodes", "max_minutes", "out_dir", "resume",
                                  "check_resources", "tensorboard")
    # Every field that is not of role "program" changed at once: the same compiled programs.
    run_only = dataclasses.replace(TINY, seed=7, num_seeds=3, grid=("sac.alpha=0.1,0.2,0.3", "sac.tau=0.01"),
                                   validation_episodes=9, validation_seed=5,
                                   total_episodes=99, checkpoint_episodes=(), max_minutes=1.5, out_dir="elsewhere",
                                   resume=True, check_resources=False, tensorboard=True)
    assert {name for name in roles if getattr(run_only, name) != getattr(TINY, name)} == {
        name for name, role in roles.items() if role != "program"}
    assert program_key(run_only) == program_key(TINY)
    assert loop.compiled_trainer(run_only) is loop.compiled_trainer(TINY)
    for changed in (dataclasses.replace(TINY, num_envs=3), dataclasses.replace(TINY, env=EnvConfig(max_steps=11))):
        assert program_key(changed) != program_key(TINY)


def test_cli__flags_without_prefixes_seeds_alias_and_presets():
    config = loop.parse_train_config(["--config", str(REPO / "configs" / "train_smoke.yaml"), "--seeds", "3",
                                          "--learning-rate", "0.001", "--observation", "no_euler", "--task", "hard"])
    assert config.num_seeds == 3 and config.sac.learning_rate == 0.001 and config.env.task == "hard"
    assert config.env.observation == "no_euler" and config.num_envs == 4  # the rest from the preset
    assert load_yaml(TrainConfig, str(REPO / "configs" / "train.yaml")) == TrainConfig()
    names = [f.name for cls in (TrainConfig, EnvConfig, SacConfig) for f in dataclasses.fields(cls)]
    assert len(names) == len(set(names))  # no clashes, so no prefixes are needed
    assert run_files.successes_per_block([1] * 150 + [0] * 50 + [1] * 99) == [100, 50]


def test_config__a_grid_gives_settings_times_seeds_members_setting_major():
    config = loop.parse_train_config(["--seeds", "2", "--seed", "5", "--grid", "sac.alpha=0.01,0.1",
                                          "env.energy_weight=0,0.001,0.003"])
    found = members(config)
    assert [(m.index, m.seed) for m in found] == [(i, 5 + i % 2) for i in range(12)]
    assert [m.setting for m in found[::2]] == [{"sac.alpha": a, "env.energy_weight": w}
                                               for a in (0.01, 0.1) for w in (0.0, 0.001, 0.003)]
    assert found[3].label == "seed 6, sac.alpha=0.01 env.energy_weight=0.001"
    assert found[3].config == dataclasses.replace(
        config, seed=6, num_seeds=1, grid=(), sac=dataclasses.replace(config.sac, alpha=0.01),
        env=dataclasses.replace(config.env, energy_weight=0.001))
    stacked = compile_cache.stacked_member_params(found)
    np.testing.assert_allclose(np.asarray(stacked.sac.alpha), [0.01] * 6 + [0.1] * 6)
    np.testing.assert_allclose(np.asarray(stacked.env["energy_weight"]), [0, 0, 0.001, 0.001, 0.003, 0.003] * 2)
    np.testing.assert_allclose(np.asarray(stacked.sac.learning_rate), [3e-4] * 12)  # the config's own elsewhere
    # Without a grid the members are the seeds, as before.
    assert [(m.index, m.seed, m.setting, m.label) for m in members(TrainConfig(num_seeds=3, seed=2))] == [
        (i, 2 + i, {}, f"seed {2 + i}") for i in range(3)]
    # The retired per-seed lists: an old run's empty ones still load, given ones are a clear error.
    assert from_dict(TrainConfig, {"alpha_per_seed": [], "learning_rate_per_seed": []}) == TrainConfig()
    with pytest.raises(ConfigError, match="alpha_per_seed .* is no longer supported.*sac.alpha=V1,V2"):
        from_dict(TrainConfig, {"num_seeds": 2, "alpha_per_seed": [0.1, 0.2]}, where="config.json")


def test_cli__help_lists_the_options():
    completed = subprocess.run([sys.executable, str(REPO / "train.py"), "--help"], capture_output=True, text=True,
                               cwd=REPO, env={**os.environ, "COLUMNS": "200"}, timeout=120)
    assert completed.returncode == 0, completed.stderr
    for flag in ("--seeds", "--num-seeds", "--num-envs", "--total-episodes", "--out-dir", "--resume", "--config",
                 "--observation", "--task", "--learning-rate", "--checkpoint-episodes", "--batch-norm"):
        assert re.search(rf"{flag}(?![\w-])", completed.stdout), flag
    assert "Stop after this many completed episodes" in completed.stdout


def test_evaluate__model_runs_sac_against_pid_on_paired_episodes(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    n = checkpoints.list_models(config.out_dir)[1]
    out = tmp_path / "eval"
    code = load_script("evaluate.py").main(["--model", f"{config.out_dir}:{n}", "--model-seed", "1", "--episodes",
                                            "3", "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    header = next(line for line in printed.splitlines() if line.startswith("metric"))
    assert re.fullmatch(r"metric\s+\|\s+PID \|\s+SAC", header)  # the two-column table
    written = json.loads((out / "metrics.json").read_text())
    assert list(written) == ["PID", "SAC"] and written["SAC"]["episodes"] == 3
    assert json.loads((out / "sac_model.json").read_text())["model"] == n
    assert json.loads((out / "config.json").read_text())["env"]["max_steps"] == 10  # the training env by default
    rows = read_rows(out / "episodes.csv")
    by = {label: [[row[f"waypoint_{a}_m"] for a in "xyz"] for row in rows if row["controller"] == label]
          for label in ("PID", "SAC")}
    assert len(by["PID"]) == 3 and by["PID"] == by["SAC"]  # paired: identical waypoints
    assert len([name for name in os.listdir(out) if name.endswith(".png")]) == 4


def test_evaluate__sac_actor_is_deterministic_by_default_and_samples_with_stochastic(full_run):
    config, _ = full_run
    eval_config = EvalConfig(model=f"{config.out_dir}:latest", episodes=2, env=config.env)
    env_params = make_env_params(config.env)
    keys = rollout.episode_keys(0, 2)
    records = {}
    for stochastic in (False, True):
        sac, source = controllers.load_sac_controller(dataclasses.replace(eval_config, stochastic=stochastic),
                                                     env_params)
        assert source["model"] == checkpoints.latest(config.out_dir) and source["stochastic"] == stochastic
        records[stochastic] = episodes.evaluate_policy(env_params, sac.policy, sac.params, keys, 3)
        command = records[stochastic].command[records[stochastic].valid]
        assert np.all(np.abs(command) <= config.env.max_command_rad_s)
    again = episodes.evaluate_policy(env_params, sac.policy, sac.params, keys, 3)
    np.testing.assert_array_equal(again.command, records[True].command)  # same keys, same samples
    assert not np.allclose(records[False].command[:, 0], records[True].command[:, 0])
    np.testing.assert_array_equal(records[False].waypoint, records[True].waypoint)


def test_evaluate__model_run_dir_loads_each_seeds_best_validated_model(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    rows = selection.read_rows(str(Path(config.out_dir, "validation.csv")))
    for index, seed in enumerate((0, 1)):
        mine = [row for row in rows if row["seed"] == seed]
        best = sorted(mine, key=lambda row: (-row["success"], row["mean_sum_u"], row["model"]))[0]["model"]
        assert controllers.resolve_model(config.out_dir, "best", index) == best
    assert controllers.parse_model_spec(config.out_dir) == (config.out_dir, "best")
    assert controllers.parse_model_spec(f"{config.out_dir}:latest") == (config.out_dir, "latest")
    assert controllers.resolve_model(config.out_dir, "latest", 0) == checkpoints.latest(config.out_dir)
    out = tmp_path / "eval"
    code = load_script("evaluate.py").main(["--model", config.out_dir, "--member", "1", "--episodes", "2",
                                            "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    source = json.loads((out / "sac_model.json").read_text())
    assert source["model"] == controllers.resolve_model(config.out_dir, "best", 1) and source["seed"] == 1
    assert source["selected_by"].startswith("best validation")
    # A run without validation rows has no best model: a clear error, the explicit forms still work.
    bare = tmp_path / "bare"
    n = checkpoints.latest(config.out_dir)
    shutil.copytree(checkpoints.model_dir(config.out_dir, n), checkpoints.model_dir(str(bare), n))
    with pytest.raises(checkpoints.CheckpointError, match="no validation rows for member 0"):
        controllers.resolve_model(str(bare), "best", 0)
    assert controllers.resolve_model(str(bare), "latest", 0) == n
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        load_script("evaluate.py").main(["--model", str(bare), "--out-dir", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "has no best model" in err and "\n" not in err
    with pytest.raises(ConfigError, match="out of range"):
        controllers.resolve_model(config.out_dir, "best", 2)


def test_grid__a_grid_of_the_configs_own_values_trains_bit_identically_to_no_grid(full_run, tmp_path):
    config, full = full_run
    grid = (f"sac.alpha={config.sac.alpha!r}", f"env.energy_weight={config.env.energy_weight!r}")
    own = dataclasses.replace(config, out_dir=str(tmp_path / "own"), grid=grid)
    summary = loop.run_training(own, progress=False, log=lambda message: None)
    chex.assert_trees_all_equal(summary["state"], full["state"])
    for name in ("episodes.csv", "losses.csv"):
        assert Path(own.out_dir, name).read_bytes() == Path(config.out_dir, name).read_bytes(), name


def test_grid__settings_times_seeds_train_in_one_run_and_evaluate_with_intervals_per_setting(
        load_script, tmp_path, capsys):
    out = tmp_path / "grid"
    config = dataclasses.replace(TINY, out_dir=str(out), total_episodes=6, checkpoint_episodes=(6,),
                                 grid=("sac.alpha=0.01,0.2",))
    summary = loop.run_training(config, progress=False, log=lambda message: None)
    assert summary["seeds"] == [0, 1, 0, 1]
    assert [(m["member"], m["seed"], m["setting"]) for m in summary["members"]] == [
        (0, 0, {"sac.alpha": 0.01}), (1, 1, {"sac.alpha": 0.01}), (2, 0, {"sac.alpha": 0.2}),
        (3, 1, {"sac.alpha": 0.2})]
    rows = selection.read_rows(str(out / "validation.csv"))
    assert sorted((row["member"], row["seed"]) for row in rows if row["model"] == rows[-1]["model"]) == [
        (0, 0), (1, 1), (2, 0), (3, 1)]
    assert [b["member"] for b in summary["validation"]["best"]] == [0, 1, 2, 3]
    episodes = read_rows(out / "episodes.csv")
    assert {(row["member"], row["seed"]) for row in episodes} == {("0", "0"), ("1", "1"), ("2", "0"), ("3", "1")}
    # Same seed, same first (random) actions: each setting's first episode ends alike; then the settings differ.
    first = {m: next(row for row in episodes if row["member"] == str(m)) for m in range(4)}
    assert first[0]["length"] == first[2]["length"] and first[1]["length"] == first[3]["length"]
    assert len({row["mean_sum_u"] for row in rows}) == len(rows)
    capsys.readouterr()
    test = tmp_path / "grid_test"
    code = load_script("evaluate.py").main(["--model", str(out), "--all-seeds", "--episodes", "3", "--chunk", "3",
                                            "--out-dir", str(test)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "SAC across 2 seeds per grid setting" in printed
    assert printed.count("setting sac.alpha=0.01\n") == 1 and printed.count("setting sac.alpha=0.2\n") == 1
    columns = json.loads((test / "metrics.json").read_text())
    assert list(columns) == ["PID", "SAC seed 0, sac.alpha=0.01", "SAC seed 1, sac.alpha=0.01",
                             "SAC seed 0, sac.alpha=0.2", "SAC seed 1, sac.alpha=0.2"]
    written = json.loads((test / "seeds.json").read_text())
    assert written["metrics"] is None and [g["members"] for g in written["settings"]] == [[0, 1], [2, 3]]
    for group, labels in zip(written["settings"], (list(columns)[1:3], list(columns)[3:]), strict=True):
        metric = "success rate (%)"
        assert group["metrics"][metric]["per_seed"] == [columns[label][metric] for label in labels]
    assert [m["setting"] for m in written["models"]] == [{"sac.alpha": a} for a in (0.01, 0.01, 0.2, 0.2)]
    csv_rows = read_rows(test / "seeds.csv")
    assert {row["setting"] for row in csv_rows} == {"sac.alpha=0.01", "sac.alpha=0.2"}
    assert controllers.resolve_model(str(out), "best", 3) == summary["validation"]["best"][3]["model"]


def test_evaluate__all_seeds_gives_per_seed_columns_and_bootstrap_intervals(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    out = tmp_path / "seeds"
    code = load_script("evaluate.py").main(["--model", config.out_dir, "--all-seeds", "--episodes", "3",
                                            "--chunk", "3", "--out-dir", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert re.search(r"^metric\s+\|\s+PID \|\s+SAC seed 0 \|\s+SAC seed 1$", printed, re.M)
    assert re.search(r"^metric\s+\|\s+PID \|\s+SAC mean \|\s+95% low \|\s+95% high$", printed, re.M)
    columns = json.loads((out / "metrics.json").read_text())
    assert list(columns) == ["PID", "SAC seed 0", "SAC seed 1"]
    written = json.loads((out / "seeds.json").read_text())
    assert [m["model"] for m in written["models"]] == [controllers.resolve_model(config.out_dir, "best", i)
                                                       for i in (0, 1)]
    assert written["confidence"] == 0.95 and "episodes" not in written["metrics"]
    for name, row in written["metrics"].items():
        values = [columns[f"SAC seed {s}"][name] for s in (0, 1)]
        assert row["per_seed"] == values and row["PID"] == columns["PID"][name], name
        if None in values:
            continue
        assert row["mean"] == pytest.approx(np.mean(values)) and row["seeds"] == 2
        assert row["low"] == pytest.approx(min(values)) and row["high"] == pytest.approx(max(values))  # 2 seeds
    csv_rows = read_rows(out / "seeds.csv")
    assert [row["metric"] for row in csv_rows] == list(written["metrics"])
    success = next(row for row in csv_rows if row["metric"] == "success rate (%)")
    assert float(success["mean"]) == pytest.approx(written["metrics"]["success rate (%)"]["mean"])
    assert not (out / "sac_model.json").exists()


def test_evaluate__missing_model_is_one_line_exit_2(load_script, full_run, tmp_path, capsys):
    config, _ = full_run
    with pytest.raises(SystemExit) as exit_:
        load_script("evaluate.py").main(["--model", f"{config.out_dir}:7", "--out-dir", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "no model 7; available models" in err and "\n" not in err


def test_ctrl_c__first_press_requests_a_stop_second_press_aborts():
    import signal

    before = signal.getsignal(signal.SIGINT)  # SIG_IGN where the suite runs as a background job
    with run_files.stop_on_interrupt() as stop_requested:
        assert not stop_requested()
        signal.raise_signal(signal.SIGINT)
        assert stop_requested()  # the loop finishes its chunk, saves a checkpoint and returns
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before


def test_disk_full__one_line_the_latest_checkpoint_intact_and_resume_equals_the_uninterrupted_run(
        full_run, tmp_path, monkeypatch):
    config, _ = full_run
    run = dataclasses.replace(config, out_dir=str(tmp_path / "run"))
    real_save, calls = checkpoints.save, []

    def save_until_the_disk_fills(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # the second checkpoint: as the OS reports a full disk
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(*args, **kwargs)

    monkeypatch.setattr(checkpoints, "save", save_until_the_disk_fills)
    with pytest.raises(loop.DiskFullError) as error:
        loop.run_training(run, progress=False, log=lambda message: None)
    message = str(error.value)
    assert "\n" not in message and "no space left on device" in message
    assert "model 6, the latest, is intact" in message and f"--resume --out-dir {run.out_dir}" in message
    assert checkpoints.list_models(run.out_dir) == [6] and not any(
        name.startswith(".tmp") for name in os.listdir(os.path.join(run.out_dir, "checkpoints")))
    monkeypatch.setattr(checkpoints, "save", real_save)  # space freed
    loop.run_training(dataclasses.replace(run, resume=True), progress=False, log=lambda message: None)
    for name in ("episodes.csv", "losses.csv"):
        assert (tmp_path / "run" / name).read_bytes() == (Path(config.out_dir) / name).read_bytes(), name
