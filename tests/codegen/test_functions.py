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


# --------------------------------------------------------------------------- build --functions


def test_a_selection_brings_what_it_needs_in_table_order() -> None:
    from ctcgen.codegen.functions import BY_NAME, closure, needs, roots, selection

    assert selection(None) is None
    assert selection(["computed_torque", "forward_dynamics"]) == (
        "forward_dynamics", "computed_torque", "gains_from_settling_time", "default_gains")
    # forward_dynamics_derivatives is one expression of its own (M's factor, qdd and the
    # inverse dynamics' derivatives in one graph): it needs no other function
    assert selection(["forward_dynamics_derivatives"]) == ("forward_dynamics_derivatives",)
    # the robust constants are sampled with the regressor (the law evaluates M and h of
    # its own, not forward_dynamics'); the adaptive law's defaults from M and the
    # Slotine-Li base regressor; the simulators need the plant and the default law
    robust = set(selection(["robust_torque"]))
    assert {"regressor", "robust_default"} <= robust and "forward_dynamics" not in robust
    # default_gains' struct is an output, filled by gains_from_settling_time's code
    assert selection(["default_gains"]) == ("gains_from_settling_time", "default_gains")
    assert {"mass_matrix", "base_regressor_sl", "default_adaptive"} <= \
        set(selection(["adaptive_torque"]))
    assert {"forward_dynamics", "mass_matrix", "computed_torque"} <= set(selection(["simulate"]))
    for fn in TABLE:  # closed: whatever a function needs is in its closure, and only once
        c = closure([fn.name])
        assert len(set(c)) == len(c) and all(set(needs(BY_NAME[n])) <= set(c) for n in c)
        assert roots(c) == (fn.name,)
    assert selection([fn.name for fn in TABLE]) == tuple(fn.name for fn in TABLE)


def test_an_unknown_function_is_one_line_with_the_closest_name() -> None:
    from ctcgen.codegen.functions import selection
    from ctcgen.core.errors import UsageError

    with pytest.raises(UsageError) as info:
        selection(["computed_torque", "forward_dynamic"])
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith("--functions: 'forward_dynamic' is not a generated function; did "
                           "you mean 'forward_dynamics'? choose from inverse_dynamics, ")
    assert text.endswith(", ".join(fn.name for fn in TABLE))
    with pytest.raises(UsageError, match=r"^build\.functions: no function named; choose"):
        selection([], "build.functions")


def _declared(header: str, name: str) -> list[str]:
    return re.findall(rf"^int {name}_(\w+)\(", header, flags=re.MULTILINE)


@pytest.mark.parametrize("functions", [("gravity_vector",), ("simulate",),
                                       ("simulate_adaptive",), ("simulate_composite",),
                                       ("composite_update", "forward_dynamics",
                                        "default_gains"),
                                       ("forward_dynamics_derivatives", "robust_torque")])
def test_a_subset_declares_only_its_functions_and_compiles_clean(
        tmp_path: Path, functions: tuple[str, ...]) -> None:
    """The header declares the selection (with what it needs) and nothing else, NAME.c
    (and NAME_sim.c, written only with a simulator) compile with -Wall -Wextra -Werror
    -pedantic: no unused helper of a function left out."""
    from ctcgen.codegen.functions import selection

    from helpers import build_example, require_tool

    require_tool("gcc")
    out = build_example("pendulum", tmp_path / "out", compile=False, resources=False,
                        functions=functions)
    chosen = selection(functions)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["options"]["functions"] == list(chosen)
    assert [f["name"] for f in manifest["functions"]] == list(chosen)
    header = (out / "pendulum.h").read_text()
    assert _declared(header, "pendulum") == list(chosen)
    assert ("#define PENDULUM_ROBUST_DEFAULT" in header) == ("robust_default" in chosen)
    assert ("pendulum_adaptive_t;" in header) == ("default_adaptive" in chosen)
    sim = any(f.startswith("simulate") for f in chosen)
    assert (out / "pendulum_sim.c").is_file() == sim
    if functions[0] == "composite_update":  # a law, but none the firmware example runs
        assert [law["name"] for law in manifest["laws"]] == ["composite"]
        assert not (out / "firmware").exists()
    for unit in ["pendulum.c"] + (["pendulum_sim.c"] if sim else []):
        subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
                        unit, "-o", str(tmp_path / (unit + ".o"))], cwd=out, check=True)


def test_a_build_of_the_law_alone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``build --functions computed_torque,forward_dynamics``: the kernel has those (and
    the gains), bit for bit the numbers of the whole build, verify checks only them (against
    the numeric Newton-Euler model), a method left out says how to build it, simulate
    refuses without its loop, and the firmware example, C++ header and controller build
    with -Werror."""
    import numpy as np

    import ctcgen
    from ctcgen.core.errors import UsageError
    from ctcgen.description.loader import load_description

    from helpers import build_functions, require_tool, run_cli

    code, err = run_cli(capsys, "build", str(ROOT / "examples" / "pendulum.yaml"), "-o",
                        str(tmp_path / "bad"), "--functions", "computed_torqe")
    assert code == 2 and "did you mean 'computed_torque'?" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "bad").exists()

    os.environ["CTCGEN_CFLAGS"] = numbers_only_cflags("pendulum")
    try:
        k = build_functions("pendulum", tmp_path / "out", "computed_torque", "forward_dynamics")
        full = build_functions("pendulum", tmp_path / "full", *[fn.name for fn in TABLE])
    finally:
        del os.environ["CTCGEN_CFLAGS"]
    rng = np.random.default_rng(3)
    q, qd, u = (rng.uniform(-2, 2, (16, 1)) for _ in range(3))
    assert np.array_equal(k.forward_dynamics(q, qd, u), full.forward_dynamics(q, qd, u))
    g = k.default_gains()
    assert np.array_equal(k.computed_torque(g, q, qd, u, u, u),
                          full.computed_torque(full.default_gains(), q, qd, u, u, u))
    assert not hasattr(k, "mass_matrix") and hasattr(full, "mass_matrix")
    with pytest.raises(AttributeError, match=r"^mass_matrix: not built: rebuild with "
                       r"--functions forward_dynamics,computed_torque,mass_matrix$"):
        k.mass_matrix(q)
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    report = ctcgen.verify(k, desc, n=64)
    assert report.ok and list(report.errors) == ["forward_dynamics", "computed_torque",
                                                 "gains_from_settling_time", "default_gains"]
    assert max(report.errors.values()) <= RTOL
    with pytest.raises(UsageError, match=r"has no simulate \(built with --functions "
                       r"forward_dynamics,computed_torque\).*rebuild with --functions "
                       r"simulate$"):  # which brings the law and the plant
        ctcgen.simulate(k)
    os.environ["CTCGEN_CFLAGS"] = numbers_only_cflags("pendulum")  # the build's: up to date
    try:
        code, err = run_cli(capsys, "simulate", str(ROOT / "examples" / "pendulum.yaml"),
                            "-o", str(k.out_dir), "--law", "robust", "-q")
    finally:
        del os.environ["CTCGEN_CFLAGS"]
    assert code == 2 and err.splitlines() == [
        f"ctcgen: error: simulate: {k.out_dir} has no simulate and no robust_torque (built "
        "with --functions forward_dynamics,computed_torque); the robust law's run needs them: "
        "rebuild with --functions simulate,robust_torque"]
    out = Path(k.out_dir)
    assert not (out / "pendulum_sim.c").exists()
    require_tool("make", "g++")
    flags = "-std=c99 -O2 -Wall -Wextra -Werror -Wpedantic -Wshadow -Wconversion"
    host = subprocess.run(["make", "host", f"CFLAGS={flags}"], cwd=out / "firmware",
                          capture_output=True, text=True)
    assert host.returncode == 0, host.stdout + host.stderr
    for cpp in ("controller/main.cpp",):
        subprocess.run(["g++", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-I.", "-c", cpp,
                        "-o", str(tmp_path / "main.o")], cwd=out, check=True)


def test_an_overlay_chooses_the_functions(tmp_path: Path) -> None:
    import ctcgen
    from ctcgen.core.errors import DescriptionError, UsageError

    overlay = tmp_path / "o.yaml"
    overlay.write_text("controller: {settling_time: 0.5}\nbuild:\n  functions: [gravity_vectr]\n")
    with pytest.raises(UsageError, match=rf"^{re.escape(str(overlay))}:3:14: build.functions: "
                       r"'gravity_vectr' is not a generated function; did you mean "
                       r"'gravity_vector'\?"):
        ctcgen.build(ROOT / "examples" / "pendulum.yaml", tmp_path / "out", compile=False,
                     overlay=overlay)
    overlay.write_text("build: {functions: gravity_vector}\n")
    with pytest.raises(DescriptionError, match=r"o.yaml:1:20: build.functions: expected a "
                       r"list of function names, got a scalar"):
        ctcgen.build(ROOT / "examples" / "pendulum.yaml", tmp_path / "out", compile=False,
                     overlay=overlay)
    overlay.write_text("build: {functions: [gravity_vector]}\n")
    r = ctcgen.build(ROOT / "examples" / "pendulum.yaml", tmp_path / "out", compile=False,
                     overlay=overlay, resources=False)
    assert r.manifest["options"]["functions"] == ["gravity_vector"]
    assert [f["name"] for f in r.manifest["functions"]] == ["gravity_vector"]
