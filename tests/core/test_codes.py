"""ctcgen.core.codes: the return codes, integrators and laws defined once for C and Python.
Values are distinct and dense (C switch tables and the Python lookups rely on it), and
each integrator's stability bound is the root of its own stability function, computed
here independently."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctcgen.control.laws import LAW_IDS, LAWS
from ctcgen.core.codes import ERROR_MESSAGES, INTEGRATOR_IDS, INTEGRATORS, RETURN_CODES


@pytest.mark.parametrize("table", [RETURN_CODES, INTEGRATORS, LAWS],
                         ids=["return codes", "integrators", "laws"])
def test_values_are_0_to_n_and_names_unique(table: tuple) -> None:
    assert [entry.value for entry in table] == list(range(len(table)))
    for field in ("name", "macro") if hasattr(table[0], "macro") else ("name",):
        names = [getattr(entry, field) for entry in table]
        assert len(set(names)) == len(names)
        assert all(n.isidentifier() and (field == "name" or n.isupper()) for n in names)


def test_lookups_follow_the_tables() -> None:
    assert RETURN_CODES[0].name == "OK"  # 0 is success, as C callers test
    assert ERROR_MESSAGES == {c.value: c.message for c in RETURN_CODES[1:]}
    assert INTEGRATOR_IDS == {i.name: i.value for i in INTEGRATORS}
    assert LAW_IDS == {law.name: law.value for law in LAWS}
    assert LAW_IDS["computed_torque"] == 0  # the default law, opt->law = 0


def test_stability_bounds_are_the_integrators_own() -> None:
    """On qdd = -x/dt qd (a damped joint, x = (b/m) dt): RK4's step multiplies by
    R(-x) = 1 - x + x^2/2 - x^3/6 + x^4/24, stable while |R(-x)| <= 1: R(-x) falls from 1
    to about 0.27 and climbs back, so its bound is the positive real root of R(-x) = 1
    (R(-x) never reaches -1 for real x); semi-implicit
    Euler's factor is 1 - x (bound 2); the implicit step's 1/(1 + x) is stable for
    every x."""
    by_name = {i.name: i.stable_x for i in INTEGRATORS}
    roots = np.roots([1 / 24, -1 / 6, 1 / 2, -1])  # (R(-x) - 1) / x = 0
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-12)
    assert len(real) == 1 and real[0] > 0
    assert by_name["rk4"] == pytest.approx(real[0], rel=1e-14)
    x = by_name["rk4"]
    assert 1 - x + x**2 / 2 - x**3 / 6 + x**4 / 24 == pytest.approx(1, abs=1e-14)
    y = x * (1 + 1e-9)  # just past the bound: amplified
    assert 1 - y + y**2 / 2 - y**3 / 6 + y**4 / 24 > 1
    assert by_name["semi_implicit_euler"] == 2.0
    assert by_name["implicit"] == math.inf
