"""``ctcgen show``: the model's entries in closed form, one per line, where that is useful.

The rule (measured on a loaded 2-core machine; any robot answers within seconds):

- Up to SYMPY_MAX_NQ joints, every entry of M, C, G and u_f comes from the SymPy
  Lagrangian of :mod:`ctcgen.dynamics` (its derivation takes 0.3 s at 2 joints, but
  4 s at 3 and minutes beyond 4), simplified to its canonical trigonometric form: expanded,
  products of sines and cosines turned into sums (so sin^2 + cos^2 = 1 and the angle
  sums of serial chains come out), collected by trigonometric factor. Entries whose
  expansion would exceed SIMPLIFY_MAX_TERMS terms are not simplified (each would take
  seconds to minutes).
- Beyond that, the closed form is too large to be useful (hundreds to thousands of
  operations per entry). ``show`` then prints the sizes and operation counts of the
  kernels that ``build`` generates (recursive Newton-Euler + CRBA in CasADi), and the
  entries that those kernels compute in at most KERNEL_ENTRY_MAX_OPS operations, turned
  into SymPy and simplified the same way where that stays small (at most
  KERNEL_TR8_MAX_TERMS terms from products of sines and cosines; else the shorter of
  the kernel's form and its expansion), e.g. a gripper finger's constant mass, G of
  the first joints. u_f is always shown: it is per joint.
- Either way an entry is printed when its simplified form has at most ENTRY_MAX_OPS
  operations; the others are counted in one summary line per matrix, and so, beyond
  SYMPY_MAX_NQ joints, are the entries that are 0 (most of a hand's M and C: joints on
  different fingers).

Numbers are printed to ``digits`` significant digits; coefficients below 1e-12 of the
largest one in an entry are roundoff of the float parameters (a cos^2 + sin^2 that
does not cancel exactly) and dropped.
"""
from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.str import StrPrinter
from sympy.simplify.fu import TR8

from .dynamics import symbols
from .robot import RobotDescription

SYMPY_MAX_NQ = 2
SIMPLIFY_MAX_TERMS = 1000
KERNEL_TR8_MAX_TERMS = 64
KERNEL_ENTRY_MAX_OPS = 60
ENTRY_MAX_OPS = 60
ROUNDOFF = 1e-12


# --------------------------------------------------------------------------- simplification


def _chop(e: sp.Expr, scale: float) -> sp.Expr:
    tiny = ROUNDOFF * scale
    return e.xreplace({a: sp.Integer(0) for a in e.atoms(sp.Float) if abs(a) < tiny})


def scale_of(entries: Any) -> float:
    """The largest coefficient in ``entries``: the scale that roundoff is relative to."""
    return max((float(abs(a)) for e in entries for a in sp.sympify(e).atoms(sp.Float)),
               default=1.0)


def expanded_terms(e: sp.Expr, cap: int = 10**6) -> int:
    """An upper bound on the number of terms of ``canonical(e)``'s expansion (products
    of sums multiply, and each sine or cosine in a product doubles them in TR8), capped
    at ``cap``: the cost of :func:`canonical`, known before paying it."""
    if e.is_Add:
        return min(cap, sum(expanded_terms(a, cap) for a in e.args))
    if e.is_Mul:
        total = 1
        for a in e.args:
            total = min(cap, total * expanded_terms(a, cap))
        return total
    if e.is_Pow and e.exp.is_Integer and e.exp > 0:
        return min(cap, expanded_terms(e.base, cap) ** int(e.exp))
    if isinstance(e, (sp.sin, sp.cos)):
        return min(cap, 2 * expanded_terms(e.args[0], cap))
    return 1


def _product_to_sum_terms(e: sp.Expr) -> int:
    """Terms that TR8 makes of the expanded ``e``: 2^(k-1) for a term with k sine and
    cosine factors (counted with their powers)."""
    total = 0
    for term in sp.Add.make_args(e):
        k = 0
        for f in sp.Mul.make_args(term):
            base, exp = f.as_base_exp()
            if isinstance(base, (sp.sin, sp.cos)):
                k += int(exp) if exp.is_Integer and exp > 0 else 1
        total += 2 ** max(0, k - 1)
    return total


def canonical(e: sp.Expr, scale: float | None = None,
              max_terms: int | None = None) -> sp.Expr:
    """The canonical trigonometric form of ``e``: expanded, products of sin and cos as
    sums of sin and cos of angle sums (TR8), collected by trigonometric factor.
    Coefficients below ROUNDOFF times ``scale`` (default: the largest in ``e``) are
    dropped. When TR8 would make more than ``max_terms`` terms, the shorter of ``e`` and
    its expansion is returned instead (no sin^2 + cos^2 = 1 then)."""
    scale = scale_of([e]) if scale is None else scale
    x = _chop(sp.expand(e), scale)
    if max_terms is not None and _product_to_sum_terms(x) > max_terms:
        return min((e, x), key=sp.count_ops)
    x = _chop(sp.expand(TR8(x)), scale)
    trig = sorted(x.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    return sp.factor_terms(sp.collect(x, trig)) if trig else sp.factor_terms(x)


def simplified(e: sp.Expr, scale: float | None = None,
               max_terms: int | None = None) -> sp.Expr:
    """``canonical(e, scale, max_terms)`` when expanding ``e`` is cheap (at most
    SIMPLIFY_MAX_TERMS terms on the way), else ``e`` as it is."""
    if expanded_terms(e) > SIMPLIFY_MAX_TERMS:
        return e
    return canonical(e, scale, max_terms)


# --------------------------------------------------------------------------- printing


class _Str(StrPrinter):
    def __init__(self, digits: int):
        super().__init__()
        self.digits = digits

    def _print_Float(self, expr: sp.Float) -> str:
        return f"{float(expr):.{self.digits}g}"


class _Latex(LatexPrinter):
    def __init__(self, digits: int):
        super().__init__()
        self.digits = digits

    def _print_Float(self, expr: sp.Float) -> str:
        text = f"{float(expr):.{self.digits}g}"
        if "e" in text:
            mant, exp = text.split("e")
            return rf"{mant} \cdot 10^{{{int(exp)}}}"
        return text


# --------------------------------------------------------------------------- CasADi -> SymPy


class _Unsupported(Exception):
    pass


_BINARY: dict[int, Callable[[Any, Any], Any]] = {}
_UNARY: dict[int, Callable[[Any], Any]] = {}


def _tables() -> None:
    import casadi as ca

    if _BINARY:
        return
    _BINARY.update({ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b,
                    ca.OP_MUL: lambda a, b: a * b, ca.OP_DIV: lambda a, b: a / b,
                    ca.OP_POW: lambda a, b: a ** b, ca.OP_CONSTPOW: lambda a, b: a ** b,
                    ca.OP_ATAN2: sp.atan2})
    _UNARY.update({ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a * a,
                   ca.OP_TWICE: lambda a: 2 * a, ca.OP_INV: lambda a: 1 / a,
                   ca.OP_SIN: sp.sin, ca.OP_COS: sp.cos, ca.OP_TAN: sp.tan,
                   ca.OP_SQRT: sp.sqrt, ca.OP_SIGN: sp.sign, ca.OP_FABS: sp.Abs,
                   ca.OP_EXP: sp.exp, ca.OP_LOG: sp.log, ca.OP_ASSIGN: lambda a: a})


def _to_sympy(f: Any, inputs: list[list[sp.Expr]]) -> list[sp.Expr]:
    """The outputs (nonzeros of output 0) of the SX Function ``f`` as SymPy expressions
    of ``inputs`` (one list of SymPy values per input of ``f``)."""
    import casadi as ca

    _tables()
    work: list[Any] = [None] * f.sz_w()
    out: list[sp.Expr] = [sp.Integer(0)] * f.nnz_out(0)
    for k in range(f.n_instructions()):
        op, o, i = f.instruction_id(k), f.instruction_output(k), f.instruction_input(k)
        if op == ca.OP_OUTPUT:
            if o[0] == 0:
                out[o[1]] = work[i[0]]
        elif op == ca.OP_INPUT:
            work[o[0]] = inputs[i[0]][i[1]]
        elif op == ca.OP_CONST:
            value = float(f.instruction_constant(k))
            work[o[0]] = sp.Integer(int(value)) if value.is_integer() else sp.Float(value, 17)
        elif op in _UNARY and len(i) == 1:
            work[o[0]] = _UNARY[op](work[i[0]])
        elif op in _BINARY and len(i) == 2:
            work[o[0]] = _BINARY[op](work[i[0]], work[i[1]])
        else:
            raise _Unsupported(op)
    return out


def _kernel_entries(f: Any, nq: int, q: tuple[sp.Symbol, ...],
                    qd: tuple[sp.Symbol, ...]) -> tuple[list[int], dict[int, sp.Expr]]:
    """(CasADi operations of each output nonzero, SymPy form of the small ones) of the
    kernel ``f``; its inputs are q, qd (some of them) and the hoisted trig input."""
    import casadi as ca

    from .formulation import count_operations

    values: dict[str, list[sp.Expr]] = {
        "q": list(q), "qd": list(qd),
        "trig": [sp.cos(x) for x in q] + [sp.sin(x) for x in q]}
    sx_in = f.sx_in()
    expr = f.call(sx_in)[0]
    counts, small = [], {}
    for k in range(expr.numel()):
        g = ca.Function("entry", sx_in, [expr[k]])
        counts.append(count_operations(g))
        if counts[-1] <= KERNEL_ENTRY_MAX_OPS:
            with contextlib.suppress(_Unsupported):
                small[k] = _to_sympy(g, [values[n] for n in f.name_in()])[0]
    return counts, small


# --------------------------------------------------------------------------- show


def _entry_name(label: str, k: int, cols: int, latex: bool) -> str:
    index = f"{k}" if label in ("G", "u_f") else f"{k // cols},{k % cols}"
    if not latex:
        return f"{label}[{index}]"
    return f"u_{{f,{index}}}" if label == "u_f" else f"{label}_{{{index}}}"


def show_lines(desc: RobotDescription, digits: int = 6, latex: bool = False,
               progress: Any = None) -> list[str]:
    """The lines ``ctcgen show`` prints (see the module docstring for the rule)."""
    from .progress import Progress

    progress = progress or Progress(quiet=True)
    printer = _Latex(digits) if latex else _Str(digits)
    n = desc.nq
    q, qd, _ = symbols(n)
    out = [f"# {desc.name}: M(q) qdd + C(q, qd) qd + G(q) - u_f(qd) = u, "
           f"{n} joint(s), numbers to {digits} significant digits",
           "# q = [" + ", ".join(f"{s} ({j.name}, {j.unit})" for s, j in zip(q, desc.actuated))
           + "]; qd, qdd likewise"]
    # label -> (rows, cols, candidates {k: expr}, ops of entries not converted)
    parts: list[tuple[str, int, int, dict[int, sp.Expr], dict[int, int]]] = []
    max_terms: int | None = None  # the SymPy route needs TR8 for its cancellations
    closed_form = n <= SYMPY_MAX_NQ  # every entry printed, zeros too
    u_f = {k: -(sp.Float(j.viscous, 17) * qd[k] + sp.Float(j.coulomb, 17) * sp.sign(qd[k]))
           for k, j in enumerate(desc.actuated)}
    if closed_form:
        from .dynamics import derive

        with progress.stage("derive", f"SymPy Lagrangian, {n} joint(s)"):
            dyn = derive(desc)
        assert dyn.C is not None  # derive's default coriolis=True
        out.append(f"# closed form: SymPy Lagrangian ({n} joint(s) <= {SYMPY_MAX_NQ}), "
                   f"trigonometric simplification")
        for label, m in (("M", dyn.M), ("C", dyn.C), ("G", dyn.G)):
            parts.append((label, m.rows, m.cols, dict(enumerate(m)), {}))
    else:
        from .kernels import recursive_kernels
        from .pipeline import LAGRANGIAN_MAX_NQ

        max_terms = KERNEL_TR8_MAX_TERMS
        with progress.stage("recursive", f"Newton-Euler + CRBA in CasADi, {n} joints"):
            kernels = recursive_kernels(desc)
        out.append(f"# no SymPy closed form: {n} joints > {SYMPY_MAX_NQ} (its derivation "
                   f"takes seconds at 3 joints, minutes beyond 4, and its entries run to "
                   f"thousands of operations); shown instead: the recursive kernels' sizes "
                   f"and their entries of <= {KERNEL_ENTRY_MAX_OPS} operations")
        out.append("# recursive kernel (Newton-Euler + CRBA in CasADi; build uses it beyond "
                   f"{LAGRANGIAN_MAX_NQ} joints, and below when cheaper than the Lagrangian's)")
        out.append(f"#   {'function':<46} {'output':<10} {'operations':>8}")
        for name in ("mass_matrix", "coriolis_matrix", "gravity_vector", "friction_force",
                     "nonlinear_effects", "inverse_dynamics", "computed_torque"):
            f = kernels.functions[name]
            size = f"{f.size1_out(0)}x{f.size2_out(0)}" if f.size2_out(0) > 1 else \
                f"{f.size1_out(0)}"
            out.append(f"#   {name:<46} {f.name_out(0):<4} {size:>5} "
                       f"{kernels.op_count(name):>10}")
        with progress.stage("entries", "the small ones, to SymPy"):
            for label, name, square in (("M", "mass_matrix", True), ("C", "coriolis_matrix", True),
                                        ("G", "gravity_vector", False)):
                # matrices are output transposed (row-major in C): nonzero k is entry
                # (k // n, k % n)
                counts, small = _kernel_entries(kernels.functions[name], n, q, qd)
                big = {k: c for k, c in enumerate(counts) if k not in small}
                parts.append((label, n, n if square else 1, small, big))
    parts.append(("u_f", n, 1, u_f, {}))
    with progress.stage("simplify", f"trigonometric, up to {SIMPLIFY_MAX_TERMS} terms"):
        for label, rows, cols, candidates, big in parts:
            hidden = dict(big)
            zeros = 0
            scale = scale_of(candidates.values())
            memo: dict[sp.Expr, sp.Expr] = {}  # M is symmetric: each entry twice
            for k in range(rows * cols):
                if k not in candidates:
                    continue
                if candidates[k] not in memo:
                    memo[candidates[k]] = simplified(candidates[k], scale, max_terms)
                e = memo[candidates[k]]
                ops = int(sp.count_ops(e))
                if ops > ENTRY_MAX_OPS:
                    hidden[k] = ops
                    continue
                if e == 0 and not closed_form and label != "u_f":
                    zeros += 1  # many on trees (joints on other branches): counted only
                    continue
                out.append(f"{_entry_name(label, k, cols, latex)} = {printer.doprint(e)}")
            if hidden or zeros:
                shown = rows * cols - len(hidden) - zeros
                text = f"# {label}: {shown} of {rows * cols} entries shown"
                if zeros:
                    text += f", {zeros} {'is' if zeros == 1 else 'are'} 0 (not listed)"
                if hidden:
                    lo, hi = min(hidden.values()), max(hidden.values())
                    text += (f", the other {len(hidden)} "
                             + (f"takes {lo} operations" if len(hidden) == 1 else
                                f"take {lo}" + (f" to {hi}" if hi > lo else "")
                                + " operations each")
                             + f" (more than {ENTRY_MAX_OPS})")
                out.append(text)
    return out


def check_digits(digits: int) -> int:
    """``digits`` if it is a sensible precision (1 to 17), else a UsageError."""
    from .errors import UsageError

    if not 1 <= digits <= 17:
        raise UsageError(f"--digits {digits}: give 1 to 17 significant digits (17 print a "
                         f"double exactly)")
    return digits


__all__ = ["ENTRY_MAX_OPS", "SYMPY_MAX_NQ", "canonical", "show_lines"]


# --------------------------------------------------------------------------- base parameters


def base_parameter_lines(desc: RobotDescription, digits: int = 6) -> list[str]:
    """``ctcgen show --base-parameters``: NB, how it was found, the parameters with no
    effect on u, then each base parameter as a combination of pi with its value."""
    from .parameters import base_parameters
    from .recursive import RecursiveFormulation

    f = RecursiveFormulation.of(desc)
    b = base_parameters(desc)
    n_body = 10 * desc.nq
    body = sum(1 for c in b.columns if c < n_body)
    none = b.unidentifiable
    return [f"{desc.name}: NP = {b.n_params} dynamic parameters (10 per body, viscous, "
            f"coulomb, armature per joint), NB = {b.nb} base parameters ({body} of the "
            f"bodies, {b.nb - body} of the joints)",
            f"Gautier's QR criterion in the order of pi on Y at {b.states} random states "
            f"(seed {b.seed}, within the joint limits), tolerance {b.tolerance:g} "
            f"(rank gap {b.gap:.1e})",
            f"no effect on u ({len(none)}): {', '.join(none) if none else '-'}",
            *b.lines(digits, f.parameters())]
