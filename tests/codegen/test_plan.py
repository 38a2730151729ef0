"""The plan (ctcgen.codegen.plan): each analysis against an independent computation,
the one shared sample, pi's layout, the sampling box, and the manifest round trip."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.codegen import plan as pl
from ctcgen.codegen.emit import build_manifest
from ctcgen.codegen.kernels import recursive_kernels
from ctcgen.control import rates
from ctcgen.control import robust as rb
from ctcgen.control.adaptive import ADAPTATION, LEAKAGE
from ctcgen.core.errors import CodegenError
from ctcgen.core.settling import settling_constant
from ctcgen.model import parameters as mp
from ctcgen.model.parameters import Layout, sampling_box
from ctcgen.model.recursive import RecursiveFormulation
from ctcgen.model.reference import NumericReference

from helpers import ROOT, RTOL

#: The double pendulum (no joint limits) with link, joint and payload uncertainty.
UNCERTAIN = """
uncertainty:
  links: {upper: {mass: 0.1}, lower: {mass: {absolute: 0.05}}}
  joints: {shoulder: {viscous: 0.05, coulomb: 0.02}}
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, object, pl.Plan]:
    """(description, kernel set, plan) of the uncertain double pendulum."""
    path = tmp_path_factory.mktemp("plan") / "double_pendulum.yaml"
    path.write_text((ROOT / "examples" / "double_pendulum.yaml").read_text() + UNCERTAIN)
    desc = ctcgen.load_description(path)
    ks = recursive_kernels(desc)
    return desc, ks, pl.make_plan(desc, ks, "double")


# --------------------------------------------------------------------------- the sample


def test_sampling_box_is_the_limits_else_pi_or_half_a_metre() -> None:
    """arm3: a revolute joint limited to +-pi, one to +-2 rad, a prismatic one to
    [0, 0.2] m; with the limits removed: +-pi rad and +-0.5 m."""
    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    lo, hi = sampling_box(desc.actuated)
    assert lo.tolist() == [-math.pi, -2.0, 0.0] and hi.tolist() == [math.pi, 2.0, 0.2]
    lo, hi = mp.limits_box(np.full(3, -np.inf), np.full(3, np.inf),
                           np.array([True, True, False]))
    assert lo.tolist() == [-math.pi, -math.pi, -0.5] and hi.tolist() == [math.pi, math.pi, 0.5]
    # one finite side only: that side kept, the other from the rule
    lo, hi = mp.limits_box(np.array([-1.0, -np.inf]), np.array([np.inf, 0.25]),
                           np.array([True, False]))
    assert lo.tolist() == [-1.0, -0.5] and hi.tolist() == [math.pi, 0.25]


def test_every_sampler_draws_within_the_one_box() -> None:
    """The base map's states, the robust bound's configurations, the control-rate
    report's and verify's states all lie in sampling_box, and each reaches close to its
    faces (so none uses a narrower box of its own)."""
    from ctcgen.commands.verify import sample_states

    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    lo, hi = sampling_box(desc.actuated)
    s = pl.draw(desc)
    verify_q = sample_states(desc, 300, seed=1)["q"][:300]  # the random ones (then edges)
    for q in (s.q, s.robust.q, s.configurations, verify_q):
        assert np.all(q >= lo) and np.all(q <= hi)
        assert np.all(q.min(axis=0) < lo + 0.1 * (hi - lo))
        assert np.all(q.max(axis=0) > hi - 0.1 * (hi - lo))
    assert np.array_equal(s.lower, lo) and np.array_equal(s.upper, hi)


def test_the_plan_draws_one_sample(built: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    """make_plan draws each kind of state once (sample_states, robust.samples,
    rates.joint_samples one call each), and with a sample given, none: every analysis
    evaluates the sample it is handed."""
    desc, ks, _ = built
    calls: dict[str, int] = {}

    def counting(module: object, name: str) -> None:
        original = getattr(module, name)

        def wrapper(*args: object, **kwargs: object) -> object:
            calls[name] = calls.get(name, 0) + 1
            return original(*args, **kwargs)
        monkeypatch.setattr(module, name, wrapper)

    counting(pl, "sample_states")
    counting(mp, "sample_states")
    counting(rb, "samples")
    counting(rates, "joint_samples")
    p = pl.make_plan(desc, ks, "double")
    assert calls == {"sample_states": 1, "samples": 1, "joint_samples": 1}
    calls.clear()
    again = pl.make_plan(desc, ks, "float", p.sample)
    assert calls == {} and again.sample is p.sample
    assert again.robust.constants == p.robust.constants


def test_the_sample_round_trips_through_the_manifest(built: tuple) -> None:
    """The manifest's "sample" draws the same states again, bit for bit; a recorded box
    that this ctcgen would not draw is refused."""
    desc, _, p = built
    entry = build_manifest(desc, built[1], "double", plan=p)["sample"]
    again = pl.Sample.from_manifest(entry, desc)
    for a, b in ((again.q, p.sample.q), (again.qd, p.sample.qd), (again.qdd, p.sample.qdd),
                 (again.robust.q, p.sample.robust.q), (again.robust.s, p.sample.robust.s),
                 (again.robust.directions, p.sample.robust.directions),
                 (again.configurations, p.sample.configurations)):
        assert a.shape == b.shape and np.array_equal(a, b)
    assert entry["states"] == mp.STATES and entry["seed"] == mp.SEED
    assert entry["robust"] == {"configurations": rb.CONFIGURATIONS + 4,
                               "directions": rb.DIRECTIONS, "plants": 2 ** 3 + rb.INTERIOR,
                               "seed": rb.SEED}  # 3 groups: the vertices, then interior
    with pytest.raises(CodegenError, match="rebuild"):
        pl.Sample.from_manifest({**entry, "robust": {**entry["robust"], "seed": 1}}, desc)


# --------------------------------------------------------------------------- the analyses


def test_robust_constants_are_the_reference_bounds(built: tuple) -> None:
    """The plan's bound (from the generated regressor) equals the bound computed from
    each plant's own numpy Newton-Euler model at the plan's samples (rtol 1e-9), and the
    constants are design() of it, rounded."""
    desc, ks, p = built
    reference = rb.reference_bounds(desc, p.sample.robust)
    kernel = rb.kernel_bounds(desc, ks.functions["regressor"], None, p.sample.robust)
    assert reference is not None and kernel is not None and p.robust.bounds is not None
    np.testing.assert_allclose(kernel.as_tuple(), reference.as_tuple(), rtol=RTOL)
    assert reference.alpha > 0 and reference.phi0 > 0
    assert p.robust.bounds == kernel.rounded()
    for f in ("alpha", "phi0", "phi1", "phi2", "mass_min", "mass_max"):
        assert getattr(p.robust.bounds, f) >= getattr(reference, f) * (1 - RTOL)
        assert getattr(p.robust.bounds, f) <= getattr(reference, f) * (1 + 1e-2)
    assert p.robust.constants == rb.design(desc, p.robust.bounds)
    assert p.robust.mass_range == (p.robust.bounds.mass_min, p.robust.bounds.mass_max)


def test_without_uncertainty_rho_is_zero_and_the_mass_range_is_m() -> None:
    """The pendulum (no uncertainty): zero bounds, and M's range = m l^2 + armature (M
    is constant), rounded up."""
    desc = ctcgen.load_description(ROOT / "examples" / "pendulum.yaml")
    p = pl.make_plan(desc, recursive_kernels(desc), "double")
    r = p.robust.constants
    assert p.robust.bounds is None and (r.alpha, r.phi0, r.phi1, r.phi2) == (0, 0, 0, 0)
    m = float(NumericReference(desc).mass_matrix(np.zeros((1, 1)))[0, 0, 0])
    lo, hi = p.robust.mass_range
    assert m <= lo <= m * (1 + 1e-2) and lo == hi
    assert "no uncertainty" in p.to_manifest()["robust"]["origin"]


def test_adaptive_defaults_follow_the_documented_formula(built: tuple) -> None:
    """lam = P / t_s, kd = lam (K_D(q) = lam M(q)), gamma_b = adaptation mean(lam)^2 /
    g_b with g_b = mean over the states of (Y_b^T M^-1 Y_b)_bb, leak = leakage
    adaptation mean(lam): recomputed here from the numpy reference's M and base
    regressor at the plan's states, M^-1 by LAPACK (rtol 1e-9)."""
    desc, _, p = built
    s, a = p.sample, p.adaptive.default
    num = NumericReference(desc)
    t_s = np.array(desc.controller.settling_time, dtype=float) * np.ones(desc.nq)
    lam = settling_constant(desc.controller.threshold) / t_s
    m = np.max(np.diagonal(num.mass_matrix(s.q), axis1=1, axis2=2), axis=0)
    Yb = num.base_regressor_sl(s.q, s.qd, s.qd, s.qdd)  # (N, nq, nb)
    g = np.mean(np.einsum("nib,nib->nb", Yb, np.linalg.solve(num.mass_matrix(s.q), Yb)), axis=0)
    np.testing.assert_allclose(a.lam, lam, rtol=RTOL)
    np.testing.assert_allclose(p.adaptive.scaling.inertia, m, rtol=RTOL)
    np.testing.assert_array_equal(a.kd, a.lam)
    np.testing.assert_allclose(a.gamma, ADAPTATION * np.mean(lam) ** 2 / g, rtol=RTOL)
    np.testing.assert_allclose(a.leak, LEAKAGE * ADAPTATION * np.mean(lam), rtol=RTOL)
    f = RecursiveFormulation.of(desc)
    np.testing.assert_allclose(a.nominal, f.base_parameters().to_base(f.parameters()),
                               rtol=RTOL)


def test_the_rate_report_is_the_reference_models(built: tuple) -> None:
    """The plan's control-rate report (M from the kernels at the plan's configurations)
    reads as the one from the numpy reference's M at the same configurations, and its
    per-joint inertia m agrees to rtol 1e-9."""
    desc, _, p = built
    num = NumericReference(desc)
    ref = rates.damping(desc, num.mass_matrix, p.sample.configurations)
    got = rates.damping(desc, rates.kernelset_mass_matrix(built[1]), p.sample.configurations)
    np.testing.assert_allclose([j.inertia for j in got.joints], [j.inertia for j in ref.joints],
                               rtol=RTOL)
    report = rates.rate_report(ref, desc.controller.settling_time, desc.controller.threshold,
                               pl.FIRMWARE_RATE_HZ)
    assert pl.rate_manifest(p.rates) == pl.rate_manifest(report)


def test_a_builds_rate_analysis_reads_its_recorded_sample(built: tuple) -> None:
    """rates.damping of a build's manifest (what tune, simulate and check run) evaluates
    M at the configurations the manifest's "sample" records: the plan's, and a narrower
    recorded box gives configurations within it."""
    desc, ks, p = built
    m = build_manifest(desc, ks, "double", plan=p)
    num = NumericReference(desc)
    seen: list[np.ndarray] = []

    def mass(q: np.ndarray) -> np.ndarray:
        seen.append(q)
        return num.mass_matrix(q)

    rates.damping(m, mass)
    assert np.array_equal(seen[0], p.sample.configurations)
    narrow = {**m, "sample": {**m["sample"], "lower": [-0.1, -0.2], "upper": [0.1, 0.2]}}
    rates.damping(narrow, mass)
    assert seen[1].shape == seen[0].shape
    assert np.all(np.abs(seen[1]) <= [0.1, 0.2]) and np.abs(seen[1][:, 1]).max() > 0.15


def test_tree_and_blocks() -> None:
    """Two subtrees [0, 2) and [2, 4): blocks per joint; one subtree, or subtrees that are
    not contiguous: None."""
    assert pl.blocks([-1, 0, -1, 2]) == [[0, 2], [0, 2], [2, 4], [2, 4]]
    assert pl.blocks([-1, 0, 1]) is None
    assert pl.blocks([-1, -1, 0]) is None  # joint 2 hangs from joint 0: not contiguous
    hand = ctcgen.load_description(ROOT / "examples" / "hand.yaml")
    t = pl.tree(hand)
    assert t["branched"] and len(t["parents"]) == hand.nq
    assert t["subtrees"] == len({tuple(b) for b in t["blocks"] or [[0, hand.nq]]})


# --------------------------------------------------------------------------- the layout


def test_layout_names_every_entry_of_pi() -> None:
    """Layout's indices pick pi's names: body i's ten start with m_<link i>, joint j's
    are viscous_, coulomb_, armature_<joint j>; the manifest's "layout" gives it back."""
    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    names = RecursiveFormulation.of(desc).parameter_names()
    layout = Layout(desc.nq)
    assert layout.n_params == len(names) == 13 * desc.nq and layout.n_body == 10 * desc.nq
    assert Layout.of_params(len(names)) == layout
    for i in range(desc.nq):
        assert names[layout.body(i)][0].startswith("m_")
        assert len(names[layout.body(i)]) == Layout.BODY
    for j, joint in enumerate(desc.actuated):
        assert [names[layout.index(f, j)] for f in Layout.JOINT_FIELDS] == [
            f"viscous_{joint.name}", f"coulomb_{joint.name}", f"armature_{joint.name}"]
        assert list(names[layout.joint(j)]) == [names[layout.index(f, j)]
                                                for f in Layout.JOINT_FIELDS]
    assert [names[k] for k in range(*layout.of("coulomb").indices(len(names)))] == [
        f"coulomb_{j.name}" for j in desc.actuated]
    entry = {"names": list(names), "layout": layout.manifest()}
    assert Layout.from_manifest(entry) == layout
    assert Layout.from_manifest({"names": list(names)}) == layout  # an older manifest
    with pytest.raises(ValueError, match="rebuild"):
        Layout.from_manifest({"names": list(names), "layout": {**layout.manifest(),
                                                               "viscous": 0}})
    with pytest.raises(ValueError, match="not a multiple"):
        Layout.of_params(14)


# --------------------------------------------------------------------------- the manifest


def test_the_manifest_is_the_plan_serialised(built: tuple) -> None:
    """Every number the manifest holds of the plan reads back to the plan's values: the
    robust constants and adaptive defaults from their C literals, the layout, the tree,
    the sizes."""
    desc, ks, p = built
    m = build_manifest(desc, ks, "double", plan=p)
    r = p.robust.constants
    assert [pl.from_literal(x) for x in m["robust"]["literals"]] == [getattr(r, f)
                                                                      for f in r.FIELDS]
    for k in pl.ADAPTIVE_FIELDS:
        np.testing.assert_array_equal([pl.from_literal(x) for x in m["adaptive"]["default"][k]],
                                      getattr(p.adaptive.default, k))
    assert Layout.from_manifest(m["parameters"]) == p.layout
    assert m["tree"] == p.tree and m["tree"]["parents"] == [-1, 0]
    assert {s["name"]: s["value"] for s in m["sizes"]} == p.sizes
    assert p.sizes["nq"] == 2 and p.sizes["np"] == 26
    assert m["controller"]["P"] == p.P
    with pytest.raises(CodegenError, match="plan is for double"):
        build_manifest(desc, ks, "float", plan=p)


def test_float_literals_read_back() -> None:
    assert pl.from_literal(pl.c_literal(0.1, "float")) == 0.1
    assert pl.from_literal(pl.c_literal(3.0, "double")) == 3.0
    assert pl.from_literal("-INFINITY") == -np.inf and pl.from_literal("INFINITY") == np.inf


def test_runtime_params_headings_follow_the_layout(tmp_path: Path) -> None:
    """--params runtime: the struct's comments open each body's ten fields and each
    joint's three, where the layout puts them."""
    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    pars = RecursiveFormulation.of(desc)
    from ctcgen.model.parameters import Parameters
    p = Parameters(pars.parameter_names(), pars.parameters(), pars.base_parameters())
    entry = pl.runtime_params(desc, p, "double")
    heads = {k: f["heading"] for k, f in enumerate(entry["fields"]) if f["heading"]}
    assert heads == {0: "0: body upper", 10: "1: body lower", 20: "joint shoulder",
                     23: "joint elbow"}


def test_verify_evaluates_the_defaults_at_the_builds_sample(built: tuple) -> None:
    """verify's rows of the defaults (robust constants, adaptive settings) get the
    sample the build's manifest records; a manifest without one (an older build) gets
    the default draw."""
    from ctcgen.codegen.functions import TABLE
    from ctcgen.commands.verify import build_sample

    desc, ks, p = built

    from types import SimpleNamespace

    for kernel in (SimpleNamespace(manifest=build_manifest(desc, ks, "double", plan=p)),
                   SimpleNamespace(manifest={})):
        s = build_sample(kernel, desc)
        assert np.array_equal(s.q, p.sample.q) and np.array_equal(s.robust.q, p.sample.robust.q)
    m = build_manifest(desc, ks, "double", plan=p)
    narrow = {**m["sample"], "lower": [-0.1, -0.2], "upper": [0.1, 0.2]}
    s = build_sample(SimpleNamespace(manifest={**m, "sample": narrow}), desc)
    for q in (s.q, s.robust.q, s.configurations):  # the recorded box, not the default's
        assert np.all(np.abs(q) <= [0.1, 0.2]) and np.abs(q[:, 1]).max() > 0.15
    # the adaptive row at the build's states is the plan's default, from the reference
    row = next(f for f in TABLE if f.name == "default_adaptive").reference
    from ctcgen.codegen.functions import adaptive_row
    got = row(NumericReference(desc), {"sample": p.sample})
    np.testing.assert_allclose(got, adaptive_row(p.adaptive.default), rtol=RTOL)
