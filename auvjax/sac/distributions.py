"""The tanh-squashed diagonal Gaussian policy distribution, in one place.

An action is a = tanh(x) with x ~ N(mean, exp(log_std)^2) per dimension, so a lies in
(-1, 1). Its log-density follows from the change of variables (Haarnoja et al., 2018,
appendix C, eq. 21): log pi(a|s) = log N(x; mean, std) - sum_i log(1 - tanh(x_i)^2).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from auvjax.types import Array, Key

_LOG_2 = math.log(2.0)
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def clip_log_std(log_std: Array, log_std_min: float, log_std_max: float) -> Array:
    """Clamp the policy's log standard deviation to [log_std_min, log_std_max]."""
    return jnp.clip(log_std, log_std_min, log_std_max)


def tanh_log_det_jacobian(pre_tanh: Array) -> Array:
    """Elementwise log|d tanh(x)/dx| = log(1 - tanh(x)^2), stable for any x.

    Uses 1 - tanh(x)^2 = 4 e^{-2x} / (1 + e^{-2x})^2, i.e. 2 (log 2 - x - softplus(-2x)):
    the naive form rounds 1 - tanh(x)^2 to 0 (log -> -inf) once |x| is above about 9 in float32.
    """
    return 2.0 * (_LOG_2 - pre_tanh - jax.nn.softplus(-2.0 * pre_tanh))


def gaussian_log_prob(x: Array, mean: Array, log_std: Array) -> Array:
    """Log-density of a diagonal Gaussian, summed over the last axis: (..., d) -> (...)."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - _LOG_SQRT_2PI, axis=-1)


def log_prob(pre_tanh: Array, mean: Array, log_std: Array) -> Array:
    """Log-density of a = tanh(pre_tanh) under the squashed Gaussian: (..., d) -> (...).

    Takes the pre-squash value rather than the action, because atanh(a) is ill-conditioned
    as |a| -> 1. `log_std` is used as given (clamp it first with `clip_log_std`).
    """
    return gaussian_log_prob(pre_tanh, mean, log_std) - jnp.sum(tanh_log_det_jacobian(pre_tanh), axis=-1)


def sample(mean: Array, log_std: Array, key: Key, *, log_std_min: float, log_std_max: float) -> tuple[Array, Array]:
    """Reparameterised draw a = tanh(mean + std * eps), eps ~ N(0, I), and its log-prob.

    mean, log_std: (..., d) network outputs; log_std is clamped to [log_std_min, log_std_max].
    Returns the action (..., d) in [-1, 1] (gradients flow to mean and log_std) and
    log pi(a|s) with shape (...).
    """
    log_std = clip_log_std(log_std, log_std_min, log_std_max)
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    pre_tanh = mean + jnp.exp(log_std) * noise
    return jnp.tanh(pre_tanh), log_prob(pre_tanh, mean, log_std)


def sample_without_path(mean: Array, log_std: Array, key: Key, *, log_std_min: float,
                        log_std_max: float) -> tuple[Array, Array]:
    """A draw a = tanh(x) that carries no gradient, and its log-prob, whose gradient is the score.

    x = mean + std * eps is held constant (PyTorch's `Normal.sample()`, not `rsample()`: the
    published code's `PolicyNetwork.evaluate`), so grad log pi(a|s) flows to mean and log_std only
    through the density, as the likelihood-ratio estimator needs. Same shapes as `sample`.
    """
    log_std = clip_log_std(log_std, log_std_min, log_std_max)
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    pre_tanh = jax.lax.stop_gradient(mean + jnp.exp(log_std) * noise)
    return jnp.tanh(pre_tanh), log_prob(pre_tanh, mean, log_std)


def mode(mean: Array) -> Array:
    """The deterministic action tanh(mean) used for evaluation, in [-1, 1]: (..., d) -> (..., d)."""
    return jnp.tanh(mean)
