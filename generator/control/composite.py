"""The composite adaptive law (Slotine and Li 1989, "Composite adaptive control of robot
manipulators", Automatica 25(4); Applied Nonlinear Control section 9.3) with a
bounded-gain-forgetting least-squares gain: the numpy reference and a sampled loop.

The gradient law (:mod:`ctcgen.control.adaptive`) learns only from the tracking error s,
which stops carrying information as s -> 0, and its diagonal Gamma leaves the rates of
the averaged linearisation spread over six decades on a 6-joint arm (docs/control.md).
The composite law also learns from the prediction error of the *filtered* effort, which
needs no acceleration, and gives both terms the least-squares gain P, which follows the
information the run has gathered (so the slow directions are not left at Gamma's rate).

**The filtered regressor.** With the first-order filter F = lam_f / (p + lam_f) (p the
Laplace variable) and the plant's tau = Y_b(q, qd, qd, qdd) pi_b (the base
Slotine-Li regressor at qd_r = qd, qdd_r = qdd), split tau = d/dt (Y_p pi_b) + Y_r pi_b:

    Y_p(q, qd) pi = M(q) qd            Y_p = Y_b(q, 0, 0, qd) - Y_b(q, 0, 0, 0)
    Y_r(q, qd) pi = G + u_f-part - C^T qd
                                       Y_r = Y_b(q, qd, 0, 0) - Y_c,
    (Y_c)_i = sum_j qd_j [Y_b(q, qd, e_i, 0) - Y_b(q, qd, 0, 0)]_j     (C(q, qd)^T qd)

since d/dt (M qd) = M qdd + M' qd and M' = C + C^T (the Christoffel C): tau - d/dt(M qd)
= C qd + G - u_f - (C + C^T) qd. All pieces are values of the base regressor (nq + 3
evaluations), no derivative of it. F[d/dt x] = lam_f (x - F[x]) with F[x](0) = x(0), so

    W_f = lam_f (Y_p - F[Y_p]) + F[Y_r],    F[tau] = W_f pi_b   (exactly, any trajectory)

**The law.** s, qd_r, qdd_r and u as the gradient law; e_p = W_f pi_hat - F[u] (u the
effort applied, the plant's tau):

    u      = Y_b(q, qd, qd_r, qdd_r) pi_hat - K_D(q) s      (K_D(q) = D M(q) D, as there)
    pi_hat' = -P (Y_b^T s + kappa W_f^T K_D^-1 e_p) - eps(s) L (pi_hat - pi_nom)   (box)
    P'     = l(t) P - kappa P W_f^T K_D^-1 W_f P,   P(0) = c0 Gamma
    l(t)   = l0 max(0, 1 - rho(P) / k0),            rho(P) = max_b P_bb / gamma_b

kappa (``weight``, dimensionless) weighs the prediction against the tracking term (with
K_D^-1 both are efforts squared per effort-and-second, so Gamma W and P kappa W_f^T K_D^-1
W_f are rates). With V = s^T M s / 2 + pi_tilde^T P^-1 pi_tilde / 2 and (P^-1)' =
-l P^-1 + kappa W_f^T K_D^-1 W_f:

    V' = -s^T K_D s - kappa e_p~^T K_D^-1 e_p~ / 2 - l pi_tilde^T P^-1 pi_tilde / 2 <= 0

(e_p~ = W_f pi_tilde, the prediction error of a plant of the model's structure; no leak,
no box). So s -> 0 (tracking) as for the gradient law, and in addition pi_tilde -> 0
exponentially when W_f is persistently exciting (then P^-1 stays bounded below and
above, and with l(t) > 0 V decays exponentially). Bounded gain: P_bb <= gamma_b
max(k0, c0) for every b (the forgetting stops before rho reaches k0 and the update only
shrinks P), hence every entry of P is bounded (|P_bc| <= sqrt(P_bb P_cc)).

**Sampled (what the loop and firmware do), period T.** At each control update, from
the state at the update: W_f and e_p from the filter states; the information update
P^-1 <- P^-1 + T kappa W_f^T K_D^-1 W_f in its Woodbury form (an nq x nq solve,
P <- P - G S^-1 G^T, G = P W_f^T, S = K_D / (kappa T) + W_f G), which keeps P symmetric
positive definite for any T; pi_hat += T pi_hat' with that P, then the box (in P^-1's
metric, :func:`project`); P *= 1 + T l(t); the filters by Euler steps with the
sample's values, F[x] += T lam_f (x - F[x]) (the same for u, held over the period),
except F[Y_r], which is stepped one update late by the trapezoid of Y_r at the two ends
of the period (so W_f at an update uses the Y_r just computed). With u held the filtered
identity is then exact up to the trapezoid rule on Y_r pi over a period, O(T^2) (the
momentum part telescopes, u's is exact).
P is nb x nb (52^2 reals on the Kinova): it is updated at the control period, not
integrated with the plant's state.

NumPy only; the regressor and the plant are callables (a kernel's ``base_regressor_sl``
and ``forward_dynamics``, or :class:`~ctcgen.model.reference.NumericReference`'s).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .adaptive import Adaptive, damping, error_size, reference_motion

#: Default filter bandwidth factor: lam_f = FILTER * mean(lam) [1/s].
FILTER = 1.0
#: Default weight kappa of the prediction term: the prediction's information outweighs
#: the prior Gamma^-1 soon (on the double pendulum's multisine, 10 s at 1 kHz: kappa 1
#: -> 9 % of the estimates within 1 %, 100 -> 27 %, 1000 -> 91 %; bench/adaptive.py
#: --composite --weight K).
WEIGHT = 1000.0
#: Default initial gain: P(0) = GAIN Gamma, the gradient law's; also the forgetting's
#: bound k0. A larger P(0) makes the tracking term's start faster than the error loop
#: (c0 = 100: the double pendulum's estimates ran off at 1 kHz); the weight gives the data
#: their say instead.
GAIN = 1.0
#: Default forgetting rate l0 [1/s].
FORGETTING = 0.0

Regressor = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Composite:
    """The composite law's settings: the gradient law's ``adaptive`` (lam, kd, Gamma's
    diagonal as P's scale, the box, the leak), ``filter`` lam_f [1/s], ``weight`` kappa,
    ``gain`` c0 (P(0) = c0 Gamma), ``forgetting`` l0 [1/s] and ``bound`` k0 (the
    forgetting stops at max_b P_bb / gamma_b = k0; None: c0)."""

    adaptive: Adaptive
    filter: float
    weight: float = WEIGHT
    gain: float = GAIN
    forgetting: float = FORGETTING
    bound: float | None = None

    def __post_init__(self) -> None:
        for name in ("filter", "weight", "gain", "forgetting"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0) or (name in ("filter", "gain") and v <= 0):
                raise ValueError(f"composite {name} must be finite and "
                                 f"{'> 0' if name in ('filter', 'gain') else '>= 0'}, got {v}")
        if self.bound is not None and not (np.isfinite(self.bound) and self.bound > 0):
            raise ValueError(f"composite bound must be finite and > 0, got {self.bound}")

    @property
    def k0(self) -> float:
        return self.gain if self.bound is None else self.bound


def composite(a: Adaptive, filter: float | None = None, **kw: float) -> Composite:
    """:class:`Composite` on the gradient law's settings ``a``; ``filter`` default
    FILTER * mean(lam)."""
    lam_f = FILTER * float(np.mean(a.lam)) if filter is None else filter
    return Composite(a, lam_f, **kw)


@dataclass
class State:
    """The composite law's state between updates: ``pi_hat`` (nb,), ``P`` (nb, nb),
    ``Fp`` = F[Y_p], ``Fr`` = F[Y_r] (nq, nb), ``Fu`` = F[u] (nq,) and ``Yr`` the
    previous update's Y_r (None at the start; F[Y_r] takes the trapezoid of the two)."""

    pi_hat: np.ndarray
    P: np.ndarray
    Fp: np.ndarray
    Fr: np.ndarray
    Fu: np.ndarray
    Yr: np.ndarray | None = None


def _inputs(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, ...]:
    """The nq + 3 regressor inputs per state of :func:`pieces`, stacked: (q, 0, 0, qd),
    (q, 0, 0, 0), (q, qd, 0, 0), (q, qd, e_i, 0) for each i."""
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    n, nq = q.shape
    z = np.zeros_like(q)
    eye = np.broadcast_to(np.eye(nq), (n, nq, nq))
    Q = np.concatenate([q[:, None]] * (nq + 3), axis=1)
    QD = np.concatenate([z[:, None], z[:, None], qd[:, None]] + [qd[:, None]] * nq, axis=1)
    QR = np.concatenate([z[:, None], z[:, None], z[:, None], eye], axis=1)
    QDD = np.concatenate([qd[:, None]] + [z[:, None]] * (nq + 2), axis=1)
    return tuple(x.reshape(-1, nq) for x in (Q, QD, QR, QDD))


def _split(Y: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Y_p, Y_r) (n, nq, nb) from the regressor at :func:`_inputs` (n, nq + 3, nq, nb)."""
    Yp = Y[:, 0] - Y[:, 1]
    Y0 = Y[:, 2]
    C = Y[:, 3:] - Y0[:, None]            # [i] = C(q, qd) e_i's regressor (nq rows)
    Yc = np.einsum("nj,nijb->nib", np.atleast_2d(qd), C)
    return Yp, Y0 - Yc


def pieces(regressor: Regressor, q: np.ndarray, qd: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Y_p and Y_r (N, nq, nb) at the states (q, qd) (N, nq), from the base Slotine-Li
    regressor ``regressor(q, qd, qd_r, qdd_r)`` (see the module docstring)."""
    q, qd = np.atleast_2d(np.asarray(q, dtype=float)), np.atleast_2d(np.asarray(qd, dtype=float))
    n, nq = q.shape
    Y = np.asarray(regressor(*_inputs(q, qd)), dtype=float)
    return _split(Y.reshape(n, nq + 3, nq, -1), qd)


def start(c: Composite, pi_hat0: np.ndarray, Yp0: np.ndarray) -> State:
    """The state at t0: pi_hat0, P = c0 Gamma, F[Y_p] = Y_p(0) (so that the filtered
    derivative starts at 0), F[Y_r] = 0, F[u] = 0."""
    nq, nb = Yp0.shape
    return State(np.array(pi_hat0, dtype=float), np.diag(c.gain * np.asarray(
        c.adaptive.gamma, dtype=float)), np.array(Yp0, dtype=float), np.zeros((nq, nb)),
        np.zeros(nq))


def gain_ratio(c: Composite, P: np.ndarray) -> float:
    """rho(P) = max_b P_bb / gamma_b over the adapted parameters."""
    g = np.asarray(c.adaptive.gamma, dtype=float)
    live = g > 0
    return float(np.max(np.diagonal(P)[live] / g[live])) if live.any() else 0.0


def project(P: np.ndarray, pi: np.ndarray, lower: np.ndarray, upper: np.ndarray
            ) -> np.ndarray:
    """``pi`` brought into the box [lower, upper] in the metric of P^-1: the components
    outside are set on their faces and the others move by -P_FA P_AA^-1 (pi_A - face_A)
    (the least-squares estimate with those components fixed), repeated while that moves
    others out (an active set that only grows). A plain clamp would leave the
    least-squares memory P inconsistent with the estimate: with the plant's values on a
    face (a zero friction) it drives the estimates away (measured on TwoDofs.urdf)."""
    out = np.array(pi, dtype=float)
    active = np.zeros(out.shape, dtype=bool)
    for _ in range(out.size):
        new = ((out < lower) | (out > upper)) & ~active
        if not new.any():
            break
        active |= new
        face = np.clip(out, lower, upper)
        A, F = np.flatnonzero(active), np.flatnonzero(~active)
        PAA = P[np.ix_(A, A)]
        if F.size and np.all(np.isfinite(PAA)) and np.linalg.det(PAA) != 0:
            out[F] -= P[np.ix_(F, A)] @ np.linalg.solve(PAA, out[A] - face[A])
        out[A] = face[A]
    return np.clip(out, lower, upper)


def gain_matrix(a: Adaptive, M: np.ndarray) -> np.ndarray:
    """K_D(q) = D M(q) D (nq, nq), D = diag(sqrt(kd)), of the settings ``a`` at the
    description's M(q)."""
    d = np.sqrt(np.asarray(a.kd, dtype=float))
    return d[:, None] * np.asarray(M, dtype=float) * d[None, :]


def update(c: Composite, x: State, Yb: np.ndarray, Yp: np.ndarray, Yr: np.ndarray,
           s: np.ndarray, u: np.ndarray, T: float, M: np.ndarray) -> tuple[State, np.ndarray]:
    """One sampled update of period ``T`` (module docstring) from the regressors at the
    update's state: Yb at (q, qd, qd_r, qdd_r), Yp, Yr at (q, qd) (nq, nb), the sliding
    variable s, the applied effort u (nq,) and the description's M(q) (nq, nq) (K_D(q)
    = D M(q) D weighs the prediction error). Returns the next state and the prediction
    error e_p (nq,) before the update."""
    a = c.adaptive
    K = gain_matrix(a, M)
    f = T * c.filter
    Fr = x.Fr if x.Yr is None else x.Fr + f * (0.5 * (x.Yr + Yr) - x.Fr)
    W = c.filter * (Yp - x.Fp) + Fr
    ep = W @ x.pi_hat - x.Fu
    P = x.P
    if c.weight > 0:
        G = P @ W.T
        S = K / (c.weight * T) + W @ G
        P = P - G @ np.linalg.solve(S, G.T)
        P = 0.5 * (P + P.T)
    rate = -P @ (Yb.T @ s + c.weight * (W.T @ np.linalg.solve(K, ep)))
    leak, nominal = a.leak_terms()
    rate = rate - float(error_size(a.lam, s)) * leak * (x.pi_hat - nominal)
    pi_hat = project(P, x.pi_hat + T * rate, a.lower, a.upper)
    if c.forgetting > 0:
        P = P * (1.0 + T * c.forgetting * max(0.0, 1.0 - gain_ratio(c, P) / c.k0))
    return State(pi_hat, P, x.Fp + f * (Yp - x.Fp), Fr, x.Fu + f * (u - x.Fu), Yr), ep


def constants(c: Composite, T: float, started: bool) -> np.ndarray:
    """The constants ``c`` of ``NAME_composite_update`` (6,): lam_f, kappa, l0, k0, the
    period T and started (0 at the first update)."""
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"composite period T must be finite and > 0, got {T}")
    return np.array([c.filter, c.weight, c.forgetting, c.k0, T, 1.0 if started else 0.0])


def _reference_states(ref: Any, a: Adaptive, c: np.ndarray, q: np.ndarray, qd: np.ndarray,
                      q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray,
                      u: np.ndarray, pi_hat: np.ndarray, P: np.ndarray, Fp: np.ndarray,
                      Fr: np.ndarray, Fu: np.ndarray, Yr: np.ndarray
                      ) -> tuple[Composite, float, list[tuple[Any, ...]]]:
    """The settings, T and per state the arguments of :func:`update` (x, Yb, Yp, Yr,
    s, u, T, M) of :func:`reference_update` (and :func:`reference_bounds`)."""
    c = np.asarray(c, dtype=float)
    law_settings = Composite(a, float(c[0]), weight=float(c[1]), forgetting=float(c[2]),
                             bound=float(c[3]))
    T, started = float(c[4]), bool(c[5] != 0)
    q, qd, q_ref, qd_ref, qdd_ref, u, Fu = (np.atleast_2d(np.asarray(x, dtype=float))
                                            for x in (q, qd, q_ref, qd_ref, qdd_ref, u, Fu))
    s, qd_r, qdd_r = reference_motion(np.asarray(a.lam, dtype=float), q, qd, q_ref, qd_ref,
                                      qdd_ref)
    regressor = ref.base_regressor_sl
    Yb = np.asarray(regressor(q, qd, qd_r, qdd_r), dtype=float)
    Yp, Yr_now = pieces(regressor, q, qd)
    M = np.asarray(ref.mass_matrix(q), dtype=float)
    per_state = []
    for k in range(q.shape[0]):
        x = State(np.asarray(pi_hat[k], dtype=float), np.asarray(P[k], dtype=float),
                  np.asarray(Fp[k], dtype=float) if started else Yp[k],
                  np.asarray(Fr[k], dtype=float), Fu[k],
                  np.asarray(Yr[k], dtype=float) if started else None)
        per_state.append((x, Yb[k], Yp[k], Yr_now[k], s[k], u[k], T, M[k]))
    return law_settings, T, per_state


def reference_update(ref: Any, a: Adaptive, c: np.ndarray, q: np.ndarray, qd: np.ndarray,
                     q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray,
                     u: np.ndarray, pi_hat: np.ndarray, P: np.ndarray, Fp: np.ndarray,
                     Fr: np.ndarray, Fu: np.ndarray, Yr: np.ndarray
                     ) -> tuple[np.ndarray, ...]:
    """:func:`update` at N states on a reference model's own base Slotine-Li regressor
    ``ref.base_regressor_sl`` and mass matrix ``ref.mass_matrix``, with the arguments
    of ``NAME_composite_update`` (``c`` as :func:`constants`; the others (N, ...); not
    started: F[Y_p] = Y_p at the state, as :func:`start`):
    pi_hat, P, F[Y_p], F[Y_r], F[u], Y_r after the update and e_p, each (N, ...), for
    verify."""
    law_settings, _, per_state = _reference_states(ref, a, c, q, qd, q_ref, qd_ref, qdd_ref,
                                                   u, pi_hat, P, Fp, Fr, Fu, Yr)
    outs: list[list[np.ndarray]] = [[] for _ in range(7)]
    for args in per_state:
        nxt, ep = update(law_settings, *args)
        for o, v in zip(outs, (nxt.pi_hat, nxt.P, nxt.Fp, nxt.Fr, nxt.Fu, args[3], ep),
                        strict=True):
            o.append(v)
    return tuple(np.array(o) for o in outs)


def roundoff_bounds(c: Composite, x: State, Yb: np.ndarray, Yp: np.ndarray, Yr: np.ndarray,
                    s: np.ndarray, u: np.ndarray, T: float, M: np.ndarray,
                    pi_next: np.ndarray) -> tuple[float, float, float]:
    """First-order bounds, in units of the unit roundoff u, on the absolute error an
    implementation of :func:`update` in floating point makes at this state (its
    arguments; ``pi_next`` the exact update's estimates, whose faces give the
    projection's active set): (pi_hat, P, e_p), each an inf-norm. The sources:

    - P+ = P - G S^-1 G^T cancels (G S^-1 G^T <= P): its error is absolute, of P's
      size, (nb + cond(S)) u |P| (the sums of G and S, the solve with S);
    - the rate's r = Yb^T s + kappa W^T K_D^-1 e_p carries cond(K_D) u |r| (the solve
      with K_D); P+ r then has the error (nb + cond(S) + cond(K_D)) u T |P| |r|
      (|P| |r| componentwise), which P+ r itself does not shrink: r lies mostly along
      W^T, the directions the information step just took out of P+;
    - the box moves the free components by -P_FA P_AA^-1 (pi_A - face_A): the error
      of pi_A times 1 + |P_FA P_AA^-1| (inf-norm; P = P+, A the components on a face);
    - e_p = W pi_hat - F[u]: nb u (|W| |pi_hat| + |F[u]|).

    ``verify`` divides them by each output's scale (its error measure) for the
    tolerance of NAME_composite_update (docs/control.md, "Its verify row")."""
    a = c.adaptive
    K = gain_matrix(a, M)
    nb = x.P.shape[0]
    f = T * c.filter
    Fr = x.Fr if x.Yr is None else x.Fr + f * (0.5 * (x.Yr + Yr) - x.Fr)
    W = c.filter * (Yp - x.Fp) + Fr
    ep = W @ x.pi_hat - x.Fu
    P = x.P
    cond_k = float(np.linalg.cond(K))
    cond_s = 0.0
    if c.weight > 0:
        G = P @ W.T
        S = K / (c.weight * T) + W @ G
        cond_s = float(np.linalg.cond(S))
        P = P - G @ np.linalg.solve(S, G.T)
    r = Yb.T @ s + c.weight * (W.T @ np.linalg.solve(K, ep))
    lower, upper = np.asarray(a.lower, dtype=float), np.asarray(a.upper, dtype=float)
    on_face = (pi_next == lower) | (pi_next == upper)
    box = 1.0
    if on_face.any() and not on_face.all():
        A, F = np.flatnonzero(on_face), np.flatnonzero(~on_face)
        box += float(np.max(np.sum(np.abs(P[np.ix_(F, A)] @ np.linalg.inv(P[np.ix_(A, A)])),
                                   axis=1)))
    absP = np.abs(x.P)
    b_pi = (nb + cond_s + cond_k) * box * T * float(np.max(absP @ np.abs(r)))
    b_p = (nb + cond_s) * float(np.max(absP))
    b_e = nb * float(np.max(np.abs(W) @ np.abs(x.pi_hat) + np.abs(x.Fu)))
    return b_pi, b_p, b_e


def reference_bounds(ref: Any, a: Adaptive, c: np.ndarray, q: np.ndarray, qd: np.ndarray,
                     q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray,
                     u: np.ndarray, pi_hat: np.ndarray, P: np.ndarray, Fp: np.ndarray,
                     Fr: np.ndarray, Fu: np.ndarray, Yr: np.ndarray, pi_next: np.ndarray
                     ) -> np.ndarray:
    """:func:`roundoff_bounds` at the N states of :func:`reference_update` (its
    arguments, and its pi_hat output ``pi_next``): (N, 3), in units of u."""
    law_settings, _, per_state = _reference_states(ref, a, c, q, qd, q_ref, qd_ref, qdd_ref,
                                                   u, pi_hat, P, Fp, Fr, Fu, Yr)
    out = []
    for (x, Yb, Yp, Yr_now, s, u_k, T, M), pn in zip(per_state, pi_next, strict=True):
        out.append(roundoff_bounds(law_settings, x, Yb, Yp, Yr_now, s, u_k, T, M,
                                   np.asarray(pn, dtype=float)))
    return np.array(out)


@dataclass(frozen=True)
class Run:
    """A sampled run of the composite law: t, q, qd, u (n + 1, nq) per step; pi_hat
    (n + 1, nb) per step (at an update the value it starts from, after it the new one,
    as ``NAME_simulate_adaptive`` logs them); ``prediction`` (n + 1,) |e_p| / |F[u]|
    at the updates (NaN between, and where F[u] = 0); ``gain`` (n + 1,) rho(P); ``P``
    at the end."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    pi_hat: np.ndarray
    prediction: np.ndarray
    gain: np.ndarray
    P: np.ndarray


def simulate(c: Composite, regressor: Regressor,
             mass: Callable[[np.ndarray], np.ndarray],
             plant: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
             q0: np.ndarray, qd0: np.ndarray, pi_hat0: np.ndarray, q_ref: np.ndarray,
             qd_ref: np.ndarray, qdd_ref: np.ndarray, dt: float, control_every: int = 1,
             disturbance: np.ndarray | None = None,
             implicit: tuple[Callable[[np.ndarray], np.ndarray], np.ndarray] | None = None
             ) -> Run:
    """The composite law on ``plant(q, qd, u) -> qdd`` (one state, (nq,)), with the
    description's mass matrix ``mass(q) -> M`` (K_D(q) = D M(q) D), classic RK4
    at ``dt`` with u (and the disturbance) held between the control updates every
    ``control_every`` steps (the reference sampled at the update, as ``NAME_simulate``'s
    zero-order hold); the estimator's sampled update of period T = control_every dt.
    The reference arrays are (n + 1, nq). ``implicit`` = (the plant's mass matrix
    function, its viscous coefficients (nq,)): ``NAME_simulate``'s implicit step instead
    of RK4, (M + dt B)(qd+ - qd) = dt M a, q += dt qd+ (a plant with stiff damping, which
    the scenario's ``integrator: auto`` resolves to it)."""
    q_ref, qd_ref, qdd_ref = (np.asarray(x, dtype=float) for x in (q_ref, qd_ref, qdd_ref))
    n = q_ref.shape[0] - 1
    nq = q_ref.shape[1]
    every = max(1, int(control_every))
    T = every * dt
    a = c.adaptive
    lam = np.asarray(a.lam, dtype=float)
    x_q, x_v = np.array(q0, dtype=float), np.array(qd0, dtype=float)
    qs, qds, us = np.empty((n + 1, nq)), np.empty((n + 1, nq)), np.empty((n + 1, nq))
    nb = len(a.gamma)
    ph, pred, gain = np.empty((n + 1, nb)), np.full(n + 1, np.nan), np.empty(n + 1)
    state: State | None = None
    u = np.zeros(nq)
    for k in range(n + 1):
        qs[k], qds[k] = x_q, x_v
        if k % every == 0:
            s, qd_r, qdd_r = reference_motion(lam, x_q, x_v, q_ref[k], qd_ref[k], qdd_ref[k])
            Q, QD, QR, QDD = _inputs(x_q, x_v)
            Y = np.asarray(regressor(np.vstack([x_q[None], Q]), np.vstack([x_v[None], QD]),
                                     np.vstack([qd_r[None], QR]),
                                     np.vstack([qdd_r[None], QDD])), dtype=float)
            Yb = Y[0]
            Yp, Yr = _split(Y[1:].reshape(1, nq + 3, nq, nb), x_v)
            if state is None:
                state = start(c, pi_hat0, Yp[0])
            Mq = np.asarray(mass(x_q), dtype=float).reshape(nq, nq)
            u = Yb @ state.pi_hat - damping(a.kd, Mq, s)
            ph[k] = state.pi_hat
            state, ep = update(c, state, Yb, Yp[0], Yr[0], s, u, T, Mq)
            norm = float(np.linalg.norm(state.Fu))
            pred[k] = np.linalg.norm(ep) / norm if norm > 0 else np.nan
        else:
            assert state is not None
            ph[k] = state.pi_hat
        us[k] = u
        gain[k] = gain_ratio(c, state.P)
        if k == n:
            break
        ua = u + (disturbance[k] if disturbance is not None else 0.0)
        if implicit is not None:
            plant_mass, viscous = implicit
            acc = plant(x_q, x_v, ua)
            Mp = np.asarray(plant_mass(x_q), dtype=float).reshape(nq, nq)
            x_v = x_v + np.linalg.solve(Mp + dt * np.diag(viscous), dt * (Mp @ acc))
            x_q = x_q + dt * x_v
            continue
        try:
            k1v = plant(x_q, x_v, ua)
            k2v = plant(x_q + 0.5 * dt * x_v, x_v + 0.5 * dt * k1v, ua)
            v2 = x_v + 0.5 * dt * k1v
            k3v = plant(x_q + 0.5 * dt * v2, x_v + 0.5 * dt * k2v, ua)
            v3 = x_v + 0.5 * dt * k2v
            k4v = plant(x_q + dt * v3, x_v + dt * k3v, ua)
            v4 = x_v + dt * k3v
        except Exception as exc:  # the plant's kernel refuses a state gone wild
            raise FloatingPointError(f"the composite loop diverged at t = {k * dt:g} s "
                                     f"({exc})") from exc
        x_q = x_q + dt / 6 * (x_v + 2 * v2 + 2 * v3 + v4)
        x_v = x_v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if not (np.all(np.isfinite(x_q)) and np.all(np.isfinite(x_v))):
            raise FloatingPointError(f"the composite loop diverged at t = {k * dt:g} s")
    t = np.arange(n + 1) * dt
    assert state is not None
    return Run(t, qs, qds, us, ph, pred, gain, state.P)


__all__ = ["Composite", "Run", "State", "composite", "constants", "gain_matrix", "gain_ratio",
           "pieces", "project", "reference_bounds", "reference_update", "roundoff_bounds",
           "simulate", "start", "update"]
