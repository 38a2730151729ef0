"""ctcgen.model.recursive: the CasADi recursive formulation that generates the kernels,
evaluated symbolically (no compilation) against the independent numpy Newton-Euler
reference (ctcgen.model.reference) at random states, rtol 1e-12: M (CRBA, and the
accurate AD route), every Coriolis route, G, friction and inverse dynamics, on the
examples (arm3's fixed tool merged into its body) and rrbot.urdf; merged bodies keep
the total mass and first moment; an expression asked for again on the same symbols is
the one built before, and the same graph as a new formulation builds."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ctcgen.description import load_description
from ctcgen.model.recursive import Model, RecursiveFormulation, coriolis_routes, crba, merged_bodies
from ctcgen.model.reference import NumericReference

from helpers import ROOT

RTOL = 1e-12
SOURCES = ["double_pendulum.yaml", "arm3.yaml", "hand.yaml", "rrbot.urdf"]


def _states(nq: int, n: int = 20) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(nq)
    return tuple(rng.uniform(-3, 3, (n, nq)) for _ in range(3))


def _close(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * np.abs(b).max())


@pytest.mark.parametrize("source", SOURCES)
def test_the_formulation_is_the_numeric_reference(source: str) -> None:
    desc = load_description(ROOT / "examples" / source)
    f, ref, n = RecursiveFormulation.of(desc), NumericReference(desc), desc.nq
    accurate = RecursiveFormulation.of(desc, accurate=True)
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    out = ca.Function("f", [q, qd, qdd], [
        f.mass_matrix(q), accurate.mass_matrix(q), f.coriolis_matrix(q, qd).expression,
        f.gravity_vector(q), f.friction_force(qd), f.inverse_dynamics(q, qd, qdd),
        f.nonlinear_effects(q, qd)])
    Q, QD, QDD = _states(n)
    for i in range(len(Q)):
        M, M_acc, C, G, F, U, H = (np.array(x) for x in out(Q[i], QD[i], QDD[i]))
        _close(M, ref.mass_matrix(Q[i])[0])
        _close(M_acc, ref.mass_matrix(Q[i])[0])
        _close(C, ref.coriolis_matrix(Q[i], QD[i])[0])
        _close(G[:, 0], ref.gravity_vector(Q[i])[0])
        _close(F[:, 0], ref.friction_force(QD[i])[0])
        _close(U[:, 0], ref.inverse_dynamics(Q[i], QD[i], QDD[i])[0])
        _close(H[:, 0], ref.nonlinear_effects(Q[i], QD[i])[0])


def test_every_coriolis_route_is_the_same_matrix() -> None:
    desc = load_description(ROOT / "examples" / "hand.yaml")
    model, n = Model.of(desc), desc.nq
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    routes = coriolis_routes(model, q, qd, crba(model, q))
    assert list(routes) == ["christoffel_ad", "christoffel_mixed", "velocity_jacobian",
                            "echeandia_wensing", "body_local", "body_local, relative motions"]
    f = ca.Function("routes", [q, qd], list(routes.values()))
    ref = NumericReference(desc)
    Q, QD, _ = _states(n, 5)
    for i in range(len(Q)):
        for C in f(Q[i], QD[i]):
            _close(np.array(C), ref.coriolis_matrix(Q[i], QD[i])[0])


@pytest.mark.parametrize("name", ["double_pendulum", "hand"])
def test_body_local_coriolis_is_the_sympy_c_and_mdot_minus_2c_is_skew(models, name: str) -> None:
    """The body-local route (half the analytic d tau/d qd) against the SymPy Lagrangian's
    C, from the Christoffel symbols of M (rtol 1e-12), and Mdot - 2 C skew for it, Mdot
    from the route's own M by AD (1e-12 of |Mdot|); hand has a prismatic joint and a
    branch."""
    import sympy as sp

    from ctcgen.model.recursive import coriolis_local

    desc = load_description(ROOT / "examples" / f"{name}.yaml")
    dyn, model, n = models(name), Model.of(desc), desc.nq
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    f = ca.Function("c", [q, qd], [coriolis_local(model, q, qd), ca.jtimes(crba(model, q), q, qd)])
    want = sp.lambdify([dyn.q, dyn.qd], dyn.C, "numpy", cse=True)
    Q, QD, _ = _states(n, 10)
    for i in range(len(Q)):
        C, Mdot = (np.array(x) for x in f(Q[i], QD[i]))
        _close(C, np.array(want(Q[i], QD[i]), dtype=float))
        N = Mdot - 2 * C
        assert np.abs(N + N.T).max() <= 1e-12 * np.abs(Mdot).max()


def test_merged_bodies_keep_mass_and_first_moment() -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    bodies = merged_bodies(desc)
    assert [b.index for b in bodies] == [0, 1, 2] and len(desc.links) == len(bodies) + 1
    assert sum(b.mass for b in bodies) == pytest.approx(
        sum(lk.mass for lk in desc.links), rel=1e-15)
    last = bodies[-1]
    fixed = [j for j in desc.joints if j.type == "fixed" and j.parent == last.link]
    (tool,) = fixed
    tl = desc.link(tool.child)
    own = desc.link(last.link)
    assert last.mass == own.mass + tl.mass
    # the tool's frame: translated by xyz, turned about z by yaw (arm3: roll = pitch = 0)
    roll, pitch, yaw = tool.rpy
    assert roll == pitch == 0.0 and yaw != 0.0
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0],
                   [0.0, 0.0, 1.0]])
    moment = own.mass * np.array(own.com) + tl.mass * (np.array(tool.xyz) + Rz @ tl.com)
    np.testing.assert_allclose(last.mass * last.com, moment, rtol=1e-14)


def test_an_expression_is_built_once_per_symbols() -> None:
    """The regressors, M, G, h and the inverse dynamics are built once per symbols (the
    base regressors take the regressor's columns, the routes share M): asked again, the
    same SX; on other symbols, a new one. The base regressor's Function, made from the
    cached regressor, has the instructions of the one a fresh formulation makes, and the
    base parameters found from it are the same bits."""
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    f = RecursiveFormulation.of(desc)
    q, qd, qdd = (ca.SX.sym(n, desc.nq) for n in ("q", "qd", "qdd"))
    assert f.regressor(q, qd, qdd) is f.regressor(q, qd, qdd)
    assert f.inverse_dynamics(q, qd, qdd) is f.inverse_dynamics(q, qd, qdd)
    assert f.mass_matrix(q) is f.mass_matrix(q)
    assert f.regressor(q, qd, ca.SX.sym("qdd", desc.nq)) is not f.regressor(q, qd, qdd)
    Yb = ca.Function("Yb", [q, qd, qdd], [f.base_regressor(q, qd, qdd)])
    fresh = RecursiveFormulation.of(desc)
    Yf = ca.Function("Yb", [q, qd, qdd], [fresh.base_regressor(q, qd, qdd)])
    assert Yb.str(True) == Yf.str(True)
    other = RecursiveFormulation.of(desc).base_parameters()  # on symbols of its own
    base = f.base_parameters()
    assert base.columns == other.columns
    np.testing.assert_array_equal(base.matrix, other.matrix)


@pytest.mark.parametrize("name", ["double_pendulum", "arm3", "hand"])
def test_aba_is_the_sympy_forward_dynamics_and_the_cholesky_route(models, name: str) -> None:
    """recursive.aba, as forward_dynamics' route takes it (friction in the efforts,
    armature in the pivots), against the SymPy Lagrangian's M^-1 (u - h) (numpy's
    solve) and the CRBA's Cholesky route, rtol 1e-12; its pivots D are > 0 and their
    product is det M (the pivots of M along the tree). arm3 has a prismatic joint, a
    tilted axis, armature and friction; hand a branched tree with a prismatic joint and
    armature; the double pendulum none, so its articulated inertias' axis rows are
    written as 0."""
    import sympy as sp

    from ctcgen.model.formulation import cholesky_solve

    desc = load_description(ROOT / "examples" / f"{name}.yaml")
    dyn, f, n = models(name), RecursiveFormulation.of(desc), desc.nq
    q, qd, u = (ca.SX.sym(s, n) for s in ("q", "qd", "u"))
    qdd, D = f.forward_dynamics_aba(q, qd, u)
    _, solved = cholesky_solve(f.mass_matrix(q), u - f.nonlinear_effects(q, qd), f.parents)
    fun = ca.Function("fd", [q, qd, u], [qdd, D, solved])
    M_h = sp.lambdify([dyn.q, dyn.qd], [dyn.M, dyn.h], "numpy", cse=True)
    Q, QD, U = _states(n, 10)
    for i in range(len(Q)):
        a, d, c = (np.array(x)[:, 0] for x in fun(Q[i], QD[i], U[i]))
        M, h = (np.array(x, dtype=float) for x in M_h(Q[i], QD[i]))
        want = np.linalg.solve(M, U[i] - h[:, 0])
        _close(a, want)
        _close(a, c)
        assert (d > 0).all()
        np.testing.assert_allclose(np.prod(d), np.linalg.det(M), rtol=RTOL)


def test_aba_with_parameters_at_run_time_is_the_literal_one() -> None:
    """With pi read at run time (armature and friction among them), the ABA at the
    description's pi gives the literal build's qdd and pivots, rtol 1e-12; at another
    pi, the Cholesky route's qdd for that pi."""
    from ctcgen.model.formulation import cholesky_solve

    desc = load_description(ROOT / "examples" / "arm3.yaml")
    literal, runtime = RecursiveFormulation.of(desc), RecursiveFormulation.of(desc, True)
    n = desc.nq
    q, qd, u = (ca.SX.sym(s, n) for s in ("q", "qd", "u"))
    p = runtime.params
    _, solved = cholesky_solve(runtime.mass_matrix(q), u - runtime.nonlinear_effects(q, qd),
                               runtime.parents)
    fun = ca.Function("fd", [p, q, qd, u], [*runtime.forward_dynamics_aba(q, qd, u), solved])
    ref = ca.Function("fd", [q, qd, u], list(literal.forward_dynamics_aba(q, qd, u)))
    pi = literal.parameters()
    other = pi * np.linspace(0.8, 1.3, pi.size)  # every mass, moment and joint term changed
    Q, QD, U = _states(n, 5)
    for i in range(len(Q)):
        a, d, _ = (np.array(x)[:, 0] for x in fun(pi, Q[i], QD[i], U[i]))
        a0, d0 = (np.array(x)[:, 0] for x in ref(Q[i], QD[i], U[i]))
        _close(a, a0)
        _close(d, d0)
        b, _, c = (np.array(x)[:, 0] for x in fun(other, Q[i], QD[i], U[i]))
        _close(b, c)


def test_the_frame_variants_of_the_body_local_coriolis_route() -> None:
    """Each variant of :func:`local_frames` (origins moved along the axes, pairs met at
    depth 2, the rates and momenta relative to each subtree's root) on a branched tree
    with origins off and along their axes, a general axis and a prismatic joint: C
    against the numeric reference (rtol 1e-12) and Mdot - 2 C skew, Mdot by AD of the
    plain model's M (1e-12 of |Mdot|); the variants are routes of coriolis_matrix, and
    moving the origins changes the model's offsets, not M."""
    from ctcgen.model.recursive import along_axes, coriolis_local, local_frames

    desc = load_description(ROOT / "tests" / "fixtures" / "offset_tree.yaml")
    model, n = Model.of(desc), desc.nq
    variants = local_frames(model, symmetric=True)
    assert [name for name, *_ in variants] == [
        "origins on axes", "pairs met at depth 2, origins on axes", "relative motions",
        "origins on axes, relative motions",
        "pairs met at depth 2, origins on axes, relative motions"]
    shifted = along_axes(model)
    assert shifted is not None and sum(np.count_nonzero(b.translation) for b in shifted.bodies) \
        < sum(np.count_nonzero(b.translation) for b in model.bodies)
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    routes = coriolis_routes(model, q, qd, crba(model, q))
    assert {f"body_local, {name}" for name, *_ in variants} <= set(routes)
    f = ca.Function("c", [q, qd], [ca.jtimes(crba(model, q), q, qd), crba(shifted, q),
                                   crba(model, q)]
                    + [coriolis_local(m, q, qd, meet, rel) for _, m, meet, rel in variants])
    ref = NumericReference(desc)
    Q, QD, _ = _states(n, 6)
    for i in range(len(Q)):
        Mdot, M_shifted, M, *Cs = (np.array(x) for x in f(Q[i], QD[i]))
        _close(M_shifted, M)
        for C in Cs:
            _close(C, ref.coriolis_matrix(Q[i], QD[i])[0])
            N = Mdot - 2 * C
            assert np.abs(N + N.T).max() <= 1e-12 * np.abs(Mdot).max()


def test_the_origins_on_axes_route_is_the_sympy_c() -> None:
    """rrbot.urdf (two parallel joints, origins along their axes): the body-local route on
    its origins moved along the axes, and with the rates relative to each subtree's root,
    against the SymPy Lagrangian's C, rtol 1e-12."""
    import sympy as sp

    from ctcgen.model.dynamics import derive
    from ctcgen.model.recursive import coriolis_local, local_frames

    desc = load_description(ROOT / "examples" / "rrbot.urdf")
    dyn, model, n = derive(desc), Model.of(desc), desc.nq
    variants = local_frames(model, symmetric=True)
    assert [name for name, *_ in variants] == [
        "origins on axes", "relative motions", "origins on axes, relative motions"]
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    f = ca.Function("c", [q, qd], [coriolis_local(m, q, qd, meet, rel)
                                   for _, m, meet, rel in variants])
    want = sp.lambdify([dyn.q, dyn.qd], dyn.C, "numpy", cse=True)
    Q, QD, _ = _states(n, 10)
    for i in range(len(Q)):
        for C in f(Q[i], QD[i]):
            _close(np.array(C), np.array(want(Q[i], QD[i]), dtype=float))


def test_no_frame_variants_beyond_the_body_limit(monkeypatch) -> None:
    """A tree of more than LOCAL_FRAMES_MAX_BODIES bodies searches no frame variant (their
    search grows with the tree): coriolis_matrix keeps its plain routes, body_local
    among them, and the derivatives no variant."""
    from ctcgen.model import recursive

    desc = load_description(ROOT / "tests" / "fixtures" / "offset_tree.yaml")
    model, n = Model.of(desc), desc.nq
    assert recursive.local_frames(model, symmetric=True)
    monkeypatch.setattr(recursive, "LOCAL_FRAMES_MAX_BODIES", len(model.bodies) - 1)
    assert recursive.local_frames(model, symmetric=False) == []
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    routes = coriolis_routes(model, q, qd, crba(model, q))
    assert "body_local" in routes and not any(r.startswith("body_local,") for r in routes)
    assert recursive.cheapest_derivatives(model, q, qd, qdd) == []
