"""How long `ctcgen show` takes, in CPU seconds, on the robots of the URDF sweep (issue 23).

    pip install example-robot-data
    python bench/show_time.py                      # the default set, a table on stdout
    python bench/show_time.py --only kinova talos  # robots whose name contains a word
    python bench/show_time.py --all                # every URDF of example-robot-data

Each robot runs in a fresh child process, as a user's ``ctcgen show FILE`` would: load the
description, ``ctcgen.commands.show.show_lines``, print. The table gives the child's whole CPU time
(user + system, interpreter start-up and imports included), the CPU time of
``show_lines`` alone, the wall time, and the size of the output. CPU time, not wall time,
is the figure to compare: on a shared machine the wall time depends on the other work.
The peer in the same run is a child that only imports ctcgen, SymPy and CasADi (the
start-up that every command pays). The target of issue 23 is <= 10 CPU seconds per robot.

`panda7` is the Panda with its two finger joints made fixed (bench/perf.py); the full
Panda and the other files with mimic joints run with ``--mimic independent``.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

#: name -> (file under example-robot-data's robots folder, --mimic)
ROBOTS: dict[str, tuple[str, str]] = {
    "kinova": ("kinova_description/robots/kinova.urdf", "reject"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject"),
    "panda": ("panda_description/urdf/panda.urdf", "independent"),
    "z1": ("z1_description/urdf/z1.urdf", "reject"),
    "so100": ("so_arm_description/urdf/so100.urdf", "reject"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "reject"),
    "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", "reject"),
    "baxter": ("baxter_description/urdf/baxter.urdf", "independent"),
    "centauro": ("centauro_description/urdf/centauro.urdf", "reject"),
    "talos": ("talos_data/robots/talos_full_v2.urdf", "independent"),
    "g1_hands": ("g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf", "reject"),
}

CHILD = r"""
import json, sys, time, warnings
sys.path.insert(0, {bench!r})
robot, path, mimic = {robot!r}, {path!r}, {mimic!r}
from ctcgen.description import load_description
from ctcgen.commands.show import show_lines
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    if robot == "panda7":
        from perf import description
        desc = description("panda7")
    else:
        desc = load_description(path, mimic=mimic)
start = time.process_time()
text = "\n".join(show_lines(desc)) + "\n"
print(json.dumps({{"nq": desc.nq, "show_cpu": time.process_time() - start,
                  "bytes": len(text.encode()), "lines": text.count("\n")}}))
"""


def child(code: str, timeout: float) -> tuple[float, float, str]:
    """(CPU seconds, wall seconds, stdout) of ``python -c code``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                         text=True, timeout=timeout, cwd=ROOT)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if run.returncode != 0:
        raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr else "failed")
    return cpu, wall, run.stdout


def main() -> int:
    from perf import robots_dir

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="*", help="robots whose name contains one of these words")
    p.add_argument("--all", action="store_true", help="every URDF of example-robot-data")
    p.add_argument("--cap", type=float, default=600, help="seconds per robot (default 600)")
    args = p.parse_args()
    robots = {"panda7": ("", "reject"), **ROBOTS}
    if args.all:
        robots = {str(f.relative_to(robots_dir())): (str(f.relative_to(robots_dir())),
                                                     "independent")
                  for f in sorted(robots_dir().rglob("*.urdf"))}
    if args.only:
        robots = {k: v for k, v in robots.items() if any(w in k for w in args.only)}
    peer, _, _ = child("import ctcgen.cli.app, ctcgen.commands.show, sympy, casadi", args.cap)
    print("peer: python -c 'import ctcgen.cli.app, ctcgen.commands.show, sympy, casadi': "
          f"{peer:.2f} s CPU")
    print(f"{'robot':<24} {'nq':>3} {'CPU [s]':>8} {'show_lines CPU [s]':>19} "
          f"{'wall [s]':>9} {'output':>9}")
    worst = 0.0
    for name, (rel, mimic) in robots.items():
        path = str(robots_dir() / rel) if rel else ""
        code = CHILD.format(bench=str(ROOT / "bench"), robot=name, path=path, mimic=mimic)
        try:
            cpu, wall, out = child(code, args.cap)
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            print(f"{name:<24} {'':>3} {'-':>8} {'-':>19} {'-':>9} {'':>9}  "
                  f"{str(exc)[:80]}")
            continue
        r = json.loads(out.strip().splitlines()[-1])
        worst = max(worst, cpu)
        print(f"{name:<24} {r['nq']:>3} {cpu:>8.2f} {r['show_cpu']:>19.2f} {wall:>9.1f} "
              f"{r['bytes'] / 1000:>7.1f}KB", flush=True)
    print(f"largest CPU time: {worst:.2f} s (target <= 10 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
