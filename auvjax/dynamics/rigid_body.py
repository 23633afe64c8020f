"""Rigid-body mass, Coriolis-centripetal and restoring terms (Fossen 2021, Ch. 3 and 4)."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from auvjax.dynamics.kinematics import Mat, Vec, cross, matvec, scale
from auvjax.types import Array

# M_RB = m E_lin + S^T I S, with S (3, 6) selecting the angular components.
_LINEAR_BLOCK = np.diag([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
_ANGULAR_SELECTION = np.eye(6)[3:]


def rigid_body_mass_matrix(mass: Array | float, inertia: Array | np.ndarray) -> Array | np.ndarray:
    """M_RB (6,6) about the CoG (r_g = 0) in the body frame (Fossen 2021, eq. 3.44).

    NumPy in, NumPy (float64) out, as the preset needs for its inverse; JAX in, JAX out. The
    products with the 0/1 constants are exact, so both give the block matrix bit for bit.
    """
    return mass * _LINEAR_BLOCK + _ANGULAR_SELECTION.T @ inertia @ _ANGULAR_SELECTION


def rigid_body_coriolis(mass: Array, inertia: Array, v: Sequence, w: Sequence) -> Vec:
    """C_RB(nu) nu (6,) with the velocity-independent linear parametrisation (Fossen 2021, eq. 3.62).

    C_RB = [[m S(w), 0], [0, -S(I w)]], so C_RB nu = [m w x v ; w x (I w)] [N, N m].
    """
    return scale(mass, cross(w, v)) + cross(w, matvec(inertia, w))


def restoring_forces(weight: Array, buoyancy: Array, center_of_buoyancy: Array, rotation: Mat) -> Vec:
    """g(eta) (6,) in the body frame, Fossen's sign: it sits on the left of M nu_dot + ... = tau.

    Gravity (0, 0, -W) acts at the CoG (origin) and buoyancy (0, 0, +B) at r_b, both along
    world z (ENU, up); R^T takes them to the body frame (Fossen 2021, eq. 4.6).
    """
    up_body = rotation[2]  # R^T e_z: world "up" in body coordinates
    net = scale(-(buoyancy - weight), up_body)
    moment = cross(center_of_buoyancy, scale(-buoyancy, up_body))
    return net + moment


def submerged_fraction(z: Array, box_height: Array) -> Array:
    """Fraction of the volume below the surface z = 0 (UUV Simulator BuoyantObject.cc) [-]."""
    partial = jnp.clip((0.5 * box_height - z) / box_height, 0.0, 1.0)
    return jnp.where(z >= 0.0, 0.0, partial)
