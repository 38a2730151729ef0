"""The control laws, one module each, registered once in :data:`LAWS`.

A law is one unit. Its module (``ctcgen.control.laws.<name>``) defines ``LAW``, a
:class:`Law`, which says everything the later stages need of it:

- its name in Python, the scenario (``controller: {law: ...}``) and the CLI
  (``ctcgen simulate --law a,b,c``), its C macro ``NAME_LAW_<...>`` (``opt->law`` of
  ``NAME_simulate``, ``-DCTCGEN_LAW`` / ``make LAW=...`` of the firmware example);
- the generated C function that computes it (``NAME_<function>``): either an entry of
  the kernel table written in ctcgen.codegen.functions (the laws that came first), or
  a :class:`LawFunction` of the law's own (``function_entry``: its arguments, its CasADi
  expression from a formulation, its numpy reference; the kernel table appends it, so
  its C body, its ``Kernel`` method and its ``ctcgen verify`` row follow from it);
- its piece of the closed loop: the call ``NAME_simulate`` makes each control period
  (``call``), an option it needs (``needs``), or the extra state it carries
  (``state``: the adaptive law's estimates pi_hat, which its loop integrates; the
  composite law's estimator state, which its loop updates each control period);
- its firmware hook: ``templates/firmware/laws/<name>.c.j2`` (what ``main.c`` declares,
  sets up and calls each tick when built with this law).

The cut: this package is in the control stage, before codegen, so it holds numerics
and metadata only (NumPy, and SymPy/CasADi-agnostic expressions built from a
formulation's methods); ctcgen.codegen.functions and the templates read it. Adding a
law: a module here, its registration line below, its firmware hook, its tests
(docs/architecture.md, "how to add a law").
"""
from __future__ import annotations

from . import adaptive, composite, computed_torque, feedforward, pd_gravity, robust
from .law import Law as Law
from .law import LawFunction as LawFunction

#: The laws, in the order of their C values (registered here, once each).
LAWS: tuple[Law, ...] = (
    computed_torque.LAW,
    robust.LAW,
    adaptive.LAW,
    pd_gravity.LAW,
    feedforward.LAW,
    composite.LAW,
)
LAW_IDS: dict[str, int] = {law.name: law.value for law in LAWS}
BY_NAME: dict[str, Law] = {law.name: law for law in LAWS}


def _check() -> None:
    values = [law.value for law in LAWS]
    if values != list(range(len(LAWS))) or len(BY_NAME) != len(LAWS):
        raise ValueError("ctcgen.control.laws.LAWS: names must be unique and values 0, 1, ...")


_check()
