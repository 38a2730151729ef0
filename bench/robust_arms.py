"""The robust law on real arms (issue 23): the Kinova (6 joints), the Panda (its 7-joint
arm, fingers fixed) and the UR5 from example-robot-data, each with an overlay that makes
every moving link's mass +-20 % and adds a payload (0 to PAYLOAD kg, 5 cm out on the last
link), the plant at the heavy extreme (every link +20 %, the full payload); plain against
robust computed torque on the same sinusoids, continuous control, against the robust
law's predicted ultimate bound. Prints, per arm, the sampled constants (and alpha by the
Euclidean measure used before, for comparison) and per law the largest weighted error
|(w0 e, e')| over the second half of the run, the largest |e| and |eta|_M / rho.

    python bench/robust_arms.py [--arms kinova panda7 ur5] [--work DIR] [--horizon 4]
                                [--dt 0.0002] [--layer 0.1 | --epsilon E]

The runs' boundary layer is ``--layer`` times the build's default epsilon (which is sized
for 1 kHz sampled control; continuous control at dt = 0.2 ms allows a narrower one), or
``--epsilon``.

The plant (a payload, which a scenario's ``plant:`` cannot express) is the sampled plant
of ctcgen.control.robust.plant at the box's heavy vertex, built as its own kernel. Builds go to
WORK (default $TMPDIR/ctcgen-bench-robust) and are reused.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from perf import fix_fingers  # bench/perf.py: the 7-joint Panda, the same as there

#: arm -> (URDF under example-robot-data's robots/, mimic policy, fingers fixed,
#: payload [kg])
ARMS = {
    "kinova": ("kinova_description/robots/kinova.urdf", "reject", False, 0.5),
    "panda7": ("panda_description/urdf/panda.urdf", "independent", True, 1.0),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject", False, 2.0),
}
SCENARIO = """horizon: {horizon}
dt: {dt}
control_rate: continuous
reference:
{reference}
"""


def robots_dir() -> Path:
    import importlib.metadata

    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def overlay_text(desc, payload: float) -> str:
    """Every moving link +-20 %, a payload on the last one (a 5 cm cube's inertia)."""
    links = "\n".join(f"    {j.child}: {{mass: 0.2}}" for j in desc.actuated)
    i = payload * 0.05 ** 2 / 6
    return (f"uncertainty:\n  links:\n{links}\n  payload: {{link: {desc.actuated[-1].child}, "
            f"mass: {payload}, com: [0, 0, 0.05], inertia: {{ixx: {i:.6g}, iyy: {i:.6g}, "
            f"izz: {i:.6g}}}}}\n")


def load(arm: str, work: Path):
    from ctcgen.description import load_description

    rel, mimic, fingers, payload = ARMS[arm]
    urdf = robots_dir() / rel
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = load_description(urdf, mimic=mimic)
        if fingers:
            plain = fix_fingers(plain)
        overlay = work / f"{arm}_uncertainty.yaml"
        overlay.write_text(overlay_text(plain, payload))
        desc = load_description(urdf, mimic=mimic, overlay=overlay)
    return fix_fingers(desc) if fingers else desc


def named_payload(desc):
    """ctcgen.control.robust's payload link and joint (a name no description can have) renamed
    ``payload``, for a build of its own."""
    from ctcgen.control import robust as rb

    def name(x: str) -> str:
        return "payload" if x == rb.PAYLOAD else x
    links = tuple(dataclasses.replace(lk, name=name(lk.name)) for lk in desc.links)
    joints = tuple(dataclasses.replace(j, name=name(j.name), child=name(j.child))
                   for j in desc.joints)
    return dataclasses.replace(desc, links=links, joints=joints)


def reference_text(desc) -> str:
    """A sinusoid per joint about the middle of its range (0 if unlimited), 0.3 rad,
    0.25 to 0.5 Hz."""
    lines = []
    for i, j in enumerate(desc.actuated):
        mid = (j.lower + j.upper) / 2 if np.isfinite(j.lower) and np.isfinite(j.upper) else 0.0
        f = 0.25 + 0.25 * i / max(desc.nq - 1, 1)
        lines.append(f"  - {{joint: {j.name}, sinusoid: {{amplitude: 0.3, frequency: {f:.3g}, "
                     f"offset: {mid:.6g}}}}}")
    return "\n".join(lines)


def euclidean_alpha(desc) -> float:
    """alpha as measured before issue 23: the largest spectral norm of M^-1 dM (SI
    units) over the same samples."""
    from ctcgen.control import robust as rb
    from ctcgen.model.reference import NumericReference

    box = rb.groups(desc)
    sm = rb.samples(desc, box)
    M0 = NumericReference(desc).mass_matrix(sm.q)
    worst = 0.0
    for s in sm.s:
        M = NumericReference(rb.plant(desc, box, s)).mass_matrix(sm.q)
        worst = max(worst, float(np.max(np.linalg.norm(np.linalg.solve(M, M - M0), ord=2,
                                                       axis=(-2, -1)))))
    return worst


def run_arm(arm: str, args: argparse.Namespace) -> list[str]:
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.control import robust as rb
    from ctcgen.control.gains import (
        auxiliary_input,
        robust_auxiliary,
        ultimate_bound,
        weighted_norm,
    )
    from ctcgen.pipeline.stages import build_kernel

    work: Path = args.work
    desc = load(arm, work)
    t0 = time.perf_counter()
    kernel = build_kernel(desc, work / arm)
    box = rb.groups(desc)
    heavy = np.array([g.hi for g in box])  # every link +20 %, the full payload
    pdesc = named_payload(dataclasses.replace(rb.plant(desc, box, heavy),
                                              name=f"{desc.name}_plant", uncertainty=None))
    plant = build_kernel(pdesc, work / f"{arm}_plant")
    built = time.perf_counter() - t0
    scenario_path = work / f"{arm}_scenario.yaml"
    scenario_path.write_text(SCENARIO.format(horizon=args.horizon, dt=args.dt,
                                             reference=reference_text(desc)))
    sc = load_scenario(scenario_path, desc)
    q_ref, qd_ref, qdd_ref = sc.reference(desc.nq)
    g = kernel.default_gains()
    default = kernel.robust_default()
    r = default.replace(epsilon=args.epsilon or args.layer * default.epsilon)
    m_min, m_max = kernel.manifest["robust"]["mass_range"]
    bound = ultimate_bound(g.kp, g.kv, r, float(np.max(np.linalg.norm(qdd_ref, axis=1))),
                           float(np.max(np.linalg.norm(qd_ref, axis=1))), mass_max=m_max)
    lines = [f"== {arm}: {desc.nq} joints, {len(box)} uncertain quantities, "
             f"M's eigenvalues {m_min:.3g} to {m_max:.3g} (built in {built:.0f} s)",
             f"  alpha by the Euclidean norm (before): {euclidean_alpha(desc):.3g}; "
             f"in the metric of M (now): {default.alpha:.4g}",
             f"  constants: alpha {default.alpha:.4g}, phi0 {default.phi0:.4g}, "
             f"phi1 {default.phi1:.4g}, phi2 {default.phi2:.4g}, default epsilon "
             f"{default.epsilon:.4g}; run with epsilon {r.epsilon:g}",
             f"  predicted ultimate bound |(w0 e, e')| <= "
             f"{'none' if bound is None else f'{bound.z:.4g}'}"]
    w0 = np.sqrt(g.kp)
    for law in ("computed_torque", "robust"):
        t, q, qd, u = kernel.simulate(g, sc.q0, sc.qd0, q_ref, qd_ref, qdd_ref, dt=sc.dt,
                                      control_every=0, integrator="rk4", plant=plant,
                                      law=law, robust=r if law == "robust" else None)
        half = len(t) // 2
        e, ed = q - q_ref, qd - qd_ref
        z = np.sqrt(np.sum((w0 * e) ** 2 + ed ** 2, axis=1))
        line = (f"  {law:<16} largest |(w0 e, e')| {np.max(z[half:]):.4g}, largest |e| "
                f"{np.max(np.abs(e[half:])):.3g} rad")
        if law == "robust":
            M = kernel.mass_matrix(q)
            qdd = plant.forward_dynamics(q, qd, u)
            v = robust_auxiliary(g.kp, g.kv, r, M, q, qd, q_ref, qd_ref, qdd_ref)
            a = auxiliary_input(g.kp, g.kv, q, qd, q_ref, qd_ref, qdd_ref)
            ratio = weighted_norm(M, qdd - v) / r.rho(weighted_norm(M, a), weighted_norm(M, qd))
            line += f", largest |eta|_M / rho {np.max(ratio):.3g}"
            if bound is not None:
                line += " (within the bound)" if np.max(z[half:]) <= bound.z else \
                    " (BEYOND the bound)"
        lines.append(line)
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    p.add_argument("--work", type=Path,
                   default=Path(tempfile.gettempdir()) / "ctcgen-bench-robust")
    p.add_argument("--horizon", type=float, default=4.0)
    p.add_argument("--dt", type=float, default=0.0002)
    p.add_argument("--layer", type=float, default=0.1,
                   help="the runs' boundary layer as a fraction of the build's default")
    p.add_argument("--epsilon", type=float, default=None,
                   help="the runs' boundary layer (in |w|_M^-1), instead of --layer")
    args = p.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    for arm in args.arms:
        for line in run_arm(arm, args):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
