"""ctcgen.model.kinematics: the symbolic frames of every link, evaluated at random q,
against Pinocchio's forward kinematics of the same URDF (an independent implementation
of URDF's conventions), to 1e-12; and the snapping of near-integers."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ctcgen.core.spatial import SNAP
from ctcgen.description import load_description
from ctcgen.model.kinematics import axis_rotation, frames, number

from helpers import ROOT, require, robot_data

ATOL = 1e-12


def test_number_snaps_only_within_snap() -> None:
    assert number(6e-17) == 0 and isinstance(number(6e-17), sp.Integer)
    assert number(1 - SNAP / 2) == 1 and number(-1 + SNAP / 2) == -1
    assert isinstance(number(1 - 10 * SNAP), sp.Float)
    assert float(number(0.1)) == 0.1  # 17 digits: the float round-trips


def test_axis_rotation_is_rodrigues() -> None:
    """About a unit axis: orthonormal, leaves the axis fixed, turns a normal by the angle."""
    axis = sp.Matrix([1, 2, 2]) / 3
    R = np.array(axis_rotation(axis, sp.Float(0.7)).evalf(), dtype=float)
    a = np.array([1, 2, 2]) / 3
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R @ a, a, atol=1e-15)
    n = np.array([2, -1, 0]) / np.sqrt(5)
    assert float(n @ R @ n) == pytest.approx(np.cos(0.7), abs=1e-15)
    np.testing.assert_allclose(np.cross(n, R @ n), np.sin(0.7) * a, atol=1e-15)


@pytest.mark.parametrize("robot", ["rrbot", "ur5"])
def test_frames_match_pinocchio(robot: str) -> None:
    pin = require("pinocchio")
    urdf = ROOT / "examples" / "rrbot.urdf" if robot == "rrbot" else \
        robot_data("ur_description/urdf/ur5_robot.urdf")
    desc = load_description(urdf)
    # Angles within 1e-10 of a multiple of pi/2 are read as exact (docs/description.md):
    # each moves every frame below it by at most its change, which Pinocchio keeps.
    atol = ATOL + sum(abs(s.written - s.read_as) for s in desc.snapped)
    assert (robot == "ur5") == bool(desc.snapped)  # UR5 writes pi/2 as 1.57079632679
    q_sym = sp.symbols(f"q0:{desc.nq}")
    f = frames(desc, q_sym)
    links = [j.child for j in desc.joints]
    pose = sp.lambdify([q_sym], [sp.Matrix.hstack(f.rotation[link], f.position[link])
                                 for link in links], "numpy")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    names = list(model.names)
    for q in np.random.default_rng(1).uniform(-np.pi, np.pi, (8, desc.nq)):
        pq = pin.neutral(model)
        for j in desc.joints:
            if j.type == "fixed":
                continue
            jm = model.joints[names.index(j.name)]
            if jm.nq == 2:  # Pinocchio's continuous joint: (cos q, sin q)
                pq[jm.idx_q:jm.idx_q + 2] = np.cos(q[j.index]), np.sin(q[j.index])
            else:
                pq[jm.idx_q] = q[j.index]
        pin.forwardKinematics(model, data, pq)
        pin.updateFramePlacements(model, data)
        got = pose(q)
        for link, ours in zip(links, got):
            ref = data.oMf[model.getFrameId(link, pin.BODY)]
            np.testing.assert_allclose(np.asarray(ours, dtype=float),
                                       np.hstack([ref.rotation, ref.translation[:, None]]),
                                       rtol=0, atol=atol, err_msg=f"{robot}: {link}")
        for j in desc.joints:
            if j.type == "fixed":
                continue
            axis = np.asarray(f.axis_world[j.name].subs(dict(zip(q_sym, q))), dtype=float)
            ref_axis = data.oMi[names.index(j.name)].rotation @ np.array(j.axis)
            np.testing.assert_allclose(axis[:, 0], ref_axis, rtol=0, atol=atol)
    # a serial arm: the last actuated joint's link has every actuated joint above it
    last = [j for j in desc.joints if j.type != "fixed"][-1]
    assert [a.name for a in f.ancestors[last.child]] == \
        [j.name for j in desc.joints if j.type != "fixed"]
