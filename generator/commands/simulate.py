"""Closed-loop simulation: a scenario on a compiled kernel (the fast C loop) or on
the symbolic reference (SciPy ``solve_ivp``), a per-joint summary, plot and CSV.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.gains import Gains, Robust, UltimateBound, ultimate_bound
from ..control.rates import damping as damping_of
from ..core.errors import CtcgenError, SimulationDiverged
from ..core.files import atomic_write
from ..core.progress import Progress
from ..description.loader import load_description
from ..description.robot import RobotDescription
from .scenario import Scenario, default_scenario, load_scenario, plant_description

#: The C loop runs in chunks of about this many seconds, so that progress can be shown.
CHUNK_SECONDS = 0.2
#: A progress bar appears when a run is predicted to take longer than this [s].
PROGRESS_AFTER = 1.0
#: C status codes of NAME_simulate that a blow-up produces (NAME_ERR_SINGULAR: the
#: forward dynamics met a non-finite state; NAME_ERR_DIVERGED: the state left its bound).
SINGULAR, DIVERGED = 1, 4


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


@dataclass(frozen=True)
class SimulationResult:
    """Arrays of one run: t (n+1,), the rest (n+1, nq).

    ``u`` is the controller's effort applied from each sample on (the disturbance
    excluded); the plant is driven by ``u + disturbance``. ``qdd`` is the plant's
    acceleration at each sample, its forward dynamics at (q, qd, u + disturbance) (NaN
    where the state is not finite; None for a result made without it). ``law`` is the
    control law, ``gains`` its gains; for the robust law ``robust`` holds its constants
    and ``bound`` its predicted ultimate bound (None if there is none).
    """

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
    qdd: np.ndarray | None = None
    law: str = "computed_torque"
    gains: Gains | None = None
    robust: Robust | None = None
    bound: UltimateBound | None = None

    def summary_lines(self) -> list[str]:
        return summary_lines(self)

    def weighted_error(self) -> np.ndarray | None:
        """|z| per sample, z = (w0_i e_i, e'_i) over the joints (w0 = sqrt(kp)), the error
        the robust law's ultimate bound is stated in; None without gains."""
        if self.gains is None:
            return None
        w0 = np.sqrt(np.asarray(self.gains.kp, dtype=float))
        e, ed = self.q - self.q_ref, self.qd - self.qd_ref
        return np.asarray(np.sqrt(np.sum((w0 * e) ** 2 + ed ** 2, axis=1)))

    def settled_weighted_error(self) -> float | None:
        """The largest :meth:`weighted_error` over the second half of the run (after the
        transient, where the ultimate bound applies)."""
        z = self.weighted_error()
        if z is None:
            return None
        return float(np.max(z[len(z) // 2:]))


# --------------------------------------------------------------------------- the C loop


def simulate(kernel_or_dir: Any, scenario: Scenario | str | os.PathLike[str] | None = None, *,
             description: RobotDescription | str | os.PathLike[str] | None = None,
             progress: bool = False, plant_dir: str | os.PathLike[str] | None = None,
             law: str | None = None, robust: Robust | None = None) -> SimulationResult:
    """Run ``scenario`` in the generated C loop of a kernel.

    Parameters
    ----------
    kernel_or_dir : Kernel or path
        A loaded kernel or the folder of a build.
    scenario : Scenario, path or None
        None: a step of 0.5 on every joint (see :func:`default_scenario`). Its
        ``integrator: auto`` (the default) becomes ``rk4``, or ``implicit`` where the
        plant's joint damping is too stiff for RK4 at its step (see
        :meth:`ctcgen.control.rates.Damping.choose_integrator`); the result's scenario says which.
        Gains: the scenario's ``settling_time`` if it has one, else the kernel's defaults.
    description : RobotDescription or path, optional
        The controller's description; needed for plant overrides (default: the
        scenario's ``robot``, else the source recorded in the kernel's manifest).
    progress : bool
        Report on stderr what takes more than a second: the build of a differing plant
        (its stages), and a progress bar while the run takes more than a second.
    plant_dir : path, optional
        Where to build a differing plant (default: next to the kernel's folder).
    law : str, optional
        The control law (``computed_torque``, ``robust`` or ``adaptive``,
        :data:`ctcgen.core.codes.LAWS`); default the scenario's ``controller: {law: ...}``.
        ``adaptive`` runs :func:`simulate_adaptive` (its result has the estimates).
    robust : Robust, optional
        The robust law's constants; default the kernel's (``robust_default``), with the
        scenario's ``boundary_layer`` as epsilon when it gives one.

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
    if (law or scenario.law) == "adaptive":  # its own loop, with the estimates
        return simulate_adaptive(kernel, scenario, description=desc, plant_dir=plant_dir,
                                 progress=progress)
    plant = None
    if not scenario.plant.is_model:
        if desc is None:
            _need_description(kernel)
        plant = build_plant(desc, scenario, kernel, plant_dir,  # type: ignore[arg-type]
                            progress=Progress(quiet=not progress))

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
    law = law or scenario.law
    from .scenario import law_problem

    problem = law_problem(law)
    if problem is not None:
        raise CtcgenError(f"simulate: {problem}")
    constants = None
    if law == "robust":
        constants = robust
        if constants is None:
            constants = kernel.robust_default()
            if scenario.boundary_layer is not None:
                constants = constants.replace(epsilon=scenario.boundary_layer)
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
                t0=k * scenario.dt, law=law, robust=constants)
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
    qdd = plant_acceleration(simulated.forward_dynamics, q, qd, u + dist)
    bound = None
    if constants is not None:
        bound = ultimate_bound(gains.kp, gains.kv, constants,
                               float(np.max(np.linalg.norm(qdd_ref, axis=1))),
                               float(np.max(np.linalg.norm(qd_ref, axis=1))),
                               mass_max=float(kernel.manifest["robust"]["mass_range"][1]))
    result = SimulationResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, kernel.joint_names,
                              scenario, wall_time=wall, qdd=qdd, law=law, gains=gains,
                              robust=constants, bound=bound)
    return _with_summary(result, _with_settling_time(kernel.manifest, scenario))


def simulate_laws(kernel_or_dir: Any, scenario: Scenario | str | os.PathLike[str] | None,
                  laws: Sequence[str], **options: Any) -> list[SimulationResult]:
    """:func:`simulate` once per law of ``laws``, on the same plant and scenario (the
    plant is built once); ``options`` as for :func:`simulate`."""
    from ctcgen.bindings.kernel import Kernel, load_kernel

    kernel = kernel_or_dir if isinstance(kernel_or_dir, Kernel) else load_kernel(kernel_or_dir)
    desc = _description(kernel, scenario, options.pop("description", None))
    if scenario is not None and not isinstance(scenario, Scenario):
        if desc is None:
            _need_description(kernel)
        scenario = load_scenario(scenario, desc)  # type: ignore[arg-type]
    return [simulate(kernel, scenario, description=desc, law=law, **options) for law in laws]


def estimates_path(path: str | os.PathLike[str]) -> Path:
    """Where ``ctcgen simulate --plot PATH`` writes an adaptive run's estimates:
    PATH's stem + ``_estimates``, same suffix."""
    p = Path(path)
    return p.with_name(f"{p.stem}_estimates{p.suffix}")


@dataclass(frozen=True)
class AdaptiveResult(SimulationResult):
    """A run of the adaptive law: a :class:`SimulationResult` plus the estimates of the
    base parameters, ``pi_hat`` (n+1, nb), their names ``base_names``, and the simulated
    plant's base parameters ``pi_plant`` (nb,) (the model's base map applied to the
    plant's pi; None when the plant's description is not known). ``sensitivity`` (nb,)
    is the build's g_b (``manifest.json`` ``adaptive.sensitivity``: the mean squared
    effort per unit of pi_b, :mod:`ctcgen.control.adaptive`), which :func:`estimate_scale` reads;
    None where the build has none."""

    pi_hat: np.ndarray | None = None
    base_names: tuple[str, ...] = ()
    pi_plant: np.ndarray | None = None
    sensitivity: np.ndarray | None = None

    def summary_lines(self) -> list[str]:
        return summary_lines(self) + estimate_lines(self)


#: Samples of the reference per second for ``controller: {gamma: reference}``.
GAMMA_SAMPLES_PER_S = 100


def _along_reference(kernel: Any, scenario: Scenario, adaptive: Any) -> Any:
    """``adaptive`` with Gamma scaled on the scenario's reference (sampled at
    :data:`GAMMA_SAMPLES_PER_S`): :func:`ctcgen.control.adaptive.along_reference`."""
    from ..control.adaptive import ADAPTATION, along_reference

    q_ref, qd_ref, qdd_ref = scenario.reference(kernel.nq)
    every = slice(0, None, max(1, round(1.0 / (GAMMA_SAMPLES_PER_S * scenario.dt))))
    Y = kernel.base_regressor_sl(q_ref[every], qd_ref[every], qd_ref[every], qdd_ref[every])
    alpha = ADAPTATION if scenario.adaptation is None else scenario.adaptation
    return along_reference(adaptive, Y, alpha)


def simulate_adaptive(kernel_or_dir: Any,
                      scenario: Scenario | str | os.PathLike[str] | None = None, *,
                      description: RobotDescription | str | os.PathLike[str] | None = None,
                      adaptive: Any = None, pi_hat0: Any = None,
                      plant_dir: str | os.PathLike[str] | None = None,
                      progress: bool = False) -> AdaptiveResult:
    """Run ``scenario`` with the Slotine-Li adaptive law in the generated C loop
    (``NAME_simulate_adaptive``); arguments as :func:`simulate`.

    ``adaptive``: the law's settings (default: the kernel's
    :meth:`~ctcgen.bindings.kernel.Kernel.adaptive_settings` for the scenario's settling
    times and ``controller: {adaptation: ..., leakage: ..., gamma: ...}``); ``pi_hat0``
    (nb,): the initial
    estimates (default: the model's base parameters, ``NAME_DEFAULT_BASE_PARAMS``). In
    continuous control with RK4 the estimates are integrated with the state; otherwise
    they are updated at each control update (see the C function). ``progress``: the
    plant's build and, after a second, how long the run has taken, on stderr."""
    from ctcgen.bindings.kernel import Kernel, KernelError, load_kernel

    from ..control.gains import Gains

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
    base = kernel.base_parameters
    pi_plant = None if base is None else base.to_base(kernel.default_params)
    report = Progress(quiet=not progress)
    if not scenario.plant.is_model:
        if desc is None:
            _need_description(kernel)
        plant = build_plant(desc, scenario, kernel, plant_dir,  # type: ignore[arg-type]
                            progress=report)
        pi_plant = None if base is None else base.to_base(plant.default_params)
    simulated = plant if plant is not None else kernel
    plant_damping = damping_of(simulated.manifest, simulated.mass_matrix)
    if scenario.integrator == "auto":
        scenario = dataclasses.replace(scenario,
                                       integrator=plant_damping.choose_integrator(scenario.dt))
    if adaptive is None:
        adaptive = kernel.adaptive_settings(scenario.settling_time, scenario.adaptation,
                                            scenario.leakage)
        if scenario.gamma == "reference":
            adaptive = _along_reference(kernel, scenario, adaptive)
    p0 = np.asarray(pi_hat0 if pi_hat0 is not None else
                    kernel.base_parameters.to_base(kernel.default_params), dtype=float)
    q_ref, qd_ref, qdd_ref = scenario.reference(kernel.nq)
    dist = scenario.disturbance(kernel.nq)
    start = time.perf_counter()
    lam = np.asarray(adaptive.lam, dtype=float)
    try:
        # one C call (pi_hat is part of the state): no bar, a line every few seconds
        with report.ticking(
                f"simulate: adaptive law, {scenario.n_steps} steps", every=10.0,
                first=PROGRESS_AFTER):
            t, q, qd, u, pi_hat = kernel.simulate_adaptive(
                adaptive, np.array(scenario.q0, dtype=float),
                np.array(scenario.qd0, dtype=float), p0, q_ref, qd_ref, qdd_ref, dist,
                dt=scenario.dt, control_every=scenario.control_every,
                integrator=scenario.integrator, saturate=scenario.saturation, plant=plant)
    except KernelError as exc:
        if exc.code in (DIVERGED, SINGULAR) and exc.samples is not None:
            # the error loop of the adaptive law is critically damped at lam: the plain
            # law's kv = 2 lam, for the diagnosis
            raise _diverged(exc.samples[:4], scenario, plant_damping,
                            Gains(kp=lam * lam, kv=2 * lam)) from None
        raise
    wall = time.perf_counter() - start
    qdd = plant_acceleration(simulated.forward_dynamics, q, qd, u + dist)
    g = (kernel.manifest.get("adaptive") or {}).get("sensitivity")
    result = AdaptiveResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, kernel.joint_names,
                            scenario, wall_time=wall, qdd=qdd, law="adaptive", pi_hat=pi_hat,
                            base_names=() if base is None else base.base_names,
                            pi_plant=pi_plant,
                            sensitivity=None if g is None else np.asarray(g, dtype=float))
    return _with_summary(result, _with_settling_time(kernel.manifest, scenario))  # type: ignore[return-value]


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
    of pi_b over the joint range, divided by the joints' inertia: the manifest's
    ``adaptive.sensitivity``), sqrt(g_b) |pi_b| is the size of parameter b's effect on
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


def estimates_figure(result: AdaptiveResult, title: str = "") -> Any:
    """The estimates of an adaptive run as a matplotlib Figure, each on its own scale
    (:func:`estimate_scale`): how far each moved, :func:`estimate_changes`, and, when the
    plant is known, each relative error :func:`estimate_errors` on a log scale. Axes
    labels ``estimates`` and ``estimate errors``.

    Up to :data:`ESTIMATE_LEGEND` base parameters: a line each, labelled with its name.
    Beyond, each panel shows the spread over all of them (gids ``range``: min to max,
    ``band``: the 10th to the 90th percentile, and the ``median`` line) and the
    :data:`ESTIMATE_NAMED` parameters largest at the end as lines labelled with their
    names (the largest change, or the largest error)."""
    if result.pi_hat is None:
        raise ValueError("estimates_figure() needs the result of simulate_adaptive")
    Figure = _figure_class()
    rows = 1 if result.pi_plant is None else 2
    fig = Figure(figsize=(8.0, 2.6 * rows + 1.0), dpi=PLOT_DPI)
    axes = [fig.add_subplot(rows, 1, r + 1) for r in range(rows)]
    t = result.t
    nb = result.pi_hat.shape[1]
    names = result.base_names or tuple(f"b{k}" for k in range(nb))
    many = nb > ESTIMATE_LEGEND

    def panel(ax: Any, values: np.ndarray, log: bool) -> None:
        if log:
            ax.set_yscale("log")
            values = np.maximum(values, ESTIMATE_PLOT_FLOOR)
        if not many:
            for k, name in enumerate(names):
                ax.plot(t, values[:, k], lw=1.0, label=name)
            return
        lo, p10, med, p90, hi = np.percentile(values, [0, 10, 50, 90, 100], axis=1)
        ax.fill_between(t, lo, hi, color="C0", alpha=0.12, lw=0, gid="range",
                        label=f"all {nb}: min to max")
        ax.fill_between(t, p10, p90, color="C0", alpha=0.3, lw=0, gid="band",
                        label="10th to 90th percentile")
        ax.plot(t, med, color="C0", lw=1.4, label="median", gid="median")
        worst = np.argsort(-np.abs(values[-1]), kind="stable")[:ESTIMATE_NAMED]
        for c, k in enumerate(worst):
            ax.plot(t, values[:, k], lw=1.0, color=f"C{c + 1}", label=names[k])
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)

    if many:  # the legends beside the panels, not over the curves
        fig.set_size_inches(10.0, fig.get_size_inches()[1])
        fig.subplots_adjust(right=0.75)
    ax = axes[0]
    ax.set_label("estimates")
    panel(ax, estimate_changes(result), log=False)
    ax.set_ylabel("(pi_hat - pi_hat(0)) / scale", fontsize=9)
    ax.grid(True, color="0.92", lw=0.6)
    if rows == 2:
        ax_e = axes[1]
        ax_e.set_label("estimate errors")
        panel(ax_e, estimate_errors(result), log=True)
        ax_e.set_ylabel("|pi_hat - pi_plant| / scale", fontsize=9)
        ax_e.grid(True, color="0.92", lw=0.6)
    axes[-1].set_xlabel("time [s]")
    for a in axes:
        a.set_xlim(t[0], t[-1])
    if not many:
        axes[0].legend(fontsize=7, ncols=min(4, nb), loc="best", frameon=False)
    what = "largest at the end named" if many else "each"
    fig.suptitle(title or f"adaptive law: estimates of the {nb} base parameters",
                 fontsize=11)
    fig.text(0.5, 0.925, f"scale: max(|pi_b|, the value whose effect on the efforts is "
             f"{ESTIMATE_FLOOR:g} x the largest parameter's); {what}", ha="center",
             fontsize=7, color="0.35")
    return fig


#: :func:`estimates_figure` names the parameters in a legend up to this many; beyond, it
#: draws their spread and names the ESTIMATE_NAMED largest at the end.
ESTIMATE_LEGEND = 16
ESTIMATE_NAMED = 5
#: The error panel's log scale starts here (an error crossing zero would dive to 1e-16).
ESTIMATE_PLOT_FLOOR = 1e-6


def plot_estimates(result: AdaptiveResult, path: str | os.PathLike[str], title: str = "") -> None:
    """Write :func:`estimates_figure` to ``path`` (format from the suffix)."""
    fig = estimates_figure(result, title)
    atomic_write(path, lambda fh: fig.savefig(fh, format=Path(path).suffix[1:] or "png"),
                 binary=True)


def plant_acceleration(forward_dynamics: Any, q: np.ndarray, qd: np.ndarray,
                       effort: np.ndarray) -> np.ndarray:
    """qdd (n, nq) = ``forward_dynamics(q, qd, effort)`` in one batch over the rows whose
    q, qd and effort are finite; NaN in the others (the tail of a run that failed).

    With ``effort`` = u + disturbance of the samples this is the plant's acceleration at
    each sample: exact for the zero-order hold, since u[k] is applied from sample k on
    (it is the first RK4 stage of the step from k, bitwise)."""
    qdd = np.full(np.shape(q), np.nan)
    ok = np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1) & \
        np.isfinite(effort).all(axis=1)
    if ok.any():
        qdd[ok] = forward_dynamics(q[ok], qd[ok], effort[ok])
    return qdd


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
    from ..control.rates import STABLE_X

    if damping.stiffest * scenario.dt <= STABLE_X[scenario.integrator] or len(qd) < 40:
        return False
    early = np.max(np.abs(qd[:len(qd) // 2]))
    late = np.max(np.abs(qd[-(len(qd) // 20):]))
    return bool(late > GROWTH * max(early, 1e-300))


def _diverged(samples: tuple[np.ndarray, ...], scenario: Scenario, damping: Any,
              gains: Any, growing: bool = False) -> SimulationDiverged:
    """The error of a run that blew up: where, which joint, its b/m, the options."""
    from ..control.rates import STABLE_X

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
    from ..pipeline.stages import input_paths

    source = input_paths(kernel.out_dir).get("source", kernel.manifest.get("source", ""))
    if source and Path(source).is_file():
        desc = load_description(source)
        if desc.sha256 == kernel.manifest.get("source_sha256"):
            return desc
    return None


def build_plant(desc: RobotDescription, scenario: Scenario, kernel: Any,
                plant_dir: str | os.PathLike[str] | None = None,
                progress: Progress | None = None) -> Any:
    """Build (once, cached by content) the kernel of the scenario's plant; ``progress``
    reports where and the build's stages (a first build takes as long as the model's)."""
    from ..pipeline.stages import build_kernel

    progress = progress or Progress(quiet=True)
    other = load_description(scenario.plant.description) if scenario.plant.description else None
    pdesc = plant_description(desc, scenario.plant, other)
    base = Path(plant_dir) if plant_dir else Path(kernel.out_dir).resolve().parent / ".plants"
    out = base / f"{pdesc.name}-{pdesc.sha256[:12]}"
    progress.say(f"plant     the scenario's plant differs from the model: its build in {out}")
    return build_kernel(pdesc, out, precision=kernel.manifest["real"], progress=progress)


# --------------------------------------------------------------------------- reference


def simulate_reference(desc: RobotDescription, scenario: Scenario,
                       plant: RobotDescription | None = None, *, rtol: float = 1e-11,
                       atol: float = 1e-12) -> SimulationResult:
    """The same closed loop on the symbolic model, integrated by SciPy's ``solve_ivp``
    (DOP853) step by step, with the controller's zero-order hold and the
    reference and disturbance held over each step, as in the C loop. The scenario's law:
    the robust law with constants computed from the description by the reference's own
    route (:func:`ctcgen.control.robust.reference_bounds`; the scenario's ``boundary_layer`` as
    epsilon when it gives one)."""
    from scipy.integrate import solve_ivp

    from ..control.gains import auxiliary_input, gains
    from ..model.dynamics import derive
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
    constants = None
    if scenario.law == "robust":
        from ..control.gains import robust_auxiliary
        from ..control.robust import design, reference_bounds

        b = reference_bounds(desc)  # rounded as the build's (ctcgen.codegen.plan.robust_plan)
        constants = design(desc, None if b is None else b.rounded())
        if scenario.boundary_layer is not None:
            constants = constants.replace(epsilon=scenario.boundary_layer)
    elif scenario.law != "computed_torque":
        raise CtcgenError(f"the reference simulator has no {scenario.law} law")

    def control(x: np.ndarray, v: np.ndarray, k: int) -> np.ndarray:
        if constants is not None:
            a = robust_auxiliary(g.kp, g.kv, constants, ctrl.mass_matrix(x[None])[0], x, v,
                                 q_ref[k], qd_ref[k], qdd_ref[k])
        else:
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
    qdd = plant_acceleration(plant_ref.forward_dynamics, q, qd, u + dist)
    result = SimulationResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, desc.joint_names,
                              scenario, wall_time=time.perf_counter() - start, qdd=qdd,
                              law=scenario.law, gains=g, robust=constants)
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


def _percent(fraction: float) -> str:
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
                f"({_percent(s.peak_effort / s.effort_limit)} of it)")
    return f"  {peak} (limit {s.effort_limit:g}), reached at the last sample only"


def _step_line(st: StepResponse, threshold: float, unit: str) -> str:
    head = f"  step at {st.t_step:g} s"
    band = _percent(threshold)
    if st.settling_time is not None:
        return (f"{head}: settled to {band} in {st.settling_time:.3f} s, "
                f"overshoot {st.overshoot:.2f} %")
    error = f"error {st.error_at_end:.3g} {unit}"
    share = f"{_percent(st.error_at_end / st.size)} of the step"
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
    laws = [r.law for r in results]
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
                             f"{_percent(first.summary[i].threshold)} in", cells))
        lines.append(row("RMS tracking error", [f"{r.summary[i].rms_error:.4g}" for r in results]))
        lines.append(row("final error", [f"{r.summary[i].final_error:.3g}" for r in results]))
        lines.append(row("peak effort", [f"{r.summary[i].peak_effort:.4g}" for r in results]))
    measured = [r.settled_weighted_error() for r in results]
    lines.append(row("|(w0 e, e')|, max over the 2nd half",
                     ["-" if m is None else f"{m:.4g}" for m in measured]))
    for r in results:
        if r.bound is not None:
            over = [law for law, m in zip(laws, measured) if m is not None and m > r.bound.z]
            lines.append(f"  {r.law}'s predicted ultimate bound {r.bound.z:.4g}: "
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
    from .. import __version__

    sc = result.scenario
    info: dict[str, Any] = {
        "horizon": sc.horizon, "dt": sc.dt, "n_steps": sc.n_steps, "integrator": sc.integrator,
        "control_rate": None if sc.control_every == 0 else 1 / (sc.control_every * sc.dt),
        "saturation": sc.saturation, "plant_is_model": sc.plant.is_model,
        "scenario": sc.source, "wall_time": result.wall_time, "law": result.law,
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

    from .. import __version__

    data = {"format": SUMMARY_FORMAT, "ctcgen": __version__,
            "laws": [summary_dict(r, **run) for r in results]}
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=2, allow_nan=False) + "\n"))


def write_json(result: SimulationResult, path: str | os.PathLike[str], **run: Any) -> None:
    """Write :func:`summary_dict` to ``path`` (atomically)."""
    import json

    data = summary_dict(result, **run)
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=2, allow_nan=False) + "\n"))


# --------------------------------------------------------------------------- output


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


#: The figure's grid: joints side by side in at most this many columns.
PLOT_COLUMNS = 4
#: Size of one joint's panel (position, error, effort) [inch] and the resolution:
#: four columns stay within 4 * 4.6 * 110 = 2024 px.
PLOT_PANEL = (4.6, 4.8)
PLOT_DPI = 110
#: After steps, the error axis shows this many times the settling band (at least).
PLOT_ERROR_ZOOM = 5.0


def _figure_class() -> Any:
    """matplotlib's Figure, used without pyplot: no global backend or figure registry
    is touched, nothing needs closing, and savefig renders with Agg."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise CtcgenError("plotting needs matplotlib: pip install 'ctcgen[plot]'") from None
    return Figure


def _note(ax: Any, text: str, color: str) -> None:
    """A small note in an axes' lower left corner (before the first step: mostly free)."""
    ax.text(0.01, 0.04, text, transform=ax.transAxes, ha="left", va="bottom", fontsize=8,
            color=color, zorder=5, bbox={"boxstyle": "round,pad=0.2", "fc": "white",
                                         "ec": "none", "alpha": 0.85})


def _effort_unit(unit: str) -> str:
    return "N m" if unit == "rad" else "N"


#: The colour of each law's curves when laws are compared in one figure.
LAW_COLOURS = ("C0", "C3", "C2", "C4", "C1", "C5")


def figure(result: SimulationResult | Sequence[SimulationResult], title: str = "") -> Any:
    """The figure of a run, as a matplotlib Figure (not saved, not shown; made without
    pyplot, so it needs no closing; in a notebook it displays as it is). Given several
    runs of one scenario (:func:`simulate_laws`), their laws are compared: each law's
    q, error and effort in its own colour (:data:`LAW_COLOURS`) in the same panels.

    One panel per joint, in a grid of at most :data:`PLOT_COLUMNS` columns; each panel
    stacks q with q_ref, the error q - q_ref and the effort u with its limits. After a
    step the settling band (+-threshold x the step, around the reference) is shaded,
    the step time and the measured settling time are marked; a disturbance is shaded on
    the joint it acts on. The axes carry labels ``JOINT:position``, ``JOINT:error`` and
    ``JOINT:effort`` (``Axes.get_label()``); the shaded spans have the gids
    ``disturbance`` and ``settling band``, the vertical lines ``step`` and ``settled``.
    """
    results = [result] if isinstance(result, SimulationResult) else list(result)
    result = results[0]
    if any(len(r.summary) != len(r.joint_names) for r in results):
        raise ValueError("figure() needs a summarized result, as ctcgen.simulate returns")
    compared = len(results) > 1
    Figure = _figure_class()
    sc = result.scenario
    handles = _legend_handles(result, results if compared else None)
    nq = len(result.joint_names)
    rows = -(-nq // PLOT_COLUMNS)
    cols = -(-nq // rows)  # balanced: 5 joints in 3 + 2, not 4 + 1
    legend_cols = min(len(handles), 5 if cols > 1 else 3)
    # Fixed margins in inches (title, y labels, x labels and legend), so that text keeps
    # its size and place whatever the number of panels.
    w, h = PLOT_PANEL
    width = max(w * cols, 6.4)
    top, bottom = 0.55, 0.7 + 0.2 * -(-len(handles) // legend_cols)
    height = h * rows + top + bottom
    fig = Figure(figsize=(width, height), dpi=PLOT_DPI)
    outer = fig.add_gridspec(rows, cols, left=0.95 / width, right=1 - 0.15 / width,
                             top=1 - top / height, bottom=bottom / height, wspace=0.36,
                             hspace=0.2)
    t = result.t
    first = None
    for i, (name, s) in enumerate(zip(result.joint_names, result.summary)):
        inner = outer[i // cols, i % cols].subgridspec(3, 1, hspace=0.1,
                                                        height_ratios=(1.2, 1, 1))
        ax_q = fig.add_subplot(inner[0], sharex=first)
        first = first or ax_q
        ax_e = fig.add_subplot(inner[1], sharex=first)
        ax_u = fig.add_subplot(inner[2], sharex=first)
        for ax, what in ((ax_q, "position"), (ax_e, "error"), (ax_u, "effort")):
            ax.set_label(f"{name}:{what}")
            ax.grid(True, color="0.92", lw=0.6)
        for ax in (ax_q, ax_e):
            ax.tick_params(labelbottom=False)
        limit = "" if s.effort_limit is None else \
            f", |u| ≤ {s.effort_limit:g} {_effort_unit(s.unit)}"
        ax_q.set_title(f"{name}: T_s {s.requested_t_s:g} s{limit}", fontsize=10)
        ax_q.set_ylabel(f"q [{s.unit}]")
        ax_e.set_ylabel(f"error [{s.unit}]")
        ax_u.set_ylabel(f"u [{_effort_unit(s.unit)}]")
        if i + cols >= nq:
            ax_u.set_xlabel("time [s]")
        fig.align_ylabels([ax_q, ax_e, ax_u])

        for st in s.steps:
            band = s.threshold * st.size
            span = [st.t_step, st.t_end]  # q_ref holds st.after over the window
            ax_q.fill_between(span, st.after - band, st.after + band, color="0.55", alpha=0.3,
                              lw=0, gid="settling band")
            ax_e.fill_between(span, -band, band, color="0.55", alpha=0.3, lw=0,
                              gid="settling band")
            for ax in (ax_q, ax_e, ax_u):
                ax.axvline(st.t_step, color="0.45", ls="--", lw=0.8, gid="step")
            if st.settling_time is not None and not compared:
                t_set = st.t_step + st.settling_time
                ax_e.axvline(t_set, color="C3", ls=":", lw=1.0, gid="settled")
                ax_e.annotate(f"{st.settling_time:.3f} s", (t_set, 1.0),
                              xycoords=("data", "axes fraction"), xytext=(2, -2),
                              textcoords="offset points", ha="left", va="top", fontsize=8,
                              color="C3")
        for d in sc.disturbances:
            if d.joint == i:
                for ax in (ax_q, ax_e, ax_u):
                    ax.axvspan(d.start, d.end, color="C4", alpha=0.2, lw=0, gid="disturbance")

        ax_q.plot(t, result.q_ref[:, i], "--", color="0.35", lw=1.2)
        ax_e.axhline(0.0, color="0.6", lw=0.8)
        for k, r in enumerate(results):
            colour = LAW_COLOURS[k % len(LAW_COLOURS)] if compared else None
            ax_q.plot(r.t, r.q[:, i], color=colour or "C0", lw=1.4, gid=f"q:{r.law}")
            ax_e.plot(r.t, r.q[:, i] - r.q_ref[:, i], color=colour or "C3", lw=1.2,
                      gid=f"error:{r.law}")
            ax_u.plot(r.t, r.u[:, i], color=colour or "C2", lw=1.2, gid=f"effort:{r.law}")
        e = np.concatenate([r.q[:, i] - r.q_ref[:, i] for r in results])
        if s.steps:
            # Zoomed on the band, where settling is decided; the position shows the rest.
            # A step that did not settle widens the view to its last error.
            band = max(s.threshold * st.size for st in s.steps)
            zoom = max(PLOT_ERROR_ZOOM * band, 1.5 * max(st.error_at_end for st in s.steps))
            if np.max(np.abs(e)) > zoom:
                ax_e.set_ylim(-zoom, zoom)
                _note(ax_e, f"zoomed: ±{zoom / band:.3g} × the band", "0.3")
        if s.effort_limit is not None:
            lo, hi = ax_u.get_ylim()
            for sign in (1, -1):
                ax_u.axhline(sign * s.effort_limit, color="C1", ls=":", lw=1.2, gid="limit")
            if max(r.summary[i].peak_effort for r in results) < 0.5 * s.effort_limit:
                # A far-away limit would flatten the curve: keep the data's scale (the
                # panel's title gives the limit).
                ax_u.set_ylim(lo, hi)
    if first is not None:
        first.set_xlim(t[0], t[-1])

    default = "computed-torque control: tracking, error and effort" if not compared else \
        "control laws compared: " + ", ".join(r.law for r in results)
    fig.suptitle(title or default, fontsize=12,
                 y=1 - 0.12 / height, va="top")
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0),
               ncols=legend_cols, fontsize=9, frameon=False)
    return fig


def _legend_handles(result: SimulationResult,
                    compared: Sequence[SimulationResult] | None = None) -> list[Any]:
    """One legend for the whole figure: what each line style and shade means (with
    several laws, one colour per law)."""
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    threshold = result.summary[0].threshold if result.summary else 0.0
    handles: list[Artist] = [Line2D([], [], ls="--", color="0.35", label="q_ref (reference)")]
    if compared:
        handles += [Line2D([], [], color=LAW_COLOURS[k % len(LAW_COLOURS)],
                           label=f"{r.law}: q, error, u") for k, r in enumerate(compared)]
    else:
        handles += [Line2D([], [], color="C0", label="q (simulated)"),
                    Line2D([], [], color="C3", label="error q - q_ref"),
                    Line2D([], [], color="C2", label="u (applied effort)")]
    if any(s.effort_limit is not None for s in result.summary):
        handles.append(Line2D([], [], ls=":", color="C1", label="effort limit"))
    if any(s.steps for s in result.summary):
        handles += [Line2D([], [], ls="--", lw=0.8, color="0.45", label="step"),
                    Patch(color="0.55", alpha=0.3, lw=0,
                          label=f"settling band: ±{_percent(threshold)} of the step"),
                    *([] if compared else [Line2D([], [], ls=":", color="C3",
                                                  label=f"settled to {_percent(threshold)} "
                                                        "(measured)")])]
    if result.scenario.disturbances:
        handles.append(Patch(color="C4", alpha=0.2, lw=0, label="disturbance"))
    return handles


def plot(result: SimulationResult | Sequence[SimulationResult], path: str | os.PathLike[str],
         title: str = "") -> None:
    """Write :func:`figure` to ``path``; the format follows the suffix (png, pdf, svg...)."""
    fig = figure(result, title)
    atomic_write(path, lambda fh: fig.savefig(fh, format=Path(path).suffix[1:] or "png"),
                 binary=True)


__all__: Sequence[str] = [
    "CSV_COLUMNS",
    "AdaptiveResult",
    "JointSummary",
    "SimulationResult",
    "StepResponse",
    "comparison_lines",
    "estimate_errors",
    "estimates_figure",
    "estimates_path",
    "figure",
    "plant_acceleration",
    "plot",
    "plot_estimates",
    "simulate",
    "simulate_adaptive",
    "simulate_laws",
    "simulate_reference",
    "summarize",
    "summary_dict",
    "write_comparison_json",
    "write_csv",
    "write_json",
]
