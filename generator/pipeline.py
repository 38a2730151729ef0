"""The build pipeline, chained: describe -> derive -> lower -> emit -> compile.

``build()`` is what ``ctcgen build`` runs. Stages are separate functions in
their own modules; only this module and ``cli.py`` chain them.
"""
from __future__ import annotations

import shutil
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, TextIO

import numpy as np

from . import __version__
from .description import RobotDescription, internal_name, load_description
from .dynamics import check_mass_matrix, derive
from .emit import (MANIFEST, GeneratedFiles, install, read_manifest, render_sources, staging_dir,
                   write_files)
from .errors import UsageError
from .lowering import KernelSet, lower, select
from .recursive import recursive_kernels


class Progress:
    """Stage timings on stderr (``derive 0.41 s``); silent when ``quiet``."""

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str, what: str = "") -> Iterator[None]:
        if not self.quiet:
            print(f"{name:<9} {what}".rstrip() + " ...", end="", file=self.stream, flush=True)
        start = time.perf_counter()
        try:
            yield
        except BaseException:
            if not self.quiet:
                print(" failed", file=self.stream, flush=True)
            raise
        self.times[name] = time.perf_counter() - start
        if not self.quiet:
            print(f" {self.times[name]:.2f} s", file=self.stream, flush=True)

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, file=self.stream, flush=True)


def default_out_dir(desc: RobotDescription) -> Path:
    return Path("generated") / desc.name


def build(path: str | Path, out_dir: str | Path | None = None, *, precision: str = "double",
          compile: bool = True, force: bool = False, strict: bool = False,
          quiet: bool = True, formulation: str = "auto", mimic: str = "reject") -> GeneratedFiles:
    """Build a description into C sources, a manifest and (by default) a Python extension.

    Parameters
    ----------
    path : path-like
        The robot description (YAML).
    out_dir : path-like, optional
        Output folder; default ``generated/NAME``.
    precision : {"double", "float"}
    compile : bool
        Also compile the cffi extension (needed by :func:`ctcgen.load`).
    force : bool
        Rebuild even if the folder already holds this description's build.
    strict : bool
        Inertia that breaks the triangle inequalities is an error.
    quiet : bool
        No progress on stderr.
    formulation : {"auto", "recursive", "lagrangian"}
        See :func:`derive_kernels`.
    mimic : {"reject", "independent"}
        URDF mimic joints: refuse them, or treat each as its own actuated joint.

    Returns
    -------
    GeneratedFiles
    """
    progress = Progress(quiet)
    with progress.stage("describe", str(path)):
        desc = load_description(path, strict=strict, mimic=mimic)
    return build_description(desc, out_dir, precision=precision, compile=compile, force=force,
                             formulation=formulation, progress=progress)


#: Up to this many joints, ``auto`` also derives the SymPy Lagrangian (seconds) and
#: keeps, per function, whichever formulation needs fewer operations.
LAGRANGIAN_MAX_NQ = 5
FORMULATIONS = ("auto", "recursive", "lagrangian")


def derive_kernels(desc: RobotDescription, formulation: str = "auto",
                   progress: Progress | None = None) -> KernelSet:
    """The kernels of ``desc``: recursive, SymPy Lagrangian, or per function the
    cheaper of the two (``auto``; the Lagrangian only up to LAGRANGIAN_MAX_NQ joints)."""
    if formulation not in FORMULATIONS:
        raise UsageError(f"unknown formulation {formulation!r}; use one of "
                         f"{', '.join(FORMULATIONS)}")
    progress = progress or Progress(quiet=True)
    prefix = internal_name(desc.name)
    sets = []
    if formulation == "lagrangian" or (formulation == "auto" and desc.nq <= LAGRANGIAN_MAX_NQ):
        with progress.stage("derive", f"SymPy Lagrangian, {desc.nq} joints"):
            dyn = derive(desc)
        with progress.stage("lower", "SymPy -> CasADi"):
            sets.append(lower(dyn, prefix))
    if formulation != "lagrangian":
        with progress.stage("recursive", f"Newton-Euler + CRBA in CasADi, {desc.nq} joints"):
            rec = recursive_kernels(desc, prefix)
            if not sets:
                check_mass_matrix(desc, lambda q: np.array(rec.evaluate("mass_matrix", q)))
            sets.append(rec)
    return select(*sets)


def mass_matrix_function(desc: RobotDescription) -> Callable[[np.ndarray], np.ndarray]:
    """M(q) evaluated numerically (CRBA in CasADi, armature included): cheap to set up,
    for :func:`check_description`."""
    import casadi as ca

    from .recursive import Model

    model = Model(desc)
    q = ca.SX.sym("q", desc.nq)
    armature = ca.DM([j.armature for j in desc.actuated])
    f = ca.Function("M", [q], [model.crba(q) + ca.diag(armature)])
    return lambda qv: np.array(f(qv))


def check_description(desc: RobotDescription) -> RobotDescription:
    """What ``ctcgen check`` adds to loading: M(q) must be positive definite, by the same
    test (:func:`ctcgen.dynamics.check_mass_matrix`) that ``build`` runs."""
    check_mass_matrix(desc, mass_matrix_function(desc))
    return desc


def build_description(desc: RobotDescription, out_dir: str | Path | None = None, *,
                      precision: str = "double", compile: bool = True, force: bool = False,
                      formulation: str = "auto",
                      progress: Progress | None = None) -> GeneratedFiles:
    """Like :func:`build`, from a validated :class:`RobotDescription`."""
    from ctcgen.bindings.build import compile_extension, find_extension, stale_extensions

    progress = progress or Progress(quiet=True)
    out = Path(out_dir) if out_dir is not None else default_out_dir(desc)
    old = read_manifest(out)
    if (not force and old is not None and old.get("source_sha256") == desc.sha256
            and old.get("precision") == precision
            and old.get("formulation_option", "auto") == formulation
            and old.get("versions", {}).get("ctcgen") == __version__
            and (not compile or find_extension(out, old) is not None)):
        progress.say(f"up to date {out} (description unchanged; --force rebuilds)")
        return GeneratedFiles(out, old, tuple(old.get("files", [])), rebuilt=False)

    kernels = derive_kernels(desc, formulation, progress)
    with progress.stage("generate"):
        manifest, files = render_sources(desc, kernels, precision, formulation)
    stage = staging_dir(out)
    try:
        write_files(stage, files)
        produced = list(files)
        if compile:
            with progress.stage("compile"):
                ext = compile_extension(stage, manifest)
            produced.append(ext.name)
        install(stage, out, produced)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    if compile:
        for stale in stale_extensions(out, manifest):
            stale.unlink()
    progress.say(f"wrote     {out}/ ({', '.join(sorted(files))})")
    return GeneratedFiles(out, manifest, tuple(sorted(files)), rebuilt=True)


__all__ = ["build", "build_description", "derive_kernels", "LAGRANGIAN_MAX_NQ", "Progress", "default_out_dir", "MANIFEST"]
