"""Compiled kernels against the SymPy reference (used by ``ctcgen verify`` and the tests).

Error measure, per function: the largest over all sampled states of

    ||compiled - reference||_inf / max(||reference||_inf, floor)

where ``floor`` is 1e-3 times the largest ``||reference||_inf`` over the sample:
a normwise relative error that compares near-zero outputs (G at the bottom of a
pendulum, C with a straight elbow) absolutely, at 1e-3 of the function's scale,
instead of dividing roundoff by zero. Where a function vanishes identically (C of a
one-joint robot) even that scale is roundoff: differences below 64 eps times the
physical scale (see :func:`roundoff`) then count as zero.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .control import auxiliary_input
from .dynamics import Dynamics

TOLERANCE = {"double": 1e-10, "float": 1e-4}


class Reference:
    """Numeric evaluation of a :class:`Dynamics` model, vectorised over states (N, nq).

    The SymPy expressions are evaluated exactly as derived, through CasADi's virtual
    machine (one node per SymPy node; no simplification). When the model was derived
    without C (large robots), C is the Christoffel matrix of the SymPy M, with the
    derivatives of M taken exactly by algorithmic differentiation:
    C = (Mdot + J - J^T) / 2, J = d(M qd)/dq.
    """

    def __init__(self, dyn: Dynamics):
        import casadi as ca

        from .translate import SympyToCasadi

        self.dyn = dyn
        self.nq = n = dyn.nq
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        tr = SympyToCasadi({**{s: q[i] for i, s in enumerate(dyn.q)},
                            **{s: qd[i] for i, s in enumerate(dyn.qd)}})
        M = tr.matrix(dyn.M)
        if dyn.C is not None:
            C = tr.matrix(dyn.C)
        else:
            J = ca.jacobian(ca.mtimes(M, qd), q)
            C = 0.5 * (ca.jtimes(M, q, qd) + J - J.T)
        self._M = ca.Function("M", [q], [M])
        self._C = ca.Function("C", [q, qd], [C])
        self._G = ca.Function("G", [q], [tr.matrix(dyn.G)])
        self._u_f = ca.Function("u_f", [qd], [tr.matrix(dyn.u_f)])
        self._V = ca.Function("V", [q], [tr(dyn.V)])

    @staticmethod
    def _eval(f, *xs: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
        """Evaluate ``f`` at N states; matrices come back as (N, rows, cols)."""
        xs2 = [np.atleast_2d(np.asarray(x, dtype=float)) for x in xs]
        n = xs2[0].shape[0]
        out = np.array(f.map(n)(*[x.T for x in xs2]))  # (rows, cols * N)
        rows, cols = f.size1_out(0), f.size2_out(0)
        return out.reshape(rows, n, cols).transpose(1, 0, 2)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self._eval(self._M, q)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._eval(self._C, q, qd)

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        return self._eval(self._G, q)[..., 0]

    def friction_force(self, qd: np.ndarray) -> np.ndarray:
        return self._eval(self._u_f, qd)[..., 0]

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        return self._eval(self._V, q)[..., 0, 0]

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return (np.einsum("nij,nj->ni", self.coriolis_matrix(q, qd), qd)
                + self.gravity_vector(q) - self.friction_force(qd))

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return np.einsum("nij,nj->ni", self.mass_matrix(q), qdd) + self.nonlinear_effects(q, qd)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        rhs = u - self.nonlinear_effects(q, qd)
        return np.linalg.solve(self.mass_matrix(q), rhs[..., None])[..., 0]

    def computed_torque(self, kp: np.ndarray, kv: np.ndarray, q: np.ndarray, qd: np.ndarray,
                        q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        v = auxiliary_input(kp, kv, q, qd, q_ref, qd_ref, qdd_ref)
        return self.inverse_dynamics(q, qd, v)


def sample_states(dyn: Dynamics, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``n`` random states within joint limits (or +-pi rad / +-0.5 m), then edge states:
    zero velocity, zero acceleration, large angles (+-10 rad) on unbounded revolute joints."""
    rng = np.random.default_rng(seed)
    joints = dyn.desc.actuated
    nq = dyn.nq
    lo = np.array([j.lower if np.isfinite(j.lower) else (-np.pi if j.type == "revolute" else -0.5)
                   for j in joints])
    hi = np.array([j.upper if np.isfinite(j.upper) else (np.pi if j.type == "revolute" else 0.5)
                   for j in joints])
    q = rng.uniform(lo, hi, (n, nq))
    qd = rng.uniform(-3, 3, (n, nq))
    qdd = rng.uniform(-10, 10, (n, nq))
    edges_q = [np.zeros(nq), lo, hi, np.where([j.type == "revolute" and not np.isfinite(j.lower)
                                                 for j in joints], 10.0, (lo + hi) / 2)]
    eq = np.array(edges_q)
    e = len(eq)
    q = np.vstack([q, eq, eq])
    qd = np.vstack([qd, np.zeros((e, nq)), rng.uniform(-3, 3, (e, nq))])
    qdd = np.vstack([qdd, np.zeros((e, nq)), np.zeros((e, nq))])
    n_all = q.shape[0]
    q_ref = q + rng.uniform(-0.5, 0.5, (n_all, nq))
    qd_ref = rng.uniform(-1, 1, (n_all, nq))
    qdd_ref = rng.uniform(-5, 5, (n_all, nq))
    u = rng.uniform(-5, 5, (n_all, nq))
    return {"q": q, "qd": qd, "qdd": qdd, "u": u, "q_ref": q_ref, "qd_ref": qd_ref,
            "qdd_ref": qdd_ref}


def relative_error(got: np.ndarray, want: np.ndarray, atol: float = 0.0) -> float:
    """The normwise relative error described in this module's docstring. Differences
    up to ``atol`` count as roundoff (zero): for outputs that vanish identically (C of
    a one-joint robot), where the relative error of roundoff would be meaningless."""
    n = want.shape[0]
    g, w = got.reshape(n, -1).astype(float), want.reshape(n, -1)
    scale = np.max(np.abs(w), axis=1)
    floor = max(1e-3 * float(np.max(scale)), np.finfo(float).tiny)
    diff = np.max(np.abs(g - w), axis=1)
    diff = np.where(diff <= atol, 0.0, diff)
    err = diff / np.maximum(scale, floor)
    return float(np.max(err)) if np.all(np.isfinite(err)) else float("inf")


def roundoff(reference: "Reference", q: np.ndarray, qd: np.ndarray,
             qdd: np.ndarray | None = None) -> dict[str, float]:
    """Absolute roundoff thresholds from the physical scale of the sample: 64 eps
    times |M| |qd| for C, |M| |g| for G, |M| (|qd|^2 + |g|) for C qd + G - u_f, and
    |M| (|qdd| + |qd|^2 + |g|) for the efforts."""
    eps = 64 * np.finfo(float).eps
    m = float(np.max(np.abs(reference.mass_matrix(q))))
    g = float(np.linalg.norm(reference.dyn.desc.gravity))
    v = float(np.max(np.abs(qd)))
    a = float(np.max(np.abs(qdd))) if qdd is not None else 0.0
    return {"coriolis_matrix": eps * m * v, "gravity_vector": eps * m * g,
            "nonlinear_effects": eps * m * (v * v + g),
            "inverse_dynamics": eps * m * (a + v * v + g),
            "computed_torque": eps * m * (a + v * v + g)}


@dataclass(frozen=True)
class VerifyReport:
    """Max relative error per function, the tolerance and the number of states."""

    errors: dict[str, float]
    tolerance: float
    states: int

    @property
    def ok(self) -> bool:
        return all(e <= self.tolerance for e in self.errors.values())

    def lines(self) -> list[str]:
        out = [f"{'function':<26} {'max rel. error':>15}   (tolerance {self.tolerance:.0e}, "
               f"{self.states} states)"]
        for name, e in self.errors.items():
            flag = "ok" if e <= self.tolerance else "FAIL"
            out.append(f"{name:<26} {e:>15.3e}   {flag}")
        return out


def verify(kernel: Any, dyn: Dynamics, n: int = 1000, seed: int = 0,
           reference: Reference | None = None) -> VerifyReport:
    """Evaluate every compiled function against the SymPy reference at ``n`` + edge states."""
    ref = reference or Reference(dyn)
    s = sample_states(dyn, n, seed)
    if kernel.manifest["real"] == "float":
        # Compare arithmetic, not input quantisation: the reference sees the same
        # float32-rounded inputs as the kernel.
        s = {k: v.astype(np.float32).astype(float) for k, v in s.items()}
    q, qd, qdd, u = s["q"], s["qd"], s["qdd"], s["u"]
    t_s = np.linspace(0.5, 2.0, dyn.nq)
    if kernel.manifest["real"] == "float":
        t_s = t_s.astype(np.float32).astype(float)
    g = kernel.gains_from_settling_time(t_s)
    kp = np.broadcast_to(g.kp, q.shape)
    kv = np.broadcast_to(g.kv, q.shape)
    precision = kernel.manifest["real"]
    from .control import gains as python_gains

    want_g = python_gains(t_s, dyn.desc.controller.threshold)
    atol = roundoff(ref, q, qd, np.concatenate([qdd, s["qdd_ref"]]))
    errors = {
        "mass_matrix": relative_error(kernel.mass_matrix(q), ref.mass_matrix(q)),
        "coriolis_matrix": relative_error(kernel.coriolis_matrix(q, qd),
                                          ref.coriolis_matrix(q, qd),
                                          atol["coriolis_matrix"]),
        "gravity_vector": relative_error(kernel.gravity_vector(q), ref.gravity_vector(q),
                                         atol["gravity_vector"]),
        "friction_force": relative_error(kernel.friction_force(qd), ref.friction_force(qd)),
        "nonlinear_effects": relative_error(kernel.nonlinear_effects(q, qd),
                                            ref.nonlinear_effects(q, qd),
                                            atol["nonlinear_effects"]),
        "inverse_dynamics": relative_error(kernel.inverse_dynamics(q, qd, qdd),
                                           ref.inverse_dynamics(q, qd, qdd),
                                           atol["inverse_dynamics"]),
        "forward_dynamics": relative_error(kernel.forward_dynamics(q, qd, u),
                                           ref.forward_dynamics(q, qd, u)),
        "computed_torque": relative_error(
            kernel.computed_torque(g, q, qd, s["q_ref"], s["qd_ref"], s["qdd_ref"]),
            ref.computed_torque(kp, kv, q, qd, s["q_ref"], s["qd_ref"], s["qdd_ref"]),
            atol["computed_torque"]),
        "gains_from_settling_time": relative_error(
            np.concatenate([g.kp, g.kv])[None], np.concatenate([want_g.kp, want_g.kv])[None]),
    }
    return VerifyReport(errors, TOLERANCE[precision], q.shape[0])
