"""The robust computed-torque law (issue 16, part 2): its sampled bound, the law in C, its
ultimate bound in closed loop, the law selection (scenario, ``--law``, firmware).

The issue's test is
:func:`test_robust_law_stays_within_its_ultimate_bound_where_the_plain_law_does_not`:
arm3 with its three outer links' masses known to +-20 %, the plant at the heavy extreme,
continuous control. Tolerances: the law against the numpy reference at 1e-10 (as
``ctcgen verify``); the sampled bound from the generated regressor against each plant's
own Newton-Euler model at 1e-12 (same samples, roundoff of differences of M only).
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ctcgen
from ctcgen.bindings.kernel import KernelError
from ctcgen.cli import main
from ctcgen.codegen.kernels import recursive_kernels
from ctcgen.commands.scenario import PlantSpec, load_scenario, plant_description
from ctcgen.commands.simulate import simulate, simulate_laws
from ctcgen.commands.verify import verify
from ctcgen.control import robust as rb
from ctcgen.control.gains import (
    Robust,
    auxiliary_input,
    robust_auxiliary,
    weighted_norm,
)
from ctcgen.control.laws import LAWS
from ctcgen.core.errors import CtcgenError
from ctcgen.model.reference import NumericReference

from helpers import ROOT, numbers_only_cflags, robot_data

UNCERTAIN_ARM3 = """
uncertainty:
  links: {upper_arm: {mass: 0.2}, forearm: {mass: {absolute: 0.14}}, tool: {mass: 0.2}}
  joints: {extend: {viscous: 1.0}}
"""

#: The plant of the issue's test: every uncertain mass at its heavy extreme (+20 %), and
#: the prismatic joint's damping off by its stated +-1 N s/m.
HEAVY_PLANT = """
plant:
  links: {upper_arm: {mass_scale: 1.2}, forearm: {mass_scale: 1.2}, tool: {mass_scale: 1.2}}
  joints: {extend: {viscous: 6.0}}
"""

SCENARIO = """horizon: 4.0
dt: 0.0002
control_rate: continuous
initial: {q: [0.0, 0.3, 0.1]}
controller: {boundary_layer: 0.002}
reference:
  - {joint: yaw, sinusoid: {amplitude: 0.8, frequency: 0.4}}
  - {joint: shoulder, sinusoid: {amplitude: 0.6, frequency: 0.3, offset: 0.3}}
  - {joint: extend, sinusoid: {amplitude: 0.05, frequency: 0.5, offset: 0.1}}
"""


def _robot(tmp_path: Path, name: str, extra: str) -> Path:
    path = tmp_path / f"{name}_uncertain.yaml"
    path.write_text((ROOT / "examples" / f"{name}.yaml").read_text() + extra)
    return path


#: The flags of this module's builds of arm3 and of its plants: it checks numbers,
#: messages and headers, not speed (numbers_only_cflags: the same IEEE results as the
#: default flags, for a fraction of the compile). Part of a build's fingerprint, so the
#: same in every test here (``_numbers_only``).
CFLAGS = numbers_only_cflags("arm3", "arm3_plant")


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CTCGEN_CFLAGS", CFLAGS)


@pytest.fixture(scope="module")
def arm3(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """arm3 with UNCERTAIN_ARM3, built once: (description, build folder)."""
    tmp = tmp_path_factory.mktemp("arm3u")
    path = _robot(tmp, "arm3", UNCERTAIN_ARM3)
    out = tmp / "build"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", CFLAGS)
        ctcgen.build(path, out, quiet=True, resources=False)  # not read here
    return path, out


# --------------------------------------------------------------------------- the bound


def test_sampled_bound_from_the_regressor_is_each_plants_own_model(tmp_path: Path) -> None:
    """Links (relative and absolute), a payload and joint friction: the generated
    regressor's bound equals the one from every plant's own description through the numpy
    Newton-Euler model, at the same samples; and a sampled plant is what the scenario's
    plant machinery builds for the same mass scales."""
    path = _robot(tmp_path, "double_pendulum", """
uncertainty:
  links: {upper: {mass: 0.1}, lower: {mass: {absolute: 0.05}}}
  joints: {shoulder: {viscous: 0.05, coulomb: 0.02}}
  payload: {link: lower, mass: 0.1, com: [0.1, 0, 0], inertia: {ixx: 0.001, iyy: 0.001, izz: 0.001}}
""")
    desc = ctcgen.load_description(path)
    kernel = rb.kernel_bounds(desc, recursive_kernels(desc, names=frozenset({"regressor"}))
                              .functions["regressor"])
    reference = rb.reference_bounds(desc)
    assert kernel is not None and reference is not None
    assert np.allclose(kernel.as_tuple(), reference.as_tuple(), rtol=1e-12, atol=0)
    assert all(x > 0 for x in kernel.as_tuple())  # every term is exercised
    assert 0 < kernel.alpha < 1
    # the point (upper +10 %, lower -50 g, no payload, no friction change) is the
    # plant that scenario.plant_description builds with these mass scales
    box = rb.groups(desc)
    assert [g.name for g in box] == ["link upper", "link lower", "payload on lower",
                                     "joint shoulder"]
    lower = desc.link("lower").mass
    s = np.array([0.1, -0.05 / lower, 0.0, 0.0])
    ours = rb.plant(desc, box, s)
    theirs = plant_description(desc, PlantSpec(mass_scale={"upper": 1.1,
                                                           "lower": 1 - 0.05 / lower}))
    q = np.random.default_rng(1).uniform(-2, 2, (16, 2))
    assert np.allclose(NumericReference(ours).mass_matrix(q),
                       NumericReference(theirs).mass_matrix(q), rtol=1e-14, atol=0)


def test_alpha_of_one_or_more_is_refused_at_build(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """A pendulum whose only mass may be 60 % lighter: |M^-1 dM| = 0.6 / 0.4 = 1.5, which no
    rho covers; the build says where and why, exits 2 and writes nothing."""
    path = _robot(tmp_path, "pendulum", "uncertainty:\n  links: {rod: {mass: 0.6}}\n")
    line = path.read_text().splitlines().index("uncertainty:") + 1
    out = tmp_path / "out"
    assert main(["build", str(path), "-o", str(out), "--no-compile", "-q"]) == 2
    err = capsys.readouterr().err
    assert (f"{path}:{line}:1: uncertainty: the stated uncertainty lets an eigenvalue of "
            "M^-1 dM reach 1.5 in modulus (>= 1, sampled)") in err, err
    assert not out.exists()


def test_uncertainty_errors_point_at_the_overlay(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """A URDF's uncertainty from an overlay: the refusal names the overlay's file, line
    and column (not the URDF's 1:1). Every moving link 60 % lighter: the eigenvalues of
    M^-1 dM are -0.6 / 0.4 = -1.5 at that vertex (the URDF has no armature)."""
    overlay = tmp_path / "ov.yaml"
    overlay.write_text("# the arm's uncertainty\nuncertainty:\n  links: {upper: {mass: 0.6}, "
                       "fore: {mass: 0.6}, tool: {mass: 0.6}}\n")
    out = tmp_path / "out"
    urdf = ROOT / "tests" / "fixtures" / "nuisance_urdf" / "clean.urdf"
    assert main(["build", str(urdf), "--overlay", str(overlay), "-o", str(out),
                 "--no-compile", "-q"]) == 2
    err = capsys.readouterr().err
    assert (f"{overlay}:2:1: uncertainty: the stated uncertainty lets an eigenvalue of "
            "M^-1 dM reach 1.5 in modulus (>= 1, sampled)") in err, err
    assert str(urdf) not in err
    assert not out.exists()


def _scaled_maxima(rng: np.random.Generator, scale: np.ndarray) -> tuple[rb.Bounds, float]:
    """:func:`ctcgen.control.robust._maxima` on random plants (S configurations, K plants, nq
    joints) in joint coordinates scaled by ``scale`` (q = diag(scale) q'), and the
    Euclidean alpha (the measure before issue 23) of the same plants."""
    S, K, D, nq = 6, 5, 4, scale.size
    A = rng.standard_normal((S, nq, nq))
    M0 = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(nq)
    B = rng.standard_normal((K, S, nq, nq))
    dM = 0.05 * (B + np.swapaxes(B, 2, 3))
    dG, dc = rng.standard_normal((K, S, nq)), rng.standard_normal((K, S, D, nq))
    db, dcoul = rng.uniform(-1, 1, (K, nq)), rng.uniform(-1, 1, (K, nq))
    n = rng.standard_normal((S, D, nq))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    T = np.diag(scale)  # efforts transform with T, velocities with T^-1
    M0s, dMs = T @ M0 @ T, T @ dM @ T
    bounds = rb._maxima(M0s, dMs, dG * scale, dc * scale, db * scale ** 2, dcoul * scale,
                        rb.weighted_directions(M0s, n))
    M = M0s[None] + dMs
    return bounds, float(np.max(np.linalg.norm(np.linalg.solve(M, dMs), ord=2, axis=(-2, -1))))


def test_the_bound_does_not_depend_on_the_joints_units_or_scales() -> None:
    """The same plants written in other joint units (a joint in mm, another in 1/30 of
    its unit): alpha and the phi are the same to roundoff (norms of the metric of M, and
    directions of qd drawn uniformly in that metric), the Euclidean alpha of before is
    not; alpha is the largest modulus of M^-1 dM's eigenvalues."""
    unit = np.ones(3)
    scaled = np.array([1.0, 1e-3, 30.0])
    ours, euclid = _scaled_maxima(np.random.default_rng(7), unit)
    theirs, euclid_scaled = _scaled_maxima(np.random.default_rng(7), scaled)
    assert np.allclose(ours.as_tuple(), theirs.as_tuple(), rtol=1e-9, atol=0)
    assert euclid_scaled > 10 * euclid
    rng = np.random.default_rng(7)  # the same draws: alpha is the spectral radius
    A = rng.standard_normal((6, 3, 3))
    M0 = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(3)
    B = rng.standard_normal((5, 6, 3, 3))
    dM = 0.05 * (B + np.swapaxes(B, 2, 3))
    radius = np.max(np.abs(np.linalg.eigvals(np.linalg.solve(M0[None] + dM, dM))))
    assert ours.alpha == pytest.approx(radius, rel=1e-12)


def _arm(robot: str) -> tuple[Any, Path, str]:
    """An arm of example-robot-data (skipped when it is not installed): its description,
    its URDF and the mimic policy to load it with."""
    rel, mimic = ARMS[robot]
    urdf = robot_data(rel)
    return ctcgen.load_description(urdf, mimic=mimic), urdf, mimic


ARMS = {"kinova": ("kinova_description/robots/kinova.urdf", "reject"),
        "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject"),
        "panda": ("panda_description/urdf/panda.urdf", "independent")}


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["kinova", "ur5", "panda"])
def test_twenty_percent_masses_give_alpha_a_quarter_on_real_arms(
        robot: str, tmp_path: Path) -> None:
    """Issue 23: every link with mass +-20 % on a 6-9 joint arm whose M is badly
    conditioned (the Kinova's eigenvalues span 8.8e-5 to 1.8 kg m^2). The eigenvalues of
    M^-1 dM are within 0.2 / 0.8 = 0.25 for any such plant, and reach it at the vertex
    where every link is 20 % light (M = 0.8 M^: the URDFs have no armature), so the
    sampled alpha is 0.25 to roundoff, where the Euclidean measure of before passed 1
    (the build was refused)."""
    plain, urdf, mimic = _arm(robot)
    links = [lk.name for lk in plain.links if lk.mass > 0 and lk.name != plain.root]
    assert all(j.armature == 0 for j in plain.actuated)
    overlay = tmp_path / "ov.yaml"
    overlay.write_text("uncertainty:\n  links:\n" +
                       "".join(f"    {name}: {{mass: 0.2}}\n" for name in links))
    desc = ctcgen.load_description(urdf, mimic=mimic, overlay=overlay)
    assert desc.uncertainty is not None and desc.uncertainty.path == str(overlay)
    bounds = rb.reference_bounds(desc)
    assert bounds is not None
    assert bounds.alpha == pytest.approx(0.25, rel=1e-12)
    assert bounds.mass_max / bounds.mass_min > 100  # badly conditioned
    r = rb.design(desc, bounds)
    assert r.alpha < 1
    if robot == "kinova":  # the figure: the Euclidean measure passes 1 at a vertex
        box = rb.groups(desc)
        sm = rb.samples(desc, box)
        M0 = NumericReference(desc).mass_matrix(sm.q)
        euclid = 0.0
        for s in sm.s[:16]:  # vertices of the box: some links heavy, others light
            M = NumericReference(rb.plant(desc, box, s)).mass_matrix(sm.q)
            euclid = max(euclid, float(np.max(np.linalg.norm(np.linalg.solve(M, M - M0),
                                                             ord=2, axis=(-2, -1)))))
        assert euclid > 1


@pytest.mark.slow
def test_sampled_bound_from_the_regressor_on_a_real_arm(tmp_path: Path) -> None:
    """The UR5 (6 joints) with its links +-20 % and a 2 kg payload: the generated
    regressor's bound is each plant's own Newton-Euler model's at 1e-12."""
    plain, urdf, mimic = _arm("ur5")
    links = [j.child for j in plain.actuated]
    overlay = tmp_path / "ov.yaml"
    overlay.write_text("uncertainty:\n  links:\n" +
                       "".join(f"    {name}: {{mass: 0.2}}\n" for name in links) +
                       f"  payload: {{link: {links[-1]}, mass: 2.0, com: [0, 0, 0.05]}}\n")
    desc = ctcgen.load_description(urdf, mimic=mimic, overlay=overlay)
    regressor = recursive_kernels(desc, names=frozenset({"regressor"})).functions["regressor"]
    kernel = rb.kernel_bounds(desc, regressor)
    reference = rb.reference_bounds(desc)
    assert kernel is not None and reference is not None
    assert np.allclose(kernel.as_tuple(), reference.as_tuple(), rtol=1e-12, atol=0)
    assert 0 < kernel.alpha < 1  # a payload only adds inertia: its eigenvalues < 1


def test_verify_checks_the_robust_rows(arm3: tuple[Path, Path]) -> None:
    """ctcgen verify compares robust_torque (both branches of the boundary layer) and
    robust_default (the sampled bound, from the reference) like the other functions."""
    path, out = arm3
    report = verify(ctcgen.load(out), ctcgen.load_description(path), n=200, policy="numeric")
    assert report.ok
    assert report.errors["robust_torque"] <= 1e-10
    assert report.errors["robust_default"] <= 1e-10


def test_header_documents_the_constants(arm3: tuple[Path, Path]) -> None:
    _, out = arm3
    header = (out / "arm3.h").read_text()
    text = " ".join(re.sub(r"\n \*+ ?", " ", header).split())  # the comments unwrapped
    k = ctcgen.load(out)
    r = k.robust_default()
    assert ("sampled (not proven) from the description's uncertainty (link upper_arm +-0.2; "
            "link forearm +-0.2; link tool +-0.2; joint extend friction)") in text
    macro = re.search(r"#define ARM3_ROBUST_DEFAULT \{([^}]*)\}", header)
    assert macro is not None
    values = [float(x) for x in macro.group(1).replace("\\", " ").split(",")]
    assert values == [getattr(r, f) for f in r.FIELDS]
    assert "int arm3_robust_torque(const arm3_gains_t *g, const arm3_robust_t *r," in header
    # the default boundary layer: rho at |a|_M = |qd|_M = sqrt(mass_max) times
    # 2 ms / mass_min (docs/control.md)
    m_min, m_max = k.manifest["robust"]["mass_range"]
    assert 0 < m_min < m_max
    assert r.epsilon == pytest.approx(2 * r.rho(np.sqrt(m_max), np.sqrt(m_max)) /
                                      (1000.0 * m_min), rel=1e-15)


# --------------------------------------------------------------------------- the law


def test_without_uncertainty_the_robust_law_is_the_plain_law(built) -> None:
    k = built("arm3")
    r = k.robust_default()
    assert (r.alpha, r.phi0, r.phi1, r.phi2) == (0.0, 0.0, 0.0, 0.0)
    g = k.default_gains()
    rng = np.random.default_rng(3)
    x = [rng.uniform(-1, 1, (50, 3)) for _ in range(5)]
    assert np.allclose(k.robust_torque(g, r, *x), k.computed_torque(g, *x), rtol=1e-13,
                       atol=1e-13)


def test_robust_torque_boundary_layer_and_its_checks(built) -> None:
    """Outside the layer |dv|_M = rho, inside it rho |w|_M^-1 / epsilon (continuous at
    the edge; for one joint |x|_M = sqrt(M) |x|); constants or gains out of range are
    refused by the C (u unchanged)."""
    k = built("pendulum")
    g = k.default_gains()
    M = k.mass_matrix([0.4])[0, 0]
    r = Robust(0.2, 1.0, 0.0, 0.0, 0.05)
    kp = g.kp[0]
    for e, inside in ((0.5, False), (0.001, True)):
        x = ([0.4 + e], [0.0], [0.4], [0.0], [0.0])
        u_plain = k.computed_torque(g, *x)
        dv = (k.robust_torque(g, r, *x) - u_plain)[0] / M
        a = -kp * e
        rho = r.rho(np.sqrt(M) * abs(a), 0.0)
        w = np.sqrt(kp) / 2 * e
        w_norm = abs(w) / np.sqrt(M)  # |w|_M^-1
        assert dv == pytest.approx(-rho * w / M / max(w_norm, r.epsilon), rel=1e-9)
        assert (w_norm <= r.epsilon) == inside
    bad = k._ffi.new("pendulum_robust_t *")
    bad.alpha, bad.epsilon = 1.0, 0.05  # alpha must be below 1
    with pytest.raises(KernelError, match="invalid argument"):
        k.robust_torque(g, Robust(0, 0, 0, 0, 1, struct=bad), [0.1], [0], [0], [0], [0])
    with pytest.raises(ValueError, match="0 <= alpha < 1"):
        Robust(0.0, 0.0, 0.0, 0.0, 0.0)  # epsilon must be > 0
    with pytest.raises(KernelError, match="invalid argument"):
        k.robust_torque((np.array([0.0]), g.kv), r, [0.1], [0], [0], [0], [0])


# --------------------------------------------------------------------------- closed loop


@pytest.mark.slow
def test_robust_law_stays_within_its_ultimate_bound_where_the_plain_law_does_not(
        arm3: tuple[Path, Path], tmp_path: Path) -> None:
    """The issue's test. The plant's masses are off by the stated uncertainty (+20 % on
    upper_arm, forearm and tool; the extend damping +1 N s/m); both laws track the same
    sinusoids under continuous control. Over the second half of the run (the transient
    of the initial error over) the plain law's |(w0 e, e')| exceeds the robust law's
    predicted ultimate bound, the robust law's stays within it; along the run the plant's
    acceleration error eta = q'' - v stays within rho (the sampled bound covers this
    plant); the effort is finite, and the robust law does not chatter: the robust term
    changes by under 0.1 % of its range per step, and the effort's largest step is the
    plain law's (the Coulomb friction's reversals) within 2 %."""
    path, out = arm3
    desc = ctcgen.load_description(path)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO + HEAVY_PLANT)
    plain, robust = simulate_laws(out, scenario, ["computed_torque", "robust"],
                                  description=desc, plant_dir=tmp_path / "plants")
    b = robust.bound
    assert b is not None and robust.robust is not None
    assert robust.robust.epsilon == 0.002  # the scenario's boundary layer
    z_plain, z_robust = plain.settled_weighted_error(), robust.settled_weighted_error()
    assert z_plain is not None and z_robust is not None
    assert z_robust <= b.z < z_plain, (z_robust, b.z, z_plain)
    # per joint, the robust law's errors stay within b / w0 over the second half
    half = len(robust.t) // 2
    e = np.abs(robust.q - robust.q_ref)[half:]
    assert np.all(e <= b.error())

    g, r = robust.gains, robust.robust
    assert g is not None
    M = ctcgen.load(out).mass_matrix(robust.q)
    v = robust_auxiliary(g.kp, g.kv, r, M, robust.q, robust.qd, robust.q_ref, robust.qd_ref,
                         robust.qdd_ref)
    a = auxiliary_input(g.kp, g.kv, robust.q, robust.qd, robust.q_ref, robust.qd_ref,
                        robust.qdd_ref)
    assert robust.qdd is not None
    eta = weighted_norm(M, robust.qdd - v)
    rho = r.rho(weighted_norm(M, a), weighted_norm(M, robust.qd))
    assert np.all(eta <= rho)

    assert np.all(np.isfinite(robust.u))
    dv = v - a
    assert np.max(np.abs(np.diff(dv[half:], axis=0))) <= 1e-3 * np.ptp(dv)
    jump = np.max(np.abs(np.diff(robust.u[half:], axis=0)), axis=0)
    jump_plain = np.max(np.abs(np.diff(plain.u[half:], axis=0)), axis=0)
    assert np.all(jump <= 1.02 * jump_plain), (jump, jump_plain)


def test_simulate_robust_without_uncertainty_is_the_plain_run(built) -> None:
    k = built("pendulum")
    desc = ctcgen.load_description(ROOT / "examples" / "pendulum.yaml")
    plain = simulate(k, ROOT / "examples" / "pendulum_scenario.yaml", description=desc)
    robust = simulate(k, ROOT / "examples" / "pendulum_scenario.yaml", description=desc,
                      law="robust")
    assert robust.law == "robust" and plain.law == "computed_torque"
    assert np.allclose(robust.q, plain.q, rtol=0, atol=1e-10)
    assert "robust law: rho = (0 |a|_M + 0 + 0 |qd|_M + 0 |qd|_M^2) / (1 - 0)" in \
        "\n".join(robust.summary_lines())


# --------------------------------------------------------------------------- selection


def test_scenario_law_and_its_errors(tmp_path: Path) -> None:
    desc = ctcgen.load_description(ROOT / "examples" / "pendulum.yaml")
    ok = tmp_path / "ok.yaml"
    ok.write_text("horizon: 1.0\ncontroller: {law: robust, boundary_layer: 0.01}\n")
    sc = load_scenario(ok, desc)
    assert (sc.law, sc.boundary_layer, sc.settling_time) == ("robust", 0.01, None)
    bad = tmp_path / "bad.yaml"
    bad.write_text("horizon: 1.0\ncontroller: {law: sliding_mode, boundary_layer: -1}\n")
    with pytest.raises(CtcgenError) as exc:
        load_scenario(bad, desc)
    text = str(exc.value)
    laws = ", ".join(law.name for law in LAWS)
    assert (f"bad.yaml:2:19: controller.law: unknown control law 'sliding_mode'; the laws are "
            f"{laws}") in text
    assert "bad.yaml:2:49: controller.boundary_layer: must be > 0, got -1" in text
