"""The angles read as exact multiples of pi/2, against Pinocchio reading the URDF as written.

    pip install pin example-robot-data
    python bench/snapped_vs_pinocchio.py [--robots baxter talos ur5 kinova] [--states 20]

For each robot: how many joint-origin angles and axis components the description read as
an exact multiple of pi/2 or 0 (``RobotDescription.snapped``, within 1e-10 rad), the
largest change, and the largest relative error of M, C and G of ctcgen's numpy reference
model (``ctcgen.model.reference.NumericReference``, built from the snapped description)
against ``pinocchio.crba``, ``computeCoriolisMatrix`` and ``computeGeneralizedGravity`` on
the unchanged URDF, at random states in the joint limits (max |error| / max |value| per
matrix; joints matched by name, a continuous joint's q as Pinocchio's (cos q, sin q)).
The kernels themselves are compared with that reference by ``ctcgen verify`` and the
tests.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

EXTRA = {"kinova": ("kinova_description/robots/kinova.urdf", "reject", False)}


def main(argv: list[str] | None = None) -> int:
    import perf
    import pinocchio as pin

    from ctcgen.model.reference import NumericReference

    perf.ROBOTS.update(EXTRA)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["baxter", "talos", "ur5", "kinova"])
    p.add_argument("--states", type=int, default=20)
    args = p.parse_args(argv)
    print("| robot (nq) | values snapped | largest change [rad] | M | C | G |")
    print("|---|---|---|---|---|---|")
    for robot in args.robots:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            desc = perf.description(robot)
        model = pin.buildModelFromUrdf(str(perf.robots_dir() / perf.ROBOTS[robot][0]))
        data = model.createData()
        order = [model.getJointId(name) for name in desc.joint_names]
        idx_q = [model.joints[j].idx_q for j in order]
        idx_v = [model.joints[j].idx_v for j in order]
        ref = NumericReference(desc)
        rng = np.random.default_rng(0)
        lo = np.array([j.lower if np.isfinite(j.lower) else -np.pi for j in desc.actuated])
        hi = np.array([j.upper if np.isfinite(j.upper) else np.pi for j in desc.actuated])
        errors = {"M": 0.0, "C": 0.0, "G": 0.0}
        for _ in range(args.states):
            q, qd = rng.uniform(lo, hi), rng.uniform(-2, 2, desc.nq)
            qp, vp = pin.neutral(model), np.zeros(model.nv)
            vp[idx_v] = qd
            for j, k, x in zip(order, idx_q, q, strict=True):
                if model.joints[j].nq == 2:  # continuous: (cos q, sin q)
                    qp[k:k + 2] = np.cos(x), np.sin(x)
                else:
                    qp[k] = x
            M = pin.crba(model, data, qp)
            M = np.triu(M) + np.triu(M, 1).T
            want = {"M": M[np.ix_(idx_v, idx_v)],
                    "C": pin.computeCoriolisMatrix(model, data, qp, vp)[np.ix_(idx_v, idx_v)],
                    "G": pin.computeGeneralizedGravity(model, data, qp)[idx_v]}
            got = {"M": ref.mass_matrix(q[None])[0], "C": ref.coriolis_matrix(q[None], qd[None])[0],
                   "G": ref.gravity_vector(q[None])[0]}
            for k in errors:
                errors[k] = max(errors[k], float(np.abs(got[k] - want[k]).max()
                                                 / np.abs(want[k]).max()))
        change = max((abs(s.written - s.read_as) for s in desc.snapped), default=0.0)
        print(f"| {robot} ({desc.nq}) | {len(desc.snapped)} | {change:.1e} | "
              + " | ".join(f"{errors[k]:.1e}" for k in ("M", "C", "G")) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
