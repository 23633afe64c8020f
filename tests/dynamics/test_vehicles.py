"""Every vehicle's data file, as physics: equilibria, energy, allocation, thruster geometry, accuracy.

Parametrised over `auvjax.config.VEHICLE_NAMES` (every shipped file), so a new vehicle file gets
the same checks; those of thrusters and their PID over the thruster vehicles (`THRUSTER_VEHICLES`),
a fin vehicle's in tests/dynamics/test_fins.py. The RexROV 2's own reference values are in test_vehicle.py.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.config import VEHICLE_NAMES, vehicle_pid_config
from auvjax.dynamics import actuators, vehicle
from auvjax.policies import pid
from auvjax.vehicles import load_vehicle
from auvjax.vehicles.physics import neutrally_buoyant

ZERO3 = jnp.zeros(3)
THRUSTER_VEHICLES = tuple(name for name in VEHICLE_NAMES if load_vehicle(name).actuators.kind == "thrusters")


def _state(name, eta=(0, 0, -20, 0, 0, 0), nu=(0,) * 6):
    n = load_vehicle(name).actuators.count
    return vehicle.VehicleState.from_arrays(jnp.array(eta, jnp.float32), jnp.array(nu, jnp.float32), jnp.zeros(n))


def _simulate(params, state, command, current, seconds, dt=0.1, substeps=1, record=False):
    def body(s, _):
        s = vehicle.step_vehicle(params, s, command, current, dt, substeps, "rk4")
        return s, (jnp.stack(s.eta), jnp.stack(s.nu))
    final, path = jax.jit(lambda s: jax.lax.scan(body, s, None, length=int(round(seconds / dt))))(state)
    return (final, path) if record else final


@pytest.mark.parametrize("name", VEHICLE_NAMES)
def test_vehicles__every_number_names_its_source(name):
    data = vehicles.load(name)
    for field, entry in data.items():
        if isinstance(entry, dict) and "value" in entry:
            assert entry.get("source"), f"{name}.json: {field} has no source"
    for group in ("fins", "autopilot"):  # a fin vehicle's groups of groups
        for key, entry in data.get(group, {}).items():
            assert not isinstance(entry, dict) or entry.get("source"), f"{name}.json: {group}.{key} has no source"
    assert "pid" not in data or data["pid"].get("source")
    assert data["task"].get("source")


@pytest.mark.parametrize("name", VEHICLE_NAMES)
def test_vehicles__mass_matrix_is_symmetric_positive_definite(name):
    params = load_vehicle(name).physics
    m = np.asarray(vehicle.mass_matrix(params), np.float64)
    np.testing.assert_allclose(m, m.T, atol=1e-3 * np.abs(m).max())
    assert np.linalg.eigvalsh(m).min() > 0.0
    np.testing.assert_allclose(np.asarray(params.mass_matrix_inv) @ m, np.eye(6), atol=1e-4)


@pytest.mark.parametrize("name", VEHICLE_NAMES)
def test_vehicles__at_rest_the_net_buoyancy_alone_accelerates_it(name):
    """Upright and still, only B - W acts: nu_dot = M^-1 (B - W) e_z; with B = W nothing moves."""
    params = load_vehicle(name).physics
    depth = _state(name)
    _, nu_dot = vehicle.state_derivative(params, depth, ZERO3)
    net = float(params.buoyancy - params.weight)
    expected = np.asarray(params.mass_matrix_inv, np.float64) @ np.array([0, 0, net, 0, 0, 0])
    np.testing.assert_allclose(np.asarray(nu_dot), expected, rtol=1e-4, atol=1e-7)
    neutral = neutrally_buoyant(load_vehicle(name).physics)
    eta_dot, nu_dot = vehicle.state_derivative(neutral, depth, ZERO3)
    np.testing.assert_allclose(np.asarray(nu_dot), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(eta_dot), 0.0, atol=1e-7)


@pytest.mark.parametrize("name", VEHICLE_NAMES)
def test_vehicles__the_centre_of_buoyancy_above_rights_roll_and_pitch(name):
    """Restoring moment K = -z_b B sin(phi) (roll), M = -z_b B sin(theta) (pitch) at rest (Fossen 2021, eq. 4.6)."""
    params = neutrally_buoyant(load_vehicle(name).physics)
    z_b, buoyancy = float(params.center_of_buoyancy[2]), float(params.buoyancy)
    assert z_b > 0.0
    for axis, angle in ((3, 0.2), (4, -0.15)):
        eta = np.array([0, 0, -20, 0, 0, 0.3], np.float32)
        eta[axis] = angle
        _, nu_dot = vehicle.state_derivative(params, _state(name, eta=eta), ZERO3)
        moment = np.zeros(6)
        moment[axis] = -z_b * buoyancy * np.sin(angle) * (np.cos(eta[3]) if axis == 4 else 1.0)
        expected = np.asarray(params.mass_matrix_inv, np.float64) @ moment
        np.testing.assert_allclose(np.asarray(nu_dot), expected, rtol=2e-3, atol=1e-6 * np.abs(expected).max())
        assert np.sign(nu_dot[axis]) == -np.sign(angle)


@pytest.mark.parametrize("name", THRUSTER_VEHICLES)
def test_vehicles__damping_alone_only_takes_kinetic_energy(name):
    """Neutral, CoB at the CoG, no thrust: 1/2 nu^T M nu never grows and decays (Coriolis does no work)."""
    params = neutrally_buoyant(load_vehicle(name).physics).replace(center_of_buoyancy=jnp.zeros(3))
    nu0 = jnp.array([0.6, -0.4, 0.3, 0.3, -0.2, 0.5])
    substeps = 10  # fine enough that the integrator's own error stays below the damping's decrease

    def body(s, _):
        s = vehicle.step_vehicle(params, s, jnp.zeros(vehicle.num_thrusters(params)), ZERO3, 0.1, substeps, "rk4")
        return s, vehicle.kinetic_energy(params, jnp.stack(s.nu))

    _, energy = jax.jit(lambda s: jax.lax.scan(body, s, None, length=300))(_state(name, nu=nu0))
    energy = np.concatenate([[float(vehicle.kinetic_energy(params, nu0))], np.asarray(energy)])
    assert np.all(np.diff(energy) <= 1e-6 * energy[0])
    assert energy[-1] < 0.2 * energy[0]


@pytest.mark.parametrize("name", THRUSTER_VEHICLES)
def test_vehicles__the_pid_allocation_reproduces_a_wrench_within_the_limits(name):
    """Thruster manager: TAM (thrust of the commands of TAM^+ w) = w for a wrench its thrusters can give."""
    vehicle = load_vehicle(name)
    params = vehicle.physics
    config = vehicle_pid_config(vehicle)
    pid_params = pid.make_pid_params(config, vehicle, 0.1)
    tam = np.asarray(params.tam, np.float64)
    rng = np.random.default_rng(0)
    for _ in range(20):
        wrench = rng.normal(size=6)
        thrusts = np.linalg.pinv(tam) @ wrench
        wrench *= 0.8 * config.max_thrust / np.abs(thrusts).max()  # the largest thrust at 80 % of the clip
        commands = pid.allocate(pid_params, jnp.asarray(wrench, jnp.float32))
        produced = tam @ np.asarray(actuators.thrust(params.rotor_constant, params.reverse_rotor_constant, commands))
        np.testing.assert_allclose(produced, wrench, rtol=1e-4, atol=1e-4 * np.abs(wrench).max())
    assert np.linalg.matrix_rank(tam) == 6  # fully actuated: every wrench is reachable


@pytest.mark.parametrize("name", THRUSTER_VEHICLES)
def test_vehicles__each_thruster_alone_pushes_the_way_its_geometry_says(name):
    """From rest (B = W), thruster i alone at +command: after 0.2 s the body velocity points along M^-1 TAM_i.

    Also its linear part along the thruster's axis (the TAM column's force), and the reverse
    command the opposite way.
    """
    params = neutrally_buoyant(load_vehicle(name).physics)
    n = vehicle.num_thrusters(params)
    tam = np.asarray(params.tam, np.float64)
    minv = np.asarray(params.mass_matrix_inv, np.float64)
    for i in range(n):
        for sign in (1.0, -1.0):
            command = jnp.zeros(n).at[i].set(sign * 0.8 * float(params.max_propeller_command))
            final = _simulate(params, _state(name), command, ZERO3, seconds=0.2, dt=0.02)
            nu = np.asarray(jnp.stack(final.nu), np.float64)
            direction = sign * minv @ tam[:, i]
            cosine = nu @ direction / (np.linalg.norm(nu) * np.linalg.norm(direction))
            assert cosine > 0.99, f"{name} thruster {i} sign {sign}: cos {cosine:.3f}"
            axis = tam[:3, i]
            assert sign * (nu[:3] @ axis) > 0.0


def test_vehicles__the_t200_is_weaker_in_reverse_as_its_curve_says():
    """BlueROV2 Heavy: thrust k_f x^2 forward, k_r x|x| in reverse (T200 16 V); at the command limit the
    forward thrust is the file's max_thrust (51.44 N), the reverse within 3 % of the measured -39.91 N."""
    params = load_vehicle("bluerov2_heavy").physics
    limit = float(params.max_propeller_command)
    forward, reverse = (float(actuators.thrust(params.rotor_constant, params.reverse_rotor_constant, jnp.float32(x)))
                        for x in (limit, -limit))
    assert forward == pytest.approx(51.4362, rel=1e-5)
    assert reverse == pytest.approx(-39.9079, rel=0.03)
    assert -reverse / forward == pytest.approx(float(params.reverse_rotor_constant / params.rotor_constant), rel=1e-5)
    # The command of a thrust inverts it, on both sides.
    for force in (30.0, -30.0):
        command = actuators.command_for_thrust(params.rotor_constant, params.reverse_rotor_constant, jnp.float32(force))
        again = actuators.thrust(params.rotor_constant, params.reverse_rotor_constant, command)
        assert float(again) == pytest.approx(force, rel=1e-5)


@pytest.mark.parametrize("name", THRUSTER_VEHICLES)
def test_vehicles__the_default_substeps_are_within_2cm_of_a_finer_reference(name):
    """20 s of thrusting and turning at the vehicle's default substeps against 20 x as many (RK4)."""
    from auvjax.config import TrainConfig, vehicle_config_defaults

    substeps = vehicle_config_defaults(load_vehicle(name), TrainConfig).get("env", {}).get("substeps", 1)
    params = load_vehicle(name).physics
    n = vehicle.num_thrusters(params)
    limit = float(params.max_propeller_command)
    t = np.arange(200) * 0.1
    commands = jnp.asarray(np.stack([0.9 * limit * np.sin(0.3 * t + i) for i in range(n)], 1), jnp.float32)
    current = jnp.array([0.2, -0.1, 0.05])

    def run(k):
        def body(s, c):
            s = vehicle.step_vehicle(params, s, c, current, 0.1, k, "rk4")
            return s, jnp.stack(s.eta)
        return np.asarray(jax.jit(lambda s: jax.lax.scan(body, s, commands)[1])(_state(name)))

    coarse, reference = run(substeps), run(20 * substeps)
    travel = np.linalg.norm(reference[-1, :3] - reference[0, :3])
    assert travel > 1.0  # it really moves
    assert np.linalg.norm(coarse[:, :3] - reference[:, :3], axis=1).max() < 0.02
