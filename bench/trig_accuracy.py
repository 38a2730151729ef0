"""The accuracy of NAME.c's own cos and sin (NAME_sincos) in ulp: renders the routine in
double and float, compiles bench/trig_accuracy.c with it and runs it (see that file).

    python bench/trig_accuracy.py [--float-stride 8]

Needs gcc and libquadmath (GCC's).
"""
from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

from ctcgen.codegen.emit import standalone_sincos

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--float-stride", type=int, default=8,
                   help="measure every N-th float of the range (1: all; default %(default)s)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sources = []
        for real, name in (("double", "trigd"), ("float", "trigf")):
            path = Path(tmp) / f"{name}.c"
            path.write_text(standalone_sincos(real, 8, name))
            sources.append(str(path))
        exe = Path(tmp) / "trig_accuracy"
        subprocess.run(["gcc", "-O2", "-std=c99", str(ROOT / "bench" / "trig_accuracy.c"),
                        *sources, "-o", str(exe), "-lquadmath", "-lm"], check=True)
        return subprocess.run([str(exe), str(args.float_stride)], check=False).returncode


if __name__ == "__main__":
    raise SystemExit(main())
