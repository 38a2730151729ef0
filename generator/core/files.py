"""Writing files: atomically, with the permissions the user's umask asks for; and
checking, before any work, that the paths a command will write can be written."""
from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .errors import UsageError


def umask() -> int:
    """The process's current umask (reading it means setting it, so set it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[Any], Any],
                 binary: bool = False) -> None:
    """Call ``write(fh)`` on a temporary sibling of ``path``, then move it into place:
    readers see the old file or the new one, never half of it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes it private; honour the umask
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path


def _can_create_in(folder: Path) -> str | None:
    """None if a file can be created in ``folder`` (tried for real: permission bits do not
    stop root, a read-only mount or /proc does), else the reason."""
    try:
        tempfile.TemporaryDirectory(prefix=".ctcgen-probe-", dir=folder).cleanup()
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    return None


def check_output_dir(path: str | os.PathLike[str], option: str = "-o") -> Path:
    """Check, before any work, that ``path`` is a folder, or can be created as one (its
    nearest existing ancestor is a folder that takes new entries); return it. Nothing is
    created. An existing folder is not probed: an up-to-date build is only read, and a
    write that fails later is reported by :func:`writing_into`.

    Raises
    ------
    UsageError
        Naming ``path`` (never a temporary sibling), the cause and the fix.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{path}: {option} is an existing file, not a folder; give a folder "
                         f"(it is created if missing)")
    if not path.exists():
        _check_creatable(path, path, f"create this folder ({option})", f"another {option}")
    return path


def _check_creatable(path: Path, target: Path, what: str, instead: str) -> None:
    """``target`` (``path`` or its folder) can be created: its nearest existing ancestor
    is a folder that takes new entries; else a UsageError naming ``path``."""
    where = _nearest_existing(target)
    if not where.is_dir():
        raise UsageError(f"{path}: cannot {what}: {where} is a file, not a folder; "
                         f"choose {instead}")
    reason = _can_create_in(where)
    if reason is not None:
        raise UsageError(f"{path}: cannot {what}: {where}: {reason}; choose {instead} or "
                         f"fix its permissions")


@contextmanager
def writing_into(path: str | os.PathLike[str], option: str = "-o") -> Iterator[None]:
    """Report a failed write in the output folder ``path``, beside it (where builds are
    staged, locked and logged) or on the way to it (its parents, when created) as a
    :class:`UsageError` naming ``path`` rather than a temporary file."""
    given, path = path, Path(os.path.abspath(path))

    def concerns_output(name: Any) -> bool:
        p = Path(os.path.abspath(name))
        return p == path or path in p.parents or p.parent == path.parent or p in path.parents

    try:
        yield
    except OSError as exc:
        if not any(concerns_output(n) for n in (exc.filename, exc.filename2) if n is not None):
            raise
        raise UsageError(f"{given}: cannot write the output folder ({option}): "
                         f"{exc.strerror or exc}; choose another {option} or fix its "
                         f"permissions") from exc


def check_output_file(path: str | os.PathLike[str], option: str,
                      suffixes: dict[str, str] | None = None) -> Path:
    """Check, before any work, that the file ``path`` can be written (its folder exists or
    can be created and takes new files; ``path`` is not a folder) and, when ``suffixes``
    (extension -> description) is given, that its extension is one of them."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{path}: {option} is a folder; give a file name")
    if suffixes is not None:
        ext = path.suffix.lower().lstrip(".")
        if ext not in suffixes:
            known = ", ".join(f".{s}" for s in sorted(suffixes))
            got = f"extension {path.suffix!r}" if path.suffix else "no extension"
            raise UsageError(f"{path}: {option} has {got}; use one of {known}")
    _check_creatable(path, path.parent, f"write this file ({option})", "another path")
    return path


def written_by_ctcgen(path: str | os.PathLike[str], marker: str) -> bool:
    """Whether the existing file ``path`` carries ctcgen's header ``marker`` near its
    start (every file ctcgen writes says so in a comment there)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return marker in head
