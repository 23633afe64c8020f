"""The vehicle file's schema and physical checks: the shipped files pass unchanged, a bad file is refused in one
line naming the file, the key and the rule."""

from __future__ import annotations

import json
import warnings
from importlib import resources

import pytest

from auvjax import vehicles
from auvjax.vehicles.__main__ import main as vehicles_main
from auvjax.vehicles.schema import SCHEMA_FILE, VehicleFileError, VehicleFileWarning, check_data, schema


def raw(name):
    return json.loads(resources.files("auvjax.vehicles").joinpath(f"{name}.json").read_text(encoding="utf-8"))


def written(tmp_path, data, name="my.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


@pytest.mark.parametrize("name", vehicles.names())
def test_shipped_files_pass_and_load_as_they_are_stored(name, tmp_path):
    check_data(raw(name), name)
    assert vehicles.load(name) == raw(name)
    assert vehicles.load(written(tmp_path, raw(name))) == raw(name)  # the same numbers by path


def test_the_schema_ships_beside_the_files_and_is_no_vehicle():
    assert SCHEMA_FILE.removesuffix(".json") not in vehicles.names() and set(vehicles.names()) >= {"rexrov2"}
    assert schema()["$schema"].startswith("https://json-schema.org/")
    # every group the schema requires is in every shipped file, and it requires the groups the dynamics read
    assert {"mass", "inertia", "added_mass", "linear_damping", "thrusters", "task"} <= set(schema()["required"])
    assert {"pid", "fins", "autopilot"} <= set(schema()["properties"])  # a thruster vehicle's PID, a fin vehicle's


def _set(*keys_and_value):
    *keys, value = keys_and_value

    def edit(data):
        for key in keys[:-1]:
            data = data[key]
        data[keys[-1]] = value
    return edit


BAD_FILES = [  # (an edit of the RexROV 2's file, the message after "vehicle file PATH: ")
    (_set("mass", "value", -5), "mass.value must be > 0 [kg], got -5"),
    (_set("mass", "value", float("nan")), "mass.value must be a finite number [kg], got NaN"),
    (_set("mass", 13.5), "mass must be a {value, unit, source} group, got 13.5"),
    (_set("mass", "value", True), "mass.value must be a finite number [kg], got True"),
    (lambda d: d.pop("added_mass"), "lacks added_mass; start from a shipped vehicle's file"),
    (_set("linear_damping", "value", 2, 1.0), "linear_damping.value[2] must be <= 0 [N s/m, N m s/rad], got 1.0"),
    (_set("quadratic_damping", "value", [-1.0] * 5), "quadratic_damping.value must be a list of 6 finite numbers"),
    (_set("volume", "value", 0), "volume.value must be > 0 [m^3], got 0"),
    (_set("fluid_density", "value", -1028), "fluid_density.value must be > 0 [kg/m^3]"),
    (_set("inertia", "value", [1, 2, 3]), "inertia.value[0] must be a list of 3 finite numbers, got 1"),
    (_set("inertia", "value", 0, 1, 100.0), "inertia.value must be symmetric, got [0][1] = 100 and [1][0] = 1.44"),
    (_set("inertia", "value", 0, 0, -1.0), "inertia.value must be positive definite, its smallest eigenvalue is"),
    (_set("added_mass", "value", 0, 1, 100.0), "added_mass.value must be symmetric, got [0][1] = 100"),
    (_set("added_mass", "value", 0, 0, -5000.0),
     "added_mass.value: the mass matrix M_RB + M_A must be positive definite"),
    (_set("thrusters", "value", []), "thrusters.value must be a list of one or more mappings of position, rpy_rad"),
    (lambda d: d["thrusters"]["value"].__delitem__(slice(3, None)),
     "thrusters.value: the allocation matrix has rank 3 < 6, the thrusters cannot push on every axis"),
    (_set("thrusters", "value", 0, "position", [float("inf"), 0, 0]),
     "thrusters.value[0].position[0] must be a finite number [m], got inf"),
    (_set("center_of_gravity", "value", [0, 0, 0.1]), "center_of_gravity.value must be [0, 0, 0]"),
    (_set("rotor_constant", "reverse_value", 0), "rotor_constant.reverse_value must be > 0 [N/(rad/s)^2], got 0"),
    (_set("pid", "kp", 0, -1), "pid.kp[0] must be >= 0, got -1"),
    (_set("task", "half_width", {"simple": 10}), "task.half_width lacks hard"),
    (_set("fully_actuated", "yes"), "fully_actuated must be true or false, got 'yes'"),
]


@pytest.mark.parametrize("edit, message", BAD_FILES)
def test_a_bad_vehicle_file_is_one_line_naming_the_file_the_key_and_the_rule(tmp_path, edit, message):
    data = raw("rexrov2")
    edit(data)
    path = written(tmp_path, data)
    with pytest.raises(VehicleFileError) as error:
        vehicles.load(path)
    assert str(error.value).startswith(f"vehicle file {path}: {message}") and "\n" not in str(error.value)


def test_an_underactuated_vehicle_that_says_so_loads_with_a_warning(tmp_path):
    data = raw("rexrov2")
    del data["thrusters"]["value"][3:]
    data["fully_actuated"] = False
    with pytest.warns(VehicleFileWarning, match="rank 3 < 6"):
        assert len(vehicles.load(written(tmp_path, data))["thrusters"]["value"]) == 3
    data["fully_actuated"] = True
    with warnings.catch_warnings(), pytest.raises(VehicleFileError, match="rank 3"):
        warnings.simplefilter("error")
        vehicles.load(written(tmp_path, data))


def test_the_check_command_names_each_good_file_and_stops_at_a_bad_one(tmp_path, capsys):
    good = written(tmp_path, raw("bluerov2_heavy"), "good.json")
    assert vehicles_main(["check", "rexrov2", good]) == 0
    assert capsys.readouterr().out.splitlines() == ["rexrov2: ok (6 thrusters)", f"{good}: ok (8 thrusters)"]
    bad = raw("rexrov2")
    bad["mass"]["value"] = -5
    assert vehicles_main(["check", good, written(tmp_path, bad, "bad.json")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: vehicle file {tmp_path / 'bad.json'}: mass.value must be > 0 [kg], got -5\n"
    assert vehicles_main(["schema"]) == 0 and json.loads(capsys.readouterr().out) == schema()
