"""configs/thesis/: one preset per experiment of the thesis's chapter 6, at its networks, hyperparameters,
checkpoints and tested models; study.py tests each tested model N of every seed in test_<N>/ and reports it."""

import dataclasses
import json
from pathlib import Path

import pytest

from auvjax.cli import parse_config
from auvjax.config import ConfigError, TrainConfig, load_yaml
from auvjax.experiments import study
from auvjax.files import checkpoints
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.task import observations

THESIS = sorted((Path(__file__).resolve().parents[2] / "configs" / "thesis").glob("*.yaml"))
PRESETS = {preset.name: preset for preset in study.find_presets([], str(THESIS[0].parent), all_presets=True)}

# The thesis's checkpoints: every 100 training episodes to 1500, then every 250 to 5000 (chapter 6's protocol).
SCHEDULE = (*range(100, 1501, 100), *range(1750, 5001, 250))
# (observation, task, demonstrations, softer PID, batch norm) of each experiment (reference/study-tables.md's index)
EXPERIMENTS = {
    "s6_2_initial_trial": ("full", "hard", "none", False, False),
    "s6_3_2_1_full": ("full", "simple", "none", False, False),
    "s6_3_2_2_no_position": ("no_position", "simple", "none", False, False),
    "s6_3_2_3_no_euler": ("no_euler", "simple", "none", False, False),
    "s6_3_2_4_no_angular_speed": ("no_angular_speed", "simple", "none", False, False),
    "s6_3_2_5_distance_only": ("distance_only", "simple", "none", False, False),
    "s6_3_2_6_no_linear_speed": ("no_linear_speed", "simple", "none", False, False),
    "s6_3_2_7_no_yaw_error": ("no_yaw_error", "simple", "none", False, False),
    "s6_3_2_8_no_prev_action": ("no_prev_action", "simple", "none", False, False),
    "s6_3_2_9_pitch_instead_of_position": ("pitch_instead_of_position", "simple", "none", False, False),
    "s6_4_1_hard": ("full", "hard", "none", False, False),
    "s6_4_2_1_lfd_pid_only": ("full", "hard", "pid_only", False, False),
    "s6_4_2_2_lfd_bootstrap": ("full", "hard", "bootstrap", False, False),
    "s6_4_2_3_lfd_pid_only_soft": ("full", "hard", "pid_only", True, False),
    "s6_4_2_4_lfd_bootstrap_soft": ("full", "hard", "bootstrap", True, False),
    "s6_4_3_batch_norm": ("full", "hard", "none", False, True),
    "s6_4_4_1_lfd_pid_only_batch_norm": ("full", "hard", "pid_only", False, True),
    "s6_4_4_2_lfd_pid_only_soft_batch_norm": ("full", "hard", "pid_only", True, True),
}
# The thesis's state vectors (eq. 6.8, 6.14-6.21; §6.3.2.4's inferred): the parts of each variant, in order.
STATE_VECTORS = {
    "full": ("position", "euler", "linear_velocity", "angular_velocity", "pitch_error", "yaw_error", "position_error",
             "prev_action"),  # 23
    "no_position": ("euler", "linear_velocity", "angular_velocity", "pitch_error", "yaw_error", "position_error",
                    "prev_action"),  # 20
    "no_euler": ("linear_velocity", "angular_velocity", "yaw_error", "position_error", "prev_action"),  # 16
    "no_angular_speed": ("linear_velocity", "yaw_error", "position_error", "prev_action"),  # 13
    "distance_only": ("linear_velocity", "yaw_error", "distance", "prev_action"),  # 11
    "no_linear_speed": ("yaw_error", "position_error", "prev_action"),  # 10
    "no_yaw_error": ("position_error", "prev_action"),  # 9
    "no_prev_action": ("yaw_error", "position_error"),  # 4
    "pitch_instead_of_position": ("pitch_error", "yaw_error", "prev_action"),  # 8
}
SIZES = {"full": 23, "no_position": 20, "no_euler": 16, "no_angular_speed": 13, "distance_only": 11,
         "no_linear_speed": 10, "no_yaw_error": 9, "no_prev_action": 4, "pitch_instead_of_position": 8}


def test_thesis_presets__one_per_experiment_of_chapter_6_and_every_table_once():
    assert set(PRESETS) == set(EXPERIMENTS)
    tables = sorted(int(table.removeprefix("6.")) for p in PRESETS.values() for _, table in p.thesis.tables)
    assert tables == list(range(1, 29))  # Tables 6.1 ... 6.28, each once


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_thesis_presets__each_has_the_thesis_set_up_nets_and_hyperparameters(name):
    preset = PRESETS[name]
    config = study.train_config(preset, 4, "runs/x")
    observation, task, demonstrations, soft, batch_norm = EXPERIMENTS[name]
    thesis = preset.thesis
    assert preset.question.startswith(f"Thesis §{thesis.section}, ")
    assert name.startswith("s" + thesis.section.replace(".", "_") + "_")
    assert (config.env.observation, config.env.task, config.demonstrations) == (observation, task, demonstrations)
    assert config.env.reward == ("v1" if thesis.section == "6.2" else "v2")
    assert config.demonstration_max_thrust == (1000.0 if soft else 1540.0)
    sac = config.sac
    assert (sac.algorithm, sac.batch_norm, sac.hidden_sizes, sac.leaky_relu_slope, sac.init_scale) == (
        "v1", batch_norm, (256, 256), 0.01, 3e-3)
    assert (sac.batch_size, sac.learning_rate, sac.alpha, sac.tau, sac.gamma, sac.input_length_scale) == (
        256, 3e-4, 0.025, 0.005, 0.99, 1.0)
    assert not sac.critic_layer_norm and sac.actor_average == 0.0  # the thesis's plain nets and last weights
    # The one departure: the batched collection the committed runs trained with (128 envs x 4 updates per
    # vector step), the thesis's whole run length (no stop when done).
    assert (config.num_envs, config.updates_per_iteration, config.stop_energy_ratio) == (128, 4, None)
    assert observations.VARIANTS[observation] == STATE_VECTORS[observation]
    assert observations.observation_size(observation, 6) == SIZES[observation]
    trainer = make_study_trainer(config)
    assert trainer.networks.obs_dim == SIZES[observation]


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_thesis_presets__schedule_tested_models_and_length_are_the_thesis_s(name):
    preset = PRESETS[name]
    config = study.train_config(preset, 4, "runs/x")
    thesis = preset.thesis
    offset = thesis.model_offset
    assert offset == (config.demonstration_episodes if config.demonstrations == "bootstrap" else 0)
    tested = [model + offset for model, _ in thesis.tables]
    assert set(tested) <= set(preset.test_models)
    assert set(preset.test_models) - set(tested) <= ({3750} if name == "s6_4_4_1_lfd_pid_only_batch_norm" else set())
    end = thesis.run_length if thesis.run_length is not None else max(preset.test_models) - offset
    assert config.checkpoint_episodes == tuple(n + offset for n in SCHEDULE if n <= end)
    assert set(preset.test_models) <= set(config.checkpoint_episodes)
    longest = max(preset.test_models, default=offset + min(thesis.run_length or 0, 1500))
    assert config.total_episodes == longest
    assert thesis.curve in (None, thesis.section)
    for model in preset.test_models:
        assert preset.model_label(model) == (f"{model} (thesis model {model - offset})" if offset else str(model))


def test_thesis_presets__train_py_reads_one_and_ignores_its_study_keys():
    path = str(THESIS[0].parent / "s6_4_2_4_lfd_bootstrap_soft.yaml")
    config = parse_config(TrainConfig, ["--config", path, "--seeds", "2"])
    assert config.num_seeds == 2 and config.demonstration_episodes == 400 and config.total_episodes == 2150
    assert dataclasses.replace(config, num_seeds=1) == study.preset_train_config(Path(path))
    with pytest.raises(ConfigError, match="unknown key"):
        load_yaml(TrainConfig, path)  # the schema itself still refuses them: only the command line drops them


def test_thesis_presets__study_py_lists_and_plans_the_tested_models(load_script, tmp_path, capsys):
    script = load_script("study.py")
    folder = str(THESIS[0].parent)
    assert script.main(["--all", "--list", "--presets-dir", folder]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert lines["s6_3_2_1_full"].endswith("[tests models 600, 1300, 2500]")
    assert lines["s6_4_2_4_lfd_bootstrap_soft"].endswith("[tests models 1400 (thesis model 1000), 2150 (thesis model "
                                                         "1750)]")
    assert "[tests" not in lines["s6_3_2_5_distance_only"]
    assert script.main(["--all", "--dry-run", "--seeds", "4", "--presets-dir", folder, "--out-dir", str(tmp_path)]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert len(lines) == len(EXPERIMENTS)
    assert lines["s6_3_2_1_full"].endswith("(4 seeds x 2500 episodes), evaluate run, model 600 run, model 1300 run, "
                                           "model 2500 run")
    assert not any(tmp_path.iterdir())


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


TESTS = Path(__file__).resolve().parents[1]  # tests/
TINY = ("# Thesis §test, Table T: QUESTION\n" + (TESTS / "tiny_train.yaml").read_text()
        + "env: {max_steps: 10, observation: full}\n")


@pytest.mark.parametrize(("extra", "message"), [
    ("test_models: [4, 6]\n", r"preset bad \(.*bad.yaml\): test model 6 is not in its training's checkpoint_episodes "
                              r"\(4, 8, 12\)"),
    ("test_models: [4]\ntotal_episodes: 3\n", r"preset bad \(.*\): test model 4 is beyond its training's 3 episodes"),
    ("test_models: [4, 4]\n", "test_models names a model twice"),
    ("test_models: 4\n", "test_models must be a list of model counts"),
    ("test_models: [4]\nthesis: {section: 6.2, tables: {}, run_length: null, curve: null}\n",
     "thesis.section must be a string"),
    ("test_models: [4]\nthesis: {section: '1', tables: {8: '6.1'}, run_length: null, curve: null}\n",
     r"thesis.tables names model\(s\) \[8\]"),
    ("thesis: {section: '1', tables: {}}\n", r"lacks \['run_length', 'curve'\]"),
])
def test_thesis_presets__a_bad_test_model_or_thesis_block_is_one_config_error_line(tmp_path, extra, message):
    _write(tmp_path / "bad.yaml", TINY.replace("QUESTION", "q") + extra)
    with pytest.raises(study.ConfigError, match=message) as error:
        study.find_presets(["bad"], str(tmp_path))
    assert "\n" not in str(error.value)
    _write(tmp_path / "good.yaml", TINY.replace("QUESTION", "q") + "test_models: [8]\n")
    (good,) = study.find_presets(["good"], str(tmp_path))
    with pytest.raises(study.ConfigError, match=r"preset good .*: test model 8 is beyond .* \(--total-episodes 4\)"):
        study.train_config(good, 2, str(tmp_path / "out"), total_episodes=4)


@pytest.mark.slow  # one tiny training and three tiny evaluations
def test_thesis_presets__study_tests_model_n_of_every_seed_in_its_folder_and_reports_a_row_each(tmp_path):
    presets_dir = tmp_path / "presets"
    presets_dir.mkdir()
    _write(presets_dir / "tiny.yaml", TINY.replace("QUESTION", "tiny?") + "test_models: [4, 8]\n"
           "thesis: {section: '6.9', tables: {4: '6.90'}, run_length: 12, curve: null}\n")
    presets = study.find_presets(["tiny"], str(presets_dir))
    out = tmp_path / "study"
    messages: list[str] = []
    report = study.run_study(presets, 2, 4, 0, str(out), log=messages.append, progress=False)
    run_dir = str(out / "tiny" / "train")
    assert [row["experiment"] for row in report["rows"]] == ["tiny", "tiny @ 4", "tiny @ 8"]
    for row in report["rows"]:
        folder = "test" if row["test model"] is None else f"test_{row['test model']}"
        seeds = json.loads((out / "tiny" / folder / "seeds.json").read_text())
        config = json.loads((out / "tiny" / folder / "config.json").read_text())
        if row["test model"] is not None:  # model N of every member: the checkpoint saved for milestone N
            number = checkpoints.resolve(run_dir, row["test model"])
            assert config["model"] == f"{run_dir}:{row['test model']}" and config["all_seeds"]
            assert [(m["model"], m["seed_index"], m["selected_by"]) for m in seeds["models"]] == [
                (number, 0, row["test model"]), (number, 1, row["test model"])]
        assert row["models"] == [m["model"] for m in seeds["models"]] and row["seeds"] == 2
        for metric in study.REPORT_METRICS:
            assert row[f"{metric} mean"] == seeds["metrics"][metric]["mean"]
            assert row[f"{metric} PID"] == seeds["metrics"][metric]["PID"]
    assert [(r["thesis section"], r["thesis model"], r["thesis table"]) for r in report["rows"]] == [
        ("6.9", None, None), ("6.9", 4, "6.90"), ("6.9", 8, None)]
    markdown = (out / "report.md").read_text()
    assert "| tiny @ 4 | 2 |" in markdown and "§6.9, model 4, Table 6.90 |" in markdown
    assert sum("testing model" in m for m in messages) == 2
    # A rerun skips the training and all three evaluations; the plan says so.
    messages.clear()
    again = study.run_study(presets, 2, 4, 0, str(out), log=messages.append, progress=False)
    assert sum("skipped" in m for m in messages) == 4 and again["rows"] == report["rows"]
    (row,) = study.plan(presets, 2, 4, 0, str(out))
    assert (row["train"], row["evaluate"], row["tests"]) == ("done", "done", {4: "done", 8: "done"})
    # Other test episodes: every evaluation is stale again.
    (row,) = study.plan(presets, 2, 5, 0, str(out))
    assert (row["evaluate"], row["tests"]) == ("run", {4: "run", 8: "run"})
