"""Computed-torque law and gains from a settling time (the note, eq. 2.10 and App. A).

Each joint's error e = q - q_ref obeys e'' + kv e' + kp e = 0 with kp = w0^2,
kv = 2 w0 (critical damping). From rest, e(t) = e0 (1 + w0 t) exp(-w0 t), which
falls to ``threshold`` * e0 at t_s when w0 = P / t_s and (1 + P) = threshold e^P.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def settling_constant(threshold: float = 0.02) -> float:
    """P > 0 solving (1 + P) = threshold * exp(P); 5.8339 for 2 %.

    Exact: P = -1 - W_{-1}(-threshold / e), with the Lambert W function's lower branch.
    """
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"threshold must be in (0, 1), got {threshold}")
    import sympy as sp  # here, so that the kernels can use auxiliary_input without SymPy

    w = sp.LambertW(-sp.Float(threshold, 30) / sp.E, -1)
    return float(sp.N(-1 - w, 30))


@dataclass(frozen=True)
class Gains:
    """Per-joint gains: kp [1/s^2], kv [1/s], shapes (nq,)."""

    kp: np.ndarray
    kv: np.ndarray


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


def auxiliary_input(kp, kv, q, qd, q_ref, qd_ref, qdd_ref):  # type: ignore[no-untyped-def]
    """v = qdd_ref - Kp (q - q_ref) - Kv (qd - qd_ref), elementwise (eq. 2.9).

    Works on NumPy arrays and CasADi column vectors alike.
    """
    return qdd_ref - kp * (q - q_ref) - kv * (qd - qd_ref)
