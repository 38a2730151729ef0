"""Formulation-agnostic kernels: named CasADi Functions and what every formulation provides.

A formulation (the SymPy Lagrangian of :mod:`ctcgen.lowering`, the recursive algorithms
of :mod:`ctcgen.recursive`) is an object with the methods of :class:`Formulation`,
returning CasADi SX expressions; a method may return a :class:`Route` instead when it
chose among exact alternatives, to record which one and what each would cost.
:func:`formulation_outputs` calls them and :func:`make_kernels` wraps the expressions in
named Functions with the standard signatures below (recording the Routes); the emitter
only needs those, so every formulation shares one path to C.
This module imports neither SymPy nor the description's readers.

=====================  ===========================================  ==========
kernel                 inputs                                       outputs
=====================  ===========================================  ==========
mass_matrix            q                                            M
coriolis_matrix        q, qd                                        C
gravity_vector         q                                            G
friction_force         qd                                           u_f
nonlinear_effects      q, qd                                        h
inverse_dynamics       q, qd, qdd                                   u
mass_and_bias          q, qd                                        M, h
computed_torque        kp, kv, q, qd, q_ref, qd_ref, qdd_ref        u
=====================  ===========================================  ==========

Matrices are returned transposed and dense, so that CasADi's column-major
storage is row-major in C. Every kernel that takes sin(q_i) or cos(q_i) reads them
from one more, last input ``trig`` = [cos q; sin q] (:func:`hoist_trig`): the C
wrapper evaluates them for all joints at once, vectorised where it can.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import casadi as ca
import numpy as np

from .control import auxiliary_input


@dataclass(frozen=True)
class Route:
    """An expression chosen among exact alternatives (e.g. four routes to the Coriolis
    matrix): the one taken, and the operation count of each (after CSE, as emitted)."""

    name: str
    expression: ca.SX
    operations: dict[str, int]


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


SIGNATURES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "mass_matrix": (("q",), ("M",)),
    "coriolis_matrix": (("q", "qd"), ("C",)),
    "gravity_vector": (("q",), ("G",)),
    "friction_force": (("qd",), ("u_f",)),
    "nonlinear_effects": (("q", "qd"), ("h",)),
    "inverse_dynamics": (("q", "qd", "qdd"), ("u",)),
    "mass_and_bias": (("q", "qd"), ("M", "h")),
    "computed_torque": (("kp", "kv", "q", "qd", "q_ref", "qd_ref", "qdd_ref"), ("u",)),
}
MATRIX_OUTPUTS = {"M", "C"}


@dataclass(frozen=True)
class KernelSet:
    """Named CasADi Functions with the signatures in :data:`SIGNATURES`.

    ``chosen`` names the formulation of each function; ``operations`` holds the
    operation count of every formulation that was built, per function.
    """

    nq: int
    functions: dict[str, ca.Function]
    formulation: str
    chosen: dict[str, str] = field(default_factory=dict)
    operations: dict[str, dict[str, int]] = field(default_factory=dict)

    def op_count(self, name: str) -> int:
        return count_operations(self.functions[name])

    def evaluate(self, name: str, *args: Any) -> Any:
        """Evaluate kernel ``name`` numerically with its signature's inputs; the
        [cos q; sin q] input of :func:`hoist_trig` is computed from q here."""
        f = self.functions[name]
        if trig_input(f) is not None:
            q = np.asarray(args[f.index_in("q")], dtype=float).ravel()
            args = (*args, np.concatenate([np.cos(q), np.sin(q)]))
        return f(*args)


def select(*sets: KernelSet) -> KernelSet:
    """Per function, the formulation with the fewest operations (the first on a tie)."""
    functions, chosen, operations = {}, {}, {}
    for name in SIGNATURES:
        counts = {ks.formulation: ks.op_count(name) for ks in sets}
        best = min(sets, key=lambda ks: counts[ks.formulation])
        functions[name], chosen[name] = best.functions[name], best.chosen[name]
        operations[name] = {k: v for ks in sets for k, v in ks.operations[name].items()}
    names = sorted({best.formulation for best in sets if best.formulation in
                    {c.split(" ")[0] for c in chosen.values()}})
    return KernelSet(sets[0].nq, functions, names[0] if len(names) == 1 else "+".join(names),
                     chosen, operations)


def count_operations(f: ca.Function) -> int:
    """Arithmetic and elementary-function instructions of an SX Function."""
    skip = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)


def trig_input(f: ca.Function) -> int | None:
    """Index of the [cos q; sin q] input that :func:`hoist_trig` added to ``f``, or None."""
    return f.index_in("trig") if "trig" in f.name_in() else None


def hoist_trig(f: ca.Function) -> ca.Function:
    """``f`` with every sin(q_i) and cos(q_i) of its input ``q`` read from a new last
    input ``trig`` = [cos q; sin q] (length 2 nq); ``f`` itself when it has none.

    The Function's instructions are replayed into a new SX graph, so the
    expression DAG (and its common subexpressions) is kept as it was.
    """
    names = f.name_in()
    if "q" not in names:
        return f
    iq = names.index("q")
    nq = f.nnz_in(iq)
    ins = [ca.SX.sym(n, f.sparsity_in(i)) for i, n in enumerate(names)]
    trig = ca.SX.sym("trig", 2 * nq)
    outs = [ca.SX(f.sparsity_out(i)) for i in range(f.n_out())]
    work: list[ca.SX | None] = [None] * f.sz_w()
    joint: dict[int, int | None] = {}  # work slot -> i, while it holds q[i] as read
    hoisted = False
    for k in range(f.n_instructions()):
        op, o, i = f.instruction_id(k), f.instruction_output(k), f.instruction_input(k)
        if op == ca.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = work[i[0]]
            continue
        if op == ca.OP_INPUT:
            work[o[0]] = ins[i[0]].nz[i[1]]
            joint[o[0]] = i[1] if i[0] == iq else None
            continue
        if op == ca.OP_CONST:
            value = ca.SX(f.instruction_constant(k))
        elif op in (ca.OP_COS, ca.OP_SIN) and joint.get(i[0]) is not None:
            value = trig[joint[i[0]] + (nq if op == ca.OP_SIN else 0)]
            hoisted = True
        elif len(i) == 1:
            value = ca.SX.unary(op, work[i[0]])
        elif len(i) == 2:
            value = ca.SX.binary(op, work[i[0]], work[i[1]])
        else:  # pragma: no cover - our kernels use no other instructions
            raise NotImplementedError(f"{f.name()}: SX instruction {op} with {len(i)} inputs")
        work[o[0]], joint[o[0]] = value, None
    if not hoisted:
        return f
    return ca.Function(f.name(), [*ins, trig], outs, [*names, "trig"], f.name_out())


def formulation_outputs(f: Formulation, sym: dict[str, ca.SX]) -> dict[str, ca.SX | Route]:
    """The outputs :func:`make_kernels` reads, built from a formulation's methods (a
    :class:`Route` kept as returned): M, C, G, u_f, h, u for ``sym["qdd"]`` and u_ct, the
    inverse dynamics for the control law's auxiliary input v."""
    q, qd = sym["q"], sym["qd"]
    v = auxiliary_input(sym["kp"], sym["kv"], q, qd, sym["q_ref"], sym["qd_ref"], sym["qdd_ref"])
    return {"M": f.mass_matrix(q), "C": f.coriolis_matrix(q, qd), "G": f.gravity_vector(q),
            "u_f": f.friction_force(qd), "h": f.nonlinear_effects(q, qd),
            "u": f.inverse_dynamics(q, qd, sym["qdd"]), "u_ct": f.inverse_dynamics(q, qd, v)}


def make_kernels(nq: int, build: Callable[[dict[str, ca.SX]], dict[str, ca.SX | Route]],
                 prefix: str, formulation: str) -> KernelSet:
    """Wrap expressions in named Functions with the standard signatures.

    ``build(inputs)`` maps input symbols to the outputs M, C, G, u_f, h, u (for
    qdd) and u_ct (for the control law's v), e.g. :func:`formulation_outputs`. Where a
    function's one output is a :class:`Route`, ``chosen`` names it as
    ``"FORMULATION (ROUTE)"`` and ``operations`` adds every route's count.
    """
    sym = {n: ca.SX.sym(n, nq) for n in ("kp", "kv", "q", "qd", "qdd", "q_ref", "qd_ref",
                                         "qdd_ref")}
    out = build(sym)
    reads = {name: ("u",) if name == "inverse_dynamics" else
             ("u_ct",) if name == "computed_torque" else outs
             for name, (_, outs) in SIGNATURES.items()}
    functions: dict[str, ca.Function] = {}
    for name, (ins, outs) in SIGNATURES.items():
        exprs = [_expression(out[k]) for k in reads[name]]
        exprs = [ca.densify(x.T) if o in MATRIX_OUTPUTS else ca.densify(x)
                 for o, x in zip(outs, exprs)]
        exprs = ca.cse(exprs)
        functions[name] = hoist_trig(ca.Function(f"{prefix}_cg_{name}", [sym[i] for i in ins],
                                                 exprs, list(ins), list(outs)))
    chosen = {name: formulation for name in functions}
    operations = {name: {formulation: count_operations(f)} for name, f in functions.items()}
    for name, keys in reads.items():
        route = out[keys[0]] if len(keys) == 1 else None
        if isinstance(route, Route):
            chosen[name] = f"{formulation} ({route.name})"
            operations[name].update({f"{formulation} ({k})": count
                                     for k, count in route.operations.items()})
    return KernelSet(nq, functions, formulation, chosen=chosen, operations=operations)


def _expression(x: ca.SX | Route) -> ca.SX:
    return x.expression if isinstance(x, Route) else x
