"""What a formulation provides, and the SX utilities formulations share.

A formulation (the SymPy Lagrangian of :mod:`ctcgen.model.lowering`, the recursive algorithms
of :mod:`ctcgen.model.recursive`) is an object with the methods of :class:`Formulation`,
returning CasADi SX expressions; a method may return a :class:`Route` instead when it
chose among exact alternatives, to record which one and what each would cost.
:func:`ctcgen.codegen.kernels.make_kernels` turns a formulation into the kernels of the table.
This module imports neither SymPy nor the description's readers.

Every kernel that takes sin(q_i) or cos(q_i) reads them from one more input ``trig`` =
[cos q; sin q], and likewise for each other angle input (:data:`ANGLES`: the reference
positions q_ref of the laws, ``trig_q_ref``) (:func:`hoist_trig`): the C wrapper
evaluates them for all joints at once, vectorised where it can.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np
from casadi import _casadi  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Route:
    """An expression chosen among exact alternatives (e.g. four routes to the Coriolis
    matrix): the one taken, and the operation count of each (after CSE, as emitted).
    For a function with several outputs (the derivatives), ``expression`` is the tuple
    of them."""

    name: str
    expression: ca.SX | tuple[ca.SX, ...]
    operations: dict[str, int]
    #: The kernel's Function of the route taken, where :func:`cheapest` counted the
    #: candidates as the kernel being built emits them (:func:`kernel_form`), else None
    function: ca.Function | None = None


class Formulation(Protocol):
    """What a formulation provides: SX expressions of the model's quantities.

    Inputs are SX column vectors of length nq; matrices are (nq, nq), vectors (nq, 1).
    Friction and armature are included where the equation of motion has them:
    M qdd + C qd + G - u_f = u.
    """

    @property
    def name(self) -> str: ...  # read-only: formulations are frozen values

    def mass_matrix(self, q: ca.SX) -> ca.SX | Route: ...

    def coriolis_matrix(self, q: ca.SX, qd: ca.SX) -> ca.SX | Route: ...

    def gravity_vector(self, q: ca.SX) -> ca.SX | Route: ...

    def friction_force(self, qd: ca.SX) -> ca.SX | Route: ...

    def nonlinear_effects(self, q: ca.SX, qd: ca.SX) -> ca.SX | Route: ...

    def inverse_dynamics(self, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX | Route: ...

    @property
    def parents(self) -> tuple[int, ...]: ...  # each joint's actuated parent, -1: the base




#: While :func:`ctcgen.codegen.kernels.make_kernels` builds a kernel: the Function it
#: would make of outputs (a list of SX) on input symbols (a list, and their names), or
#: None where they are not the kernel's (:func:`kernel_form`).
_KERNEL_FORM: ContextVar[Callable[[list[ca.SX], list[str], list[ca.SX]],
                                  ca.Function | None] | None] = ContextVar("kernel_form",
                                                                           default=None)


@contextmanager
def kernel_form(form: Callable[[list[ca.SX], list[str], list[ca.SX]], ca.Function | None]
                ) -> Iterator[None]:
    """Within it, :func:`cheapest` counts a candidate that has the kernel's inputs and
    outputs on ``form``'s Function (the kernel's own, CSE'd and hoisted), the one the
    kernel is then made of if the candidate is chosen (:attr:`Route.function`): counted
    once instead of twice. The count is the same (CSE and :func:`hoist_trig` keep one
    node per distinct value, whatever the outputs' order and storage: the manifests
    are unchanged)."""
    token = _KERNEL_FORM.set(form)
    try:
        yield
    finally:
        _KERNEL_FORM.reset(token)


def cheapest(inputs: list[ca.SX], names: list[str],
             candidates: Mapping[str, ca.SX | tuple[ca.SX, ...]]) -> Route:
    """The :class:`Route` to the candidate (an expression, or a tuple of them for a
    function with several outputs) with the fewest operations after CSE, counted as
    emitted (sin and cos of q hoisted, :func:`hoist_trig`), with every candidate's
    count; ``inputs`` are the SX symbols it is a function of, ``names`` theirs."""
    form = _KERNEL_FORM.get()
    built: dict[str, ca.Function] = {}

    def count(name: str, outs: ca.SX | tuple[ca.SX, ...]) -> int:
        exprs = list(outs) if isinstance(outs, tuple) else [outs]
        f = form(inputs, names, exprs) if form is not None else None
        if f is None:
            f = hoist_trig(ca.Function("c", inputs, ca.cse(exprs), names,
                                       [f"o{k}" for k in range(len(exprs))]))
        else:
            built[name] = f
        return count_operations(f)

    operations = {name: count(name, outs) for name, outs in candidates.items()}
    best = min(operations, key=operations.__getitem__)
    return Route(best, candidates[best], operations, built.get(best))


def evaluate_states(f: ca.Function, args: list[np.ndarray]) -> np.ndarray:
    """``f`` (an SX Function of dense vector inputs and one dense output, an (a, b)
    matrix) at N states, row k of each of ``args`` (each (N, nnz of its input)) the k-th:
    the outputs transposed, (N, b, a). Evaluated state by state into one numpy array
    through CasADi's :meth:`~casadi.Function.buffer` (the same evaluation, operation for
    operation, as a call or ``f.map(N)``, without building the map, nor converting its
    output, an (a, N b) DM of millions of entries for a large tree, element by element)."""
    n = args[0].shape[0] if args else 0
    rows, cols = f.size_out(0)
    assert f.n_out() == 1 and f.sparsity_out(0).is_dense()
    ins = [np.ascontiguousarray(a, dtype=float) for a in args]
    assert all(a.shape == (n, f.nnz_in(i)) for i, a in enumerate(ins))
    out = np.empty((n, cols, rows))  # state k: (a, b) column-major
    buf: Any
    buf, run = f.buffer()  # its typing stubs ask a size that the binding takes from the view
    for k in range(n):
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a[k]))
        buf.set_res(0, memoryview(out[k]))
        run()
    return out


def ancestors(parents: Sequence[int] | Mapping[int, int], k: int) -> list[int]:
    """The ancestors of body ``k`` in a tree given by each body's parent index (-1: the
    root's), nearest first."""
    out, i = [], parents[k]
    while i >= 0:
        out.append(i)
        i = parents[i]
    return out


def cholesky_solve(M: ca.SX, b: ca.SX, parents: tuple[int, ...] | list[int]
                   ) -> tuple[ca.SX, ca.SX]:
    """The Cholesky factor L of the symmetric positive definite ``M`` (nq, nq) and the
    solution x of M x = ``b`` (nq, 1), in SX, by the operations of
    templates/c/_solve_spd.c.j2's ``NAME_cholesky`` and ``NAME_cholesky_solve`` in their
    order (so the C CasADi emits gives the C loops' results bit for bit): L L^T for a
    chain (``parents[i] == i - 1``), else L^T L along the tree without fill-in (the
    entries of L off the tree's structure are 0 here). L is lower triangular, row k
    holding what the C leaves in row k of its array. A matrix that is not positive
    definite gives a diagonal entry of L that is not > 0 (0 or NaN: sqrt of a value
    <= 0 or NaN), which is what the C's check reads."""
    n = M.shape[0]
    A = [[M[i, j] for j in range(n)] for i in range(n)]
    x = [b[i] for i in range(n)]
    if any(p != i - 1 for i, p in enumerate(parents)):
        for k in range(n - 1, -1, -1):
            A[k][k] = ca.sqrt(A[k][k])
            up = ancestors(parents, k)
            for i in up:
                A[k][i] = A[k][i] / A[k][k]
            for i in up:
                for j in [i, *ancestors(parents, i)]:
                    A[i][j] = A[i][j] - A[k][i] * A[k][j]
        for k in range(n - 1, -1, -1):
            x[k] = x[k] / A[k][k]
            for i in ancestors(parents, k):
                x[i] = x[i] - A[k][i] * x[k]
        for k in range(n):
            for i in ancestors(parents, k):
                x[k] = x[k] - A[k][i] * x[i]
            x[k] = x[k] / A[k][k]
        lower = [(k, i) for k in range(n) for i in [k, *ancestors(parents, k)]]
    else:
        for j in range(n):
            d = A[j][j]
            for k in range(j):
                d = d - A[j][k] * A[j][k]
            A[j][j] = ca.sqrt(d)
            for i in range(j + 1, n):
                s = A[i][j]
                for k in range(j):
                    s = s - A[i][k] * A[j][k]
                A[i][j] = s / A[j][j]
        for i in range(n):
            for k in range(i):
                x[i] = x[i] - A[i][k] * x[k]
            x[i] = x[i] / A[i][i]
        for i in range(n - 1, -1, -1):
            for k in range(i + 1, n):
                x[i] = x[i] - A[k][i] * x[k]
            x[i] = x[i] / A[i][i]
        lower = [(i, j) for i in range(n) for j in range(i + 1)]
    L = ca.SX.zeros(n, n)
    for i, j in lower:
        L[i, j] = A[i][j]
    return L, ca.vertcat(*x)


def count_operations(f: ca.Function) -> int:
    """Arithmetic and elementary-function instructions of an SX Function."""
    skip = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER}
    instruction_id = getattr(_casadi, "Function_instruction_id", ca.Function.instruction_id)
    return sum(1 for k in range(f.n_instructions()) if instruction_id(f, k) not in skip)


#: The inputs that are joint positions, whose sines and cosines :func:`hoist_trig` reads
#: from an input of their own: q, and the laws' reference positions q_ref.
ANGLES = ("q", "q_ref")


def trig_name(angle: str) -> str:
    """The name of the [cos x; sin x] input of angle input ``x``: ``trig`` for q (every
    kernel's), ``trig_<x>`` for the others."""
    return "trig" if angle == "q" else f"trig_{angle}"


def trig_input(f: ca.Function) -> int | None:
    """Index of the [cos q; sin q] input that :func:`hoist_trig` added to ``f``, or None."""
    return f.index_in("trig") if "trig" in f.name_in() else None


def trig_inputs(f: ca.Function) -> list[tuple[int, str]]:
    """(index, angle input) of each [cos x; sin x] input :func:`hoist_trig` added to
    ``f``, in input order (q's first)."""
    names = f.name_in()
    return [(names.index(trig_name(a)), a) for a in ANGLES if trig_name(a) in names]


def hoist_trig(f: ca.Function) -> ca.Function:
    """``f`` with every sin(x_i) and cos(x_i) of each angle input x (:data:`ANGLES`: q,
    q_ref) read from a new input [cos x; sin x] (length 2 nq) after the others, named
    :func:`trig_name` (``trig`` for q), one per angle input whose sines or cosines ``f``
    takes; ``f`` itself when it takes none.

    The Function's instructions are replayed into a new SX graph, so the
    expression DAG (and its common subexpressions) is kept as it was.
    """
    names = f.name_in()
    angles = [(names.index(a), a) for a in ANGLES if a in names]
    if not angles:
        return f
    ins = [ca.SX.sym(n, f.sparsity_in(i)) for i, n in enumerate(names)]
    trig = {i: ca.SX.sym(trig_name(a), 2 * f.nnz_in(i)) for i, a in angles}
    # the nonzeros as lists of 1x1 SX (one lookup each instead of an SX index per read)
    nz = [ca.vertsplit(s) if s.nnz() else [] for s in ins]
    trig_nz = {i: ca.vertsplit(t) for i, t in trig.items()}
    outs: list[list[ca.SX | None]] = [[None] * f.nnz_out(i) for i in range(f.n_out())]
    work: list[ca.SX] = [ca.SX(0)] * f.sz_w()  # every slot is written before it is read
    # work slot -> (angle input, i) while it holds x[i] as read
    joint: dict[int, tuple[int, int] | None] = {}
    hoisted: set[int] = set()
    # CasADi's own accessors, without its Python wrappers: this loop runs once per
    # instruction of every kernel (hundreds of thousands on a large tree)
    instruction_id, instruction_output, instruction_input, unary, binary = (
        getattr(_casadi, "Function_instruction_id", ca.Function.instruction_id),
        getattr(_casadi, "Function_instruction_output", ca.Function.instruction_output),
        getattr(_casadi, "Function_instruction_input", ca.Function.instruction_input),
        getattr(_casadi, "SX_unary", ca.SX.unary), getattr(_casadi, "SX_binary", ca.SX.binary))
    OUTPUT, INPUT, CONST, COS, SIN = ca.OP_OUTPUT, ca.OP_INPUT, ca.OP_CONST, ca.OP_COS, ca.OP_SIN
    for k in range(f.n_instructions()):
        op, o, i = instruction_id(f, k), instruction_output(f, k), instruction_input(f, k)
        if op == OUTPUT:
            outs[o[0]][o[1]] = work[i[0]]
            continue
        if op == INPUT:
            work[o[0]] = nz[i[0]][i[1]]
            joint[o[0]] = (i[0], i[1]) if i[0] in trig else None
            continue
        j = joint.get(i[0]) if op in (COS, SIN) else None
        if op == CONST:
            value = ca.SX(f.instruction_constant(k))
        elif j is not None:
            x, n = j
            value = trig_nz[x][n + (f.nnz_in(x) if op == SIN else 0)]
            hoisted.add(x)
        elif len(i) == 2:
            value = binary(op, work[i[0]], work[i[1]])
        elif len(i) == 1:
            value = unary(op, work[i[0]])
        else:  # pragma: no cover - our kernels use no other instructions
            raise NotImplementedError(f"{f.name()}: SX instruction {op} with {len(i)} inputs")
        work[o[0]] = value
        joint[o[0]] = None
    if not hoisted:
        return f
    added = [(trig[x], trig_name(a)) for x, a in angles if x in hoisted]
    zero = ca.SX(0)
    # every output nonzero is written by an OP_OUTPUT instruction
    out_sx = [ca.SX(f.sparsity_out(m), ca.vertcat(*[zero if v is None else v for v in vals]))
              if vals else ca.SX(f.sparsity_out(m)) for m, vals in enumerate(outs)]
    return ca.Function(f.name(), [*ins, *(t for t, _ in added)], out_sx,
                       [*names, *(n for _, n in added)], f.name_out())
