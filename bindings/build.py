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
import sys
import sysconfig
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import cffi

from ctcgen.bindings import pieces
from ctcgen.bindings.pool import CompilerPool, Task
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
             external_pieces: tuple[str, ...] = (), header: bool = True) -> dict[str, Any]:
    names = set(functions)
    return {**manifest, "header": header,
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


def _helpers_called(helpers: str, body: str, name: str) -> str:
    """The definitions of the CasADi helpers (``NAME_casadi_sq``, ...) in ``helpers`` that
    ``body`` calls (an unused static function is a warning), each followed by a blank
    line, by name: CasADi writes them in the order the functions of one code generator
    first need them, which differs between NAME.c and one function's own C, and a unit
    holds the same text either way."""
    found = {}
    for m in re.finditer(rf"^static [^\n(]*\b({re.escape(name)}_casadi_\w+)\(", helpers,
                         re.MULTILINE):
        eol = helpers.index("\n", m.start())
        end = eol + 1 if helpers[:eol].rstrip().endswith("}") else \
            helpers.index("\n}\n", m.start()) + 3
        found[m.group(1)] = helpers[m.start():end]
    return "".join(found[h] + "\n" for h in sorted(found) if re.search(rf"\b{h}\(", body))


def split_sources(manifest: dict[str, Any], c_text: str,
                  units_of: Callable[[dict[str, Any], str, str, str], dict[str, str]]
                  | None = None) -> dict[str, str]:
    """The extension's translation units for NAME.c (text ``c_text``), by file name:
    NAME_ext.c (NAME.c but for the expression functions of at least SPLIT_MIN_OPERATIONS
    operations, with the speed-ups of :func:`extension_source`) and, for each such
    function, the units of :func:`function_units`. The same operations in the same order
    with the same attributes and flags: the same numbers bit for bit as the one unit of
    :func:`extension_source`, compiled concurrently and much faster. With nothing to split
    (or NAME.c not as emit writes it), NAME_ext.c alone, as :func:`extension_source`.
    ``units_of``: what makes a function's units (default :func:`function_units`;
    :meth:`EarlyUnits.units_of` hands back those it made already)."""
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
    units = {f"{name}_ext.c": render("python/extension.c.j2", _context(
        manifest, [fn for fn in ops if fn not in spans], source=f"{name}_part_0.inc",
        external=big, storage="static")),
        f"{name}_part_0.inc": "".join(rest)}
    helpers = helper_definitions(preamble, name)
    for fn in big:
        start, end = spans[fn]
        units.update((units_of or function_units)(manifest, fn, c_text[start:end], helpers))
    return units


def helper_definitions(text: str, name: str) -> str:
    """The CasADi helpers (``NAME_casadi_sq``, ...) that ``text`` defines before its first
    expression function (NAME.c's preamble, or :func:`ctcgen.codegen.casadi_c.casadi_source`'s
    code): the text from the first one on, "" where there is none."""
    m = re.search(rf"^static [^\n(]*\b{re.escape(name)}_casadi_\w+\(", text, re.MULTILINE)
    return text[m.start():] if m else ""


def _unit_name(fn: str) -> str:
    """What names the units of expression function (or piece) ``fn``: its name after
    ``_cg_`` (``inverse_dynamics_derivatives``, ``regressor_piece2``)."""
    return fn.partition("_cg_")[2] or fn


def function_units(manifest: dict[str, Any], fn: str, definition: str, helpers: str
                   ) -> dict[str, str]:
    """The translation units of expression function ``fn`` (``definition``: its text as
    NAME.c holds it, comment line through closing brace; ``helpers``: CasADi helper
    definitions, :func:`helper_definitions`), by file name: NAME_ext_E.c (E: the function's
    name after ``_cg_``) including NAME_part_E.inc, which holds the helpers it calls and the
    function, with the same attributes, hidden instead of static. A function compiled once
    (above CLONE_MAX_OPERATIONS) is first rewritten by :func:`ctcgen.bindings.pieces.rewrite`
    (its long-lived values through a volatile work array, and cut into pieces of at most
    PIECE_OPERATIONS statements), each piece in units of its own (NAME_ext_E_pieceJ.c,
    NAME_part_E_pieceJ.inc), which the function calls.

    The units depend on nothing else of the build (not NAME.h, nor the other functions:
    ``manifest`` is read for the robot's name, the real type and ``fn``'s operation
    count), so that ``ctcgen build`` can compile them as soon as the function's kernel is
    derived (:class:`EarlyUnits`), long before NAME.c and NAME.h are written."""
    name, upper = manifest["name"], manifest["NAME"]
    once = fn not in cloned(manifest)
    rewritten = pieces.rewrite(definition) if once else None
    if rewritten is None:
        body = definition.replace(f"{upper}_EXPR_ATTR static int {fn}(",
                                  f"{upper}_EXPR_ATTR int {fn}(", 1)
        parts: list[tuple[str, str]] = []
    else:
        body = rewritten.function
        parts = list(zip(rewritten.pieces, rewritten.definitions))
    unit = _unit_name(fn)
    units = {f"{name}_ext_{unit}.c": render("python/extension.c.j2", _context(
        manifest, [fn], source=f"{name}_part_{unit}.inc", external=[], storage=_HIDDEN,
        external_pieces=rewritten.pieces if rewritten else (), header=False)),
        f"{name}_part_{unit}.inc": _part(helpers, body, manifest)}
    for piece, piece_definition in parts:
        unit = _unit_name(piece)
        units[f"{name}_ext_{unit}.c"] = render("python/extension.c.j2", _context(
            manifest, [], source=f"{name}_part_{unit}.inc", external=[], storage=_HIDDEN,
            pieces=(piece,), header=False))
        units[f"{name}_part_{unit}.inc"] = _part(helpers, piece_definition, manifest)
    return units


def _part(helpers: str, body: str, manifest: dict[str, Any]) -> str:
    """A NAME_part_E.inc of :func:`function_units`: NAME.c's attribute macro, the CasADi
    helpers of ``helpers`` that ``body`` calls, and ``body`` with a compiler barrier every
    BARRIER_STORES stores (:func:`ctcgen.bindings.pieces.with_barriers`), where the compiler
    is GCC or Clang."""
    upper = manifest["NAME"]
    barrier = f"{upper}_MEMORY_BARRIER"
    head = (f"/* An expression function of {manifest['name']}.c for the extension (ctcgen."
            f"bindings.build.function_units). */\n#ifndef {upper}_EXPR_ATTR\n"
            f"#define {upper}_EXPR_ATTR\n#endif\n\n" +
            _helpers_called(helpers, body, manifest["name"]))
    fenced = pieces.with_barriers(body, f"{barrier}()")
    if fenced == body:
        return head + body
    return (head + f"\n/* Ends gcc's search for earlier stores of a value (ctcgen.bindings.pieces."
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
    """The C files the extension compiles besides the cffi module: the units of
    :func:`split_sources`, written to ``work`` (NAME_ext.c includes NAME.h from
    ``src_dir``), and every other C file of the build (NAME_sim.c), each its own
    translation unit. Compile them with ``-I src_dir``."""
    name = manifest["name"]
    c_text = (src_dir / f"{name}.c").read_text(encoding="utf-8")
    units = []
    for rel, text in split_sources(manifest, c_text).items():
        (work / rel).write_text(text, encoding="utf-8")
        if rel.endswith(".c"):
            units.append(work / rel)
    return [*units, *(src_dir / f for f in _other_sources(manifest))]


def _other_sources(manifest: dict[str, Any]) -> list[str]:
    """The build's C files besides NAME.c (NAME_sim.c), which the extension compiles as
    they are."""
    return sorted({fn["c_file"] for fn in manifest["functions"]} - {f"{manifest['name']}.c"})


def _included(rel: str, name: str) -> str:
    """The NAME_part_*.inc that unit ``rel`` (NAME_ext.c, NAME_ext_E.c) includes."""
    stem = rel.removesuffix(".c")
    return f"{name}_part_0.inc" if stem == f"{name}_ext" else \
        f"{name}_part_{stem.removeprefix(f'{name}_ext_')}.inc"


def _unit_cost(manifest: dict[str, Any], text: str, included: str | None) -> int:
    """A guess at a unit's compile time, to start the longest first: the size of the C it
    compiles (``included``, the NAME_part_*.inc that it includes, else its own ``text``),
    times the clones where it holds cloned functions."""
    size = len(included if included is not None else text)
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


def build_log(out_parent: Path, manifest: dict[str, Any]) -> Path:
    """Where a failed compile's log goes: NAME-build.log beside the output folder (in
    ``out_parent``, the folder that holds it and its staging folder)."""
    return out_parent / f"{manifest['name']}-build.log"


def _unit_task(rel: str, text: str, included: str | None, manifest: dict[str, Any],
               work: Path, src_dir: Path, log: Path) -> Task:
    """The compile of unit ``rel`` (written to ``work`` with the file it includes) into
    ``work``/its stem.o."""
    unit = work / rel
    unit.write_text(text, encoding="utf-8")
    if included is not None:
        (work / _included(rel, manifest["name"])).write_text(included, encoding="utf-8")
    obj = work / f"{unit.stem}.o"
    return Task(rel, _unit_cost(manifest, text, included),
                command=unit_command(unit, obj, src_dir), output=obj, log=log)


class EarlyUnits:
    """The units of each large expression function (:func:`function_units`), compiled in
    ``pool`` as soon as the derivation makes the function's kernel (:meth:`add`, which
    :func:`ctcgen.codegen.kernels.make_kernels` calls), while the derivation and the
    generation go on. Their C is CasADi's for that function alone
    (:func:`ctcgen.codegen.casadi_c.casadi_source`), which is its text in NAME.c:
    :meth:`take` hands the compile of a unit to the extension's build only where the
    unit that NAME.c then gives is the same text (else it is compiled again, from NAME.c),
    so the objects, and every number, are those of a build without this.

    ``name``, ``real``: the robot's name and real type; ``prefix``: its internal name
    (CasADi's functions); ``expressions``: the expressions whose C the build writes (None:
    all); ``log``: where a failed compile's log goes (:func:`build_log`). :meth:`close`
    drops what was not taken and removes the folder."""

    def __init__(self, pool: CompilerPool, name: str, real: str, prefix: str, log: Path,
                 expressions: frozenset[str] | None = None):
        self.pool, self.log, self.expressions = pool, log, expressions
        self.manifest: dict[str, Any] = {"name": name, "NAME": name.upper(), "real": real,
                                         "functions": []}
        self.prefix = prefix
        self.work = Path(tempfile.mkdtemp(prefix=f"ctcgen-{name}-units-"))
        self._units: dict[str, tuple[str, str | None, Task]] = {}
        #: seconds :meth:`add` took (CasADi's C of each function, its units)
        self.seconds = 0.0
        #: each function's units, by what made them (:meth:`units_of`)
        self._made: dict[str, tuple[tuple[Any, ...], dict[str, str]]] = {}

    def add(self, expression: str, function: Any, operations: int) -> None:
        """Queue the units of ``function`` (a kernel's CasADi Function, of ``operations``
        operations) if it is large enough for units of its own and its C is written;
        first raise a failed earlier compile (BuildError)."""
        self.pool.check()
        if operations < SPLIT_MIN_OPERATIONS or \
                (self.expressions is not None and expression not in self.expressions):
            return
        start = time.perf_counter()
        try:
            self._add(expression, function, operations)
        finally:
            self.seconds += time.perf_counter() - start

    def _add(self, expression: str, function: Any, operations: int) -> None:
        from ctcgen.codegen.casadi_c import casadi_source

        fn = function.name()
        manifest = {**self.manifest, "functions": [{"cg": {"name": fn},
                                                    "operations": operations}]}
        code = casadi_source(self.prefix, {expression: function}, manifest["real"],
                             f"{manifest['NAME']}_EXPR_ATTR")
        spans = _definitions(manifest, code, [fn])
        if spans is None:
            return  # not as emit writes it: split_sources compiles NAME.c as one unit then
        start, end = spans[fn]
        helpers = helper_definitions(code[:start], manifest["name"])
        units = function_units(manifest, fn, code[start:end], helpers)
        self._made[fn] = (self._key(manifest, fn, code[start:end], helpers), units)
        for rel, text in units.items():
            if rel.endswith(".c"):
                included = units.get(_included(rel, manifest["name"]))
                task = _unit_task(rel, text, included, manifest, self.work, self.work,
                                  self.log)
                self._units[rel] = (text, included, self.pool.submit(task))

    @staticmethod
    def _key(manifest: dict[str, Any], fn: str, definition: str, helpers: str
             ) -> tuple[Any, ...]:
        """What :func:`function_units` makes ``fn``'s units of."""
        return (manifest["name"], manifest["NAME"], manifest["real"],
                expression_operations(manifest)[fn], definition,
                _helpers_called(helpers, definition, manifest["name"]))

    def units_of(self, manifest: dict[str, Any], fn: str, definition: str, helpers: str
                 ) -> dict[str, str]:
        """:func:`function_units`, handing back the units :meth:`add` made where they are
        of the same function text, helpers and operation count (not made again: the
        rewrite into pieces of a large function takes seconds)."""
        held = self._made.get(fn)
        if held is not None and held[0] == self._key(manifest, fn, definition, helpers):
            return held[1]
        return function_units(manifest, fn, definition, helpers)

    def take(self, rel: str, text: str, included: str | None) -> Task | None:
        """The compile of unit ``rel`` if it was queued here with the same ``text`` and the
        same included file (None: compile it)."""
        held = self._units.pop(rel, None)
        if held is None:
            return None
        if held[:2] != (text, included):
            self.pool.cancel(held[2])
            return None
        return held[2]

    def discard(self) -> None:
        """Cancel the compiles that were not taken (no unit of NAME.c is theirs)."""
        for _, _, task in self._units.values():
            self.pool.cancel(task)
        self._units.clear()

    def close(self) -> None:
        self._units.clear()
        self._made.clear()
        shutil.rmtree(self.work, ignore_errors=True)


def compile_units(src_dir: Path, manifest: dict[str, Any], work: Path,
                  beside: Callable[[], object] | None = None, beside_cost: int = 0,
                  pool: CompilerPool | None = None, early: EarlyUnits | None = None
                  ) -> list[Path]:
    """Compile the units of :func:`extension_units` into objects in ``work``, up to
    :func:`jobs` compiler processes at once, longest first, in ``pool`` (default: a pool of
    its own); those ``early`` compiled already (or is compiling) are taken from it.
    ``beside`` (another compile, of about ``beside_cost`` bytes: resources.json's) runs in
    the same pool. A compile error raises BuildError with the log in ``src_dir``'s parent."""
    name = manifest["name"]
    log = build_log(src_dir.parent, manifest)
    units = split_sources(manifest, (src_dir / f"{name}.c").read_text(encoding="utf-8"),
                          early.units_of if early is not None else None)
    own = pool is None
    pool = CompilerPool(jobs()) if pool is None else pool
    try:
        tasks = []
        for rel, text in units.items():
            if not rel.endswith(".c"):
                continue
            included = units.get(_included(rel, name))
            task = early.take(rel, text, included) if early is not None else None
            tasks.append(task if task is not None else pool.submit(
                _unit_task(rel, text, included, manifest, work, src_dir, log)))
        if early is not None:
            early.discard()
        for rel in _other_sources(manifest):
            unit = src_dir / rel
            obj = work / f"{unit.stem}.o"
            tasks.append(pool.submit(Task(rel, unit.stat().st_size, output=obj, log=log,
                                          command=unit_command(unit, obj, src_dir))))
        if beside is not None:
            tasks.append(pool.submit(Task("resources", beside_cost, call=beside)))
        pool.set_limit(jobs())
        pool.wait(tasks)
        return [t.output for t in tasks if t.output is not None]
    finally:
        if own:
            pool.close()


def compile_extension(src_dir: Path, manifest: dict[str, Any],
                      beside: Callable[[], object] | None = None, beside_cost: int = 0,
                      pool: CompilerPool | None = None, early: EarlyUnits | None = None
                      ) -> Path:
    """Build the extension next to the sources in ``src_dir``; return its path. Its C is
    compiled by :func:`compile_units` (``beside`` runs among those compiles; ``pool`` and
    ``early``: the build's, which compiled some units already), then the cffi module,
    linked with those objects."""
    name = manifest["name"]
    src_dir = src_dir.resolve()
    mod = module_name(manifest)
    ffi = cffi.FFI()
    ffi.cdef(render("python/cdef.h.j2", manifest))
    batch = render("python/batch.c.j2", manifest)
    build_tmp = Path(tempfile.mkdtemp(prefix=f"ctcgen-{name}-"))
    log_file = build_tmp / "compile.log"
    try:
        objects = compile_units(src_dir, manifest, build_tmp, beside, beside_cost, pool,
                                early)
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
    "EarlyUnits",
    "cflags",
    "clone_targets",
    "cloned",
    "compile_extension",
    "compile_units",
    "compiler_program",
    "extension_source",
    "find_compiler",
    "find_extension",
    "function_units",
    "is_extension",
    "jobs",
    "module_name",
    "split_sources",
    "unit_command",
]
