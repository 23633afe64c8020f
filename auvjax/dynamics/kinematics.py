"""Rotations, Euler-angle rates, angle wrapping and 3-vector algebra (Fossen 2021, Ch. 2).

The physics is written over *components*: a vector is a tuple of scalars and a matrix a tuple
of rows. Under `vmap` every component becomes one contiguous batch array and every formula an
elementwise kernel, so XLA fuses a whole state derivative into a few loops; batched tiny
matmuls, reductions and stacks would each be a kernel of their own (measured ~10x slower).
Values that many components read are kept in memory with `auvjax.materialize.materialize`.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp

from auvjax.types import Array

Vec = tuple  # tuple of scalar arrays, one per component
Mat = tuple  # tuple of rows, each a Vec


def components(x: Array) -> Vec:
    """Split a (n,) array into a tuple of n scalars."""
    return tuple(x[i] for i in range(x.shape[0]))


def cross(a: Sequence | Array, b: Sequence | Array) -> Vec:
    """Cross product a x b = S(a) b of two 3-vectors (Fossen 2021, eq. 2.9)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def matvec(m, x: Sequence) -> Vec:
    """m @ x for a (n, k) matrix (array or tuple of rows) and a k-vector of components."""
    return tuple(sum(m[i][j] * x[j] for j in range(len(x))) for i in range(len(m)))


def transpose(m: Mat) -> Mat:
    """Transpose of a tuple-of-rows matrix."""
    return tuple(zip(*m, strict=True))


def add(*vectors: Sequence) -> Vec:
    """Componentwise sum of vectors."""
    return tuple(sum(parts) for parts in zip(*vectors, strict=True))


def sub(a: Sequence, b: Sequence) -> Vec:
    """Componentwise a - b."""
    return tuple(x - y for x, y in zip(a, b, strict=True))


def scale(s, a: Sequence) -> Vec:
    """s * a for a scalar s."""
    return tuple(s * x for x in a)


def rotation_rows(rpy: Sequence) -> Mat:
    """Rotation body -> world R = Rz(yaw) Ry(pitch) Rx(roll) as rows (Fossen 2021, eq. 2.18)."""
    return rotation_rows_from_trig(jnp.cos(rpy[0]), jnp.sin(rpy[0]), jnp.cos(rpy[1]), jnp.sin(rpy[1]),
                                   jnp.cos(rpy[2]), jnp.sin(rpy[2]))


def rotation_rows_from_trig(cr, sr, cp, sp, cy, sy) -> Mat:
    """`rotation_rows` from the cosines and sines of roll, pitch and yaw."""
    return (
        (cy * cp, -sy * cr + cy * sp * sr, sy * sr + cy * cr * sp),
        (sy * cp, cy * cr + sr * sp * sy, -cy * sr + sp * sy * cr),
        (-sp, cp * sr, cp * cr),
    )


def euler_rates(rpy: Sequence, omega: Sequence) -> Vec:
    """Theta_dot = T(Theta) omega for ZYX angles (Fossen 2021, eq. 2.28; singular at pitch +-90 deg)."""
    return euler_rates_from_trig(jnp.cos(rpy[0]), jnp.sin(rpy[0]), jnp.cos(rpy[1]), jnp.sin(rpy[1]), omega)


def euler_rates_from_trig(cr, sr, cp, sp, omega: Sequence) -> Vec:
    """`euler_rates` from the cosines and sines of roll and pitch."""
    p, q, r = omega
    yaw_rate = (sr * q + cr * r) / cp
    return (p + sp * yaw_rate, cr * q - sr * r, yaw_rate)


def rotation_matrix(rpy: Array) -> Array:
    """R (3,3) body -> world for ZYX Euler angles rpy (3,) [rad]."""
    return jnp.stack([jnp.stack(row) for row in rotation_rows(components(rpy))])


def wrap_angle(angle: Array) -> Array:
    """Smallest signed angle equivalent to `angle`, in [-pi, pi) [rad]."""
    return jnp.mod(angle + jnp.pi, 2.0 * jnp.pi) - jnp.pi


# Quaternions in the (x, y, z, w) order of ROS's tf and the UUV Simulator, Hamilton product.


def quaternion_from_euler(rpy: Array) -> Array:
    """Unit quaternion (4,) x, y, z, w of ZYX Euler angles rpy (3,) [rad] (Fossen 2021, eq. 2.81)."""
    half = 0.5 * rpy
    cr, cp, cy = jnp.cos(half[0]), jnp.cos(half[1]), jnp.cos(half[2])
    sr, sp, sy = jnp.sin(half[0]), jnp.sin(half[1]), jnp.sin(half[2])
    return jnp.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                      cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def quaternion_matrix(q: Array) -> Array:
    """R (3,3) of a quaternion (4,) x, y, z, w by the unit-quaternion formula, *without* normalising.

    The UUV Simulator's `Vehicle.q_to_matrix`: for q = c u (u a unit quaternion) it gives
    (1 - c^2) I + c^2 R(u), which is what its controllers use when the measured q is noisy.
    """
    e1, e2, e3, eta = q[0], q[1], q[2], q[3]
    return jnp.stack([
        jnp.stack([1 - 2 * (e2**2 + e3**2), 2 * (e1 * e2 - e3 * eta), 2 * (e1 * e3 + e2 * eta)]),
        jnp.stack([2 * (e1 * e2 + e3 * eta), 1 - 2 * (e1**2 + e3**2), 2 * (e2 * e3 - e1 * eta)]),
        jnp.stack([2 * (e1 * e3 - e2 * eta), 2 * (e2 * e3 + e1 * eta), 1 - 2 * (e1**2 + e2**2)]),
    ])


def quaternion_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a b of quaternions (4,) x, y, z, w: R(a b) = R(a) R(b) for unit ones."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    return jnp.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                      aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def quaternion_inverse(q: Array) -> Array:
    """q^-1 = conj(q) / |q|^2 (4,), x, y, z, w (tf's `quaternion_inverse`; exact for a non-unit q too)."""
    return jnp.stack([-q[0], -q[1], -q[2], q[3]]) / jnp.sum(q**2)


def euler_from_quaternion(q: Array) -> Array:
    """ZYX Euler angles (3,) [rad] of a quaternion (4,) x, y, z, w, normalised first (as tf's does)."""
    r = quaternion_matrix(q / jnp.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2))
    return jnp.stack([jnp.arctan2(r[2, 1], r[2, 2]), -jnp.arcsin(jnp.clip(r[2, 0], -1.0, 1.0)),
                      jnp.arctan2(r[1, 0], r[0, 0])])
