"""Added mass, its Coriolis term, damping and ocean current (Fossen 2021, Ch. 6 and 10)."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp

from auvjax.dynamics.kinematics import Vec, add, cross, matvec
from auvjax.types import Array


def added_mass_coriolis(added_mass: Array, nu_r: Sequence) -> Vec:
    """C_A(nu_r) nu_r (6,) [N, N m] (Fossen 2021, eq. 6.43; UUV Simulator HMFossen).

    With a = M_A nu_r = [a1; a2]: C_A = [[0, -S(a1)], [-S(a1), -S(a2)]], hence
    C_A nu_r = [w x a1 ; v_r x a1 + w x a2].
    """
    a = matvec(added_mass, nu_r)
    a1, a2 = a[:3], a[3:]
    v_r, w = nu_r[:3], nu_r[3:]
    return cross(w, a1) + add(cross(v_r, a1), cross(w, a2))


def damping(linear: Array, quadratic: Array, nu_r: Sequence) -> Vec:
    """D(nu_r) nu_r (6,) [N, N m]: diagonal linear + quadratic damping, coefficients > 0.

    For surge: X_damping = (74.82 + 748.22 |u_r|) u_r (UUV Simulator HMFossen).
    """
    return tuple((linear[i] + quadratic[i] * jnp.abs(x)) * x for i, x in enumerate(nu_r))


def current_vector(speed: Array, horizontal_angle: Array, vertical_angle: Array) -> Array:
    """World-frame (ENU) current velocity V [cos h cos v, sin h cos v, sin v] (3,) [m/s].

    As in the UUV Simulator's UnderwaterCurrentPlugin.cc.
    """
    cos_v = jnp.cos(vertical_angle)
    return speed * jnp.stack(
        [jnp.cos(horizontal_angle) * cos_v, jnp.sin(horizontal_angle) * cos_v, jnp.sin(vertical_angle)]
    )
