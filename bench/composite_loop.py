"""The composite law's C loop (NAME_simulate_composite) beside its numpy reference
(ctcgen.control.composite.simulate), issue 23.

    python bench/composite_loop.py [ROBOT] [--horizon S] [-o DIR]

Builds ROBOT (default examples/double_pendulum.yaml) in double into DIR/NAME (skipped when
up to date), runs bench/adaptive.py's multisine (RK4 at 0.5 ms, control at 1 kHz, plant =
model) for S seconds (default 10) from estimates 30 % high with the composite law's
defaults in both loops, and prints: the largest difference of q and pi_hat relative to
each one's largest value, each loop's CPU seconds, and per loop (and for the gradient
law's C loop, NAME_simulate_adaptive, on the same run) the estimates' error at the end
relative to each base parameter (median, largest, how many within 1 %).
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.commands.scenario import load_scenario
from ctcgen.control import composite as comp

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default=str(ROOT / "examples" / "double_pendulum.yaml"))
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("-o", default=str(Path(tempfile.gettempdir()) / "ctcgen-composite-loop"))
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "bench"))
    from adaptive import multisine_text

    desc = ctcgen.load_description(args.robot)
    ctcgen.build(args.robot, Path(args.o) / desc.name)
    k = ctcgen.load(Path(args.o) / desc.name)
    text = multisine_text(desc)
    text = re.sub(r"(?m)^dt: .*$", "dt: 0.0005", text)
    text = re.sub(r"(?m)^control_rate: .*$", "control_rate: 1000", text)
    path = Path(args.o) / f"{desc.name}_multisine.yaml"
    path.write_text(text, encoding="utf-8")
    sc = dataclasses.replace(load_scenario(path, desc), horizon=args.horizon)
    pi = k.base_parameters.to_base(k.default_params)
    p0 = 1.3 * pi
    a = k.adaptive_settings(sc.settling_time)
    law = comp.composite(a)
    q_ref, qd_ref, qdd_ref = sc.reference(k.nq)
    q0, qd0 = np.array(sc.q0, float), np.array(sc.qd0, float)
    t0 = time.process_time()
    _, q, _, _, ph = k.simulate_composite(a, law, q0, qd0, p0, q_ref, qd_ref, qdd_ref,
                                          dt=sc.dt, control_every=sc.control_every)
    t1 = time.process_time()
    run = comp.simulate(law, k.base_regressor_sl, k.mass_matrix, k.forward_dynamics, q0, qd0,
                        p0, q_ref, qd_ref, qdd_ref, sc.dt, sc.control_every)
    t2 = time.process_time()
    print(f"{desc.name}: {sc.n_steps} steps of {sc.dt:g} s, control every {sc.control_every}")
    print(f"q: {np.max(np.abs(q - run.q)) / np.max(np.abs(run.q)):.2e}, pi_hat: "
          f"{np.max(np.abs(ph - run.pi_hat)) / np.max(np.abs(run.pi_hat)):.2e} (relative)")
    print(f"CPU s: C loop {t1 - t0:.3f}, numpy {t2 - t1:.3f}")
    scale = np.where(pi == 0, 1.0, np.abs(pi))
    grad = k.simulate_adaptive(a, q0, qd0, p0, q_ref, qd_ref, qdd_ref, dt=sc.dt,
                               control_every=sc.control_every)[4]
    for name, end in (("C loop", ph[-1]), ("numpy", run.pi_hat[-1]),
                      ("gradient law (C loop)", grad[-1])):
        e = np.abs(end - pi) / scale
        print(f"{name}: error at the end median {np.median(e):.3g}, largest {e.max():.3g}, "
              f"within 1 %: {int(np.sum(e < 0.01))} of {e.size}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
