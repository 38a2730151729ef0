"""The build pipeline, chained: describe -> derive -> lower -> emit -> compile.

``build()`` is what ``ctcgen build`` runs. Stages are separate functions in
their own modules; only this module and ``cli.py`` chain them.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ctcgen.bindings.output import read_manifest

from .. import __version__
from ..codegen.emit import (
    MANIFEST,
    PARAMS,
    RESOURCES,
    GeneratedFiles,
    build_options,
    render_sources,
    resources_text,
    unmeasured_resources_text,
    versions,
)
from ..codegen.functions import selection
from ..codegen.kernels import (
    KernelSet,
    Made,
    emitted,
    emitted_names,
    expression_names,
    lagrangian_kernels,
    missing,
    recursive_kernels,
    select,
)
from ..codegen.resources import TARGETS
from ..core.errors import DescriptionError, Problem, UsageError
from ..core.progress import Progress
from ..description.loader import load_description
from ..description.robot import RobotDescription, internal_name
from ..model.dynamics import check_mass_matrix, derive

if TYPE_CHECKING:
    from ctcgen.bindings.build import EarlyUnits
    from ctcgen.bindings.kernel import Kernel
    from ctcgen.bindings.pool import CompilerPool


def default_out_dir(desc: RobotDescription) -> Path:
    return Path("generated") / desc.name


def build(path: str | Path, out_dir: str | Path | None = None, *, precision: str = "double",
          compile: bool = True, force: bool = False, strict: bool = False,
          quiet: bool = True, formulation: str = "auto", mimic: str = "reject",
          overlay: str | Path | None = None,
          settling_time: float | Sequence[float] | None = None,
          params: str = "literal", resources: bool | None = None,
          resources_targets: Sequence[str] = (),
          extra: Mapping[str, Any] | None = None,
          functions: Sequence[str] | None = None) -> GeneratedFiles:
    """Build a description into C sources, a manifest and (by default) a Python extension.

    Parameters
    ----------
    path : path-like
        The robot description (YAML or URDF).
    out_dir : path-like, optional
        Output folder; default ``generated/NAME``.
    precision : {"double", "float"}
    compile : bool
        Also compile the cffi extension (needed by :func:`ctcgen.load`).
    force : bool
        Rebuild even if the folder already holds an up-to-date build, and overwrite
        files there that ctcgen did not write (or another robot's build).
    strict : bool
        Inertia that breaks the triangle inequalities is an error.
    quiet : bool
        No progress on stderr.
    formulation : {"auto", "recursive", "lagrangian"}
        See :func:`derive_kernels`.
    mimic : {"reject", "independent"}
        URDF mimic joints: refuse them, or treat each as its own actuated joint.
    overlay : path-like, optional
        A YAML overlay merged onto the description (see ``docs/description.md``).
    settling_time : float or sequence of floats, optional
        Replaces the description's (and overlay's) settling times [s].
    params : {"literal", "runtime"}
        The dynamic parameters pi baked into the C as literals (default, fastest), or read
        at run time from a ``NAME_params_t`` that every function of the model takes first
        (docs/identification.md, "Parameters at run time").
    resources : bool, optional
        Measure the stack and code size of every public function for ``resources.json``
        (True), or not (False); default: yes, unless the build has an expression function
        above ``CLONE_MAX_OPERATIONS`` or, compiling the extension, more than
        ``RESOURCES_MAX_OPERATIONS`` operations in all (a 6-7-joint arm:
        :func:`unmeasured_reason`). Unmeasured, the file
        holds the reason instead of the figures. It does not change the other files.
    resources_targets : sequence of str, optional
        Also measure them for these targets (``ctcgen.codegen.resources.TARGETS``:
        ``"cortex-m4"``, with ``arm-none-eabi-gcc``), in ``resources.json``'s
        ``"targets"``; implies ``resources=True``.
    extra : mapping, optional
        Options of the description's format (xacro: ``xacro_args``, ``packages``).
    functions : sequence of str, optional
        Build only these functions of the kernel table (and what they need:
        :func:`ctcgen.codegen.functions.closure`); default: every function. An overlay's
        ``build: {functions: [...]}`` gives the default.

    Returns
    -------
    GeneratedFiles
    """
    progress = Progress(quiet)
    option = "--functions"
    if functions is None and overlay is not None:
        from ..description.overlay import overlay_functions

        written = overlay_functions(overlay)
        if written is not None:
            functions, option = list(written.names), written.where
    chosen = selection(functions, option)  # a bad name fails before any work
    if chosen is not None and functions is not None:
        asked = [f for f in chosen if f in {n.strip() for n in functions}]
        added = [f for f in chosen if f not in asked]
        progress.say(f"functions {', '.join(asked)}" + (f"; and what they need: "
                                                       f"{', '.join(added)}" if added else ""))
    with progress.stage("describe", shown_path(path)):
        desc = load_description(path, strict=strict, mimic=mimic, overlay=overlay,
                                settling_time=settling_time, extra=extra)
    return build_description(desc, out_dir, precision=precision, compile=compile, force=force,
                             formulation=formulation, progress=progress, params=params,
                             resources=resources, resources_targets=resources_targets,
                             functions=chosen,
                             load_options=load_options(strict=strict, mimic=mimic,
                                                       overlay=overlay,
                                                       settling_time=settling_time,
                                                       extra=extra),
                             packages=(extra or {}).get("packages"))


def shown_path(path: str | os.PathLike[str]) -> str:
    """A description's path as messages show it (standard input, ``-``, as <stdin>)."""
    from ..description.formats import STDIN
    from ..description.nodes import STDIN_SHOWN

    return STDIN_SHOWN if os.fspath(path) == STDIN else os.fspath(path)


def load_options(*, strict: bool = False, mimic: str = "reject",
                 overlay: str | Path | None = None,
                 settling_time: float | Sequence[float] | None = None,
                 extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The options that shaped a description, as the manifest records them; ``extra``
    (the format's options) only when given, its packages by name (the build stamp
    keeps their folders, as it keeps the overlay's path)."""
    ts = None if settling_time is None else [float(t) for t in np.atleast_1d(settling_time)]
    options = {"strict": bool(strict), "mimic": mimic,
               "overlay": None if overlay is None else str(overlay),
               "overlay_sha256": None if overlay is None else
               hashlib.sha256(Path(overlay).read_bytes()).hexdigest(),
               "settling_time": ts}
    if extra:
        options["extra"] = {k: (sorted(v) if k == "packages" else
                                dict(sorted(v.items())) if isinstance(v, Mapping) else v)
                            for k, v in sorted(extra.items())}
    return options


#: Up to this many joints, ``auto`` also derives the SymPy Lagrangian (seconds) and
#: keeps, per function, whichever formulation needs fewer operations.
LAGRANGIAN_MAX_NQ = 5
FORMULATIONS = ("auto", "recursive", "lagrangian")


def derive_kernels(desc: RobotDescription, formulation: str = "auto",
                   progress: Progress | None = None, params: str = "literal",
                   precision: str = "double",
                   functions: tuple[str, ...] | None = None,
                   on_kernel: Made | None = None) -> KernelSet:
    """The kernels of ``desc``: recursive, SymPy Lagrangian, or per function the
    cheaper of the two (``auto``; the Lagrangian only up to LAGRANGIAN_MAX_NQ joints).
    The functions the Lagrangian does not provide (the regressors) are recursive with
    ``lagrangian`` too. ``params="runtime"``: recursive only (pi as an SX input; the
    SymPy Lagrangian holds numbers), so ``auto`` means ``recursive`` then. In float the
    recursive kernels take the routes accurate row by row for the solves with M
    (:attr:`ctcgen.model.recursive.RecursiveFormulation.accurate`). ``functions``: only the
    expressions those functions (a :func:`~ctcgen.codegen.functions.selection`) and the
    plan need (:func:`~ctcgen.codegen.kernels.expression_names`); default all.
    ``on_kernel`` is told of each recursive kernel as it is made
    (:data:`~ctcgen.codegen.kernels.Made`)."""
    accurate = precision == "float"
    names = expression_names(functions)
    if formulation not in FORMULATIONS:
        raise UsageError(f"unknown formulation {formulation!r}; use one of "
                         f"{', '.join(FORMULATIONS)}")
    if params not in PARAMS:
        raise UsageError(f"unknown params {params!r}; use one of {', '.join(PARAMS)}")
    progress = progress or Progress(quiet=True)
    prefix = internal_name(desc.name)
    if params == "runtime":
        if formulation == "lagrangian":
            raise UsageError("--params runtime needs the recursive formulation (the SymPy "
                             "Lagrangian bakes the parameters in): use --formulation auto or "
                             "recursive")
        with progress.stage("recursive", f"Newton-Euler + CRBA in CasADi, {desc.nq} joints, "
                                         "parameters at run time"):
            rec = recursive_kernels(desc, prefix, names, runtime=True, report=progress.step,
                                    accurate=accurate, on_kernel=on_kernel)
            check_mass_matrix(desc, lambda q: np.array(rec.evaluate("mass_matrix", q)))
        return rec
    sets = []
    if formulation == "lagrangian" or (formulation == "auto" and desc.nq <= LAGRANGIAN_MAX_NQ):
        with progress.stage("derive", f"SymPy Lagrangian, {desc.nq} joints"):
            dyn = derive(desc)
        with progress.stage("lower", "SymPy -> CasADi"):
            sets.append(lagrangian_kernels(dyn, prefix, names))
    if formulation != "lagrangian":
        with progress.stage("recursive", f"Newton-Euler + CRBA in CasADi, {desc.nq} joints"):
            rec = recursive_kernels(desc, prefix, names, report=progress.step,
                                    accurate=accurate, on_kernel=on_kernel)
            if not sets:
                check_mass_matrix(desc, lambda q: np.array(rec.evaluate("mass_matrix", q)))
            sets.append(rec)
    else:
        lacking = missing(sets[0], names)  # what the Lagrangian lacks: the regressors
        if lacking:
            with progress.stage("recursive", f"{', '.join(sorted(lacking))} (Newton-Euler "
                                             "in CasADi)"):
                sets.append(recursive_kernels(desc, prefix, lacking, report=progress.step,
                                              accurate=accurate))
    return select(*sets)


def check_description(desc: RobotDescription,
                      mass_matrix: Callable[[np.ndarray], np.ndarray] | None = None
                      ) -> RobotDescription:
    """What ``ctcgen check`` adds to loading: M(q) must be positive definite, by the same
    test (:func:`ctcgen.model.dynamics.check_mass_matrix`) that ``build`` runs. ``mass_matrix``:
    M(q) of ``desc`` (default :func:`ctcgen.model.recursive.numeric_mass_matrix`)."""
    from ..model.recursive import numeric_mass_matrix

    check_mass_matrix(desc, mass_matrix or numeric_mass_matrix(desc))
    return desc


def build_description(desc: RobotDescription, out_dir: str | Path | None = None, *,
                      precision: str = "double", compile: bool = True, force: bool = False,
                      formulation: str = "auto", progress: Progress | None = None,
                      load_options: dict[str, Any] | None = None,
                      params: str = "literal", resources: bool | None = None,
                      resources_targets: Sequence[str] = (),
                      packages: Mapping[str, str] | None = None,
                      functions: tuple[str, ...] | None = None) -> GeneratedFiles:
    """Like :func:`build`, from a validated :class:`RobotDescription`; ``packages``:
    the folders of the ROS packages a xacro description was expanded with (kept in the
    build stamp, for verify and simulate on this machine); ``functions``: the functions
    to build, what they need included (:func:`~ctcgen.codegen.functions.selection`;
    None: all).

    The folder is up to date, and left alone, when its build stamp holds the same
    fingerprint (description, options, ctcgen's version and source, CasADi, the
    compiler, CTCGEN_CFLAGS) and every file it lists is there, unchanged. Files in the
    folder that ctcgen did not write, and another robot's build, are never replaced
    without ``force``.
    """
    from ctcgen.bindings.build import find_extension
    from ctcgen.bindings.output import (
        STAMP,
        foreign_files,
        install,
        make_staging_dir,
        read_stamp,
        staging_dir,
        stale_extensions,
        stale_reason,
        write_files,
        write_stamp,
    )

    progress = progress or Progress(quiet=True)
    targets = tuple(resources_targets)
    unknown = sorted(set(targets) - set(TARGETS))
    if unknown:
        raise UsageError(f"resources target {unknown[0]!r}: unknown; choose from "
                         f"{', '.join(TARGETS)}")
    if targets:
        resources = True
    if desc.expanded is not None:  # the expansion kept beside the build shapes it too
        load_options = {**(load_options or {}), "expanded_sha256":
                        hashlib.sha256(desc.expanded.encode("utf-8")).hexdigest()}
    out = Path(out_dir) if out_dir is not None else default_out_dir(desc)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder; give -o a folder")
    old = read_manifest(out)
    stamp = read_stamp(out) or {}
    owned = {STAMP} | (set(stamp["files"]) if isinstance(stamp.get("files"), dict) else set())
    if old is not None and isinstance(old.get("files"), list):
        owned |= {rel for rel in old["files"] if isinstance(rel, str)}
    remove: list[str] = []
    if old is not None and old.get("name") != desc.name:
        if not force:
            raise UsageError(
                f"{out}: holds the build of robot {old.get('name')!r}; building {desc.name!r} "
                f"there would replace it: choose another -o folder, or add --force to remove "
                f"{old.get('name')!r}'s files first")
        remove = sorted(rel for rel in owned if isinstance(rel, str))
        if isinstance(old.get("name"), str):
            remove += [p.name for p in stale_extensions(out, old, keep=out / STAMP)]
        owned = set()
    wanted = {"source_sha256": desc.sha256, "versions": versions(),
              "options": build_options(precision, formulation, load_options, params,
                                       functions)}
    if not force and not remove and old is not None and old.get("name") == desc.name:
        reason = stale_reason(out, wanted, compile)
        if reason is None and resources is True and not resources_measured(out, targets):
            reason = f"{RESOURCES} was not measured (--resources" + \
                (f"-targets {','.join(targets)})" if targets else ")")
        if reason is None and (not compile or find_extension(out, old) is not None):
            progress.say(f"up to date {out} (nothing that shapes it changed; --force rebuilds)")
            return GeneratedFiles(out, old, tuple(old.get("files", [])), rebuilt=False)
        built_by = (old.get("versions") or {}).get("ctcgen")
        if reason is not None and stamp:
            progress.say(f"rebuild   {out}: {reason}")
        elif built_by != __version__:
            progress.say(f"rebuild   {out}: built by ctcgen {built_by}")

    if desc.nq >= MINUTES_NQ:
        progress.say(f"large     {desc.nq} joints: this build takes minutes (about "
                     f"{_minutes(estimated_seconds(desc.nq))} on an idle core; "
                     "docs/performance.md, \"Large trees\")")
    with contextlib.ExitStack() as stack:
        pool, early = _early_compile(desc, out, formulation, params, precision, functions) \
            if compile else (None, None)
        if early is not None:  # on any exit (last in, first out): the compilers stop, then
            stack.callback(early.close)  # their folder goes
        if pool is not None:
            stack.callback(pool.close)
        kernels = derive_kernels(desc, formulation, progress, params, precision, functions,
                                 on_kernel=early.add if early is not None else None)
        operations = sum(kernels.op_count(k) for k in emitted(kernels, functions))
        with progress.stage("generate", f"C of {operations} operations"):
            manifest, files = render_sources(desc, kernels, precision, formulation, load_options,
                                             resources=False, report=progress.step,
                                             functions=functions)
            unmeasured = unmeasured_reason(manifest, resources, compile)
            if unmeasured is not None:
                files[RESOURCES] = unmeasured_resources_text(manifest, unmeasured)
                progress.step(f"{RESOURCES}: not measured ({unmeasured})")
            elif not compile:
                start = time.perf_counter()
                files[RESOURCES] = resources_text(manifest, files, targets)
                progress.step(f"stack and code size, {RESOURCES} "
                              f"({time.perf_counter() - start:.1f} s)")
        foreign = foreign_files(out, list(files), owned) if out.is_dir() else []
        if foreign and not force:
            shown = ", ".join(str(out / rel) for rel in foreign[:3]) + \
                (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise UsageError(f"{shown}: not written by ctcgen; building into {out} would overwrite "
                             f"{'it' if len(foreign) == 1 else 'them'}: move "
                             f"{'it' if len(foreign) == 1 else 'them'} away, choose another -o "
                             "folder, or add --force to overwrite")
        stage = staging_dir(out)
        try:
            make_staging_dir(stage)
            write_files(stage, files)
            extension = [_compile(stage, manifest, files, operations, progress,
                                  measure=unmeasured is None, targets=targets, pool=pool,
                                  early=early).name] if compile else []
            produced = [*files, *extension]
            # the outputs name only the file; standard input has no path
            paths = {"source": os.path.abspath(desc.source)} if os.path.isfile(desc.source) else {}
            overlay = (load_options or {}).get("overlay")
            if overlay is not None:
                paths["overlay"] = os.path.abspath(overlay)
            for name, folder in sorted((packages or {}).items()):
                paths[f"package:{name}"] = os.path.abspath(folder)
            produced.append(write_stamp(stage, manifest, produced, paths))
            install(stage, out, produced, last=STAMP, remove=remove)
        finally:
            if stage.exists():
                shutil.rmtree(stage, ignore_errors=True)
        if compile:
            for stale in stale_extensions(out, manifest):
                stale.unlink()
    progress.say(f"wrote     {out}/ ({', '.join(sorted(files))})")
    return GeneratedFiles(out, manifest, tuple(sorted(files)), rebuilt=True)


#: From this many joints a build is said at its start to take minutes, with an estimate.
MINUTES_NQ = 12
#: The estimate: seconds of a whole build of a tree of ``nq`` joints, ESTIMATE_SECONDS *
#: (nq / 12) ** ESTIMATE_POWER, fitted (least squares in log-log) to the CPU seconds of
#: bench/tree_build.py's Baxter (19 joints: 50 s), TALOS (32: 81 s) and random tree of 60
#: (203 s), measured under load (docs/performance.md, "The serial Python"). Rough: a
#: serial chain of general geometry costs more than a tree of as many joints.
ESTIMATE_SECONDS, ESTIMATE_POWER = 27.0, 1.25
#: CPU seconds per operation (the kernels' counts, summed) of the compile stage, for
#: its estimate, which divides them among the compiler jobs (bindings.build.jobs): the
#: extension's units, pieces and barriers included, bench/tree_build.py measured
#: Baxter 2.6e-4 (32.4 CPU s for 122,624 operations), TALOS 2.8e-4 and 3.8e-4 (50.6 and
#: 68.5 for 181,280) and the random tree of 60 joints 1.7e-4 (102.7 for 595,053;
#: docs/performance.md, "Large trees: build time").
COMPILE_SECONDS_PER_OPERATION = 3e-4


def estimated_seconds(nq: int) -> float:
    """About how long a build of ``nq`` joints of general geometry takes (one core)."""
    return ESTIMATE_SECONDS * (nq / 12) ** ESTIMATE_POWER


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def resources_measured(out_dir: Path, targets: Sequence[str] = ()) -> bool:
    """Whether ``out_dir/resources.json`` was measured (not skipped: its ``"skipped"``),
    for each of ``targets`` too."""
    try:
        data = json.loads((out_dir / RESOURCES).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    held = data.get("targets") if isinstance(data, dict) else None
    return isinstance(data, dict) and not data.get("skipped", False) and \
        all(isinstance(held, dict) and t in held for t in targets)


#: A build that compiles the extension measures resources.json by default only up to this
#: many operations in NAME.c's expression functions (summed): above, the measuring
#: compile (NAME.c again, at -O2, with every function in one process) is about a quarter
#: of the build's CPU time, for figures that only firmware needs (bench/build_time.py,
#: docs/performance.md "Build time"). ``--no-compile`` builds (firmware's) measure it.
RESOURCES_MAX_OPERATIONS = 15000


def unmeasured_reason(manifest: dict[str, Any], resources: bool | None,
                      compile: bool = True) -> str | None:
    """Why ``resources.json`` is not measured, or None when it is: ``resources`` True
    (always), False (never), None (unless an expression function is above
    CLONE_MAX_OPERATIONS: its measuring compile, NAME.c at -O2, takes as long as the
    extension's or longer; for a random tree of 60 joints 441 against 290 s,
    docs/performance.md, "Large trees"; or, when the extension is compiled too
    (``compile``), unless the expression functions add up to more than
    RESOURCES_MAX_OPERATIONS)."""
    from ctcgen.bindings.build import CLONE_MAX_OPERATIONS, expression_operations

    if resources is True:
        return None
    if resources is False:
        return "built with --no-resources; rebuild with --resources to measure"
    ops = expression_operations(manifest)
    large = max(ops, key=ops.get, default=None)
    if large is not None and ops[large] > CLONE_MAX_OPERATIONS:
        return (f"a large build: {large.partition('_cg_')[2]} has {ops[large]} operations, "
                f"above {CLONE_MAX_OPERATIONS}, and measuring would compile NAME.c a second "
                "time at -O2; rebuild with --resources to measure")
    total = sum(ops.values())
    if compile and total > RESOURCES_MAX_OPERATIONS:
        return (f"the expression functions have {total} operations, above "
                f"{RESOURCES_MAX_OPERATIONS}, and measuring would compile NAME.c a second time "
                "at -O2 (a quarter of the build's time); rebuild with --resources, or build "
                "with --no-compile, to measure")
    return None


def _early_compile(desc: RobotDescription, out: Path, formulation: str, params: str,
                   precision: str, functions: tuple[str, ...] | None
                   ) -> tuple[CompilerPool | None, EarlyUnits | None]:
    """The compiler pool of a build that compiles the extension, and, where every kernel
    comes from the recursive formulation (more than LAGRANGIAN_MAX_NQ joints, or
    ``recursive``, or run-time parameters: no formulation is chosen per function
    afterwards), the :class:`~ctcgen.bindings.build.EarlyUnits` that compile each large
    kernel's units while the rest is derived and generated. While this process's Python
    works, the pool runs one compiler fewer than :func:`~ctcgen.bindings.build.jobs`
    (that thread needs a core; at least one); the compile stage raises it to all."""
    from ctcgen.bindings.build import EarlyUnits, build_log, jobs
    from ctcgen.bindings.pool import CompilerPool

    recursive_only = formulation == "recursive" or (formulation == "auto" and (
        params == "runtime" or desc.nq > LAGRANGIAN_MAX_NQ))
    if not recursive_only or precision not in ("double", "float"):
        return None, None
    pool = CompilerPool(jobs(), limit=jobs() - 1)
    try:
        early = EarlyUnits(pool, desc.name, precision, internal_name(desc.name),
                           build_log(out.parent, {"name": desc.name}), emitted_names(functions))
    except BaseException:
        pool.close()
        raise
    return pool, early


def _compile(stage: Path, manifest: dict[str, Any], files: dict[str, str], operations: int,
             progress: Progress, measure: bool = True, targets: Sequence[str] = (),
             pool: CompilerPool | None = None, early: EarlyUnits | None = None) -> Path:
    """Compile the extension in ``stage`` and, if ``measure``, at the same time (among its
    compiler processes: bindings.build.compile_units) measure the stack and code size of NAME.c for
    ``resources.json``, which is added to ``files`` and written to ``stage`` (else
    ``files`` holds it already). ``pool``, ``early``: the build's (:func:`_early_compile`),
    which may have compiled some units already."""
    from ctcgen.bindings.build import cloned, compile_extension, expression_operations, jobs

    n, k = len(expression_operations(manifest)), len(cloned(manifest))
    guess = COMPILE_SECONDS_PER_OPERATION * operations / jobs()
    ahead = "" if pool is None or not pool.tasks else (
        f"; {sum(t.done.is_set() for t in pool.tasks)} of its {len(pool.tasks)} units "
        f"compiled already (their C made in {early.seconds if early else 0.0:.1f} s)")
    with progress.stage("compile", f"extension: {n} expression functions, {k} in x86-64 "
                                   f"clones{f', about {_minutes(guess)}' if guess > 60 else ''}"
                                   f"{f'; {RESOURCES} beside it' if measure else ''}{ahead}"):
        start = time.perf_counter()
        if not measure:
            with progress.own_stream(), progress.ticking("compiling"):
                ext = compile_extension(stage, manifest, pool=pool, early=early)
            (stage / RESOURCES).write_text(files[RESOURCES], encoding="utf-8")
            return ext

        measured: dict[str, Any] = {}

        def stack_and_size() -> None:
            measured["text"] = resources_text(manifest, files, targets)
            measured["took"] = time.perf_counter() - start

        with progress.own_stream(), progress.ticking("compiling"):
            ext = compile_extension(stage, manifest, beside=stack_and_size,
                                    beside_cost=len(files[f"{manifest['name']}.c"])
                                    * (1 + len(targets)), pool=pool, early=early)
            progress.step(f"extension compiled ({time.perf_counter() - start:.1f} s, "
                          f"{jobs()} jobs)")
        files[RESOURCES] = measured["text"]
        progress.step(f"stack and code size measured ({measured['took']:.1f} s)")
        (stage / RESOURCES).write_text(files[RESOURCES], encoding="utf-8")
    return ext


def build_kernel(desc: RobotDescription, out_dir: str | Path, *,
                 precision: str = "double", params: str = "literal",
                 progress: Progress | None = None,
                 functions: tuple[str, ...] | None = None) -> Kernel:
    """Build ``desc`` into ``out_dir`` (left alone when up to date, as by
    :func:`build_description`) and load its kernel: how a stage above the pipeline
    (the plant models of ``ctcgen simulate``) gets a kernel of a description it made.
    ``progress``: the build's stages on stderr (default: silent); ``functions``: only
    those and what they need (``build --functions``; None: every function)."""
    from ctcgen.bindings.kernel import load_kernel

    build_description(desc, out_dir, precision=precision, params=params, progress=progress,
                      functions=functions)
    return load_kernel(out_dir)


#: The options a build records and verify/simulate reuse, with their defaults.
REUSED_OPTIONS = {"precision": "double", "formulation": "auto", "mimic": "reject",
                  "strict": False, "overlay": None, "settling_time": None,
                  "params": "literal", "extra": None, "functions": None}


def recorded_options(out_dir: str | Path) -> dict[str, Any] | None:
    """The options the build in ``out_dir`` was made with, or None (no build there)."""
    manifest = read_manifest(Path(out_dir))
    if manifest is None:
        return None
    recorded = dict(manifest.get("options") or {})
    if recorded.get("overlay") is not None:  # the manifest names it; the stamp locates it
        recorded["overlay"] = input_paths(out_dir).get("overlay", recorded["overlay"])
    extra = recorded.get("extra")
    if isinstance(extra, dict) and isinstance(extra.get("packages"), list):
        paths = input_paths(out_dir)  # the manifest names them; the stamp locates them
        recorded["extra"] = {**extra, "packages": {
            n: paths[f"package:{n}"] for n in extra["packages"] if f"package:{n}" in paths}}
    recorded.setdefault("precision", manifest.get("precision", "double"))
    recorded.setdefault("formulation", manifest.get("formulation_option", "auto"))
    return {k: recorded.get(k, default) for k, default in REUSED_OPTIONS.items()}


def find_build(path: str | Path, base: Path = Path("generated")) -> Path | None:
    """The one folder under ``base`` whose manifest says it was built from ``path``."""
    full = os.path.abspath(path)
    name = shown_path(path) if os.fspath(path) == "-" else Path(path).name
    named, found = [], []
    for manifest in sorted(base.glob(f"*/{MANIFEST}")):
        data = read_manifest(manifest.parent)
        if data is not None and data.get("source") == name:
            named.append(manifest.parent)
            if input_paths(manifest.parent).get("source") == full:
                found.append(manifest.parent)
    found = found or named  # built elsewhere (no stamp, or moved): by file name
    return found[0] if len(found) == 1 else None


def input_paths(out_dir: str | Path) -> dict[str, str]:
    """The absolute paths of the inputs of the build in ``out_dir`` on this machine (the
    build stamp's "paths": "source", "overlay"), or {}."""
    from ctcgen.bindings.output import read_stamp

    paths = (read_stamp(Path(out_dir)) or {}).get("paths")
    return {k: v for k, v in paths.items() if isinstance(v, str)} \
        if isinstance(paths, dict) else {}


def reuse_options(path: str | Path, out_dir: str | Path | None, given: dict[str, Any]
                  ) -> tuple[Path | None, dict[str, Any], list[str]]:
    """Options for a command that uses a build (verify, simulate): each one given
    (not None) wins; the others are those recorded by the build in ``out_dir`` (or, with
    no ``out_dir``, by the one build of ``path`` under generated/), else the defaults.

    Returns the folder (None when not known before the description is loaded), the
    options, and one note per given option that differs from the recorded one (the
    build is then rebuilt with it).
    """
    out = Path(out_dir) if out_dir is not None else find_build(path)
    recorded = recorded_options(out) if out is not None else None
    options, notes = {}, []
    for key, default in REUSED_OPTIONS.items():
        value = given.get(key)
        if key == "extra" and value is not None and recorded is not None and recorded[key]:
            value = {**recorded[key], **value}  # each format option given replaces its own
        if value is None:
            value = recorded[key] if recorded is not None else default
        elif recorded is not None and key != "strict" and _differs(value, recorded[key]):
            flag = "the format's options" if key == "extra" else "--" + key.replace("_", "-")
            verb = "differ" if key == "extra" else "differs"
            notes.append(f"rebuild   {out}: {flag} {_shown(value)} {verb} from the build's "
                         f"{_shown(recorded[key])}")
        options[key] = value
    if given.get("overlay") is None and recorded is not None and out is not None:
        overlay = options["overlay"]
        _check_recorded_overlay(path, out, str(overlay) if overlay is not None else None)
    return out, options, notes


def _check_recorded_overlay(path: str | Path, out: Path, overlay: str | None) -> None:
    """Refuse an overlay that the build in ``out`` recorded (and that is now reused) but
    that cannot be read any more, saying where the path came from and how to go on."""
    if overlay is None or (os.path.isfile(overlay) and os.access(overlay, os.R_OK)):
        return
    shown = os.path.relpath(overlay) if not os.path.isabs(overlay) else overlay
    why = "no such file" if not os.path.exists(overlay) else "not a readable file"
    raise DescriptionError([Problem(
        shown, 1, 1, "(file)",
        f"cannot read ({why}): this overlay was recorded by the build in "
        f"{out / MANIFEST} and is reused with its other options",
        f"pass --overlay with its new path, or rebuild without it: ctcgen build {path} "
        f"-o {out}")])


def _differs(a: Any, b: Any) -> bool:
    if isinstance(a, Mapping) and isinstance(b, Mapping):  # extra: packages by folder
        def portable(e: Mapping[str, Any]) -> dict[str, Any]:
            return {k: sorted((n, os.path.abspath(d)) for n, d in v.items())
                    if k == "packages" and isinstance(v, Mapping) else v for k, v in e.items()}
        return portable(a) != portable(b)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if all(isinstance(x, str) for x in [*a, *b]):  # functions
            return list(a) != list(b)
        return [float(x) for x in a] != [float(x) for x in b]
    return str(a) != str(b) if a is not None and b is not None else a is not b


def _shown(value: Any) -> str:
    if value is None:
        return "(none)"
    if isinstance(value, (list, tuple)):
        return ",".join(v if isinstance(v, str) else f"{float(v):g}" for v in value)
    if isinstance(value, Mapping):  # extra: as the options are given
        args = [f"--xacro-arg {k}:={v}" for k, v in (value.get("xacro_args") or {}).items()]
        return " ".join(args + [f"--package {k}={v}"
                                for k, v in (value.get("packages") or {}).items()]) or "(none)"
    return str(value)


__all__ = [
    "LAGRANGIAN_MAX_NQ",
    "MANIFEST",
    "Progress",
    "build",
    "build_description",
    "build_kernel",
    "check_description",
    "default_out_dir",
    "derive_kernels",
    "recorded_options",
    "reuse_options",
]
