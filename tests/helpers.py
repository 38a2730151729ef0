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
# The hang guards bound CPU seconds (cpu_seconds), not wall time: a busy machine
# stretches the wall time of a test but not the work it does. Expanded, an alias bomb
# or a huge power would compute for minutes; refused, each takes well under a second.
CPU_GUARD_S = 30.0
# A child process that runs past this is killed (subprocess.run(timeout=)): a genuine
# hang ends the test, and minutes leave room for a machine loaded many times over.
KILL_TIMEOUT_S = 600.0
RTOL = 1e-9


def cpu_seconds() -> float:
    """CPU seconds (user and system) of this process, all its threads, and of the child
    processes it has waited for (subprocess.run's): the work a block did is the
    difference of two readings, whatever else the machine runs."""
    import resource
    import time

    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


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
