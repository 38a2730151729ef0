"""How fast `ctcgen tune` is: simulations per second and total time, on the 7-DOF Panda.

    pip install example-robot-data
    python bench/tune_speed.py [--robots panda7 arm3 pendulum] [--work DIR] [--repeat 3]

For each robot: its default scenario (every joint steps by 0.5 rad or m at 0.5 s,
simulated for 0.5 s + 2 settling times at dt = 1 ms, control at 1 kHz, RK4), except the
pendulum, which runs the note's experiment (examples/pendulum_scenario.yaml). It times

- ``tune --common`` and ``tune --per-joint`` (``ctcgen.commands.tune.tune``): simulations, total
  time and simulations per second (best of ``--repeat``; each repeat a fresh search,
  with no cache carried over);
- the same number of runs of the C loop alone (``Kernel.simulate`` at one settling
  time, arrays prepared once): what the search costs beyond the simulations;
- one ``ctcgen.commands.simulate`` (the full command's path: chunked C loop, the plant's qdd
  of every sample, the per-joint summary), the peer that tune does not use per run.

`panda7` is the Panda of example-robot-data with its two finger joints made fixed (as
in bench/perf.py); it is built once into --work (default build/tune_speed).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))


def kernel_and_scenario(robot: str, work: Path):
    import ctcgen
    from ctcgen.commands.scenario import default_scenario, load_scenario
    from ctcgen.pipeline.stages import build_description

    if robot == "panda7":
        from perf import description

        desc = description("panda7")
    else:
        desc = ctcgen.load_description(ROOT / "examples" / f"{robot}.yaml")
    out = work / robot
    build_description(desc, out)
    kernel = ctcgen.load(out)
    if robot == "pendulum":
        scenario = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc)
    else:
        scenario = default_scenario(desc)
    return desc, kernel, scenario


def best(fn, repeat: int):
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return min(times), value


def bench_robot(robot: str, work: Path, repeat: int) -> None:
    from ctcgen.commands.simulate import simulate
    from ctcgen.commands.tune import tune

    desc, kernel, scenario = kernel_and_scenario(robot, work)
    one_sim, _ = best(lambda: simulate(kernel, scenario, description=desc), repeat)
    refs = scenario.reference(kernel.nq)
    for mode in ("common", "per_joint"):
        wall, result = best(lambda mode=mode: tune(kernel, scenario, desc, mode=mode), repeat)
        n = result.simulations
        gains = kernel.gains_from_settling_time(list(result.settling_time))

        def loop(n: int = n, gains=gains) -> None:
            for _ in range(n):
                kernel.simulate(gains, scenario.q0, scenario.qd0, *refs, dt=scenario.dt,
                                control_every=scenario.control_every, integrator="rk4")

        alone, _ = best(loop, repeat)
        print(f"{robot:<9} {mode:<10} {scenario.n_steps:>6} {n:>5} {wall:>9.2f} "
              f"{n / wall:>7.0f} {alone:>16.2f} {one_sim * 1e3:>20.1f}")
        print("\n".join("    " + line for line in result.lines()[1:]))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["panda7", "arm3", "pendulum"])
    p.add_argument("--work", default=str(ROOT / "build" / "tune_speed"))
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    work = Path(args.work)
    print(f"{'robot':<9} {'mode':<10} {'steps':>6} {'sims':>5} {'total [s]':>9} "
          f"{'sims/s':>7} {'C loop alone [s]':>16} {'ctcgen.simulate [ms]':>20}")
    for robot in args.robots:
        bench_robot(robot, work, args.repeat)
    print(f"({np.__name__} {np.__version__}; best of {args.repeat})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
