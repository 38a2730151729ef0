"""Simulated control steps per second: the generated C loop against its peers, in one run.

    python bench/sim_speed.py [--seconds 9]

Peers, all on the note's pendulum experiment (examples/pendulum_scenario.yaml: RK4,
dt = 1 ms, computed-torque control every step):

- ``C loop``: ``pendulum_simulate``, the generated C closed loop (one call).
- ``Python loop on the C kernel``: a Python RK4 loop calling the compiled
  ``computed_torque`` and ``forward_dynamics`` once per stage.
- ``Python reference``: ``ctcgen.commands.simulate.simulate_reference`` (SciPy solve_ivp on
  the SymPy model, per step) -- the loop the tests check the C loop against.
- ``MuJoCo``: ``mj_step`` with its RK4 integrator on the same pendulum, the
  computed-torque law evaluated in Python each step from MuJoCo's own mass matrix
  and bias forces (skipped if ``mujoco`` is not installed).

Prints steps/s and each peer's ratio to the C loop.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.simulate import simulate, simulate_reference
from ctcgen.description import load_description

ROOT = Path(__file__).resolve().parent.parent

MJCF = """
<mujoco model="pendulum">
  <option timestep="{dt}" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="rod">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="{i} {i} 1e-9"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="1"/></actuator>
</mujoco>
"""


def rate(fn, steps: int, repeat: int = 3) -> float:
    """Best steps/s of ``repeat`` runs."""
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return steps / best


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=9.0, help="simulated horizon [s]")
    p.add_argument("--reference-seconds", type=float, default=0.5,
                   help="horizon for the (slow) SciPy reference [s]")
    args = p.parse_args()

    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    sc = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc)
    sc = dataclasses.replace(sc, horizon=args.seconds)
    with tempfile.TemporaryDirectory() as tmp:
        ctcgen.build(ROOT / "examples" / "pendulum.yaml", Path(tmp) / "pendulum")
        k = ctcgen.load(Path(tmp) / "pendulum")
        n = sc.n_steps
        results: dict[str, float] = {}
        q_ref, qd_ref, qdd_ref = sc.reference(1)
        dist = sc.disturbance(1)
        g = k.default_gains()

        def c_run() -> tuple[np.ndarray, ...]:
            return k.simulate(g, [0.0], [0.0], q_ref, qd_ref, qdd_ref, dist, dt=sc.dt,
                              control_every=1)

        results["C loop (pendulum_simulate)"] = rate(c_run, n, repeat=5)
        results["ctcgen.simulate (C loop + scenario + summary)"] = rate(lambda: simulate(k, sc), n)
        q_c = c_run()[1][:, 0]

        def python_loop() -> None:
            x, v, dt = np.zeros(1), np.zeros(1), sc.dt
            for i in range(n):
                u0 = k.computed_torque(g, x, v, q_ref[i], qd_ref[i], qdd_ref[i]) + dist[i]
                a1 = (v, k.forward_dynamics(x, v, u0))
                a2 = (v + dt / 2 * a1[1], k.forward_dynamics(x + dt / 2 * a1[0],
                                                             v + dt / 2 * a1[1], u0))
                a3 = (v + dt / 2 * a2[1], k.forward_dynamics(x + dt / 2 * a2[0],
                                                             v + dt / 2 * a2[1], u0))
                a4 = (v + dt * a3[1], k.forward_dynamics(x + dt * a3[0], v + dt * a3[1], u0))
                x = x + dt / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
                v = v + dt / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])

        results["Python RK4 loop on the C kernel"] = rate(python_loop, n, repeat=1)

        short = dataclasses.replace(sc, horizon=args.reference_seconds)
        results["Python reference (SciPy solve_ivp, SymPy model)"] = rate(
            lambda: simulate_reference(desc, short), short.n_steps, repeat=1)

        try:
            import mujoco
        except ImportError:
            mujoco = None
        if mujoco is not None:
            model = mujoco.MjModel.from_xml_string(MJCF.format(dt=sc.dt, i=1.0 / 12))
            data = mujoco.MjData(model)
            kp, kv = float(g.kp[0]), float(g.kv[0])
            M = np.zeros((1, 1))
            q_mj = np.zeros(n + 1)

            def full_mass_matrix() -> None:
                try:
                    mujoco.mj_fullM(model, data, M)  # MuJoCo >= 3.4
                except TypeError:
                    mujoco.mj_fullM(model, M, data.qM)

            def mujoco_loop() -> None:
                mujoco.mj_resetData(model, data)
                for i in range(n):
                    q_mj[i] = data.qpos[0]
                    mujoco.mj_forward(model, data)
                    full_mass_matrix()
                    e, ed = data.qpos[0] - q_ref[i, 0], data.qvel[0] - qd_ref[i, 0]
                    v_aux = qdd_ref[i, 0] - kp * e - kv * ed
                    data.ctrl[0] = (M[0, 0] * v_aux + data.qfrc_bias[0] - data.qfrc_passive[0]
                                    + dist[i, 0])
                    mujoco.mj_step(model, data)
                q_mj[n] = data.qpos[0]

            results[f"MuJoCo {mujoco.__version__} (mj_step RK4, control in Python)"] = rate(
                mujoco_loop, n, repeat=1)
            print(f"same experiment: max |q_C - q_MuJoCo| = {np.max(np.abs(q_c - q_mj)):.2e} rad")
        else:
            print("MuJoCo: not installed (pip install mujoco), skipped")

    c = results["C loop (pendulum_simulate)"]
    print(f"pendulum, RK4, dt = {sc.dt:g} s, control every step, horizon {args.seconds:g} s "
          f"({n} steps)")
    print(f"{'peer':<58} {'steps/s':>12} {'C loop / peer':>14}")
    for name, r in results.items():
        print(f"{name:<58} {r:>12.4g} {c / r:>14.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
