"""ctcgen.commands.scenario: a scenario file read into exact values (the note's
experiment, examples/pendulum_scenario.yaml), the reference steps it samples, and every
bad scenario reported at its line and column."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ctcgen.commands.scenario import default_scenario, load_scenario
from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description

from helpers import ROOT, scenario_from_text


def test_the_notes_experiment_reads_to_its_values() -> None:
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    sc = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc)
    assert (sc.horizon, sc.dt, sc.control_every, sc.integrator) == (9.0, 0.001, 1, "rk4")
    assert sc.control_rate == pytest.approx(1000.0, rel=1e-12) and sc.n_steps == 9000
    assert (sc.q0, sc.qd0, sc.saturation, sc.settling_time) == ((0.0,), (0.0,), False, None)
    assert sc.law == "computed_torque" and sc.plant.is_model
    (d,) = sc.disturbances
    assert (d.joint, d.start, d.end, d.effort) == (0, 3.0, 3.1, 8.0)
    (tr,) = sc.trajectories
    assert tr.joint == 0
    assert tr.events(0.0) == [(0.5, 0.0, math.pi), (6.0, math.pi, 0.0)]  # (t, from, to)


def test_the_reference_steps_at_the_given_times() -> None:
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    (tr,) = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc).trajectories
    t = np.array([0.0, 0.4999, 0.5, 3.0, 5.9999, 6.0, 9.0])
    q, qd, qdd = tr.sample(t, 0.0)
    np.testing.assert_array_equal(q, [0.0, 0.0, math.pi, math.pi, math.pi, 0.0, 0.0])
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_the_default_scenario_is_the_descriptions_own() -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    sc = default_scenario(desc)
    assert len(sc.q0) == len(sc.qd0) == desc.nq
    assert sc.plant.is_model and sc.settling_time is None and sc.source == "<default>"


@pytest.mark.parametrize("text, message", [
    ("horizon: 1\nreference: [{joint: hing, constant: 0}]\n",
     "scenario.yaml:2:21: reference[0].joint: unknown joint 'hing'; did you mean 'hinge'?"),
    ("horizon: 1\ndt: 0.001\ncontrol_rate: 300\n",
     "scenario.yaml:3:15: control_rate: a control period of 1/300 s is not a whole number"),
    ("horizon: 1\nintegratr: rk4\n", "scenario.yaml:2:1: integratr: unknown key; did you mean"),
    ("horizon: 1\nreference: [{steps: [{t: 1, q: 0}, {t: 0.5, q: 1}]}]\n",
     "reference[0].steps[1].t: step times must increase"),
    ("horizon: 1\nplant: {links: {bar: {mass_scale: 2}}}\n", "plant.links.bar: unknown link"),
    ("horizon: 1.0005\ndt: 0.001\n", "horizon: horizon 1.0005 s is not a whole number"),
])
def test_bad_scenarios_are_reported(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(DescriptionError) as err:
        scenario_from_text(tmp_path, text)
    assert message in str(err.value)


@pytest.mark.parametrize("text, message", [
    ("controller: {settling_time: [1, 2]}\n",
     "scenario.yaml:2:29: controller.settling_time: expected one value or 1"),
    ("controller: {settling_time: {hinj: 1}}\n",
     "scenario.yaml:2:30: controller.settling_time.hinj: unknown joint 'hinj'; did you mean "
     "'hinge'?"),
    ("controller: {settling_time: -1}\n", "scenario.yaml:2:29: controller.settling_time:"),
    ("controller: {settling_time: 1e-200}\n",
     "controller.settling_time: the gains of these settling times are not finite"),
    ("controller: {threshold: 0.05}\n", "scenario.yaml:2:14: controller.threshold: unknown key"),
])
def test_bad_scenario_controller(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(DescriptionError) as err:
        scenario_from_text(tmp_path, "horizon: 1\n" + text)
    assert message in str(err.value)
