"""Compile generated C into a cffi (API mode) Python extension.

The cdef is rendered from the manifest (``cdef.h.j2``, sharing its prototypes
with the public header), so the extension cannot drift from the C API.
"""
from __future__ import annotations

import functools
import hashlib
import io
import json
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import cffi

from ctcgen.emit import inside, render
from ctcgen.errors import BuildError, CompilerNotFoundError

#: Flags for the extension build. -O2 without -ffast-math: fast-math lets the
#: compiler reassociate and drop NaN/inf handling, which would break the
#: 1e-9 agreement with the reference and the NaN-propagation guarantees. -g0: Python's
#: own CFLAGS (which setuptools passes first) hold -g, and debug information for the
#: expression code's thousands of locals costs about 40 % of gcc's time on a large
#: function (docs/performance.md, "Large trees: generation cost"); nobody steps through it.
DEFAULT_CFLAGS = ("-O2", "-std=c99", "-g0")

#: An expression function of more operations than this is compiled once, for baseline
#: x86-64, instead of in the three target clones (avx512f, avx, default): gcc's time grows
#: faster than linearly with a function's size, and the clones would triple it. The
#: clones give bitwise identical results, so this changes no number, but the baseline
#: code is slower (about 20 % on a 38,000-operation function: docs/performance.md). With
#: GCC it is also compiled at -O1 (extension.c.j2): as fast as -O2 there, a quarter less
#: compile time.
#: Every function of the examples and of bench/perf.py's arms (panda, ur5, allegro: at
#: most 7,100 operations, the derivatives) is below it; Baxter's derivatives, Coriolis
#: matrix and regressor_sl and a 12-joint random chain's are above it.
CLONE_MAX_OPERATIONS = 10000


def module_name(manifest: dict[str, Any]) -> str:
    """Extension module name; it carries a hash of the sources so that a rebuilt
    kernel never collides with one already loaded in the same process."""
    return f"_{manifest['name']}_cffi_{manifest['sources_sha256'][:12]}"


def cflags() -> list[str]:
    """Compiler flags: CTCGEN_CFLAGS replaces the defaults when set."""
    env = os.environ.get("CTCGEN_CFLAGS")
    return env.split() if env else list(DEFAULT_CFLAGS)


#: Compilers tried, in order, when $CC is not set (after the one Python was built with).
COMPILERS = ("cc", "gcc", "clang")


def _python_cc() -> list[str]:
    """The program of the compiler Python was built with ([] if it does not say)."""
    return (sysconfig.get_config_var("CC") or "").split()[:1]


def find_compiler() -> list[str]:
    """The C compiler command: ``$CC`` (which may carry arguments, e.g. ``ccache gcc``),
    else the compiler Python was built with, else the first of ``cc``, ``gcc``, ``clang``
    on the PATH.

    Raises
    ------
    CompilerNotFoundError
        If ``$CC`` names a program that does not exist, or none of the above is found.
    """
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None:
            raise CompilerNotFoundError(
                f"no C compiler found ($CC is {env!r}, not a program on the PATH)",
                "set CC to an installed compiler (or unset it)")
        return cmd
    python_cc = _python_cc()
    for name in dict.fromkeys(python_cc + list(COMPILERS)):
        if shutil.which(name) is not None:
            return [name]
    looked = ", ".join(dict.fromkeys(["$CC", *COMPILERS, *python_cc]))
    raise CompilerNotFoundError(f"no C compiler found (looked for {looked})", "install gcc")


@contextmanager
def _setuptools_compiler(cmd: list[str]) -> Iterator[None]:
    """Make setuptools (which cffi drives) use ``cmd``: it reads $CC, else Python's own
    compiler, which may not be installed."""
    if "CC" in os.environ or cmd[:1] == _python_cc():
        yield
        return
    os.environ["CC"] = shlex.join(cmd)
    try:
        yield
    finally:
        os.environ.pop("CC", None)


def _compiler() -> str:
    """The compiler's program, for the build fingerprint ("" when there is none)."""
    try:
        return find_compiler()[0]
    except CompilerNotFoundError:
        return ""


def extension_source(manifest: dict[str, Any]) -> str:
    """The C of NAME_ext.c, the extension's translation unit for NAME.c: it includes NAME.c
    with the speed-ups for x86-64 that the portable file leaves out (target clones of the
    expression code; glibc's vector cos and sin in double precision, where there are at
    least two joints to share a vector). See extension.c.j2."""
    trig = any(fn["cg"] and fn["cg"]["trig"] is not None for fn in manifest["functions"])
    nq = manifest["nq"]
    return render("extension.c.j2", {**manifest, "lanes": (nq + 3) // 4 * 4,
                                     "vector_trig": trig and manifest["real"] == "double"
                                     and nq >= 2, "cloned": cloned(manifest),
                                     "large": [n for n in expression_operations(manifest)
                                               if n not in cloned(manifest)]})


def expression_operations(manifest: dict[str, Any]) -> dict[str, int]:
    """The operation count of each expression function of NAME.c, by its C name."""
    return {fn["cg"]["name"]: int(fn["operations"] or 0) for fn in manifest["functions"]
            if fn["cg"] is not None}


def cloned(manifest: dict[str, Any]) -> list[str]:
    """The expression functions the extension compiles in target clones: those of at
    most CLONE_MAX_OPERATIONS operations (the others once, for baseline x86-64)."""
    return [name for name, ops in expression_operations(manifest).items()
            if ops <= CLONE_MAX_OPERATIONS]


def extension_units(src_dir: Path, manifest: dict[str, Any], work: Path) -> list[Path]:
    """The C files the extension compiles besides the cffi module: NAME_ext.c, written to
    ``work`` (it includes NAME.c from ``src_dir``), and every other C file of the build
    (NAME_sim.c), each its own translation unit. Compile them with ``-I src_dir``."""
    name = manifest["name"]
    ext = work / f"{name}_ext.c"
    ext.write_text(extension_source(manifest), encoding="utf-8")
    others = sorted({fn["c_file"] for fn in manifest["functions"]} - {f"{name}.c"})
    return [ext, *(src_dir / f for f in others)]


def check_compile(src_dir: Path, manifest: dict[str, Any], log_dir: Path) -> None:
    """Check the extension's C first (syntax only: quick), so a C error is reported
    cleanly rather than from inside setuptools."""
    name = manifest["name"]
    with tempfile.TemporaryDirectory() as tmp:
        for unit in extension_units(src_dir, manifest, Path(tmp)):
            cmd = [*find_compiler(), *cflags(), "-fsyntax-only", "-c", str(unit),
                   "-I", str(src_dir), "-o", str(Path(tmp) / f"{unit.stem}.o")]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode == 0:
                continue
            log = log_dir / f"{name}-build.log"
            log.write_text(" ".join(cmd) + "\n" + proc.stdout + proc.stderr, encoding="utf-8")
            first = next((ln for ln in proc.stderr.splitlines() if "error" in ln),
                         proc.stderr.strip().splitlines()[0] if proc.stderr.strip() else
                         "unknown")
            raise BuildError(" ".join(cmd), str(log), first)


def compile_extension(src_dir: Path, manifest: dict[str, Any]) -> Path:
    """Build the extension next to the sources in ``src_dir``; return its path."""
    name = manifest["name"]
    src_dir = src_dir.resolve()
    check_compile(src_dir, manifest, src_dir.parent)
    mod = module_name(manifest)
    ffi = cffi.FFI()
    ffi.cdef(render("cdef.h.j2", manifest))
    batch = render("batch.c.j2", manifest)
    build_tmp = Path(tempfile.mkdtemp(prefix=f"ctcgen-{name}-"))
    log_file = build_tmp / "compile.log"
    try:
        units = extension_units(src_dir, manifest, build_tmp)
        ffi.set_source(mod, batch, sources=[str(u) for u in units],
                       include_dirs=[str(src_dir)], extra_compile_args=cflags(),
                       libraries=["m"])
        with _setuptools_compiler(find_compiler()), _captured_output(log_file):
            built = Path(ffi.compile(tmpdir=str(build_tmp), verbose=False))
        target = src_dir / built.name
        shutil.move(str(built), target)
        return target
    except Exception as exc:  # noqa: BLE001 - setuptools raises several unrelated types
        log = src_dir.parent / f"{name}-build.log"
        text = log_file.read_text(encoding="utf-8", errors="replace") if log_file.exists() else ""
        log.write_text(text + f"\n{type(exc).__name__}: {exc}\n", encoding="utf-8")
        first = next((ln for ln in text.splitlines() if "error" in ln), str(exc).splitlines()[0])
        raise BuildError(f"cffi compile of {mod}", str(log), first) from None
    finally:
        shutil.rmtree(build_tmp, ignore_errors=True)


@contextmanager
def _captured_output(path: Path) -> Iterator[None]:
    """Send this process's stdout and stderr (file descriptors 1 and 2, so the
    compiler's output too) to ``path`` while the block runs."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(path, "wb") as fh:
        os.dup2(fh.fileno(), 1)
        os.dup2(fh.fileno(), 2)
        try:
            with redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
                yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


# --------------------------------------------------------------------------- up to date

#: Written next to the outputs after every build: the fingerprint of everything that
#: shaped them and the sha256 of every file written. It depends on the host (compiler,
#: ctcgen's source), so it is kept out of the committed text files (and gitignored).
STAMP = ".ctcgen-stamp"
STAMP_SCHEMA = 1


@functools.cache
def ctcgen_source_sha256() -> str:
    """Hash of ctcgen's own code: generator/, bindings/ (Python) and templates/."""
    import ctcgen
    import ctcgen.templates

    return tree_sha256([Path(ctcgen.__file__).parent, Path(ctcgen.templates.__file__).parent,
                        Path(__file__).parent])


def tree_sha256(roots: list[Path]) -> str:
    """Hash of the source files (.py, .j2, .h, .c, .md) under ``roots``, by path and content."""
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and \
                    path.suffix in {".py", ".j2", ".h", ".c", ".md"}:
                digest.update(f"{root.name}/{path.relative_to(root).as_posix()}".encode()
                              + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


@functools.cache
def _compiler_identity(cc: str) -> str:
    path = shutil.which(cc)
    if path is None:
        return f"{cc} (not found)"
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, check=False,
                             timeout=30)
        first = (out.stdout or out.stderr).strip().splitlines()
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{os.path.realpath(path)}: {first[0] if first else 'unknown version'}"


def fingerprint(manifest: dict[str, Any]) -> dict[str, Any]:
    """Everything that shapes a build's output besides its text: the description and
    options (from ``manifest``), ctcgen's version and source, CasADi's and SymPy's
    versions, the compilers (the extension's, and the one that measures stack and code
    size for the header) and CTCGEN_CFLAGS."""
    from ctcgen import __version__
    from ctcgen.resources import compiler as measuring_compiler

    versions = manifest.get("versions", {})
    measuring = measuring_compiler()
    cc = _compiler()
    return {
        "description_sha256": manifest.get("source_sha256"),
        "options": manifest.get("options"),
        "ctcgen": __version__,
        "ctcgen_source_sha256": ctcgen_source_sha256(),
        "casadi": versions.get("casadi"),
        "sympy": versions.get("sympy"),
        "compiler": _compiler_identity(cc) if cc else None,
        "measuring_compiler": _compiler_identity(measuring) if measuring else None,
        "CTCGEN_CFLAGS": os.environ.get("CTCGEN_CFLAGS"),
    }


_WHAT = {"description_sha256": "the description", "options": "the build options",
         "ctcgen": "ctcgen's version", "ctcgen_source_sha256": "ctcgen's source (generator, "
         "templates or bindings)", "casadi": "CasADi's version", "sympy": "SymPy's version",
         "compiler": "the C compiler", "measuring_compiler": "the C compiler",
         "CTCGEN_CFLAGS": "CTCGEN_CFLAGS"}


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_stamp(folder: Path, manifest: dict[str, Any], files: list[str],
                paths: dict[str, str] | None = None) -> str:
    """Write the stamp of the build staged in ``folder`` (``files`` relative to it);
    ``paths``: the absolute paths of the inputs on this machine (the description, an
    overlay), which the portable outputs name by file name only."""
    stamp = {"schema": STAMP_SCHEMA, "fingerprint": fingerprint(manifest),
             "files": {rel: file_sha256(folder / rel) for rel in sorted(files)},
             "paths": dict(paths or {})}
    (folder / STAMP).write_text(json.dumps(stamp, indent=2, sort_keys=True) + "\n",
                                encoding="utf-8")
    return STAMP


def read_stamp(out_dir: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((out_dir / STAMP).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("schema") == STAMP_SCHEMA else None


def stale_reason(out_dir: Path, wanted: dict[str, Any], compile: bool) -> str | None:
    """Why the build in ``out_dir`` is not an up-to-date build of ``wanted`` (a
    fingerprint-relevant manifest: source_sha256, options, versions), or None.

    Also checks that every file the build wrote is still there, unchanged (a truncated
    extension, a deleted or edited source is rebuilt)."""
    stamp = read_stamp(out_dir)
    if stamp is None:
        return "no build stamp (built by an older ctcgen, or not by ctcgen)"
    old, files = stamp.get("fingerprint"), stamp.get("files")
    if not isinstance(old, dict) or not isinstance(files, dict):
        return "the build stamp is damaged"
    new = fingerprint(wanted)
    changed = sorted({_WHAT.get(k, k) for k in set(old) | set(new) if old.get(k) != new.get(k)})
    if changed:
        return f"{' and '.join(changed)} changed since it was built"
    for rel, sha in sorted(files.items()):
        if not inside(rel):
            return "the build stamp is damaged"
        path = out_dir / rel
        if not path.is_file():
            return f"{rel} is missing"
        if file_sha256(path) != sha:
            return f"{rel} was changed or damaged since it was built"
    if compile and not any(rel.startswith("_") and _is_extension(rel) for rel in files):
        return "the extension was not compiled (built with --no-compile)"
    return None


def _is_extension(name: str) -> bool:
    return any(name.endswith(s) for s in _suffixes())


def find_extension(out_dir: Path, manifest: dict[str, Any]) -> Path | None:
    mod = module_name(manifest)
    for suffix in _suffixes():
        path = out_dir / f"{mod}{suffix}"
        if path.is_file():
            return path
    return None


def _suffixes() -> list[str]:
    import importlib.machinery

    return list(importlib.machinery.EXTENSION_SUFFIXES)


def stale_extensions(out_dir: Path, manifest: dict[str, Any],
                     keep: Path | None = None) -> list[Path]:
    """Extensions of earlier builds of this robot in ``out_dir`` (ctcgen wrote them);
    ``keep``: the one to keep (default: this manifest's)."""
    keep = keep if keep is not None else find_extension(out_dir, manifest)
    prefix = f"_{manifest['name']}_cffi_"
    return [p for p in out_dir.glob(f"{prefix}*") if p != keep and p.is_file()
            and _is_extension(p.name)]


__all__ = [
    "CLONE_MAX_OPERATIONS",
    "DEFAULT_CFLAGS",
    "STAMP",
    "cflags",
    "cloned",
    "compile_extension",
    "extension_source",
    "find_compiler",
    "find_extension",
    "fingerprint",
    "module_name",
    "read_stamp",
    "stale_extensions",
    "stale_reason",
    "write_stamp",
]
