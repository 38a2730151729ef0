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
    extra state the loop integrates: the adaptive law's ``pi_hat``) runs in a loop of
    its own, ``NAME_simulate_<name>``, which ``NAME_simulate`` refuses to stand in for.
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
