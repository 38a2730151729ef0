"""What the stages import: loading a description needs neither SymPy nor CasADi."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from helpers import ROOT


@pytest.mark.parametrize("path", ["examples/rrbot.urdf", "examples/arm3.yaml"])
def test_loading_a_description_imports_neither_sympy_nor_casadi(path: str) -> None:
    """In a fresh interpreter: ``ctcgen.load_description`` of a URDF and of a YAML file
    (validation included, which computes the gains' settling constant) leaves SymPy and
    CasADi unimported, and so does ``ctcgen.description``, which re-exports it."""
    code = textwrap.dedent(f"""
        import sys
        import ctcgen
        desc = ctcgen.load_description({path!r})
        import ctcgen.description
        assert ctcgen.description.load_description({path!r}) == desc
        print(desc.nq, sorted(m for m in ("sympy", "casadi") if m in sys.modules))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    nq, heavy = proc.stdout.split(" ", 1)
    assert int(nq) > 0
    assert heavy.strip() == "[]", f"loading {path} imported {heavy.strip()}"
