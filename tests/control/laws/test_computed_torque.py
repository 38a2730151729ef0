"""The computed-torque law (ctcgen.control.laws.computed_torque; its C function is the
kernel table's computed_torque): it linearises the error, and it refuses gains that are
not gains."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.commands.verify import relative_error, sample_states


def test_computed_torque_rejects_gains_that_are_not_gains(built) -> None:
    k = built("double_pendulum")
    z = np.zeros(2)
    for bad in (None, 3.0, (np.ones(2),), "kp"):
        with pytest.raises(TypeError, match=r"gains must be a Gains .* or a pair \(kp, kv\)"):
            k.computed_torque(bad, z, z, z, z, z)
        with pytest.raises(TypeError, match="gains must be"):
            k.bind("computed_torque", bad, z, z, z, z, z)
    with pytest.raises(ValueError, match=r"kp and kv must have shape \(2,\)"):
        k.computed_torque((np.ones(3), np.ones(3)), z, z, z, z, z)
    np.testing.assert_array_equal(k.computed_torque((np.ones(2), np.ones(2)), z, z, z, z, z),
                                  k.computed_torque(([1.0, 1.0], [1.0, 1.0]), z, z, z, z, z))


def test_computed_torque_linearises_the_error(built, models) -> None:
    """Feeding u back through forward dynamics gives qdd = v (eq. 2.3 of the note)."""
    k, dyn = built("arm3"), models("arm3")
    s = sample_states(dyn, 100, seed=8)
    g = k.default_gains()
    u = k.computed_torque(g, s["q"], s["qd"], s["q_ref"], s["qd_ref"], s["qdd_ref"])
    v = s["qdd_ref"] - g.kp * (s["q"] - s["q_ref"]) - g.kv * (s["qd"] - s["qd_ref"])
    assert relative_error(k.forward_dynamics(s["q"], s["qd"], u), v) <= 1e-8
