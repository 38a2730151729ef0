"""The kernels of the table: one CasADi Function per expression of
:data:`ctcgen.codegen.functions.TABLE`, built from a formulation (:func:`make_kernels`).

Matrices are returned transposed and dense, so that CasADi's column-major storage is
row-major in C; sin and cos of q (and of a law's q_ref) are hoisted into a ``trig``
(``trig_q_ref``) input (:func:`ctcgen.model.formulation.hoist_trig`). :func:`recursive_kernels` and
:func:`lagrangian_kernels` are the two formulations' kernel sets; :func:`select` keeps,
per function, the cheaper. This module imports no SymPy (the Lagrangian's comes in with
the :class:`~ctcgen.model.dynamics.Dynamics` it is given).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..description.robot import RobotDescription
from ..model.formulation import (
    Formulation,
    Route,
    count_operations,
    hoist_trig,
    kernel_form,
    trig_inputs,
)
from ..model.parameters import Parameters
from .functions import BY_NAME, EXPRESSIONS, REFERENCE, SIGNATURES

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics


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
    #: pi of the regressors (names, the description's values, base parameters), where
    #: the set has a regressor
    parameters: Parameters | None = None
    #: ``--params runtime``: every function takes pi as its first input ``p`` (13 nq)
    runtime: bool = False
    #: :meth:`op_count`'s counts, by name: (the Function counted, its count)
    counted: dict[str, tuple[ca.Function, int]] = field(default_factory=dict, repr=False,
                                                        compare=False)

    def op_count(self, name: str) -> int:
        """:func:`count_operations` of function ``name``, counted once (a pass over its
        instructions; a build asks for each count several times)."""
        f = self.functions[name]
        held = self.counted.get(name)
        if held is None or held[0] is not f:
            held = self.counted[name] = (f, count_operations(f))
        return held[1]

    def evaluate(self, name: str, *args: Any) -> Any:
        """Evaluate kernel ``name`` numerically with its signature's inputs; the
        [cos x; sin x] inputs of :func:`hoist_trig` are computed from q (q_ref) here. With
        run-time parameters, ``p`` may be left out: the description's pi."""
        f = self.functions[name]
        trigs = trig_inputs(f)
        if self.runtime and len(args) == f.n_in() - 1 - len(trigs):
            if self.parameters is None:
                raise ValueError(f"{name}: a run-time parameter set without pi's values")
            args = (self.parameters.values, *args)  # p left out: the description's pi
        for _, angle in trigs:
            # libm's cos and sin (math, as CasADi's own evaluation and the C kernels call
            # them), not numpy's, whose SIMD code is chosen by CPU: the numbers a build
            # writes from its kernels (ctcgen.codegen.emit) are then the same on every host
            q = np.asarray(args[f.index_in(angle)], dtype=float).ravel()
            args = (*args, np.array([math.cos(x) for x in q] + [math.sin(x) for x in q]))
        return f(*args)


def select(*sets: KernelSet) -> KernelSet:
    """Per function, the formulation with the fewest operations (the first on a tie),
    among the sets that have it (a function no set has is left out)."""
    functions, chosen, operations = {}, {}, {}
    for name in SIGNATURES:
        having = [ks for ks in sets if name in ks.functions]
        if not having:
            continue
        counts = {ks.formulation: ks.op_count(name) for ks in having}
        best = min(having, key=lambda ks: counts[ks.formulation])
        functions[name], chosen[name] = best.functions[name], best.chosen[name]
        operations[name] = {k: v for ks in having for k, v in ks.operations[name].items()}
    names = sorted({best.formulation for best in sets if best.formulation in
                    {c.split(" ")[0] for c in chosen.values()}})
    parameters = next((ks.parameters for ks in sets if ks.parameters is not None), None)
    runtime = {ks.runtime for ks in sets}
    if len(runtime) > 1:
        raise ValueError("select: kernel sets with and without run-time parameters")
    counted = {name: held for ks in sets for name, held in ks.counted.items()
               if functions.get(name) is held[0]}
    return KernelSet(sets[0].nq, functions, names[0] if len(names) == 1 else "+".join(names),
                     chosen, operations, parameters, runtime.pop(), counted)


#: The SX input symbols, in the order they are created.
INPUTS = ("kp", "kv", "q", "qd", "qdd", *REFERENCE, "qd_r", "qdd_r", "u")


#: Told of each kernel as :func:`make_kernels` makes it: its expression's name, its CasADi
#: Function and operation count (``ctcgen build`` starts compiling it then).
Made = Callable[[str, ca.Function, int], None]


def make_kernels(nq: int, formulation: Formulation, prefix: str,
                 names: frozenset[str] | None = None,
                 report: Callable[[str], None] | None = None,
                 on_kernel: Made | None = None) -> KernelSet:
    """The CasADi Function of every :data:`ctcgen.codegen.functions.EXPRESSIONS` entry (of
    those in ``names``, if given) that ``formulation`` provides (it has every method of
    the expression's ``optional``), built from its methods: named ``<prefix>_cg_<name>``,
    matrices transposed (row-major in C), CSE applied, sin and cos of q hoisted
    (:func:`hoist_trig`).

    Where a method returned a :class:`Route`, the function is labelled with the route
    taken and the operation counts of the alternatives are recorded. A formulation whose
    ``params`` is an SX symbol (pi read at run time) gives every function that symbol as
    its first input, ``p``, whether its expression depends on it or not (the regressors
    do not). ``report`` is told each function's operation count and time as it is made,
    ``on_kernel`` each function (:data:`Made`)."""
    x = {n: ca.SX.sym(n, nq) for n in INPUTS}
    params = getattr(formulation, "params", None)
    first: tuple[str, ...] = ()
    if params is not None:
        x["p"], first = params, ("p",)
    label = formulation.name
    functions: dict[str, ca.Function] = {}
    chosen: dict[str, str] = {}
    operations: dict[str, dict[str, int]] = {}
    counted: dict[str, tuple[ca.Function, int]] = {}
    for e in EXPRESSIONS:
        if (names is not None and e.name not in names) or \
                not all(hasattr(formulation, m) for m in e.optional):
            continue
        chosen[e.name], others = label, {}
        start = time.perf_counter()
        inputs = first + e.inputs

        def form(sx: list[Any], names: list[str], outs: list[Any], e: Any = e,
                 inputs: tuple[str, ...] = inputs) -> ca.Function | None:
            """The kernel's Function of outputs ``outs`` on symbols ``sx`` (None unless
            they are its inputs and as many as its outputs): matrices transposed, dense,
            CSE'd, sin and cos hoisted."""
            if names != list(inputs) or len(outs) != len(e.outputs) or \
                    any(a is not x[i] for a, i in zip(sx, inputs, strict=True)):
                return None
            exprs = [ca.densify(o.T) if shape == "matrix" else ca.densify(o)
                     for (_, shape), o in zip(e.outputs, outs)]
            return hoist_trig(ca.Function(f"{prefix}_cg_{e.name}", sx, ca.cse(exprs),
                                          list(inputs), [o for o, _ in e.outputs]))

        with kernel_form(form):
            outputs = e.build(formulation, x)
        made = None
        if not isinstance(outputs, Route) and len(outputs) == 1 and \
                isinstance(outputs[0], Route):  # one output, by a route
            one: Any = outputs[0]
            outputs = Route(one.name, (one.expression,), one.operations, one.function)
        if isinstance(outputs, Route):  # label the function with the route taken
            chosen[e.name] = f"{label} ({outputs.name})"
            others = {f"{label} ({k})": v for k, v in outputs.operations.items()}
            made = outputs.function if outputs.function is not None and \
                outputs.function.name() == f"{prefix}_cg_{e.name}" else None
            outputs = outputs.expression
        outs = [built.expression if isinstance(built, Route) else built
                for built in outputs]
        f = made if made is not None else form([x[i] for i in inputs], list(inputs), outs)
        assert f is not None
        functions[e.name] = f
        counted[e.name] = (f, count_operations(f))
        operations[e.name] = {label: counted[e.name][1], **others}
        if report is not None:
            report(f"{e.name}: {operations[e.name][label]} operations "
                   f"({time.perf_counter() - start:.1f} s)")
        if on_kernel is not None:
            on_kernel(e.name, f, counted[e.name][1])
    parameters = None
    if (any(e.optional for e in EXPRESSIONS if e.name in functions) or params is not None) \
            and hasattr(formulation, "base_parameters"):  # runtime: pi's struct needs them
        rf: Any = formulation
        start = time.perf_counter()
        parameters = Parameters(rf.parameter_names(), rf.parameters(), rf.base_parameters())
        if report is not None:
            report(f"base parameters: {len(parameters.base.columns)} of "
                   f"{len(parameters.names)} ({time.perf_counter() - start:.1f} s)")
    return KernelSet(nq, functions, label, chosen, operations, parameters, params is not None,
                     counted)


def recursive_kernels(desc: RobotDescription, prefix: str | None = None,
                      names: frozenset[str] | None = None, runtime: bool = False,
                      report: Callable[[str], None] | None = None,
                      accurate: bool = False, on_kernel: Made | None = None) -> KernelSet:
    """The kernels of the recursive formulations (:mod:`ctcgen.model.recursive`): all of
    them, or those in ``names``; ``runtime``: pi is every function's first input ``p``
    (``--params runtime``) instead of literals; ``accurate``: the routes accurate row
    by row for the solves with M (float builds;
    :attr:`~ctcgen.model.recursive.RecursiveFormulation.accurate`); ``on_kernel``: see
    :func:`make_kernels`."""
    from ..model.recursive import RecursiveFormulation

    return make_kernels(desc.nq, RecursiveFormulation.of(desc, runtime, accurate),
                        prefix or desc.name, names, report, on_kernel)


def missing(ks: KernelSet, names: frozenset[str] | None = None) -> frozenset[str]:
    """The expressions of the table (of ``names``, if given) that ``ks`` lacks (its
    formulation does not provide them)."""
    return frozenset(SIGNATURES if names is None else names) - set(ks.functions)


#: The expressions every build derives, built or not: M for the plan's control-rate
#: report and the positive-definiteness check (:func:`expression_names`).
PLAN_EXPRESSIONS = frozenset({"mass_matrix"})


def expression_names(functions: tuple[str, ...] | None) -> frozenset[str] | None:
    """The CasADi expressions a build of ``functions`` derives (None: all of them):
    those the functions evaluate, and :data:`PLAN_EXPRESSIONS`."""
    if functions is None:
        return None
    return frozenset({e.name for f in functions if (e := BY_NAME[f].expression) is not None}
                     | PLAN_EXPRESSIONS)


def lagrangian_kernels(dyn: Dynamics, prefix: str | None = None,
                       names: frozenset[str] | None = None) -> KernelSet:
    """The kernels of the SymPy Lagrangian ``dyn`` (:mod:`ctcgen.model.lowering`): all of
    them, or those in ``names``."""
    from ..model.lowering import LagrangianFormulation

    return make_kernels(dyn.nq, LagrangianFormulation(dyn), prefix or dyn.desc.name, names)


def emitted(ks: KernelSet, functions: tuple[str, ...] | None) -> dict[str, ca.Function]:
    """The CasADi Functions of ``ks`` whose C a build of ``functions`` writes (None: all),
    in the set's order: those the functions evaluate (not the plan's own,
    :data:`PLAN_EXPRESSIONS`, unless a function evaluates them too)."""
    names = emitted_names(functions)
    return dict(ks.functions) if names is None else \
        {k: f for k, f in ks.functions.items() if k in names}


def emitted_names(functions: tuple[str, ...] | None) -> frozenset[str] | None:
    """The expressions whose C a build of ``functions`` writes (None: all): those the
    functions evaluate (:func:`emitted`)."""
    if functions is None:
        return None
    return frozenset(e.name for f in functions if (e := BY_NAME[f].expression) is not None)
