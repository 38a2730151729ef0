"""Identification end to end, with the numbers docs/identification.md quotes.

The description is examples/arm3.yaml without friction and armature. The "true" arm3
differs from it: masses x1.2 / x0.8 (alternating by link), COMs moved by (1, -0.6,
0.8) cm, and the example's friction and armature, increased (viscous x1.5 + 0.1,
Coulomb x2 + 0.05, armature x1.3 + 0.005). It follows a multi-sine trajectory (5
harmonics of 0.2 Hz per joint) for 10 s at 1 kHz; its efforts come from its own
compiled kernel. The logs are identified against the description:

- exact: the log holds q, qd, qdd and u without noise;
- noisy: q + N(0, 1e-4) [rad or m], u + N(0, 2 % of each joint's effort RMS), and no
  qd/qdd columns (they are estimated by the filters).

Then, on another multi-sine trajectory: the RMS error of the predicted effort, and the
RMS tracking error of computed-torque control on the true robot, with the description
and with the identified model.

    python examples/identify_demo.py [--out DIR] [--long]

``--long`` also times a 100 s log (10^5 samples). The CLI run on the noisy log writes
DIR/report.md and DIR/fit.png.
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.logs import write_log
from ctcgen.pipeline import build_kernel
from ctcgen.progress import Progress
from ctcgen.recursive import RecursiveFormulation

ROOT = Path(__file__).resolve().parent.parent
RATE, DURATION = 1000.0, 10.0
Q_NOISE, U_NOISE = 1e-4, 0.02


def without_friction(desc: ctcgen.robot.RobotDescription) -> ctcgen.robot.RobotDescription:
    """``desc`` with no friction and no armature: the description to identify (as a CAD
    export gives it)."""
    return dataclasses.replace(desc, joints=tuple(dataclasses.replace(
        j, viscous=0.0, coulomb=0.0, armature=0.0) for j in desc.joints))


def true_robot(desc: ctcgen.robot.RobotDescription) -> ctcgen.robot.RobotDescription:
    links = tuple(dataclasses.replace(
        lk, mass=lk.mass * (1.2 if i % 2 == 0 else 0.8),
        com=tuple(float(c) for c in np.array(lk.com) + np.array([0.01, -0.006, 0.008])))
        for i, lk in enumerate(desc.links))
    joints = tuple(j if j.type == "fixed" else dataclasses.replace(
        j, viscous=1.5 * j.viscous + 0.1, coulomb=2.0 * j.coulomb + 0.05,
        armature=1.3 * j.armature + 0.005) for j in desc.joints)
    return dataclasses.replace(desc, links=links, joints=joints)


def multisine(desc: ctcgen.robot.RobotDescription, seed: int, t: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * 0.2 * np.arange(1, 6)
    q, qd, qdd = (np.zeros((len(t), desc.nq)) for _ in range(3))
    for k, j in enumerate(desc.actuated):
        lo, hi = (j.lower, j.upper) if np.isfinite(j.lower) else (-1.5, 1.5)
        mid, amp = 0.5 * (lo + hi), 0.2 * (hi - lo)
        a, b = rng.normal(0, 1, 5) / np.arange(1, 6), rng.normal(0, 1, 5) / np.arange(1, 6)
        scale = amp / np.sum(np.hypot(a, b))
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        q[:, k] = mid + scale * (s @ a + c @ b)
        qd[:, k] = scale * (c @ (a * w) - s @ (b * w))
        qdd[:, k] = -scale * (s @ (a * w * w) + c @ (b * w * w))
    return q, qd, qdd


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="folder for logs, builds and outputs (default: "
                                            "a temporary one)")
    p.add_argument("--long", action="store_true", help="also time a 100 s log")
    args = p.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="identify-demo-"))
    out.mkdir(parents=True, exist_ok=True)
    given = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    desc, true = without_friction(given), true_robot(given)
    from ctcgen.yaml_format import to_yaml

    (out / "arm3_description.yaml").write_text(to_yaml(desc, "examples/arm3.yaml without "
                                                              "friction and armature"))
    plant = build_kernel(true, out / "true")
    original = build_kernel(desc, out / "original")
    form = RecursiveFormulation.of(true)
    pi_b_true = form.base_parameters().to_base(form.parameters())

    t = np.arange(0.0, DURATION, 1.0 / RATE)
    q, qd, qdd = multisine(desc, 1, t)
    u = plant.inverse_dynamics(q, qd, qdd)
    write_log(out / "exact.csv", desc.joint_names, t, q, u, qd, qdd)
    rng = np.random.default_rng(7)
    u_rms = np.sqrt(np.mean(u ** 2, axis=0))
    write_log(out / "noisy.csv", desc.joint_names, t, q + rng.normal(0, Q_NOISE, q.shape),
              u + rng.normal(0, 1, u.shape) * U_NOISE * u_rms)
    print(f"arm3: {len(t)} samples at {RATE:g} Hz; effort RMS per joint "
          f"{', '.join(f'{x:.3g}' for x in u_rms)}; noise: q {Q_NOISE:g}, u "
          f"{', '.join(f'{U_NOISE * x:.3g}' for x in u_rms)}")

    q2, qd2, qdd2 = multisine(desc, 2, t)  # the validation trajectory
    u2 = plant.inverse_dynamics(q2, qd2, qdd2)

    def tracking(k: object) -> float:
        _, qs, _, _ = k.simulate(k.default_gains(), q2[0], qd2[0], q2, qd2, qdd2,  # type: ignore[attr-defined]
                                 dt=1.0 / RATE, plant=plant)
        return rms(qs - q2)

    before_u = rms(original.inverse_dynamics(q2, qd2, qdd2) - u2)
    before_e = tracking(original)
    print(f"validation trajectory: tracking RMS with the true model itself {tracking(plant):.4g} "
          "(the floor: Coulomb friction switching in the sampled loop)")
    for name, consistent in (("exact", False), ("exact", True), ("noisy", True),
                             ("noisy", False)):
        start = time.perf_counter()
        r = ctcgen.identify(desc, [out / f"{name}.csv"], consistent=consistent)
        seconds = time.perf_counter() - start
        fit = "consistent" if consistent else "least squares"
        err = float(np.max(np.abs(r.pi_b - pi_b_true) / np.abs(pi_b_true)))
        line = (f"{name:5} {fit:13}: identify {seconds:.2f} s, cond {r.cond:.4g}, max relative "
                f"error of pi_b {err:.3g}, round trip {r.roundtrip_error:.1e}")
        if name == "noisy":
            in_std = float(np.max(np.abs(r.pi_b_ls - pi_b_true) / r.std))
            line += f"\n      least-squares pi_b within {in_std:.3g} std of the truth"
        if r.problems:
            line += "\n      not physical: " + "; ".join(r.problems)
        if name == "noisy" and r.description is not None:
            path = out / f"noisy-{'c' if consistent else 'ls'}.yaml"
            r.write_yaml(path)
            k = build_kernel(ctcgen.load_description(path), out / path.stem)
            after_u = rms(k.inverse_dynamics(q2, qd2, qdd2) - u2)
            after_e = tracking(k)
            line += (f"\n      prediction RMS {before_u:.4g} -> {after_u:.4g} "
                     f"(x{before_u / after_u:.1f} better); tracking RMS {before_e:.4g} -> "
                     f"{after_e:.4g} "
                     f"(x{before_e / after_e:.1f} better)")
        print(line)
    from ctcgen.cli import main as cli

    command = ["identify", str(out / "arm3_description.yaml"), "--data", str(out / "noisy.csv"),
               "-o", str(out / "identified.yaml"), "--report", str(out / "report.md"),
               "--plot", str(out / "fit.png"), "--force"]
    print("ctcgen " + " ".join(command))
    cli(command)
    if args.long:
        tl = np.arange(0.0, 10 * DURATION, 1.0 / RATE)
        ql, qdl, qddl = multisine(desc, 3, tl)
        ul = plant.inverse_dynamics(ql, qdl, qddl)
        write_log(out / "long.csv", desc.joint_names, tl, ql + rng.normal(0, Q_NOISE, ql.shape),
                  ul + rng.normal(0, 1, ul.shape) * U_NOISE * u_rms)
        start = time.perf_counter()
        ctcgen.identify(desc, [out / "long.csv"], progress=Progress())
        seconds = time.perf_counter() - start
        print(f"long  consistent   : {len(tl)} samples, identify {seconds:.2f} s")
    print(f"outputs in {out}")


if __name__ == "__main__":
    main()
