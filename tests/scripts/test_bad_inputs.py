"""Bad input to train.py, evaluate.py and study.py: exit code 2, one line naming the problem, no file written or
changed."""

from pathlib import Path

import pytest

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
     "this run needs about 84.5 GiB of memory (state 14.55 GiB for 100000 member(s)"),
    (["--buffer-size", "2000000000"], "GiB of memory (state 443."),
]

EVAL_CASES = [
    (["--episodes", "x"], "Error parsing --episodes"),
    (["--episodes", "0"], "episodes"),
    (["--max-thrust", "inf"], "pid.max_thrust must be a finite number, got inf"),
    (["--model", "no_such_run"], "no_such_run"),
    (["--all-seeds"], "all_seeds needs --model"),
    (["--config", "pid_typo.yaml"], "max_thurst"),
    (["--config", "typo.yaml"], "unknown key(s) in typo.yaml: sac"),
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
    for name, text in PRESETS.items():
        (tmp_path / name).write_text(text)
    for name, data in BINARY_PRESETS.items():
        (tmp_path / name).write_bytes(data)
    monkeypatch.setattr("auvjax.training.resources.available_memory", lambda: MACHINE_MEMORY)
    (tmp_path / "afile").write_text("keep")
    before = snapshot(tmp_path)
    out = [] if "--out-dir" in argv else ["--out-dir", "run"]
    with pytest.raises(SystemExit) as exit_:
        load_script(script).main([*argv, *out])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2, err
    assert err.startswith("error: ") and "\n" not in err and expected in err, err
    assert snapshot(tmp_path) == before and not (tmp_path / "run").exists()
