"""Why the portable NAME.c is slower than the Python extension on x86-64: one build's C
compiled several ways, timed by one C driver, and the instructions of its expression
functions counted.

    python bench/portable_gap.py [--robot panda] [--rounds 5] [--work DIR]

Variants (each linked into the same C driver, run in turn --rounds times; the figure is
each function's fastest batch over all rounds, ns per call over 1000 random states):

- ``portable``: NAME.c, gcc -O2 -std=c99 (what a C or firmware user compiles);
- ``portable+clones``: the same with ``-DNAME_EXPR_ATTR='__attribute__((target_clones(
  "avx", "default")))'``, NAME.c's hook for its expression functions (no change to the file);
- ``portable -mavx``: the same file for a processor known to have AVX;
- ``extension``: what the Python extension runs (bench/perf.py --source extension: its
  split units with its compile command; AVX-512 or AVX clones of the expression code and of
  NAME_sincos, whichever this processor has);
- ``extension, no clones``: the same with NAME_NO_TARGET_CLONES (baseline x86-64);
- ``extension, sincos not cloned``: the extension as it was before NAME_sincos got the
  clones' attribute too (the expression code cloned, NAME_sincos baseline).

Then, from ``objdump -d``: per expression function, the instructions of the baseline code
(portable) and of the extension's AVX clone, and how many of them are register-to-register
copies (``movapd``/``movaps``/``movq`` between xmm registers), which SSE2's two-operand
forms need and AVX's three-operand forms do not.
"""
from __future__ import annotations

import argparse
import collections
import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

import perf  # noqa: E402  (bench/perf.py: descriptions, builds, ours_c)

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "@NAME@.h"
#define NQ @NAME_UP@_NQ
#define POOL 1000
/* this thread's CPU time: not what other processes take of the core */
static double now(void) { struct timespec t; clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e9 + t.tv_nsec; }
static volatile double sink;
static double q[POOL][NQ], qd[POOL][NQ], qdd[POOL][NQ], u[POOL][NQ];
static double out[NQ * NQ], d1[NQ * NQ], d2[NQ * NQ], d3[NQ * NQ];
static @NAME@_gains_t g;
static double uniform(double a) { return a * (2.0 * rand() / RAND_MAX - 1.0); }
#define TIME(label, call) do { double best = 1e300; int b, i; \
  for (b = 0; b <= batches; ++b) { double t0 = now(), dt; \
    for (i = 0; i < POOL; ++i) { call; sink = out[0] + d1[0]; } \
    dt = (now() - t0) / POOL; if (b > 0 && dt < best) best = dt; } \
  printf("%s %.1f\n", label, best); } while (0)
int main(int argc, char **argv) {
  int batches = argc > 1 ? atoi(argv[1]) : 41, p, j;
  srand(1);
  for (p = 0; p < POOL; ++p)
    for (j = 0; j < NQ; ++j) {
      q[p][j] = uniform(2.5); qd[p][j] = uniform(2); qdd[p][j] = uniform(5); u[p][j] = uniform(5);
    }
  @NAME@_default_gains(&g);
@CALLS@
  return 0;
}
"""
CALLS = {  # function -> the driver's call for state i
    "computed_torque": "@NAME@_computed_torque(&g, q[i], qd[i], u[i], qd[i], qdd[i], out)",
    "inverse_dynamics": "@NAME@_inverse_dynamics(q[i], qd[i], qdd[i], out)",
    "mass_matrix": "@NAME@_mass_matrix(q[i], out)",
    "gravity_vector": "@NAME@_gravity_vector(q[i], out)",
    "coriolis_matrix": "@NAME@_coriolis_matrix(q[i], qd[i], out)",
    "forward_dynamics": "@NAME@_forward_dynamics(q[i], qd[i], u[i], out)",
    "nonlinear_effects": "@NAME@_nonlinear_effects(q[i], qd[i], out)",
    "inverse_dynamics_derivatives":
        "@NAME@_inverse_dynamics_derivatives(q[i], qd[i], qdd[i], d1, d2)",
    "forward_dynamics_derivatives":
        "@NAME@_forward_dynamics_derivatives(q[i], qd[i], u[i], d1, d2, d3)",
}
VARIANTS = ("portable", "portable+clones", "portable -mavx", "extension",
            "extension, no clones", "extension, sincos not cloned")


def compile_variant(variant: str, name: str, manifest: dict, out: Path, work: Path
                    ) -> list[str]:
    """The objects of our C for one variant."""
    work.mkdir(parents=True, exist_ok=True)
    if variant == "extension, sincos not cloned":  # the extension before NAME_sincos's clones
        from ctcgen.bindings import build

        keep, build.trig_used = build.trig_used, lambda manifest: False
        try:
            return perf.ours_c(name, manifest, out, work, "extension", "all")
        finally:
            build.trig_used = keep
    if variant.startswith("extension"):
        clones = "none" if "no clones" in variant else "all"
        return perf.ours_c(name, manifest, out, work, "extension", clones)
    extra = {"portable": [], "portable -mavx": ["-mavx"], "portable+clones": [
        f'-D{name.upper()}_EXPR_ATTR=__attribute__((target_clones("avx", "default")))']}
    obj, stamp = work / f"{name}.o", work / f"{name}.o.sha256"
    command = ["gcc", "-O2", "-std=c99", *extra[variant], "-c", str(out / f"{name}.c"),
               "-I", str(out), "-o", str(obj)]
    key = hashlib.sha256("\0".join([*command, (out / f"{name}.c").read_text()]).encode()
                         ).hexdigest()
    if not (obj.is_file() and stamp.is_file() and stamp.read_text() == key):
        subprocess.run(command, check=True)
        stamp.write_text(key)
    return [str(obj)]


def instructions(obj: str, symbol: str) -> tuple[int, int] | None:
    """(instructions, xmm register-to-register copies) of the function ``symbol`` (a
    regular expression of its full name) in the object, None if it is not there."""
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", obj], capture_output=True,
                          text=True, check=True).stdout
    for block in re.split(r"\n(?=[0-9a-f]+ <)", text):
        m = re.match(r"[0-9a-f]+ <([^>]+)>:", block)
        if m and re.fullmatch(symbol, m.group(1)):
            lines = [ln.split("\t", 1)[1] for ln in block.splitlines()[1:] if "\t" in ln]
            copies = sum(1 for ln in lines
                         if re.match(r"v?mov(apd|aps|q)\s+%xmm\d+,%xmm\d+$", ln.strip()))
            return len(lines), copies
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="panda", choices=list(perf.ROBOTS))
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--batches", type=int, default=41)
    p.add_argument("--work", default=str(ROOT / "build" / "portable_gap"))
    p.add_argument("--reuse-build", action="store_true",
                   help="use the build already in --work/NAME (e.g. bench/perf.py's)")
    args = p.parse_args()
    work = Path(args.work).resolve()
    desc = perf.description(args.robot)
    out = work / desc.name
    if not (args.reuse_build and (out / "manifest.json").is_file()):
        perf.generation(args.robot, out)
    manifest = json.loads((out / "manifest.json").read_text())
    name = manifest["name"]
    built = {f["name"] for f in manifest["functions"]}
    calls = "\n".join(f'  TIME("{f}", {c});' for f, c in CALLS.items() if f in built)
    driver = work / "gap_driver.c"
    driver.write_text(DRIVER.replace("@CALLS@", calls).replace("@NAME_UP@", name.upper())
                      .replace("@NAME@", name))
    exes, objects = {}, {}
    for k, variant in enumerate(VARIANTS):
        objects[variant] = compile_variant(variant, name, manifest, out, work / f"v{k}")
        exes[variant] = work / f"v{k}" / "driver"
        subprocess.run(["gcc", "-O2", "-std=c99", str(driver), "-I", str(out),
                        *objects[variant], "-lm", "-o", str(exes[variant])], check=True)
    best: dict[str, dict[str, float]] = collections.defaultdict(dict)
    for _ in range(args.rounds):
        for variant, exe in exes.items():
            res = subprocess.run([str(exe), str(args.batches)], capture_output=True,
                                 text=True, check=True)
            for line in res.stdout.splitlines():
                f, ns = line.rsplit(" ", 1)
                best[f][variant] = min(best[f].get(variant, 1e300), float(ns))
    first = VARIANTS[0]
    print(f"## {args.robot}: fastest batch, ns per call (in brackets: / {first})\n")
    print("| function | " + " | ".join(VARIANTS) + " | portable / extension |")
    print("|---|" + "---:|" * (len(VARIANTS) + 1))
    for f, d in best.items():
        cells = [f"{d[v]:.0f} ({d[v] / d[first]:.2f})" for v in VARIANTS]
        print(f"| {f} | " + " | ".join(cells) + f" | {d[first] / d['extension']:.2f} |")
    print("\n## Instructions of the expression functions (objdump -d): portable (baseline "
          "x86-64) / the extension's AVX clone; in brackets, xmm register copies\n")
    print("| function | portable | extension (avx) | avx / portable |")
    print("|---|---:|---:|---:|")
    for fn in manifest["functions"]:
        if fn["cg"] is None or fn["name"] not in CALLS:
            continue
        cg = fn["cg"]["name"]
        # gcc may inline a function called once into its wrapper: then the wrapper's
        port = (instructions(objects["portable"][0], rf"{cg}(\.\w+)*")
                or instructions(objects["portable"][0], f"{name}_{fn['name']}"))
        avx = next((r for o in objects["extension"]
                    if (r := instructions(o, rf"{cg}\.avx(\.\d+)?"))), None)
        if port and avx:
            print(f"| {fn['name']} | {port[0]} ({port[1]}) | {avx[0]} ({avx[1]}) | "
                  f"{avx[0] / port[0]:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
