"""CasADi's generated C, reduced to the expression functions that NAME.c embeds.

For each Function, CasADi's code generator writes an expression function ``casadi_fN(arg,
res, iw, w, mem)``, an entry point named like the Function that forwards to it, and
bookkeeping for callers that load the code at run time: size, name and sparsity queries,
memory checkout, a version query, sparsity patterns, and a ``CASADI_PREFIX`` macro per
internal symbol. NAME.c's wrappers know every size at generation and never pass a NULL
pointer, so :func:`rewrite` keeps, per Function, one ``static`` function named like it
(``NAME_cg_mass_matrix``) that takes ``(arg, res)`` only, and the helpers it calls
(``NAME_casadi_sq``, ...), with the prefix written out. A work array ``w`` (and ``iw``) is
kept only where CasADi's code reads one: its ``_work`` query says so, and the entry
point then holds the array. With ctcgen's options the expression code keeps its values
in local variables and needs none.

The rewriting is done on CasADi's text. Every top-level item of it must be one that is
known (anything else raises :class:`CodegenError` naming the CasADi version, rather than
emitting C that may not compile or may export CasADi's symbols), and the result is checked:
nothing named ``casadi_*`` or ``CASADI_*`` is left. ``tests/codegen/test_casadi_c.py`` runs this
against the installed CasADi; CI (``.ci/run``) also runs it with the oldest CasADi that
pyproject.toml allows.
"""
from __future__ import annotations

import re
from collections.abc import Mapping

import casadi as ca

from ..core.errors import CodegenError

#: The installed CasADi's version (its type stubs do not declare ``__version__``).
CASADI_VERSION: str = getattr(ca, "__version__", "unknown")
MATH_FUNCTIONS = ("sqrt", "sin", "cos", "tan", "exp", "log", "fabs", "asin", "acos", "atan",
                  "atan2", "pow", "floor", "ceil", "fmin", "fmax", "tanh", "sinh", "cosh")

#: The parameters of every expression function and entry point CasADi writes.
_PARAMS = ("const casadi_real** arg", "casadi_real** res", "casadi_int* iw",
           "casadi_real* w", "int mem")
_FUNCTION = re.compile(r"(?P<head>[^\n(]*?)\b(?P<name>\w+)\((?P<params>[^)]*)\)\s*"
                       r"\{(?P<body>.*)\}\s*", re.DOTALL)
_PREFIX = re.compile(r"#ifdef CASADI_CODEGEN_PREFIX\n(?:[ \t]*#define [^\n]*\n)+#else\n"
                     r"[ \t]*#define CASADI_PREFIX\(ID\) (\w+) ## ID\n#endif\n")
_SIGNATURE_COMMENT = re.compile(r"/\* (\w+):\([^\n]*\)->\([^\n]*\) \*/\n")
#: Comments CasADi writes above the parts that are dropped.
_DROPPED_COMMENTS = ("How to prefix internal symbols", "Add prefix to internal symbols",
                     "Configuration this file was compiled with",
                     "This file was automatically generated")
_DROPPED_DIRECTIVES = (re.compile(r"#ifndef casadi_(real|int)\n#define casadi_\1 [^\n]*\n#endif\n"),
                       re.compile(r"#ifdef __cplusplus\nextern \"C\" \{\n#endif\n"),
                       re.compile(r"#ifdef __cplusplus\n\} /\* extern \"C\" \*/\n#endif\n"))


def unsupported(what: str) -> CodegenError:
    return CodegenError(f"unexpected CasADi output ({what}); CasADi {CASADI_VERSION} may "
                        "not be supported (pyproject.toml gives the versions ctcgen is "
                        "tested with)")


def generate(prefix: str, functions: Mapping[str, ca.Function], real: str,
             **options: bool | int | str) -> str:
    """CasADi's C for ``functions`` (internal symbols prefixed ``{prefix}_casadi_``), as
    CasADi writes it; ``options`` add to or override ctcgen's code generator options."""
    opts: dict[str, bool | int | str] = {
        "with_header": False, "with_export": False, "casadi_int": "int", "casadi_real": real,
        "include_math": False, "verbose": False, **options}
    cg = ca.CodeGenerator(f"{prefix}_casadi", opts)
    for f in functions.values():
        cg.add(f)
    return cg.dump()


def casadi_source(prefix: str, functions: Mapping[str, ca.Function], real: str,
                  attribute: str) -> str:
    """The expression code of ``functions`` for NAME.c: CasADi's C, :func:`rewrite`-n."""
    sizes = {f.name(): (f.sz_arg(), f.sz_res()) for f in functions.values()}
    return rewrite(generate(prefix, functions, real), sizes, real, attribute)


def _items(text: str) -> list[str]:
    """The top-level items of CasADi's C, in order: comments, preprocessor directives
    (``#if`` ... ``#endif`` as one), and definitions (to the line that closes their
    braces, or ends in ``;``)."""
    lines = text.splitlines(keepends=True)
    items, i = [], 0
    try:
        while i < len(lines):
            line, j = lines[i], i
            if not line.strip():
                i += 1
                continue
            if line.startswith("/*"):
                while "*/" not in lines[j]:
                    j += 1
            elif line.startswith("#if"):
                depth = 0
                while True:
                    directive = lines[j].lstrip()
                    depth += directive.startswith("#if") - directive.startswith("#endif")
                    if depth == 0:
                        break
                    j += 1
            elif line[0].isspace():
                raise unsupported(f"indented line at top level: {line.strip()[:60]!r}")
            elif not line.startswith("#"):
                depth, opened = 0, False
                while True:
                    depth += lines[j].count("{") - lines[j].count("}")
                    opened = opened or "{" in lines[j]
                    if (opened and depth == 0) or (not opened and lines[j].rstrip().endswith(";")):
                        break
                    j += 1
            items.append("".join(lines[i:j + 1]))
            i = j + 1
    except IndexError:
        raise unsupported(f"unterminated item from {lines[i].strip()[:60]!r}") from None
    return items


def _params(text: str) -> tuple[str, ...]:
    return tuple(re.sub(r"\s+", " ", p).strip() for p in text.split(","))


def _uses(body: str, name: str) -> bool:
    return re.search(rf"\b{name}\b", body) is not None


def rewrite(text: str, functions: Mapping[str, tuple[int, int]], real: str,
            attribute: str) -> str:
    """CasADi's generated C ``text`` reduced to one ``static`` expression function per
    entry of ``functions`` (CasADi Function name -> its sz_arg, sz_res), each called as
    ``name(arg, res)`` and preceded by ``attribute`` (a macro NAME.c defines), plus the
    helpers they call. Raises CodegenError where ``text`` is not as expected."""
    prefix = None
    internal: list[str] = []
    helpers: list[tuple[str, re.Match[str]]] = []
    expressions: dict[str, tuple[str, re.Match[str]]] = {}
    entries: dict[str, str] = {}
    work: dict[str, dict[str, int]] = {}
    comment = ""
    for item in _items(text):
        if item.startswith("/*"):
            sig = _SIGNATURE_COMMENT.fullmatch(item)
            if sig and sig.group(1) in functions:
                comment = item
            elif not any(item.startswith(f"/* {c}") for c in _DROPPED_COMMENTS):
                raise unsupported(f"comment {item.splitlines()[0][:60]!r}")
            continue
        if item.startswith("#"):
            m = _PREFIX.fullmatch(item)
            define = re.fullmatch(r"#define casadi_(\w+) CASADI_PREFIX\(\1\)\n", item)
            if m:
                prefix = m.group(1)
            elif define:
                internal.append(define.group(1))
            elif not any(d.fullmatch(item) for d in _DROPPED_DIRECTIVES):
                raise unsupported(f"directive {item.splitlines()[0][:60]!r}")
            continue
        if re.match(r"static const casadi_int casadi_s\d+\[\d+\] =\s*\{[^}]*\};\n?$", item):
            continue  # a sparsity pattern, read only by the queries dropped below
        f = _FUNCTION.fullmatch(item)
        if f is None:
            raise unsupported(f"definition {item.splitlines()[0][:60]!r}")
        name = f.group("name")
        if name in functions:
            call = re.fullmatch(r"\s*return (casadi_f\d+)\(arg, res, iw, w, mem\);\s*",
                                f.group("body"))
            if call is None or _params(f.group("params")) != _PARAMS:
                raise unsupported(f"entry point {name}")
            entries[name] = call.group(1)
        elif re.fullmatch(r"casadi_f\d+", name):
            if _params(f.group("params")) != _PARAMS or not comment:
                raise unsupported(f"expression function {name}")
            expressions[name] = (comment, f)
        elif name.startswith("casadi_"):
            helpers.append((name, f))
        elif any(name.startswith(e + "_") for e in functions):
            # the run-time queries of an entry point (sizes, names, sparsity, memory)
            if name.endswith("_work") and name[:-5] in functions:
                work[name[:-5]] = {k: int(v) for k, v in re.findall(
                    r"\*sz_(arg|res|iw|w) = (\d+);", f.group("body"))}
        elif not re.fullmatch(r"\w+_casadi_(?:version|int_size|real_size)", name):
            raise unsupported(f"function {name}")
        comment = ""
    if prefix is None:
        raise unsupported("no CASADI_PREFIX definition")
    if sorted(entries) != sorted(functions):
        raise unsupported(f"entry points {sorted(entries)}, expected {sorted(functions)}")

    rename = {f"casadi_{x}": prefix + x for x in internal}

    def resolved(code: str) -> str:
        """``code`` with the prefix macros written out: casadi_sq -> NAME_casadi_sq."""
        def one(m: re.Match[str]) -> str:
            if re.fullmatch(r"casadi_[fs]\d+", m.group(0)):
                raise unsupported(f"{m.group(0)} read by the expression code")
            return rename[m.group(0)]
        return re.sub(r"\bcasadi_\w+\b", lambda m: one(m) if m.group(0) in rename
                      else m.group(0), code)

    out = []
    for name, f in helpers:
        if name.removeprefix("casadi_") not in internal:
            raise unsupported(f"helper {name} without a prefix macro")
        out.append("static " + resolved(f.group(0)).strip() + "\n")
    for entry in functions:
        sizes = work.get(entry)
        if sizes is None or set(sizes) != {"arg", "res", "iw", "w"}:
            raise unsupported(f"no work sizes for {entry}")
        if (sizes["arg"], sizes["res"]) != tuple(functions[entry]):
            raise unsupported(f"{entry} takes {sizes['arg']} arguments and {sizes['res']} "
                              f"results, its Function {tuple(functions[entry])}")
        fn = entries[entry]
        if fn not in expressions:
            raise unsupported(f"{entry} calls {fn}, which is not defined")
        comment, f = expressions[fn]
        body = _without_null_checks(f.group("body"))
        if _uses(body, "mem"):
            raise unsupported(f"{entry} reads its memory argument")
        params = ["const casadi_real** arg", "casadi_real** res"]
        for p, decl in (("iw", "casadi_int* iw"), ("w", "casadi_real* w")):
            if sizes[p] > 0:
                params.append(decl)
            elif _uses(body, p):
                raise unsupported(f"{entry} reads {p}, which its work query sizes 0")
        end = body.rfind("\n  return 0;")
        if end < 0:
            raise unsupported(f"{entry} does not end in return 0")
        unused = "".join(f"  (void){p}; /* {why} */\n" for p, why in (
            ("arg", "no input is read: the result is a constant"), ("res", "no output"))
            if not _uses(body, p))
        body = body[:end + 1] + unused + body[end + 1:]
        direct = len(params) == 2  # no work arrays: the expression function is the entry
        own = entry if direct else prefix + fn.removeprefix("casadi_")
        out.append(comment + f"{attribute} static int {own}({', '.join(params)}) {{"
                   + resolved(body).rstrip() + "\n}\n")
        if not direct:
            arrays = "".join(f"  {t} {p}[{sizes[p]}];\n" for p, t in
                             (("iw", "casadi_int"), ("w", "casadi_real")) if sizes[p] > 0)
            passed = ", ".join(["arg", "res", *(p for p in ("iw", "w") if sizes[p] > 0)])
            out.append(f"static int {entry}(const casadi_real** arg, casadi_real** res) {{\n"
                       f"{arrays}  return {own}({passed});\n}}\n")
    code = "\n".join(out)
    code = re.sub(r"\bcasadi_real\b", real, code)
    code = re.sub(r"\bcasadi_int\b", "int", code)
    if real == "float":
        code = _to_float(code)
    left = sorted(set(re.findall(r"\b(?:casadi|CASADI)_\w+", code)))
    if left:
        raise unsupported(f"{', '.join(left[:5])} left")
    return code


def _without_null_checks(body: str) -> str:
    """CasADi guards every read of an argument and write of a result against NULL; ours
    are never NULL, so those are dead branches on the hot path."""
    body = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", body)
    body = re.sub(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)", r"\2", body)
    if re.search(r"arg\[\d+\]\?|res\[\d+\]!=0", body):
        raise unsupported("NULL checks left")
    return body


def _to_float(text: str) -> str:
    """Single precision: the ``f`` math functions and ``f``-suffixed literals, so that
    nothing is promoted to double."""
    funcs = "|".join(MATH_FUNCTIONS)
    text = re.sub(rf"(?<![\w.])({funcs})\(", r"\1f(", text)
    literal = r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])"
    return re.sub(literal, r"\1f", text)
