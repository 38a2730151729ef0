"""The adaptive law's gain K_D(q) = D M(q) D (D = diag(sqrt(kd))), on a robot whose first
joint's inertia varies strongly: a planar 2R arm whose heavy distal mass folds onto the
shoulder axis (M_11 varies about 390x over the elbow's range), so that the former
diagonal gain k_d = lam max_q M_ii had a sampled rate T k_d / M_11 beyond 2 at 1 kHz."""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

import ctcgen

from helpers import RTOL, numbers_only_cflags

FOLDING = """\
# Planar 2R arm (axes along y): a light upper link and a heavy lower link whose centre
# of mass reaches the shoulder axis when the elbow folds back (q_elbow = pi).
name: folding
links:
  - name: upper
    mass: 0.05
    com: [0, 0, -0.25]
    inertia: {ixx: 1e-4, iyy: 1e-4, izz: 1e-4}
  - name: lower
    mass: 2.0
    com: [0, 0, -0.5]
    inertia: {ixx: 1e-3, iyy: 1e-3, izz: 1e-4}
joints:
  - name: shoulder
    type: revolute
    parent: world
    child: upper
    axis: [0, 1, 0]
  - name: elbow
    type: revolute
    parent: upper
    child: lower
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
    limits: {lower: 0.3, upper: 3.14}
controller:
  settling_time: 0.5
"""


@pytest.fixture(scope="module")
def folding(tmp_path_factory):
    base = tmp_path_factory.mktemp("folding")
    path = base / "folding.yaml"
    path.write_text(FOLDING, encoding="utf-8")
    old = os.environ.get("CTCGEN_CFLAGS")
    os.environ["CTCGEN_CFLAGS"] = numbers_only_cflags("folding")
    try:
        k = ctcgen.load(ctcgen.build(path, base / "out").out_dir)
    finally:
        if old is None:
            del os.environ["CTCGEN_CFLAGS"]
        else:
            os.environ["CTCGEN_CFLAGS"] = old
    return k, path


def _gain_of_the_kernel(k, a, q: np.ndarray) -> np.ndarray:
    """K_D(q) read off NAME_adaptive_torque (N, nq, nq): with pi_hat = 0 the law is
    u = -K_D(q) s, and q_ref = q, qd_ref = qd - e_j gives s = e_j (column j)."""
    n, nq = q.shape
    qd = np.random.default_rng(1).normal(size=(n, nq))
    out = np.empty((n, nq, nq))
    for j in range(nq):
        u, _ = k.adaptive_torque(a, q, qd, q, qd - np.eye(nq)[j], np.zeros((n, nq)),
                                 np.zeros((n, k.sizes["nb"])))
        out[:, :, j] = -u
    return out


def test_gain_follows_the_mass_matrix(folding) -> None:
    """The C kernel's K_D(q) is D M(q) D (rtol 1e-9), so every joint is damped at the
    rate kd_i at every q: M^-1 K_D = lam I for the default kd = lam, over an elbow range
    where M_11 varies more than 100x (the former k_d = lam max M_ii gave rates from
    lam to several hundred lam). Per-joint kd: K_D = D M D, symmetric positive definite."""
    k, _ = folding
    a = k.default_adaptive()
    np.testing.assert_array_equal(a.kd, a.lam)
    q = np.column_stack([np.linspace(-1, 1, 12), np.linspace(0.3, 3.14, 12)])
    M = k.mass_matrix(q)
    m11 = M[:, 0, 0]
    assert m11.max() > 100 * m11.min(), (m11.min(), m11.max())
    K = _gain_of_the_kernel(k, a, q)
    np.testing.assert_allclose(K, a.lam[0] * M, rtol=RTOL, atol=RTOL * np.max(np.abs(K)))
    rates = np.linalg.eigvals(np.linalg.solve(M, K)).real
    np.testing.assert_allclose(rates, a.lam[0], rtol=RTOL)
    b = dataclasses.replace(a, kd=np.array([4.0, 25.0]), struct=None)
    K = _gain_of_the_kernel(k, b, q)
    D = np.diag([2.0, 5.0])
    np.testing.assert_allclose(K, D @ M @ D, rtol=RTOL, atol=RTOL * np.max(np.abs(K)))
    assert np.all(np.linalg.eigvalsh(0.5 * (K + np.swapaxes(K, 1, 2))) > 0)


def test_sampled_loop_tracks_at_1khz(folding) -> None:
    """Exact model, Gamma = 0, 1 kHz zero-order hold (RK4 at 0.25 ms), the elbow swinging
    to within 0.04 rad of the folded pose (M_11 down to 1/390 of its largest): the former
    gain's sampled rate T lam max M_11 / M_11 exceeds 2 there (measured: that loop's
    error grew to 3.2 rad); with K_D = lam M the error decays as in continuous time:
    from 0.05 rad off it stays below 1.01 times that (measured 1.001) and ends below
    1e-3 rad over the last second (measured 3.7e-4, the zero-order hold's floor)."""
    k, _ = folding
    a = k.default_adaptive()
    frozen = dataclasses.replace(a, gamma=np.zeros_like(a.gamma), struct=None)
    dt, horizon = 0.00025, 3.0
    t = np.arange(round(horizon / dt) + 1) * dt
    w = 2 * np.pi / 1.5
    q_ref = np.column_stack([0.5 * np.sin(w * t), 2.3 + 0.8 * np.sin(w * t)])
    qd_ref = np.column_stack([0.5 * w * np.cos(w * t), 0.8 * w * np.cos(w * t)])
    qdd_ref = np.column_stack([-0.5 * w * w * np.sin(w * t), -0.8 * w * w * np.sin(w * t)])
    M = k.mass_matrix(q_ref)
    m11 = M[:, 0, 0]
    old_rate = 1e-3 * a.lam[0] * np.max(k.mass_matrix(np.array([[0.0, 0.3]]))[0, 0, 0]) / m11
    assert old_rate.max() > 2.0, old_rate.max()
    pi0 = k.base_parameters.to_base(k.default_params)
    _, q, *_ = k.simulate_adaptive(frozen, q_ref[0] + 0.05, qd_ref[0], pi0, q_ref, qd_ref,
                                   qdd_ref, dt=dt, control_every=4)
    e = np.abs(q - q_ref)
    assert np.max(e) <= 0.05 * 1.01, np.max(e)
    assert np.max(e[-round(1.0 / dt):]) < 1e-3, np.max(e[-round(1.0 / dt):])
