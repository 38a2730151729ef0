"""ctcgen.core.spatial: URDF's roll-pitch-yaw rotation against the product of the three
elementary rotations, and BLAS-free products equal, bit for bit, to sums in index order."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctcgen.core.spatial import ANGLE_SNAP, dot, matmul, rpy_matrix, snap_angle, snap_component


def _rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _ry(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


@pytest.mark.parametrize("seed", range(5))
def test_rpy_is_rz_ry_rx(seed: int) -> None:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's fixed-axis convention), to 1e-15."""
    r, p, y = np.random.default_rng(seed).uniform(-math.pi, math.pi, 3)
    R = rpy_matrix((r, p, y))
    np.testing.assert_allclose(R, _rz(y) @ _ry(p) @ _rx(r), rtol=0, atol=1e-15)
    np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)


def test_rpy_of_quarter_turns() -> None:
    """Roll pi/2 takes y to z; yaw pi/2 takes x to y (the order of the factors shows)."""
    np.testing.assert_allclose(rpy_matrix((math.pi / 2, 0, 0)) @ [0, 1, 0], [0, 0, 1],
                               atol=1e-16)
    np.testing.assert_allclose(rpy_matrix((0, 0, math.pi / 2)) @ [1, 0, 0], [0, 1, 0],
                               atol=1e-16)
    # roll then yaw (fixed axes): z -> -y under roll, then -y -> x under yaw
    np.testing.assert_allclose(rpy_matrix((math.pi / 2, 0, math.pi / 2)) @ [0, 0, 1],
                               [1, 0, 0], atol=1e-15)


def _loop_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Plain Python: each entry summed left to right over the inner index."""
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            s = 0.0
            for k in range(a.shape[1]):
                s += float(a[i, k]) * float(b[k, j])
            out[i, j] = s
    return out


@pytest.mark.parametrize("shape", [(3, 3, 3), (3, 4, 2), (6, 6, 1), (1, 5, 4)])
def test_matmul_is_the_sum_in_index_order(shape: tuple[int, int, int]) -> None:
    """Bitwise the index-order sum (what every CPU computes the same), and within 1e-15
    of numpy's BLAS product."""
    n, k, m = shape
    rng = np.random.default_rng(n * 100 + k * 10 + m)
    a, b = rng.standard_normal((n, k)), rng.standard_normal((k, m))
    got = matmul(a, b)
    assert got.shape == (n, m)
    np.testing.assert_array_equal(got, _loop_matmul(a, b))
    np.testing.assert_allclose(got, a @ b, rtol=1e-14, atol=1e-15)
    v = b[:, 0]
    np.testing.assert_array_equal(matmul(a, v), _loop_matmul(a, v[:, None])[:, 0])
    s = 0.0
    for x, y in zip(a[0], v):
        s += float(x) * float(y)
    assert dot(a[0], v) == s and type(dot(a[0], v)) is float


def test_angles_within_1e_10_of_a_multiple_of_pi_over_2_are_snapped() -> None:
    """pi/2 to 12 digits (4.9e-12 off) and pi to 12 (2.1e-13) are read as the doubles that
    pi/2 and -pi evaluate to; to 10 digits (3.2e-10 off), UR's 1.570796325 (1.8e-9) and
    1.5708 stay; the exact doubles are not 'snapped' (nothing to list)."""
    assert snap_angle(1.57079632679) == (math.pi / 2, "pi/2")
    assert snap_angle(-3.14159265359) == (-math.pi, "-pi")
    assert snap_angle(4.71238898038) == (3 * math.pi / 2, "3*pi/2")
    assert snap_angle(2 * math.pi + 1e-12) == (2 * math.pi, "2*pi")
    assert snap_angle(-1e-11) == (0.0, "0")
    for kept in (1.570796327, 1.570796325, 1.5708, math.pi / 2, -math.pi, 0.0, 0.3):
        assert snap_angle(kept) is None, kept
    assert snap_angle(math.pi / 2 + 0.99 * ANGLE_SNAP) is not None
    assert snap_angle(math.pi / 2 + 2 * ANGLE_SNAP) is None
    assert snap_component(1e-12, 1.0) and snap_component(-2e-10, 3.0)
    assert not snap_component(0.0, 1.0) and not snap_component(1e-9, 1.0)
