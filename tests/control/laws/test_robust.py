"""The robust law (ctcgen.control.laws.robust; its numerics are ctcgen.control.robust,
tested in tests/control/test_robust.py): the C loop runs it as the reference simulator
does."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.scenario import load_scenario, plant_description
from ctcgen.commands.simulate import simulate
from ctcgen.control.gains import Robust

from helpers import ROOT, numbers_only_cflags


def _robot(tmp_path: Path, name: str, extra: str) -> Path:
    path = tmp_path / f"{name}_uncertain.yaml"
    path.write_text((ROOT / "examples" / f"{name}.yaml").read_text() + extra)
    return path


def test_c_loop_runs_the_robust_law_as_the_reference_simulator(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The C loop with the robust law against the SymPy model integrated by SciPy with
    the law written in numpy (constants from the reference route), on a plant 20 %
    heavier, control at 100 Hz held: |dq| <= 1e-8 rad, as for the plain law. The model
    and the plant compile at numbers_only_cflags (the same numbers as the default flags)."""
    from ctcgen.commands.simulate import simulate_reference

    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("pendulum", "pendulum_plant"))
    path = _robot(tmp_path, "pendulum", "uncertainty:\n  links: {rod: {mass: 0.2}}\n")
    scenario = tmp_path / "s.yaml"
    scenario.write_text("horizon: 1.0\ndt: 0.002\ncontrol_rate: 100\n"
                        "controller: {law: robust, boundary_layer: 0.05}\n"
                        "reference: [{steps: [{t: 0.1, q: 1.0}]}]\n"
                        "plant: {links: {rod: {mass_scale: 1.2}}}\n")
    out = tmp_path / "k"
    ctcgen.build(path, out, quiet=True, resources=False)  # not read here
    desc = ctcgen.load_description(path)
    c = simulate(out, scenario, description=desc, plant_dir=tmp_path / "plants")
    sc = load_scenario(scenario, desc)
    ref = simulate_reference(desc, sc, plant=plant_description(desc, sc.plant))
    assert c.law == ref.law == "robust" and c.robust is not None and ref.robust is not None
    assert np.allclose([getattr(c.robust, f) for f in Robust.FIELDS],
                       [getattr(ref.robust, f) for f in Robust.FIELDS], rtol=1e-12)
    np.testing.assert_allclose(c.q, ref.q, atol=1e-8)
    np.testing.assert_allclose(c.u, ref.u, atol=1e-6)
    # bind: the loop's fast path gives the method's value
    k = ctcgen.load(out)
    g, r = k.default_gains(), k.robust_default()
    x = [np.array([0.3]), np.array([0.2]), np.array([0.0]), np.array([0.0]), np.array([0.0])]
    bound = k.bind("robust_torque", g, r, *x)
    assert np.array_equal(bound(), k.robust_torque(g, r, *x))
