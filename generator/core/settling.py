"""The note's settling constant P: (1 + P) = threshold e^P (App. A), used by the
description's gain check and by every law's gains (:mod:`ctcgen.control.gains`)."""
from __future__ import annotations

import decimal


def settling_constant(threshold: float = 0.02) -> float:
    """P > 0 solving (1 + P) = threshold * exp(P); 5.8339 for 2 %.

    Exact: P = -1 - W_{-1}(-threshold / e), with the Lambert W function's lower branch.
    Computed without SymPy, by Newton's method on g(P) = ln(1 + P) - P - ln(threshold)
    in 50-digit decimal arithmetic: g is concave and decreasing for P > 0, so the
    iteration converges from any start there, and the relative error at least squares
    each step, so a step below 1e-25 P leaves less than 1e-50. The result is rounded
    once to the nearest double: the same double as SymPy's 30-digit
    ``-1 - LambertW(-threshold/e, -1)`` (``tests/core/test_settling.py``).
    """
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"threshold must be in (0, 1), got {threshold}")
    with decimal.localcontext() as ctx:
        ctx.prec = 50
        ln_t = decimal.Decimal(float(threshold)).ln()  # of the double's exact value
        P = 1 - ln_t
        tol = decimal.Decimal("1e-25")
        for _ in range(200):
            step = ((1 + P).ln() - P - ln_t) / (1 / (1 + P) - 1)
            P -= step
            if abs(step) <= tol * P:
                break
        return float(P)
