import jax
import jax.numpy as jnp
import numpy as np

from auvjax.dynamics import kinematics


def test_kinematics__rotation_is_orthonormal_with_unit_determinant():
    rpy = jax.random.uniform(jax.random.key(0), (50, 3), minval=-3.0, maxval=3.0)
    rotations = jax.vmap(kinematics.rotation_matrix)(rpy)
    eye = np.broadcast_to(np.eye(3), rotations.shape)
    np.testing.assert_allclose(np.asarray(rotations @ jnp.swapaxes(rotations, 1, 2)), eye, atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(np.asarray(rotations)), 1.0, atol=1e-5)


def test_kinematics__zero_attitude_is_identity_and_yaw_turns_x_to_y():
    np.testing.assert_allclose(kinematics.rotation_matrix(jnp.zeros(3)), np.eye(3), atol=1e-7)
    r = kinematics.rotation_matrix(jnp.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(r @ jnp.array([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-6)
    # Positive pitch in ZYX/FLU turns the nose down (body x toward world -z).
    r = kinematics.rotation_matrix(jnp.array([0.0, 0.3, 0.0]))
    np.testing.assert_allclose(r @ jnp.array([1.0, 0.0, 0.0]), [np.cos(0.3), 0.0, -np.sin(0.3)], atol=1e-6)


def test_kinematics__euler_rates_match_finite_difference_of_rotation():
    rpy = jnp.array([0.2, -0.3, 1.1])
    omega = jnp.array([0.1, -0.2, 0.3])
    rates = jnp.stack(kinematics.euler_rates(kinematics.components(rpy), kinematics.components(omega)))
    # R_dot = R S(omega): compare R(rpy + h * rates) with R(rpy) expm(h S(omega)) to first order.
    h = 1e-3
    r = np.asarray(kinematics.rotation_matrix(rpy), np.float64)
    s = np.array([[0, -0.3, -0.2], [0.3, 0, -0.1], [0.2, 0.1, 0]])
    expected = r @ (np.eye(3) + h * s)
    np.testing.assert_allclose(np.asarray(kinematics.rotation_matrix(rpy + h * rates)), expected, atol=2e-5)


def test_kinematics__wrap_angle_is_smallest_signed_angle():
    angles = jnp.array([0.0, np.pi - 0.01, np.pi + 0.01, -np.pi - 0.01, 7.0, -7.0])
    wrapped = np.asarray(kinematics.wrap_angle(angles))
    assert np.all(wrapped >= -np.pi) and np.all(wrapped < np.pi)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(np.asarray(angles)), atol=1e-5)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(np.asarray(angles)), atol=1e-5)


def test_kinematics__cross_matches_numpy():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.7, -1.1])
    np.testing.assert_allclose(kinematics.cross(a, b), np.cross(a, b), rtol=1e-12)
