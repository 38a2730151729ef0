"""The Slotine-Li adaptive law on the base parameters, and its default settings.

With e = q - q_ref and Lambda = diag(lam) (per joint, [1/s]):

    s     = (qd - qd_ref) + Lambda e          (the sliding variable)
    qd_r  = qd_ref - Lambda e                 (so that s = qd - qd_r)
    qdd_r = qdd_ref - Lambda (qd - qd_ref)
    u          = Y_b(q, qd, qd_r, qdd_r) pi_hat - K_D s
    pi_hat_dot = -Gamma Y_b(q, qd, qd_r, qdd_r)^T s      (then projected, see below)

Y_b is the Slotine-Li base regressor, Y_b pi_b = M qdd_r + C(q, qd) qd_r + G - u_f(qd)
with the Christoffel C (``NAME_base_regressor_sl``), K_D = diag(kd) and Gamma =
diag(gamma). On a plant of this structure with base parameters pi_b the closed loop is
M s' + (C + K_D) s = Y_b (pi_hat - pi_b), and V = s^T M s / 2 + (pi_hat - pi_b)^T
Gamma^-1 (pi_hat - pi_b) / 2 has V' = -s^T K_D s <= 0 (M' - 2 C is skew-symmetric).

Projection: each estimate is kept in a box [lower, upper] (-inf, +inf: no bound): the
rate of a component at its lower bound that points below it (or at its upper bound,
above it) is set to zero, which keeps V' <= -s^T K_D s when the true value is in the box
(Gamma diagonal). The default box is [0, inf) for the base parameters that are
non-negative in every physically consistent model (a positive combination of masses,
diagonal inertias about the body origin, friction and armature) and unbounded for the
others.

Default settings (:func:`settings`), from a settling time t_s per joint and the build's
:class:`Scaling` of the model:

- lam = w0 = P / t_s (P of :func:`ctcgen.control.settling_constant`), kd = lam m_i with
  m_i = max over sampled q of M_ii(q). For a joint with a constant inertia m (the
  pendulum) the error then obeys e'' + 2 w0 e' + w0^2 e = 0 with an exact model: the
  plain law's kp = w0^2, kv = 2 w0, and the same settling time.
- gamma_b = adaptation lam_mean^2 / g_b, with g_b = mean over the sampled states of
  sum_i Y_b[i, b]^2 / m_i, the scale of base parameter b's effect on the efforts in the
  description's model (Y_b's column b is the effort per unit of pi_b; m_i the inertias
  above). Near convergence the estimates move as pi_tilde' ~ -Gamma Y_b^T K_D^-1 Y_b
  pi_tilde; this gamma makes each diagonal entry of that rate, averaged over the
  states, ``adaptation`` times lam_mean [1/s] (a diagonal, Jacobi, scaling). Scaling by
  the parameters' magnitudes instead (gamma_b ~ |pi_b|^2) spreads the rates over five
  decades on the double pendulum's excitation trajectory (docs/control.md).

NumPy only; :mod:`ctcgen.emit` computes the :class:`Scaling` of a build from its kernels.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .control import settling_constant
from .parameters import BaseParameters

#: The entries of pi that are >= 0 in every physically consistent model (by the prefix
#: of their name: masses, diagonal entries of the inertia about the body origin, friction
#: and armature).
NON_NEGATIVE = ("m_", "I_xx_", "I_yy_", "I_zz_", "viscous_", "coulomb_", "armature_")

#: The default rate factor of :func:`settings`: the estimates' own rate is half the error
#: loop's lam. Faster adaptation (1 and above) makes the estimates and s oscillate and
#: converge more slowly on the double pendulum's excitation trajectory; 0.1 is slow
#: (docs/control.md has the sweep).
ADAPTATION = 0.5


@dataclass(frozen=True)
class Adaptive:
    """The settings of the adaptive law; the Python side of ``NAME_adaptive_t``.

    ``lam``, ``kd``: (nq,) [1/s] and [effort s / unit of q]; ``gamma``, ``lower``,
    ``upper``: (nb,) (Gamma's diagonal, the projection box). Settings made by a kernel
    carry their C struct (``struct``)."""

    lam: np.ndarray
    kd: np.ndarray
    gamma: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    struct: Any = field(default=None, compare=False, repr=False)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Adaptive, tuple(np.array(x) for x in (self.lam, self.kd, self.gamma,
                                                        self.lower, self.upper)))


@dataclass(frozen=True)
class Scaling:
    """What the default settings are made from (the manifest's "adaptive" entry):
    ``inertia`` (nq,) m_i = max M_ii over the sampled q; ``sensitivity`` (nb,) g_b;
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
    sensitivity = np.mean(np.einsum("nib,i->nb", Y * Y, 1.0 / inertia), axis=0)
    signs = [n.startswith(NON_NEGATIVE) for n in base.names]
    lower = np.full(base.nb, -np.inf)
    for b, row in enumerate(base.matrix):
        used = np.flatnonzero(row)
        if all(signs[k] and row[k] > 0 for k in used):
            lower[b] = 0.0
    return Scaling(inertia, sensitivity, lower, np.full(base.nb, np.inf))


def settings(s: Scaling, t_s: Any, threshold: float = 0.02,
             adaptation: float = ADAPTATION) -> Adaptive:
    """The default :class:`Adaptive` for settling times ``t_s`` [s] (scalar or (nq,))
    and the rate factor ``adaptation`` (>= 0; see the module docstring)."""
    t = np.broadcast_to(np.asarray(t_s, dtype=float), s.inertia.shape)
    if np.any(~np.isfinite(t)) or np.any(t <= 0):
        raise ValueError(f"settling times must be finite and > 0, got {t}")
    if not (np.isfinite(adaptation) and adaptation >= 0):
        raise ValueError(f"adaptation must be finite and >= 0, got {adaptation}")
    lam = settling_constant(threshold) / t
    live = s.sensitivity > 0  # a base column is never zero; kept for a degenerate model
    gamma = np.zeros_like(s.sensitivity)
    gamma[live] = adaptation * float(np.mean(lam)) ** 2 / s.sensitivity[live]
    return Adaptive(lam, lam * s.inertia, gamma, s.lower.copy(), s.upper.copy())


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


def law(a: Adaptive, Yb: np.ndarray, s: np.ndarray,
        pi_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u (..., nq) and pi_hat_dot (..., nb) from the base regressor at (q, qd, qd_r,
    qdd_r), Yb (..., nq, nb), the sliding variable s (..., nq) and the estimates
    pi_hat (..., nb)."""
    u = np.einsum("...ib,...b->...i", Yb, pi_hat) - a.kd * s
    rate = -a.gamma * np.einsum("...ib,...i->...b", Yb, s)
    return u, project(pi_hat, rate, a.lower, a.upper)


def lyapunov(M: np.ndarray, s: np.ndarray, pi_error: np.ndarray,
             gamma: np.ndarray) -> np.ndarray:
    """V = s^T M s / 2 + pi_error^T Gamma^-1 pi_error / 2 per sample, over the adapted
    parameters (gamma > 0); M (N, nq, nq), s (N, nq), pi_error (N, nb)."""
    live = gamma > 0
    kinetic = 0.5 * np.einsum("ni,nij,nj->n", s, M, s)
    return kinetic + 0.5 * np.sum(pi_error[:, live] ** 2 / gamma[live], axis=1)
