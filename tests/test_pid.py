"""The UUV Simulator PID: error formulas, integral, allocation, and closed-loop behaviour."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import env, rollout
from auvjax.config import EnvConfig, PidConfig
from auvjax.dynamics import actuators, hydrodynamics, kinematics
from auvjax.dynamics.vehicle import VehicleState
from auvjax.policies import pid

CALM_CONFIG = EnvConfig(sensor_noise_low=0.0, sensor_noise_high=0.0, action_noise_low=0.0, action_noise_high=0.0,
                        current_model="none")
CALM = env.make_env_params(CALM_CONFIG)
PID = pid.make_pid_params(PidConfig(), CALM.vehicle, 0.1)


def _obs(position=(0, 0, -20), euler=(0, 0, 0), velocity=(0, 0, 0), omega=(0, 0, 0), waypoint=(10, 0, -20)):
    f = lambda x: jnp.asarray(x, jnp.float32)
    sensors = env.Sensors(position=f(position), euler=f(euler), linear_velocity=f(velocity), angular_velocity=f(omega))
    return env.Observation(vector=jnp.zeros(1), sensors=sensors, waypoint=f(waypoint), prev_command=jnp.zeros(6))


def test_pid__pitch_error_faithful_uses_r32_and_corrected_uses_r31():
    pitched = kinematics.rotation_matrix(jnp.array([0.0, 0.2, 0.0]))
    rolled = kinematics.rotation_matrix(jnp.array([0.2, 0.0, 0.0]))
    eye = jnp.eye(3)
    # Reference pitched by 0.2 from a level vehicle: the corrected formula sees it, the faithful one not.
    assert float(pid.orientation_error(eye, pitched, "corrected")[1]) == pytest.approx(0.2, abs=1e-5)
    assert float(pid.orientation_error(eye, pitched, "faithful")[1]) == pytest.approx(0.0, abs=1e-5)
    # A roll error leaks into the faithful pitch channel as about -roll.
    faithful = pid.orientation_error(eye, rolled, "faithful")
    assert float(faithful[0]) == pytest.approx(0.2, abs=1e-5) and float(faithful[1]) == pytest.approx(-0.2, abs=1e-3)


def test_pid__body_frame_errors_velocity_d_term_and_trapezoid_integral():
    carry = pid.PID_POLICY.init_carry(PID, None)
    # Vehicle yawed by +90 deg: a waypoint 10 m east (world x) is 10 m to its right (body -y).
    obs = _obs(euler=(0, 0, np.pi / 2), velocity=(0.5, 0, 0), waypoint=(10, 0, -20))
    wrench, carry = pid.pid_wrench(PID, carry, obs)
    np.testing.assert_allclose(np.asarray(carry.prev_error[:3]), [0, -10, 0], atol=1e-4)
    np.testing.assert_allclose(np.asarray(carry.prev_error[5]), -np.pi / 2, atol=1e-5)
    np.testing.assert_allclose(np.asarray(carry.integral), 0.5 * 0.1 * np.asarray(carry.prev_error), rtol=1e-6)
    expected_x = -float(PID.kd[0]) * 0.5 + float(PID.ki[0]) * float(carry.integral[0])
    assert float(wrench[0]) == pytest.approx(expected_x, rel=1e-5)
    assert float(wrench[1]) == -5000.0  # clipped: Kp * 10 m is far above 5000 N
    _, carry2 = pid.pid_wrench(PID, carry, obs)
    expected_integral = 2 * np.asarray(carry.integral) + 0.5 * 0.1 * np.asarray(carry.prev_error)
    np.testing.assert_allclose(np.asarray(carry2.integral), expected_integral, rtol=1e-5)


def test_pid__allocation_reproduces_the_wrench_and_clips_each_thruster():
    wrench = jnp.array([300.0, -200.0, 150.0, 40.0, -30.0, 60.0])
    command = pid.allocate(PID, wrench)
    produced = np.asarray(CALM.vehicle.tam) @ np.asarray(actuators.thrust(PID.rotor_constant, command))
    np.testing.assert_allclose(produced, np.asarray(wrench), rtol=1e-4, atol=1e-2)
    big = pid.allocate(PID, jnp.full(6, 5000.0))
    assert np.abs(np.asarray(big)).max() == pytest.approx(np.sqrt(1540.0 / float(PID.rotor_constant)), rel=1e-5)
    soft = pid.make_pid_params(PidConfig(max_thrust=1000.0), CALM.vehicle, 0.1)
    assert np.abs(np.asarray(pid.allocate(soft, jnp.full(6, 5000.0)))).max() < 240.0  # inside the SAC's range


@pytest.mark.slow
def test_pid__without_its_thrust_clip_the_env_still_holds_every_command_to_the_thrusters_limit():
    params = env.make_env_params(EnvConfig(max_steps=60))
    unclipped = pid.make_pid_params(PidConfig(max_thrust=1e7), params.vehicle, params.control_dt)
    assert np.abs(np.asarray(pid.allocate(unclipped, jnp.full(6, 5000.0)))).max() > 300.0  # what it asks for
    record = rollout.rollout_batch(params, pid.PID_POLICY, unclipped, rollout.episode_keys(3, 4), 60)
    limit = float(params.vehicle.max_propeller_command)
    command = np.asarray(record.command)[np.asarray(record.valid)]
    assert np.abs(command).max() == pytest.approx(limit, rel=1e-6)  # saturated, and never beyond
    norms = np.linalg.norm(command, axis=-1)
    assert norms.max() <= np.sqrt(6) * limit * (1 + 1e-6)


def _closed_loop(params, waypoint, steps, seed=0, start_yaw=None):
    _, state = env.reset(jax.random.key(seed), params)
    if start_yaw is not None:
        eta = jnp.array([0.0, 0.0, -20.0, 0.0, 0.0, start_yaw])
        state = state.replace(vehicle=VehicleState.from_arrays(eta, jnp.zeros(6), jnp.zeros(6)))
    state = state.replace(waypoint=jnp.asarray(waypoint, jnp.float32),
                          distance=jnp.linalg.norm(jnp.asarray(waypoint) - jnp.array([0.0, 0.0, -20.0])))
    obs = env.observe(state, params)  # noiseless sensors of the placed waypoint

    def body(c, key):
        state, obs, carry = c
        command, carry = pid.PID_POLICY.act(PID, carry, obs, key)
        stepped = env.step(key, state, command, params)
        return (stepped.state, stepped.obs, carry), stepped.state.distance

    init = (state, obs, pid.PID_POLICY.init_carry(PID, obs))
    step_keys = jax.random.split(jax.random.key(seed + 1), steps)
    (state, _, _), distance = jax.jit(lambda c: jax.lax.scan(body, c, step_keys))(init)
    return state, np.asarray(distance)


@pytest.mark.slow
@pytest.mark.parametrize("start_yaw", [0.0, 1.6, 3.1, -1.6])
def test_pid__reaches_and_holds_a_waypoint_in_calm_water(start_yaw):
    # Success would end the episode; a 0.1 m radius keeps it running so station keeping shows.
    params = env.make_env_params(dataclasses.replace(CALM_CONFIG, success_radius=0.1))
    _, distance = _closed_loop(params, (12.0, -8.0, -30.0), 900, start_yaw=start_yaw)
    assert distance[:200].min() < 3.0  # reached within 20 s (measured 13-16 s), whatever the heading
    # It stays near the waypoint but does not come to rest: the yaw reference points at the
    # waypoint, so close to it the reference swings round and the PID orbits it, with a
    # wound-up integral (no anti-windup). Measured over the last 20 s: mean distance 0.8-3.2 m
    # and at most 4.2 m depending on the start heading; a drift-off would exceed 5 m.
    assert distance[-200:].max() < 5.0


def _drift(params, state, steps=100):
    """Position [m] after `steps` steps with zero thrust."""
    body = lambda s, k: (env.step(k, s, jnp.zeros(6), params).state, None)
    end, _ = jax.jit(lambda s: jax.lax.scan(body, s, jax.random.split(jax.random.key(4), steps)))(state)
    return np.asarray(end.vehicle.arrays()[0][:3])


@pytest.mark.slow
def test_pid__reaches_a_waypoint_against_a_current():
    config = dataclasses.replace(CALM_CONFIG, current_model="piecewise", current_period=10_000)
    params = env.make_env_params(config)
    # The current acts: with zero thrust for 10 s the vehicle drifts along it, relative to calm water
    # (measured 3.7 m of the 7.6 m the water moves, the vehicle still accelerating).
    _, state = env.reset(jax.random.key(3), params)
    flow = np.asarray(hydrodynamics.current_vector(*state.current))  # world ENU [m/s]
    drift = _drift(params, state) - _drift(CALM, state.replace(current=jnp.zeros(3)))
    along = float(np.dot(drift, flow / np.linalg.norm(flow)))
    assert along > 0.3 * np.linalg.norm(flow) * 10.0 and along > 0.95 * np.linalg.norm(drift)
    _, distance = _closed_loop(params, (15.0, 10.0, -25.0), 600, seed=3)
    assert distance.min() < 3.0


@pytest.mark.slow
def test_pid__runs_through_the_rollout_with_noise_and_reaches_most_waypoints():
    params = env.make_env_params(EnvConfig(max_steps=600))
    pid_params = pid.make_pid_params(PidConfig(), params.vehicle, 0.1)
    record = jax.jit(lambda k: rollout.rollout_batch(params, pid.PID_POLICY, pid_params, k, 600))(
        rollout.episode_keys(0, 16))
    success = np.asarray(jnp.any(record.is_success & record.valid, axis=1))
    assert success.mean() >= 0.8
