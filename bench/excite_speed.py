"""How long ``ctcgen excite`` takes, before and after its analytic gradients (issue 25 §0).

    python bench/excite_speed.py [--robots kinova panda7 arm3] [--restarts 4]
                                 [--before-iterations 5] [--work build/excite_speed]

Builds each robot (double, default flags; kept under --work and reused) and optimises its
excitation with the defaults (5 harmonics, 5 periods of 4 s, 100 samples per period,
seed 0) three ways, in this process, from the same random starts:

- ``before``: what ctcgen did up to this change (SLSQP's own finite differences of the
  SVD's log cond and of the efforts, numpy's BLAS threads as it sets them). Only the
  first start, for ``--before-iterations`` SLSQP iterations (0: skip): its seconds per
  iteration times the iterations of ``before, 1 thread`` below (the same method, so the
  same steps) give the extrapolated full figure, marked ``~``.
- ``before, 1 thread``: the same method with one BLAS thread (ctcgen.core.blas), in
  full: what the thread limit alone gives.
- ``after``: ``ctcgen.excite`` as it is (analytic gradient through the regressor's
  derivatives, the information matrix's eigenvalues, one BLAS thread).

For each: wall and CPU seconds (the process's, all threads), SLSQP iterations per start
and the best cond. The machine is shared: CPU seconds are the steadier figure.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

import ctcgen.commands.excite as ex  # noqa: E402
from ctcgen.core.blas import single_threaded_blas  # noqa: E402
from ctcgen.core.progress import Progress  # noqa: E402
from ctcgen.description import load_description  # noqa: E402
from ctcgen.pipeline.stages import build_kernel  # noqa: E402

URDFS = {"kinova": "kinova_description/robots/kinova.urdf",
         "panda7": "panda_description/urdf/panda.urdf"}


def description(robot: str) -> Any:
    if robot not in URDFS:
        return load_description(ROOT / "examples" / f"{robot}.yaml")
    from build_time import robots_dir
    from perf import fix_fingers

    if robot == "panda7":  # the Panda's fingers made fixed: the 7-joint arm
        desc = load_description(robots_dir() / URDFS[robot], mimic="independent")
        return dataclasses.replace(fix_fingers(desc), name="panda7")
    return load_description(robots_dir() / URDFS[robot])


def clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def run_old(problem: Any, constraints: Any, restarts: int, iterations: int | None,
            threads_one: bool) -> tuple[float, float, list[int], float]:
    """The method before the change: (wall, cpu, iterations per start, best cond)."""
    from scipy.optimize import minimize

    saved = ex.MAX_ITERATIONS
    if iterations is not None:
        ex.MAX_ITERATIONS = iterations
    try:
        w0, c0 = clocks()
        if threads_one:
            with single_threaded_blas():
                best, starts = ex._optimise(problem, constraints, minimize, 0, restarts,
                                            Progress(quiet=True), analytic=False)
        else:
            best, starts = ex._optimise(problem, constraints, minimize, 0, restarts,
                                        Progress(quiet=True), analytic=False)
        w1, c1 = clocks()
    finally:
        ex.MAX_ITERATIONS = saved
    return w1 - w0, c1 - c0, [s[2] for s in starts], math.exp(best[0])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["kinova", "panda7"])
    p.add_argument("--restarts", type=int, default=ex.RESTARTS)
    p.add_argument("--before-iterations", type=int, default=5)
    p.add_argument("--work", type=Path, default=ROOT / "build" / "excite_speed")
    args = p.parse_args()
    for robot in args.robots:
        desc = description(robot)
        kernel = build_kernel(desc, args.work / robot)
        w0, c0 = clocks()
        e = ex.excite(desc, kernel=kernel, restarts=args.restarts)
        w1, c1 = clocks()
        nb = kernel.sizes["nb"]
        print(f"{robot} (nq {desc.nq}, nb {nb}), {args.restarts} starts:")
        print(f"  after             {w1 - w0:7.1f} s wall {c1 - c0:7.1f} s CPU, iterations "
              f"{list(e.iterations)}, cond {e.cond:.4g}", flush=True)
        problem = ex._Problem(kernel, ex.joint_limits(desc), e.period, e.harmonics, e.samples)
        A, c = problem.linear()
        constraints: Any = [{"type": "ineq", "fun": lambda x, A=A, c=c: A @ x + c,
                             "jac": lambda x, A=A: A}]
        if problem.limited.any():
            constraints.append({"type": "ineq", "fun": problem.effort_margin})
        wall, cpu, its, cond = run_old(problem, constraints, args.restarts, None, True)
        print(f"  before, 1 thread  {wall:7.1f} s wall {cpu:7.1f} s CPU, iterations {its}, "
              f"cond {cond:.4g}", flush=True)
        if args.before_iterations > 0:
            w, c_, first, _ = run_old(problem, constraints, 1, args.before_iterations, False)
            total = sum(its)
            print(f"  before            ~{w / first[0] * total:6.0f} s wall "
                  f"~{c_ / first[0] * total:6.0f} s CPU (measured: {first[0]} iterations of "
                  f"start 1 in {w:.1f} s wall, {c_:.1f} s CPU; x {total} iterations)",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
