"""The SymPy Lagrangian as a formulation: SymPy -> CasADi SX (the reference kernels).

:class:`LagrangianFormulation` translates the matrices of a :class:`~ctcgen.model.dynamics.Dynamics`
into SX once per set of input symbols and builds every quantity from them
(h = C qd + G - u_f, u = M qdd + h): :func:`ctcgen.codegen.kernels.lagrangian_kernels` makes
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
    """The :class:`~ctcgen.model.formulation.Formulation` of a SymPy :class:`Dynamics`.

    Each matrix is translated into SX once per set of the input symbols it depends on
    (M, G: q; C: q, qd; u_f: qd), when first asked for, and reused by every quantity
    built on the same symbols.
    """

    dyn: Dynamics
    name: str = "lagrangian"
    _translated: list[tuple[Any, Any, SympyToCasadi, dict[str, ca.SX]]] = field(
        default_factory=list, repr=False, compare=False)

    def _matrix(self, name: str, q: ca.SX | None, qd: ca.SX | None) -> ca.SX:
        """``dyn.<name>`` in SX, its q and qd symbols replaced by ``q`` and ``qd``."""
        found = next(((tr, done) for q0, qd0, tr, done in self._translated
                      if q0 is q and qd0 is qd), None)
        if found is None:
            if self.dyn.C is None:
                raise ValueError("the Lagrangian formulation needs C (derive with "
                                 "coriolis=True)")
            sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
            mapping = {} if q is None else {s: q[i] for i, s in enumerate(self.dyn.q)}
            if qd is not None:
                mapping.update({s: qd[i] for i, s in enumerate(self.dyn.qd)})
            found = (SympyToCasadi(mapping), {})
            self._translated.append((q, qd, *found))
        tr, done = found
        if name not in done:
            done[name] = tr.matrix(getattr(self.dyn, name))
        return done[name]

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        return self._matrix("M", q, None)

    def coriolis_matrix(self, q: ca.SX, qd: ca.SX) -> ca.SX:
        return self._matrix("C", q, qd)

    def gravity_vector(self, q: ca.SX) -> ca.SX:
        return self._matrix("G", q, None)

    def friction_force(self, qd: ca.SX) -> ca.SX:
        return self._matrix("u_f", None, qd)

    def nonlinear_effects(self, q: ca.SX, qd: ca.SX) -> ca.SX:
        return (ca.mtimes(self.coriolis_matrix(q, qd), qd) + self.gravity_vector(q)
                - self.friction_force(qd))

    @property
    def parents(self) -> tuple[int, ...]:
        """Each joint's nearest actuated ancestor, -1 for the base (the merged bodies')."""
        from .recursive import merged_bodies

        return tuple(b.parent for b in merged_bodies(self.dyn.desc))

    def inverse_dynamics(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
        return ca.mtimes(self.mass_matrix(q), qdd) + self.nonlinear_effects(q, qd)
