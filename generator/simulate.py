"""Closed-loop simulation: a scenario on a compiled kernel (the fast C loop) or on
the symbolic reference (SciPy ``solve_ivp``), a per-joint summary, plot and CSV.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .description import RobotDescription, load_description
from .errors import CtcgenError, SimulationDiverged
from .files import atomic_write
from .rates import damping as damping_of
from .scenario import Scenario, default_scenario, load_scenario, plant_description

#: The C loop runs in chunks of about this many seconds, so that progress can be shown.
CHUNK_SECONDS = 0.2
#: A progress bar appears when a run is predicted to take longer than this [s].
PROGRESS_AFTER = 1.0
#: C status codes of NAME_simulate that a blow-up produces (NAME_ERR_SINGULAR: the
#: forward dynamics met a non-finite state; NAME_ERR_DIVERGED: the state left its bound).
SINGULAR, DIVERGED = 1, 4


@dataclass(frozen=True)
class JointSummary:
    """What a reader of the note looks at, for one joint."""

    name: str
    unit: str
    requested_t_s: float
    settling: tuple[tuple[float, float | None, float], ...]  # (step time, measured T_s, overshoot %)
    peak_effort: float
    effort_limit: float | None
    time_saturated: float  # s at or over the effort limit (clamped there if saturation is on)
    rms_error: float
    disturbance_deviation: float | None  # max |e| from a disturbance's start to the next step
    final_error: float


@dataclass(frozen=True)
class SimulationResult:
    """Arrays of one run: t (n+1,), the rest (n+1, nq)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    disturbance: np.ndarray
    joint_names: tuple[str, ...]
    scenario: Scenario
    summary: tuple[JointSummary, ...] = ()
    wall_time: float = 0.0

    def summary_lines(self) -> list[str]:
        return summary_lines(self)


# --------------------------------------------------------------------------- the C loop


def simulate(kernel_or_dir: Any, scenario: Scenario | str | os.PathLike[str] | None = None, *,
             description: RobotDescription | str | os.PathLike[str] | None = None,
             progress: bool = False, plant_dir: str | os.PathLike[str] | None = None,
             ) -> SimulationResult:
    """Run ``scenario`` in the generated C loop of a kernel.

    Parameters
    ----------
    kernel_or_dir : Kernel or path
        A loaded kernel or the folder of a build.
    scenario : Scenario, path or None
        None: a step of 0.5 on every joint (see :func:`default_scenario`). Its
        ``integrator: auto`` (the default) becomes ``rk4``, or ``implicit`` where the
        plant's joint damping is too stiff for RK4 at its step (see
        :meth:`ctcgen.rates.Damping.choose_integrator`); the result's scenario says which.
        Gains: the scenario's ``settling_time`` if it has one, else the kernel's defaults.
    description : RobotDescription or path, optional
        The controller's description; needed for plant overrides (default: the
        scenario's ``robot``, else the source recorded in the kernel's manifest).
    progress : bool
        Show a progress bar on stderr when the run takes more than a second.
    plant_dir : path, optional
        Where to build a differing plant (default: next to the kernel's folder).

    Raises
    ------
    SimulationDiverged
        If the run blows up (names the joint, its b/m, the stable step and the options).
    """
    from ctcgen.bindings.kernel import Kernel, KernelError, load_kernel

    kernel: Kernel = kernel_or_dir if isinstance(kernel_or_dir, Kernel) else \
        load_kernel(kernel_or_dir)
    desc = _description(kernel, scenario, description)
    if scenario is None:
        scenario = default_scenario(desc) if desc is not None else _need_description(kernel)
    elif not isinstance(scenario, Scenario):
        if desc is None:
            _need_description(kernel)
        scenario = load_scenario(scenario, desc)  # type: ignore[arg-type]
    assert isinstance(scenario, Scenario)
    plant = None
    if not scenario.plant.is_model:
        if desc is None:
            _need_description(kernel)
        plant = build_plant(desc, scenario, kernel, plant_dir)  # type: ignore[arg-type]

    nq = kernel.nq
    # the integrator of "auto", and the divergence diagnosis, read the simulated plant
    simulated = plant if plant is not None else kernel
    plant_damping = damping_of(simulated.manifest, simulated.mass_matrix)
    if scenario.integrator == "auto":
        scenario = dataclasses.replace(scenario,
                                       integrator=plant_damping.choose_integrator(scenario.dt))
    q_ref, qd_ref, qdd_ref = scenario.reference(nq)
    dist = scenario.disturbance(nq)
    gains = kernel.default_gains() if scenario.settling_time is None else \
        kernel.gains_from_settling_time(scenario.settling_time)
    n = scenario.n_steps
    t = np.empty(n + 1)
    q, qd, u = (np.empty((n + 1, nq)) for _ in range(3))
    q0, qd0 = np.array(scenario.q0, dtype=float), np.array(scenario.qd0, dtype=float)
    start = time.perf_counter()
    bar = None
    k = 0
    chunk = max(scenario.control_every, 1) * 256
    while k < n or k == 0:
        m = min(chunk, n - k)
        # Chunk boundaries fall on control updates, so the zero-order hold is unchanged.
        try:
            tt, qq, vv, uu = kernel.simulate(
                gains, q0, qd0, q_ref[k:k + m + 1], qd_ref[k:k + m + 1], qdd_ref[k:k + m + 1],
                dist[k:k + m + 1], dt=scenario.dt, control_every=scenario.control_every,
                integrator=scenario.integrator, saturate=scenario.saturation, plant=plant,
                t0=k * scenario.dt)
        except KernelError as exc:
            if bar is not None:
                bar.close()
            if exc.code in (DIVERGED, SINGULAR) and exc.samples is not None:
                tt, qq, vv, _ = exc.samples
                if exc.code == SINGULAR and not _blew_up(simulated, qq, vv):
                    raise CtcgenError(f"simulate: the plant's mass matrix is not positive "
                                      f"definite at q = {np.array2string(qq[_last(qq, vv)])} "
                                      f"(t = {tt[_last(qq, vv)]:.4g} s); check its masses "
                                      "and inertias") from None
                raise _diverged(exc.samples, scenario, plant_damping, gains) from None
            raise
        t[k:k + m + 1], q[k:k + m + 1], qd[k:k + m + 1], u[k:k + m + 1] = tt, qq, vv, uu
        q0, qd0 = qq[-1], vv[-1]
        k += m
        elapsed = time.perf_counter() - start
        if elapsed < CHUNK_SECONDS / 4 and m == chunk:
            chunk *= 2  # fast: bigger chunks, less Python overhead
        if progress and bar is None and k < n and elapsed * n / max(k, 1) > PROGRESS_AFTER:
            bar = _progress_bar(n, k)
        if bar is not None:
            bar.update(m)
        if m == 0:
            break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    if _growing(scenario, plant_damping, qd):
        raise _diverged((t, q, qd, u), scenario, plant_damping, gains, growing=True)
    result = SimulationResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, kernel.joint_names,
                              scenario, wall_time=wall)
    return _with_summary(result, _with_settling_time(kernel.manifest, scenario))


def _with_settling_time(manifest: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """The manifest as the summary reads it, with the scenario's settling times."""
    if scenario.settling_time is None:
        return manifest
    return {**manifest, "controller": {**manifest["controller"],
                                       "settling_time": list(scenario.settling_time)}}


def _last(q: np.ndarray, qd: np.ndarray) -> int:
    """Index of the last sample whose state is finite (0 if none is)."""
    finite = np.nonzero(np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1))[0]
    return int(finite[-1]) if finite.size else 0


def _blew_up(plant: Any, q: np.ndarray, qd: np.ndarray) -> bool:
    """After NAME_ERR_SINGULAR: did the state blow up within the failing step (M is
    positive definite at the last sane sample), or is M itself singular there?"""
    last = _last(q, qd)
    try:
        np.linalg.cholesky(plant.mass_matrix(q[last]))
    except np.linalg.LinAlgError:
        return False
    return True


#: A run beyond its integrator's stable step whose |qd| grows this many times from the
#: first half to the last twentieth is reported as diverging before it reaches the bound.
GROWTH = 100.0


def _growing(scenario: Scenario, damping: Any, qd: np.ndarray) -> bool:
    from .rates import STABLE_X

    if damping.stiffest * scenario.dt <= STABLE_X[scenario.integrator] or len(qd) < 40:
        return False
    early = np.max(np.abs(qd[:len(qd) // 2]))
    late = np.max(np.abs(qd[-(len(qd) // 20):]))
    return bool(late > GROWTH * max(early, 1e-300))


def _diverged(samples: tuple[np.ndarray, ...], scenario: Scenario, damping: Any,
              gains: Any, growing: bool = False) -> SimulationDiverged:
    """The error of a run that blew up: where, which joint, its b/m, the options."""
    from .rates import STABLE_X

    t, q, qd, _ = samples
    last = _last(q, qd)
    when = float(t[last])
    grew = damping.joints[int(np.argmax(np.abs(qd[last])))].name
    integ, dt = scenario.integrator, scenario.dt
    w = damping.worst
    head = (f"simulate: the run {'is diverging by' if growing else 'diverged after'} t = "
            f"{when:.4g} s ({integ}, dt = {dt:g} s; joint {grew} reached |qd| = "
            f"{np.max(np.abs(qd[last])):.3g}{', growing' if growing else ''})")
    if integ != "implicit" and damping.stiffest * dt > STABLE_X[integ]:
        step = damping.largest_stable_step(integ)
        return SimulationDiverged(
            f"{head}: joint {w.name} has b/m = {w.rate:.3g} /s (viscous {w.viscous:g} "
            f"{w.viscous_unit} on {w.inertia:.3g} {w.inertia_unit}), and {integ} is stable "
            f"only for dt < {step:.3g} s with this damping; write integrator: implicit (or "
            f"auto) in the scenario (stable for any damping), or dt: {_nice_below(step)} "
            "or less, or reduce the joint's damping")
    kv = float(np.max(gains.kv))
    return SimulationDiverged(
        f"{head}: the damping is not the cause (b dt/m = {damping.stiffest * dt:.3g}, "
        f"{integ} is stable to {STABLE_X[integ]:g}); kv dt = {kv * dt:.3g}: use a smaller dt, "
        "longer settling times, or check the plant")


def _nice_below(x: float) -> str:
    """A round number (1, 2 or 5 times a power of ten) not above ``x``."""
    e = math.floor(math.log10(x))
    m = next(m for m in (5, 2, 1) if m * 10.0 ** e <= x)
    return f"{m * 10.0 ** e:g}"


def _progress_bar(total: int, done: int) -> Any:
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done, unit="step", unit_scale=True, file=sys.stderr,
               desc="simulate", leave=False)
    return bar


def _need_description(kernel: Any) -> Any:
    raise CtcgenError(f"{kernel.out_dir}: cannot find the robot description; pass "
                      "description=PATH (or give the scenario a 'robot:' key)")


def _description(kernel: Any, scenario: Any, description: Any) -> RobotDescription | None:
    if isinstance(description, RobotDescription):
        return description
    if description is not None:
        return load_description(description)
    if isinstance(scenario, Scenario) and scenario.robot:
        return load_description(scenario.robot)
    source = kernel.manifest.get("source", "")
    if source and Path(source).is_file():
        desc = load_description(source)
        if desc.sha256 == kernel.manifest.get("source_sha256"):
            return desc
    return None


def build_plant(desc: RobotDescription, scenario: Scenario, kernel: Any,
                plant_dir: str | os.PathLike[str] | None = None) -> Any:
    """Build (once, cached by content) the kernel of the scenario's plant."""
    from ctcgen.bindings.kernel import load_kernel

    from .pipeline import build_description

    other = load_description(scenario.plant.description) if scenario.plant.description else None
    pdesc = plant_description(desc, scenario.plant, other)
    base = Path(plant_dir) if plant_dir else Path(kernel.out_dir).resolve().parent / ".plants"
    out = base / f"{pdesc.name}-{pdesc.sha256[:12]}"
    build_description(pdesc, out, precision=kernel.manifest["real"])
    return load_kernel(out)


# --------------------------------------------------------------------------- reference


def simulate_reference(desc: RobotDescription, scenario: Scenario,
                       plant: RobotDescription | None = None, *, rtol: float = 1e-11,
                       atol: float = 1e-12) -> SimulationResult:
    """The same closed loop on the symbolic model, integrated by SciPy's ``solve_ivp``
    (DOP853) step by step, with the controller's zero-order hold and the
    reference and disturbance held over each step, as in the C loop."""
    from scipy.integrate import solve_ivp

    from .control import auxiliary_input, gains
    from .dynamics import derive
    from .verify import Reference

    if scenario.integrator not in ("rk4", "auto"):
        raise CtcgenError("the reference simulator integrates the continuous dynamics "
                          f"(it has no {scenario.integrator})")
    ctrl = Reference(derive(desc))
    plant_ref = Reference(derive(plant)) if plant is not None else ctrl
    settling_time = scenario.settling_time or desc.controller.settling_time
    g = gains(np.asarray(settling_time), desc.controller.threshold)
    limit = np.array([j.effort for j in desc.actuated])
    nq = desc.nq
    q_ref, qd_ref, qdd_ref = scenario.reference(nq)
    dist = scenario.disturbance(nq)
    n, dt = scenario.n_steps, scenario.dt

    def control(x: np.ndarray, v: np.ndarray, k: int) -> np.ndarray:
        a = auxiliary_input(g.kp, g.kv, x, v, q_ref[k], qd_ref[k], qdd_ref[k])
        u = ctrl.inverse_dynamics(x[None], v[None], a[None])[0]
        return np.clip(u, -limit, limit) if scenario.saturation else u

    t = np.arange(n + 1) * dt
    q, qd, u = (np.empty((n + 1, nq)) for _ in range(3))
    x, v = np.array(scenario.q0, dtype=float), np.array(scenario.qd0, dtype=float)
    held = np.zeros(nq)
    start = time.perf_counter()
    for k in range(n + 1):
        q[k], qd[k] = x, v
        if scenario.control_every == 0 or k % scenario.control_every == 0:
            held = control(x, v, k)
        u[k] = held
        if k == n:
            break

        def rhs(_t: float, y: np.ndarray, k: int = k, held: np.ndarray = held) -> np.ndarray:
            xs, vs = y[:nq], y[nq:]
            us = control(xs, vs, k) if scenario.control_every == 0 else held
            acc = plant_ref.forward_dynamics(xs[None], vs[None], (us + dist[k])[None])[0]
            return np.concatenate([vs, acc])

        sol = solve_ivp(rhs, (t[k], t[k] + dt), np.concatenate([x, v]), method="DOP853",
                        rtol=rtol, atol=atol)
        x, v = sol.y[:nq, -1], sol.y[nq:, -1]
        if scenario.control_every == 0:
            held = control(x, v, k + 1)
    result = SimulationResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, desc.joint_names,
                              scenario, wall_time=time.perf_counter() - start)
    manifest = {"joints": [{"name": j.name, "unit": j.unit,
                            "effort": j.effort if math.isfinite(j.effort) else None}
                           for j in desc.actuated],
                "controller": {"settling_time": list(settling_time),
                               "threshold": desc.controller.threshold}}
    return _with_summary(result, manifest)


# --------------------------------------------------------------------------- summary


def _with_summary(result: SimulationResult, manifest: dict[str, Any]) -> SimulationResult:
    import dataclasses

    return dataclasses.replace(result, summary=tuple(summarize(result, manifest)))


def summarize(result: SimulationResult, manifest: dict[str, Any]) -> list[JointSummary]:
    """Per joint: measured settling time and overshoot after each step, peak effort,
    time at the effort limit, RMS tracking error, deviation under disturbance."""
    sc = result.scenario
    threshold = manifest["controller"]["threshold"]
    t = result.t
    e = result.q - result.q_ref
    out = []
    for i, joint in enumerate(manifest["joints"]):
        events = []
        for tr in sc.trajectories:
            if tr.joint == i:
                events.extend(tr.events(sc.q0[i]))
        events.sort()
        # A step's response is measured until the next step or disturbance.
        cuts = sorted({ev[0] for ev in events} | {d.start for d in sc.disturbances}
                      | {t[-1] + sc.dt})
        settling = []
        for t_step, before, after in events:
            if t_step > t[-1]:
                continue  # the step lies beyond the horizon
            t_next = min(c for c in cuts if c > t_step)
            size = abs(after - before)
            window = (t >= t_step - 1e-12) & (t < t_next - 1e-12)
            if size == 0 or not window.any():
                continue
            tw, ew, qw = t[window], e[window, i], result.q[window, i]
            outside = np.nonzero(np.abs(ew) > threshold * size)[0]
            if outside.size == 0:
                measured: float | None = 0.0
            elif outside[-1] + 1 < tw.size:
                # linear interpolation of the last crossing into the band
                j = outside[-1]
                e0, e1 = abs(ew[j]), abs(ew[j + 1])
                frac = (e0 - threshold * size) / (e0 - e1) if e0 != e1 else 0.0
                measured = float(tw[j] + frac * (tw[j + 1] - tw[j]) - t_step)
            else:
                measured = None  # not settled before the next step or the end
            overshoot = max(0.0, float(np.max((qw - after) * math.copysign(1.0, after - before))))
            settling.append((t_step, measured, 100.0 * overshoot / size))
        limit = joint.get("effort")
        at_limit = np.abs(result.u[:, i]) >= (limit * (1 - 1e-9) if limit else np.inf)
        deviation = None
        if sc.disturbances:
            mask = np.zeros_like(t, dtype=bool)
            for d in sc.disturbances:
                later = [ev[0] for ev in events if ev[0] > d.start]
                end = min(later) if later else t[-1] + sc.dt
                mask |= (t >= d.start) & (t < end)
            deviation = float(np.max(np.abs(e[mask, i]))) if mask.any() else None
        out.append(JointSummary(
            name=joint["name"], unit=joint["unit"],
            requested_t_s=manifest["controller"]["settling_time"][i],
            settling=tuple(settling), peak_effort=float(np.max(np.abs(result.u[:, i]))),
            effort_limit=limit, time_saturated=float(np.count_nonzero(at_limit[:-1]) * sc.dt),
            rms_error=float(np.sqrt(np.mean(e[:, i] ** 2))), disturbance_deviation=deviation,
            final_error=float(abs(e[-1, i]))))
    return out


def summary_lines(result: SimulationResult) -> list[str]:
    sc = result.scenario
    lines = [f"simulated {sc.horizon:g} s: {sc.n_steps} steps of {sc.dt:g} s ({sc.integrator}), "
             + ("continuous control" if sc.control_every == 0 else
                f"control at {1 / (sc.control_every * sc.dt):g} Hz")
             + (", effort saturation on" if sc.saturation else "")
             + ("" if sc.plant.is_model else ", plant differs from the model")
             + (f"; {result.wall_time * 1e3:.1f} ms" if result.wall_time else "")]
    for s in result.summary:
        lines.append(f"joint {s.name} [{s.unit}]: requested settling time {s.requested_t_s:g} s")
        for t_step, measured, overshoot in s.settling:
            shown = f"{measured:.3f} s" if measured is not None else "not settled"
            lines.append(f"  step at {t_step:g} s: settled to 2 % in {shown}, "
                         f"overshoot {overshoot:.2f} %")
        limit = f" (limit {s.effort_limit:g})" if s.effort_limit is not None else ""
        lines.append(f"  peak effort {s.peak_effort:.4g}{limit}, at or over the limit for "
                     f"{s.time_saturated:.3f} s")
        lines.append(f"  RMS tracking error {s.rms_error:.4g} {s.unit}, final error "
                     f"{s.final_error:.3g} {s.unit}")
        if s.disturbance_deviation is not None:
            lines.append(f"  largest deviation after the disturbance {s.disturbance_deviation:.4g}"
                         f" {s.unit}")
    return lines


# --------------------------------------------------------------------------- output


def write_csv(result: SimulationResult, path: str | os.PathLike[str]) -> None:
    """One row per sample: t, then q, qd, u, q_ref, disturbance per joint."""
    names = result.joint_names
    cols = ["t"] + [f"{p}_{n}" for p in ("q", "qd", "u", "q_ref", "disturbance") for n in names]
    data = np.column_stack([result.t, result.q, result.qd, result.u, result.q_ref,
                            result.disturbance])
    atomic_write(path, lambda fh: np.savetxt(fh, data, delimiter=",", header=",".join(cols),
                                              comments="", fmt="%.10g"))


def plot(result: SimulationResult, path: str | os.PathLike[str], title: str = "") -> None:
    """Per joint: q and q_ref, the error, and the effort with its limits; the
    disturbance windows are shaded."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise CtcgenError("plotting needs matplotlib: pip install 'ctcgen[plot]'") from None
    nq = len(result.joint_names)
    fig, axes = plt.subplots(3, nq, figsize=(5.5 * nq, 7.5), sharex=True, squeeze=False)
    sc = result.scenario
    for i, (name, s) in enumerate(zip(result.joint_names, result.summary)):
        ax_q, ax_e, ax_u = axes[:, i]
        ax_q.plot(result.t, result.q_ref[:, i], "--", color="0.4", label="q_ref (reference)")
        ax_q.plot(result.t, result.q[:, i], color="C0", label="q (simulated)")
        ax_q.set_title(f"joint {name}")
        ax_q.set_ylabel(f"position [{s.unit}]")
        ax_q.legend(loc="best", fontsize=8)
        ax_e.plot(result.t, result.q[:, i] - result.q_ref[:, i], color="C3")
        ax_e.axhline(0.0, color="0.6", lw=0.8)
        ax_e.set_ylabel(f"error q - q_ref [{s.unit}]")
        ax_u.plot(result.t, result.u[:, i], color="C2", label="u (applied)")
        if s.effort_limit is not None:
            for sign in (1, -1):
                ax_u.axhline(sign * s.effort_limit, color="C1", ls=":",
                             label="effort limit" if sign == 1 else None)
        ax_u.set_ylabel(f"effort [{'N m' if s.unit == 'rad' else 'N'}]")
        ax_u.set_xlabel("time [s]")
        ax_u.legend(loc="best", fontsize=8)
        for d in sc.disturbances:
            for ax in (ax_q, ax_e, ax_u):
                ax.axvspan(d.start, d.end, color="C4", alpha=0.15,
                           label="disturbance" if ax is ax_q and d is sc.disturbances[0] else None)
        if sc.disturbances:
            ax_q.legend(loc="best", fontsize=8)
        marked = False
        for t_step, measured, _ in s.settling:
            if measured is not None:
                ax_e.axvline(t_step + measured, color="0.3", ls=":", lw=0.8,
                             label=None if marked else "settled to 2 % (measured)")
                marked = True
        if marked:
            ax_e.legend(loc="best", fontsize=8)
    fig.suptitle(title or "computed-torque control: tracking, error and effort")
    fig.tight_layout()
    atomic_write(path, lambda fh: fig.savefig(fh, dpi=110, format=Path(path).suffix[1:] or "png"),
                  binary=True)
    plt.close(fig)


__all__: Sequence[str] = ["simulate", "simulate_reference", "summarize", "plot", "write_csv",
                          "SimulationResult", "JointSummary"]
