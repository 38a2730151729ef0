"""How much roundoff NAME_composite_update makes, against its first-order bound (issue 23).

    python bench/composite_roundoff.py ROBOT [ROBOT ...] [-n STATES] [-o DIR]

Builds each ROBOT in double into DIR/NAME (skipped when up to date), then at the states
and inputs of ``ctcgen verify``'s composite_update row (its 20 of the sample) prints, per
output that has a bound (pi_hat, P, e_p; ``ctcgen.control.composite.roundoff_bounds``):

- the kernel's error in verify's measure (normwise, relative to the output's scale);
- the largest error / (u bound / scale): at most 1 where the bound holds;
- the range of u bound / scale over the states with u = 2^-53 (what verify holds the
  output to, before its floor 1e-10 and cap 1e-8) and with u = 2^-24: what a float
  build of the same function would have to be held to (above 1: no digit guaranteed),
  the reason a float build leaves the function out (docs/control.md, "Its verify row").
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.codegen.functions import TABLE
from ctcgen.commands import verify as V
from ctcgen.control.composite import reference_bounds
from ctcgen.model.reference import NumericReference

OUTPUTS = {0: "pi_hat", 1: "P", 6: "e_p"}
COLUMN = {0: 0, 1: 1, 6: 2}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="+")
    ap.add_argument("-n", type=int, default=200, help="verify's sample size (default 200)")
    ap.add_argument("-o", default="/tmp/ctcgen-composite-roundoff", help="build folder")
    args = ap.parse_args(argv)
    fn = next(f for f in TABLE if f.name == "composite_update")
    print(f"{'robot':<14} {'output':<7} {'error':>9} {'err/bound':>9} "
          f"{'double bound/scale':>21} {'float bound/scale':>21}")
    for robot in args.robots:
        desc = ctcgen.load_description(robot)
        out = Path(args.o) / desc.name
        ctcgen.build(robot, out, resources=False)
        k = ctcgen.load(out)
        s = V.sample_states(desc, args.n, 0)
        q = s["q"]
        g = k.gains_from_settling_time(np.linspace(0.5, 2.0, desc.nq))
        x = {**s, "g": g, "kp": np.broadcast_to(g.kp, q.shape),
             "kv": np.broadcast_to(g.kv, q.shape), **V._adaptive_inputs(k, q.shape[0], 0)}
        x.update(V._composite_inputs(k, x, 0))
        x = V._states_of(fn, x, q.shape[0])
        got = V._kernel_value(k, fn, x)
        ref = NumericReference(desc)
        want = V._reference_value(ref, fn, x)
        b = reference_bounds(ref, x["a"], x["c"], *(x[a] for a in (
            "q", "qd", "q_ref", "qd_ref", "qdd_ref", "u", "pi_hat", "P", "Fp", "Fr", "Fu",
            "Yr")), want[0])
        for i, name in OUTPUTS.items():
            w = want[i].reshape(b.shape[0], -1)
            scale = np.abs(w).max(axis=1)
            scale = np.maximum(scale, 1e-3 * scale.max())
            err = np.abs(got[i].reshape(w.shape) - w).max(axis=1) / scale
            rel = b[:, COLUMN[i]] / scale
            d, f = 2.0 ** -53 * rel, 2.0 ** -24 * rel
            print(f"{desc.name:<14} {name:<7} {err.max():9.2e} {np.max(err / d):9.3f} "
                  f"{d.min():9.2e} .. {d.max():9.2e} {f.min():9.2e} .. {f.max():9.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
