"""Shared fixtures: built kernels of the examples and their SymPy models. Constants and
plain helpers live in tests/helpers.py; tests import them from there."""
from __future__ import annotations

import json
import os
import resource
import sys
from pathlib import Path

import pytest

from helpers import ROOT, build_example, memoised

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


#: In-process kernel derivations and extension compiles so far (counted under
#: CTCGEN_TEST_CPU; builds in subprocesses are not seen). A derivation that
#: ``_memoise_derivations`` answers from its cache is not counted: no derivation ran.
BUILDS = {"derive": 0, "compile": 0}


def _memoise_derivations() -> None:
    """Derive each description once per test process: the SymPy Lagrangian
    (``ctcgen.model.dynamics.derive``: builds, verify's and simulate's SymPy reference,
    show and the ``models`` fixture all call it) and a silent build's kernel set
    (``stages.derive_kernels``). Both are pure functions of a frozen description and
    their options (the hash-seed and two-process tests of tests/e2e/test_generated.py
    check that in fresh interpreters, where nothing is cached), so a test that builds a
    robot another test of this process built gets the same kernels; its render, compile
    and checks run as before (see ``helpers.memoised``). The kernel set is handed out as a copy
    (its dicts are mutable); CTCGEN_TEST_NO_CACHE=1 turns the cache off."""
    import dataclasses
    import functools

    try:
        from ctcgen.model import dynamics
        from ctcgen.pipeline import stages
    except ImportError:  # .ci/casadi-oldest's venv: CasADi and pytest only, nothing to cache
        return

    def kernel_set_copy(ks):
        return dataclasses.replace(ks, functions=dict(ks.functions), chosen=dict(ks.chosen),
                                   operations={k: dict(v) for k, v in ks.operations.items()})

    def ran() -> None:
        BUILDS["derive"] += 1

    dynamics.derive = memoised(dynamics.derive)
    stages.derive = dynamics.derive  # bound at import; verify, simulate, show import it late
    derive_kernels = memoised(stages.derive_kernels, kernel_set_copy, ran)

    @functools.wraps(stages.derive_kernels)
    def told(*args, on_kernel=None, **kwargs):
        # a build's on_kernel (its early compiles, bindings.build.EarlyUnits: a new one per
        # build) is no part of the key; it is told of each kernel after the derivation,
        # cached or not (tests/pipeline/test_overlap.py unwraps this to test the derivation's
        # own calls)
        ks = derive_kernels(*args, **kwargs)
        if on_kernel is not None:
            for name, f in ks.functions.items():
                on_kernel(name, f, ks.op_count(name))
        return ks

    stages.derive_kernels = told


def pytest_configure(config: pytest.Config) -> None:
    """Cache derivations per process (``_memoise_derivations``); under CTCGEN_TEST_CPU,
    also count the pipeline's compiles (the work a repeated build repeats), so that the
    log says how many derivations and builds each test did."""
    _memoise_derivations()
    if not os.environ.get("CTCGEN_TEST_CPU"):
        return
    from ctcgen.pipeline import stages

    original = stages._compile

    def counted(*args, **kwargs):
        BUILDS["compile"] += 1
        return original(*args, **kwargs)

    stages._compile = counted


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """With CTCGEN_TEST_CPU=FILE, append each test's CPU seconds (setup, call and
    teardown, module fixtures included where they run) and the kernel derivations and
    compiles it ran in-process to FILE as a JSON line; ``python bench/test_cpu.py FILE``
    sums them per test file."""
    log = os.environ.get("CTCGEN_TEST_CPU")
    start, builds = _cpu_seconds(), dict(BUILDS)
    yield
    if log:
        row = {"test": item.nodeid, "cpu": _cpu_seconds() - start,
               **{f"{k}s": BUILDS[k] - builds[k] for k in BUILDS}}
        with open(log, "a", encoding="utf-8") as f:
            f.write(json.dumps(row) + "\n")


#: The examples whose shared builds measure resources.json (the others' no test reads).
MEASURED = ("hand",)


class Built:
    """Kernels of the examples, built once per test run: in a folder the xdist workers
    of this run share (each build under a file lock, so the second worker to ask loads
    the first one's build instead of building it again), or this session's own folder
    without xdist. Treat them as read-only: other tests, on other workers, load them."""

    def __init__(self, base: Path):
        self.base = base
        self._cache: dict[tuple[str, str], object] = {}
        # the flags the run started with (the defaults unless the caller set CTCGEN_CFLAGS):
        # a module that compiles its own builds at -O0 (helpers.numbers_only_cflags) must
        # not make the shared builds, which other modules check at the default flags
        self.cflags = os.environ.get("CTCGEN_CFLAGS")

    def __call__(self, name: str, precision: str = "double"):
        key = (name, precision)
        if key not in self._cache:
            import fcntl

            import ctcgen

            out = self.base / f"{name}-{precision}"
            with open(self.base / f"{name}-{precision}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
                done = out.parent / f"{out.name}.done"
                if not done.exists():
                    with pytest.MonkeyPatch.context() as mp:
                        if self.cflags is None:
                            mp.delenv("CTCGEN_CFLAGS", raising=False)
                        else:
                            mp.setenv("CTCGEN_CFLAGS", self.cflags)
                        # resources.json (a second compile of NAME.c at -O2) only where
                        # a test reads it: the hand's (tests/e2e/test_firmware.py)
                        build_example(name, out, precision,
                                      resources=None if name in MEASURED else False)
                    done.write_text("")
            self._cache[key] = ctcgen.load(out)
        return self._cache[key]


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory, worker_id: str) -> Built:
    if worker_id == "master":  # no xdist: this session's own folder
        return Built(tmp_path_factory.mktemp("kernels"))
    # xdist: every worker's basetemp is a folder of this run's own basetemp (pytest-N),
    # fresh for each run, so nothing is shared with an earlier run
    shared = tmp_path_factory.getbasetemp().parent / "kernels-shared"
    shared.mkdir(exist_ok=True)
    return Built(shared)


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
