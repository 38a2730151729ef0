"""The return codes of the generated C functions, the integrators and the control laws of
``NAME_simulate``: defined once, here, for C (the header's macros, through the manifest)
and Python (:class:`~ctcgen.bindings.kernel.KernelError`, the scenario's ``integrator:``
and ``controller: {law: ...}``, the rate report, ``ctcgen simulate --law``). NumPy-free
and stage-free: every stage may import it.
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
    Integrator("rk4", "RK4", 0, 2.785293563405282),  # the real root of RK4's R(-x) = -1
    Integrator("semi_implicit_euler", "SEMI_IMPLICIT_EULER", 1, 2.0),
    Integrator("implicit", "IMPLICIT", 2, math.inf),
)
INTEGRATOR_IDS: dict[str, int] = {i.name: i.value for i in INTEGRATORS}


@dataclass(frozen=True)
class Law:
    """A control law ``NAME_simulate`` can run (``opt->law``) and the firmware example can
    be built with (``-DCTCGEN_LAW=NAME_<macro>``): ``NAME_<macro>`` = ``value`` in C,
    ``name`` in Python, the scenario and the CLI; ``function`` is the generated C function
    that computes it (``NAME_<function>``); ``doc`` one line for the header and the help.

    A law with state of its own (the adaptive law's parameter estimate) has a loop of its
    own (``NAME_simulate_adaptive``, templates/loops/_simulate_adaptive.c.j2), which
    ``NAME_simulate`` refuses to stand in for (``NAME_ERR_ARGUMENT``)."""

    name: str
    macro: str
    value: int
    function: str
    doc: str


LAWS: tuple[Law, ...] = (
    Law("computed_torque", "LAW_COMPUTED_TORQUE", 0, "computed_torque",
        "the computed-torque law (eq. 2.10 of the note)"),
    Law("robust", "LAW_ROBUST", 1, "robust_torque",
        "the robust computed-torque law (Spong's Lyapunov redesign, a boundary layer)"),
    Law("adaptive", "LAW_ADAPTIVE", 2, "adaptive_torque",
        "the adaptive law (Slotine-Li, base parameters estimated on line; its loop is "
        "NAME_simulate_adaptive)"),
)
LAW_IDS: dict[str, int] = {law.name: law.value for law in LAWS}
