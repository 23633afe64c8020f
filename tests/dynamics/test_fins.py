"""The REMUS 100 as physics: top speed, restoring frequencies, levelling, turning circles, fins at rest, accuracy.

And the package's fin dynamics against an independent NumPy model of the same equations
(tests/dynamics/fin_reference.py) on several command sequences.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.dynamics import fins, kinematics, vehicle
from auvjax.vehicles import load_vehicle
from tests.dynamics.fin_reference import FinReference

NAME = "remus100"


def _simulate(command, seconds, eta=(0, 0, -20, 0, 0, 0), nu=(0,) * 6, current=(0, 0, 0), dt=0.1, substeps=1):
    """The path (eta (k, 6), nu (k, 6)) under a held command of full-scale fractions, or a (k, 3) sequence."""
    params = load_vehicle(NAME).physics
    commands = jnp.asarray(command, jnp.float32)
    steps = int(round(seconds / dt))
    commands = jnp.broadcast_to(commands, (steps, 3)) if commands.ndim == 1 else commands
    state = vehicle.VehicleState.from_arrays(jnp.asarray(eta, jnp.float32), jnp.asarray(nu, jnp.float32),
                                             jnp.zeros(3))

    def body(s, c):
        s = vehicle.step_vehicle(params, s, c, jnp.asarray(current, jnp.float32), dt, substeps, "rk4")
        return s, (jnp.stack(s.eta), jnp.stack(s.nu), jnp.stack(s.propeller_speed))
    _, path = jax.jit(lambda s, c: jax.lax.scan(body, s, c))(state, commands)
    return tuple(np.asarray(x, np.float64) for x in path)


def test_fins__full_propeller_speed_in_still_water_gives_the_documented_2_5_m_s():
    """1525 rpm: 2.5 m/s (Allen, Vorus and Prestero 2000; Fossen 2021 §8.4.2), within 0.1 m/s.

    The tolerance: with the sources' rounded coefficients the model's own balance (1 - t) T(U) =
    1/2 rho Cd A U^2 solves to 2.55 m/s (thrust 0.9 rho D^4 n^2 K_T(J), K_T linear in J); the
    sources quote 2.5 m/s to two digits.
    """
    _, nu, actuators = _simulate([0.0, 0.0, 1.0], 60.0)
    assert actuators[-1, 2] == pytest.approx(1525 * 2 * np.pi / 60, rel=1e-4)
    assert np.ptp(nu[-100:, 0]) < 1e-3  # steady
    assert nu[-1, 0] == pytest.approx(2.5, abs=0.1)
    np.testing.assert_allclose(nu[-1, 1:], 0.0, atol=1e-5)


def _rest_jacobian(step=1e-3):
    """The derivative's Jacobian at rest by central differences (the speed's norm has no derivative at 0)."""
    params = load_vehicle(NAME).physics

    @jax.jit
    def flat(y):
        eta_dot, nu_dot = fins.fin_vehicle_derivative(params, kinematics.components(y[:6]),
                                                      kinematics.components(y[6:]), (0.0, 0.0, 0.0), (0.0,) * 3)
        return jnp.concatenate([jnp.stack(eta_dot), jnp.stack(nu_dot)])
    at_rest = np.array([0, 0, -20, 0, 0, 0] + [0] * 6, np.float32)
    columns = [(np.asarray(flat(at_rest + step * e), np.float64) - np.asarray(flat(at_rest - step * e), np.float64))
               / (2 * step) for e in np.eye(12, dtype=np.float32)]
    return np.stack(columns, axis=1), params


@pytest.mark.parametrize("axis, damping_ratio", [(3, 0.3), (4, 0.8)])
def test_fins__roll_and_pitch_oscillate_at_the_restoring_moments_frequency(axis, damping_ratio):
    """Linearised at rest, roll (pitch) has w_n = sqrt(W BG / M_ii) and the file's damping ratio (Fossen 2021)."""
    jacobian, params = _rest_jacobian()
    block = jacobian[np.ix_([axis, axis + 6], [axis, axis + 6])]
    others = [i for i in range(12) if i not in (axis, axis + 6)]
    np.testing.assert_allclose(jacobian[np.ix_([axis, axis + 6], others)], 0.0, atol=1e-3)  # decoupled at rest
    moment_arm = float(params.center_of_buoyancy[2])
    m_ii = 1.0 / float(params.mass_matrix_inv[axis, axis])
    natural = np.sqrt(float(params.weight) * moment_arm / m_ii)
    eigenvalues = np.linalg.eigvals(block)
    np.testing.assert_allclose(np.abs(eigenvalues), natural, rtol=2e-3)
    np.testing.assert_allclose(-eigenvalues.real / np.abs(eigenvalues), damping_ratio, rtol=2e-3)


def test_fins__with_no_input_it_settles_level_and_still():
    eta, nu, _ = _simulate([0.0, 0.0, 0.0], 200.0, eta=(0, 0, -20, 0.4, -0.3, 1.0), nu=(0.5, 0.2, -0.1, 0.3, 0.1, 0.2))
    np.testing.assert_allclose(eta[-1, 3:5], 0.0, atol=1e-3)
    np.testing.assert_allclose(nu[-1], 0.0, atol=2e-3)


def test_fins__a_fixed_rudder_turns_a_steady_circle_that_tightens_with_the_angle():
    radii = []
    for degrees in (5.0, 10.0, 15.0):
        eta, nu, _ = _simulate([degrees / 15.0, 0.0, 1.0], 250.0)
        speed, yaw_rate = np.hypot(nu[-300:, 0], nu[-300:, 1]), nu[-300:, 5]
        assert np.ptp(yaw_rate) < 0.02 * np.abs(yaw_rate).mean()  # steady over the last 30 s
        assert np.all(yaw_rate < 0)  # a positive rudder turns to starboard: clockwise seen from above (ENU)
        radius = float(np.mean(speed / np.abs(yaw_rate)))
        centre = eta[-300:, :2].mean(axis=0)  # about a third of a circle or more: its points' mean is inside it
        assert np.linalg.norm(eta[-300:, :2] - centre, axis=1).max() < 1.5 * radius
        radii.append(radius)
    assert radii[0] > radii[1] > radii[2] > 5.0, radii


def test_fins__the_fins_do_nothing_at_zero_relative_speed():
    params = load_vehicle(NAME).physics
    still = (0.0,) * 6
    deflected = fins.hydrodynamic_forces(params, still, (0.26, -0.26, 0.0))
    np.testing.assert_array_equal(np.asarray(jnp.stack(deflected)), 0.0)
    moving = fins.hydrodynamic_forces(params, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.26, -0.26, 0.0))
    straight = fins.hydrodynamic_forces(params, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert abs(float(moving[1])) > 0.1 and abs(float(moving[2])) > 0.1 and float(straight[1]) == 0.0


def test_fins__the_control_step_converges_to_a_100_times_finer_one():
    """30 s of a turning dive at the env's 0.1 s step (1 RK4 substep) is within 2 cm of the same at 1 ms."""
    sequence = np.repeat(np.array([[0.6, -0.3, 1.0], [-1.0, 0.5, 0.7], [0.2, 0.0, -0.3]]), 100, axis=0)
    coarse, _, _ = _simulate(sequence, 30.0)
    fine, _, _ = _simulate(np.repeat(sequence, 100, axis=0), 30.0, dt=0.001)
    assert np.abs(coarse[-1, :3] - fine[-1, :3]).max() < 0.02
    assert np.abs(coarse[-1, 3:] - fine[-1, 3:]).max() < 1e-3


SEQUENCES = {  # (k, 3) commands at 0.1 s, current ENU [m/s]
    "full_rudder_dive": (np.tile([1.0, 0.4, 1.0], (200, 1)), (0.0, 0.0, 0.0)),
    "zigzag_in_a_current": (np.repeat([[0.8, -0.2, 0.8], [-0.8, 0.2, 0.8]] * 2, 50, axis=0), (0.3, -0.2, 0.05)),
    "random_with_astern": (np.random.default_rng(0).uniform(-1, 1, (20, 3)).repeat(10, axis=0), (-0.2, 0.1, 0.0)),
}


@pytest.mark.parametrize("name", SEQUENCES)
def test_fins__the_jax_model_agrees_with_an_independent_numpy_model(name):
    """Within 5 mm and 1e-3 rad after 20 s (float32 against float64, exact lags against RK4 of them at 10 ms)."""
    commands, current = SEQUENCES[name]
    eta0, nu0 = np.array([0, 0, -20, 0.05, -0.05, 0.3]), np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    eta, nu, actuators = _simulate(commands, len(commands) * 0.1, eta=eta0, nu=nu0, current=current, substeps=10)
    reference = FinReference(vehicles.load(NAME)).run(eta0, nu0, commands, np.asarray(current), 0.1, 10)
    np.testing.assert_allclose(eta[:, :3], reference[:, :3], atol=5e-3)
    np.testing.assert_allclose(kinematics.wrap_angle(eta[:, 3:] - reference[:, 3:6]), 0.0, atol=1e-3)
    np.testing.assert_allclose(nu, reference[:, 6:12], atol=1e-3)
    np.testing.assert_allclose(actuators, reference[:, 12:], rtol=1e-4, atol=1e-4)


def test_fins__the_files_derived_numbers_follow_from_the_spheroid_and_the_time_constants():
    """Mass, inertia, Lamb's k-factors, linear damping and hull lift constants, recomputed (Fossen 2021 §8.4.2)."""
    data = vehicles.load(NAME)
    f = {key: entry["value"] for key, entry in data["fins"].items() if isinstance(entry, dict)}
    rho, length, diameter = data["fluid_density"]["value"], f["length"], f["crossflow_draft"]
    a, b = length / 2, diameter / 2
    mass = 4 / 3 * np.pi * rho * a * b**2
    inertia = np.array([2 / 5 * mass * b**2, 1 / 5 * mass * (a**2 + b**2), 1 / 5 * mass * (a**2 + b**2)])
    e = np.sqrt(1 - (b / a) ** 2)
    log = np.log((1 + e) / (1 - e))
    alpha0, beta0 = 2 * (1 - e**2) / e**3 * (0.5 * log - e), 1 / e**2 - (1 - e**2) / (2 * e**3) * log
    k_prime = e**4 * (beta0 - alpha0) / ((2 - e**2) * (2 * e**2 - (2 - e**2) * (beta0 - alpha0)))
    added = np.array([alpha0 / (2 - alpha0) * mass, beta0 / (2 - beta0) * mass, beta0 / (2 - beta0) * mass,
                      0.3 * inertia[0], k_prime * inertia[1], k_prime * inertia[2]])
    total = np.concatenate([[mass] * 3, inertia]) + added
    weight_arm = mass * data["gravity"]["value"] * data["center_of_buoyancy"]["value"][2]
    natural = np.sqrt(weight_arm / total[3:5])
    damping = np.concatenate([total[:3] / 20.0, 2 * np.array([0.3, 0.8]) * natural * total[3:5], [total[5] / 1.0]])
    assert data["mass"]["value"] == pytest.approx(mass, rel=1e-12)
    np.testing.assert_allclose(np.diag(data["inertia"]["value"]), inertia, rtol=1e-12)
    np.testing.assert_allclose(np.diag(data["added_mass"]["value"]), added, rtol=1e-12)
    np.testing.assert_allclose(-np.asarray(data["linear_damping"]["value"]), damping, rtol=1e-12)
    area = 0.7 * length * diameter
    aspect = diameter**2 / area
    assert f["hull_area"] == pytest.approx(area)
    assert f["hull_drag_coefficient"] == pytest.approx(0.42 * np.pi * b**2 / area)
    assert f["hull_lift_slope"] == pytest.approx(np.pi * aspect / (1 + np.sqrt(1 + (aspect / 2) ** 2)))
    assert f["hull_induced_drag"] == pytest.approx(1 / (np.pi * 0.7 * aspect))
    assert f["advance_max"] == pytest.approx(0.944 * 2.5 / (0.14 * 1525 / 60), abs=5e-5)
