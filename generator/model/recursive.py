"""Recursive formulations built directly in CasADi SX: the fast kernels.

- inverse dynamics, gravity, C qd + G and the control law: recursive Newton-Euler
  (body-frame 3-vectors; base acceleration -g carries gravity);
- M: composite-rigid-body algorithm, each entry computed once and mirrored;
- C: the Christoffel-consistent Coriolis matrix, by the cheapest of five exact routes
  (see :func:`coriolis_routes`): AD of the CRBA mass matrix, the same with the
  Jacobian of M qd in closed form, half the velocity Jacobian of the Newton-Euler
  bias, the recursion of Echeandia and Wensing (2021) behind
  pinocchio.computeCoriolisMatrix, or half the analytic d tau/d qd in body-local
  frames (:func:`coriolis_local`);
- d tau/dq and d tau/dqd: the analytic first-order derivatives of Newton-Euler in
  body-local spatial algebra (:func:`rnea_derivatives`, IDSVA's identities), one route
  of the derivative kernels (``ctcgen.codegen.functions``);
- both body-local recursions also on other frames (:func:`local_frames`): the bodies'
  origins moved along their joint axes (:func:`along_axes`) and the pairs of a body
  and an ancestor met half-way (:class:`_Carry`), chosen by count.

Fixed joints are merged first: each actuated joint moves one rigid body, the union
of the links attached to its child by fixed joints, with mass, centre of mass and
inertia composed exactly (parallel-axis theorem); the fixed transforms are folded
into the joint origins. Numbers that are exactly 0 or +-1 (axis-aligned joints,
zero inertia products) are folded away by CasADi's SX simplification.

As in Pinocchio, the model and the algorithms are apart: :class:`Model` is a frozen
value (the merged bodies, nq, gravity and one CRBA option, decided once by
:meth:`Model.of`), and :func:`transforms`, :func:`rnea`, :func:`composite_inertias`,
:func:`crba`, :func:`momentum_jacobian`, :func:`coriolis`, :func:`coriolis_local`,
:func:`coriolis_routes`,
:func:`cheapest_coriolis` and :func:`rnea_derivatives` are free functions of it that build
SX and keep nothing.
:class:`RecursiveFormulation` adds armature and friction and is the
:class:`~ctcgen.model.formulation.Formulation` that :func:`recursive_kernels` lowers.

This module is cross-checked against the SymPy Lagrangian (``dynamics.py``) and
Pinocchio by the tests; never the other way round.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any, TypeAlias, TypeVar

import casadi as ca
import numpy as np

from ..core.spatial import SNAP, dot, matmul, rpy_matrix
from ..description.robot import WORLD, Joint, RobotDescription
from .formulation import Route, ancestors, cheapest, count_operations, evaluate_states
from .parameters import (
    SEED,
    STATES,
    BaseParameters,
    Layout,
    base_map,
    parameter_names,
    sample_states,
)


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
    link: str = ""  # the joint's child link: the body's frame and name
    joint: str = ""  # the actuated joint's name
    lower: float = -np.inf  # the joint's position limits [rad or m]
    upper: float = np.inf


_UPPER = [(r, c) for r in range(3) for c in range(r, 3)]

#: A spatial inertia: (mass, first moment h = m c, inertia about the origin).
SpatialInertia: TypeAlias = tuple[float | ca.SX, ca.SX, ca.SX]
_T = TypeVar("_T")


def _snap(a: np.ndarray) -> np.ndarray:
    out = a.copy()
    for exact in (0.0, 1.0, -1.0):
        out[np.abs(out - exact) <= SNAP] = exact
    return out


def link_frames(desc: RobotDescription) -> dict[str, tuple[int, np.ndarray, np.ndarray]]:
    """Per link (and the world): the index of the body it belongs to (-1: fixed to the
    base) and its frame in that body's frame, (R (3, 3), p (3,)): x_body = R x_link + p
    (the identity for a joint's child link; fixed joints' origins composed)."""
    owner, pose, _, _ = _tree(desc)
    return {name: (owner[name], *pose[name]) for name in pose}


def _tree(desc: RobotDescription) -> tuple[dict[str, int],
                                           dict[str, tuple[np.ndarray, np.ndarray]],
                                           dict[int, tuple[int, str, np.ndarray, np.ndarray,
                                                           np.ndarray]],
                                           dict[int, Joint]]:
    """The owner body and pose of every link, and each actuated joint's (parent body,
    kind, origin rotation, origin translation, axis) and joint, for
    :func:`merged_bodies`."""
    # pose of every link relative to the frame of the body it belongs to
    owner: dict[str, int] = {WORLD: -1, desc.root: -1}
    pose: dict[str, tuple[np.ndarray, np.ndarray]] = {WORLD: (np.eye(3), np.zeros(3)),
                                                       desc.root: (np.eye(3), np.zeros(3))}
    # per body: (parent body, kind, origin rotation, origin translation, axis)
    joint_of: dict[int, tuple[int, str, np.ndarray, np.ndarray, np.ndarray]] = {}
    named: dict[int, Joint] = {}
    for j in desc.joints:  # tree order
        R_p, p_p = pose[j.parent]
        E = _snap(rpy_matrix(j.rpy))
        R_o, p_o = _snap(matmul(R_p, E)), p_p + matmul(R_p, np.array(j.xyz))
        if j.type == "fixed":
            owner[j.child] = owner[j.parent]
            pose[j.child] = (R_o, p_o)
        else:
            owner[j.child] = j.index
            pose[j.child] = (np.eye(3), np.zeros(3))
            joint_of[j.index] = (owner[j.parent], j.type, R_o, p_o, np.array(j.axis))
            named[j.index] = j
    return owner, pose, joint_of, named


def merged_bodies(desc: RobotDescription) -> list[Body]:
    """One :class:`Body` per actuated joint, in q order, with fixed joints merged."""
    owner, pose, joint_of, named = _tree(desc)
    mass = dict.fromkeys(joint_of, 0.0)
    first = {i: np.zeros(3) for i in joint_of}
    inertia_o = {i: np.zeros((3, 3)) for i in joint_of}  # about the body origin
    for lk in desc.links:
        i = owner.get(lk.name, -1)
        if i < 0 or lk.mass == 0.0:
            continue
        R, p = pose[lk.name]
        c = p + matmul(R, np.array(lk.com))
        Ic = matmul(matmul(R, lk.inertia_matrix()), R.T)
        mass[i] += lk.mass
        first[i] += lk.mass * c
        inertia_o[i] += Ic + lk.mass * (dot(c, c) * np.eye(3) - np.outer(c, c))
    bodies = []
    for i in sorted(joint_of):
        parent, kind, R_o, p_o, axis = joint_of[i]
        m = mass[i]
        com = first[i] / m if m > 0 else np.zeros(3)
        Ic = inertia_o[i] - m * (dot(com, com) * np.eye(3) - np.outer(com, com))
        j = named[i]
        bodies.append(Body(i, parent, kind, R_o, p_o, _snap(axis), m, com,
                           0.5 * (Ic + Ic.T), j.child, j.name, j.lower, j.upper))
    return bodies


def _const(a: np.ndarray) -> ca.SX:
    return ca.SX(ca.DM(a.tolist() if a.ndim == 2 else [[x] for x in a.tolist()]))


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    """a x b of 3-vectors: CasADi's ``cross``, which builds (a1 b2 - a2 b1, a2 b0 - a0 b2,
    a0 b1 - a1 b0), the same nodes as writing it out here, in one call instead of
    sixteen (the recursions make tens of thousands)."""
    return ca.cross(a, b)


def _rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rotation by ``angle`` about a constant unit axis: written out for axes along
    +-x, +-y, +-z (no 1 - cos terms), Rodrigues' formula otherwise."""
    c, s = ca.cos(angle), ca.sin(angle)
    nonzero = np.flatnonzero(axis)
    if len(nonzero) == 1:
        k = int(nonzero[0])
        sign = float(axis[k])
        s = s if sign > 0 else -s
        a, b = [(1, 2), (2, 0), (0, 1)][k]  # the plane rotated about axis k
        R = ca.SX.eye(3)
        R[a, a], R[b, b], R[a, b], R[b, a] = c, c, -s, s
        return R
    K = _const(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                         [-axis[1], axis[0], 0]]))
    return ca.SX.eye(3) + s * K + (1 - c) * ca.mtimes(K, K)


def _spin(axis: np.ndarray, angle: ca.SX, J: ca.SX) -> ca.SX | None:
    """Rot J Rot^T for Rot = _rotation(axis, angle) and a symmetric J, written with
    double angles (each entry once, then mirrored); None unless the axis is +-x, +-y
    or +-z."""
    nonzero = np.flatnonzero(axis)
    if len(nonzero) != 1:
        return None
    k = int(nonzero[0])
    c, s = ca.cos(angle), ca.sin(angle)
    s = s if axis[k] > 0 else -s
    a, b = [(1, 2), (2, 0), (0, 1)][k]  # the plane rotated about axis k
    c2, s2 = c * c - s * s, 2 * c * s
    mean, half = 0.5 * (J[a, a] + J[b, b]), 0.5 * (J[a, a] - J[b, b])
    t = half * c2 - J[a, b] * s2
    out = ca.SX(3, 3)
    out[a, a], out[b, b], out[k, k] = mean + t, mean - t, J[k, k]
    out[a, b] = out[b, a] = half * s2 + J[a, b] * c2
    out[a, k] = out[k, a] = c * J[a, k] - s * J[b, k]
    out[b, k] = out[k, b] = s * J[a, k] + c * J[b, k]
    return out


@dataclass(frozen=True, eq=False)
class Model:
    """The numeric tree of bodies that the recursions below run on (Pinocchio's Model):
    a constant value, made once per description by :meth:`of`.

    ``bodies`` are the merged bodies in q order (:func:`merged_bodies`), ``gravity``
    the gravitational acceleration [m/s^2], shape (3,), in base coordinates. ``spin``:
    the CRBA rotates composite inertias by double angles (:func:`_spin`) where a joint
    axis is along x, y or z; whether that is cheaper depends on the robot's sparsity,
    so :meth:`of` counts both. Holds numpy arrays: compared by identity.
    """

    bodies: tuple[Body, ...]
    nq: int
    gravity: np.ndarray
    spin: bool
    #: With ``--params runtime``: the SX symbol of pi (13 nq), from which every body's
    #: spatial inertia is read (:func:`body_inertia`); None: the bodies' numbers, as
    #: literals.
    params: ca.SX | None = None

    @classmethod
    def of(cls, desc: RobotDescription, params: ca.SX | None = None) -> Model:
        """The model of ``desc``; ``spin`` is True where it gives the mass matrix
        fewer operations after CSE than without (each variant's CRBA built once).
        ``params``: pi's symbol, for kernels that read the parameters at run time."""
        bodies, gravity = tuple(merged_bodies(desc)), np.array(desc.gravity)
        variants = {spin: cls(bodies, desc.nq, gravity, spin, params) for spin in (True, False)}
        q = ca.SX.sym("q", desc.nq)
        ins = [q] if params is None else [q, params]
        counts = {spin: count_operations(ca.Function("M", ins, ca.cse([crba(model, q)])))
                  for spin, model in variants.items()}
        return variants[counts[True] < counts[False]]


def transforms(model: Model, q: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
    """Per body: (R, p) with x_parent = R x_child + p."""
    out = []
    for b in model.bodies:
        E = _const(b.rotation)
        if b.kind == "revolute":
            R = ca.mtimes(E, _rotation(b.axis, q[b.index]))
            p = _const(b.translation)
        else:
            R = E
            p = _const(b.translation) + ca.mtimes(E, _const(b.axis)) * q[b.index]
        out.append((R, p))
    return out


def motions(model: Model, q: ca.SX, qd: ca.SX | None, qdd: ca.SX | None,
            gravity: bool, X: list[tuple[ca.SX, ca.SX]],
            inherited: dict[int, tuple[ca.SX, ca.SX, ca.SX]] | None = None) -> tuple[
                dict[int, ca.SX], dict[int, ca.SX], dict[int, ca.SX]]:
    """The forward pass of Newton-Euler: per body, its angular velocity w, angular
    acceleration dw and origin acceleration a (base acceleration -g with ``gravity``),
    in its own frame. ``qd`` or ``qdd`` None means zero; ``X`` = :func:`transforms`.
    ``inherited``, if given, receives per body the (w, dw, a) its origin has from the
    parent's motion alone (in its frame, before its own joint's terms)."""
    zero = ca.SX.zeros(3, 1)
    w: dict[int, ca.SX] = {}
    dw: dict[int, ca.SX] = {}
    acc: dict[int, ca.SX] = {}
    base_acc = _const(-model.gravity) if gravity else zero
    for b in model.bodies:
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
        if inherited is not None:
            inherited[b.index] = (wi, dwi, ai)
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
    return w, dw, acc


def rnea(model: Model, q: ca.SX, qd: ca.SX | None, qdd: ca.SX | None,
         gravity: bool = True) -> ca.SX:
    """Rigid-body efforts M qdd + C qd + G (no friction, no armature)."""
    X = transforms(model, q)
    w, dw, acc = motions(model, q, qd, qdd, gravity, X)
    return ca.vertcat(*_backward(model, X, w, dw, acc)[0])


def _backward(model: Model, X: list[tuple[ca.SX, ca.SX]], w: dict[int, ca.SX],
              dw: dict[int, ca.SX], acc: dict[int, ca.SX]) -> tuple[
                  list[ca.SX], dict[int, ca.SX], dict[int, ca.SX]]:
    """The backward pass of Newton-Euler on the motions of :func:`motions`: the efforts
    (a list of nq SX), and per body the moment N (about its origin) and force F that its
    subtree needs, in its frame."""
    N, F = _body_wrenches(model, w, dw, acc)
    tau = [ca.SX(0)] * model.nq
    for b in reversed(model.bodies):
        a = _const(b.axis)
        f, n = F[b.index], N[b.index]
        tau[b.index] = ca.dot(a, n) if b.kind == "revolute" else ca.dot(a, f)
        if b.parent >= 0:
            R, p = X[b.index]
            fp = ca.mtimes(R, f)
            F[b.parent] = F[b.parent] + fp
            N[b.parent] = N[b.parent] + ca.mtimes(R, n) + _cross(p, fp)
    return tau, N, F


def _body_wrenches(model: Model, w: dict[int, ca.SX], dw: dict[int, ca.SX],
                   acc: dict[int, ca.SX]) -> tuple[dict[int, ca.SX], dict[int, ca.SX]]:
    """Per body, the moment N (about its origin) and the force F that the body alone
    needs for the motions of :func:`motions`, in its frame (Newton-Euler)."""
    F: dict[int, ca.SX] = {}
    N: dict[int, ca.SX] = {}
    for b in model.bodies:
        wi, dwi, ai = w[b.index], dw[b.index], acc[b.index]
        if model.params is not None:  # pi at run time: f = m a + dw x h + w x (w x h),
            m_, h, Io = body_inertia(model, b)  # n = Io dw + w x (Io w) + h x a
            F[b.index] = m_ * ai + _cross(dwi, h) + _cross(wi, _cross(wi, h))
            N[b.index] = ca.mtimes(Io, dwi) + _cross(wi, ca.mtimes(Io, wi)) + _cross(h, ai)
            continue
        c, m, Ic = _const(b.com), b.mass, _const(b.inertia)
        ac = ai + _cross(dwi, c) + _cross(wi, _cross(wi, c))
        f = m * ac
        F[b.index] = f
        N[b.index] = ca.mtimes(Ic, dwi) + _cross(wi, ca.mtimes(Ic, wi)) + _cross(c, f)
    return N, F


def composite_inertias(model: Model, q: ca.SX,
                       X: list[tuple[ca.SX, ca.SX]]) -> dict[int, SpatialInertia]:
    """Per body, its subtree's spatial inertia in its own frame: (mass, first
    moment h = m c, inertia about the origin), leaves accumulated first."""
    own = {b.index: body_inertia(model, b) for b in model.bodies}
    m = {i: y[0] for i, y in own.items()}
    h = {i: y[1] for i, y in own.items()}
    J = {i: y[2] for i, y in own.items()}
    for b in reversed(model.bodies):  # composite inertias, leaves first
        if b.parent < 0:
            continue
        mi = m[b.index]
        hp = _inertia_to_parent(model, b, q, X, mi, h[b.index], J[b.index], J[b.parent])
        m[b.parent] = m[b.parent] + mi
        h[b.parent] = h[b.parent] + hp + mi * X[b.index][1]
    return {i: (m[i], h[i], J[i]) for i in m}


def _inertia_to_parent(model: Model, b: Body, q: ca.SX, X: list[tuple[ca.SX, ca.SX]],
                       mi: float | ca.SX, h: ca.SX, J: ca.SX, Jn: ca.SX) -> ca.SX:
    """Adds body ``b``'s (mass ``mi``, first moment ``h``, symmetric 3x3 ``J`` about its
    origin), moved to its parent's frame, to the parent's ``Jn`` (in place: each upper
    entry computed once, then mirrored; Rot J Rot^T by double angles where
    ``model.spin``); returns R h (the first moment is R h + mi p there)."""
    R, p = X[b.index]
    hp = ca.mtimes(R, h)
    spun = _spin(b.axis, q[b.index], J) if b.kind == "revolute" and model.spin else None
    if spun is None:
        T = ca.mtimes(R, J)
    else:  # R = E Rot(q): Rot J Rot^T by double angles, then E (.) E^T
        T, R = ca.mtimes(_const(b.rotation), spun), _const(b.rotation)
    pp, php = ca.dot(p, p), ca.dot(p, hp)
    for r, c_ in _UPPER:  # symmetric: each entry computed once, then mirrored
        shift = -mi * p[r] * p[c_] - p[r] * hp[c_] - hp[r] * p[c_]
        if r == c_:
            shift = shift + mi * pp + 2 * php
        Jn[r, c_] = Jn[r, c_] + ca.dot(T[r, :].T, R[c_, :].T) + shift
        Jn[c_, r] = Jn[r, c_]
    return hp


def crba(model: Model, q: ca.SX) -> ca.SX:
    """Mass matrix of the rigid bodies (no armature), by composite inertias."""
    X = transforms(model, q)
    n = model.nq
    composite = composite_inertias(model, q, X)
    M = ca.SX(n, n)
    by_index = {b.index: b for b in model.bodies}
    for b in model.bodies:
        a = _const(b.axis)
        i = b.index
        m, h, J = composite[i]
        if b.kind == "revolute":  # F = I^C S: moment about the origin, force
            nF, fF = ca.mtimes(J, a), -_cross(h, a)
        else:
            nF, fF = _cross(h, a), m * a
        M[i, i] = ca.dot(a, nF) if b.kind == "revolute" else ca.dot(a, fF)
        j = i
        while by_index[j].parent >= 0:
            nF, fF = _force_to_parent(X[j], (nF, fF))
            j = by_index[j].parent
            bj = by_index[j]
            aj = _const(bj.axis)
            M[i, j] = ca.dot(aj, nF) if bj.kind == "revolute" else ca.dot(aj, fF)
            M[j, i] = M[i, j]
    return M


def momentum_jacobian(model: Model, q: ca.SX, qd: ca.SX) -> ca.SX:
    """J = d(M qd)/dq in closed form, body-frame spatial algebra.

    M qd stacks S_i . H_i, with H_i the momentum of the subtree of body i, S_i
    the joint's motion subspace, Y_i the composite inertia, Sd_i = v_i x S_i:
    J_ij = (Y_i S_i) . Sd_j for j an ancestor of i or i itself (turning joint j
    moves the subtree rigidly and changes the velocities below it), and
    J_ij = S_i . (S_j x* H_j + Y_j Sd_j) for j in the subtree of i.
    """
    X = transforms(model, q)
    zero = ca.SX.zeros(3, 1)
    S: dict[int, tuple[ca.SX, ca.SX]] = {}
    V: dict[int, tuple[ca.SX, ca.SX]] = {}
    Sd: dict[int, tuple[ca.SX, ca.SX]] = {}
    H: dict[int, tuple[ca.SX, ca.SX]] = {}
    for b in model.bodies:  # velocities, leaves last
        R, p = X[b.index]
        a = _const(b.axis)
        s = (a, zero) if b.kind == "revolute" else (zero, a)
        w, v = zero, zero
        if b.parent >= 0:
            w_p, v_p = V[b.parent]
            w, v = ca.mtimes(R.T, w_p), ca.mtimes(R.T, v_p - _cross(p, w_p))
        V[b.index] = (w + s[0] * qd[b.index], v + s[1] * qd[b.index])
        S[b.index], Sd[b.index] = s, _motion_cross(V[b.index], s)
        H[b.index] = _inertia_action(body_inertia(model, b), V[b.index])
    for b in reversed(model.bodies):  # subtree momenta, leaves first
        if b.parent >= 0:
            n_p, f_p = _force_to_parent(X[b.index], H[b.index])
            H[b.parent] = (H[b.parent][0] + n_p, H[b.parent][1] + f_p)
    composite = composite_inertias(model, q, X)
    parent = {b.index: b.parent for b in model.bodies}
    J = ca.SX(model.nq, model.nq)
    for i in parent:
        a_i = _inertia_action(composite[i], S[i])
        n_h, f_h = _force_cross(S[i], H[i])
        n_d, f_d = _inertia_action(composite[i], Sd[i])
        k_i = (n_h + n_d, f_h + f_d)
        J[i, i] = _pair(Sd[i], a_i)
        j = i
        while parent[j] >= 0:  # carry both forces up to each ancestor's frame
            a_i, k_i = _force_to_parent(X[j], a_i), _force_to_parent(X[j], k_i)
            j = parent[j]
            J[i, j] = _pair(Sd[j], a_i)
            J[j, i] = _pair(S[j], k_i)
    return J


# ------------------------------------------------------- forward dynamics by the ABA

#: An articulated-body inertia in a body's frame, the symmetric 6x6 [[A, B], [B^T, C]]
#: as its three 3x3 blocks (A and C symmetric): a spatial acceleration (dw, a) needs the
#: force (A dw + B a, B^T dw + C a). A rigid body's is (Io, [h x], m 1).
ArticulatedInertia: TypeAlias = tuple[ca.SX, ca.SX, ca.SX]


def aba(model: Model, q: ca.SX, qd: ca.SX, u: ca.SX,
        armature: np.ndarray | ca.SX | None = None) -> tuple[ca.SX, ca.SX]:
    """(qdd, D), each (nq, 1): the joint accelerations of the rigid bodies under the
    efforts ``u`` (gravity included), M qdd = u - rnea(q, qd, 0) with M the CRBA's plus
    diag(``armature``) (literals, (nq,), or an SX column; None: none), by Featherstone's
    articulated-body algorithm in body-local frames; the same quantity as pinocchio.aba.
    D_i = S_i . I^A_i S_i + armature_i, the pivots of M (all > 0 exactly when M is
    positive definite; a NaN input gives NaN): what the C checks.

    Three passes. Out from the base: the Newton-Euler motions at qdd = 0 (:func:`motions`,
    gravity as the base's acceleration -g) and each body's wrench for them
    (:func:`_body_wrenches`), the bias p_i. In from the leaves: U_i = I^A_i S_i, D_i,
    u_i = u_i - S_i . p^A_i, then I^a = I^A - U U^T / D and p^a = p^A + U u_i / D carried
    to the parent (:func:`_articulated_to_parent`, the force transform). Out again: the
    accelerations a_i = X_i a_parent + S_i qdd_i relative to those at qdd = 0 (zero at
    the base), qdd_i = (u_i - U_i . X_i a_parent) / D_i. The bias is Newton-Euler's, so the
    velocity-product terms I^a c of the textbook's pass are not needed.

    Exploited: the motion subspaces are constant unit axes (U_i is a column of I^A_i, D_i
    one entry); an axis along x, y or z turns by double angles (:func:`_turn`); where a
    joint has no armature and its axis is along x, y or z, I^a S = U - U D / D vanishes
    exactly, so that row and column of I^a are written as 0 (the roundoff left there by
    the subtraction is not carried up); the joints' origin
    rotations are snapped (signed permutations fold away). Exact to roundoff; checked
    against the CRBA, its Cholesky solve and SymPy by the tests."""
    X = transforms(model, q)
    zero = ca.SX.zeros(3, 1)
    w, dw, acc = motions(model, q, qd, None, True, X)
    N, F = _body_wrenches(model, w, dw, acc)
    n = model.nq
    extra: list[Any] = [0.0] * n if armature is None else \
        [armature[i] for i in range(n)]
    S: dict[int, tuple[ca.SX, ca.SX]] = {}
    inertia: dict[int, ArticulatedInertia] = {}
    bias: dict[int, tuple[ca.SX, ca.SX]] = {}
    for b in model.bodies:
        i = b.index
        axis = _const(b.axis)
        S[i] = (axis, zero) if b.kind == "revolute" else (zero, axis)
        mass, h, Io = body_inertia(model, b)
        inertia[i] = (Io, _skew(h), mass * ca.SX.eye(3))
        bias[i] = (N[i], F[i])
    U: dict[int, tuple[ca.SX, ca.SX]] = {}
    D: dict[int, ca.SX] = {}
    left: dict[int, ca.SX] = {}  # u_i - S_i . p^A_i
    for b in reversed(model.bodies):  # leaves first
        i = b.index
        U[i] = _articulated_action(inertia[i], S[i])
        D[i] = _pair(S[i], U[i]) + extra[i]
        left[i] = u[i] - _pair(S[i], bias[i])
        if b.parent < 0:
            continue
        ud = (U[i][0] / D[i], U[i][1] / D[i])
        Ia = _project(inertia[i], U[i], ud)
        aligned = np.flatnonzero(b.axis)
        if len(aligned) == 1 and isinstance(extra[i], float) and extra[i] == 0.0:
            _zero_axis(Ia, int(aligned[0]), b.kind)
        pa = (bias[i][0] + ud[0] * left[i], bias[i][1] + ud[1] * left[i])
        up = _articulated_to_parent(b, q, X[i], Ia)
        k = b.parent
        inertia[k] = (inertia[k][0] + up[0], inertia[k][1] + up[1], inertia[k][2] + up[2])
        bias[k] = _add(bias[k], _force_to_parent(X[i], pa))
    qdd: list[ca.SX] = [ca.SX(0)] * n
    rel: dict[int, tuple[ca.SX, ca.SX]] = {}  # accelerations less those at qdd = 0
    for b in model.bodies:  # out from the base
        i = b.index
        if b.parent < 0:
            qdd[i] = left[i] / D[i]
            rel[i] = (S[i][0] * qdd[i], S[i][1] * qdd[i])
            continue
        R, p = X[i]
        dw_p, a_p = rel[b.parent]
        a_in = (ca.mtimes(R.T, dw_p), ca.mtimes(R.T, a_p - _cross(p, dw_p)))
        qdd[i] = (left[i] - _pair(U[i], a_in)) / D[i]
        rel[i] = (a_in[0] + S[i][0] * qdd[i], a_in[1] + S[i][1] * qdd[i])
    return ca.vertcat(*qdd), ca.vertcat(*[D[i] for i in range(n)])


def _articulated_action(Y: ArticulatedInertia, m: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """The force Y m of an articulated inertia and a motion (w, v)."""
    A, B, C = Y
    return ca.mtimes(A, m[0]) + ca.mtimes(B, m[1]), ca.mtimes(B.T, m[0]) + ca.mtimes(C, m[1])


def _project(Y: ArticulatedInertia, U: tuple[ca.SX, ca.SX],
             ud: tuple[ca.SX, ca.SX]) -> ArticulatedInertia:
    """I^a = Y - ud U^T, ud = U / D (each entry of the symmetric blocks once, then
    mirrored)."""
    A, B, C = Y
    Aa, Ba, Ca = ca.SX(3, 3), ca.SX(3, 3), ca.SX(3, 3)
    for r, c in _UPPER:
        Aa[r, c] = Aa[c, r] = A[r, c] - ud[0][r] * U[0][c]
        Ca[r, c] = Ca[c, r] = C[r, c] - ud[1][r] * U[1][c]
    for r in range(3):
        for c in range(3):
            Ba[r, c] = B[r, c] - ud[0][r] * U[1][c]
    return Aa, Ba, Ca


def _zero_axis(Y: ArticulatedInertia, k: int, kind: str) -> None:
    """Sets, in place, the row and column of I^a along a joint's axis e_k to 0 (I^a S = 0
    for S = (e_k, 0), revolute, or (0, e_k), prismatic)."""
    A, B, C = Y
    for j in range(3):
        if kind == "revolute":
            A[k, j] = A[j, k] = 0
            B[k, j] = 0
        else:
            C[k, j] = C[j, k] = 0
            B[j, k] = 0


def _rotate_symmetric(R: ca.SX, A: ca.SX) -> ca.SX:
    """R A R^T for a symmetric A (each entry once, then mirrored)."""
    T = ca.mtimes(R, A)
    out = ca.SX(3, 3)
    for r, c in _UPPER:
        out[r, c] = out[c, r] = ca.dot(T[r, :].T, R[c, :].T)
    return out


def _turn(axis: np.ndarray, angle: ca.SX, Y: ArticulatedInertia
          ) -> ArticulatedInertia | None:
    """Rot Y Rot^T, block by block, for Rot = _rotation(axis, angle): in the plane turned
    about the axis, a symmetric block's mean and difference of the diagonal and its
    off-diagonal entry, and the other block's symmetric and antisymmetric parts, by
    double angles (the antisymmetric part unchanged), the halves of cos 2 angle and
    sin 2 angle shared by the three blocks; None unless the axis is +-x, +-y or +-z."""
    nonzero = np.flatnonzero(axis)
    if len(nonzero) != 1:
        return None
    k = int(nonzero[0])
    c, s = ca.cos(angle), ca.sin(angle)
    s = s if axis[k] > 0 else -s
    a, b = [(1, 2), (2, 0), (0, 1)][k]  # the plane rotated about axis k
    c2 = c * c - s * s
    ch, sh = 0.5 * c2, c * s  # cos 2 angle / 2, sin 2 angle / 2
    s2 = sh + sh

    def symmetric(J: ca.SX) -> ca.SX:
        out = ca.SX(3, 3)
        t, mean = (J[a, a] - J[b, b]) * ch - J[a, b] * s2, 0.5 * (J[a, a] + J[b, b])
        out[a, a], out[b, b], out[k, k] = mean + t, mean - t, J[k, k]
        out[a, b] = out[b, a] = (J[a, a] - J[b, b]) * sh + J[a, b] * c2
        out[a, k] = out[k, a] = c * J[a, k] - s * J[b, k]
        out[b, k] = out[k, b] = s * J[a, k] + c * J[b, k]
        return out

    A, B, C = Y
    out = ca.SX(3, 3)
    out[k, k] = B[k, k]
    out[a, k], out[b, k] = c * B[a, k] - s * B[b, k], s * B[a, k] + c * B[b, k]
    out[k, a], out[k, b] = c * B[k, a] - s * B[k, b], s * B[k, a] + c * B[k, b]
    half, sym = B[a, a] - B[b, b], B[a, b] + B[b, a]
    t, o = half * ch - sym * sh, half * sh + sym * ch
    mean, anti = 0.5 * (B[a, a] + B[b, b]), 0.5 * (B[b, a] - B[a, b])
    out[a, a], out[b, b] = mean + t, mean - t
    out[a, b], out[b, a] = o - anti, o + anti
    return symmetric(A), out, symmetric(C)


def _articulated_to_parent(b: Body, q: ca.SX, X: tuple[ca.SX, ca.SX],
                           Y: ArticulatedInertia) -> ArticulatedInertia:
    """Body ``b``'s articulated inertia ``Y`` in its parent's frame, X^* Y X^-1 for
    X = (R, p): rotated (about the joint axis by double angles where it is along x, y
    or z, then by the constant origin rotation), then shifted by p: with P = [p x],
    A - B P + P B^T - P C P, B + P C, C."""
    A, B, C = Y
    R, p = X
    spun = _turn(b.axis, q[b.index], Y) if b.kind == "revolute" else None
    if spun is not None:
        E = _const(b.rotation)  # R = E Rot(q)
        A1, B1, C1 = (_rotate_symmetric(E, spun[0]), ca.mtimes(ca.mtimes(E, spun[1]), E.T),
                      _rotate_symmetric(E, spun[2]))
    else:
        A1, B1, C1 = _rotate_symmetric(R, A), ca.mtimes(ca.mtimes(R, B), R.T), \
            _rotate_symmetric(R, C)
    P = _skew(p)
    Bp = B1 + ca.mtimes(P, C1)
    G, H = -ca.mtimes(B1, P), ca.mtimes(P, Bp.T)  # A1 + G + H = A1 - B P + P B^T - P C P
    Ap = ca.SX(3, 3)
    for r, c in _UPPER:
        Ap[r, c] = Ap[c, r] = A1[r, c] + G[r, c] + H[r, c]
    return Ap, Bp, C1


# ------------------------------------------------------------------- Coriolis matrix

def coriolis_routes(model: Model, q: ca.SX, qd: ca.SX, M: ca.SX) -> dict[str, ca.SX]:
    """Five exact routes, and variants of the fifth, to the Christoffel-consistent C
    (equal to roundoff):

    - ``christoffel_ad``: C = (Mdot + J - J^T) / 2, J = d(M qd)/dq, by CasADi's
      algorithmic differentiation of the CRBA mass matrix;
    - ``christoffel_mixed``: the same with Mdot by AD and J in closed form
      (:func:`momentum_jacobian`);
    - ``velocity_jacobian``: C = (1/2) d(C qd)/d(qd), the velocity Jacobian of the
      Newton-Euler bias (C qd = sum Gamma_ijk qd_j qd_k with Gamma symmetric in j, k);
    - ``echeandia_wensing``: the recursion of :func:`coriolis`;
    - ``body_local``: half the analytic d tau/d qd in body-local frames
      (:func:`coriolis_local`);
    - ``body_local, ...``: the same with other frames or rates (:func:`local_frames`:
      the bodies' origins moved along their axes, the pairs met half-way, the subtrees'
      rates and momenta from the motions relative to each subtree's root).

    On a tie the first in this order is taken (the routes that came first keep their
    place), so the choice depends on the counts alone.
    """
    J = ca.jacobian(ca.mtimes(M, qd), q)
    Mdot = ca.jtimes(M, q, qd)
    Jc = momentum_jacobian(model, q, qd)
    return {"christoffel_ad": 0.5 * (Mdot + J - J.T),
            "christoffel_mixed": 0.5 * (Mdot + Jc - Jc.T),
            "velocity_jacobian": 0.5 * ca.jacobian(rnea(model, q, qd, None, gravity=False),
                                                    qd),
            "echeandia_wensing": coriolis(model, q, qd),
            "body_local": coriolis_local(model, q, qd),
            **{f"body_local, {name}": coriolis_local(framed, q, qd, meet, relative)
               for name, framed, meet, relative in local_frames(model, symmetric=True)}}


def cheapest_coriolis(model: Model, q: ca.SX, qd: ca.SX, M: ca.SX) -> Route:
    """The route of :func:`coriolis_routes` with the fewest operations after CSE,
    counted as emitted (sin and cos of q hoisted, :func:`~ctcgen.codegen.kernels.hoist_trig`),
    with every route's count. ``M`` is the mass matrix the AD routes differentiate
    (armature included or not: it is constant in q)."""
    ins, names = ([q, qd], ["q", "qd"]) if model.params is None else \
        ([model.params, q, qd], ["p", "q", "qd"])
    return cheapest(ins, names, coriolis_routes(model, q, qd, M))


def coriolis(model: Model, q: ca.SX, qd: ca.SX) -> ca.SX:
    """The Christoffel-consistent Coriolis matrix by the recursion of Echeandia &
    Wensing (2021), the algorithm of pinocchio.computeCoriolisMatrix.

    World-frame spatial quantities, motions (w, v) and forces (n, f) about the
    world origin: S_i the joint's motion subspace, Sd_i = v_i x S_i, Y^C and B^C
    composite inertias and body Coriolis matrices,
    B = (v x* Y - Y v x + (Y v) xbar*) / 2. Then
    C_ij = S_i^T (Y^C_j Sd_j + B^C_j S_j) for j in the subtree of i, and
    C_ij = (Y^C_i S_i)^T Sd_j + S_i^T B^C_i S_j for j an ancestor of i.
    """
    X = transforms(model, q)
    n = model.nq
    R_w: dict[int, ca.SX] = {}
    p_w: dict[int, ca.SX] = {}
    S: dict[int, tuple[ca.SX, ca.SX]] = {}
    Sd: dict[int, tuple[ca.SX, ca.SX]] = {}
    V: dict[int, tuple[ca.SX, ca.SX]] = {}
    Y: dict[int, SpatialInertia] = {}
    for b in model.bodies:
        R, p = X[b.index]
        if b.parent < 0:
            Rw, pw, v_p = R, p, (ca.SX.zeros(3, 1), ca.SX.zeros(3, 1))
        else:
            Rp, pp = R_w[b.parent], p_w[b.parent]
            Rw, pw, v_p = ca.mtimes(Rp, R), pp + ca.mtimes(Rp, p), V[b.parent]
        R_w[b.index], p_w[b.index] = Rw, pw
        z = ca.mtimes(Rw, _const(b.axis))
        s_i = (z, _cross(pw, z)) if b.kind == "revolute" else (ca.SX.zeros(3, 1), z)
        v_i = (v_p[0] + s_i[0] * qd[b.index], v_p[1] + s_i[1] * qd[b.index])
        S[b.index], V[b.index] = s_i, v_i
        Sd[b.index] = _motion_cross(v_i, s_i)
        if model.params is not None:  # pi at run time: the body's inertia moved to the
            m_, h_b, Io_b = body_inertia(model, b)  # world origin (parallel axes)
            hr = ca.mtimes(Rw, h_b)
            Io = ca.mtimes(ca.mtimes(Rw, Io_b), Rw.T) \
                + m_ * (ca.dot(pw, pw) * ca.SX.eye(3) - ca.mtimes(pw, pw.T)) \
                + 2 * ca.dot(pw, hr) * ca.SX.eye(3) - ca.mtimes(pw, hr.T) - ca.mtimes(hr, pw.T)
            Y[b.index] = (m_, m_ * pw + hr, Io)
            continue
        c = pw + ca.mtimes(Rw, _const(b.com))
        Ic = ca.mtimes(ca.mtimes(Rw, _const(b.inertia)), Rw.T)
        h = b.mass * c
        Io = Ic + b.mass * (ca.dot(c, c) * ca.SX.eye(3) - ca.mtimes(c, c.T))
        Y[b.index] = (b.mass, h, Io)
    B = {i: _body_coriolis(Y[i], V[i]) for i in Y}
    YC = dict(Y)
    BC = dict(B)
    for b in reversed(model.bodies):  # composites, leaves first
        if b.parent >= 0:
            m1, h1, I1 = YC[b.parent]
            m2, h2, I2 = YC[b.index]
            YC[b.parent] = (m1 + m2, h1 + h2, I1 + I2)
            BC[b.parent] = BC[b.parent] + BC[b.index]
    parent = {b.index: b.parent for b in model.bodies}

    C = ca.SX(n, n)
    for i in range(n):
        si = _vec6(S[i])
        for j in range(n):
            if i == j or i in ancestors(parent, j):  # j in the subtree of i
                dFdv = _vec6(_inertia_action(YC[j], Sd[j])) + ca.mtimes(BC[j], _vec6(S[j]))
                C[i, j] = ca.dot(si, dFdv)
            elif j in ancestors(parent, i):
                ag = _vec6(_inertia_action(YC[i], S[i]))
                C[i, j] = ca.dot(ag, _vec6(Sd[j])) + ca.dot(
                    ca.mtimes(BC[i].T, si), _vec6(S[j]))
    return C


def coriolis_local(model: Model, q: ca.SX, qd: ca.SX,
                   meet: tuple[int, int] | None = None, relative: bool = False) -> ca.SX:
    """The Christoffel-consistent Coriolis matrix, C = (1/2) d tau/d qd, from the body-local
    composites of :func:`rnea_derivatives` (per subtree i its composite inertia I_i,
    inertia rate Id_i and momentum h_i; 2 B_i u = Id_i u + u x* h_i), the 6x6 body
    Coriolis matrices of :func:`coriolis` never formed. With S_j, Sd_j = v x S_j as there:

    - j an ancestor of i, or i: C_ij = Sd_j . (I_i S_i) + S_j . (B_i^T S_i);
    - j a descendant of i: C_ij = S_i . (I_j Sd_j + B_j S_j).

    The three forces I_i S_i, B_i^T S_i and I_i Sd_i + B_i S_i are formed in body i's
    frame and carried up to each ancestor one force transform per step, as the CRBA
    carries I_i S_i: the joints' transforms are sparse (axis-aligned joints, origins
    snapped to multiples of pi/2), which the world-frame products of :func:`coriolis`
    are not; so S_k . f reads one entry of f for an axis-aligned S_k. (Expressing each
    body's forces and S, Sd in the base frame once instead, every pair then a product of
    6-vectors there, cost 1.2 to 1.6 times more on the arms and trees tried.) Exact
    to roundoff; checked against the other routes and SymPy by the tests.

    ``meet`` (lower, upper): each pair is taken instead in the frame where body i's
    forces, carried up, meet ancestor k's motions S_k, Sd_k, carried down: at depth
    ``lower`` for C_ik, ``upper`` for C_ki, clamped to the path (:class:`_Carry`; (0, 0):
    every pair in k's frame, the same numbers as None but another graph). ``relative``:
    the rates Id_i and the momenta h_i from the motions relative to each subtree's root
    (:func:`_relative_rates`, :func:`_relative_momenta`: per joint its composite's terms,
    sparse along the axis) instead of each body's own rate and momentum summed."""
    X = transforms(model, q)
    w, _, _ = motions(model, q, qd, None, False, X)
    zero = ca.SX.zeros(3, 1)
    S: dict[int, tuple[ca.SX, ca.SX]] = {}
    Sd: dict[int, tuple[ca.SX, ca.SX]] = {}
    vel: dict[int, ca.SX] = {}
    H: dict[int, tuple[ca.SX, ca.SX]] = {}
    hd: dict[int, ca.SX] = {}
    Jd: dict[int, ca.SX] = {}
    for b in model.bodies:
        i = b.index
        R, p = X[i]
        axis = _const(b.axis)
        s = (axis, zero) if b.kind == "revolute" else (zero, axis)
        w_in = zero if b.parent < 0 else ca.mtimes(R.T, w[b.parent])
        vel_in = zero if b.parent < 0 else \
            ca.mtimes(R.T, vel[b.parent] + _cross(w[b.parent], p))
        S[i], Sd[i] = s, _motion_cross((w_in, vel_in), s)
        vel[i] = vel_in if b.kind == "revolute" else vel_in + axis * qd[i]
        if not relative:
            H[i], hd[i], Jd[i] = _body_momentum(model, b, w[i], vel[i])
    if not relative:
        _subtree_momenta(model, q, X, H, hd, Jd)
    inertia = composite_inertias(model, q, X)
    if relative:
        hd, Jd = _relative_rates(model, q, qd, X, inertia)
        H = _relative_momenta(model, X, inertia, S, qd, w, vel)
    forces: dict[int, tuple[tuple[ca.SX, ca.SX], ...]] = {}
    n = model.nq
    C = ca.SX(n, n)
    for b in model.bodies:
        i = b.index
        s, sd = S[i], Sd[i]
        alpha = _inertia_action(inertia[i], s)  # I_i S_i
        I_sd = _inertia_action(inertia[i], sd)
        if relative:  # Id_i S_i = v_i x* (I_i S_i) - I_i Sd_i + K_i S_i (hd, Jd: K_i's)
            P = _add(_force_cross((w[i], vel[i]), alpha),
                     _add(_neg(I_sd), _inertia_action((0, hd[i], Jd[i]), s)))
            P = (0.5 * P[0], 0.5 * P[1])
        else:
            P = _inertia_action((0, 0.5 * hd[i], 0.5 * Jd[i]), s)  # Id_i S_i / 2
        Q = _force_cross(s, (0.5 * H[i][0], 0.5 * H[i][1]))  # S_i x* h_i / 2
        beta, delta = _add(P, _neg(Q)), _add(_add(I_sd, P), Q)  # B^T S, I Sd + B S
        C[i, i] = _pair(s, _add(I_sd, P))  # S_i . S_i x* h_i = 0
        forces[i] = (alpha, beta, delta)
    if meet is None:
        parent = {b.index: b.parent for b in model.bodies}
        for i in parent:
            alpha, beta, delta = forces[i]
            k = i
            while parent[k] >= 0:  # carry the three forces up to each ancestor's frame
                alpha, beta, delta = (_force_to_parent(X[k], f) for f in (alpha, beta, delta))
                k = parent[k]
                C[i, k] = _pair(Sd[k], alpha) + _pair(S[k], beta)
                C[k, i] = _pair(S[k], delta)
        return C
    carry = _Carry(model, X, {i: f[:2] for i, f in forces.items()},
                   {i: f[2:] for i, f in forces.items()}, {i: (S[i], Sd[i]) for i in S})
    for i, k in carry.pairs():
        (alpha, beta), (s_k, sd_k) = carry.lower(i, k, meet[0])
        C[i, k] = _pair(sd_k, alpha) + _pair(s_k, beta)
        (delta,), (s_k, _) = carry.upper(i, k, meet[1])
        C[k, i] = _pair(s_k, delta)
    return C


# ------------------------------------------- derivatives of the inverse dynamics

def rnea_derivatives(model: Model, q: ca.SX, qd: ca.SX, qdd: ca.SX,
                     meet: tuple[int, int] | None = None) -> tuple[ca.SX, ca.SX]:
    """(d tau/dq, d tau/dqd), each (nq, nq), of tau = rnea(q, qd, qdd) (gravity
    included): the first-order derivatives of inverse dynamics in closed form, in
    body-local spatial algebra (no differentiation of the graph). Same quantities as
    pinocchio.computeRNEADerivatives.

    Turning joint j moves its subtree rigidly, which leaves every pairing of a motion
    and a force within the subtree unchanged; what is left is the change of the
    subtree's velocities and accelerations relative to its parent (the identities of
    Singh, Russell and Wensing's IDSVA, 2022). With S_j the joint's motion subspace,
    v, a the spatial velocity and acceleration of its parent, Sd_j = v x S_j and
    Sdd_j = a x S_j + v x Sd_j, and per subtree i its composite inertia I_i, its
    inertia's rate Id_i = sum_k (v_k x* I_k - I_k v_k x), its momentum h_i and the
    wrench F_i it needs (2 B_i u = Id_i u + u x* h_i is then the composite of the body
    Coriolis matrices of Echeandia and Wensing):

    - j an ancestor of i, or i: dtau_i/dq_j = S_i . (I_i Sdd_j + 2 B_i Sd_j) and
      dtau_i/dqd_j = S_i . (2 I_i Sd_j + 2 B_i S_j);
    - j a descendant of i: dtau_i/dq_j = S_i . (S_j x* F_j + I_j Sdd_j + 2 B_j Sd_j) and
      dtau_i/dqd_j = S_i . (2 I_j Sd_j + 2 B_j S_j).

    Each pairing is taken in the frame of the ancestor: the forces I_i S_i and
    2 B_i^T S_i of body i, and those in brackets of the second case, are carried up
    from body i one force transform per step, as the CRBA carries I_i S_i. The motion
    subspaces are constant unit axes in the bodies' frames, so SX folds most of the
    products with them away. Exact to roundoff; checked against AD of :func:`rnea` by
    the tests. ``meet`` (lower, upper): the pairs taken where the forces meet the
    ancestor's S_k, Sd_k, Sdd_k carried down, as in :func:`coriolis_local`.
    """
    X = transforms(model, q)
    inherited: dict[int, tuple[ca.SX, ca.SX, ca.SX]] = {}
    w, dw, acc = motions(model, q, qd, qdd, True, X, inherited)
    _, N, F = _backward(model, X, w, dw, acc)
    zero = ca.SX.zeros(3, 1)
    S: dict[int, tuple[ca.SX, ca.SX]] = {}
    Sd: dict[int, tuple[ca.SX, ca.SX]] = {}
    Sdd: dict[int, tuple[ca.SX, ca.SX]] = {}
    vel: dict[int, ca.SX] = {}  # the linear velocity of each body's origin
    H: dict[int, tuple[ca.SX, ca.SX]] = {}  # momenta, then the subtrees'
    hd: dict[int, ca.SX] = {}  # the rate of the first moment, then the subtrees'
    Jd: dict[int, ca.SX] = {}  # the rate of the inertia about the origin, then the subtrees'
    for b in model.bodies:  # the parent's motion in the body's frame; the body's rates
        i = b.index
        R, p = X[i]
        axis = _const(b.axis)
        s = (axis, zero) if b.kind == "revolute" else (zero, axis)
        w_in, dw_in, acc_in = inherited[i]  # a classical acceleration: a - w x v spatial
        vel_in = zero if b.parent < 0 else \
            ca.mtimes(R.T, vel[b.parent] + _cross(w[b.parent], p))
        v_in = (w_in, vel_in)
        sd = _motion_cross(v_in, s)
        S[i], Sd[i] = s, sd
        Sdd[i] = _add(_motion_cross((dw_in, acc_in - _cross(w_in, vel_in)), s),
                      _motion_cross(v_in, sd))
        vel[i] = vel_in if b.kind == "revolute" else vel_in + axis * qd[i]
        H[i], hd[i], Jd[i] = _body_momentum(model, b, w[i], vel[i])
    _subtree_momenta(model, q, X, H, hd, Jd)
    inertia = composite_inertias(model, q, X)
    n = model.nq
    du_dq, du_dqd = ca.SX(n, n), ca.SX(n, n)
    parent = {b.index: b.parent for b in model.bodies}
    lows: dict[int, tuple[tuple[ca.SX, ca.SX], ...]] = {}
    ups: dict[int, tuple[tuple[ca.SX, ca.SX], ...]] = {}
    for b in model.bodies:
        i = b.index
        s, sd, sdd, h_i = S[i], Sd[i], Sdd[i], H[i]
        rate_i: SpatialInertia = (0, hd[i], Jd[i])
        alpha = _inertia_action(inertia[i], s)  # I_i S_i (the CRBA's)
        P, Q = _inertia_action(rate_i, s), _force_cross(s, h_i)
        beta = _add(P, _neg(Q))  # 2 B_i^T S_i
        I_sd = _inertia_action(inertia[i], sd)
        g = _add(_add(_inertia_action(inertia[i], sdd), _inertia_action(rate_i, sd)),
                 _force_cross(sd, h_i))  # I_i Sdd_i + 2 B_i Sd_i
        d = _add(_add(I_sd, I_sd), P)  # 2 I_i Sd_i + 2 B_i S_i, less S_i x* h_i
        du_dq[i, i], du_dqd[i, i] = _pair(s, g), _pair(s, d)  # S_i . S_i x* (.) = 0
        gamma, delta = _add(_force_cross(s, (N[i], F[i])), g), _add(d, Q)
        if meet is not None:
            lows[i], ups[i] = (alpha, beta), (gamma, delta)
            continue
        k = i
        while parent[k] >= 0:
            alpha, beta, gamma, delta = (_force_to_parent(X[k], f)
                                         for f in (alpha, beta, gamma, delta))
            k = parent[k]
            du_dq[i, k] = _pair(Sdd[k], alpha) + _pair(Sd[k], beta)
            du_dqd[i, k] = 2 * _pair(Sd[k], alpha) + _pair(S[k], beta)
            du_dq[k, i], du_dqd[k, i] = _pair(S[k], gamma), _pair(S[k], delta)
    if meet is None:
        return du_dq, du_dqd
    carry = _Carry(model, X, lows, ups, {i: (S[i], Sd[i], Sdd[i]) for i in S})
    for i, k in carry.pairs():
        (alpha, beta), (s_k, sd_k, sdd_k) = carry.lower(i, k, meet[0])
        du_dq[i, k] = _pair(sdd_k, alpha) + _pair(sd_k, beta)
        du_dqd[i, k] = 2 * _pair(sd_k, alpha) + _pair(s_k, beta)
        (gamma, delta), (s_k, _, _) = carry.upper(i, k, meet[1])
        du_dq[k, i], du_dqd[k, i] = _pair(s_k, gamma), _pair(s_k, delta)
    return du_dq, du_dqd


class _Carry:
    """Pairings of body i's forces with an ancestor k's motions, each taken in a frame on
    the path between them: the ancestor of i (or i) at depth ``clamp(meet, depth k,
    depth i)`` (``meet`` 0: k's frame, the forces carried up; ``meet`` at least i's
    depth: i's frame, the motions carried down). Each force or motion is moved one
    transform per step and kept, so every frame's copy is made once for all the pairs
    that meet there."""

    def __init__(self, model: Model, X: list[tuple[ca.SX, ca.SX]],
                 lower: dict[int, tuple[tuple[ca.SX, ca.SX], ...]],
                 upper: dict[int, tuple[tuple[ca.SX, ca.SX], ...]],
                 motion: dict[int, tuple[tuple[ca.SX, ca.SX], ...]]) -> None:
        self.parent = {b.index: b.parent for b in model.bodies}
        self.depth: dict[int, int] = {}
        for b in model.bodies:
            self.depth[b.index] = 0 if b.parent < 0 else self.depth[b.parent] + 1
        self.X = X
        self.forces = {"lower": {(i, i): f for i, f in lower.items()},
                       "upper": {(i, i): f for i, f in upper.items()}}
        self.motion = {(k, k): m for k, m in motion.items()}

    def pairs(self) -> list[tuple[int, int]]:
        """(i, k) for each body i and each of its ancestors k, i first, then k upwards."""
        out = []
        for i in self.parent:
            k = self.parent[i]
            while k >= 0:
                out.append((i, k))
                k = self.parent[k]
        return out

    def _frame(self, i: int, k: int, meet: int) -> int:
        j = i
        while self.depth[j] > max(meet, self.depth[k]):
            j = self.parent[j]
        return j

    def _force(self, kind: str, i: int, j: int) -> tuple[tuple[ca.SX, ca.SX], ...]:
        memo = self.forces[kind]
        if (i, j) not in memo:
            c = i  # the child of j on the path from i
            while self.parent[c] != j:
                c = self.parent[c]
            memo[i, j] = tuple(_force_to_parent(self.X[c], f) for f in self._force(kind, i, c))
        return memo[i, j]

    def _motion(self, k: int, j: int) -> tuple[tuple[ca.SX, ca.SX], ...]:
        if (k, j) not in self.motion:
            self.motion[k, j] = tuple(_motion_to_child(self.X[j], m)
                                      for m in self._motion(k, self.parent[j]))
        return self.motion[k, j]

    def lower(self, i: int, k: int, meet: int) -> tuple[tuple[tuple[ca.SX, ca.SX], ...], ...]:
        """Body i's lower forces and k's motions, in their meeting frame."""
        j = self._frame(i, k, meet)
        return self._force("lower", i, j), self._motion(k, j)

    def upper(self, i: int, k: int, meet: int) -> tuple[tuple[tuple[ca.SX, ca.SX], ...], ...]:
        """Body i's upper forces and k's motions, in their meeting frame."""
        j = self._frame(i, k, meet)
        return self._force("upper", i, j), self._motion(k, j)


def _motion_to_child(X: tuple[ca.SX, ca.SX], m: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """A motion (w, v) in a body's parent's frame, expressed in the body's:
    (R^T w, R^T (v - p x w))."""
    R, p = X
    return ca.mtimes(R.T, m[0]), ca.mtimes(R.T, m[1] - _cross(p, m[0]))


def _body_momentum(model: Model, b: Body, wi: ca.SX, vi: ca.SX
                   ) -> tuple[tuple[ca.SX, ca.SX], ca.SX, ca.SX]:
    """Body ``b``'s momentum, the rate of its first moment and the rate of its inertia
    about its origin, at angular velocity ``wi`` and origin velocity ``vi`` (its frame):
    Io' = [w x] Io - Io [w x] + 2 (h . v) 1 - v h^T - h v^T (symmetric)."""
    Y = body_inertia(model, b)
    mass, h, Io = Y
    momentum = _inertia_action(Y, (wi, vi))
    h_rate = mass * vi + _cross(wi, h)
    WI = ca.mtimes(_skew(wi), Io)
    hv = ca.dot(h, vi)
    rate = ca.SX(3, 3)
    for r, c_ in _UPPER:
        e = WI[r, c_] + WI[c_, r] - vi[r] * h[c_] - h[r] * vi[c_]
        rate[r, c_] = rate[c_, r] = e + 2 * hv if r == c_ else e
    return momentum, h_rate, rate


def _subtree_momenta(model: Model, q: ca.SX, X: list[tuple[ca.SX, ca.SX]],
                     H: dict[int, tuple[ca.SX, ca.SX]], hd: dict[int, ca.SX],
                     Jd: dict[int, ca.SX]) -> None:
    """The bodies' momenta and rates (:func:`_body_momentum`) made, in place, those of
    their subtrees: each added to its parent's, leaves first."""
    for b in reversed(model.bodies):
        if b.parent < 0:
            continue
        i, j = b.index, b.parent
        H[j] = _add(H[j], _force_to_parent(X[i], H[i]))
        hd[j] = hd[j] + _inertia_to_parent(model, b, q, X, 0, hd[i], Jd[i], Jd[j])


def _relative_rates(model: Model, q: ca.SX, qd: ca.SX, X: list[tuple[ca.SX, ca.SX]],
                    inertia: dict[int, SpatialInertia]) -> tuple[dict[int, ca.SX],
                                                                 dict[int, ca.SX]]:
    """Per body i, K_i = sum over its subtree of (r_l x* I_l - I_l r_l x), r_l = v_l - v_i
    the body's velocity relative to body i (its frame): a spatial inertia of mass 0, as
    (first moment, inertia about the origin). Then Id_i = v_i x* I_i - I_i v_i x + K_i, and
    since r_l = r_l' + S_c qd_c below child c, K_i = sum over the children c of K_c plus
    qd_c (S_c x* I_c - I_c S_c x), moved to i's frame: the rate of the composite I_c
    under its own joint's motion alone (an axis, sparse), never a body's dense rate."""
    K_h = {b.index: ca.SX.zeros(3, 1) for b in model.bodies}
    K_J = {b.index: ca.SX(3, 3) for b in model.bodies}
    for b in reversed(model.bodies):  # leaves first: K_c is complete when c is reached
        if b.parent < 0:
            continue
        i, a = b.index, _const(b.axis)
        m_c, h_c, J_c = inertia[i]
        rate = ca.SX(3, 3)
        if b.kind == "revolute":  # w = a qd: h' = w x h, J' = [w x] J - J [w x]
            h_rate = _cross(a, h_c) * qd[i]
            AJ = ca.mtimes(_skew(a), J_c)
            for r, c_ in _UPPER:
                rate[r, c_] = rate[c_, r] = (AJ[r, c_] + AJ[c_, r]) * qd[i]
        else:  # v = a qd: h' = m v, J' = 2 (h . v) 1 - v h^T - h v^T
            v = a * qd[i]
            h_rate = m_c * v
            hv = ca.dot(h_c, v)
            for r, c_ in _UPPER:
                e = -v[r] * h_c[c_] - h_c[r] * v[c_]
                rate[r, c_] = rate[c_, r] = e + 2 * hv if r == c_ else e
        K_h[b.parent] = K_h[b.parent] + _inertia_to_parent(
            model, b, q, X, 0, K_h[i] + h_rate, K_J[i] + rate, K_J[b.parent])
    return K_h, K_J


def _relative_momenta(model: Model, X: list[tuple[ca.SX, ca.SX]],
                      inertia: dict[int, SpatialInertia], S: dict[int, tuple[ca.SX, ca.SX]],
                      qd: ca.SX, w: dict[int, ca.SX], vel: dict[int, ca.SX]
                      ) -> dict[int, tuple[ca.SX, ca.SX]]:
    """Per body i, its subtree's momentum h_i = I_i v_i + L_i, with L_i = sum over the
    subtree of I_l r_l (r_l = v_l - v_i, as in :func:`_relative_rates`) = sum over the
    children c of L_c + (I_c S_c) qd_c, moved to i's frame: the composite inertia times
    the body's velocity, and one force per joint (I_c S_c, the CRBA's), instead of each
    body's own momentum summed."""
    zero = ca.SX.zeros(3, 1)
    L = {b.index: (zero, zero) for b in model.bodies}
    for b in reversed(model.bodies):
        c = b.index
        if b.parent >= 0:
            a_c = _inertia_action(inertia[c], S[c])
            L[b.parent] = _add(L[b.parent], _force_to_parent(
                X[c], _add(L[c], (a_c[0] * qd[c], a_c[1] * qd[c]))))
    return {i: _add(_inertia_action(inertia[i], (w[i], vel[i])), L[i]) for i in L}


def _skew(a: ca.SX) -> ca.SX:
    """[a x], the 3x3 cross-product matrix."""
    out = ca.SX(3, 3)
    out[0, 1], out[0, 2], out[1, 2] = -a[2], a[1], -a[0]
    out[1, 0], out[2, 0], out[2, 1] = a[2], -a[1], a[0]
    return out


def _add(a: tuple[ca.SX, ca.SX], b: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    return a[0] + b[0], a[1] + b[1]


def _neg(a: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    return -a[0], -a[1]


# ------------------------------------------------------------------------ regressor

#: The ten dynamic parameters of a body, in Pinocchio's order
#: (``pinocchio.Inertia.toDynamicParameters``): mass, first moment h = m c, and the
#: inertia about the body frame's origin, all in the body (joint child) frame.
BODY_PARAMETERS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
#: The three parameters of a joint: u gets viscous qd + coulomb sign(qd) + armature qdd
#: (their order in pi: :class:`~ctcgen.model.parameters.Layout`'s).
JOINT_PARAMETERS = Layout.JOINT_FIELDS
assert len(BODY_PARAMETERS) == Layout.BODY and len(JOINT_PARAMETERS) == Layout.JOINT
_INERTIA_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def dynamic_parameters(b: Body) -> np.ndarray:
    """The body's :data:`BODY_PARAMETERS`, shape (10,)."""
    c = b.com
    Io = b.inertia + b.mass * (dot(c, c) * np.eye(3) - np.outer(c, c))
    return np.array([b.mass, *(b.mass * c), *(Io[r, k] for r, k in _INERTIA_ENTRIES)])


def _unit_wrenches(w: ca.SX, dw: ca.SX, a: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
    """The wrench (moment n about the origin, force f) a body needs per unit of each of
    its :data:`BODY_PARAMETERS`, in its frame: f = m a + dw x h + w x (w x h),
    n = I dw + w x (I w) + h x a, linear in (m, h, I)."""
    zero = ca.SX.zeros(3, 1)
    out = [(zero, a)]
    for k in range(3):
        e = _const(np.eye(3)[k])
        out.append((_cross(e, a), _cross(dw, e) + _cross(w, _cross(w, e))))
    for r, k in _INERTIA_ENTRIES:
        E = np.zeros((3, 3))
        E[r, k] = E[k, r] = 1.0
        out.append((ca.mtimes(_const(E), dw) + _cross(w, ca.mtimes(_const(E), w)), zero))
    return out


def body_regressor(model: Model, q: ca.SX, qd: ca.SX | None, qdd: ca.SX | None,
                   gravity: bool = True) -> ca.SX:
    """Y_b, (nq, 10 nq), with rnea(q, qd, qdd) = Y_b pi_b for the bodies' parameters pi_b
    (:func:`dynamic_parameters`, body after body): the same quantity as
    pinocchio.computeJointTorqueRegressor.

    A direct recursion (no differentiation): the forward pass of :func:`motions`, then
    Y[j, 10 i + k] = S_j . w_ik for j = i and each ancestor of i, with w_ik the wrench
    of :func:`_unit_wrenches` and S_j (the motion subspace of joint j) carried down to
    body i's frame, one motion transform per step. Measured after CSE, fewer
    operations than carrying the ten wrenches up to each ancestor, or than the
    Jacobian of a Newton-Euler pass with symbolic parameters (docs/identification.md).
    """
    X = transforms(model, q)
    w, dw, acc = motions(model, q, qd, qdd, gravity, X)
    zero = ca.SX.zeros(3, 1)
    parent = {b.index: b.parent for b in model.bodies}
    layout = Layout(model.nq)
    Y = ca.SX(model.nq, layout.n_body)
    for b in model.bodies:
        i = b.index
        wrenches = _unit_wrenches(w[i], dw[i], acc[i])
        path = [i]  # body i and its ancestors, i first
        while parent[path[-1]] >= 0:
            path.append(parent[path[-1]])
        for depth, j in enumerate(path):
            a = _const(model.bodies[j].axis)
            s = (a, zero) if model.bodies[j].kind == "revolute" else (zero, a)
            for k in reversed(path[:depth]):  # down from j's child to i
                R, p = X[k]
                s = (ca.mtimes(R.T, s[0]), ca.mtimes(R.T, s[1] - _cross(p, s[0])))
            for c, (n_c, f_c) in enumerate(wrenches):
                Y[j, layout.body(i).start + c] = ca.dot(s[0], n_c) + ca.dot(s[1], f_c)
    return Y


def joint_regressor(qd: ca.SX, qdd: ca.SX) -> ca.SX:
    """The columns of :data:`JOINT_PARAMETERS`, (nq, 3 nq): joint j's are qd_j,
    sign(qd_j) and qdd_j in row j."""
    n = qd.numel()
    Y = ca.SX(n, 3 * n)
    for j in range(n):
        Y[j, 3 * j], Y[j, 3 * j + 1], Y[j, 3 * j + 2] = qd[j], ca.sign(qd[j]), qdd[j]
    return Y


def body_inertia(model: Model, b: Body) -> SpatialInertia:
    """The body's spatial inertia in its own frame: (mass, first moment h = m c,
    inertia about the origin): the body's numbers, or, with ``model.params``, its ten
    entries of pi (:data:`BODY_PARAMETERS`), a new SX each call."""
    if model.params is not None:
        body = Layout(model.nq).body(b.index)
        p = model.params[body.start:body.stop]
        Io = ca.SX(3, 3)
        for k, (r, c_) in enumerate(_INERTIA_ENTRIES):
            Io[r, c_] = Io[c_, r] = p[4 + k]
        return p[0], p[1:4], Io
    c = b.com
    return b.mass, _const(b.mass * c), _const(b.inertia + b.mass * (dot(c, c) * np.eye(3)
                                                                    - np.outer(c, c)))


def _force_to_parent(X: tuple[ca.SX, ca.SX], f: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """A force (n, f) in a body's frame, expressed in its parent's: (R n + p x R f, R f)."""
    R, p = X
    f_p = ca.mtimes(R, f[1])
    return ca.mtimes(R, f[0]) + _cross(p, f_p), f_p


def _pair(m: tuple[ca.SX, ca.SX], f: tuple[ca.SX, ca.SX]) -> ca.SX:
    """The power m . f of a motion and a force."""
    return ca.dot(m[0], f[0]) + ca.dot(m[1], f[1])


def _vec6(m: tuple[ca.SX, ca.SX]) -> ca.SX:
    return ca.vertcat(m[0], m[1])


def _motion_cross(a: tuple[ca.SX, ca.SX], b: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """a x b for spatial motions (w, v)."""
    return _cross(a[0], b[0]), _cross(a[0], b[1]) + _cross(a[1], b[0])


def _force_cross(a: tuple[ca.SX, ca.SX], f: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """a x* f for a motion a = (w, v) and a force f = (n, f)."""
    return _cross(a[0], f[0]) + _cross(a[1], f[1]), _cross(a[0], f[1])


def _inertia_action(Y: SpatialInertia, m: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """Y m for a spatial inertia (mass, first moment h, inertia about the origin)."""
    mass, h, Io = Y
    w, v = m
    return ca.mtimes(Io, w) + _cross(h, v), mass * v - _cross(h, w)


def _body_coriolis(Y: SpatialInertia, v: tuple[ca.SX, ca.SX]) -> ca.SX:
    """The 6x6 matrix of m -> (v x* (Y m) - Y (v x m) + m x* (Y v)) / 2."""
    hv = _inertia_action(Y, v)
    cols = []
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        m = (_const(e[:3]), _const(e[3:]))
        t1 = _force_cross(v, _inertia_action(Y, m))
        t2 = _inertia_action(Y, _motion_cross(v, m))
        t3 = _force_cross(m, hv)
        cols.append(0.5 * (_vec6(t1) - _vec6(t2) + _vec6(t3)))
    return ca.horzcat(*cols)


@dataclass(frozen=True, eq=False)
class RecursiveFormulation:
    """The :class:`~ctcgen.model.formulation.Formulation` of the recursive algorithms: a
    :class:`Model` plus per-joint armature [kg m^2 or kg], viscous [N m s/rad or N s/m]
    and Coulomb [N m or N] friction, arrays of shape (nq,). Stateless: every method
    builds its expression from the model. Holds numpy arrays: compared by identity.
    """

    model: Model
    armature: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    name: str = "recursive"
    _base: list[BaseParameters] = field(default_factory=list, repr=False, compare=False)
    #: coriolis_matrix's routes by the (q, qd) symbols they were built on: the table asks
    #: for C three times on the same symbols (C itself, and du/dqd = 2 C in both
    #: derivatives), and choosing its route costs seconds (four routes, each CSE'd)
    _coriolis: list[tuple[ca.SX, ca.SX, Route]] = field(default_factory=list, repr=False,
                                                        compare=False)
    #: Expressions by the symbols they were built on (:meth:`cached`): the regressors
    #: (the base regressors are their columns, and the base parameters are found from the
    #: regressor's values) and the derivatives' routes (the inverse dynamics' and the
    #: forward dynamics' are the same), each built once: seconds of graph on a big tree
    _built: list[tuple[str, tuple[ca.SX, ...], Any]] = field(default_factory=list,
                                                             repr=False, compare=False)
    #: Routes accurate row by row rather than the cheapest, where a solve with M would
    #: amplify their roundoff (float builds; see :meth:`mass_matrix` and
    #: ``ctcgen.codegen.functions``' derivatives).
    accurate: bool = False

    @classmethod
    def of(cls, desc: RobotDescription, runtime: bool = False,
           accurate: bool = False) -> RecursiveFormulation:
        """The formulation of ``desc``: :meth:`Model.of` and the actuated joints' data.
        ``runtime``: the expressions read pi from an SX input ``p`` (:attr:`params`)
        instead of holding the description's numbers (``--params runtime``).
        ``accurate``: see :attr:`accurate`."""
        joints = desc.actuated
        params = ca.SX.sym("p", 13 * desc.nq) if runtime else None
        return cls(Model.of(desc, params), np.array([j.armature for j in joints]),
                   np.array([j.viscous for j in joints]), np.array([j.coulomb for j in joints]),
                   accurate=accurate)

    @property
    def params(self) -> ca.SX | None:
        """The SX symbol of pi, (13 nq,), that the expressions read at run time, or None
        (the description's numbers are literals)."""
        return self.model.params

    def _joint_parameter(self, k: int) -> ca.SX:
        """Per joint, :data:`JOINT_PARAMETERS` ``[k]``, (nq, 1): literals, or pi's entries."""
        p, n = self.model.params, self.model.nq
        if p is None:
            return _const((self.viscous, self.coulomb, self.armature)[k])
        layout = Layout(n)
        return ca.vertcat(*[p[layout.index(Layout.JOINT_FIELDS[k], j)] for j in range(n)])

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        """M = CRBA + diag(armature), (nq, nq). :attr:`accurate`: M = d rnea(q, 0,
        qdd) / d qdd + diag(armature) instead (algorithmic differentiation of the
        Newton-Euler recursion, about twice the operations): each row to a few units of
        roundoff of its own size, where the CRBA's composite inertias lose the rows of a
        small inertia to the roundoff of the large ones (in float on the Kinova arm, 100 u
        of M[0, 0] at a folded pose; M^-1 then 30 times less accurate;
        bench/float_accuracy.py)."""
        if not self.accurate:
            return self.cached("mass_matrix", (q,), lambda: crba(self.model, q)
                               + ca.diag(self._joint_parameter(2)))
        qdd = ca.SX.sym("qdd", self.model.nq)
        return (ca.jacobian(rnea(self.model, q, None, qdd, gravity=False), qdd)
                + ca.diag(self._joint_parameter(2)))

    def coriolis_matrix(self, q: ca.SX, qd: ca.SX) -> Route:
        """C by the cheapest route of :func:`coriolis_routes` (:func:`cheapest_coriolis`
        on the CRBA's M plus armature: the AD routes differentiate it), (nq, nq); chosen
        once per pair of symbols."""
        for q0, qd0, route in self._coriolis:
            if q0 is q and qd0 is qd:
                return route
        route = cheapest_coriolis(self.model, q, qd, self.cached(
            "mass_matrix", (q,), lambda: crba(self.model, q) + ca.diag(self._joint_parameter(2))))
        self._coriolis.append((q, qd, route))
        return route

    def rnea_derivatives(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> tuple[ca.SX, ca.SX]:
        """d/dq and d/dqd of the rigid bodies' efforts rnea(q, qd, qdd), each (nq, nq),
        by the analytic recursion :func:`rnea_derivatives` (armature adds nothing;
        friction's d/dqd is the caller's: ``ctcgen.codegen.functions``' derivatives)."""
        return rnea_derivatives(self.model, q, qd, qdd)

    def forward_dynamics_aba(self, q: ca.SX, qd: ca.SX, u: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(qdd, D), each (nq, 1): qdd = M^-1 (u - h) by the articulated-body algorithm
        (:func:`aba`), friction added to the efforts (u + u_f) and armature to the pivots
        D, as M and h have them; D > 0 exactly when M is positive definite."""
        armature = self.armature if self.model.params is None else self._joint_parameter(2)
        return self.cached("forward_dynamics_aba", (q, qd, u), lambda: aba(
            self.model, q, qd, u + self.friction_force(qd), armature))

    def rnea_derivatives_framed(self, q: ca.SX, qd: ca.SX, qdd: ca.SX
                                ) -> list[tuple[str, tuple[ca.SX, ca.SX]]]:
        """:meth:`rnea_derivatives` by the cheapest of its variants on other frames, per
        model (:func:`cheapest_derivatives`: pairs met half-way, origins moved along the
        axes), chosen once per (q, qd) symbols at a symbol qdd (``qdd`` may be an
        expression: the law's v), then built at ``qdd``: [(name, (d/dq, d/dqd))], empty
        where the model has no variant."""
        n = self.model.nq
        routes = self.cached("derivative_frames", (q, qd), lambda: cheapest_derivatives(
            self.model, q, qd, ca.SX.sym("qdd", n)))
        frames = {v[0]: v for v in local_frames(self.model, symmetric=False)}
        out = []
        for route in routes:
            _, framed, meet, _ = frames[route.name]
            out.append((route.name, self.cached(
                f"rnea_derivatives, {route.name}", (q, qd, qdd),
                partial(rnea_derivatives, framed, q, qd, qdd, meet))))
        return out

    def gravity_vector(self, q: ca.SX) -> ca.SX:
        """G = rnea(q, 0, 0), (nq, 1)."""
        return self.cached("gravity_vector", (q,), lambda: rnea(self.model, q, None, None))

    def friction_force(self, qd: ca.SX) -> ca.SX:
        """u_f = -(viscous qd + coulomb sign(qd)), (nq, 1)."""
        return -(self._joint_parameter(0) * qd + self._joint_parameter(1) * ca.sign(qd))

    def nonlinear_effects(self, q: ca.SX, qd: ca.SX) -> ca.SX:
        """h = C qd + G - u_f = rnea(q, qd, 0) - u_f, (nq, 1)."""
        return self.cached("nonlinear_effects", (q, qd), lambda: rnea(self.model, q, qd, None)
                           - self.friction_force(qd))

    @property
    def parents(self) -> tuple[int, ...]:
        """Each joint's nearest actuated ancestor, -1 for the base (the merged bodies')."""
        return tuple(b.parent for b in self.model.bodies)

    def inverse_dynamics(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
        """u = M qdd + C qd + G - u_f = rnea(q, qd, qdd) + armature qdd - u_f, (nq, 1)."""
        return self.cached("inverse_dynamics", (q, qd, qdd), lambda: (
            rnea(self.model, q, qd, qdd) + self._joint_parameter(2) * qdd
            - self.friction_force(qd)))

    # the regressors: methods the Lagrangian formulation lacks (make_kernels skips them)

    def parameter_names(self) -> tuple[str, ...]:
        """The names of pi (:mod:`ctcgen.model.parameters`), length 13 nq."""
        bodies = self.model.bodies
        return parameter_names([b.link for b in bodies], [b.joint for b in bodies],
                               BODY_PARAMETERS, JOINT_PARAMETERS)

    def parameters(self) -> np.ndarray:
        """pi of this model, (13 nq,): :func:`dynamic_parameters` per body, then viscous,
        Coulomb and armature per joint."""
        joints = np.column_stack([self.viscous, self.coulomb, self.armature]).ravel()
        return np.concatenate([*(dynamic_parameters(b) for b in self.model.bodies), joints])

    def cached(self, name: str, args: tuple[ca.SX, ...], build: Callable[[], _T]) -> _T:
        """``build()``, the expression (or expressions) of ``name`` at ``args``, made once
        per name and argument symbols (by identity: an SX is immutable, so the one graph
        serves every caller, and a Function of it is the one a new, equal graph gives)."""
        for n, a, expr in self._built:
            if n == name and len(a) == len(args) and all(x is y for x, y in zip(a, args)):
                return expr
        expr = build()
        self._built.append((name, args, expr))
        return expr

    def regressor(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
        """Y, (nq, 13 nq), with u = inverse_dynamics(q, qd, qdd) = Y pi: the columns of
        :func:`body_regressor`, then those of :func:`joint_regressor`."""
        return self.cached("regressor", (q, qd, qdd), lambda: ca.horzcat(
            body_regressor(self.model, q, qd, qdd), joint_regressor(qd, qdd)))

    def regressor_sl(self, q: ca.SX, qd: ca.SX, qd_r: ca.SX, qdd_r: ca.SX) -> ca.SX:
        """The Slotine-Li regressor, (nq, 13 nq): Y pi = M qdd_r + C(q, qd) qd_r + G
        - u_f(qd), with the Christoffel C.

        C(q, qd) qd_r is the symmetric bilinear form of the Christoffel symbols, so by
        polarisation of c(v) = C(q, v) v = rnea(q, v, 0) without gravity it is
        (c(qd + qd_r) - c(qd) - c(qd_r)) / 2; c(v) / 2 = c(v / sqrt 2). Hence three body
        regressor passes, the first with qdd_r and gravity."""
        h = 1.0 / np.sqrt(2.0)

        def build() -> ca.SX:
            body = (body_regressor(self.model, q, (qd + qd_r) * h, qdd_r)
                    - body_regressor(self.model, q, qd * h, None, gravity=False)
                    - body_regressor(self.model, q, qd_r * h, None, gravity=False))
            return ca.horzcat(body, joint_regressor(qd, qdd_r))
        return self.cached("regressor_sl", (q, qd, qd_r, qdd_r), build)

    def base_parameters(self, symbols: tuple[ca.SX, ca.SX, ca.SX] | None = None
                        ) -> BaseParameters:
        """The base parameters of :meth:`regressor` (:func:`ctcgen.model.parameters.base_map`),
        from Y at STATES states drawn with SEED within the joint limits; computed once.
        ``symbols``: (q, qd, qdd) whose regressor is built already (its graph is then
        evaluated instead of a new one: the same values)."""
        if not self._base:
            n, bodies = self.model.nq, self.model.bodies
            q, qd, qdd = symbols if symbols is not None else \
                (ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n))
            f = ca.Function("Y", [q, qd, qdd], [ca.densify(self.regressor(q, qd, qdd))])
            xs = sample_states(np.array([b.lower for b in bodies]),
                               np.array([b.upper for b in bodies]),
                               np.array([b.kind == "revolute" for b in bodies]), STATES, SEED)
            Y = evaluate_states(f, list(xs))  # (STATES, np, n)
            npar = Y.shape[1]
            stacked = Y.transpose(0, 2, 1).reshape(-1, npar)
            self._base.append(base_map(stacked, self.parameter_names(), states=STATES,
                                       seed=SEED))
        return self._base[0]

    def base_regressor(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
        """Y_b, (nq, nb): the base columns of :meth:`regressor`, u = Y_b pi_b."""
        return self.regressor(q, qd, qdd)[:, list(self.base_parameters((q, qd, qdd)).columns)]

    def base_regressor_sl(self, q: ca.SX, qd: ca.SX, qd_r: ca.SX, qdd_r: ca.SX) -> ca.SX:
        """Y_b,sl, (nq, nb): the base columns of :meth:`regressor_sl`, with Y_b,sl pi_b =
        M qdd_r + C(q, qd) qd_r + G - u_f(qd). The base map of :meth:`regressor` holds
        for it: a combination of pi with Y pi = 0 at every state has M, G and u_f zero,
        hence C (the Christoffel symbols of M) zero too, so its Slotine-Li columns
        vanish as well."""
        return self.regressor_sl(q, qd, qd_r, qdd_r)[:, list(self.base_parameters().columns)]


def numeric_mass_matrix(desc: RobotDescription):  # type: ignore[no-untyped-def]
    """M(q) of ``desc`` (this module's CRBA, armature included) evaluated numerically,
    with no build and no C compiler: ``q`` of shape (nq,) gives (nq, nq), a batch
    (N, nq) gives (N, nq, nq). What ``ctcgen check`` tests M with and samples for the
    control-rate report."""
    q = ca.SX.sym("q", desc.nq)
    M = RecursiveFormulation.of(desc).mass_matrix(q)
    f = ca.Function("mass_matrix", [q], [ca.densify(M)])

    def evaluate(qv: np.ndarray) -> np.ndarray:
        qv = np.asarray(qv, dtype=float)
        if qv.ndim == 1:
            return np.array(f(qv))
        return np.array([np.array(f(qi)) for qi in qv])
    return evaluate


def base_parameters(desc: Any) -> BaseParameters:
    """The base parameters of a description (a :class:`~ctcgen.description.robot.RobotDescription`
    or a path to one), as a build computes them: same states, seed and tolerance."""
    from ..description.loader import load_description

    if not isinstance(desc, RobotDescription):
        desc = load_description(desc)
    return RecursiveFormulation.of(desc).base_parameters()


#: The depths of the meeting frames that the body-local routes try (:class:`_Carry`):
#: shallower than the tree's deepest body (meeting deeper is every pair in the
#: descendant's frame, which cost more on every robot measured).
MEET_DEPTHS = (2, 3, 4)
#: Beyond this many bodies the variants of :func:`local_frames` are not searched: each is
#: a whole recursion built and counted (up to 13 for the derivatives, 9 for C), so the
#: search grows with the tree while what it saves does not (a random tree of 60 joints:
#: bench/tree_build.py's idle estimate 234 s with the search, against 145 s without;
#: TALOS, 32 joints, 58 s with it). Such a tree keeps the plain body-local routes.
LOCAL_FRAMES_MAX_BODIES = 40


#: A frame choice of the body-local routes: (name, model, meet, relative motions).
Frames: TypeAlias = tuple[str, Model, tuple[int, int], bool]


def local_frames(model: Model, symmetric: bool) -> list[Frames]:
    """The variants the body-local routes (:func:`coriolis_local`,
    :func:`rnea_derivatives`) try besides their plain one, each (name, model, meet,
    relative): the origins moved along the axes (:func:`along_axes`), where that moves
    any, and on that model (or the plain one) the pairs met at each of
    :data:`MEET_DEPTHS` shallower than the deepest body: both kinds of entries at the
    same depth, or also (the derivatives, not ``symmetric``: on both models) the lower
    entries in the ancestor's frame and the upper ones at that depth. For C (``symmetric``) each of
    them, and the plain route, also with the subtrees' rates and momenta from the
    motions relative to each subtree's root (:func:`_relative_rates`,
    :func:`_relative_momenta`). Exact, equal to roundoff; the count decides. None for a
    model of more than :data:`LOCAL_FRAMES_MAX_BODIES` bodies."""
    if len(model.bodies) > LOCAL_FRAMES_MAX_BODIES:
        return []
    shifted = along_axes(model)
    base, axes = (model, "") if shifted is None else (shifted, ", origins on axes")
    out: list[Frames] = []
    if shifted is not None:
        out.append(("origins on axes", shifted, (0, 0), False))
    depth: dict[int, int] = {}
    for b in model.bodies:
        depth[b.index] = 0 if b.parent < 0 else depth[b.parent] + 1
    # the derivatives' graphs also hold M or h on the plain model, which shares its
    # transforms and composites with the variants on it: those on both models
    models = [(base, axes)] if symmetric or shifted is None else [(model, ""), (base, axes)]
    for m, text in models:
        for d in (d for d in MEET_DEPTHS if d < max(depth.values(), default=0)):
            if not symmetric:
                out.append((f"upper pairs met at depth {d}{text}", m, (0, d), False))
            out.append((f"pairs met at depth {d}{text}", m, (d, d), False))
    if symmetric:
        out += [("relative motions", model, (0, 0), True)] + [
            (f"{name}, relative motions", m, meet, True) for name, m, meet, _ in out]
    return out


def cheapest_derivatives(model: Model, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> list[Route]:
    """The variants of :func:`rnea_derivatives` on :func:`local_frames` with the fewest
    operations after CSE (as emitted, :func:`~ctcgen.model.formulation.cheapest`, the
    first on a tie), one per model: those on the plain model first (a graph that also
    holds the plain model's M or h shares their transforms and composites), then those
    on the origins moved along the axes; each expression (d tau/dq, d tau/dqd)."""
    groups: dict[bool, dict[str, tuple[ca.SX, ca.SX]]] = {}
    for name, framed, meet, _ in local_frames(model, symmetric=False):
        groups.setdefault(framed is not model, {})[name] = rnea_derivatives(
            framed, q, qd, qdd, meet)
    ins, names = ([q, qd, qdd], ["q", "qd", "qdd"]) if model.params is None else \
        ([model.params, q, qd, qdd], ["p", "q", "qd", "qdd"])
    return [cheapest(ins, names, groups[moved]) for moved in (False, True) if moved in groups]


def _shift_candidates(b: Body, t_parent: float, parent_axis: np.ndarray | None,
                      children: list[Body]) -> list[float]:
    """Shifts t of body ``b``'s origin along its axis worth trying: 0, and each that makes
    a component of its own origin's offset, or of a child's, exactly 0."""
    e = matmul(b.rotation, b.axis)
    p = b.translation - (t_parent * parent_axis if parent_axis is not None else 0.0)
    out = [0.0]
    out += [-float(p[r]) / float(e[r]) for r in range(3) if abs(e[r]) == 1.0 and p[r] != 0.0]
    for c in children:
        out += [float(c.translation[r]) / float(b.axis[r]) for r in range(3)
                if abs(b.axis[r]) == 1.0 and c.translation[r] != 0.0]
    return sorted(set(out), key=lambda t: (abs(t), t))


def _shifted_offset(b: Body, t: float, t_parent: float,
                    parent_axis: np.ndarray | None) -> np.ndarray:
    """The origin offset of body ``b`` with its origin moved by t along its axis and its
    parent's by t_parent along the parent's: p + t E a - t_parent a_parent (components
    that cancel exactly stay exact: E a is a signed unit vector where it is used)."""
    e = matmul(b.rotation, b.axis)
    p = b.translation.copy()
    if parent_axis is not None and t_parent != 0.0:
        p = p - t_parent * parent_axis
    if t != 0.0:
        p = p + t * e
    return p


def along_axes(model: Model) -> Model | None:
    """The same mechanism with each revolute body's origin moved along its joint axis (a
    free choice: the axis line, the motion subspace and every joint-space quantity stay
    the same) so that its and its children's origin offsets have fewer non-zero
    components: each force or motion carried across a joint then costs fewer products
    (p x f). Chosen top-down, each body's shift by the non-zeros of its offset and its
    children's best offsets. None where no origin moves, or where the parameters are
    read at run time (pi is about the description's origins)."""
    if model.params is not None:
        return None
    kids: dict[int, list[Body]] = {b.index: [] for b in model.bodies}
    for b in model.bodies:
        if b.parent >= 0:
            kids[b.parent].append(b)
    shift: dict[int, float] = {}

    def axis_of(i: int) -> np.ndarray | None:
        return None if i < 0 else model.bodies[i].axis

    def nnz(p: np.ndarray) -> int:
        return int(np.count_nonzero(p))

    for b in model.bodies:  # parents first
        t_parent = shift.get(b.parent, 0.0)
        if b.kind != "revolute":
            shift[b.index] = 0.0
            continue
        best: tuple[int, float] | None = None
        for t in _shift_candidates(b, t_parent, axis_of(b.parent), kids[b.index]):
            cost = nnz(_shifted_offset(b, t, t_parent, axis_of(b.parent)))
            for c in kids[b.index]:  # each child at its own best shift, given t
                cost += min(nnz(_shifted_offset(c, tc, t, b.axis)) for tc in (
                    _shift_candidates(c, t, b.axis, []) if c.kind == "revolute" else [0.0]))
            if best is None or cost < best[0]:
                best = (cost, t)
        assert best is not None
        shift[b.index] = best[1]
    if not any(shift.values()):
        return None
    bodies = []
    for b in model.bodies:
        t = shift[b.index]
        p = _shifted_offset(b, t, shift.get(b.parent, 0.0), axis_of(b.parent))
        bodies.append(Body(b.index, b.parent, b.kind, b.rotation, p, b.axis, b.mass,
                           b.com - t * b.axis, b.inertia, b.link, b.joint, b.lower, b.upper))
    return Model(tuple(bodies), model.nq, model.gravity, model.spin, None)
