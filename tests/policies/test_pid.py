"""The UUV Simulator PID: error formulas, integral, allocation, the study's trajectory guidance, closed loops."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import metrics, rollout
from auvjax.config import EnvConfig, PidConfig
from auvjax.dynamics import actuators, hydrodynamics, kinematics
from auvjax.dynamics.vehicle import VehicleState
from auvjax.policies import pid
from auvjax.task import env

CALM_CONFIG = EnvConfig(sensor_noise_low=0.0, sensor_noise_high=0.0, action_noise_low=0.0, action_noise_high=0.0,
                        current_model="none")
CALM = env.make_env_params(CALM_CONFIG)
# the study's: trajectory guidance at 1 m/s
PID = pid.make_pid_params(PidConfig(), CALM.vehicle, 0.1)
SETPOINT = pid.make_pid_params(PidConfig(guidance="setpoint"), CALM.vehicle, 0.1)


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
    # Vehicle yawed by +90 deg: a waypoint 10 m east (world x) is 10 m to its right (body -y).
    obs = _obs(euler=(0, 0, np.pi / 2), velocity=(0.5, 0, 0), waypoint=(10, 0, -20))
    carry = pid.PID_POLICY.init_carry(SETPOINT, obs)
    PID = SETPOINT  # the waypoint as the reference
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
    thrusts = actuators.thrust(PID.rotor_constant, PID.reverse_rotor_constant, command)
    produced = np.asarray(CALM.vehicle.physics.tam) @ np.asarray(thrusts)
    np.testing.assert_allclose(produced, np.asarray(wrench), rtol=1e-4, atol=1e-2)
    big = pid.allocate(PID, jnp.full(6, 5000.0))
    assert np.abs(np.asarray(big)).max() == pytest.approx(np.sqrt(1540.0 / float(PID.rotor_constant)), rel=1e-5)
    soft = pid.make_pid_params(PidConfig(max_thrust=1000.0), CALM.vehicle, 0.1)
    assert np.abs(np.asarray(pid.allocate(soft, jnp.full(6, 5000.0)))).max() < 240.0  # inside the SAC's range


def test_pid__line_reference_matches_hand_computed_positions_velocities_and_heading():
    start, end = jnp.array([0.0, 0.0, -20.0]), jnp.array([30.0, 40.0, -20.0])  # 50 m, heading atan2(4, 3)
    at = lambda t: pid.line_reference(start, end, jnp.float32(0.9273), jnp.float32(1.0), jnp.float32(t), False)
    cases = {0.0: ([0, 0, -20], [0, 0, 0]),  # the start, not moving yet (before the start time)
             10.0: ([6, 8, -20], [0.6, 0.8, 0]),  # 10 m along at 1 m/s
             50.0: ([30, 40, -20], [0.6, 0.8, 0]),  # the end time: at the goal
             50.1: ([30, 40, -20], [0, 0, 0])}  # then held at the goal with zero velocity
    for t, (position, velocity) in cases.items():
        reference = at(t)
        np.testing.assert_allclose(np.asarray(reference.position), position, atol=1e-5)
        np.testing.assert_allclose(np.asarray(reference.velocity), velocity, atol=1e-6)
        assert float(reference.pitch) == 0.0 and float(reference.yaw) == pytest.approx(0.9273)
    slow = pid.line_reference(start, end, jnp.float32(0.0), jnp.float32(0.5), jnp.float32(10.0), True)
    np.testing.assert_allclose(np.asarray(slow.position), [3, 4, -20], atol=1e-5)  # half the speed, half the way
    climb = pid.line_reference(start, jnp.array([3.0, 4.0, -15.0]), jnp.float32(0.0), jnp.float32(1.0),
                               jnp.float32(1.0), True)
    assert float(climb.pitch) == pytest.approx(-np.pi / 4, abs=1e-6)  # point_pitch: nose up along the line


def test_pid__carry_flies_the_episodes_line_and_starts_a_new_one_at_a_new_waypoint():
    obs = _obs(position=(1, 2, -20), euler=(0, 0, 0.3), waypoint=(1, 12, -20))
    carry = pid.PID_POLICY.init_carry(PID, obs)
    np.testing.assert_allclose(np.asarray(carry.line_start), [1, 2, -20])  # where the vehicle is measured
    assert float(carry.line_yaw) == pytest.approx(np.pi / 2)  # the line's heading, not the vehicle's 0.3
    _, carry = pid.PID_POLICY.act(PID, carry, obs, None)
    _, carry = pid.PID_POLICY.act(PID, carry, _obs(position=(1, 2.2, -20), waypoint=(1, 12, -20)), None)
    assert int(carry.line_ticks) == 2
    # A mission's next leg: a new line from the vehicle's measured position, the integral runs on.
    integral = np.asarray(carry.integral)
    leg = _obs(position=(1, 11, -19), euler=(0, 0, 1.0), waypoint=(1, 11, -30))  # straight down
    _, carry = pid.PID_POLICY.act(PID, carry, leg, None)
    np.testing.assert_allclose(np.asarray(carry.line_start), [1, 11, -19])
    np.testing.assert_allclose(np.asarray(carry.line_end), [1, 11, -30])
    assert int(carry.line_ticks) == 1 and float(carry.line_yaw) == pytest.approx(1.0)  # vertical: keeps its heading
    assert np.abs(np.asarray(carry.integral) - integral).max() < 1.0  # one more trapezoid step, not a reset


def test_pid__trajectory_errors_follow_the_moving_reference_and_its_velocity():
    # Heading along a 10 m line east, on it and moving at the reference's 1 m/s.
    obs = _obs(position=(0, 0, -20), velocity=(1.0, 0, 0), waypoint=(10, 0, -20))
    carry = pid.PID_POLICY.init_carry(PID, obs)
    _, carry = pid.pid_wrench(PID, carry, obs)  # t = 0: the reference is the start, at rest
    np.testing.assert_allclose(np.asarray(carry.prev_error), 0.0, atol=1e-6)
    wrench, carry = pid.pid_wrench(PID, carry, obs)  # t = 0.1 s: 0.1 m ahead, moving at 1 m/s
    np.testing.assert_allclose(np.asarray(carry.prev_error), [0.1, 0, 0, 0, 0, 0], atol=1e-6)
    expected = float(PID.kp[0]) * 0.1 + float(PID.ki[0]) * float(carry.integral[0])  # velocity error R^T v_ref - v = 0
    assert float(wrench[0]) == pytest.approx(expected, rel=1e-5)
    # Yawed +90 deg and at rest: the reference's 1 m/s east is 1 m/s to its right (body -y), R^T v_ref - v.
    yawed = _obs(position=(0.1, 0, -20), euler=(0, 0, np.pi / 2), waypoint=(10, 0, -20))
    reference = pid.Reference(position=jnp.array([0.2, 0.0, -20.0]), velocity=jnp.array([1.0, 0.0, 0.0]),
                              pitch=jnp.float32(0.0), yaw=jnp.float32(0.0))
    error, velocity_error = pid.tracking_errors(PID, yawed.sensors, reference)
    np.testing.assert_allclose(np.asarray(velocity_error), [0, -1, 0, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(np.asarray(error), [0, -0.1, 0, 0, 0, -np.pi / 2], atol=1e-6)


def test_pid__setpoint_is_the_waypoint_law_and_the_quaternion_errors_equal_the_euler_ones_without_noise():
    obs = _obs(position=(2, -1, -22), euler=(0.1, -0.05, 2.0), velocity=(0.3, 0.1, -0.2), omega=(0.01, 0.02, -0.03),
               waypoint=(-8, 7, -30))
    rotation = kinematics.rotation_matrix(obs.sensors.euler)
    yaw = np.arctan2(8.0, -10.0)
    reference = kinematics.rotation_matrix(jnp.array([0.0, 0.0, yaw], jnp.float32))
    expected = np.concatenate([np.asarray(rotation).T @ np.array([-10.0, 8.0, -8.0]),
                               np.asarray(pid.orientation_error(rotation, reference, "faithful"))])
    _, carry = pid.pid_wrench(SETPOINT, pid.PID_POLICY.init_carry(SETPOINT, obs), obs)
    np.testing.assert_allclose(np.asarray(carry.prev_error), expected, rtol=1e-5, atol=1e-5)
    # The same measurement as a unit quaternion (the odometry's form): the same errors, through q^-1 q_ref.
    quaternion = kinematics.quaternion_from_euler(obs.sensors.euler)
    as_odometry = obs.replace(sensors=obs.sensors.replace(quaternion=quaternion))
    for params in (SETPOINT, PID):
        euler_errors = pid.pid_wrench(params, pid.PID_POLICY.init_carry(params, obs), obs)[1].prev_error
        quaternion_errors = pid.pid_wrench(params, pid.PID_POLICY.init_carry(params, as_odometry), as_odometry)[1]
        np.testing.assert_allclose(np.asarray(quaternion_errors.prev_error), np.asarray(euler_errors), atol=2e-5)


def test_kinematics__quaternions_match_the_rotation_matrices():
    rpy = jnp.array([0.3, -0.2, 2.8])
    q = kinematics.quaternion_from_euler(rpy)
    assert float(jnp.linalg.norm(q)) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(np.asarray(kinematics.quaternion_matrix(q)), np.asarray(kinematics.rotation_matrix(rpy)),
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(kinematics.euler_from_quaternion(2.0 * q)), np.asarray(rpy), atol=1e-5)
    other = kinematics.quaternion_from_euler(jnp.array([-0.1, 0.4, -1.0]))
    np.testing.assert_allclose(np.asarray(kinematics.quaternion_matrix(kinematics.quaternion_multiply(q, other))),
                               np.asarray(kinematics.quaternion_matrix(q) @ kinematics.quaternion_matrix(other)),
                               atol=1e-6)
    identity = kinematics.quaternion_multiply(kinematics.quaternion_inverse(1.1 * q), 1.1 * q)
    np.testing.assert_allclose(np.asarray(identity), [0, 0, 0, 1], atol=1e-6)
    # Not renormalised: q = c u gives (1 - c^2) I + c^2 R(u), what the UUV Simulator's q_to_matrix gives.
    np.testing.assert_allclose(np.asarray(kinematics.quaternion_matrix(1.1 * q)),
                               (1 - 1.21) * np.eye(3) + 1.21 * np.asarray(kinematics.rotation_matrix(rpy)), atol=1e-5)


@pytest.mark.slow
def test_pid__without_its_thrust_clip_the_env_still_holds_every_command_to_the_thrusters_limit():
    params = env.make_env_params(EnvConfig(max_steps=60))
    unclipped = pid.make_pid_params(PidConfig(max_thrust=1e7), params.vehicle, params.control_dt)
    assert np.abs(np.asarray(pid.allocate(unclipped, jnp.full(6, 5000.0)))).max() > 300.0  # what it asks for
    record = rollout.rollout_batch(params, pid.PID_POLICY, unclipped, rollout.episode_keys(3, 4), 60)
    limit = float(params.vehicle.physics.max_propeller_command)
    command = np.asarray(record.command)[np.asarray(record.valid)]
    assert np.abs(command).max() == pytest.approx(limit, rel=1e-6)  # saturated, and never beyond
    norms = np.linalg.norm(command, axis=-1)
    assert norms.max() <= np.sqrt(6) * limit * (1 + 1e-6)


def _closed_loop(params, waypoint, steps, seed=0, start_yaw=None, pid_params=PID):
    _, state = env.reset(jax.random.key(seed), params)
    if start_yaw is not None:
        eta = jnp.array([0.0, 0.0, -20.0, 0.0, 0.0, start_yaw])
        state = state.replace(vehicle=VehicleState.from_arrays(eta, jnp.zeros(6), jnp.zeros(6)))
    state = state.replace(waypoint=jnp.asarray(waypoint, jnp.float32),
                          distance=jnp.linalg.norm(jnp.asarray(waypoint) - jnp.array([0.0, 0.0, -20.0])))
    obs = env.observe(state, params)  # noiseless sensors of the placed waypoint

    def body(c, key):
        state, obs, carry = c
        command, carry = pid.PID_POLICY.act(pid_params, carry, obs, key)
        stepped = env.step(key, state, command, params)
        return (stepped.state, stepped.obs, carry), (stepped.state.distance, jnp.stack(stepped.state.vehicle.eta[:3]))

    init = (state, obs, pid.PID_POLICY.init_carry(pid_params, obs))
    step_keys = jax.random.split(jax.random.key(seed + 1), steps)
    (state, _, _), (distance, position) = jax.jit(lambda c: jax.lax.scan(body, c, step_keys))(init)
    return state, np.asarray(distance), np.asarray(position)


@pytest.mark.slow
@pytest.mark.parametrize("start_yaw", [0.0, 1.6, 3.1, -1.6])
def test_pid__reaches_and_holds_a_waypoint_in_calm_water(start_yaw):
    # Success would end the episode; a 0.1 m radius keeps it running so station keeping shows.
    params = env.make_env_params(dataclasses.replace(CALM_CONFIG, success_radius=0.1))
    _, distance, _ = _closed_loop(params, (12.0, -8.0, -30.0), 900, start_yaw=start_yaw, pid_params=SETPOINT)
    assert distance[:200].min() < 3.0  # reached within 20 s (measured 13-16 s), whatever the heading
    # It stays near the waypoint but does not come to rest: the yaw reference points at the
    # waypoint, so close to it the reference swings round and the PID orbits it, with a
    # wound-up integral (no anti-windup). Measured over the last 20 s: mean distance 0.8-3.2 m
    # and at most 4.2 m depending on the start heading; a drift-off would exceed 5 m.
    assert distance[-200:].max() < 5.0


@pytest.mark.slow
@pytest.mark.parametrize("start_yaw", [0.0, 1.6, 3.1, -1.6])
def test_pid__trajectory_in_still_water_holds_the_line_and_arrives_when_the_speed_limit_says(start_yaw):
    params = env.make_env_params(dataclasses.replace(CALM_CONFIG, success_radius=0.1))
    waypoint = np.array([12.0, -8.0, -30.0])
    start = np.array([0.0, 0.0, -20.0])
    length = float(np.linalg.norm(waypoint - start))  # 17.55 m
    _, distance, position = _closed_loop(params, waypoint, 900, start_yaw=start_yaw)
    arrival = int(np.argmax(distance < 3.0))  # first step within the task's 3 m
    reference_arrival = (length - 3.0) / 1.0 / 0.1  # the reference point is 3 m short after 14.55 s
    assert reference_arrival - 1 <= arrival <= reference_arrival + 15  # measured 146 steps for every heading
    direction = (waypoint - start) / length
    offset = position[:arrival] - start
    cross_track = np.linalg.norm(offset - (offset @ direction)[:, None] * direction, axis=1)
    assert cross_track.max() < 0.5  # on the line (measured at most 0.26 m); the setpoint PID strays metres off it
    # The heading reference stays the line's, so at the goal it comes to rest (no orbit as the setpoint PID's).
    assert distance[-200:].max() < 0.05  # measured 1 cm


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
    for pid_params in (PID, SETPOINT):
        _, distance, _ = _closed_loop(params, (15.0, 10.0, -25.0), 600, seed=3, pid_params=pid_params)
        assert distance.min() < 3.0


@pytest.mark.slow
def test_pid__runs_through_the_rollout_with_noise_reaches_most_waypoints_and_the_trajectory_stays_near_the_line():
    params = env.make_env_params(EnvConfig())
    cross_track = {}
    for guidance in ("trajectory", "setpoint"):
        pid_params = pid.make_pid_params(PidConfig(guidance=guidance), params.vehicle, 0.1)
        record = jax.jit(lambda k, p=pid_params: rollout.rollout_batch(params, pid.PID_POLICY, p, k, 1000))(
            rollout.episode_keys(0, 16))
        success = np.asarray(jnp.any(record.is_success & record.valid, axis=1))
        assert success.mean() >= 0.8
        valid = np.asarray(record.valid)
        cross_track[guidance] = np.asarray(metrics.cross_track_error(record))[valid].mean()
    # The study's noisy odometry: measured 1.5 m against the setpoint PID's 4.8 m (500 episodes).
    assert cross_track["trajectory"] < 2.0 and cross_track["trajectory"] < 0.5 * cross_track["setpoint"]


def test_env__a_one_tick_step_ticked_is_step_and_two_ticks_measure_again_mid_step():
    params = env.make_env_params(EnvConfig())
    obs, state = env.reset(jax.random.key(4), params)
    key = jax.random.key(5)
    constant = lambda carry, observation, tick: (jnp.full(6, 120.0), carry)
    one, _, commands = env.step_ticked(key, state, obs, constant, None, 1, params)
    plain = env.step(key, state, jnp.full(6, 120.0), params)
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(plain), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert commands.shape == (1, 6)
    seen = []
    record_position = lambda carry, observation, tick: (jnp.full(6, 120.0), [*carry, observation.sensors.position])
    two, seen, commands = env.step_ticked(key, state, obs, record_position, seen, 2, params)
    assert commands.shape == (2, 6) and len(seen) == 2
    np.testing.assert_array_equal(np.asarray(seen[0]), np.asarray(obs.sensors.position))  # tick 0: the step's start
    assert np.abs(np.asarray(seen[1]) - np.asarray(seen[0])).max() > 1e-3  # tick 1: measured again, fresh noise
    # The end of the step is measured with the step's own draws, as a plain step's.
    np.testing.assert_array_equal(np.asarray(two.state.current), np.asarray(plain.state.current))


@pytest.mark.slow
def test_pid__at_20_hz_ticks_twice_a_step_and_flies_the_line_in_still_water():
    params = env.make_env_params(dataclasses.replace(CALM_CONFIG, success_radius=0.1, max_steps=600))
    config = PidConfig(ticks_per_step=2)
    twenty = pid.make_pid_params(config, params.vehicle, params.control_dt)
    assert float(twenty.dt) == pytest.approx(0.05)  # the controller's period: the integral's trapezoid step
    record = jax.jit(lambda k: rollout.rollout_batch(params, pid.pid_policy(config), twenty, k, 600))(
        rollout.episode_keys(0, 2))
    assert record.tick_commands.shape == (2, 600, 2, 6)
    np.testing.assert_array_equal(np.asarray(record.command), np.asarray(record.tick_commands[:, :, -1]))
    np.testing.assert_allclose(np.asarray(metrics.command_norm(record)),
                               np.linalg.norm(np.asarray(record.tick_commands), axis=-1).mean(-1), rtol=1e-6)
    ten = rollout.rollout_batch(params, pid.PID_POLICY, PID, rollout.episode_keys(0, 2), 600)
    for record_ in (record, ten):  # both on the line and at the goal by the time the speed limit allows
        length = np.linalg.norm(np.asarray(record_.waypoint - record_.start_position), axis=-1)
        arrival = np.argmax(np.asarray(record_.distance) < 3.0, axis=-1)
        assert np.all(arrival <= (length - 3.0) * 10 + 15) and np.all(arrival >= (length - 3.0) * 10 - 1)
        assert np.asarray(metrics.cross_track_error(record_))[np.asarray(record_.valid)].max() < 0.5
