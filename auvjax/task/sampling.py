"""What a reset and a step sample from their uniforms: the waypoint in its box, the ocean current.

Pure functions of uniforms in [0, 1) and the env's parameters (`auvjax.task.env` calls them; the
uniforms' layout is `auvjax.task.random_numbers`'s): the published code's integer box
(`code_box_waypoint`), the thesis text's depth with an optional share at its edges
(`edge_weighted`), the piecewise-constant current (`piecewise_current`) and the UUV Simulator's
Gauss-Markov update (`gauss_markov_current`).
"""

from __future__ import annotations

import jax.numpy as jnp

from auvjax.task.params import EnvParams
from auvjax.types import Array


def piecewise_current(uniforms: Array, params: EnvParams) -> Array:
    """Piecewise current (docs/task.md §2): speed U[0, max], both angles U[-max, max]."""
    angles = params.current_angle_max * (2.0 * uniforms[1:] - 1.0)
    return jnp.concatenate([params.current_speed_max * uniforms[:1], angles])


def gauss_markov_current(current: Array, uniforms: Array, params: EnvParams) -> Array:
    """One UUV Simulator Gauss-Markov update x <- (1 - dt mu) x + A (U - 0.5), clamped (GaussMarkovProcess.cc)."""
    mu = jnp.stack([params.gm_speed_mu, params.gm_angle_mu, params.gm_angle_mu])
    amplitude = jnp.stack([params.gm_speed_noise, params.gm_angle_noise, params.gm_angle_noise])
    low = jnp.stack([0.0, -params.current_angle_max, -params.current_angle_max])
    high = jnp.stack([params.current_speed_max, params.current_angle_max, params.current_angle_max])
    updated = (1.0 - params.control_dt * mu) * current + amplitude * (uniforms - 0.5)
    return jnp.clip(updated, low, high)


def edge_weighted(u: Array, params: EnvParams) -> Array:
    """The waypoint's z as a fraction of the box's height, from its uniform draw u in [0, 1).

    A share p = edge_waypoint_fraction of the draws lands within success_radius of the bottom
    (u < p/2) or the top (u >= 1 - p/2), uniformly there; the rest spreads uniformly over the
    whole height. u itself (bit for bit) when p = 0.
    """
    half = params.edge_waypoint_fraction / 2.0
    band = params.success_radius / (params.waypoint_high[2] - params.waypoint_low[2])
    safe_half = jnp.maximum(half, 1e-12)
    bottom = u / safe_half * band
    top = 1.0 - (1.0 - u) / safe_half * band
    middle = (u - half) / (1.0 - params.edge_waypoint_fraction)
    return jnp.where(u < half, bottom, jnp.where(u >= 1.0 - half, top, middle))


def code_box_waypoint(u: Array, params: EnvParams) -> Array:
    """A waypoint (3,) [m] of the published code's box from three uniforms u in [0, 1).

    As the code's `randint`s (docs/task.md §2): x and z uniform on the grid of `waypoint_step` from
    the box's low to its high end, both included; y uniform on that grid in the two bands
    [-high, -y_min_abs] and [y_min_abs, high], each band with probability 1/2 (the code alternates
    them goal by goal; one episode's draw has the same distribution either way).
    """
    step, low, high = params.waypoint_step, params.waypoint_low, params.waypoint_high
    count = lambda a, b: jnp.floor((b - a) / step + 0.5) + 1.0  # grid points from a to b
    # the index of u's point among n; the minimum keeps a u that float32 rounds up to n * u = n in range
    index = lambda u, n: jnp.minimum(jnp.floor(u * n), n - 1.0)
    x = low[0] + step * index(u[0], count(low[0], high[0]))
    band = count(params.waypoint_y_min_abs, high[1])
    k = index(u[1], 2.0 * band)
    y = jnp.where(k < band, -high[1] + step * k, params.waypoint_y_min_abs + step * (k - band))
    z = low[2] + step * index(u[2], count(low[2], high[2]))
    return jnp.stack([x, y, z])
