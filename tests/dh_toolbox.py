"""The Robotics Toolbox's DH models (``roboticstoolbox.models.DH``) written as ctcgen's
``dh:`` description, for tests/description/test_dh.py and bench/dh_sweep.py.

The toolbox refers friction and motor inertia to the motor: the joint sees armature
Jm G^2, viscous friction B G^2 and Coulomb friction |G| Tc (Tc = [Tc+, Tc-], for qd > 0
and qd < 0). ctcgen's Coulomb friction is symmetric, so :func:`symmetric` gives each
link Tc = [c, -c] with c the mean of |Tc+| and |Tc-|; and ctcgen refuses a link of zero
mass with rotational inertia (no rigid body has it; the toolbox's Puma 560 link 1 is
one), so such a link is given MASSLESS_INERTIA kg. Both the toolbox and ctcgen are then
given the same data. (Puma 560's link 1 has its COM on joint 1's axis, where its mass
adds nothing to M, C or G: there the stock model's numbers are the same.)
"""
from __future__ import annotations

import copy
import json
import math
from typing import Any

import numpy as np

from ctcgen.description.dh import rpy_of


def _n(x: float) -> str:
    return repr(float(x) + 0.0)


def _vec(v: Any) -> str:
    return "[" + ", ".join(_n(x) for x in v) + "]"


#: The mass [kg] given to a toolbox link of zero mass and non-zero inertia.
MASSLESS_INERTIA = 1.0


def symmetric(robot: Any) -> Any:
    """A copy of the toolbox ``robot`` whose Coulomb friction is symmetric
    (Tc = [c, -c], c = (|Tc+| + |Tc-|) / 2) and whose links with inertia have mass
    (MASSLESS_INERTIA where it was 0)."""
    out = copy.deepcopy(robot)
    for link in out.links:
        tc = np.asarray(link.Tc, dtype=float)
        c = (abs(tc[0]) + abs(tc[1])) / 2
        link.Tc = [c, -c]
        if link.m == 0 and np.any(np.asarray(link.I) != 0):
            link.m = MASSLESS_INERTIA
    return out


def _transform(T: np.ndarray) -> str:
    return f"{{xyz: {_vec(T[:3, 3])}, rpy: {_vec(rpy_of(T[:3, :3]))}}}"


def dh_yaml(robot: Any, name: str) -> str:
    """``robot`` (a toolbox ``DHRobot`` whose Coulomb friction is symmetric) as a ``dh:``
    description; gravity, base and tool as the toolbox holds them."""
    lines = [f"name: {name}",
             f"convention: {'modified' if robot.mdh else 'standard'}",
             f"gravity: {_vec(robot.gravity)}"]
    base, tool = np.asarray(robot.base.A), np.asarray(robot.tool.A)
    if not np.array_equal(base, np.eye(4)):
        lines.append(f"base: {_transform(base)}")
    if not np.array_equal(tool, np.eye(4)):
        lines.append(f"tool: {_transform(tool)}")
    lines.append("dh:")
    for i, lk in enumerate(robot.links):
        prismatic = bool(lk.isprismatic)
        theta = lk.theta if prismatic else lk.offset
        d = lk.offset if prismatic else lk.d
        inertia = np.asarray(lk.I, dtype=float)
        G = abs(float(lk.G))
        tc = np.asarray(lk.Tc, dtype=float)
        if abs(tc[0]) != abs(tc[1]):
            raise ValueError(f"{name} link {i}: asymmetric Coulomb friction {tc}; "
                             "write symmetric(robot)")
        row = [f"  - joint: {json.dumps(f'q{i + 1}')}",
               f"    link: {json.dumps(f'link{i + 1}')}",
               f"    type: {'prismatic' if prismatic else 'revolute'}",
               f"    a: {_n(lk.a)}", f"    alpha: {_n(lk.alpha)}", f"    d: {_n(d)}",
               f"    theta: {_n(theta)}", *(["    flip: true"] if lk.isflip else []),
               f"    mass: {_n(lk.m)}",
               f"    com: {_vec(np.asarray(lk.r, dtype=float).ravel())}",
               "    inertia: {" + ", ".join(f"{k}: {_n(inertia[a, b])}" for k, (a, b) in (
                   ("ixx", (0, 0)), ("iyy", (1, 1)), ("izz", (2, 2)), ("ixy", (0, 1)),
                   ("ixz", (0, 2)), ("iyz", (1, 2)))) + "}",
               f"    armature: {_n(lk.Jm * G * G)}",
               f"    friction: {{viscous: {_n(lk.B * G * G)}, coulomb: {_n(G * abs(tc[0]))}}}"]
        if lk.qlim is not None and all(math.isfinite(x) for x in lk.qlim) and \
                lk.qlim[0] < lk.qlim[1]:
            row.append(f"    limits: {{lower: {_n(lk.qlim[0])}, upper: {_n(lk.qlim[1])}}}")
        lines += row
    return "\n".join(lines) + "\n"


def toolbox_dynamics(robot: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
                     ) -> dict[str, np.ndarray]:
    """The toolbox's ``inertia`` M, ``coriolis`` C, ``gravload`` G, ``friction`` and
    ``rne`` (u = M qdd + C qd + G - friction(qd), with friction the force it exerts)
    at states (N, n)."""
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("M", "C", "G", "friction", "rne")}
    for qi, qdi, qddi in zip(q, qd, qdd):
        out["M"].append(robot.inertia(qi))
        out["C"].append(robot.coriolis(qi, qdi))
        out["G"].append(robot.gravload(qi))
        out["friction"].append(robot.friction(qdi))
        out["rne"].append(robot.rne(qi, qdi, qddi))
    return {k: np.array(v) for k, v in out.items()}
