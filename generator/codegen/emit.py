"""KernelSet -> files: CasADi code generation, templates and ``manifest.json``.

The manifest is the only render context: templates, the cffi cdef and the
Python ``Kernel`` read nothing else. Every decision (names, sizes, literals,
argument docs) is made here; templates only loop and print.
"""
from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import re
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from .. import __version__
from ..control.gains import round_up
from ..core.errors import CodegenError
from ..core.settling import settling_constant
from ..description.robot import RobotDescription, c_name, internal_name
from ..description.validation import INERTIA_TOLERANCE
from ..model.formulation import trig_input
from .casadi_c import MATH_FUNCTIONS, casadi_source
from .functions import INTEGRATORS, LAWS, RETURN_CODES, SIZES, TABLE
from .kernels import KernelSet, missing
from .resources import FLAGS, compiler, measure

PRECISIONS = ("double", "float")
MANIFEST = "manifest.json"
#: Stack and code size measured with the host compiler: the one output that depends on
#: the host (the golden test compares only its layout).
RESOURCES = "resources.json"


@dataclass(frozen=True)
class GeneratedFiles:
    """What :func:`emit` wrote: the output folder, its manifest and file names."""

    out_dir: Path
    manifest: dict[str, Any]
    files: tuple[str, ...]
    rebuilt: bool

    def __repr__(self) -> str:  # the manifest is tens of kB: name what it describes
        m = self.manifest
        return (f"GeneratedFiles({str(self.out_dir)!r}, robot={m.get('name')!r}, "
                f"nq={m.get('nq')}, {m.get('real', m.get('precision'))}, "
                f"{len(self.files)} files, rebuilt={self.rebuilt})")


def function_table(desc: RobotDescription, kernels: KernelSet, real: str) -> list[dict[str, Any]]:
    """The public C API as plain data for the templates and the Python kernel: one entry
    per :data:`ctcgen.codegen.functions.TABLE` function, in header order, its docs filled in."""
    name, NAME = desc.name, desc.name.upper()
    words = {"name": name, "NAME": NAME, "n": f"{NAME}_NQ", "q_unit": _unit_text(desc, "q"),
             "u_unit": _unit_text(desc, "u"), "inertia_unit": _inertia_unit(desc),
             "threshold": f"{desc.controller.threshold:g}",
             "t_s": ", ".join(f"{t:g}" for t in desc.controller.settling_time)}
    value = sizes(desc, kernels)
    table = []
    params_arg = {"name": "p", "direction": "in", "shape": "params", "dims": [], "size": "1",
                  "decl": f"const {name}_params_t *p",
                  "doc": f"dynamic parameters pi ({NAME}_NP; see {name}_params_t)"}
    for spec in TABLE:
        args: list[dict[str, Any]] = []
        if kernels.runtime and spec.takes_params:
            args.append(dict(params_arg))
        for a in spec.args:
            const = "const " if a.direction == "in" else ""
            doc = a.doc.format(**words)
            macros = [f"{NAME}_{d.upper()}" for d in a.dims]
            if a.shape == "vector":
                size, decl = str(value[a.dims[0]]), f"{const}{real} {a.name}[{macros[0]}]"
                doc = f"{doc}, length {macros[0]}"
            elif a.shape == "matrix":
                size = str(value[a.dims[0]] * value[a.dims[1]])
                decl = f"{const}{real} {a.name}[{' * '.join(macros)}]"
                doc = f"{doc}, {'*'.join(macros)}, row-major"
            elif a.shape == "gains":
                size, decl = "1", f"{const}{name}_gains_t *{a.name}"
            elif a.shape == "robust":
                size, decl = "1", f"{const}{name}_robust_t *{a.name}"
            elif a.shape == "adaptive":
                size, decl = "1", f"{const}{name}_adaptive_t *{a.name}"
            elif a.shape == "options":
                size, decl = "1", f"{const}{name}_sim_options_t *{a.name}"
            else:  # samples
                size, decl = "steps", f"{const}{real} {a.name}[]"
            args.append({"name": a.name, "direction": a.direction, "shape": a.shape,
                         "dims": list(a.dims), "size": size, "decl": decl, "doc": doc})
        fn: dict[str, Any] = {
            "name": spec.name, "c_name": f"{name}_{spec.name}", "body": spec.body,
            "c_file": f"{name}{spec.c_file}.c",
            "summary": spec.summary.format(**words),
            "details": [line.format(**words) for line in spec.details],
            "args": args, "returns": spec.returns.format(**words), "codes": list(spec.codes),
            "batch": spec.batch, "python": spec.python,
            "prototype": f"int {name}_{spec.name}(" + ", ".join(a["decl"] for a in args) + ")",
            "cg": None, "operations": None, "formulation": None,
            "operations_by_formulation": {}}
        if spec.expression is not None:
            k = spec.expression.name
            f = kernels.functions[k]
            # a casadi body passes its arguments (a gains struct as its kp and kv); other
            # bodies pass their own arrays, named here as the expression names them
            if spec.body == "casadi":
                ins = [part for a in spec.inputs for part in
                       ((f"{a.name}->kp", f"{a.name}->kv") if a.shape == "gains" else (a.name,))]
                outs = [a.name for a in spec.outputs]
            else:
                ins = list(spec.expression.inputs)
                outs = [o for o, _ in spec.expression.outputs]
            if kernels.runtime:  # pi, first: the struct's fields viewed as an array
                ins.insert(0, f"(const {real} *)p")
            fn["cg"] = {"name": f.name(), "sz_arg": max(1, f.sz_arg()),
                        "sz_res": max(1, f.sz_res()), "trig": trig_input(f),
                        "inputs": ins, "outputs": outs}
            fn["operations"] = kernels.op_count(k)
            fn["formulation"] = kernels.chosen.get(k, kernels.formulation)
            fn["operations_by_formulation"] = kernels.operations.get(k, {})
        table.append(fn)
    by_name = {fn["name"]: fn for fn in table}
    for spec in TABLE:  # a body that evaluates other functions' code: their counts, summed
        if spec.uses:
            used = [by_name[u] for u in spec.uses]
            by_name[spec.name]["operations"] = sum(u["operations"] for u in used)
            by_name[spec.name]["formulation"] = "= " + " + ".join(spec.uses)
    return table


def sizes(desc: RobotDescription, kernels: KernelSet) -> dict[str, int]:
    """The value of every size of :data:`ctcgen.codegen.functions.SIZES`: nq from the description,
    the others from the CasADi outputs that have them (the second of two dims)."""
    found = {"nq": desc.nq}
    for spec in TABLE:
        if spec.expression is None:
            continue
        f = kernels.functions[spec.expression.name]
        for i, a in enumerate(spec.outputs if spec.body == "casadi" else ()):
            for k, d in enumerate(a.dims):
                n = f.size1_out(i) if k == len(a.dims) - 1 else f.size2_out(i)  # transposed
                if found.setdefault(d, n) != n:
                    raise CodegenError(f"{spec.name}: {a.name} has {n} for size {d}, "
                                       f"elsewhere {found[d]}")
    missing = set(SIZES) - set(found)
    if missing:
        raise CodegenError(f"sizes {sorted(missing)} are not the size of any output")
    return found


def _unit_text(desc: RobotDescription, what: str) -> str:
    units = {(j.unit if what == "q" else j.effort_unit) for j in desc.actuated}
    return units.pop() if len(units) == 1 else (
        "rad or m, per joint" if what == "q" else "N m or N, per joint")


def _inertia_unit(desc: RobotDescription) -> str:
    types = {j.type for j in desc.actuated}
    return "kg m^2" if types == {"revolute"} else ("kg" if types == {"prismatic"} else
                                                   "kg m^2 or kg m or kg, per entry")


def c_literal(x: float, real: str) -> str:
    """A float as a C literal that round-trips (``f``-suffixed for float)."""
    text = repr(float(x))
    if "e" not in text and "." not in text and "inf" not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


#: What a build records of the options that loaded the description (the rest of
#: "options" in the manifest is precision and formulation); verify and simulate reuse them.
LOAD_OPTIONS = {"mimic": "reject", "strict": False, "overlay": None, "overlay_sha256": None,
                "settling_time": None}


#: How the kernels get the dynamic parameters pi: baked in as literals (the default), or
#: from a ``NAME_params_t`` argument at run time.
PARAMS = ("literal", "runtime")


def build_options(precision: str, formulation: str,
                  load_options: dict[str, Any] | None = None,
                  params: str = "literal") -> dict[str, Any]:
    """The manifest's "options": every option given at build time, defaults filled in;
    "params" only when it is not the default "literal" (so that a literal build's
    manifest is what it was before the option existed)."""
    unknown = set(load_options or {}) - set(LOAD_OPTIONS)
    if unknown:
        raise CodegenError(f"unknown build option(s) {sorted(unknown)}")
    if params not in PARAMS:
        raise CodegenError(f"unknown params {params!r}; use one of {', '.join(PARAMS)}")
    options = {"precision": precision, "formulation": formulation,
               **({"params": params} if params != "literal" else {}),
               **LOAD_OPTIONS, **(load_options or {})}
    if options["overlay"] is not None:
        options["overlay"] = portable_name(options["overlay"])
    return options


def portable_name(path: str | os.PathLike[str]) -> str:
    """How outputs name an input file: its name only, the same whichever working
    directory or absolute or relative path the build was given (the build stamp keeps the
    full path, for verify and simulate on this machine)."""
    return Path(path).name


def versions() -> dict[str, str]:
    """The versions a build records: ctcgen's, SymPy's and CasADi's."""
    return {"ctcgen": __version__, "sympy": importlib.metadata.version("sympy"),
            "casadi": importlib.metadata.version("casadi")}


def build_manifest(desc: RobotDescription, kernels: KernelSet, precision: str,
                   formulation: str = "auto",
                   load_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Everything the templates, cdef and Python Kernel need, as plain data."""
    if precision not in PRECISIONS:
        raise CodegenError(f"unknown precision {precision!r}; use one of {', '.join(PRECISIONS)}")
    lacking = missing(kernels)
    if lacking:  # e.g. lagrangian_kernels alone: no regressors (pipeline.derive_kernels)
        raise CodegenError(f"the kernel set ({kernels.formulation}) lacks "
                           f"{', '.join(sorted(lacking))}; add a formulation that provides it")
    real = precision
    P = settling_constant(desc.controller.threshold)

    def finite(x: float) -> float | None:
        return x if x not in (float("inf"), float("-inf")) else None

    runtime = {"runtime_params": runtime_params(desc, kernels, real)} if kernels.runtime else {}
    return {
        "schema": 1,
        "name": desc.name,
        "NAME": desc.name.upper(),
        "nq": desc.nq,
        "real": real,
        "precision": precision,
        "formulation": kernels.formulation,
        "formulation_option": formulation,
        "options": build_options(precision, formulation, load_options,
                                 "runtime" if kernels.runtime else "literal"),
        **runtime,
        "source": portable_name(desc.source),
        "source_sha256": desc.sha256,
        "versions": versions(),
        "gravity": list(desc.gravity),
        "tree": tree(desc),
        "joints": [{"index": j.index, "name": j.name, "type": j.type, "unit": j.unit,
                    "effort_unit": j.effort_unit, "effort": finite(j.effort),
                    "lower": finite(j.lower), "upper": finite(j.upper),
                    "velocity": finite(j.velocity), "viscous": j.viscous,
                    "coulomb": j.coulomb, "armature": j.armature} for j in desc.actuated],
        "controller": {"settling_time": list(desc.controller.settling_time),
                       "threshold": desc.controller.threshold, "P": P,
                       "P_literal": c_literal(P, real),
                       "t_s_literals": [c_literal(t, real) for t in desc.controller.settling_time]},
        "effort_limits": [c_literal(j.effort, real) if j.effort != float("inf") else
                          ("HUGE_VALF" if real == "float" else "HUGE_VAL") for j in desc.actuated],
        "viscous_literals": [c_literal(j.viscous, real) for j in desc.actuated],
        "math": {f: (f + "f" if real == "float" else f) for f in MATH_FUNCTIONS},
        "zero": c_literal(0.0, real),
        "one": c_literal(1.0, real),
        "two": c_literal(2.0, real),
        "half": c_literal(0.5, real),
        "six": c_literal(6.0, real),
        "functions": function_table(desc, kernels, real),
        "sizes": [{"name": k, "macro": f"{desc.name.upper()}_{k.upper()}", "value": v,
                   "doc": SIZES[k]} for k, v in sizes(desc, kernels).items()],
        "return_codes": [{"name": f"{desc.name.upper()}_{c.name}", "value": c.value,
                          "doc": None if c.doc is None else c.doc.format(NAME=desc.name.upper()),
                          "message": c.message} for c in RETURN_CODES],
        "integrators": [{"name": i.name, "macro": f"{desc.name.upper()}_{i.macro}",
                         "value": i.value} for i in INTEGRATORS],
        "laws": [{"name": law.name, "macro": f"{desc.name.upper()}_{law.macro}",
                  "value": law.value, "function": f"{desc.name}_{law.function}",
                  "doc": law.doc} for law in LAWS],
        "robust": robust_constants(desc, kernels, real),
        "control_rate": _control_rate(desc, kernels),
        "adaptive": _adaptive(desc, kernels, real),
        # pi of the regressors and the base parameters (ctcgen.model.parameters)
        "parameters": None if kernels.parameters is None else
        kernels.parameters.manifest(lambda x: c_literal(x, real)),
        # the firmware example: a step of 0.05 (rad or m) at 0.1 s, checked on the host
        # after two of the longest settling times
        "example": {"step": c_literal(0.05, real),
                    "host_ticks": int(1000 * (0.1 + 2 * max(desc.controller.settling_time)))},
    }


def robust_constants(desc: RobotDescription, kernels: KernelSet, real: str) -> dict[str, Any]:
    """The manifest's "robust": the robust law's constants of this build
    (``NAME_ROBUST_DEFAULT``), sampled from the description's uncertainty with the
    generated regressor (:mod:`ctcgen.control.robust`), and what they were sampled over."""
    from ..control import robust

    pi = kernels.parameters.values if kernels.runtime and kernels.parameters else None
    bounds = robust.kernel_bounds(desc, kernels.functions["regressor"], pi)
    if bounds is not None:  # the same bits on every host (see control.round_up)
        bounds = bounds.rounded()
    r = robust.design(desc, bounds)
    values = {f: getattr(r, f) for f in r.FIELDS}
    u = desc.uncertainty
    if bounds is None:
        origin = ("the description states no uncertainty: rho = 0, so robust_torque is "
                  "computed_torque")
    else:
        assert u is not None
        box = robust.groups(desc)
        plants = robust.samples(desc, box).s.shape[0]
        stated = [f"{g.name} {'0 to 1 x its mass' if g.lo == 0 else f'+-{g.hi:g}'}"
                  if not g.name.startswith("joint") else g.name + " friction" for g in box]
        origin = (f"sampled (not proven) from the description's uncertainty ({'; '.join(stated)})"
                  f": the largest ||M^-1 dM|| and |M^-1 dh| terms (norms of the metric "
                  f"of M) over "
                  f"{robust.CONFIGURATIONS + 4} configurations within the joint limits, "
                  f"{robust.DIRECTIONS} directions of qd each and {plants} plants of the "
                  "uncertainty box; epsilon " + ("from the description" if u.boundary_layer
                                                 is not None else
                                                 f"for {robust.DESIGN_RATE_HZ:g} Hz control"))
    if bounds is None:  # the ultimate bound needs M's range, with any constants
        q = robust.samples(desc, []).q
        M0, _, _ = robust.kernel_mass_matrices(desc, kernels.functions["regressor"], pi, q)
        mass = tuple(round_up(x) for x in robust.mass_range(M0))  # as Bounds.rounded
    else:
        mass = (bounds.mass_min, bounds.mass_max)
    return {**values, "uncertain": bounds is not None, "origin": origin,
            "mass_range": list(mass),
            "literals": [c_literal(values[f], real) for f in r.FIELDS]}


def tree(desc: RobotDescription) -> dict[str, Any]:
    """The manifest's "tree": each actuated joint's nearest actuated ancestor ("parents",
    -1 for the base; fixed joints merged) and whether the tree branches (a chain has
    parents[i] == i - 1 for every joint). A branching tree's mass matrix is factorised
    without fill-in (Featherstone's LTL, templates/c/_solve_spd.c.j2)."""
    from ..model.recursive import merged_bodies

    parents = [b.parent for b in merged_bodies(desc)]
    return {"parents": parents,
            "branched": any(p != i - 1 for i, p in enumerate(parents)),
            "blocks": (b := blocks(parents)),
            "subtrees": 1 if b is None else len({tuple(x) for x in b})}


def blocks(parents: list[int]) -> list[list[int]] | None:
    """Where the joints hang from the base in more than one subtree (a hand's fingers,
    a dual-arm torso's arms and head), M and M^-1 are block diagonal, one block per
    subtree: per joint, the [first, end) range of its subtree's indices (contiguous, the
    joints being in depth-first order); None for a single subtree. The forward-dynamics
    derivatives' solves skip the columns outside a row's block, which stay 0."""
    root: list[int] = []
    for i, p in enumerate(parents):
        root.append(i if p < 0 else root[p])
    if len(set(root)) < 2:
        return None
    span = {r: [root.index(r), len(root) - root[::-1].index(r)] for r in set(root)}
    if any(root[i] != r for r, (a, b) in span.items() for i in range(a, b)):
        return None  # not contiguous (not depth-first order): no blocks
    return [span[r] for r in root]


#: NAME_params_add_payload refuses a payload inertia whose "second moment" matrix
#: (tr I / 2) 1 - I (PSD exactly when I is PSD and meets the triangle inequalities) has
#: an eigenvalue below -(PAYLOAD_TOLERANCE[real] * sum |I_ij| + INERTIA_TOLERANCE): at
#: least as wide as the description's test, which Kernel.add_payload applies first, plus
#: the rounding of the inputs to the real type.
PAYLOAD_TOLERANCE = {"double": 1e-12, "float": 1e-5}


def runtime_params(desc: RobotDescription, kernels: KernelSet, real: str) -> dict[str, Any]:
    """The manifest's "runtime_params" (``--params runtime`` only): the fields of
    ``NAME_params_t`` (one per entry of pi, in pi's order, C identifiers of pi's names),
    and the bodies that ``NAME_params_add_payload`` indexes."""
    pars = kernels.parameters
    if pars is None:
        raise CodegenError("--params runtime: the kernel set has no parameters pi")
    fields = [c_name(n) for n in pars.names]
    twice = sorted({f for f in fields if fields.count(f) > 1})
    if twice:
        raise CodegenError(f"--params runtime: the parameters {', '.join(twice)} have the same "
                           "C name (link or joint names that differ only in characters C "
                           "identifiers cannot hold); rename one of the links or joints")
    nq = desc.nq
    links = [pars.names[10 * i][len("m_"):] for i in range(nq)]
    return {"struct": f"{desc.name}_params_t", "np": len(fields),
            "fields": [{"name": n, "c_name": f, "default": lit}
                       for n, f, lit in zip(pars.names, fields,
                                            [c_literal(x, real) for x in pars.values],
                                            strict=True)],
            "bodies": [{"index": i, "link": lk, "c_link": c_name(lk)}
                       for i, lk in enumerate(links)],
            "body_list": ", ".join(f"{i} {c_name(lk)}" for i, lk in enumerate(links)),
            # NAME_params_add_payload's test of the payload's inertia (see there)
            "inertia_tolerance": c_literal(PAYLOAD_TOLERANCE[real], real),
            "inertia_floor": c_literal(INERTIA_TOLERANCE, real)}


def _adaptive(desc: RobotDescription, kernels: KernelSet, real: str) -> dict[str, Any]:
    """The manifest's "adaptive": the :class:`~ctcgen.control.adaptive.Scaling` of the model (M
    and the Slotine-Li base regressor at the base map's states) and the default settings
    of the description's settling times, as C literals (an infinite bound as
    -INFINITY / INFINITY, from <math.h>)."""
    from ..control.adaptive import ADAPTATION, LEAKAGE, scaling, settings
    from ..model.parameters import SEED, STATES, sample_states
    from ..model.recursive import merged_bodies

    pars = kernels.parameters
    if pars is None:
        raise CodegenError("the kernel set has no parameters pi (no regressor)")
    bodies = merged_bodies(desc)
    q, qd, qdd = sample_states(np.array([b.lower for b in bodies]),
                               np.array([b.upper for b in bodies]),
                               np.array([b.kind == "revolute" for b in bodies]), STATES, SEED)
    M = np.array([np.array(kernels.evaluate("mass_matrix", *x)) for x in zip(q)])
    Yb = np.array([np.array(kernels.evaluate("base_regressor_sl", *x)).T
                   for x in zip(q, qd, qd, qdd)])
    # the same bits on every host: M and Y_b from the kernels (CasADi's scalar code,
    # libm's cos and sin), then elementwise products, einsum without BLAS and means
    s = scaling(pars.base, M, Yb)
    a = settings(s, desc.controller.settling_time, desc.controller.threshold,
                 nominal=pars.base.to_base(pars.values))

    def literals(x: np.ndarray) -> list[str]:
        return [c_literal(v, real) if np.isfinite(v) else ("INFINITY" if v > 0 else "-INFINITY")
                for v in x]
    return {**s.manifest(), "adaptation": ADAPTATION, "leakage": LEAKAGE,
            "default": {k: literals(getattr(a, k)) for k in ("lam", "kd", "gamma", "lower",
                                                                "upper", "leak")}}


#: The firmware example's controller rate (CONTROL_RATE_HZ of firmware/example.c.j2) [Hz].
FIRMWARE_RATE_HZ = 1000.0


def _control_rate(desc: RobotDescription, kernels: KernelSet) -> dict[str, Any]:
    """The per-joint sampled-loop report at the firmware rate (see ctcgen.control.rates).

    Its figures come from LAPACK (M^-1, eigenvalues), which differ from CPU to CPU in
    the last digits; the report holds them as text to 3 or 4 significant digits (a
    canonical rounding: two hosts write other text only where a figure lies within
    1e-15 of a rounding point, a chance of about 1e-12), never as full doubles."""
    from ..control.rates import damping, kernelset_mass_matrix, rate_report

    report = rate_report(damping(desc, kernelset_mass_matrix(kernels)),
                         desc.controller.settling_time, desc.controller.threshold,
                         FIRMWARE_RATE_HZ)

    def g(x: float | None) -> str:
        return "-" if x is None else f"{x:.4g}"

    return {"rate_hz": f"{report.rate_hz:g}", "ok": report.ok, "warnings": report.warnings(),
            "joints": [{"name": j.name, "b_over_m": f"{j.rate:.3g}", "bT_m": f"{j.bT_m:.3g}",
                        "w0T": f"{j.w0T:.3g}", "stable": j.stable, "t_s": f"{j.t_s:g}",
                        "t_s_sampled": g(j.t_s_sampled),
                        "drift": "-" if j.drift is None else f"{100 * j.drift:+.1f} %"}
                       for j in report.joints]}


# --------------------------------------------------------------------------- writing


def _c_comment(text: str) -> str:
    """``text`` as a quoted ASCII string that is safe inside a C comment."""
    return json.dumps(text).replace("*/", "*\\/")


def _md_cell(text: str) -> str:
    """``text`` as one cell of a Markdown table."""
    return re.sub(r"([\\|`*<>\[\]])", r"\\\1", text)


#: Column limit of the header's lines (its declarations and comments wrap at spaces).
WIDTH = 100


def _fill(text: str, first: str, rest: str | None = None, width: int = WIDTH) -> str:
    """``first + text``, wrapped at spaces to ``width`` columns; the later lines start
    with ``rest`` (default: " *" and spaces up to the column where ``text`` starts)."""
    if rest is None:
        rest = " *" + " " * max(len(first) - 2, 1)
    if len(first + text) <= width:
        return first + text
    return textwrap.fill(text, width, initial_indent=first, subsequent_indent=rest,
                         break_long_words=False, break_on_hyphens=False)


def _c_doc(text: str) -> str:
    """A one-paragraph ``/** text */`` comment, wrapped with " *  " continuations."""
    return _fill(text, "/** ", " *  ", WIDTH - 3) + " */"


def _c_member(decl: str, doc: str, column: int) -> str:
    """A struct member ``decl`` with its ``/**< doc */`` comment starting at ``column``
    (wrapped under the comment's first word)."""
    first = f"  {decl}".ljust(column) + " /**< "
    return _fill(doc, first, " " * len(first), WIDTH - 3) + " */"


def _c_decl(head: str, params: list[str], end: str = ";") -> str:
    """``head`` (up to and including the opening parenthesis), the ``params`` and
    ``)end``, wrapped after commas with 4-space continuations to fit ``WIDTH``."""
    lines, line = [], head
    for i, param in enumerate(params):
        piece = param + ("," if i + 1 < len(params) else ")" + end)
        joined = line + ("" if line.endswith("(") else " ") + piece
        if len(joined) > WIDTH and line.strip() and not line.endswith("("):
            lines.append(line)
            line = "    " + piece
        else:
            line = joined
    return "\n".join([*lines, line if params else head + "void)" + end])


def _c_initializer(name: str, values: list[str]) -> str:
    """``#define name { values }``, continued with backslashes where it would pass
    ``WIDTH``."""
    one = f"#define {name} {{ {', '.join(values)} }}"
    if len(one) <= WIDTH:
        return one
    body = textwrap.wrap(", ".join(values), WIDTH - 6, break_long_words=False,
                         break_on_hyphens=False)
    return f"#define {name} {{ \\\n" + " \\\n".join("    " + b for b in body) + " }"


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("ctcgen.templates", "."),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
        keep_trailing_newline=True, autoescape=False)
    # link and joint names are free text: C sees them as c_name(), or quoted in comments
    env.filters.update(c_name=c_name, c_comment=_c_comment, md_cell=_md_cell, fill=_fill,
                       c_doc=_c_doc, c_member=_c_member, c_decl=_c_decl,
                       c_initializer=_c_initializer)
    # each law's unit (ctcgen.control.laws): its loop call, its needs, its state, its
    # firmware hook; the manifest's "laws" say the rest (LAW_UNITS[law.name])
    env.globals["LAW_UNITS"] = {law.name: law for law in LAWS}
    return env


def render(template: str, context: dict[str, Any]) -> str:
    """``template`` rendered with ``context`` (a manifest, maybe with more); a manifest of
    a literal build has no "runtime_params": the templates see None."""
    try:
        return _environment().get_template(template).render(
            **{"runtime_params": None, **context})
    except jinja2.TemplateError as exc:
        raise CodegenError(f"template {template}: {exc}") from None


def render_sources(desc: RobotDescription, kernels: KernelSet, precision: str = "double",
                   formulation: str = "auto", load_options: dict[str, Any] | None = None,
                   resources: bool = True, report: Callable[[str], None] | None = None
                   ) -> tuple[dict[str, Any], dict[str, str]]:
    """The manifest and the text of every generated file (nothing is written).

    Every file but ``resources.json`` depends only on the description, the options and
    the versions of ctcgen, SymPy and CasADi (not on the host, its compiler, the working
    directory or how the description's path was written); ``resources.json`` holds the
    stack and code sizes measured with the host compiler, and is left out of
    ``sources_sha256``. ``resources=False``: ``resources.json`` is left for the caller
    to add (``measured_resources``; the pipeline measures while the extension compiles).
    ``report`` is told each step and its time.
    """
    report = report or (lambda text: None)
    start = time.perf_counter()
    manifest = build_manifest(desc, kernels, precision, formulation, load_options)
    name = desc.name
    report(f"manifest ({time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    code = casadi_source(internal_name(name), kernels.functions, manifest["real"],
                         f"{manifest['NAME']}_EXPR_ATTR")
    report(f"CasADi C of {len(kernels.functions)} expression functions: "
           f"{len(code) / 1e6:.1f} MB ({time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    files = {
        f"{name}.h": render("c/kernel.h.j2", manifest),
        f"{name}.c": render("c/kernel.c.j2", {**manifest, "casadi_code": code}),
        f"{name}_sim.c": render("loops/sim.c.j2", manifest),
        "__init__.py": render("python/package.py.j2", {**manifest, "package": name}),
        "firmware/main.c": render("firmware/example.c.j2", manifest),
        "firmware/Makefile": render("firmware/Makefile.j2", manifest),
        "firmware/README.md": render("firmware/README.md.j2", manifest),
        "firmware/.gitignore": render("firmware/gitignore.j2", manifest),
    }
    digest = hashlib.sha256()
    for key in sorted(files):
        digest.update(key.encode() + b"\0" + files[key].encode() + b"\0")
    manifest["files"] = [*sorted([*files, RESOURCES]), MANIFEST]
    manifest["sources_sha256"] = digest.hexdigest()
    report(f"templates ({time.perf_counter() - start:.1f} s)")
    if resources:
        start = time.perf_counter()
        files[RESOURCES] = resources_text(manifest, files)
        report(f"stack and code size, {RESOURCES} ({time.perf_counter() - start:.1f} s)")
    files[MANIFEST] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    return manifest, files


def resources_text(manifest: dict[str, Any], files: dict[str, str]) -> str:
    """The text of ``resources.json`` (:func:`measured_resources`)."""
    return json.dumps(measured_resources(manifest, files), indent=2, sort_keys=True) + "\n"


def unmeasured_resources_text(manifest: dict[str, Any], reason: str) -> str:
    """The text of a ``resources.json`` whose measurement was skipped: no figures, only
    why (``reason``), and ``"skipped": true``."""
    record = {"schema": 1, "name": manifest["name"], "sources_sha256":
              manifest["sources_sha256"], "flags": list(FLAGS), "compiler": None,
              "reason": reason, "skipped": True}
    return json.dumps(record, indent=2, sort_keys=True) + "\n"


def measured_resources(manifest: dict[str, Any], files: dict[str, str]) -> dict[str, Any]:
    """The content of ``resources.json``: per public function, the worst-case stack and
    code size [bytes] measured with the host compiler, of NAME.c and NAME_sim.c as
    written (each its own translation unit, as in firmware); without a working compiler,
    the reason instead of the figures."""
    name = manifest["name"]
    units = sorted({fn["c_file"] for fn in manifest["functions"]})
    record: dict[str, Any] = {"schema": 1, "name": name, "sources_sha256":
                              manifest["sources_sha256"], "flags": list(FLAGS)}
    cc = compiler()
    if cc is None:
        return {**record, "compiler": None,
                "reason": "no C compiler found (tried $CC, gcc, cc)"}
    found = measure({f: files[f] for f in (f"{name}.h", *units)}, units,
                    [fn["c_name"] for fn in manifest["functions"]], FLAGS, cc)
    if found is None:
        return {**record, "compiler": None,
                "reason": f"{Path(cc).name} could not compile {' and '.join(units)} with "
                          "-fstack-usage -fcallgraph-info=su (gcc >= 10 can)"}
    return {**record, **found}


