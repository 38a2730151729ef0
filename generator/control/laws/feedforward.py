"""Feedforward plus PD: u = ID(q_ref, qd_ref, qdd_ref) - M0 (Kp e + Kv e'), e = q - q_ref.

ID is the inverse dynamics of the reference, M(q_ref) qdd_ref + C(q_ref, qd_ref) qd_ref +
G(q_ref) - u_f(qd_ref) (the model is M qdd + C qd + G - u_f = u, u_f opposing motion), so
firmware can precompute it along a planned trajectory. The gains are pd_gravity's: the
plain law's kp, kv scaled per joint by M0 = diag M(q_ref). Unlike computed torque, the
model is evaluated at the reference, not the measured state: the error dynamics are
linear only near the reference (docs/control.md, bench/laws.py).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .law import Law, LawFunction, arguments, effort_roundoff, expression, torque_gains

#: the C arguments of its function, and what the loop passes it
ARGS = ("g", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "u")


def build(f: Any, x: dict[str, Any]) -> tuple[Any, ...]:
    """The law's CasADi expression from a formulation ``f``."""
    import casadi as ca

    m0 = ca.diag(expression(f.mass_matrix(x["q_ref"])))
    ff = expression(f.inverse_dynamics(x["q_ref"], x["qd_ref"], x["qdd_ref"]))
    return (ff - torque_gains(x["kp"], x["kv"], m0, x["q"] - x["q_ref"],
                              x["qd"] - x["qd_ref"]),)


def reference(ref: Any, x: dict[str, Any]) -> np.ndarray:
    """The law on a reference model (numpy, states batched (N, nq))."""
    m0 = np.diagonal(ref.mass_matrix(x["q_ref"]), axis1=-2, axis2=-1)
    return (ref.inverse_dynamics(x["q_ref"], x["qd_ref"], x["qdd_ref"])
            - torque_gains(x["kp"], x["kv"], m0, x["q"] - x["q_ref"], x["qd"] - x["qd_ref"]))


LAW = Law(
    "feedforward", "LAW_FEEDFORWARD", 4, "feedforward_torque",
    "feedforward of the reference's inverse dynamics plus PD on diag M(q_ref)",
    call=", ".join(ARGS),
    function_entry=LawFunction(
        "Feedforward plus PD: the reference's inverse dynamics, and a PD on the error:",
        arguments(*ARGS),
        ("u = ID(q_ref, qd_ref, qdd_ref) - M0 (Kp (q - q_ref) + Kv (qd - qd_ref)),",
         "ID = {name}_inverse_dynamics (at the reference: precomputable along a plan),",
         "M0 = diag M(q_ref) (the plain law's gains, on acceleration, scaled to effort)."),
        build, reference, effort_roundoff))
