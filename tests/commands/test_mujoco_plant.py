"""ctcgen.commands.mujoco_plant: the law against MuJoCo's simulation of the same robot.

The robot is examples/rrbot.urdf without its Coulomb friction (MuJoCo's frictionloss is a
soft constraint, not the model's sign(qd) term), which MuJoCo loads as it is. MuJoCo's
Euler integrator is semi-implicit in velocity and implicit in the joint damping, which is
the C loop's ``implicit`` integrator: with the same gains, dt and control rate, the two
runs agree to roundoff (1e-12 rad), and both follow the ideal error curve
e = -A (1 + w0 t) exp(-w0 t) of a step A to within 0.3 % of A (first-order integration and
the zero-order hold at dt = 1 ms, w0 dt = 0.006). Refusals are one line.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.cli.app import main
from ctcgen.commands.mujoco_plant import load_plant, simulate_mujoco
from ctcgen.commands.scenario import default_scenario
from ctcgen.commands.simulate import simulate
from ctcgen.core.errors import CtcgenError
from ctcgen.description import load_description

from helpers import ROOT, numbers_only_cflags, require


@pytest.fixture(scope="module")
def rrbot(tmp_path_factory: pytest.TempPathFactory):
    require("mujoco")
    folder = tmp_path_factory.mktemp("mujoco")
    urdf = folder / "rrbot.urdf"
    urdf.write_text((ROOT / "examples" / "rrbot.urdf").read_text()
                    .replace('friction="0.05"', "").replace('friction="0.02"', ""))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags("rrbot"))
        ctcgen.build(urdf, folder / "out", quiet=True)
    return urdf, ctcgen.load(folder / "out"), load_description(urdf)


def test_mujoco_follows_the_c_loop_and_the_ideal_curve(rrbot) -> None:
    urdf, kernel, desc = rrbot
    scenario = default_scenario(desc)
    mj = simulate_mujoco(kernel, urdf, scenario)
    c_loop = simulate(kernel, dataclasses.replace(scenario, integrator="implicit"))
    assert np.max(np.abs(mj.q - c_loop.q)) < 1e-12 and np.max(np.abs(mj.u - c_loop.u)) < 1e-10
    assert mj.plant == "MuJoCo rrbot.urdf" and mj.scenario.integrator == "MuJoCo Euler"
    np.testing.assert_allclose(mj.qdd[:-1], c_loop.qdd[:-1], atol=1e-8)
    w0 = np.sqrt(np.asarray(kernel.default_gains().kp))
    (t_step,), (a,) = {s.t_step for s in mj.summary[0].steps}, {0.5}
    tau = np.clip(mj.t - t_step, 0.0, None)[:, None]
    ideal = np.where(mj.t[:, None] >= t_step, -a * (1 + w0 * tau) * np.exp(-w0 * tau), 0.0)
    assert np.max(np.abs(mj.q - mj.q_ref - ideal)) < 3e-3 * a
    assert all(s.steps[0].settling_time is not None for s in mj.summary)


def test_the_plant_must_have_the_laws_joints(rrbot, tmp_path: Path) -> None:
    urdf, kernel, _ = rrbot
    other = tmp_path / "renamed.urdf"
    other.write_text(urdf.read_text().replace('"elbow"', '"knee"'))
    with pytest.raises(CtcgenError, match=r"renamed\.urdf: the MuJoCo model has no joint "
                                          r"'elbow'; the plant must have exactly the law's "
                                          r"joints, by name$"):
        load_plant(other, kernel.joint_names)
    with pytest.raises(CtcgenError, match=r"has joints the law does not control \(elbow\)"):
        load_plant(urdf, kernel.joint_names[:1])
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(CtcgenError, match=r"broken\.xml: MuJoCo cannot load it: "):
        load_plant(broken, kernel.joint_names)


def test_cli_compares_both_plants(rrbot, tmp_path: Path, capsys) -> None:
    urdf, kernel, _ = rrbot
    summary = tmp_path / "both.json"
    assert main(["simulate", str(urdf), "-o", str(kernel.out_dir), "--plant-mujoco", str(urdf),
                 "--compare", "--json", str(summary), "-q"]) == 0
    out = capsys.readouterr().out
    assert "== law computed_torque on MuJoCo rrbot.urdf" in out
    assert "compared: computed_torque, computed_torque on MuJoCo rrbot.urdf" in out
    assert main(["simulate", str(urdf), "-o", str(kernel.out_dir), "--compare", "-q"]) == 2
    assert "--compare compares the C loop's plant with MuJoCo's" in capsys.readouterr().err
