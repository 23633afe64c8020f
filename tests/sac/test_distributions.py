"""Tanh-squashed Gaussian: log-density against a float64 change of variables, and stability."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.sac import distributions

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def reference_log_prob(x, mean, log_std):
    """log N(x; mean, std) - log|d tanh/dx|, summed over the last axis, in float64 numpy."""
    x, mean, log_std = (np.asarray(v, np.float64) for v in (x, mean, log_std))
    std = np.exp(log_std)
    gauss = -0.5 * ((x - mean) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
    log_det = np.log1p(-(np.tanh(x) ** 2))
    return np.sum(gauss - log_det, axis=-1)


def test_distributions__log_prob_matches_change_of_variables():
    rng = np.random.default_rng(0)
    mean = rng.uniform(-1.5, 1.5, (32, 6))
    log_std = rng.uniform(-2.0, 1.0, (32, 6))
    # |x| up to 4 keeps the float64 reference (naive 1 - tanh^2) itself accurate.
    x = rng.uniform(-4.0, 4.0, (32, 6))
    got = distributions.log_prob(jnp.float32(x), jnp.float32(mean), jnp.float32(log_std))
    assert got.shape == (32,) and got.dtype == jnp.float32
    np.testing.assert_allclose(got, reference_log_prob(x, mean, log_std), rtol=1e-5, atol=1e-4)


def test_distributions__sample_log_prob_matches_density_of_returned_action():
    mean = jnp.array([[0.3, -0.5, 0.0, 0.8, -0.2, 0.1]] * 64, jnp.float32)
    log_std = jnp.full((64, 6), -1.0, jnp.float32)
    action, log_pi = distributions.sample(
        mean, log_std, jax.random.key(1), log_std_min=LOG_STD_MIN, log_std_max=LOG_STD_MAX
    )
    assert action.shape == (64, 6) and log_pi.shape == (64,)
    # Moderate std keeps |a| well below 1, so atanh of the float32 action is accurate.
    x = np.arctanh(np.asarray(action, np.float64))
    np.testing.assert_allclose(log_pi, reference_log_prob(x, mean, log_std), rtol=1e-4, atol=2e-3)


def test_distributions__tanh_log_det_is_finite_and_exact_at_large_x():
    x = jnp.array([-100.0, -50.0, -20.0, -10.0, 10.0, 20.0, 50.0, 100.0], jnp.float32)
    naive = jnp.log(1.0 - jnp.tanh(x) ** 2)
    assert not jnp.all(jnp.isfinite(naive)), "the naive form should overflow here, else the test is moot"
    stable = distributions.tanh_log_det_jacobian(x)
    assert jnp.all(jnp.isfinite(stable))
    # Asymptote log(4 e^{-2|x|}) = 2 (log 2 - |x|); exact to float32 once e^{-2|x|} is negligible.
    np.testing.assert_allclose(stable, 2 * (np.log(2) - np.abs(np.asarray(x, np.float64))), rtol=1e-6)
    grads = jax.grad(lambda v: jnp.sum(distributions.tanh_log_det_jacobian(v)))(x)
    np.testing.assert_allclose(grads, -2 * np.tanh(np.asarray(x, np.float64)), atol=1e-6)


def test_distributions__sample_is_finite_and_bounded_for_extreme_inputs():
    mean = jnp.tile(jnp.array([-30.0, 30.0, 0.0, 5.0, -5.0, 0.0], jnp.float32), (64, 1))
    log_std = jnp.tile(jnp.array([50.0, 50.0, -50.0, 2.0, 2.0, 0.0], jnp.float32), (64, 1))
    action, log_pi = distributions.sample(
        mean, log_std, jax.random.key(2), log_std_min=LOG_STD_MIN, log_std_max=LOG_STD_MAX
    )
    assert jnp.all(jnp.isfinite(action)) and jnp.all(jnp.isfinite(log_pi))
    assert jnp.all(jnp.abs(action) <= 1.0)


def test_distributions__log_std_is_clamped_to_config_bounds():
    mean = jnp.zeros((64, 6), jnp.float32)
    key = jax.random.key(3)
    bounds = dict(log_std_min=-5.0, log_std_max=0.5)
    above = distributions.sample(mean, jnp.full((64, 6), 40.0), key, **bounds)
    at_max = distributions.sample(mean, jnp.full((64, 6), 0.5), key, **bounds)
    below = distributions.sample(mean, jnp.full((64, 6), -40.0), key, **bounds)
    at_min = distributions.sample(mean, jnp.full((64, 6), -5.0), key, **bounds)
    for clamped, bound in ((above, at_max), (below, at_min)):
        np.testing.assert_array_equal(clamped[0], bound[0])
        np.testing.assert_array_equal(clamped[1], bound[1])


def test_distributions__samples_follow_the_pre_tanh_gaussian():
    mean = jnp.full((20000, 1), 0.4, jnp.float32)
    log_std = jnp.full((20000, 1), np.log(0.3), jnp.float32)
    action, _ = distributions.sample(mean, log_std, jax.random.key(4), log_std_min=LOG_STD_MIN, log_std_max=LOG_STD_MAX)
    x = np.arctanh(np.asarray(action, np.float64))
    assert abs(x.mean() - 0.4) < 0.01
    assert abs(x.std() - 0.3) < 0.01


def test_distributions__reparameterised_gradient_reaches_mean_and_log_std():
    def mean_action(params):
        action, _ = distributions.sample(
            params[0], params[1], jax.random.key(5), log_std_min=LOG_STD_MIN, log_std_max=LOG_STD_MAX
        )
        return jnp.sum(action)

    grads = jax.grad(mean_action)(jnp.stack([jnp.zeros((64, 6)), jnp.full((64, 6), -1.0)]))
    assert jnp.all(grads[0] > 0)  # d tanh(x)/d mean = 1 - tanh^2 > 0
    assert jnp.any(grads[1] != 0)


@pytest.mark.parametrize("mean", [-3.0, 0.0, 0.7])
def test_distributions__mode_is_tanh_of_mean(mean):
    np.testing.assert_allclose(distributions.mode(jnp.full((6,), mean)), np.tanh(np.full(6, mean)), rtol=1e-6)
