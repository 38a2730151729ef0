"""Generation cost of large trees (issue 15): Baxter, TALOS and random chains and trees.

    python bench/tree_build.py                     # baxter talos chain12 tree12 chain24 tree24
    python bench/tree_build.py --robots chain24 tree60 --limit 600 --markdown
    python bench/tree_build.py --robots chain12 --cflags "-O1 -std=c99"   # CTCGEN_CFLAGS

Each build runs ``ctcgen.pipeline.build_description`` (the default build: recursive
formulation, double, compiled extension) in a fresh child process, as ``generation()``
in bench/perf.py does, and is killed after ``--limit`` seconds. Reported per build: the
seconds of each pipeline stage (the ``Progress`` stage times; ``generate`` includes the
stack and code size measurement of resources.json, ``compile`` the extension), the
process's wall time, the peak resident memory (the largest of the process and of its
children, the compilers: ``getrusage`` ``ru_maxrss``), the size of NAME.c and each
kernel's operation count.

Robots: ``baxter`` (19 joints) and ``talos`` (32) are example-robot-data's
``baxter_description/urdf/baxter.urdf`` and ``talos_data/robots/talos_reduced.urdf``
(fixed roots; Baxter's gripper mimic joints loaded with ``--mimic independent``);
``chainN`` is a random serial chain of N joints and ``treeN`` a random
tree (each joint's parent a random earlier link), both with general axes, rotated joint
frames and full inertias (:func:`random_yaml`, from ``chain_yaml`` of
tests/test_verify.py). Requires the test extras (example-robot-data).
"""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

URDFS = {"baxter": "baxter_description/urdf/baxter.urdf",
         "talos": "talos_data/robots/talos_reduced.urdf"}
DEFAULT = ("baxter", "talos", "chain12", "tree12", "chain24", "tree24")


def random_yaml(n: int, seed: int, tree: bool) -> str:
    """``chain_yaml(n, seed)`` (random axes, origins, rotated frames, COMs, inertias,
    armature, friction) with full inertias (ixz, iyz added: small beside the principal
    moments, so positive definite and within the triangle inequalities) and, for a tree,
    each joint's parent a random earlier link (or the world)."""
    from test_verify import chain_yaml

    rng = np.random.default_rng(1000 + seed)
    name = f"{'tree' if tree else 'chain'}{n}"
    text = chain_yaml(n, seed, name)
    text = re.sub(r"(ixy: -?[\d.]+)\}", lambda m: f"{m.group(1)}, ixz: "
                  f"{rng.uniform(-1e-3, 1e-3):.6f}, iyz: {rng.uniform(-1e-3, 1e-3):.6f}}}",
                  text)
    if tree:
        def parent(m: re.Match[str]) -> str:
            i = int(m.group(1)) + 1
            p = int(rng.integers(-1, i))  # -1: the world
            return f"parent: {'world' if p < 0 else f'l{p}'}\n    child: l{i}"
        text = re.sub(r"parent: l(\d+)\n    child: l\d+", parent, text)
    return text


def robots_dir() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def description_path(robot: str, work: Path) -> Path:
    if robot in URDFS:
        return robots_dir() / URDFS[robot]
    m = re.fullmatch(r"(chain|tree)(\d+)", robot)
    if m is None:
        raise SystemExit(f"unknown robot {robot!r}: baxter, talos, chainN or treeN")
    path = work / f"{robot}.yaml"
    path.write_text(random_yaml(int(m.group(2)), int(m.group(2)), m.group(1) == "tree"))
    return path


CHILD = """
import json, resource as r, sys, time, warnings
t0 = time.perf_counter()
from ctcgen.description import load_description
from ctcgen.pipeline import Progress, build_description
warnings.simplefilter("ignore")
p = Progress(quiet=False)
with p.stage("describe"):
    d = load_description(sys.argv[1], mimic="independent")
build_description(d, sys.argv[2], force=True, progress=p)
peak = max(r.getrusage(r.RUSAGE_SELF).ru_maxrss, r.getrusage(r.RUSAGE_CHILDREN).ru_maxrss)
print(json.dumps({"nq": d.nq, "stages": p.times, "wall": time.perf_counter() - t0,
                  "peak_MB": peak / 1024}))
"""


def build(robot: str, work: Path, limit: float, cflags: str | None) -> dict:
    """One fresh build in a child process; its stage times, peak memory, C size and
    operation counts (or how far it got when it ran past ``limit``)."""
    src = description_path(robot, work)
    out = work / robot
    env = dict(os.environ)
    if cflags is not None:
        env["CTCGEN_CFLAGS"] = cflags
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(src), str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        return {"robot": robot, "error": f"over {limit:g} s", "progress": stderr.strip()[-300:],
                "wall": time.perf_counter() - start}
    if proc.returncode != 0:
        return {"robot": robot, "error": (stderr.strip().splitlines() or ["?"])[-1],
                "wall": time.perf_counter() - start}
    row = {"robot": robot, **json.loads(stdout.strip().splitlines()[-1]),
           "process": time.perf_counter() - start, "progress": stderr}
    manifest = json.loads((out / "manifest.json").read_text())
    row["c_MB"] = (out / f"{manifest['name']}.c").stat().st_size / 1e6
    row["ext_MB"] = sum(p.stat().st_size for p in out.glob(f"_{manifest['name']}_cffi_*")) / 1e6
    row["operations"] = {f["name"]: f["operations"] for f in manifest["functions"]
                         if f.get("operations") is not None}
    return row


STAGES = ("describe", "recursive", "generate", "compile")


def markdown(rows: list[dict]) -> str:
    head = ("| robot | nq | " + " | ".join(f"{s} [s]" for s in STAGES) +
            " | total [s] | peak RSS [GB] | NAME.c [MB] | extension [MB] | operations |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['robot']} | | {r['error']} (stage reached: "
                         f"{_reached(r.get('progress', ''))}) |" + " |" * (len(STAGES) + 3))
            continue
        ops = sum(r["operations"].values())
        lines.append(f"| {r['robot']} | {r['nq']} | " +
                     " | ".join(f"{r['stages'].get(s, 0):.1f}" for s in STAGES) +
                     f" | {r['process']:.1f} | {r['peak_MB'] / 1024:.2f} | {r['c_MB']:.1f} | "
                     f"{r['ext_MB']:.1f} | {ops} |")
    return "\n".join(lines)


def _reached(progress: str) -> str:
    words = [ln.split()[0] for ln in progress.splitlines() if ln.strip()]
    return words[-1] if words else "start"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(DEFAULT),
                    help="baxter, talos, chainN, treeN (default: %(default)s)")
    ap.add_argument("--limit", type=float, default=420, help="seconds per build (420)")
    ap.add_argument("--cflags", help="CTCGEN_CFLAGS for the builds (default: ctcgen's)")
    ap.add_argument("--markdown", action="store_true", help="a markdown table")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="tree_build-") as tmp:
        for robot in args.robots:
            row = build(robot, Path(tmp), args.limit, args.cflags)
            rows.append(row)
            if "error" in row:
                print(f"{robot}: {row['error']}; reached {_reached(row.get('progress', ''))}",
                      file=sys.stderr, flush=True)
                continue
            stages = ", ".join(f"{k} {v:.1f} s" for k, v in row["stages"].items())
            print(f"{robot} ({row['nq']} joints): {stages}; total {row['process']:.1f} s, "
                  f"peak {row['peak_MB']:.0f} MB, {row['c_MB']:.1f} MB of C, extension "
                  f"{row['ext_MB']:.1f} MB", file=sys.stderr, flush=True)
            ops = row["operations"]
            print("  operations: " + ", ".join(f"{k} {v}" for k, v in ops.items()),
                  file=sys.stderr, flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    if args.markdown:
        print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
