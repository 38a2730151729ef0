"""The adaptive law (ctcgen.control.laws.adaptive; its numerics are
ctcgen.control.adaptive, tested in tests/control/test_adaptive.py): the law selection
runs its own loop, NAME_simulate_adaptive."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.simulate import simulate_adaptive

from helpers import ROOT


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_the_law_selection_runs_the_adaptive_law(built, tmp_path) -> None:
    """``controller: {law: adaptive}`` and ``--law ...,adaptive`` run NAME_simulate_adaptive
    (the result carries the estimates, the same run as simulate_adaptive's); --plot also
    writes the estimates; NAME_simulate and Kernel.simulate refuse the law (its loop is
    another)."""
    from ctcgen.cli import main
    from ctcgen.commands.simulation.figures import estimates_path
    from ctcgen.commands.simulation.results import AdaptiveResult
    from ctcgen.control.laws import LAW_IDS
    from ctcgen.core.codes import RETURN_CODES

    k = built("pendulum")
    path = ROOT / "examples" / "pendulum.yaml"
    text = ("horizon: 1.0\ncontrol_rate: continuous\ncontroller: {law: adaptive}\n"
            "reference: [{joint: hinge, sinusoid: {amplitude: 0.3, frequency: 0.5}}]\n")
    sc = _write(tmp_path / "adaptive.yaml", text)
    by_scenario = ctcgen.simulate(k, sc, description=path)
    direct = simulate_adaptive(k, sc, description=path)
    assert isinstance(by_scenario, AdaptiveResult) and by_scenario.law == "adaptive"
    np.testing.assert_array_equal(by_scenario.pi_hat, direct.pi_hat)
    np.testing.assert_array_equal(by_scenario.q, direct.q)
    ref = np.zeros((11, 1))
    with pytest.raises(ValueError, match="simulate_adaptive"):
        k.simulate(k.default_gains(), [0.0], [0.0], ref, ref, ref, dt=0.001, law="adaptive")
    opt = k._ffi.new("pendulum_sim_options_t *")
    opt.dt, opt.n_steps, opt.control_every, opt.law = 0.001, 10, 1, LAW_IDS["adaptive"]
    buf = [k._ffi.new("double[]", 11) for _ in range(4)]
    r = k._ffi.from_buffer("double[]", ref)
    g = k._ffi.new("pendulum_gains_t *")
    rc = k._lib.pendulum_simulate(opt, g, buf[0], buf[1], r, r, r, k._ffi.NULL, *buf)
    assert rc == next(c.value for c in RETURN_CODES if c.name == "ERR_ARGUMENT")
    plot = tmp_path / "laws.png"
    assert main(["simulate", str(path), "-s", str(sc), "-o", str(tmp_path / "build"), "-q",
                 "--law", "computed_torque,adaptive", "--plot", str(plot)]) == 0
    assert plot.is_file() and estimates_path(plot).is_file()
