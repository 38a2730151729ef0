"""Run-time parameters against literal ones: the cost of ``--params runtime``, per function.

    pip install example-robot-data      # the URDFs (as bench/perf.py)
    python bench/params_runtime.py [--robots panda7 ur5] [--states 1000] [--batches 31]
                                   [--robot-file ROBOT.yaml|.urdf ...]

For each robot it builds the literal kernels and the runtime ones (the latter renamed
NAME_rt, so that one C driver links both), compiles both as the Python extension does
(NAME_ext.c: gcc -O2 -std=c99, x86-64 clones), and times every function of the header
that evaluates the model, over the same pool of random states, in batches that
interleave literal and runtime (a burst of machine noise hits both alike). It prints
ns/call (median over batches) and the runtime/literal ratio (median of the per-batch
ratios); docs/performance.md keeps the table. ``simulate`` is 10 RK4 steps with the
control law at every step; the runtime kernel gets the description's pi
(NAME_params_default), so both compute the same numbers.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

#: The robot's inputs by argument name: (pool, scale) of the random states.
POOLS = {"q": 1.0, "qd": 2.0, "qdd": 5.0, "u": 5.0, "q_ref": 1.0, "qd_ref": 2.0,
         "qdd_ref": 5.0, "qd_r": 2.0, "qdd_r": 5.0}
SIM_STEPS = 10


def load(robot: str):
    """A description: a bench/perf.py robot name, or a file path."""
    if Path(robot).suffix in (".yaml", ".urdf"):
        from ctcgen.description.loader import load_description

        return load_description(robot)
    from perf import description

    return description(robot)


def _call(fn: dict, name: str) -> str:
    """The C call of ``fn`` (a manifest entry) on state i of the pools."""
    args = []
    for a in fn["args"]:
        if a["shape"] == "params":
            args.append("&P")
        elif a["shape"] == "gains":
            args.append("&G")
        elif a["shape"] == "options":
            args.append("&OPT")
        elif a["shape"] == "samples":
            args.append("0" if a["name"] == "disturbance" else "SIM_" + a["name"].upper())
        elif a["direction"] == "out":
            args.append("OUT")
        else:
            pool = {"q0": "q", "qd0": "qd"}.get(a["name"], a["name"])
            args.append(f"{pool.upper()} + (long)i * NQ")
    return f"{name}_{fn['name']}({', '.join(args)})"


DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "@L@.h"
#include "@R@.h"
#define NQ @NQ@
#define N @N@
#define STEPS @STEPS@
static double OUT[NQ * 13 * NQ * 2 + 64];
static double SIM_T[STEPS + 1], SIM_Q[(STEPS + 1) * NQ], SIM_QD[(STEPS + 1) * NQ],
    SIM_U[(STEPS + 1) * NQ], SIM_Q_REF[(STEPS + 1) * NQ], SIM_QD_REF[(STEPS + 1) * NQ],
    SIM_QDD_REF[(STEPS + 1) * NQ];
@POOLS@
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}
int main(int argc, char **argv) {
  int batches = argc > 1 ? atoi(argv[1]) : 31, b, i;
  volatile int rc = 0;
  @L@_gains_t G;
  @R@_gains_t GR;
  @R@_params_t P;
  @L@_sim_options_t OPT;
  @R@_sim_options_t OPTR;
  unsigned seed = 1;
  for (i = 0; i < N * NQ; ++i) {
@FILL@
  }
  for (i = 0; i < (STEPS + 1) * NQ; ++i) SIM_Q_REF[i] = SIM_QD_REF[i] = SIM_QDD_REF[i] = 0.1;
  @L@_default_gains(&G);
  @R@_default_gains(&GR);
  @R@_params_default(&P);
  memset(&OPT, 0, sizeof OPT);
  memset(&OPTR, 0, sizeof OPTR);
  OPT.dt = OPTR.dt = 1e-3;
  OPT.n_steps = OPTR.n_steps = STEPS;
  OPT.control_every = OPTR.control_every = 1;
  OPT.integrator = @L_UPPER@_RK4;
  OPTR.integrator = @R_UPPER@_RK4;
@TIMED@
  return rc == 12345;
}
"""


def driver(literal: dict, runtime: dict, n: int) -> tuple[str, list[str]]:
    """The C driver timing every function both manifests share (the gains helpers,
    which take no parameters, left out), and the names timed."""
    L, R = literal["name"], runtime["name"]
    pools = "\n".join(f"static double {k.upper()}[N * NQ];" for k in POOLS) + \
        ""
    fill = "\n".join(f"    {k.upper()}[i] = {s} * (2.0 * rand_r(&seed) / RAND_MAX - 1.0);"
                     for k, s in POOLS.items())
    timed, names = [], []
    by_name = {f["name"]: f for f in runtime["functions"]}
    for fn in literal["functions"]:
        other = by_name.get(fn["name"])
        if other is None or not other["args"] or other["args"][0]["shape"] != "params":
            continue
        reps = "N / 20" if fn["name"] == "simulate" else "N"
        lit = _call(fn, L)
        rt = _call(other, R).replace("&G", "&GR").replace("&OPT", "&OPTR")
        timed.append(f"""  printf("{fn['name']}");
  for (b = -1; b < batches; ++b) {{
    double t0, t1, t2;
    t0 = now();
    for (i = 0; i < {reps}; ++i) rc += {lit};
    t1 = now();
    for (i = 0; i < {reps}; ++i) rc += {rt};
    t2 = now();
    if (b >= 0) printf(" %.3f %.3f", (t1 - t0) / ({reps}), (t2 - t1) / ({reps}));
  }}
  printf("\\n");""")
        names.append(fn["name"])
    text = (DRIVER.replace("@POOLS@", pools).replace("@FILL@", fill)
            .replace("@TIMED@", "\n".join(timed)).replace("@L_UPPER@", L.upper())
            .replace("@R_UPPER@", R.upper()).replace("@L@", L).replace("@R@", R)
            .replace("@NQ@", str(literal["nq"])).replace("@N@", str(n))
            .replace("@STEPS@", str(SIM_STEPS)))
    return text, names


def measure(robot: str, work: Path, n: int, batches: int) -> dict[str, dict[str, float]]:
    """Per function: literal and runtime ns/call (medians) and the median ratio."""
    from ctcgen.bindings.build import extension_source
    from ctcgen.pipeline.stages import build_description

    desc = load(robot)
    rt_desc = dataclasses.replace(desc, name=f"{desc.name}_rt")
    objs, manifests = [], []
    for d, params in ((desc, "literal"), (rt_desc, "runtime")):
        out = work / d.name
        build_description(d, out, force=True, compile=False, params=params)
        manifest = json.loads((out / "manifest.json").read_text())
        ext = work / f"{d.name}_ext.c"
        ext.write_text(extension_source(manifest))
        obj = work / f"{d.name}.o"
        subprocess.run(["gcc", "-O2", "-std=c99", "-c", str(ext), "-I", str(out), "-o",
                        str(obj)], check=True)
        sim = work / f"{d.name}_sim.o"
        subprocess.run(["gcc", "-O2", "-std=c99", "-c", str(out / f"{d.name}_sim.c"), "-I",
                        str(out), "-o", str(sim)], check=True)
        objs += [obj, sim]
        manifests.append(manifest)
    text, names = driver(*manifests, n)
    src = work / f"driver_{desc.name}.c"
    src.write_text(text)
    exe = work / f"driver_{desc.name}"
    subprocess.run(["gcc", "-O2", "-std=gnu99", str(src), *map(str, objs),
                    *(f"-I{work / d.name}" for d in (desc, rt_desc)), "-o", str(exe), "-lm"],
                   check=True)
    proc = subprocess.run([str(exe), str(batches)], capture_output=True, text=True, check=True)
    rows = {}
    for line in proc.stdout.splitlines():
        key, *values = line.split()
        v = np.array([float(x) for x in values]).reshape(-1, 2)
        rows[key] = {"literal_ns": float(np.median(v[:, 0])),
                     "runtime_ns": float(np.median(v[:, 1])),
                     "ratio": float(np.median(v[:, 1] / v[:, 0])),
                     "literal_ops": next(f["operations"] for f in manifests[0]["functions"]
                                         if f["name"] == key),
                     "runtime_ops": next(f["operations"] for f in manifests[1]["functions"]
                                         if f["name"] == key)}
    assert list(rows) == names
    return rows


#: The issue's target: runtime / literal <= 1.5 for these.
TARGETS = {"inverse_dynamics": 1.5, "computed_torque": 1.5}


def table(robot: str, rows: dict[str, dict[str, float]]) -> str:
    lines = [f"**{robot}**", "",
             "| function | literal ns | runtime ns | ratio | ops literal | ops runtime |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, r in rows.items():
        target = TARGETS.get(name)
        mark = "" if target is None else (" (target <= 1.5)" if r["ratio"] <= target
                                          else " (**over 1.5**)")
        ops = ("-", "-") if r["literal_ops"] is None else (r["literal_ops"], r["runtime_ops"])
        ratio = f"{r['ratio']:.3f}" if target is not None else f"{r['ratio']:.2f}"
        lines.append(f"| {name} | {r['literal_ns']:.0f} | {r['runtime_ns']:.0f} | "
                     f"{ratio}{mark} | {ops[0]} | {ops[1]} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="*", default=["panda7", "ur5"])
    ap.add_argument("--states", type=int, default=1000)
    ap.add_argument("--batches", type=int, default=31)
    ap.add_argument("--json", metavar="FILE", help="also write the numbers")
    args = ap.parse_args()
    results = {}
    with tempfile.TemporaryDirectory(prefix="ctcgen-params-") as tmp:
        for robot in args.robots:
            work = Path(tmp) / Path(robot).stem
            work.mkdir()
            results[robot] = measure(robot, work, args.states, args.batches)
            print(table(robot, results[robot]), end="\n\n", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
