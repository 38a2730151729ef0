"""The kernel table (ctcgen.codegen.functions): every derived artefact follows it, and a new
function is one entry (header, cdef, batch wrapper, manifest, Kernel method, verify)."""
from __future__ import annotations

import inspect
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ctcgen.bindings.kernel import Kernel, KernelError
from ctcgen.codegen.functions import ERROR_MESSAGES, INTEGRATORS, RETURN_CODES, TABLE, Arg
from ctcgen.commands.verify import FUNCTIONS

from helpers import EXAMPLES, ROOT, RTOL, numbers_only_cflags


def test_header_and_manifest_follow_the_table() -> None:
    """generated/NAME: the header declares the table's functions in its order, with its
    return codes and integrator ids; the manifest lists the same functions."""
    for name in EXAMPLES:
        header = (ROOT / "generated" / name / f"{name}.h").read_text()
        manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        declared = re.findall(rf"^int {name}_(\w+)\(", header, flags=re.MULTILINE)
        assert declared == [fn.name for fn in TABLE]
        assert [f["name"] for f in manifest["functions"]] == [fn.name for fn in TABLE]
        NAME = name.upper()
        for c in RETURN_CODES:
            assert f"#define {NAME}_{c.name} {c.value}\n" in header
        for i in INTEGRATORS:
            assert f"#define {NAME}_{i.macro} {i.value}\n" in header


def test_kernel_methods_and_verify_rows_follow_the_table() -> None:
    for fn in TABLE:
        assert callable(getattr(Kernel, fn.name)), fn.name
        if fn.python == "array":
            params = list(inspect.signature(getattr(Kernel, fn.name)).parameters)
            assert params == ["self"] + [a.python_name for a in fn.inputs]
    assert FUNCTIONS == tuple(fn.name for fn in TABLE if fn.verify)


def test_error_messages_come_from_the_return_codes() -> None:
    for c in RETURN_CODES[1:]:
        assert str(KernelError("f", c.value)) == f"f: {c.message}"
    assert ERROR_MESSAGES[2].startswith("invalid argument")


def test_table_rules_are_checked() -> None:
    with pytest.raises(ValueError, match="dims"):
        Arg("Y", "out", "vector", "a regressor", dims=("nq", "nq"))
    with pytest.raises(ValueError, match="unknown size"):
        Arg("Y", "out", "matrix", "a regressor", dims=("nq", "np_not_declared"))


NEW_FUNCTION = r'''
import sys
import numpy as np
import ctcgen.codegen.functions as F

# One new entry: the gravity efforts doubled, with its own reference.
extra = F.KernelFunction(
    "double_gravity", "Twice the gravity efforts, 2 G(q) (a test of the table).",
    (F.Arg("q", "in", "vector", "joint positions [{q_unit}]"),
     F.Arg("G2", "out", "vector", "twice the gravity efforts [{u_unit}]")),
    "{NAME}_OK, or {NAME}_ERR_ARGUMENT for a NULL pointer",
    expression=F.Expression("double_gravity", ("q",), (("G2", "vector"),),
                            lambda f, x: (2 * f.gravity_vector(x["q"]),)),
    reference=lambda ref, x: 2 * ref.gravity_vector(x["q"]),
    roundoff=lambda s: s.m * s.g)
F.TABLE = F.TABLE + (extra,)
F.BY_NAME, F.EXPRESSIONS, F.SIGNATURES = F.derived(F.TABLE)

import ctcgen
from ctcgen.commands.verify import verify

out = sys.argv[2]
ctcgen.build(sys.argv[1], out, force=True, resources=False)
k = ctcgen.load(out)
q = np.array([0.3, -0.4, 0.5])[:k.nq]
assert np.allclose(k.double_gravity(q), 2 * k.gravity_vector(q), rtol=1e-15, atol=0)
batch = k.double_gravity(np.tile(q, (4, 1)))
assert batch.shape == (4, k.nq)
report = verify(k, ctcgen.load_description(sys.argv[1]), n=50)
assert "double_gravity" in report.errors and report.ok, report.lines()
header = open(f"{out}/{k.name}.h").read()
assert f"int {k.name}_double_gravity(" in header
print("ok", report.errors["double_gravity"])
'''


@pytest.mark.slow
def test_a_new_function_is_one_table_entry(tmp_path: Path) -> None:
    """Adding an entry to TABLE (in a fresh interpreter, before anything else reads it)
    gives the C function, its batch wrapper, the Kernel method and its verify row. The
    build compiles at numbers_only_cflags and measures no resources.json (the test reads
    numbers and the header; the default flags are conftest's ``built``)."""
    env = {**os.environ, "CTCGEN_CFLAGS": numbers_only_cflags("arm3")}
    proc = subprocess.run([sys.executable, "-c", NEW_FUNCTION,
                           str(ROOT / "examples" / "arm3.yaml"), str(tmp_path / "arm3")],
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    word, error = proc.stdout.split()
    assert word == "ok" and 0 <= float(error) <= RTOL  # verify's error of the new row
