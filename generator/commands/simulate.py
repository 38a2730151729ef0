"""Closed-loop simulation: a scenario on a compiled kernel (the fast C loop, one call per
chunk; the adaptive law's loop with its estimates) or on the symbolic reference (SciPy
``solve_ivp``). What a run produces and how it is read (results, diagnosis, summary and
files, figures) is :mod:`ctcgen.commands.simulation`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..control.gains import Robust, ultimate_bound
from ..control.rates import damping as damping_of
from ..core.errors import CtcgenError, UsageError
from ..core.progress import Progress
from ..description.loader import load_description
from ..description.robot import RobotDescription
from .scenario import Scenario, default_scenario, load_scenario, plant_description
from .simulation.diagnosis import DIVERGED, SINGULAR, blew_up, diverged, growing, last_finite
from .simulation.results import AdaptiveResult, SimulationResult
from .simulation.summary import with_summary

#: The C loop runs in chunks of about this many seconds, so that progress can be shown.
CHUNK_SECONDS = 0.2
#: A progress bar appears when a run is predicted to take longer than this [s].
PROGRESS_AFTER = 1.0

#: What a run calls on a plant that differs from the model: its forward dynamics (the
#: loop's plant, the results' qdd) and mass matrix (the implicit integrator, the damping
#: and the divergence diagnosis); its inverse dynamics and a regressor, cheap beside the
#: derivative kernels, give what a log of the run is checked and identified against (the
#: plant's efforts, its parameters pi: ``Kernel.default_params``, which the estimating
#: laws' runs compare their estimates with). A plant's build holds only these (``build
#: --functions``): a fraction of a whole build's time.
PLANT_FUNCTIONS = ("forward_dynamics", "mass_matrix", "inverse_dynamics", "regressor")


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
        :data:`ctcgen.control.laws.LAWS`); default the scenario's ``controller: {law: ...}``.
        ``adaptive`` runs :func:`simulate_adaptive`, ``composite``
        :func:`simulate_composite` (their results have the estimates).
    robust : Robust, optional
        The robust law's constants; default the kernel's (``robust_default``), with the
        scenario's ``boundary_layer`` as epsilon when it gives one.

    Raises
    ------
    SimulationDiverged
        If the run blows up (names the joint, its b/m, the stable step and the options).
    """
    from ctcgen.bindings.kernel import KernelError

    kernel, desc, scenario = _inputs(kernel_or_dir, scenario, description)
    if (law or scenario.law) == "adaptive":  # its own loop, with the estimates
        return simulate_adaptive(kernel, scenario, description=desc, plant_dir=plant_dir,
                                 progress=progress)
    if (law or scenario.law) == "composite":
        return simulate_composite(kernel, scenario, description=desc, plant_dir=plant_dir,
                                  progress=progress)
    require_functions(kernel, law or scenario.law)
    plant, simulated, plant_damping, scenario = _plant(kernel, desc, scenario, plant_dir,
                                                       Progress(quiet=not progress))
    nq = kernel.nq
    q_ref, qd_ref, qdd_ref = scenario.reference(nq)
    dist = scenario.disturbance(nq)
    gains = scenario_gains(kernel, scenario)
    law = law or scenario.law
    from .scenario import law_problem

    problem = law_problem(law)
    if problem is not None:
        raise CtcgenError(f"simulate: {problem}")
    constants = robust_constants(kernel, scenario, law, robust)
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
                if exc.code == SINGULAR and not blew_up(simulated, qq, vv):
                    raise CtcgenError(f"simulate: the plant's mass matrix is not positive "
                                      f"definite at q = {np.array2string(qq[last_finite(qq, vv)])} "
                                      f"(t = {tt[last_finite(qq, vv)]:.4g} s); check its masses "
                                      "and inertias") from None
                raise diverged(exc.samples, scenario, plant_damping, gains) from None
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
    if growing(scenario, plant_damping, qd):
        raise diverged((t, q, qd, u), scenario, plant_damping, gains, growing=True)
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
    return with_summary(result, _with_settling_time(kernel.manifest, scenario))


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


#: Samples of the reference per second for ``controller: {gamma: reference}``.
GAMMA_SAMPLES_PER_S = 100


def scenario_gains(kernel: Any, scenario: Scenario) -> Any:
    """The run's gains: from the scenario's ``settling_time`` if it has one, else the
    kernel's defaults."""
    if scenario.settling_time is None:
        return kernel.default_gains()
    return kernel.gains_from_settling_time(scenario.settling_time)


def robust_constants(kernel: Any, scenario: Scenario, law: str,
                     robust: Robust | None = None) -> Robust | None:
    """The robust law's constants for a run (None for another law): ``robust``, else the
    kernel's (``robust_default``) with the scenario's ``boundary_layer`` as epsilon."""
    if law != "robust":
        return None
    if robust is not None:
        return robust
    constants = kernel.robust_default()
    if scenario.boundary_layer is not None:
        constants = constants.replace(epsilon=scenario.boundary_layer)
    return constants


def _along_reference(kernel: Any, scenario: Scenario, adaptive: Any) -> Any:
    """``adaptive`` with Gamma scaled on the scenario's reference (sampled at
    :data:`GAMMA_SAMPLES_PER_S`): :func:`ctcgen.control.adaptive.along_reference`."""
    from ..control.adaptive import ADAPTATION, along_reference

    q_ref, qd_ref, qdd_ref = scenario.reference(kernel.nq)
    every = slice(0, None, max(1, round(1.0 / (GAMMA_SAMPLES_PER_S * scenario.dt))))
    Y = kernel.base_regressor_sl(q_ref[every], qd_ref[every], qd_ref[every], qdd_ref[every])
    alpha = ADAPTATION if scenario.adaptation is None else scenario.adaptation
    return along_reference(adaptive, Y, kernel.mass_matrix(q_ref[every]), alpha)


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
    return _estimating(kernel_or_dir, scenario, description, "adaptive", adaptive, None,
                       pi_hat0, plant_dir, progress)


def simulate_composite(kernel_or_dir: Any,
                       scenario: Scenario | str | os.PathLike[str] | None = None, *,
                       description: RobotDescription | str | os.PathLike[str] | None = None,
                       adaptive: Any = None, composite: Any = None, pi_hat0: Any = None,
                       plant_dir: str | os.PathLike[str] | None = None,
                       progress: bool = False) -> AdaptiveResult:
    """Run ``scenario`` with the composite adaptive law in the generated C loop
    (``NAME_simulate_composite``, double builds only); arguments as
    :func:`simulate_adaptive`. ``composite``: the law's settings
    (:class:`ctcgen.control.composite.Composite`; default
    ``composite.composite(adaptive)``: its filter, weight, gain and forgetting defaults).
    The estimator is updated at each control update (every step for continuous
    control); u is the adaptive law's at the estimates."""
    return _estimating(kernel_or_dir, scenario, description, "composite", adaptive,
                       composite, pi_hat0, plant_dir, progress)


def _estimating(kernel_or_dir: Any, scenario: Any, description: Any, law: str,
                adaptive: Any, composite: Any, pi_hat0: Any, plant_dir: Any,
                progress: bool) -> AdaptiveResult:
    """:func:`simulate_adaptive` or :func:`simulate_composite` (``law``)."""
    from ctcgen.bindings.kernel import KernelError

    from ..control.gains import Gains

    kernel, desc, scenario = _inputs(kernel_or_dir, scenario, description)
    require_functions(kernel, law)
    report = Progress(quiet=not progress)
    plant, simulated, plant_damping, scenario = _plant(kernel, desc, scenario, plant_dir, report)
    base = kernel.base_parameters
    pi_plant = None if base is None else base.to_base(simulated.default_params)
    if adaptive is None:
        adaptive = kernel.adaptive_settings(scenario.settling_time, scenario.adaptation,
                                            scenario.leakage)
        if scenario.gamma == "reference":
            adaptive = _along_reference(kernel, scenario, adaptive)
    if law == "composite" and composite is None:
        from ..control.composite import composite as composite_settings

        composite = composite_settings(adaptive)
    p0 = np.asarray(pi_hat0 if pi_hat0 is not None else
                    kernel.base_parameters.to_base(kernel.default_params), dtype=float)
    q_ref, qd_ref, qdd_ref = scenario.reference(kernel.nq)
    dist = scenario.disturbance(kernel.nq)
    start = time.perf_counter()
    lam = np.asarray(adaptive.lam, dtype=float)
    try:
        # one C call (pi_hat is part of the state): no bar, a line every few seconds
        with report.ticking(
                f"simulate: {law} law, {scenario.n_steps} steps", every=10.0,
                first=PROGRESS_AFTER):
            settings = (adaptive,) if law == "adaptive" else (adaptive, composite)
            t, q, qd, u, pi_hat = getattr(kernel, f"simulate_{law}")(
                *settings, np.array(scenario.q0, dtype=float),
                np.array(scenario.qd0, dtype=float), p0, q_ref, qd_ref, qdd_ref, dist,
                dt=scenario.dt, control_every=scenario.control_every,
                integrator=scenario.integrator, saturate=scenario.saturation, plant=plant)
    except KernelError as exc:
        if exc.code in (DIVERGED, SINGULAR) and exc.samples is not None:
            # the error loop of the adaptive law is critically damped at lam: the plain
            # law's kv = 2 lam, for the diagnosis
            raise diverged(exc.samples[:4], scenario, plant_damping,
                           Gains(kp=lam * lam, kv=2 * lam)) from None
        raise
    wall = time.perf_counter() - start
    qdd = plant_acceleration(simulated.forward_dynamics, q, qd, u + dist)
    g = (kernel.manifest.get("adaptive") or {}).get("sensitivity")
    result = AdaptiveResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, kernel.joint_names,
                            scenario, wall_time=wall, qdd=qdd, law=law, pi_hat=pi_hat,
                            base_names=() if base is None else base.base_names,
                            pi_plant=pi_plant,
                            sensitivity=None if g is None else np.asarray(g, dtype=float))
    return with_summary(result, _with_settling_time(kernel.manifest, scenario))  # type: ignore[return-value]


def require_functions(kernel: Any, law: str, loop: bool = True) -> None:
    """Raise :class:`UsageError` unless ``kernel`` has what a run of ``law`` in the C loop
    calls: its loop (``simulate``, or ``simulate_<law>`` for a law with extra state, the
    adaptive and the composite law; not with ``loop`` False: another plant's loop,
    MuJoCo's) and the law's function, which a build of some functions (``build
    --functions``) may lack, or a float build (the composite law's); the message names
    them and the option that builds them, or why a float build has none."""
    from ctcgen.bindings.kernel import require_built

    from ..control.laws import BY_NAME as LAW_BY_NAME

    built = [f["name"] for f in kernel.manifest["functions"]]
    unit = LAW_BY_NAME.get(law)
    wanted = [f"simulate_{law}" if unit is not None and unit.state else "simulate"] \
        if loop else []
    if unit is not None:
        wanted.append(unit.function)
    lacking = [f for f in wanted if f not in built]
    if not lacking:
        return
    left = {f["name"]: f["why"] for f in kernel.manifest.get("left_out", ())}
    for f in lacking:
        if f in left:
            raise UsageError(f"simulate: the {law} law needs a double build: "
                             f"{kernel.manifest['real']} builds leave out {kernel.name}_{f} "
                             f"({left[f]}); rebuild with --precision double")
    require_built(kernel, lacking, "simulate", f"the {law} law's run")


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


def _progress_bar(total: int, done: int) -> Any:
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done, unit="step", unit_scale=True, file=sys.stderr,
               desc="simulate", leave=False)
    return bar


def _inputs(kernel_or_dir: Any, scenario: Scenario | str | os.PathLike[str] | None,
            description: RobotDescription | str | os.PathLike[str] | None
            ) -> tuple[Any, RobotDescription | None, Scenario]:
    """The kernel (loaded if a folder is given), the controller's description (None if
    it cannot be found) and the scenario (loaded against it; None: the default)."""
    from ctcgen.bindings.kernel import Kernel, load_kernel

    kernel = kernel_or_dir if isinstance(kernel_or_dir, Kernel) else load_kernel(kernel_or_dir)
    desc = _description(kernel, scenario, description)
    if scenario is None:
        scenario = default_scenario(desc) if desc is not None else _need_description(kernel)
    elif not isinstance(scenario, Scenario):
        if desc is None:
            _need_description(kernel)
        scenario = load_scenario(scenario, desc)  # type: ignore[arg-type]
    assert isinstance(scenario, Scenario)
    return kernel, desc, scenario


def _plant(kernel: Any, desc: RobotDescription | None, scenario: Scenario,
           plant_dir: str | os.PathLike[str] | None, report: Progress
           ) -> tuple[Any, Any, Any, Scenario]:
    """(plant, simulated, its damping, scenario): the scenario's plant built when it differs
    from the model (else None), the kernel that is simulated (the plant, else ``kernel``),
    its damping (which the integrator of ``auto`` and the divergence diagnosis read) and
    the scenario with ``integrator: auto`` resolved."""
    plant = None
    if not scenario.plant.is_model:
        if desc is None:
            _need_description(kernel)
        plant = build_plant(desc, scenario, kernel, plant_dir,  # type: ignore[arg-type]
                            progress=report)
    simulated = plant if plant is not None else kernel
    plant_damping = damping_of(simulated.manifest, simulated.mass_matrix)
    if scenario.integrator == "auto":
        scenario = dataclasses.replace(scenario,
                                       integrator=plant_damping.choose_integrator(scenario.dt))
    return plant, simulated, plant_damping, scenario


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
                progress: Progress | None = None,
                functions: Sequence[str] | None = PLANT_FUNCTIONS) -> Any:
    """Build (once, cached by content) the kernel of the scenario's plant: ``functions``
    and what they need (default: those the simulation calls, :data:`PLANT_FUNCTIONS`;
    None: every function), in a folder of its own per choice; ``progress`` reports where
    and the build's stages."""
    from ..codegen.functions import selection
    from ..pipeline.stages import build_kernel

    progress = progress or Progress(quiet=True)
    other = load_description(scenario.plant.description) if scenario.plant.description else None
    pdesc = plant_description(desc, scenario.plant, other)
    base = Path(plant_dir) if plant_dir else Path(kernel.out_dir).resolve().parent / ".plants"
    chosen = selection(functions)
    tag = "" if chosen is None else "-" + hashlib.sha256(
        ",".join(chosen).encode()).hexdigest()[:6]
    out = base / f"{pdesc.name}-{pdesc.sha256[:12]}{tag}"
    progress.say(f"plant     the scenario's plant differs from the model: its build in {out}")
    return build_kernel(pdesc, out, precision=kernel.manifest["real"], progress=progress,
                        functions=None if functions is None else tuple(functions))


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
    return with_summary(result, manifest)


__all__: Sequence[str] = [
    "build_plant",
    "plant_acceleration",
    "simulate",
    "simulate_adaptive",
    "simulate_composite",
    "simulate_laws",
    "simulate_reference",
]
