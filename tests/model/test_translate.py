"""ctcgen.model.translate: SymPy -> CasADi, node by node. Every supported node type,
evaluated by CasADi, against SymPy's own evaluation (mpmath, 30 digits) at random
points, to rtol 1e-14; identical subtrees become one SX node; unsupported nodes and free
symbols are refused by name."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from ctcgen.core.errors import DerivationError
from ctcgen.model.translate import SympyToCasadi, sympy_function

x, y = sp.symbols("x y")
EXPRESSIONS = [
    x + 2 * y - sp.Rational(1, 3),
    x * y * sp.Float(0.25),
    x**2 + y**-1 + sp.sqrt(x) + x**3 + x**y,
    sp.sin(x) * sp.cos(y) + sp.tan(x / 3),
    sp.exp(-x) + sp.log(y) + sp.Abs(x - y) + sp.sign(x - y),
    sp.asin(x / 2) + sp.acos(y / 3) + sp.atan(x * y),
]


@pytest.mark.parametrize("expr", EXPRESSIONS, ids=range(len(EXPRESSIONS)))
def test_values_match_sympy(expr: sp.Expr) -> None:
    f = sympy_function([(x, y)], [sp.Matrix([expr])])
    for px, py in np.random.default_rng(0).uniform(0.1, 1.5, (20, 2)):
        got = float(f(ca.DM([px, py])))
        ref = float(expr.evalf(30, subs={x: sp.Float(px, 30), y: sp.Float(py, 30)}))
        assert got == pytest.approx(ref, rel=1e-14, abs=1e-15), (expr, px, py)


def test_matrices_keep_their_layout() -> None:
    m = sp.Matrix([[x, 2 * y, 3], [x * y, 0, -x]])
    f = sympy_function([(x,), (y,)], [m, m.T])
    a, b = f(0.5, -2.0)
    ref = np.array(m.subs({x: 0.5, y: -2.0}), dtype=float)
    np.testing.assert_array_equal(np.array(a), ref)
    np.testing.assert_array_equal(np.array(b), ref.T)


def test_identical_subtrees_are_one_node() -> None:
    """sin(x*y) appears twice: translated once (the memo), so the SX graph holds one sin."""
    s = ca.SX.sym("s", 2)
    tr = SympyToCasadi({x: s[0], y: s[1]})
    out = tr.matrix(sp.Matrix([sp.sin(x * y) + 1, sp.sin(x * y) * 2]))
    f = ca.Function("f", [s], [out])
    ops = [f.instruction_id(k) for k in range(f.n_instructions())]
    assert ops.count(ca.OP_SIN) == 1


def test_refusals_name_what_cannot_be_lowered() -> None:
    tr = SympyToCasadi({x: ca.SX.sym("x")})
    with pytest.raises(DerivationError, match=r"^unexpected free symbol y in the model$"):
        tr(x + y)
    with pytest.raises(DerivationError, match=r"^cannot lower sinh to CasADi: sinh\(x\)$"):
        tr(sp.sinh(x))
