"""The C++ control-loop example's update latency (controller/main.cpp, built by the
build's CMakeLists.txt in Release), per robot: median, 99th percentile and maximum over
the cycles, and the step's final error.

    python bench/cpp_loop.py [--cycles 100000] [ROBOT ...]

ROBOT: an example name (examples/NAME.yaml) or a description's path (a URDF, ...);
default arm3 and hand. Each is built into a temporary folder (sources only: the loop
links the portable C, as a C++ project would).
"""
from __future__ import annotations

import argparse
import re
import subprocess
import tempfile
from pathlib import Path

import ctcgen

ROOT = Path(__file__).resolve().parents[1]


def robots(given: list[str]) -> list[Path]:
    """Example names (examples/NAME.yaml) or paths of descriptions in any format."""
    return [Path(g) if Path(g).suffix else ROOT / "examples" / f"{g}.yaml"
            for g in (given or ["arm3", "hand"])]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="*")
    ap.add_argument("--cycles", type=int, default=100000)
    args = ap.parse_args()
    for source in robots(args.robots):
        with tempfile.TemporaryDirectory() as tmp:
            out, build = Path(tmp) / "out", Path(tmp) / "build"
            ctcgen.build(source, out, quiet=True, compile=False)
            name = ctcgen.load_description(source).name
            subprocess.run(["cmake", "-S", str(out), "-B", str(build),
                            "-DCMAKE_BUILD_TYPE=Release",
                            f"-D{name.upper()}_CONTROLLER_EXAMPLE=ON"], check=True,
                           capture_output=True)
            subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
            run = subprocess.run([str(build / "controller" / f"{name}_controller"),
                                  str(args.cycles)], capture_output=True, text=True, check=True)
            m = re.search(r"median ([\d.]+) us, p99 ([\d.]+) us, max ([\d.]+) us", run.stdout)
            assert m, run.stdout
            print(f"{name:<16} {args.cycles} cycles: median {m[1]} us, p99 {m[2]} us, "
                  f"max {m[3]} us")


if __name__ == "__main__":
    main()
