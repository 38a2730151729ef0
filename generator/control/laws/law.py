"""What a control law registers (:class:`Law`), and the helpers the laws share."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class LawFunction:
    """The kernel-table entry of a law's C function, in plain data (the control stage
    cannot import ctcgen.codegen): ``args`` as (name, direction, shape, doc); the C
    arguments map one to one onto ``build(formulation, x)``'s inputs (a gains argument:
    kp, kv), so the body is CasADi's and the ``Kernel`` method an array method.
    ``reference(ref, x)``: the law on the reference model (numpy, batched states);
    ``roundoff(scale)``: as ``KernelFunction.roundoff``."""

    summary: str
    args: tuple[tuple[str, str, str, str], ...]
    details: tuple[str, ...]
    build: Callable[[Any, dict[str, Any]], tuple[Any, ...]]
    reference: Callable[[Any, dict[str, Any]], Any]
    roundoff: Callable[[Any], float]


@dataclass(frozen=True)
class Law:
    """A control law ``NAME_simulate`` can run (``opt->law``) and the firmware example can
    be built with (``-DCTCGEN_LAW=NAME_<macro>``): ``NAME_<macro>`` = ``value`` in C,
    ``name`` in Python, the scenario and the CLI; ``function`` is the generated C function
    that computes it (``NAME_<function>``); ``doc`` one line for the header and the help.

    ``call``: the arguments ``NAME_simulate`` passes ``NAME_<function>`` each control
    period (after ``p`` in a ``--params runtime`` build), of ``opt``, ``g`` and the
    loop's ``q, qd, q_ref, qd_ref, qdd_ref, u``; ``needs``: a C condition on ``opt`` the
    law needs (``NAME_simulate`` refuses it otherwise). A law with ``state`` (the name of
    extra state the loop carries: the adaptive law's ``pi_hat``, the composite law's
    ``composite``) runs in a loop of its own, ``NAME_simulate_<name>``, which
    ``NAME_simulate`` refuses to stand in for.
    ``function_entry``: the law's kernel function, for a law that brings its own."""

    name: str
    macro: str
    value: int
    function: str
    doc: str
    call: str = ""
    needs: str = ""
    state: str = ""
    function_entry: LawFunction | None = None

    @property
    def firmware(self) -> str:
        """The template of its firmware hook (under templates/)."""
        return f"firmware/laws/{self.name}.c.j2"


def expression(built: Any) -> Any:
    """The SX of a formulation method's result (a Route's expression)."""
    return getattr(built, "expression", built)


def torque_gains(kp: Any, kv: Any, m0: Any, e: Any, ed: Any) -> Any:
    """The PD term of the laws that act on effort, not acceleration:
    ``m0 (kp e + kv ed)``, elementwise, ``m0`` the diagonal of M at the reference
    (:mod:`~ctcgen.control.laws.pd_gravity`). NumPy arrays and CasADi vectors alike."""
    return m0 * (kp * e + kv * ed)


#: The C arguments a law's function may take, as :attr:`LawFunction.args` spells them
#: (direction, shape, doc), written once for every law: pick them with :func:`arguments`.
ARGUMENTS: dict[str, tuple[str, str, str]] = {
    "g": ("in", "gains", "gains kp, kv (see gains_from_settling_time)"),
    "q": ("in", "vector", "joint positions [{q_unit}]"),
    "qd": ("in", "vector", "joint velocities [{q_unit}/s]"),
    "q_ref": ("in", "vector", "reference positions [{q_unit}]"),
    "qd_ref": ("in", "vector", "reference velocities [{q_unit}/s]"),
    "qdd_ref": ("in", "vector", "reference accelerations [{q_unit}/s^2]"),
    "u": ("out", "vector", "joint efforts [{u_unit}]"),
}


def arguments(*names: str) -> tuple[tuple[str, str, str, str], ...]:
    """:attr:`LawFunction.args` of the :data:`ARGUMENTS` ``names``, in that order (also
    the loop's ``call``: ``", ".join(names)``)."""
    return tuple((n, *ARGUMENTS[n]) for n in names)


def effort_roundoff(s: Any) -> float:
    """:attr:`LawFunction.roundoff` of a law that sums efforts of the model (M qdd,
    C qd, G: m (a + v^2 + g) on the roundoff scale ``s``)."""
    return float(s.m * (s.a + s.v * s.v + s.g))
