"""``ctcgen identify --payload LINK``: the robot's model kept, a payload's ten parameters
fitted to a log (ctcgen.commands.payload).

The logs' efforts come from an independent model of the robot with the payload: on arm3
the recursive Newton-Euler inverse dynamics (CasADi, no build) of the description with
the payload as a link of its own fixed to ``tool`` (itself behind a fixed joint with a
45 degree turn), which the fit never sees (it uses the regressor's columns and the
robot without the payload); on the UR5, pinocchio.rnea with the payload added to the
wrist joint's inertia at ``tool0``'s placement. Accuracies (stated per test) are of the
payload's mass, COM and inertia about the COM in the payload link's frame.
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.identify import IdentificationWarning, pseudo_inertia
from ctcgen.commands.logs import Log, write_log
from ctcgen.commands.payload import identify_payload, rigid_body, to_body
from ctcgen.core.errors import DescriptionError, IdentificationError, LogError
from ctcgen.description.robot import Joint, Link
from ctcgen.description.validation import payload_problem
from ctcgen.model.recursive import RecursiveFormulation, link_frames

from helpers import ROOT, URDFS, require, robot_data, run_cli, without_friction

require("cvxpy")
require("scipy")

RATE = 500.0  # Hz
#: arm3's payload on ``tool``: kg, m (tool frame), kg m^2 about the COM (ixx iyy izz ixy
#: ixz iyz), a bulky 1 kg tool (radius of gyration about 0.1 m)
MASS, COM = 1.0, np.array([0.05, 0.02, -0.03])
INERTIA = np.array([0.012, 0.010, 0.006, 1e-3, -5e-4, 4e-4])
#: the 1e-9 of the project's references, in double, for noise-free logs
RTOL = 1e-9


def with_payload(desc, link: str, mass: float, com, inertia):
    """``desc`` with a rigid payload as a link of its own fixed to ``link``."""
    load = Link(f"{link}_load", mass, tuple(map(float, com)), tuple(map(float, inertia)))
    mount = Joint(f"{link}_load_mount", "fixed", link, load.name, (0.0,) * 3, (0.0,) * 3,
                  (0.0, 0.0, 1.0), 0.0, 0.0, 0.0, math.inf, -math.inf, math.inf, math.inf, -1)
    return dataclasses.replace(desc, links=(*desc.links, load), joints=(*desc.joints, mount))


def inverse_dynamics(desc, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """u (N, nq) of ``desc`` by the recursive Newton-Euler pass (CasADi, no build)."""
    import casadi as ca

    form = RecursiveFormulation.of(desc)
    x = [ca.SX.sym(s, desc.nq) for s in ("q", "qd", "qdd")]
    f = ca.Function("u", x, [form.inverse_dynamics(*x)]).map(len(q))
    return np.array(f(q.T, qd.T, qdd.T)).T


def multisine(desc, t: np.ndarray, f0: float, seed: int = 1, moving=None):
    """q, qd, qdd (N, nq): 5 harmonics of f0 per joint in ``moving`` (default all; the
    others still at mid-range), random phases, amplitudes falling as 1/k."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * f0 * np.arange(1, 6)
    q, qd, qdd = (np.zeros((len(t), desc.nq)) for _ in range(3))
    s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    for k, j in enumerate(desc.actuated):
        lo, hi = (j.lower, j.upper) if np.isfinite(j.lower) else (-1.5, 1.5)
        lo, hi = max(lo, -2.0), min(hi, 2.0)
        q[:, k] = 0.5 * (lo + hi)
        if moving is not None and k not in moving:
            continue
        a, b = rng.normal(0, 1, 5) / np.arange(1, 6), rng.normal(0, 1, 5) / np.arange(1, 6)
        scale = 0.3 * (hi - lo) / np.sum(np.hypot(a, b))
        q[:, k] += scale * (s @ a + c @ b)
        qd[:, k] = scale * (c @ (a * w) - s @ (b * w))
        qdd[:, k] = -scale * (s @ (a * w * w) + c @ (b * w * w))
    return q, qd, qdd


def log_of(true, given, t, f0, *, noise: bool, seed: int = 0, moving=None,
           name: str = "log.csv") -> Log:
    """A log of ``true`` along :func:`multisine`: exact with qd and qdd, or noisy (q
    +-1e-4, u +-2 % of each joint's RMS, Gaussian) without them (filtered)."""
    q, qd, qdd = multisine(given, t, f0, moving=moving)
    u = inverse_dynamics(true, q, qd, qdd)
    lines = np.arange(len(t)) + 2
    if not noise:
        return Log(name, given.joint_names, t, q, qd, qdd, u, lines)
    rng = np.random.default_rng(seed)
    q = q + rng.normal(0, 1e-4, q.shape)
    u = u + rng.normal(0, 0.02, u.shape) * np.sqrt(np.mean(u ** 2, axis=0))
    return Log(name, given.joint_names, t, q, None, None, u, lines)


def errors(fit, mass: float, com: np.ndarray, inertia: np.ndarray) -> tuple[float, float, float]:
    """Relative errors of mass, COM (norm) and inertia about the COM (Frobenius norm)."""
    def tensor(v):
        return np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])

    return (abs(fit.mass / mass - 1), float(np.linalg.norm(fit.com() - com) / np.linalg.norm(com)),
            float(np.linalg.norm(tensor(fit.inertia()) - tensor(inertia))
                  / np.linalg.norm(tensor(inertia))))


def true_pi(link_pi_com_inertia) -> np.ndarray:
    m, c, inertia = link_pi_com_inertia
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    Ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    Io = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([m, *(m * c), Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]])


@pytest.fixture(scope="module")
def arm3():
    given = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    return given, with_payload(given, "tool", MASS, COM, INERTIA)


def quiet(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = identify_payload(*args, **kwargs)
    return fit, [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]


# ------------------------------------------------------------------------ arm3


def test_an_exact_log_gives_the_payload_behind_a_fixed_joint(arm3, tmp_path: Path) -> None:
    given, true = arm3
    t = np.arange(0.0, 2.0, 1.0 / RATE)
    fit, notes = quiet(given, "tool", [log_of(true, given, t, 0.5, noise=False)])
    pi = true_pi((MASS, COM, INERTIA))
    assert fit.body == 2 and fit.body_link == "forearm" and not notes
    np.testing.assert_allclose(fit.pi_ls, pi, rtol=RTOL, atol=RTOL * MASS * 1e-2)
    np.testing.assert_allclose(fit.pi, pi, rtol=RTOL, atol=RTOL * MASS * 1e-2)
    assert fit.determined.all() and np.all(fit.rms < 1e-9 * fit.rms_robot)
    # the body frame's payload (add_payload's arguments) is the description's change of
    # the body's ten parameters (NAME_params_add_payload's formula)
    body = slice(10 * fit.body, 10 * fit.body + 10)
    change = (RecursiveFormulation.of(true).parameters()[body]
              - RecursiveFormulation.of(given).parameters()[body])
    m, c, inertia = fit.mass, fit.com("body"), fit.inertia("body")
    np.testing.assert_allclose(true_pi((m, c, inertia)), change, rtol=RTOL, atol=1e-12)
    assert f"k.add_payload('forearm', {m:.9g}, com=[" in fit.arguments()
    # named by the body's own link, the same payload in that frame
    own, _ = quiet(given, "forearm", [log_of(true, given, t, 0.5, noise=False)])
    assert own.body == 2 and np.allclose(own.pose[0], np.eye(3)) and not own.pose[1].any()
    np.testing.assert_allclose(own.pi, to_body(*fit.pose) @ pi, rtol=RTOL, atol=1e-12)
    # the overlay adds it: the description with it is the true robot
    out = tmp_path / "payload.yaml"
    fit.write_overlay(out)
    back = ctcgen.load_description(ROOT / "examples" / "arm3.yaml", overlay=out)
    np.testing.assert_allclose(RecursiveFormulation.of(back).parameters(),
                               RecursiveFormulation.of(true).parameters(), rtol=RTOL, atol=1e-12)


def test_a_short_noisy_log_gives_the_payload_within_its_standard_errors(arm3) -> None:
    given, true = arm3
    t = np.arange(0.0, 4.0, 1.0 / RATE)
    fit, notes = quiet(given, "tool", [log_of(true, given, t, 0.3, noise=True)])
    mass, com, inertia = errors(fit, MASS, COM, INERTIA)
    # measured: 0.38 %, 3.2 %, 21 % (4 s at 500 Hz, q +-1e-4, u +-2 %); arm3 has no
    # wrist, and its inertia entries are not determined by this log (each warned)
    assert mass < 0.01 and com < 0.06, (mass, com, inertia)
    pi = true_pi((MASS, COM, INERTIA))
    assert fit.determined[:4].all(), notes
    # the standard errors are honest: every least-squares value within 4.5 of them
    # (measured: at most 2.0 here, 1.8 on the UR5)
    assert np.all(np.abs(fit.pi_ls - pi) < 4.5 * fit.std), (fit.pi_ls - pi) / fit.std
    for name, determined in zip(fit.parameter_names, fit.determined):
        assert determined != any(n.startswith(f"payload {name}: not determined") for n in notes)
    assert np.linalg.eigvalsh(pseudo_inertia(fit.pi))[0] > 0
    report = fit.report()
    for words in ("| m |", "| I_zz |", "add_payload", "payloads:", "determined"):
        assert words in report


def test_a_log_moving_one_joint_warns_per_parameter_it_does_not_determine(arm3) -> None:
    given, true = arm3
    t = np.arange(0.0, 3.0, 1.0 / RATE)
    fit, notes = quiet(given, "tool", [log_of(true, given, t, 0.5, noise=True, moving={2})])
    names = [n for n, d in zip(fit.parameter_names, fit.determined) if not d]
    assert names and fit.determined[0]  # the mass is seen through gravity along extend
    for name in names:
        assert any(n.startswith(f"payload {name}: not determined") for n in notes), name
        assert f"| {name} |" in fit.report() and "**no**" in fit.report()
    assert all(f"payload {n}:" not in " ".join(notes) for n, d in
               zip(fit.parameter_names, fit.determined) if d)
    assert "Not determined by the log" in fit.overlay_text()
    # the written payload is a rigid body all the same, least squares projected onto it
    assert np.linalg.eigvalsh(pseudo_inertia(fit.pi))[0] > 0
    ls, ls_notes = quiet(given, "tool", [log_of(true, given, t, 0.5, noise=True, moving={2})],
                         consistent=False)
    # (its inertia is noise of 1e6 kg m^2, projected: a rigid body to roundoff of that)
    assert payload_problem(ls.mass, ls.com(), ls.inertia()) is None and not ls.consistent
    if np.linalg.eigvalsh(pseudo_inertia(ls.pi_ls))[0] < 0:
        assert any("least-squares payload is not physical" in n for n in ls_notes)


def test_bad_links_and_logs_are_one_line_errors(arm3) -> None:
    given, true = arm3
    t = np.arange(0.0, 2.0, 1.0 / RATE)
    log = log_of(true, given, t, 0.5, noise=False)
    with pytest.raises(IdentificationError, match=r"no link named 'tol' in arm3; did you "
                                                  r"mean 'tool'"):
        identify_payload(given, "tol", [log])
    short = dataclasses.replace(log, t=log.t[:8], q=log.q[:8], qd=log.qd[:8], qdd=log.qdd[:8],
                                u=log.u[:8], lines=log.lines[:8])
    with pytest.raises(LogError, match=r"log.csv:9: 8 samples .* needs more than 10"):
        identify_payload(given, "tool", [short])
    # no gravity and no motion: nothing moves the payload
    still = dataclasses.replace(given, gravity=(0.0, 0.0, 0.0))
    zero = np.zeros_like(log.q) + log.q[0]
    rest = dataclasses.replace(log, q=zero, qd=0 * zero, qdd=0 * zero, u=0 * zero)
    with pytest.raises(IdentificationError, match="do not move the payload at all"):
        identify_payload(still, "tool", [rest])
    mount = dataclasses.replace(given.joints[-1], name="stand_mount", parent="world",
                                child="stand")
    stand = Link("stand", 1.0, (0.0, 0.0, 0.0), (1e-3,) * 3 + (0.0,) * 3)
    fixed = dataclasses.replace(given, joints=(*given.joints, mount),
                                links=(*given.links, stand))
    with pytest.raises(IdentificationError, match="'stand' is fixed to the base"):
        identify_payload(fixed, "stand", [log])


def test_the_overlay_s_payloads_are_checked_at_their_place(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("payloads:\n  - {link: tol, mass: 0.5}\n  - {link: tool, mass: -1}\n"
                   "  - {link: tool, mass: 1, inertia: {ixx: -1}}\n")
    with pytest.raises(DescriptionError) as info:
        ctcgen.load_description(ROOT / "examples" / "arm3.yaml", overlay=bad)
    lines = str(info.value).splitlines()
    assert lines[0].endswith("bad.yaml:2:11: payloads[0].link: no link named 'tol'; did you "
                             "mean 'tool'?") or "payloads[0].link: no link named 'tol'" in lines[0]
    assert any(":3:" in x and "payloads[1].mass: must be > 0" in x for x in lines)
    assert any(":4:" in x and "payloads[2].inertia: inertia is not positive semi-definite" in x
               for x in lines)
    bad.write_text("payloads: {link: tool, mass: 0.5}\n")
    with pytest.raises(DescriptionError, match="payloads: expected a list of payloads"):
        ctcgen.load_description(ROOT / "examples" / "arm3.yaml", overlay=bad)


def test_cli_writes_the_overlay_and_the_report(arm3, tmp_path: Path, capsys) -> None:
    given, true = arm3
    t = np.arange(0.0, 2.0, 1.0 / RATE)
    log = log_of(true, given, t, 0.5, noise=False)
    data = tmp_path / "exact.csv"
    write_log(data, given.joint_names, log.t, log.q, log.u, log.qd, log.qdd)
    robot, out, report = ROOT / "examples" / "arm3.yaml", tmp_path / "p.yaml", tmp_path / "p.md"
    code, _ = run_cli(capsys, "identify", str(robot), "--payload", "tool", "--data", str(data),
                      "-o", str(out), "--report", str(report), "-q")
    assert code == 0 and report.read_text().startswith("# Payload on tool of arm3")
    back = ctcgen.load_description(robot, overlay=out)
    np.testing.assert_allclose(RecursiveFormulation.of(back).parameters(),
                               RecursiveFormulation.of(true).parameters(), rtol=1e-8, atol=1e-12)
    code, err = run_cli(capsys, "identify", str(robot), "--payload", "tool", "--data",
                        str(data), "-o", str(out), "--holdout", "0.2")
    assert code == 2 and "--holdout does not apply to --payload" in err
    code, err = run_cli(capsys, "identify", str(robot), "--payload", "forarm", "--data",
                        str(data), "-o", str(out))
    assert code == 2 and "did you mean 'forearm'" in err


# ------------------------------------------------------------------- a real arm


#: the UR5's tool: kg, m and kg m^2 (about its COM) in tool0's frame
UR5_TOOL = (1.2, np.array([0.01, -0.02, 0.06]), np.array([4e-3, 5e-3, 2e-3, 2e-4, -1e-4, 3e-4]))


def pinocchio_log(rel: str, link: str, tool, duration: float, f0: float = 0.5,
                  u_noise: float = 0.02, seed: int = 3):
    """A robot of example-robot-data (``rel`` its URDF in helpers.robot_data(); no friction:
    Pinocchio's rnea has none) and a noisy log (q +-1e-4, u +-``u_noise`` of each
    joint's RMS) of it with the rigid body ``tool`` (mass, com, inertia about the com, in
    ``link``'s frame) on ``link``, the efforts from pinocchio.rnea with the tool added to
    the inertia of ``link``'s joint at ``link``'s placement; also that placement (R, p)
    and the joint's name, Pinocchio's."""
    pin = require("pinocchio")
    urdf = robot_data(rel)
    desc = without_friction(ctcgen.load_description(urdf))
    model = pin.buildModelFromUrdf(str(urdf))
    frame = model.frames[model.getFrameId(link)]
    parent = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
    mass, com, inertia = tool
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    model.inertias[parent] = model.inertias[parent] + frame.placement.act(
        pin.Inertia(mass, com, tensor))
    data = model.createData()
    names = list(model.names)
    joints = [model.joints[names.index(n)] for n in desc.joint_names]
    t = np.arange(0.0, duration, 1.0 / RATE)
    q, qd, qdd = multisine(desc, t, f0)
    u = np.empty_like(q)
    for k in range(len(t)):
        x = pin.neutral(model)
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        for i, jm in enumerate(joints):
            if jm.nq == 2:  # continuous joint: (cos, sin)
                x[jm.idx_q:jm.idx_q + 2] = np.cos(q[k, i]), np.sin(q[k, i])
            else:
                x[jm.idx_q] = q[k, i]
            v[jm.idx_v], a[jm.idx_v] = qd[k, i], qdd[k, i]
        u[k] = pin.rnea(model, data, x, v, a)[[jm.idx_v for jm in joints]]
    rng = np.random.default_rng(seed)
    log = Log(f"{Path(rel).stem}.csv", desc.joint_names, t, q + rng.normal(0, 1e-4, q.shape), None,
              None, u + rng.normal(0, u_noise, u.shape) * np.sqrt(np.mean(u ** 2, axis=0)),
              np.arange(len(t)) + 2)
    placement = (frame.placement.rotation.copy(), frame.placement.translation.copy())
    return desc, log, placement, names[parent]


def test_ur5_payload_on_tool0_against_pinocchio() -> None:
    """A 1.2 kg tool on the UR5's ``tool0``, a 3 s noisy log."""
    desc, log, (R0, p0), joint = pinocchio_log(URDFS["ur5"][0], "tool0", UR5_TOOL, 3.0)
    # the frames agree: tool0 is where our description puts it (within 1e-12 plus the
    # angles read as exact, which Pinocchio keeps as written: docs/description.md)
    body, R, p = link_frames(desc)["tool0"]
    assert desc.actuated[body].name == joint
    atol = 1e-12 + sum(abs(s.written - s.read_as) for s in desc.snapped)
    np.testing.assert_allclose(R, R0, atol=atol)
    np.testing.assert_allclose(p, p0, atol=atol)
    fit, notes = quiet(desc, "tool0", [log])
    e_mass, e_com, e_inertia = errors(fit, *UR5_TOOL)
    # measured: 0.44 %, 1.1 %, 4.1 % (3 s at 500 Hz, q +-1e-4, u +-2 %): all ten determined
    assert e_mass < 0.01 and e_com < 0.03 and e_inertia < 0.15, (e_mass, e_com, e_inertia)
    assert fit.determined.all() and not [n for n in notes if n.startswith("payload ")]
    pi = true_pi(UR5_TOOL)
    assert np.all(np.abs(fit.pi_ls - pi) < 4.5 * fit.std), (fit.pi_ls - pi) / fit.std
    assert rigid_body(to_body(R, p) @ fit.pi)[0] == pytest.approx(fit.mass)
