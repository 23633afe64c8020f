"""Bad input to train.py, evaluate.py, study.py and identify.py: exit code 2, one line naming the problem, no file
written or changed. One table per command: options out of range, bad presets, bad vehicle files (every one of them
refused by the vehicle file's checks, auvjax.vehicles.schema) and bad dive logs."""

import json
from pathlib import Path

import numpy as np
import pytest

from auvjax.identification.log import DiveLog, write_log

REPO = Path(__file__).resolve().parents[2]


def snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


PRESETS = {
    "four_envs.yaml": "num_envs: four\n",
    "hidden.yaml": "sac:\n  hidden_sizes: 16\n",
    "typo.yaml": "sac:\n  learning_rat: 1e-3\n",
    "pid_typo.yaml": "pid:\n  max_thurst: 1000\n",
    "smoke.yaml": (REPO / "configs" / "train_smoke.yaml").read_text(),
    "unclosed.yaml": "total_episodes: [1,\n",  # not YAML: the list is never closed
}
BINARY_PRESETS = {"binary.yaml": b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR"}  # a PNG given as --config
VEHICLE_EDITS = {  # bad vehicle files: the RexROV 2's with one edit
    "negative_mass.json": lambda d: d["mass"].update(value=-5),
    "nan_mass.json": lambda d: d["mass"].update(value=float("nan")),
    "energy_damping.json": lambda d: d["linear_damping"]["value"].__setitem__(0, 1.0),  # stored negative: +1 adds
    "no_added_mass.json": lambda d: d.pop("added_mass"),
    "number_mass.json": lambda d: d.update(mass=13.5),
}
MACHINE_MEMORY = 16 * 2**30  # the memory the resource check is told the machine has, whatever runs the tests

TRAIN_CASES = [
    (["--num-envs", "2.5"], "Error parsing --num-envs"),
    (["--reward", "v9"], "invalid choice 'v9' for argument '--reward'"),
    (["--nosuch", "3"], "Unrecognized options: --nosuch"),
    (["--num-envs", "0"], "train.num_envs must be >= 1, got 0"),
    (["--observation", "sonar"], "unknown observation variant 'sonar'"),
    (["--max-command-rad-s", "300"], "must be at most the thrusters' limit 240.85 rad/s"),
    (["--grid", "sac.alpaca=0.1"], "train.grid: 'sac.alpaca' cannot differ between the members of one program"),
    (["--grid", "sac.alpha=0.1,x"], "train.grid: the values of sac.alpha must be numbers"),
    (["--grid", "sac.alpha"], "train.grid entry 'sac.alpha' must read FIELD=V1,V2,..."),
    (["--grid", "sac.tau=0.1", "sac.tau=0.2"], "train.grid names sac.tau twice"),
    (["--grid", "sac.gamma=0.99,1.5"], "train.grid setting sac.gamma=1.5: sac.tau must be in (0, 1] and sac.gamma"),
    (["--shaping-gamma", "0.995", "--grid", "sac.gamma=0.99,0.999"],
     "train.grid setting sac.gamma=0.999: env.shaping_gamma (0.995) must lie in [sac.gamma, 1]"),
    (["--algorithm", "v3", "--grid", "sac.alpha=0.1,0.2"], "train.grid: v3 learns its temperature"),
    (["--learning-rate", "0"], "sac.learning_rate must be a finite number > 0, got 0.0"),
    (["--input-length-scale", "0"], "sac.input_length_scale must be a finite number > 0 [m], got 0.0"),
    (["--max-minutes", "0"], "train.max_minutes must be a finite number of minutes > 0"),
    (["--success-radius", "inf"], "env.success_radius must be a finite number, got inf"),
    (["--control-dt", "nan"], "env.control_dt must be a finite number, got nan"),
    (["--checkpoint-episodes", "0", "100"], "train.checkpoint_episodes must all be >= 1"),
    (["--shaping-gamma", "0.5"], "env.shaping_gamma (0.5) must lie in [sac.gamma, 1]"),
    (["--validation-episodes", "0"], "train.validation_episodes must be >= 1"),
    (["--config", "nope.yaml"], "cannot read preset nope.yaml"),
    (["--config", "four_envs.yaml"], "train.num_envs must be an integer, got 'four' (str)"),
    (["--config", "hidden.yaml"], "sac.hidden_sizes must be a list of integers, got 16 (int)"),
    (["--config", "typo.yaml"], "learning_rat"),
    (["--resume"], "--resume: run folder"),
    (["--config", "binary.yaml"], "binary.yaml is not a YAML text file (it is not UTF-8"),
    (["--config", "unclosed.yaml"],
     "unclosed.yaml is not valid YAML: expected the node content, but found '<stream end>' (line 2, column 1)"),
    (["--hidden-sizes", "0", "16"], "sac.hidden_sizes must all be >= 1"),
    (["--config", "smoke.yaml", "--seeds", "100000"],
     "this run needs about 312.5 GiB of memory (state 14.55 GiB for 100000 member(s)"),
    (["--buffer-size", "2000000000"], "GiB of memory (state 443."),
    (["--batch-size", "0"], "sac.buffer_size must be >= sac.batch_size >= 1"),
    (["--actor-average", "1.5"], "sac.actor_average"),
    (["--stop-energy-ratio", "0"], "train.stop_energy_ratio"),
    (["--stop-patience", "0"], "train.stop_patience"),
    (["--learning-rate", "nan"], "sac.learning_rate must be a finite number"),
    (["--vehicle", "negative_mass.json"], "vehicle file negative_mass.json: mass.value must be > 0 [kg], got -5"),
    (["--vehicle", "nan_mass.json"], "vehicle file nan_mass.json: mass.value must be a finite number [kg], got NaN"),
    (["--vehicle", "energy_damping.json"], "energy_damping.json: linear_damping.value[0] must be <= 0"),
    (["--vehicle", "no_added_mass.json"], "vehicle file no_added_mass.json: lacks added_mass"),
    (["--vehicle", "number_mass.json"], "number_mass.json: mass must be a {value, unit, source} group, got 13.5"),
    (["--vehicle", "none.json"], "vehicle file none.json does not exist"),
]

EVAL_CASES = [
    (["--episodes", "x"], "Error parsing --episodes"),
    (["--episodes", "0"], "episodes"),
    (["--max-thrust", "inf"], "pid.max_thrust must be a finite number, got inf"),
    (["--model", "no_such_run"], "no_such_run"),
    (["--all-seeds"], "all_seeds needs --model"),
    (["--config", "pid_typo.yaml"], "max_thurst"),
    (["--config", "typo.yaml"], "unknown key(s) in typo.yaml: sac"),
    (["--vehicle", "negative_mass.json"], "vehicle file negative_mass.json: mass.value must be > 0 [kg], got -5"),
    (["--vehicle", "no_added_mass.json"], "vehicle file no_added_mass.json: lacks added_mass"),
]


OUT_DIR_A_FILE = (["--out-dir", "afile"], "is a file, not a folder")

STUDY_PRESETS = ["--presets-dir", str(REPO / "configs" / "study")]
STUDY_CASES = [
    (["sac_v1", *STUDY_PRESETS, "--total-episodes", "0"], "--total-episodes must be >= 1, got 0"),
    (["sac_v1", *STUDY_PRESETS, "--seeds", "0"], "--seeds and --episodes must be >= 1, got 0 and 500"),
    (["nope", *STUDY_PRESETS], "unknown preset 'nope'"),
    (["unclosed", "--presets-dir", "."], "unclosed.yaml is not valid YAML"),
]


@pytest.mark.parametrize("script, argv, expected",
                         [("train.py", *case) for case in [*TRAIN_CASES, OUT_DIR_A_FILE]]
                         + [("evaluate.py", *case) for case in [*EVAL_CASES, OUT_DIR_A_FILE]]
                         + [("study.py", *case) for case in STUDY_CASES])
def test_bad_input__exits_2_with_one_line_and_writes_nothing(
        load_script, tmp_path, monkeypatch, capsys, script, argv, expected):
    monkeypatch.chdir(tmp_path)
    write_inputs(tmp_path)
    monkeypatch.setattr("auvjax.training.resources.available_memory", lambda: MACHINE_MEMORY)
    (tmp_path / "afile").write_text("keep")
    before = snapshot(tmp_path)
    out = [] if "--out-dir" in argv else ["--out-dir", "run"]
    assert_one_line_exit_2(load_script(script).main, [*argv, *out], expected, capsys)
    assert snapshot(tmp_path) == before and not (tmp_path / "run").exists()


def write_inputs(folder):
    """The bad presets, vehicle files and dive logs the tables name, in `folder`."""
    for name, text in PRESETS.items():
        (folder / name).write_text(text)
    for name, data in BINARY_PRESETS.items():
        (folder / name).write_bytes(data)
    for name, edit in VEHICLE_EDITS.items():
        data = json.loads((REPO / "auvjax" / "vehicles" / "rexrov2.json").read_text())
        edit(data)
        (folder / name).write_text(json.dumps(data))
    write_logs(folder)


def assert_one_line_exit_2(main, argv, expected, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2, err
    assert err.startswith("error: ") and "\n" not in err and expected in err, err


def write_logs(folder, thrusters=8):
    """good.csv (a short dive of the BlueROV2 Heavy's 8 thrusters) and the bad logs of IDENTIFY_CASES."""
    rng = np.random.default_rng(0)
    samples = 40
    log = DiveLog(time=np.arange(samples) * 0.1, commands=rng.uniform(-300, 300, (samples, thrusters)),
                  attitude=rng.uniform(-0.2, 0.2, (samples, 3)), velocity=rng.normal(0, 0.3, (samples, 6)),
                  position=None)
    write_log(str(folder / "good.csv"), log)
    header, *rows = (folder / "good.csv").read_text().splitlines()
    columns = header.split(",")
    table = lambda head, body: "\n".join([head, *body]) + "\n"
    (folder / "empty.csv").write_text("")
    (folder / "binary.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    keep = [i for i, name in enumerate(columns) if name != "yaw"]
    pick = lambda line, indices: ",".join(line.split(",")[i] for i in indices)
    (folder / "no_yaw.csv").write_text(table(pick(header, keep), [pick(r, keep) for r in rows]))
    for name, value in (("nan.csv", "nan"), ("inf.csv", "inf")):
        bad = rows[5].split(",")
        bad[columns.index("u")] = value
        (folder / name).write_text(table(header, [*rows[:5], ",".join(bad), *rows[6:]]))
    (folder / "backwards.csv").write_text(table(header, [rows[0], rows[2], rows[1], *rows[3:]]))
    (folder / "short.csv").write_text(table(header, rows[:1]))
    six = [i for i, name in enumerate(columns) if name not in ("thruster_6", "thruster_7")]
    (folder / "six_thrusters.csv").write_text(table(pick(header, six), [pick(r, six) for r in rows]))


MAKE_LOG = ["--make-log", "made.csv", "--vehicle", "bluerov2_heavy"]
FIT = ["--vehicle", "bluerov2_heavy", "--fit", "added_mass", "--out", "new.json", "--log"]
IDENTIFY_CASES = [
    ([*MAKE_LOG, "--rate", "0"], "--rate must be a finite number of samples per second > 0, got 0.0"),
    ([*MAKE_LOG, "--rate", "nan"], "--rate must be a finite number"),
    ([*MAKE_LOG, "--seconds", "-5"], "--seconds must be finite and give at least 2 samples at --rate 10.0"),
    ([*MAKE_LOG, "--seconds", "0.01"], "--seconds must be finite and give at least 2 samples"),
    ([*MAKE_LOG, "--sensor-noise", "0.2", "0.1"], "--sensor-noise LOW HIGH must be finite with 0 <= LOW <= HIGH"),
    ([*MAKE_LOG, "--sensor-noise", "-1", "0.1"], "--sensor-noise LOW HIGH must be finite with 0 <= LOW <= HIGH"),
    ([*MAKE_LOG, "--action-noise", "0", "2"], "--action-noise LOW HIGH must be finite with 0 <= LOW <= HIGH <= 1"),
    ([*MAKE_LOG, "--current", "nan", "0", "0"], "--current X Y Z must be finite, at most 5 m/s in speed"),
    ([*MAKE_LOG, "--current", "9", "0", "0"], "--current X Y Z must be finite, at most 5 m/s in speed, got 9.0"),
    ([*MAKE_LOG, "--window", "2"], "--window must be >= 3 samples, got 2"),
    ([*MAKE_LOG, "--max-steps", "0"], "--max-steps must be >= 1, got 0"),
    (["--make-log", "made.csv", "--vehicle", "negative_mass.json"], "negative_mass.json: mass.value must be > 0"),
    (["--make-log", "made.csv", "--vehicle", "nan_mass.json"], "nan_mass.json: mass.value must be a finite number"),
    (["--make-log", "made.csv", "--vehicle", "number_mass.json"], "mass must be a {value, unit, source} group"),
    (["--make-log", "made.csv", "--vehicle", "no_added_mass.json"], "no_added_mass.json: lacks added_mass"),
    (["--make-log", "made.csv", "--vehicle", "energy_damping.json"], "linear_damping.value[0] must be <= 0"),
    ([*FIT, "none.csv"], "dive log none.csv does not exist"),
    ([*FIT, "empty.csv"], "dive log empty.csv lacks the column(s) time"),
    ([*FIT, "binary.csv"], "dive log binary.csv is not a text CSV file (it is not UTF-8)"),
    ([*FIT, "no_yaw.csv"], "dive log no_yaw.csv lacks the column(s) yaw"),
    ([*FIT, "nan.csv"], "dive log nan.csv: line 7, column u is nan"),
    ([*FIT, "inf.csv"], "dive log inf.csv: line 7, column u is inf"),
    ([*FIT, "backwards.csv"], "dive log backwards.csv: time does not increase at line 4 (0.2 s then 0.1 s)"),
    ([*FIT, "short.csv"], "dive log short.csv has 1 sample(s)"),
    ([*FIT, "six_thrusters.csv"], "dive log six_thrusters.csv has 6 thruster columns"),
    ([*FIT, "good.csv", "--window", "21"], "a fit needs 5 (one held out)"),
    (["--vehicle", "bluerov2_heavy", "--fit", "inertia", "--out", "new.json", "--log", "good.csv"],
     "unknown parameter group(s) inertia for a vehicle of thrusters; choose from linear_damping, quadratic_damping"),
    (["--vehicle", "remus100", "--fit", "quadratic_damping", "fin_lift", "--out", "new.json", "--log", "good.csv"],
     "unknown parameter group(s) quadratic_damping for a vehicle of fins; choose from linear_damping, added_mass"),
    (["--vehicle", "remus100", "--fit", "fin_lift", "--out", "new.json", "--log", "good.csv"],
     "dive log good.csv lacks the column(s) rudder, stern_planes, propeller"),
]


@pytest.mark.parametrize("argv, expected", IDENTIFY_CASES)
def test_identify_bad_input__exits_2_with_one_line_and_writes_nothing(
        load_script, tmp_path, monkeypatch, capsys, argv, expected):
    monkeypatch.chdir(tmp_path)
    write_inputs(tmp_path)
    before = snapshot(tmp_path)
    assert_one_line_exit_2(load_script("identify.py").main, argv, expected, capsys)
    assert snapshot(tmp_path) == before
