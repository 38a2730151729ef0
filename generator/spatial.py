"""Numeric rigid-body geometry shared by the readers and the formulations (NumPy only,
no SymPy): URDF's roll-pitch-yaw rotation and the snapping tolerance of fixed
transforms."""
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
