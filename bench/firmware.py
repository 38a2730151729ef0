"""Flash, RAM and worst-case stack of the generated C on a Cortex-M4F.

    python bench/firmware.py [--robots pendulum hand]

Needs Debian's gcc-arm-none-eabi and libnewlib-arm-none-eabi. For each robot and
precision it builds the firmware example (firmware/main.c + the kernel, `make arm`:
-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2, --gc-sections, newlib
nano) and reports flash (text + data) and RAM (data + bss) from arm-none-eabi-size, and
the worst-case stack of computed_torque, forward_dynamics and the whole control step
(main) through the call graph (-fstack-usage -fcallgraph-info).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import ctcgen
from ctcgen.codegen.resources import measure

ROOT = Path(__file__).resolve().parent.parent

M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2",
       "-std=c99")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["pendulum", "hand"])
    args = p.parse_args()
    if shutil.which("arm-none-eabi-gcc") is None:
        print("arm-none-eabi-gcc not found: apt-get install gcc-arm-none-eabi "
              "libnewlib-arm-none-eabi")
        return 1
    print(f"{'robot':<10} {'precision':<9} {'flash [B]':>10} {'RAM [B]':>8} "
          f"{'stack: computed_torque':>23} {'forward_dynamics':>17} {'main loop':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots:
            for precision in ("float", "double"):
                out = Path(tmp) / f"{name}-{precision}"
                cwd = os.getcwd()
                os.chdir(ROOT)
                try:
                    ctcgen.build(f"examples/{name}.yaml", out, precision=precision,
                                 compile=False, force=True)
                finally:
                    os.chdir(cwd)
                fw = out / "firmware"
                proc = subprocess.run(["make", "-C", str(fw), "arm"], capture_output=True,
                                      text=True, check=True)
                lines = proc.stdout.splitlines()
                i = next(k for k, line in enumerate(lines) if line.split()[:1] == ["text"])
                text, data, bss = (int(x) for x in lines[i + 1].split()[:3])
                kernel = {f"{name}.h": (out / f"{name}.h").read_text(),
                          f"{name}.c": (out / f"{name}.c").read_text()}
                r = measure(kernel, f"{name}.c", [f"{name}_computed_torque",
                                                  f"{name}_forward_dynamics"],
                            flags=M4F, cc="arm-none-eabi-gcc")
                both = {**kernel, "main.c": (fw / "main.c").read_text()}
                # the control step: main.c with the kernel in one translation unit
                both["all.c"] = f'#include "main.c"\n#include "{name}.c"\n'
                m = measure(both, "all.c", ["main"], flags=M4F, cc="arm-none-eabi-gcc")
                assert r is not None and m is not None
                s = r["stack_bytes"]
                print(f"{name:<10} {precision:<9} {text + data:>10} {data + bss:>8} "
                      f"{s[f'{name}_computed_torque']:>23} {s[f'{name}_forward_dynamics']:>17} "
                      f"{m['stack_bytes']['main']:>10}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
