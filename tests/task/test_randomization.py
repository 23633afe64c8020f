"""Domain randomisation: ranges kept, envs differ, the nominal env unchanged, a perturbed vehicle's physics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import rollout
from auvjax.config import RANDOMIZE_FIELDS, ConfigError, EnvConfig
from auvjax.dynamics import vehicle as vehicle_lib
from auvjax.task import env, randomization

RANGES = dict(randomize_mass=0.1, randomize_added_mass=0.2, randomize_damping=0.3, randomize_buoyancy=0.01,
              randomize_center_of_buoyancy=0.25, randomize_thruster_gain=0.15, randomize_thruster_lag=0.5)
RANDOM = env.make_env_params(EnvConfig(**RANGES))
NOMINAL = env.make_env_params(EnvConfig())


def _reset_many(params, n=512):
    keys = jax.random.split(jax.random.key(3), n)
    return jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)


def test_randomization__every_factor_stays_in_its_range_and_envs_fly_different_vehicles():
    _, states = _reset_many(RANDOM)
    drawn, nominal = states.vehicle_params, NOMINAL.vehicle.physics
    factors = {
        "mass": drawn.mass / nominal.mass,
        "added_mass": drawn.added_mass[:, 0, 0] / nominal.added_mass[0, 0],
        "damping": drawn.quadratic_damping[:, 2] / nominal.quadratic_damping[2],
        "buoyancy": drawn.buoyancy / nominal.buoyancy,
        "center_of_buoyancy": drawn.center_of_buoyancy[:, 2] / nominal.center_of_buoyancy[2],
        "thruster_gain": drawn.rotor_constant / nominal.rotor_constant,
        "thruster_lag": drawn.thruster_time_constant / nominal.thruster_time_constant,
    }
    assert set(factors) == set(randomization.GROUPS)
    for group, factor in factors.items():
        r = RANGES[f"randomize_{group}"]
        factor = np.asarray(factor, np.float64)
        assert np.all(factor >= 1 - r - 1e-6) and np.all(factor <= 1 + r + 1e-6), group
        # 512 uniform draws cover the range: within 5 % of r of both ends (fails with p < 1e-5), mean near 1.
        assert factor.min() < 1 - 0.95 * r and factor.max() > 1 + 0.95 * r, group
        assert abs(factor.mean() - 1) < 0.1 * r, group
    # Each group has its own draw: factors are uncorrelated across groups.
    table = np.stack([np.asarray(f, np.float64) for f in factors.values()])
    correlation = np.corrcoef(table)
    assert np.max(np.abs(correlation - np.eye(len(factors)))) < 0.15
    # A group scales all of its numbers together (inertia with mass, both damping vectors alike).
    np.testing.assert_allclose(drawn.inertia / nominal.inertia, np.broadcast_to(
        np.asarray(factors["mass"])[:, None, None], drawn.inertia.shape), rtol=1e-5)
    np.testing.assert_allclose(drawn.linear_damping / nominal.linear_damping, np.broadcast_to(
        np.asarray(factors["damping"])[:, None], drawn.linear_damping.shape), rtol=1e-5)
    np.testing.assert_allclose(drawn.weight, nominal.weight)  # weight stays nominal
    # The inverse belongs to the drawn vehicle: M^-1 M = I.
    mass_matrix = jax.vmap(vehicle_lib.mass_matrix)(drawn)
    np.testing.assert_allclose(jnp.einsum("bij,bjk->bik", drawn.mass_matrix_inv, mass_matrix),
                               np.broadcast_to(np.eye(6), (512, 6, 6)), atol=2e-4)


def test_randomization__the_task_draws_are_unchanged_and_all_zero_ranges_are_the_nominal_env():
    # Randomising adds no draw: the same keys give the same waypoints, start yaws, noise and currents.
    obs_random, random = _reset_many(RANDOM, 64)
    obs_nominal, nominal = _reset_many(NOMINAL, 64)
    np.testing.assert_array_equal(np.asarray(random.waypoint), np.asarray(nominal.waypoint))
    np.testing.assert_array_equal(np.asarray(obs_random.vector), np.asarray(obs_nominal.vector))
    np.testing.assert_array_equal(np.asarray(random.current), np.asarray(nominal.current))
    # All ranges 0 (the default) is today's env: no vehicle in the state, the params' vehicle.
    assert not NOMINAL.randomize_vehicle and nominal.vehicle_params is None
    assert [float(x) for x in NOMINAL.vehicle_ranges] == [0.0] * len(RANDOMIZE_FIELDS)
    # And a drawn vehicle with every factor 1 flies as the nominal one (up to float32 rounding of M^-1).
    unit = randomization.perturbed_vehicle(NOMINAL.vehicle.physics, jnp.ones(len(RANDOMIZE_FIELDS)))
    _, state = env.reset(jax.random.key(8), NOMINAL)
    command = jnp.full(6, 120.0)
    step = jax.jit(env.step)
    for _ in range(20):
        nominal_step = step(jax.random.key(9), state, command, NOMINAL)
        unit_step = step(jax.random.key(9), state.replace(vehicle_params=unit), command, NOMINAL)
        np.testing.assert_allclose(np.stack(unit_step.state.vehicle.eta), np.stack(nominal_step.state.vehicle.eta),
                                   rtol=1e-5, atol=1e-5)
        state = nominal_step.state


def test_randomization__a_perturbed_buoyancy_gives_the_analytic_heave_acceleration_at_rest():
    """At rest, level, deep: M nu_dot = [0, 0, B' - W, moments of r_b], so nu_dot = M^-1 g for the drawn B'."""
    nominal = NOMINAL.vehicle.physics
    for buoyancy_factor in (0.995, 1.0, 1.008):
        factors = jnp.ones(len(RANDOMIZE_FIELDS)).at[randomization.GROUPS.index("buoyancy")].set(buoyancy_factor)
        drawn = randomization.perturbed_vehicle(nominal, factors)
        state = vehicle_lib.VehicleState.from_arrays(jnp.array([0.0, 0.0, -30.0, 0, 0, 0]), jnp.zeros(6), jnp.zeros(6))
        _, nu_dot = vehicle_lib.state_derivative(drawn, state, jnp.zeros(3))
        net = float(nominal.buoyancy) * buoyancy_factor - float(nominal.weight)  # up, ENU/FLU z
        expected = np.asarray(vehicle_lib.mass_matrix(nominal), np.float64)
        expected = np.linalg.solve(expected, np.array([0.0, 0.0, net, 0.0, 0.0, 0.0]))
        np.testing.assert_allclose(np.asarray(nu_dot), expected, rtol=1e-4, atol=1e-6)


@pytest.mark.slow
def test_randomization__bad_ranges_are_named_and_a_perturbed_pid_run_goes_through_the_rollout():
    for name in RANDOMIZE_FIELDS:
        with pytest.raises(ConfigError, match=name):
            EnvConfig(**{name: 1.0})
        with pytest.raises(ConfigError, match=name):
            EnvConfig(**{name: -0.1})
    from auvjax.config import PidConfig
    from auvjax.policies.pid import PID_POLICY, make_pid_params

    pid = make_pid_params(PidConfig(), NOMINAL.vehicle, NOMINAL.control_dt)
    keys = rollout.episode_keys(0, 2)
    run = jax.jit(rollout.rollout_batch, static_argnums=(1, 4))
    nominal = run(NOMINAL, PID_POLICY, pid, keys, 60)
    damped = run(env.make_env_params(EnvConfig(randomize_damping=0.5)), PID_POLICY, pid, keys, 60)
    # Same episodes (waypoints), different vehicles: the trajectories part.
    np.testing.assert_array_equal(np.asarray(nominal.waypoint), np.asarray(damped.waypoint))
    assert float(np.max(np.abs(np.asarray(nominal.position) - np.asarray(damped.position)))) > 0.05
