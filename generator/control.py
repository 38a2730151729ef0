"""Computed-torque law and gains from a settling time (the note, eq. 2.10 and App. A).

Each joint's error e = q - q_ref obeys e'' + kv e' + kp e = 0 with kp = w0^2,
kv = 2 w0 (critical damping). From rest, e(t) = e0 (1 + w0 t) exp(-w0 t), which
falls to ``threshold`` * e0 at t_s when w0 = P / t_s and (1 + P) = threshold e^P.
"""
from __future__ import annotations

import decimal
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

if TYPE_CHECKING:  # casadi is imported by the stages that build SX graphs, not here
    import casadi as ca

#: An array of the control law: NumPy for the numeric loops, CasADi SX for the kernels.
Vector = TypeVar("Vector", np.ndarray, "ca.SX")


def settling_constant(threshold: float = 0.02) -> float:
    """P > 0 solving (1 + P) = threshold * exp(P); 5.8339 for 2 %.

    Exact: P = -1 - W_{-1}(-threshold / e), with the Lambert W function's lower branch.
    Computed without SymPy, by Newton's method on g(P) = ln(1 + P) - P - ln(threshold)
    in 50-digit decimal arithmetic: g is concave and decreasing for P > 0, so the
    iteration converges from any start there, and the relative error at least squares
    each step, so a step below 1e-25 P leaves less than 1e-50. The result is rounded
    once to the nearest double: the same double as SymPy's 30-digit
    ``-1 - LambertW(-threshold/e, -1)`` (``tests/test_control.py``).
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


@dataclass(frozen=True)
class Gains:
    """Per-joint gains: kp [1/s^2] and kv [1/s], each of shape (nq,); the Python side of
    ``NAME_gains_t``.

    Gains made by a kernel are read-only and carry their C struct (``struct``), so
    passing them to ``computed_torque`` costs no conversion.
    """

    kp: np.ndarray
    kv: np.ndarray
    struct: Any = field(default=None, compare=False, repr=False)

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as kp and kv (the C struct belongs to one process; a kernel makes a
        new one from them when it needs it)."""
        return (Gains, (np.array(self.kp), np.array(self.kv)))


def gains(t_s: float | np.ndarray, threshold: float = 0.02) -> Gains:
    """Gains that settle each joint's error to ``threshold`` by ``t_s`` [s], no overshoot."""
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    if np.any(~np.isfinite(t)) or np.any(t <= 0):
        raise ValueError(f"settling times must be finite and > 0, got {t}")
    w0 = settling_constant(threshold) / t
    with np.errstate(over="ignore"):
        kp, kv = w0 * w0, 2.0 * w0
    if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kv))):
        raise ValueError(f"settling times {t} are so small that the gains overflow")
    return Gains(kp=kp, kv=kv)


def auxiliary_input(kp: Vector, kv: Vector, q: Vector, qd: Vector, q_ref: Vector,
                    qd_ref: Vector, qdd_ref: Vector) -> Vector:
    """v = qdd_ref - Kp (q - q_ref) - Kv (qd - qd_ref), elementwise (eq. 2.9).

    Works on NumPy arrays and CasADi column vectors alike.
    """
    return qdd_ref - kp * (q - q_ref) - kv * (qd - qd_ref)
