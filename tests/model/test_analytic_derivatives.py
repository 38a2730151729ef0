"""The analytic route of the derivative kernels (ctcgen.model.recursive.rnea_derivatives,
the recursion in body-local spatial algebra) forced, against the AD route of the same
table code (ctcgen.codegen.functions): the same function, so rtol 1e-12 of each
output's largest entry, at random states far from any special pose. On the double
pendulum (planar), arm3 (non-parallel axes, off-diagonal inertia, a prismatic joint, a
fixed tool merged into its body) and the hand (a branching tree, a prismatic joint in a
branch, a general axis, armature and viscous and Coulomb friction), with the
description's numbers as literals and, for the hand, read from pi at run time.

The compiled kernels, whichever route they take, are checked against central
differences (tests/model/test_derivatives.py), the complex-step derivatives of the
numpy reference (ctcgen verify) and Pinocchio (tests/e2e/test_pinocchio.py)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ctcgen.codegen import functions
from ctcgen.codegen.kernels import INPUTS, recursive_kernels
from ctcgen.description import load_description
from ctcgen.model import formulation
from ctcgen.model.recursive import RecursiveFormulation

from helpers import ROOT

RTOL = 1e-12
ROUTES = ("AD", "AD, du/dqd = 2 C", "analytic")


def _candidates(monkeypatch: pytest.MonkeyPatch, build, f, x) -> dict:
    """Every candidate route the table's builder offers, by name (``cheapest``
    intercepted, so each route is evaluated whatever its count)."""
    seen: dict = {}

    def every(inputs, names, candidates):
        seen.update(inputs=inputs, candidates=dict(candidates))
        return formulation.Route("analytic", candidates["analytic"], {})

    monkeypatch.setattr(formulation, "cheapest", every)
    build(f, x)
    return seen


@pytest.mark.parametrize("source, runtime", [("double_pendulum.yaml", False),
                                             ("arm3.yaml", False), ("hand.yaml", False),
                                             ("hand.yaml", True)])
@pytest.mark.parametrize("law", [False, True])
def test_the_analytic_route_is_the_ad_route(monkeypatch, source: str, runtime: bool,
                                            law: bool) -> None:
    desc = load_description(ROOT / "examples" / source)
    f, n = RecursiveFormulation.of(desc, runtime), desc.nq
    x = {name: ca.SX.sym(name, n) for name in INPUTS}
    if runtime:
        x["p"] = f.params
    build = functions._ct_derivatives if law else functions._id_derivatives
    seen = _candidates(monkeypatch, build, f, x)
    assert set(seen["candidates"]) == set(ROUTES)
    g = ca.Function("g", seen["inputs"],
                    [ca.densify(e) for r in ROUTES for e in seen["candidates"][r]])
    rng = np.random.default_rng(n)
    for _ in range(5):
        values = [rng.uniform(-2, 2, int(v.numel())) for v in seen["inputs"]]
        if runtime:
            values[0] = f.parameters()
        if law:  # positive gains: kp, kv come first after p
            k = 1 if runtime else 0
            values[k], values[k + 1] = np.abs(values[k]) * 50, np.abs(values[k + 1]) * 10
        out = [np.array(o) for o in g(*values)]
        ad = out[:2]
        for r in range(1, len(ROUTES)):
            for mine, ref in zip(out[2 * r:2 * r + 2], ad, strict=True):
                np.testing.assert_allclose(mine, ref, rtol=RTOL,
                                           atol=RTOL * np.abs(ref).max())


def test_the_build_records_every_route_and_takes_the_cheapest() -> None:
    """The table's two derivative kernels on the hand: each route's count recorded, the
    fewest taken (the analytic one here, fewer than both AD routes)."""
    desc = load_description(ROOT / "examples" / "hand.yaml")
    names = ("inverse_dynamics_derivatives", "computed_torque_derivatives")
    ks = recursive_kernels(desc, names=frozenset(names))
    for name in names:
        counts = {k.split("(", 1)[1].rstrip(")"): v
                  for k, v in ks.operations[name].items() if "(" in k}
        assert set(counts) == set(ROUTES)
        assert ks.chosen[name] == "recursive (analytic)"
        assert counts["analytic"] == min(counts.values()) == ks.op_count(name)


def test_the_frame_variants_are_the_ad_derivatives() -> None:
    """Each variant of the analytic recursion on other frames (ctcgen.model.recursive
    .local_frames: origins moved along the axes, the upper or all pairs met at depth 2, on
    the plain model and on the moved one) on
    a branched tree with origins off and along their axes, a general axis and a prismatic
    joint, against CasADi's AD of the Newton-Euler recursion (rtol 1e-12 of each
    output's largest entry); the build offers the cheapest of them on each model (the
    plain one, the origins moved) as further routes."""
    from ctcgen.model.recursive import local_frames, rnea, rnea_derivatives

    desc = load_description(ROOT / "tests" / "fixtures" / "offset_tree.yaml")
    f, n = RecursiveFormulation.of(desc), desc.nq
    model = f.model
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    variants = local_frames(model, symmetric=False)
    assert len(variants) == 5
    u = rnea(model, q, qd, qdd)
    outs = [ca.jacobian(u, q), ca.jacobian(u, qd)]
    for _, m, meet, _ in variants:
        outs += list(rnea_derivatives(m, q, qd, qdd, meet))
    g = ca.Function("g", [q, qd, qdd], [ca.densify(e) for e in outs])
    rng = np.random.default_rng(7)
    for _ in range(5):
        out = [np.array(o) for o in g(*(rng.uniform(-2, 2, n) for _ in range(3)))]
        for k, mine in enumerate(out[2:]):
            ref = out[k % 2]
            np.testing.assert_allclose(mine, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())
    x = {name: ca.SX.sym(name, n) for name in INPUTS}
    route = functions._id_derivatives(f, x)
    framed = f.rnea_derivatives_framed(x["q"], x["qd"], x["qdd"])
    assert [name.endswith("origins on axes") for name, _ in framed] == [False, True]
    for name, _ in framed:
        assert name in {name for name, *_ in variants}
        assert f"analytic, {name}" in route.operations
    assert route.operations[route.name] == min(route.operations.values())
