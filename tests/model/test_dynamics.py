"""The SymPy model against closed forms and against its own physics.

Closed forms are written out here from the textbook, not from ctcgen.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ctcgen.commands.verify import Reference, sample_states

from helpers import EXAMPLES, RTOL


def test_pendulum_closed_form(models) -> None:
    dyn = models("pendulum")
    (q,), (qd,) = dyn.q, dyn.qd
    m, lc, inertia, g, b = 1.0, 0.5, 1.0 / 12, 9.81, 0.1  # examples/pendulum.yaml
    ref = Reference(dyn)
    for qv, qdv in [(0.0, 0.0), (0.7, -1.3), (np.pi, 2.0), (-2.5, 0.4)]:
        Q, QD = np.array([[qv]]), np.array([[qdv]])
        assert ref.mass_matrix(Q)[0, 0, 0] == pytest.approx(inertia + m * lc**2, rel=RTOL)
        assert ref.gravity_vector(Q)[0, 0] == pytest.approx(m * g * lc * np.sin(qv), rel=RTOL,
                                                            abs=1e-15)
        assert ref.coriolis_matrix(Q, QD)[0, 0, 0] == 0.0
        assert ref.friction_force(QD)[0, 0] == pytest.approx(-b * qdv, rel=RTOL)
    assert sp.simplify(dyn.M[0, 0] - sp.Rational(1, 3)) == 0 or \
        abs(float(sp.simplify(dyn.M[0, 0])) - 1 / 3) < 1e-15
    assert dyn.u_f[0].has(qd) and not dyn.G[0].has(qd)
    assert q in dyn.G[0].free_symbols


def test_double_pendulum_closed_form(models) -> None:
    """Planar 2R arm with link COMs on the links, angles from the downward vertical."""
    dyn = models("double_pendulum")
    m1, m2, l1, c1, c2 = 1.0, 0.8, 0.5, 0.25, 0.2
    I1, I2 = m1 * 0.5**2 / 12, m2 * 0.4**2 / 12
    g = 9.81
    ref = Reference(dyn)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q1, q2 = rng.uniform(-np.pi, np.pi, 2)
        d1, d2 = rng.uniform(-3, 3, 2)
        c = np.cos(q2)
        M11 = I1 + I2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * c)
        M12 = I2 + m2 * (c2**2 + l1 * c2 * c)
        M22 = I2 + m2 * c2**2
        hh = m2 * l1 * c2 * np.sin(q2)
        C = np.array([[-hh * d2, -hh * (d1 + d2)], [hh * d1, 0.0]])
        G = np.array([(m1 * c1 + m2 * l1) * g * np.sin(q1) + m2 * c2 * g * np.sin(q1 + q2),
                      m2 * c2 * g * np.sin(q1 + q2)])
        Q, QD = np.array([[q1, q2]]), np.array([[d1, d2]])
        np.testing.assert_allclose(ref.mass_matrix(Q)[0], [[M11, M12], [M12, M22]], rtol=RTOL)
        np.testing.assert_allclose(ref.coriolis_matrix(Q, QD)[0], C, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(ref.gravity_vector(Q)[0], G, rtol=RTOL, atol=1e-12)


@pytest.mark.parametrize("name", EXAMPLES)
def test_mass_matrix_symmetric_positive_definite(models, name: str) -> None:
    dyn = models(name)
    assert dyn.M == dyn.M.T  # exactly, symbolically
    ref = Reference(dyn)
    M = ref.mass_matrix(sample_states(dyn, 200)["q"])
    assert np.array_equal(M, np.swapaxes(M, 1, 2))
    np.linalg.cholesky(M)  # raises if any is not positive definite


@pytest.mark.parametrize("name", EXAMPLES)
def test_mdot_minus_2c_is_skew_symmetric(models, name: str) -> None:
    dyn = models(name)
    qd = sp.Matrix(dyn.qd)
    Mdot = sum((dyn.M.diff(qk) * qd[k] for k, qk in enumerate(dyn.q)), sp.zeros(dyn.nq))
    N = Mdot - 2 * dyn.C
    f = sp.lambdify([dyn.q, dyn.qd], N, "numpy", cse=True)
    s = sample_states(dyn, 50)
    for qv, qdv in zip(s["q"], s["qd"]):
        Nv = np.array(f(qv, qdv), dtype=float)
        scale = np.max(np.abs(Nv)) + 1e-300
        assert np.max(np.abs(Nv + Nv.T)) <= 1e-12 * max(scale, 1.0)


@pytest.mark.parametrize("name", EXAMPLES)
def test_gravity_is_gradient_of_potential(models, name: str) -> None:
    dyn = models(name)
    for k, qk in enumerate(dyn.q):
        assert sp.expand(dyn.G[k] - sp.diff(dyn.V, qk)) == 0
    ref = Reference(dyn)
    q = sample_states(dyn, 20)["q"]
    h = 1e-6
    for i in range(dyn.nq):
        e = np.zeros(dyn.nq)
        e[i] = h
        fd = (ref.potential_energy(q + e) - ref.potential_energy(q - e)) / (2 * h)
        np.testing.assert_allclose(ref.gravity_vector(q)[:, i], fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("name", EXAMPLES)
def test_friction_sign_convention(models, name: str) -> None:
    """u_f opposes motion: qd . u_f <= 0, and is zero at rest."""
    dyn = models(name)
    ref = Reference(dyn)
    qd = sample_states(dyn, 100)["qd"]
    assert np.all(np.einsum("ni,ni->n", qd, ref.friction_force(qd)) <= 0)
    assert np.all(ref.friction_force(np.zeros((1, dyn.nq))) == 0)


def test_singular_mass_matrix_names_the_joint(tmp_path) -> None:
    """A joint whose moved inertia lies on its axis: M is singular, the error names it."""
    from ctcgen.core.errors import DescriptionError
    from ctcgen.description import load_description
    from ctcgen.model.dynamics import derive

    path = tmp_path / "rod.yaml"
    path.write_text(
        "name: rod\n"
        "links:\n"
        "  - {name: a, mass: 1.0, inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1}}\n"
        "  - {name: b, mass: 1.0, com: [0, 0, 0.3]}\n"  # a point mass on the spin axis
        "joints:\n"
        "  - {name: j1, type: revolute, parent: world, child: a, axis: [1, 0, 0]}\n"
        "  - {name: spin, type: revolute, parent: a, child: b, axis: [0, 0, 1]}\n")
    with pytest.raises(DescriptionError) as err:
        derive(load_description(path))
    text = str(err.value)
    assert "'spin'" in text and "not positive definite" in text and "rod.yaml:7:" in text
