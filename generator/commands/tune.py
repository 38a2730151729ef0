"""The shortest settling times within the effort limits (``ctcgen tune``).

The computed-torque law ``u = M(q) v + C(q, qd) qd + G(q) - u_f(qd)``,
``v = qdd_ref - kp e - kv e'`` with ``kp = w0^2``, ``kv = 2 w0``, ``w0 = P / T_s``, asks
for more effort the shorter T_s is: right after a step of size s it is about
``M kp s = M P^2 s / T_s^2``. This module finds, for one scenario's reference and
initial state, the smallest settling times whose effort stays within
``cap_i = (1 - margin) x`` each joint's effort limit over the whole run.

What is simulated: the scenario in the generated C loop (``NAME_simulate``) on the
**nominal model** -- the plant is the controller's own model (a ``plant:`` override
of the scenario is ignored), saturation is off (the unsaturated effort is measured),
the scenario's integrator, step, control rate and disturbances are kept.
``peak_i = max_k |u_k,i|`` over every sample of the run, u the law's effort
(the disturbance excluded: it is not the motor's); a run that diverges counts as
infinite effort.

Two modes:

- **common**: one T for every joint, the smallest T with ``peak_i(T) <= cap_i`` for
  every joint that has a limit.
- **per joint**: each joint with a limit gets its own T_i such that the run stays
  within every cap and no T_i can be shortened by the tolerance on its own without
  taking some joint over its cap: its *binding joint*, often another one, since the
  joints are coupled through M(q) and C(q, qd) (a step of one joint asks for effort at
  the others). Many settling times have that property (one joint's speed trades
  against another's); tune picks a balanced one by water-filling: from the common
  answer, the joints that can still go shorter on their own shrink together, as one
  common value, until a cap binds again; those that then cannot go shorter alone
  stop there; repeated until none can. Then coordinate descent (each T_i in q order as
  short as every cap allows, the others fixed) until a whole sweep changes none, which
  makes the property above exact. Both steps only shorten, so no T_i ends longer than
  the common answer. Joints without a limit keep the scenario's (else the
  description's) T_s.

Each one-dimensional problem: from a starting T, double T until the effort is within
the cap (at most MAX_DOUBLINGS times; beyond, the reference is reported as
infeasible), or scan down by the factor SCAN until it is not (not below FLOOR_PERIODS
control periods: below ~5 the sampled loop is unstable, at 10 its settling time
drifts by 1 %); then shrink the bracket [over the cap, within it] until it is
narrower than the tolerance (absolute, default 1 ms). The bracket is shrunk by
interpolating log(peak / cap) linearly in log T (the effort of a step goes as 1/T^2,
so one or two estimates land within the tolerance) and probing half a tolerance past
each estimate, alternately on either side, with a bisection whenever two steps
together fail to halve it. The effort need not be monotone in T: the answer is the
upper end of the last bracket (within the caps, its lower end less than a tolerance
below it over them), and every T scanned above it was within the caps too; a
feasible island below the first scanned T that is over them is not looked for.
Every answer is the settling time of a simulation that was run, and the peaks
reported are that simulation's.

What the answer delivers: the settling time is a request (the gains kp = w0^2, kv = 2 w0
of the continuous loop); the sampled loop need not achieve it. The answer's run is
therefore measured as ``ctcgen simulate`` measures a run: per joint, the time each of its
steps takes to enter and stay in the settling band (the longest over its steps), beside
the requested T_s; and at the scenario's control rate the per-joint sampled-loop model of
:mod:`ctcgen.control.rates` (stability, predicted drift) is evaluated at the answer. A joint whose
measured settling time (or, without a step, whose predicted one) is off T_s by more than
DRIFT_WARN (5 %), or whose sampled loop is unstable, is flagged in the table (``!``) and in
a note that names the cause (the damping against the control period, or w0 T) and the
fix: the rate cannot deliver that T_s, and shortening T_s does not make it settle sooner.

Before any search, the reference itself is checked: with zero tracking error the law's
effort is the inverse dynamics of (q_ref, qd_ref, qdd_ref) (gravity, friction and the
feed-forward of the reference); where it exceeds a cap, no settling time follows the
reference within the limits, and the error names the joint and the time.
"""
from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..control.rates import DRIFT_WARN, SETTLE_HORIZON, RateReport
from ..core.errors import CtcgenError, UsageError
from ..core.files import atomic_write
from ..core.progress import Progress
from ..description.robot import RobotDescription
from .scenario import Scenario

#: Default tolerance on each settling time [s] (absolute) and default margin.
TOLERANCE = 1e-3
MARGIN = 0.1
#: No settling time below this many control periods (integrator steps when continuous).
FLOOR_PERIODS = 10
#: The upward search doubles T at most this many times from its start.
MAX_DOUBLINGS = 10
#: The downward scan's factor per step.
SCAN = 0.8
#: Per joint: at most this many sweeps of the coordinate descent.
MAX_SWEEPS = 30
#: The plot's curves: this many settling times from CURVE_RANGE[0] to CURVE_RANGE[1]
#: times the answer (geometric), plus the answer itself.
CURVE_POINTS = 25
CURVE_RANGE = (0.5, 2.5)
MODES = ("per_joint", "common")
#: The first line of an overlay written by tune.
OVERLAY_MARKER = "Settling times tuned by ctcgen tune"


class TuneError(CtcgenError):
    """No settling time keeps the effort within the limits (or the search did not settle)."""

    exit_code = 1


@dataclass(frozen=True)
class Evaluation:
    """One simulated run at ``settling_time`` (nq,): per joint the peak |u| and its time
    (inf and NaN for a run that diverged)."""

    settling_time: tuple[float, ...]
    peak: np.ndarray
    peak_time: np.ndarray
    diverged: bool


@dataclass(frozen=True)
class Curve:
    """Peak effort of ``joint`` against the settling time varied for it (the common T,
    or its own T_i with the others at the answer)."""

    joint: int
    settling_time: np.ndarray
    peak: np.ndarray


@dataclass(frozen=True)
class TuneResult:
    """What ``tune`` found; arrays are per joint, in q order.

    ``binding_joint[i]`` is the joint over its cap when joint i's T_s is shortened by
    the tolerance (common: every T shortened), None where T_i was not searched (no
    limit, per joint) or is at the floor (no limit binds above it).
    """

    mode: str
    joint_names: tuple[str, ...]
    effort_units: tuple[str, ...]
    settling_time: np.ndarray
    start: np.ndarray  # the scenario's (else the description's) settling times [s]
    peak_effort: np.ndarray
    peak_time: np.ndarray
    effort_limit: np.ndarray  # inf where the description gives none
    margin: float
    tolerance: float
    floor: float
    tuned: tuple[bool, ...]  # whether T_i was searched
    binding_joint: tuple[str | None, ...]
    simulations: int
    wall_time: float
    notes: tuple[str, ...] = ()
    curves: tuple[Curve, ...] = ()
    #: Per joint, measured in the answer's run: the longest time its steps took to settle
    #: into the band [s] (inf: a step that had not settled when its window ended; NaN: the
    #: scenario has no step of that joint).
    settled: np.ndarray | None = None
    #: The per-joint sampled-loop model at the scenario's control rate, at the answer
    #: (None: continuous control).
    rates: RateReport | None = None

    def delivered(self) -> tuple[bool | None, ...]:
        """Per joint: does the loop achieve the settling time (measured within DRIFT_WARN
        of T_s; without a step, the rate report's prediction; None: nothing tells)."""
        out: list[bool | None] = []
        for i, t_s in enumerate(self.settling_time):
            rate = self.rates.joints[i] if self.rates is not None else None
            if rate is not None and not rate.stable:
                out.append(False)
                continue
            got = None if self.settled is None else float(self.settled[i])
            if got is not None and not math.isnan(got):
                out.append(bool(abs(got / float(t_s) - 1.0) <= DRIFT_WARN))
            else:
                out.append(None if rate is None else rate.ok)
        return tuple(out)

    @property
    def cap(self) -> np.ndarray:
        """(1 - margin) x the limits (inf where there is none)."""
        return (1.0 - self.margin) * self.effort_limit

    def lines(self) -> list[str]:
        """The table, then one line per note."""
        title = "one common settling time" if self.mode == "common" else "per joint"
        out = [f"tune ({title}): the shortest settling times with |u| <= (1 - "
               f"{self.margin:g}) x the effort limit, to {self.tolerance * 1e3:g} ms; "
               f"{self.simulations} simulations in {self.wall_time:.2f} s"]
        measured = self.settled is not None
        if measured:
            out.append("  T_s: the gains' settling time; settled: measured in the simulated "
                       "loop (the longest step; ! where it is not T_s)")
        rows = [("joint", "T_s [s]") + (("settled [s]",) if measured else ()) +
                ("peak |u|", "at t [s]", "limit", "binds")]
        delivered = self.delivered()
        for i, name in enumerate(self.joint_names):
            unit = self.effort_units[i]
            limit = "no limit" if not math.isfinite(self.effort_limit[i]) else \
                f"{self.effort_limit[i]:.4g} {unit}"
            if self.binding_joint[i] is not None:
                binds = self.binding_joint[i]
            elif not math.isfinite(self.effort_limit[i]) and not self.tuned[i]:
                binds = f"(kept at {self.start[i]:.4g} s)"
            elif math.isclose(self.settling_time[i], self.floor):
                binds = "(the floor)"
            else:
                binds = "-"
            settled: tuple[str, ...] = ()
            if self.settled is not None:
                got = float(self.settled[i])
                cell = ("no step" if math.isnan(got) else "not settled" if math.isinf(got)
                        else f"{got:.4f}")
                settled = (cell + (" !" if delivered[i] is False else ""),)
            rows.append((name, f"{self.settling_time[i]:.4f}", *settled,
                         f"{self.peak_effort[i]:.4g} {unit}", f"{self.peak_time[i]:.3f}",
                         limit, str(binds)))
        widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
        for r in rows:
            out.append("  " + "  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
        out += [f"note: {n}" for n in self.notes + self.rate_notes()]
        return out

    def rate_notes(self) -> tuple[str, ...]:
        """One note naming the joints whose settling time the loop does not deliver
        (:meth:`delivered`): what was measured, the rate report's figures and the fix."""
        delivered = self.delivered()
        bad = [i for i, ok in enumerate(delivered) if ok is False]
        if not bad:
            return ()
        rate = (f" at {self.rates.rate_hz:g} Hz" if self.rates is not None else "")
        parts = []
        for i in bad:
            got = None if self.settled is None else float(self.settled[i])
            what = ("" if got is None or math.isnan(got) else
                    "not settled within its window" if math.isinf(got) else
                    f"settles in {got:.4g} s")
            r = self.rates.joints[i] if self.rates is not None else None
            if r is not None:
                model = ("unstable" if not r.stable else
                         f"drift {100 * r.drift:+.0f} %" if r.drift is not None else
                         f"not settled in {SETTLE_HORIZON:g} T_s")
                what += (", " if what else "") + (f"predicted {model} in the worst case "
                                                  f"(b T/m = {r.bT_m:.3g}, w0 T = "
                                                  f"{r.w0T:.3g})")
            parts.append(f"{self.joint_names[i]} ({what})")
        shown = parts if len(parts) <= 4 else [*parts[:3], f"... {len(parts) - 3} more"]
        damping = self.rates is not None and any(
            self.rates.joints[i].bT_m >= self.rates.joints[i].w0T for i in bad)
        cause = ("the joints' damping is fast against the control period (b T/m), so the "
                 "held friction compensation slows the loop whatever T_s is: raise the "
                 "control rate, or check the joints' damping (a URDF's <dynamics damping>)"
                 if damping else
                 "raise the control rate, or lengthen the settling times")
        return (f"the sampled loop{rate} does not deliver the settling times of "
                f"{len(bad)} joint{'s' if len(bad) > 1 else ''}: {'; '.join(shown)}; the "
                f"peaks above are those of this slower loop; {cause}",)

    def to_dict(self, **run: Any) -> dict[str, Any]:
        """The JSON form: ``settling_time``, ``peak_effort``, ``binding_joint`` and the
        rest keyed by joint name (SI units; null for no limit / not searched)."""
        names = self.joint_names
        settled = [None] * len(names) if self.settled is None else \
            [float(v) for v in self.settled]
        sampled = [None] * len(names) if self.rates is None else \
            [j.t_s_sampled for j in self.rates.joints]

        def by_joint(values: Sequence[Any]) -> dict[str, Any]:
            return {n: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for n, v in zip(names, values)}

        return {"format": 1, "ctcgen": __version__, "mode": self.mode,
                "margin": self.margin, "tolerance": self.tolerance, "floor": self.floor,
                "settling_time": by_joint([float(v) for v in self.settling_time]),
                "peak_effort": by_joint([float(v) for v in self.peak_effort]),
                "peak_time": by_joint([float(v) for v in self.peak_time]),
                "effort_limit": by_joint([float(v) for v in self.effort_limit]),
                "effort_cap": by_joint([float(v) for v in self.cap]),
                "binding_joint": by_joint(list(self.binding_joint)),
                "tuned": by_joint(list(self.tuned)),
                "start": by_joint([float(v) for v in self.start]),
                "settled": by_joint(settled), "delivered": by_joint(list(self.delivered())),
                "sampled_settling_time": by_joint(sampled),
                "control_rate": None if self.rates is None else self.rates.rate_hz,
                "simulations": self.simulations, "wall_time": self.wall_time,
                "notes": list(self.notes + self.rate_notes()), **run}

    def write_json(self, path: str | os.PathLike[str], **run: Any) -> None:
        data = self.to_dict(**run)
        atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=2, allow_nan=False)
                                               + "\n"))

    def overlay_text(self, command: str = "") -> str:
        """A description overlay (``ctcgen build ROBOT --overlay FILE``) that sets
        ``controller.settling_time`` to the answer, each value to 17 digits (the same
        doubles, so the gains are those tuned)."""
        values = ", ".join(repr(float(v)) for v in self.settling_time)
        mode = "one common value" if self.mode == "common" else "per joint"
        lines = [f"# {OVERLAY_MARKER} {__version__} ({mode}, margin {self.margin:g}, "
                 f"tolerance {self.tolerance:g} s)."]
        if command:
            lines.append(f"# {command}")
        lines += ["# Use: ctcgen build ROBOT --overlay THIS_FILE (joints in q order: "
                  f"{', '.join(self.joint_names)})",
                  "controller:", f"  settling_time: [{values}]", ""]
        return "\n".join(lines)

    def write_overlay(self, path: str | os.PathLike[str], command: str = "") -> None:
        text = self.overlay_text(command)
        atomic_write(path, lambda fh: fh.write(text))

    def figure(self, title: str = "") -> Any:
        """Peak effort against T_s, one panel per joint, with its limit and cap (needs
        ``curves``: tune(..., curves=True))."""
        from .simulation.figures import PLOT_COLUMNS, figure_class

        if not self.curves:
            raise ValueError("figure() needs the curves: tune(..., curves=True)")
        Figure = figure_class()
        from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

        nq = len(self.joint_names)
        rows = -(-nq // PLOT_COLUMNS)
        cols = -(-nq // rows)
        fig = Figure(figsize=(max(3.4 * cols, 6.4), 2.8 * rows + 0.8), dpi=110)
        by_joint = {c.joint: c for c in self.curves}
        for i, name in enumerate(self.joint_names):
            ax = fig.add_subplot(rows, cols, i + 1, label=f"{name}:peak effort")
            unit = self.effort_units[i]
            c = by_joint.get(i)
            if c is not None:
                ok = np.isfinite(c.peak)
                ax.plot(c.settling_time[ok], c.peak[ok], ".-", color="C0", lw=1.2,
                        label="peak |u|")
            if math.isfinite(self.effort_limit[i]):
                ax.axhline(self.effort_limit[i], color="C3", lw=1.0, label="limit")
                ax.axhline(self.cap[i], color="C1", lw=1.0, ls="--",
                           label=f"(1 - {self.margin:g}) x limit")
            ax.axvline(self.settling_time[i], color="0.4", lw=0.8, ls=":", label="tuned T_s")
            ax.plot([self.settling_time[i]], [self.peak_effort[i]], "o", color="C2", ms=5)
            ax.set_xscale("log")
            ax.set_yscale("log")
            for axis in (ax.xaxis, ax.yaxis):  # 0.2, 0.5, 1, 2 ... rather than 10^x
                axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
                axis.set_major_formatter(FormatStrFormatter("%g"))
                axis.set_minor_formatter(NullFormatter())
            what = "T_s (common)" if self.mode == "common" else f"T_s of {name}"
            ax.set_xlabel(f"{what} [s]", fontsize=8)
            ax.set_ylabel(f"peak |u| [{unit}]", fontsize=8)
            binds = self.binding_joint[i]
            limit = "no limit" if not math.isfinite(self.effort_limit[i]) else \
                f"limit {self.effort_limit[i]:.3g}"
            ax.set_title(f"{name}: T_s {self.settling_time[i]:.3f} s, {limit}"
                         + (f", binds: {binds}" if binds else ""), fontsize=8)
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.legend(fontsize=7, loc="upper right")
        if title:
            fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        return fig

    def plot(self, path: str | os.PathLike[str], title: str = "") -> None:
        fig = self.figure(title)
        atomic_write(path, lambda fh: fig.savefig(fh, format=Path(path).suffix[1:] or "png"),
                     binary=True)


# --------------------------------------------------------------------------- runs


class _Runner:
    """The scenario's closed loop on the nominal model at given settling times, through
    one ``Kernel.simulate`` call per run (references sampled once); runs are cached by
    their settling times."""

    def __init__(self, kernel: Any, scenario: Scenario):
        from ..control.rates import damping

        self.kernel = kernel
        self.scenario = scenario
        nq = kernel.nq
        self.refs = scenario.reference(nq)
        self.dist = scenario.disturbance(nq) if scenario.disturbances else None
        integrator = scenario.integrator
        if integrator == "auto":
            integrator = damping(kernel.manifest, kernel.mass_matrix).choose_integrator(
                scenario.dt)
        self.integrator = integrator
        self.t = scenario.times()
        self.cache: dict[tuple[float, ...], Evaluation] = {}
        self.count = 0

    def __call__(self, settling_time: Sequence[float] | np.ndarray) -> Evaluation:
        from ctcgen.bindings.kernel import KernelError

        from .simulation.diagnosis import DIVERGED, SINGULAR

        key = tuple(float(v) for v in settling_time)
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        k, sc = self.kernel, self.scenario
        gains = k.gains_from_settling_time(list(key))
        self.count += 1
        try:
            _, _, _, u = k.simulate(gains, sc.q0, sc.qd0, *self.refs, self.dist, dt=sc.dt,
                                    control_every=sc.control_every,
                                    integrator=self.integrator, saturate=False)
            diverged = not bool(np.isfinite(u).all())
        except KernelError as exc:  # the state blew up: infinite effort
            if exc.code not in (SINGULAR, DIVERGED):
                raise
            u, diverged = None, True
        if diverged or u is None:
            ev = Evaluation(key, np.full(k.nq, np.inf), np.full(k.nq, np.nan), True)
        else:
            a = np.abs(u)
            at = np.argmax(a, axis=0)
            ev = Evaluation(key, a[at, np.arange(k.nq)], self.t[at], False)
        self.cache[key] = ev
        return ev

    def settled(self, settling_time: np.ndarray, manifest: dict[str, Any]) -> np.ndarray:
        """Per joint, the longest time its steps take to settle in the run at
        ``settling_time``, measured as ``ctcgen simulate`` does (inf: a step not settled
        when its window ends; NaN: no step of that joint)."""
        from .simulation.results import SimulationResult
        from .simulation.summary import summarize

        k, sc = self.kernel, self.scenario
        ts = [float(v) for v in settling_time]
        t, q, qd, u = k.simulate(k.gains_from_settling_time(ts), sc.q0, sc.qd0, *self.refs,
                                 self.dist, dt=sc.dt, control_every=sc.control_every,
                                 integrator=self.integrator, saturate=False)
        dist = self.dist if self.dist is not None else np.zeros_like(u)
        run = SimulationResult(t, q, qd, u, *self.refs, dist, tuple(k.joint_names), sc)
        summary = summarize(run, {**manifest, "controller": {**manifest["controller"],
                                                             "settling_time": ts}})
        out = np.full(len(ts), np.nan)
        for i, joint in enumerate(summary):
            times = [st.settling_time for st in joint.steps]
            if times:
                out[i] = math.inf if None in times else max(t for t in times if t is not None)
        return out


@dataclass
class _Bracket:
    """The outcome of one 1-D search: ``good`` within the caps at ``T``; ``bad`` over
    them at the largest T tried below it (None: T is the floor and within)."""

    T: float
    good: Evaluation
    bad: Evaluation | None = None


def _excess(ev: Evaluation, cap: np.ndarray, joints: Sequence[int]) -> float:
    """log of the largest peak / cap over ``joints`` (> 0: over a cap)."""
    with np.errstate(divide="ignore"):
        return float(np.max(np.log(ev.peak[list(joints)] / cap[list(joints)])))


def _smallest(run: Callable[[float], Evaluation], excess: Callable[[Evaluation], float],
              start: float, floor: float, ceiling: float, tol: float, *,
              probe_first: bool = False,
              infeasible: Callable[[float, Evaluation], TuneError]) -> _Bracket:
    """The smallest T in [floor, ceiling] with excess(run(T)) <= 0, searched from
    ``start`` (see the module's docstring); ``probe_first``: try start - tol first
    (a coordinate that has converged costs one run)."""
    T = min(max(start, floor), ceiling)
    ev = run(T)
    bad: tuple[float, Evaluation] | None = None
    if excess(ev) > 0:  # up: double until within
        while excess(ev) > 0:
            bad = (T, ev)
            if T >= ceiling:
                raise infeasible(T, ev)
            T = min(2.0 * T, ceiling)
            ev = run(T)
    else:  # down: scan until over, or the floor
        first = probe_first
        while True:
            if T <= floor:
                return _Bracket(T, ev)
            trial = max(T - tol if first else T * SCAN, floor)
            first = False
            ev_trial = run(trial)
            if excess(ev_trial) > 0:
                bad = (trial, ev_trial)
                break
            T, ev = trial, ev_trial
    assert bad is not None
    lo, ev_lo = bad
    hi, ev_hi = T, ev
    widths = [hi - lo]
    moved_hi = False
    while hi - lo > tol * (1 + 1e-9):
        w = hi - lo
        g_lo, g_hi = excess(ev_lo), excess(ev_hi)
        # interpolate, unless the last two steps together did not halve the bracket
        if math.isfinite(g_lo) and math.isfinite(g_hi) and g_lo > g_hi and \
                not (len(widths) >= 3 and w > 0.5 * widths[-3]):
            x = math.exp(math.log(lo) + g_lo * (math.log(hi) - math.log(lo)) / (g_lo - g_hi))
            x = x - tol / 2 if moved_hi else x + tol / 2  # aim past it, on the other side
        else:
            x = 0.5 * (lo + hi)
        x = min(max(x, lo + 0.05 * w), hi - 0.05 * w)
        ev_x = run(x)
        if excess(ev_x) > 0:
            lo, ev_lo, moved_hi = x, ev_x, False
        else:
            hi, ev_hi, moved_hi = x, ev_x, True
        widths.append(hi - lo)
    return _Bracket(hi, ev_hi, ev_lo)


# --------------------------------------------------------------------------- tune


def check_options(margin: float, mode: str, tolerance: float) -> None:
    """Raise :class:`UsageError` unless 0 <= margin < 1, mode is one of MODES and the
    tolerance is a time > 0."""
    if not (0.0 <= margin < 1.0):
        raise UsageError(f"--margin {margin:g}: expected a number in [0, 1), e.g. 0.1")
    if mode not in MODES:
        raise UsageError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    if not (tolerance > 0 and math.isfinite(tolerance)):
        raise UsageError(f"--tolerance {tolerance:g}: expected a time > 0 in s, e.g. 0.001")


def tune(kernel: Any, scenario: Scenario, description: RobotDescription, *,
         margin: float = MARGIN, mode: str = "per_joint", tolerance: float = TOLERANCE,
         curves: bool = False, progress: Progress | None = None) -> TuneResult:
    """The shortest settling times within ``(1 - margin) x`` the effort limits for
    ``scenario`` (see the module's docstring for what is simulated and computed).

    Parameters
    ----------
    kernel : Kernel
        The compiled model (``ctcgen.load``), built from ``description``.
    scenario : Scenario
        Its reference, initial state, step, rate, integrator and disturbances are used;
        its plant override and saturation are not.
    description : RobotDescription
        The effort limits (``limits: {effort: ...}``; a joint without one is reported).
    margin : float
        In [0, 1): the caps are (1 - margin) x the limits.
    mode : "per_joint" or "common"
    tolerance : float
        Absolute tolerance on each settling time [s], > 0.
    curves : bool
        Also sweep each joint's T_s around the answer for :meth:`TuneResult.figure`.

    Raises
    ------
    UsageError
        Bad margin, mode or tolerance; no joint with an effort limit; a build of some
        functions (``build --functions``) without those tuning calls.
    TuneError
        The reference needs more than a cap with zero tracking error, or no T_s up to
        MAX_DOUBLINGS doublings keeps the effort within the caps.
    """
    from ctcgen.bindings.kernel import require_built

    check_options(margin, mode, tolerance)
    require_built(kernel, ["simulate", "inverse_dynamics", "mass_matrix",
                           "gains_from_settling_time"], "tune", "tuning")
    if tuple(kernel.joint_names) != description.joint_names:
        raise UsageError(f"{kernel.out_dir}: the kernel's joints {kernel.joint_names} are "
                         f"not the description's {description.joint_names}")
    started = time.perf_counter()
    nq = description.nq
    names = description.joint_names
    limit = np.array([j.effort for j in description.actuated], dtype=float)
    cap = (1.0 - margin) * limit
    limited = [i for i in range(nq) if math.isfinite(limit[i])]
    unlimited = [names[i] for i in range(nq) if i not in limited]
    if not limited:
        raise UsageError(f"{description.source}: no joint has an effort limit, so nothing "
                         "bounds the settling times; give limits: {effort: ...} (or an "
                         "--overlay with them)")
    start = np.array(scenario.settling_time or description.controller.settling_time,
                     dtype=float)
    notes = []
    if not scenario.plant.is_model:
        notes.append("the scenario's plant: is ignored: tuning simulates the controller's "
                     "own model")
    if scenario.law != "computed_torque":
        notes.append(f"the scenario's law: {scenario.law} is ignored: tuning runs the plain "
                     "computed-torque law (docs/control.md)")
    if scenario.saturation:
        notes.append("the scenario's saturation: true is ignored: tuning measures the "
                     "unsaturated effort")
    if scenario.disturbances:
        notes.append("the scenario's disturbances act on the plant; the effort measured "
                     "is the law's u, without them")
    _check_reference(kernel, scenario, names, cap, limited, margin)
    period = scenario.dt * max(scenario.control_every, 1)
    floor = FLOOR_PERIODS * period
    runner = _Runner(kernel, scenario)
    say = progress.step if progress is not None else (lambda text: None)

    def infeasible_common(T: float, ev: Evaluation) -> TuneError:
        return _infeasible(T, ev, names, cap, limited, "one common settling time")

    # common: every joint (or, before the per-joint sweeps, every limited joint) on T
    free = list(range(nq)) if mode == "common" else limited
    base = start.copy()

    def common_ts(T: float) -> np.ndarray:
        ts = base.copy()
        ts[free] = T
        return ts

    t0 = float(np.max(start[free]))
    ceiling = t0 * 2.0 ** MAX_DOUBLINGS
    found = _smallest(lambda T: runner(common_ts(T)),
                      lambda ev: _excess(ev, cap, limited), t0, floor, ceiling, tolerance,
                      infeasible=infeasible_common)
    say(f"common T_s {found.T:.4f} s ({runner.count} simulations)")
    ts = common_ts(found.T)
    binding: list[str | None] = [None] * nq
    if mode == "common":
        worst = _worst(found.bad, cap, limited)
        binding = [names[worst] if worst is not None else None] * nq
        tuned = (True,) * nq
    else:
        binding, ts, more = _per_joint(runner, ts, cap, limited, names, floor, ceiling,
                                       tolerance, say)
        notes += more
        tuned = tuple(i in limited for i in range(nq))
        if unlimited:
            notes.append(f"no effort limit: {', '.join(unlimited)}; kept at the scenario's "
                         "(else the description's) settling time")
    if mode == "common" and unlimited:
        notes.append(f"no effort limit: {', '.join(unlimited)}; these joints take the common "
                     "settling time too")
    final = runner(ts)
    assert _excess(final, cap, limited) <= 0, "tune: the answer is over a cap"
    for i in limited:
        if binding[i] is None and math.isclose(ts[i], floor):
            notes.append(f"{names[i]}: within its cap down to the floor of {floor:g} s "
                         f"({FLOOR_PERIODS} control periods); no limit binds above it")
    curve_list: tuple[Curve, ...] = ()
    if curves:
        curve_list = _curves(runner, ts, mode, free)
    settled = runner.settled(ts, kernel.manifest)
    report = None
    if scenario.control_rate is not None:
        from ..control.rates import damping, rate_report

        report = rate_report(damping(kernel.manifest, kernel.mass_matrix),
                             tuple(float(v) for v in ts), description.controller.threshold,
                             scenario.control_rate)
    return TuneResult(
        mode=mode, joint_names=names,
        effort_units=tuple(j.effort_unit for j in description.actuated),
        settling_time=ts, start=start, peak_effort=final.peak, peak_time=final.peak_time,
        effort_limit=limit, margin=margin, tolerance=tolerance, floor=floor, tuned=tuned,
        binding_joint=tuple(binding), simulations=runner.count,
        wall_time=time.perf_counter() - started, notes=tuple(notes), curves=curve_list,
        settled=settled, rates=report)


def _per_joint(runner: _Runner, ts: np.ndarray, cap: np.ndarray, limited: list[int],
               names: tuple[str, ...], floor: float, ceiling: float, tol: float,
               say: Callable[[str], None]) -> tuple[list[str | None], np.ndarray, list[str]]:
    """From the common answer ``ts``: water-filling, then coordinate descent (see the
    module's docstring). Returns the binding joint of each T_i, the settling times and
    notes."""
    ts = ts.copy()
    notes: list[str] = []

    def alone(i: int, T: float) -> Evaluation:
        trial = ts.copy()
        trial[i] = T
        return runner(trial)

    def never(T: float, ev: Evaluation) -> TuneError:  # searches start within the caps
        raise AssertionError("a downward search started over a cap")

    def excess(ev: Evaluation) -> float:
        return _excess(ev, cap, limited)

    free = list(limited)
    rounds = 0
    while free:
        rounds += 1
        # a joint that cannot go shorter on its own is done
        free = [i for i in free if ts[i] > floor and
                excess(alone(i, max(ts[i] - tol, floor))) <= 0]
        if not free:
            break
        group = list(free)

        def together(T: float, group: list[int] = group) -> Evaluation:
            trial = ts.copy()
            trial[group] = T
            return runner(trial)

        T0 = float(ts[group[0]])
        found = _smallest(together, excess, T0, floor, ceiling, tol, probe_first=True,
                          infeasible=never)
        say(f"round {rounds}: {', '.join(names[i] for i in group)} -> {found.T:.4f} s "
            f"({runner.count} simulations)")
        if found.T == T0:
            break  # each alone could go shorter, not together: left to the descent below
        ts[group] = found.T
    # coordinate descent: each T_i as short as every cap allows with the others fixed,
    # until a sweep changes none
    changed: list[str] = []
    for sweep in range(1, MAX_SWEEPS + 1):
        changed = []
        for i in limited:
            def one(T: float, i: int = i) -> Evaluation:
                return alone(i, T)

            found = _smallest(one, excess, float(ts[i]), floor, ceiling, tol,
                              probe_first=True, infeasible=never)
            if found.T != ts[i]:
                changed.append(names[i])
                ts[i] = found.T
        say(f"sweep {sweep}: " + (f"shortened {', '.join(changed)}" if changed else
                                  "no change") + f" ({runner.count} simulations)")
        if not changed:
            break
    if changed:
        notes.append(f"the coordinate descent was still shortening settling times after "
                     f"{MAX_SWEEPS} sweeps ({', '.join(changed)}); the answer is within the "
                     "caps but may not be the shortest")
    binding: list[str | None] = [None] * len(names)
    for i in limited:
        if ts[i] > floor:
            worst = _worst(alone(i, max(ts[i] - tol, floor)), cap, limited)
            binding[i] = names[worst] if worst is not None else None
    return binding, ts, notes


def _worst(ev: Evaluation | None, cap: np.ndarray, limited: list[int]) -> int | None:
    """The limited joint furthest over its cap in ``ev`` (None: no run below)."""
    if ev is None:
        return None
    ratios = ev.peak[limited] / cap[limited]
    return limited[int(np.argmax(ratios))]


def _infeasible(T: float, ev: Evaluation, names: tuple[str, ...], cap: np.ndarray,
                joints: list[int], what: str) -> TuneError:
    i = _worst(ev, cap, joints)
    assert i is not None
    if ev.diverged:
        return TuneError(f"{what}: the run diverges even at T_s = {T:.4g} s; check the "
                         "scenario's dt and control rate")
    return TuneError(f"{what}: joint {names[i]} needs |u| = {ev.peak[i]:.4g} at t = "
                     f"{ev.peak_time[i]:.4g} s even with T_s = {T:.4g} s "
                     f"({MAX_DOUBLINGS} doublings), over its cap {cap[i]:.4g}: check the "
                     "initial state and the disturbances, lower the margin or raise the "
                     "limit")


def _check_reference(kernel: Any, scenario: Scenario, names: tuple[str, ...],
                     cap: np.ndarray, limited: list[int], margin: float) -> None:
    """With zero tracking error the law's effort is the inverse dynamics of the
    reference; over a cap there, no T_s can follow it."""
    q_ref, qd_ref, qdd_ref = scenario.reference(kernel.nq)
    u_ref = np.abs(np.asarray(kernel.inverse_dynamics(q_ref, qd_ref, qdd_ref)))
    t = scenario.times()
    over = [(int(np.argmax(u_ref[:, i] > cap[i])), i) for i in limited
            if np.any(u_ref[:, i] > cap[i])]
    if not over:
        return
    k, i = min(over)
    others = [names[j] for _, j in sorted(over) if j != i]
    capped = f"(1 - {margin:g}) x its limit" if margin else "its limit"
    raise TuneError(
        f"joint {names[i]}: the reference needs |u| = {u_ref[k, i]:.4g} at t = {t[k]:.4g} s "
        f"(up to {u_ref[:, i].max():.4g}) with zero tracking error (gravity, friction and "
        f"the reference's feed-forward), over {capped} = {cap[i]:.4g}; no settling time "
        "follows this reference within the limits: change the reference, raise the limit"
        + (" or lower --margin" if margin else "")
        + (f" (also over: {', '.join(others)})" if others else ""))


def _curves(runner: _Runner, ts: np.ndarray, mode: str, free: list[int]) -> tuple[Curve, ...]:
    """The plot's sweeps: the common T for every joint at once, or each T_i alone."""
    def grid(T: float) -> np.ndarray:
        lo, hi = CURVE_RANGE
        return np.unique(np.append(np.geomspace(lo * T, hi * T, CURVE_POINTS), T))

    if mode == "common":
        T = float(ts[free[0]])
        xs = grid(T)
        peaks = []
        for x in xs:
            trial = ts.copy()
            trial[free] = x
            peaks.append(runner(trial).peak)
        p = np.array(peaks)
        return tuple(Curve(i, xs, p[:, i]) for i in range(len(ts)))
    out = []
    for i in range(len(ts)):
        xs = grid(float(ts[i]))
        peaks = []
        for x in xs:
            trial = ts.copy()
            trial[i] = x
            peaks.append(runner(trial).peak[i])
        out.append(Curve(i, xs, np.array(peaks)))
    return tuple(out)


__all__: Sequence[str] = ["Curve", "TuneError", "TuneResult", "tune"]
