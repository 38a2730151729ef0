"""The rewriting of CasADi's generated C (ctcgen.codegen.casadi_c) against the CasADi installed.

CI runs this file a second time with the oldest CasADi that pyproject.toml allows
(``.ci/casadi-oldest``), in a virtual environment that holds only CasADi, pytest and
ctcgen without its other dependencies: these tests import nothing but ``ctcgen.codegen.casadi_c``
and ``ctcgen.core.errors``, and build their Functions with CasADi alone.
"""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import pytest

from ctcgen.codegen.casadi_c import generate, rewrite
from ctcgen.core.errors import CodegenError

from helpers import require_tool

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]


def functions() -> dict[str, ca.Function]:
    """Functions shaped like ctcgen's kernels: a trig input, helpers (sq, sign), a sparse
    and a constant output, two outputs, an input that is not read."""
    q, qd, trig = ca.SX.sym("q", 3), ca.SX.sym("qd", 3), ca.SX.sym("trig", 6)
    m = ca.reshape(ca.vertcat(q * trig[0:3], ca.sign(q), q ** 2), 3, 3)
    return {
        "mass_matrix": ca.Function("t_cg_mass_matrix", [q, trig], [m + m.T],
                                   ["q", "trig"], ["M"]),
        "mass_and_bias": ca.Function("t_cg_mass_and_bias", [q, qd],
                                     [ca.DM.eye(3) * 2.5, ca.sign(qd) + q * qd[0]],
                                     ["q", "qd"], ["L", "h"]),
        "gravity_vector": ca.Function("t_cg_gravity_vector", [q], [ca.DM([1.0, -2.0, 3.5])],
                                      ["q"], ["G"]),
    }


def sizes(fs: dict[str, ca.Function]) -> dict[str, tuple[int, int]]:
    return {f.name(): (f.sz_arg(), f.sz_res()) for f in fs.values()}


def rewritten(real: str = "double", **options: bool | int | str) -> str:
    fs = functions()
    return rewrite(generate("t", fs, real, **options), sizes(fs), real, "T_EXPR_ATTR")


#: A test harness around the rewritten code: exported entry points for ctypes.
HARNESS = """#include <math.h>
#define T_EXPR_ATTR
{code}
{exports}
"""


def evaluate_compiled(code: str, tmp_path: Path, real: str = "double",
                      extra: tuple[str, ...] = ()) -> dict[str, list[list[float]]]:
    """Compile ``code`` strictly into a shared library and evaluate every function at one
    input, as ctypes sees it; returns per Function name its outputs (dense, as stored)."""
    cc = shutil.which("gcc") or shutil.which("cc") or shutil.which("clang")
    if cc is None:
        require_tool("gcc")
    fs = functions()
    exports = "\n".join(f"int call_{f.name()}(const {real}** a, {real}** r) "
                        f"{{ return {f.name()}(a, r); }}" for f in fs.values())
    src = tmp_path / "t.c"
    src.write_text(HARNESS.format(code=code, exports=exports))
    lib = tmp_path / "t.so"
    proc = subprocess.run([cc, *STRICT, *extra, "-O1", "-fPIC", "-shared", str(src), "-o",
                           str(lib), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    dll = ctypes.CDLL(str(lib))
    ctype = ctypes.c_double if real == "double" else ctypes.c_float
    got = {}
    for f in fs.values():
        ins = [(ctype * f.nnz_in(i))(*[0.3 + 0.1 * i + 0.2 * k for k in range(f.nnz_in(i))])
               for i in range(f.n_in())]
        outs = [(ctype * f.nnz_out(i))() for i in range(f.n_out())]
        arg = (ctypes.POINTER(ctype) * f.n_in())(*[ctypes.cast(a, ctypes.POINTER(ctype))
                                                    for a in ins])
        res = (ctypes.POINTER(ctype) * f.n_out())(*[ctypes.cast(r, ctypes.POINTER(ctype))
                                                     for r in outs])
        assert getattr(dll, f"call_{f.name()}")(arg, res) == 0
        got[f.name()] = [list(r) for r in outs]
    return got


def expected() -> dict[str, list[list[float]]]:
    """CasADi's own evaluation at the inputs evaluate_compiled uses (nonzeros, as stored)."""
    out = {}
    for f in functions().values():
        ins = [ca.DM([0.3 + 0.1 * i + 0.2 * k for k in range(f.nnz_in(i))])
               for i in range(f.n_in())]
        out[f.name()] = [list(ca.DM(r).nonzeros()) for r in f.call(ins)]
    return out


def test_rewrite_leaves_one_static_function_per_kernel() -> None:
    """For the CasADi installed: per Function one static `name(arg, res)` with the
    attribute macro, helpers static and prefixed, and nothing else of CasADi's (no
    prefix macros, sparsity patterns, queries, work arrays or memory argument)."""
    code = rewritten()
    defined = re.findall(r"^(.*?)\b(\w+)\(([^)]*)\) \{", code, re.MULTILINE)
    expressions = [(head, name, params) for head, name, params in defined
                   if name.startswith("t_cg_")]
    assert [n for _, n, _ in expressions] == [f.name() for f in functions().values()]
    for head, _, params in expressions:
        assert head == "T_EXPR_ATTR static int "
        assert params == "const double** arg, double** res"
    helpers = [(head, name) for head, name, _ in defined if not name.startswith("t_cg_")]
    assert helpers and all(h.startswith("static double ") and n.startswith("t_casadi_")
                           for h, n in helpers), helpers
    assert not re.search(r"\b(?:casadi|CASADI)_\w+|\biw\b|\bw\b|\bmem\b|#", code)
    assert "arg[0]?" not in code and "!=0" not in code  # NULL checks dropped
    # the constant's function reads no input and says so (no unused-parameter warning)
    constant = code.split("t_cg_gravity_vector(")[1]
    assert "(void)arg;" in constant and "arg[" not in constant


def test_rewritten_code_compiles_strictly_and_computes_what_casadi_does(tmp_path) -> None:
    got = evaluate_compiled(rewritten(), tmp_path)
    want = expected()
    assert got == want  # same IEEE operations: equal, not close


def test_a_work_array_is_kept_where_casadi_reads_one(tmp_path) -> None:
    """With avoid_stack, CasADi's expression code keeps its values in w: the work query
    sizes it, and the entry point holds that array and passes it on."""
    code = rewritten(avoid_stack=True)
    assert re.search(r"T_EXPR_ATTR static int t_casadi_f0\(const double\*\* arg, "
                     r"double\*\* res, double\* w\)", code)
    entry = re.search(r"static int t_cg_mass_matrix\(const double\*\* arg, double\*\* res\) "
                      r"\{\n  double w\[(\d+)\];\n  return t_casadi_f0\(arg, res, w\);\n\}",
                      code)
    assert entry and int(entry.group(1)) == functions()["mass_matrix"].sz_w()  # CasADi's size
    assert evaluate_compiled(code, tmp_path) == expected()


def test_float_rewrite_promotes_nothing(tmp_path) -> None:
    code = rewritten("float")
    assert "double" not in code and re.search(r"\d\.\d*e[+-]\d+f", code)
    got = evaluate_compiled(code, tmp_path, "float", ("-Wdouble-promotion",))
    for name, outs in expected().items():
        for g, w in zip(got[name], outs):
            assert g == pytest.approx(w, rel=1e-6), name


def _raw() -> tuple[str, dict[str, tuple[int, int]]]:
    fs = functions()
    return generate("t", fs, "double"), sizes(fs)


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace("int t_cg_mass_matrix_checkout(void)", "int mystery(void)", 1)
     if "t_cg_mass_matrix_checkout" in t else t + "\nint mystery(void) {\n  return 0;\n}\n",
     "function mystery"),
    (lambda t: re.sub(r"#else\n  #define CASADI_PREFIX\(ID\) \w+ ## ID\n", "#else\n", t),
     "directive"),
    (lambda t: t.replace("return 0;\n}", "return mem;\n}", 1), "reads its memory argument"),
    (lambda t: t.replace("return 0;\n}", "w[0]=1.;\n  return 0;\n}", 1),
     "reads w, which its work query sizes 0"),
    (lambda t: re.sub(r"(res\[0\]\[0\]=)", r"if (res[0]) \1", t, count=1), "NULL checks left"),
    (lambda t: t + "\n#pragma once\n", "directive"),
    (lambda t: t + "\n/* something new */\n", "comment"),
    (lambda t: t.replace("*sz_arg = 2;", "*sz_arg = 3;", 1), "takes 3 arguments"),
    (lambda t: re.sub(r"^int t_cg_gravity_vector\(.*?\n\}\n", "", t, count=1,
                      flags=re.MULTILINE | re.DOTALL), "entry points"),
    (lambda t: t.replace("static const casadi_int", "static const long long", 1),
     "definition"),
])
def test_unexpected_casadi_output_raises(change, message: str) -> None:
    """Whatever part of CasADi's text the rewriting does not know stops the build with
    a CodegenError naming the CasADi version, instead of C that may be wrong."""
    text, fs = _raw()
    changed = change(text)
    assert changed != text, "the test's change does not apply to this CasADi's output"
    with pytest.raises(CodegenError, match=rf"unexpected CasADi output \(.*{re.escape(message)}"
                                           rf".*\); CasADi {re.escape(ca.__version__)} may not "
                                           "be supported"):
        rewrite(changed, fs, "double", "T_EXPR_ATTR")


def test_unchanged_output_does_not_raise() -> None:
    text, fs = _raw()
    assert rewrite(text, fs, "double", "T_EXPR_ATTR")
