"""Recursive formulations built directly in CasADi SX: the fast kernels.

- inverse dynamics, gravity, C qd + G and the control law: recursive Newton-Euler
  (body-frame 3-vectors; base acceleration -g carries gravity);
- M: composite-rigid-body algorithm, each entry computed once and mirrored;
- C: the Christoffel-consistent Coriolis matrix, C = (Mdot + J - J^T) / 2 with
  J = d(M qd)/dq, by CasADi's algorithmic differentiation of the CRBA mass matrix.

Fixed joints are merged first: each actuated joint moves one rigid body, the union
of the links attached to its child by fixed joints, with mass, centre of mass and
inertia composed exactly (parallel-axis theorem); the fixed transforms are folded
into the joint origins. Numbers that are exactly 0 or +-1 (axis-aligned joints,
zero inertia products) are folded away by CasADi's SX simplification.

This module is cross-checked against the SymPy Lagrangian (``dynamics.py``) and
Pinocchio by the tests; never the other way round.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .description import WORLD, RobotDescription
from .kinematics import SNAP, rpy_matrix
from .lowering import KernelSet, make_kernels


@dataclass(frozen=True)
class Body:
    """The rigid body moved by actuated joint ``index`` (frames: the child link's)."""

    index: int
    parent: int  # index of the parent body, -1 for the fixed base
    kind: str  # revolute | prismatic
    rotation: np.ndarray  # origin rotation E: parent-body coordinates of the joint frame
    translation: np.ndarray  # joint origin in parent-body coordinates
    axis: np.ndarray  # unit axis in the joint (= child) frame
    mass: float
    com: np.ndarray  # in the body frame
    inertia: np.ndarray  # about the COM, body frame


def _snap(a: np.ndarray) -> np.ndarray:
    out = a.copy()
    for exact in (0.0, 1.0, -1.0):
        out[np.abs(out - exact) <= SNAP] = exact
    return out


def merged_bodies(desc: RobotDescription) -> list[Body]:
    """One :class:`Body` per actuated joint, in q order, with fixed joints merged."""
    # pose of every link relative to the frame of the body it belongs to
    owner: dict[str, int] = {WORLD: -1, desc.root: -1}
    pose: dict[str, tuple[np.ndarray, np.ndarray]] = {WORLD: (np.eye(3), np.zeros(3)),
                                                       desc.root: (np.eye(3), np.zeros(3))}
    joint_of: dict[int, tuple] = {}
    for j in desc.joints:  # tree order
        R_p, p_p = pose[j.parent]
        E = _snap(rpy_matrix(j.rpy))
        R_o, p_o = _snap(R_p @ E), p_p + R_p @ np.array(j.xyz)
        if j.type == "fixed":
            owner[j.child] = owner[j.parent]
            pose[j.child] = (R_o, p_o)
        else:
            owner[j.child] = j.index
            pose[j.child] = (np.eye(3), np.zeros(3))
            joint_of[j.index] = (owner[j.parent], j.type, R_o, p_o, np.array(j.axis))
    mass = {i: 0.0 for i in joint_of}
    first = {i: np.zeros(3) for i in joint_of}
    inertia_o = {i: np.zeros((3, 3)) for i in joint_of}  # about the body origin
    for lk in desc.links:
        i = owner.get(lk.name, -1)
        if i < 0 or lk.mass == 0.0:
            continue
        R, p = pose[lk.name]
        c = p + R @ np.array(lk.com)
        Ic = R @ lk.inertia_matrix() @ R.T
        mass[i] += lk.mass
        first[i] += lk.mass * c
        inertia_o[i] += Ic + lk.mass * (c @ c * np.eye(3) - np.outer(c, c))
    bodies = []
    for i in sorted(joint_of):
        parent, kind, R_o, p_o, axis = joint_of[i]
        m = mass[i]
        com = first[i] / m if m > 0 else np.zeros(3)
        Ic = inertia_o[i] - m * (com @ com * np.eye(3) - np.outer(com, com))
        bodies.append(Body(i, parent, kind, R_o, p_o, _snap(axis), m, com,
                           0.5 * (Ic + Ic.T)))
    return bodies


def _const(a: np.ndarray) -> ca.SX:
    return ca.SX(ca.DM(a.tolist() if a.ndim == 2 else [[x] for x in a.tolist()]))


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def _rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues' rotation about a constant unit axis; exact zeros fold away."""
    k = _const(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                         [-axis[1], axis[0], 0]]))
    return ca.SX.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * ca.mtimes(k, k)


class Model:
    """The numeric tree of bodies with SX helpers for the recursions."""

    def __init__(self, desc: RobotDescription):
        self.desc = desc
        self.bodies = merged_bodies(desc)
        self.nq = desc.nq
        self.gravity = np.array(desc.gravity)

    def transforms(self, q: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
        """Per body: (R, p) with x_parent = R x_child + p."""
        out = []
        for b in self.bodies:
            E = _const(b.rotation)
            if b.kind == "revolute":
                R = ca.mtimes(E, _rotation(b.axis, q[b.index]))
                p = _const(b.translation)
            else:
                R = E
                p = _const(b.translation) + ca.mtimes(E, _const(b.axis)) * q[b.index]
            out.append((R, p))
        return out

    def rnea(self, q: ca.SX, qd: ca.SX | None, qdd: ca.SX | None,
             gravity: bool = True) -> ca.SX:
        """Rigid-body efforts M qdd + C qd + G (no friction, no armature)."""
        X = self.transforms(q)
        zero = ca.SX.zeros(3, 1)
        w, dw, acc, F, N = {}, {}, {}, {}, {}
        base_acc = _const(-self.gravity) if gravity else zero
        for b in self.bodies:
            R, p = X[b.index]
            a = _const(b.axis)
            if b.parent < 0:
                w_p, dw_p, acc_p = zero, zero, base_acc
            else:
                w_p, dw_p, acc_p = w[b.parent], dw[b.parent], acc[b.parent]
            Rt = R.T
            acc_o = acc_p + _cross(dw_p, p) + _cross(w_p, _cross(w_p, p))
            wi = ca.mtimes(Rt, w_p)
            dwi = ca.mtimes(Rt, dw_p)
            ai = ca.mtimes(Rt, acc_o)
            rate = qd[b.index] if qd is not None else 0
            acc_q = qdd[b.index] if qdd is not None else 0
            if b.kind == "revolute":
                if qd is not None:
                    dwi = dwi + _cross(wi, a * rate)
                    wi = wi + a * rate
                if qdd is not None:
                    dwi = dwi + a * acc_q
            else:
                if qd is not None:
                    ai = ai + 2 * _cross(wi, a * rate)
                if qdd is not None:
                    ai = ai + a * acc_q
            w[b.index], dw[b.index], acc[b.index] = wi, dwi, ai
            c, m, Ic = _const(b.com), b.mass, _const(b.inertia)
            ac = ai + _cross(dwi, c) + _cross(wi, _cross(wi, c))
            f = m * ac
            F[b.index] = f
            N[b.index] = ca.mtimes(Ic, dwi) + _cross(wi, ca.mtimes(Ic, wi)) + _cross(c, f)
        tau = [ca.SX(0)] * self.nq
        for b in reversed(self.bodies):
            a = _const(b.axis)
            f, n = F[b.index], N[b.index]
            tau[b.index] = ca.dot(a, n) if b.kind == "revolute" else ca.dot(a, f)
            if b.parent >= 0:
                R, p = X[b.index]
                fp = ca.mtimes(R, f)
                F[b.parent] = F[b.parent] + fp
                N[b.parent] = N[b.parent] + ca.mtimes(R, n) + _cross(p, fp)
        return ca.vertcat(*tau)

    def crba(self, q: ca.SX) -> ca.SX:
        """Mass matrix of the rigid bodies (no armature), by composite inertias."""
        X = self.transforms(q)
        n = self.nq
        m = {b.index: b.mass for b in self.bodies}
        h = {b.index: _const(b.mass * b.com) for b in self.bodies}
        c = {b.index: b.com for b in self.bodies}
        J = {b.index: _const(b.inertia + b.mass * (c[b.index] @ c[b.index] * np.eye(3)
                                                   - np.outer(c[b.index], c[b.index])))
             for b in self.bodies}
        for b in reversed(self.bodies):  # composite inertias, leaves first
            if b.parent < 0:
                continue
            R, p = X[b.index]
            hp = ca.mtimes(R, h[b.index])
            Jp = ca.mtimes(ca.mtimes(R, J[b.index]), R.T)
            mi = m[b.index]
            shift = (mi * (ca.dot(p, p) * ca.SX.eye(3) - ca.mtimes(p, p.T))
                     + 2 * ca.dot(p, hp) * ca.SX.eye(3) - ca.mtimes(p, hp.T)
                     - ca.mtimes(hp, p.T))
            m[b.parent] = m[b.parent] + mi
            h[b.parent] = h[b.parent] + hp + mi * p
            J[b.parent] = J[b.parent] + Jp + shift
        M = ca.SX(n, n)
        by_index = {b.index: b for b in self.bodies}
        for b in self.bodies:
            a = _const(b.axis)
            i = b.index
            if b.kind == "revolute":  # F = I^C S: moment about the origin, force
                nF, fF = ca.mtimes(J[i], a), -_cross(h[i], a)
            else:
                nF, fF = _cross(h[i], a), m[i] * a
            M[i, i] = ca.dot(a, nF) if b.kind == "revolute" else ca.dot(a, fF)
            j = i
            while by_index[j].parent >= 0:
                R, p = X[j]
                fF = ca.mtimes(R, fF)
                nF = ca.mtimes(R, nF) + _cross(p, fF)
                j = by_index[j].parent
                bj = by_index[j]
                aj = _const(bj.axis)
                M[i, j] = ca.dot(aj, nF) if bj.kind == "revolute" else ca.dot(aj, fF)
                M[j, i] = M[i, j]
        return M


def recursive_kernels(desc: RobotDescription, prefix: str | None = None) -> KernelSet:
    """Kernels from the recursive formulations (see the module docstring)."""
    model = Model(desc)
    n = desc.nq
    joints = desc.actuated
    armature = np.array([j.armature for j in joints])
    viscous = np.array([j.viscous for j in joints])
    coulomb = np.array([j.coulomb for j in joints])

    def build(sym: dict[str, ca.SX]) -> dict[str, ca.SX]:
        from .control import auxiliary_input

        q, qd = sym["q"], sym["qd"]
        M = model.crba(q) + ca.diag(_const(armature))
        u_f = -(_const(viscous) * qd + _const(coulomb) * ca.sign(qd))
        G = model.rnea(q, None, None)
        bias = model.rnea(q, qd, None)  # C qd + G
        Mqd = ca.mtimes(M, qd)
        Jac = ca.jacobian(Mqd, q)
        Mdot = ca.jtimes(M, q, qd)
        C = 0.5 * (Mdot + Jac - Jac.T)
        h = bias - u_f
        v = auxiliary_input(sym["kp"], sym["kv"], q, qd, sym["q_ref"], sym["qd_ref"],
                            sym["qdd_ref"])
        arm = _const(armature)
        u = model.rnea(q, qd, sym["qdd"]) + arm * sym["qdd"] - u_f
        u_ct = model.rnea(q, qd, v) + arm * v - u_f
        return {"M": M, "C": C, "G": G, "u_f": u_f, "h": h, "u": u, "u_ct": u_ct}

    return make_kernels(n, build, prefix or desc.name, "recursive")
