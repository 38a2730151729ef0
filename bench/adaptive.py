"""The adaptive law's figures for docs/control.md: the double pendulum on a plant 30 %
heavier, on an excitation trajectory (ctcgen excite), adaptive against plain
computed torque; the sweep of the rate factor; the rates of two choices of Gamma.

    python bench/adaptive.py [--dt 0.00025] [--horizon 60] [--sweep]

Builds the double pendulum and the plant under $TMPDIR/ctcgen-bench-adaptive/ (ctcgen build
reuses them).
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
    from ctcgen.excite import excite
    from ctcgen.scenario import load_scenario
    from ctcgen.simulate import estimate_errors, simulate_adaptive

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=0.00025)
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--sweep", action="store_true", help="also the sweep of adaptation")
    args = ap.parse_args(argv)
    work = Path(tempfile.gettempdir()) / "ctcgen-bench-adaptive"
    work.mkdir(parents=True, exist_ok=True)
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
    W = np.einsum("nib,i,nic->bc", Y, 1 / a.kd, Y) / Y.shape[0]
    pi_b = k.base_parameters.to_base(k.default_params)
    for label, gamma in (("Gamma ~ 1/g_b (default)", a.gamma),
                         ("Gamma ~ pi_b^2", np.maximum(np.abs(pi_b), 1e-3) ** 2)):
        g = np.sqrt(gamma)
        ev = np.linalg.eigvalsh(g[:, None] * W * g[None, :])
        ev = ev / np.max(ev) * np.max(np.linalg.eigvalsh(
            np.sqrt(a.gamma)[:, None] * W * np.sqrt(a.gamma)[None, :]))
        print(f"  rates with {label}, scaled to the same fastest: {ev.min():.3g} .. "
              f"{ev.max():.3g} /s (spread {ev.max() / ev.min():.3g})")
    if args.sweep:
        print("  adaptation sweep (RMS last quarter, estimates' largest relative error):")
        for alpha in (0.1, 0.2, 0.3, 0.5, 1.0, 3.0):
            r = run(alpha)
            print(f"    {alpha:4g}: {rms_last_quarter(r):.3e} rad, "
                  f"{np.max(estimate_errors(r)[-1]):.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
