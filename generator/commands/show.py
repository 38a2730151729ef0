"""``ctcgen show``: the model's entries in closed form, one per line, where that is useful.

The rule (CPU seconds in bench/show_time.py; every robot of the URDF sweep within about 10):

- Up to SYMPY_MAX_NQ joints, every entry of M, C, G and u_f comes from the SymPy
  Lagrangian of :mod:`ctcgen.model.dynamics` (its derivation takes 0.3 s at 2 joints, but
  4 s at 3 and minutes beyond 4), in its canonical trigonometric form
  (:class:`TrigAlgebra`): expanded, products of sines and cosines turned into sums (so
  sin^2 + cos^2 = 1 and the angle sums of serial chains come out), collected by
  trigonometric factor. An entry outside that algebra goes through SymPy's expand, TR8
  and collect instead, unless its expansion would exceed SIMPLIFY_MAX_TERMS terms.
- Beyond that, the closed form is too large to be useful (hundreds to thousands of
  operations per entry). ``show`` then prints the sizes and operation counts of the
  kernels that ``build`` generates (recursive Newton-Euler + CRBA in CasADi; beyond
  ROUTES_MAX_NQ joints only M, C and G, and C by one route, christoffel_mixed, instead of
  the cheapest of four, which takes seconds more to find), and the entries that those
  kernels compute in at most KERNEL_ENTRY_MAX_OPS operations (counted per entry on the
  kernel's instructions, :func:`kernel_entries`), evaluated in the same algebra from the
  kernel's instructions, e.g. a gripper finger's constant mass, G of the first joints.
- Either way an entry is printed when its canonical form has at most ENTRY_MAX_OPS
  operations; the others are counted in one summary line per matrix, and so are the
  entries that are 0 (named when there are at most ZEROS_NAMED_MAX).

Roundoff: a term of an expanded entry is dropped when its bound over the joint range
(|sin|, |cos| <= 1, |q_k| within the joint's limits, |qd_k| <= 1 per unit velocity) is
below DROP = 1e-10 times the entry's scale (:class:`Scales`): sqrt(max M_ii max M_jj)
for M_ij and C_ij (C per unit joint velocity, 1 rad/s or 1 m/s), sqrt(max M_ii m) |g|
for G_i (m the mass the joints move), the maxima over the states of the build's plan
(its "sample", :func:`plan_sample`: drawn within the limits). Such
terms are the float roundoff of the kernels (about 1e-16 of the scale per
operation) and of the rounded digits of the description's numbers (a URDF's pi/2
written 1.57079632679 tilts an axis by 4.9e-12 rad, which leaves terms near 5e-12 of
the scale): 1e-10 is above both and far below what 6 printed digits resolve. The
scales are invariant to a joint's units (each is in the units of its entry), so a small
but genuine term (a light wrist's inertia beside a heavy shoulder's) is kept. u_f is
the description's own numbers: nothing is dropped from it. An entry whose every term is
dropped is 0.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.str import StrPrinter
from sympy.simplify.fu import TR8

from ..description.robot import RobotDescription
from ..model.dynamics import symbols

if TYPE_CHECKING:
    from ..codegen.plan import Sample

SYMPY_MAX_NQ = 2
SIMPLIFY_MAX_TERMS = 1000
KERNEL_TR8_MAX_TERMS = 64
KERNEL_ENTRY_MAX_OPS = 60
ENTRY_MAX_OPS = 60
#: a term whose bound over the joint range is below DROP times its entry's scale is dropped
DROP = 1e-10
#: up to this many joints, C is the kernel that build makes (the cheapest of four routes)
ROUTES_MAX_NQ = 20
#: zero entries of a matrix are named in its summary line up to this many, else counted
ZEROS_NAMED_MAX = 8
#: |g| of the scale of G when the description has no gravity [m/s^2]
STANDARD_GRAVITY = 9.80665


# --------------------------------------------------------------------------- roundoff


@dataclass(frozen=True)
class Scales:
    """The scale of each entry, that its roundoff is relative to: ``mass`` the largest
    M_ii over the sampled states, (nq,), ``moved`` the mass the joints move [kg],
    ``gravity`` |g| [m/s^2]. Each scale is in its entry's units (N m or N per unit q,
    qd or qdd), so a joint's units or a uniform scaling of one joint changes it as it
    changes the entry."""

    mass: np.ndarray
    moved: float
    gravity: float

    def of(self, label: str, i: int, j: int = 0) -> float:
        """The scale of entry (i, j) of ``label`` (M, C, G, u_f); 0 for u_f (exact)."""
        if label in ("M", "C"):
            return math.sqrt(float(self.mass[i] * self.mass[j]))
        if label == "G":
            return math.sqrt(float(self.mass[i]) * self.moved) * self.gravity
        return 0.0


def plan_sample(desc: RobotDescription, manifest: Mapping[str, Any] | None = None) -> Sample:
    """The states of ``desc``'s plan (:class:`ctcgen.codegen.plan.Sample`): those a build's
    ``manifest`` records ("sample", drawn again and checked), else those a build of
    ``desc`` draws (:func:`ctcgen.codegen.plan.draw`). ``show`` evaluates its scales there
    rather than drawing states of its own."""
    from ..codegen.plan import Sample, draw

    if manifest is not None and "sample" in manifest:
        return Sample.from_manifest(dict(manifest["sample"]), desc)
    return draw(desc)


def entry_scales(desc: RobotDescription, sample: Sample | None = None) -> Scales:
    """:class:`Scales` of ``desc``, from the numeric reference's M at the states of the
    plan's ``sample`` (default :func:`plan_sample`: what a build of ``desc`` draws)."""
    from ..model.recursive import merged_bodies
    from ..model.reference import NumericReference

    q = (sample or plan_sample(desc)).q
    M = NumericReference(desc).mass_matrix(q)
    mass = np.max(np.diagonal(M, axis1=1, axis2=2), axis=0)
    g = float(np.linalg.norm(desc.gravity))
    return Scales(mass, sum(b.mass for b in merged_bodies(desc)),
                  g if g > 0 else STANDARD_GRAVITY)


def joint_bounds(desc: RobotDescription) -> dict[sp.Symbol, float]:
    """|q_k| <= max(|lower|, |upper|) (inf without limits) and |qd_k| <= 1 (per unit
    velocity): the bounds of :func:`term_bound`."""
    q, qd, _ = symbols(desc.nq)
    out: dict[sp.Symbol, float] = {}
    for k, j in enumerate(desc.actuated):
        out[q[k]] = max(abs(j.lower), abs(j.upper))
        out[qd[k]] = 1.0
    return out


def term_bound(term: sp.Expr, bounds: Mapping[sp.Symbol, float]) -> float:
    """An upper bound of |term| (a product of a number, sines, cosines, signs and powers
    of symbols) over the ranges ``bounds`` gives the symbols; inf for anything else."""
    coeff, rest = term.as_coeff_Mul()
    bound = abs(float(coeff))
    if rest == 1 or bound == 0.0:
        return bound
    for factor in sp.Mul.make_args(rest):
        base, exp = factor.as_base_exp()
        if not (exp.is_Integer and exp > 0):
            return math.inf
        if isinstance(base, (sp.sin, sp.cos, sp.sign)):
            continue
        if base not in bounds:
            return math.inf
        bound *= bounds[base] ** int(exp)
    return bound


def drop_roundoff(e: sp.Expr, tiny: float,
                  bounds: Mapping[sp.Symbol, float]) -> tuple[sp.Expr, int]:
    """(the expanded ``e`` without its terms whose :func:`term_bound` is below ``tiny``,
    how many were dropped); ``tiny`` = 0 drops nothing."""
    if tiny <= 0:
        return e, 0
    terms = sp.Add.make_args(e)
    keep = [t for t in terms if term_bound(t, bounds) >= tiny]
    return sp.Add(*keep), len(terms) - len(keep)


# --------------------------------------------------------------------------- simplification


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


def _collected(x: sp.Expr) -> sp.Expr:
    trig = sorted(x.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    return sp.factor_terms(sp.collect(x, trig)) if trig else sp.factor_terms(x)


def canonical_dropped(e: sp.Expr, tiny: float, bounds: Mapping[sp.Symbol, float],
                      max_terms: int | None = None) -> tuple[sp.Expr, int]:
    """(the canonical trigonometric form of ``e``, the number of terms dropped): expanded,
    products of sin and cos as sums of sin and cos of angle sums (TR8), collected by
    trigonometric factor; terms whose bound (:func:`term_bound` over ``bounds``) is below
    ``tiny`` dropped, before TR8 and after. When TR8 would make more than ``max_terms``
    terms, the collected expansion (no sin^2 + cos^2 = 1 then)."""
    x, dropped = drop_roundoff(sp.expand(e), tiny, bounds)
    if max_terms is not None and _product_to_sum_terms(x) > max_terms:
        return _collected(x), dropped
    x, more = drop_roundoff(sp.expand(TR8(x)), tiny, bounds)
    return _collected(x), dropped + more


def canonical(e: sp.Expr, scale: float | None = None,
              max_terms: int | None = None) -> sp.Expr:
    """:func:`canonical_dropped` of ``e`` with every symbol bounded by 1 and terms below
    DROP times ``scale`` (default: the largest term of ``e``'s expansion) dropped."""
    bounds = dict.fromkeys(e.free_symbols, 1.0)
    alg = TrigAlgebra(tuple(sorted(e.free_symbols, key=sp.default_sort_key)))
    poly = alg.from_sympy(e)
    if poly is None:  # not a trigonometric polynomial: SymPy's expand, TR8, collect
        if scale is None:
            scale = max((term_bound(t, bounds) for t in sp.Add.make_args(sp.expand(e))),
                        default=0.0)
        return canonical_dropped(e, DROP * scale, bounds, max_terms)[0]
    if scale is None:
        scale = max((alg.bound(k, c, bounds) for k, c in poly.items()), default=0.0)
    return alg.to_sympy(drop_terms(alg, poly, DROP * scale, bounds)[0])


# --------------------------------------------------------------------------- trig polynomials


#: a term's key: (trig kind "c" or "s", its angle as integer coefficients of the angle
#: symbols, the other factors as sorted (atom index, power) pairs); ("c", 0...) is 1
Key = tuple[str, tuple[int, ...], tuple[tuple[int, int], ...]]
#: most terms a value of :class:`TrigAlgebra` may hold before it gives up (None)
POLY_MAX_TERMS = 1000


def _angle_sum(a: tuple[int, ...], b: tuple[int, ...], sign: int) -> tuple[int, ...]:
    return tuple(x + sign * y for x, y in zip(a, b))


def _merge(p: tuple[tuple[int, int], ...],
           r: tuple[tuple[int, int], ...]) -> tuple[tuple[int, int], ...]:
    if not p:
        return r
    if not r:
        return p
    powers = dict(p)
    for atom, k in r:
        powers[atom] = powers.get(atom, 0) + k
    return tuple(sorted(powers.items()))


class TrigAlgebra:
    """Sums of c * trig(angle) * atoms^powers, each term with one sine or cosine of an
    integer combination of the angle symbols (products turned into sums as they are
    made: sin a cos b = (sin(a + b) + sin(a - b)) / 2, ...), the other factors powers of
    atoms (qd_k, prismatic q_k, sign(qd_k)). A value is a dict {:data:`Key`: float}; an
    operation whose result would exceed POLY_MAX_TERMS terms gives None. This is the
    canonical form that ``show`` prints, made in one pass instead of SymPy's expand,
    TR8 and collect."""

    def __init__(self, angles: tuple[sp.Symbol, ...]):
        self.angles = angles
        self.atoms: list[sp.Expr] = []
        self._index: dict[sp.Expr, int] = {}
        self.zero_angle = (0,) * len(angles)

    def atom(self, a: sp.Expr) -> dict[Key, float]:
        if a not in self._index:
            self._index[a] = len(self.atoms)
            self.atoms.append(a)
        return {("c", self.zero_angle, ((self._index[a], 1),)): 1.0}

    def const(self, c: float) -> dict[Key, float]:
        return {("c", self.zero_angle, ()): float(c)} if c else {}

    def trig(self, kind: str, angle: tuple[int, ...]) -> dict[Key, float]:
        out: dict[Key, float] = {}
        self._put(out, kind, angle, (), 1.0)
        return out

    def _put(self, out: dict[Key, float], kind: str, angle: tuple[int, ...],
             rest: tuple[tuple[int, int], ...], c: float) -> None:
        first = next((x for x in angle if x), 0)
        if first == 0 and kind == "s":
            return  # sin 0
        if first < 0:  # cos(-a) = cos a, sin(-a) = -sin a
            angle = tuple(-x for x in angle)
            c = -c if kind == "s" else c
        key = (kind, angle, rest)
        out[key] = out.get(key, 0.0) + c

    @staticmethod
    def add(a: dict[Key, float], b: dict[Key, float], sign: float = 1.0) -> dict[Key, float]:
        out = dict(a)
        for k, c in b.items():
            out[k] = out.get(k, 0.0) + sign * c
        return out

    @staticmethod
    def scale(a: dict[Key, float], s: float) -> dict[Key, float]:
        return {k: s * c for k, c in a.items()} if s else {}

    def mul(self, a: dict[Key, float], b: dict[Key, float]) -> dict[Key, float] | None:
        if len(a) * len(b) > 4 * POLY_MAX_TERMS:
            return None
        out: dict[Key, float] = {}
        put, zero = self._put, self.zero_angle
        for (k1, a1, p1), c1 in a.items():
            for (k2, a2, p2), c2 in b.items():
                p, c = _merge(p1, p2), c1 * c2
                if a2 == zero and k2 == "c":
                    put(out, k1, a1, p, c)
                elif a1 == zero and k1 == "c":
                    put(out, k2, a2, p, c)
                else:
                    d, s = _angle_sum(a1, a2, -1), _angle_sum(a1, a2, 1)
                    h = 0.5 * c
                    if k1 == "c" and k2 == "c":
                        put(out, "c", d, p, h)
                        put(out, "c", s, p, h)
                    elif k1 == "s" and k2 == "s":
                        put(out, "c", d, p, h)
                        put(out, "c", s, p, -h)
                    elif k1 == "s":  # sin a cos b
                        put(out, "s", s, p, h)
                        put(out, "s", d, p, h)
                    else:  # cos a sin b
                        put(out, "s", s, p, h)
                        put(out, "s", d, p, -h)
        return out if len(out) <= POLY_MAX_TERMS else None

    def constant_of(self, a: dict[Key, float]) -> float | None:
        """The value of ``a`` when it is a number, else None."""
        if not a:
            return 0.0
        if len(a) == 1:
            (k, c), = a.items()
            if k == ("c", self.zero_angle, ()):
                return c
        return None

    def from_sympy(self, e: sp.Expr) -> dict[Key, float] | None:
        """``e`` in this algebra, or None where it is not a polynomial in sines and cosines
        of integer combinations of the angles and in other symbols (or signs)."""
        if e.is_Number:
            return self.const(float(e))
        if e.is_Symbol or isinstance(e, sp.sign):
            return self.atom(e)
        if e.is_Add or e.is_Mul:
            parts = [self.from_sympy(a) for a in e.args]
            if any(p is None for p in parts):
                return None
            out: dict[Key, float] | None = parts[0]
            for p in parts[1:]:
                assert out is not None and p is not None
                out = self.add(out, p) if e.is_Add else self.mul(out, p)
                if out is None:
                    return None
            return out
        if e.is_Pow and e.exp.is_Integer and e.exp > 0:
            base = self.from_sympy(e.base)
            out = base
            for _ in range(int(e.exp) - 1):
                if out is None or base is None:
                    return None
                out = self.mul(out, base)
            return out
        if isinstance(e, (sp.sin, sp.cos)):
            coeffs = sp.Add.make_args(e.args[0])
            angle = [0] * len(self.angles)
            for t in coeffs:
                c, s = t.as_coeff_Mul()
                if s not in self.angles or not c.is_Integer:
                    return None
                angle[self.angles.index(s)] += int(c)
            return self.trig("s" if isinstance(e, sp.sin) else "c", tuple(angle))
        return None

    def bound(self, key: Key, c: float, bounds: Mapping[sp.Symbol, float]) -> float:
        """|c| times the bound of the key's factors (|sin|, |cos|, |sign| <= 1)."""
        b = abs(c)
        for atom, k in key[2]:
            a = self.atoms[atom]
            if isinstance(a, sp.sign):
                continue
            b *= bounds.get(a, math.inf) ** k
        return b

    def to_sympy(self, a: dict[Key, float]) -> sp.Expr:
        """``a`` collected by trigonometric factor, common factors taken out."""
        groups: dict[tuple[str, tuple[int, ...]], list[sp.Expr]] = {}
        for (kind, angle, rest), c in a.items():
            coeff = sp.Integer(int(c)) if c in (1.0, -1.0) else sp.Float(c, 17)
            term = sp.Mul(coeff, *[self.atoms[i] ** k for i, k in rest])
            groups.setdefault((kind, angle), []).append(term)
        out = []
        for (kind, angle), terms in groups.items():
            arg = sp.Add(*[k * s for k, s in zip(angle, self.angles) if k])
            trig = sp.Integer(1) if not any(angle) else \
                (sp.sin(arg) if kind == "s" else sp.cos(arg))
            out.append(sp.factor_terms(sp.Add(*terms)) * trig)
        return sp.factor_terms(sp.Add(*out))


def drop_terms(alg: TrigAlgebra, a: dict[Key, float], tiny: float,
               bounds: Mapping[sp.Symbol, float]) -> tuple[dict[Key, float], int]:
    """(``a`` without its terms whose bound is below ``tiny``, how many were dropped);
    ``tiny`` = 0 drops nothing but exact zeros."""
    keep = {k: c for k, c in a.items() if c != 0.0 and alg.bound(k, c, bounds) >= tiny}
    return keep, sum(1 for c in a.values() if c != 0.0) - len(keep)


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


def kernel_entries(f: Any, alg: TrigAlgebra, values: Mapping[str, list[dict[Key, float]]],
                   max_ops: int) -> tuple[list[int], dict[int, dict[Key, float]]]:
    """(the operations of each nonzero of output 0 of the SX Function ``f``, the
    :class:`TrigAlgebra` value of those of at most ``max_ops``) in two passes over
    ``f``'s instructions: the operations each nonzero depends on (a bit set per work
    slot), then the algebra for the instructions the small ones need. ``values`` gives
    the value of each input's nonzeros by input name. An entry that needs an operation
    outside the algebra (a division by a non-constant, a square root, ...) is counted,
    not converted."""
    import casadi as ca

    leaves = {ca.OP_CONST, ca.OP_INPUT, ca.OP_PARAMETER}
    code = [(f.instruction_id(k), f.instruction_output(k), f.instruction_input(k))
            for k in range(f.n_instructions())]
    cone: list[int] = [0] * f.sz_w()
    entry_cone = [0] * f.nnz_out(0)
    bit: list[int] = [-1] * len(code)
    n_ops = 0
    for k, (op, o, i) in enumerate(code):
        if op == ca.OP_OUTPUT:
            if o[0] == 0:
                entry_cone[o[1]] = cone[i[0]]
        elif op in leaves:
            cone[o[0]] = 0
        else:
            c = 1 << n_ops
            for a in i:
                c |= cone[a]
            cone[o[0]] = c
            bit[k] = n_ops
            n_ops += 1
    counts = [c.bit_count() for c in entry_cone]
    small = {k for k, n in enumerate(counts) if n <= max_ops}
    need = 0
    for k in small:
        need |= entry_cone[k]
    wanted = {b for b, ch in enumerate(reversed(f"{need:b}")) if ch == "1"}
    names = f.name_in()
    work: list[Any] = [None] * f.sz_w()  # None: not needed, or outside the algebra
    out: dict[int, dict[Key, float]] = {}
    for k, (op, o, i) in enumerate(code):
        if op == ca.OP_OUTPUT:
            if o[0] == 0 and o[1] in small and work[i[0]] is not None:
                out[o[1]] = work[i[0]]
        elif op == ca.OP_INPUT:
            work[o[0]] = values[names[i[0]]][i[1]]
        elif op == ca.OP_CONST:
            work[o[0]] = alg.const(float(f.instruction_constant(k)))
        elif bit[k] not in wanted:
            work[o[0]] = None
        else:
            work[o[0]] = _apply(alg, op, [work[a] for a in i])
    for k in small:
        if counts[k] == 0 and k not in out:
            out[k] = {}  # no instruction at all: a structural zero
    return counts, out


def _apply(alg: TrigAlgebra, op: int, args: list[Any]) -> dict[Key, float] | None:
    """The CasADi operation ``op`` on :class:`TrigAlgebra` values; None outside it."""
    import casadi as ca

    if any(a is None for a in args):
        return None
    if len(args) == 1:
        (a,) = args
        if op == ca.OP_NEG:
            return alg.scale(a, -1.0)
        if op == ca.OP_TWICE:
            return alg.scale(a, 2.0)
        if op == ca.OP_ASSIGN:
            return a
        if op == ca.OP_SQ:
            return alg.mul(a, a)
        if op == ca.OP_INV:
            c = alg.constant_of(a)
            return alg.const(1.0 / c) if c else None
        if op == ca.OP_SIGN and len(a) == 1:
            (key, coef), = a.items()
            if key[0] == "c" and not any(key[1]) and len(key[2]) == 1 and key[2][0][1] == 1:
                sym = alg.atoms[key[2][0][0]]
                return alg.scale(alg.atom(sp.sign(sym)), 1.0 if coef > 0 else -1.0)
        return None
    if len(args) == 2:
        a, b = args
        if op == ca.OP_ADD:
            return alg.add(a, b)
        if op == ca.OP_SUB:
            return alg.add(a, b, -1.0)
        if op == ca.OP_MUL:
            return alg.mul(a, b)
        if op == ca.OP_DIV:
            c = alg.constant_of(b)
            return alg.scale(a, 1.0 / c) if c else None
    return None


def _coriolis_kernel(desc: RobotDescription, C_of: Callable[[Any, Any, Any], Any]) -> Any:
    """C = ``C_of(formulation, q, qd)`` (the recursive formulation of ``desc``, SX symbols
    q and qd) as a kernel like the build's: inputs q, qd and the hoisted trig; output C
    transposed (row-major in C)."""
    import casadi as ca

    from ..model.formulation import hoist_trig
    from ..model.recursive import RecursiveFormulation

    n = desc.nq
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    C = C_of(RecursiveFormulation.of(desc), q, qd)
    return hoist_trig(ca.Function(f"{desc.name}_cg_coriolis_matrix", [q, qd],
                                  ca.cse([ca.densify(C.T)]), ["q", "qd"], ["C"]))


def _coriolis_one_route(desc: RobotDescription) -> Any:
    """The ``christoffel_mixed`` route of :func:`ctcgen.model.recursive.coriolis_routes` alone,
    as a kernel (:func:`_coriolis_kernel`): what ``show`` uses beyond ROUTES_MAX_NQ joints
    instead of building all four routes."""
    import casadi as ca

    from ..model.recursive import momentum_jacobian

    def mixed(rf: Any, q: Any, qd: Any) -> Any:
        M = rf.mass_matrix(q)
        Jc = momentum_jacobian(rf.model, q, qd)
        return 0.5 * (ca.jtimes(M, q, qd) + Jc - Jc.T)

    return _coriolis_kernel(desc, mixed)


def _coriolis_smallest_entries(desc: RobotDescription) -> Any:
    """C with each entry by the route of :func:`ctcgen.model.recursive.coriolis_routes`
    whose expression of that entry alone has the fewest operations (the routes are exact,
    so the entries are C's to roundoff), as a kernel (:func:`_coriolis_kernel`): what
    ``show`` prints entries from, since the route a build takes for the whole matrix
    (fewest operations in all, sharing across entries) can make single entries long."""
    import casadi as ca

    from ..model.formulation import count_operations
    from ..model.recursive import coriolis_routes

    def smallest(rf: Any, q: Any, qd: Any) -> Any:
        routes = list(coriolis_routes(rf.model, q, qd, rf.mass_matrix(q)).values())

        def size(e: ca.SX) -> int:
            return count_operations(ca.Function("e", [q, qd], [ca.cse(e)]))

        n = desc.nq
        C = ca.SX(n, n)
        for i in range(n):
            for j in range(n):
                C[i, j] = min((r[i, j] for r in routes), key=size)
        return C

    return _coriolis_kernel(desc, smallest)


# --------------------------------------------------------------------------- show


def _entry_name(label: str, k: int, cols: int, latex: bool) -> str:
    index = f"{k}" if label in ("G", "u_f") else f"{k // cols},{k % cols}"
    if not latex:
        return f"{label}[{index}]"
    return f"u_{{f,{index}}}" if label == "u_f" else f"{label}_{{{index}}}"


@dataclass
class _Part:
    label: str
    rows: int
    cols: int
    #: entry -> its expression (SymPy, or a TrigAlgebra value), where one was made
    candidates: Mapping[int, sp.Expr | dict[Key, float]]
    big: dict[int, int]  # entry -> operations, of those with no expression


def _summary(part: _Part, zeros: list[int], hidden: dict[int, int],
             unexpanded: int, dropped: int) -> str | None:
    label, total = part.label, part.rows * part.cols
    what = "joints" if label == "u_f" else "entries"
    if len(zeros) == total:
        text = f"# {label}: 0 for all {total} {what}"
        if label == "u_f":
            text += " (no viscous or Coulomb friction in the description)"
    elif not (zeros or hidden or unexpanded or dropped):
        return None
    else:
        shown = total - len(zeros) - len(hidden) - unexpanded
        text = f"# {label}: {shown} of {total} {what} shown"
        if zeros:
            named = ", ".join(_entry_name(label, k, part.cols, False) for k in zeros)
            text += f"; {len(zeros)} {'is' if len(zeros) == 1 else 'are'} 0" + \
                (f" ({named})" if len(zeros) <= ZEROS_NAMED_MAX else "")
        if hidden:
            lo, hi = min(hidden.values()), max(hidden.values())
            text += (f"; {len(hidden)} "
                     + (f"takes {lo} operations" if len(hidden) == 1 else
                        f"take {lo}" + (f" to {hi}" if hi > lo else "") + " operations each")
                     + f" (more than {ENTRY_MAX_OPS})")
        if unexpanded:
            text += f"; {unexpanded} not expanded (over {SIMPLIFY_MAX_TERMS} terms)"
    if dropped:
        text += f"; {dropped} term{'s' if dropped > 1 else ''} of roundoff dropped"
    return text


def show_lines(desc: RobotDescription, digits: int = 6, latex: bool = False,
               progress: Any = None, manifest: Mapping[str, Any] | None = None) -> list[str]:
    """The lines ``ctcgen show`` prints (see the module docstring for the rule); the
    scales at the states of the plan of ``manifest`` (a build of ``desc``), else at those
    a build of ``desc`` draws (:func:`plan_sample`)."""
    from ..core.progress import Progress

    progress = progress or Progress(quiet=True)
    printer = _Latex(digits) if latex else _Str(digits)
    n = desc.nq
    q, qd, _ = symbols(n)
    out = [f"# {desc.name}: M(q) qdd + C(q, qd) qd + G(q) - u_f(qd) = u, "
           f"{n} joint(s), numbers to {digits} significant digits",
           "# q = [" + ", ".join(f"{s} ({j.name}, {j.unit})" for s, j in zip(q, desc.actuated))
           + "]; qd, qdd likewise",
           f"# dropped as roundoff: terms below {DROP:g} of their entry's scale over the "
           f"joint range; scale of M[i,j] and C[i,j] (per unit joint velocity): "
           f"sqrt(max M[i,i] max M[j,j]), of G[i]: sqrt(max M[i,i] m) |g|, m the mass "
           f"moved; u_f is exact; entries that are 0 are counted, not listed"]
    with progress.stage("scales", "max M[i,i] at the plan's states"):
        sample = plan_sample(desc, manifest)
        scales = entry_scales(desc, sample)
    bounds = joint_bounds(desc)
    alg = TrigAlgebra(q)
    parts: list[_Part] = []
    max_terms: int | None = None  # the SymPy route needs TR8 for its cancellations
    u_f = {k: -(sp.Float(j.viscous, 17) * qd[k] + sp.Float(j.coulomb, 17) * sp.sign(qd[k]))
           for k, j in enumerate(desc.actuated)}
    if n <= SYMPY_MAX_NQ:
        from ..model.dynamics import derive

        with progress.stage("derive", f"SymPy Lagrangian, {n} joint(s)"):
            dyn = derive(desc)
        assert dyn.C is not None  # derive's default coriolis=True
        out.append(f"# closed form: SymPy Lagrangian ({n} joint(s) <= {SYMPY_MAX_NQ}), "
                   f"trigonometric simplification")
        for label, m in (("M", dyn.M), ("C", dyn.C), ("G", dyn.G)):
            parts.append(_Part(label, m.rows, m.cols, dict(enumerate(m)), {}))
    else:
        parts.extend(_kernel_parts(desc, alg, out, progress))
        max_terms = KERNEL_TR8_MAX_TERMS
    parts.append(_Part("u_f", n, 1, u_f, {}))
    with progress.stage("simplify", "trigonometric polynomials, roundoff dropped"):
        for part in parts:
            lines = _part_lines(part, alg, scales, bounds, max_terms, printer, latex)
            out.extend(lines)
    return out


def _part_lines(part: _Part, alg: TrigAlgebra, scales: Scales,
                bounds: Mapping[sp.Symbol, float], max_terms: int | None, printer: Any,
                latex: bool) -> list[str]:
    """The printed entries of ``part`` and its summary line."""
    hidden = dict(part.big)
    zeros: list[int] = []
    unexpanded = dropped = 0
    lines = []
    memo: dict[Any, sp.Expr] = {}  # M is symmetric: each entry twice
    for k in range(part.rows * part.cols):
        if k not in part.candidates:
            continue
        e = part.candidates[k]
        tiny = DROP * scales.of(part.label, k // part.cols, k % part.cols)
        poly = e if isinstance(e, dict) else alg.from_sympy(e)
        if poly is None:  # not a trigonometric polynomial: SymPy's expand, TR8, collect
            if expanded_terms(e) > SIMPLIFY_MAX_TERMS:  # seconds to minutes each
                ops = int(sp.count_ops(e))
                if ops > ENTRY_MAX_OPS:
                    hidden[k] = ops
                else:  # small but with roundoff in it: not printed
                    unexpanded += 1
                continue
            x, d = canonical_dropped(e, tiny, bounds, max_terms)
        else:
            kept, d = drop_terms(alg, poly, tiny, bounds)
            if len(kept) > ENTRY_MAX_OPS + 1:  # a sum of T terms takes T - 1 additions
                hidden[k] = len(kept) - 1
                dropped += d
                continue
            key = tuple(sorted(kept.items()))
            if key not in memo:
                memo[key] = alg.to_sympy(kept) if kept else sp.Integer(0)
            x = memo[key]
        dropped += d
        if x == 0:
            zeros.append(k)
            continue
        ops = int(sp.count_ops(x))
        if ops > ENTRY_MAX_OPS:
            hidden[k] = ops
        else:
            lines.append(f"{_entry_name(part.label, k, part.cols, latex)} = "
                         f"{printer.doprint(x)}")
    summary = _summary(part, zeros, hidden, unexpanded, dropped)
    return lines + ([summary] if summary else [])


def _kernel_parts(desc: RobotDescription, alg: TrigAlgebra, out: list[str],
                  progress: Any) -> list[_Part]:
    """M, C and G from the recursive kernels, with their header lines added to ``out``:
    each entry's operation count, and the :class:`TrigAlgebra` value of the small ones."""
    from ..codegen.kernels import recursive_kernels
    from ..pipeline.stages import LAGRANGIAN_MAX_NQ

    n = desc.nq
    q, qd, _ = symbols(n)
    table: tuple[str, ...] = ("mass_matrix", "coriolis_matrix", "gravity_vector",
                              "friction_force", "nonlinear_effects", "inverse_dynamics",
                              "computed_torque")
    one_route = n > ROUTES_MAX_NQ
    if one_route:  # the kernels of M, G and u_f only; C by one route
        table = table[:4]
    names = frozenset(table) - ({"coriolis_matrix"} if one_route else set())
    with progress.stage("recursive", f"Newton-Euler + CRBA in CasADi, {n} joints"):
        kernels = recursive_kernels(desc, names=names)
        functions = dict(kernels.functions)
        if one_route:
            functions["coriolis_matrix"] = _coriolis_one_route(desc)
            entries: dict[str, Any] = {}
        else:  # each entry by its shortest route: the build's route minimises the sum
            entries = {"coriolis_matrix": _coriolis_smallest_entries(desc)}
    from ..model.formulation import count_operations

    out.append(f"# no SymPy closed form: {n} joints > {SYMPY_MAX_NQ} (its derivation "
               f"takes seconds at 3 joints, minutes beyond 4, and its entries run to "
               f"thousands of operations); shown instead: the recursive kernels' sizes "
               f"and their entries of <= {KERNEL_ENTRY_MAX_OPS} operations")
    out.append("# recursive kernel (Newton-Euler + CRBA in CasADi; build uses it beyond "
               f"{LAGRANGIAN_MAX_NQ} joints, and below when cheaper than the Lagrangian's)")
    out.append(f"#   {'function':<46} {'output':<10} {'operations':>8}")
    for name in table:
        f = functions[name]
        size = f"{f.size1_out(0)}x{f.size2_out(0)}" if f.size2_out(0) > 1 else \
            f"{f.size1_out(0)}"
        out.append(f"#   {name:<46} {f.name_out(0):<4} {size:>5} "
                   f"{count_operations(f):>10}")
    if one_route:
        out.append(f"#   (beyond {ROUTES_MAX_NQ} joints: coriolis_matrix by its christoffel_mixed "
                   f"route, without the other three that build compares, so build's count "
                   f"is at most this; nonlinear_effects, inverse_dynamics and "
                   f"computed_torque not built)")
    unit = [tuple(int(i == k) for i in range(n)) for k in range(n)]
    values = {"q": [alg.atom(x) for x in q], "qd": [alg.atom(x) for x in qd],
              "trig": [alg.trig("c", u) for u in unit] + [alg.trig("s", u) for u in unit]}
    parts = []
    with progress.stage("entries", "the small ones, as trigonometric polynomials"):
        for label, name, square in (("M", "mass_matrix", True), ("C", "coriolis_matrix", True),
                                    ("G", "gravity_vector", False)):
            # matrices are output transposed (row-major in C): nonzero k is entry
            # (k // n, k % n)
            counts, small = kernel_entries(entries.get(name, functions[name]), alg, values,
                                           KERNEL_ENTRY_MAX_OPS)
            big = {k: c for k, c in enumerate(counts) if k not in small}
            parts.append(_Part(label, n, n if square else 1, small, big))
    return parts


def check_digits(digits: int) -> int:
    """``digits`` if it is a sensible precision (1 to 17), else a UsageError."""
    from ..core.errors import UsageError

    if not 1 <= digits <= 17:
        raise UsageError(f"--digits {digits}: give 1 to 17 significant digits (17 print a "
                         f"double exactly)")
    return digits


__all__ = ["DROP", "ENTRY_MAX_OPS", "SYMPY_MAX_NQ", "Scales", "canonical", "entry_scales",
           "joint_bounds", "plan_sample", "show_lines", "term_bound"]


# --------------------------------------------------------------------------- base parameters


def base_parameter_lines(desc: RobotDescription, digits: int = 6,
                         manifest: Mapping[str, Any] | None = None) -> list[str]:
    """``ctcgen show --base-parameters``: NB, how it was found, the parameters with no
    effect on u, then each base parameter as a combination of pi with its value. From
    the plan a build of ``desc`` wrote (``manifest``'s "parameters"), else computed from
    ``desc`` as a build computes them (:func:`ctcgen.model.recursive.base_parameters`)."""
    from ..model.parameters import Layout, base_from_manifest

    if manifest is not None and manifest.get("parameters") is not None:  # not: --functions
        b = base_from_manifest(manifest["parameters"])
        values = np.array(manifest["parameters"]["default"], dtype=float)
    else:
        from ..model.recursive import RecursiveFormulation, base_parameters

        b = base_parameters(desc)
        values = RecursiveFormulation.of(desc).parameters()
    n_body = Layout(desc.nq).n_body
    body = sum(1 for c in b.columns if c < n_body)
    none = b.unidentifiable
    return [f"{desc.name}: NP = {b.n_params} dynamic parameters (10 per body, viscous, "
            f"coulomb, armature per joint), NB = {b.nb} base parameters ({body} of the "
            f"bodies, {b.nb - body} of the joints)",
            f"Gautier's QR criterion in the order of pi on Y at {b.states} random states "
            f"(seed {b.seed}, within the joint limits), tolerance {b.tolerance:g} "
            f"(rank gap {b.gap:.1e})",
            f"no effect on u ({len(none)}): {', '.join(none) if none else '-'}",
            *b.lines(digits, values)]
