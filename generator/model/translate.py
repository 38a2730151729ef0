"""SymPy expressions -> CasADi SX, node by node (no simplification).

Identical SymPy subtrees map to one SX node, so the result is already a DAG with
shared subexpressions; CasADi's ``cse`` finishes the job before code generation.
"""
from __future__ import annotations

import sys
from collections.abc import Callable
from typing import ClassVar

import casadi as ca
import sympy as sp

from ..core.errors import DerivationError


class SympyToCasadi:
    """Translate SymPy expressions to CasADi SX, sharing identical subtrees."""

    _UNARY: ClassVar[dict[type, Callable[[ca.SX], ca.SX]]] = {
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


def sympy_function(inputs: list[tuple[sp.Symbol, ...]], outputs: list[sp.Matrix]) -> ca.Function:
    """A CasADi Function evaluating SymPy matrices exactly as written (no
    simplification), for fast numeric evaluation of the reference model."""
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
    syms = [ca.SX.sym(f"x{i}", len(group)) for i, group in enumerate(inputs)]
    mapping = {s: syms[g][i] for g, group in enumerate(inputs) for i, s in enumerate(group)}
    tr = SympyToCasadi(mapping)
    return ca.Function("reference", syms, [tr.matrix(m) for m in outputs])
