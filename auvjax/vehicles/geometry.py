"""Thruster geometry: each thruster's axis and the allocation matrix of a layout (NumPy, float64).

Here, beside the vehicle files, because a file's check needs the allocation matrix's rank
(`auvjax.vehicles.schema`) and the dynamics build their TAM from the same function
(`auvjax.dynamics.vehicle`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def thruster_axis(rpy: np.ndarray) -> np.ndarray:
    """Body-frame unit thrust axis: first column of Rz(yaw) Ry(pitch) Rx(roll) (URDF rpy)."""
    _, pitch, yaw = rpy
    return np.array([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), -np.sin(pitch)])


def allocation_matrix(positions: ArrayLike, rpys: ArrayLike) -> np.ndarray:
    """TAM (6, n): column i = [a_i ; p_i x a_i], the body wrench of 1 N of thruster i."""
    columns = []
    for position, rpy in zip(np.asarray(positions, float), np.asarray(rpys, float), strict=True):
        axis = thruster_axis(rpy)
        columns.append(np.concatenate([axis, np.cross(position, axis)]))
    return np.stack(columns, axis=1)
