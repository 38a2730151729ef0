"""Where the time of NAME_forward_dynamics_derivatives goes: its parts timed alone and in
the sequence it runs them.

    python bench/fdd_breakdown.py [--robots panda7 ur5 allegro] [--batches 41] [--work DIR]

Per robot (perf.py's descriptions) it builds the kernels, then compiles one C driver that
includes the build's portable NAME.c (gcc -O2 -std=c99, plus -march=native with
--native, which is roughly what the extension's AVX-512 clones give the expression code)
and times, best of --batches passes over 1000 random states (ns per call):

- ``forward_dynamics`` and ``inverse_dynamics_derivatives`` (at random qdd) alone;
- ``fd;idd``: the two public functions called one after the other for each state (the
  second at the first's qdd): what forward_dynamics_derivatives does before its solves;
- ``forward_dynamics_derivatives``;
- ``3 solves``: its solves with the Cholesky factor of M (du/dq, du/dqd, the identity:
  ``NAME_solve_derivatives``), alone, with the copies of the two right-hand sides into
  its outputs (two memcpy of NQ x NQ) that it overwrites.

The difference between ``fd;idd`` and the sum of the two alone is what running the two
expression functions in turn costs beyond each one's own time (their code does not stay
in the instruction cache together). It prints the code sizes from ``nm``: each public
function with the expression functions it calls (forward_dynamics_derivatives: its own,
which evaluates M's factor, qdd and the derivatives in one graph; in a build from before
that, forward_dynamics' and inverse_dynamics_derivatives').
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

DRIVER = r"""
#include "@NAME@.c"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#define N @NAME_UP@_NQ
#define POOL 1000
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e9 + t.tv_nsec; }
static double Q[POOL][N], QD[POOL][N], QDD[POOL][N], U[POOL][N], L[POOL][N * N];
static double d1[N * N], d2[N * N], d3[N * N], d4[N * N], y[N];
volatile double sink;
static double uniform(double a) { return a * (2.0 * rand() / RAND_MAX - 1.0); }
int main(int argc, char **argv) {
  int batches = argc > 1 ? atoi(argv[1]) : 41, p, i, k, b;
  const char *names[] = {"forward_dynamics", "inverse_dynamics_derivatives", "fd;idd",
                         "forward_dynamics_derivatives", "3 solves"};
  double best[5];
  srand(1);
  for (p = 0; p < POOL; ++p)
    for (i = 0; i < N; ++i) {
      Q[p][i] = uniform(3); QD[p][i] = uniform(2); QDD[p][i] = uniform(2); U[p][i] = uniform(10);
    }
  for (p = 0; p < POOL; ++p) {
    @NAME@_mass_matrix(Q[p], L[p]);
    if (@NAME@_cholesky(L[p]) != 0) return 1;
  }
  for (i = 0; i < N * N; ++i) d1[i] = uniform(1);
  for (k = 0; k < 5; ++k) best[k] = 1e300;
  for (b = 0; b < batches; ++b)
    for (k = 0; k < 5; ++k) {
      double t0 = now(), t;
      for (p = 0; p < POOL; ++p) {
        switch (k) {
          case 0: @NAME@_forward_dynamics(Q[p], QD[p], U[p], d1); break;
          case 1: @NAME@_inverse_dynamics_derivatives(Q[p], QD[p], QDD[p], d1, d2); break;
          case 2: @NAME@_forward_dynamics(Q[p], QD[p], U[p], y);
                  @NAME@_inverse_dynamics_derivatives(Q[p], QD[p], y, d1, d2); break;
          case 3: @NAME@_forward_dynamics_derivatives(Q[p], QD[p], U[p], d1, d2, d3); break;
          default:
            memcpy(d2, d1, sizeof d2);
            memcpy(d3, d1, sizeof d3);
            @NAME@_solve_derivatives(L[p], d2, d3, d4);
        }
        sink = d1[0] + d2[0] + d4[0];
      }
      t = (now() - t0) / POOL;
      if (t < best[k]) best[k] = t;
    }
  for (k = 0; k < 5; ++k) printf("%s %.1f\n", names[k], best[k]);
  return 0;
}
"""


def main() -> int:
    from perf import ROBOTS, description  # bench/perf.py: the same robots and builds

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["panda7", "ur5", "allegro"],
                   choices=list(ROBOTS))
    p.add_argument("--batches", type=int, default=41)
    p.add_argument("--native", action="store_true", help="also -march=native")
    p.add_argument("--work", default=str(ROOT / "build" / "fdd_breakdown"))
    args = p.parse_args()
    from ctcgen.pipeline.stages import Progress, build_description

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    print(f"ns per call, best of {args.batches} passes over 1000 states; gcc -O2 -std=c99"
          + (" -march=native" if args.native else ""))
    print(f"{'robot':<10} {'FD':>8} {'dID':>8} {'FD+dID':>8} {'fd;idd':>8} {'dFD':>8} "
          f"{'solves':>8}  code: FD, dID, dFD [KB]")
    for robot in args.robots:
        desc = description(robot)
        out = work / robot
        build_description(desc, out, compile=False, progress=Progress(quiet=True))
        name = desc.name
        src = work / f"{robot}_driver.c"
        src.write_text(DRIVER.replace("@NAME@", name).replace("@NAME_UP@", name.upper()))
        exe = work / f"{robot}_driver"
        subprocess.run(["gcc", "-O2", "-std=c99", "-g0", "-D_POSIX_C_SOURCE=199309L",
                        *(["-march=native"] if args.native else []), f"-I{out}", str(src),
                        "-o", str(exe), "-lm"], check=True)
        t = dict(line.rsplit(" ", 1) for line in subprocess.run(
            [str(exe), str(args.batches)], capture_output=True, text=True,
            check=True).stdout.splitlines())
        t = {k: float(v) for k, v in t.items()}
        symbols = {}
        for line in subprocess.run(["nm", "-S", str(exe)], capture_output=True, text=True,
                                   check=True).stdout.splitlines():
            parts = line.split()
            if len(parts) == 4:
                symbols[parts[3]] = int(parts[1], 16)
        # each public function with the expression function it calls (gcc inlines one
        # with a single caller: then the public symbol holds it)
        sizes = {}
        for fn, calls in (("forward_dynamics", ("mass_and_bias",)),
                          ("inverse_dynamics_derivatives", ("inverse_dynamics_derivatives",)),
                          ("forward_dynamics_derivatives",
                           ("forward_dynamics_derivatives",) if
                           f"{name}_cg_forward_dynamics_derivatives" in symbols else
                           ("mass_and_bias", "inverse_dynamics_derivatives"))):
            sizes[fn] = (symbols.get(f"{name}_{fn}", 0) + sum(
                symbols.get(f"{name}_cg_{c}", 0) for c in calls)) / 1024
        fd, did = t["forward_dynamics"], t["inverse_dynamics_derivatives"]
        print(f"{robot:<10} {fd:>8.0f} {did:>8.0f} {fd + did:>8.0f} {t['fd;idd']:>8.0f} "
              f"{t['forward_dynamics_derivatives']:>8.0f} {t['3 solves']:>8.0f}  "
              + ", ".join(f"{v:.0f}" for v in sizes.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
