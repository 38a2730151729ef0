"""Instructions per call on a Cortex-M4F of the joints' cos and sin (NAME_TRIG) and of
NAME_computed_torque, with NAME.c's own NAME_sincos and with newlib's libm (-DNAME_LIBM_TRIG).

    python bench/m4_trig.py [--robots arm3 hand] [--urdf PATH ...]

Needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm. For each
robot and precision it builds the kernel (ctcgen.build, compile=False), compiles a
harness that includes NAME.c (arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16
-mfloat-abi=hard -O2 -std=c99, newlib, the startup and linker script of
tests/fixtures/firmware) and runs it on QEMU's mps2-an386 with `-icount shift=0`: the
virtual clock then advances 1 ns per instruction executed, and SysTick (25 MHz) counts it.
The harness (joint angles spread over
[-2.9, 2.9] rad) calibrates ticks per instruction on a loop of known length, times 200 calls
of each function on fixed inputs (a compiler barrier between calls), subtracts the empty
loop and prints instructions per call. QEMU counts instructions, not cycles: on a
Cortex-M4F most FPU instructions take one cycle, a load or store two, a taken branch
two or three, a division or square root 14; a double build's arithmetic is software.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import ctcgen

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "tests" / "fixtures" / "firmware"
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2",
       "-std=c99"]

HARNESS = r"""
#include <stdio.h>
#include "@name@.c" /* its static @name@_sincos and the hook @NAME@_TRIG */

#define SYST_CSR (*(volatile unsigned long *)0xE000E010UL)
#define SYST_RVR (*(volatile unsigned long *)0xE000E014UL)
#define SYST_CVR (*(volatile unsigned long *)0xE000E018UL)
#define CALLS 200
#define BARRIER() __asm__ volatile("" ::: "memory")

static unsigned long elapsed(unsigned long start) { return (start - SYST_CVR) & 0xFFFFFFUL; }

int main(void) {
  static const @name@_gains_t g = @NAME@_GAINS_DEFAULT;
  @real@ q[@NAME@_NQ], qd[@NAME@_NQ], q_ref[@NAME@_NQ], qd_ref[@NAME@_NQ], qdd_ref[@NAME@_NQ];
  @real@ t[2 * @NAME@_NQ], u[@NAME@_NQ];
  unsigned long start, empty, trig, law, loop;
  unsigned long n;
  int i, status = 0;
  for (i = 0; i < @NAME@_NQ; ++i) {
    q[i] = (@real@)(2.9 * sin(1.7 * i + 0.4)); /* joint angles spread over [-2.9, 2.9] */
    qd[i] = (@real@)(0.1 * i - 0.2);
    q_ref[i] = (@real@)(0.25 + 0.6 * i);
    qd_ref[i] = (@real@)(0.05 * i);
    qdd_ref[i] = (@real@)(0.5 - 0.1 * i);
  }
  SYST_RVR = 0xFFFFFFUL;
  SYST_CVR = 0;
  SYST_CSR = 5; /* enabled, processor clock, no interrupt */
  n = 100000; /* 2 instructions per turn */
  start = SYST_CVR;
  __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
  loop = elapsed(start);
  start = SYST_CVR;
  for (i = 0; i < CALLS; ++i) BARRIER();
  empty = elapsed(start);
  start = SYST_CVR;
  for (i = 0; i < CALLS; ++i) {
    @NAME@_TRIG(q, t);
    BARRIER();
  }
  trig = elapsed(start);
  start = SYST_CVR;
  for (i = 0; i < CALLS; ++i) {
    status |= @name@_computed_torque(&g, q, qd, q_ref, qd_ref, qdd_ref, u);
    BARRIER();
  }
  law = elapsed(start);
  /* instructions = ticks * 200000 / loop */
  printf("trig %.0f\n", ((double)trig - (double)empty) * 200000.0 / (double)loop / CALLS);
  printf("computed_torque %.0f\n", ((double)law - (double)empty) * 200000.0 / (double)loop / CALLS);
  printf("check %d %.9g %.9g\n", status, (double)t[0], (double)u[0]);
  return 0;
}
"""


def run(out: Path, name: str, real: str, libm: bool, tmp: Path) -> dict[str, float]:
    src = tmp / f"count_{name}_{real}.c"
    src.write_text(HARNESS.replace("@name@", name).replace("@NAME@", name.upper())
                   .replace("@real@", real))
    elf = tmp / f"count_{name}_{real}_{'libm' if libm else 'own'}.elf"
    subprocess.run(["arm-none-eabi-gcc", *M4F, *([f"-D{name.upper()}_LIBM_TRIG"] if libm else []),
                    "--specs=rdimon.specs", "-T", str(FIRMWARE / "mps2.ld"), "-I", str(out),
                    str(src), str(FIRMWARE / "startup.c"), "-lm", "-o", str(elf)], check=True)
    proc = subprocess.run(["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4",
                           "-icount", "shift=0", "-nographic", "-monitor", "none", "-serial",
                           "none", "-semihosting-config", "enable=on,target=native", "-kernel",
                           str(elf)], capture_output=True, text=True, timeout=300, check=True)
    found = dict(re.findall(r"^(trig|computed_torque) (\S+)$", proc.stdout, re.MULTILINE))
    return {k: float(v) for k, v in found.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["arm3", "hand"],
                   help="examples/NAME.yaml (default: %(default)s)")
    p.add_argument("--urdf", nargs="*", default=[], help="URDF files too (mimic joints "
                   "independent)")
    args = p.parse_args()
    for tool in ("arm-none-eabi-gcc", "qemu-system-arm"):
        if shutil.which(tool) is None:
            print(f"{tool} not found: apt-get install gcc-arm-none-eabi "
                  "libnewlib-arm-none-eabi qemu-system-arm")
            return 1
    sources = [(n, ROOT / "examples" / f"{n}.yaml", {}) for n in args.robots]
    sources += [(Path(u).stem, Path(u), {"mimic": "independent"}) for u in args.urdf]
    print(f"{'robot':<12} {'nq':>3} {'precision':<9} {'trig: libm':>11} {'own':>7} "
          f"{'computed_torque: libm':>22} {'own':>7}  (instructions per call)")
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        for label, path, options in sources:
            for real in ("float", "double"):
                out = tmp / f"{label}-{real}"
                cwd = os.getcwd()
                os.chdir(ROOT)
                try:
                    ctcgen.build(str(path), out, precision=real, compile=False, force=True,
                                 **options)
                finally:
                    os.chdir(cwd)
                manifest = json.loads((out / "manifest.json").read_text())
                name, nq = manifest["name"], manifest["nq"]
                libm, own = (run(out, name, real, flag, tmp) for flag in (True, False))
                print(f"{label:<12} {nq:>3} {real:<9} {libm['trig']:>11.0f} {own['trig']:>7.0f} "
                      f"{libm['computed_torque']:>22.0f} {own['computed_torque']:>7.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
