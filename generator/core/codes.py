"""The return codes of the generated C functions and the integrators of
``NAME_simulate``: defined once, here, for C (the header's macros, through the manifest)
and Python (:class:`~ctcgen.bindings.kernel.KernelError`, the scenario's ``integrator:``,
the rate report). NumPy-free and stage-free: every stage may import it. The control laws
are registered in :mod:`ctcgen.control.laws`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ReturnCode:
    """``NAME_<name>`` = ``value`` in C; ``doc`` is its header comment (None: none),
    ``message`` what :class:`~ctcgen.bindings.kernel.KernelError` says."""

    name: str
    value: int
    doc: str | None
    message: str


RETURN_CODES: tuple[ReturnCode, ...] = (
    ReturnCode("OK", 0, None, "success"),
    ReturnCode("ERR_SINGULAR", 1,
               "forward dynamics and its derivatives: M(q) is not positive definite (or not "
               "finite); outputs are NaN.", "mass matrix is not positive definite (or not finite)"),
    ReturnCode("ERR_ARGUMENT", 2,
               "A pointer argument is NULL, or a settling time is not finite and > 0.",
               "invalid argument (NULL pointer, or a settling time that is not finite and "
               "> 0, or so small that the gains overflow)"),
    ReturnCode("ERR_INTERNAL", 3,
               "The generated expression evaluation failed (should not happen).",
               "internal evaluation error"),
    ReturnCode("ERR_DIVERGED", 4,
               "simulate: the state left |q|, |qd| <= {NAME}_SIM_BOUND (or became "
               "non-finite).", "the state diverged (|q| or |qd| above 1e12, or not finite)"),
)
ERROR_MESSAGES: dict[int, str] = {c.value: c.message for c in RETURN_CODES if c.value}


@dataclass(frozen=True)
class Integrator:
    """An integrator of ``NAME_simulate``: ``NAME_<macro>`` = ``value`` in C, ``name``
    in Python, the scenario and the CLI. ``stable_x``: the largest (b/m) dt of a damped
    joint it integrates stably (see :mod:`ctcgen.control.rates`)."""

    name: str
    macro: str
    value: int
    stable_x: float


INTEGRATORS: tuple[Integrator, ...] = (
    Integrator("rk4", "RK4", 0, 2.785293563405282),  # the positive real root of RK4's R(-x) = 1
    Integrator("semi_implicit_euler", "SEMI_IMPLICIT_EULER", 1, 2.0),
    Integrator("implicit", "IMPLICIT", 2, math.inf),
)
INTEGRATOR_IDS: dict[str, int] = {i.name: i.value for i in INTEGRATORS}
