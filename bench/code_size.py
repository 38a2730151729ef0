"""Code size per generated function, for x86-64 and a Cortex-M4F.

    python bench/code_size.py [--robots panda7 ur5 allegro] [--work DIR] [--all] [--json OUT]

Per robot (bench/perf.py's descriptions) it writes the C of a double and a float build
(``--no-compile``) and measures, from the symbol sizes of the compiled objects (``nm -S``,
each function with the static helpers it calls: ``ctcgen.codegen.resources.measure``, as
``resources.json``):

- ``x86-64 -O2``: ``NAME.c`` with the host gcc, ``-std=c99 -O2`` (resources.json's figures;
  what a C user compiles);
- ``ext``: the expression function each public function evaluates (its code alone), as
  the Python extension compiles it (``bindings.build``'s units and flags: the clone this
  processor runs, avx512f or avx, else the baseline x86-64 code; wrappers not counted);
- ``M4 double`` and ``M4 float``: ``NAME.c`` of the double and the float build with
  ``arm-none-eabi-gcc -std=c99 -O2 -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16
  -mfloat-abi=hard`` (the firmware Makefile's flags); a double build calls software
  floating point (not counted: libgcc's).

Prints one table per robot (bytes), the functions of more than 2 KB on x86-64 (``--all``:
every function; ``-`` where the extension's compiler inlined the expression function into
its wrapper), and the compilers' versions. The figures depend on the compilers: they
are not in the byte-compared outputs (docs/firmware.md).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))


def extension_sizes(out: Path, manifest: dict) -> tuple[dict[str, int], str]:
    """Size of each expression function (``NAME_cg_*``) as the extension compiles it: the
    clone this processor runs (the first of ``clone_targets()``), else the plain one."""
    from ctcgen.bindings.build import clone_targets, extension_units, unit_command

    sizes: dict[str, dict[str, int]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for unit in extension_units(out, manifest, work):
            if not unit.name.startswith(f"{manifest['name']}_ext"):
                continue  # NAME_sim.c: no expression function
            obj = work / f"{unit.stem}.o"
            subprocess.run(unit_command(unit, obj, out), check=True, capture_output=True)
            nm = subprocess.run(["nm", "-S", "--defined-only", str(obj)], capture_output=True,
                                text=True, check=True).stdout
            for line in nm.splitlines():
                parts = line.split()
                if len(parts) == 4 and parts[2] in "tT" and "_cg_" in parts[3]:
                    base, _, clone = parts[3].partition(".")
                    sizes.setdefault(base, {})[clone.split(".")[0] or "plain"] = \
                        int(parts[1], 16)
    clones = clone_targets()
    pick = clones[0] if clones else "plain"
    chosen = {fn: v.get(pick, v.get("plain", v.get("default", 0))) for fn, v in sizes.items()}
    return chosen, f"clone {pick}" if clones else "no clones"


def measure_robot(robot: str, work: Path) -> dict:
    from perf import description

    from ctcgen.codegen.emit import MANIFEST
    from ctcgen.codegen.resources import FLAGS, TARGETS, compiler, measure, target_compiler
    from ctcgen.pipeline.stages import Progress, build_description

    desc = description(robot)
    name = desc.name
    result: dict = {"functions": {}, "compilers": {}, "total": {}}
    for precision in ("double", "float"):
        out = work / f"{robot}_{precision}"
        build_description(desc, out, precision=precision, compile=False, resources=False,
                          force=True, progress=Progress(quiet=True))
        manifest = json.loads((out / MANIFEST).read_text())
        units = [f"{name}.c"]  # firmware's file (NAME_sim.c: the simulator, not counted)
        sources = {f: (out / f).read_text() for f in (f"{name}.h", *units)}
        public = [fn["c_name"] for fn in manifest["functions"] if fn["c_file"] == f"{name}.c"]
        cross = target_compiler("cortex-m4")
        columns = [("M4 " + precision, cross, TARGETS["cortex-m4"][1])]
        if precision == "double":
            columns.insert(0, ("x86-64 -O2", compiler(), FLAGS))
        for label, cc, flags in columns:
            found = None if cc is None else measure(sources, units, public, flags, cc)
            if found is None:
                continue
            result["compilers"][label] = found["compiler"]
            result["total"][label] = found["text_bytes_total"]
            for fn, size in found["code_bytes"].items():
                result["functions"].setdefault(fn.removeprefix(f"{name}_"), {})[label] = size
        if precision == "double":
            ext, how = extension_sizes(out, manifest)
            result["compilers"]["ext"] = f"the extension's flags, {how}"
            result["total"]["ext"] = sum(ext.values())
            for fn in manifest["functions"]:
                # an expression function missing from ext was inlined into its caller
                if fn["cg"] is not None and fn["c_file"] == f"{name}.c" and \
                        fn["cg"]["name"] in ext:
                    result["functions"][fn["name"]]["ext"] = ext[fn["cg"]["name"]]
    return result


def main() -> int:
    from perf import ROBOTS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["panda7", "ur5", "allegro"],
                   choices=list(ROBOTS))
    p.add_argument("--work", default=str(ROOT / "build" / "code_size"))
    p.add_argument("--all", action="store_true", help="every function, not only > 2 KB")
    p.add_argument("--json", help="also write the figures to this file")
    args = p.parse_args()
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    labels = ["x86-64 -O2", "ext", "M4 double", "M4 float"]
    everything = {}
    for robot in args.robots:
        r = measure_robot(robot, work)
        everything[robot] = r
        print(f"\n{robot}: code bytes per function (with the static helpers it calls)")
        print(f"| function | {' | '.join(labels)} |")
        print("|---|" + "---:|" * len(labels))
        rows = sorted(r["functions"].items(), key=lambda kv: -kv[1].get(labels[0], 0))
        for fn, v in rows:
            if args.all or v.get(labels[0], 0) > 2048:
                print(f"| {fn} | " + " | ".join(f"{v[k]:,}" if k in v else "-"
                                                for k in labels) + " |")
        print("| all of NAME.c (ext: every expression function) | "
              + " | ".join(f"{r['total'][k]:,}" if k in r["total"] else "-" for k in labels)
              + " |")
        for k, c in r["compilers"].items():
            print(f"  {k}: {c}")
    if args.json:
        Path(args.json).write_text(json.dumps(everything, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
