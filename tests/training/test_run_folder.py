"""A train.py run folder: every file, the validation of every checkpoint, the figures, the schedule, TensorBoard, and a
folder of the other kind refused."""

import dataclasses
import json
import os
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from tiny_run import PNG_SIGNATURE, TINY, read_rows

from auvjax.config import (
    ConfigError,
    TrainConfig,
    load_yaml,
    members,
)
from auvjax.evaluation import selection
from auvjax.files import checkpoints
from auvjax.training import loop, report

pytestmark = pytest.mark.slow  # whole train.py runs (the session's `full_run` trains one: conftest.py)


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
        kinds = [int(row[name]) for name in selection.FAILURE_KINDS.values()]
        assert int(row["episodes"]) == 4 and int(row["failures"]) == sum(kinds) == round(4 - float(row["success"]) / 25)
        assert kinds == [round(r / 25) for r in rates[1:]]  # collision, diverged, timeout
        low, high = selection.clopper_pearson(int(row["failures"]), 4)
        assert (float(row["failure_low_pct"]), float(row["failure_high_pct"])) == (round(100 * low, 4),
                                                                                    round(100 * high, 4))
        assert 1 <= float(row["mean_steps"]) <= 10 and float(row["mean_sum_u"]) > 0
        assert 0 < float(row["wall_time_s"]) <= summary["wall_time_s"]
    assert len({row["mean_sum_u"] for row in rows}) == len(rows)  # each model and seed its own policy
    pid = json.loads((out / "validation_pid.json").read_text())
    assert pid["episodes"] == 4 and sum(pid["row"][k] for k in ("success", "collision", "diverged", "timeout")) == 100
    assert pid["row"]["episodes"] == 4 and pid["row"]["failures"] == round(4 - pid["row"]["success"] / 25)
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
