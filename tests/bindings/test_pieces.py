"""ctcgen.bindings.pieces: a large expression function rewritten for the extension's compile
(long-lived values through a volatile work array, the function cut into pieces that are
translation units of their own, compiler barriers between its stores) keeps every statement
in order and every number bit for bit."""
from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctcgen.bindings import build as ext_build
from ctcgen.bindings import pieces

from helpers import ROOT, numbers_only_cflags, recompiled

#: A function as NAME.c holds it (emit's attribute, CasADi's locals and statements).
SMALL = """/* t_cg_f:(x[2])->(y[3]) */
T_EXPR_ATTR static int t_cg_f(const double** arg, double** res) {
  double a0, a1, a2, a3;
  a0=arg[0][0];
  a1=arg[0][1];
  a2=(a0*a1);
  a3=t_casadi_sq(a2);
  res[0][0]=a3;
  a3=(a3+a0);
  a2=(a2-a1);
  res[0][1]=a2;
  a0=(a0*a3);
  res[0][2]=a0;
  return 0;
}
"""


def _statements(text: str) -> list[str]:
    return re.findall(r"^  (?:a\d+|res\[\d+\]\[\d+\])=\(?[^w\n][^\n]*;$", text, re.MULTILINE)


def test_pieces_keep_every_statement_in_order_and_pass_live_values_through_w() -> None:
    r = pieces.rewrite(SMALL, size=4, distance=1)  # 10 statements: 3 pieces
    assert r is not None and r.pieces == ("t_cg_f_piece1", "t_cg_f_piece2", "t_cg_f_piece3")
    assert _statements("".join(r.definitions)) == _statements(SMALL)
    assert r.function.startswith("/* t_cg_f:(x[2])->(y[3]) */\nT_EXPR_ATTR int t_cg_f(")
    assert "volatile double w[" in r.function and "return t_cg_f_piece3(arg, res, w);" in r.function
    for d in r.definitions:
        assert "(const double** arg, double** res, volatile double* w) {" in d
    # a value read in a later piece is stored where it is computed and loaded where read
    joined = "".join(r.definitions)
    for line in ("w[", "=w["):
        assert line in joined
    # nothing to do: no value read far away, one piece
    assert pieces.rewrite(SMALL, size=100, distance=100) is None
    # a function kept whole, its far reads through w
    whole = pieces.rewrite(SMALL, size=100, distance=1)
    assert whole is not None and whole.pieces == () and "static" not in whole.function
    assert _statements(whole.function) == _statements(SMALL)
    # a barrier after every second store of a function, counted afresh in each
    fenced = pieces.with_barriers(SMALL + SMALL, "B()", every=2)
    assert fenced.count("  res[0][1]=a2;\n  B();\n") == 2
    assert fenced.count("B()") == 2 and fenced.replace("  B();\n", "") == SMALL + SMALL
    # not as CasADi writes it: compiled as it is
    assert pieces.rewrite(SMALL.replace("  a2=(a0*a1);", "  if (a0) a2=a1;")) is None
    assert pieces.rewrite(SMALL.replace("a0=arg[0][0];", "a1=arg[0][0];"), 3, 1) is None


def test_forced_pieces_give_the_same_numbers_bitwise(built, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """With every expression function of arm3 compiled once (the clone threshold at 0) in a
    unit of its own, values read more than 5 statements on through w and pieces of 300
    statements, the extension (at -O0: the same IEEE operations in the same order at any
    -O) gives the default build's outputs bit for bit, every array function of the table."""
    from ctcgen.codegen.functions import TABLE
    from ctcgen.commands.verify import sample_states
    from ctcgen.control.gains import Robust
    from ctcgen.description import load_description

    k = built("arm3")  # the default: every function whole, in clones
    manifest = json.loads((Path(k.out_dir) / "manifest.json").read_text())
    monkeypatch.setattr(ext_build, "CLONE_MAX_OPERATIONS", 0)
    monkeypatch.setattr(ext_build, "SPLIT_MIN_OPERATIONS", 0)
    monkeypatch.setattr(pieces, "PIECE_OPERATIONS", 300)
    monkeypatch.setattr(pieces, "SPILL_DISTANCE", 5)
    monkeypatch.setattr(pieces, "BARRIER_STORES", 3)
    units = ext_build.split_sources(manifest, (Path(k.out_dir) / "arm3.c").read_text())
    cut = {m for text in units.values() for m in re.findall(r"\bint (arm3_cg_\w+)_piece1\(",
                                                              text)}
    assert len(cut) >= 5, cut  # the larger functions are cut
    assert sum(text.count("  ARM3_MEMORY_BARRIER();") for text in units.values()) > 20
    # a function's units (the driver and its pieces) compile as strictly as NAME.c does
    src = tmp_path / "units"
    src.mkdir()
    for rel, text in units.items():
        (src / rel).write_text(text)
    fn = min(cut)
    for rel, text in units.items():
        if rel.endswith(".inc") and f" {fn}_piece" in text:
            unit = src / rel.replace("_part_", "_ext_").replace(".inc", ".c")
            subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wshadow",
                            "-Wconversion", "-Werror", "-fsyntax-only", "-I", str(k.out_dir),
                            str(unit)], check=True, capture_output=True)
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("arm3"))
    split = recompiled(k, tmp_path / "arm3")
    s = sample_states(load_description(ROOT / "examples" / "arm3.yaml"), 16, seed=3)
    g = k.gains_from_settling_time(np.linspace(0.5, 2.0, k.nq))
    structs = {"gains": g, "robust": Robust(0.25, 2.0, 0.5, 0.125, 0.3)}  # every branch
    names = {f["name"] for f in manifest["functions"]}
    checked = 0
    for fn in TABLE:
        if fn.python != "array" or fn.name not in names:
            continue
        args = [structs.get(a.shape, s.get(a.name)) for a in fn.inputs]
        if any(a is None for a in args):
            continue
        want, got = getattr(k, fn.name)(*args), getattr(split, fn.name)(*args)
        for w, v in zip(want if isinstance(want, tuple) else (want,),
                        got if isinstance(got, tuple) else (got,), strict=True):
            np.testing.assert_array_equal(np.asarray(v), np.asarray(w), fn.name)
        checked += 1
    assert checked >= 10
