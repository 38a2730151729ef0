"""Frames of a :class:`RobotDescription` as SymPy expressions of q.

URDF conventions: a joint's frame is its parent's frame moved by ``origin``
(translation ``xyz``, then the fixed-axis rotation ``rpy``: R = Rz(y) Ry(p) Rx(r));
the child link's frame is the joint frame moved by the joint (rotation about
``axis`` by q, or translation along it by q). The numeric rotation is
:func:`ctcgen.core.spatial.rpy_matrix`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..core.spatial import SNAP, rpy_matrix
from ..description.robot import WORLD, Joint, RobotDescription


def number(x: float) -> sp.Expr:
    """A float as a SymPy number, snapped to exact 0, 1 or -1 when within SNAP."""
    for exact in (0, 1, -1):
        if abs(x - exact) <= SNAP:
            return sp.Integer(exact)
    return sp.Float(x, 17)


def to_sympy(a: np.ndarray) -> sp.Matrix:
    return sp.Matrix(a.shape[0], a.shape[1] if a.ndim > 1 else 1,
                     [number(float(v)) for v in a.flatten()])


def axis_rotation(axis: sp.Matrix, angle: sp.Expr) -> sp.Matrix:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    k = sp.Matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return sp.eye(3) + sp.sin(angle) * k + (1 - sp.cos(angle)) * (k * k)


@dataclass(frozen=True)
class Frames:
    """World pose of each link and joint axis, as expressions of the symbols ``q``."""

    q: tuple[sp.Symbol, ...]
    rotation: dict[str, sp.Matrix]  # link -> world rotation R (3x3)
    position: dict[str, sp.Matrix]  # link -> world position of its origin (3x1)
    axis_world: dict[str, sp.Matrix]  # actuated joint -> unit axis in world (3x1)
    ancestors: dict[str, tuple[Joint, ...]]  # link -> actuated joints from root to link


def frames(desc: RobotDescription, q: tuple[sp.Symbol, ...]) -> Frames:
    """Forward kinematics of every link of ``desc``."""
    rotation = {WORLD: sp.eye(3), desc.root: sp.eye(3)}
    position = {WORLD: sp.zeros(3, 1), desc.root: sp.zeros(3, 1)}
    ancestors: dict[str, tuple[Joint, ...]] = {WORLD: (), desc.root: ()}
    axis_world: dict[str, sp.Matrix] = {}
    for j in desc.joints:  # tree order: the parent is always done first
        R_p, p_p = rotation[j.parent], position[j.parent]
        R_o = to_sympy(rpy_matrix(j.rpy))
        R_joint = R_p * R_o
        p_joint = p_p + R_p * to_sympy(np.array(j.xyz))
        axis = to_sympy(np.array(j.axis))
        chain = ancestors[j.parent]
        if j.type == "revolute":
            R_c, p_c = R_joint * axis_rotation(axis, q[j.index]), p_joint
        elif j.type == "prismatic":
            R_c, p_c = R_joint, p_joint + R_joint * axis * q[j.index]
        else:
            R_c, p_c = R_joint, p_joint
        if j.type != "fixed":
            axis_world[j.name] = R_joint * axis
            chain = (*chain, j)
        rotation[j.child], position[j.child], ancestors[j.child] = R_c, p_c, chain
    return Frames(q, rotation, position, axis_world, ancestors)
