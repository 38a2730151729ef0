"""Payload identification's accuracy (``ctcgen identify --payload``, docs/identification.md,
"Payloads"): the relative errors of the payload's mass, COM (norm) and inertia about the
COM (Frobenius norm), how many of its ten parameters the log determines, and the largest
|least squares - truth| / std, over several noise seeds, per robot and per cut-off scale.

Robots and logs are those of tests/commands/test_payload.py: arm3 (examples/arm3.yaml)
with a 1 kg tool on ``tool`` (behind a fixed joint), efforts from CasADi's Newton-Euler
pass of the description with the tool as a link; the UR5 of example-robot-data with a
1.2 kg tool on ``tool0``, and its Kinova (6 joints) with a 0.8 kg tool on
``j2s6s200_end_effector`` (behind a fixed joint), efforts from pinocchio.rnea.
Multi-sine trajectories (5 harmonics of F0 per joint), 500 Hz, q +-1e-4 rad, u +-2 % of
each joint's RMS, no qd/qdd columns (the filters estimate them)::

    OPENBLAS_NUM_THREADS=1 python bench/payload_accuracy.py [--seeds 5] [--scales 1 2 3]
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "commands")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 2.0, 3.0],
                    help="cut-off = SCALE x identify's automatic cut-off (2: the default)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import test_payload as tp

    import ctcgen
    from ctcgen.commands.logs import automatic_cutoff
    from ctcgen.commands.payload import identify_payload

    given = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    true = tp.with_payload(given, "tool", tp.MASS, tp.COM, tp.INERTIA)
    arm3 = (tp.MASS, tp.COM, tp.INERTIA)

    def arm3_case(seed: int, duration: float):
        t = np.arange(0.0, duration, 1.0 / tp.RATE)
        return given, tp.log_of(true, given, t, 0.3, noise=True, seed=seed), arm3, "tool"

    def ur5_case(seed: int, duration: float):
        desc, log, _, _ = tp.pinocchio_log(tp.URDFS["ur5"][0], "tool0", tp.UR5_TOOL, duration,
                                           0.5, 0.02, seed)
        return desc, log, tp.UR5_TOOL, "tool0"

    kinova_tool = (0.8, np.array([0.005, 0.01, -0.05]),
                   np.array([2e-3, 2.5e-3, 1e-3, 1e-4, 0.0, -1e-4]))

    def kinova_case(seed: int, duration: float):
        desc, log, _, _ = tp.pinocchio_log("kinova_description/robots/kinova.urdf",
                                           "j2s6s200_end_effector", kinova_tool,
                                           duration, 0.5, 0.02, seed)
        return desc, log, kinova_tool, "j2s6s200_end_effector"

    print("robot  log    scale | mass err %      | COM err %       | inertia err %   | "
          "determined | max |z| | CPU s/fit")
    print("                    | median    max   | median    max   | median    max   |"
          "  min-max   |         |")
    for name, case, duration in (("arm3", arm3_case, 4.0), ("ur5", ur5_case, 3.0),
                                 ("kinova", kinova_case, 3.0)):
        for scale in args.scales:
            rows = []
            cpu = 0.0
            for seed in range(args.seeds):
                desc, log, truth, link = case(seed, duration)
                fc = automatic_cutoff(log, tp.RATE)[0] * scale
                start = time.process_time()
                fit = identify_payload(desc, link, [log], cutoff=min(fc, 0.2 * tp.RATE))
                cpu += time.process_time() - start
                z = np.max(np.abs(fit.pi_ls - tp.true_pi(truth)) / fit.std)
                rows.append((*tp.errors(fit, *truth), int(fit.determined.sum()), z))
            a = np.array(rows)
            print(f"{name:<6} {duration:.0f} s  {scale:4.1f}  | "
                  + " | ".join(f"{100 * np.median(a[:, k]):6.3g}  {100 * np.max(a[:, k]):6.3g}"
                               for k in range(3))
                  + f" | {int(a[:, 3].min()):4d}-{int(a[:, 3].max()):<4d}  | "
                  f"{np.max(a[:, 4]):7.3g} | {cpu / args.seeds:.2f}")


if __name__ == "__main__":
    main()
