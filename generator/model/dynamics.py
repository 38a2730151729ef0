"""Symbolic Euler-Lagrange dynamics (SymPy): the reference model.

``derive(desc)`` returns M(q), C(q, qd), G(q) and u_f(qd) such that

    M(q) qdd + C(q, qd) qd + G(q) - u_f(qd) = u

(the note's eq. 2.1). C is built from the Christoffel symbols of M, so that
Mdot - 2 C is skew-symmetric; G = dV/dq; u_f = -(viscous qd + coulomb sign(qd));
armature is added to M's diagonal. Expressions are not simplified (that does
not scale); common-subexpression elimination happens when they are lowered.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..core.errors import DescriptionError, Problem
from ..description.robot import RobotDescription
from .kinematics import Frames, frames, number, to_sympy


@dataclass(frozen=True)
class Dynamics:
    """The symbolic model of one robot. Matrices are (nq, nq), vectors (nq, 1)."""

    desc: RobotDescription
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdd: tuple[sp.Symbol, ...]
    M: sp.Matrix
    C: sp.Matrix | None  # None when derived with coriolis=False (large robots)
    G: sp.Matrix
    u_f: sp.Matrix
    V: sp.Expr  # potential energy [J]
    frames: Frames

    @property
    def nq(self) -> int:
        return len(self.q)

    @property
    def h(self) -> sp.Matrix:
        """Nonlinear effects C qd + G - u_f."""
        if self.C is None:
            raise ValueError("derived without the Coriolis matrix (coriolis=False)")
        return self.C * sp.Matrix(self.qd) + self.G - self.u_f

    def inverse_dynamics(self, qdd: sp.Matrix | None = None) -> sp.Matrix:
        """u = M qdd + C qd + G - u_f."""
        qdd = sp.Matrix(self.qdd) if qdd is None else qdd
        return self.M * qdd + self.h

    def kinetic_energy(self) -> sp.Expr:
        qd = sp.Matrix(self.qd)
        return (qd.T * self.M * qd)[0, 0] / 2


def symbols(nq: int) -> tuple[tuple[sp.Symbol, ...], ...]:
    """Plain real symbols q0.., qd0.., qdd0.. (not dynamicsymbols)."""
    def make(p: str) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"{p}{i}", real=True) for i in range(nq))

    return make("q"), make("qd"), make("qdd")


def derive(desc: RobotDescription, check: bool = True, coriolis: bool = True) -> Dynamics:
    """Derive the Euler-Lagrange model of ``desc``.

    Parameters
    ----------
    desc : RobotDescription
    check : bool
        Evaluate M at a few configurations and raise if it is not positive definite.
    coriolis : bool
        Also derive C symbolically from the Christoffel symbols (n^3 derivatives of M:
        the costly part for large robots; without it C is None).

    Raises
    ------
    DescriptionError
        When M is not positive definite; names the joints that carry no inertia.
    """
    n = desc.nq
    q, qd, qdd = symbols(n)
    fr = frames(desc, q)
    g = to_sympy(np.array(desc.gravity))
    M = sp.zeros(n, n)
    V = sp.Integer(0)
    for link in desc.links:
        if link.mass == 0.0:
            continue
        R, p = fr.rotation[link.name], fr.position[link.name]
        c = p + R * to_sympy(np.array(link.com))  # COM in world
        Jv = c.jacobian(sp.Matrix(q))
        Jw = sp.zeros(3, n)
        for joint in fr.ancestors[link.name]:
            if joint.type == "revolute":
                Jw[:, joint.index] = fr.axis_world[joint.name]
        Jw_body = R.T * Jw
        m = number(link.mass)
        I_c = to_sympy(link.inertia_matrix())
        M += m * (Jv.T * Jv) + Jw_body.T * I_c * Jw_body
        V += -m * (g.T * c)[0, 0]
    for joint in desc.actuated:
        if joint.armature:
            M[joint.index, joint.index] += number(joint.armature)
    M = sp.Matrix(n, n, lambda i, k: M[min(i, k), max(i, k)])  # exactly symmetric

    C = None
    if coriolis:
        dM = [M.diff(qk) for qk in q]  # dM[k] = dM/dq_k
        C = sp.zeros(n, n)
        for i in range(n):
            for j in range(n):
                C[i, j] = sum(
                    (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * qd[k] for k in range(n)
                ) / 2
    G = sp.Matrix([sp.diff(V, qk) for qk in q])
    u_f = sp.Matrix([
        -(number(j.viscous) * qd[j.index] + number(j.coulomb) * sp.sign(qd[j.index]))
        for j in desc.actuated
    ])
    dyn = Dynamics(desc, q, qd, qdd, M, C, G, u_f, V, fr)
    if check:
        check_positive_definite(dyn)
    return dyn


def check_positive_definite(dyn: Dynamics, samples: int = 4, seed: int = 0) -> None:
    """Raise :class:`DescriptionError` if M(q) fails Cholesky at sampled configurations."""
    from .translate import sympy_function

    f = sympy_function([dyn.q], [dyn.M])
    check_mass_matrix(dyn.desc, lambda qv: np.array(f(qv)), samples, seed)


#: M counts as positive definite when its smallest eigenvalue exceeds this fraction of
#: its largest: eigvalsh's own error is a few eps times the largest eigenvalue, so a
#: smaller one is indistinguishable from zero. Relative, so a 1 mg pendulum or a 1e-9 kg
#: link beside a 100 kg one passes (their M is well conditioned in double).
PD_RTOL = 1000 * float(np.finfo(float).eps)


def check_mass_matrix(desc: RobotDescription, mass_matrix: Callable[[np.ndarray], np.ndarray],
                      samples: int = 4, seed: int = 0) -> None:
    """Raise :class:`DescriptionError` if ``mass_matrix(q)`` is not positive definite at
    q = 0 and a few random configurations; the message names the weak joints.

    The test is scale-free (:data:`PD_RTOL` times M's largest eigenvalue), and is the
    one both ``ctcgen check`` and ``ctcgen build`` run.
    """
    rng = np.random.default_rng(seed)
    for k in range(samples):
        qv = np.zeros(desc.nq) if k == 0 else rng.uniform(-np.pi, np.pi, desc.nq)
        Mv = np.asarray(mass_matrix(qv), dtype=float)
        if not np.all(np.isfinite(Mv)):
            raise DescriptionError([Problem(
                desc.source, 1, 1, "(model)",
                f"mass matrix is not finite at q = {np.round(qv, 3).tolist()}",
                "check masses, inertias and lengths for overflowing values")])
        eig = np.linalg.eigvalsh(Mv)
        floor = PD_RTOL * max(float(eig[-1]), 0.0)
        if eig[0] > floor and eig[-1] > 0.0:
            continue
        weak = [j for j in desc.actuated if Mv[j.index, j.index] <= floor]
        names = ", ".join(repr(j.name) for j in weak) or "(a combination of joints)"
        line = weak[0].line if weak else 1
        raise DescriptionError([Problem(
            desc.source, line, 3, "joints",
            f"mass matrix is not positive definite at q = {np.round(qv, 3).tolist()} "
            f"(smallest eigenvalue {eig[0]:.3g}, largest {eig[-1]:.3g}): "
            f"joint(s) {names} move no inertia about their axis",
            "give the links they move mass and inertia, add armature, or make them fixed")])
