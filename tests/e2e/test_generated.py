"""Generated code: committed outputs, reproducibility, C hygiene, importability."""
from __future__ import annotations

import functools
import json
import os
import platform
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import ctcgen
from ctcgen.bindings.output import STAMP
from ctcgen.codegen.emit import RESOURCES, render_sources

from helpers import EXAMPLES, KILL_TIMEOUT_S, ROOT, build_example, build_sources, require_tool


def _text_files(folder: Path) -> dict[str, str]:
    """Generated text files by relative path (firmware/ included; binaries, build logs
    and the firmware example's build products left out)."""
    return {str(p.relative_to(folder)): p.read_text(encoding="utf-8")
            for p in sorted(folder.rglob("*"))
            if p.is_file() and (p.suffix in {".c", ".h", ".json", ".py", ".md"}
                                or p.name in ("Makefile", ".gitignore"))
            and "__pycache__" not in p.parts}


def _portable(files: dict[str, str]) -> dict[str, str]:
    """The files that must be byte-identical on every host: all but resources.json
    (stack and code size measured with the host compiler)."""
    return {k: v for k, v in files.items() if k != RESOURCES}


def _assert_same_resources_layout(got: str, want: str, where: str) -> None:
    """resources.json: the same functions and fields; the figures (and the compiler that
    measured them) may differ from host to host."""
    a, b = json.loads(got), json.loads(want)
    assert a["name"] == b["name"] and a["flags"] == b["flags"], where
    measured = [r for r in (a, b) if r["compiler"] is not None]
    for r in measured:  # "targets": cross compilers' figures, only when asked for
        assert set(r) - {"targets"} == {"schema", "name", "sources_sha256", "flags",
                                        "compiler", "stack_bytes", "code_bytes",
                                        "text_bytes_total"}, where
        assert all(isinstance(v, int) and v > 0 for key in ("stack_bytes", "code_bytes")
                   for v in r[key].values()), where
    if len(measured) == 2:
        for key in ("stack_bytes", "code_bytes"):
            assert sorted(a[key]) == sorted(b[key]), f"{where}: {key} lists other functions"
    for r in (a, b):
        if r["compiler"] is None:
            assert r["reason"], where


@pytest.fixture(scope="module")
def sources(tmp_path_factory: pytest.TempPathFactory):
    """The examples' generated sources by (name, precision), generated once for this
    module: the check of the committed outputs and the twelve compiler and C-standard
    combinations of test_generated_c_compiles_cleanly (the sources depend on neither)
    read one generation each instead of making their own. Read-only: copy before
    writing next to them. Only the double builds measure resources.json (the committed
    outputs and the host builds compare it; the float ones are only compiled)."""
    cache: dict[tuple[str, str], Path] = {}

    def get(name: str, precision: str) -> Path:
        if (name, precision) not in cache:
            out = tmp_path_factory.mktemp(f"sources-{precision}") / name
            cache[name, precision] = build_example(
                name, out, precision, compile=False,
                resources=None if precision == "double" else False)
        return cache[name, precision]

    return get


@pytest.mark.parametrize("name", EXAMPLES)
def test_committed_outputs_are_current(name: str, sources, request) -> None:
    """generated/NAME is exactly what the current generator writes (pytest
    --update-generated rewrites it); resources.json only in its layout."""
    fresh = sources(name, "double")
    committed = ROOT / "generated" / name
    if request.config.getoption("--update-generated"):
        shutil.rmtree(committed, ignore_errors=True)
        shutil.copytree(fresh, committed, ignore=shutil.ignore_patterns(STAMP))
    want, got = _text_files(fresh), _text_files(committed)
    assert sorted(got) == sorted(want), "file sets differ; run pytest --update-generated"
    for fname in _portable(want):
        assert got[fname] == want[fname], (f"generated/{name}/{fname} is stale; "
                                           "run pytest --update-generated")
    _assert_same_resources_layout(got[RESOURCES], want[RESOURCES], f"generated/{name}")
    manifest = json.loads(want["manifest.json"])
    assert RESOURCES in manifest["files"]
    assert json.loads(want[RESOURCES])["sources_sha256"] == manifest["sources_sha256"]


#: Builds of the examples that must write the committed bytes: another working directory,
#: an absolute description path, a relative output path, and (if installed) clang as $CC.
_ELSEWHERE = """
import os, sys, ctcgen
root, out, how = sys.argv[1:4]
for name in sys.argv[4:]:
    src = os.path.join(root, "examples", name + ".yaml")
    if how == "relative":
        src = os.path.relpath(src)
    dest = os.path.join(out, name)
    ctcgen.build(src, dest if how == "absolute" else os.path.relpath(dest), compile=False)
"""

#: An absolute path in generated text: "/" and two or more path components, not after a
#: word character, a dot, a colon or a slash (units such as m/s, URLs, C comments).
_ABSOLUTE = re.compile(r"(?<![\w.:/*<])/(?:[\w.+-]+/)+[\w.+-]+")


@pytest.mark.parametrize(("how", "seed"), [("absolute", "1"), ("relative", "2"), ("clang", "3")])
def test_outputs_do_not_depend_on_the_host(tmp_path: Path, sources, how: str, seed: str) -> None:
    """The golden-compared files are the same bytes whichever working directory, absolute
    or relative description and output paths, or compiler ($CC) the build ran with, and
    no absolute path enters any output (resources.json included). Each build runs in a
    fresh interpreter with its own hash seed (set and dict order, id()s), so the three
    agreeing with the committed bytes are also builds in separate processes agreeing with
    each other; and with the same compiler, resources.json is the same bytes as this
    process's build of the robot (the module's ``sources``)."""
    env = {**os.environ, "PYTHONHASHSEED": seed}
    if how == "clang":
        require_tool("clang")
        env["CC"] = "clang"
    cwd = tmp_path / "elsewhere" / "deeper"
    cwd.mkdir(parents=True)
    out = tmp_path / "out"
    # $CC shapes resources.json alone (its compiler): the clang build makes the pendulum
    # (arm3's derivation, seconds, is the other two builds' with two more hash seeds)
    names = ["pendulum"] if how == "clang" else ["pendulum", "arm3"]
    subprocess.run([sys.executable, "-c", _ELSEWHERE, str(ROOT), str(out),
                    "absolute" if how == "clang" else how, *names],
                   cwd=cwd, env=env, check=True)
    for name in names:
        got, committed = _text_files(out / name), _text_files(ROOT / "generated" / name)
        assert sorted(got) == sorted(committed)
        for fname, text in _portable(got).items():
            assert text == committed[fname], f"{how}: {name}/{fname} differs"
        _assert_same_resources_layout(got[RESOURCES], committed[RESOURCES], f"{how}: {name}")
        if how != "clang":
            assert got[RESOURCES] == (sources(name, "double") / RESOURCES).read_text(), \
                f"{how}: {name}/{RESOURCES} differs from this process's build"
        for fname, text in got.items():
            for root in {str(ROOT), str(tmp_path), str(Path.home()), sys.prefix}:
                assert root not in text, f"{how}: {root} in {name}/{fname}"
            assert not _ABSOLUTE.findall(text), f"{how}: {name}/{fname}"
    if how == "clang":
        resources = json.loads((out / "pendulum" / RESOURCES).read_text())
        assert resources["compiler"] is None or resources["compiler"].startswith("clang")


#: The generation under one OpenBLAS kernel: prints the kernel OpenBLAS runs (its core
#: name), then writes arm3 with an uncertainty (the robust constants), the hand (a tree)
#: and, of a URDF arm with frames and inertias rotated (the Kinova, with an uncertainty
#: overlay), what a build's manifest holds of numbers: pi, the base map and its values,
#: the adaptive scaling and settings, the control-rate report and the robust constants.
#: resources.json is not measured (a compile of NAME.c per robot and kernel): its figures
#: come from the C compiler, not from numpy, and the comparison leaves it out. arm3 and
#: the hand are built with the functions the manifest's numbers need (``--functions
#: robust_default,default_adaptive``: M and the regressors, with every literal of the
#: bodies' frames and inertias), not the derivatives and the other laws, whose C is
#: CasADi's from the same literals.
_UNDER_KERNEL = """
import ctypes, json, os, sys
import ctcgen
from ctcgen.codegen import plan
from ctcgen.codegen.kernels import recursive_kernels
from ctcgen.model.recursive import merged_bodies

def corename():
    with open("/proc/self/maps") as maps:
        paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
    for path in sorted(paths):
        lib = ctypes.CDLL(path)
        for symbol in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                       "openblas_get_corename64_", "openblas_get_corename"):
            if hasattr(lib, symbol):
                getattr(lib, symbol).restype = ctypes.c_char_p
                return getattr(lib, symbol)().decode()
    return None

import numpy  # loads OpenBLAS
print(corename())
arm3, hand, urdf, overlay, out = sys.argv[1:6]
few = ("robust_default", "default_adaptive")  # and M, the regressors they need
ctcgen.build(arm3, os.path.join(out, "arm3u"), compile=False, resources=False, functions=few)
ctcgen.build(hand, os.path.join(out, "hand"), compile=False, resources=False, functions=few)
desc = ctcgen.load_description(urdf, overlay=overlay)
ks = recursive_kernels(desc, names=frozenset({"regressor", "base_regressor_sl", "mass_matrix"}))
numbers = {"bodies": [[x.tolist() for x in (b.rotation, b.translation, b.com, b.inertia)]
                      for b in merged_bodies(desc)],
           "parameters": ks.parameters.manifest(repr),
           "adaptive": plan.adaptive_manifest(plan.adaptive_plan(desc, ks, s := plan.draw(desc)),
                                              "double"),
           "control_rate": plan.rate_manifest(plan.rate_report(desc, ks, s)),
           "robust": plan.robust_manifest(desc, plan.robust_plan(desc, ks, s), s, "double")}
with open(os.path.join(out, "kinova.json"), "w") as f:
    json.dump(numbers, f, indent=1)
"""

#: Two OpenBLAS kernels of other generations (AVX2 with FMA, and SSE3), which block and
#: round their products and sums differently.
_CORETYPES = ("Haswell", "Prescott")


@pytest.mark.slow  # two generations of arm3 and the hand: about 30 s of CPU
def test_outputs_do_not_depend_on_the_blas_kernel(tmp_path: Path) -> None:
    """numpy's OpenBLAS picks its kernels by CPU at run time (OPENBLAS_CORETYPE forces
    one): the generated files, and every number a URDF arm's manifest holds, are the
    same bytes under two kernels. Before the generator avoided BLAS, the base map, the
    base parameters' values and the URDF's rotated inertias differed in the last digits."""
    from helpers import robots_dir

    urdf = robots_dir() / "kinova_description" / "robots" / "kinova.urdf"
    arm3 = tmp_path / "arm3u.yaml"
    arm3.write_text((ROOT / "examples" / "arm3.yaml").read_text()
                    .replace("name: arm3", "name: arm3u")
                    + "\nuncertainty:\n  links: {upper_arm: {mass: 0.2}, tool: {mass: 0.2}}\n")
    overlay = tmp_path / "kinova_overlay.yaml"
    overlay.write_text("uncertainty:\n  links: {j2s6s200_link_4: {mass: 0.01}}\n")
    runs = {}
    for core in _CORETYPES:
        out = tmp_path / core
        # both variables set here, whatever the machine's environment holds (some set
        # OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE for old OpenBLAS builds)
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_L2_SIZE"}
        env.update(OPENBLAS_CORETYPE=core, OPENBLAS_NUM_THREADS="1", PYTHONHASHSEED="0")
        runs[core] = (out, subprocess.Popen(
            [sys.executable, "-c", _UNDER_KERNEL, str(arm3), str(ROOT / "examples" / "hand.yaml"),
             str(urdf), str(overlay), str(out)], cwd=tmp_path, env=env, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE))
    kernels = {}
    for core, (_, proc) in runs.items():
        stdout, stderr = proc.communicate(timeout=KILL_TIMEOUT_S)
        assert proc.returncode == 0, stderr
        kernels[core] = stdout.splitlines()[0]
    if "None" in kernels.values():
        pytest.skip("numpy does not run OpenBLAS here: no kernel to force")
    assert kernels["Haswell"] != kernels["Prescott"], kernels  # the kernels really differ
    a, b = (_text_files(runs[core][0]) | {"kinova.json": (runs[core][0] / "kinova.json")
                                          .read_text()} for core in _CORETYPES)
    assert sorted(a) == sorted(b)
    for fname in _portable(a):
        assert a[fname] == b[fname], f"{fname} differs between the OpenBLAS kernels {kernels}"
    robust = json.loads(a["arm3u/manifest.json"])["robust"]
    assert robust["uncertain"] and robust["alpha"] > 0  # the rounded bounds are exercised
    assert json.loads(a["kinova.json"])["robust"]["uncertain"]


def test_no_absolute_path_pattern_is_missed() -> None:
    """The pattern the test above greps with finds absolute paths, not units or URLs."""
    assert _ABSOLUTE.findall('from /home/me/robot.yaml; "x": "/tmp/a/b.c"') == \
        ["/home/me/robot.yaml", "/tmp/a/b.c"]
    assert not _ABSOLUTE.findall("[rad or m, per joint/s^2] /* a/b */ https://a.b/c/d")


def test_unchanged_description_is_not_rebuilt(tmp_path: Path) -> None:
    src = tmp_path / "pendulum.yaml"
    shutil.copy(ROOT / "examples" / "pendulum.yaml", src)
    # resources=False: four builds, none of whose resources.json this test reads
    build = functools.partial(ctcgen.build, compile=False, resources=False)
    first = build(src, tmp_path / "out")
    assert first.rebuilt
    stamp = (tmp_path / "out" / "pendulum.c").stat().st_mtime_ns
    src.write_text(src.read_text() + "\n# a comment changes nothing\n")
    again = build(src, tmp_path / "out")
    assert not again.rebuilt
    assert (tmp_path / "out" / "pendulum.c").stat().st_mtime_ns == stamp
    src.write_text(src.read_text().replace("mass: 1.0", "mass: 1.5"))
    assert build(src, tmp_path / "out").rebuilt
    assert build(src, tmp_path / "out", force=True).rebuilt


def test_build_keeps_files_it_did_not_write(tmp_path: Path) -> None:
    out = tmp_path / "out"
    build_sources("pendulum", out)
    (out / "notes.txt").write_text("mine")
    build_sources("pendulum", out)  # force=True: a real rebuild over the folder
    assert (out / "notes.txt").read_text() == "mine"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]


STRICT = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Werror"]


#: What only the Python extension's C may hold: x86-64, GCC or glibc specifics.
NOT_PORTABLE = ("__attribute__", "__builtin", "#pragma", "immintrin", "__x86_64__", "__GLIBC__",
                "__GNUC__", "__clang__", "target_clones", "_ZGV", "__m256d")


@pytest.mark.parametrize("name", EXAMPLES)
def test_portable_files_hold_nothing_for_one_target(name: str) -> None:
    """NAME.c and NAME_sim.c, the files firmware copies, are plain C99: the x86-64 clones
    live in the extension's translation unit only, and NAME.c only leaves a neutral hook
    for them (NAME_EXPR_ATTR); cos and sin are its own NAME_sincos, behind NAME_TRIG."""
    folder = ROOT / "generated" / name
    upper = name.upper()
    for fname in (f"{name}.c", f"{name}_sim.c", f"{name}.h"):
        text = (folder / fname).read_text()
        assert not [w for w in NOT_PORTABLE if w in text], fname
    kernel = (folder / f"{name}.c").read_text()
    assert f"#ifndef {upper}_EXPR_ATTR\n#define {upper}_EXPR_ATTR\n#endif" in kernel
    assert "_simulate(" not in kernel and "_control(" not in kernel
    sim = (folder / f"{name}_sim.c").read_text()
    assert f"int {name}_simulate(" in sim and "_cg_" not in sim


@pytest.mark.slow  # 8-40 s each with gcc: three robots, four translation units
@pytest.mark.parametrize("std", ["c99", "c11", "gnu11"])
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_generated_c_compiles_cleanly(tmp_path: Path, sources, cc: str, precision: str,
                                     std: str) -> None:
    """NAME.c and NAME_sim.c compile strictly (objects in C99, the front end's checks in
    C11 and gnu11), need only libm and export only the API;
    the extension's NAME_ext.c (NAME.c with the x86-64 speed-ups) compiles strictly too,
    with each opt-out macro, holds the clones just where they apply and calls no vector
    library.

    One cell compiles at -O2, for the warnings only GCC's optimiser finds
    (-Wmaybe-uninitialized, -Warray-bounds, -Wstringop-overflow, ...): gcc, double, C99,
    the portable units and the extension's default NAME_ext.c. Every other compile is at
    -O0, which shows every front-end warning (clang's are all front-end) and makes the same
    symbols and clones (target_clones is an attribute, honoured at any -O): the float
    build's code is the double one's with other types, the opt-out macros only change
    attributes and the split units are NAME_ext.c's functions moved (CPU: the matrix took
    about 100 s with every object at -O2)."""
    from ctcgen.bindings.build import (
        clone_targets,
        expression_operations,
        extension_source,
        split_sources,
    )

    require_tool(cc)
    libm = {"sin", "cos", "sincos", "sqrt", "tan", "exp", "log", "fabs", "atan2", "pow"}
    libm |= {f + "f" for f in libm}
    # no vector library: cos and sin are NAME.c's own (NAME_sincos), also in the extension
    vector = {"_ZGVdN4v_cos", "_ZGVdN4v_sin", "__cpu_model"}
    # gcc on x86-64 glibc: the expression code's AVX clones, chosen at load time by a
    # resolver that calls libgcc's CPU detection
    clones = ({"__cpu_indicator_init", "__cpu_model", "_GLOBAL_OFFSET_TABLE_"} if cc == "gcc"
              else set())
    x86 = platform.machine() == "x86_64"

    optimised = (cc, precision, std) == ("gcc", "double", "c99")  # the -O2 cell

    def compile_unit(src: Path, defines: list[str], flags: list[str], o2: bool = False) -> Path:
        obj = src.with_suffix(".o")
        level = "-O2" if o2 and optimised else "-O0"
        proc = subprocess.run([cc, f"-std={std}", level, *flags, *defines, "-I", str(out),
                               "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        return obj

    def syntax_only(src: Path, flags: list[str]) -> None:
        proc = subprocess.run([cc, f"-std={std}", "-fsyntax-only", *flags, "-I", str(out),
                               str(src)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr

    def nm(*args: str) -> list[str]:
        return subprocess.run(["nm", *args], capture_output=True, text=True,
                              check=True).stdout.split()

    # memset/memcpy: gcc and clang may emit calls to them for any C (clang does for the
    # regressors' runs of zeros); every C runtime, freestanding ones included, provides
    # them (GCC manual, -ffreestanding), so they count as part of libm's C library here
    libm = libm | {"memset", "memcpy"}
    for name in ("pendulum", "arm3", "hand"):
        out = tmp_path / f"{name}-{precision}"
        shutil.copytree(sources(name, precision), out)  # the objects go next to the C
        flags = STRICT + (["-Wdouble-promotion"] if precision == "float" else [])
        upper = name.upper()
        manifest = json.loads((out / "manifest.json").read_text())
        for unit in (f"{name}.c", f"{name}_sim.c"):  # the portable files, as users copy them
            if std != "c99":
                # in C11 and gnu11, what the C mode changes: the front end's diagnostics
                # (-Wpedantic's rules, the headers' declarations); the objects, their
                # symbols and -O2's warnings are the same code's as in c99, checked there
                # (CPU: 48 compiles at -O2 of the three robots' portable files)
                syntax_only(out / unit, flags)
                continue
            obj = compile_unit(out / unit, [], flags, o2=True)
            undefined = {s for s in nm("-u", str(obj)) if s != "U"}
            # NAME_sim.c calls NAME.c's API, and takes the address of two of its functions
            # (a linker symbol in position-independent code)
            api = {f["c_name"] for f in manifest["functions"]} | {"_GLOBAL_OFFSET_TABLE_"}
            assert undefined <= libm | api, f"{unit}: {sorted(undefined - libm - api)}"
            assert not [s for s in nm(str(obj)) if ".avx" in s], unit
            defined = set(nm("-g", "--defined-only", str(obj))[2::3])
            assert defined == {f["c_name"] for f in manifest["functions"]
                               if f["c_file"] == unit}, unit  # nothing of CasADi's
        # The extension's C with gcc in one ISO and one GNU mode (c11 clones as c99
        # does), with clang (no clones) in c99, on the one-joint robot
        # and the tree; the split units in c99 only: the same code as NAME_ext.c's,
        # compiled apart (CPU: about 8 compiles of the expression code per combination
        # otherwise).
        if std == "c11" or (cc == "clang" and std != "c99") or name == "arm3":
            continue
        ext = tmp_path / "ext" / f"{name}-{precision}" / f"{name}_ext.c"
        ext.parent.mkdir(parents=True)
        ext.write_text(extension_source(manifest))
        for defines, allowed in (([], libm | clones),
                                 ([f"-D{upper}_LIBM_TRIG", f"-D{upper}_NO_AVX512"],
                                  libm | clones),
                                 ([f"-D{upper}_LIBM_TRIG", f"-D{upper}_NO_TARGET_CLONES"], libm)):
            if cc == "clang" and f"-D{upper}_NO_TARGET_CLONES" in defines:
                continue  # clang makes no target clones: the same code as the line before
            if std != "c99" and defines:
                # the opt-out macros in c99 only: their #if tests do not read the C mode,
                # and a GNU mode's one difference, no AVX-512 clone (__STRICT_ANSI__ unset),
                # is the default line's check (CPU: two compiles of the hand's expression
                # code with its clones per precision)
                continue
            obj = compile_unit(ext, defines, flags, o2=not defines)
            symbols = {s for s in nm("-u", str(obj)) if s != "U"}
            assert symbols <= allowed, f"{defines}: other symbols {sorted(symbols - allowed)}"
            assert not symbols & (vector - clones)
            baseline = f"-D{upper}_NO_TARGET_CLONES" in defines
            local = set(nm(str(obj)))
            found = {c for c in (".avx", ".avx512f") if f"{name}_cg_mass_matrix{c}" in local}
            targets = clone_targets()  # only the best the building processor has
            want = set() if baseline or not clones or not x86 or not targets else (
                {".avx"} if defines or std.startswith("gnu") or "avx512f" not in targets
                else {".avx512f"})
            assert found == want, defines
            defined = set(nm("-g", "--defined-only", str(obj))[2::3])
            assert defined == {f["c_name"] for f in manifest["functions"]
                               if f["c_file"] == f"{name}.c"}, defined
        # the units the extension compiles in parallel: strict too, and together they
        # define the API and, hidden, the expression functions moved out of NAME_ext.c
        if std != "c99":
            continue
        units = split_sources(manifest, (out / f"{name}.c").read_text())
        for rel, text in units.items():
            (ext.parent / rel).write_text(text)
        defined = set()
        for rel in units:
            if rel.endswith(".c"):
                obj = compile_unit(ext.parent / rel, [], flags)
                symbols = {s for s in nm("-u", str(obj)) if s != "U"}
                assert symbols <= libm | clones | set(expression_operations(manifest))
                defined |= set(nm("-g", "--defined-only", str(obj))[2::3])
        api = {f["c_name"] for f in manifest["functions"] if f["c_file"] == f"{name}.c"}
        moved = set(expression_operations(manifest))
        assert api <= defined and defined - api <= moved | {f"{f}.resolver" for f in moved}, \
            defined - api


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_header_compiles_alone(tmp_path: Path, cc: str, precision: str) -> None:
    """The header, first in a translation unit, compiles strictly with every macro used
    (HUGE_VAL in the effort limits of a joint without one needs <math.h>)."""
    require_tool(cc)
    text = (ROOT / "examples" / "pendulum.yaml").read_text()
    assert "effort: 20.0, " in text
    src = tmp_path / "pendulum.yaml"
    src.write_text(text.replace("effort: 20.0, ", ""))  # no effort limit: HUGE_VAL
    out = tmp_path / "out"
    ctcgen.build(src, out, precision=precision, compile=False, resources=False)  # not read
    header = (out / "pendulum.h").read_text()
    assert "HUGE_VAL" in header.split("_EFFORT_LIMIT {")[1].split("}")[0]
    real = "float" if precision == "float" else "double"
    (tmp_path / "tu.c").write_text(
        '#include "pendulum.h"\n'
        f"static const {real} effort[PENDULUM_NQ] = PENDULUM_EFFORT_LIMIT;\n"
        f"static const {real} viscous[PENDULUM_NQ] = PENDULUM_VISCOUS;\n"
        "int main(void) { pendulum_gains_t g; pendulum_sim_options_t o;\n"
        "  (void)g; (void)o; return effort[0] > viscous[0] ? 0 : 1; }\n")
    proc = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror",
                           "-I", str(out), "-c", "tu.c", "-o", "tu.o"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    _assert_fits(header, "pendulum.h (no effort limit)")


def _assert_fits(text: str, where: str, width: int = 100) -> None:
    long = [i + 1 for i, line in enumerate(text.splitlines()) if len(line) > width]
    assert not long, f"{where}: lines {long} are longer than {width} columns"


@pytest.mark.parametrize("name", EXAMPLES)
def test_header_lines_fit_and_comments_align(name: str) -> None:
    """Prototypes and comments wrap at 100 columns (in the C++ header, the loop example
    and the CMake file too); a struct's member comments start in one column, and so do a
    function's @param descriptions."""
    header = (ROOT / "generated" / name / f"{name}.h").read_text()
    _assert_fits(header, f"generated/{name}/{name}.h")
    for other in (f"{name}.hpp", "controller/main.cpp", "CMakeLists.txt"):
        _assert_fits((ROOT / "generated" / name / other).read_text(),
                     f"generated/{name}/{other}")
    lines = header.splitlines()
    start = lines.index("typedef struct {", lines.index(f"/** Options of {name}_simulate. */"))
    members = [ln for ln in lines[start + 1:] if ln.startswith("  ") and "/**<" in ln]
    members = members[:next(i for i, ln in enumerate(members) if "plant;" in ln) + 1]
    assert len(members) == 7 and len({ln.index("/**<") for ln in members}) == 1, members
    for doc in header.split("/**\n")[1:]:
        params = [ln for ln in doc.split("*/")[0].splitlines() if "@param[" in ln]
        columns = {len(ln) - len(ln.split(maxsplit=3)[-1]) for ln in params}
        assert len(columns) <= 1, params


def test_header_documents_the_api() -> None:
    header = (ROOT / "generated" / "arm3" / "arm3.h").read_text()
    for fn in ("inverse_dynamics", "mass_matrix", "coriolis_matrix", "gravity_vector",
               "friction_force", "nonlinear_effects", "forward_dynamics", "computed_torque",
               "inverse_dynamics_derivatives", "forward_dynamics_derivatives",
               "computed_torque_derivatives", "gains_from_settling_time", "default_gains"):
        assert f"int arm3_{fn}(" in header
    assert "#define ARM3_NQ 3" in header
    assert "DO NOT EDIT" in header and "row-major" in header
    assert "2: extend, prismatic [m; N]" in header
    assert "casadi" not in header.lower().replace("casadi sx operations", "")


def test_built_folder_is_importable_as_a_module(built) -> None:
    k = built("double_pendulum")
    env = {**os.environ, "PYTHONPATH": str(k.out_dir.parent)}
    code = (f"import importlib; m = importlib.import_module({k.out_dir.name!r}); "
            "print(m.nq, m.joint_names, m.mass_matrix([0.0, 0.0]).shape)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("(")[0].strip() == "2"


RENDER = """
import json, sys
from ctcgen.description import load_description
from ctcgen.model.dynamics import derive
from ctcgen.codegen.emit import render_sources
from ctcgen.codegen.kernels import lagrangian_kernels, recursive_kernels, select

dyn = derive(load_description(sys.argv[1]))
regressors = frozenset({"regressor", "regressor_sl", "base_regressor", "base_regressor_sl"})
ks = select(lagrangian_kernels(dyn), recursive_kernels(dyn.desc, names=regressors))
json.dump(render_sources(dyn.desc, ks)[1], sys.stdout, sort_keys=True)
"""

#: What the Lagrangian formulation does not provide, from the recursive one.
REGRESSORS = frozenset({"regressor", "regressor_sl", "base_regressor", "base_regressor_sl"})


def test_renderer_is_a_pure_function(models) -> None:
    """render_sources depends on its arguments only: two fresh interpreters with other
    hash seeds (set and dict order, id()s) and this process, which has rendered another
    robot first, give the same text for every file."""
    from ctcgen.codegen.kernels import lagrangian_kernels, recursive_kernels, select

    def complete(dyn):
        return select(lagrangian_kernels(dyn), recursive_kernels(dyn.desc, names=REGRESSORS))

    source = str(ROOT / "examples" / "double_pendulum.yaml")  # as the models fixture reads it
    fresh = []
    for seed in ("1", "2"):
        proc = subprocess.run([sys.executable, "-c", RENDER, source], cwd=ROOT,
                              capture_output=True, text=True,
                              env={**os.environ, "PYTHONHASHSEED": seed})
        assert proc.returncode == 0, proc.stderr
        fresh.append(json.loads(proc.stdout))
    assert fresh[0] == fresh[1]
    other = models("pendulum")
    render_sources(other.desc, complete(other))
    dyn = models("double_pendulum")
    assert str(dyn.desc.source) == source
    here = render_sources(dyn.desc, complete(dyn))[1]
    assert sorted(here) == sorted(fresh[0])
    for fname in here:
        assert here[fname] == fresh[0][fname], fname


def test_outputs_honour_the_umask(tmp_path: Path) -> None:
    import stat

    old = os.umask(0o022)
    try:
        build_sources("pendulum", tmp_path / "out")
        from ctcgen.core.files import atomic_write

        atomic_write(tmp_path / "x.csv", lambda fh: fh.write("1\n"))
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "out" / "pendulum.c").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "x.csv").stat().st_mode) == 0o644


def test_builds_are_found_by_this_machines_path(tmp_path: Path) -> None:
    """Outputs name the description by file name only; the build stamp keeps its path
    here, so verify and simulate still find the build of each of two same-named files."""
    from ctcgen.pipeline.stages import find_build, input_paths

    other = tmp_path / "other" / "pendulum.yaml"
    other.parent.mkdir()
    other.write_text((ROOT / "examples" / "pendulum.yaml").read_text()
                     .replace("mass: 1.0", "mass: 2.0"))
    base = tmp_path / "generated"
    mine = build_sources("pendulum", base / "a")
    ctcgen.build(other, base / "b", compile=False)
    assert json.loads((base / "b" / "manifest.json").read_text())["source"] == "pendulum.yaml"
    assert input_paths(base / "b") == {"source": str(other)}
    assert find_build(other, base) == base / "b"
    assert find_build(ROOT / "examples" / "pendulum.yaml", base) == mine
    assert find_build(tmp_path / "elsewhere" / "pendulum.yaml", base) is None  # two by name


def test_code_size_counts_the_static_helpers(tmp_path: Path) -> None:
    """resources.json's code size of a function includes the static functions it calls
    (gcc's call graph titles them ``file.c:name``, nm ``name``), and a program of two
    translation units is measured through both."""
    from ctcgen.codegen.resources import compiler, measure

    require_tool("nm")
    if compiler() is None:
        require_tool("gcc")
    sources = {"a.c": "int b(int);\n__attribute__((noinline)) static int helper(int x) "
                      "{ return x * x + 3; }\nint a(int x) { return helper(x) + b(x); }\n",
               "b.c": "int c(int *v);\nint b(int x) { int v[32]; v[0] = x; return c(v); }\n"}
    found = measure(sources, ["a.c", "b.c"], ["a", "b", "helper"])
    if found is None:
        pytest.skip("the compiler does not write gcc's call graph")
    code, stack = found["code_bytes"], found["stack_bytes"]
    assert code["helper"] > 0 and stack["helper"] > 0
    assert code["a"] == found["text_bytes_total"]  # a, helper and b: all of the program
    assert stack["a"] > stack["b"] >= 32 * 4
