"""Shared fixtures: built kernels of the examples and their SymPy models. Constants and
plain helpers live in tests/helpers.py; tests import them from there."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from helpers import ROOT, build_example

# SymPy -> CasADi translation recurses over expression trees; set the limit once, before
# hypothesis records it (it warns when a test changes it).
sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-generated", action="store_true",
                     help="rewrite generated/ from the examples instead of diffing it")


class Built:
    """Kernels of the examples, built once per test session (in a temp folder)."""

    def __init__(self, base: Path):
        self.base = base
        self._cache: dict[tuple[str, str], object] = {}

    def __call__(self, name: str, precision: str = "double"):
        key = (name, precision)
        if key not in self._cache:
            import ctcgen

            out = build_example(name, self.base / f"{name}-{precision}", precision)
            self._cache[key] = ctcgen.load(out)
        return self._cache[key]


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    return Built(tmp_path_factory.mktemp("kernels"))


@pytest.fixture(scope="session")
def models():
    """SymPy models of the examples, derived once."""
    from ctcgen.description import load_description
    from ctcgen.dynamics import derive

    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            cache[name] = derive(load_description(ROOT / "examples" / f"{name}.yaml"))
        return cache[name]

    return get
