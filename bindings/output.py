"""The output folder of a build: its stamp (the fingerprint of everything that shaped the
outputs, and the sha256 of every file written), whether it is up to date, the staging
folder a build is written into, the lock that serialises installs, and the install
itself (files ctcgen did not write are kept; an earlier build's left-overs removed).

Here in bindings/ because its earliest user is :func:`ctcgen.bindings.kernel.load_kernel`
(its rebuild hint reads the stamp's paths) and the fingerprint names the extension's
compiler (:mod:`ctcgen.bindings.build`, imported where it is needed: cffi is not loaded
by an import of this module); :mod:`ctcgen.pipeline.stages` drives it.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import secrets
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ctcgen.codegen.emit import MANIFEST

# --------------------------------------------------------------------------- the stamp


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
    from ctcgen.codegen.resources import compiler as measuring_compiler

    from .build import clone_targets, compiler_program

    versions = manifest.get("versions", {})
    measuring = measuring_compiler()
    cc = compiler_program()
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
        "clone_targets": list(clone_targets()),
    }


_WHAT = {"description_sha256": "the description", "options": "the build options",
         "ctcgen": "ctcgen's version", "ctcgen_source_sha256": "ctcgen's source (generator, "
         "templates or bindings)", "casadi": "CasADi's version", "sympy": "SymPy's version",
         "compiler": "the C compiler", "measuring_compiler": "the C compiler",
         "CTCGEN_CFLAGS": "CTCGEN_CFLAGS",
         "clone_targets": "the processor's instruction sets (AVX, AVX-512)"}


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
    from .build import is_extension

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
    if compile and not any(rel.startswith("_") and is_extension(rel) for rel in files):
        return "the extension was not compiled (built with --no-compile)"
    return None


def stale_extensions(out_dir: Path, manifest: dict[str, Any],
                     keep: Path | None = None) -> list[Path]:
    """Extensions of earlier builds of this robot in ``out_dir`` (ctcgen wrote them);
    ``keep``: the one to keep (default: this manifest's)."""
    from .build import find_extension, is_extension

    keep = keep if keep is not None else find_extension(out_dir, manifest)
    prefix = f"_{manifest['name']}_cffi_"
    return [p for p in out_dir.glob(f"{prefix}*") if p != keep and p.is_file()
            and is_extension(p.name)]


# --------------------------------------------------------------------------- staging and install


def read_manifest(out_dir: Path) -> dict[str, Any] | None:
    try:
        with open(out_dir / MANIFEST, encoding="utf-8") as fh:
            data = json.load(fh)
        return data if isinstance(data, dict) else None
    except (OSError, ValueError):
        return None


def staging_dir(out_dir: Path) -> Path:
    """The path of a fresh temporary sibling of ``out_dir`` (same file system, so renames
    are atomic), not yet created: the caller knows the name before the folder exists, so
    an interrupt at any moment leaves nothing its ``finally`` cannot remove."""
    return out_dir.parent / f".{out_dir.name}.tmp-{os.getpid()}-{secrets.token_hex(6)}"


def make_staging_dir(stage: Path) -> None:
    """Create the folder :func:`staging_dir` named, with the umask's permissions (it may
    become the output folder: not private; mkdir applies the umask itself)."""
    stage.parent.mkdir(parents=True, exist_ok=True)
    stage.mkdir()


def write_files(stage: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (stage / rel).parent.mkdir(parents=True, exist_ok=True)
        (stage / rel).write_text(text, encoding="utf-8")


def install(stage: Path, out_dir: Path, produced: list[str], last: str | None = None,
            remove: list[str] | None = None) -> None:
    """Move the staged outputs into ``out_dir``; the manifest goes last (then ``last``,
    the build stamp, which marks the build complete).

    A new ``out_dir`` is renamed into place in one step. An existing one keeps
    files ctcgen did not write; files of an earlier build that this build no
    longer produces (listed in its manifest) are removed, and so are ``remove``
    (relative paths: another robot's build that ``--force`` replaces).
    """
    with _install_lock(out_dir):
        if not out_dir.exists():
            os.replace(stage, out_dir)
            return
        for rel in remove or []:
            _remove(out_dir, rel)
        _install_files(stage, out_dir, produced, last)


def inside(rel: str) -> bool:
    """Whether ``rel`` (from a manifest or stamp, which a user may have edited) names a
    path inside the output folder."""
    return isinstance(rel, str) and not Path(rel).is_absolute() and ".." not in Path(rel).parts


def _remove(out_dir: Path, rel: str) -> None:
    path = out_dir / rel
    if not inside(rel) or not path.is_file():
        return
    path.unlink()
    parent = path.parent
    while parent != out_dir and parent.is_dir() and not any(parent.iterdir()):
        parent.rmdir()
        parent = parent.parent


def foreign_files(out_dir: Path, produced: list[str], owned: set[str]) -> list[str]:
    """Files in ``out_dir`` a build would overwrite that ctcgen did not write (not in
    ``owned``: the files listed by the folder's manifest and stamp)."""
    return [rel for rel in sorted(produced)
            if rel not in owned and ((out_dir / rel).exists() or (out_dir / rel).is_symlink())]


@contextmanager
def _install_lock(out_dir: Path) -> Iterator[None]:
    """Serialise installs into one folder (concurrent builds of the same robot).

    The lock file ``.NAME.lock`` beside the folder exists only while a build holds it:
    the holder deletes it before unlocking, and a process that got the lock on a file
    already deleted (it opened the path before the holder deleted it) starts again, so
    two processes never hold locks on different files of the same name at once.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no locking
        yield
        return
    lock = out_dir.parent / f".{out_dir.name}.lock"
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                mine = os.stat(lock)
                held = os.fstat(fd)
                if (mine.st_dev, mine.st_ino) == (held.st_dev, held.st_ino):
                    break
            except FileNotFoundError:
                pass
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)  # the file was deleted by the previous holder: take the new one
    try:
        yield
    finally:
        try:
            os.unlink(lock)
        finally:
            os.close(fd)


def _install_files(stage: Path, out_dir: Path, produced: list[str],
                   last: str | None = None) -> None:
    old = read_manifest(out_dir) or {}
    ordered = sorted(produced, key=lambda p: (p == last, p == MANIFEST))
    for rel in ordered:
        (out_dir / rel).parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, out_dir / rel)
    for rel in old.get("files", []):
        if rel not in produced and inside(rel) and (out_dir / rel).is_file():
            (out_dir / rel).unlink()
    shutil.rmtree(stage, ignore_errors=True)

