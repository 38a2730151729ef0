"""ctcgen.control.gains: the gains settle a critically damped error to the threshold at
exactly t_s (the closed-form error e0 (1 + w0 t) exp(-w0 t) at rtol 1e-12), the auxiliary
input, the robust law's Lyapunov blocks (they solve A^T P + P A = -Q), its rounding of
bounds and its ultimate bound; refusals name the value."""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from ctcgen.control.gains import (
    Gains,
    Robust,
    auxiliary_input,
    gains,
    lyapunov_blocks,
    round_up,
    ultimate_bound,
    weighted_norm,
)


@pytest.mark.parametrize("threshold", [0.02, 0.05, 0.001])
def test_the_error_reaches_the_threshold_at_the_settling_time(threshold: float) -> None:
    t_s = np.array([0.1, 0.8, 3.0])
    g = gains(t_s, threshold)
    w0 = np.sqrt(g.kp)
    np.testing.assert_allclose(g.kv, 2 * w0, rtol=1e-15)  # critical damping
    np.testing.assert_allclose((1 + w0 * t_s) * np.exp(-w0 * t_s), threshold, rtol=1e-12)
    # from rest the error only falls: (1 + w0 t) exp(-w0 t) is decreasing for t > 0
    t = np.linspace(0, 3 * t_s[0], 200)
    e = (1 + w0[0] * t) * np.exp(-w0[0] * t)
    assert np.all(np.diff(e) < 0) and e[t <= t_s[0]].min() >= threshold * (1 - 1e-12)


def test_bad_settling_times_are_refused() -> None:
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="settling times must be finite and > 0"):
            gains([1.0, bad])
    with pytest.raises(ValueError, match="so small that the gains overflow"):
        gains(1e-160)


def test_auxiliary_input_and_pickled_gains() -> None:
    kp, kv = np.array([4.0, 9.0]), np.array([4.0, 6.0])
    v = auxiliary_input(kp, kv, np.array([1.0, 0.0]), np.array([0.0, 1.0]),
                        np.array([0.5, 0.0]), np.array([0.0, 0.0]), np.array([1.0, -1.0]))
    np.testing.assert_array_equal(v, [1.0 - 4.0 * 0.5, -1.0 - 6.0])
    g = Gains(kp, kv, struct=object())
    back = pickle.loads(pickle.dumps(g))
    np.testing.assert_array_equal(back.kp, kp)
    np.testing.assert_array_equal(back.kv, kv)
    assert back.struct is None  # the C struct belongs to one process


def test_lyapunov_blocks_solve_the_lyapunov_equation() -> None:
    g = gains(np.array([0.2, 1.0, 5.0]))
    kp, kv = g.kp, g.kv * np.array([1.0, 1.3, 0.7])  # also not critically damped
    p11, p12, p22 = lyapunov_blocks(kp, kv)
    for i in range(3):
        A = np.array([[0.0, 1.0], [-kp[i], -kv[i]]])
        P = np.array([[p11[i], p12[i]], [p12[i], p22[i]]])
        w0 = np.sqrt(kp[i])
        Q = w0 * np.diag([w0**2, 1.0])
        np.testing.assert_allclose(A.T @ P + P @ A, -Q, rtol=1e-12, atol=1e-12 * w0**3)
        assert np.all(np.linalg.eigvalsh(P) > 0)


def test_weighted_norm() -> None:
    M = np.array([[2.0, 0.5], [0.5, 1.0]])
    x = np.array([[1.0, 2.0], [0.0, 0.0], [3.0, -1.0]])
    np.testing.assert_allclose(weighted_norm(M, x),
                               [np.sqrt(2 + 2 * 1.0 + 4), 0.0, np.sqrt(18 - 3 + 1)],
                               rtol=1e-15)


@pytest.mark.parametrize(("x", "rounded"), [
    (0.25, 0.250001), (1.0, 1.00001), (123456789.0, 123457000.0), (0.1234561, 0.123457),
    (3.0e-7, 3.00001e-7), (0.0, 0.0)])
def test_round_up_keeps_a_bound_a_bound(x: float, rounded: float) -> None:
    assert round_up(x) == rounded and round_up(x) >= x


def test_robust_constants_are_checked() -> None:
    with pytest.raises(ValueError, match="0 <= alpha < 1"):
        Robust(1.0, 0.0, 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="epsilon > 0"):
        Robust(0.0, 0.0, 0.0, 0.0, 0.0)
    r = Robust(0.5, 1.0, 2.0, 3.0, 0.1)
    assert r.rho(2.0, 1.0) == pytest.approx((0.5 * 2 + 1 + 2 + 3) / 0.5, rel=1e-15)


def test_ultimate_bound_shrinks_with_the_boundary_layer() -> None:
    """b ~ sqrt(epsilon) while rho barely grows on the smaller set; no fixed point when
    rho outgrows it (phi2 huge)."""
    kp, kv = np.full(2, 100.0), np.full(2, 20.0)
    r = Robust(0.3, 2.0, 0.5, 0.2, 0.01)
    wide, narrow = (ultimate_bound(kp, kv, r.replace(epsilon=eps), 3.0, 1.0, mass_max=1.0)
                    for eps in (0.01, 0.0001))
    assert wide is not None and narrow is not None
    assert narrow.z < wide.z / 9 and narrow.rho <= wide.rho
    # r = sqrt(rho epsilon / (2 w0)), b = ratio r: ratio = sqrt(lambda_max / lambda_min) of
    # [[1.5, 0.5], [0.5, 0.5]] for critically damped gains
    assert wide.ratio == pytest.approx(np.sqrt((1 + np.sqrt(0.5)) / (1 - np.sqrt(0.5))))
    assert wide.z == pytest.approx(wide.ratio * np.sqrt(wide.rho * 0.01 / 20.0), rel=1e-9)
    assert ultimate_bound(kp, kv, r.replace(phi2=1e6, epsilon=10.0), 3.0, 1.0,
                          mass_max=1.0) is None
    # |a|_M <= sqrt(mass_max) |a|: a heavier robot's rho, and bound, at the same reference
    heavy = ultimate_bound(kp, kv, r, 3.0, 1.0, mass_max=4.0)
    assert heavy is not None and heavy.rho == pytest.approx(
        r.rho(2 * (3.0 + np.sqrt(100 + 400) * heavy.z), 2 * (1.0 + heavy.z)), rel=1e-9)
