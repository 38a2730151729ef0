"""A numeric recursive Newton-Euler algorithm, written independently of ctcgen's
kinematics and dynamics modules: the second formulation the tests compare with.

Everything is computed in the world frame. It returns the same quantity as
the generated ``inverse_dynamics``: u = M qdd + C qd + G - u_f, with armature
and friction (u_f = -(viscous qd + coulomb sign(qd))).
"""
from __future__ import annotations

import numpy as np


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    def rx(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    return rz(y) @ ry(p) @ rx(r)


def _axis_angle(a: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def rnea(desc, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """Joint efforts u for one state of ``desc`` (a RobotDescription)."""
    links = {lk.name: lk for lk in desc.links}
    gravity = np.array(desc.gravity)
    zero = np.zeros(3)
    # Kinematic state per frame: R, p (origin), w, dw (angular), a (origin acceleration).
    state = {desc.root: (np.eye(3), zero, zero, zero, -gravity)}
    if desc.root != "world":
        state["world"] = state[desc.root]
    axes = {}
    for j in desc.joints:
        R_p, p_p, w_p, dw_p, a_p = state[j.parent]
        R_j = R_p @ _rpy(*j.rpy)
        p_j = p_p + R_p @ np.array(j.xyz)
        z = R_j @ np.array(j.axis)
        r = p_j - p_p
        a_j = a_p + np.cross(dw_p, r) + np.cross(w_p, np.cross(w_p, r))
        if j.type == "revolute":
            i = j.index
            R_c, p_c = R_j @ _axis_angle(np.array(j.axis), q[i]), p_j
            w_c = w_p + z * qd[i]
            dw_c = dw_p + z * qdd[i] + np.cross(w_p, z * qd[i])
            a_c = a_j
        elif j.type == "prismatic":
            i = j.index
            R_c, p_c = R_j, p_j + z * q[i]
            w_c, dw_c = w_p, dw_p
            d = z * q[i]
            a_c = (a_j + np.cross(dw_p, d) + np.cross(w_p, np.cross(w_p, d))
                   + 2 * np.cross(w_p, z * qd[i]) + z * qdd[i])
        else:
            R_c, p_c, w_c, dw_c, a_c = R_j, p_j, w_p, dw_p, a_j
        state[j.child] = (R_c, p_c, w_c, dw_c, a_c)
        axes[j.name] = z

    # Backward pass: force F and moment N (about the link origin) carried by each link.
    F = {name: np.zeros(3) for name in links}
    N = {name: np.zeros(3) for name in links}
    for name, lk in links.items():
        R, p, w, dw, a = state[name]
        rc = R @ np.array(lk.com)
        ac = a + np.cross(dw, rc) + np.cross(w, np.cross(w, rc))
        Iw = R @ lk.inertia_matrix() @ R.T
        f = lk.mass * ac
        F[name] = f
        N[name] = Iw @ dw + np.cross(w, Iw @ w) + np.cross(rc, f)
    u = np.zeros(desc.nq)
    for j in reversed(desc.joints):
        child = j.child
        if j.parent in F:
            r = state[child][1] - state[j.parent][1]
            F[j.parent] = F[j.parent] + F[child]
            N[j.parent] = N[j.parent] + N[child] + np.cross(r, F[child])
        if j.type == "revolute":
            u[j.index] = axes[j.name] @ N[child]
        elif j.type == "prismatic":
            u[j.index] = axes[j.name] @ F[child]
    for j in desc.actuated:
        i = j.index
        u[i] += j.armature * qdd[i] + j.viscous * qd[i] + j.coulomb * np.sign(qd[i])
    return u
