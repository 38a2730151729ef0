"""The Slotine-Li adaptive law on the base parameters, and its default settings.

With e = q - q_ref and Lambda = diag(lam) (per joint, [1/s]):

    s     = (qd - qd_ref) + Lambda e          (the sliding variable)
    qd_r  = qd_ref - Lambda e                 (so that s = qd - qd_r)
    qdd_r = qdd_ref - Lambda (qd - qd_ref)
    u          = Y_b(q, qd, qd_r, qdd_r) pi_hat - K_D(q) s
    K_D(q)     = D M(q) D,  D = diag(sqrt(kd))              (kd [1/s] per joint)
    pi_hat_dot = -Gamma Y_b(q, qd, qd_r, qdd_r)^T s - eps(s) L (pi_hat - pi_nom)
                                                          (then projected, see below)
    eps(s)     = max_i |s_i| / lam_i                      (in the joints' units, rad or m)

Y_b is the Slotine-Li base regressor, Y_b pi_b = M qdd_r + C(q, qd) qd_r + G - u_f(qd)
with the Christoffel C (``NAME_base_regressor_sl``), M(q) the description's mass matrix
(``NAME_mass_matrix``, the model's, not the estimates') and Gamma = diag(gamma). On a
plant of this structure with base parameters pi_b the closed loop is
M s' + (C + K_D(q)) s = Y_b (pi_hat - pi_b), and V = s^T M s / 2 + (pi_hat - pi_b)^T
Gamma^-1 (pi_hat - pi_b) / 2 has V' = -s^T K_D(q) s <= 0 (M' - 2 C is skew-symmetric)
without the leak (L = 0). The argument needs K_D symmetric positive definite at each
instant, not constant: D M(q) D is, for every q (M is SPD, D diagonal with kd > 0), and
V' <= -min_q lambda_min(K_D(q)) |s|^2 still bounds s in L2. With an exact model and
kd = lam (the default) the error obeys M s' + C s = -lam M s, i.e. s' = -lam s -
M^-1 C s.

**Why K_D follows M(q).** A diagonal K_D (kd_i [effort s per unit of q], as before) is a
damping whose rate on joint i is kd_i / M_ii(q): set from max_q M_ii it is lam where the
joint's inertia is largest, and 500 times lam on a Kinova's first joint where it is
smallest, beyond the sampled loop's stability limit at 1 kHz (docs/control.md, "The gain
K_D"). K_D(q) = D M(q) D gives every joint the rate kd_i at every q (M^-1 K_D = lam I
for kd = lam), transforms as M does under a change of the joints' units or scale
(q = S q': K_D' = S K_D S), so the sampled loop's rate kd T is what the control period
T allows, for any robot and any pose.

The leak (e-modification, Narendra and Annaswamy 1987; L = diag(leak) [1/(s unit of
q)], pi_nom the model's base parameters) pulls the estimates back to the model's values
in proportion to the tracking error: it bounds the drift of a step's transient (no
excitation) and vanishes as s -> 0, so it leaves pi_tilde = 0 an equilibrium on an
exciting trajectory. V' = -s^T K_D s - eps sum_b (leak_b / gamma_b) pi_tilde_b
(pi_hat_b - pi_nom_b) < 0 whenever the (leak / gamma)-weighted |pi_tilde| exceeds that
of pi_b - pi_nom: the estimates are bounded; that they converge still needs persistent
excitation.

Projection: each estimate is kept in a box [lower, upper] (-inf, +inf: no bound): the
rate of a component at its lower bound that points below it (or at its upper bound,
above it) is set to zero, which keeps V' <= -s^T K_D s when the true value is in the box
(Gamma diagonal). The default box is [0, inf) for the base parameters that are
non-negative in every physically consistent model (a positive combination of masses,
diagonal inertias about the body origin, friction and armature) and unbounded for the
others.

Default settings (:func:`settings`), from a settling time t_s per joint and the build's
:class:`Scaling` of the model:

- lam = w0 = P / t_s (P of :func:`ctcgen.core.settling.settling_constant`), kd = lam.
  With an exact model and a constant M (the pendulum) the error then obeys
  e'' + 2 w0 e' + w0^2 e = 0: the plain law's kp = w0^2, kv = 2 w0, and the same
  settling time.
- gamma_b = adaptation lam_mean^2 / g_b, with g_b = mean over the sampled states of
  (Y_b^T M^-1 Y_b)_bb, the scale of base parameter b's effect on the efforts in the
  description's model, in M^-1's metric (Y_b's column b is the effort per unit of pi_b).
  Near convergence the estimates move as pi_tilde' ~ -Gamma Y_b^T K_D^-1 Y_b pi_tilde
  with K_D^-1 = M^-1 / lam (kd = lam); this gamma makes each diagonal entry of that
  rate, averaged over the states, ``adaptation`` times lam_mean [1/s] (a diagonal,
  Jacobi, scaling), invariant to the units and scaling of the joints. Scaling by the
  parameters' magnitudes instead (gamma_b ~ |pi_b|^2) spreads the rates over five
  decades on the double pendulum's excitation trajectory (docs/control.md).
- leak_b = leakage adaptation lam_mean (0 where gamma_b is 0), pi_nom the model's base
  parameters: a step of e rad leaks at ``leakage`` e times the adaptation rate.

NumPy only; :mod:`ctcgen.codegen.plan` computes the :class:`Scaling` of a build from its
kernels. :func:`whiten` solves with M by a Cholesky factorisation written in elementwise
numpy (no LAPACK), so the defaults written into a build are the same bits on every host.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.settling import settling_constant
from ..model.parameters import BaseParameters

#: The entries of pi that are >= 0 in every physically consistent model (by the prefix
#: of their name: masses, diagonal entries of the inertia about the body origin, friction
#: and armature).
NON_NEGATIVE = ("m_", "I_xx_", "I_yy_", "I_zz_", "viscous_", "coulomb_", "armature_")

#: The default rate factor of :func:`settings`: the estimates' own rate is half the error
#: loop's lam. Faster adaptation (1 and above) makes the estimates and s oscillate and
#: converge more slowly on the double pendulum's excitation trajectory; 0.1 is slow
#: (docs/control.md has the sweep).
ADAPTATION = 0.5

#: The default leak factor of :func:`settings` (e-modification): none. A leak strong
#: enough to hold the estimates through a step's transient (10: the double pendulum's
#: default step scenario ends 6.9 instead of 40 off, its overshoot 0.3 % instead of
#: 9.1 %) biases them on an excitation trajectory (8.0 instead of 1.2e-2 off; 0.1 keeps
#: them within 1.5e-2): a choice per task, ``controller: {leakage: ...}`` (docs/control.md
#: has the sweep, bench/adaptive.py).
LEAKAGE = 0.0


@dataclass(frozen=True)
class Adaptive:
    """The settings of the adaptive law; the Python side of ``NAME_adaptive_t``.

    ``lam``, ``kd``: (nq,) [1/s] (K_D(q) = D M(q) D, D = diag(sqrt(kd))); ``gamma``, ``lower``,
    ``upper``: (nb,) (Gamma's diagonal, the projection box); ``leak``, ``nominal``:
    (nb,) the leak's rates [1/(s unit of q)] and the values it pulls towards (None: no
    leak, zeros). Settings made by a kernel carry their C struct (``struct``)."""

    lam: np.ndarray
    kd: np.ndarray
    gamma: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    leak: np.ndarray | None = None
    nominal: np.ndarray | None = None
    struct: Any = field(default=None, compare=False, repr=False)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Adaptive, tuple(None if x is None else np.array(x)
                                for x in (self.lam, self.kd, self.gamma, self.lower,
                                          self.upper, self.leak, self.nominal)))

    def leak_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """(leak, nominal) as arrays (zeros for None)."""
        zero = np.zeros_like(np.asarray(self.gamma, dtype=float))
        return (zero if self.leak is None else np.asarray(self.leak, dtype=float),
                zero if self.nominal is None else np.asarray(self.nominal, dtype=float))


@dataclass(frozen=True)
class Scaling:
    """What the default settings are made from (the manifest's "adaptive" entry):
    ``inertia`` (nq,) m_i = max M_ii over the sampled q (reported: the gain no longer
    uses it); ``sensitivity`` (nb,) g_b;
    ``lower``, ``upper`` (nb,) the default box."""

    inertia: np.ndarray
    sensitivity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def manifest(self) -> dict[str, Any]:
        """As JSON data (an infinite bound as null)."""
        def bound(x: np.ndarray) -> list[float | None]:
            return [float(v) if np.isfinite(v) else None for v in x]
        return {"inertia": self.inertia.tolist(), "sensitivity": self.sensitivity.tolist(),
                "lower": bound(self.lower), "upper": bound(self.upper)}

    @classmethod
    def from_manifest(cls, entry: dict[str, Any]) -> Scaling:
        def bound(x: list[float | None], inf: float) -> np.ndarray:
            return np.array([inf if v is None else v for v in x], dtype=float)
        return cls(np.array(entry["inertia"], dtype=float),
                   np.array(entry["sensitivity"], dtype=float),
                   bound(entry["lower"], -np.inf), bound(entry["upper"], np.inf))


def scaling(base: BaseParameters, mass_matrices: np.ndarray,
            base_regressors: np.ndarray) -> Scaling:
    """The :class:`Scaling` of a model from M at sampled q (N, nq, nq) and its base
    regressor Y_b at sampled states (N, nq, nb)."""
    M = np.asarray(mass_matrices, dtype=float)
    Y = np.asarray(base_regressors, dtype=float)
    inertia = np.max(np.diagonal(M, axis1=1, axis2=2), axis=0)
    Z = whiten(M, Y)
    sensitivity = np.mean(np.einsum("nib,nib->nb", Z, Z), axis=0)
    signs = [n.startswith(NON_NEGATIVE) for n in base.names]
    lower = np.full(base.nb, -np.inf)
    for b, row in enumerate(base.matrix):
        used = np.flatnonzero(row)
        if all(signs[k] and row[k] > 0 for k in used):
            lower[b] = 0.0
    return Scaling(inertia, sensitivity, lower, np.full(base.nb, np.inf))


def settings(s: Scaling, t_s: Any, threshold: float = 0.02,
             adaptation: float = ADAPTATION, *, nominal: np.ndarray,
             leakage: float = LEAKAGE) -> Adaptive:
    """The default :class:`Adaptive` for settling times ``t_s`` [s] (scalar or (nq,)),
    the rate factor ``adaptation`` (>= 0), the model's base parameters ``nominal``
    (nb,) and the leak factor ``leakage`` (>= 0; 0: the plain gradient law); see the
    module docstring."""
    t = np.broadcast_to(np.asarray(t_s, dtype=float), s.inertia.shape)
    if np.any(~np.isfinite(t)) or np.any(t <= 0):
        raise ValueError(f"settling times must be finite and > 0, got {t}")
    if not (np.isfinite(adaptation) and adaptation >= 0):
        raise ValueError(f"adaptation must be finite and >= 0, got {adaptation}")
    if not (np.isfinite(leakage) and leakage >= 0):
        raise ValueError(f"leakage must be finite and >= 0, got {leakage}")
    nom = np.array(nominal, dtype=float)
    if nom.shape != s.sensitivity.shape or not np.all(np.isfinite(nom)):
        raise ValueError(f"nominal must be {s.sensitivity.shape[0]} finite base parameters, "
                         f"got shape {nom.shape}")
    lam = settling_constant(threshold) / t
    live = s.sensitivity > 0  # a base column is never zero; kept for a degenerate model
    gamma = np.zeros_like(s.sensitivity)
    gamma[live] = adaptation * float(np.mean(lam)) ** 2 / s.sensitivity[live]
    leak = np.where(gamma > 0, leakage * adaptation * float(np.mean(lam)), 0.0)
    return Adaptive(lam, lam.copy(), gamma, s.lower.copy(), s.upper.copy(), leak, nom)


def whiten(M: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """L^-1 Y for M = L L^T (Cholesky), batched: M (..., nq, nq) symmetric positive
    definite, Y (..., nq, k); so that Y^T M^-1 Y = Z^T Z. Elementwise numpy in a fixed
    order (no BLAS or LAPACK: the same bits on every host)."""
    M, Y = np.asarray(M, dtype=float), np.asarray(Y, dtype=float)
    n = M.shape[-1]
    L = np.zeros_like(M)
    for j in range(n):
        d = M[..., j, j].copy()
        for k in range(j):
            d = d - L[..., j, k] * L[..., j, k]
        if not np.all(d > 0):
            raise ValueError("whiten: M is not positive definite at a sample")
        L[..., j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            x = M[..., i, j].copy()
            for k in range(j):
                x = x - L[..., i, k] * L[..., j, k]
            L[..., i, j] = x / L[..., j, j]
    Z = np.empty(np.broadcast_shapes(M.shape[:-1], Y.shape[:-1]) + Y.shape[-1:])
    for i in range(n):
        x = np.array(Y[..., i, :], dtype=float)
        for k in range(i):
            x = x - L[..., i, k, None] * Z[..., k, :]
        Z[..., i, :] = x / L[..., i, i, None]
    return Z


def damping(kd: np.ndarray, M: np.ndarray, s: np.ndarray) -> np.ndarray:
    """K_D(q) s = D M(q) D s, D = diag(sqrt(kd)): M (..., nq, nq), s (..., nq)."""
    d = np.sqrt(np.asarray(kd, dtype=float))
    return d * np.einsum("...ij,...j->...i", M, d * s)


def information(kd: np.ndarray, mass_matrices: np.ndarray,
                regressors: np.ndarray) -> np.ndarray:
    """W = mean over the samples of Y^T K_D(q)^-1 Y (nb, nb), from M (N, nq, nq) and Y
    (N, nq, nb) at the same states (K_D^-1 = D^-1 M^-1 D^-1)."""
    d = np.sqrt(np.asarray(kd, dtype=float))
    Z = whiten(mass_matrices, np.asarray(regressors, dtype=float) / d[:, None])
    return np.einsum("nib,nic->bc", Z, Z) / Z.shape[0]


def reference_motion(lam: np.ndarray, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray,
                     qd_ref: np.ndarray, qdd_ref: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, qd_r, qdd_r) of the law, elementwise (any leading batch shape)."""
    e, ed = q - q_ref, qd - qd_ref
    return ed + lam * e, qd_ref - lam * e, qdd_ref - lam * ed


def project(pi_hat: np.ndarray, rate: np.ndarray, lower: np.ndarray,
            upper: np.ndarray) -> np.ndarray:
    """``rate`` with the components that leave the box [lower, upper] at its faces set
    to zero."""
    out = np.array(rate, dtype=float)
    out[((pi_hat <= lower) & (out < 0)) | ((pi_hat >= upper) & (out > 0))] = 0.0
    return out


def error_size(lam: np.ndarray, s: np.ndarray) -> np.ndarray:
    """eps(s) = max_i |s_i| / lam_i (..., ): the leak's measure of the tracking error, in
    the joints' units (the position error that s amounts to; a step of e right after it)."""
    return np.asarray(np.max(np.abs(s) / lam, axis=-1))


def law(a: Adaptive, Yb: np.ndarray, M: np.ndarray, s: np.ndarray,
        pi_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u (..., nq) and pi_hat_dot (..., nb) from the base regressor at (q, qd, qd_r,
    qdd_r), Yb (..., nq, nb), the description's mass matrix M(q) (..., nq, nq), the
    sliding variable s (..., nq) and the estimates pi_hat (..., nb)."""
    leak, nominal = a.leak_terms()
    u = np.einsum("...ib,...b->...i", Yb, pi_hat) - damping(a.kd, M, s)
    rate = -a.gamma * np.einsum("...ib,...i->...b", Yb, s)
    rate = rate - error_size(a.lam, s)[..., None] * leak * (pi_hat - nominal)
    return u, project(pi_hat, rate, a.lower, a.upper)


def lyapunov(M: np.ndarray, s: np.ndarray, pi_error: np.ndarray,
             gamma: np.ndarray) -> np.ndarray:
    """V = s^T M s / 2 + pi_error^T Gamma^-1 pi_error / 2 per sample, over the adapted
    parameters (gamma > 0); M (N, nq, nq), s (N, nq), pi_error (N, nb)."""
    live = gamma > 0
    kinetic = 0.5 * np.einsum("ni,nij,nj->n", s, M, s)
    return kinetic + 0.5 * np.sum(pi_error[:, live] ** 2 / gamma[live], axis=1)


@dataclass(frozen=True)
class Excitation:
    """How a reference excites each base parameter under settings :class:`Adaptive`:
    the averaged linearisation of the estimates near convergence,
    pi_tilde' = -A' pi_tilde with A' = Gamma W, W = mean over the samples of
    Y_b^T K_D^-1 Y_b (Y_b at the reference, the law's s quasi-static: K_D s ~ Y_b
    pi_tilde). In the coordinates Gamma^-1/2 pi_tilde the matrix is the symmetric
    A = Gamma^1/2 W Gamma^1/2; ``eigenvalues`` (nb,) are its rates [1/s] (ascending)
    and ``rate`` (nb,) [1/s] per base parameter b is 1 / (A^+)_bb: the harmonic mean of
    the rates of the directions b takes part in, weighted by its share of each (a
    parameter in a direction of rate 0, unexcited, gets 0). Over a horizon T an error
    in b decays roughly as exp(-rate_b T); ``rate_b T`` below about 3 means b cannot
    be expected to converge in T, whatever the law does with the other parameters."""

    eigenvalues: np.ndarray
    rate: np.ndarray

    def e_folds(self, horizon: float) -> np.ndarray:
        """rate_b T: how many e-folds of its error each parameter gets over ``horizon``."""
        return self.rate * horizon


def excitation(a: Adaptive, base_regressors: np.ndarray, mass_matrices: np.ndarray,
               cutoff: float = 1e-12) -> Excitation:
    """The :class:`Excitation` of the base regressors ``base_regressors`` (N, nq, nb)
    sampled along a reference (Y_b(q_ref, qd_ref, qd_ref, qdd_ref)), with the
    description's M at the same q (N, nq, nq), under the settings ``a``; eigenvalues
    below ``cutoff`` times the largest count as 0 (unexcited). Only the adapted
    parameters (gamma > 0) are analysed; a held one gets rate 0."""
    W = information(a.kd, mass_matrices, base_regressors)
    g = np.sqrt(np.asarray(a.gamma, dtype=float))
    A = g[:, None] * W * g[None, :]
    A = 0.5 * (A + A.T)
    mu, V = np.linalg.eigh(A)
    live = mu > cutoff * max(float(mu[-1]), np.finfo(float).tiny)
    inv_diag = np.einsum("bk,k->b", V[:, live] ** 2, 1.0 / mu[live])
    # a parameter that takes part in an unexcited direction cannot converge
    dead = np.einsum("bk->b", V[:, ~live] ** 2) > 1e-6
    rate = np.where((inv_diag > 0) & ~dead & (g > 0), 1.0 / np.where(inv_diag > 0, inv_diag, 1.0),
                    0.0)
    return Excitation(np.where(live, mu, 0.0), rate)


def along_reference(a: Adaptive, base_regressors: np.ndarray, mass_matrices: np.ndarray,
                    adaptation: float = ADAPTATION) -> Adaptive:
    """``a`` with Gamma rescaled to the reference instead of the sampled states: gamma_b
    = adaptation lam_mean / W_bb with W = mean over ``base_regressors`` (N, nq, nb; Y_b
    along the reference, M (N, nq, nq) at the same q) of Y_b^T K_D(q)^-1 Y_b, so that
    each diagonal entry of Gamma W is adaptation lam_mean on this trajectory (the Jacobi
    scaling of the module docstring, on the run's own information). A column that is
    zero along the reference keeps its gamma. The leak keeps its rates."""
    w = np.diagonal(information(a.kd, mass_matrices, base_regressors)).copy()
    gamma = np.array(a.gamma, dtype=float)
    live = (w > 0) & (gamma > 0)
    gamma[live] = adaptation * float(np.mean(a.lam)) / w[live]
    return Adaptive(np.array(a.lam), np.array(a.kd), gamma, np.array(a.lower),
                    np.array(a.upper), a.leak, a.nominal)


def reference_torque(ref: Any, adaptive: Any, q: np.ndarray, qd: np.ndarray,
                     q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray,
                     pi_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The law on a reference model's own base regressor ``ref.base_regressor_sl`` and
    mass matrix ``ref.mass_matrix`` (the numpy Newton-Euler reference's): u (N, nq) and
    pi_hat_dot (N, nb), for verify."""
    q, qd, q_ref, qd_ref, qdd_ref = (np.atleast_2d(np.asarray(x, dtype=float))
                                     for x in (q, qd, q_ref, qd_ref, qdd_ref))
    s, qd_r, qdd_r = reference_motion(adaptive.lam, q, qd, q_ref, qd_ref, qdd_ref)
    pi_hat = np.atleast_2d(np.asarray(pi_hat, dtype=float))
    return law(adaptive, ref.base_regressor_sl(q, qd, qd_r, qdd_r), ref.mass_matrix(q), s,
               pi_hat)
