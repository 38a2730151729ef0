"""`ctcgen identify` on a real arm's kind of log (issue 25, section 0): time, peak memory and
the recovered parameters.

    python bench/identify_log.py [--robot kinova|panda7|PATH] [--rows 800000] [--work DIR]
                                 [--consistent]

The log: example-robot-data's Kinova (6 joints; panda7: the Panda's 7-joint arm; or
--robot PATH) along a multisine (4
harmonics of 0.25 Hz per joint, within 90 % of the velocity limits, centred in the
position limits), u the inverse dynamics of a "true" robot (masses x1.2 / x0.8 by
link, COMs moved by (1, -0.6, 0.8) cm, viscous 0.5, Coulomb 0.3, armature 0.02 at every
joint) evaluated by CasADi, noise q +- 1e-4 rad, u +- 2 % of each joint's RMS
(Gaussian), no qd/qdd columns; --rows samples at 1 kHz, written by
`ctcgen.commands.logs.write_log` (about 260 bytes a row: 800 000 rows are 210 MB, the
issue's "200 MB CSV"). The description is the Kinova without friction and armature.

`ctcgen identify` then runs in a child process (the CLI, its progress lines on stderr):
wall time, each stage's wall and CPU time (the CLI's stage lines; the CPU seconds of
each stage from ctcgen.core.progress.Progress.cpu, printed by the child as it exits), CPU
time and peak resident memory from resource.getrusage(RUSAGE_CHILDREN).ru_maxrss (the
child's high-water mark, Python and CasADi included), and the load average before and
after (the machine may be shared: the CPU seconds are the figure to compare). Printed: the
file size, rows, time, peak memory, and the relative errors of the identified base
parameters against the true robot's (its pi under the description's base map): median
and largest. The log is deleted afterwards (--keep keeps it).

The 1e7-sample run of docs/identification.md (a 7-joint arm, 3 hours at 1 kHz; 2.8 GB
of CSV written a copy at a time, never held)::

    nice python bench/identify_log.py --robot panda7 --rows 200000 --repeat 50 --work /tmp/long
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))


def robot_path(name: str) -> Path:
    if name == "kinova":
        from tree_build import robots_dir

        return robots_dir() / "kinova_description/robots/kinova.urdf"
    return Path(name)


def load_robot(name: str) -> object:
    """The description: a path, kinova, or panda7 (example-robot-data's Panda with its
    fingers made fixed: the 7-joint arm)."""
    import ctcgen

    if name == "panda7":
        from perf import fix_fingers
        from tree_build import robots_dir

        return fix_fingers(ctcgen.load_description(
            robots_dir() / "panda_description/urdf/panda.urdf", mimic="independent"))
    return ctcgen.load_description(robot_path(name))


def make_log(robot: str, rows: int, work: Path) -> tuple[Path, Path, np.ndarray]:
    """Write the description (work/robot.yaml) and the log (work/log.csv) in blocks; return
    their paths and the true robot's base parameters."""
    import casadi as ca

    from ctcgen.commands.logs import write_log
    from ctcgen.description.yaml_format import to_yaml
    from ctcgen.model.recursive import RecursiveFormulation

    given = load_robot(robot)
    desc = dataclasses.replace(given, joints=tuple(dataclasses.replace(
        j, viscous=0.0, coulomb=0.0, armature=0.0) for j in given.joints))
    links = tuple(dataclasses.replace(
        lk, mass=lk.mass * (1.2 if i % 2 == 0 else 0.8),
        com=tuple(float(c) for c in np.array(lk.com) + np.array([0.01, -0.006, 0.008])))
        for i, lk in enumerate(given.links))
    joints = tuple(j if j.type == "fixed" else dataclasses.replace(
        j, viscous=0.5, coulomb=0.3, armature=0.02) for j in given.joints)
    true = dataclasses.replace(given, links=links, joints=joints)
    described = work / "robot.yaml"
    described.write_text(to_yaml(desc))
    nq = desc.nq
    form = RecursiveFormulation.of(true)
    q, qd, qdd = (ca.SX.sym(n, nq) for n in ("q", "qd", "qdd"))
    f = ca.Function("id", [q, qd, qdd], [form.inverse_dynamics(q, qd, qdd)])
    rng = np.random.default_rng(1)
    w = 2 * np.pi * 0.25 * np.arange(1, 5)
    coef = []
    for j in desc.actuated:
        lo, hi = (j.lower, j.upper) if np.isfinite(j.lower) else (-1.5, 1.5)
        mid, amp = 0.5 * (lo + hi), min(0.25 * (hi - lo), 1.2)
        vmax = j.velocity if 0 < j.velocity < np.inf else 2.0
        a, b = rng.normal(0, 1, 4) / np.arange(1, 5), rng.normal(0, 1, 4) / np.arange(1, 5)
        scale = min(amp / np.sum(np.hypot(a, b)), 0.9 * vmax / np.sum(np.hypot(a, b) * w))
        coef.append((mid, scale * a, scale * b))
    noise = np.random.default_rng(7)
    path = work / "log.csv"
    block = 100_000
    u_rms = None
    parts = []
    for start in range(0, rows, block):
        t = np.arange(start, min(rows, start + block)) * 1e-3
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        Q = np.column_stack([m + s @ a + c @ b for m, a, b in coef])
        QD = np.column_stack([c @ (a * w) - s @ (b * w) for _, a, b in coef])
        QDD = np.column_stack([-(s @ (a * w * w) + c @ (b * w * w)) for _, a, b in coef])
        U = np.array(f.map(len(t))(Q.T, QD.T, QDD.T)).T
        if u_rms is None:
            u_rms = np.sqrt(np.mean(U ** 2, axis=0))
        part = work / f"part{start // block}.csv"
        write_log(part, desc.joint_names, t, Q + noise.normal(0, 1e-4, Q.shape),
                  U + noise.normal(0, 1, U.shape) * 0.02 * u_rms)
        parts.append(part)
    with open(path, "w", encoding="utf-8") as out:
        for k, part in enumerate(parts):
            with open(part, encoding="utf-8") as fh:
                if k:
                    fh.readline()  # the header once
                out.write(fh.read())
            part.unlink()
    mine = RecursiveFormulation.of(desc).base_parameters()
    return described, path, mine.to_base(RecursiveFormulation.of(true).parameters())


#: The child: the CLI (python -m ctcgen.cli ARGS), printing each stage's CPU seconds
#: (Progress.cpu) as JSON on stderr as it exits.
CPU_MARK = "stage-cpu "
CHILD = f"""
import atexit, json, sys
from ctcgen.core import progress
seen = []
init = progress.Progress.__init__
def record(self, *args, **kwargs):
    init(self, *args, **kwargs)
    seen.append(self)
progress.Progress.__init__ = record
atexit.register(lambda: print({CPU_MARK!r} + json.dumps(
    {{k: v for p in seen for k, v in p.cpu.items()}}), file=sys.stderr))
from ctcgen.cli.app import main
sys.argv = ["ctcgen"] + sys.argv[1:]
raise SystemExit(main())
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="kinova",
                    help="kinova or panda7 (example-robot-data), or a path")
    ap.add_argument("--rows", type=int, default=800_000)
    ap.add_argument("--work", type=Path, help="folder for the log (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="write the log as REPEAT copies of the --rows rows one after the "
                         "other, t continued (--rows a whole number of the multisine's 4 s "
                         "periods, 4000 rows: the motion then continues smoothly; the noise "
                         "repeats): a long log in a fraction of the time")
    ap.add_argument("--consistent", action="store_true",
                    help="the consistent fit too (default: --no-consistent, least squares)")
    ap.add_argument("--keep", action="store_true", help="keep the log (default: delete it)")
    args = ap.parse_args()
    print("load average before: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()), flush=True)
    work = args.work or Path(tempfile.mkdtemp(prefix="ctcgen-bench-identify-"))
    work.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    robot, log, pi_b_true = make_log(args.robot, args.rows, work)
    if args.repeat > 1:
        if args.rows % 4000:
            raise SystemExit("--repeat needs --rows a multiple of 4000 (the period)")
        long = work / "long.csv"
        with open(log, encoding="utf-8") as fh:
            header, *lines = fh.read().splitlines()
        with open(long, "w", encoding="utf-8") as out:
            out.write(header + "\n")
            out.writelines("".join(f"{(k + r * args.rows) * 1e-3!r},{line.split(',', 1)[1]}\n"
                                  for k, line in enumerate(lines)) for r in range(args.repeat))
        del lines
        log.unlink()
        log = long.rename(log)
        args.rows *= args.repeat
    print(f"log: {log} ({log.stat().st_size / 1e6:.0f} MB, {args.rows} rows), written in "
          f"{time.perf_counter() - start:.1f} s", flush=True)
    out = work / "identified.yaml"
    command = [sys.executable, "-c", CHILD, "identify", str(robot), "--data", str(log),
               "-o", str(out), "--force",
               "--consistent" if args.consistent else "--no-consistent"]
    start = time.perf_counter()
    done = subprocess.run(command, check=False, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    print("load average after: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    if not args.keep:
        log.unlink()
    cpu_lines = [line for line in done.stderr.splitlines() if line.startswith(CPU_MARK)]
    if cpu_lines:
        print("stages (CPU):", "; ".join(f"{k} {v:.1f} s" for k, v in
                                        json.loads(cpu_lines[-1][len(CPU_MARK):]).items()))
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak = usage.ru_maxrss / 2 ** 20  # kB -> GB
    cpu = usage.ru_utime + usage.ru_stime
    # the CLI's stage lines ("accumulate 123.45 s"), its progress lines indented
    stages = [line for line in done.stderr.splitlines()
              if line.split() and line.split()[-1] == "s" and not line.startswith(" ")]
    print("stages (wall):", "; ".join(" ".join(line.replace("...", " ").split())
                                      for line in stages))
    if done.returncode:
        print(f"identify failed (exit {done.returncode})")
        return done.returncode
    import ctcgen
    from ctcgen.commands.regressor import sparse_regressor
    from ctcgen.model.recursive import RecursiveFormulation

    back = ctcgen.load_description(out)
    form = RecursiveFormulation.of(ctcgen.load_description(robot))
    nz = sparse_regressor(form)
    share = sum((p.stop - p.start + 1) ** 2 for p in nz.joints) / (nz.nq * (nz.nb + 1) ** 2)
    print(f"Y_b: {nz.nnz} structural nonzeros of {nz.nq} x {nz.nb}; the QR updates over each "
          f"joint's: {share:.0%} of the dense updates' columns squared")
    pi_b = form.base_parameters().to_base(RecursiveFormulation.of(back).parameters())
    err = np.abs(pi_b - pi_b_true) / np.maximum(np.abs(pi_b_true), 1e-3)
    print(f"identify: {wall:.1f} s wall, {cpu:.1f} s CPU, peak resident memory {peak:.2f} GB "
          f"(ru_maxrss of the child)")
    print(f"base parameters (error relative to |pi_b| at least 1e-3): median "
          f"{np.median(err):.3g}, largest {np.max(err):.3g} "
          f"(b{int(np.argmax(err))} = {form.base_parameters().base_names[int(np.argmax(err))]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
