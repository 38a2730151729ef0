"""The SymPy Lagrangian as a formulation: SymPy -> CasADi SX (the reference kernels).

:class:`LagrangianFormulation` translates the matrices of a :class:`~ctcgen.dynamics.Dynamics`
into SX once per set of input symbols and builds every quantity from them
(h = C qd + G - u_f, u = M qdd + h): :func:`ctcgen.kernels.lagrangian_kernels` makes
the kernels from it.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from .dynamics import Dynamics
from .translate import SympyToCasadi


@dataclass(frozen=True, eq=False)
class LagrangianFormulation:
    """The :class:`~ctcgen.formulation.Formulation` of a SymPy :class:`Dynamics`.

    M, C, G and u_f are translated into SX by one translator per pair of input symbols
    (q, qd) (so shared SymPy subexpressions become shared SX nodes) and reused by every
    quantity built on the same symbols.
    """

    dyn: Dynamics
    name: str = "lagrangian"
    _translated: list[tuple[Any, Any, dict[str, ca.SX]]] = field(
        default_factory=list, repr=False, compare=False)

    def _matrices(self, q: ca.SX, qd: ca.SX | None) -> dict[str, ca.SX]:
        for q0, qd0, found in self._translated:
            if q0 is q and qd0 is qd:
                return found
        if self.dyn.C is None:
            raise ValueError("the Lagrangian formulation needs C (derive with coriolis=True)")
        sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
        qd_sx = qd if qd is not None else ca.SX.sym("qd", self.dyn.nq)
        mapping = {s: q[i] for i, s in enumerate(self.dyn.q)}
        mapping.update({s: qd_sx[i] for i, s in enumerate(self.dyn.qd)})
        tr = SympyToCasadi(mapping)
        found = {"M": tr.matrix(self.dyn.M), "C": tr.matrix(self.dyn.C),
                 "G": tr.matrix(self.dyn.G), "u_f": tr.matrix(self.dyn.u_f)}
        self._translated.append((q, qd, found))
        return found

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        return self._matrices(q, None)["M"]

    def coriolis_matrix(self, q: ca.SX, qd: ca.SX) -> ca.SX:
        return self._matrices(q, qd)["C"]

    def gravity_vector(self, q: ca.SX) -> ca.SX:
        return self._matrices(q, None)["G"]

    def friction_force(self, qd: ca.SX) -> ca.SX:
        # u_f depends on qd only: translated with placeholder positions
        return self._matrices(ca.SX.sym("q", self.dyn.nq), qd)["u_f"]

    def nonlinear_effects(self, q: ca.SX, qd: ca.SX) -> ca.SX:
        m = self._matrices(q, qd)
        return ca.mtimes(m["C"], qd) + m["G"] - m["u_f"]

    def inverse_dynamics(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
        return ca.mtimes(self._matrices(q, qd)["M"], qdd) + self.nonlinear_effects(q, qd)
