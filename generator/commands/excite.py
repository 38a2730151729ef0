"""Excitation trajectories for identification (``ctcgen excite``).

One finite Fourier series per joint (Swevers et al., 1997), the ``fourier`` reference of
:mod:`ctcgen.commands.scenario`, with period T = duration / periods and w_f = 2 pi / T::

    q_j(t) = offset_j + sum_l a_jl / (w_f l) sin(w_f l t) - b_jl / (w_f l) cos(w_f l t)

Its coefficients x = (offset_j, a_jl, b_jl) are chosen to minimise log cond(W D^-1), W
the base regressor Y_b(q, qd, qdd) of the description stacked over ``samples`` instants
of one period (the trajectory is periodic, so more periods repeat the same rows) and D
fixed: the norms of Y_b's columns over random states within the limits
(:meth:`_Problem.reference_scale`), a choice of the parameters' units that makes the
number independent of SI's. (Unit-norm columns of W itself, the other usual choice,
ignore how large a column is: a joint whose columns are its own may then barely move,
as arm3's yaw does. ``criterion="unscaled"`` minimises cond(W) in SI units.) Subject
to, at the same instants:

- positions within the limits less POSITION_MARGIN of the range at each end;
- |qd| <= VELOCITY_SHARE of the velocity limit;
- |u| <= EFFORT_SHARE of the effort limit, u = the description's inverse dynamics
  along the trajectory (friction and armature included), where a joint has one.

A joint without position limits gets +-pi rad (+-0.5 m), without a velocity limit 2
rad/s (0.5 m/s): :data:`DEFAULT_RANGE`, :data:`DEFAULT_VELOCITY`; a joint without an
effort limit has no effort constraint. Solved by SciPy's SLSQP from ``restarts``
random feasible starts (seeded: the same file every run on one machine); the
position and velocity constraints are linear in x, with their exact Jacobians. The
result is then checked on a grid of DENSE x ``samples`` instants per period and its
amplitudes shrunk, if need be, until every constraint holds there too.

The gradients are analytic (:meth:`_Problem.gradient`): d log cond = d log s_max -
d log s_min with d s = u^T dW v, and dW/dx by the chain rule through the Fourier basis
and the derivatives of Y_b with respect to each instant's q, qd, qdd, which one batched
call of the compiled regressor at samples (5 nq + 1) states gives (central differences
in q; exact ones in qd and qdd, in which Y_b is a quadratic and linear, its Coulomb
columns constant off qd = 0). The effort constraints' Jacobian is the same derivatives
times pi_b (u = Y_b pi_b). The singular values come from the nb x nb factor R of W,
and the whole optimisation runs on one BLAS thread (:mod:`ctcgen.core.blas`): on a
loaded machine, OpenBLAS's threads waiting on each other took most of the time
(bench/excite_speed.py).

The compiled kernel evaluates Y_b and u (one batched call per evaluation): this is
in the commands' layer, above the pipeline that builds it.
"""
from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.blas import single_threaded_blas
from ..core.errors import CtcgenError, UsageError
from ..core.files import atomic_write
from ..core.progress import Progress
from ..description.robot import RobotDescription
from .scenario import fourier_series

#: Where a joint has no limits: position +-DEFAULT_RANGE, velocity DEFAULT_VELOCITY (per
#: unit of q: rad or m).
DEFAULT_RANGE = {"rad": math.pi, "m": 0.5}
DEFAULT_VELOCITY = {"rad": 2.0, "m": 0.5}
#: The trajectory keeps this fraction of each joint's range free at each end, and uses
#: at most these shares of its velocity and effort limits.
POSITION_MARGIN = 0.05
VELOCITY_SHARE = 0.9
EFFORT_SHARE = 0.9
#: Defaults of ``ctcgen excite``.
PERIODS, HARMONICS, DURATION, RESTARTS = 5, 5, 20.0, 4
#: Instants per period at which W and the constraints are evaluated: SAMPLES_PER_HARMONIC
#: per harmonic (at least MIN_SAMPLES); the final check uses DENSE times as many.
SAMPLES_PER_HARMONIC, MIN_SAMPLES, DENSE = 20, 64, 16
#: SLSQP's iteration limit and tolerance (on log cond) per start.
MAX_ITERATIONS, TOLERANCE = 200, 1e-7
#: The first line of the scenario ``ctcgen excite`` writes (it overwrites only such files).
MARKER = "Excitation trajectory written by ctcgen"


@dataclass(frozen=True)
class JointLimits:
    """The limits a joint's excitation keeps within (before the margins), and which of
    them are defaults (``defaults``: "position", "velocity")."""

    name: str
    unit: str
    lower: float
    upper: float
    velocity: float
    effort: float | None  # None: no effort limit, no constraint
    defaults: tuple[str, ...]

    @property
    def bounds(self) -> tuple[float, float]:
        """The positions the trajectory keeps within: the range less the margins."""
        margin = POSITION_MARGIN * (self.upper - self.lower)
        return self.lower + margin, self.upper - margin


def joint_limits(desc: RobotDescription) -> tuple[JointLimits, ...]:
    """Each actuated joint's limits, with the defaults where it has none."""
    out = []
    for j in desc.actuated:
        defaults = []
        lower, upper = j.lower, j.upper
        if not (math.isfinite(lower) and math.isfinite(upper)):
            r = DEFAULT_RANGE[j.unit]
            lower = lower if math.isfinite(lower) else min(-r, upper - 2 * r)
            upper = upper if math.isfinite(upper) else max(r, lower + 2 * r)
            defaults.append("position")
        velocity = j.velocity
        if not (math.isfinite(velocity) and velocity > 0):
            velocity = DEFAULT_VELOCITY[j.unit]
            defaults.append("velocity")
        effort = j.effort if math.isfinite(j.effort) and j.effort > 0 else None
        out.append(JointLimits(j.name, j.unit, lower, upper, velocity, effort, tuple(defaults)))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Excitation:
    """An optimised excitation trajectory: per joint ``offset`` (nq,), ``a``, ``b``
    (nq, harmonics) of the Fourier series of :func:`ctcgen.commands.scenario.fourier_series`.

    ``cond``: what was minimised (``criterion``), cond of the stacked base regressor
    at the ``samples`` instants of one period, scaled (W D^-1) or not; ``cond_start``:
    the same at the random start it was optimised from; ``starts``: (cond at the start,
    cond optimised) of every start, ``iterations``: SLSQP's of each; ``cond_unit_norm``
    and ``cond_unscaled``: cond of
    the optimised W with unit-norm columns and as it is.
    ``peak_q`` (nq, 2): min and max of q, ``peak_qd``, ``peak_u`` (nq,): max |qd|, |u|
    over a period on the dense grid.
    """

    robot: str
    source: str
    joint_names: tuple[str, ...]
    units: tuple[str, ...]
    period: float
    periods: int
    offset: np.ndarray
    a: np.ndarray
    b: np.ndarray
    criterion: str
    cond: float
    cond_start: float
    starts: tuple[tuple[float, float], ...]
    iterations: tuple[int, ...]
    cond_unit_norm: float
    cond_unscaled: float
    nb: int
    samples: int
    seed: int
    dt: float
    control_rate: float
    settling_time: tuple[float, ...]
    limits: tuple[JointLimits, ...]
    peak_q: np.ndarray
    peak_qd: np.ndarray
    peak_u: np.ndarray
    wall_time: float

    @property
    def harmonics(self) -> int:
        return int(self.a.shape[1])

    @property
    def duration(self) -> float:
        return self.period * self.periods

    @property
    def _which(self) -> str:
        return "scaled (W D^-1)" if self.criterion == "scaled" else "unscaled"

    def sample(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd at times ``t`` (N,): each (N, nq)."""
        t = np.asarray(t, dtype=float)
        cols = [fourier_series(t, self.period, float(self.offset[j]), self.a[j], self.b[j])
                for j in range(len(self.joint_names))]
        return tuple(np.stack([c[k] for c in cols], axis=-1) for k in range(3))  # type: ignore[return-value]

    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        """q0 = q_ref(0), qd0 = qd_ref(0): the loop starts on the trajectory."""
        q, qd, _ = self.sample(np.zeros(1))
        return q[0], qd[0]

    def summary_lines(self) -> list[str]:
        """What ``ctcgen excite`` prints: the optimisation and each joint against its
        limits."""
        lines = [f"excite {self.robot}: {self.harmonics} harmonics, period {self.period:g} s "
                 f"x {self.periods} = {self.duration:g} s, {self.samples} samples per period, "
                 f"{len(self.starts)} start(s) from seed {self.seed}; {self.wall_time:.1f} s",
                 f"cond of the {self._which} base regressor ({self.nb} base parameters): "
                 f"{self.cond_start:.4g} at the random start -> {self.cond:.4g} optimised "
                 f"in {sum(self.iterations)} SLSQP iterations "
                 f"(unit-norm columns: {self.cond_unit_norm:.4g}, unscaled: "
                 f"{self.cond_unscaled:.4g})"]
        for lim, (lo_q, hi_q), qd, u in zip(self.limits, self.peak_q, self.peak_qd,
                                            self.peak_u):
            lo, hi = lim.lower, lim.upper
            effort = "no effort limit" if lim.effort is None else \
                f"|u| {u:.4g} of {lim.effort:g} ({100 * u / lim.effort:.0f} %)"
            note = f" (default {', '.join(lim.defaults)} limits)" if lim.defaults else ""
            lines.append(f"  {lim.name} [{lim.unit}]: q in [{lo_q:.4g}, {hi_q:.4g}] of "
                         f"[{lo:.4g}, {hi:.4g}], |qd| {qd:.4g} of {lim.velocity:g} "
                         f"({100 * qd / lim.velocity:.0f} %), {effort}{note}")
        return lines

    def scenario_text(self, path: str | os.PathLike[str], command: str = "") -> str:
        """The scenario file for ``path`` (its ``robot:`` relative to that file's folder):
        a header comment, then horizon, dt, control_rate, controller, initial and one
        ``fourier`` reference per joint, every number as Python's repr (read back, the
        same double)."""
        from .. import __version__

        robot = Path(os.path.relpath(os.path.abspath(self.source),
                                     os.path.abspath(Path(path).parent))).as_posix()
        q0, qd0 = self.initial()
        head = [f"{MARKER} {__version__} for robot {self.robot}"
                + (f": {command}" if command else ""),
                f"Finite Fourier series (Swevers et al.): {self.harmonics} harmonics, period "
                f"{self.period!r} s, {self.periods} periods.",
                f"cond of the {self._which} base regressor ({self.nb} base parameters, "
                f"{self.samples} samples per period): {self.cond_start:.6g} at the random "
                f"start, {self.cond:.6g} optimised ({len(self.starts)} starts, seed "
                f"{self.seed}); with unit-norm columns {self.cond_unit_norm:.6g}, unscaled "
                f"{self.cond_unscaled:.6g}.",
                f"Limits (kept: position {100 * POSITION_MARGIN:g} % of the range inside "
                f"each end, velocity {100 * VELOCITY_SHARE:g} %, effort "
                f"{100 * EFFORT_SHARE:g} % of the model's inverse dynamics):"]
        for lim in self.limits:
            effort = "none" if lim.effort is None else f"{lim.effort:g}"
            note = f" ({' and '.join(lim.defaults)}: default)" if lim.defaults else ""
            head.append(f"  {lim.name} [{lim.unit}]: position [{lim.lower:.6g}, "
                        f"{lim.upper:.6g}], velocity {lim.velocity:g}, effort {effort}{note}")
        out = [f"# {line}".rstrip() for line in head]
        out += [f"robot: {_quoted(robot)}", f"horizon: {self.duration!r}", f"dt: {self.dt!r}",
                f"control_rate: {self.control_rate!r}",
                f"controller: {{settling_time: {_list(self.settling_time)}}}",
                f"initial: {{q: {_list(q0)}, qd: {_list(qd0)}}}", "reference:"]
        for j, name in enumerate(self.joint_names):
            out += [f"  - joint: {_quoted(name)}",
                    f"    fourier: {{period: {self.period!r}, offset: {float(self.offset[j])!r},",
                    f"              a: {_list(self.a[j])},",
                    f"              b: {_list(self.b[j])}}}"]
        return "\n".join(out) + "\n"

    def write(self, path: str | os.PathLike[str], command: str = "") -> None:
        """Write :meth:`scenario_text` to ``path``, atomically."""
        text = self.scenario_text(path, command)
        atomic_write(path, lambda fh: fh.write(text))


def _list(values: Any) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def _quoted(text: str) -> str:
    import json

    return json.dumps(text)  # a JSON string is a YAML flow scalar


# --------------------------------------------------------------------------- optimisation


class _Problem:
    """The optimisation over x = per joint (offset, a_1..a_L, b_1..b_L), at fixed times."""

    def __init__(self, kernel: Any, limits: Sequence[JointLimits], period: float,
                 harmonics: int, samples: int, criterion: str = "scaled"):
        self.kernel, self.limits, self.criterion = kernel, tuple(limits), criterion
        self.nq, self.h = len(limits), harmonics
        self.period = period
        self.width = 2 * harmonics + 1
        self.grid = self._basis(samples)
        self.dense = self._basis(samples * DENSE)
        self.lo = np.array([lim.bounds[0] for lim in limits])
        self.hi = np.array([lim.bounds[1] for lim in limits])
        self.vmax = VELOCITY_SHARE * np.array([lim.velocity for lim in limits])
        self.limited = np.array([lim.effort is not None for lim in limits])
        self.umax = EFFORT_SHARE * np.array([lim.effort or 0.0 for lim in limits])
        self.scale = self.reference_scale() if criterion == "scaled" else None
        names = tuple(kernel.base_parameters.base_names)
        #: Y_b's Coulomb columns (sign(qd_j)), whose derivative in qd is zero a.e.
        self.coulomb = np.array([n.startswith("coulomb_") for n in names])
        #: The build's base parameters: u = Y_b pi_b.
        self.pi_b = kernel.base_parameters.to_base(kernel.default_params)
        self._cache: tuple[bytes, Any, Any] | None = None
        self._dcache: tuple[bytes, np.ndarray] | None = None

    def reference_scale(self) -> np.ndarray:
        """The column norms of Y_b over REFERENCE_STATES random states (seeded): q within
        the position bounds, qd within the velocity bounds, qdd within +-vmax w_f L / 2
        (half the most a series of L harmonics within vmax can reach). Dividing by them
        is a fixed choice of the parameters' units, so that each base parameter moves u
        as much over the joints' ranges; unlike unit-norm columns of W itself, it
        still rewards a trajectory for moving a joint that excites its own columns only."""
        rng = np.random.default_rng(REFERENCE_SEED)
        n, nq = REFERENCE_STATES, self.nq
        amax = self.vmax * (2 * math.pi / self.period) * self.h / 2
        Y = self.kernel.base_regressor(rng.uniform(self.lo, self.hi, (n, nq)),
                                       rng.uniform(-self.vmax, self.vmax, (n, nq)),
                                       rng.uniform(-amax, amax, (n, nq)))
        norms = np.linalg.norm(np.asarray(Y).reshape(-1, Y.shape[-1]), axis=0)
        return np.where(norms > 0, norms, 1.0)

    def _basis(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sq, Sv, Sa (n, 2L + 1): q_j = Sq @ x_j at n instants over one period."""
        t = np.arange(n) * (self.period / n)
        wl = 2 * math.pi / self.period * np.arange(1, self.h + 1)
        arg = np.multiply.outer(t, wl)
        sin, cos, one, zero = np.sin(arg), np.cos(arg), np.ones((n, 1)), np.zeros((n, 1))
        return (np.hstack([one, sin / wl, -cos / wl]), np.hstack([zero, cos, sin]),
                np.hstack([zero, -sin * wl, cos * wl]))

    def states(self, x: np.ndarray, dense: bool = False) -> tuple[np.ndarray, ...]:
        X = x.reshape(self.nq, self.width)
        return tuple(S @ X.T for S in (self.dense if dense else self.grid))

    def regressor(self, x: np.ndarray) -> np.ndarray:
        """Y_b at the grid's instants, (samples, nq, nb)."""
        return np.asarray(self.kernel.base_regressor(*self.states(x)))

    def log_cond(self, x: np.ndarray) -> float:
        """The objective at ``x``: log cond(W D^-1) (or of W), by
        :func:`log_condition_vectors`."""
        return self._evaluate(x)[0]

    def exact_log_cond(self, x: np.ndarray) -> float:
        """:meth:`log_cond` from the SVD of W (what is reported)."""
        return log_condition(self.regressor(x), self.scale)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """d log_cond / dx, (nq (2L + 1),): analytic through the singular vectors and the
        regressor's derivatives along the trajectory (:meth:`_derivatives`)."""
        return self._evaluate(x, derivatives=True)[1]

    def _evaluate(self, x: np.ndarray, derivatives: bool = False) -> tuple[float, np.ndarray]:
        """(log cond, its gradient) at ``x``; the gradient (empty unless ``derivatives``;
        NaN where cond is infinite) costs one batched regressor call of samples (5 nq + 1)
        states. The last point's results are kept (SLSQP asks for the value, then the
        gradient, then the effort constraint's Jacobian at one x)."""
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, log_condition_vectors(self.regressor(x), self.scale), None)
        _, (f, W, (lo, hi)), grad = self._cache
        if not derivatives:
            return float(f), np.empty(0)
        if grad is None:
            dY = self._derivatives(x) if math.isfinite(f) else None
            if dY is None or lo is None:
                grad = np.full(x.size, np.nan)
            else:
                # d log cond = d log s_max - d log s_min, d s = u^T dW v per singular pair,
                # so d log s = (W v)^T dW v / s^2 (W v = s u): contracted with each state
                # derivative dY (samples, 3, nq_var, nq_row, nb) of W = Y D^-1
                dY = dY / self.scale if self.scale is not None else dY
                g = np.zeros(dY.shape[:3])
                for v, sign in ((hi, 1.0), (lo, -1.0)):
                    Wv = (W @ v).reshape(-1, self.nq)  # (samples, nq_row)
                    lam = float(Wv.ravel() @ Wv.ravel())
                    g += sign / lam * np.einsum("ktjrb,b,kr->ktj", dY, v, Wv)
                grad = self._chain(g)
            self._cache = (key, self._cache[1], grad)
        return float(f), grad

    def _chain(self, g: np.ndarray) -> np.ndarray:
        """d/dx of a function of the states, from its derivatives ``g`` (samples, 3, nq)
        with respect to each sample's q_j, qd_j, qdd_j: (nq (2L + 1),)."""
        return np.concatenate([sum(S.T @ g[:, t, j] for t, S in enumerate(self.grid))
                               for j in range(self.nq)])

    def _derivatives(self, x: np.ndarray) -> np.ndarray:
        """The derivatives of Y_b at the grid with respect to each
        sample's q_j, qd_j and qdd_j, (samples, 3, nq, nq, nb), in one batched call: central
        differences in q (step FD_STEP; O(step^2)), exact ones in qdd (Y_b is linear in
        qdd) and in qd (quadratic in qd, plus viscous qd and Coulomb sign(qd) columns:
        central differences are exact on the first two, and the Coulomb columns' derivative
        is zero wherever qd_j != 0). The last point's are kept."""
        key = x.tobytes()
        if self._dcache is not None and self._dcache[0] == key:
            return self._dcache[1]
        q, qd, qdd = self.states(x)
        n, nq, h = q.shape[0], self.nq, FD_STEP
        eye = np.eye(nq)
        plus = [np.repeat(a[:, None, :], nq, axis=1) for a in (q, qd, qdd)]
        batch: list[tuple[np.ndarray, ...]] = [(q[:, None], qd[:, None], qdd[:, None])]
        for var in range(3):
            for step in ((h, -h) if var < 2 else (1.0,)):
                moved = [a.copy() for a in plus]
                moved[var] = moved[var] + step * eye
                batch.append(tuple(moved))
        Q, QD, QDD = (np.concatenate([b[i] for b in batch], axis=1).reshape(-1, nq)
                      for i in range(3))
        Y = np.asarray(self.kernel.base_regressor(Q, QD, QDD)).reshape(n, 1 + 5 * nq, nq, -1)
        base = Y[:, 0]
        dq = (Y[:, 1:1 + nq] - Y[:, 1 + nq:1 + 2 * nq]) / (2 * h)
        dqd = (Y[:, 1 + 2 * nq:1 + 3 * nq] - Y[:, 1 + 3 * nq:1 + 4 * nq]) / (2 * h)
        dqd[..., self.coulomb] = 0.0
        dqdd = Y[:, 1 + 4 * nq:] - base[:, None]
        out = np.stack([dq, dqd, dqdd], axis=1)
        self._dcache = (key, out)
        return out

    def linear(self) -> tuple[np.ndarray, np.ndarray]:
        """A, c of the position and velocity constraints A x + c >= 0 at the grid's
        instants, each scaled by its joint's range or velocity bound."""
        Sq, Sv, _ = self.grid
        n, size = Sq.shape[0], self.nq * self.width
        blocks, consts = [], []
        for j in range(self.nq):
            cols = slice(j * self.width, (j + 1) * self.width)
            for S, lo, hi, scale in ((Sq, self.lo[j], self.hi[j], self.hi[j] - self.lo[j]),
                                     (Sv, -self.vmax[j], self.vmax[j], self.vmax[j])):
                rows = np.zeros((2 * n, size))
                rows[:n, cols] = -S / scale  # hi - q >= 0
                rows[n:, cols] = S / scale  # q - lo >= 0
                blocks.append(rows)
                consts.append(np.concatenate([np.full(n, hi / scale), np.full(n, -lo / scale)]))
        return np.vstack(blocks), np.concatenate(consts)

    def effort(self, x: np.ndarray, dense: bool = False) -> np.ndarray:
        return np.asarray(self.kernel.inverse_dynamics(*self.states(x, dense)))

    def effort_margin(self, x: np.ndarray) -> np.ndarray:
        """1 - |u| / umax >= 0 per instant and limited joint, as two smooth sides."""
        u = self.effort(x)[:, self.limited] / self.umax[self.limited]
        return np.concatenate([(1 - u).ravel(), (1 + u).ravel()])

    def effort_jacobian(self, x: np.ndarray) -> np.ndarray:
        """d effort_margin / dx: du = dY_b pi_b (pi_b: the build's base parameters, whose
        u = Y_b pi_b is the inverse dynamics) through the same derivatives as the
        objective's gradient."""
        dY = self._derivatives(x)
        du = (dY @ self.pi_b)[..., self.limited] / self.umax[self.limited]  # (n, 3, nq, nl)
        n, nl = du.shape[0], du.shape[-1]
        J = np.zeros((n, nl, self.nq * self.width))
        for j in range(self.nq):
            cols = slice(j * self.width, (j + 1) * self.width)
            J[:, :, cols] = sum(np.einsum("ki,kc->kic", du[:, t, j], S)
                                for t, S in enumerate(self.grid))
        J = J.reshape(n * nl, -1)
        return np.vstack([-J, J])

    def worst(self, x: np.ndarray) -> float:
        """The largest use of a constraint on the dense grid (<= 1: all hold)."""
        q, qd, _ = self.states(x, dense=True)
        mid, half = (self.hi + self.lo) / 2, (self.hi - self.lo) / 2
        parts = [np.max(np.abs(q - mid) / half), np.max(np.abs(qd) / self.vmax)]
        if self.limited.any():
            u = self.effort(x, dense=True)[:, self.limited]
            parts.append(np.max(np.abs(u) / self.umax[self.limited]))
        return float(max(parts))

    def shrink(self, x: np.ndarray) -> np.ndarray:
        """``x`` with its amplitudes scaled down about the range's middle until every
        constraint holds on the dense grid (unchanged when they already do)."""
        X = x.reshape(self.nq, self.width).copy()
        mid = (self.hi + self.lo) / 2
        X[:, 0] = np.clip(X[:, 0], self.lo, self.hi)
        for _ in range(400):
            y = X.ravel()
            if self.worst(y) <= 1.0:
                return y
            X[:, 1:] *= 0.98
            X[:, 0] = mid + 0.98 * (X[:, 0] - mid)
        raise CtcgenError("excite: no trajectory within the limits found (even small "
                          "amplitudes exceed them: is the robot's effort limit below what "
                          "gravity needs?)")

    def random_start(self, rng: np.random.Generator) -> np.ndarray:
        """Random coefficients, scaled per joint to fill its position and velocity
        bounds, then shrunk until the efforts fit too."""
        X = np.zeros((self.nq, self.width))
        X[:, 1:] = rng.uniform(-1.0, 1.0, (self.nq, 2 * self.h))
        X[:, 0] = (self.hi + self.lo) / 2
        Sq, Sv, _ = self.dense
        for j in range(self.nq):
            dq = Sq[:, 1:] @ X[j, 1:]
            v = Sv[:, 1:] @ X[j, 1:]
            # centre the swing in the range, then fill it (0.9) and the velocity bound
            X[j, 0] -= (dq.max() + dq.min()) / 2
            half = (self.hi[j] - self.lo[j]) / 2
            s = 0.9 * min(half / max((dq.max() - dq.min()) / 2, 1e-12),
                          self.vmax[j] / max(np.max(np.abs(v)), 1e-12))
            X[j, 1:] *= s
            X[j, 0] = (self.hi[j] + self.lo[j]) / 2 - s * (dq.max() + dq.min()) / 2
        return self.shrink(X.ravel())


#: What is minimised: the condition number of W with each column divided by its norm
#: over reference states within the limits (``scaled``, the default: see
#: :func:`reference_scale`), or of W as it is, in SI units (``unscaled``).
CRITERIA = ("scaled", "unscaled")
#: The central-difference step in q of the objective's gradient (rad or m).
FD_STEP = 1e-5
#: The reference states of the ``scaled`` criterion: how many, and their seed.
REFERENCE_STATES, REFERENCE_SEED = 256, 20240614


def log_condition(Yb: np.ndarray, scale: np.ndarray | None = None) -> float:
    """log of the condition number of the stacked base regressor ``Yb`` (N, nq, nb)
    with its columns divided by ``scale`` (nb,) (None: as it is); inf when W is singular
    or not finite."""
    W = np.asarray(Yb).reshape(-1, np.shape(Yb)[-1])
    if scale is not None:
        W = W / scale
    if not np.all(np.isfinite(W)):
        return math.inf
    s = np.linalg.svd(W, compute_uv=False)
    return math.inf if not s[-1] > 0 else float(math.log(s[0] / s[-1]))


def log_condition_vectors(Yb: np.ndarray, scale: np.ndarray | None = None
                          ) -> tuple[float, np.ndarray, tuple[Any, Any]]:
    """:func:`log_condition` with what its gradient needs: (log cond, W, (v_min, v_max)),
    v the right singular vectors of the smallest and largest singular values. From the
    SVD of the nb x nb triangle R of W = Q R (the same singular values and right vectors
    as W's, at a fraction of the cost of the tall W's SVD); (inf, W, (None, None)) when W
    is singular or not finite."""
    W = np.asarray(Yb).reshape(-1, np.shape(Yb)[-1])
    if scale is not None:
        W = W / scale
    if not np.all(np.isfinite(W)) or W.shape[0] < W.shape[1]:
        return math.inf, W, (None, None)
    _, s, Vt = np.linalg.svd(np.linalg.qr(W, mode="r"))
    if not s[-1] > 0:
        return math.inf, W, (None, None)
    return float(math.log(s[0] / s[-1])), W, (Vt[-1], Vt[0])


def unit_norm_condition(Yb: np.ndarray) -> float:
    """cond of the stacked ``Yb`` with each column scaled to unit norm (the scaling that
    is within sqrt(nb) of the best diagonal one, van der Sluis 1969): how close to
    collinear the columns are, whatever their sizes."""
    W = np.asarray(Yb).reshape(-1, np.shape(Yb)[-1])
    norms = np.linalg.norm(W, axis=0)
    return math.exp(log_condition(W, np.where(norms > 0, norms, 1.0)))


def excite(robot: RobotDescription | str | os.PathLike[str], *, periods: int = PERIODS,
           harmonics: int = HARMONICS, duration: float = DURATION, seed: int = 0,
           restarts: int = RESTARTS, samples: int | None = None, dt: float = 1e-3,
           control_rate: float = 1000.0, criterion: str = "scaled", kernel: Any = None,
           progress: Progress | None = None) -> Excitation:
    """An excitation trajectory for ``robot``, optimised for identification.

    Parameters
    ----------
    robot : RobotDescription or path
        The description whose base parameters are to be identified (its limits bound
        the trajectory, its inverse dynamics gives the efforts).
    periods, harmonics, duration : int, int, float
        The scenario runs ``duration`` s, ``periods`` periods of T = duration/periods s,
        each joint a Fourier series of ``harmonics`` harmonics of 1/T Hz.
    seed, restarts : int
        The random starts (``restarts`` of them, from ``seed``); the best result is kept.
    samples : int, optional
        Instants per period for the condition number and the constraints (default
        SAMPLES_PER_HARMONIC per harmonic, at least MIN_SAMPLES).
    dt, control_rate : float
        The scenario's integrator step [s] and control rate [Hz] (a whole number of
        steps per period; the horizon a whole number of steps).
    criterion : {"scaled", "unscaled"}
        Minimise the condition number of W D^-1 (D: the columns' norms over random
        states within the limits; independent of the parameters' units) or of W in SI
        units. See the module's docstring and docs/identification.md.
    kernel : Kernel or path, optional
        A double-precision build of ``robot``; default: built (or found up to date) in
        generated/NAME.
    progress : Progress, optional
        One line per start on stderr.

    Returns
    -------
    Excitation

    Raises
    ------
    UsageError
        For invalid options, or a kernel that is not a double build of ``robot``.
    CtcgenError
        When SciPy is missing, or no trajectory fits the limits.
    """
    from ..description.loader import load_description

    start_time = time.perf_counter()
    desc = robot if isinstance(robot, RobotDescription) else load_description(robot)
    _check_options(periods, harmonics, duration, restarts, samples, dt, control_rate)
    if criterion not in CRITERIA:
        raise UsageError(f"excite: unknown criterion {criterion!r}; use one of "
                         f"{', '.join(CRITERIA)}")
    try:
        from scipy.optimize import minimize
    except ImportError:
        raise CtcgenError("excite needs SciPy (its SLSQP optimiser): pip install "
                          "'ctcgen[identify]'") from None
    progress = progress or Progress(quiet=True)
    k = _kernel(desc, kernel)
    n_samples = samples or max(MIN_SAMPLES, SAMPLES_PER_HARMONIC * harmonics)
    period = duration / periods
    limits = joint_limits(desc)
    problem = _Problem(k, limits, period, harmonics, n_samples, criterion)
    A, c = problem.linear()
    constraints: Any = [  # SLSQP's own form (scipy-stubs types the dicts privately)
        {"type": "ineq", "fun": lambda x: A @ x + c, "jac": lambda x: A}]
    if problem.limited.any():
        constraints.append({"type": "ineq", "fun": problem.effort_margin,
                            "jac": problem.effort_jacobian})
    with single_threaded_blas():
        best, starts = _optimise(problem, constraints, minimize, seed, restarts, progress)
    f, x, f0 = best
    X = x.reshape(problem.nq, problem.width)
    q, qd, _ = problem.states(x, dense=True)
    u = problem.effort(x, dense=True)
    nb = int(k.sizes["nb"])
    W = problem.regressor(x)
    return Excitation(
        robot=desc.name, source=desc.source, joint_names=desc.joint_names,
        units=tuple(j.unit for j in desc.actuated), period=period, periods=periods,
        offset=X[:, 0].copy(), a=X[:, 1:harmonics + 1].copy(), b=X[:, harmonics + 1:].copy(),
        criterion=criterion, cond=math.exp(f), cond_start=math.exp(f0),
        starts=tuple(s[:2] for s in starts), iterations=tuple(s[2] for s in starts),
        cond_unit_norm=unit_norm_condition(W), cond_unscaled=math.exp(log_condition(W)), nb=nb,
        samples=n_samples, seed=seed, dt=dt, control_rate=control_rate,
        settling_time=tuple(desc.controller.settling_time), limits=limits,
        peak_q=np.column_stack([q.min(axis=0), q.max(axis=0)]),
        peak_qd=np.max(np.abs(qd), axis=0), peak_u=np.max(np.abs(u), axis=0),
        wall_time=time.perf_counter() - start_time)


def _optimise(problem: _Problem, constraints: Any, minimize: Any, seed: int, restarts: int,
              progress: Progress, analytic: bool = True
              ) -> tuple[tuple[float, np.ndarray, float], list[tuple[float, float, int]]]:
    """SLSQP from ``restarts`` random starts: the best (log cond, x, log cond at its start)
    and (cond at the start, cond optimised, SLSQP's iterations) of each. ``analytic``
    False: what ctcgen 0.1 did (SciPy's finite differences of the SVD's log cond and of
    the efforts; bench/excite_speed.py compares the two)."""
    if not analytic:
        constraints = [{"type": "ineq", "fun": c["fun"]} if c["fun"] == problem.effort_margin
                       else c for c in constraints]
    rng = np.random.default_rng(seed)
    best: tuple[float, np.ndarray, float] | None = None
    starts = []
    for i in range(restarts):
        x0 = problem.random_start(rng)
        f0 = problem.exact_log_cond(x0)
        with progress.stage("excite", f"start {i + 1}/{restarts}: cond {math.exp(f0):.4g}"):
            res = minimize(problem.log_cond if analytic else problem.exact_log_cond, x0,
                           jac=problem.gradient if analytic else None, method="SLSQP",
                           constraints=constraints,
                           options={"maxiter": MAX_ITERATIONS, "ftol": TOLERANCE})
            try:
                x = problem.shrink(res.x) if np.all(np.isfinite(res.x)) else x0
            except CtcgenError:  # SLSQP ended far outside: keep the (feasible) start
                x = x0
            f = problem.exact_log_cond(x)
            if not f <= f0:  # never worse than where it started
                x, f = x0, f0
        progress.say(f"          -> cond {math.exp(f):.4g} ({res.nit} iterations)")
        starts.append((math.exp(f0), math.exp(f), int(res.nit)))
        if best is None or f < best[0]:
            best = (f, x, f0)
    assert best is not None
    return best, starts


def _check_options(periods: int, harmonics: int, duration: float, restarts: int,
                   samples: int | None, dt: float, control_rate: float) -> None:
    def whole(name: str, value: Any, least: int = 1) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
            raise UsageError(f"excite: {name} must be a whole number >= {least}, got {value!r}")

    whole("periods", periods)
    whole("harmonics", harmonics)
    whole("restarts", restarts)
    if samples is not None:
        whole("samples", samples, 4 * harmonics + 1)
    for name, value in (("duration", duration), ("dt", dt), ("control rate", control_rate)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise UsageError(f"excite: {name} must be a number > 0, got {value!r}")
    steps = duration / dt
    if abs(steps - round(steps)) > 1e-6 * max(steps, 1.0):
        raise UsageError(f"excite: the duration {duration:g} s is not a whole number of steps "
                         f"of {dt:g} s; change --duration or --dt")
    per = 1.0 / (control_rate * dt)
    if round(per) < 1 or abs(per - round(per)) > 1e-6 * per:
        raise UsageError(f"excite: a control period of 1/{control_rate:g} s is not a whole "
                         f"number of steps of {dt:g} s; use e.g. --control-rate {1 / dt:g}")


def _kernel(desc: RobotDescription, kernel: Any) -> Any:
    """The double-precision kernel of ``desc``: ``kernel`` (checked) or a build in
    generated/NAME."""
    from ctcgen.bindings.kernel import Kernel, load_kernel, require_built

    from ..pipeline.stages import build_kernel, default_out_dir

    if kernel is None:
        kernel = build_kernel(desc, default_out_dir(desc))
    elif not isinstance(kernel, Kernel):
        kernel = load_kernel(kernel)
    if kernel.manifest.get("source_sha256") != desc.sha256:
        raise UsageError(f"excite: the kernel in {kernel.out_dir} was not built from this "
                         f"description of {desc.name!r}; rebuild it or give another")
    if kernel.manifest["real"] != "double":
        raise UsageError(f"excite: the kernel in {kernel.out_dir} is a {kernel.manifest['real']}"
                         " build; the optimisation needs double precision")
    require_built(kernel, ["base_regressor", "inverse_dynamics"], "excite", "the optimisation")
    return kernel


__all__ = ["CRITERIA", "Excitation", "JointLimits", "excite", "joint_limits", "log_condition",
           "unit_norm_condition"]
