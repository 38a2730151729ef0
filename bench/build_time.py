"""Build time: wall and CPU seconds of each stage of a fresh default build, per robot.

    python bench/build_time.py [--robots pendulum ur5 kinova panda7 allegro]
                               [--baseline REV] [--write FILE.json] [--compare FILE.json]
                               [--work DIR] [--params literal|runtime] [--markdown]
    python bench/build_time.py --from-json FILE.json   # the tables of a stored run
    python bench/build_time.py --robots panda7 --functions computed_torque,forward_dynamics
    python bench/build_time.py --robots talos --functions computed_torque,forward_dynamics \
                               --functions-only            # the subset alone (issue 28)

Each robot is built into a fresh folder under --work (default build/build_time) by a child
process (`build_description(..., force=True)`, the default options of `ctcgen build`),
which reports every stage of the pipeline (describe, derive / lower / recursive, generate,
compile) with its wall seconds and its CPU seconds: the process's own (all threads) and
its compilers' (waited-for children), measured around the stage by the child itself, so
a revision without per-stage CPU in its Progress is measured the same way. "total" is
the child process from start to exit (Python start-up and imports included).

`--baseline REV` builds each robot with the ctcgen of git revision REV too (checked out
into a temporary worktree, imported from there), just before the current one, so both
run under the same load; `--write` stores the figures, `--compare` prints them beside a
stored run's. The machine's load average (/proc/loadavg) is printed before and after
each build: wall seconds on a shared machine say little, CPU seconds are the comparable
figure. The wall time of an idle machine is estimated as the derivation's CPU seconds
(serial) plus the compile stage's CPU seconds divided by min(cores, compiler jobs)
(it runs that many compilers at once) plus the rest, serial. A revision that does not
say how many compilers it runs at once (before bindings.build.jobs) is counted as one:
an upper bound for those that ran resources.json's compile in a second process.

`--functions A,B` also builds each robot with `ctcgen build --functions A,B` (only those
functions and what they need), labelled "functions", right after the default build
("current") in the same run; `--functions-only` leaves the default build out (for a
robot whose whole build takes minutes).

`panda7` is bench/perf.py's Panda with its finger joints fixed (7 DOF); `kinova` is
example-robot-data's kinova.urdf (6 joints), `ur5` its ur5_robot.urdf, `allegro` the
Allegro right hand (16 joints in four chains), `pendulum` examples/pendulum.yaml; `talos`
(not run by default) example-robot-data's talos_data/robots/talos_reduced.urdf (32
joints), as bench/tree_build.py loads it.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = {  # name -> (file: examples/ or example-robot-data's robots/, mimic)
    "pendulum": ("examples/pendulum.yaml", "reject"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject"),
    "kinova": ("kinova_description/robots/kinova.urdf", "reject"),
    "panda7": ("panda_description/urdf/panda.urdf", "independent"),
    "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", "reject"),
    "talos": ("talos_data/robots/talos_reduced.urdf", "independent"),
}
DEFAULT_ROBOTS = ("pendulum", "ur5", "kinova", "panda7", "allegro")

#: The child: loads the robot, builds it with every Progress stage timed (wall, CPU),
#: prints one JSON line. {root}: the folder whose ctcgen is imported (a package tree).
CHILD = r"""
import json, os, sys, time, resource, warnings
from contextlib import contextmanager
sys.path.insert(0, {pkg!r})
sys.path.insert(1, {bench!r})
start = time.perf_counter()
import ctcgen
from ctcgen.core import progress as P
def cpu():
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system
wall, cpus = {{}}, {{}}
original = P.Progress.stage
@contextmanager
def stage(self, name, what=""):
    t0, c0 = time.perf_counter(), cpu()
    with original(self, name, what):
        yield
    wall[name] = wall.get(name, 0.0) + time.perf_counter() - t0
    cpus[name] = cpus.get(name, 0.0) + cpu() - c0
P.Progress.stage = stage
from ctcgen.pipeline.stages import build_description
from ctcgen.description import load_description
robot, path, mimic, out, params = {robot!r}, {path!r}, {mimic!r}, {out!r}, {params!r}
functions = {functions!r}
t0, c0 = time.perf_counter(), cpu()
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    if robot == "panda7":
        from perf import description
        desc = description("panda7")
    else:
        desc = load_description(path, mimic=mimic)
wall["describe"], cpus["describe"] = time.perf_counter() - t0, cpu() - c0
kw = {{"params": params}} if params != "literal" else {{}}
if functions is not None:
    from ctcgen.codegen.functions import selection
    kw["functions"] = selection(functions)
build_description(desc, out, force=True, progress=P.Progress(quiet=True), **kw)
ru = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
total_cpu = sum(r.ru_utime + r.ru_stime for r in ru)
jobs = None
try:
    from ctcgen.bindings.build import jobs as _jobs
    jobs = _jobs()
except ImportError:
    pass
print(json.dumps({{"wall": wall, "cpu": cpus, "total_cpu": total_cpu, "jobs": jobs,
                  "nq": desc.nq, "total_wall_in": time.perf_counter() - start}}))
"""


def robots_dir() -> Path:
    import importlib.metadata

    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def robot_path(robot: str) -> str:
    rel = ROBOTS[robot][0]
    return str(ROOT / rel) if rel.startswith("examples/") else str(robots_dir() / rel)


def package_tree(source: Path, into: Path) -> Path:
    """A folder holding ``ctcgen`` laid out as pyproject's package-dir maps it (generator/
    as ctcgen, templates/ and bindings/ inside), made of symbolic links into ``source``."""
    pkg = into / "ctcgen"
    pkg.mkdir(parents=True)
    for item in (source / "generator").iterdir():
        if item.name != "__pycache__":
            (pkg / item.name).symlink_to(item)
    (pkg / "templates").symlink_to(source / "templates")
    (pkg / "bindings").symlink_to(source / "bindings")
    return into


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def measure(robot: str, pkg: Path, out: Path, params: str,
            functions: list[str] | None = None) -> dict:
    code = CHILD.format(pkg=str(pkg), bench=str(ROOT / "bench"), robot=robot,
                        path=robot_path(robot), mimic=ROBOTS[robot][1], out=str(out),
                        params=params, functions=functions)
    before = loadavg()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False, cwd=out.parent)
    total = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{robot}: the build failed:\n{proc.stderr[-3000:]}")
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    data.update(total_wall=total, load_before=before, load_after=loadavg())
    manifest = json.loads((out / "manifest.json").read_text())
    data["functions"] = [f["name"] for f in manifest["functions"]]
    data["operations"] = sum(f["operations"] or 0 for f in manifest["functions"]
                             if f.get("cg") is not None)
    return data


def idle_estimate(data: dict, cores: int) -> float:
    """Wall seconds on an idle machine of ``cores`` cores: the compile stage's CPU over
    min(cores, its compiler jobs), the rest serial; the process's start-up and imports
    (total CPU less the stages') serial too."""
    cpu = data["cpu"]
    parallel = min(cores, data.get("jobs") or 1)
    stages = sum(cpu.values())
    rest = max(0.0, data["total_cpu"] - stages)
    return rest + sum(v for k, v in cpu.items() if k != "compile") + \
        cpu.get("compile", 0.0) / parallel


def table(results: dict[str, dict[str, dict]], cores: int) -> str:
    lines = []
    for robot, runs in results.items():
        lines.append(f"\n{robot} ({next(iter(runs.values()))['nq']} joints)")
        stages = list(dict.fromkeys(s for r in runs.values() for s in r["wall"]))
        head = "  stage       " + "".join(f"{label + ' wall':>16}{label + ' CPU':>14}"
                                         for label in runs)
        lines.append(head)
        for s in stages:
            lines.append(f"  {s:<12}" + "".join(
                f"{r['wall'].get(s, float('nan')):>16.1f}{r['cpu'].get(s, float('nan')):>14.1f}"
                for r in runs.values()))
        lines.append("  total       " + "".join(
            f"{r['total_wall']:>16.1f}{r['total_cpu']:>14.1f}" for r in runs.values()))
        lines.append(f"  idle {cores}-core estimate " + "".join(
            f"{idle_estimate(r, cores):>10.1f} s ({label})" for label, r in runs.items()))
        lines.append("  functions built, operations: " + "; ".join(
            f"{label}: {len(r['functions'])}, {r['operations']}" for label, r in runs.items()
            if "functions" in r))
        lines.append("  load average before/after: " + "; ".join(
            f"{label}: {r['load_before']} / {r['load_after']}" for label, r in runs.items()))
        if len(runs) == 2:
            (a, ra), (b, rb) = runs.items()
            lines.append(f"  CPU {b} / {a}: {rb['total_cpu'] / ra['total_cpu']:.2f}; "
                         f"idle estimate {b} / {a}: "
                         f"{idle_estimate(rb, cores) / idle_estimate(ra, cores):.2f}")
    return "\n".join(lines)


def markdown(results: dict[str, dict[str, dict]], cores: int) -> str:
    """One row per robot and revision: wall / CPU seconds of each stage, the totals, the
    idle estimate and the load average at the start."""
    stages = list(dict.fromkeys(s for runs in results.values() for r in runs.values()
                                for s in r["wall"] if s != "describe"))
    head = ["robot", "nq", "code", *(f"{s} [s]" for s in stages), "total wall [s]",
            "total CPU [s]", f"idle {cores}-core estimate [s]", "load"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for robot, runs in results.items():
        for label, r in runs.items():
            cells = [robot, str(r["nq"]), label]
            cells += [f"{r['wall'][s]:.1f} / {r['cpu'][s]:.1f}" if s in r["wall"] else "-"
                      for s in stages]
            cells += [f"{r['total_wall']:.1f}", f"{r['total_cpu']:.1f}",
                      f"{idle_estimate(r, cores):.1f}" + (" (upper bound)" if not r.get("jobs")
                                                          else ""),
                      r["load_before"].split()[0]]
            rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS), choices=ROBOTS)
    ap.add_argument("--baseline", help="git revision to compare with, built in the same run")
    ap.add_argument("--write", type=Path, help="store the figures (JSON)")
    ap.add_argument("--compare", type=Path, help="stored figures (--write) to print beside")
    ap.add_argument("--work", type=Path, default=ROOT / "build" / "build_time")
    ap.add_argument("--params", choices=("literal", "runtime"), default="literal")
    ap.add_argument("--markdown", action="store_true", help="also print a Markdown table")
    ap.add_argument("--from-json", type=Path,
                    help="print the tables of a stored run (--write) and exit")
    ap.add_argument("--functions", type=lambda t: t.split(","), metavar="A,B",
                    help="also build with --functions A,B (labelled 'functions')")
    ap.add_argument("--functions-only", action="store_true",
                    help="with --functions: leave the default build out")
    ap.add_argument("--cores", type=int, default=2,
                    help="cores of the idle machine the estimate is for (default 2)")
    args = ap.parse_args(argv)
    if args.from_json:
        data = json.loads(args.from_json.read_text())
        runs = {r: {**({v["baseline_rev"]: v["baseline"]} if "baseline" in v else {}),
                    **{k: v[k] for k in ("current", "functions") if k in v}}
                for r, v in data.items()}
        print(table(runs, args.cores))
        print(markdown(runs, args.cores))
        return
    args.work.mkdir(parents=True, exist_ok=True)
    stored = json.loads(args.compare.read_text()) if args.compare else {}
    results: dict[str, dict[str, dict]] = {}
    with tempfile.TemporaryDirectory(prefix="build_time-") as tmp:
        pkgs = {"current": package_tree(ROOT, Path(tmp) / "current")}
        if args.baseline:
            tree = Path(tmp) / "baseline-src"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree),
                            args.baseline], check=True, capture_output=True)
            pkgs = {args.baseline: package_tree(tree, Path(tmp) / "baseline"), **pkgs}
        try:
            for robot in args.robots:
                runs = {}
                if robot in stored:
                    runs[f"stored {args.compare.name}"] = stored[robot]["current"]
                variants = [(label, pkg, None) for label, pkg in pkgs.items()
                            if not (args.functions and args.functions_only)]
                if args.functions:
                    variants.append(("functions", pkgs["current"], args.functions))
                for label, pkg, functions in variants:
                    out = Path(tempfile.mkdtemp(prefix=f"{robot}-", dir=args.work))
                    runs[label] = measure(robot, pkg, out, args.params, functions)
                    print(f"{robot} {label}: {runs[label]['total_wall']:.1f} s wall, "
                          f"{runs[label]['total_cpu']:.1f} s CPU (load "
                          f"{runs[label]['load_before']})", file=sys.stderr, flush=True)
                results[robot] = runs
        finally:
            if args.baseline:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(Path(tmp) / "baseline-src")], check=False,
                               capture_output=True)
    print(f"build time, --params {args.params}, {os.cpu_count()} processors here; "
          "seconds (wall, CPU = own + compilers')"
          + (f"; 'functions': --functions {','.join(args.functions)}" if args.functions
             else ""))
    print(table(results, args.cores))
    if args.markdown:
        print(markdown(results, args.cores))
    if args.write:
        kept = ("current", "functions")
        args.write.write_text(json.dumps({r: {**{k: v for k, v in runs.items() if k in kept}, **(
            {"baseline": runs[args.baseline], "baseline_rev": args.baseline}
            if args.baseline else {})} for r, runs in results.items()}, indent=1))


if __name__ == "__main__":
    main()
