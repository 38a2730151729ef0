"""ctcgen.model.reference: the numeric Newton-Euler reference against the textbook
closed form of a planar 2R arm (examples/double_pendulum.yaml: both axes along y, each
link's centre of mass on its line), M, C, G, friction and inverse dynamics at random
states, rtol 1e-12; and the properties that hold for every robot (M symmetric positive
definite, Mdot - 2 C skew-symmetric, forward dynamics inverts inverse dynamics), on arm3
and hand."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.description import load_description
from ctcgen.model.reference import NumericReference

from helpers import ROOT

RTOL = 1e-12
N = 50


def _states(nq: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, (N, nq)), rng.uniform(-2, 2, (N, nq)),
            rng.uniform(-5, 5, (N, nq)))


def _two_r(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, G of the 2R arm written out: m1, m2 = 1, 0.8; COMs 0.25 and 0.2 along the
    links; l1 = 0.5; I about y = m l^2 / 12; g = 9.81; q measured about +y."""
    m1, m2, c1, c2, l1, g = 1.0, 0.8, 0.25, 0.2, 0.5, 9.81
    i1, i2 = 1.0 * 0.5**2 / 12, 0.8 * 0.4**2 / 12
    cos2, sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    m11 = i1 + i2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2)
    m12 = i2 + m2 * (c2**2 + l1 * c2 * cos2)
    m22 = np.full_like(m11, i2 + m2 * c2**2)
    M = np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)
    h = m2 * l1 * c2 * sin2
    zero = np.zeros_like(h)
    C = np.stack([np.stack([-h * qd[:, 1], -h * (qd[:, 0] + qd[:, 1])], -1),
                  np.stack([h * qd[:, 0], zero], -1)], -2)
    s1, s12 = np.sin(q[:, 0]), np.sin(q[:, 0] + q[:, 1])
    G = np.stack([g * (m1 * c1 + m2 * l1) * s1 + g * m2 * c2 * s12, g * m2 * c2 * s12], -1)
    return M, C, G


def test_two_r_arm_matches_the_closed_form() -> None:
    desc = load_description(ROOT / "examples" / "double_pendulum.yaml")
    assert desc.gravity == (0.0, 0.0, -9.81)
    ref = NumericReference(desc)
    q, qd, qdd = _states(2, seed=1)
    M, C, G = _two_r(q, qd)
    np.testing.assert_allclose(ref.mass_matrix(q), M, rtol=RTOL, atol=1e-15)
    np.testing.assert_allclose(ref.coriolis_matrix(q, qd), C, rtol=RTOL, atol=1e-14)
    np.testing.assert_allclose(ref.gravity_vector(q), G, rtol=RTOL, atol=1e-14)
    friction = -(0.05 * qd + 0.02 * np.sign(qd))  # viscous 0.05, Coulomb 0.02 each
    np.testing.assert_allclose(ref.friction_force(qd), friction, rtol=RTOL)
    u = np.einsum("nij,nj->ni", M, qdd) + np.einsum("nij,nj->ni", C, qd) + G - friction
    np.testing.assert_allclose(ref.inverse_dynamics(q, qd, qdd), u, rtol=RTOL, atol=1e-13)
    np.testing.assert_allclose(ref.nonlinear_effects(q, qd),
                               np.einsum("nij,nj->ni", C, qd) + G - friction,
                               rtol=RTOL, atol=1e-13)


@pytest.mark.parametrize("name", ["arm3", "hand"])
def test_properties_of_every_robot(name: str) -> None:
    ref = NumericReference(load_description(ROOT / "examples" / f"{name}.yaml"))
    q, qd, qdd = _states(ref.nq, seed=2)
    M = ref.mass_matrix(q)
    np.testing.assert_array_equal(M, M.transpose(0, 2, 1))
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # Mdot along qd by central differences (h = 1e-6): Mdot - 2 C is skew-symmetric
    h = 1e-6
    mdot = (ref.mass_matrix(q + h * qd) - ref.mass_matrix(q - h * qd)) / (2 * h)
    S = mdot - 2 * ref.coriolis_matrix(q, qd)
    np.testing.assert_allclose(S + S.transpose(0, 2, 1), 0, atol=1e-7 * np.abs(mdot).max())
    u = ref.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(ref.forward_dynamics(q, qd, u), qdd, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["arm3", "hand"])
def test_regressors_times_pi_are_the_newton_euler_efforts(name: str) -> None:
    """The reference's regressors, built per body from rnea's forward pass, against rnea
    itself (rtol 1e-12): Y pi is the inverse dynamics and Y_sl pi is
    M qdd_r + C(q, qd) qd_r + G - u_f(qd), and Y_sl at (qd_r, qdd_r) = (qd, qdd) is Y; on a
    chain with a prismatic joint (arm3) and a tree with a fixed joint (hand). pi is the
    recursive formulation's (m, m c, I about the origin per body; viscous, Coulomb,
    armature per joint)."""
    from ctcgen.model.recursive import RecursiveFormulation

    desc = load_description(ROOT / "examples" / f"{name}.yaml")
    ref, pi = NumericReference(desc), RecursiveFormulation.of(desc).parameters()
    q, qd, qdd = _states(ref.nq, seed=3)
    qd_r, qdd_r = _states(ref.nq, seed=4)[1:]
    Y = ref.regressor(q, qd, qdd)
    np.testing.assert_allclose(Y @ pi, ref.inverse_dynamics(q, qd, qdd), rtol=RTOL, atol=1e-12)
    want = (np.einsum("nij,nj->ni", ref.mass_matrix(q), qdd_r)
            + np.einsum("nij,nj->ni", ref.coriolis_matrix(q, qd), qd_r)
            + ref.gravity_vector(q) - ref.friction_force(qd))
    np.testing.assert_allclose(ref.regressor_sl(q, qd, qd_r, qdd_r) @ pi, want,
                               rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(ref.regressor_sl(q, qd, qd, qdd), Y, rtol=0, atol=1e-13)
