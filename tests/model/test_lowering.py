"""ctcgen.model.lowering: the SymPy Lagrangian as a formulation in CasADi SX. On the note's
pendulum (a uniform 1 m, 1 kg rod, viscous 0.1) every quantity against the textbook
closed form u = (m l^2 / 3) qdd + b qd + m g (l/2) sin q, to 1e-14; each matrix is
translated once per set of input symbols."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from ctcgen.description import load_description
from ctcgen.model.dynamics import derive
from ctcgen.model.lowering import LagrangianFormulation

from helpers import ROOT

M_ROD, LENGTH, G, B = 1.0, 1.0, 9.81, 0.1


@pytest.fixture(scope="module")
def pendulum() -> LagrangianFormulation:
    return LagrangianFormulation(derive(load_description(ROOT / "examples" / "pendulum.yaml")))


def test_the_pendulum_is_the_textbook_one(pendulum: LagrangianFormulation) -> None:
    q, qd, qdd = ca.SX.sym("q", 1), ca.SX.sym("qd", 1), ca.SX.sym("qdd", 1)
    f = ca.Function("f", [q, qd, qdd], [pendulum.mass_matrix(q), pendulum.gravity_vector(q),
                                        pendulum.coriolis_matrix(q, qd),
                                        pendulum.friction_force(qd),
                                        pendulum.nonlinear_effects(q, qd),
                                        pendulum.inverse_dynamics(q, qd, qdd)])
    for x, v, a in np.random.default_rng(0).uniform(-3, 3, (10, 3)):
        M, Gq, C, uf, h, u = (float(o) for o in f(x, v, a))
        assert M == pytest.approx(M_ROD * LENGTH**2 / 3, rel=1e-14)
        assert Gq == pytest.approx(M_ROD * G * LENGTH / 2 * math.sin(x), rel=1e-14, abs=1e-15)
        assert C == 0.0 and uf == pytest.approx(-B * v, rel=1e-14)
        assert h == pytest.approx(B * v + Gq, rel=1e-14, abs=1e-15)
        assert u == pytest.approx(M * a + h, rel=1e-14, abs=1e-14)


def test_each_matrix_is_translated_once_per_symbols(pendulum: LagrangianFormulation) -> None:
    q, qd = ca.SX.sym("q", 1), ca.SX.sym("qd", 1)
    first = pendulum.gravity_vector(q)
    assert pendulum.gravity_vector(q) is first  # reused, not translated again
    other = pendulum.gravity_vector(ca.SX.sym("q2", 1))  # new symbols: a new translation
    assert "q2" in str(other) and "q2" not in str(first)
    assert pendulum.coriolis_matrix(q, qd) is pendulum.coriolis_matrix(q, qd)


def test_without_c_it_says_how_to_derive() -> None:
    import dataclasses

    dyn = derive(load_description(ROOT / "examples" / "pendulum.yaml"))
    with pytest.raises(ValueError, match=r"needs C \(derive with coriolis=True\)"):
        LagrangianFormulation(dataclasses.replace(dyn, C=None)).mass_matrix(ca.SX.sym("q", 1))
