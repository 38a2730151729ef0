"""The build compiles the extension's large units while it derives the kernels (issue 28,
``bindings.build.EarlyUnits``): the units compiled then are the extension's own (none is
compiled twice, and the numbers are those of the units compiled from NAME.c), and a
compile error or an interrupt in the middle of the derivation leaves no output, no
temporary folder and no compiler running.

The double pendulum with the thresholds lowered, so that each of its functions has units
of its own and the larger ones are cut into pieces; derived afresh (not from conftest's
cache, which would tell the build of its kernels only after the derivation)."""
from __future__ import annotations

import inspect
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.bindings import build as ext_build
from ctcgen.bindings import pieces
from ctcgen.bindings.pool import CompilerPool
from ctcgen.core.errors import BuildError
from ctcgen.description import load_description
from ctcgen.pipeline import stages as pipeline

from helpers import ROOT, numbers_only_cflags, recompiled

NAME = "double_pendulum"


@pytest.fixture
def small(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> list[CompilerPool]:
    """Units for every function, pieces for the larger ones, the derivation run (not
    cached), temporary folders under tmp_path/tmp; the pools the builds open."""
    monkeypatch.setattr(ext_build, "SPLIT_MIN_OPERATIONS", 0)
    monkeypatch.setattr(ext_build, "CLONE_MAX_OPERATIONS", 40)
    monkeypatch.setattr(pieces, "PIECE_OPERATIONS", 60)
    monkeypatch.setattr(pipeline, "derive_kernels", inspect.unwrap(pipeline.derive_kernels))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags(NAME))
    pools: list[CompilerPool] = []
    init = CompilerPool.__init__

    def recording(self: CompilerPool, *args: object, **kwargs: object) -> None:
        init(self, *args, **kwargs)  # type: ignore[arg-type]
        pools.append(self)

    monkeypatch.setattr(CompilerPool, "__init__", recording)
    return pools


def _children() -> set[int]:
    """This process's child processes (Linux: /proc), zombies included."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == os.getpid():
            found.add(int(stat.parent.name))
    return found


def _left_behind(tmp_path: Path) -> list[str]:
    """What is in ``tmp_path`` but its temporary folder ``tmp`` and a build log, and in
    ``tmp``: a build's output folder, staging folder, lock, unit folder."""
    return sorted(p.name for p in [*tmp_path.iterdir(), *(tmp_path / "tmp").iterdir()]
                  if p.name not in ("tmp", f"{NAME}-build.log", "slow-cc"))


def test_units_compiled_while_deriving_are_the_extensions_own(
        small: list[CompilerPool], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    added: list[int] = []  # the pool's tasks after each kernel the derivation made
    add = ext_build.EarlyUnits.add

    def counted(self: ext_build.EarlyUnits, *args: object) -> None:
        add(self, *args)  # type: ignore[arg-type]
        added.append(len(self.pool.tasks))

    monkeypatch.setattr(ext_build.EarlyUnits, "add", counted)
    desc = load_description(ROOT / "examples" / f"{NAME}.yaml")
    out = tmp_path / NAME
    pipeline.build_description(desc, out, formulation="recursive")
    (pool,) = small
    manifest = json.loads((out / "manifest.json").read_text())
    units = [rel for rel in ext_build.split_sources(manifest, (out / f"{NAME}.c").read_text())
             if rel.endswith(".c")]
    cut = [rel for rel in units if "_piece" in rel]
    assert len(cut) >= 4 and len(added) == len(ext_build.expression_operations(manifest))
    # every function's units queued as its kernel was made, before NAME.c existed ...
    early = {t.label for t in pool.tasks[:added[-1]]}
    assert early == set(units) - {f"{NAME}_ext.c"}
    assert added == sorted(added) and added[0] > 0
    # ... and each compiled once: none again from NAME.c, none dropped
    assert sorted(t.label for t in pool.tasks) == sorted([*units, f"{NAME}_sim.c"])
    assert not any(t.cancelled or t.error for t in pool.tasks)
    assert _left_behind(tmp_path) == [NAME]  # only the output
    k = ctcgen.load(out)
    again = recompiled(k, tmp_path / "again")  # every unit compiled from NAME.c
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-3, 3, (20, 2)) for _ in range(3))
    for f, args in (("inverse_dynamics", (q, qd, qdd)), ("coriolis_matrix", (q, qd)),
                    ("inverse_dynamics_derivatives", (q, qd, qdd)),
                    ("regressor_sl", (q, qd, qd, qdd))):
        for a, b in zip(np.atleast_1d(getattr(k, f)(*args)), np.atleast_1d(
                getattr(again, f)(*args)), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), f)


def test_a_compile_error_while_deriving_stops_the_build_and_leaves_nothing(
        small: list[CompilerPool], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O0 -std=c99 -include /no/such/header.h")
    desc = load_description(ROOT / "examples" / f"{NAME}.yaml")
    out = tmp_path / NAME
    before = _children()
    with pytest.raises(BuildError) as info:
        pipeline.build_description(desc, out, formulation="recursive")
    assert "/no/such/header.h" in info.value.first_error
    log = tmp_path / f"{NAME}-build.log"
    assert info.value.log_path == str(log) and "-include /no/such/header.h" in log.read_text()
    (pool,) = small
    assert all(t.done.is_set() for t in pool.tasks)
    assert _children() - before == set()  # no compiler left running
    assert _left_behind(tmp_path) == []


def test_an_interrupt_while_units_compile_kills_them_and_leaves_nothing(
        small: list[CompilerPool], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C (KeyboardInterrupt) while the derivation goes on and a compiler runs (here
    one that would take two minutes): the compiler is killed and reaped, the build's
    temporary folders go, and no output is written."""
    cc = tmp_path / "slow-cc"
    cc.write_text('#!/bin/sh\n[ "$1" = --version ] && { echo slow-cc 1; exit 0; }\n'
                  "exec sleep 120\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    add = ext_build.EarlyUnits.add

    def interrupted(self: ext_build.EarlyUnits, *args: object) -> None:
        add(self, *args)  # type: ignore[arg-type]
        for _ in range(1000):
            if any(p is not None for p in self.pool._running.values()):
                raise KeyboardInterrupt
            time.sleep(0.01)

    monkeypatch.setattr(ext_build.EarlyUnits, "add", interrupted)
    desc = load_description(ROOT / "examples" / f"{NAME}.yaml")
    out = tmp_path / NAME
    before = _children()
    with pytest.raises(KeyboardInterrupt):
        pipeline.build_description(desc, out, formulation="recursive")
    (pool,) = small
    assert pool.tasks and all(t.done.is_set() for t in pool.tasks)
    assert any(t.cpu is not None for t in pool.tasks)  # the one that ran: reaped
    assert _children() - before == set()
    assert _left_behind(tmp_path) == []
