"""ctcgen.bindings.loops: Kernel.simulate, the generated C loop called directly: the
damping-implicit Euler converges to RK4 at order 1 (continuous control) and stays
within 1e-3 rad of it at 1 kHz, and a law the loop does not run is refused."""
from __future__ import annotations

import numpy as np
import pytest


def test_implicit_is_first_order_and_close_to_rk4(built) -> None:
    """The damping-implicit Euler converges to RK4's trajectory at order 1 (continuous
    control, pendulum); at the default 1 ms / 1 kHz it stays within 1e-3 rad of RK4."""
    k = built("pendulum")
    g = k.default_gains()

    def run(integrator: str, dt: float, control_every: int = 0) -> np.ndarray:
        n = round(2.0 / dt)
        ref = np.where(np.arange(n + 1)[:, None] * dt >= 0.1, 1.0, 0.0)
        z = np.zeros((n + 1, 1))
        return k.simulate(g, [0.0], [0.0], ref, z, z, dt=dt, control_every=control_every,
                          integrator=integrator)[1][::round(4e-3 / dt), 0]

    exact = run("rk4", 1e-4)
    errors = [np.max(np.abs(run("implicit", dt) - exact)) for dt in (4e-3, 2e-3, 1e-3, 5e-4)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 1.0, atol=0.1)
    zoh = np.max(np.abs(run("implicit", 1e-3, 1) - run("rk4", 1e-3, 1)))
    assert 0 < zoh < 1e-3


def test_kernel_simulate_refuses_an_unknown_law(built) -> None:
    k = built("pendulum")
    ref = np.zeros((3, 1))
    with pytest.raises(ValueError, match="law must be one of computed_torque, robust"):
        k.simulate(k.default_gains(), [0.0], [0.0], ref, ref, ref, dt=0.001, law="adaptive_x")
