"""The dive log: what identify.py reads, and the bad logs it refuses with one line and exit 2."""

from __future__ import annotations

import numpy as np
import pytest

from auvjax.identification.log import DiveLog, LogError, columns, read_log, write_log

THRUSTERS = 8  # the BlueROV2 Heavy's


def small_log(samples: int = 30, position: bool = True) -> DiveLog:
    rng = np.random.default_rng(0)
    return DiveLog(time=np.arange(samples) * 0.1, commands=rng.uniform(-300, 300, (samples, THRUSTERS)),
                   attitude=rng.uniform(-0.2, 0.2, (samples, 3)), velocity=rng.normal(0, 0.3, (samples, 6)),
                   position=rng.normal(0, 1, (samples, 3)) if position else None)


def write_rows(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(str(v) for v in row) for row in rows) + "\n")


def test_a_written_log_reads_back_to_float_precision(tmp_path):
    log = small_log()
    write_log(str(tmp_path / "dive.csv"), log)
    back = read_log(str(tmp_path / "dive.csv"), THRUSTERS)
    for name in ("time", "commands", "attitude", "velocity", "position"):
        np.testing.assert_allclose(getattr(back, name), getattr(log, name), rtol=1e-8, atol=1e-9)


def test_position_is_optional(tmp_path):
    write_log(str(tmp_path / "dive.csv"), small_log(position=False))
    assert read_log(str(tmp_path / "dive.csv"), THRUSTERS).position is None


def bad_logs(tmp_path):
    log = small_log()
    write_log(str(tmp_path / "good.csv"), log)
    header = list(columns(THRUSTERS))
    rows = [line.split(",") for line in (tmp_path / "good.csv").read_text().splitlines()[1:]]
    cases = {}
    nan = [row[:] for row in rows]
    nan[4][header.index("u")] = "nan"
    cases["nan"] = (header, nan, "line 6, column u is nan")
    unsorted = [row[:] for row in rows]
    unsorted[3], unsorted[4] = unsorted[4], unsorted[3]
    cases["unsorted"] = (header, unsorted, "time does not increase at line 6")
    repeated = [row[:] for row in rows]
    repeated[7][0] = repeated[6][0]
    cases["repeated"] = (header, repeated, "time does not increase at line 9")
    six = [h for h in header if h not in ("thruster_6", "thruster_7")]
    cases["thrusters"] = (six, [[v for h, v in zip(header, row, strict=True) if h in six] for row in rows],
                          "has 6 thruster columns .* the vehicle has 8")
    no_yaw = [h for h in header if h != "yaw"]
    cases["missing"] = (no_yaw, [[v for h, v in zip(header, row, strict=True) if h != "yaw"] for row in rows],
                        "lacks the column.s. yaw")
    cases["text"] = (header, [row[:1] + ["fast"] + row[2:] if i == 2 else row for i, row in enumerate(rows)],
                     "line 4, column thruster_0: 'fast' is not a number")
    return cases


@pytest.mark.parametrize("case", ["nan", "unsorted", "repeated", "thrusters", "missing", "text"])
def test_a_bad_log_is_one_clear_error(tmp_path, case):
    header, rows, message = bad_logs(tmp_path)[case]
    write_rows(tmp_path / "bad.csv", header, rows)
    with pytest.raises(LogError, match=message):
        read_log(str(tmp_path / "bad.csv"), THRUSTERS)


@pytest.mark.parametrize("case", ["nan", "unsorted", "thrusters", "missing"])
def test_identify_refuses_a_bad_log_with_one_line_and_exit_2(load_script, tmp_path, capsys, case):
    header, rows, message = bad_logs(tmp_path)[case]
    write_rows(tmp_path / "bad.csv", header, rows)
    with pytest.raises(SystemExit) as stop:
        load_script("identify.py").main(["--log", str(tmp_path / "bad.csv"), "--vehicle", "bluerov2_heavy",
                                         "--fit", "added_mass", "--out", str(tmp_path / "new.json")])
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("error: dive log") and "\n" not in error
    assert not (tmp_path / "new.json").exists()


def test_identify_names_a_missing_log_and_an_unknown_vehicle(load_script, tmp_path, capsys):
    for argv, words in ((["--log", str(tmp_path / "none.csv"), "--vehicle", "bluerov2_heavy"], "does not exist"),
                        (["--log", "x.csv", "--vehicle", "bluerov3"], "unknown vehicle 'bluerov3'")):
        with pytest.raises(SystemExit) as stop:
            load_script("identify.py").main(argv + ["--fit", "mass", "--out", str(tmp_path / "new.json")])
        assert stop.value.code == 2 and words in capsys.readouterr().err
