"""The settling constant P, computed without SymPy, against SymPy's Lambert W."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.core.settling import settling_constant

from helpers import require


def _sympy_settling_constant(threshold: float) -> float:
    """P = -1 - W_{-1}(-threshold / e) in SymPy, to 30 digits (ctcgen's earlier code)."""
    sp = require("sympy")
    w = sp.LambertW(-sp.Float(threshold, 30) / sp.E, -1)
    return float(sp.N(-1 - w, 30))


def test_settling_constant_is_sympys_lambert_w_value_to_the_bit() -> None:
    """The same double as SymPy's (so gains and the generated C literals keep every bit),
    which implies the 1e-15 relative agreement, over the whole range of thresholds:
    round ones, tiny ones (large P) and ones just below 1 (P near 0)."""
    rng = np.random.default_rng(3)
    thresholds = [0.02, 0.05, 0.01, 0.001, 0.1, 0.5, 0.9, 0.999, 1e-6, 1e-300, 5e-324,
                  1 - 1e-15, 1 - 2 ** -53]
    thresholds += [float(t) for t in rng.uniform(0.0, 1.0, 100)]
    thresholds += [float(t) for t in 10 ** rng.uniform(-300, -1e-9, 50)]
    thresholds += [float(t) for t in 1 - 10 ** rng.uniform(-15, -1, 50)]
    for t in thresholds:
        want = _sympy_settling_constant(t)
        got = settling_constant(t)
        assert got == want, (t, got.hex(), want.hex())
        assert abs(got - want) <= 1e-15 * want
    assert settling_constant(0.02).hex() == "0x1.755ef9214a3b1p+2"  # 5.83392...


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.5, 2.0])
def test_settling_constant_refuses_thresholds_outside_zero_one(bad: float) -> None:
    with pytest.raises(ValueError, match=r"threshold must be in \(0, 1\)"):
        settling_constant(bad)
