"""Compile generated C into a cffi (API mode) Python extension.

The cdef is rendered from the manifest (``python/cdef.h.j2``, sharing its prototypes
with the public header), so the extension cannot drift from the C API.
"""
from __future__ import annotations

import functools
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import cffi

from ctcgen.bindings import pieces
from ctcgen.codegen.emit import render
from ctcgen.core.errors import BuildError, CompilerNotFoundError

#: Flags for the extension build. -O2 without -ffast-math: fast-math lets the
#: compiler reassociate and drop NaN/inf handling, which would break the
#: 1e-9 agreement with the reference and the NaN-propagation guarantees. -g0: Python's
#: own CFLAGS (which setuptools passes first) hold -g, and debug information for the
#: expression code's thousands of locals costs about 40 % of gcc's time on a large
#: function (docs/performance.md, "Large trees: generation cost"); nobody steps through it.
DEFAULT_CFLAGS = ("-O2", "-std=c99", "-g0")

#: An expression function of more operations than this is compiled once, for baseline
#: x86-64, instead of in two target clones (the best of avx512f and avx that the building
#: processor has, and default: :func:`clone_targets`): gcc's time grows faster than
#: linearly with a function's size, and the clones would double it. The
#: clones give bitwise identical results, so this changes no number, but the baseline
#: code is slower (about 20 % on a 38,000-operation function: docs/performance.md). With
#: GCC it is also compiled at -O1 (python/extension.c.j2): as fast as -O2 there, a quarter less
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


def compiler_program() -> str:
    """The compiler's program, for the build fingerprint ("" when there is none)."""
    try:
        return find_compiler()[0]
    except CompilerNotFoundError:
        return ""


@functools.cache
def clone_targets() -> tuple[str, ...]:
    """The instruction sets of target clones that this machine's processor can run, of
    ``avx512f`` and ``avx`` (read from /proc/cpuinfo's flags; ``("avx",)`` where that cannot
    be read): the extension compiles a clone for the best of them beside the baseline one
    (python/extension.c.j2), none for a set the processor lacks, which would never be picked
    here."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ("avx",)
    flags = next((line.partition(":")[2].split() for line in text.splitlines()
                  if line.startswith("flags")), None)
    if flags is None:
        return ("avx",)
    return tuple(t for t in ("avx512f", "avx") if t in flags)


def _context(manifest: dict[str, Any], functions: list[str], *, source: str,
             external: list[str], storage: str, pieces: tuple[str, ...] = (),
             external_pieces: tuple[str, ...] = ()) -> dict[str, Any]:
    names = set(functions)
    return {**manifest,
            "cloned": [n for n in cloned(manifest) if n in names],
            "large": [n for n in expression_operations(manifest)
                      if n in names and n not in cloned(manifest)],
            "targets": clone_targets(), "source": source, "external": external,
            "storage": storage, "pieces": list(pieces),
            "sincos": source.endswith((".c", "_part_0.inc")) and trig_used(manifest),
            "external_pieces": list(external_pieces)}


def trig_used(manifest: dict[str, Any]) -> bool:
    """Whether NAME.c defines NAME_sincos (a function of it takes [cos q; sin q])."""
    return any(fn["cg"] is not None and (fn["cg"].get("trig") is not None
                                          or fn["cg"].get("trigs"))
               for fn in manifest["functions"])


def extension_source(manifest: dict[str, Any]) -> str:
    """The C of NAME_ext.c, the extension's translation unit for NAME.c: it includes NAME.c
    with the speed-up for x86-64 that the portable file leaves out (target clones of the
    expression code; cos and sin are NAME.c's own, as in the portable file). See
    python/extension.c.j2. The extension itself compiles
    the same code split into several units (:func:`split_sources`)."""
    return render("python/extension.c.j2", _context(
        manifest, list(expression_operations(manifest)), source=f"{manifest['name']}.c",
        external=[], storage="static"))


def expression_operations(manifest: dict[str, Any]) -> dict[str, int]:
    """The operation count of each expression function of NAME.c, by its C name."""
    return {fn["cg"]["name"]: int(fn["operations"] or 0) for fn in manifest["functions"]
            if fn["cg"] is not None}


def cloned(manifest: dict[str, Any]) -> list[str]:
    """The expression functions the extension compiles in target clones: those of at
    most CLONE_MAX_OPERATIONS operations (the others once, for baseline x86-64)."""
    return [name for name, ops in expression_operations(manifest).items()
            if ops <= CLONE_MAX_OPERATIONS]


#: An expression function of at least this many operations is compiled in a translation
#: unit of its own, in parallel with the others (:func:`split_sources`); the smaller ones
#: stay with the public functions in NAME_ext.c.
SPLIT_MIN_OPERATIONS = 1000

#: Hidden: the linkage of an expression function defined in one unit of the extension and
#: called from another (not exported from the shared object).
_HIDDEN = '__attribute__((visibility("hidden")))'


def _definitions(manifest: dict[str, Any], c_text: str, names: list[str]
                 ) -> dict[str, tuple[int, int]] | None:
    """Where NAME.c defines each expression function of ``names``: (start, end) of its
    comment line through its closing brace; None if one is not found as emit writes it."""
    upper = manifest["NAME"]
    spans = {}
    for fn in names:
        m = re.search(rf"^/\* {re.escape(fn)}:.*\n{upper}_EXPR_ATTR static int "
                      rf"{re.escape(fn)}\(", c_text, re.MULTILINE)
        end = c_text.find("\n}\n", m.end()) if m else -1
        if m is None or end < 0:
            return None
        spans[fn] = (m.start(), end + 3)
    return spans


def _used_helpers(preamble: str, body: str, name: str) -> str:
    """``preamble`` without the definitions of the CasADi helpers (``NAME_casadi_sq``, ...)
    that ``body`` does not call: an unused static function is a warning."""
    for helper in re.findall(rf"^static [^\n(]*\b({re.escape(name)}_casadi_\w+)\(",
                             preamble, re.MULTILINE):
        if re.search(rf"\b{helper}\(", body):
            continue
        m = re.search(rf"^static [^\n(]*\b{helper}\(", preamble, re.MULTILINE)
        assert m is not None
        eol = preamble.index("\n", m.start())
        end = eol + 1 if preamble[:eol].rstrip().endswith("}") else \
            preamble.index("\n}\n", m.start()) + 3
        if preamble.startswith("\n", end):
            end += 1
        preamble = preamble[:m.start()] + preamble[end:]
    return preamble


def split_sources(manifest: dict[str, Any], c_text: str) -> dict[str, str]:
    """The extension's translation units for NAME.c (text ``c_text``), by file name:
    NAME_ext.c (NAME.c but for the expression functions of at least SPLIT_MIN_OPERATIONS
    operations, with the speed-ups of :func:`extension_source`) and one NAME_ext_K.c per
    such function (NAME.c's preamble, the CasADi helpers it calls, and that function with
    the same attributes, hidden instead of static), each including a NAME_part_K.inc beside
    it. A function compiled once (above CLONE_MAX_OPERATIONS) is first rewritten by
    :func:`ctcgen.bindings.pieces.rewrite` (its long-lived values through a volatile work
    array, and cut into pieces of at most PIECE_OPERATIONS statements), each piece a unit of
    its own after the function's, which calls them. The same operations in the same order
    with the same attributes and flags: the same numbers bit for bit as the one unit of
    :func:`extension_source`, compiled concurrently and much faster. With nothing to split
    (or NAME.c not as emit writes it), NAME_ext.c alone, as :func:`extension_source`."""
    name = manifest["name"]
    ops = expression_operations(manifest)
    big = sorted((fn for fn, n in ops.items() if n >= SPLIT_MIN_OPERATIONS),
                 key=lambda fn: -ops[fn])
    every = _definitions(manifest, c_text, list(ops)) if big else None
    if not every:
        return {f"{name}_ext.c": extension_source(manifest)}
    spans = {fn: every[fn] for fn in big}
    preamble = c_text[:min(start for start, _ in every.values())]  # the CasADi helpers
    rest, at = [], 0
    for start, end in sorted(spans.values()):
        rest.append(c_text[at:start])
        at = end
    rest.append(c_text[at:])
    upper = manifest["NAME"]
    units = {f"{name}_ext.c": render("python/extension.c.j2", _context(
        manifest, [fn for fn in ops if fn not in spans], source=f"{name}_part_0.inc",
        external=big, storage="static")),
        f"{name}_part_0.inc": "".join(rest)}
    once = set(ops) - set(cloned(manifest))
    k = 0
    for fn in big:
        start, end = spans[fn]
        text = c_text[start:end]
        rewritten = pieces.rewrite(text) if fn in once else None
        if rewritten is None:
            body = text.replace(f"{upper}_EXPR_ATTR static int {fn}(",
                                f"{upper}_EXPR_ATTR int {fn}(", 1)
            parts: list[tuple[str, str, tuple[str, ...]]] = []
        else:
            body = rewritten.function
            parts = [(piece, definition, (piece,)) for piece, definition in
                     zip(rewritten.pieces, rewritten.definitions)]
        k += 1
        units[f"{name}_ext_{k}.c"] = render("python/extension.c.j2", _context(
            manifest, [fn], source=f"{name}_part_{k}.inc", external=[], storage=_HIDDEN,
            external_pieces=rewritten.pieces if rewritten else ()))
        units[f"{name}_part_{k}.inc"] = _part(preamble, body, manifest)
        for _, definition, declared in parts:
            k += 1
            units[f"{name}_ext_{k}.c"] = render("python/extension.c.j2", _context(
                manifest, [], source=f"{name}_part_{k}.inc", external=[], storage=_HIDDEN,
                pieces=declared))
            units[f"{name}_part_{k}.inc"] = _part(preamble, definition, manifest)
    return units


def _part(preamble: str, body: str, manifest: dict[str, Any]) -> str:
    """A NAME_part_K.inc of :func:`split_sources`: NAME.c's preamble with the CasADi helpers
    that ``body`` calls, and ``body`` with a compiler barrier every BARRIER_STORES stores
    (:func:`ctcgen.bindings.pieces.with_barriers`), where the compiler is GCC or Clang."""
    barrier = f"{manifest['NAME']}_MEMORY_BARRIER"
    fenced = pieces.with_barriers(body, f"{barrier}()")
    if fenced == body:
        return _used_helpers(preamble, body, manifest["name"]) + body
    return (_used_helpers(preamble, body, manifest["name"]) +
            f"\n/* Ends gcc's search for earlier stores of a value (ctcgen.bindings.pieces."
            f"with_barriers). */\n#if defined(__GNUC__)\n"
            f'#define {barrier}() __asm__ __volatile__("" ::: "memory")\n#else\n'
            f"#define {barrier}() ((void)0)\n#endif\n\n" + fenced)


def jobs() -> int:
    """How many compiler processes run at once: $CTCGEN_JOBS, else the processors this
    process may run on."""
    env = os.environ.get("CTCGEN_JOBS", "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def extension_units(src_dir: Path, manifest: dict[str, Any], work: Path) -> list[Path]:
    """The C files the extension compiles besides the cffi module, largest first: the
    units of :func:`split_sources`, written to ``work`` (they include NAME.h from
    ``src_dir``), and every other C file of the build (NAME_sim.c), each its own
    translation unit. Compile them with ``-I src_dir``."""
    name = manifest["name"]
    c_text = (src_dir / f"{name}.c").read_text(encoding="utf-8")
    units = []
    for rel, text in split_sources(manifest, c_text).items():
        (work / rel).write_text(text, encoding="utf-8")
        if rel.endswith(".c"):
            units.append(work / rel)
    others = sorted({fn["c_file"] for fn in manifest["functions"]} - {f"{name}.c"})
    return [*units, *(src_dir / f for f in others)]


def _unit_cost(manifest: dict[str, Any], unit: Path) -> int:
    """A guess at a unit's compile time, to start the longest first: the size of the C it
    compiles (the NAME_part_K.inc that NAME_ext[_K].c includes), times the clones where
    it holds cloned functions."""
    name = manifest["name"]
    k = "0" if unit.stem == f"{name}_ext" else unit.stem.rpartition("_")[2]
    inc = unit.with_name(f"{name}_part_{k}.inc")
    size = (inc if inc.is_file() else unit).stat().st_size
    text = unit.read_text(encoding="utf-8", errors="replace")
    clones = 1 + bool(clone_targets()) if any(f" {fn}(" in text for fn in cloned(manifest)) \
        else 1
    return size * clones


def unit_command(unit: Path, obj: Path, src_dir: Path) -> list[str]:
    """The compiler command for one unit of the extension: the flags setuptools gives the
    cffi module's sources (Python's CFLAGS, $CFLAGS, $CPPFLAGS, CCSHARED, then
    :func:`cflags`)."""
    base = [*shlex.split(sysconfig.get_config_var("CFLAGS") or ""),
            *shlex.split(os.environ.get("CFLAGS", "")),
            *shlex.split(os.environ.get("CPPFLAGS", "")),
            *shlex.split(sysconfig.get_config_var("CCSHARED") or "")]
    return [*find_compiler(), *base, *cflags(), "-I", str(src_dir), "-c", str(unit),
            "-o", str(obj)]


def compile_units(src_dir: Path, manifest: dict[str, Any], work: Path,
                  beside: Callable[[], object] | None = None, beside_cost: int = 0
                  ) -> list[Path]:
    """Compile the units of :func:`extension_units` into objects in ``work``, up to
    :func:`jobs` compiler processes at once, longest first; ``beside`` (another compile,
    of about ``beside_cost`` operations: resources.json's) runs in the same pool. A
    compile error raises BuildError with the log in ``src_dir``'s parent."""
    units = extension_units(src_dir, manifest, work)
    tasks: list[tuple[int, Callable[[], object]]] = []

    def compile_one(unit: Path, obj: Path) -> Callable[[], object]:
        def run() -> object:
            cmd = unit_command(unit, obj, src_dir)
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                log = src_dir.parent / f"{manifest['name']}-build.log"
                log.write_text(" ".join(cmd) + "\n" + proc.stdout + proc.stderr,
                               encoding="utf-8")
                first = next((ln for ln in proc.stderr.splitlines() if "error" in ln),
                             proc.stderr.strip().splitlines()[0] if proc.stderr.strip()
                             else "unknown")
                raise BuildError(" ".join(cmd), str(log), first)
            return obj
        return run

    objects = [work / f"{u.stem}.o" for u in units]
    tasks = [(_unit_cost(manifest, u), compile_one(u, o)) for u, o in zip(units, objects)]
    if beside is not None:
        tasks.append((beside_cost, beside))
    tasks.sort(key=lambda t: -t[0])
    with ThreadPoolExecutor(max(1, min(jobs(), len(tasks)))) as pool:
        futures = [pool.submit(task) for _, task in tasks]
        for future in futures:
            future.result()
    return objects


def compile_extension(src_dir: Path, manifest: dict[str, Any],
                      beside: Callable[[], object] | None = None, beside_cost: int = 0
                      ) -> Path:
    """Build the extension next to the sources in ``src_dir``; return its path. Its C is
    compiled by :func:`compile_units` (``beside`` runs among those compiles), then the cffi
    module, linked with those objects."""
    name = manifest["name"]
    src_dir = src_dir.resolve()
    mod = module_name(manifest)
    ffi = cffi.FFI()
    ffi.cdef(render("python/cdef.h.j2", manifest))
    batch = render("python/batch.c.j2", manifest)
    build_tmp = Path(tempfile.mkdtemp(prefix=f"ctcgen-{name}-"))
    log_file = build_tmp / "compile.log"
    try:
        objects = compile_units(src_dir, manifest, build_tmp, beside, beside_cost)
        link = []
        if sys.platform.startswith("linux"):  # export the module's init only: GCC gives
            # the resolvers of non-static target clones default visibility, hidden or not
            script = build_tmp / "exports.map"
            script.write_text(f"{{ global: PyInit_{mod}; local: *; }};\n", encoding="utf-8")
            link = [f"-Wl,--version-script={script}"]
        ffi.set_source(mod, batch, extra_objects=[str(o) for o in objects],
                       include_dirs=[str(src_dir)], extra_compile_args=cflags(),
                       extra_link_args=link, libraries=["m"])
        with _setuptools_compiler(find_compiler()), _captured_output(log_file):
            built = Path(ffi.compile(tmpdir=str(build_tmp), verbose=False))
        target = src_dir / built.name
        shutil.move(str(built), target)
        return target
    except BuildError:
        raise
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


def is_extension(name: str) -> bool:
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


__all__ = [
    "CLONE_MAX_OPERATIONS",
    "DEFAULT_CFLAGS",
    "SPLIT_MIN_OPERATIONS",
    "cflags",
    "clone_targets",
    "cloned",
    "compile_extension",
    "compile_units",
    "compiler_program",
    "extension_source",
    "find_compiler",
    "find_extension",
    "is_extension",
    "jobs",
    "module_name",
    "split_sources",
    "unit_command",
]
