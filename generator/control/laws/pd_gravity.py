"""PD plus gravity compensation: u = G(q) - u_f(qd) - M0 (Kp e + Kv e'), e = q - q_ref.

The gains: the plain law's kp, kv (from the settling times, ctcgen.control.gains), which
act on acceleration; PD acts on effort, so each joint's is scaled by M0 = diag M(q_ref),
the joint's own inertia at the reference (constant for a set point, so Takegaki and
Arimoto's Lyapunov argument holds: the set point is globally asymptotically stable).
Without feedforward the law does not cancel M qdd_ref + C qd_ref: it tracks a moving
reference with an error, and the coupling of the other joints' inertia is left to the
PD (docs/control.md gives the settling it measures, bench/laws.py).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .law import Law, LawFunction, arguments, effort_roundoff, expression, torque_gains

#: the C arguments of its function, and what the loop passes it
ARGS = ("g", "q", "qd", "q_ref", "qd_ref", "u")


def build(f: Any, x: dict[str, Any]) -> tuple[Any, ...]:
    """The law's CasADi expression from a formulation ``f``."""
    import casadi as ca

    m0 = ca.diag(expression(f.mass_matrix(x["q_ref"])))
    return (expression(f.gravity_vector(x["q"])) - expression(f.friction_force(x["qd"]))
            - torque_gains(x["kp"], x["kv"], m0, x["q"] - x["q_ref"], x["qd"] - x["qd_ref"]),)


def reference(ref: Any, x: dict[str, Any]) -> np.ndarray:
    """The law on a reference model (numpy, states batched (N, nq))."""
    m0 = np.diagonal(ref.mass_matrix(x["q_ref"]), axis1=-2, axis2=-1)
    return (ref.gravity_vector(x["q"]) - ref.friction_force(x["qd"])
            - torque_gains(x["kp"], x["kv"], m0, x["q"] - x["q_ref"], x["qd"] - x["qd_ref"]))


LAW = Law(
    "pd_gravity", "LAW_PD_GRAVITY", 3, "pd_gravity_torque",
    "PD plus gravity compensation, the PD on the effort scale of diag M(q_ref)",
    call=", ".join(ARGS),
    function_entry=LawFunction(
        "PD plus gravity (and friction) compensation:",
        arguments(*ARGS),
        ("u = G(q) - u_f(qd) - M0 (Kp (q - q_ref) + Kv (qd - qd_ref)),",
         "M0 = diag M(q_ref) (each joint's inertia at the reference: the plain law's",
         "gains, on acceleration, scaled to effort). No feedforward of the reference's",
         "acceleration: a set point settles, a moving reference lags (docs/control.md)."),
        build, reference, effort_roundoff))
