"""Numeric rigid-body geometry shared by the readers and the formulations (NumPy only,
no SymPy): URDF's roll-pitch-yaw rotation, the snapping tolerance of fixed
transforms, and products of small arrays that are the same bits on every CPU."""
from __future__ import annotations

import math

import numpy as np

#: Numbers this close to 0 or +-1 in fixed transforms become exact integers, so
#: that e.g. cos(pi/2) adds no 6e-17 terms to the model.
SNAP = 1e-14


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll), numerically."""
    r, p, y = rpy
    cr, sr, cp, spp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * spp * sr - sy * cr, cy * spp * cr + sy * sr],
        [sy * cp, sy * spp * sr + cy * cr, sy * spp * cr - cy * sr],
        [-spp, cp * sr, cp * cr],
    ])


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for a matrix ``a`` (n, k) and a matrix (k, m) or vector (k,) ``b``,
    without BLAS. numpy's ``@`` and ``dot`` call OpenBLAS even for 3x3 matrices, whose
    kernels numpy picks by CPU at run time (blocked, vectorised, with fused multiply-adds
    or not), so they differ in the last bit from one CPU to another; these elementwise
    products, summed by ``np.add.reduce`` in index order, do not. Used wherever a
    number reaches the generated files (the bodies' frames and inertias, URDF inertias)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if b.ndim == 1:
        return np.add.reduce(a * b[None, :], axis=1)
    return np.add.reduce(a[:, :, None] * b[None, :, :], axis=1)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a @ b`` for vectors, without BLAS (see :func:`matmul`)."""
    return float(np.add.reduce(np.asarray(a, dtype=float) * np.asarray(b, dtype=float)))
