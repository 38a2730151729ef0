"""The criteria of ``ctcgen excite`` compared (docs/identification.md, "ctcgen excite").

    python bench/excite.py [--restarts 4] [--noise 0.1]

Builds arm3 and the double pendulum (into a temporary folder) and, for each criterion
(``scaled``: cond of W D^-1, the default; ``unscaled``: cond of W; ``unit-norm``: cond of
W with unit-norm columns, not offered by excite, here for comparison), optimises an
excitation (5 harmonics, 5 periods of 4 s, seed 0) and prints its cond at the random
start and optimised, each joint's peak |qd| as a share of its velocity limit, the wall
time, and how well least squares recovers the base parameters from the trajectory's
efforts at 100 Hz with Gaussian noise of ``--noise`` (N m or N) added: the median and
the largest error over 20 noise draws, relative to |pi_b| (at least 1e-3).
"""
from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

import ctcgen.commands.excite as ex
from ctcgen.description import load_description
from ctcgen.pipeline.stages import build_kernel

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--restarts", type=int, default=ex.RESTARTS)
    p.add_argument("--noise", type=float, default=0.1)
    args = p.parse_args()
    scaled_log_cond = ex._Problem.log_cond
    with tempfile.TemporaryDirectory() as tmp:
        for robot in ("arm3", "double_pendulum"):
            desc = load_description(ROOT / "examples" / f"{robot}.yaml")
            kernel = build_kernel(desc, Path(tmp) / robot)
            truth = kernel.base_parameters.to_base(kernel.default_params)
            for criterion in ("scaled", "unscaled", "unit-norm"):
                if criterion == "unit-norm":
                    ex._Problem.log_cond = lambda self, x: math.log(  # type: ignore[method-assign]
                        ex.unit_norm_condition(self.regressor(x)))
                e = ex.excite(desc, kernel=kernel, restarts=args.restarts,
                              criterion="scaled" if criterion == "unit-norm" else criterion)
                ex._Problem.log_cond = scaled_log_cond  # type: ignore[method-assign]
                q, qd, qdd = e.sample(np.arange(0.0, e.duration, 0.01))
                Y = kernel.base_regressor(q, qd, qdd).reshape(-1, e.nb)
                u = kernel.inverse_dynamics(q, qd, qdd).ravel()
                rng = np.random.default_rng(1)
                errors = np.array([np.abs(np.linalg.lstsq(
                    Y, u + rng.normal(0.0, args.noise, u.shape), rcond=None)[0] - truth)
                    for _ in range(20)])
                rel = errors.mean(axis=0) / np.maximum(np.abs(truth), 1e-3)
                speeds = ", ".join(f"{lim.name} {100 * v / lim.velocity:.0f} %"
                                   for lim, v in zip(e.limits, e.peak_qd))
                print(f"{robot:16s} {criterion:9s} cond {e.cond_start:8.4g} -> {e.cond:8.4g} "
                      f"(unit-norm {e.cond_unit_norm:7.4g}, unscaled {e.cond_unscaled:7.4g}); "
                      f"|qd| {speeds}; {e.wall_time:.1f} s; noise {args.noise:g}: error "
                      f"median {np.median(rel):.3g}, max {rel.max():.3g} "
                      f"({kernel.base_parameters.base_names[int(np.argmax(rel))]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
