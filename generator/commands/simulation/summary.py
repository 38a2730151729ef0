"""What a run is read as: the per-joint summary (settling, overshoot, effort, errors),
its text lines, its JSON (:func:`summary_dict`) and the CSV of the samples; for the
adaptive law, the estimates measured on their physical scale.
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ...core.files import atomic_write

if TYPE_CHECKING:
    from .results import AdaptiveResult, SimulationResult


@dataclass(frozen=True)
class StepResponse:
    """The response to one step of a joint's reference, measured from the step until the
    next step of that joint, the start of a disturbance, or the end of the run."""

    t_step: float  # s
    before: float  # q_ref before the step
    after: float  # q_ref after it
    t_end: float  # s: end of the measuring window
    ended_by: str  # "end" (of the run) | "step" | "disturbance"
    settling_time: float | None  # s after t_step; None: still outside the band at t_end
    overshoot: float  # % of the step size
    error_at_end: float  # |q - q_ref| at the last sample of the window

    @property
    def size(self) -> float:
        return abs(self.after - self.before)


@dataclass(frozen=True)
class JointSummary:
    """What a reader of the note looks at, for one joint."""

    name: str
    unit: str
    requested_t_s: float
    peak_effort: float
    effort_limit: float | None
    time_saturated: float  # s at or over the effort limit (clamped there if saturation is on)
    rms_error: float
    disturbance_deviation: float | None  # max |e| from a disturbance's start to the next step
    final_error: float
    threshold: float  # the settling band, a fraction of each step (controller.threshold)
    steps: tuple[StepResponse, ...]  # each step's response, in full

    @property
    def settling(self) -> tuple[tuple[float, float | None, float], ...]:
        """(step time, measured T_s or None, overshoot %) per step: ``steps`` in short."""
        return tuple((st.t_step, st.settling_time, st.overshoot) for st in self.steps)


def with_summary(result: SimulationResult, manifest: dict[str, Any]) -> SimulationResult:
    import dataclasses

    return dataclasses.replace(result, summary=tuple(summarize(result, manifest)))


def _step_windows(result: SimulationResult, i: int) -> list[tuple[float, float, float, float, str]]:
    """Joint ``i``'s steps within the run as (t_step, before, after, cut, ended_by): a
    step's response is measured until the next step of the joint, the start of a
    disturbance (on any joint: they are coupled) or the end of the run."""
    sc, t = result.scenario, result.t
    events = sorted(ev for tr in sc.trajectories if tr.joint == i for ev in tr.events(sc.q0[i]))
    cuts = sorted({(ev[0], "step") for ev in events}
                  | {(d.start, "disturbance") for d in sc.disturbances if d.start <= t[-1]}
                  | {(t[-1] + sc.dt / 2, "end")})
    out = []
    for t_step, before, after in events:
        if t_step > t[-1]:
            continue  # the step lies beyond the horizon
        cut, ended_by = min((c for c in cuts if c[0] > t_step), key=lambda c: c[0])
        out.append((t_step, before, after, cut, ended_by))
    return out


def summarize(result: SimulationResult, manifest: dict[str, Any]) -> list[JointSummary]:
    """Per joint: measured settling time and overshoot after each step, peak effort,
    time at the effort limit, RMS tracking error, deviation under disturbance."""
    sc = result.scenario
    threshold = manifest["controller"]["threshold"]
    t = result.t
    e = result.q - result.q_ref
    out = []
    for i, joint in enumerate(manifest["joints"]):
        steps = []
        for t_step, before, after, cut, ended_by in _step_windows(result, i):
            size = abs(after - before)
            window = (t >= t_step - 1e-12) & (t < cut - 1e-12)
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
            steps.append(StepResponse(t_step, before, after, min(cut, float(t[-1])), ended_by,
                                      measured, 100.0 * overshoot / size, float(abs(ew[-1]))))
        limit = joint.get("effort")
        at_limit = np.abs(result.u[:, i]) >= (limit * (1 - 1e-9) if limit else np.inf)
        deviation = None
        if sc.disturbances:
            events = [ev for tr in sc.trajectories if tr.joint == i
                      for ev in tr.events(sc.q0[i])]
            mask = np.zeros_like(t, dtype=bool)
            for d in sc.disturbances:
                later = [ev[0] for ev in events if ev[0] > d.start]
                end = min(later) if later else t[-1] + sc.dt
                mask |= (t >= d.start) & (t < end)
            deviation = float(np.max(np.abs(e[mask, i]))) if mask.any() else None
        out.append(JointSummary(
            name=joint["name"], unit=joint["unit"],
            requested_t_s=manifest["controller"]["settling_time"][i],
            peak_effort=float(np.max(np.abs(result.u[:, i]))),
            effort_limit=limit, time_saturated=float(np.count_nonzero(at_limit[:-1]) * sc.dt),
            rms_error=float(np.sqrt(np.mean(e[:, i] ** 2))), disturbance_deviation=deviation,
            final_error=float(abs(e[-1, i])), threshold=threshold, steps=tuple(steps)))
    return out


def percent(fraction: float) -> str:
    return f"{100 * fraction:.3g} %"


def _effort_line(s: JointSummary, saturation: bool) -> str:
    """Peak effort, and the limit only as far as it was reached."""
    peak = f"peak effort {s.peak_effort:.4g}"
    if s.effort_limit is None:
        return f"  {peak} (no effort limit given)"
    if s.time_saturated > 0:
        where = "at the limit (clamped)" if saturation else "over the limit"
        return f"  {peak} (limit {s.effort_limit:g}), {where} for {s.time_saturated:.3f} s"
    if s.peak_effort < s.effort_limit * (1 - 1e-9):
        return (f"  {peak}, within the limit {s.effort_limit:g} "
                f"({percent(s.peak_effort / s.effort_limit)} of it)")
    return f"  {peak} (limit {s.effort_limit:g}), reached at the last sample only"


def _step_line(st: StepResponse, threshold: float, unit: str) -> str:
    head = f"  step at {st.t_step:g} s"
    band = percent(threshold)
    if st.settling_time is not None:
        return (f"{head}: settled to {band} in {st.settling_time:.3f} s, "
                f"overshoot {st.overshoot:.2f} %")
    error = f"error {st.error_at_end:.3g} {unit}"
    share = f"{percent(st.error_at_end / st.size)} of the step"
    if st.ended_by == "end":
        return f"{head}: did not settle to {band} within the run ({error} at the end, {share})"
    what = "next step" if st.ended_by == "step" else "disturbance"
    return (f"{head}: did not settle to {band} before the {what} at {st.t_end:g} s "
            f"({error} then, {share})")


def summary_lines(result: SimulationResult) -> list[str]:
    """The summary as printed by ``ctcgen simulate``."""
    sc = result.scenario
    lines = [f"simulated {sc.horizon:g} s: {sc.n_steps} steps of {sc.dt:g} s ({sc.integrator}), "
             + ("continuous control" if sc.control_every == 0 else
                f"control at {1 / (sc.control_every * sc.dt):g} Hz")
             + (", effort saturation on" if sc.saturation else "")
             + ("" if sc.plant.is_model else ", plant differs from the model")
             + ("" if result.law == "computed_torque" else f", {result.law} law")
             + (f", plant: {result.plant}" if result.plant else "")
             + (f"; {result.wall_time * 1e3:.1f} ms" if result.wall_time else "")]
    lines.extend(_robust_lines(result))
    for s in result.summary:
        lines.append(f"joint {s.name} [{s.unit}]: requested settling time {s.requested_t_s:g} s")
        lines.extend(_step_line(st, s.threshold, s.unit) for st in s.steps)
        lines.append(_effort_line(s, sc.saturation))
        lines.append(f"  RMS tracking error {s.rms_error:.4g} {s.unit}, final error "
                     f"{s.final_error:.3g} {s.unit}")
        if s.disturbance_deviation is not None:
            lines.append(f"  largest deviation after the disturbance {s.disturbance_deviation:.4g}"
                         f" {s.unit}")
    return lines


def _robust_lines(result: SimulationResult) -> list[str]:
    """The robust law's constants, its predicted ultimate bound and the measured error."""
    r = result.robust
    if r is None:
        return []
    lines = [f"robust law: rho = ({r.alpha:.4g} |a|_M + {r.phi0:.4g} + {r.phi1:.4g} |qd|_M + "
             f"{r.phi2:.4g} |qd|_M^2) / (1 - {r.alpha:.4g}), boundary layer {r.epsilon:.4g} "
             "(in |w|_M^-1)"]
    measured = result.settled_weighted_error()
    b = result.bound
    if b is None:
        lines.append("  no predicted ultimate bound: rho grows too fast with the error for "
                     "this boundary layer (narrow it, or lengthen the settling times)")
    else:
        per_joint = ", ".join(f"{name} {e:.3g} {s.unit}" for name, e, s in
                              zip(result.joint_names, b.error(), result.summary))
        lines.append(f"  predicted ultimate bound |(w0 e, e')| <= {b.z:.4g} (continuous "
                     f"control; |e| <= {per_joint})")
    if measured is not None:
        verdict = "" if b is None else (" (within the bound)" if measured <= b.z else
                                         " (BEYOND the bound)")
        lines.append(f"  largest |(w0 e, e')| over the second half of the run "
                     f"{measured:.4g}{verdict}")
    return lines


def comparison_lines(results: Sequence[SimulationResult]) -> list[str]:
    """Several laws on one scenario, side by side: per joint the settling time of each
    step, the RMS and final error and the peak effort, then |(w0 e, e')| over the second
    half of the run against the robust law's predicted ultimate bound."""
    laws = [r.name for r in results]
    width = max(12, *(len(law) for law in laws))
    label = 38

    def row(name: str, cells: Sequence[str]) -> str:
        return f"  {name:<{label}}" + "".join(f"{c:>{width + 2}}" for c in cells)

    lines = ["compared: " + ", ".join(laws), row("", laws)]
    first = results[0]
    for i, name in enumerate(first.joint_names):
        unit = first.summary[i].unit
        lines.append(f"joint {name} [{unit}]")
        for k, st in enumerate(first.summary[i].steps):
            cells = []
            for r in results:
                t_s = r.summary[i].steps[k].settling_time
                cells.append("not settled" if t_s is None else f"{t_s:.3f} s")
            lines.append(row(f"step at {st.t_step:g} s: settled to "
                             f"{percent(first.summary[i].threshold)} in", cells))
        lines.append(row("RMS tracking error", [f"{r.summary[i].rms_error:.4g}" for r in results]))
        lines.append(row("final error", [f"{r.summary[i].final_error:.3g}" for r in results]))
        lines.append(row("peak effort", [f"{r.summary[i].peak_effort:.4g}" for r in results]))
    measured = [r.settled_weighted_error() for r in results]
    lines.append(row("|(w0 e, e')|, max over the 2nd half",
                     ["-" if m is None else f"{m:.4g}" for m in measured]))
    for r in results:
        if r.bound is not None:
            over = [law for law, m in zip(laws, measured) if m is not None and m > r.bound.z]
            lines.append(f"  {r.name}'s predicted ultimate bound {r.bound.z:.4g}: "
                         + (f"exceeded by {', '.join(over)}" if over else
                            "every law stays within it"))
    return lines


#: The version of the layout that :func:`summary_dict` writes; raised when a key
#: changes meaning or goes away (new keys may be added without raising it).
SUMMARY_FORMAT = 1


def _finite(x: float | None) -> float | None:
    """JSON has no inf or NaN: a diverged number is written as null."""
    return float(x) if x is not None and math.isfinite(x) else None


def summary_dict(result: SimulationResult, **run: Any) -> dict[str, Any]:
    """The summary's numbers as plain JSON-ready data (SI units, times in s, overshoot
    and percentages in %); ``run`` adds entries to the ``run`` block (robot, files)."""
    from ... import __version__

    sc = result.scenario
    info: dict[str, Any] = {
        "horizon": sc.horizon, "dt": sc.dt, "n_steps": sc.n_steps, "integrator": sc.integrator,
        "control_rate": None if sc.control_every == 0 else 1 / (sc.control_every * sc.dt),
        "saturation": sc.saturation, "plant_is_model": sc.plant.is_model,
        "scenario": sc.source, "wall_time": result.wall_time, "law": result.law,
        "plant": result.plant or "ctcgen",
        "disturbances": [{"joint": result.joint_names[d.joint], "start": d.start, "end": d.end,
                          "effort": d.effort} for d in sc.disturbances], **run}
    joints = []
    for s in result.summary:
        joints.append({
            "name": s.name, "unit": s.unit, "requested_settling_time": s.requested_t_s,
            "threshold": s.threshold,
            "steps": [{"t": st.t_step, "from": st.before, "to": st.after,
                       "settled": st.settling_time is not None,
                       "settling_time": _finite(st.settling_time),
                       "overshoot_percent": _finite(st.overshoot),
                       "window_end": st.t_end, "window_ended_by": st.ended_by,
                       "error_at_window_end": _finite(st.error_at_end)} for st in s.steps],
            "peak_effort": _finite(s.peak_effort), "effort_limit": s.effort_limit,
            "time_at_limit": s.time_saturated,
            "rms_error": _finite(s.rms_error), "final_error": _finite(s.final_error),
            "disturbance_deviation": _finite(s.disturbance_deviation),
        })
    out = {"format": SUMMARY_FORMAT, "ctcgen": __version__, "run": info, "joints": joints}
    if result.robust is not None:
        r, b = result.robust, result.bound
        out["robust"] = {
            **{f: getattr(r, f) for f in r.FIELDS},
            "ultimate_bound": None if b is None else b.z,
            "error_bounds": None if b is None else [float(x) for x in b.error()],
            "largest_weighted_error_second_half": _finite(result.settled_weighted_error())}
    return out


def write_comparison_json(results: Sequence[SimulationResult], path: str | os.PathLike[str],
                          **run: Any) -> None:
    """Several laws' summaries: ``{"format", "ctcgen", "laws": [summary_dict, ...]}``."""
    import json

    from ... import __version__

    data = {"format": SUMMARY_FORMAT, "ctcgen": __version__,
            "laws": [summary_dict(r, **run) for r in results]}
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=2, allow_nan=False) + "\n"))


def write_json(result: SimulationResult, path: str | os.PathLike[str], **run: Any) -> None:
    """Write :func:`summary_dict` to ``path`` (atomically)."""
    import json

    data = summary_dict(result, **run)
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=2, allow_nan=False) + "\n"))


#: The columns of :func:`write_csv` after ``t``, each once per joint (``q_<joint>``, ...).
CSV_COLUMNS = ("q", "qd", "qdd", "u", "q_ref", "disturbance")


def write_csv(result: SimulationResult, path: str | os.PathLike[str]) -> None:
    """One row per sample, with a header: ``t``, then per joint ``q_<joint>``,
    ``qd_<joint>``, ``qdd_<joint>`` (the plant's acceleration), ``u_<joint>`` (the
    controller's effort, disturbance excluded), ``q_ref_<joint>``,
    ``disturbance_<joint>``; SI units, every number to 17 significant digits (read back,
    it is the same double). The first columns are the LOG.csv format that
    identification reads (docs/identification.md). A result without ``qdd`` (made by
    hand) is written without its columns; a failed run's NaN samples as ``nan``."""
    names = result.joint_names
    given = [("q", result.q), ("qd", result.qd), ("qdd", result.qdd), ("u", result.u),
             ("q_ref", result.q_ref), ("disturbance", result.disturbance)]
    parts = [(p, a) for p, a in given if a is not None]
    cols = ["t"] + [f"{p}_{n}" for p, _ in parts for n in names]
    data = np.column_stack([result.t] + [a for _, a in parts])
    atomic_write(path, lambda fh: np.savetxt(fh, data, delimiter=",", header=",".join(cols),
                                              comments="", fmt="%.17g"))


def estimate_lines(result: AdaptiveResult) -> list[str]:
    """The summary lines of the estimates: the largest error relative to the plant's
    base parameters at the start and at the end (with the parameter), or, with the plant
    unknown, the largest change."""
    if result.pi_hat is None or len(result.pi_hat) == 0:
        return []
    first, last = result.pi_hat[0], result.pi_hat[-1]
    nb = len(first)
    if result.pi_plant is None:
        k = int(np.argmax(np.abs(last - first)))
        return [f"estimates ({nb} base parameters): largest change {last[k] - first[k]:.4g} "
                f"({result.base_names[k] if result.base_names else k})"]
    errors = estimate_errors(result)
    e0, e1 = errors[0], errors[-1]
    k = int(np.argmax(e1))
    name = result.base_names[k] if result.base_names else str(k)
    return [f"estimates ({nb} base parameters) against the plant's: largest relative error "
            f"{np.max(e0):.3g} at the start, {e1[k]:.3g} at the end ({name})"]


#: The floor of :func:`estimate_scale`: a base parameter is measured on at least the
#: magnitude at which its effect on the efforts is this fraction of the largest
#: parameter's (so that one that is 0, or roundoff, is measured on the others' scale).
ESTIMATE_FLOOR = 1e-2


def estimate_scale(reference: np.ndarray, sensitivity: np.ndarray | None = None
                   ) -> np.ndarray:
    """(nb,) the magnitude each base parameter's estimate is measured on:
    ``max(|pi_b|, floor_b)`` with ``pi`` = ``reference`` (the plant's base parameters,
    else the initial estimates).

    The floor is physical: with g_b = ``sensitivity`` (the mean squared effort per unit
    of pi_b over the joint range in the metric of M^-1, (Y_b^T M^-1 Y_b)_bb: the
    manifest's ``adaptive.sensitivity``), sqrt(g_b) |pi_b| is the size of parameter b's effect on
    the efforts, in the same unit for every parameter (pi_b are in kg, kg m, kg m^2,
    N m s/rad, ...: their magnitudes are not comparable, their effects are). floor_b is
    the value whose effect is ESTIMATE_FLOOR x the largest effect, ``ESTIMATE_FLOOR max_c
    (sqrt(g_c) |pi_c|) / sqrt(g_b)``. Without a sensitivity (or where g_b is 0) it is
    ESTIMATE_FLOOR x the largest |pi_c|. A value of roundoff size (1e-19 from the base
    map) is then measured on this floor, not on itself."""
    ref = np.abs(np.asarray(reference, dtype=float))
    tiny = np.finfo(float).tiny
    plain = ESTIMATE_FLOOR * max(float(np.max(ref, initial=0.0)), tiny)
    floor = np.full(ref.shape, plain)
    if sensitivity is not None:
        root = np.sqrt(np.maximum(np.asarray(sensitivity, dtype=float), 0.0))
        effect = float(np.max(root * ref, initial=0.0))
        live = root > 0
        if effect > 0:
            floor[live] = ESTIMATE_FLOOR * effect / root[live]
    return np.maximum(ref, floor)


def estimate_errors(result: AdaptiveResult) -> np.ndarray:
    """(n+1, nb): |pi_hat - pi_plant| / :func:`estimate_scale` (of pi_plant and the
    result's sensitivity)."""
    if result.pi_hat is None or result.pi_plant is None:
        raise ValueError("estimate_errors: the result has no estimates or no plant parameters")
    return np.abs(result.pi_hat - result.pi_plant) / estimate_scale(result.pi_plant,
                                                                    result.sensitivity)


def estimate_changes(result: AdaptiveResult) -> np.ndarray:
    """(n+1, nb): (pi_hat - pi_hat(0)) / :func:`estimate_scale` (of pi_plant where it
    is known, else of pi_hat(0)): how far each estimate moved, on its own scale."""
    if result.pi_hat is None:
        raise ValueError("estimate_changes: the result has no estimates")
    ref = result.pi_plant if result.pi_plant is not None else result.pi_hat[0]
    return (result.pi_hat - result.pi_hat[0]) / estimate_scale(ref, result.sensitivity)
