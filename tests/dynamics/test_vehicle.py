"""Physics of the RexROV 2 model: each test asserts a law, a limit or a reference value."""

import hashlib
import json
from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.dynamics import actuators, hydrodynamics, rigid_body, vehicle
from auvjax.vehicles import geometry, load_vehicle
from auvjax.vehicles.physics import neutrally_buoyant

PARAMS = load_vehicle("rexrov2").physics
ZERO3 = jnp.zeros(3)


def _state(eta=(0, 0, -20, 0, 0, 0), nu=(0,) * 6, prop=(0,) * 6):
    return vehicle.VehicleState.from_arrays(jnp.array(eta, jnp.float32), jnp.array(nu, jnp.float32),
                                            jnp.array(prop, jnp.float32))


def _decoupled_neutral_params():
    """The analytic limit where surge, heave and yaw decouple exactly.

    RexROV 2 damping and thrusters, but B = W, the CoB at the CoG, diagonal inertia and a
    diagonal added mass with equal translational entries. Without the last two the straight
    run is not an equilibrium: the Munk moment (sway added mass > surge) makes the real
    vehicle directionally unstable, and the inertia products couple yaw into roll and pitch.
    """
    p = neutrally_buoyant(load_vehicle("rexrov2").physics)
    diag = np.diag(np.asarray(p.added_mass))
    diag = np.concatenate([np.full(3, diag[:3].mean()), diag[3:]])
    p = p.replace(added_mass=jnp.diag(jnp.asarray(diag, jnp.float32)), center_of_buoyancy=jnp.zeros(3),
                  inertia=jnp.diag(jnp.diag(p.inertia)))
    return p.replace(mass_matrix_inv=jnp.linalg.inv(vehicle.mass_matrix(p)))


def _command_for_wrench(params, wrench):
    thrusts = np.linalg.solve(np.asarray(params.tam, np.float64), np.asarray(wrench, np.float64))
    command = actuators.command_for_thrust(float(params.rotor_constant), float(params.reverse_rotor_constant), thrusts)
    return jnp.asarray(command, jnp.float32)


def _simulate(params, state, command, current, seconds, dt=0.1, scheme="rk4", substeps=1):
    def body(s, _):
        return vehicle.step_vehicle(params, s, command, current, dt, substeps, scheme), None
    return jax.jit(lambda s: jax.lax.scan(body, s, None, length=int(round(seconds / dt)))[0])(state)


def test_vehicle__mass_matrix_is_symmetric_positive_definite():
    m = np.asarray(vehicle.mass_matrix(PARAMS), np.float64)
    np.testing.assert_allclose(m, m.T, atol=1e-3)
    assert np.linalg.eigvalsh(m).min() > 100.0
    np.testing.assert_allclose(np.asarray(PARAMS.mass_matrix_inv) @ m, np.eye(6), atol=1e-4)


def test_vehicle__net_buoyancy_is_263_newtons():
    assert float(PARAMS.buoyancy - PARAMS.weight) == pytest.approx(263.24, abs=0.05)


def test_vehicle__coriolis_terms_do_no_work():
    nus = np.asarray(jax.random.normal(jax.random.key(1), (20, 6)), np.float64)
    mass, inertia, added = (np.asarray(x, np.float64) for x in (PARAMS.mass, PARAMS.inertia, PARAMS.added_mass))
    for nu in nus:
        c_rb = np.array(rigid_body.rigid_body_coriolis(mass, inertia, tuple(nu[:3]), tuple(nu[3:])))
        c_a = np.array(hydrodynamics.added_mass_coriolis(added, tuple(nu)))
        scale = np.linalg.norm(c_rb) * np.linalg.norm(nu) + 1.0
        assert abs(nu @ c_rb) < 1e-9 * scale
        assert abs(nu @ c_a) < 1e-9 * (np.linalg.norm(c_a) * np.linalg.norm(nu) + 1.0)
        assert np.linalg.norm(c_a) > 0.0  # the term is really there


def test_vehicle__damping_alone_never_adds_kinetic_energy():
    params = neutrally_buoyant(load_vehicle("rexrov2").physics).replace(center_of_buoyancy=jnp.zeros(3))
    nu0 = jnp.array([1.2, -0.8, 0.5, 0.3, -0.2, 0.6])

    def body(s, _):
        s = vehicle.step_vehicle(params, s, jnp.zeros(6), ZERO3, 0.1, 1, "rk4")
        return s, vehicle.kinetic_energy(params, jnp.stack(s.nu))

    _, energy = jax.jit(lambda s: jax.lax.scan(body, s, None, length=200))(_state(nu=nu0))
    energy = np.concatenate([[float(vehicle.kinetic_energy(params, nu0))], np.asarray(energy)])
    assert np.all(np.diff(energy) <= 1e-6 * energy[0])
    assert energy[-1] < 0.05 * energy[0]


def test_vehicle__at_rest_rises_with_the_net_buoyancy_acceleration():
    _, nu_dot = vehicle.state_derivative(PARAMS, _state(), ZERO3)
    net = float(PARAMS.buoyancy - PARAMS.weight)
    expected = np.asarray(PARAMS.mass_matrix_inv, np.float64) @ np.array([0, 0, net, 0, 0, 0])
    np.testing.assert_allclose(np.asarray(nu_dot), expected, rtol=1e-4, atol=1e-7)
    assert nu_dot[2] > 0.04  # upward (z up), about 263 N / (m + Z_wdot)


def test_vehicle__neutrally_buoyant_at_rest_stays_at_rest():
    params = neutrally_buoyant(load_vehicle("rexrov2").physics)
    eta_dot, nu_dot = vehicle.state_derivative(params, _state(), ZERO3)
    np.testing.assert_allclose(np.asarray(nu_dot), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(eta_dot), 0.0, atol=1e-7)


def test_vehicle__buoyancy_vanishes_above_the_surface():
    np.testing.assert_allclose(rigid_body.submerged_fraction(jnp.array([-5.0, -0.8, 0.0, 2.0]), 1.6), [1, 1, 0, 0])
    assert float(rigid_body.submerged_fraction(jnp.array(-0.4), 1.6)) == pytest.approx(0.75)


@pytest.mark.parametrize(
    "axis, wrench_value, linear, quadratic",
    [(0, 800.0, 74.82, 748.22), (2, 1500.0, 728.4, 1821.01), (5, 300.0, 105.0, 523.27)],
    ids=["surge", "heave", "yaw"],
)
def test_vehicle__constant_wrench_gives_the_analytic_steady_speed(axis, wrench_value, linear, quadratic):
    params = _decoupled_neutral_params()
    wrench = np.zeros(6)
    wrench[axis] = wrench_value
    # Deep start: a 60 s heave run must not reach the surface, where buoyancy fades.
    command = _command_for_wrench(params, wrench)
    final = _simulate(params, _state(eta=(0, 0, -500, 0, 0, 0)), command, ZERO3, seconds=60.0)
    speed = float(final.nu[axis])
    expected = (-linear + np.sqrt(linear**2 + 4 * quadratic * wrench_value)) / (2 * quadratic)
    assert speed == pytest.approx(expected, rel=2e-3)
    others = np.delete(np.asarray(jnp.stack(final.nu)), axis)
    assert np.all(np.abs(others) < 1e-3)


def test_vehicle__propeller_reaches_63_percent_after_one_time_constant():
    command = jnp.full(6, 200.0)
    after = vehicle.step_vehicle(PARAMS, _state(), command, ZERO3, 0.05, 1, "rk4")
    np.testing.assert_allclose(np.asarray(jnp.stack(after.propeller_speed)), 200.0 * (1 - np.exp(-1.0)), rtol=1e-5)
    # The exact lag composes: two half steps equal one step.
    half = vehicle.step_vehicle(PARAMS, _state(), command, ZERO3, 0.025, 1, "rk4")
    half = vehicle.step_vehicle(PARAMS, half, command, ZERO3, 0.025, 1, "rk4")
    np.testing.assert_allclose(np.asarray(jnp.stack(half.propeller_speed)),
                               np.asarray(jnp.stack(after.propeller_speed)), rtol=1e-5)


def test_vehicle__tam_from_geometry_matches_the_reference_tam():
    data = vehicles.load("rexrov2")
    thrusters = data["thrusters"]["value"]
    tam = geometry.allocation_matrix([t["position"] for t in thrusters], [t["rpy_rad"] for t in thrusters])
    np.testing.assert_allclose(tam, np.asarray(data["tam_reference"]["value"]), atol=1e-6)
    np.testing.assert_allclose(np.asarray(PARAMS.tam), tam, atol=1e-7)


def test_vehicle__rk4_at_default_step_is_within_1cm_of_a_100x_finer_reference():
    t = np.arange(200) * 0.1
    commands = jnp.asarray(np.stack([240 * np.sin(0.3 * t + i) for i in range(6)], 1), jnp.float32)
    current = jnp.array([0.6, -0.3, 0.1])
    state0 = _state(eta=(0, 0, -20, 0, 0, 0.3))

    def run(fine):
        def body(s, c):
            fine_step = lambda i, s, c=c: vehicle.step_vehicle(PARAMS, s, c, current, 0.1 / fine, 1, "rk4")
            s = jax.lax.fori_loop(0, fine, fine_step, s)
            return s, jnp.stack(s.eta)
        return np.asarray(jax.jit(lambda s: jax.lax.scan(body, s, commands)[1])(state0))

    coarse, reference = run(1), run(100)
    error = np.linalg.norm(coarse[:, :3] - reference[:, :3], axis=1)
    travel = np.linalg.norm(reference[-1, :3] - reference[0, :3])
    assert travel > 5.0 and np.ptp(np.unwrap(reference[:, 5])) > 1.0  # it really thrusts and turns
    assert error.max() < 0.01


def test_vehicle__no_nan_over_1000_steps_at_full_thrust_in_1mps_current():
    current = hydrodynamics.current_vector(jnp.array(1.0), jnp.array(0.4), jnp.array(-0.3))
    for sign in (1.0, -1.0):
        final = _simulate(PARAMS, _state(), jnp.full(6, 240.0 * sign), current, seconds=100.0)
        chex.assert_tree_all_finite(final)


# SHA-256 of the JSON (sorted keys) of `_sheet_values` of ../shared/reference/rexrov2.json
# (the file's own SHA-256: ec9b90f0b72defcf02b7bdfc3c8522b5081eec32653295be630e3c431c2bbc23),
# kept here so that the package's numbers are checked against the sheet in a fresh clone too.
REFERENCE_SHEET_SHA256 = "caa6d5f783d530a0cac348008fd9ba0cf9d54e00f66bcadb9a88d5d335901aee"


def _sheet_values(mass, volume, added_mass, quadratic_damping, tam, max_thrust, pid) -> str:
    values = {"mass": mass, "volume": volume, "added_mass": added_mass, "quadratic_damping": quadratic_damping,
              "tam": tam, "max_thrust": max_thrust, "pid_kp": pid["kp"], "pid_ki": pid["ki"], "pid_kd": pid["kd"]}
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


def test_vehicle__reference_sheet_numbers_are_shipped_unchanged():
    """The shipped data file carries the numbers of the reference sheet, exactly."""
    ours = vehicles.load("rexrov2")
    value = lambda name: ours[name]["value"]
    assert _sheet_values(value("mass"), value("volume"), value("added_mass"), value("quadratic_damping"),
                         value("tam_reference"), value("max_thrust"), ours["pid"]) == REFERENCE_SHEET_SHA256


def test_vehicle__shared_reference_sheet_still_has_the_recorded_numbers():
    """The shared sheet beside this checkout (if any) still hashes to the recorded numbers."""
    shared = Path(__file__).resolve().parents[3] / "shared" / "reference" / "rexrov2.json"
    if not shared.exists():
        pytest.skip("shared reference sheet not present beside this checkout")
    ref = json.loads(shared.read_text())
    assert _sheet_values(ref["mass"], ref["volume"], ref["added_mass"], ref["quadratic_damping"], ref["tam"],
                         ref["max_thrust"], ref["pid"]) == REFERENCE_SHEET_SHA256
