"""Shared fixtures: built kernels of the examples and their SymPy models. Constants and
plain helpers live in tests/helpers.py; tests import them from there."""
from __future__ import annotations

import json
import os
import resource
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


def _cpu_seconds() -> float:
    """User + system CPU seconds of this process and its waited-for children."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """With CTCGEN_TEST_CPU=FILE, append each test's CPU seconds (setup, call and
    teardown, module fixtures included where they run) to FILE as a JSON line;
    ``python bench/test_cpu.py FILE`` sums them per test file."""
    log = os.environ.get("CTCGEN_TEST_CPU")
    start = _cpu_seconds()
    yield
    if log:
        with open(log, "a", encoding="utf-8") as f:
            f.write(json.dumps({"test": item.nodeid, "cpu": _cpu_seconds() - start}) + "\n")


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
    from ctcgen.model.dynamics import derive

    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            cache[name] = derive(load_description(ROOT / "examples" / f"{name}.yaml"))
        return cache[name]

    return get
