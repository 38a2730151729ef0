"""Writing files: atomically, with the permissions the user's umask asks for."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Callable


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
