"""The result pages' generated blocks: each generator on a small fixture of its own, and the repository's pages
equal to what its committed summaries give (`python -m auvjax.pages --check`)."""

import json
import os
from pathlib import Path

import pytest

from auvjax import page_tables, pages

REPO = Path(__file__).resolve().parents[1]
SUCCESS, ENERGY, STEPS = "success rate (%)", "mean sum ||u|| (1e5 rad/s)", "mean steps"


def write_run(folder: Path, pid: dict, seeds: list[dict], grad_steps=(100, 100), wall=None) -> Path:
    """A run folder as the pages read it: test.json (an all-seeds evaluation's metrics and intervals), summary.json.

    `pid` and each of `seeds` map a metric to its value; the intervals' mean is the seeds' mean, the interval
    the seeds' span (the generators print them, they do not compute them)."""
    folder.mkdir(parents=True, exist_ok=True)
    metrics = {"PID": {"episodes": 40.0, **pid}, **{f"SAC seed {i}": {"episodes": 40.0, **row}
                                                   for i, row in enumerate(seeds)}}
    intervals = {metric: {"PID": pid[metric], "mean": sum(row[metric] for row in seeds) / len(seeds),
                          "low": min(row[metric] for row in seeds), "high": max(row[metric] for row in seeds),
                          "seeds": len(seeds), "per_seed": [row[metric] for row in seeds]} for metric in pid}
    models = [{"model": 10 + i, "seed": i, "seed_index": i} for i in range(len(seeds))]
    (folder / "test.json").write_text(json.dumps({"metrics": metrics, "intervals": {
        "confidence": 0.95, "models": models, "metrics": intervals}}))
    summary = {"seeds": list(range(len(seeds))), "grad_steps": list(grad_steps), "env_steps": [6400] * len(seeds)}
    if wall is not None:
        summary.update(wall_time_s=wall, compile_s=3.2, stop_rule={"done_at": [10, 11]})
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def rates(success, collision, steps, energy):
    return {SUCCESS: success, "collision rate (%)": collision, STEPS: steps, ENERGY: energy}


@pytest.fixture
def run(tmp_path):
    return write_run(tmp_path / "run", rates(100.0, 0.0, 200.0, 1.0),
                     [rates(97.5, 2.5, 150.0, 0.7), rates(100.0, 0.0, 140.0, 0.8)], wall=61.4)


def test_pages__a_seeds_table_has_the_baseline_each_seed_the_mean_and_the_savings(run):
    table = pages.seeds_table(str(run)).splitlines()
    assert table[0] == ("| 40 paired test episodes | PID | seed 0 (model 10) | seed 1 (model 11) "
                        "| SAC mean [95 % bootstrap] |")
    assert table[2] == "| success rate (%) | 100.0 | 97.5 | 100.0 | 98.75 [97.5, 100.0] |"  # a mean of 2 decimals
    assert "| mean steps | 200 | 150 | 140 | 145 [140, 150] |" in table
    assert "| mean Σ‖u‖ against the PID (%) | | -30 | -20 | -25 |" in table  # 0.7 of the PID's: 30 % below
    assert table[-1] == (f"Training ({run}/summary.json): each of the 2 seeds 100 updates and 6,400 env steps, "
                         "61 s for the 2-seed program (3 s of it compile); seeds done at models 10 / 11.")


def test_pages__seeds_of_unequal_cost_are_named_one_by_one(tmp_path):
    run = write_run(tmp_path / "run", rates(100.0, 0.0, 200.0, 1.0),
                    [rates(100.0, 0.0, 150.0, 0.7), rates(100.0, 0.0, 140.0, 0.8)], grad_steps=(100, 1200))
    assert pages.seeds_table(str(run)).splitlines()[-1] == (
        f"Training ({run}/summary.json): seed 0: 100 updates, 6,400 env steps; seed 1: 1,200 updates, 6,400 env steps.")


def test_pages__the_test_summary_is_an_evaluations_two_files_in_one(tmp_path):
    evaluation = tmp_path / "eval"
    evaluation.mkdir()
    (evaluation / "metrics.json").write_text(json.dumps({"PID": {"episodes": 3.0}}))
    (evaluation / "seeds.json").write_text(json.dumps({"models": [], "metrics": {}}))
    (evaluation / "config.json").write_text(json.dumps({"episodes": 3, "seed": 7}))
    assert pages.main(["--test-summary", str(evaluation), str(tmp_path)]) == 0
    assert json.loads((tmp_path / "test.json").read_text()) == {
        "metrics": {"PID": {"episodes": 3.0}}, "intervals": {"models": [], "metrics": {}}, "episodes": 3, "seed": 7}
    (evaluation / "seeds.json").unlink()  # an evaluation of one SAC column (no --all-seeds): no intervals
    assert pages.main(["--test-summary", str(evaluation), str(tmp_path), "--test-name", "one.json"]) == 0
    assert json.loads((tmp_path / "one.json").read_text())["intervals"] is None
    (tmp_path / "test.json").write_text(json.dumps({"metrics": {}}))
    with pytest.raises(ValueError, match="test.json is not a test summary"):
        pages.seeds_table(str(tmp_path))


def test_pages__a_hand_edited_number_in_a_block_fails_the_check_and_a_rerun_restores_it(run, tmp_path):
    page = tmp_path / "page.md"
    fresh = f"# A run\n\n<!-- generated: seeds_table {run} -->\n{pages.seeds_table(str(run))}<!-- end generated -->\n"
    page.write_text(fresh)
    assert pages.main(["--check", str(page)]) == 0
    page.write_text(fresh.replace("| 97.5 |", "| 99.5 |"))
    assert pages.main(["--check", str(page)]) == 1
    assert "| 99.5 |" in page.read_text()  # --check writes nothing
    assert pages.main([str(page)]) == 0 and page.read_text() == fresh


def test_pages__the_overview_has_a_row_per_run_with_each_seeds_success_and_saving(run, tmp_path):
    other = write_run(tmp_path / "other", {**rates(100.0, 0.0, 200.0, 2.0), "mean d_delta (m)": 1.0,
                                           "mean energy (Wh)": 1.5},
                      [{**rates(100.0, 0.0, 150.0, 2.2), "mean d_delta (m)": 2.0, "mean energy (Wh)": 4.5},
                       {**rates(99.0, 1.0, 150.0, 1.8), "mean d_delta (m)": 3.0, "mean energy (Wh)": 6.0}])
    for row in (run, other):
        test = json.loads((row / "test.json").read_text())
        test["intervals"]["metrics"].setdefault("mean d_delta (m)", {"PID": 1.25, "per_seed": [2.5, 2.5]})
        (row / "test.json").write_text(json.dumps(test))
    table = page_tables.seeds_overview(f"{run} {other}").splitlines()
    assert table[2] == f"| `{run}` (PID) | 40 | 100.0 | 97.5, 100.0 | 1.000 | -30, -20 % | 1.25 / 2.50 | n/a |"
    assert table[3] == (f"| `{other}` (PID) | 40 | 100.0 | 100.0, 99.0 | 2.000 | +10, -10 % | 1.00 / 2.00 to 3.00 "
                        "| 1.50 / 4.50 to 6.00 |")


def test_pages__fresh_failures_pool_the_seeds_of_a_run_and_of_one_seed_programs(tmp_path):
    def row(training, controller, collision, timeout):
        return {"training": training, "controller": controller, "episodes": 1000, "failures": collision + timeout,
                "collision": collision, "timeout": timeout, "diverged": 0}
    counts = tmp_path / "counts.json"
    counts.write_text(json.dumps({"command": "evaluate.py --seed 7", "rows": [
        row("four", "PID", 0, 1), row("four", "SAC seed 0", 2, 0), row("four", "SAC seed 1", 0, 0),
        row("four, model 9", "SAC seed 0", 5, 5),  # another model of the same training: not this row's
        row("one seed 0", "PID", 0, 0), row("one seed 0", "SAC", 1, 0),
        row("one seed 1", "PID", 0, 0), row("one seed 1", "SAC", 0, 1)]}))
    four = page_tables.fresh_failures("runs/four", str(counts))
    assert four == (f"On 1,000 further episodes per seed (`evaluate.py --seed 7`, {counts}) the models of `four` "
                    "fail 2 / 0 times (2 collisions): 0.10 % [0.01, 0.36] over the seeds; the PID 1.\n")
    assert "fail 1 / 1 times (1 collision, 1 timeout): 0.10 %" in page_tables.fresh_failures("one", str(counts))
    with pytest.raises(ValueError, match="no SAC row of training 'none'"):
        page_tables.fresh_failures("none", str(counts))


def test_pages__test_failures_count_each_seeds_failed_test_episodes_and_pool_them(tmp_path):
    rates = lambda collision, timeout: {"episodes": 2000.0, "success rate (%)": 100.0 - collision - timeout,
                                        "collision rate (%)": collision, "timeout rate (%)": timeout,
                                        "diverged rate (%)": 0.0}
    run = tmp_path / "run"
    run.mkdir()
    (run / "test.json").write_text(json.dumps({"intervals": {}, "metrics": {
        "PID": rates(0.0, 0.05), "SAC seed 0": rates(0.0, 0.0), "SAC seed 1": rates(0.2, 0.05)}}))
    assert page_tables.test_failures(str(run)) == (
        "On its 2,000 paired test episodes per seed the tested models fail 0 / 5 times (4 collisions, 1 timeout): "
        "0.12 % [0.04, 0.29] of the 4,000 (exact 95 %); the PID 1 times. 1 of the 2 seeds fail no more often than "
        "the PID there.\n")


def test_pages__the_cost_table_gives_each_milestones_seeds_and_medians(tmp_path):
    at = lambda updates: {"grad_steps": updates, "env_steps": 64 * updates, "wall_s_without_compile": updates / 100}
    seeds = [{"parity": at(1000), "bar": at(3000), "done": None}, {"parity": at(2000), "bar": None, "done": None},
             {"parity": at(4000), "bar": at(5000), "done": at(6000)}]
    file = tmp_path / "ttp.json"
    file.write_text(json.dumps({"cpu": {"model": "AMD EPYC", "avx512f": True, "logical_cpus": 2}, "commit": "abc1234",
                                "measurements": [{"name": "wide", "updates_per_s": 212.4, "seeds": seeds},
                                                 {"name": "never", "updates_per_s": 50.0,
                                                  "seeds": [{"parity": None, "bar": None, "done": None}]}]}))
    table = page_tables.cost_of_parity(str(file)).splitlines()
    assert table[0] == ("| configuration | updates/s | parity: seeds, median updates / env steps / s | bar: seeds, "
                        "median updates / env steps / s | done: seeds, median updates / env steps / s |")
    assert table[2] == ("| wide | 212 | 3/3, 2,000 / 128,000 / 20 | 2/3, 4,000 / 256,000 / 40 "
                        "| 1/3, 6,000 / 384,000 / 60 |")
    assert table[3] == "| never | 50 | 0/1 | 0/1 | 0/1 |"
    assert table[-1] == f"`{file}`: measured on AMD EPYC with AVX-512, 2 logical CPUs at `abc1234`."
    other = tmp_path / "more.json"
    other.write_text(json.dumps({"cpu": {"processor": "x86_64", "logical_cpus": 16}, "measurements": [
        {"name": "narrow", "updates_per_s": 400.0, "seeds": [{"parity": at(500), "bar": None, "done": None}]}]}))
    both = page_tables.cost_of_parity(f"{file} {other}").splitlines()
    assert both[4] == "| narrow | 400 | 1/1, 500 / 32,000 / 5 | 0/1 | 0/1 |"
    assert both[-2:] == [table[-1], f"`{other}`: measured on x86_64, 16 logical CPUs."]
    again = tmp_path / "again.json"  # the wide configuration measured again: its row takes the first one's place
    again.write_text(json.dumps({"cpu": {"processor": "x86_64", "logical_cpus": 16}, "measurements": [
        {"name": "wide", "updates_per_s": 300.0, "seeds": [{"parity": at(700), "bar": None, "done": None}]}]}))
    replaced = page_tables.cost_of_parity(f"{file} {again}").splitlines()
    assert replaced[2] == "| wide | 300 | 1/1, 700 / 44,800 / 7 | 0/1 | 0/1 |" and replaced[3] == table[3]
    assert len(replaced) == len(table) + 1 and replaced[-2] == (
        f"`{file}`: measured on AMD EPYC with AVX-512, 2 logical CPUs at `abc1234` (`wide` measured again by a "
        "later file: the table shows that row).")


def test_pages__the_ensemble_table_has_each_files_rows_against_its_pid(tmp_path):
    row = lambda name, failures, sum_u: {"controller": name, "episodes": 2000, "failures": failures,
                                         "collisions": failures, "divergences": 0, "timeouts": 0,
                                         "failure_low_pct": 0.0, "failure_high_pct": 0.18, "mean_sum_u": sum_u,
                                         "mean_steps": 150.0}
    file = tmp_path / "ensemble.json"
    file.write_text(json.dumps({"episodes": 2000, "seed": 7, "rows": [
        row("ensemble of seed 0 (model 9), seed 1 (model 9)", 0, 0.7e5), row("PID", 0, 1.0e5),
        row("SAC seed 0", 2, 0.8e5)]}))
    table = page_tables.ensemble(f"{file} {file}").splitlines()
    assert len(table) == 2 + 6
    assert table[2] == ("| 2,000 of seed 7 | ensemble of the seeds | 0 failures of 2000 | 0.00 [0.00, 0.18] | 0.700 "
                        "| -30 % | 150.0 |")
    assert table[3].startswith("| 2,000 of seed 7 | PID | 0 failures of 2000 |") and "|  |" in table[3]
    assert table[4].startswith("| 2,000 of seed 7 | SAC seed 0 | 2 failures (collision 2) of 2000 | 0.10 [")


def test_pages__the_ensemble_tests_count_the_ensembles_failures_from_its_rates(tmp_path):
    column = lambda collisions, timeouts, energy: {"episodes": 2000.0, "collision rate (%)": collisions / 20.0,
                                                   "timeout rate (%)": timeouts / 20.0, "diverged rate (%)": 0.0,
                                                   ENERGY: energy, STEPS: 190.0}
    file = tmp_path / "test.json"
    file.write_text(json.dumps({"episodes": 2000, "seed": 7, "intervals": None, "metrics": {
        "PID": column(0, 1, 1.0), "SAC seed 0": column(5, 5, 0.5), "SAC ensemble": column(2, 1, 0.75)}}))
    table = page_tables.ensemble_tests(str(file)).splitlines()
    assert len(table) == 4  # the ensemble and the baseline, not the seeds
    assert table[2] == ("| 2,000 of seed 7 | SAC ensemble | 3 failures (collision 2, timeout 1) of 2000 | 0.15 [0.03, "
                        "0.44] | 0.750 | -25 % | 190.0 |")
    assert table[3].startswith("| 2,000 of seed 7 | PID | 1 failures (timeout 1) of 2000 | 0.05 [")


def test_pages__the_ensemble_curves_give_each_runs_stops_and_checkpoints(tmp_path):
    row = lambda model, failures, meets: {"model": model, "grad_steps": 10 * model, "env_steps": 640 * model,
                                          "episodes": 2000, "failures": failures, "collisions": 0, "divergences": 0,
                                          "timeouts": failures, "mean_sum_u": 50.0, "meets": meets,
                                          "member_failures": [failures + 1, 0]}
    file = tmp_path / "curves.json"
    file.write_text(json.dumps({"commit": "abc1234", "machine": "a 2-core machine", "runs": {"simple": {
        "pid": {"mean_sum_u": 100.0}, "rows": [row(100, 3, False), row(200, 0, True)],
        "done": {"ensemble": row(200, 0, True), "member 0": None}}}}))
    table = page_tables.ensemble_curves(str(file)).splitlines()
    assert table[2:4] == ["| simple | ensemble | 200 | 2,000 | 128,000 |", "| simple | member 0 | never |  |  |"]
    assert table[7] == "| simple | 100 | 1,000 | 3 failures (timeout 3) of 2000 | 0.500 | 4 / 0 |"
    assert table[8] == "| simple | 200 | 2,000 | 0 failures of 2000 (meets the rule) | 0.500 | 1 / 0 |"
    assert table[-1] == f"`{file}`, at `abc1234`: a 2-core machine."


def test_pages__the_pid_table_has_each_variant_on_both_tasks_and_the_thesiss_span(tmp_path):
    metrics = lambda scale: {"metrics": {SUCCESS: 100.0 - scale, "timeout rate (%)": scale, "mean d_delta (m)": scale,
                                         STEPS: 200.0 * scale, ENERGY: scale}}
    variants = list(dict.fromkeys(variant for _, variant, _ in page_tables.PID_ROWS))  # the default is twice
    source = tmp_path / "pid.json"
    source.write_text(json.dumps({"episodes": 50, "seed": 0, "tasks": {
        task: {variant: metrics(k + i / 10) for i, variant in enumerate(variants)}
        for k, task in enumerate(("simple", "hard", "simple, text box", "hard, text box"), start=1)}}))
    thesis_rows = lambda success, steps: [{"metric": "Success rate (%)", "pid": success},  # as printed
                                          {"metric": "Timeout failure rate (%)", "pid": round(100 - success, 1)},
                                          {"metric": "Mean of dδ (m)", "pid": 1.5},
                                          {"metric": "Mean number of steps", "pid": steps},
                                          {"metric": "Mean of Σ‖u‖ (·10^5)", "pid": 1.25}]
    thesis = tmp_path / "thesis.json"
    thesis.write_text(json.dumps({"tables": [{"table": "6.1", "rows": thesis_rows(10.0, 1)},  # not a PID table
                                             {"table": "6.2", "rows": thesis_rows(95.0, 199)},
                                             {"table": "6.15", "rows": thesis_rows(99.8, 209)},
                                             {"table": "6.16", "rows": thesis_rows(90.6, 391)}], "curves": []}))
    table = page_tables.pid_table(str(source), str(thesis)).splitlines()
    assert table[0] == f"50 paired episodes of seed 0 per task ({source}):"
    assert table[4] == ("| **trajectory, the study's noise (the default)** | 99.0 | 1.00 | 200.0 | 1.000 "
                        "| 98.0 | 2.0 | 2.00 | 400.0 | 2.000 |")
    assert table[5] == ("| the thesis's PID (Tables 6.2-6.15 / 6.16-6.28) | 95.0-99.8 | 1.5 | 199-209 | 1.25 "
                        "| 90.6 | 9.4 | 1.5 | 391 | 1.25 |")
    assert table[6].startswith("| the default on the thesis text's box (`--waypoint-box text`) | 97.0 | 3.00 |")


def test_pages__the_generated_blocks_are_what_the_committed_summaries_give(tmp_path):
    """The README's headline and findings, and the result pages' tables, come from benchmarks/results/."""


    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert {name for name, _ in pages.blocks_of(text)} == {"headline", "thesis"}
    cwd = os.getcwd()
    os.chdir(REPO)  # the summaries' paths are the repository's
    try:
        assert "README.md" in [os.path.relpath(p) for p in pages.generated_pages()]
        for page in pages.generated_pages():
            with open(page, encoding="utf-8") as f:
                assert pages.render(f.read()) == Path(page).read_text(encoding="utf-8"), (
                    f"{page} is stale: run python -m auvjax.pages")
        assert pages.main(["--check"]) == 0
        headline = pages.GENERATORS["headline"]()
        stale = tmp_path / "README.md"
        stale.write_text(text.replace(headline, "**Headline**: 100 % success, half the energy.\n"))
        assert pages.main(["--check", str(stale)]) == 1  # a hand-edited figure is caught
        assert "half the energy" in stale.read_text()  # and --check writes nothing
        assert pages.main([str(stale)]) == 0 and stale.read_text() == text
    finally:
        os.chdir(cwd)
    assert len(text.splitlines()) <= 130, "the README is the front door: keep it short, details go to docs/"


def test_pages__the_failure_classes_table_has_the_baseline_then_each_seed(tmp_path):
    import json



    classes = lambda wall, surface: {"wall": wall, "surface": surface, "floor": 0, "overshoot": wall}
    entry = lambda seed, sac: {"seed": seed, "model": 100 + seed, "baseline": "autopilot", "controllers": {
        "autopilot": {"episodes": 50, "failures": 9, "classes": classes(9, 0)}, "SAC": sac}}
    (tmp_path / "test_failure_classes.json").write_text(json.dumps({"seeds": [
        entry(0, {"episodes": 50, "failures": 2, "classes": classes(0, 2)}),
        entry(1, {"episodes": 50, "failures": 1, "classes": classes(1, 0)})]}))
    table = pages.failure_classes(str(tmp_path)).splitlines()
    assert table[0] == ("| failed test episodes (of 50), by class | autopilot | SAC seed 0 (model 100) "
                        "| SAC seed 1 (model 101) |")
    assert table[2:] == ["| all failures | 9 | 2 | 1 |", "| wall | 9 | 0 | 1 |", "| surface | 0 | 2 | 0 |",
                         "| of which it came to the sphere first (overshoot) | 9 | 0 | 1 |"]  # no floor row: all 0


def test_pages__an_unknown_generator_is_named():


    with pytest.raises(KeyError, match="'tabel' has no generator"):
        pages.render("<!-- generated: tabel runs/x -->\nold\n<!-- end generated -->\n")




def test_pages__the_study_table_has_a_row_per_preset_and_names_a_borrowed_training(tmp_path):
    def row(preset, success, energy, minutes):
        metrics = {"success rate (%)": (success, 100.0), "collision rate (%)": (100.0 - success, 0.0),
                   "timeout rate (%)": (0.0, 0.0), ENERGY: (energy, 2.0)}
        cells = {f"{metric} {what}": value for metric, (mean, pid) in metrics.items()
                 for what, value in (("mean", mean), ("low", mean - 1.0), ("high", mean + 1.0), ("PID", pid))}
        return {"preset": preset, "training minutes": minutes, **cells}
    (tmp_path / "report.json").write_text(json.dumps({"episodes": 50, "test_seed": 0, "seeds": 2, "rows": [
        row("plain", 97.5, 1.5, 6.79), row("plain_as_missions", 90.0, 2.5, 6.79)]}))
    presets = tmp_path / "presets"
    presets.mkdir()
    (presets / "plain.yaml").write_text("# The defaults.\nout_dir: runs/plain\n")
    (presets / "plain_as_missions.yaml").write_text("# Its models as missions.\ntrain_from: plain\n")
    table = page_tables.study_table(f"{tmp_path} {presets}").splitlines()
    assert table[0] == f"2 seeds per experiment, each tested on 50 paired episodes of seed 0 ({tmp_path}/report.json):"
    assert table[4] == ("| `plain` | 6.8 | 97.50 [96.50, 98.50] | 100.0 | 2.50 / 0.00 | 0.0 / 0.0 "
                        "| 1.500 [0.500, 2.500] | 2.000 | -25 % |")
    assert table[5].startswith("| `plain_as_missions` | (plain's) | 90.00 [89.00, 91.00] |")
    assert table[5].endswith("| +25 % |")


def counted(failures, collisions, **more):
    return {"episodes": 200, "failures": failures, "collisions": collisions, "timeouts": failures - collisions,
            "divergences": 0, "failure_low_pct": 0.5, "failure_high_pct": 1.5, **more}


def test_pages__failure_rates_read_both_files_once_each_row_and_leave_out_columns_none_holds(tmp_path):
    analysis, filtered = tmp_path / "failures.json", tmp_path / "filter.json"
    analysis.write_text(json.dumps({"model": "runs/a:12", "controllers": {
        "PID": counted(0, 0), "SAC": counted(3, 2)}}))
    filtered.write_text(json.dumps({"model": "runs/a:12", "rows": [
        {"controller": "SAC + PID near a plane", **counted(1, 0, mean_sum_u=1.25e5, pid_share_of_steps=0.0123,
                                                          episodes_handed=5)},
        {"controller": "PID", **counted(0, 0, mean_sum_u=1.5e5)}]}))
    assert page_tables.failure_rates(str(analysis)).splitlines()[2:] == [
        "| controller | episodes | failures (kind) | failure rate [exact 95 %] |", "|---|---:|---|---:|",
        "| PID | 200 | 0 | 0.00 % [0.50, 1.50] |",  # the interval is the file's, not made again
        "| model 12: SAC | 200 | 3 (collision 2, timeout 1) | 1.50 % [0.50, 1.50] |"]
    both = page_tables.failure_rates(f"{filtered} {filtered}").splitlines()
    assert both[4:] == ["| model 12: SAC + PID near a plane | 200 | 1 (timeout 1) | 0.50 % [0.50, 1.50] | 1.250 "
                        "| 1.23 % (5 episodes handed over) |", "| PID | 200 | 0 | 0.00 % [0.50, 1.50] | 1.500 |  |"]


def test_pages__failed_episodes_have_a_row_each_with_where_it_came_closest_and_ended(tmp_path):
    episode = {"episode": 7, "class": "wall", "overshoot": True, "closest_m": 5.66, "closest_step": 140,
               "final_distance_m": 50.24, "start_distance_m": 19.26, "pid_outcome": "success", "pid_steps": "166"}
    (tmp_path / "failures.json").write_text(json.dumps({"controllers": {"SAC": {"failed": [episode]}}}))
    table = page_tables.failed_episodes(str(tmp_path / "failures.json")).splitlines()
    assert table[-1] == "| 7 | wall, overshoot | 5.7 (140) | 50.2 | 19.3 | success, 166 steps |"


def test_pages__runs_side_by_side_take_an_interval_where_one_is_kept_and_refuse_other_episodes(run, tmp_path):
    columns = json.loads((run / "test.json").read_text())["metrics"]
    for row in columns.values():
        row.update({"timeout rate (%)": 0.0, "mean ||u|| (rad/s)": 500.0})
    (run / "test.json").write_text(json.dumps({**json.loads((run / "test.json").read_text()), "metrics": columns}))
    bare = tmp_path / "bare"  # an evaluation's metrics.json alone: its means made here, with no interval
    bare.mkdir()
    (bare / "test_metrics.json").write_text(json.dumps(
        {**columns, "SAC seed 1": {**columns["SAC seed 1"], ENERGY: 0.9, SUCCESS: 99.0}}))
    table = page_tables.runs_side_by_side(f"{run} {bare}").splitlines()
    assert table[0] == f"| 40 paired test episodes | PID | `{run}` | `{bare}` |"
    rows = {line.split(" | ")[0][2:]: line.split(" | ")[1:] for line in table[2:]}
    assert rows["success (%), per seed"] == ["100.0", "97.5 / 100.0", "97.5 / 99.0 |"]
    assert rows["success (%), mean [95 % bootstrap]"] == ["", "98.75 [97.50, 100.00]", "98.25 |"]
    assert rows["mean Σ‖u‖ (1e5 rad/s), mean [95 % bootstrap]"] == ["1.000", "0.750 (-25 %) [0.700, 0.800]",
                                                                    "0.800 (-20 %) |"]
    assert rows["Σ‖u‖ against the PID, per seed"] == ["", "-30 % / -20 %", "-30 % / -10 % |"]
    (bare / "test_metrics.json").write_text(json.dumps({**columns, "PID": {**columns["PID"], STEPS: 201.0}}))
    with pytest.raises(ValueError, match="not tested on the same episodes"):
        page_tables.runs_side_by_side(f"{run} {bare}")


def test_pages__evaluations_table_has_a_group_of_rows_per_folder_with_each_seed_and_the_saving(run, tmp_path):
    columns = json.loads((run / "test.json").read_text())["metrics"]
    for row in columns.values():
        row["timeout rate (%)"] = 0.0
    (run / "test.json").write_text(json.dumps({**json.loads((run / "test.json").read_text()), "metrics": columns}))
    missions = tmp_path / "missions"
    missions.mkdir()
    (missions / "test_metrics.json").write_text(json.dumps(
        {**columns, "PID": {**columns["PID"], ENERGY: 2.0}}))
    table = page_tables.evaluations_table(f"{run} {missions}").splitlines()
    assert table[0] == "| 40 paired episodes | PID | seed 0 | seed 1 | SAC mean [95 % bootstrap] |"
    assert table[2] == "| `run`: success (%) | 100.0 | 97.5 | 100.0 | 98.8 [97.5, 100.0] |"
    assert table[3] == "| `run`: collision / timeout (%) | 0.00 / 0.00 | 2.50 / 0.00 | 0.00 / 0.00 | 1.25 / 0.00 |"
    assert table[6] == "| `run`: Σ‖u‖ against the PID (%) | | -30 | -20 | -25 |"
    assert table[10] == "| `missions`: mean Σ‖u‖ (1e5 rad/s) | 2.000 | 0.700 | 0.800 | 0.750 |"  # no interval kept
    assert table[11] == "| `missions`: Σ‖u‖ against the PID (%) | | -65 | -60 | -62 |"


def test_pages__the_baseline_table_has_every_metric_of_the_baseline_in_each_folder(run, tmp_path):
    other = write_run(tmp_path / "other", rates(94.0, 0.4, 554.896, 3.0316), [rates(90.0, 1.0, 400.0, 2.0)])
    table = page_tables.baseline_table(f"{run} {other}").splitlines()
    assert table[2] == "| metric | `run` | `other` |"
    assert table[4:] == ["| success rate (%) | 100.0 | 94.0 |", "| collision rate (%) | 0.0 | 0.4 |",
                         "| mean steps | 200.000 | 554.896 |", "| mean Σ‖u‖ (1e5 rad/s) | 1.000 | 3.032 |"]


def test_pages__the_throughput_sentences_name_the_kept_runs_and_their_rates(tmp_path):
    task = lambda envs, devices, rate: {"what": "task", "num_envs": envs, "devices": devices, "env_steps_per_s": rate}
    (tmp_path / "env.json").write_text(json.dumps({
        "meta": {"command": "env_throughput.py", "git_commit": "abcdef123", "cpu": {"model": "A CPU"}},
        "numpy_baseline": {"env_steps_per_s": 1234.4},
        "rows": [task(64, 1, 9e4), task(4096, 1, 1.5e6), task(4096, 2, 2.655e6),
                 {"what": "physics", "num_envs": 4096, "devices": 2, "env_steps_per_s": 9e9}]}))
    update = lambda impl, seeds, rate: {"impl": impl, "seeds": seeds, "updates_per_s_aggregate": rate}
    train = lambda seeds, rate: {"seeds": seeds, "num_envs": 16, "updates_per_iteration": 4,
                                 "env_steps_per_s_aggregate": rate}
    (tmp_path / "sac.json").write_text(json.dumps({"command": "sac_throughput.py", "update": [
        update("minimal", 1, 200.0), update("auvjax", 1, 230.0), update("auvjax", 4, 260.0)],
        "train": [train(1, 900.0), train(4, 880.0)]}))
    text = page_tables.throughput(f"{tmp_path}/env.json {tmp_path}/sac.json 4096")
    assert ("at 4096 envs the task step ran at 1.50 M env-steps/s on 1 core, 2.65 M env-steps/s on 2 cores, "
            "the NumPy loop at 1,234 steps/s.") in text  # the physics-only row is not the task step
    assert "at `abcdef1`, A CPU" in text
    assert "230 updates/s for one seed (1.15x the minimal SAC's 200), 260 in aggregate for 4 seeds" in text
    assert text.endswith("at 900 env-steps/s for 1 seed, 880 env-steps/s for 4 seeds.\n")


def test_pages__validation_failures_have_a_row_per_model_against_the_pids_energy(tmp_path):
    (tmp_path / "validation.csv").write_text("model,failures,collisions,timeouts,mean_sum_u\n"
                                             "100,45,5,40,128000.0\n200,0,0,0,80000.0\n")
    (tmp_path / "pid.json").write_text(json.dumps({"row": {"episodes": 2000, "failures": 0, "mean_sum_u": 110000.0}}))
    table = page_tables.validation_failures(f"{tmp_path}/validation.csv {tmp_path}/pid.json").splitlines()
    assert table[0].startswith("2000 validation episodes (") and "the PID: 0 failures" in table[0]
    assert table[4:] == ["| 100 | 45 (5 / 40) | 1.16 |", "| 200 | 0 | 0.73 |"]
    with pytest.raises(ValueError, match="cannot read the validation rows"):
        page_tables.validation_failures(f"{tmp_path}/none.csv {tmp_path}/pid.json")
