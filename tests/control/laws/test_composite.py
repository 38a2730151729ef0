"""The composite law (ctcgen.control.laws.composite; its numerics are
ctcgen.control.composite, tested in tests/control/test_composite.py): its own C loop,
NAME_simulate_composite, against the numpy loop; float builds refuse it.

Tolerances: the C loop against :func:`composite.simulate` at 1e-9 of each array's
largest value; the estimates' convergence as stated in each test."""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.simulate import simulate_adaptive, simulate_composite
from ctcgen.control import composite as comp

from helpers import ROOT

DP = ROOT / "examples" / "double_pendulum.yaml"


@pytest.fixture(scope="module")
def multisine(built, tmp_path_factory):
    """The double pendulum (plant = model) on bench/adaptive.py's multisine, RK4 at
    0.5 ms, control every 2 steps (1 kHz), and its estimates started 30 % high."""
    import sys
    sys.path.insert(0, str(ROOT / "bench"))
    from adaptive import multisine_text

    k = built("double_pendulum")
    desc = ctcgen.load_description(DP)
    text = multisine_text(desc)
    text = re.sub(r"(?m)^dt: .*$", "dt: 0.0005", text)
    text = re.sub(r"(?m)^control_rate: .*$", "control_rate: 1000", text)
    path = tmp_path_factory.mktemp("composite-loop") / "multisine.yaml"
    path.write_text(text, encoding="utf-8")
    pi = k.base_parameters.to_base(k.default_params)
    return k, desc, load_scenario(path, desc), pi, 1.3 * pi


@pytest.mark.parametrize("integrator, every, forgetting",
                         [("rk4", 2, 0.0), ("implicit", 1, 1.0)])
def test_c_loop_follows_the_numpy_loop(multisine, integrator, every, forgetting) -> None:
    """NAME_simulate_composite (the composite law's C loop) against
    :func:`comp.simulate` (numpy, on the kernel's regressor, M and forward dynamics) at
    the same settings and step: q, u and pi_hat agree to 1e-9 relative to each one's
    largest value at every sample of 0.5 s (measured 1e-15); RK4 with the update every
    2 steps, and the implicit step with an update every step and the forgetting on."""
    k, _, sc, _, p0 = multisine
    a = k.adaptive_settings(sc.settling_time)
    law = comp.composite(a, forgetting=forgetting)
    n = round(0.5 / sc.dt)
    q_ref, qd_ref, qdd_ref = (x[:n + 1] for x in sc.reference(k.nq))
    q0, qd0 = np.array(sc.q0, float), np.array(sc.qd0, float)
    _, q, qd, u, ph = k.simulate_composite(a, law, q0, qd0, p0, q_ref, qd_ref, qdd_ref,
                                           dt=sc.dt, control_every=every,
                                           integrator=integrator)
    viscous = np.array([j["viscous"] for j in k.manifest["joints"]])
    run = comp.simulate(law, k.base_regressor_sl, k.mass_matrix, k.forward_dynamics, q0,
                        qd0, p0, q_ref, qd_ref, qdd_ref, sc.dt, every,
                        implicit=(k.mass_matrix, viscous) if integrator == "implicit"
                        else None)
    for got, want in ((q, run.q), (qd, run.qd), (u, run.u), (ph, run.pi_hat)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.max(np.abs(want)))
    assert np.max(np.abs(ph[-1] - p0)) > 1e-3 * np.max(np.abs(p0))  # the estimates moved


def test_c_loop_estimates_converge(multisine) -> None:
    """The composite law's run (ctcgen.commands.simulate, the C loop) on the
    double pendulum's multisine for 10 s from estimates 30 % high: at least 7 of the 11
    base parameters end within 1 % and the median error below 1e-2, where the gradient
    law's run ends with a median error above 0.1 (measured: 8 of 11, median 1.3e-3,
    largest 2.2e-2; gradient 1 of 11, median 0.28; composite.simulate's own loop ends the
    same, the test above). ``controller: {law: composite}`` runs it too, from the
    model's estimates."""
    from ctcgen.commands.simulate import simulate

    k, desc, sc, pi, p0 = multisine
    sc = dataclasses.replace(sc, horizon=10.0)
    scale = np.where(pi == 0, 1.0, np.abs(pi))
    comp_run = simulate(k, dataclasses.replace(sc, law="composite"), description=desc)
    assert comp_run.law == "composite" and comp_run.pi_hat.shape == (sc.n_steps + 1, pi.size)
    np.testing.assert_array_equal(comp_run.pi_hat[0], pi)  # the model's, by default
    got = simulate_adaptive(k, sc, description=desc, pi_hat0=p0)
    res = simulate_composite(k, sc, description=desc, pi_hat0=p0)
    e_c = np.abs(res.pi_hat[-1] - pi) / scale
    e_g = np.abs(got.pi_hat[-1] - pi) / scale
    assert np.sum(e_c < 0.01) >= 7 and np.median(e_c) < 1e-2, e_c
    assert np.median(e_g) > 0.1, e_g


def test_float_build_refuses_the_composite_loop(built) -> None:
    """A float build has no composite loop: ``simulate --law composite`` refuses in one
    line that says why and what to do; the Kernel method raises with the reason."""
    from ctcgen.commands.simulate import require_functions
    from ctcgen.core.errors import UsageError

    k = built("pendulum", "float")
    assert "composite" not in [law["name"] for law in k.manifest["laws"]]
    with pytest.raises(UsageError) as info:
        require_functions(k, "composite")
    msg = str(info.value)
    assert "\n" not in msg and "needs a double build" in msg and "--precision double" in msg
    assert "pendulum_simulate_composite" in msg and "composite_update" in msg
    with pytest.raises(AttributeError, match="composite_update, which a float build"):
        k.simulate_composite(None, None, *[None] * 6, dt=1e-3)
