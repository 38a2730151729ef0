"""Shared fixtures: built kernels of the examples, the tolerance, the repo root.

RTOL is the agreement demanded between the SymPy reference, the numeric
Newton-Euler reference and the compiled C, in double precision.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ("pendulum", "double_pendulum", "arm3", "hand")
# Time limit of the hang guards on hostile input: expanded, an alias bomb or a huge
# power would run for minutes; 10 s leaves room for a loaded CI machine.
HANG_GUARD_S = 10.0
RTOL = 1e-9

# SymPy -> CasADi translation recurses over expression trees; set the limit once, before
# hypothesis records it (it warns when a test changes it).
sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-generated", action="store_true",
                     help="rewrite generated/ from the examples instead of diffing it")


def build_sources(name: str, out: Path, precision: str = "double") -> Path:
    """Generate (no compile) examples/NAME.yaml into ``out``, from the repo root so that
    sources are recorded as in generated/; returns ``out``."""
    import ctcgen

    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        ctcgen.build(f"examples/{name}.yaml", out, precision=precision, compile=False,
                     force=True)
    finally:
        os.chdir(cwd)
    return out


class Built:
    """Kernels of the examples, built once per test session (in a temp folder)."""

    def __init__(self, base: Path):
        self.base = base
        self._cache: dict[tuple[str, str], object] = {}

    def __call__(self, name: str, precision: str = "double"):  # noqa: ANN204
        key = (name, precision)
        if key not in self._cache:
            import ctcgen

            out = self.base / f"{name}-{precision}"
            cwd = os.getcwd()
            os.chdir(ROOT)  # sources are recorded relative to the working directory
            try:
                ctcgen.build(f"examples/{name}.yaml", out, precision=precision, force=True)
            finally:
                os.chdir(cwd)
            self._cache[key] = ctcgen.load(out)
        return self._cache[key]


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    return Built(tmp_path_factory.mktemp("kernels"))


@pytest.fixture(scope="session")
def models():  # noqa: ANN201
    """SymPy models of the examples, derived once."""
    from ctcgen.description import load_description
    from ctcgen.dynamics import derive

    cache: dict[str, object] = {}

    def get(name: str):  # noqa: ANN202
        if name not in cache:
            cache[name] = derive(load_description(ROOT / "examples" / f"{name}.yaml"))
        return cache[name]

    return get
