"""Generation cost of large trees (issue 15): Baxter, TALOS and random chains and trees.

    python bench/tree_build.py                     # baxter talos chain12 tree12 chain24 tree24
    python bench/tree_build.py --robots chain24 tree60 --limit 600 --markdown
    python bench/tree_build.py --robots chain12 --cflags "-O1 -std=c99"   # CTCGEN_CFLAGS
    python bench/tree_build.py --profile chain12 --markdown  # gcc on the largest functions
    python bench/tree_build.py --rewrite baxter --functions 4 --markdown  # and as pieces
    python bench/tree_build.py --robots talos --only computed_torque,forward_dynamics
    python bench/tree_build.py --robots baxter --markdown --units   # each unit's compile

Each build runs ``ctcgen.pipeline.stages.build_description`` (the default build: recursive
formulation, double, compiled extension) in a fresh child process, as ``generation()``
in bench/perf.py does, and is killed after ``--limit`` seconds. Reported per build: the
seconds of each pipeline stage (the ``Progress`` stage times), wall and CPU (of the process
and the compilers it ran: less sensitive to a shared machine; before issue 15
``generate`` included the stack and code size measurement of resources.json, since it
runs beside the extension's compile, in ``compile``), the
process's wall time, the peak resident memory (the largest of the process and of its
children, the compilers: ``getrusage`` ``ru_maxrss``; and after each stage, the process's
and the largest child's so far), the size of NAME.c and each kernel's operation count,
the 1-minute load average at the start and the end; ``--only A,B`` builds only those
functions (``ctcgen build --functions A,B``).

The idle 2-core estimate (:func:`idle_estimate`) is the wall time the build would take
on an idle machine of two cores. Since the compile overlaps the derivation (the
extension's large units are compiled as their kernels are made: ctcgen.bindings.build.
EarlyUnits), it is computed from the compile pool's record (the child wraps
``ctcgen.bindings.pool.CompilerPool`` to keep it): each unit's release (the process's own
CPU seconds when it was queued) and its compiler's CPU seconds, scheduled as the pool
does (one compiler beside the process's Python, both once only the compile is left,
the costliest released unit first), then the serial rest (the cffi module's compile and
link, the Python after the wait). ``--units`` prints that record. The formula before
(:func:`old_estimate`: the CPU seconds outside the compile stage, serial, plus the compile
stage's over 2) counts the compiles that finish during the derivation as serial, and a
build of a ctcgen without the pool (the old one, by ``PYTHONPATH``) is estimated as its
own CPU seconds plus its compilers' over 2.

Robots: ``baxter`` (19 joints) and ``talos`` (32) are example-robot-data's
``baxter_description/urdf/baxter.urdf`` and ``talos_data/robots/talos_reduced.urdf``
(fixed roots; Baxter's gripper mimic joints loaded with ``--mimic independent``);
``chainN`` is a random serial chain of N joints and ``treeN`` a random
tree (each joint's parent a random earlier link), both with general axes, rotated joint
frames and full inertias (:func:`random_yaml`, from ``chain_yaml`` of
tests/commands/test_verify.py). Requires the test extras (example-robot-data).

``--profile ROBOT`` generates ROBOT's C (no extension) and compiles each of its
``--functions`` largest expression functions alone, in a translation unit of its own,
with each of ``VARIANTS`` of flags (the extension's before and after issue 15, -O1, -O0,
and the AVX and AVX-512F clones as ``-mavx``/``-mavx512f``), reporting gcc's CPU
seconds and peak memory and the function's ns per call (best of 15 runs of 200 calls,
from a small C driver, on arbitrary inputs).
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
sys.path.insert(1, str(ROOT / "tests" / "commands"))  # test_verify's chain_yaml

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
import contextlib, json, resource as r, sys, time, warnings
t0 = time.perf_counter()
from ctcgen.description import load_description
from ctcgen.pipeline.stages import Progress, build_description
warnings.simplefilter("ignore")

def cpu():
    s, c = r.getrusage(r.RUSAGE_SELF), r.getrusage(r.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime

def own():
    s = r.getrusage(r.RUSAGE_SELF)
    return s.ru_utime + s.ru_stime

class CPUProgress(Progress):  # also the CPU seconds of each stage (this process + compilers)
    cpu, own, rss = {}, {}, {}
    @contextlib.contextmanager
    def stage(self, name, what=""):
        start, mine = cpu(), own()
        with super().stage(name, what):
            yield
        self.cpu[name], self.own[name] = cpu() - start, own() - mine
        self.rss[name] = [r.getrusage(w).ru_maxrss / 1024 for w in (r.RUSAGE_SELF,
                                                                    r.RUSAGE_CHILDREN)]

record = {"tasks": [], "waits": []}
try:  # the compile pool's record of each unit (ctcgen with bindings/pool.py)
    from ctcgen.bindings import pool as P
    close, wait = P.CompilerPool.close, P.CompilerPool.wait
    def closing(self):
        close(self)
        record["tasks"] += [{"label": t.label, "cost": t.cost, "released": t.released_cpu,
                             "cpu": t.cpu, "started": t.started, "ended": t.ended,
                             "cancelled": t.cancelled} for t in self.tasks]
    def waiting(self, tasks):
        start = own()
        try:
            return wait(self, tasks)
        finally:
            record["waits"].append([start, own()])
    P.CompilerPool.close, P.CompilerPool.wait = closing, waiting
except ImportError:
    pass
import cffi  # the cffi module's compile and link, after the pool: its compilers' CPU
compile_module = cffi.FFI.compile
def compiling(self, *args, **kwargs):
    c0 = r.getrusage(r.RUSAGE_CHILDREN)
    try:
        return compile_module(self, *args, **kwargs)
    finally:
        c1 = r.getrusage(r.RUSAGE_CHILDREN)
        record["cffi"] = c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime
cffi.FFI.compile = compiling

p = CPUProgress(quiet=False)
with p.stage("describe"):
    d = load_description(sys.argv[1], mimic="independent")
kw = {}
if sys.argv[3]:
    from ctcgen.codegen.functions import selection
    kw["functions"] = selection(sys.argv[3].split(","))
build_description(d, sys.argv[2], force=True, progress=p, **kw)
peak = max(r.getrusage(r.RUSAGE_SELF).ru_maxrss, r.getrusage(r.RUSAGE_CHILDREN).ru_maxrss)
print(json.dumps({"nq": d.nq, "stages": p.times, "cpu": p.cpu, "own": p.own, "rss": p.rss,
                  "cpu_total": cpu(), "own_total": own(), "wall": time.perf_counter() - t0,
                  "peak_MB": peak / 1024, **record}))
"""


def load() -> float:
    """The 1-minute load average (/proc/loadavg)."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")


def old_estimate(row: dict, cores: int = 2) -> float:
    """The idle estimate of a build that compiles only in its compile stage: its CPU
    seconds outside that stage (start-up and imports included), serial, plus the compile
    stage's CPU seconds over ``cores`` (the formula before the compile overlapped the
    derivation; for a build that overlaps, it counts the compiles that ran during the
    derivation as serial, an upper bound)."""
    compile_cpu = row["cpu"].get("compile", 0.0)
    return row["cpu_total"] - compile_cpu + compile_cpu / cores


def idle_estimate(row: dict, cores: int = 2) -> float:
    """The wall seconds the build would take on an idle machine of ``cores`` cores. From
    the compile pool's record where there is one (ctcgen with bindings/pool.py); without,
    this process's own CPU seconds (serial) plus its compilers' over ``cores`` (they all
    ran after its Python, in parallel: a lower bound, it takes no imbalance into account;
    the old formula, :func:`old_estimate`, also counted the compile stage's Python, the
    split into units and setuptools, as parallel). With the record: this process's own
    CPU seconds are its serial chain (one core); up to the moment it waits for the
    compilers (W, its own CPU seconds then), ``cores - 1`` compilers run beside it, then
    ``cores``, as the pool does; each unit is released at its submission (the process's own
    CPU seconds then) and takes its compiler's CPU seconds, the costliest released first.
    A task that is a Python call (resources.json's measurement, which runs its compiler
    itself) takes the compilers' CPU seconds that are neither the units' nor the cffi
    module's. After the last unit: the rest, serial (the cffi module's compile and link,
    and the process's own CPU after the wait)."""
    done = [t for t in row.get("tasks", []) if not t["cancelled"] and t["started"] is not None]
    if not done or not row.get("waits"):
        return row["own_total"] + (row["cpu_total"] - row["own_total"]) / cores
    children = row["cpu_total"] - row["own_total"]
    calls = [t for t in done if t["cpu"] is None]
    units = sum(t["cpu"] for t in done if t["cpu"] is not None)
    module = row.get("cffi", 0.0)
    tasks = [{**t, "cpu": max(0.0, children - units - module) / len(calls)
              if t["cpu"] is None else t["cpu"]} for t in done]
    wait_start, wait_end = row["waits"][-1]
    free = [0.0] * (cores - 1) + [wait_start]  # when each compiler slot is next free
    pending = sorted(tasks, key=lambda t: t["released"])
    ready: list[dict] = []
    end = 0.0
    while pending or ready:
        slot = min(range(cores), key=lambda i: free[i])
        now = free[slot]
        ready += [t for t in pending if t["released"] <= now]
        pending = [t for t in pending if t["released"] > now]
        if not ready:
            free[slot] = max(now, pending[0]["released"])
            continue
        task = max(ready, key=lambda t: t["cost"])
        ready.remove(task)
        free[slot] = now + task["cpu"]
        end = max(end, free[slot])
    tail = (module if calls else children - units) + (row["own_total"] - wait_end)
    return max(end, wait_start) + tail


def build(robot: str, work: Path, limit: float, cflags: str | None,
          only: str | None = None) -> dict:
    """One fresh build in a child process (of the functions ``only``, "A,B", if given);
    its stage times, peak memory, C size and operation counts (or how far it got when it
    ran past ``limit``)."""
    src = description_path(robot, work)
    out = work / robot
    env = dict(os.environ)
    if cflags is not None:
        env["CTCGEN_CFLAGS"] = cflags
    start, load_start = time.perf_counter(), load()
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(src), str(out), only or ""],
                            env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        done = {m.group(1): float(m.group(2)) for m in
                re.finditer(r"^(\w+) .*?(\d+\.\d+) s$", stderr, re.MULTILINE)}
        return {"robot": robot, "error": f"over {limit:g} s", "progress": stderr,
                "stages": done, "wall": time.perf_counter() - start}
    if proc.returncode != 0:
        return {"robot": robot, "error": (stderr.strip().splitlines() or ["?"])[-1],
                "wall": time.perf_counter() - start}
    row = {"robot": robot if only is None else f"{robot} ({only})",
           **json.loads(stdout.strip().splitlines()[-1]),
           "process": time.perf_counter() - start, "progress": stderr,
           "load": [load_start, load()]}
    row["estimate_old"] = old_estimate(row)
    row["estimate"] = idle_estimate(row)
    manifest = json.loads((out / "manifest.json").read_text())
    row["c_MB"] = (out / f"{manifest['name']}.c").stat().st_size / 1e6
    row["ext_MB"] = sum(p.stat().st_size for p in out.glob(f"_{manifest['name']}_cffi_*")) / 1e6
    row["operations"] = {f["name"]: f["operations"] for f in manifest["functions"]
                         if f.get("operations") is not None}
    return row


#: The flag sets of --profile: label -> gcc flags (after -std=c99 -fPIC).
VARIANTS = {"-O2 -g (before)": ["-O2", "-g"], "-O2 -g0": ["-O2", "-g0"],
            "-O1 -g0": ["-O1", "-g0"], "-O0": ["-O0"],
            "-O2 -g0 -mavx": ["-O2", "-g0", "-mavx"],
            "-O2 -g0 -mavx512f": ["-O2", "-g0", "-mavx512f"]}

DRIVER = r"""
#include <stdio.h>
#include <time.h>
int FN(const double **arg, double **res);
static double in[NARG][8192], out[NRES][8192];
int main(void) {
  const double *arg[NARG]; double *res[NRES]; double best = 1e30; int i, j, r, k;
  for (i = 0; i < NARG; ++i) {
    arg[i] = in[i];
    for (j = 0; j < 8192; ++j) in[i][j] = 0.1 * ((i * 7 + j) % 13) - 0.5;
  }
  for (i = 0; i < NRES; ++i) res[i] = out[i];
  for (r = 0; r < 15; ++r) {
    struct timespec a, b; double t;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < 200; ++k) FN(arg, res);
    clock_gettime(CLOCK_MONOTONIC, &b);
    t = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / 200;
    if (t < best) best = t;
  }
  printf("%.0f\n", best);
  return 0;
}
"""


def profile(robot: str, work: Path, count: int) -> list[dict]:
    """gcc's CPU seconds, peak memory and the code's ns/call for ``robot``'s ``count``
    largest expression functions, each alone, per flag set of VARIANTS."""
    import resource

    from ctcgen.description import load_description
    from ctcgen.pipeline.stages import build_description

    desc = load_description(description_path(robot, work), mimic="independent")
    out = work / robot
    build_description(desc, out, compile=False, force=True)
    manifest = json.loads((out / "manifest.json").read_text())
    text = (out / f"{manifest['name']}.c").read_text()
    attr = f"{manifest['NAME']}_EXPR_ATTR static int "
    first = re.search(r"/\* \w+_cg_\w+:\(", text)
    assert first is not None, "no expression function in the C"
    head = text[:first.start()]  # the includes and CasADi's helpers
    fns = sorted((fn for fn in manifest["functions"] if fn["cg"] is not None),
                 key=lambda fn: -fn["operations"])[:count]
    rows = []
    for fn in fns:
        name = fn["cg"]["name"]
        start = text.index(attr + name + "(")
        body = text[start:text.index("\n}\n", start) + 3].replace(attr, "int ", 1)
        unit = work / f"{name}.c"
        unit.write_text(head + body)
        drv = work / f"{name}_driver.c"
        drv.write_text(DRIVER.replace("FN", name).replace("NARG", str(fn["cg"]["sz_arg"]))
                       .replace("NRES", str(fn["cg"]["sz_res"])))
        for label, flags in VARIANTS.items():
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            obj = work / f"{name}.o"
            proc = subprocess.run(["gcc", "-std=c99", "-fPIC", *flags, f"-I{out}", "-c",
                                   str(unit), "-o", str(obj), "-Wno-unused-function"],
                                  capture_output=True, text=True, check=True)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            exe = work / f"{name}.x"
            subprocess.run(["gcc", "-O2", str(drv), str(obj), "-lm", "-o", str(exe)],
                           check=True, capture_output=True)
            ns = float(subprocess.run([str(exe)], capture_output=True, text=True,
                                      check=True).stdout)
            rows.append({"function": name.partition("_cg_")[2], "operations":
                         fn["operations"], "flags": label, "gcc_s":
                         after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime,
                         "gcc_MB": after.ru_maxrss / 1024, "ns": ns, "log": proc.stderr})
            print(f"{rows[-1]['function']} ({fn['operations']} operations) {label}: gcc "
                  f"{rows[-1]['gcc_s']:.1f} s CPU, {ns:.0f} ns/call", file=sys.stderr,
                  flush=True)
    return rows


HASHED = r"""
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
int FN(const double **arg, double **res);
static double in[NARG][8192], out[NRES][8192];
int main(void) {
  const double *arg[NARG]; double *res[NRES]; double best = 1e30; int i, j, r, k;
  uint64_t h = 1469598103934665603ULL;
  for (i = 0; i < NARG; ++i) {
    arg[i] = in[i];
    for (j = 0; j < 8192; ++j) in[i][j] = 0.1 * ((i * 7 + j) % 13) - 0.5 + 1e-3 * j;
  }
  for (i = 0; i < NRES; ++i) res[i] = out[i];
  for (r = 0; r < 15; ++r) {
    struct timespec a, b; double t;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < 200; ++k) FN(arg, res);
    clock_gettime(CLOCK_MONOTONIC, &b);
    t = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / 200;
    if (t < best) best = t;
  }
  for (i = 0; i < NRES; ++i)
    for (j = 0; j < 8192; ++j) {
      uint64_t u;
      memcpy(&u, &out[i][j], 8);
      h = (h ^ u) * 1099511628211ULL;
    }
  printf("%.0f %016llx\n", best, (unsigned long long)h);
  return 0;
}
"""


def rewrite_profile(robot: str, work: Path, count: int, flags: list[str],
                    names: list[str] | None = None) -> list[dict]:
    """gcc's CPU seconds (all units, and the longest one) and ns per call of ``robot``'s
    ``count`` largest expression functions compiled with ``flags``: as NAME.c holds them,
    with barriers only (:func:`ctcgen.bindings.pieces.with_barriers`), cut into pieces
    only (values through w only from one piece to another), rewritten
    (:func:`ctcgen.bindings.pieces.rewrite`: long-lived values through w, pieces, one unit
    each) and rewritten with barriers, as the extension compiles a function above
    CLONE_MAX_OPERATIONS; and a hash of every output bit, which must be one per function.
    ``names``: these functions instead of the largest."""
    import resource

    from ctcgen.bindings import pieces
    from ctcgen.description import load_description
    from ctcgen.pipeline.stages import build_description

    desc = load_description(description_path(robot, work), mimic="independent")
    out = work / robot
    build_description(desc, out, compile=False, force=True, resources=False)
    manifest = json.loads((out / "manifest.json").read_text())
    text = (out / f"{manifest['name']}.c").read_text()
    first = re.search(r"/\* \w+_cg_\w+:\(", text)
    assert first is not None, "no expression function in the C"
    head = text[:first.start()] + ('#define B() __asm__ __volatile__("" ::: "memory")\n')
    fns = sorted((fn for fn in manifest["functions"] if fn["cg"] is not None
                  and (names is None or fn["name"] in names)),
                 key=lambda fn: -fn["operations"])[:count]
    real = manifest["real"]
    rows = []
    for fn in fns:
        name = fn["cg"]["name"]
        start = re.search(rf"^/\* {name}:", text, re.MULTILINE)
        assert start is not None
        body = text[start.start():text.index("\n}\n", start.start()) + 3]
        drv = work / f"{name}_hashed.c"
        drv.write_text(HASHED.replace("FN", name).replace("NARG", str(fn["cg"]["sz_arg"]))
                       .replace("NRES", str(fn["cg"]["sz_res"])))
        r = pieces.rewrite(body)
        variants = {"as is": [body.replace(" static int ", " int ", 1)]}
        variants["barriers"] = [pieces.with_barriers(variants["as is"][0], "B()")]
        only = pieces.rewrite(body, distance=10 ** 9)  # w only between pieces
        if only is not None and only.pieces:
            protos = "".join(f"int {p}(const {real}** arg, {real}** res, volatile {real}* w);\n"
                             for p in only.pieces)
            variants["pieces only"] = [protos + only.function, *only.definitions]
        if r is not None:
            protos = "".join(f"int {p}(const {real}** arg, {real}** res, volatile {real}* w);\n"
                             for p in r.pieces)
            variants["rewritten"] = [protos + r.function, *r.definitions]
            variants["rewritten, barriers"] = [pieces.with_barriers(u, "B()")
                                               for u in variants["rewritten"]]
        for label, units in variants.items():
            times, objs = [], []
            for k, unit_text in enumerate(units):
                unit = work / f"{name}_{len(rows)}_{k}.c"
                unit.write_text(head + unit_text)
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                subprocess.run(["gcc", "-std=c99", "-fPIC", *flags, f"-I{out}", "-c", str(unit),
                                "-o", str(unit.with_suffix(".o")), "-w"], check=True)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                times.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
                objs.append(str(unit.with_suffix(".o")))
            exe = work / f"{name}.x"
            subprocess.run(["gcc", "-O2", str(drv), *objs, "-lm", "-o", str(exe)], check=True,
                           capture_output=True)
            runs = [subprocess.run([str(exe)], capture_output=True, text=True,
                                   check=True).stdout.split() for _ in range(3)]
            rows.append({"function": name.partition("_cg_")[2], "operations": fn["operations"],
                         "flags": " ".join(flags), "variant": label, "units": len(units),
                         "gcc_s": sum(times), "longest_s": max(times),
                         "ns": min(float(x[0]) for x in runs), "hash": runs[0][1]})
            print(f"{rows[-1]['function']} {label}: {len(units)} units, gcc {sum(times):.1f} s "
                  f"(longest {max(times):.1f}), {rows[-1]['ns']:.0f} ns/call, {runs[0][1]}",
                  file=sys.stderr, flush=True)
    return rows


def rewrite_markdown(rows: list[dict]) -> str:
    lines = ["| function | operations | flags | variant | units | gcc CPU [s] | longest unit [s] "
             "| ns/call | outputs |", "|---|---:|---|---|---:|---:|---:|---:|---|"]
    first: dict[str, str] = {}
    for r in rows:
        same = first.setdefault(r["function"], r["hash"]) == r["hash"]
        lines.append(f"| {r['function']} | {r['operations']} | `{r['flags']}` | {r['variant']} | "
                     f"{r['units']} | {r['gcc_s']:.1f} | {r['longest_s']:.1f} | {r['ns']:.0f} | "
                     f"{'bitwise equal' if same else '**differ**'} |")
    return "\n".join(lines)


def profile_markdown(rows: list[dict]) -> str:
    lines = ["| function | operations | flags | gcc CPU [s] | ns/call |",
             "|---|---:|---|---:|---:|"]
    lines += [f"| {r['function']} | {r['operations']} | `{r['flags']}` | {r['gcc_s']:.1f} | "
              f"{r['ns']:.0f} |" for r in rows]
    return "\n".join(lines)


STAGES = ("describe", "recursive", "generate", "compile")


def markdown(rows: list[dict]) -> str:
    head = ("| robot | nq | " + " | ".join(f"{s} [s]" for s in STAGES) +
            " | total [s] | CPU [s] | idle 2-core estimate [s] | peak RSS [GB] | NAME.c [MB] "
            "| extension [MB] | operations | load at start / end |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        if "error" in r:
            done = r.get("stages", {})
            lines.append(f"| {r['robot']} | | " + " | ".join(
                f"{done[s]:.1f}" if s in done else "" for s in STAGES) +
                f" | {r['error']} (stage reached: {_reached(r.get('progress', ''))}) |" +
                " |" * 7)
            continue
        ops = sum(r["operations"].values())
        lines.append(f"| {r['robot']} | {r['nq']} | " +
                     " | ".join(_stage(r, s) for s in STAGES) +
                     f" | {r['process']:.1f} | {r.get('cpu_total', float('nan')):.1f} | "
                     f"{_estimate(r)} | {r['peak_MB'] / 1024:.2f} | {r['c_MB']:.1f} | "
                     f"{r['ext_MB']:.1f} | {ops} | {r['load'][0]:.1f} / {r['load'][1]:.1f} |")
    return "\n".join(lines)


def _estimate(row: dict) -> str:
    """The idle estimate (:func:`idle_estimate`), with the old formula's
    (:func:`old_estimate`) after it."""
    return f"{row['estimate']:.1f} (old formula: {row['estimate_old']:.1f})"


def memory_markdown(rows: list[dict]) -> str:
    """Peak resident memory after each stage: this process's (RUSAGE_SELF) and the largest
    of its waited-for children, the compilers (RUSAGE_CHILDREN), in GB."""
    lines = ["| robot | " + " | ".join(f"after {s} [GB]" for s in STAGES) + " |",
             "|---|" + "---|" * len(STAGES)]
    for r in rows:
        if "rss" in r:
            lines.append(f"| {r['robot']} | " + " | ".join(
                "{:.2f} / {:.2f}".format(*(v / 1024 for v in r["rss"][s])) if s in r["rss"]
                else "" for s in STAGES) + " |")
    return "\n".join(lines)


def units_markdown(rows: list[dict]) -> str:
    """Each unit the pool compiled: when it was released (the process's own CPU seconds
    then), its compiler's CPU seconds, and the wall seconds from the build's first unit."""
    lines = ["| robot | unit | released at [own CPU s] | gcc CPU [s] | started / ended [s] |",
             "|---|---|---:|---:|---|"]
    for r in rows:
        tasks = [t for t in r.get("tasks", []) if t["started"] is not None]
        t0 = min((t["started"] for t in tasks), default=0.0)
        for t in r.get("tasks", []):
            cpu = "" if t["cpu"] is None else f"{t['cpu']:.2f}"
            when = "" if t["started"] is None else \
                f"{t['started'] - t0:.1f} / {t['ended'] - t0:.1f}"
            lines.append(f"| {r['robot']} | {t['label']}{' (cancelled)' if t['cancelled'] else ''}"
                         f" | {t['released']:.1f} | {cpu} | {when} |")
    return "\n".join(lines)


def _stage(row: dict, name: str) -> str:
    """Wall seconds of a stage, and its CPU seconds (process and compilers) after a /."""
    wall, cpu = row["stages"].get(name, 0.0), row.get("cpu", {}).get(name)
    return f"{wall:.1f}" if cpu is None else f"{wall:.1f} / {cpu:.1f}"


def _reached(progress: str) -> str:
    words = [ln.split()[0] for ln in progress.splitlines() if ln.strip() and
             not ln[0].isspace() and ln.split()[0] != "large"]
    return words[-1] if words else "start"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(DEFAULT),
                    help="baxter, talos, chainN, treeN (default: %(default)s)")
    ap.add_argument("--limit", type=float, default=420, help="seconds per build (420)")
    ap.add_argument("--cflags", help="CTCGEN_CFLAGS for the builds (default: ctcgen's)")
    ap.add_argument("--only", metavar="A,B",
                    help="build only these functions (ctcgen build --functions A,B)")
    ap.add_argument("--units", action="store_true",
                    help="with --markdown: also each unit the compile pool compiled")
    ap.add_argument("--markdown", action="store_true", help="a markdown table")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--profile", metavar="ROBOT",
                    help="compile ROBOT's largest functions alone with each of VARIANTS")
    ap.add_argument("--functions", type=int, default=3,
                    help="how many functions --profile or --rewrite compiles (3)")
    ap.add_argument("--rewrite", metavar="ROBOT",
                    help="compile ROBOT's largest functions as they are and as the extension's "
                         "pieces (bindings/pieces.py), gcc seconds, ns/call, output bits")
    ap.add_argument("--names", nargs="+", help="--rewrite: these functions instead")
    ap.add_argument("--rewrite-flags", default="-O1 -g0",
                    help="gcc flags for --rewrite (default: %(default)s, the large functions')")
    args = ap.parse_args()
    rows = []
    if args.rewrite:
        with tempfile.TemporaryDirectory(prefix="tree_build-") as tmp:
            rows = rewrite_profile(args.rewrite, Path(tmp), args.functions,
                                   args.rewrite_flags.split(), args.names)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
        if args.markdown:
            print(rewrite_markdown(rows))
        return 0
    if args.profile:
        with tempfile.TemporaryDirectory(prefix="tree_build-") as tmp:
            rows = profile(args.profile, Path(tmp), args.functions)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
        if args.markdown:
            print(profile_markdown(rows))
        return 0
    with tempfile.TemporaryDirectory(prefix="tree_build-") as tmp:
        for robot in args.robots:
            row = build(robot, Path(tmp), args.limit, args.cflags, args.only)
            rows.append(row)
            if "error" in row:
                print(f"{robot}: {row['error']}; reached {_reached(row.get('progress', ''))}",
                      file=sys.stderr, flush=True)
                continue
            stages = ", ".join(f"{k} {v:.1f} s" for k, v in row["stages"].items())
            print(f"{robot} ({row['nq']} joints): {stages}; total {row['process']:.1f} s, "
                  f"{row['cpu_total']:.1f} CPU s, idle estimate {_estimate(row)} s, "
                  f"peak {row['peak_MB']:.0f} MB, {row['c_MB']:.1f} MB of C, extension "
                  f"{row['ext_MB']:.1f} MB, load {row['load'][0]:.1f} / {row['load'][1]:.1f}",
                  file=sys.stderr, flush=True)
            ops = row["operations"]
            print("  operations: " + ", ".join(f"{k} {v}" for k, v in ops.items()),
                  file=sys.stderr, flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    if args.markdown:
        print(markdown(rows))
        print()
        print(memory_markdown(rows))
        if args.units:
            print()
            print(units_markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
