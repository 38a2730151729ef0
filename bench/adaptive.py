"""The adaptive law's figures for docs/control.md: the double pendulum on a plant 30 %
heavier, on an excitation trajectory (ctcgen excite), adaptive against plain
computed torque; the sweep of the rate factor; the rates of two choices of Gamma; the
leak (e-modification) on the default step scenario and on the excitation trajectory.
With --robot URDF: a 6-7-joint arm on its excitation trajectory, the links' masses
and inertias +-20 % (alternately 1.2 and 0.8), and per base parameter its excitation
(ctcgen.control.adaptive.excitation: the rate at which the trajectory lets it converge) against
its error at the end.

    python bench/adaptive.py [--dt 0.00025] [--horizon 60] [--sweep | --tail]
    python bench/adaptive.py --robot kinova.urdf [--scenario EXCITE.yaml | --multisine]
                             [--work DIR] [--dt 0.0005] [--horizon 60] [--leakage B]
                             [--gamma states|reference]
    python bench/adaptive.py --robot kinova.urdf --multisine --composite [--every 2]
                             [--gain 1] [--weight 1000] [--forgetting 0] [--filter F]
    python bench/adaptive.py --composite-step
    python bench/adaptive.py --robot kinova.urdf --exact [--horizon 10] [--dt 0.00025]
                             [--integrator auto|rk4|implicit]

--exact: the exact-model law without adaptation (plant = model, pi_hat(0) = the
description's base parameters, Gamma = 0) on the arm's multisine reference at dt
(default 0.25 ms; RK4, or the implicit step where the joints' damping is stiff: the
scenario's ``integrator: auto``), controlled at 500 Hz, 1 kHz and 2 kHz (zero-order
hold) and continuously, beside the plain computed-torque law in the same loop, from rest at the
reference's start (a transient while qd catches up with qd_ref): the RMS and largest
tracking error over the run and over its second half, or that it diverged. What it
shows is the sampled loop's stability under the adaptive law's K_D alone
(docs/control.md, "The gain K_D").

--composite-step: the leak on the double pendulum's default step scenario (no
excitation, plant = model, pi_hat(0) exact, 1 kHz ZOH), gradient (C loop) against
composite, leakage 0 and 10: the estimates' error at the end and the largest during the
run, the overshoot.

--composite: the gradient law (C loop) against the composite law with the least-squares
gain (ctcgen.control.composite, its sampled loop in numpy on the compiled kernels), both
controlled every --every steps of --dt (zero-order hold, the estimates updated once per
period, as firmware would), on the same plant and reference; per base parameter the
excitation of the filtered regressor W_f (ctcgen.control.adaptive.excitation of W_f
sampled along the run) against the two laws' errors at the end.

Builds the robot and the plant under $TMPDIR/ctcgen-bench-adaptive/ (or --work; ctcgen
build reuses them). Without --scenario the arm's trajectory is made by ctcgen excite with
one start (minutes on 6 joints): pass the scenario it wrote (WORK/excite.yaml) to reuse it.
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DP = ROOT / "examples" / "double_pendulum.yaml"


def main(argv: list[str] | None = None) -> int:
    import ctcgen
    from ctcgen.commands.excite import excite
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.commands.simulate import simulate_adaptive
    from ctcgen.commands.simulation.summary import estimate_errors

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=0.00025)
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--sweep", action="store_true", help="also the sweep of adaptation")
    ap.add_argument("--tail", action="store_true", help="only why the friction estimates "
                    "end where they do at the horizon: their error over time, against kd, "
                    "the step, a 4x longer run and the averaged linearisation's rates")
    ap.add_argument("--robot", type=Path, help="a URDF or YAML arm instead of the double "
                    "pendulum: the per-parameter excitation report")
    ap.add_argument("--scenario", type=Path, help="with --robot: its excitation scenario")
    ap.add_argument("--work", type=Path, help="folder of the builds")
    ap.add_argument("--leakage", type=float, default=None, help="with --robot: the leak "
                    "factor (default ctcgen.control.adaptive.LEAKAGE)")
    ap.add_argument("--multisine", action="store_true", help="with --robot and no "
                    "--scenario: a random Fourier series per joint instead of ctcgen excite")
    ap.add_argument("--gamma", choices=("states", "reference"), default="states",
                    help="with --robot: Gamma's scaling (controller: {gamma: ...})")
    ap.add_argument("--composite", action="store_true", help="with --robot: gradient "
                    "against composite (see the module docstring)")
    ap.add_argument("--every", type=int, default=2, help="with --composite: steps per "
                    "control update")
    ap.add_argument("--gain", type=float, default=None, help="composite: P(0) = GAIN Gamma")
    ap.add_argument("--weight", type=float, default=None, help="composite: kappa")
    ap.add_argument("--forgetting", type=float, default=None, help="composite: l0 [1/s]")
    ap.add_argument("--filter", type=float, default=None, help="composite: lam_f [1/s]")
    ap.add_argument("--integrator", default="auto", choices=("auto", "rk4", "implicit"),
                    help="with --exact: the loop's integrator (auto: the scenario's)")
    ap.add_argument("--exact", action="store_true", help="with --robot: the exact-model "
                    "law without adaptation at 0.5, 1 and 2 kHz (see the module docstring)")
    ap.add_argument("--composite-step", action="store_true", help="the leak on the step "
                    "scenario, gradient against composite")
    args = ap.parse_args(argv)
    work = args.work or Path(tempfile.gettempdir()) / "ctcgen-bench-adaptive"
    work.mkdir(parents=True, exist_ok=True)
    if args.composite_step:
        return composite_step(work)
    if args.robot is not None and args.exact:
        return exact(args.robot, work, args.horizon, args.dt, args.integrator)
    if args.robot is not None and args.composite:
        return compare(args.robot, work, args.dt, args.horizon, args.every,
                       {k: v for k, v in (("gain", args.gain), ("weight", args.weight),
                                          ("forgetting", args.forgetting),
                                          ("filter", args.filter)) if v is not None})
    if args.robot is not None:
        return arm(args.robot, args.scenario, work, args.dt, args.horizon, args.leakage,
                   args.multisine, args.gamma)
    k = ctcgen.load(ctcgen.build(DP, work / "double_pendulum").out_dir)
    desc = ctcgen.load_description(DP)
    exc = excite(desc, kernel=k, restarts=1, seed=0, periods=5, duration=20.0)
    text = exc.scenario_text(work / "excite.yaml")
    text = re.sub(r"(?m)^horizon: .*$", f"horizon: {args.horizon:g}", text)
    text = re.sub(r"(?m)^dt: .*$", f"dt: {args.dt:g}", text)
    text = re.sub(r"(?m)^control_rate: .*$", "control_rate: continuous", text)
    text = re.sub(r"(?m)^robot: .*$", f"robot: {DP.as_posix()!r}", text)
    text += "plant:\n  links: {upper: {mass_scale: 1.3}, lower: {mass_scale: 1.3}}\n"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "heavier.yaml"
        path.write_text(text, encoding="utf-8")
        sc = load_scenario(path, desc)
    plants = work / "plants"
    if args.tail:
        return tail(k, sc, DP, desc, plants, text)

    def run(adaptation: float | None, scenario=sc):  # type: ignore[no-untyped-def]
        a = k.adaptive_settings(scenario.settling_time, adaptation)
        return simulate_adaptive(k, scenario, description=DP, adaptive=a, plant_dir=plants)

    def rms_last_quarter(r) -> float:  # type: ignore[no-untyped-def]
        n = len(r.t)
        return float(np.sqrt(np.mean((r.q - r.q_ref)[3 * n // 4:] ** 2)))

    plain = ctcgen.simulate(k, sc, description=DP, plant_dir=plants)
    res = run(None)
    err = estimate_errors(res)
    print(f"double pendulum, plant 30 % heavier, {sc.horizon:g} s, dt {sc.dt:g} s, "
          f"continuous control (RK4); excitation cond {exc.cond:.3g}")
    print(f"  RMS error over the last quarter: plain {rms_last_quarter(plain):.3e} rad, "
          f"adaptive {rms_last_quarter(res):.3e} rad, ratio "
          f"{rms_last_quarter(plain) / rms_last_quarter(res):.0f}")
    print(f"  estimates: largest relative error {np.max(err[0]):.3g} at the start, "
          f"{np.max(err[-1]):.3g} at the end ({res.base_names[int(np.argmax(err[-1]))]})")
    for name, e0, e1 in zip(res.base_names, err[0], err[-1], strict=True):
        print(f"    {name:<18} {e0:9.3g} -> {e1:9.3g}")
    # the same at 1 kHz, zero-order hold (pi_hat by Euler steps of 1 ms)
    every = round(1e-3 / sc.dt)
    zoh = run(None, dataclasses.replace(sc, control_every=every))
    print(f"  at 1 kHz (ZOH): RMS {rms_last_quarter(zoh):.3e} rad, estimates' largest "
          f"relative error at the end {np.max(estimate_errors(zoh)[-1]):.3g}")

    # the rates of two choices of Gamma on this trajectory (the averaged linearisation
    # pi_tilde' = -Gamma Y^T K_D^-1 Y pi_tilde)
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    idx = slice(0, None, 40)
    Y = k.base_regressor_sl(q_ref[idx], qd_ref[idx], qd_ref[idx], qdd_ref[idx])
    a = k.adaptive_settings(sc.settling_time)
    from ctcgen.control.adaptive import information as information_matrix

    W = information_matrix(a.kd, k.mass_matrix(q_ref[idx]), Y)
    pi_b = k.base_parameters.to_base(k.default_params)
    for label, gamma in (("Gamma ~ 1/g_b (default)", a.gamma),
                         ("Gamma ~ pi_b^2", np.maximum(np.abs(pi_b), 1e-3) ** 2)):
        g = np.sqrt(gamma)
        ev = np.linalg.eigvalsh(g[:, None] * W * g[None, :])
        ev = ev / np.max(ev) * np.max(np.linalg.eigvalsh(
            np.sqrt(a.gamma)[:, None] * W * np.sqrt(a.gamma)[None, :]))
        print(f"  rates with {label}, scaled to the same fastest: {ev.min():.3g} .. "
              f"{ev.max():.3g} /s (spread {ev.max() / ev.min():.3g})")
    # the leak (e-modification): the default step scenario (no excitation) and the
    # excitation trajectory above, per leak factor
    from ctcgen.commands.scenario import default_scenario

    step = default_scenario(desc)
    print(f"  the leak: default step scenario ({step.horizon:g} s, steps of 0.5 rad at 0.5 s, "
          "plant = model) | the excitation trajectory above")
    for leakage in (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0):
        rs = simulate_adaptive(k, dataclasses.replace(step, leakage=leakage), description=DP)
        over = max(j.steps[0].overshoot for j in rs.summary)
        final = float(np.max(np.abs(rs.q[-1] - rs.q_ref[-1])))
        re_ = simulate_adaptive(k, dataclasses.replace(sc, leakage=leakage), description=DP,
                                plant_dir=plants)
        print(f"    leakage {leakage:4g}: step: estimates' largest error "
              f"{np.max(estimate_errors(rs)[-1]):.3g} "
              f"at the end (largest during the run {np.max(estimate_errors(rs)):.3g}), "
              f"overshoot {over:.2f} %, final error {final:.2e} rad | excitation: "
              f"largest error {np.max(estimate_errors(re_)[-1]):.3g}, "
              f"RMS {rms_last_quarter(re_):.3e} rad")
    if args.sweep:
        print("  adaptation sweep (RMS last quarter, estimates' largest relative error):")
        for alpha in (0.1, 0.2, 0.3, 0.5, 1.0, 3.0):
            r = run(alpha)
            print(f"    {alpha:4g}: {rms_last_quarter(r):.3e} rad, "
                  f"{np.max(estimate_errors(r)[-1]):.3g}")
    return 0


def tail(k, sc, robot: Path, desc, plants: Path, text: str) -> int:  # type: ignore[no-untyped-def]
    """--tail: the default run's worst estimate at the end, its error at each quarter of
    the run; the same with kd scaled (0.5, 2, 4: Gamma unchanged), with the step dt / 4,
    over 4 times the horizon; per mode of the averaged linearisation pi_tilde' = -Gamma W
    pi_tilde (W = mean Y^T K_D^-1 Y on the reference) its rate against the rate the run
    measured over its second half (docs/control.md, "Measured")."""
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.commands.simulate import simulate_adaptive
    from ctcgen.commands.simulation.summary import estimate_errors
    from ctcgen.control.adaptive import information as information_matrix

    a = k.adaptive_settings(sc.settling_time)

    def line(label: str, r, worst: int | None = None) -> int:  # type: ignore[no-untyped-def]
        err = estimate_errors(r)
        n = len(r.t)
        i = int(np.argmax(err[-1])) if worst is None else worst
        at = " ".join(f"{r.t[j]:.0f} s {err[j, i]:.3g}" for j in
                      (n // 4, n // 2, 3 * n // 4, n - 1))
        print(f"  {label:<24} largest at the end {np.max(err[-1]):.3g} "
              f"({r.base_names[int(np.argmax(err[-1]))]}); {r.base_names[i]}: {at}")
        return i

    def scaled(**changes: float):  # type: ignore[no-untyped-def]
        body = text
        for key, value in changes.items():
            body = re.sub(rf"(?m)^{key}: .*$", f"{key}: {value:g}", body)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "tail.yaml"
            path.write_text(body, encoding="utf-8")
            return load_scenario(path, desc)

    print(f"double pendulum, plant 30 % heavier, {sc.horizon:g} s, dt {sc.dt:g} s, "
          f"continuous control; kd {np.array2string(np.asarray(a.kd), precision=3)}, "
          f"leak {np.array2string(np.asarray(a.leak), precision=3)}")
    base = simulate_adaptive(k, sc, description=robot, adaptive=a, plant_dir=plants)
    worst = line("default", base)
    for f in (0.5, 2.0, 4.0):
        af = dataclasses.replace(a, kd=np.asarray(a.kd) * f, struct=None)
        line(f"kd x {f:g}", simulate_adaptive(k, sc, description=robot, adaptive=af,
                                              plant_dir=plants), worst)
    line("dt / 4", simulate_adaptive(k, scaled(dt=sc.dt / 4), description=robot,
                                     adaptive=a, plant_dir=plants), worst)
    line(f"horizon {4 * sc.horizon:g} s", simulate_adaptive(
        k, scaled(horizon=4 * sc.horizon), description=robot, adaptive=a,
        plant_dir=plants), worst)
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    idx = slice(0, None, 40)
    Y = k.base_regressor_sl(q_ref[idx], qd_ref[idx], qd_ref[idx], qdd_ref[idx])
    W = information_matrix(a.kd, k.mass_matrix(q_ref[idx]), Y)
    g = np.sqrt(np.asarray(a.gamma, dtype=float))
    ev, V = np.linalg.eigh(g[:, None] * W * g[None, :])
    modes = ((base.pi_hat - base.pi_plant) / g[None, :]) @ V
    n = len(base.t)
    i1, i2 = n // 2, n - 1
    print("  modes of the averaged linearisation (Gamma^-1/2 coordinates): averaged rate | "
          "rate measured over the second half | largest components")
    for j in range(ev.size):
        rate = np.log(abs(modes[i1, j]) / abs(modes[i2, j])) / (base.t[i2] - base.t[i1])
        top = [base.base_names[t] for t in np.argsort(-np.abs(V[:, j]))[:2]]
        print(f"    {ev[j]:7.3g} /s | {rate:7.3g} /s | {', '.join(top)}")
    return 0


def multisine_text(desc, harmonics: int = 3, period: float = 4.0,  # type: ignore[no-untyped-def]
                   seed: int = 0) -> str:
    """A scenario of one random Fourier series per joint (not optimised: ctcgen excite's
    cheap stand-in), about the middle of each joint's range (0 without limits), its
    coefficients scaled so that sum |a_l| + |b_l| is 95 % of the joint's velocity limit
    (1 rad/s without one)."""
    rng = np.random.default_rng(seed)
    lines = ["horizon: 20.0", "dt: 0.001", "control_rate: continuous", "reference:"]
    mids = []
    for j in desc.actuated:
        mid = (j.lower + j.upper) / 2 if np.isfinite(j.lower) and np.isfinite(j.upper) else 0.0
        vmax = j.velocity if np.isfinite(getattr(j, "velocity", np.inf)) else 1.0
        a, b = rng.uniform(-1, 1, harmonics), rng.uniform(-1, 1, harmonics)
        scale = 0.95 * vmax / (np.sum(np.abs(a)) + np.sum(np.abs(b)))
        a, b = a * scale, b * scale
        w = 2 * np.pi / period
        q0 = mid - sum(b[i] / (w * (i + 1)) for i in range(harmonics))  # q(0) of the series
        mids.append(q0)
        lines.append(f"  - {{joint: {j.name}, fourier: {{period: {period:g}, offset: {mid!r}, "
                     f"a: {[float(x) for x in a]}, b: {[float(x) for x in b]}}}}}")
    lines.insert(3, f"initial: {{q: {[float(x) for x in mids]}}}")
    return "\n".join(lines) + "\n"


def mass_plant(desc) -> tuple[str, list[str]]:  # type: ignore[no-untyped-def]
    """The scenario's ``plant:`` block that scales the massive links' mass and inertia by
    1.2 and 0.8 alternately, and those links' names."""
    links = [lk.name for lk in desc.links if lk.mass > 0]
    scales = ", ".join(f"{lk!r}: {{mass_scale: {1.2 if i % 2 == 0 else 0.8}}}"
                       for i, lk in enumerate(links))
    return f"plant:\n  links: {{{scales}}}\n", links


def arm_scenario(robot: Path, work: Path, dt: float, horizon: float, every: int):
    """The arm's kernel, description and multisine scenario on the +-20 % plant (as
    :func:`arm`), controlled every ``every`` steps."""
    import ctcgen
    from ctcgen.commands.scenario import load_scenario

    robot = robot.resolve()
    name = robot.stem
    k = ctcgen.load(ctcgen.build(robot, work / name).out_dir)
    desc = ctcgen.load_description(robot)
    text = multisine_text(desc)
    text = re.sub(r"(?m)^horizon: .*$", f"horizon: {horizon:g}", text)
    text = re.sub(r"(?m)^dt: .*$", f"dt: {dt:g}", text)
    text = re.sub(r"(?m)^control_rate: .*$", f"control_rate: {1 / (every * dt):g}", text)
    plant, links = mass_plant(desc)
    text += plant
    path = work / f"{name}_composite.yaml"
    path.write_text(text, encoding="utf-8")
    sc = load_scenario(path, desc)
    return k, desc, dataclasses.replace(sc, control_every=every), len(links)


def compare(robot: Path, work: Path, dt: float, horizon: float, every: int,
            options: dict[str, float]) -> int:
    """Gradient (C loop) against composite (numpy loop on the kernels), the same plant,
    reference and sampling (see the module docstring)."""
    import time

    from ctcgen.commands.simulate import _plant, simulate_adaptive
    from ctcgen.commands.simulation.summary import estimate_errors, estimate_scale
    from ctcgen.control import composite as comp
    from ctcgen.core.progress import Progress

    k, desc, sc, nlinks = arm_scenario(robot, work, dt, horizon, every)
    a = k.adaptive_settings(sc.settling_time, sc.adaptation, sc.leakage)
    plants = work / "plants"
    from ctcgen.core.errors import SimulationDiverged

    sampled = "ran"
    try:  # the gradient law sampled as the composite law is (it may not survive)
        grad = simulate_adaptive(k, sc, description=desc, adaptive=a, plant_dir=plants)
    except SimulationDiverged as exc:
        sampled = str(exc).split(":")[1].split("(")[0].strip()
    # and in continuous control (pi_hat integrated with the state by RK4), the figures
    # of docs/control.md's table "On the Kinova"
    t0 = time.perf_counter()
    grad = simulate_adaptive(k, dataclasses.replace(sc, control_every=0), description=desc,
                             adaptive=a, plant_dir=plants)
    t_grad = time.perf_counter() - t0
    _, simulated, _, sc = _plant(k, desc, sc, plants, Progress(quiet=True))
    c = comp.composite(a, **options)
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    pi0 = k.base_parameters.to_base(k.default_params)
    t0 = time.perf_counter()
    run = comp.simulate(c, k.base_regressor_sl, k.mass_matrix, simulated.forward_dynamics,
                        np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float), pi0,
                        q_ref, qd_ref, qdd_ref, sc.dt, sc.control_every,
                        implicit=_implicit(simulated, sc))
    t_comp = time.perf_counter() - t0
    scale = estimate_scale(grad.pi_plant, grad.sensitivity)
    err_g = estimate_errors(grad)
    err_c = np.abs(run.pi_hat - grad.pi_plant) / scale
    n = len(run.t)

    def rms(q) -> float:  # type: ignore[no-untyped-def]
        return float(np.sqrt(np.mean((q - q_ref)[3 * n // 4:] ** 2)))

    nb = len(grad.base_names)
    print(f"{robot.stem}: {k.nq} joints, {nb} base parameters; plant: links' mass and "
          f"inertia x1.2 / x0.8 alternately ({nlinks} links); {sc.horizon:g} s, "
          f"{sc.integrator} at dt "
          f"{sc.dt:g} s, control every {sc.control_every} steps (T = "
          f"{sc.control_every * sc.dt:g} s, ZOH); multisine reference")
    print(f"  composite: lam_f {c.filter:.4g} /s, weight {c.weight:g}, gain {c.gain:g}, "
          f"forgetting {c.forgetting:g} /s, bound {c.k0:g}; wall {t_comp:.0f} s "
          f"(gradient, C loop: {t_grad:.1f} s)")
    print(f"  gradient law sampled like the composite (ZOH, Euler steps of pi_hat): {sampled}; "
          "below: the gradient law in continuous control (RK4 with pi_hat in the state)")
    for label, e, q in (("gradient", err_g, grad.q), ("composite", err_c, run.q)):
        print(f"  {label:<9}: estimates' error median {np.median(e[0]):.3g} -> "
              f"{np.median(e[-1]):.3g}, largest {np.max(e[0]):.3g} -> {np.max(e[-1]):.3g}, "
              f"within 1 % at the end {np.mean(e[-1] <= 0.01) * 100:.0f} % "
              f"({np.sum(e[-1] <= 0.01)}/{nb}); RMS e last quarter {rms(q):.3e} rad")
    half = n // 2
    print(f"  composite: |e_p| / |F[u]| median over the second half "
          f"{np.nanmedian(run.prediction[half:]):.3g}; rho(P) = max P_bb / gamma_b: start "
          f"{run.gain[0]:.3g}, end {run.gain[-1]:.3g}; P's eigenvalues / gamma scale at the "
          f"end: min {np.min(np.linalg.eigvalsh(run.P)):.3g}, SPD "
          f"{bool(np.all(np.linalg.eigvalsh(run.P) > 0))}")
    # the excitation of W_f along the run (every 10 ms): its eigen-directions under the
    # prior c0 Gamma. The least-squares estimate in a direction of information rate r
    # keeps about 1 / (1 + c0 kappa r T) of its initial error.
    ex, info = information(k, c, run, sc.dt, sc.horizon)
    mu = ex.eigenvalues[ex.eigenvalues > 0]
    print(f"  W_f's rates under Gamma (Gamma^1/2 mean W_f^T K_D^-1 W_f Gamma^1/2): "
          f"{mu.min():.3g} .. {mu.max():.3g} /s (spread {mu.max() / mu.min():.3g}; "
          f"{nb - mu.size} unexcited directions)")
    for lo, hi, label in ((100, np.inf, "c0 kappa r_b T >= 100"), (1, 100, "1 .. 100"),
                          (-1, 1, "< 1 (data weaker than the prior)")):
        sel = (info >= lo) & (info < hi)
        if sel.any():
            print(f"  {label}: {sel.sum()} parameters; composite median error at the end "
                  f"{np.median(err_c[-1][sel]):.3g}, within 1 %: "
                  f"{np.sum(err_c[-1][sel] <= 0.01)}; gradient median "
                  f"{np.median(err_g[-1][sel]):.3g}, within 1 %: "
                  f"{np.sum(err_g[-1][sel] <= 0.01)}")
    print(f"  {'base parameter':<28} {'c0 k r T':>9} {'error 0':>9} {'gradient':>9} "
          f"{'composite':>9}")
    for b in np.argsort(-info):
        print(f"  {grad.base_names[b]:<28} {info[b]:9.3g} {err_g[0][b]:9.3g} "
              f"{err_g[-1][b]:9.3g} {err_c[-1][b]:9.3g}")
    return 0


def exact(robot: Path, work: Path, horizon: float, dt: float = 0.00025,
          integrator: str = "auto") -> int:
    """The exact-model law with Gamma = 0 at three control rates and in continuous
    control, beside the plain computed-torque law in the same loop (module docstring)."""
    import ctcgen
    from ctcgen.bindings.calls import KernelError
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.commands.simulate import _plant
    from ctcgen.core.errors import CtcgenError
    from ctcgen.core.progress import Progress

    robot = robot.resolve()
    k = ctcgen.load(ctcgen.build(robot, work / robot.stem).out_dir)
    desc = ctcgen.load_description(robot)
    text = multisine_text(desc)
    text = re.sub(r"(?m)^horizon: .*$", f"horizon: {horizon:g}", text)
    text = re.sub(r"(?m)^dt: .*$", f"dt: {dt:g}", text)
    path = work / f"{robot.stem}_exact.yaml"
    path.write_text(text, encoding="utf-8")
    sc = dataclasses.replace(load_scenario(path, desc), integrator=integrator)
    _, _, _, sc = _plant(k, desc, sc, work / "plants", Progress(quiet=True))  # integrator
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    a0 = k.default_adaptive()
    a = dataclasses.replace(a0, gamma=np.zeros_like(a0.gamma), struct=None)
    pi0 = k.base_parameters.to_base(k.default_params)
    g = k.default_gains()
    inertia = np.array(k.manifest["adaptive"]["inertia"])
    print(f"{robot.stem}: {k.nq} joints; exact model, Gamma = 0, multisine reference, "
          f"{horizon:g} s at dt {dt:g} s ({sc.integrator}); lambda {np.min(a.lam):.4g} /s; "
          f"max_q M_ii {inertia.min():.3g} .. {inertia.max():.3g}")
    x0 = (np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float))
    loops = {"adaptive": lambda every: k.simulate_adaptive(
                 a, *x0, pi0, q_ref, qd_ref, qdd_ref, dt=dt, control_every=every,
                 integrator=sc.integrator),
             "computed torque": lambda every: k.simulate(
                 g, *x0, q_ref, qd_ref, qdd_ref, dt=dt, control_every=every,
                 integrator=sc.integrator)}
    for rate in (500, 1000, 2000, 0):
        every = round(1 / (rate * dt)) if rate else 0
        label = f"{rate:5d} Hz" if rate else "continuous"
        for law, run in loops.items():
            try:
                t, q, *_ = run(every)
            except (CtcgenError, KernelError) as exc:
                print(f"  {label} {law}: {str(exc).splitlines()[0][:150]}")
                continue
            e = q - q_ref
            if not np.all(np.isfinite(e)):
                print(f"  {label} {law}: diverged")
                continue
            late = e[len(t) // 2:]
            print(f"  {label} {law}: RMS error {np.sqrt(np.mean(e ** 2)):.3e} rad (second "
                  f"half {np.sqrt(np.mean(late ** 2)):.3e}), largest {np.max(np.abs(e)):.3e} "
                  f"rad (second half {np.max(np.abs(late)):.3e})")
    return 0


def composite_step(work: Path) -> int:
    """The leak on the default step scenario (see the module docstring)."""
    import ctcgen
    from ctcgen.commands.scenario import default_scenario
    from ctcgen.commands.simulate import simulate_adaptive
    from ctcgen.commands.simulation.summary import estimate_errors, estimate_scale
    from ctcgen.control import composite as comp

    k = ctcgen.load(ctcgen.build(DP, work / "double_pendulum").out_dir)
    desc = ctcgen.load_description(DP)
    step = default_scenario(desc)
    q_ref, qd_ref, qdd_ref = step.reference(k.nq)
    pi0 = k.base_parameters.to_base(k.default_params)
    print(f"double pendulum, default step scenario ({step.horizon:g} s, dt {step.dt:g} s, "
          f"control every {step.control_every} steps, plant = model, pi_hat(0) exact)")
    for leakage in (0.0, 10.0):
        a = k.adaptive_settings(step.settling_time, None, leakage)
        g = simulate_adaptive(k, dataclasses.replace(step, leakage=leakage), description=DP,
                              adaptive=a)
        scale = estimate_scale(g.pi_plant, g.sensitivity)
        run = comp.simulate(comp.composite(a), k.base_regressor_sl, k.mass_matrix,
                            k.forward_dynamics,
                            np.array(step.q0, float), np.array(step.qd0, float), pi0,
                            q_ref, qd_ref, qdd_ref, step.dt, step.control_every)
        ec = np.abs(run.pi_hat - pi0) / scale
        oc = _overshoot(run.q, q_ref, step.q0)
        og = _overshoot(g.q, q_ref, step.q0)
        eg = estimate_errors(g)
        print(f"  leakage {leakage:g}: gradient: error at the end {np.max(eg[-1]):.3g} "
              f"(largest {np.max(eg):.3g}), overshoot {og:.2f} % | composite: error at the "
              f"end {np.max(ec[-1]):.3g} (largest {np.max(ec):.3g}), overshoot {oc:.2f} %")
    return 0


def _overshoot(q: np.ndarray, q_ref: np.ndarray, q0) -> float:  # type: ignore[no-untyped-def]
    """The largest overshoot past the final reference, % of the step (per joint)."""
    size = q_ref[-1] - np.asarray(q0, dtype=float)
    over = (q - q_ref[-1]) * np.sign(size)
    return float(np.max(np.max(over, axis=0) / np.abs(size)) * 100)


def information(k, c, run, dt: float, horizon: float):  # type: ignore[no-untyped-def]
    """(excitation, c0 kappa r_b T): ctcgen.control.adaptive.excitation of W_f sampled
    every 10 ms along the run (after its first tenth), and per base parameter the
    information the run gathered on it relative to the prior c0 Gamma."""
    from ctcgen.control import composite as comp
    from ctcgen.control.adaptive import excitation

    idx = np.arange(0, len(run.t), max(1, round(0.01 / dt)))
    Yp, Yr = comp.pieces(k.base_regressor_sl, run.q[idx], run.qd[idx])
    Wf = _filtered(c, Yp, Yr, dt * (idx[1] - idx[0]), Yp[0])
    late = slice(len(idx) // 10, None)
    ex = excitation(c.adaptive, Wf[late], k.mass_matrix(run.q[idx][late]))
    return ex, c.gain * c.weight * ex.rate * horizon


def _implicit(simulated, sc):  # type: ignore[no-untyped-def]
    """composite.simulate's ``implicit`` where the scenario's integrator resolved to the
    implicit step (as the C loop integrates that plant), else None (RK4)."""
    if sc.integrator != "implicit":
        return None
    return (simulated.mass_matrix,
            np.array([j["viscous"] for j in simulated.manifest["joints"]], dtype=float))


def _filtered(c, Yp: np.ndarray, Yr: np.ndarray, h: float,  # type: ignore[no-untyped-def]
              Yp0: np.ndarray) -> np.ndarray:
    """W_f along samples every h seconds (the filters by exact first-order steps of the
    sampled inputs; for the excitation report only)."""
    decay = np.exp(-c.filter * h)
    Fp, Fr = Yp0.copy(), np.zeros_like(Yp0)
    out = np.empty_like(Yp)
    for j in range(len(Yp)):
        out[j] = c.filter * (Yp[j] - Fp) + Fr
        Fp = decay * Fp + (1 - decay) * Yp[j]
        Fr = decay * Fr + (1 - decay) * Yr[j]
    return out


def arm(robot: Path, scenario: Path | None, work: Path, dt: float, horizon: float,
        leakage: float | None, multisine: bool = False, gamma: str | None = None) -> int:
    """The per-parameter report on an arm (see the module docstring)."""
    import ctcgen
    from ctcgen.commands.excite import excite
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.commands.simulate import simulate_adaptive
    from ctcgen.commands.simulation.summary import estimate_errors
    from ctcgen.control.adaptive import excitation

    robot = robot.resolve()
    name = robot.stem
    k = ctcgen.load(ctcgen.build(robot, work / name).out_dir)
    desc = ctcgen.load_description(robot)
    if scenario is None and multisine:
        scenario = work / f"{name}_multisine.yaml"
        scenario.write_text(multisine_text(desc), encoding="utf-8")
    elif scenario is None:
        scenario = work / "excite.yaml"
        exc = excite(desc, kernel=k, restarts=1, seed=0)
        scenario.write_text(exc.scenario_text(scenario), encoding="utf-8")
    text = scenario.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^horizon: .*$", f"horizon: {horizon:g}", text)
    text = re.sub(r"(?m)^dt: .*$", f"dt: {dt:g}", text)
    text = re.sub(r"(?m)^control_rate: .*$", "control_rate: continuous", text)
    text = re.sub(r"(?m)^robot: .*$", f"robot: {robot.as_posix()!r}", text)
    text = re.sub(r"(?ms)^plant:.*\Z", "", text)
    plant, links = mass_plant(desc)
    text += plant
    path = work / f"{name}_adaptive.yaml"
    path.write_text(text, encoding="utf-8")
    sc = load_scenario(path, desc)
    if leakage is not None:
        sc = dataclasses.replace(sc, leakage=leakage)
    a = k.adaptive_settings(sc.settling_time, sc.adaptation, sc.leakage)
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    idx = slice(0, None, max(1, round(0.01 / sc.dt)))
    Y = k.base_regressor_sl(q_ref[idx], qd_ref[idx], qd_ref[idx], qdd_ref[idx])
    if gamma == "reference":
        from ctcgen.control.adaptive import along_reference

        a = along_reference(a, Y, k.mass_matrix(q_ref[idx]))
    res = simulate_adaptive(k, sc, description=robot, adaptive=a, plant_dir=work / "plants")
    err = estimate_errors(res)
    ex = excitation(a, Y, k.mass_matrix(q_ref[idx]))
    folds = ex.e_folds(sc.horizon)
    n = len(res.t)
    rms = float(np.sqrt(np.mean((res.q - res.q_ref)[3 * n // 4:] ** 2)))
    nb = len(res.base_names)
    print(f"{name}: {k.nq} joints, {nb} base parameters; plant: links' mass and inertia "
          f"x1.2 / x0.8 alternately ({len(links)} links); {sc.horizon:g} s, dt {sc.dt:g} s, "
          f"continuous control (RK4); leakage {sc.leakage or 0.0:g}; Gamma on the "
          f"{gamma or 'states'}; reference {scenario.name}")
    print(f"  RMS tracking error over the last quarter {rms:.3e}")
    print(f"  estimates: median error {np.median(err[0]):.3g} -> {np.median(err[-1]):.3g}, "
          f"largest {np.max(err[0]):.3g} -> {np.max(err[-1]):.3g}, within 1 % at the end: "
          f"{np.mean(err[-1] <= 0.01) * 100:.0f} %")
    mu = ex.eigenvalues[ex.eigenvalues > 0]
    print(f"  rates of Gamma W (averaged linearisation) {mu.min():.3g} .. {mu.max():.3g} /s "
          f"(spread {mu.max() / mu.min():.3g}; {nb - mu.size} unexcited directions)")
    for lo, hi, label in ((3.0, np.inf, "rate T >= 3 (excited)"),
                          (0.3, 3.0, "0.3 <= rate T < 3"), (-1.0, 0.3, "rate T < 0.3")):
        sel = (folds >= lo) & (folds < hi)
        if sel.any():
            print(f"  {label}: {sel.sum()} parameters, median error at the end "
                  f"{np.median(err[-1][sel]):.3g}, within 1 %: {np.sum(err[-1][sel] <= 0.01)}, "
                  f"error fallen: {np.sum(err[-1][sel] < err[0][sel])}")
    print(f"  {'base parameter':<28} {'rate [1/s]':>10} {'rate T':>8} {'error 0':>9} "
          f"{'error end':>9}")
    for b in np.argsort(-folds):
        print(f"  {res.base_names[b]:<28} {ex.rate[b]:10.3g} {folds[b]:8.3g} {err[0][b]:9.3g} "
              f"{err[-1][b]:9.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
