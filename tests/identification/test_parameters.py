"""The fit's parametrisation: at theta = 0 the file's vehicle exactly, physical at any theta, and back to the file."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.dynamics.vehicle import mass_matrix
from auvjax.identification.parameters import GROUPS, Parametrisation
from auvjax.vehicles import load_vehicle
from auvjax.vehicles.physics import vehicle_params_from_data

NAMES = ("rexrov2", "bluerov2_heavy")


@pytest.mark.parametrize("name", NAMES)
def test_theta_zero_is_the_vehicle_file(name):
    p = Parametrisation(vehicles.load(name), GROUPS)
    params, current = p.vehicle(jnp.zeros(p.size))
    shipped = load_vehicle(name).physics
    for field in ("linear_damping", "quadratic_damping", "center_of_buoyancy", "buoyancy", "mass", "weight",
                  "rotor_constant", "reverse_rotor_constant"):
        zeros = np.asarray(getattr(shipped, field)) == 0  # a zero starts at 1 % of its group (it cannot be scaled)
        fitted, file_value = np.asarray(getattr(params, field)), np.asarray(getattr(shipped, field))
        np.testing.assert_allclose(fitted[~zeros], file_value[~zeros], rtol=2e-6, err_msg=field)
    np.testing.assert_allclose(params.added_mass, shipped.added_mass, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(params.mass_matrix_inv, shipped.mass_matrix_inv, rtol=1e-3, atol=1e-7)
    np.testing.assert_array_equal(current, np.zeros(3))
    np.testing.assert_allclose(params.tam, shipped.tam, atol=1e-6)


@pytest.mark.parametrize("name", NAMES)
def test_any_theta_gives_a_physical_vehicle(name):
    """Damping that only removes energy, a symmetric positive definite mass matrix, positive constants."""
    p = Parametrisation(vehicles.load(name), GROUPS)
    rng = np.random.default_rng(0)
    for _ in range(20):
        params, _ = p.vehicle(jnp.asarray(rng.normal(0.0, 2.0, p.size), jnp.float32))
        assert np.all(np.asarray(params.linear_damping) >= 0) and np.all(np.asarray(params.quadratic_damping) >= 0)
        m = np.asarray(mass_matrix(params), np.float64)
        np.testing.assert_allclose(m, m.T, atol=1e-4 * np.abs(m).max())
        assert np.linalg.eigvalsh(0.5 * (m + m.T)).min() > 0
        assert float(params.mass) > 0 and float(params.buoyancy) > 0 and float(params.rotor_constant) > 0


def test_the_rexrov2s_coupled_added_mass_keeps_its_couplings_at_theta_zero():
    p = Parametrisation(vehicles.load("rexrov2"), ("added_mass",))
    off = ~np.eye(6, dtype=bool)
    fitted = np.asarray(p.vehicle(jnp.zeros(p.size))[0].added_mass)
    assert np.abs(np.asarray(load_vehicle("rexrov2").physics.added_mass)[off]).max() > 1.0  # it has couplings
    np.testing.assert_allclose(fitted[off], np.asarray(load_vehicle("rexrov2").physics.added_mass)[off], atol=2e-3)


def test_file_fields_at_theta_zero_are_the_files_values():
    data = vehicles.load("bluerov2_heavy")
    p = Parametrisation(data, ("quadratic_damping", "added_mass", "rotor_constant", "center_of_buoyancy",
                               "buoyancy", "mass"))
    fields = p.file_fields(np.zeros(p.size), data)
    np.testing.assert_allclose(fields["quadratic_damping"], data["quadratic_damping"]["value"], rtol=1e-6)
    np.testing.assert_allclose(fields["added_mass"], data["added_mass"]["value"], rtol=1e-5, atol=1e-6)
    assert fields["rotor_constant"] == pytest.approx({"value": data["rotor_constant"]["value"],
                                                      "reverse_value": data["rotor_constant"]["reverse_value"]})
    np.testing.assert_allclose(fields["center_of_buoyancy"], data["center_of_buoyancy"]["value"], atol=1e-7)
    assert fields["volume"] == pytest.approx(data["volume"]["value"], rel=1e-6)
    assert fields["mass"] == pytest.approx(data["mass"]["value"], rel=1e-6)


@pytest.mark.parametrize("name", NAMES)
def test_a_moved_center_of_gravity_is_the_file_with_every_position_about_it(name):
    """Fitting the CoG's move d = the vehicle file whose thrusters and centre of buoyancy sit at p - d: the
    same allocation (each thruster's moment about the new CoG) and restoring lever, and the written file
    reads back to the fitted vehicle."""
    data = vehicles.load(name)
    p = Parametrisation(data, ("center_of_buoyancy", "center_of_gravity"))
    move, buoyancy_shift = np.array([0.03, -0.02, -0.05]), np.array([0.0, 0.01, 0.02])
    theta = np.concatenate([buoyancy_shift, move]) / 0.01  # both free at 1 cm per unit
    fitted, _ = p.vehicle(jnp.asarray(theta, jnp.float32))
    moved = vehicles.load(name)
    for thruster in moved["thrusters"]["value"]:
        thruster["position"] = list(np.asarray(thruster["position"]) - move)
    moved["center_of_buoyancy"]["value"] = list(np.asarray(data["center_of_buoyancy"]["value"]) + buoyancy_shift - move)
    expected = vehicle_params_from_data(moved)
    np.testing.assert_allclose(fitted.tam, expected.tam, atol=2e-6)
    np.testing.assert_allclose(fitted.center_of_buoyancy, expected.center_of_buoyancy, atol=1e-6)
    written = vehicles.load(name)
    for field, value in p.file_fields(theta, data).items():
        written[field]["value"] = value
    read_back = vehicle_params_from_data(written)
    np.testing.assert_allclose(read_back.tam, expected.tam, atol=2e-6)
    np.testing.assert_allclose(read_back.center_of_buoyancy, expected.center_of_buoyancy, atol=1e-6)
    assert [t["rpy_rad"] for t in written["thrusters"]["value"]] == [t["rpy_rad"] for t in data["thrusters"]["value"]]


def test_an_unknown_group_is_named():
    with pytest.raises(ValueError, match="unknown parameter group.*inertia.*choose from linear_damping"):
        Parametrisation(vehicles.load("bluerov2_heavy"), ("inertia",))
