"""Plan -> files: CasADi code generation, templates and ``manifest.json``.

The manifest is the only render context: templates, the cffi cdef and the
Python ``Kernel`` read nothing else. Its numbers are the
:class:`~ctcgen.codegen.plan.Plan` serialised (computed once, before rendering); the
names, literals and argument docs are made here; templates only loop and print.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import re
import textwrap
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from .. import __version__
from ..core.errors import CodegenError
from ..description.robot import RobotDescription, c_name, internal_name
from ..model.formulation import trig_input, trig_inputs, trig_name
from .casadi_c import MATH_FUNCTIONS, casadi_source
from .functions import BY_NAME, INTEGRATORS, LAWS, RETURN_CODES, SIZES, TABLE, Arg
from .kernels import KernelSet, emitted
from .plan import (  # noqa: F401  (blocks, tree: re-exported, where they used to live)
    FIRMWARE_RATE_HZ,
    PAYLOAD_TOLERANCE,
    Plan,
    blocks,
    c_literal,
    make_plan,
    sizes,
    tree,
)
from .resources import FLAGS, TARGETS, compiler, measure, target_compiler
from .trig import sincos_context

PRECISIONS = ("double", "float")
MANIFEST = "manifest.json"

#: The version of the C API that every header declares (``NAME_API_VERSION_MAJOR`` and
#: ``_MINOR``; the manifest's ``c_api_version``): the declarations of ``NAME.h``, whatever
#: the robot (function signatures, struct layouts, the names of the macros and the values
#: of the codes, laws and integrators). MINOR grows when declarations are only added;
#: MAJOR (MINOR back to 0) when one changes or goes. tests/project/test_release.py fails
#: on a change without a bump; docs/integration.md has the rule for users.
C_API_VERSION = (1, 0)
#: The version of ``manifest.json``'s layout (its ``format_version``: its keys and the
#: types of their values), by the same rule: MINOR for keys added, MAJOR for a key that
#: changes type, moves or goes. :func:`ctcgen.load` reads a manifest of the same MAJOR.
MANIFEST_FORMAT_VERSION = (1, 0)


def version_record(version: tuple[int, int]) -> dict[str, int]:
    """``(1, 0)`` as the manifest records it: ``{"major": 1, "minor": 0}``."""
    return {"major": version[0], "minor": version[1]}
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


def arg_declaration(a: Arg, words: dict[str, str], real: str) -> tuple[str, str]:
    """The C declaration of argument ``a`` and its doc line, as the header prints them:
    ``words`` fills the doc's {name}, {NAME}, {n}, units (:class:`~ctcgen.codegen.functions.Arg`);
    a vector's and a matrix's doc get their length and layout in the size macros. Also
    used by docs/gen_c_api.py, so the C API page and the header cannot differ."""
    name, NAME = words["name"], words["NAME"]
    const = "const " if a.direction == "in" else ""
    doc = a.doc.format(**words)
    macros = [f"{NAME}_{d.upper()}" for d in a.dims]
    if a.shape == "vector":
        return f"{const}{real} {a.name}[{macros[0]}]", f"{doc}, length {macros[0]}"
    if a.shape == "matrix":
        return (f"{const}{real} {a.name}[{' * '.join(macros)}]",
                f"{doc}, {'*'.join(macros)}, row-major")
    if a.shape == "samples":
        return f"{const}{real} {a.name}[]", doc
    struct = {"gains": "gains_t", "robust": "robust_t", "adaptive": "adaptive_t",
              "options": "sim_options_t"}[a.shape]
    return f"{const}{name}_{struct} *{a.name}", doc


def function_table(desc: RobotDescription, kernels: KernelSet, real: str,
                   value: dict[str, int] | None = None,
                   functions: tuple[str, ...] | None = None) -> list[dict[str, Any]]:
    """The public C API as plain data for the templates and the Python kernel: one entry
    per :data:`ctcgen.codegen.functions.TABLE` function (of ``functions``, if given: a
    :func:`~ctcgen.codegen.functions.selection`), in header order, its docs filled in;
    ``value``: the sizes (the plan's; default :func:`~ctcgen.codegen.plan.sizes`)."""
    name, NAME = desc.name, desc.name.upper()
    words = {"name": name, "NAME": NAME, "n": f"{NAME}_NQ", "q_unit": _unit_text(desc, "q"),
             "u_unit": _unit_text(desc, "u"), "inertia_unit": _inertia_unit(desc),
             "threshold": f"{desc.controller.threshold:g}",
             "t_s": ", ".join(f"{t:g}" for t in desc.controller.settling_time)}
    value = sizes(desc, kernels, functions) if value is None else value
    specs = [spec for spec in TABLE if functions is None or spec.name in functions]
    table = []
    params_arg = {"name": "p", "direction": "in", "shape": "params", "dims": [], "size": "1",
                  "decl": f"const {name}_params_t *p",
                  "doc": f"dynamic parameters pi ({NAME}_NP; see {name}_params_t)"}
    for spec in specs:
        if real not in spec.precisions:
            continue  # the manifest's "left_out" says why
        args: list[dict[str, Any]] = []
        if kernels.runtime and spec.takes_params:
            args.append(dict(params_arg))
        for a in spec.args:
            decl, doc = arg_declaration(a, words, real)
            if a.shape == "vector":
                size = str(value[a.dims[0]])
            elif a.shape == "matrix":
                size = str(value[a.dims[0]] * value[a.dims[1]])
            else:  # a struct pointer, or samples
                size = "steps" if a.shape == "samples" else "1"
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
        if spec.leave_out:
            fn["leave_out"] = f"{NAME}_{spec.leave_out}"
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
            # [cos x; sin x] of the other angle inputs (a law's q_ref): filled by the
            # casadi body only (the others evaluate functions of q)
            others = [(i, a) for i, a in trig_inputs(f) if a != "q"]
            if others and spec.body != "casadi":
                raise CodegenError(f"{spec.name}: its {spec.body} body fills no "
                                   f"{', '.join(trig_name(a) for _, a in others)} input")
            fn["cg"] = {"name": f.name(), "sz_arg": max(1, f.sz_arg()),
                        "sz_res": max(1, f.sz_res()), "trig": trig_input(f),
                        "inputs": ins, "outputs": outs}
            if others:  # "trigs" only where there are some (the manifests stay as they were)
                fn["cg"]["trigs"] = [{"index": i, "of": a, "name": trig_name(a)}
                                     for i, a in others]
            fn["operations"] = kernels.op_count(k)
            fn["formulation"] = kernels.chosen.get(k, kernels.formulation)
            fn["operations_by_formulation"] = kernels.operations.get(k, {})
        table.append(fn)
    by_name = {fn["name"]: fn for fn in table}
    for spec in specs:  # a body that evaluates other functions' code: their counts, summed
        if spec.uses and spec.name in by_name:
            used = [by_name[u] for u in spec.uses]
            by_name[spec.name]["operations"] = sum(u["operations"] for u in used)
            by_name[spec.name]["formulation"] = "= " + " + ".join(spec.uses)
    return table


def left_out(desc: RobotDescription, real: str,
             functions: Collection[str] | None = None) -> dict[str, Any]:
    """The manifest's "left_out" (only where a build of this real type leaves functions
    of the table out, so that the other manifests stay as they were): their C names and
    why (the header's banner prints them, verify too); of the build's selection
    (``functions``, None: all)."""
    out = [{"name": spec.name, "c_name": f"{desc.name}_{spec.name}", "why": spec.why_not}
           for spec in TABLE if real not in spec.precisions
           and (functions is None or spec.name in functions)]
    return {"left_out": out} if out else {}


def _unit_text(desc: RobotDescription, what: str) -> str:
    units = {(j.unit if what == "q" else j.effort_unit) for j in desc.actuated}
    return units.pop() if len(units) == 1 else (
        "rad or m, per joint" if what == "q" else "N m or N, per joint")


def _inertia_unit(desc: RobotDescription) -> str:
    types = {j.type for j in desc.actuated}
    return "kg m^2" if types == {"revolute"} else ("kg" if types == {"prismatic"} else
                                                   "kg m^2 or kg m or kg, per entry")


#: What a build records of the options that loaded the description (the rest of
#: "options" in the manifest is precision and formulation); verify and simulate reuse them.
LOAD_OPTIONS = {"mimic": "reject", "strict": False, "overlay": None, "overlay_sha256": None,
                "settling_time": None}
#: Recorded only when given (so that other builds' manifests are what they were): the
#: format's own options (xacro arguments, package names) and the sha256 of a xacro's
#: expansion, which the build keeps as NAME.expanded.urdf.
OPTIONAL_LOAD_OPTIONS = ("extra", "expanded_sha256")


#: How the kernels get the dynamic parameters pi: baked in as literals (the default), or
#: from a ``NAME_params_t`` argument at run time.
PARAMS = ("literal", "runtime")


def build_options(precision: str, formulation: str,
                  load_options: dict[str, Any] | None = None,
                  params: str = "literal",
                  functions: tuple[str, ...] | None = None) -> dict[str, Any]:
    """The manifest's "options": every option given at build time, defaults filled in;
    "params" only when it is not the default "literal", "functions" (the functions built,
    what was asked and what it needs, :func:`~ctcgen.codegen.functions.selection`) only
    when not all are (so that other builds' manifests are what they were before the
    options existed)."""
    unknown = set(load_options or {}) - set(LOAD_OPTIONS) - set(OPTIONAL_LOAD_OPTIONS)
    if unknown:
        raise CodegenError(f"unknown build option(s) {sorted(unknown)}")
    if params not in PARAMS:
        raise CodegenError(f"unknown params {params!r}; use one of {', '.join(PARAMS)}")
    options = {"precision": precision, "formulation": formulation,
               **({"params": params} if params != "literal" else {}),
               **({"functions": list(functions)} if functions is not None else {}),
               **LOAD_OPTIONS, **(load_options or {})}
    if options["overlay"] is not None:
        options["overlay"] = portable_name(options["overlay"])
    return options


def expanded_name(name: str) -> str:
    """The file of a build that holds the URDF a xacro description expanded to."""
    return f"{name}.expanded.urdf"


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
                   load_options: dict[str, Any] | None = None,
                   plan: Plan | None = None,
                   functions: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Everything the templates, cdef and Python Kernel need, as plain data: the
    :class:`~ctcgen.codegen.plan.Plan` (``plan``, default :func:`make_plan` of the
    kernels) serialised, with the names, literals and the function table (of
    ``functions``, a :func:`~ctcgen.codegen.functions.selection`; None: all). The laws
    are those whose function is built."""
    if precision not in PRECISIONS:
        raise CodegenError(f"unknown precision {precision!r}; use one of {', '.join(PRECISIONS)}")
    real = precision
    plan = make_plan(desc, kernels, real, functions=functions) if plan is None else plan
    if plan.real != real:
        raise CodegenError(f"the plan is for {plan.real}, the build for {real}")
    P = plan.P

    def finite(x: float) -> float | None:
        return x if x not in (float("inf"), float("-inf")) else None

    return {
        "format_version": version_record(MANIFEST_FORMAT_VERSION),
        "c_api_version": version_record(C_API_VERSION),
        "name": desc.name,
        "NAME": desc.name.upper(),
        "nq": desc.nq,
        "real": real,
        "precision": precision,
        "formulation": kernels.formulation,
        "formulation_option": formulation,
        "options": build_options(precision, formulation, load_options,
                                 "runtime" if kernels.runtime else "literal", functions),
        "source": portable_name(desc.source),
        "source_sha256": desc.sha256,
        **({"snapped": [{"place": s.place, "line": s.line, "written": s.written,
                         "read_as": s.read_as} for s in desc.snapped]}
           if desc.snapped else {}),
        "versions": versions(),
        "gravity": list(desc.gravity),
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
        "joint_literals": _joint_literals(desc, real, P),
        "math": {f: (f + "f" if real == "float" else f) for f in MATH_FUNCTIONS},
        "zero": c_literal(0.0, real),
        "one": c_literal(1.0, real),
        "two": c_literal(2.0, real),
        "half": c_literal(0.5, real),
        "six": c_literal(6.0, real),
        "functions": function_table(desc, kernels, real, plan.sizes, functions),
        **left_out(desc, real, functions),
        "sizes": [{"name": k, "macro": f"{desc.name.upper()}_{k.upper()}", "value": v,
                   "doc": SIZES[k]} for k, v in plan.sizes.items()],
        "return_codes": [{"name": f"{desc.name.upper()}_{c.name}", "value": c.value,
                          "doc": None if c.doc is None else c.doc.format(NAME=desc.name.upper()),
                          "message": c.message} for c in RETURN_CODES],
        "integrators": [{"name": i.name, "macro": f"{desc.name.upper()}_{i.macro}",
                         "value": i.value} for i in INTEGRATORS],
        "laws": [{"name": law.name, "macro": f"{desc.name.upper()}_{law.macro}",
                  "value": law.value, "function": f"{desc.name}_{law.function}",
                  "doc": law.doc} for law in LAWS
                 if (functions is None or law.function in functions)
                 and real in BY_NAME[law.function].precisions],
        # tree, sample, robust, control_rate, adaptive, parameters, runtime_params
        **plan.to_manifest(),
        # the firmware example: a step of 0.05 (rad or m) at 0.1 s, checked on the host
        # after two of the longest settling times
        "example": {"step": c_literal(0.05, real),
                    "host_ticks": int(1000 * (0.1 + 2 * max(desc.controller.settling_time)))},
    }


def c_string(text: str) -> str:
    """``text`` as a C string literal of its UTF-8 bytes: printable ASCII as itself,
    ``"``, ``\\`` and ``?`` (trigraphs: ``??=`` is ``#`` under -std=c99) escaped, every
    other byte, and ``/`` (so that no name reads as ``/*`` or ``*/`` to a tool that scans
    for comments), as a three-digit octal escape."""
    out = []
    for b in text.encode("utf-8"):
        ch = chr(b)
        out.append("\\" + ch if ch in '"\\?' else
                   ch if 0x20 <= b < 0x7F and ch != "/" else f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def _joint_literals(desc: RobotDescription, real: str, P: float) -> dict[str, list[str]]:
    """The header's per-joint initializers: names and units as C strings, the limits
    (HUGE_VAL where there is none, negated below) and the default gains."""
    huge = "HUGE_VALF" if real == "float" else "HUGE_VAL"

    def limit(x: float) -> str:
        return huge if x == float("inf") else f"-{huge}" if x == float("-inf") else \
            c_literal(x, real)

    joints = desc.actuated
    # as NAME_gains_from_settling_time computes them, in the build's real type
    f = np.float32 if real == "float" else np.float64
    w0 = [f(P) / f(t) for t in desc.controller.settling_time]
    return {"names": [c_string(j.name) for j in joints],
            "units": [c_string(j.unit) for j in joints],
            "effort_units": [c_string(j.effort_unit) for j in joints],
            "lower": [limit(j.lower) for j in joints],
            "upper": [limit(j.upper) for j in joints],
            "velocity": [limit(j.velocity) for j in joints],
            "kp": [c_literal(float(w * w), real) for w in w0],
            "kv": [c_literal(float(f(2.0) * w), real) for w in w0]}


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


def _c_decl(head: str, params: list[str], end: str = ";", close: str = ")") -> str:
    """``head`` (up to and including the opening parenthesis), the ``params`` and
    ``)end``, wrapped after commas with 4-space continuations to fit ``WIDTH`` (more after
    an indented head). ``close="}"``: a braced initializer list, ``head`` ending in ``{``."""
    lines, line = [], head
    indent = " " * (len(head) - len(head.lstrip()) + 4)
    for i, param in enumerate(params):
        piece = param + ("," if i + 1 < len(params) else
                         (" " if close == "}" else "") + close + end)
        joined = line + ("" if line.endswith("(") else " ") + piece
        if len(joined) > WIDTH and line.strip() and not line.endswith("("):
            lines.append(line)
            line = indent + piece
        else:
            line = joined
    return "\n".join([*lines, line if params else head + ("void" if close == ")" else "") +
                      close + end])


def _c_initializer(name: str, values: list[str]) -> str:
    """``#define name { values }``, continued with backslashes where it would pass
    ``WIDTH``."""
    one = f"#define {name} {{ {', '.join(values)} }}"
    if len(one) <= WIDTH:
        return one
    body = textwrap.wrap(", ".join(values), WIDTH - 6, break_long_words=False,
                         break_on_hyphens=False)
    return f"#define {name} {{ \\\n" + " \\\n".join("    " + b for b in body) + " }"


@functools.lru_cache(maxsize=1)
def _environment() -> jinja2.Environment:
    """The templates' environment, made once: it keeps each template compiled (a build
    renders about 60, and compiling them was seconds of every build; jinja reloads one
    whose file changed)."""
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


def standalone_sincos(real: str, nq: int, name: str) -> str:
    """C99 of ``name``_sincos alone for ``nq`` joints (what NAME.c holds, with
    ``NAME_NQ`` defined), plus an exported ``name``_trig(q, t) that calls the hook
    ``NAME_TRIG`` (so ``-DNAME_LIBM_TRIG`` selects libm): for bench/trig_accuracy.c and
    the tests, which measure the routine apart from any kernel."""
    upper = name.upper()
    one = {"math": {f: (f + "f" if real == "float" else f) for f in ("cos", "sin", "fabs")},
           "zero": c_literal(0.0, real), "one": c_literal(1.0, real),
           "half": c_literal(0.5, real)}
    body = render("c/_sincos.c.j2", {"name": name, "NAME": upper, "real": real, "nq": nq,
                                     "sincos": sincos_context(real, nq), **one})
    return (f"/* {name}_sincos for {nq} joints in {real}, rendered from templates/c/_sincos.c.j2\n"
            f" * by ctcgen.codegen.emit.standalone_sincos. */\n#include <math.h>\n\n"
            f"#define {upper}_NQ {nq}\n#ifndef {upper}_EXPR_ATTR\n#define {upper}_EXPR_ATTR\n"
            f"#endif\n\n{body}\n"
            f"void {name}_trig(const {real} q[{upper}_NQ], {real} t[2 * {upper}_NQ]);\n"
            f"void {name}_trig(const {real} q[{upper}_NQ], {real} t[2 * {upper}_NQ]) {{\n"
            f"  {upper}_TRIG(q, t);\n}}\n")


def render_sources(desc: RobotDescription, kernels: KernelSet, precision: str = "double",
                   formulation: str = "auto", load_options: dict[str, Any] | None = None,
                   resources: bool = True, report: Callable[[str], None] | None = None,
                   plan: Plan | None = None, functions: tuple[str, ...] | None = None
                   ) -> tuple[dict[str, Any], dict[str, str]]:
    """The manifest and the text of every generated file (nothing is written).

    Every file but ``resources.json`` depends only on the description, the options and
    the versions of ctcgen, SymPy and CasADi (not on the host, its compiler, the working
    directory or how the description's path was written); ``resources.json`` holds the
    stack and code sizes measured with the host compiler, and is left out of
    ``sources_sha256``. ``resources=False``: ``resources.json`` is left for the caller
    to add (``measured_resources``; the pipeline measures while the extension compiles).
    ``report`` is told each step and its time. ``plan``: the build's
    :class:`~ctcgen.codegen.plan.Plan` (default: made here, reported as its own step).
    ``functions``: build only these (a :func:`~ctcgen.codegen.functions.selection`;
    None: all): the files declare and define only them; ``NAME_sim.c`` is written only
    with a simulator, the firmware example and ``controller/main.cpp`` only with a law
    and forward_dynamics (their plant), as :func:`outputs` says.
    """
    report = report or (lambda text: None)
    if plan is None:
        start = time.perf_counter()
        plan = make_plan(desc, kernels, precision, functions=functions) \
            if precision in PRECISIONS else None
        parts = [] if plan is None else [what for what, made in (
            ("robust constants", plan.robust), ("adaptive defaults", plan.adaptive)) if made]
        report(f"plan: {', '.join([*parts, 'control rate'])} "
               f"({time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    manifest = build_manifest(desc, kernels, precision, formulation, load_options, plan,
                              functions)
    name = desc.name
    report(f"manifest ({time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    written = emitted(kernels, functions)
    code = casadi_source(internal_name(name), written, manifest["real"],
                         f"{manifest['NAME']}_EXPR_ATTR")
    report(f"CasADi C of {len(written)} expression functions: "
           f"{len(code) / 1e6:.1f} MB ({time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    templates = {
        f"{name}.h": "c/kernel.h.j2",
        f"{name}.c": "c/kernel.c.j2",
        f"{name}_sim.c": "loops/sim.c.j2",
        f"{name}.hpp": "cpp/kernel.hpp.j2",
        "controller/main.cpp": "cpp/controller.cpp.j2",
        "__init__.py": "python/package.py.j2",
        "firmware/main.c": "firmware/example.c.j2",
        "firmware/Makefile": "firmware/Makefile.j2",
        "firmware/README.md": "firmware/README.md.j2",
        "firmware/.gitignore": "firmware/gitignore.j2",
        "CMakeLists.txt": "cmake/CMakeLists.txt.j2",
        f"cmake/{name}Config.cmake.in": "cmake/Config.cmake.in.j2",
        f"cmake/{name}.pc.in": "cmake/pc.in.j2",
    }
    extra: dict[str, dict[str, Any]] = {f"{name}.c": {"casadi_code": code,
                                                      "sincos": sincos_context(
                                                          manifest["real"], desc.nq)},
                                        "__init__.py": {"package": name}}
    made = outputs(manifest)
    files = {rel: render(t, {**manifest, "outputs": made, **extra.get(rel, {})})
             for rel, t in templates.items() if made[_output_kind(rel, name)]}
    if desc.expanded is not None:  # xacro's expansion, which the description was read from
        files[expanded_name(name)] = desc.expanded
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


def outputs(manifest: dict[str, Any]) -> dict[str, bool]:
    """Which optional outputs a build writes, by what its functions (the manifest's) are:
    ``sim`` (``NAME_sim.c``: with a simulator), ``example`` (the firmware example and
    ``controller/main.cpp``: with a law it can run, :func:`firmware_laws`, its gains, and
    forward_dynamics for the host plant); ``kernel``: the rest, always."""
    built = {fn["name"] for fn in manifest["functions"]}
    return {"kernel": True, "sim": any(fn["c_file"].endswith("_sim.c")
                                       for fn in manifest["functions"]),
            "example": bool(firmware_laws(manifest))
            and {"forward_dynamics", "default_gains"} <= built}


def firmware_laws(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The manifest's laws the firmware example can be built with: those whose function
    it does not leave out (``KernelFunction.leave_out``: the composite law's update,
    ``NAME_NO_COMPOSITE``). The firmware templates filter ``laws`` the same way."""
    left = {fn["c_name"] for fn in manifest["functions"] if "leave_out" in fn}
    return [law for law in manifest["laws"] if law["function"] not in left]


def _output_kind(rel: str, name: str) -> str:
    """The :func:`outputs` kind of the file ``rel`` of robot ``name``."""
    if rel == f"{name}_sim.c":
        return "sim"
    return "example" if rel.startswith(("firmware/", "controller/")) else "kernel"


def resources_text(manifest: dict[str, Any], files: dict[str, str],
                   targets: Sequence[str] = ()) -> str:
    """The text of ``resources.json`` (:func:`measured_resources`)."""
    return json.dumps(measured_resources(manifest, files, targets), indent=2,
                      sort_keys=True) + "\n"


def unmeasured_resources_text(manifest: dict[str, Any], reason: str) -> str:
    """The text of a ``resources.json`` whose measurement was skipped: no figures, only
    why (``reason``), and ``"skipped": true``."""
    record = {"schema": 1, "name": manifest["name"], "sources_sha256":
              manifest["sources_sha256"], "flags": list(FLAGS), "compiler": None,
              "reason": reason, "skipped": True}
    return json.dumps(record, indent=2, sort_keys=True) + "\n"


def measured_resources(manifest: dict[str, Any], files: dict[str, str],
                       targets: Sequence[str] = ()) -> dict[str, Any]:
    """The content of ``resources.json``: per public function, the worst-case stack and
    code size [bytes] measured with the host compiler, of NAME.c and NAME_sim.c as
    written (each its own translation unit, as in firmware); without a working compiler,
    the reason instead of the figures. Each of ``targets``
    (:data:`~ctcgen.codegen.resources.TARGETS`, e.g. ``cortex-m4``) adds the same figures
    from its cross compiler under ``"targets"``, or the reason it has none (its compiler
    is not installed)."""
    name = manifest["name"]
    units = sorted({fn["c_file"] for fn in manifest["functions"]})
    record: dict[str, Any] = {"schema": 1, "name": name, "sources_sha256":
                              manifest["sources_sha256"], "flags": list(FLAGS)}
    sources = {f: files[f] for f in (f"{name}.h", *units)}
    public = [fn["c_name"] for fn in manifest["functions"]]

    def one(cc: str | None, flags: tuple[str, ...], tried: str) -> dict[str, Any]:
        if cc is None:
            return {"compiler": None, "reason": f"no C compiler found (tried {tried})"}
        found = measure(sources, units, public, flags, cc)
        if found is None:
            return {"compiler": None,
                    "reason": f"{Path(cc).name} could not compile {' and '.join(units)} "
                              "with -fstack-usage -fcallgraph-info=su (gcc >= 10 can)"}
        return found

    out = {**record, **one(compiler(), FLAGS, "$CC, gcc, cc")}
    if targets:
        out["targets"] = {t: {"flags": list(TARGETS[t][1]),
                              **one(target_compiler(t), TARGETS[t][1], TARGETS[t][0])}
                          for t in targets}
    return out


