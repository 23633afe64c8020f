"""The fitted vehicle file: the excited groups replaced and cited, the others kept, and train.py's configs read it."""

from __future__ import annotations

import datetime
import json

import numpy as np
import pytest

from auvjax import vehicles
from auvjax.config import ConfigError, EnvConfig
from auvjax.files.results import write_json_atomic as write_json
from auvjax.identification.fit import FitResult, Windows
from auvjax.identification.parameters import Parametrisation, allowed_groups
from auvjax.identification.report import fitted_vehicle, kept_groups
from auvjax.vehicles.schema import check_data
from auvjax.vehicles.vehicle import actuators_from_data


def made_up_result(parametrisation: Parametrisation, theta: np.ndarray, excited: np.ndarray) -> FitResult:
    """A FitResult with the given optimum (the writer's input; no fit run)."""
    empty = Windows(*(np.zeros((0, 1)) for _ in range(5)))
    values = np.asarray(parametrisation.values(theta), np.float64)
    return FitResult(parametrisation, theta, values, 0.01 * np.abs(values), excited, np.zeros(6), np.zeros(6), 3,
                     1.0, 0.5, empty, np.zeros((0, 1, 6)), np.zeros((0, 1, 6)), 10)


@pytest.fixture
def written(tmp_path):
    data = vehicles.load("bluerov2_heavy")
    p = Parametrisation(data, ("quadratic_damping", "buoyancy", "current"))
    theta = np.zeros(p.size, np.float32)
    theta[p.slices["quadratic_damping"]] = np.log(1.2)  # 20 % more damping
    theta[p.slices["buoyancy"]] = np.log(1.01)
    excited = np.ones(p.size, bool)
    excited[p.slices["buoyancy"]] = False  # the log does not excite it
    log = tmp_path / "dive.csv"
    log.write_text("time\n0\n")
    result = made_up_result(p, theta, excited)
    out = fitted_vehicle(data, result, str(log), today=datetime.date(2026, 12, 22))
    write_json(str(tmp_path / "fitted.json"), out)
    return data, result, tmp_path / "fitted.json"


def test_the_excited_groups_are_written_and_cited_the_rest_kept(written):
    data, result, path = written
    fitted = json.loads(path.read_text())
    assert kept_groups(result) == ["quadratic_damping"]
    np.testing.assert_allclose(fitted["quadratic_damping"]["value"],
                               [1.2 * v for v in data["quadratic_damping"]["value"]], rtol=1e-5)
    assert "dive.csv" in fitted["quadratic_damping"]["source"] and "2026-12-22" in fitted["quadratic_damping"]["source"]
    assert fitted["quadratic_damping"]["identification"]["previous"]["value"] == data["quadratic_damping"]["value"]
    assert fitted["volume"] == data["volume"]  # not excited: the file's value and source
    assert "current" not in fitted  # the dive's, not the vehicle's


def test_train_and_the_dynamics_read_a_vehicle_file_by_its_path(written):
    data, _, path = written
    params = vehicles.load_vehicle(str(path)).physics
    np.testing.assert_allclose(np.asarray(params.quadratic_damping),
                               -1.2 * np.asarray(data["quadratic_damping"]["value"]), rtol=1e-5)
    assert EnvConfig(vehicle=str(path)).vehicle == str(path)


def test_a_missing_or_broken_vehicle_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="vehicle file .*none.json does not exist"):
        EnvConfig(vehicle=str(tmp_path / "none.json"))
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(ConfigError, match="broken.json is not readable JSON"):
        EnvConfig(vehicle=str(tmp_path / "broken.json"))
    (tmp_path / "partial.json").write_text("{}")
    with pytest.raises(ConfigError, match="partial.json: lacks mass, inertia, volume"):
        EnvConfig(vehicle=str(tmp_path / "partial.json"))


@pytest.mark.parametrize("name", vehicles.names())
def test_every_group_fitted_far_from_the_file_still_passes_the_vehicle_files_checks(name, tmp_path):
    data = vehicles.load(name)
    p = Parametrisation(data, allowed_groups(actuators_from_data(data)))  # a fin vehicle's groups are its own
    log = tmp_path / "dive.csv"
    log.write_text("time\n0\n")
    for theta in np.random.default_rng(0).normal(0.0, 1.5, (5, p.size)).astype(np.float32):
        fitted = fitted_vehicle(data, made_up_result(p, theta, np.ones(p.size, bool)), str(log))
        check_data(json.loads(json.dumps(fitted)), "fitted")  # as identify.py writes it and train.py reads it


def test_a_fitted_center_of_gravity_moves_the_thrusters_and_the_buoyancy_in_the_file(tmp_path):
    data = vehicles.load("bluerov2_heavy")
    p = Parametrisation(data, ("center_of_buoyancy", "center_of_gravity"))
    move = np.array([0.02, 0.0, -0.03])
    theta = np.concatenate([np.zeros(3), move / 0.01]).astype(np.float32)
    log = tmp_path / "dive.csv"
    log.write_text("time\n0\n")
    fitted = fitted_vehicle(data, made_up_result(p, theta, np.ones(p.size, bool)), str(log))
    for new, old in zip(fitted["thrusters"]["value"], data["thrusters"]["value"], strict=True):
        np.testing.assert_allclose(new["position"], np.asarray(old["position"]) - move, atol=1e-6)
    np.testing.assert_allclose(fitted["center_of_buoyancy"]["value"],
                               np.asarray(data["center_of_buoyancy"]["value"]) - move, atol=1e-6)
    assert "centre of gravity" in fitted["thrusters"]["source"]
    assert fitted["center_of_buoyancy"]["identification"]["std_of"] == [q.label for q in p.parameters]
    assert fitted["center_of_gravity"] == data["center_of_gravity"]  # the body origin stays at the CoG
