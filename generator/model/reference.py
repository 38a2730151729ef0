"""A numeric reference model in numpy: recursive Newton-Euler, vectorised over states.

Written independently of ctcgen's SymPy modules (kinematics, dynamics) and of the
CasADi recursive formulation that generates the kernels (recursive.py): it reads the
:class:`RobotDescription` directly and works in the world frame, one numpy array of
shape (N, ...) per quantity, so that ``ctcgen verify`` can check robots of any size in
seconds, where the SymPy derivation takes minutes beyond four joints.

Everything comes from one algorithm, :func:`rnea` (same quantity as
``pinocchio.rnea``, plus armature and friction):

- u = M qdd + C qd + G - u_f: :func:`rnea` with gravity and friction;
- G(q) = rnea(q, 0, 0) with gravity;
- M(q) e_i = rnea(q, 0, e_i) without gravity (column by column; full, symmetric);
- C(q, qd): the velocity term c(q, v) = rnea(q, v, 0) without gravity is the quadratic
  form sum_jk Gamma_ijk v_j v_k of the Christoffel symbols of the first kind,
  Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2, which are symmetric in j, k;
  a quadratic form determines its symmetric coefficients exactly (polarisation):
  Gamma_ijj = c_i(e_j), Gamma_ijk = (c_i(e_j + e_k) - c_i(e_j) - c_i(e_k)) / 2, and
  C_ij = sum_k Gamma_ijk qd_k. That is the Christoffel C of the note (Mdot - 2 C
  skew-symmetric), with no numerical differentiation: only roundoff of n (n + 1) / 2
  velocity passes;
- the regressors Y (u = Y pi) and Y_sl: rnea's backward pass is linear in each body's
  (m, m c, I about its origin), so one forward pass (one per velocity term for Y_sl) gives
  each body's force and moment per parameter, carried to the joints above it.

Cost per state: 1 + n + n (n + 1) / 2 passes of O(n) each, so O(n^3) for all
functions; 1000 states of a 12-joint chain take about a second.
"""
from __future__ import annotations

import functools
from typing import Any

import numpy as np

from ..description.robot import RobotDescription


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF roll-pitch-yaw, R = Rz(y) Ry(p) Rx(r)."""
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


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _mv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product: (B, 3, 3) x (B, 3)."""
    return np.einsum("bij,bj->bi", R, v)


Frames = dict[str, tuple[np.ndarray, ...]]


def _forward(desc: RobotDescription, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
             gravity: bool) -> tuple[Frames, dict[str, np.ndarray]]:
    """rnea's forward pass at B states (arrays (B, nq)): per link (R, p, w, dw, a), its
    rotation, origin, angular velocity and acceleration and its origin's acceleration in
    the world frame, and per joint its axis in the world frame."""
    b = q.shape[0]
    zero = np.zeros((b, 3))
    g = np.array(desc.gravity, dtype=float) if gravity else np.zeros(3)
    # Per frame: R, p (origin), w, dw (angular velocity, acceleration), a (origin accel.);
    # gravity enters as an upward acceleration of the base.
    base = (np.broadcast_to(np.eye(3), (b, 3, 3)), zero, zero, zero, np.broadcast_to(-g, (b, 3)))
    state: Frames = {desc.root: base, "world": base}
    axes: dict[str, np.ndarray] = {}
    for j in desc.joints:
        R_p, p_p, w_p, dw_p, a_p = state[j.parent]
        R_j = np.einsum("bij,jk->bik", R_p, _rpy(*j.rpy))
        r = _mv(R_p, np.broadcast_to(np.array(j.xyz, dtype=float), (b, 3)))
        p_j = p_p + r
        axis = np.array(j.axis, dtype=float)
        z = _mv(R_j, np.broadcast_to(axis, (b, 3)))
        a_j = a_p + np.cross(dw_p, r) + np.cross(w_p, np.cross(w_p, r))
        if j.type == "revolute":
            i = j.index
            k = _skew(axis)
            s, c = np.sin(q[:, i])[:, None, None], np.cos(q[:, i])[:, None, None]
            rot = np.eye(3) + s * k + (1 - c) * (k @ k)
            R_c, p_c = R_j @ rot, p_j
            w_c = w_p + z * qd[:, i, None]
            dw_c = dw_p + z * qdd[:, i, None] + np.cross(w_p, z * qd[:, i, None])
            a_c = a_j
        elif j.type == "prismatic":
            i = j.index
            d = z * q[:, i, None]
            R_c, p_c = R_j, p_j + d
            w_c, dw_c = w_p, dw_p
            a_c = (a_j + np.cross(dw_p, d) + np.cross(w_p, np.cross(w_p, d))
                   + 2 * np.cross(w_p, z * qd[:, i, None]) + z * qdd[:, i, None])
        else:
            R_c, p_c, w_c, dw_c, a_c = R_j, p_j, w_p, dw_p, a_j
        state[j.child] = (R_c, p_c, w_c, dw_c, a_c)
        axes[j.name] = z
    return state, axes


def rnea(desc: RobotDescription, q: np.ndarray, qd: np.ndarray | None,
         qdd: np.ndarray | None, gravity: bool = True, friction: bool = True) -> np.ndarray:
    """Joint efforts u = M qdd + C qd + G - u_f at B states (arrays (B, nq) or (nq,)).

    ``qd`` or ``qdd`` None means zero; ``gravity=False`` drops G, ``friction=False``
    drops u_f (viscous qd + Coulomb sign(qd)). Armature is part of M (armature qdd).
    """
    q = _real_or_complex(q)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    b, nq = q.shape
    qd = np.zeros_like(q) if qd is None else np.atleast_2d(_real_or_complex(qd))
    qdd = np.zeros_like(q) if qdd is None else np.atleast_2d(_real_or_complex(qdd))
    state, axes = _forward(desc, q, qd, qdd, gravity)

    # Backward pass: force F and moment N (about the link origin) carried by each link.
    F: dict[str, np.ndarray] = {}
    N: dict[str, np.ndarray] = {}
    for lk in desc.links:
        R, _, w, dw, a = state[lk.name]
        rc = _mv(R, np.broadcast_to(np.array(lk.com, dtype=float), (b, 3)))
        ac = a + np.cross(dw, rc) + np.cross(w, np.cross(w, rc))
        Iw = np.einsum("bij,jk,blk->bil", R, lk.inertia_matrix(), R)
        f = lk.mass * ac
        F[lk.name] = f
        N[lk.name] = _mv(Iw, dw) + np.cross(w, _mv(Iw, w)) + np.cross(rc, f)
    u = np.zeros((b, nq), dtype=np.result_type(q, qd, qdd))
    for j in reversed(desc.joints):
        child = j.child
        if j.parent in F:
            r = state[child][1] - state[j.parent][1]
            F[j.parent] = F[j.parent] + F[child]
            N[j.parent] = N[j.parent] + N[child] + np.cross(r, F[child])
        if j.type == "revolute":
            u[:, j.index] = np.einsum("bi,bi->b", axes[j.name], N[child])
        elif j.type == "prismatic":
            u[:, j.index] = np.einsum("bi,bi->b", axes[j.name], F[child])
    for j in desc.actuated:
        i = j.index
        u[:, i] += j.armature * qdd[:, i]
        if friction:
            u[:, i] += j.viscous * qd[:, i] + j.coulomb * np.sign(qd[:, i].real)
    return u[0] if single else u


def _real_or_complex(x: Any) -> np.ndarray:
    """``x`` as float, or as complex where it is (the complex-step derivatives)."""
    a = np.asarray(x)
    return a.astype(complex if np.iscomplexobj(a) else float)


#: The complex step: derivatives f'(x) = Im f(x + i h) / h, exact to roundoff (no
#: difference of nearby values) for code that is analytic in x; sign(qd) is taken of
#: the real part, so Coulomb friction contributes 0, as in the kernels.
COMPLEX_STEP = 1e-30


def complex_step(f: Any, x: np.ndarray) -> np.ndarray:
    """d f / d x at N states: ``f`` maps (N, n) to (N, m); returns (N, m, n)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    cols = []
    for k in range(x.shape[1]):
        z = x.astype(complex)
        z[:, k] += 1j * COMPLEX_STEP
        cols.append(np.imag(f(z)) / COMPLEX_STEP)
    return np.stack(cols, axis=2)


def forward_dynamics_derivatives(ref: Any, q: np.ndarray, qd: np.ndarray, u: np.ndarray
                                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """dqdd/dq, dqdd/dqd and M^-1 (N, nq, nq) of a reference model ``ref`` (its
    forward_dynamics, inverse_dynamics_derivatives and mass_matrix): the implicit
    function theorem on inverse_dynamics(q, qd, qdd) = u at qdd = forward_dynamics."""
    du_dq, du_dqd = ref.inverse_dynamics_derivatives(q, qd, ref.forward_dynamics(q, qd, u))
    M_inv = np.linalg.inv(ref.mass_matrix(q))
    return -M_inv @ du_dq, -M_inv @ du_dqd, M_inv


class NumericReference:
    """The numeric reference, vectorised over states (N, nq); same methods and shapes as
    :class:`ctcgen.commands.verify.Reference` (matrices (N, nq, nq), vectors (N, nq))."""

    label = "numeric"
    what = ("numeric Newton-Euler in numpy (M by columns, C from the Christoffel symbols "
            "by polarisation)")

    def __init__(self, desc: RobotDescription):
        self.desc = desc
        self.nq = desc.nq

    def _states(self, q: Any) -> np.ndarray:
        return np.atleast_2d(_real_or_complex(q))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        q = self._states(q)
        n, nq = q.shape
        eye = np.eye(nq)
        # column i of every state's M: rnea(q, 0, e_i) without gravity or friction
        cols = rnea(self.desc, np.repeat(q, nq, axis=0), None, np.tile(eye, (n, 1)),
                    gravity=False, friction=False)
        M = cols.reshape(n, nq, nq).transpose(0, 2, 1)
        return (M + M.transpose(0, 2, 1)) / 2  # exactly symmetric, like the kernels

    def christoffel(self, q: np.ndarray) -> np.ndarray:
        """Gamma[n, i, j, k], the Christoffel symbols of the first kind of M at each q."""
        q = self._states(q)
        n, nq = q.shape
        pairs = [(j, k) for j in range(nq) for k in range(j, nq)]
        v = np.zeros((len(pairs), nq))
        for r, (j, k) in enumerate(pairs):
            v[r, j] = v[r, k] = 1.0  # e_j (j == k) or e_j + e_k
        c = rnea(self.desc, np.repeat(q, len(pairs), axis=0), np.tile(v, (n, 1)), None,
                 gravity=False, friction=False).reshape(n, len(pairs), nq)
        diag = {j: c[:, r] for r, (j, k) in enumerate(pairs) if j == k}  # c(e_j) = Gamma_.jj
        gamma = np.zeros((n, nq, nq, nq))
        for r, (j, k) in enumerate(pairs):
            if j == k:
                gamma[:, :, j, j] = diag[j]
            else:
                # c(e_j + e_k) = Gamma_.jj + Gamma_.kk + 2 Gamma_.jk
                gamma[:, :, j, k] = gamma[:, :, k, j] = (c[:, r] - diag[j] - diag[k]) / 2
        return gamma

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.einsum("nijk,nk->nij", self.christoffel(q), self._states(qd))

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        return rnea(self.desc, self._states(q), None, None, friction=False)

    def friction_force(self, qd: np.ndarray) -> np.ndarray:
        qd = self._states(qd)
        viscous = np.array([j.viscous for j in self.desc.actuated])
        coulomb = np.array([j.coulomb for j in self.desc.actuated])
        return -(viscous * qd + coulomb * np.sign(qd))

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return rnea(self.desc, self._states(q), self._states(qd), None)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return rnea(self.desc, self._states(q), self._states(qd), self._states(qdd))

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        rhs = self._states(u) - self.nonlinear_effects(q, qd)
        return np.linalg.solve(self.mass_matrix(q), rhs[..., None])[..., 0]

    def computed_torque(self, kp: np.ndarray, kv: np.ndarray, q: np.ndarray, qd: np.ndarray,
                        q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        # the note's auxiliary input (control.auxiliary_input, written out: numpy only)
        v = qdd_ref - kp * (q - q_ref) - kv * (qd - qd_ref)
        return self.inverse_dynamics(q, qd, v)

    # ------------------------------------------------------------------ derivatives

    def inverse_dynamics_derivatives(self, q: np.ndarray, qd: np.ndarray,
                                     qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """du/dq and du/dqd (N, nq, nq), by the complex step through :func:`rnea`."""
        q, qd, qdd = self._states(q), self._states(qd), self._states(qdd)
        return (complex_step(lambda z: rnea(self.desc, z, qd, qdd), q),
                complex_step(lambda z: rnea(self.desc, q, z, qdd), qd))

    def forward_dynamics_derivatives(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """dqdd/dq, dqdd/dqd and M^-1 (N, nq, nq): the implicit function theorem on
        rnea(q, qd, qdd) = u at qdd = forward_dynamics, with rnea's complex-step
        derivatives."""
        return forward_dynamics_derivatives(self, q, qd, u)

    def computed_torque_derivatives(self, kp: np.ndarray, kv: np.ndarray, q: np.ndarray,
                                    qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
                                    qdd_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """du/dq and du/dqd of the law (N, nq, nq), by the complex step through
        :meth:`computed_torque` (q and qd enter the auxiliary input too)."""
        q, qd = self._states(q), self._states(qd)
        return (complex_step(lambda z: self.computed_torque(kp, kv, z, qd, q_ref, qd_ref,
                                                            qdd_ref), q),
                complex_step(lambda z: self.computed_torque(kp, kv, q, z, q_ref, qd_ref,
                                                            qdd_ref), qd))

    # ------------------------------------------------------------------ regressors

    def _rigid(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
               gravity: bool) -> np.ndarray:
        """(N, nq, 10 nq): the rigid-body efforts per body parameter (ctcgen.model.
        parameters' order per actuated joint i: m, m c, I about the origin of the joint's
        child frame, in that frame), from one forward pass of :func:`rnea`. rnea's
        backward pass is linear in each link's (m, m c, I_o): in the world frame the link's
        force is m a + (dw x + w x w x) R (m c) and its moment about its origin
        I dw + w x I w + R (m c) x a with I = R I_o R^T; a joint k above the link carries the
        force (prismatic: z_k . f) and the moment about its child's origin p_k
        (revolute: z_k . (n + (p - p_k) x f)), and no other joint sees the link."""
        desc = self.desc
        n, nq = q.shape
        state, axes = _forward(desc, q, qd, qdd, gravity)
        above = {j.child: j for j in desc.joints}
        Y = np.zeros((n, nq, 10 * nq), dtype=np.result_type(q, qd, qdd))
        pairs = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
        for j in desc.actuated:
            R, p, w, dw, a = state[j.child]
            f = np.zeros((n, 10, 3), dtype=Y.dtype)
            m = np.zeros((n, 10, 3), dtype=Y.dtype)
            f[:, 0] = a
            for k in range(3):
                e = R[:, :, k]
                f[:, 1 + k] = np.cross(dw, e) + np.cross(w, np.cross(w, e))
                m[:, 1 + k] = np.cross(e, a)
            for col, (r, c) in enumerate(pairs, start=4):
                er, ec = R[:, :, r], R[:, :, c]

                def rotated(v: np.ndarray, er: np.ndarray = er, ec: np.ndarray = ec,
                            r: int = r, c: int = c) -> np.ndarray:
                    """R E R^T v, E the unit inertia with E_rc = E_cr = 1."""
                    dot = np.einsum("bi,bi->b", ec, v)[:, None] * er
                    if r == c:
                        return dot
                    return dot + np.einsum("bi,bi->b", er, v)[:, None] * ec

                m[:, col] = rotated(dw) + np.cross(w, rotated(w))
            block = slice(10 * j.index, 10 * j.index + 10)
            link = j.child
            while link in above:
                up = above[link]
                if up.type == "revolute":
                    arm = (p - state[up.child][1])[:, None, :]
                    Y[:, up.index, block] = np.einsum("bi,bci->bc", axes[up.name],
                                                      m + np.cross(arm, f))
                elif up.type == "prismatic":
                    Y[:, up.index, block] = np.einsum("bi,bci->bc", axes[up.name], f)
                link = up.parent
        return Y

    @staticmethod
    def _with_joints(body: np.ndarray, friction: tuple[np.ndarray, np.ndarray, np.ndarray]
                     ) -> np.ndarray:
        """(N, nq, 13 nq): ``body`` (N, nq, 10 nq), then the joint columns (qd, sign(qd),
        acceleration) of ``friction``."""
        v, s, a = friction
        n, nq = v.shape
        joints = np.zeros((n, nq, 3 * nq), dtype=np.result_type(body, v, a))
        for j in range(nq):
            joints[:, j, 3 * j:3 * j + 3] = np.stack([v[:, j], s[:, j], a[:, j]], axis=1)
        return np.concatenate([body, joints], axis=2)

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Y (N, nq, 13 nq) with inverse_dynamics = Y pi, by linearity of :func:`rnea`."""
        q, qd, qdd = self._states(q), self._states(qd), self._states(qdd)
        return self._with_joints(self._rigid(q, qd, qdd, gravity=True), (qd, np.sign(qd), qdd))

    def regressor_sl(self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                     qdd_r: np.ndarray) -> np.ndarray:
        """Y (N, nq, 13 nq) with Y pi = M qdd_r + C(q, qd) qd_r + G - u_f(qd): the
        velocity term c(v) = C(q, v) v is quadratic with symmetric coefficients, so
        C(q, qd) qd_r = (c(qd + qd_r) - c(qd) - c(qd_r)) / 2."""
        q, qd, qd_r, qdd_r = (self._states(x) for x in (q, qd, qd_r, qdd_r))
        zero = np.zeros_like(q)

        def c(v: np.ndarray) -> np.ndarray:
            return self._rigid(q, v, zero, gravity=False)
        body = (self._rigid(q, zero, qdd_r, gravity=True)
                + (c(qd + qd_r) - c(qd) - c(qd_r)) / 2)
        return self._with_joints(body, (qd, np.sign(qd), qdd_r))

    def base_parameters(self) -> Any:
        """The base parameters of :meth:`regressor` (:func:`ctcgen.model.parameters.base_map`
        at the states and seed the kernels' are computed from). A function of the
        description alone, kept for the last few descriptions (``verify`` builds a
        reference for its own rows and one for the adaptive defaults' row, and the rank
        decision's SVD of the stacked Y is most of the map's cost)."""
        return _base_parameters(self.desc)

    def base_regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Y_b (N, nq, nb): the base columns of :meth:`regressor`, chosen from this
        reference's own Y."""
        return self.regressor(q, qd, qdd)[:, :, list(self.base_parameters().columns)]

    def base_regressor_sl(self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                          qdd_r: np.ndarray) -> np.ndarray:
        """Y_b,sl (N, nq, nb): the base columns of :meth:`regressor_sl`."""
        return self.regressor_sl(q, qd, qd_r, qdd_r)[:, :, list(self.base_parameters().columns)]


@functools.lru_cache(maxsize=8)
def _base_parameters(desc: RobotDescription) -> Any:
    """:meth:`NumericReference.base_parameters` of ``desc`` (descriptions compare and hash
    by value)."""
    from .parameters import SEED, STATES, base_map, sample_states

    joints = desc.actuated
    xs = sample_states(np.array([j.lower for j in joints]), np.array([j.upper for j in joints]),
                       np.array([j.type == "revolute" for j in joints]), STATES, SEED)
    Y = NumericReference(desc).regressor(*xs)
    names = tuple(f"p{k}" for k in range(Y.shape[2]))
    base = base_map(Y.reshape(-1, Y.shape[2]), names, states=STATES, seed=SEED)
    base.matrix.setflags(write=False)  # shared by every caller of the same description
    return base


__all__ = ["NumericReference", "complex_step", "forward_dynamics_derivatives", "rnea"]
