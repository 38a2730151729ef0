"""Accuracy of the closed-loop integrators (docs/simulation.md, "Accuracy").

    python bench/integrators.py

Builds the pendulum of examples/pendulum.yaml (into a temporary folder) and prints:
1. max |dq| of each integrator against RK4 at dt = 1e-4 s, for a step of 1 rad at 0.1 s,
   2 s, continuous control, at dt = 4, 2, 1 and 0.5 ms, and the observed order;
2. on the note's experiment (examples/pendulum_scenario.yaml: 1 ms steps, 1 kHz hold)
   max |dq| of `implicit` against `rk4`, both runs' settling times and wall times.
"""
from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.simulate import simulate
from ctcgen.description import load_description

ROOT = Path(__file__).resolve().parent.parent
STEPS = (4e-3, 2e-3, 1e-3, 5e-4)


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        ctcgen.build(ROOT / "examples" / "pendulum.yaml", Path(tmp) / "pendulum", force=True)
        kernel = ctcgen.load(Path(tmp) / "pendulum")
        gains = kernel.default_gains()

        def run(integrator: str, dt: float) -> np.ndarray:
            n = round(2.0 / dt)
            ref = np.where(np.arange(n + 1)[:, None] * dt >= 0.1, 1.0, 0.0)
            zero = np.zeros((n + 1, 1))
            q = kernel.simulate(gains, [0.0], [0.0], ref, zero, zero, dt=dt, control_every=0,
                                integrator=integrator)[1]
            return q[::round(STEPS[0] / dt), 0]  # common samples, every 4 ms

        exact = run("rk4", 1e-4)
        print("max |dq| [rad] against rk4 at dt = 1e-4 s; dt [s]: "
              + " ".join(f"{dt:9.1e}" for dt in STEPS) + "   order")
        for integrator in ("implicit", "semi_implicit_euler", "rk4"):
            errors = np.array([np.max(np.abs(run(integrator, dt) - exact)) for dt in STEPS])
            order = np.mean(np.log2(errors[:-1] / errors[1:]))
            print(f"  {integrator:<20}" + " ".join(f"{e:9.2e}" for e in errors)
                  + f"   {order:.2f}")

        desc = load_description(ROOT / "examples" / "pendulum.yaml")
        scenario = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc)
        runs = {}
        for integrator in ("rk4", "implicit"):
            start = time.perf_counter()
            runs[integrator] = simulate(kernel, dataclasses.replace(scenario,
                                                                    integrator=integrator))
            wall = (time.perf_counter() - start) * 1e3
            settled = [s[1] for s in runs[integrator].summary[0].settling]
            print(f"note's experiment, {integrator}: settling times "
                  + ", ".join(f"{t:.3f} s" for t in settled) + f"; {wall:.1f} ms")
        gap = np.max(np.abs(runs["rk4"].q - runs["implicit"].q))
        print(f"note's experiment: max |dq| implicit vs rk4 = {gap:.2e} rad")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
