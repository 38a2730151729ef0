"""``verify`` that scales: the numeric Newton-Euler reference (ctcgen.model.reference), the
policy that picks the references, kernels of other robots refused, wrong kernels caught,
and "below roundoff" for outputs that vanish identically."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ctcgen.bindings.kernel import load_kernel
from ctcgen.cli import main
from ctcgen.commands.verify import (
    SYMPY_MAX_NQ,
    TOLERANCE,
    TOLERANCE_CAP,
    UNIT_ROUNDOFF,
    Reference,
    ReferenceUsed,
    VerifyReport,
    _check,
    _compare,
    condition_numbers,
    relative_error,
    sample_states,
    tolerance_per_state,
    verify,
)
from ctcgen.core.errors import UsageError
from ctcgen.description import load_description, parse_description
from ctcgen.model.reference import NumericReference, rnea
from ctcgen.pipeline.stages import build_description

from helpers import EXAMPLES, RTOL, cpu_seconds, numbers_only_cflags, require


def chain_yaml(n: int, seed: int, name: str = "chain") -> str:
    """A random serial chain: random axes, origins, COMs, inertias (triangle inequality
    holds), armature and friction; every fifth joint from the fourth on is prismatic."""
    rng = np.random.default_rng(seed)
    lines = [f"name: {name}", "links:"]
    for i in range(n):
        a, b = rng.uniform(0.01, 0.1, 2)
        c = rng.uniform(abs(a - b) + 1e-3, a + b)
        com = rng.uniform(-0.3, 0.3, 3).round(3)
        lines += [f"  - name: l{i}", f"    mass: {rng.uniform(0.2, 3):.4f}",
                  f"    com: [{com[0]}, {com[1]}, {com[2]}]",
                  f"    inertia: {{ixx: {a:.5f}, iyy: {b:.5f}, izz: {c:.5f}, "
                  f"ixy: {rng.uniform(-1e-3, 1e-3):.6f}}}"]
    lines.append("joints:")
    for i in range(n):
        axis = rng.choice([0.0, 1.0, -0.5, 0.3], 3)
        if not axis.any():
            axis = np.array([0.0, 0.0, 1.0])
        xyz, rpy = rng.uniform(-0.4, 0.4, 3).round(3), rng.uniform(-1.5, 1.5, 3).round(3)
        lines += [f"  - name: j{i}", f"    type: {'prismatic' if i % 5 == 3 else 'revolute'}",
                  f"    parent: {'world' if i == 0 else f'l{i - 1}'}", f"    child: l{i}",
                  f"    origin: {{xyz: [{xyz[0]}, {xyz[1]}, {xyz[2]}], "
                  f"rpy: [{rpy[0]}, {rpy[1]}, {rpy[2]}]}}",
                  f"    axis: [{axis[0]}, {axis[1]}, {axis[2]}]",
                  f"    armature: {rng.uniform(0, 0.05):.4f}",
                  f"    friction: {{viscous: {rng.uniform(0, 0.3):.3f}, "
                  f"coulomb: {rng.uniform(0, 0.2):.3f}}}"]
    return "\n".join(lines) + "\n"


def _write(tmp: Path, text: str, name: str) -> Path:
    path = tmp / f"{name}.yaml"
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- the reference


@pytest.mark.parametrize("name", EXAMPLES)
def test_numeric_reference_matches_sympy(models, name: str) -> None:
    dyn = models(name)
    sym, num = Reference(dyn), NumericReference(dyn.desc)
    s = sample_states(dyn, 100, seed=11)
    q, qd, qdd, u = s["q"], s["qd"], s["qdd"], s["u"]
    for fn, args in [("mass_matrix", (q,)), ("coriolis_matrix", (q, qd)),
                     ("gravity_vector", (q,)), ("friction_force", (qd,)),
                     ("nonlinear_effects", (q, qd)), ("inverse_dynamics", (q, qd, qdd)),
                     ("forward_dynamics", (q, qd, u))]:
        err = relative_error(getattr(num, fn)(*args), getattr(sym, fn)(*args))
        assert err <= RTOL, (fn, err)


def test_numeric_coriolis_is_the_christoffel_matrix(models) -> None:
    """Mdot - 2 C is skew-symmetric for the numeric C (Mdot by central differences of the
    numeric M, good to ~1e-8: the identity fails by O(1) for any other factorisation)."""
    desc = models("arm3").desc
    num = NumericReference(desc)
    s = sample_states(desc, 20, seed=12)
    q, qd = s["q"], s["qd"]
    h = 1e-6
    Mdot = (num.mass_matrix(q + h * qd) - num.mass_matrix(q - h * qd)) / (2 * h)
    N = Mdot - 2 * num.coriolis_matrix(q, qd)
    assert np.max(np.abs(N + N.transpose(0, 2, 1))) <= 1e-7 * np.max(np.abs(Mdot))
    # and C qd + G - u_f is the Newton-Euler velocity term
    h_ne = np.einsum("nij,nj->ni", num.coriolis_matrix(q, qd), qd) + num.gravity_vector(q) \
        - num.friction_force(qd)
    assert relative_error(h_ne, rnea(desc, q, qd, None)) <= RTOL


def test_rnea_one_state_equals_the_batch(models) -> None:
    desc = models("hand").desc
    s = sample_states(desc, 5, seed=13)
    batch = rnea(desc, s["q"], s["qd"], s["qdd"])
    for k in range(5):
        assert np.array_equal(rnea(desc, s["q"][k], s["qd"][k], s["qdd"][k]), batch[k])


# --------------------------------------------------------------------------- policy, report


def test_policy_uses_sympy_only_while_cheap(tmp_path: Path) -> None:
    from ctcgen.commands.verify import references

    small = load_description("examples/double_pendulum.yaml")
    labels = [(ref is not None, r.label) for ref, r in references(small)]
    assert labels == [(True, "numeric"), (True, "sympy")]
    assert [r.label for ref, r in references(small, "numeric") if ref is not None] == ["numeric"]
    big = load_description(_write(tmp_path, chain_yaml(SYMPY_MAX_NQ + 1, 5), "big"))
    (num, _), (sym, used_sym) = references(big)
    assert isinstance(num, NumericReference) and sym is None and used_sym.seconds is None
    assert f"{SYMPY_MAX_NQ + 1} joints > {SYMPY_MAX_NQ}" in used_sym.line()
    assert "--reference sympy forces it" in used_sym.line()
    with pytest.raises(UsageError, match="unknown reference policy 'symbolic'"):
        references(big, "symbolic")


def test_below_roundoff_instead_of_a_misleading_zero() -> None:
    want = np.full((4, 2), 1e-18)  # an output that vanishes identically, up to roundoff
    got = np.zeros((4, 2))
    assert _compare(got, want, atol=1e-15, tolerance=1e-10) == (0.0, True)
    # a real difference above roundoff is a number, never hidden
    err, flag = _compare(got + 1e-12, want, atol=1e-15, tolerance=1e-10)
    assert err > 1e-10 and not flag
    # an error within tolerance is reported as it is
    want2 = np.ones((4, 2))
    err, flag = _compare(want2 * (1 + 1e-15), want2, atol=1e-15, tolerance=1e-10)
    assert 0 < err < 1e-14 and not flag
    report = VerifyReport({"coriolis_matrix": 0.0, "mass_matrix": 2e-16}, 1e-10, 4,
                          {"numeric": {"coriolis_matrix": 0.0, "mass_matrix": 2e-16}},
                          {"numeric": frozenset({"coriolis_matrix"})},
                          (ReferenceUsed("numeric", "numpy", "always used", 0.01),))
    text = "\n".join(report.lines())
    assert "coriolis_matrix" in text and "below roundoff" in text
    assert "0.000e+00" not in text and "2.000e-16" in text


def test_tolerance_of_a_solve_with_m_grows_with_its_condition_number() -> None:
    """max(TOLERANCE, nq u cond(M)), capped: the constant where M is well conditioned,
    then proportional to cond(M), then the cap (a wrong result still fails)."""
    M = np.array([np.diag([1.0, 1.0]), np.diag([2.0, 1e-3]), np.diag([1.0, 1e-9]),
                  [[1.0, 2.0], [2.0, 1.0]]])  # the last one indefinite
    cond = condition_numbers(M)
    assert cond[:3] == pytest.approx([1.0, 2e3, 1e9], rel=1e-12) and cond[3] == np.inf
    for precision in ("float", "double"):
        tol = tolerance_per_state(cond, 6, precision)
        u = UNIT_ROUNDOFF[precision]
        assert tol[0] == TOLERANCE[precision]
        assert tol[1] == max(TOLERANCE[precision], 6 * u * 2e3)
        assert tol[2] == min(TOLERANCE_CAP[precision], 6 * u * 1e9)
        assert tol[3] == TOLERANCE_CAP[precision]
    assert tolerance_per_state(cond, 6, "float")[1] == pytest.approx(6 * 2.0 ** -24 * 2e3)
    assert tolerance_per_state(np.array([1e6]), 6, "double")[0] == pytest.approx(
        6 * 2.0 ** -53 * 1e6)  # 6.7e-10: between the double tolerance and its cap


def test_per_state_tolerance_passes_only_where_the_state_allows_it() -> None:
    want = np.ones((3, 2))
    got = want.copy()
    got[0] += 1e-3  # 1e-3 at state 0, held to 1e-2 there: passes
    tol = np.array([1e-2, 1e-4, 1e-4])
    err, flag, margin = _check(got, want, 0.0, tol)
    assert err == pytest.approx(1e-3) and not flag and margin == pytest.approx(0.1)
    # the same error at a well-conditioned state fails
    err, flag, margin = _check(got[::-1], want, 0.0, tol)
    assert err == pytest.approx(1e-3) and margin == pytest.approx(10.0)
    # several outputs: the worst margin
    _, _, margin = _check((got, got[::-1]), (want, want), 0.0, tol)
    assert margin == pytest.approx(10.0)
    scaled = {"forward_dynamics": 1e-2}
    args = ({"forward_dynamics": 1e-3, "mass_matrix": 1e-6}, 1e-4, 3,
            {"numeric": {"forward_dynamics": 1e-3, "mass_matrix": 1e-6}}, {}, (), 0.0)
    fine = VerifyReport(*args, {"forward_dynamics": 0.1, "mass_matrix": 0.01}, scaled,
                        cond=2.8e4, nq=6, unit_roundoff=2.0 ** -24, cap=1e-2, capped=1)
    assert fine.ok
    text = "\n".join(fine.lines())
    assert "forward_dynamics*" in text and "cond(M) up to 2.80e+04" in text
    assert "max(1e-04, nq u cond(M)), at most 1e-02 (nq 6, u 5.96e-08)" in text
    assert "the cap applied at 1 state(s)" in text
    bad = dataclasses.replace(fine, margins={"forward_dynamics": 10.0, "mass_matrix": 0.01})
    assert not bad.ok
    assert next(line for line in bad.lines() if line.startswith("forward_dynamics*")
                ).endswith("FAIL")


def test_float_kernels_take_the_routes_accurate_row_by_row() -> None:
    """In float, M (for the solves) by AD of the Newton-Euler recursion in qdd and
    du/dqd by AD (bench/float_accuracy.py: each row accurate to its own scale); the same
    quantities as the double build's CRBA and 2 C routes, to roundoff."""
    from ctcgen.codegen.kernels import recursive_kernels

    desc = parse_description(chain_yaml(5, seed=2), "chain.yaml")
    names = frozenset({"mass_matrix", "mass_and_bias", "inverse_dynamics_derivatives"})
    double = recursive_kernels(desc, names=names)
    single = recursive_kernels(desc, names=names, accurate=True)
    # double: the cheaper of the two routes; float: AD, the only candidate
    assert set(double.operations["inverse_dynamics_derivatives"]) >= {
        "recursive (AD)", "recursive (AD, du/dqd = 2 C)"}
    assert "recursive (AD, du/dqd = 2 C)" not in single.operations[
        "inverse_dynamics_derivatives"]
    assert single.chosen["inverse_dynamics_derivatives"] == "recursive (AD)"
    s = sample_states(desc, 20, seed=1)
    for i in range(0, 24, 5):
        q, qd, qdd = s["q"][i], s["qd"][i], s["qdd"][i]
        for name, args in (("mass_matrix", (q,)), ("mass_and_bias", (q, qd)),
                           ("inverse_dynamics_derivatives", (q, qd, qdd))):
            got, want = single.evaluate(name, *args), double.evaluate(name, *args)
            if not isinstance(got, (list, tuple)):
                got, want = [got], [want]
            for a, b in zip(got, want, strict=True):
                assert relative_error(np.array(a)[None], np.array(b)[None]) <= 1e-12, name
    # more operations: the price of the accuracy, in float builds only
    assert single.op_count("mass_matrix") > double.op_count("mass_matrix")


def test_one_joint_with_vanishing_coriolis_says_below_roundoff(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]
                                                               ) -> None:
    text = ("name: one\nlinks:\n  - name: l0\n    mass: 0.75\n    com: [0.0, 0.5, 0.0]\n"
            "    inertia: {ixx: 0.0625, iyy: 0.0625, izz: 0.125}\njoints:\n"
            "  - name: j0\n    type: revolute\n    parent: world\n    child: l0\n"
            "    origin: {xyz: [0, 0, 0], rpy: [0, 0, 0.4]}\n    axis: [0, 0, 1]\n")
    path = _write(tmp_path, text, "one")
    assert main(["verify", str(path), "-o", str(tmp_path / "one"), "-q", "-n", "50"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("coriolis_matrix"))
    assert "below roundoff" in row and row.endswith("ok")


# --------------------------------------------------------------------------- kernels


def test_verify_refuses_a_kernel_with_other_joint_names(built) -> None:
    desc = load_description("examples/double_pendulum.yaml")
    renamed = dataclasses.replace(desc, joints=tuple(
        dataclasses.replace(j, name=j.name + "_x") for j in desc.joints))
    with pytest.raises(UsageError, match=r"the kernel has 2 joint\(s\) .* but .* has 2 .*"
                                         r"_x.*rebuild it from"):
        verify(built("double_pendulum"), renamed, n=5)


#: What the 12-joint chain builds and verifies: every function but the derivatives, the
#: _sl regressors and the adaptive ones (the 6-joint chain's build has those).
_LARGE_CHAIN_FUNCTIONS = ("inverse_dynamics", "mass_matrix", "coriolis_matrix", "gravity_vector",
                          "friction_force", "nonlinear_effects", "forward_dynamics",
                          "computed_torque", "robust_torque", "pd_gravity_torque",
                          "feedforward_torque", "regressor", "base_regressor")


@pytest.mark.parametrize("nq", [6, pytest.param(12, marks=pytest.mark.slow)])
def test_random_chains_verify_ok_against_the_numeric_reference(
        nq: int, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Past SYMPY_MAX_NQ joints verify compares with the numpy Newton-Euler reference
    alone, and passes, within a bound on the CPU seconds it uses (not wall time).

    At 12 joints at 100 random states (plus the edge states), not 1000: every output is
    an analytic function of the state, so a wrong term shows at almost every random
    state, and 100 of them catch what 1000 do; the thousand-state sample (its spread of
    cond(M), the per-state tolerances) is the 6-joint chain's here and the examples' in
    tests/codegen/test_kernels.py. The 900 states more cost about 23 CPU s. The build
    compiles at numbers_only_cflags (the same numbers): the 12-joint case took 104 CPU s
    with its large functions at GCC's -O1 and its small ones in target clones, 53 without
    (CTCGEN_TEST_CPU, bench/test_cpu.py). At 12 joints the build holds the dynamics, the
    laws and the regressors (``--functions``; the mass and Coriolis matrices are still cut
    into pieces), not the derivatives, the _sl regressors and the adaptive functions, which
    are three quarters of its operations and the 6-joint chain verifies (21 CPU s, not 55)."""
    states = 1000 if nq <= 6 else 100
    path = _write(tmp_path, chain_yaml(nq, seed=nq), f"chain{nq}")
    out = tmp_path / "out"
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("chain"))  # same IEEE results
    subset = [] if nq <= 6 else ["--functions", ",".join(_LARGE_CHAIN_FUNCTIONS)]
    assert main(["build", str(path), "-o", str(out), "-q", *subset]) == 0
    capsys.readouterr()
    start = cpu_seconds()
    code = main(["verify", str(path), "-o", str(out), "-n", str(states)])
    used = cpu_seconds() - start
    cap = capsys.readouterr()
    assert code == 0, cap.out
    assert f"verify: ok ({states + 8} states" in cap.out
    compared = {line.split()[0].rstrip("*+") for line in cap.out.splitlines()
                if line.rstrip().endswith(" ok")}
    assert compared >= set(_LARGE_CHAIN_FUNCTIONS), sorted(compared)
    assert "reference numeric: numeric Newton-Euler" in cap.out
    assert f"reference sympy: not used: {nq} joints > {SYMPY_MAX_NQ}" in cap.out
    assert "reference numeric Newton-Euler (numpy)" in cap.err and "compare " in cap.err
    # A hang guard, not a benchmark (the lines above say which reference ran): the SymPy
    # reference took 382 s at 6 joints and more than 10 minutes at 12. CPU seconds, not
    # wall time (113 s on a loaded machine); generous, since they count numpy's BLAS
    # threads too (more than 60 s at 12 joints on a 2-core machine under load).
    assert used < 300, f"verify took {used:.1f} s of CPU"


def test_a_kernel_built_with_another_mass_fails(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Against each reference on its own: the 2R arm (numeric and SymPy) and a chain
    just too large for the SymPy reference (numeric only)."""
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("double_pendulum", "chain"))
    for desc in (load_description("examples/double_pendulum.yaml"),
                 parse_description(chain_yaml(SYMPY_MAX_NQ + 1, seed=6), "chain.yaml")):
        heavier = dataclasses.replace(desc, links=tuple(
            dataclasses.replace(lk, mass=lk.mass * 1.001) if k == len(desc.links) - 1 else lk
            for k, lk in enumerate(desc.links)))
        out = tmp_path / desc.name
        build_description(heavier, out, force=True, formulation="recursive",
                          resources=False)  # numbers only: no second compile of NAME.c
        report = verify(load_kernel(out), desc, n=50)
        assert not report.ok
        for label, errors in report.by_reference.items():
            assert errors["mass_matrix"] > 1e-5, (desc.name, label)
            assert errors["inverse_dynamics"] > 1e-5, (desc.name, label)
        assert set(report.by_reference) == ({"numeric", "sympy"} if desc.nq <= SYMPY_MAX_NQ
                                            else {"numeric"})
        assert any(line.rstrip().endswith("FAIL") for line in report.lines())


def test_sympy_reference_dynamics_are_its_own_matrices(models) -> None:
    """The SymPy reference's inverse and forward dynamics and nonlinear effects (M, C, G
    and u_f from one CasADi call: the reference simulator's right-hand side) are, bit for
    bit, M qdd + C qd + G - u_f of its separate matrices, for many states and for one."""
    ref = Reference(models("double_pendulum"))  # with friction: u_f is not zero
    s = sample_states(ref.dyn, 20, seed=8)
    q, qd, qdd = s["q"], s["qd"], s["qdd"]
    for rows in (slice(None), slice(3, 4)):
        x, v, a = q[rows], qd[rows], qdd[rows]
        M = ref.mass_matrix(x)
        h = (np.einsum("nij,nj->ni", ref.coriolis_matrix(x, v), v) + ref.gravity_vector(x)
             - ref.friction_force(v))
        np.testing.assert_array_equal(ref.nonlinear_effects(x, v), h)
        np.testing.assert_array_equal(ref.inverse_dynamics(x, v, a),
                                      np.einsum("nij,nj->ni", M, a) + h)
        np.testing.assert_array_equal(ref.forward_dynamics(x, v, a),
                                      np.linalg.solve(M, (a - h)[..., None])[..., 0])


def test_numeric_reference_is_numpy_only() -> None:
    """Independent of the SymPy model and of the CasADi kernels: imports neither."""
    import subprocess
    import sys

    code = ("import sys, ctcgen.model.reference; "
            "print(sorted(m for m in ('sympy', 'casadi') if m in sys.modules))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert run.stdout.strip() == "[]"


@pytest.mark.parametrize("robot", ["panda", "ur5", "allegro"])
def test_numeric_reference_matches_pinocchio(robot: str) -> None:
    """On real URDFs (a tree for the hand), against Pinocchio's rnea, crba,
    computeCoriolisMatrix and aba: no kernel involved."""
    import warnings

    pin = require("pinocchio")
    from helpers import URDFS, robots_dir

    rel, mimic = URDFS[robot]
    urdf = robots_dir() / rel
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Allegro's inertia breaks triangle inequalities
        desc = load_description(urdf, mimic=mimic)
    desc = dataclasses.replace(desc, joints=tuple(  # Pinocchio's algorithms have no friction
        dataclasses.replace(j, viscous=0.0, coulomb=0.0, armature=0.0) for j in desc.joints))
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    names = list(model.names)
    joints = [model.joints[names.index(name)] for name in desc.joint_names]
    iv = [jm.idx_v for jm in joints]

    def pin_q(q: np.ndarray) -> np.ndarray:
        out = pin.neutral(model)
        for qi, jm in zip(q, joints):
            if jm.nq == 2:  # continuous joint: (cos, sin)
                out[jm.idx_q:jm.idx_q + 2] = np.cos(qi), np.sin(qi)
            else:
                out[jm.idx_q] = qi
        return out

    def pin_v(v: np.ndarray) -> np.ndarray:
        out = np.zeros(model.nv)
        out[iv] = v
        return out

    s = sample_states(desc, 20, seed=31)
    q, qd, qdd, u = s["q"], s["qd"], s["qdd"], s["u"]
    want: dict[str, list[np.ndarray]] = {k: [] for k in ("M", "C", "G", "u", "qdd")}
    for k in range(q.shape[0]):
        pq, pv = pin_q(q[k]), pin_v(qd[k])
        M = pin.crba(model, data, pq).copy()
        want["M"].append((np.triu(M) + np.triu(M, 1).T)[np.ix_(iv, iv)])
        want["C"].append(pin.computeCoriolisMatrix(model, data, pq, pv)[np.ix_(iv, iv)])
        want["G"].append(pin.computeGeneralizedGravity(model, data, pq)[iv])
        want["u"].append(pin.rnea(model, data, pq, pv, pin_v(qdd[k]))[iv])
        want["qdd"].append(pin.aba(model, data, pq, pv, pin_v(u[k]))[iv])
    num = NumericReference(desc)
    got = {"M": num.mass_matrix(q), "C": num.coriolis_matrix(q, qd),
           "G": num.gravity_vector(q), "u": num.inverse_dynamics(q, qd, qdd),
           "qdd": num.forward_dynamics(q, qd, u)}
    for key, value in got.items():
        assert relative_error(value, np.array(want[key])) <= RTOL, key
