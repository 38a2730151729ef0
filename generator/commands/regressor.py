"""The base regressor Y_b(q, qd, qdd) of a log's samples, for identification: its
structural nonzeros only, evaluated a block of samples at a time into a time-last array.

:func:`sparse_regressor` returns a :class:`SparseRegressor`: the entries (joint, base
parameter) of Y_b that are not identically zero (for a serial arm about half of the nq nb:
joint j's effort depends only on the bodies beyond it, and each joint's friction and
armature columns appear in its own row only) and an evaluator of them. Identification
filters and factors only these (:func:`ctcgen.commands.identify._chunked`): the zeros
would stay zero.

The evaluation is CasADi's generated C of the nonzeros, compiled with the host C compiler
(:func:`ctcgen.bindings.build.find_compiler`, ``-O2 -std=c99 -ffp-contract=off``: the
same IEEE operations as CasADi's virtual machine, without contraction into fused
multiply-adds) into a shared library in a temporary folder, once per process and
regressor (keyed by the C source's sha256), and loaded with ``casadi.external``; about 5
times faster than the virtual machine. Logs shorter than COMPILE_SAMPLES, and a machine
without a compiler, use the virtual machine: the same numbers (tests/commands/
test_identify_stream.py compares them), only slower.
"""
from __future__ import annotations

import hashlib
import itertools
import os
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Logs of at least this many samples (all logs of one fit together) get the compiled
#: regressor; shorter ones the virtual machine, which starts at once (the compile takes
#: about 0.3 s for a 7-joint arm, what the virtual machine needs for ~20,000 samples).
COMPILE_SAMPLES = 50_000
#: Samples per call of the mapped function.
BATCH = 4096
#: Flags of the compiled regressor (no -ffast-math, no contraction: the virtual
#: machine's numbers).
FLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-fPIC", "-shared")

_compiled: dict[str, Any] = {}  # sha256 of the C source -> casadi.external Function
_folder: list[tempfile.TemporaryDirectory[str]] = []  # the libraries' folder, one per process


@dataclass(frozen=True, eq=False)
class SparseRegressor:
    """Y_b's structural nonzeros, by joint, then by base parameter: ``joint`` and
    ``column`` (nnz,) the row and base parameter of each; ``function`` the CasADi Function
    (q, qd, qdd) -> (nnz, 1); ``nq``, ``nb``; ``joints`` (nq,) the slice of each joint's
    nonzeros. :meth:`evaluate` fills (nnz, N) time-last arrays."""

    joint: np.ndarray
    column: np.ndarray
    function: Any
    nq: int
    nb: int
    _maps: dict[int, Any] = field(default_factory=dict, init=False, repr=False)

    @property
    def nnz(self) -> int:
        return len(self.joint)

    @property
    def joints(self) -> tuple[slice, ...]:
        """Per joint, the slice of its entries among the nonzeros."""
        ends = np.searchsorted(self.joint, np.arange(self.nq + 1))
        return tuple(slice(int(a), int(b)) for a, b in itertools.pairwise(ends))

    def compiled(self) -> SparseRegressor:
        """The same regressor evaluated by compiled C (see the module doc); itself when
        no compiler is found or the compile fails (the virtual machine's numbers are the
        same)."""
        f = _compile(self.function)
        return self if f is None else SparseRegressor(self.joint, self.column, f, self.nq,
                                                      self.nb)

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """The nonzeros at the samples q, qd, qdd (N, nq): (nnz, N), C order (each
        nonzero's samples contiguous, as the filters read them)."""
        n = len(q)
        out = np.empty((self.nnz, n))
        maps = self._maps
        for s in range(0, n, BATCH):
            m = min(BATCH, n - s)
            if m not in maps:
                fm = self.function.map(m)
                maps[m] = (fm, *fm.buffer()) if hasattr(fm, "buffer") else (fm, None, None)
            fm, buf, run = maps[m]
            if buf is None:  # an older CasADi: the DM interface
                out[:, s:s + m] = np.array(fm(q[s:s + m].T, qd[s:s + m].T, qdd[s:s + m].T))
                continue
            # (m, nq) row-major is the (nq, m) column-major matrix CasADi reads; the
            # (nnz, m) result, column-major, is (m, nnz) row-major
            args = [np.ascontiguousarray(x[s:s + m], dtype=float) for x in (q, qd, qdd)]
            res = np.empty(self.nnz * m)
            for i, x in enumerate(args):
                buf.set_arg(i, memoryview(x))  # type: ignore[arg-type]
            buf.set_res(0, memoryview(res))  # type: ignore[arg-type]
            run()
            out[:, s:s + m] = res.reshape(m, self.nnz).T
        return out

    def dense(self, values: np.ndarray) -> np.ndarray:
        """(nnz, N) nonzeros -> the dense Y_b (N, nq, nb)."""
        out = np.zeros((values.shape[1], self.nq, self.nb))
        out[:, self.joint, self.column] = values.T
        return out


def sparse_regressor(form: Any) -> SparseRegressor:
    """Y_b's structural nonzeros of a :class:`~ctcgen.model.recursive.RecursiveFormulation`
    (entries that are identically zero as CasADi expressions left out), evaluated by
    CasADi's virtual machine (:meth:`SparseRegressor.compiled` for compiled C)."""
    import casadi as ca

    nq = form.model.nq
    q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("qdd", nq)
    Y = form.base_regressor(q, qd, qdd)
    nb = int(Y.shape[1])
    rows, cols = Y.sparsity().get_triplet()
    kept = [(r, c) for r, c in zip(rows, cols) if not Y[r, c].is_zero()]
    kept.sort()  # by joint, then by base parameter
    expr = ca.vertcat(*[Y[r, c] for r, c in kept]) if kept else ca.SX(0, 1)
    try:
        f = ca.Function("ctcgen_identify_Yb", [q, qd, qdd], [expr], {"cse": True})
    except RuntimeError:  # an older CasADi without the option
        f = ca.Function("ctcgen_identify_Yb", [q, qd, qdd], [expr])
    return SparseRegressor(np.array([r for r, _ in kept], dtype=np.int64),
                           np.array([c for _, c in kept], dtype=np.int64), f, nq, nb)


def _compile(f: Any) -> Any:
    """``f`` as compiled C through ``casadi.external`` (cached per process), or None."""
    import casadi as ca

    from ctcgen.bindings.build import CompilerNotFoundError, find_compiler

    try:
        cc = find_compiler()
    except CompilerNotFoundError:
        return None
    if not _folder:
        _folder.append(tempfile.TemporaryDirectory(prefix="ctcgen-identify-"))
    folder = Path(_folder[0].name)
    name = f.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    gen.add(f)
    try:
        source = Path(gen.generate(f"{folder}{os.sep}"))
        key = hashlib.sha256(source.read_bytes()).hexdigest()
    except (OSError, RuntimeError):
        return None
    if key in _compiled:
        return _compiled[key]
    library = folder / f"{name}_{key[:16]}.so"
    done = subprocess.run([*cc, *FLAGS, str(source), "-o", str(library), "-lm"],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0 or not library.exists():
        return None
    _compiled[key] = ca.external(name, str(library))
    return _compiled[key]


__all__ = ["COMPILE_SAMPLES", "SparseRegressor", "sparse_regressor"]
