"""ctcgen.control.rates: the sampled-loop model (the period map of the zero-order-hold
loop, exact against the double integrator's closed form; the settling time it predicts)
and the control-rate report's warnings. The report against the C loop is in
tests/commands/test_simulate.py (it needs a built kernel)."""
from __future__ import annotations

import numpy as np
import pytest

from ctcgen.control.gains import gains
from ctcgen.control.rates import period_map


def test_sampled_loop_model() -> None:
    from ctcgen.control.rates import period_map, sampled_settling_time

    g = gains([1.0])
    kp, kv = float(g.kp[0]), float(g.kv[0])
    rho, t = sampled_settling_time(0.0, kp, kv, 1e-5, 0.02, 1.0)
    assert rho < 1 and t == pytest.approx(1.0, rel=1e-4)  # the continuous loop
    # exact in the period: with beta = 0 the map is the ZOH double integrator
    T = 0.01
    np.testing.assert_allclose(period_map(0.0, kp, kv, T),
                               [[1 - kp * T * T / 2, T - kv * T * T / 2], [-kp * T, 1 - kv * T]],
                               rtol=1e-12)
    np.testing.assert_allclose(period_map(1e-9, kp, kv, T), period_map(0.0, kp, kv, T),
                               rtol=1e-7)
    g = gains([0.01])  # w0 T = 5.8 at 100 Hz: unstable
    rho, t = sampled_settling_time(0.0, float(g.kp[0]), float(g.kv[0]), 0.01, 0.02, 0.01)
    assert rho > 1 and t is None


def test_rate_report_warnings_name_the_cause() -> None:
    from ctcgen.control.rates import Damping, JointDamping, rate_report

    model = Damping((JointDamping("fast", "rad", 0.0, 1.0),
                     JointDamping("damped", "rad", 0.2, 1e-3),
                     JointDamping("fine", "rad", 0.0, 1.0)), 200.0)
    report = rate_report(model, [0.05, 1.0, 1.0], 0.02, 100.0)
    fast, damped, fine = report.joints
    assert not fast.stable and fast.w0T == pytest.approx(5.8339 / 5, rel=1e-4)
    assert damped.stable and damped.drift is not None and damped.drift > 0.05
    assert fine.ok and not report.ok
    (w_fast, w_damped) = report.warnings()
    assert w_fast.startswith("joint fast is unstable at 100 Hz") and \
        w_fast.endswith("lengthen its settling time")
    assert w_damped.startswith("joint damped settles in")
    assert "check the joint's damping" in w_damped


@pytest.mark.parametrize("beta", [0.0, 5e-5, 0.1, 0.5, 40.0])  # beta T: 0 .. 0.16
def test_period_map_is_the_matrix_exponential_of_the_held_loop(beta: float) -> None:
    """Independent of the closed form: the plant with the held input (e_k, e'_k) as two
    more states, exp(A T) by scipy (Pade), for beta on both sides of _phi's and _gam's
    series switches (beta T = 1e-4, 1e-3)."""
    from scipy.linalg import expm

    g = gains([0.3])
    kp, kv, T = float(g.kp[0]), float(g.kv[0]), 0.004
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1] = [0.0, -beta, -kp, beta - kv]
    E = expm(A * T)
    np.testing.assert_allclose(period_map(beta, kp, kv, T), E[:2, :2] + E[:2, 2:],
                               rtol=1e-11, atol=1e-13)
