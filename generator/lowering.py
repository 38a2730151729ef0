"""SymPy -> CasADi SX, and the set of named kernels that code generation emits.

A :class:`KernelSet` is formulation-agnostic: the emitter only needs CasADi
Functions with the standard signatures below, so kernels built from the SymPy
Lagrangian (:func:`lower`) and from recursive formulations share one path to C.

=====================  ===========================================  ==========
kernel                 inputs                                       outputs
=====================  ===========================================  ==========
mass_matrix            q                                            M
coriolis_matrix        q, qd                                        C
gravity_vector         q                                            G
friction_force         qd                                           u_f
nonlinear_effects      q, qd                                        h
inverse_dynamics       q, qd, qdd                                   u
mass_and_bias          q, qd                                        M, h
computed_torque        kp, kv, q, qd, q_ref, qd_ref, qdd_ref        u
=====================  ===========================================  ==========

Matrices are returned transposed and dense, so that CasADi's column-major
storage is row-major in C.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import sympy as sp

from .control import auxiliary_input
from .dynamics import Dynamics
from .errors import DerivationError

SIGNATURES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "mass_matrix": (("q",), ("M",)),
    "coriolis_matrix": (("q", "qd"), ("C",)),
    "gravity_vector": (("q",), ("G",)),
    "friction_force": (("qd",), ("u_f",)),
    "nonlinear_effects": (("q", "qd"), ("h",)),
    "inverse_dynamics": (("q", "qd", "qdd"), ("u",)),
    "mass_and_bias": (("q", "qd"), ("M", "h")),
    "computed_torque": (("kp", "kv", "q", "qd", "q_ref", "qd_ref", "qdd_ref"), ("u",)),
}
MATRIX_OUTPUTS = {"M", "C"}


@dataclass(frozen=True)
class KernelSet:
    """Named CasADi Functions with the signatures in :data:`SIGNATURES`."""

    nq: int
    functions: dict[str, ca.Function]
    formulation: str

    def op_count(self, name: str) -> int:
        return count_operations(self.functions[name])


def count_operations(f: ca.Function) -> int:
    """Arithmetic and elementary-function instructions of an SX Function."""
    skip = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)


class SympyToCasadi:
    """Translate SymPy expressions to CasADi SX, sharing identical subtrees."""

    _UNARY: dict[type, Callable[[ca.SX], ca.SX]] = {
        sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log,
        sp.sign: ca.sign, sp.Abs: ca.fabs, sp.asin: ca.asin, sp.acos: ca.acos,
        sp.atan: ca.atan, sp.sqrt: ca.sqrt,
    }

    def __init__(self, mapping: dict[sp.Symbol, ca.SX]):
        self.memo: dict[sp.Expr, ca.SX] = dict(mapping)

    def __call__(self, expr: sp.Expr) -> ca.SX:
        hit = self.memo.get(expr)
        if hit is not None:
            return hit
        out = self._convert(expr)
        self.memo[expr] = out
        return out

    def _convert(self, e: sp.Expr) -> ca.SX:
        if e.is_Number:
            return ca.SX(float(e))
        if e.is_Symbol:
            raise DerivationError(f"unexpected free symbol {e} in the model")
        if e.is_Add:
            args = [self(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if e.is_Mul:
            args = [self(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out * a
            return out
        if e.is_Pow:
            base, exp = e.args
            b = self(base)
            if exp == 2:
                return b * b
            if exp == -1:
                return 1 / b
            if exp == sp.Rational(1, 2):
                return ca.sqrt(b)
            if exp.is_Integer and exp > 0:
                return ca.constpow(b, int(exp))
            return ca.power(b, self(exp))
        fn = self._UNARY.get(type(e))
        if fn is not None and len(e.args) == 1:
            return fn(self(e.args[0]))
        raise DerivationError(f"cannot lower {type(e).__name__} to CasADi: {e}")

    def matrix(self, m: sp.Matrix) -> ca.SX:
        out = ca.SX(m.rows, m.cols)
        for i in range(m.rows):
            for k in range(m.cols):
                out[i, k] = self(m[i, k])
        return out


def make_kernels(nq: int, build: Callable[[dict[str, ca.SX]], dict[str, ca.SX]],
                 prefix: str, formulation: str) -> KernelSet:
    """Wrap expressions in named Functions with the standard signatures.

    ``build(inputs)`` maps input symbols to the outputs M, C, G, u_f, h, u (for
    qdd) and u_ct (for the control law's v).
    """
    sym = {n: ca.SX.sym(n, nq) for n in ("kp", "kv", "q", "qd", "qdd", "q_ref", "qd_ref",
                                         "qdd_ref")}
    out = build(sym)
    outputs = {"M": out["M"], "C": out["C"], "G": out["G"], "u_f": out["u_f"], "h": out["h"]}
    functions: dict[str, ca.Function] = {}
    for name, (ins, outs) in SIGNATURES.items():
        if name == "inverse_dynamics":
            exprs = [out["u"]]
        elif name == "computed_torque":
            exprs = [out["u_ct"]]
        else:
            exprs = [outputs[o] for o in outs]
        exprs = [ca.densify(x.T) if o in MATRIX_OUTPUTS else ca.densify(x)
                 for o, x in zip(outs, exprs)]
        exprs = ca.cse(exprs)
        functions[name] = ca.Function(f"{prefix}_cg_{name}", [sym[i] for i in ins], exprs,
                                      list(ins), list(outs))
    return KernelSet(nq, functions, formulation)


def lower(dyn: Dynamics, prefix: str | None = None) -> KernelSet:
    """Kernels from the SymPy Lagrangian (the reference formulation)."""
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
    prefix = prefix or dyn.desc.name
    n = dyn.nq

    def build(sym: dict[str, ca.SX]) -> dict[str, ca.SX]:
        mapping = {s: sym["q"][i] for i, s in enumerate(dyn.q)}
        mapping.update({s: sym["qd"][i] for i, s in enumerate(dyn.qd)})
        tr = SympyToCasadi(mapping)
        M, C, G, u_f = tr.matrix(dyn.M), tr.matrix(dyn.C), tr.matrix(dyn.G), tr.matrix(dyn.u_f)
        h = ca.mtimes(C, sym["qd"]) + G - u_f
        v = auxiliary_input(sym["kp"], sym["kv"], sym["q"], sym["qd"],
                            sym["q_ref"], sym["qd_ref"], sym["qdd_ref"])
        return {"M": M, "C": C, "G": G, "u_f": u_f, "h": h,
                "u": ca.mtimes(M, sym["qdd"]) + h, "u_ct": ca.mtimes(M, v) + h}

    return make_kernels(n, build, prefix, "lagrangian")
