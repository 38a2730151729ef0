"""Robustness: property-based trees and mutations, output safety under interruption and
concurrency, and run-time behaviour on NaN, inf and badly shaped input."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import ctcgen
from ctcgen.bindings.kernel import KernelError, load_kernel
from ctcgen.commands.verify import Reference, relative_error, roundoff, sample_states
from ctcgen.core.errors import DescriptionError
from ctcgen.description import parse_description
from ctcgen.model.dynamics import derive
from ctcgen.model.reference import NumericReference
from ctcgen.pipeline.stages import build_description

from helpers import (
    CPU_GUARD_S,
    ROOT,
    build_functions,
    cpu_seconds,
    numbers_only_cflags,
    require,
)

LINE = __import__("re").compile(r"^[^:]+:\d+:\d+: \S.*: .+")

# --------------------------------------------------------------------------- random trees


@st.composite
def trees(draw, max_joints: int = 6):
    """YAML of a random valid tree: random parents, axes, origins, inertias, joint types."""
    n = draw(st.integers(1, max_joints))
    real = st.floats(-0.5, 0.5, allow_nan=False).map(lambda x: round(x, 3))
    lines = ["name: random_tree", "links:"]
    for i in range(n):
        principal = [draw(st.floats(0.01, 0.1)) for _ in range(2)]
        third = draw(st.floats(abs(principal[0] - principal[1]) + 1e-3,
                               principal[0] + principal[1]))  # triangle inequality holds
        lines += [f"  - name: l{i}", f"    mass: {draw(st.floats(0.1, 3.0)):.4f}",
                  f"    com: [{draw(real)}, {draw(real)}, {draw(real)}]",
                  f"    inertia: {{ixx: {principal[0]:.5f}, iyy: {principal[1]:.5f}, "
                  f"izz: {third:.5f}, ixy: {draw(st.floats(-1e-3, 1e-3)):.6f}}}"]
    lines.append("joints:")
    for i in range(n):
        parent = "world" if i == 0 else f"l{draw(st.integers(0, i - 1))}"
        kind = draw(st.sampled_from(["revolute", "revolute", "prismatic"])) if i else "revolute"
        axis = [draw(st.sampled_from([0.0, 1.0, -0.5, 0.3])) for _ in range(3)]
        if not any(axis):
            axis = [0.0, 0.0, 1.0]
        rpy = [draw(st.sampled_from([0.0, 0.4, "pi/2", -1.2])) for _ in range(3)]
        lines += [f"  - name: j{i}", f"    type: {kind}", f"    parent: {parent}",
                  f"    child: l{i}",
                  f"    origin: {{xyz: [{draw(real)}, {draw(real)}, {draw(real)}], "
                  f"rpy: [{', '.join(map(str, rpy))}]}}",
                  f"    axis: [{', '.join(map(str, axis))}]",
                  f"    armature: {draw(st.floats(0.0, 0.05)):.4f}"]
    return "\n".join(lines) + "\n"


ONE_JOINT_ZERO_C = (  # found by hypothesis: C and h vanish identically, SymPy has roundoff
    "name: random_tree\nlinks:\n  - name: l0\n    mass: 0.7500\n    com: [0.0, 0.5, 0.0]\n"
    "    inertia: {ixx: 0.06250, iyy: 0.06250, izz: 0.12500, ixy: 0.000000}\njoints:\n"
    "  - name: j0\n    type: revolute\n    parent: world\n    child: l0\n"
    "    origin: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.4]}\n    axis: [0.0, 0.0, 1.0]\n"
    "    armature: 0.0000\n")


#: what the random trees compare (build --functions: the rest of a build is not derived)
CHECKED = ("mass_matrix", "inverse_dynamics", "coriolis_matrix")


@pytest.mark.slow
# derandomize: the same 8 trees each run (each one a build), so that the suite's CPU time
# does not swing with the trees drawn (27 to 73 CPU s); the tests below that build nothing
# keep drawing new trees every run.
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=trees())
@example(text=ONE_JOINT_ZERO_C)
def test_random_trees_match_sympy_and_pinocchio(text: str, tmp_path_factory) -> None:
    """M, C and the inverse dynamics of the compiled kernel against Pinocchio (all three,
    at every size) and against SymPy (M and the inverse dynamics up to three joints, C up
    to two: beyond that the symbolic derivation costs more than the build, and Pinocchio
    checks the same functions), at 30 states, rtol 1e-9. The build compiles at -O0 with
    one copy of the code (numbers_only_cflags: the same IEEE results as the default flags;
    only the numbers are checked here), and only the three functions compared (CHECKED:
    their numbers are a whole build's, bit for bit)."""
    desc = parse_description(text, "random.yaml")
    tmp = tmp_path_factory.mktemp("tree")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags(desc.name))
        build_description(desc, tmp / "k", formulation="recursive", resources=False,
                          functions=CHECKED)
    k = load_kernel(tmp / "k")
    s = sample_states(desc, 30)
    if desc.nq <= 3:
        ref = Reference(derive(desc, coriolis=desc.nq <= 2))
        assert relative_error(k.mass_matrix(s["q"]), ref.mass_matrix(s["q"])) <= 1e-9
        atol = roundoff(ref, s["q"], s["qd"], s["qdd"])
        assert relative_error(k.inverse_dynamics(s["q"], s["qd"], s["qdd"]),
                              ref.inverse_dynamics(s["q"], s["qd"], s["qdd"]),
                              atol["inverse_dynamics"]) <= 1e-9
        if desc.nq <= 2:
            assert relative_error(k.coriolis_matrix(s["q"], s["qd"]),
                                  ref.coriolis_matrix(s["q"], s["qd"]),
                                  atol["coriolis_matrix"]) <= 1e-9
    else:  # the roundoff thresholds only, from the sample's physical scale
        atol = roundoff(NumericReference(desc), s["q"], s["qd"], s["qdd"])
    pin = require("pinocchio")
    from ctcgen.description.urdf import to_urdf

    urdf = tmp / "tree.urdf"
    urdf.write_text(to_urdf(desc))
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    names = list(model.names)
    iv = [model.joints[names.index(n)].idx_v for n in desc.joint_names]
    for j, v in zip(desc.actuated, iv):
        model.armature[v] = j.armature
    want_u, want_M, want_C = [], [], []
    for i in range(len(s["q"])):
        q = np.zeros(model.nq)
        q[iv] = s["q"][i]
        qd, qdd = np.zeros(model.nv), np.zeros(model.nv)
        qd[iv], qdd[iv] = s["qd"][i], s["qdd"][i]
        want_u.append(pin.rnea(model, data, q, qd, qdd)[iv])
        M = pin.crba(model, data, q)
        want_M.append((np.triu(M) + np.triu(M, 1).T)[np.ix_(iv, iv)])  # upper triangle only
        want_C.append(pin.computeCoriolisMatrix(model, data, q, qd)[np.ix_(iv, iv)])
    friction = np.array([[j.viscous * a + j.coulomb * np.sign(a)
                          for j, a in zip(desc.actuated, row)] for row in s["qd"]])
    got = k.inverse_dynamics(s["q"], s["qd"], s["qdd"]) - friction
    assert relative_error(got, np.array(want_u), atol["inverse_dynamics"]) <= 1e-9
    assert relative_error(k.mass_matrix(s["q"]), np.array(want_M)) <= 1e-9
    assert relative_error(k.coriolis_matrix(s["q"], s["qd"]), np.array(want_C),
                          atol["coriolis_matrix"]) <= 1e-9


@pytest.mark.filterwarnings("ignore::ctcgen.description.InertiaWarning")  # identities hold anyway
@settings(max_examples=25, deadline=None)
@given(text=trees(max_joints=7), seed=st.integers(0, 2**16))
def test_coriolis_routes_agree_with_each_other_and_newton_euler(text: str, seed: int) -> None:
    """Every route the generator may pick for C gives the same matrix, C qd equals the
    Newton-Euler bias and C + C^T = dM/dt; both ways of rotating the CRBA's composite
    inertias give the same M (rtol 1e-9, no compilation needed)."""
    from dataclasses import replace

    import casadi as ca

    from ctcgen.model.recursive import Model, coriolis_routes, crba, rnea

    desc = parse_description(text, "random.yaml")
    model, n = Model.of(desc), desc.nq
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    M = crba(model, q)
    M_other = crba(replace(model, spin=not model.spin), q)  # the other way of rotating
    routes = coriolis_routes(model, q, qd, M)
    f = ca.Function("routes", [q, qd], [*routes.values(), rnea(model, q, qd, None, gravity=False),
                                        ca.jtimes(M, q, qd), M, M_other])
    rng = np.random.default_rng(seed)
    for _ in range(5):
        x, v = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        *Cs, bias, Mdot, Mx, Mx_other = (np.array(o) for o in f(x, v))
        assert relative_error(Mx_other[None], Mx[None]) <= 1e-9
        atol = 64 * np.finfo(float).eps * np.max(np.abs(Mx)) * 2  # |M| |qd|, roundoff
        for name, C in zip(routes, Cs):
            assert relative_error(C[None], Cs[0][None], atol) <= 1e-9, name
            assert relative_error((C @ v)[None], bias.T, 2 * atol) <= 1e-9, name
            assert relative_error((C + C.T)[None], Mdot[None], atol) <= 1e-9, name


def test_recursive_formulation_returns_its_route_and_keeps_no_state() -> None:
    """C's route is returned (a Route), not stored: the model is frozen, the same call
    twice chooses the same, the kernels record exactly that Route, and the kernel's
    own count is the chosen route's (both counted as emitted)."""
    import dataclasses

    import casadi as ca

    from ctcgen.codegen.kernels import recursive_kernels
    from ctcgen.description import load_description
    from ctcgen.model.formulation import Route
    from ctcgen.model.recursive import RecursiveFormulation

    desc = load_description(ROOT / "examples" / "hand.yaml")
    f = RecursiveFormulation.of(desc)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.model.spin = not f.model.spin  # type: ignore[misc]
    q, qd = ca.SX.sym("q", desc.nq), ca.SX.sym("qd", desc.nq)
    route, again = f.coriolis_matrix(q, qd), f.coriolis_matrix(q, qd)
    assert isinstance(route, Route) and set(route.operations) == {
        "christoffel_ad", "christoffel_mixed", "velocity_jacobian", "echeandia_wensing",
        "body_local", "body_local, relative motions"}
    assert (again.name, again.operations) == (route.name, route.operations)
    assert route.operations[route.name] == min(route.operations.values())
    ks = recursive_kernels(desc)
    assert ks.chosen["coriolis_matrix"] == f"recursive ({route.name})"
    assert ks.operations["coriolis_matrix"] == {
        "recursive": route.operations[route.name],
        **{f"recursive ({name})": count for name, count in route.operations.items()}}


# --------------------------------------------------------------------------- mutations

EXAMPLE = (ROOT / "examples" / "arm3.yaml").read_text()
JUNK = ["", "-1", "1e400", "nan", "[1, 2]", "{a: 1}", "'text'", "__import__('os')", "9**9**9",
        "pi/0", "!!python/object/apply:os.system ['true']", "*alias", "&a [1]", "world",
        "revolute", "0", "true", "null", "[[[[[]]]]]", "\t", "- x", ": :"]


#: The robots that accepted mutants turned out to be, already derived and checked in this
#: run: many mutations give the same robot (a comment or a blank line deleted or
#: duplicated, the same line deleted whatever junk was drawn with it, a value that parses
#: to the one it replaces), and its CasADi derivation, the costly part, would repeat.
_ACCEPTED: set[object] = set()
_DYNAMICS = frozenset({"mass_matrix", "inverse_dynamics", "coriolis_matrix"})


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(line=st.integers(0, EXAMPLE.count("\n")), junk=st.sampled_from(JUNK),
       mode=st.sampled_from(["value", "delete", "duplicate", "insert"]))
def test_mutated_descriptions_are_accepted_or_clearly_rejected(line: int, junk: str,
                                                               mode: str) -> None:
    lines = EXAMPLE.splitlines()
    line = min(line, len(lines) - 1)
    if mode == "value" and ":" in lines[line]:
        key, _ = lines[line].split(":", 1)
        lines[line] = f"{key}: {junk}"
    elif mode == "delete":
        del lines[line]
    elif mode == "duplicate":
        lines.insert(line, lines[line])
    else:
        lines.insert(line, junk)
    text = "\n".join(lines) + "\n"
    try:
        desc = parse_description(text, "mutant.yaml")
    except DescriptionError as exc:
        out = str(exc).splitlines()
        assert out and all(LINE.match(x) for x in out), out
        return
    # accepted: then it is a consistent robot (a positive-definite M, finite dynamics)
    from ctcgen.codegen.kernels import recursive_kernels

    # descriptions compare by value, ignoring where in the file each part was written
    if desc in _ACCEPTED:
        return  # this robot passed the check below already
    # the dynamics a consistent robot gives finite (M positive definite, so forward
    # dynamics exists; the inverse dynamics and the Coriolis matrix), not every kernel (the
    # derivatives and regressors: 1.8 CPU s for arm3 against 0.3; the random trees of this
    # file derive those for other robots)
    ks = recursive_kernels(desc, names=_DYNAMICS)
    x = np.full(desc.nq, 0.3)
    M = np.array(ks.evaluate("mass_matrix", x))
    assert np.all(np.isfinite(M)) and np.all(np.linalg.eigvalsh(M) > 0)
    assert np.all(np.isfinite(np.array(ks.evaluate("inverse_dynamics", x, -x, 2 * x))))
    assert np.all(np.isfinite(np.array(ks.evaluate("coriolis_matrix", x, -x))))
    _ACCEPTED.add(desc)


def test_huge_file_is_refused_quickly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    path = tmp_path / "huge.yaml"
    path.write_text("name: big\nlinks:\n" + "  - {name: l, mass: 1}\n" * 250_000)
    start = cpu_seconds()
    assert main(["check", str(path)]) == 2
    assert cpu_seconds() - start < CPU_GUARD_S  # refused before parsing
    assert "more than 4194304" in capsys.readouterr().err


# --------------------------------------------------------------------------- output safety


def _manifest_hash(out: Path) -> str:
    return __import__("json").loads((out / "manifest.json").read_text())["sources_sha256"]


def test_failing_compiler_keeps_the_previous_output(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    src = tmp_path / "p.yaml"
    src.write_text((ROOT / "examples" / "pendulum.yaml").read_text())
    out = tmp_path / "out"
    ctcgen.build(src, out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    src.write_text(src.read_text().replace("mass: 1.0", "mass: 2.0"))
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O2 -include /no/such/header.h")
    with pytest.raises(ctcgen.core.errors.BuildError):
        ctcgen.build(src, out)
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]
    load_kernel(out)  # still a working kernel


def test_interrupted_build_keeps_the_previous_output(tmp_path: Path) -> None:
    """Ctrl-C while the build writes its staging folder: exit 130, no traceback, the
    previous output untouched, no staging folder left. The child pauses right after it
    has written the staging folder's files (output.write_files wrapped, in the child only)
    and says so on stdout, so the signal lands there on any machine, loaded or not (the
    double pendulum: how long the build takes no longer matters)."""
    src = tmp_path / "p.yaml"
    src.write_text((ROOT / "examples" / "double_pendulum.yaml").read_text())
    out = tmp_path / "out"
    ctcgen.build(src, out, compile=False)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    src.write_text(src.read_text().replace("mass: 0.8", "mass: 0.9"))
    # SIGINT as a terminal gives it, whatever this process inherited (a shell's background
    # job starts with SIGINT ignored, and Python keeps it ignored)
    child = ("import signal, sys, time\n"
             "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
             "import ctcgen.bindings.output as output\n"
             "from ctcgen.cli.app import main\n"
             "write = output.write_files\n"
             "def paused(stage, files):\n"
             "    write(stage, files)\n"
             "    print('staged', flush=True)\n"
             "    time.sleep(120)\n"
             "output.write_files = paused\n"
             "sys.exit(main(sys.argv[1:]))\n")
    proc = subprocess.Popen([sys.executable, "-c", child, "build", str(src), "-o", str(out),
                             "-q", "--no-compile"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline() == "staged\n", proc.communicate(timeout=60)[1]
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]


@pytest.mark.slow
def test_concurrent_builds_leave_one_valid_output(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # the double pendulum (its kernels derived in under a CPU second, arm3's in about
    # four, by each of the two processes) with its extension at -O0 (numbers_only_cflags):
    # the race is over the output folder, which every robot's build writes the same way
    cmd = [sys.executable, "-m", "ctcgen.cli", "build",
           str(ROOT / "examples" / "double_pendulum.yaml"), "-o", str(out), "-q", "--force"]
    env = {**os.environ, "CTCGEN_CFLAGS": numbers_only_cflags("double_pendulum")}
    procs = [subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read()
    k = load_kernel(out)
    assert k.nq == 2 and np.all(np.isfinite(k.mass_matrix([0.1, 0.2])))
    manifest_files = set(__import__("json").loads((out / "manifest.json").read_text())["files"])
    assert manifest_files <= {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]


# --------------------------------------------------------------------------- run time


def test_nan_and_inf_inputs_never_crash(built) -> None:
    k = built("arm3")
    g = k.default_gains()
    finite = np.array([0.1, 0.2, 0.05])
    for bad in (np.nan, np.inf, -np.inf, 1e308):
        for i in range(k.nq):
            x = finite.copy()
            x[i] = bad
            M = k.mass_matrix(x)
            assert M.shape == (3, 3)
            u = k.inverse_dynamics(x, x, x)
            if math.isnan(bad):
                assert np.any(np.isnan(u))
            k.computed_torque(g, x, x, x, x, x)
            k.coriolis_matrix(x, x)
            try:
                qdd = k.forward_dynamics(x, x, x)
                assert qdd.shape == (3,)
            except KernelError as exc:
                assert exc.code == 1  # not positive definite / not finite, reported


def test_singular_mass_matrix_is_a_return_code(tmp_path: Path) -> None:
    """Descriptions with a singular M are refused at build time, so a non-positive-
    definite M only arises at run time from bad input: a NaN angle. Code 1, no crash.
    (Only forward_dynamics is built: helpers.build_functions.)"""
    k = build_functions("double_pendulum", tmp_path / "dp", "forward_dynamics")
    with pytest.raises(KernelError) as exc:
        k.forward_dynamics([0.0, np.nan], [0.0, 0.0], [0.0, 0.0])
    assert exc.value.code == 1


@pytest.mark.parametrize("value, error", [
    (np.zeros(4), "shape"), (np.zeros((2, 2, 3)), "shape"), (np.zeros((5, 4)), "shape"),
    (np.array(["a", "b", "c"]), "numeric"), (np.zeros(3, dtype=complex), "numeric"),
    (np.array([True, False, True]), "numeric"), (np.array([object(), 1, 2]), "numeric"),
    (3.0, "shape"),
])
def test_python_kernel_rejects_bad_arrays(built, value, error: str) -> None:
    k = built("arm3")
    with pytest.raises((ValueError, TypeError), match=error):
        k.mass_matrix(value)


def test_python_kernel_converts_what_it_safely_can(built) -> None:
    k = built("arm3")
    q = np.array([[0.1, 0.2, 0.05], [0.3, -0.1, 0.1]])
    want = k.mass_matrix(q)
    np.testing.assert_array_equal(k.mass_matrix(np.asfortranarray(q)), want)
    np.testing.assert_array_equal(k.mass_matrix(q.astype(np.float32)),
                                  k.mass_matrix(q.astype(np.float32).astype(float)))
    np.testing.assert_array_equal(k.mass_matrix([1, 2, 0]), k.mass_matrix([1.0, 2.0, 0.0]))
    wide = np.zeros((2, 6))
    wide[:, ::2] = q
    np.testing.assert_array_equal(k.mass_matrix(wide[:, ::2]), want)  # strided view
    ro = q.copy()
    ro.setflags(write=False)
    np.testing.assert_array_equal(k.mass_matrix(ro), want)  # read-only inputs are fine
    g = k.default_gains()
    with pytest.raises(ValueError, match="read-only"):
        g.kp[0] = 1.0  # gains made by the kernel are read-only (they carry their C struct)
