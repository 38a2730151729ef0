"""What a law registers (ctcgen.control.laws.law: Law, LawFunction and the helpers the
laws share) and the registry (ctcgen.control.laws.LAWS): each law is one unit, its loop
call passes its C function's arguments, the shared argument table and PD term."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.control.laws import LAWS
from ctcgen.control.laws.law import ARGUMENTS, arguments, effort_roundoff, torque_gains

from helpers import ROOT

NEW = [law for law in LAWS if law.function_entry is not None]


def test_each_law_is_one_unit() -> None:
    """Every registered law has its firmware hook (but a law whose function the firmware
    example leaves out, the composite law's update: NAME_NO_COMPOSITE), a unique C value
    in order, a loop call (or extra state), and a scenario / --law name the scenario
    reader accepts."""
    from ctcgen.codegen.functions import BY_NAME
    from ctcgen.commands.scenario import LAWS as SCENARIO_LAWS
    from ctcgen.commands.scenario import law_problem

    assert [law.value for law in LAWS] == list(range(len(LAWS)))
    assert SCENARIO_LAWS == tuple(law.name for law in LAWS)
    for law in LAWS:
        assert law.function in BY_NAME, law.function
        hook = (ROOT / "templates" / law.firmware).is_file()
        assert hook != bool(BY_NAME[law.function].leave_out), law.firmware
        assert bool(law.call)
        assert law_problem(law.name) is None
    for law in NEW:  # a law that brings its function: an array method and a verify row
        fn = BY_NAME[law.function]
        assert fn.python == "array" and fn.verify == "states" and fn.reference is not None
    assert "pd_gravity" in (law_problem("pd_gravit") or "")  # the close match is offered
    assert BY_NAME["composite_update"].leave_out  # the composite law: no firmware hook


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_the_loop_call_passes_the_functions_arguments(law) -> None:
    """``call`` (what NAME_simulate passes NAME_<function> each control period) names the
    C function's arguments in their order: the loop's own by name, an option's field
    (opt->robust) where the function takes that struct; a wrong or missing argument
    would compile to a wrong call or not at all."""
    from ctcgen.codegen.functions import BY_NAME

    args = BY_NAME[law.function].args
    call = law.call.split(", ")
    assert len(call) == len(args), (call, [a.name for a in args])
    for passed, arg in zip(call, args, strict=True):
        if passed.startswith("opt->"):
            assert arg.shape == passed.removeprefix("opt->"), (passed, arg)
            assert law.needs == passed  # the loop refuses the law without it
        else:
            assert passed == arg.name, (passed, arg)


def test_shared_arguments_are_the_tables_and_in_the_asked_order() -> None:
    """``arguments`` gives (name, direction, shape, doc) in the order asked; the efforts
    are the one output; the laws that bring their function take their C arguments from
    it, and their loop call is those names."""
    got = arguments("qd_ref", "g", "u")
    assert got == (("qd_ref", "in", "vector", "reference velocities [{q_unit}/s]"),
                   ("g", "in", "gains", "gains kp, kv (see gains_from_settling_time)"),
                   ("u", "out", "vector", "joint efforts [{u_unit}]"))
    assert [n for n, (d, _, _) in ARGUMENTS.items() if d == "out"] == ["u"]
    with pytest.raises(KeyError):
        arguments("qdd")  # not a law argument: a typo fails at import, not in C
    for law in NEW:
        assert law.function_entry.args == arguments(*law.call.split(", "))


def test_torque_gains_and_effort_roundoff() -> None:
    """The PD term m0 (kp e + kv ed), elementwise, by hand; the effort roundoff scale
    m (a + v^2 + g)."""
    from ctcgen.codegen.functions import Scale

    m0, kp, kv = np.array([2.0, 0.5]), np.array([4.0, 9.0]), np.array([4.0, 6.0])
    e, ed = np.array([0.1, -0.2]), np.array([1.0, 0.5])
    np.testing.assert_array_equal(torque_gains(kp, kv, m0, e, ed),
                                  [2.0 * (0.4 + 4.0), 0.5 * (-1.8 + 3.0)])
    assert effort_roundoff(Scale(m=2.0, g=9.81, v=3.0, a=10.0)) == 2.0 * (10.0 + 9.0 + 9.81)
