"""One BLAS thread while many small dense problems run: :func:`single_threaded_blas`.

OpenBLAS (numpy's and SciPy's wheels) splits even a 600 x 60 SVD or a 60 x 60
eigenproblem over every core; on a machine whose cores other processes keep busy its
threads then wait on each other, and most of an optimisation's time goes there
(``ctcgen excite``: bench/excite_speed.py's "before" against "before, 1 BLAS thread").
Thousands of small calls in a row are faster on one thread whatever the load. The
limit is set through the ``*_set_num_threads`` entry of each OpenBLAS library the
process has loaded (Linux: /proc/self/maps; threadpoolctl's way, without the
dependency), and restored on exit; where none is found (another BLAS, another system)
it does nothing: the results are the same, only slower on a loaded machine.
"""
from __future__ import annotations

import ctypes
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: (get, set) entry points of the OpenBLAS builds seen in wheels: numpy's 64-bit-integer
#: scipy-openblas, SciPy's 32-bit one, and a plain OpenBLAS.
_ENTRIES = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
            ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
            ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
            ("openblas_get_num_threads", "openblas_set_num_threads"))


def _loaded_openblas() -> list[tuple[Any, Any]]:
    """The (get, set) functions of every OpenBLAS library loaded in this process."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({fields[-1] for fields in (line.split() for line in fh)
                            if len(fields) >= 6 and ".so" in os.path.basename(fields[-1])
                            and "openblas" in os.path.basename(fields[-1]).lower()})
    except OSError:
        return []
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _ENTRIES:
            if hasattr(lib, get) and hasattr(lib, put):
                getter, setter = getattr(lib, get), getattr(lib, put)
                getter.restype, getter.argtypes = ctypes.c_int, []
                setter.restype, setter.argtypes = None, [ctypes.c_int]
                found.append((getter, setter))
                break
    return found


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the block with one BLAS thread (see the module's docstring)."""
    libs = _loaded_openblas()
    saved = [(setter, getter()) for getter, setter in libs]
    for setter, _ in saved:
        setter(1)
    try:
        yield
    finally:
        for setter, n in saved:
            setter(n)


__all__ = ["single_threaded_blas"]
