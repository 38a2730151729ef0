"""Steps per second of ``simulate --plant-mujoco`` (the law from the compiled extension,
MuJoCo's mj_step as the plant, one Python call per step) against MuJoCo stepping the same
model with no controller (mujoco.rollout, in C, and mj_step in a Python loop), and
against ctcgen's own C loop (NAME_simulate), in the same process.

    python bench/mujoco_plant.py [--urdf ROBOT.urdf] [--horizon 5]

Default robot: examples/rrbot.urdf. The URDF is built into a temporary folder.
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.commands.mujoco_plant import load_plant, simulate_mujoco
from ctcgen.commands.scenario import default_scenario
from ctcgen.commands.simulate import simulate
from ctcgen.description import load_description

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    import mujoco
    from mujoco import rollout

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf", default=str(ROOT / "examples" / "rrbot.urdf"))
    ap.add_argument("--horizon", type=float, default=5.0)
    args = ap.parse_args()
    desc = load_description(args.urdf)
    with tempfile.TemporaryDirectory() as tmp:
        ctcgen.build(args.urdf, Path(tmp) / "out", quiet=True)
        kernel = ctcgen.load(Path(tmp) / "out")
        sc = dataclasses.replace(default_scenario(desc), horizon=args.horizon,
                                 integrator="implicit")
        n = sc.n_steps
        rates = {}
        simulate_mujoco(kernel, args.urdf, dataclasses.replace(sc, horizon=0.01))  # imports
        simulate(kernel, dataclasses.replace(sc, horizon=0.01))
        start = time.perf_counter()
        mj = simulate_mujoco(kernel, args.urdf, sc)
        loop = "simulate --plant-mujoco (law + mj_step, Python loop)"
        rates[loop] = n / (time.perf_counter() - start)
        start = time.perf_counter()
        simulate(kernel, sc)
        rates["ctcgen C loop (NAME_simulate, implicit)"] = n / (time.perf_counter() - start)
        plant = load_plant(args.urdf, kernel.joint_names)
        m, d = plant.model, plant.data
        m.opt.timestep = sc.dt
        start = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        rates["mj_step in a Python loop, no controller"] = n / (time.perf_counter() - start)
        state = np.zeros((1, mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
        start = time.perf_counter()
        rollout.rollout(m, d, state, nstep=n)
        rates["mujoco.rollout (C), no controller"] = n / (time.perf_counter() - start)
    print(f"{desc.name}: {kernel.nq} joints, {n} steps of {sc.dt:g} s; final |e| "
          f"{np.max(np.abs(mj.q[-1] - mj.q_ref[-1])):.3g}")
    base = rates[loop]
    for what, rate in rates.items():
        print(f"  {what:<55} {rate:>12,.0f} steps/s  ({rate / base:.2f}x)")


if __name__ == "__main__":
    main()
