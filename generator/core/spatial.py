"""Numeric rigid-body geometry shared by the readers and the formulations (NumPy only,
no SymPy): URDF's roll-pitch-yaw rotation, the snapping tolerances of joint origins
and fixed transforms, and products of small arrays that are the same bits on every CPU."""
from __future__ import annotations

import math

import numpy as np

#: Numbers this close to 0 or +-1 in fixed transforms become exact integers, so
#: that e.g. cos(pi/2) adds no 6e-17 terms to the model.
SNAP = 1e-14

#: A joint origin's rpy angle within this many radians of a multiple of pi/2 is read as
#: that multiple, and a joint axis' component this small (relative to the axis' length)
#: as 0 (:func:`snap_angle`, :func:`snap_component`). URDFs write pi/2 to 12 digits
#: (1.57079632679, 4.9e-12 rad off), which leaves 5e-12 entries in every rotation that
#: SNAP keeps and costs operations in every kernel; 1e-10 rad is far below what any
#: comparison at rtol 1e-9 can see, while values written to fewer digits (1.570796327,
#: 3.2e-10 off; UR's 1.570796325, 1.8e-9; 1.5708, 3.7e-6) are kept as written. Every
#: value snapped is listed (``RobotDescription.snapped``, ``ctcgen check``, the manifest).
ANGLE_SNAP = 1e-10


def snap_angle(x: float) -> tuple[float, str] | None:
    """``(k pi/2, "k pi/2" as text)`` when ``x`` is within :data:`ANGLE_SNAP` of the
    multiple k pi/2 but not that double itself (``k * math.pi / 2``, the value
    ``pi/2``, ``-pi`` etc. evaluate to in a description); None otherwise."""
    k = round(x / (math.pi / 2))
    exact = k * math.pi / 2
    if x == exact or abs(x - exact) > ANGLE_SNAP:
        return None
    return exact, _multiple(k)


def _multiple(k: int) -> str:
    if k == 0:
        return "0"
    sign = "-" if k < 0 else ""
    k = abs(k)
    if k % 2 == 0:
        return f"{sign}pi" if k == 2 else f"{sign}{k // 2}*pi"
    return f"{sign}pi/2" if k == 1 else f"{sign}{k}*pi/2"


def snap_component(x: float, norm: float) -> bool:
    """Whether an axis component ``x`` (of an axis of length ``norm``) is a nonzero one
    within :data:`ANGLE_SNAP` of 0: the axis is then that close to the plane of the other
    two, and the component is read as 0."""
    return x != 0.0 and abs(x) <= ANGLE_SNAP * norm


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
