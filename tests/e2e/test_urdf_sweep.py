"""A representative subset of bench/urdf_sweep.py (issue 12): every example-robot-data
URDF that Pinocchio loads either builds and agrees with Pinocchio, or is refused for a
reason about dynamics. One or two fast files per outcome; the whole sweep (minutes) is
``python bench/urdf_sweep.py``, its table in docs/urdf.md."""
from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import re
import sys
import warnings

import pytest

from helpers import ROOT, require, robot_data

require("pinocchio")
require("cmeel")


def _sweep():
    spec = importlib.util.spec_from_file_location("urdf_sweep", ROOT / "bench" / "urdf_sweep.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["urdf_sweep"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


sweep = _sweep()


def _path(rel: str):
    return robot_data(rel)


@pytest.mark.parametrize("rel", ["double_pendulum_description/urdf/double_pendulum_continuous.urdf",
                                 "finger_edu_description/robots/finger_edu.urdf"])
def test_builds_and_agrees_with_pinocchio(rel: str, tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("CTCGEN_CFLAGS", raising=False)
    r = sweep.sweep_one(_path(rel), out=tmp_path / "out")
    assert r.outcome == "agrees" and r.error <= 1e-9, r
    assert "CTCGEN_CFLAGS" not in os.environ  # the sweep's fast flags do not leak


# file -> (outcome without building, mimic policy it needs, start of the detail)
LOADS_OR_REFUSED = {
    # refused before issue 12 for visual-only content ("Required attribute not set in XML:
    # filename" for a <texture/>, "duck-typed parsing" of the PR2's old <transmission>)
    "icub_description/robots/icub_reduced.urdf": ("loads", "reject", ""),
    # ... and this one then reaches the dynamics rules: a negative principal moment
    "romeo_description/urdf/romeo_laas_small.urdf": ("refused", "reject", "inertia not "
                                                     "physical: link 'body'"),
    "pr2_description/urdf/pr2.urdf": ("loads", "independent", "mimic joint: "),
    # names with "/" (iris__/imu_link): free-text names now
    "iris_description/robots/iris.urdf": ("loads", "reject", ""),
    # mimic joints: refused, then loaded with --mimic independent
    "panda_description/urdf/panda.urdf": ("loads", "independent", "mimic joint: joint "
                                          "'panda_finger_joint2'"),
    # refusals for a reason about dynamics, each named in the message
    "bolt_description/robots/bolt.urdf": ("refused", "reject", "inertia not physical: link "
                                          "'FL_FOOT'.mass: a link with zero mass must have "
                                          "zero inertia"),
    "tiago_description/robots/tiago_no_hand.urdf": ("refused", "reject", "inertia not "
                                                    "physical: link 'base_antenna_left_link'"
                                                    ".inertia: inertia is not positive "
                                                    "semi-definite"),
    "hector_description/robots/quadrotor_base.urdf": ("refused", "reject", "no actuated joint: "
                                                      "(urdf): the URDF has no <joint>"),
    "iris_description/robots/iris_simple.urdf": ("refused", "reject", "no actuated joint: "
                                                 "joints: no revolute or prismatic joint"),
    "romeo_description/urdf/romeo.urdf": ("refused", "independent", "massless leaf: M "
                                          "singular: joint 'LHand': joint 'LHand' moves no "
                                          "mass or inertia"),
    # Pinocchio refuses it too ("No name given for the robot"): not part of the rule
    "ur_description/urdf/ur3.urdf": ("skipped", "reject", "Pinocchio cannot load it"),
}


@pytest.mark.parametrize("rel", sorted(LOADS_OR_REFUSED))
def test_loads_or_is_refused_for_a_dynamics_reason(rel: str) -> None:
    outcome, mimic, detail = LOADS_OR_REFUSED[rel]
    r = sweep.sweep_one(_path(rel), build=False)
    assert (r.outcome, r.mimic) == (outcome, mimic), r
    assert r.detail.startswith(detail), r.detail


def test_refusals_for_other_reasons_are_flagged() -> None:
    """The sweep's classifier: a refusal it cannot tie to the dynamics is a loader bug."""
    assert sweep.reason("x.urdf:9:1: (urdf): cannot read the URDF: Required attribute not "
                        "set in XML: filename") is None
    assert sweep.reason("x.urdf:3:3: joint 'j': a planar joint is not actuated") == \
        "planar joint"
    assert sweep.reason("x.urdf:6:3: joint 'j2': joint 'j2' moves no mass or inertia, so the "
                        "mass matrix is singular") == "massless leaf: M singular"
    assert sweep.reason("x.urdf:1:3: joints: mass matrix is not positive definite at q = [0.0]: "
                        "joint(s) (a combination of joints) move no inertia") == "M singular"


# float builds verified (issue 23): the Kinova, the hardest case of the sweep (cond(M) up to
# 2e4; its forward_dynamics_derivatives failed the constant 1e-4). The Z1 arm and the
# Allegro hand ran the same float code path here (the same kernels, tolerances and solve
# routes, at smaller cond(M)) for about 70 CPU s more; the whole sweep in float, every
# robot: python bench/urdf_sweep.py --precision float
FLOAT_BUILDS = ["kinova_description/robots/kinova.urdf"]


@pytest.mark.slow
@pytest.mark.parametrize("rel", FLOAT_BUILDS)
def test_float_build_verifies(rel: str, tmp_path, monkeypatch) -> None:
    from ctcgen.description import load_description

    path = _path(rel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the triangle-inequality warnings (the sweep's too)
        name = load_description(path).name.upper()
    # -O0 and one copy of the code: the same IEEE results as -O2, a faster build
    monkeypatch.setenv("CTCGEN_CFLAGS", f"-O0 -std=c99 -D{name}_NO_TARGET_CLONES")
    r = sweep.sweep_one(path, out=tmp_path / "out", precision="float", states=100)
    assert r.outcome == "verifies", r
    assert 0 < r.error <= 1, r  # the largest error / tolerance over the functions
    assert "FAIL" not in r.detail and "cond(M)" in r.detail, r
    # within the constant 1e-4 that the Kinova's forward_dynamics_derivatives missed
    # (1.4e-4) before the float kernels took the routes accurate row by row (1.4e-5)
    fdd = float(re.search(r"FDD ([-+.e\d]+),", r.detail).group(1))
    assert fdd < 1e-4, r
