"""Writes the figures of the docs (docs/img/) from the commands that make them.

    python docs/make_figures.py [--only NAME ...]

- ``pendulum_still.png`` (README, index, simulation): the pendulum of the first command at
  t = 3.05 s, balancing upright while it is pushed: ``figure_at`` of the animation
  (ctcgen.commands.animate) on the run of examples/pendulum_scenario.yaml, 120 dpi;
- ``identify_fit.png`` (identification): DIR/fit.png of ``python examples/identify_demo.py
  --out DIR``, measured and predicted effort on the noisy log of arm3.

Every build goes to a temporary folder (nothing in generated/ changes). Not run by the
tests (identify_demo takes minutes: it designs two excitations and fits twice); the
pendulum still takes a build of the pendulum and one simulation.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMG = ROOT / "docs" / "img"


def pendulum_still(work: Path) -> Path:
    import ctcgen
    from ctcgen.commands.animate import figure_at

    out = work / "pendulum"
    ctcgen.build(ROOT / "examples" / "pendulum.yaml", out)
    desc = ctcgen.load_description(ROOT / "examples" / "pendulum.yaml")
    res = ctcgen.simulate(out, ROOT / "examples" / "pendulum_scenario.yaml", description=desc)
    target = IMG / "pendulum_still.png"
    figure_at(res, desc, 3.05).savefig(target, dpi=120)
    return target


def identify_fit(work: Path) -> Path:
    demo = work / "identify_demo"
    subprocess.run([sys.executable, str(ROOT / "examples" / "identify_demo.py"),
                    "--out", str(demo)], check=True, cwd=ROOT)
    target = IMG / "identify_fit.png"
    shutil.copyfile(demo / "fit.png", target)
    return target


FIGURES = {"pendulum_still": pendulum_still, "identify_fit": identify_fit}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted(FIGURES), default=sorted(FIGURES))
    args = parser.parse_args(argv)
    IMG.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only:
            print(f"wrote {FIGURES[name](Path(tmp)).relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
