"""auvjax.experiments.thesis: the thesis's tables beside a (tiny, fake) thesis study, and the findings' rules.

The fake study folder is written with the project's own writers where they are cheap (the seeds.json
metrics by `evaluation.seed_intervals`, the metric CSVs by `run_files.MetricFile`, the configs by
`to_dict`, every file by `results.write_json_atomic`), in the layout study.py writes.
"""

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from auvjax.config import EvalConfig, SacConfig, TrainConfig, to_dict
from auvjax.evaluation import selection
from auvjax.evaluation.paired import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE, seed_intervals
from auvjax.evaluation.selection import VALIDATION_FIELDS, VALIDATION_FILE
from auvjax.experiments.thesis import findings, study_files
from auvjax.experiments.thesis import page as builder
from auvjax.files import results
from auvjax.training.run_files import EPISODE_FIELDS, MetricFile, successes_per_block

# The metric names of a real `evaluate.py --all-seeds` (the fixture says which).
TEMPLATE = Path(__file__).resolve().parents[1] / "fixtures" / "all_seeds_metric_names.json"


def summary(success, sum_u=1.0, **values):
    """A `metrics.summary` dict: every metric of the template at 1.0, then the named ones."""
    with open(TEMPLATE, encoding="utf-8") as f:
        names = json.load(f)["metrics"]
    row = {"episodes": 500.0, **{name: 1.0 for name in names}}
    row.update({"success rate (%)": success, "collision rate (%)": 100.0 - success, "timeout rate (%)": 0.0,
                "diverged rate (%)": 0.0, "mean sum ||u|| (1e5 rad/s)": sum_u, **values})
    return row


def write_evaluation(folder, run_dir, models, pid, seeds):
    """An all-seeds evaluation folder as run_evaluation writes it: seeds.json and config.json."""
    sources = [{"run_dir": run_dir, "model": n, "selected_by": f"{n}", "seed_index": i, "seed": i, "setting": {},
                "episodes": n, "stochastic": False} for i, n in enumerate(models)]
    intervals = seed_intervals(pid, seeds)
    results.write_json_atomic(folder / "seeds.json", {
        "confidence": CONFIDENCE, "num_resamples": BOOTSTRAP_RESAMPLES, "bootstrap_seed": BOOTSTRAP_SEED,
        "models": sources, "metrics": intervals,
        "settings": [{"setting": {}, "members": list(range(len(models))), "metrics": intervals}]})
    results.write_json_atomic(folder / "config.json", to_dict(EvalConfig(episodes=500, seed=0)))


def write_training(folder, config, successes, validation_rows):
    """A training folder: config.json, episodes.csv, validation.csv and summary.json (successes: per member)."""
    folder.mkdir(parents=True)
    results.write_json_atomic(folder / "config.json", to_dict(config))
    episodes = MetricFile(str(folder / "episodes.csv"), EPISODE_FIELDS)
    episodes.create()
    episodes.append([{"member": m, "seed": m, "episode": e, "return": 1.0, "length": 200, "success": s,
                      "cause": "success" if s else "timeout", "chunk": 1 + e // 250, "env_steps": 200 * (e + 1)}
                     for m, member in enumerate(successes) for e, s in enumerate(member)])
    validation = MetricFile(str(folder / VALIDATION_FILE), VALIDATION_FIELDS)
    validation.create()
    validation.append([{"success": 100.0, "collision": 0.0, "diverged": 0.0, "timeout": 0.0, "mean_steps": 200.0,
                        "mean_sum_u": 1.0e5, "wall_time_s": 1.0, **row} for row in validation_rows])
    results.write_json_atomic(folder / "summary.json", {
        "seeds": list(range(len(successes))), "episodes": [len(s) for s in successes],
        "successes_per_100": [successes_per_block(s) for s in successes], "finished": True})


PRESET = """# {question}
total_episodes: {total}
checkpoint_episodes: {models}
test_models: {models}
thesis: {{section: "{section}", tables: {tables}, run_length: {run_length}, curve: {curve}{offset}}}
"""


def make_study(tmp_path):
    """A presets folder of three thesis presets and one without a thesis block, and a study of two of them.

    simple_full (§6.3.2.1): 2 seeds trained 1302 episodes, models 600 and 1300 (saved as 1302) tested, 2500 not;
    bootstrap_soft (§6.4.2.4): 1 seed, 400 PID episodes then the SAC, its model 1400 (the thesis's 1000) tested;
    batch_norm (§6.4.3): not run.
    """
    presets = tmp_path / "presets"
    presets.mkdir()
    (presets / "simple_full.yaml").write_text(PRESET.format(
        question="plain SAC, simpler task", section="6.3.2.1", tables='{600: "6.2", 1300: "6.3", 2500: "6.4"}',
        run_length=2700, curve='"6.3.2.1"', models="[600, 1300, 2500]", total=2700, offset=""))
    (presets / "bootstrap_soft.yaml").write_text(PRESET.format(
        question="bootstrap", section="6.4.2.4", tables='{1000: "6.21", 1750: "6.22"}', run_length=3000,
        curve='"6.4.2.4"', models="[1400, 2150]", total=2150, offset=", model_offset: 400"))
    (presets / "batch_norm.yaml").write_text(PRESET.format(
        question="batch norm", section="6.4.3", tables='{1300: "6.23", 3750: "6.24"}', run_length=5000,
        curve='"6.4.3"', models="[1300, 3750]", total=5000, offset=""))
    (presets / "base.yaml").write_text("num_envs: 1\n")
    out = tmp_path / "study"
    simple = TrainConfig(num_envs=1, updates_per_iteration=1, learning_starts=256, sac=SacConfig(batch_size=256))
    successes = [[int(e % 100 < 90) for e in range(1302)], [int(e % 100 < 80) for e in range(1302)]]
    counters = [{"model": n, "member": m, "seed": m, "env_steps": 200 * n + m, "grad_steps": 200 * n + m - 255}
                for n in (600, 1302) for m in (0, 1)]
    write_training(out / "simple_full" / "train", simple, successes, counters)
    run_dir = str(out / "simple_full" / "train")
    write_evaluation(out / "simple_full" / "test_600", run_dir, [600, 600], summary(97.0, 1.59),
                     [summary(98.2, 1.0), summary(99.4, 1.1)])
    write_evaluation(out / "simple_full" / "test_1300", run_dir, [1302, 1302], summary(97.0, 1.59),
                     [summary(100.0, 0.9, **{"mean d_delta (m) (S)": 3.0}), summary(100.0, 0.95)])
    write_evaluation(out / "simple_full" / "test", run_dir, [1302, 600], summary(97.0, 1.59),
                     [summary(100.0, 0.9), summary(99.4, 1.1)])
    bootstrap = TrainConfig(num_envs=1, updates_per_iteration=1, learning_starts=256, sac=SacConfig(batch_size=256),
                            demonstrations="bootstrap", demonstration_episodes=400)
    write_training(out / "bootstrap_soft" / "train", bootstrap,
                   [[1] * 400 + [int(e % 100 < 30) for e in range(1000)]],
                   [{"model": 1400, "member": 0, "seed": 0, "env_steps": 300_000, "grad_steps": 280_000}])
    write_evaluation(out / "bootstrap_soft" / "test_1400", str(out / "bootstrap_soft" / "train"), [1400],
                     summary(92.0, 2.1), [summary(45.0, 2.5)])
    return {"presets": str(presets), "study": str(out), "page": str(tmp_path / "docs" / "study-reproduced.md")}


@pytest.fixture()
def study(tmp_path):
    return make_study(tmp_path)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The fake study, its page built once: (the study's paths, the page's text)."""
    study = make_study(tmp_path_factory.mktemp("built"))
    assert build(builder, study) == 0
    with open(study["page"], encoding="utf-8") as f:
        return study, f.read()


def build(builder, study, *extra):
    pid_table = [] if "--pid-table" in extra else ["--pid-table", os.path.join(study["study"], "no_pid_table.json")]
    code = [] if "--code-study-dir" in extra else ["--code-study-dir", os.path.join(study["study"], "no_code_study")]
    return builder.main(["--study-dir", study["study"], "--presets-dir", study["presets"], "--out", study["page"],
                         *pid_table, *code, *extra])  # the repository's own results never reach the fake page


def block(page, table):
    """The lines of one table's section of the page."""
    start = page.index(f"### Table {table} — ")
    end = page.find("\n### ", start + 1)
    return page[start:end if end > 0 else None].splitlines()


def cells(lines, label):
    """The cells after the label of the table row that starts with `label`."""
    row = next(line for line in lines if line.startswith(f"| {label} |"))
    return [cell.strip().replace("\\|", "|") for cell in re.split(r"(?<!\\)\|", row.strip("|"))][1:]


def test_study_reproduced__every_table_with_the_fake_numbers_in_their_cells(built):
    _, page = built
    assert [line.split(" — ")[0] for line in page.splitlines() if line.startswith("### Table ")] == [
        f"### Table 6.{n}" for n in range(1, 29)]
    six_two = block(page, "6.2")
    success = cells(six_two, "Success rate (%)")
    assert success[0] == "`success rate (%)`"
    # thesis PID, thesis SAC (as printed), auvjax's PID, seed 0, seed 1, their mean [scipy's percentile interval]
    # ... and the published code's SAC, whose study is not run here
    assert success[1:] == ["97.2", "97.0", "97.0", "98.2", "99.4", "98.8 [98.2, 99.4]", "not run yet"]
    assert cells(six_two, "Mean of Σ‖u‖ (·10^5)")[1:-1] == ["1.065", "0.864", "1.590", "1.000", "1.100",
                                                          "1.050 [1.000, 1.100]"]
    assert cells(six_two, "(Success) Mean of dδ (m)")[0] == "`mean d_delta (m) (S)`"
    six_three = block(page, "6.3")
    assert cells(six_three, "model tested (training episodes)")[1:] == ["—", "1300", "—", "1,302", "1,302", "", ""]
    assert cells(six_three, "gradient updates at that model")[4:] == ["260,145", "260,146", "260,146", ""]
    assert cells(six_three, "env steps at that model")[2:] == ["not reported", "—", "260,400", "260,401", "260,400",
                                                               ""]
    assert cells(six_three, "(Success) Mean of dδ (m)")[4:6] == ["3.00", "1.00"]
    six_21 = block(page, "6.21")
    assert "each seed's model 1400 (the thesis's model 1000 + the 400 PID episodes it does not count)" in six_21[3]
    assert cells(six_21, "Success rate (%)")[1:-1] == ["90.6", "42.6", "92.0", "45.0", "45.0"]  # one seed: no interval
    assert cells(six_21, "gradient updates at that model")[4:] == ["280,000", "280,000", ""]
    assert "**3 of 28 tables run.**" in page
    for table, why in (("6.4", "not tested yet"), ("6.22", "not tested yet"), ("6.23", "not tested yet"),
                       ("6.1", "no preset of the presets folder names this table")):
        lines = block(page, table)
        assert why in "\n".join(lines)
        assert cells(lines, "Success rate (%)")[3:] == ["not run yet", "not run yet", "not run yet"]
    findings = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[-2] for line in page.splitlines()
                if line.startswith("| ") and "(§" in line}
    assert findings["With the full 23-value state the SAC matches the PID on the simpler task (§6.3.2.1)"] == \
        "**reproduced** (on 6.2, 6.3; 6.4 not run yet)"  # a status on part of its tables says which
    assert findings["The SAC does without the global position x (§6.3.2.2)"] == "**not run yet**"
    assert "`base`" in page and "-m auvjax.experiments.thesis --study-dir" in page and "logical CPUs" in page


def test_study_reproduced__a_table_not_run_has_the_pid_alone_of_its_task(study, tmp_path):
    variant = {"metrics": {"success rate (%)": 99.5, "mean steps": 204.6}}
    table = {"tasks": {"simple": {builder.PID_VARIANT: variant},
                       "hard": {builder.PID_VARIANT: {"metrics": {"success rate (%)": 98.5, "mean steps": 413.9}}}}}
    path = tmp_path / "pid_table.json"
    path.write_text(json.dumps(table))
    assert build(builder, study, "--pid-table", str(path)) == 0
    page = open(study["page"], encoding="utf-8").read()
    assert cells(block(page, "6.4"), "Success rate (%)")[3:5] == [f"99.5 {builder.PID_ALONE}", "not run yet"]
    assert cells(block(page, "6.23"), "Mean number of steps")[3:5] == [f"413.9 {builder.PID_ALONE}", "not run yet"]
    assert cells(block(page, "6.1"), "Mean of dδ (m)")[3:5] == ["not run yet", "not run yet"]  # not in the table
    assert cells(block(page, "6.2"), "Success rate (%)")[3] == "97.0"  # a table run keeps its own PID
    path.write_text(json.dumps({"tasks": {"simple": {}}}))
    with pytest.raises(SystemExit) as exit_info:
        build(builder, study, "--pid-table", str(path))
    assert exit_info.value.code == 2


def test_study_reproduced__one_figure_per_training_curve_a_bootstraps_after_its_pid_episodes(built):
    study, _ = built
    figures = sorted(os.listdir(study["page"][:-3]))
    assert len(figures) == 16 and "training_6.3.2.1.png" in figures and "training_6.4.2.4.png" in figures
    assert study_files.read_training(f"{study['study']}/bootstrap_soft/train").curves == [[30] * 10]
    assert study_files.read_training(f"{study['study']}/simple_full/train").curves == [[90] * 13, [80] * 13]


@pytest.mark.parametrize("damage", ["corrupt", "no models", "no seeds.json"])
def test_study_reproduced__a_bad_seeds_json_is_one_error_line_and_exit_2(study, capsys, damage):
    folder = f"{study['study']}/simple_full/test_600"
    if damage == "no seeds.json":
        os.remove(f"{folder}/seeds.json")
    else:
        results.write_text_atomic(f"{folder}/seeds.json", "{not json" if damage == "corrupt" else '{"metrics": {}}')
    with pytest.raises(SystemExit) as exit_info:
        build(builder, study)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and "test_600" in err


def test_study_reproduced__a_missing_study_folder_is_exit_2_and_help_names_the_inputs(study, capsys):
    with pytest.raises(SystemExit) as exit_info:
        build(builder, {**study, "study": study["study"] + "_missing"})
    assert exit_info.value.code == 2 and "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        builder.main(["--help"])
    assert exit_info.value.code == 0 and "--presets-dir" in capsys.readouterr().out


def test_study_reproduced__scipy_interval_agrees_with_the_projects_bootstrap():
    for values in ([2.665, 3.175, 2.690, 3.236], np.random.default_rng(5).normal(size=10).tolist()):
        assert builder.seed_interval(values) == selection.bootstrap_interval(values, 0.95, 10_000, 0)
    assert builder.seed_interval([100.0] * 4) == (100.0, 100.0, 100.0)
    mean, low, high = builder.seed_interval([3.0, float("nan")])
    assert mean == 3.0 and np.isnan(low) and np.isnan(high)


def numbers(findings, tables=None, curves=None, pid=97.0):
    """Numbers of tables given as {table: SAC success} (PID at `pid`) or {table: {row: (pid, sac)}}."""
    rows = {t: v if isinstance(v, dict) else {findings.SUCCESS: (pid, v)} for t, v in (tables or {}).items()}
    return findings.Numbers(tables=rows, curves=curves or {})


def test_findings__each_rule_both_ways_and_not_run():
    n = lambda tables=None, curves=None: numbers(findings, tables, curves)
    matches = findings.best_matches_pid("6.2", "6.3")
    assert (matches(n({"6.2": 80.0, "6.3": 95.5})), matches(n({"6.2": 93.0})), matches(n({"6.3": 80.0})),
            matches(n())) == ("yes", "partly", "no", None)
    short = findings.best_short_of_pid("6.16")
    assert (short(n({"6.16": 76.0})), short(n({"6.16": 97.0})), short(n())) == ("yes", "no", None)
    fails = findings.every_fails("6.18", "6.19")
    assert (fails(n({"6.18": 0.4, "6.19": 0.2})), fails(n({"6.18": 0.4, "6.19": 40.0})),
            fails(n({"6.18": 60.0}))) == ("yes", "partly", "no")
    never = findings.never_learns("6.3.2.5")
    assert findings.learns([70, 70, 70]) and not findings.learns([70, 70, 69, 70, 70])
    assert (never(n(curves={"6.3.2.5": [[40] * 20]})), never(n(curves={"6.3.2.5": [[40] * 20, [90] * 5]})),
            never(n(curves={"6.3.2.5": [[90] * 5]})), never(n())) == ("yes", "partly", "no", None)
    assert findings.smallest_vector(n({"6.14": 97.0, "6.15": 75.0})) == "yes"
    assert findings.smallest_vector(n({"6.14": 97.0, "6.15": 97.0})) == "no"
    assert findings.smallest_vector(n({"6.14": 97.0})) is None
    assert findings.bootstrap_between(n({"6.21": 50.2, "6.16": 76.0})) == "yes"
    assert findings.bootstrap_between(n({"6.21": 2.0, "6.16": 1.0})) == "no"
    assert findings.longer_is_worse(n({"6.16": 76.0, "6.17": 35.2})) == "yes"
    assert findings.longer_is_worse(n({"6.16": 76.0, "6.17": 80.0})) == "no"
    steady, jumpy = [[80] * 10], [[80, 20] * 5]
    assert findings.batch_norm_steadies(n({"6.23": 83.0, "6.16": 76.0}, {"6.4.3": steady, "6.4.1": jumpy})) == "yes"
    assert findings.batch_norm_steadies(n({"6.23": 70.0, "6.16": 76.0}, {"6.4.3": jumpy, "6.4.1": steady})) == "no"
    assert findings.batch_norm_steadies(n({"6.23": 83.0, "6.16": 76.0})) is None
    saves = {findings.SUCCESS: (97.0, 98.0), findings.ENERGY_S: (1.08, 0.79), findings.DEVIATION_S: (1.37, 2.64)}
    costs = {**saves, findings.ENERGY_S: (1.08, 1.50)}
    assert findings.energy_for_deviation(n({"6.3": saves, "6.4": saves})) == "yes"
    assert findings.energy_for_deviation(n({"6.3": costs, "6.4": costs})) == "no"
    assert findings.energy_for_deviation(n({"6.3": {**saves, findings.SUCCESS: (97.0, 50.0)}})) == "untestable"
    assert findings.energy_for_deviation(n({})) is None  # nothing run


def test_findings__every_rule_holds_on_the_thesiss_own_numbers_and_waits_on_no_numbers():
    thesis = builder.thesis_numbers(builder.load_thesis(builder.THESIS_FILE))
    empty = builder.Numbers(tables={}, curves={})
    assert [f.check(thesis) for f in builder.FINDINGS] == ["yes"] * len(builder.FINDINGS)
    assert [f.check(empty) for f in builder.FINDINGS] == [None] * len(builder.FINDINGS)


def test_study_reproduced__the_published_codes_sac_gets_its_column_and_its_findings(study, tmp_path):
    code_presets, code_study = tmp_path / "code_presets", tmp_path / "code_study"
    code_presets.mkdir()
    (code_presets / "simple_full.yaml").write_text((tmp_path / "presets" / "simple_full.yaml").read_text())
    config = TrainConfig(num_envs=1, updates_per_iteration=1, learning_starts=2000, random_steps=0,
                         sac=SacConfig(batch_size=256, alpha=1.0, policy_gradient="likelihood_ratio"))
    counters = [{"model": 600, "member": m, "seed": m, "env_steps": 500_000 + m, "grad_steps": 498_001 + m}
                for m in (0, 1)]
    write_training(code_study / "simple_full" / "train", config, [[1] * 600, [0] * 600], counters)
    write_evaluation(code_study / "simple_full" / "test_600", str(code_study / "simple_full" / "train"), [600, 600],
                     summary(97.0, 1.59), [summary(90.0, 1.3), summary(96.0, 1.2)])
    assert build(builder, study, "--code-study-dir", str(code_study), "--code-presets-dir", str(code_presets)) == 0
    page = open(study["page"], encoding="utf-8").read()
    six_two, six_three = block(page, "6.2"), block(page, "6.3")
    assert cells(six_two, "Success rate (%)")[-1] == "93.0 [90.0, 96.0]"
    assert cells(six_two, "model tested (training episodes)")[-1] == "600, 600"
    assert cells(six_two, "gradient updates at that model")[-1] == "498,002"
    assert cells(six_three, "Success rate (%)")[-1] == "not run yet"
    assert "The published code's SAC (preset `simple_full` of the code's presets, one update" in "\n".join(six_two)
    findings = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[-2:] for line in page.splitlines()
                if line.startswith("| ") and "(§" in line}
    text, code = findings["With the full 23-value state the SAC matches the PID on the simpler task (§6.3.2.1)"]
    # The text's SAC at 98.8 % beside the PID's 97 matches it; the code's tested model, 93 %, is 4 points below: within
    # the rule's 5 for "partly", beyond its 2 for "reproduced".
    assert text == "**reproduced** (on 6.2, 6.3; 6.4 not run yet)"
    assert code == "**partly** (on 6.2; 6.3, 6.4 not run yet) |"


def test_study_summary__the_page_from_the_summary_alone_is_the_page_from_the_study_folder(study, tmp_path):
    from auvjax.experiments.thesis import summary as summary_command

    assert build(builder, study) == 0
    full = open(study["page"], encoding="utf-8").read()
    alone = tmp_path / "summary_alone"
    assert summary_command.main(["--study-dir", study["study"], "--presets-dir", study["presets"], "--out",
                                 str(alone / study_files.SUMMARY_FILE)]) == 0
    assert sorted(os.listdir(alone)) == [study_files.SUMMARY_FILE]  # the one file, no episodes.csv beside it
    page = {**study, "study": str(alone), "page": str(tmp_path / "alone" / "study-reproduced.md")}
    # No validation.csv, episodes.csv or checkpoint beside it: the counters and curves come from the summary.
    assert build(builder, page) == 0
    rebuilt = open(page["page"], encoding="utf-8").read()
    assert rebuilt.replace(str(alone), study["study"]).splitlines()[3:] == full.splitlines()[3:]
    assert "| 280,000 | 280,000 |" in rebuilt and "**3 of 28 tables run.**" in rebuilt  # bootstrap_soft's updates
    figures = lambda path: sorted(os.listdir(os.path.splitext(path)[0]))
    assert figures(page["page"]) == figures(study["page"])


WRITTEN_BY = re.compile(r"Written by `[^`]*` at commit `[^`]*`")


def test_results_page__the_committed_study_reproduced_page_is_what_the_committed_summaries_give(tmp_path,
                                                                                               monkeypatch):
    """docs/results/study-reproduced.md from benchmarks/results/thesis (its study_summary.json) and the PID's
    table, regenerated: the same page, its command and commit aside, and the same figures."""
    repo = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(repo)  # the page names its inputs as the command did: relative to the repository
    out = tmp_path / "study-reproduced.md"
    assert builder.main(["--study-dir", "benchmarks/results/thesis", "--out", str(out)]) == 0
    committed = (repo / "docs" / "results" / "study-reproduced.md").read_text(encoding="utf-8")
    assert WRITTEN_BY.sub("", out.read_text(encoding="utf-8")) == WRITTEN_BY.sub("", committed)
    assert sorted(os.listdir(tmp_path / "study-reproduced")) == sorted(
        os.listdir(repo / "docs" / "results" / "study-reproduced"))
