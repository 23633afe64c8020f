"""The study's PID odometry (env.controller_sensors = "odometry") and the published code's waypoint box.

What the author's code draws (`dp_controller_base_rl.py`, `_odometry_callback`): each of the 13
odometry values (position, the quaternion's raw x, y, z, w, the world-frame twist) gets
`np.random.normal(0, random.uniform(.1, .05))` at every message; `vehicle.py` `update_odometry`
rotates the twist into the body frame with `q_to_matrix` of that quaternion, not renormalised.
"""

import statistics

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig
from auvjax.dynamics import kinematics
from auvjax.dynamics.vehicle import VehicleState
from auvjax.task import env, random_numbers, sampling, sensors

ODOMETRY = env.make_env_params(EnvConfig())  # the default: the PID reads the study's odometry
ETA = np.array([3.0, -4.0, -25.0, 0.2, -0.1, 2.5])  # world ENU [m], ZYX Euler [rad]
NU = np.array([0.8, -0.3, 0.2, 0.05, -0.04, 0.1])  # body FLU [m/s, rad/s]


def _rotation(rpy):
    (cr, sr), (cp, sp), (cy, sy) = ((np.cos(a), np.sin(a)) for a in rpy)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _q_to_matrix(q):
    """vehicle.py `q_to_matrix`, transcribed (x, y, z, w)."""
    e1, e2, e3, eta = q
    return np.array([[1 - 2 * (e2**2 + e3**2), 2 * (e1 * e2 - e3 * eta), 2 * (e1 * e3 + e2 * eta)],
                     [2 * (e1 * e2 + e3 * eta), 1 - 2 * (e1**2 + e3**2), 2 * (e2 * e3 - e1 * eta)],
                     [2 * (e1 * e3 - e2 * eta), 2 * (e2 * e3 + e1 * eta), 1 - 2 * (e1**2 + e2**2)]])


def _quaternion(rpy):
    """tf's quaternion_from_euler(roll, pitch, yaw) (axes sxyz), x, y, z, w."""
    (cr, sr), (cp, sp), (cy, sy) = ((np.cos(a / 2), np.sin(a / 2)) for a in rpy)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
                     cr * cp * cy + sr * sp * sy])


def _measure(params, eta, nu, key):
    vehicle = VehicleState.from_arrays(jnp.asarray(eta, jnp.float32), jnp.asarray(nu, jnp.float32), jnp.zeros(6))
    uniforms = random_numbers.uniform(key, random_numbers.ODOMETRY_DRAWS, random_numbers.ODOMETRY_START)
    return sensors.measure_odometry(vehicle, uniforms, params), uniforms


def test_odometry__a_measurement_is_the_authors_callback_and_update_odometry_on_the_same_draws():
    reading, u = _measure(ODOMETRY, ETA, NU, jax.random.key(3))
    u = np.asarray(u, np.float64)
    n = random_numbers.ODOMETRY_CHANNELS
    sigma = 0.05 + 0.05 * u[:n]  # random.uniform(.1, .05): a scale in [0.05, 0.1] for each value
    noise = sigma * np.array([statistics.NormalDist().inv_cdf(x) for x in u[n:]])
    rotation = _rotation(ETA[3:])
    position = ETA[:3] + noise[:3]
    quaternion = _quaternion(ETA[3:]) + noise[3:7]
    twist = np.concatenate([rotation @ NU[:3], rotation @ NU[3:]]) + noise[7:]
    measured = _q_to_matrix(quaternion)  # not renormalised
    np.testing.assert_allclose(np.asarray(reading.position), position, atol=2e-5)
    np.testing.assert_allclose(np.asarray(reading.quaternion), quaternion, atol=2e-6)
    np.testing.assert_allclose(np.asarray(reading.linear_velocity), measured.T @ twist[:3], atol=2e-5)
    np.testing.assert_allclose(np.asarray(reading.angular_velocity), measured.T @ twist[3:], atol=2e-5)
    unit = _q_to_matrix(quaternion / np.linalg.norm(quaternion))  # tf's euler_from_quaternion normalises
    euler = [np.arctan2(unit[2, 1], unit[2, 2]), -np.arcsin(unit[2, 0]), np.arctan2(unit[1, 0], unit[0, 0])]
    np.testing.assert_allclose(np.asarray(reading.euler), euler, atol=2e-5)
    assert abs(np.linalg.norm(quaternion) - 1.0) > 1e-3  # the raw components: |q| is not 1


@pytest.mark.slow
def test_odometry__every_value_gets_a_gaussian_scale_mixture_with_scale_uniform_in_its_bounds():
    keys = jax.random.split(jax.random.key(5), 8000)
    measure = jax.jit(jax.vmap(lambda k: _measure(ODOMETRY, ETA, np.zeros(6), k)[0]))
    reading = measure(keys)
    # At rest the body velocities are the measured matrix's transpose times the twist noise (not orthogonal).
    measured_t = np.swapaxes(np.asarray(jax.vmap(kinematics.quaternion_matrix)(reading.quaternion), np.float64), 1, 2)
    twist_noise = np.concatenate([np.linalg.solve(measured_t, np.asarray(reading.linear_velocity)[..., None])[..., 0],
                                  np.linalg.solve(measured_t, np.asarray(reading.angular_velocity)[..., None])[..., 0]],
                                 axis=1)
    noise = np.concatenate([np.asarray(reading.position) - ETA[:3],
                            np.asarray(reading.quaternion) - _quaternion(ETA[3:]), twist_noise], axis=1)
    assert noise.shape == (8000, 13)
    # sigma ~ U[0.05, 0.1]: E[sigma^2] = (a^2 + ab + b^2) / 3, kurtosis 3 E[sigma^4] / E[sigma^2]^2 = 3.42
    # (a Gaussian's is 3.0, a uniform noise's 1.8; the standard error at n = 8000 is about 0.05).
    a, b = 0.05, 0.1
    variance = (a * a + a * b + b * b) / 3
    kurtosis = 3 * ((b**5 - a**5) / (5 * (b - a))) / variance**2
    np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=0.004)
    np.testing.assert_allclose(noise.std(axis=0), np.sqrt(variance), rtol=0.04)
    measured_kurtosis = ((noise - noise.mean(0)) ** 4).mean(0) / noise.var(0) ** 2
    assert measured_kurtosis.mean() == pytest.approx(kurtosis, abs=0.08)
    assert np.abs(np.corrcoef(noise.T) - np.eye(13)).max() < 0.05  # independent values
    # The raw quaternion's noise makes the attitude about twice as noisy as a 0.05-0.1 rad channel would.
    yaw_error = np.asarray(kinematics.wrap_angle(reading.euler[:, 2] - ETA[5]))
    assert 1.7 * np.sqrt(variance) < yaw_error.std() < 2.3 * np.sqrt(variance)


def test_odometry__noise_is_redrawn_at_every_step_and_the_channels_keep_their_own_draws():
    _, state = env.reset(jax.random.key(1), ODOMETRY)
    channels = env.make_env_params(EnvConfig(controller_sensors="channels"))
    _, state_channels = env.reset(jax.random.key(1), channels)
    # The PID's odometry is a second measurement: the task's own numbers (channels, waypoint) are the same.
    np.testing.assert_array_equal(np.asarray(state.sensors.position), np.asarray(state_channels.sensors.position))
    np.testing.assert_array_equal(np.asarray(state.waypoint), np.asarray(state_channels.waypoint))
    assert state_channels.odometry is None and state.odometry is not None
    obs = env.observe(state, ODOMETRY)
    assert obs.sensors is state.odometry  # what the PID reads
    step = jax.jit(lambda k, s: env.step(k, s, jnp.zeros(6), ODOMETRY).state)
    positions = []
    for i in range(3):
        state = step(jax.random.key(10 + i), state)
        positions.append(np.asarray(state.odometry.position) - np.asarray(state.vehicle.arrays()[0][:3]))
    assert np.all(np.abs(np.diff(np.array(positions), axis=0)) > 1e-4)  # fresh noise each step


@pytest.mark.parametrize("task, half", [("simple", 20), ("hard", 50)])
def test_odometry__the_code_box_draws_the_published_codes_integer_waypoints(task, half):
    params = env.make_env_params(EnvConfig(task=task))  # waypoint_box: code, the default
    keys = jax.random.split(jax.random.key(2), 6000 if task == "simple" else 20000)
    _, states = jax.jit(jax.vmap(env.reset, (0, None)))(keys, params)
    waypoint = np.asarray(states.waypoint)
    np.testing.assert_array_equal(waypoint, np.round(waypoint))  # randint: integers
    x, y, z = waypoint.T
    assert set(x.astype(int)) == set(range(-half, half + 1))  # randint's ends both included
    assert set(y.astype(int)) == set(range(-half, -4)) | set(range(5, half + 1))  # never within 5 m of y = 0
    assert set(z.astype(int)) == set(range(-40, -9))
    assert abs((y < 0).mean() - 0.5) < 0.03  # the two bands equally often (the code alternates them)
    # every grid point equally likely: x's 2 * half + 1 values within sampling noise of their share
    counts = np.bincount(x.astype(int) + half, minlength=2 * half + 1) / len(x)
    assert np.all(np.abs(counts - 1 / (2 * half + 1)) < 5 * np.sqrt(1 / (2 * half + 1) / len(x)))
    assert float(params.xy_limit) == (30.0 if task == "simple" else np.inf)  # the text's collision envelopes
    assert (float(params.z_min), float(params.z_max)) == (-60.0, -1.0)


def test_odometry__the_text_box_is_uniform_in_the_depth_range_and_a_u_near_1_stays_in_the_code_box():
    text = env.make_env_params(EnvConfig(waypoint_box="text"))
    keys = jax.random.split(jax.random.key(3), 4000)
    _, states = jax.jit(jax.vmap(env.reset, (0, None)))(keys, text)
    z = np.asarray(states.waypoint)[:, 2]
    assert z.min() < -55 and z.max() > -6 and not np.all(z == np.round(z))  # continuous, the whole depth range
    code = env.make_env_params(EnvConfig())
    top = np.nextafter(np.float32(1.0), np.float32(0.0))  # the largest float32 below 1: 41 * top rounds to 41
    waypoint = np.asarray(sampling.code_box_waypoint(jnp.full(3, top), code))
    np.testing.assert_array_equal(waypoint, [20.0, 20.0, -10.0])
