"""Computed-torque law and gains from a settling time (the note, eq. 2.10 and App. A).

Each joint's error e = q - q_ref obeys e'' + kv e' + kp e = 0 with kp = w0^2,
kv = 2 w0 (critical damping). From rest, e(t) = e0 (1 + w0 t) exp(-w0 t), which
falls to ``threshold`` * e0 at t_s when w0 = P / t_s and (1 + P) = threshold e^P.
"""
from __future__ import annotations

import decimal
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from ..core.settling import settling_constant

if TYPE_CHECKING:  # casadi is imported by the stages that build SX graphs, not here
    import casadi as ca

#: An array of the control law: NumPy for the numeric loops, CasADi SX for the kernels.
Vector = TypeVar("Vector", np.ndarray, "ca.SX")


@dataclass(frozen=True)
class Gains:
    """Per-joint gains: kp [1/s^2] and kv [1/s], each of shape (nq,); the Python side of
    ``NAME_gains_t``.

    Gains made by a kernel are read-only and carry their C struct (``struct``), so
    passing them to ``computed_torque`` costs no conversion.
    """

    kp: np.ndarray
    kv: np.ndarray
    struct: Any = field(default=None, compare=False, repr=False)

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as kp and kv (the C struct belongs to one process; a kernel makes a
        new one from them when it needs it)."""
        return (Gains, (np.array(self.kp), np.array(self.kv)))


def gains(t_s: float | np.ndarray, threshold: float = 0.02) -> Gains:
    """Gains that settle each joint's error to ``threshold`` by ``t_s`` [s], no overshoot."""
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    if np.any(~np.isfinite(t)) or np.any(t <= 0):
        raise ValueError(f"settling times must be finite and > 0, got {t}")
    w0 = settling_constant(threshold) / t
    with np.errstate(over="ignore"):
        kp, kv = w0 * w0, 2.0 * w0
    if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kv))):
        raise ValueError(f"settling times {t} are so small that the gains overflow")
    return Gains(kp=kp, kv=kv)


def auxiliary_input(kp: Vector, kv: Vector, q: Vector, qd: Vector, q_ref: Vector,
                    qd_ref: Vector, qdd_ref: Vector) -> Vector:
    """v = qdd_ref - Kp (q - q_ref) - Kv (qd - qd_ref), elementwise (eq. 2.9).

    Works on NumPy arrays and CasADi column vectors alike.
    """
    return qdd_ref - kp * (q - q_ref) - kv * (qd - qd_ref)


# --------------------------------------------------------------------------- the robust law


#: The significant digits of a sampled bound that a build writes (:func:`round_up`).
BOUND_DIGITS = 6


def round_up(x: float, digits: int = BOUND_DIGITS) -> float:
    """``x`` >= 0 rounded up to ``digits`` significant digits after a widening by 1e-9
    of itself: the canonical value of a sampled bound that a build writes (the robust
    law's alpha and phi, :func:`ctcgen.codegen.plan.robust_plan`), the same bits on every
    host. Unrounded they are not: they are maxima of LAPACK inverses and norms (numpy's
    OpenBLAS picks its kernels by CPU at run time) and of numpy's cos and sin (SIMD code
    chosen by CPU), which differ in the last digits. Rounded, two hosts agree unless
    their values straddle a rounding point, which a relative difference of 1e-15 does
    with a chance of about 1e-9; the widening moves round values such as 0.25 (which two
    hosts would put on both sides of the point) away from it. Rounding up keeps a bound
    a bound."""
    if not (np.isfinite(x) and x > 0):
        return float(x)
    widened = decimal.Decimal(float(x)) * (1 + decimal.Decimal("1e-9"))
    return float(decimal.Context(prec=digits, rounding=decimal.ROUND_CEILING).plus(widened))


@dataclass(frozen=True)
class Robust:
    """The constants of the robust computed-torque law; the Python side of
    ``NAME_robust_t`` (see :func:`robust_auxiliary` and docs/control.md).

    rho = (alpha |a| + phi0 + phi1 |qd| + phi2 |qd|^2) / (1 - alpha) bounds the
    uncertainty's acceleration |eta| (norms weighted by the model's mass matrix,
    |x| = |x|_M = sqrt(x^T M(q) x), so that the constants do not depend on the joints'
    units or scales: docs/control.md); ``epsilon`` > 0 is the width of the boundary layer
    in |w|_M^-1 = sqrt(w^T M(q)^-1 w). All zero but
    epsilon: rho = 0, the plain computed-torque law. A kernel's Robust carries its C
    struct (``struct``), as Gains do.
    """

    alpha: float
    phi0: float
    phi1: float
    phi2: float
    epsilon: float
    struct: Any = field(default=None, compare=False, repr=False)

    FIELDS: ClassVar[tuple[str, ...]] = ("alpha", "phi0", "phi1", "phi2", "epsilon")

    def __post_init__(self) -> None:
        values = [getattr(self, f) for f in self.FIELDS]
        if not all(np.isfinite(values)) or not 0.0 <= self.alpha < 1.0 or \
                min(self.phi0, self.phi1, self.phi2) < 0.0 or not self.epsilon > 0.0:
            raise ValueError(f"robust constants need 0 <= alpha < 1, phi0, phi1, phi2 >= 0 and "
                             f"epsilon > 0, all finite; got {self}")

    def rho(self, a_norm: Any, qd_norm: Any) -> Any:
        """rho at |a| = ``a_norm`` and |qd| = ``qd_norm`` (scalars or arrays)."""
        return (self.alpha * a_norm + self.phi0 + self.phi1 * qd_norm
                + self.phi2 * qd_norm * qd_norm) / (1.0 - self.alpha)

    def replace(self, **changes: float) -> Robust:
        """A copy with some constants changed (e.g. ``epsilon``), without the C struct."""
        values = {f: float(getattr(self, f)) for f in self.FIELDS}
        values.update({k: float(v) for k, v in changes.items()})
        return Robust(**values)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Robust, tuple(float(getattr(self, f)) for f in self.FIELDS))


def lyapunov_blocks(kp: np.ndarray, kv: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per joint, the entries (P11, P12, P22) of the 2x2 block of P in V = x^T P x,
    x = [e; e'], that solves A^T P + P A = -Q for the joint's error dynamics
    A = [[0, 1], [-kp, -kv]] with Q = w0 diag(w0^2, 1), w0 = sqrt(kp), zeta = kv / (2 w0):

        P11 = kp (w0 / kv + kv / (2 w0)),  P12 = w0 / 2,  P22 = w0 / kv

    (in the scaled error z = [w0 e; e'] this is P0 = [[1/(2 zeta) + zeta, 1/2],
    [1/2, 1/(2 zeta)]] with Q0 = w0 I, the same for every settling time). Each of shape
    (nq,); kp, kv > 0."""
    kp, kv = np.asarray(kp, dtype=float), np.asarray(kv, dtype=float)
    w0 = np.sqrt(kp)
    return kp * (w0 / kv + kv / (2.0 * w0)), w0 / 2.0, w0 / kv


def weighted_norm(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """|x|_M = sqrt(x^T M x) for M (nq, nq) or (N, nq, nq) and x (nq,) or (N, nq): the
    norm of the robust law (docs/control.md), of shape x's without its last axis. A
    rounding error that would make x^T M x negative gives 0."""
    quad = np.einsum("...i,...ij,...j->...", x, M, x)
    result: np.ndarray = np.sqrt(np.maximum(quad, 0.0))
    return result


def robust_auxiliary(kp: np.ndarray, kv: np.ndarray, robust: Robust, M: np.ndarray,
                     q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
                     qdd_ref: np.ndarray) -> np.ndarray:
    """v = a + dv of the robust law, a = qdd_ref - Kp e - Kv e' (:func:`auxiliary_input`),
    M = M(q) the model's mass matrix:

        w = B^T P x = P12 e + P22 e'   (per joint, :func:`lyapunov_blocks`)
        dv = -rho M^-1 w / max(|w|_M^-1, epsilon),  rho = robust.rho(|a|_M, |qd|_M)

    with |x|_M = sqrt(x^T M x) (:func:`weighted_norm`) and |w|_M^-1 = sqrt(w^T M^-1 w):
    -rho M^-1 w / |w|_M^-1 outside the boundary layer |w|_M^-1 > epsilon and the linear
    -rho M^-1 w / epsilon inside it (Spong's Lyapunov redesign with a boundary layer, in
    the metric of M; the effort M v then holds -rho w / max(|w|_M^-1, epsilon)). Arrays
    (nq,) or (N, nq), M (nq, nq) or (N, nq, nq)."""
    _, p12, p22 = lyapunov_blocks(kp, kv)
    e, ed = q - q_ref, qd - qd_ref
    a = auxiliary_input(kp, kv, q, qd, q_ref, qd_ref, qdd_ref)
    w = p12 * e + p22 * ed
    y = np.linalg.solve(M, w[..., None])[..., 0]  # M^-1 w
    norm = np.sqrt(np.maximum(np.sum(w * y, axis=-1, keepdims=True), 0.0))
    rho = robust.rho(weighted_norm(M, a)[..., None], weighted_norm(M, qd)[..., None])
    result: np.ndarray = a - rho * y / np.maximum(norm, robust.epsilon)
    return result


@dataclass(frozen=True)
class UltimateBound:
    """The robust law's predicted ultimate bound (continuous control): once inside,
    |z| <= ``z`` for ever, z = (w0_i e_i, e'_i) per joint, so |e_i| <= z / w0_i and
    |e'_i| <= z. ``rho`` is the largest rho on that set, ``radius`` the ball outside
    which V decreases, ``ratio`` sqrt(lambda_max / lambda_min) of P0."""

    z: float
    rho: float
    radius: float
    ratio: float
    w0: tuple[float, ...]

    def error(self) -> np.ndarray:
        """The bound on each joint's |e| [rad or m]: z / w0_i."""
        return self.z / np.asarray(self.w0)


def ultimate_bound(kp: np.ndarray, kv: np.ndarray, robust: Robust, qdd_ref_max: float,
                   qd_ref_max: float, mass_max: float,
                   iterations: int = 200) -> UltimateBound | None:
    """The ultimate bound of the tracking error under the robust law, from the Lyapunov
    function V = sum_i z_i^T P0_i z_i (:func:`lyapunov_blocks`), for a reference with
    |qdd_ref| <= ``qdd_ref_max`` and |qd_ref| <= ``qd_ref_max`` (Euclidean norms over the
    joints, their largest over the run) and a model whose mass matrix has eigenvalues
    <= ``mass_max`` [kg m^2 or kg], assuming |eta|_M <= rho (what the sampled bound says)
    and continuous control. None when there is no finite fixed point.

    dV/dt = -x^T Q x + 2 w^T (dv + eta) <= -w0_min |z|^2 + rho epsilon / 2 (the worst
    case of the layer, |w|_M^-1 = epsilon / 2; outside it the w-term is <= 0), so V
    decreases outside |z| = r = sqrt(rho epsilon / (2 w0_min)) and the level set of V
    holding that ball, |z| <= sqrt(lambda_max / lambda_min) r = b, is invariant and
    attracts. On it |a| <= qdd_ref_max + k b (kp e + kv e' = (kp / w0)(w0 e) + kv e', so
    k = max_i sqrt(kp_i + kv_i^2)) and |qd| <= qd_ref_max + b, and |x|_M <=
    sqrt(mass_max) |x|, which bound rho: b is the smallest fixed point of
    b = ratio sqrt(rho(b) epsilon / (2 w0_min)), found by iterating from b = 0 (the
    sequence increases to it)."""
    kp, kv = np.asarray(kp, dtype=float), np.asarray(kv, dtype=float)
    w0 = np.sqrt(kp)
    zeta = kv / (2.0 * w0)
    eig: list[float] = []
    for z in zeta:  # P0 of each joint
        P0 = np.array([[1.0 / (2 * z) + z, 0.5], [0.5, 1.0 / (2 * z)]])
        eig.extend(np.linalg.eigvalsh(P0))
    ratio = float(np.sqrt(max(eig) / min(eig)))
    k = float(np.max(np.sqrt(kp + kv ** 2)))
    w_min = float(np.min(w0))
    m = float(np.sqrt(mass_max))
    b = 0.0
    for _ in range(iterations):
        rho = float(robust.rho(m * (qdd_ref_max + k * b), m * (qd_ref_max + b)))
        r = float(np.sqrt(rho * robust.epsilon / (2.0 * w_min)))
        new = ratio * r
        if not np.isfinite(new) or new > 1e9:
            return None
        if abs(new - b) <= 1e-12 * max(new, 1e-300):
            b = new
            break
        b = new
    else:
        return None
    return UltimateBound(b, rho, r, ratio, tuple(float(x) for x in w0))
