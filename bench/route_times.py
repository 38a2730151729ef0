"""Time every exact route of a kernel function, to see whether its operation count picks
the fastest where the counts are close (issue 28's "timed tie-break").

    python bench/route_times.py [--robots baxter talos] [--function coriolis_matrix]
                                [--states 256] [--batches 41]

For each robot it builds each route of ``--function`` (``coriolis_matrix``: the routes of
``ctcgen.model.recursive.coriolis_routes``; ``inverse_dynamics_derivatives``: those of
``ctcgen.codegen.functions._derivative_routes``; ``forward_dynamics``: M's Cholesky solve
and the articulated-body algorithm, ``ctcgen.codegen.functions._forward_dynamics``) as one
CasADi Function after CSE, has
CasADi write them into one C file, compiles it with a driver (gcc -O2 -std=c99, the
extension's optimisation level, no -march) and times them over the same pool of random
states, the routes interleaved batch by batch so that the load of a shared machine falls
on all of them alike. It prints per route the operation count (after CSE, sin and cos
hoisted, as the build counts them) and ns per call (median over the batches, and the
fastest batch); the route the build generates is the one with the fewest operations.
The sines and cosines are inside each route here (the same nq of them in every one).
For ``inverse_dynamics_derivatives`` the driver passes qd as qdd too (two inputs), so
its counts are those of the routes with qdd = qd substituted, a few percent off the
build's; for ``forward_dynamics`` it passes qd as u too (the counts are the build's: u
enters each route linearly).

The build itself never times anything: its output must be the same bytes on every host,
so the choice is made by the counts alone (ties: the first route in the formulation's
order). Where this bench shows a route with a higher count to be faster by more than
its run-to-run noise, that is the case for changing the route set or the order, in the
source, measured here.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "routes.h"
typedef int (*kernel_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
static kernel_t KERNELS[] = {%(kernels)s};
static work_t WORKS[] = {%(works)s};
#define NR %(nr)d
#define NQ %(nq)d
static double now(void) {
  struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec;
}
int main(int argc, char **argv) {
  int states = atoi(argv[1]), batches = atoi(argv[2]);
  double *q = malloc(sizeof(double) * states * NQ), *qd = malloc(sizeof(double) * states * NQ);
  FILE *in = fopen(argv[3], "rb");
  if (fread(q, sizeof(double), states * NQ, in) != (size_t)(states * NQ)) return 2;
  if (fread(qd, sizeof(double), states * NQ, in) != (size_t)(states * NQ)) return 2;
  fclose(in);
  static double out[NQ * NQ * 2 + 1];
  casadi_int sz[4], iw_max = 1, w_max = 1;
  for (int r = 0; r < NR; r++) {
    WORKS[r](&sz[0], &sz[1], &sz[2], &sz[3]);
    if (sz[2] > iw_max) iw_max = sz[2];
    if (sz[3] > w_max) w_max = sz[3];
  }
  casadi_int *iw = malloc(sizeof(casadi_int) * iw_max);
  double *w = malloc(sizeof(double) * w_max);
  double sink = 0;
  for (int b = 0; b < batches; b++) {
    for (int r = 0; r < NR; r++) {
      double t0 = now();
      for (int s = 0; s < states; s++) {
        const double *arg[2] = {q + s * NQ, qd + s * NQ};
        double *res[2] = {out, out + NQ * NQ};
        KERNELS[r](arg, res, iw, w, 0);
        sink += out[0];
      }
      printf("%%d %%.3f\n", r, (now() - t0) / states);
    }
  }
  fprintf(stderr, "%%g\n", sink);
  return 0;
}
"""


def routes(desc, function: str) -> dict[str, tuple]:
    """Each route of ``function`` by name: (inputs, input names, outputs)."""
    import casadi as ca

    from ctcgen.codegen.functions import _derivative_routes, _expression
    from ctcgen.model.recursive import RecursiveFormulation, coriolis_routes, crba

    f = RecursiveFormulation.of(desc)
    n = desc.nq
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    if function == "coriolis_matrix":
        M = crba(f.model, q) + ca.diag(f._joint_parameter(2))
        return {k: ([q, qd], ["q", "qd"], [v]) for k, v in
                coriolis_routes(f.model, q, qd, M).items()}
    if function == "forward_dynamics":
        from ctcgen.codegen.functions import _fd_routes

        u = ca.SX.sym("u", n)
        return {k: ([q, qd], ["q", "qd"], list(ca.Function("g", [q, qd, u], list(v))(q, qd, qd)))
                for k, v in _fd_routes(f, {"q": q, "qd": qd, "u": u}).items()}
    qdd = ca.SX.sym("qdd", n)
    x = {"q": q, "qd": qd, "qdd": qdd}
    # qdd is the second input of the driver's pair: time at qdd = qd's pool
    out = {}
    for k, (a, b) in _derivative_routes(f, x, qdd).items():
        g = ca.Function("g", [q, qd, qdd], [_expression(a), _expression(b)])
        y = g(q, qd, qd)
        out[k] = ([q, qd], ["q", "qd"], list(y))
    return out


def run(robot: str, function: str, states: int, batches: int) -> list[tuple[str, int, float,
                                                                             float]]:
    import casadi as ca
    from perf import description

    from ctcgen.model.formulation import count_operations, hoist_trig

    desc = description(robot)
    found = routes(desc, function)
    work = Path(tempfile.mkdtemp(prefix="route_times_"))
    try:
        gen = ca.CodeGenerator("routes.c", {"with_header": True})
        counts = {}
        for i, (name, (ins, names, outs)) in enumerate(found.items()):
            fn = ca.Function(f"route{i}", ins, ca.cse(outs), names,
                             [f"o{k}" for k in range(len(outs))])
            counts[name] = count_operations(hoist_trig(fn))
            gen.add(fn)
        gen.generate(str(work) + "/")
        nr = len(found)
        (work / "driver.c").write_text(DRIVER % {
            "kernels": ", ".join(f"route{i}" for i in range(nr)),
            "works": ", ".join(f"route{i}_work" for i in range(nr)), "nr": nr, "nq": desc.nq})
        subprocess.run(["gcc", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=199309L", "-o",
                        str(work / "driver"), str(work / "driver.c"), str(work / "routes.c"),
                        "-lm"], check=True, cwd=work)
        rng = np.random.default_rng(0)
        pool = np.concatenate([rng.uniform(-np.pi, np.pi, states * desc.nq),
                               rng.uniform(-2, 2, states * desc.nq)])
        pool.astype(np.float64).tofile(work / "pool.bin")
        text = subprocess.run([str(work / "driver"), str(states), str(batches),
                               str(work / "pool.bin")], check=True, capture_output=True,
                              text=True).stdout
    finally:
        shutil.rmtree(work, ignore_errors=True)
    times: dict[int, list[float]] = {}
    for line in text.split("\n"):
        if line:
            r, t = line.split()
            times.setdefault(int(r), []).append(float(t))
    return [(name, counts[name], float(np.median(times[i])), min(times[i]))
            for i, name in enumerate(found)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["baxter", "talos"])
    p.add_argument("--function", default="coriolis_matrix",
                   choices=["coriolis_matrix", "inverse_dynamics_derivatives",
                            "forward_dynamics"])
    p.add_argument("--states", type=int, default=256)
    p.add_argument("--batches", type=int, default=41)
    args = p.parse_args(argv)
    print(f"| robot | {args.function} route | operations | ns/call (median) | fastest batch |"
          " generated (fewest operations) |")
    print("|---|---|---|---|---|---|")
    for robot in args.robots:
        rows = run(robot, args.function, args.states, args.batches)
        fewest = min(rows, key=lambda r: r[1])[0]
        for name, count, median, best in rows:
            print(f"| {robot} | {name} | {count} | {median:.0f} | {best:.0f} | "
                  f"{'yes' if name == fewest else ''} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
