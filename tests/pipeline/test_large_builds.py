"""What large builds do differently (issue 15): they say at the start that they take
minutes and report progress within each stage, and the extension compiles a function
above ``CLONE_MAX_OPERATIONS`` once instead of in x86-64 clones (same numbers)."""
from __future__ import annotations

import functools
import io
import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.bindings import build as ext_build
from ctcgen.bindings import output
from ctcgen.codegen.functions import EXPRESSIONS
from ctcgen.core.progress import Progress
from ctcgen.description import load_description
from ctcgen.pipeline import stages as pipeline

from helpers import ROOT, build_example, recompiled


def test_steps_within_a_stage_and_ticks() -> None:
    out = io.StringIO()
    p = Progress(stream=out)
    with p.stage("recursive", "Newton-Euler"):
        p.step("inverse_dynamics: 12 operations (0.0 s)")
        with p.ticking("compiling", every=0.02):
            time.sleep(0.1)
    with p.stage("generate"):
        pass
    lines = out.getvalue().splitlines()
    assert lines[0] == "recursive Newton-Euler ..."
    assert lines[1] == "  inverse_dynamics: 12 operations (0.0 s)"
    assert any(ln.startswith("  compiling: ") and ln.endswith(" s so far") for ln in lines)
    assert lines[-2].startswith("recursive ") and lines[-2].endswith(" s")
    assert lines[-1].startswith("generate ... ") and lines[-1].endswith(" s")
    assert set(p.times) == {"recursive", "generate"}
    quiet = Progress(quiet=True, stream=io.StringIO())
    with quiet.stage("x"), quiet.ticking("y", every=0.01):
        quiet.step("z")
        time.sleep(0.03)
    assert quiet.stream.getvalue() == ""


def test_a_large_build_says_so_and_reports_each_kernel(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    monkeypatch.setattr(pipeline, "MINUTES_NQ", 3)
    out = io.StringIO()
    pipeline.build_description(desc, tmp_path / "arm3", compile=False, formulation="recursive",
                               progress=Progress(stream=out))
    text = out.getvalue()
    assert text.startswith("large     3 joints: this build takes minutes (about ")
    manifest = json.loads((tmp_path / "arm3" / "manifest.json").read_text())
    for fn in manifest["functions"]:
        if fn["cg"] is not None:
            expression = fn["cg"]["name"].partition("_cg_")[2]
            assert f"  {expression}: {fn['operations']} operations (" in text
    assert f"  CasADi C of {len(EXPRESSIONS)} expression functions: " in text
    resources = json.loads((tmp_path / "arm3" / "resources.json").read_text())
    assert resources["name"] == "arm3"
    assert resources["sources_sha256"] == manifest["sources_sha256"]  # of these sources
    monkeypatch.setattr(pipeline, "MINUTES_NQ", 4)
    out = io.StringIO()
    pipeline.build_description(desc, tmp_path / "arm3", compile=False, force=True,
                               formulation="recursive", progress=Progress(stream=out))
    assert "this build takes minutes" not in out.getvalue()


def test_functions_above_the_threshold_are_not_cloned(built, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """With the threshold lowered, hand's larger functions are compiled once, at -O1 (no
    .avx clone in the extension), and give the same numbers bit for bit."""
    k = built("hand")  # the default threshold: every function of hand's in clones
    manifest = json.loads((ROOT / "generated" / "hand" / "manifest.json").read_text())
    ops = ext_build.expression_operations(manifest)
    limit = sorted(ops.values())[len(ops) // 2]
    monkeypatch.setattr(ext_build, "CLONE_MAX_OPERATIONS", limit)
    small = {n for n, k in ops.items() if k <= limit}
    assert set(ext_build.cloned(manifest)) == small and 0 < len(small) < len(ops)
    source = ext_build.extension_source(manifest)
    for name in ops:
        assert (f"HAND_CLONES static int {name}(" in source) == (name in small)
        assert (f"HAND_LARGE static int {name}(" in source) == (name not in small)
    fewer = ctcgen.load(build_example("hand", tmp_path / "hand"))
    assert json.loads((tmp_path / "hand" / "resources.json").read_text())["skipped"] is True
    symbols = subprocess.run(["nm", str(next((tmp_path / "hand").glob("_hand_cffi_*")))],
                             capture_output=True, text=True, check=True).stdout
    if ".avx" in symbols:  # gcc on x86-64 glibc: the clones exist
        for name in ops:
            assert (f"{name}.avx" in symbols) == (name in small), name
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-3, 3, (50, k.nq)) for _ in range(3))
    for f, args in (("mass_matrix", (q,)), ("inverse_dynamics", (q, qd, qdd)),
                    ("coriolis_matrix", (q, qd)), ("inverse_dynamics_derivatives",
                                                   (q, qd, qdd))):
        np.testing.assert_array_equal(np.asarray(getattr(fewer, f)(*args)),
                                      np.asarray(getattr(k, f)(*args)), f)


#: What the resources policy test builds of arm3.
_FEW = ("mass_matrix", "inverse_dynamics")


def test_a_large_build_skips_resources_unless_asked(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """Above CLONE_MAX_OPERATIONS resources.json is not measured by default (it says why,
    and that --resources measures it); --resources measures it, rebuilding a folder that
    holds an unmeasured one, and --no-resources skips it for any build. The other files
    do not change. (arm3's M and inverse dynamics only, ``functions=``: the same policy
    as for a whole build, a fraction of its derivations and of the compile that measures.)"""
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    out, text = tmp_path / "arm3", io.StringIO()
    monkeypatch.setattr(ext_build, "CLONE_MAX_OPERATIONS", 100)
    build = functools.partial(pipeline.build_description, functions=_FEW)
    build(desc, out, compile=False, formulation="recursive", progress=Progress(stream=text))
    skipped = json.loads((out / "resources.json").read_text())
    assert skipped["skipped"] is True and "functions" not in skipped
    assert "above 100" in skipped["reason"] and "--resources" in skipped["reason"]
    assert "resources.json: not measured (a large build: " in text.getvalue()
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    text = io.StringIO()
    build(desc, out, compile=False, formulation="recursive", progress=Progress(stream=text))
    assert "up to date" in text.getvalue()
    text = io.StringIO()
    build(desc, out, compile=False, formulation="recursive", resources=True,
          progress=Progress(stream=text))
    assert "resources.json was not measured (--resources)" in text.getvalue()
    measured = json.loads((out / "resources.json").read_text())
    assert "skipped" not in measured and measured["sources_sha256"] == skipped["sources_sha256"]
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert {k: v for k, v in after.items() if k not in ("resources.json", output.STAMP)} \
        == {k: v for k, v in before.items() if k not in ("resources.json", output.STAMP)}
    monkeypatch.setattr(ext_build, "CLONE_MAX_OPERATIONS", 10 ** 9)  # small: measured
    build(desc, out, compile=False, formulation="recursive", force=True, resources=False,
          progress=Progress(quiet=True))
    assert "--no-resources" in json.loads((out / "resources.json").read_text())["reason"]


def test_the_resources_help_names_the_threshold() -> None:
    import argparse

    from ctcgen.cli.app import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    action = next(a for a in sub.choices["build"]._actions if "--resources" in a.option_strings)
    text = " ".join(action.help.split())
    assert f"more than {ext_build.CLONE_MAX_OPERATIONS} operations" in text
    assert f"more than {pipeline.RESOURCES_MAX_OPERATIONS} operations in all" in text


def test_a_compiled_build_of_many_operations_skips_resources(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    """Above RESOURCES_MAX_OPERATIONS in all (a 6-7-joint arm) a build that compiles the
    extension leaves resources.json unmeasured by default and says why; --no-compile
    (firmware's build) and --resources measure it."""
    manifest = json.loads((ROOT / "generated" / "arm3" / "manifest.json").read_text())
    total = sum(ext_build.expression_operations(manifest).values())
    monkeypatch.setattr(pipeline, "RESOURCES_MAX_OPERATIONS", total - 1)
    reason = pipeline.unmeasured_reason(manifest, None, compile=True)
    assert reason is not None and f"{total} operations, above {total - 1}" in reason
    assert "--resources" in reason and "--no-compile" in reason
    assert pipeline.unmeasured_reason(manifest, None, compile=False) is None
    assert pipeline.unmeasured_reason(manifest, True, compile=True) is None
    monkeypatch.setattr(pipeline, "RESOURCES_MAX_OPERATIONS", total)
    assert pipeline.unmeasured_reason(manifest, None, compile=True) is None
    monkeypatch.setattr(pipeline, "RESOURCES_MAX_OPERATIONS", 10)
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O0 -std=c99")
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    text = io.StringIO()
    pipeline.build_description(desc, tmp_path / "p", progress=Progress(stream=text))
    assert json.loads((tmp_path / "p" / "resources.json").read_text())["skipped"] is True
    assert "resources.json: not measured (the expression functions have " in text.getvalue()
    ctcgen.load(tmp_path / "p")


def test_the_extension_is_split_into_units_that_define_each_function_once() -> None:
    """NAME_ext.c keeps the small expression functions and the public API; each function
    of at least SPLIT_MIN_OPERATIONS operations is defined in a unit of its own, named for
    it (hidden, with the same clone attribute, and needing nothing of NAME.h: the build
    compiles it before NAME.h exists), and nowhere else; the units hold all of NAME.c."""
    manifest = json.loads((ROOT / "generated" / "hand" / "manifest.json").read_text())
    c_text = (ROOT / "generated" / "hand" / "hand.c").read_text()
    ops = ext_build.expression_operations(manifest)
    big = {n for n, k in ops.items() if k >= ext_build.SPLIT_MIN_OPERATIONS}
    assert big and big != set(ops)  # hand has both kinds
    units = ext_build.split_sources(manifest, c_text)
    included = {rel: text for rel, text in units.items() if rel.endswith(".inc")}
    assert sorted(units) == sorted(["hand_ext.c", *(f"hand_ext_{n.partition('_cg_')[2]}.c"
                                                    for n in big), *included])
    for name in ops:
        defined = [rel for rel, text in included.items() if f" int {name}(const" in text]
        assert len(defined) == 1 and (defined[0] == "hand_part_0.inc") == (name not in big), \
            (name, defined)
    main = units["hand_ext.c"]
    for name in big:
        assert f'__attribute__((visibility("hidden"))) int {name}(' in main
        unit = next(rel for rel, text in units.items() if rel.endswith(".c") and rel !=
                    "hand_ext.c" and f" int {name}(" in text)
        clone = "HAND_CLONES" if name in ext_build.cloned(manifest) else "HAND_LARGE"
        assert f'{clone} __attribute__((visibility("hidden"))) int {name}(' in units[unit]
        inc = unit.replace("_ext_", "_part_").replace(".c", ".inc")
        assert '#include "hand.h"' not in units[unit] + units[inc], unit
    # every line of hand.c is in exactly one .inc but the preamble, which each repeats
    preamble = c_text[:c_text.index("/* hand_cg_")]
    assert included["hand_part_0.inc"].startswith(preamble)
    lines = set().union(*(text.splitlines() for text in included.values()))
    missing = [ln for ln in c_text.splitlines() if ln not in lines]
    assert len(missing) == len(big) and all("static int hand_cg_" in ln for ln in missing)


def test_split_and_single_unit_extensions_agree_bitwise(built, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    """The split extension (the default) and the one unit of extension_source give the
    same numbers bit for bit; its shared object exports the module's init only (GCC gives
    the resolvers of the units' clones default visibility)."""
    k = built("hand")  # split: hand has functions above SPLIT_MIN_OPERATIONS
    monkeypatch.setattr(ext_build, "SPLIT_MIN_OPERATIONS", 10 ** 9)
    one = recompiled(k, tmp_path / "hand")  # the same sources, compiled as one unit
    rng = np.random.default_rng(4)
    q, qd, qdd = (rng.uniform(-3, 3, (50, k.nq)) for _ in range(3))
    for f, args in (("mass_matrix", (q,)), ("inverse_dynamics", (q, qd, qdd)),
                    ("coriolis_matrix", (q, qd)), ("regressor_sl", (q, qd, qd, qdd)),
                    ("inverse_dynamics_derivatives", (q, qd, qdd))):
        np.testing.assert_array_equal(np.asarray(getattr(one, f)(*args)),
                                      np.asarray(getattr(k, f)(*args)), f)
    for out in (k.out_dir, tmp_path / "hand"):
        lib = next(Path(out).glob("_hand_cffi_*"))
        exported = subprocess.run(["nm", "-D", "--defined-only", str(lib)],
                                  capture_output=True, text=True, check=True).stdout
        assert "cg_" not in exported, lib


def test_clones_only_for_instruction_sets_the_host_has() -> None:
    """The extension's clones are for the best of avx512f and avx that /proc/cpuinfo
    lists (and the baseline): never one this processor could not run."""
    manifest = json.loads((ROOT / "generated" / "hand" / "manifest.json").read_text())
    source = ext_build.extension_source(manifest)
    targets = ext_build.clone_targets()
    try:
        flags = next(ln for ln in Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("flags")).split()
    except (OSError, StopIteration):
        pytest.skip("no /proc/cpuinfo flags here")
    assert targets == tuple(t for t in ("avx512f", "avx") if t in flags)
    assert ('"avx512f"' in source) == ("avx512f" in flags)
    assert ('target_clones("avx", "default")' in source) == ("avx" in flags)
    assert source.count('target_clones("') <= 2
    assert output.fingerprint(manifest)["clone_targets"] == list(targets)
