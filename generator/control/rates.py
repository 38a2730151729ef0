"""Step sizes and rates: how stiff the joint damping is, which integrator the C loop
can use, and what the controller's own sampling period does to the note's loop.

Both analyses read M(q) over the joint range (sampled within the limits) and the
viscous coefficients b (the damping B = diag(b) of ``u_f = -B qd - ...``). Per joint
the inertia that matters is ``m = 1 / (M^-1)_ii``: the inertia felt at joint i while
the other joints move freely (at most M_ii, the inertia with them locked). The
smallest m over the samples is the worst case, so ``b / m`` [1/s] is the largest
rate at which the joint's damping alone would stop it.

Integrator (see docs/simulation.md): explicit RK4 applied to qd' = -(b/m) qd is stable
only for (b/m) dt < 2.785 (semi-implicit Euler: < 2); the damping modes are the
eigenvalues of M^-1 B, whose largest bounds every joint's b/m from above.

Control rate: a per-joint model of the sampled loop. Between samples the plant is
m e'' = u_k - b e' (gravity and Coriolis are compensated by the model, their change
over one period neglected) and the law holds u_k = m (-kp e_k - kv e'_k) + b e'_k
over the period T (zero-order hold). Discretised exactly, one period maps (e, e')
by a 2x2 matrix F; the loop is stable iff F's spectral radius is below 1, and the
settling time is measured on the exact response (inside each period too) from a
step, e(0) = 1, e'(0) = 0, against the requested t_s.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..core.codes import INTEGRATORS
from ..core.errors import CtcgenError
from ..description.robot import UNITS, RobotDescription
from ..model.parameters import sampling_box

#: Largest x = (b/m) dt for which the integrator is stable on qd' = -(b/m) qd
#: (RK4: the real stability interval, the root of 1 - x + x^2/2 - x^3/6 + x^4/24 = 1).
STABLE_X = {i.name: i.stable_x for i in INTEGRATORS}
#: "auto" keeps RK4 while the stiffest damping mode has (b/m) dt <= this everywhere
#: in the joint range (there RK4 is stable with margin and resolves the damping:
#: its factor per step matches exp(-x) within 2 %); above it, "implicit".
AUTO_RK4_MAX_X = 1.0
#: The control-rate report warns when a joint's settling time drifts more than this.
DRIFT_WARN = 0.05
#: Settling is looked for up to this many requested settling times.
SETTLE_HORIZON = 20.0
#: Random configurations sampled within the joint limits (plus zero, limits, middle).
SAMPLES = 64

MassMatrix = Callable[[np.ndarray], np.ndarray]  # (N, nq) -> (N, nq, nq)


@dataclass(frozen=True)
class JointSpec:
    """What the analyses need of a joint (from a description or a kernel's manifest)."""

    name: str
    type: str
    unit: str
    lower: float
    upper: float
    viscous: float


def joint_specs(model: RobotDescription | dict[str, Any]) -> tuple[JointSpec, ...]:
    """The actuated joints of a description, or of a kernel's manifest."""
    if isinstance(model, RobotDescription):
        return tuple(JointSpec(j.name, j.type, j.unit, j.lower, j.upper, j.viscous)
                     for j in model.actuated)
    return tuple(JointSpec(j["name"], j["type"], j["unit"],
                           -math.inf if j["lower"] is None else j["lower"],
                           math.inf if j["upper"] is None else j["upper"], j["viscous"])
                 for j in model["joints"])


def joint_samples(joints: Sequence[JointSpec], n: int = SAMPLES, seed: int = 0,
                  limits: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``n`` configurations uniform within the joint limits (+-pi rad or +-0.5 m where a
    joint has none; or the (lo, hi) box ``limits``), after zero (clipped into the
    limits), the lower limits, the upper limits and the middle: shape (n + 4, nq)."""
    lo, hi = sampling_box(joints) if limits is None else limits
    rng = np.random.default_rng(seed)
    zero = np.clip(np.zeros(len(joints)), lo, hi)
    return np.vstack([zero, lo, hi, (lo + hi) / 2, rng.uniform(lo, hi, (n, len(joints)))])


@dataclass(frozen=True)
class JointDamping:
    """One joint: viscous coefficient b and the smallest inertia m over the samples."""

    name: str
    unit: str  # of q: rad or m
    viscous: float  # b [N m s/rad or N s/m]
    inertia: float  # m = min over samples of 1 / (M^-1)_ii [kg m^2 or kg]

    @property
    def rate(self) -> float:
        """b / m [1/s]."""
        return self.viscous / self.inertia

    @property
    def inertia_unit(self) -> str:
        return UNITS[self.unit]["inertia"]

    @property
    def viscous_unit(self) -> str:
        return UNITS[self.unit]["viscous"]


@dataclass(frozen=True)
class Damping:
    """The damping of a model over its joint range."""

    joints: tuple[JointDamping, ...]
    stiffest: float  # max over samples of the largest eigenvalue of M^-1 B [1/s]

    @property
    def worst(self) -> JointDamping:
        """The joint with the largest b/m."""
        return max(self.joints, key=lambda j: j.rate)

    def largest_stable_step(self, integrator: str) -> float:
        """The largest dt [s] for which ``integrator`` is stable on the stiffest damping
        mode (inf for ``implicit``, or without damping)."""
        x = STABLE_X[integrator]
        return math.inf if math.isinf(x) or self.stiffest <= 0 else x / self.stiffest

    def choose_integrator(self, dt: float) -> str:
        """What ``integrator: auto`` (the default) runs at step ``dt``."""
        return "rk4" if self.stiffest * dt <= AUTO_RK4_MAX_X else "implicit"

    def reason(self, dt: float) -> str:
        """Why :meth:`choose_integrator` chose what it did, in one clause."""
        w = self.worst
        x = self.stiffest * dt
        what = self.choose_integrator(dt)
        return (f"integrator {what} (auto): the stiffest damping has b dt/m = {x:.3g} "
                f"{'<=' if what == 'rk4' else '>'} {AUTO_RK4_MAX_X:g} (joint {w.name}: "
                f"b/m = {w.rate:.3g} /s)")


def damping(model: RobotDescription | dict[str, Any] | Sequence[JointSpec],
            mass_matrix: MassMatrix, q: np.ndarray | None = None) -> Damping:
    """Per joint b and m over the joint range of ``model`` (a description, a kernel's
    manifest or joint specs); ``mass_matrix`` maps (N, nq) configurations to (N, nq, nq)
    matrices (a Kernel's ``mass_matrix``, or :func:`kernelset_mass_matrix`), evaluated
    at ``q`` (N, nq): by default :func:`joint_samples`, those the manifest's "sample"
    records (the build's plan's configurations: ``tune``, ``simulate`` and ``check`` of a
    build read the ones it wrote its report from), else the default draw."""
    joints = joint_specs(model) if isinstance(model, (RobotDescription, dict)) else model
    if q is None and isinstance(model, dict) and "sample" in model:
        s = model["sample"]
        q = joint_samples(joints, s["rates"]["configurations"] - 4, s["rates"]["seed"],
                          (np.array(s["lower"], dtype=float), np.array(s["upper"], dtype=float)))
    q = joint_samples(joints) if q is None else q
    nq = len(joints)
    M = np.asarray(mass_matrix(q), dtype=float).reshape(len(q), nq, nq)
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(M).all(axis=(1, 2))
        M = M[finite]
        M = M[np.linalg.eigvalsh(M)[:, 0] > 0] if len(M) else M
    if not len(M):
        raise CtcgenError("M(q) is not positive definite at any sampled configuration within "
                          "the joint limits: no step-size or control-rate analysis; check "
                          "the masses and inertias (every joint must move some inertia)")
    b = np.array([j.viscous for j in joints], dtype=float)
    Minv = np.linalg.inv(M)
    m = 1.0 / np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    sb = np.sqrt(b)
    # eigenvalues of M^-1 B = those of the symmetric B^1/2 M^-1 B^1/2
    S = sb[None, :, None] * Minv * sb[None, None, :]
    stiffest = float(np.max(np.linalg.eigvalsh(S))) if b.any() else 0.0
    return Damping(tuple(JointDamping(j.name, j.unit, float(bi), float(mi))
                         for j, bi, mi in zip(joints, b, m)), max(stiffest, 0.0))


class _Evaluates(Protocol):
    """What :func:`kernelset_mass_matrix` needs of a KernelSet."""

    def evaluate(self, name: str, *args: Any) -> Any: ...


def kernelset_mass_matrix(kernels: _Evaluates) -> MassMatrix:
    """A :data:`MassMatrix` from a KernelSet (no compiled build needed)."""
    def evaluate(q: np.ndarray) -> np.ndarray:
        return np.array([np.array(kernels.evaluate("mass_matrix", qi)) for qi in q])
    return evaluate


def description_damping(desc: RobotDescription,
                        mass_matrix: MassMatrix | None = None) -> Damping:
    """:func:`damping` of a description, with no build: ``mass_matrix`` (default
    :func:`ctcgen.model.recursive.numeric_mass_matrix`) maps (N, nq) to (N, nq, nq)."""
    from ..model.recursive import numeric_mass_matrix

    return damping(desc, mass_matrix or numeric_mass_matrix(desc))


# --------------------------------------------------------------------------- control rate


def _phi(beta: float, tau: float) -> float:
    """Integral over [0, tau] of exp(-beta s): the velocity response to a unit held input."""
    x = beta * tau
    return tau if x == 0 else (tau * (1.0 - x / 2 + x * x / 6) if x < 1e-4 else
                               -math.expm1(-x) / beta)


def _gam(beta: float, tau: float) -> float:
    """Integral of _phi: the position response to a unit held input."""
    x = beta * tau
    if x < 1e-3:
        return tau * tau * (0.5 - x / 6 + x * x / 24 - x ** 3 / 120)
    return (tau - _phi(beta, tau)) / beta


def period_map(beta: float, kp: float, kv: float, T: float) -> np.ndarray:
    """One period T of the sampled per-joint loop: (e, e')_k -> (e, e')_{k+1}.

    Plant e'' = -beta (e' - e'_k) - kp e_k - kv e'_k over the period (the held law,
    with its friction compensation beta e'_k), integrated exactly."""
    phi, gam, decay = _phi(beta, T), _gam(beta, T), math.exp(-beta * T)
    return np.array([[1.0 - kp * gam, phi + gam * (beta - kv)],
                     [-kp * phi, decay + phi * (beta - kv)]])


def sampled_settling_time(beta: float, kp: float, kv: float, T: float, threshold: float,
                          t_s: float) -> tuple[float, float | None]:
    """(spectral radius of :func:`period_map`, settling time of the sampled loop [s])
    from e = 1, e' = 0; the time is None when unstable or not settled within
    ``SETTLE_HORIZON * t_s``. The last crossing of the band is located exactly
    inside its period (the response between samples is known in closed form)."""
    F = period_map(beta, kp, kv, T)
    rho = float(np.max(np.abs(np.linalg.eigvals(F))))
    if not rho < 1.0:
        return rho, None
    n_max = math.ceil(SETTLE_HORIZON * t_s / T)
    f00, f01, f10, f11 = F[0, 0], F[0, 1], F[1, 0], F[1, 1]
    e, v = 1.0, 0.0
    last_out = -1  # the last period whose start lies outside the band
    quiet = 0.01 * threshold
    scale = t_s  # e' times this is comparable to e
    e_out = v_out = 0.0
    for k in range(n_max + 1):
        if abs(e) > threshold:
            last_out = k
            e_out, v_out = e, v
        elif abs(e) < quiet and abs(v) * scale < quiet and k * T > t_s:
            break  # decayed far inside the band; it cannot leave it again
        e, v = f00 * e + f01 * v, f10 * e + f11 * v
    if last_out == n_max:
        return rho, None  # still outside the band at the horizon
    if last_out < 0:
        return rho, 0.0
    # inside period last_out: e(tau) = e_k + phi(tau) v_k + gam(tau) w_k
    w = beta * v_out - kp * e_out - kv * v_out
    taus = np.linspace(0.0, T, 257)
    vals = np.array([abs(e_out + _phi(beta, s) * v_out + _gam(beta, s) * w) for s in taus])
    outside = np.nonzero(vals > threshold)[0]
    j = int(outside[-1])
    if j + 1 < len(taus):
        frac = (vals[j] - threshold) / (vals[j] - vals[j + 1]) if vals[j] != vals[j + 1] else 0.0
        return rho, float(last_out * T + taus[j] + frac * (taus[j + 1] - taus[j]))
    return rho, float((last_out + 1) * T)


@dataclass(frozen=True)
class JointRate:
    """The sampled loop of one joint at one control rate."""

    name: str
    rate: float  # b/m [1/s]
    bT_m: float  # b T / m
    w0T: float  # w0 T
    spectral_radius: float
    t_s: float  # requested [s]
    t_s_sampled: float | None  # predicted for the sampled loop [s]; None: unstable/unsettled

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def drift(self) -> float | None:
        """t_s_sampled / t_s - 1."""
        return None if self.t_s_sampled is None else self.t_s_sampled / self.t_s - 1.0

    @property
    def ok(self) -> bool:
        return self.drift is not None and abs(self.drift) <= DRIFT_WARN


@dataclass(frozen=True)
class RateReport:
    """Per joint: is the control rate stable, and how far does T_s drift."""

    rate_hz: float
    threshold: float
    joints: tuple[JointRate, ...]

    @property
    def ok(self) -> bool:
        return all(j.ok for j in self.joints)

    def lines(self) -> list[str]:
        """A table, one joint a line."""
        width = max([5] + [len(j.name) for j in self.joints])
        out = [f"control at {self.rate_hz:g} Hz (zero-order hold), per joint over the joint "
               f"range (worst case):",
               f"  {'joint':<{width}}  {'b/m [1/s]':>10}  {'b T/m':>8}  {'w0 T':>7}  "
               f"{'stable':>6}  {'T_s [s]':>8}  {'sampled':>9}  drift"]
        for j in self.joints:
            sampled = f"{j.t_s_sampled:.4g}" if j.t_s_sampled is not None else "-"
            drift = (f"{100 * j.drift:+.1f} %" if j.drift is not None else
                     ("unstable" if not j.stable else
                      f"not settled in {SETTLE_HORIZON:g} T_s"))
            out.append(f"  {j.name:<{width}}  {j.rate:>10.3g}  {j.bT_m:>8.3g}  {j.w0T:>7.3g}  "
                       f"{'yes' if j.stable else 'NO':>6}  {j.t_s:>8.4g}  {sampled:>9}  {drift}")
        return out

    def warnings(self) -> list[str]:
        """One line per joint whose rate is unstable or whose settling time drifts > 5 %."""
        out = []
        for j in self.joints:
            if j.ok:
                continue
            if not j.stable:
                what = (f"is unstable at {self.rate_hz:g} Hz (spectral radius "
                        f"{j.spectral_radius:.3g}, w0 T = {j.w0T:.3g})")
            elif j.drift is None:
                what = (f"does not settle within {SETTLE_HORIZON:g} T_s at {self.rate_hz:g} Hz "
                        f"(b T/m = {j.bT_m:.3g}, w0 T = {j.w0T:.3g})")
            else:
                what = (f"settles in {j.t_s_sampled:.4g} s instead of {j.t_s:g} s at "
                        f"{self.rate_hz:g} Hz ({100 * j.drift:+.1f} %; b T/m = {j.bT_m:.3g}, "
                        f"w0 T = {j.w0T:.3g})")
            if j.bT_m >= j.w0T:  # the damping, not the gains, is fast against the period
                fix = ("raise the control rate (the drift shrinks with b T/m), or check the "
                       "joint's damping (a URDF's <dynamics damping>)")
            else:
                fix = "raise the control rate, or lengthen its settling time"
            out.append(f"joint {j.name} {what}: {fix}")
        return out


def rate_report(damping_: Damping, settling_time: tuple[float, ...] | list[float],
                threshold: float, rate_hz: float) -> RateReport:
    """The per-joint sampled-loop report at ``rate_hz`` for gains from ``settling_time``."""
    from ..core.settling import settling_constant
    from .gains import gains

    T = 1.0 / rate_hz
    g = gains(np.asarray(settling_time, dtype=float), threshold)
    w0 = settling_constant(threshold) / np.asarray(settling_time, dtype=float)
    joints = []
    for i, j in enumerate(damping_.joints):
        rho, t_sampled = sampled_settling_time(j.rate, float(g.kp[i]), float(g.kv[i]), T,
                                               threshold, float(settling_time[i]))
        joints.append(JointRate(j.name, j.rate, j.rate * T, float(w0[i] * T), rho,
                                float(settling_time[i]), t_sampled))
    return RateReport(rate_hz, threshold, tuple(joints))


__all__ = [
    "AUTO_RK4_MAX_X",
    "DRIFT_WARN",
    "STABLE_X",
    "Damping",
    "JointDamping",
    "JointRate",
    "JointSpec",
    "RateReport",
    "damping",
    "description_damping",
    "joint_samples",
    "joint_specs",
    "period_map",
    "rate_report",
    "sampled_settling_time",
]
