"""Two builds of one robot, compared through their Python extensions: the same numbers
(bit for bit) and the same speed (batches interleaved, ns per state).

    python bench/compare_builds.py DIR_A DIR_B [--states 500] [--batches 80]

For each function (inverse dynamics, M, C, the inverse-dynamics derivatives, the
Slotine-Li regressor, forward dynamics) it evaluates the same random states through both
kernels' batch methods, checks that the outputs are equal bit for bit, then times
--batches batches of each, alternating A, B, A, ..., and prints the median and the fastest
batch of each and the median of the per-batch ratios B/A. Used by docs/performance.md
("Build time") on two builds of bench/build_time.py (before and after a change to how
the extension is compiled).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import ctcgen


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--states", type=int, default=500)
    ap.add_argument("--batches", type=int, default=80)
    args = ap.parse_args(argv)
    a, b = ctcgen.load(args.a), ctcgen.load(args.b)
    rng = np.random.default_rng(0)
    n, nq = args.states, a.nq
    q, qd, qdd = (rng.uniform(-2, 2, (n, nq)) for _ in range(3))
    cases = {"inverse_dynamics": (q, qd, qdd), "mass_matrix": (q,),
             "coriolis_matrix": (q, qd), "inverse_dynamics_derivatives": (q, qd, qdd),
             "regressor_sl": (q, qd, qd, qdd), "forward_dynamics": (q, qd, qdd)}
    print(f"A = {args.a}\nB = {args.b}\n{n} states per batch, {args.batches} batches each")
    print(f"{'function':32} {'A median':>10} {'B median':>10} {'A min':>8} {'B min':>8} "
          f"{'B/A':>6}")
    for f, xs in cases.items():
        if not hasattr(a, f) or not hasattr(b, f):
            continue
        np.testing.assert_array_equal(np.asarray(getattr(a, f)(*xs)),
                                      np.asarray(getattr(b, f)(*xs)), f)
        ta, tb = [], []
        for _ in range(args.batches):
            for kernel, into in ((a, ta), (b, tb)):
                start = time.perf_counter()
                getattr(kernel, f)(*xs)
                into.append((time.perf_counter() - start) / n * 1e9)
        ratio = float(np.median(np.array(tb) / np.array(ta)))
        print(f"{f:32} {np.median(ta):10.0f} {np.median(tb):10.0f} {min(ta):8.0f} "
              f"{min(tb):8.0f} {ratio:6.3f}")


if __name__ == "__main__":
    main()
