"""What the tests share that is not a fixture: the repo root, the examples, the
tolerances, and the one way to build an example (tests import these from here; the
fixtures stay in conftest.py).

RTOL is the agreement demanded between the SymPy reference, the numeric
Newton-Euler reference and the compiled C, in double precision.
"""
from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ("pendulum", "double_pendulum", "arm3", "hand")
# Time limit of the hang guards on hostile input: expanded, an alias bomb or a huge
# power would run for minutes; 30 s leaves room for a loaded CI machine.
HANG_GUARD_S = 30.0
RTOL = 1e-9


@contextlib.contextmanager
def at_root() -> Iterator[Path]:
    """Run the block in the repo root (ctcgen records a relative description path as
    given, so builds from here record ``examples/NAME.yaml`` as generated/ does), then
    go back to the previous working directory."""
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        yield ROOT
    finally:
        os.chdir(cwd)


def build_example(name: str, out: Path, precision: str = "double", *,
                  compile: bool = True) -> Path:
    """Build examples/NAME.yaml into ``out`` (forced) from the repo root, so that the
    recorded source is ``examples/NAME.yaml`` as in generated/; returns ``out``.
    ``compile=False`` writes the sources only."""
    import ctcgen

    with at_root():
        ctcgen.build(f"examples/{name}.yaml", out, precision=precision, compile=compile,
                     force=True)
    return out


def build_sources(name: str, out: Path, precision: str = "double") -> Path:
    """Generate (no compile) examples/NAME.yaml into ``out``; returns ``out``."""
    return build_example(name, out, precision, compile=False)
