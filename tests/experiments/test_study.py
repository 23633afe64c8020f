"""study.py: two tiny presets trained, tested and reported; the report's numbers are the run folders';
a rerun skips finished work and an interrupted training resumes."""

import json
from pathlib import Path

import pytest

from auvjax.config import ConfigError
from auvjax.experiments import study
from auvjax.training import loop

pytestmark = pytest.mark.slow  # two tiny trainings and evaluations

TESTS = Path(__file__).resolve().parents[1]  # tests/
TINY = ("# Study §test: QUESTION\n" + (TESTS / "tiny_train.yaml").read_text()
        + "env: {max_steps: 10, observation: OBSERVATION}\n")


def test_study__report_equals_the_run_folders_a_rerun_skips_and_an_interrupted_training_resumes(tmp_path):
    presets_dir = tmp_path / "presets"
    presets_dir.mkdir()
    for name, observation in (("tiny_full", "full"), ("tiny_no_euler", "no_euler")):
        (presets_dir / f"{name}.yaml").write_text(TINY.replace("QUESTION", f"{observation}?")
                                                  .replace("OBSERVATION", observation))
    # A third preset tests tiny_full's models as missions: it trains nothing of its own.
    (presets_dir / "tiny_full_decomposed.yaml").write_text(
        "# Study §6.5: legs of 4 m?\ntrain_from: tiny_full\nevaluate: {mission: decompose, leg_length: 4.0}\n")
    presets = study.find_presets(["tiny_full", "tiny_no_euler", "tiny_full_decomposed"], str(presets_dir))
    out = tmp_path / "study"
    # An interrupted study: the first preset's training stopped after two chunks (one checkpoint).
    first = study.train_config(presets[0], 2, str(out))
    loop.run_training(first, progress=False, stop_after_chunks=2, log=lambda message: None)
    assert [row["train"] for row in study.plan(presets, 2, 4, 0, str(out))] == [
        "resume", "new", "resume (tiny_full's)"]
    messages = []
    report = study.run_study(presets, 2, 4, 0, str(out), log=messages.append, progress=False)
    assert any("tiny_full: resuming" in m for m in messages) and any("tiny_no_euler: training" in m for m in messages)
    assert any("tiny_full_decomposed: training done" in m for m in messages)  # tiny_full's, trained once
    assert not (out / "tiny_full_decomposed" / "train").exists()
    decomposed = json.loads((out / "tiny_full_decomposed" / "test" / "config.json").read_text())
    assert decomposed["mission"] == "decompose" and decomposed["model"] == str(out / "tiny_full" / "train")
    assert (out / "tiny_full_decomposed" / "test" / "legs.csv").is_file()
    for preset, row in zip(presets, report["rows"], strict=True):
        seeds = json.loads((out / preset.name / "test" / "seeds.json").read_text())
        summary = json.loads((out / preset.training_name / "train" / "summary.json").read_text())
        assert summary["finished"] and row["models"] == [b["model"] for b in summary["validation"]["best"]]
        for metric in study.REPORT_METRICS:
            assert row[f"{metric} mean"] == seeds["metrics"][metric]["mean"]
            assert row[f"{metric} PID"] == seeds["metrics"][metric]["PID"]
        if preset.train_from is None:
            assert row["question"] == f"Study §test: {preset.name.removeprefix('tiny_')}?"
    assert json.loads((out / "tiny_no_euler" / "test" / "config.json").read_text())["env"]["observation"] == "no_euler"
    markdown = (out / "report.md").read_text()
    assert "| tiny_full | 2 |" in markdown and "| tiny_no_euler | 2 |" in markdown
    assert (out / "report.png").stat().st_size > 0
    # A rerun does nothing but the report.
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "report" not in p.name}
    messages.clear()
    again = study.run_study(presets, 2, 4, 0, str(out), log=messages.append, progress=False)
    assert sum("skipped" in m for m in messages) == 6 and again["rows"] == report["rows"]
    assert {p: p.stat().st_mtime_ns for p in before} == before
    assert [row["train"] for row in study.plan(presets, 2, 4, 0, str(out))] == ["done", "done", "done (tiny_full's)"]
    # --total-episodes: a longer training resumes the finished ones; their tests are then stale.
    longer = study.plan(presets, 2, 4, 0, str(out), total_episodes=16)
    assert [(r["train"], r["evaluate"], r["episodes"]) for r in longer] == [
        ("resume", "run", 16), ("resume", "run", 16), ("resume (tiny_full's)", "run", 16)]
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        study.find_presets(["nope"], str(presets_dir))


def test_study__an_evaluation_is_done_only_for_the_models_its_training_chose_last(tmp_path):
    presets_dir = tmp_path / "presets"
    presets_dir.mkdir()
    (presets_dir / "tiny.yaml").write_text(TINY.replace("QUESTION", "q").replace("OBSERVATION", "full"))
    preset = study.find_presets(["tiny"], str(presets_dir))[0]
    config = study.train_config(preset, 2, str(tmp_path / "study"))
    evaluation = study.eval_config(preset, config, 4, 0, str(tmp_path / "study"))
    Path(config.out_dir).mkdir(parents=True)
    Path(evaluation.out_dir).mkdir(parents=True)
    write = lambda path, data: Path(path).write_text(json.dumps(data))
    write(Path(evaluation.out_dir, "config.json"), study.to_dict(evaluation))
    write(Path(evaluation.out_dir, "seeds.json"), {"models": [{"model": 8}, {"model": 12}]})
    write(Path(config.out_dir, "summary.json"), {"validation": {"best": [{"model": 8}, {"model": 12}]}})
    assert study.evaluation_done(evaluation)
    write(Path(config.out_dir, "summary.json"), {"validation": {"best": [{"model": 8}, {"model": 16}]}})
    assert not study.evaluation_done(evaluation)  # the training went on and chose another model
    write(Path(config.out_dir, "summary.json"), {"validation": {"best": [{"model": 8}, {"model": 12}]}})
    write(Path(evaluation.out_dir, "config.json"), {**study.to_dict(evaluation), "episodes": 5})
    assert not study.evaluation_done(evaluation)  # other test episodes
    assert study.train_config(preset, 2, str(tmp_path / "study"), total_episodes=40).total_episodes == 40
    assert config.total_episodes == 12  # the preset's own
