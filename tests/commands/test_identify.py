"""``ctcgen identify``: logs -> base parameters -> an identified description.

End to end on arm3 (a tilted shoulder, a prismatic forearm and a fixed tool): a "true"
robot (masses x0.8..1.2, COMs shifted by about 1 cm, the example's friction and armature
increased) is driven along a multi-sine trajectory, its efforts come from its own
compiled kernel, and the log is identified against the example without friction and
armature (the description). Without noise, with the exact
qd and qdd in the log, least squares recovers pi_b to 1e-6, and the consistent fit is
physical and builds; a noisy log (q: 1e-4 rad or m, u: 2 % of each joint's effort RMS,
Gaussian; no qd/qdd) gives a least-squares fit that is not physical, which
--no-consistent writes projected onto the physical set, with a warning. The same
chain through ``ctcgen excite`` and ``ctcgen simulate`` (a closed loop on the true
robot), with the prediction and tracking on another trajectory, is
tests/commands/test_identify_e2e.py.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.bindings.kernel import load_kernel
from ctcgen.commands.identify import pseudo_inertia
from ctcgen.commands.logs import Log, write_log
from ctcgen.core.errors import IdentificationError, LogError
from ctcgen.model.recursive import RecursiveFormulation
from ctcgen.pipeline.stages import build_description

from helpers import ROOT, numbers_only_cflags, require, sine_log, true_robot, without_friction

require("cvxpy")
require("scipy")

RATE = 1000.0  # Hz
DURATION = 10.0  # s
Q_NOISE = 1e-4  # rad or m
U_NOISE = 0.02  # of each joint's effort RMS


def multisine(desc: ctcgen.description.robot.RobotDescription, seed: int, t: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd (N, nq) of a sum of 5 harmonics of 0.2 Hz per joint (random phases
    and amplitudes falling as 1/k), centred in the joint's range."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * 0.2 * np.arange(1, 6)
    q, qd, qdd = (np.zeros((len(t), desc.nq)) for _ in range(3))
    for k, j in enumerate(desc.actuated):
        lo, hi = (j.lower, j.upper) if np.isfinite(j.lower) else (-1.5, 1.5)
        mid, amp = 0.5 * (lo + hi), 0.2 * (hi - lo)
        a, b = rng.normal(0, 1, 5) / np.arange(1, 6), rng.normal(0, 1, 5) / np.arange(1, 6)
        scale = amp / np.sum(np.hypot(a, b))
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        q[:, k] = mid + scale * (s @ a + c @ b)
        qd[:, k] = scale * (c @ (a * w) - s @ (b * w))
        qdd[:, k] = -scale * (s @ (a * w * w) + c @ (b * w * w))
    return q, qd, qdd


def inverse_dynamics_kernel(desc: ctcgen.description.robot.RobotDescription, out: Path):
    """The kernel of ``desc`` with its inverse dynamics only (what these tests call of a
    robot they build: ``build --functions inverse_dynamics``, the numbers of a whole
    build bit for bit), at numbers_only_cflags, resources.json not measured."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags(desc.name))
        build_description(desc, out, resources=False, functions=("inverse_dynamics",))
    return load_kernel(out)


class Case:
    """A description, its true robot (built), and logs of the true robot."""

    def __init__(self, source: Path, base: Path):
        given = ctcgen.load_description(source)
        self.desc = without_friction(given)
        self.true = true_robot(given)
        self.true_kernel = inverse_dynamics_kernel(self.true, base / "true")
        self.t = np.arange(0.0, DURATION, 1.0 / RATE)
        self.q, self.qd, self.qdd = multisine(self.desc, 1, self.t)
        self.u = self.true_kernel.inverse_dynamics(self.q, self.qd, self.qdd)
        self.exact = base / "exact.csv"
        write_log(self.exact, self.desc.joint_names, self.t, self.q, self.u, self.qd, self.qdd)
        form = RecursiveFormulation.of(self.true)
        self.pi_b_true = form.base_parameters().to_base(form.parameters())
        self.base = base


@pytest.fixture(scope="module")
def arm3(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return Case(ROOT / "examples" / "arm3.yaml", tmp_path_factory.mktemp("identify-arm3"))


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.abs(b)))


# ----------------------------------------------------------------------------- exact


def test_least_squares_recovers_the_base_parameters_exactly(arm3: Case) -> None:
    r = ctcgen.identify(arm3.desc, [arm3.exact], consistent=False)
    assert relative(r.pi_b, arm3.pi_b_true) < 1e-6
    assert relative(r.pi_b_ls, arm3.pi_b_true) < 1e-6
    assert np.all(r.rms < 1e-9 * np.sqrt(np.mean(arm3.u ** 2, axis=0)))
    assert r.roundtrip_error < 1e-9
    assert r.samples == len(arm3.t) and r.filters[0].startswith("none")
    # the written YAML loads back to the fitted pi
    out = arm3.base / "ls.yaml"
    r.write_yaml(out)
    back = RecursiveFormulation.of(ctcgen.load_description(out)).parameters()
    np.testing.assert_allclose(back, r.pi, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.base.to_base(back), arm3.pi_b_true, rtol=1e-6)


def test_consistent_fit_is_physical_and_builds(arm3: Case) -> None:
    r = ctcgen.identify(arm3.desc, [arm3.exact])
    assert r.consistent and r.solver
    nq = arm3.desc.nq
    for i in range(nq):
        assert np.linalg.eigvalsh(pseudo_inertia(r.pi[10 * i:10 * i + 10]))[0] >= -1e-9
    assert np.all(r.pi[10 * nq:] >= 0)
    # the truth is feasible: the fit is close to it (the regularisation biases only what
    # the data hardly see)
    assert relative(r.pi_b, arm3.pi_b_true) < 1e-3
    assert r.roundtrip_error < 1e-9
    out = arm3.base / "consistent.yaml"
    r.write_yaml(out)
    text = out.read_text()
    assert text.startswith("# Identified by ctcgen") and "exact.csv" in text
    kernel = inverse_dynamics_kernel(ctcgen.load_description(out), arm3.base / "consistent")
    u = kernel.inverse_dynamics(arm3.q, arm3.qd, arm3.qdd)
    assert np.sqrt(np.mean((u - arm3.u) ** 2)) < 1e-3 * np.sqrt(np.mean(arm3.u ** 2))
    report = r.report()
    for words in ("condition number", "| b0 |", "rel. std", "samples used", "yaw"):
        assert words in report


def test_several_logs_are_stacked(arm3: Case, tmp_path: Path) -> None:
    half = len(arm3.t) // 2
    paths = []
    for k, rows in enumerate((slice(0, half), slice(half, None))):
        paths.append(tmp_path / f"part{k}.csv")
        write_log(paths[-1], arm3.desc.joint_names, arm3.t[rows], arm3.q[rows], arm3.u[rows],
                  arm3.qd[rows], arm3.qdd[rows])
    r = ctcgen.identify(arm3.desc, paths, consistent=False)
    assert relative(r.pi_b, arm3.pi_b_true) < 1e-6
    assert r.segments == ((0, half), (half, len(arm3.t))) and len(r.logs) == 2
    if require("matplotlib"):
        fig = r.figure()
        assert [ax.get_label() for ax in fig.axes] == [f"{j}:effort" for j in
                                                       arm3.desc.joint_names]


# ----------------------------------------------------------------------------- noisy


@pytest.fixture(scope="module")
def noisy_log(arm3: Case) -> Path:
    rng = np.random.default_rng(7)
    u_rms = np.sqrt(np.mean(arm3.u ** 2, axis=0))
    path = arm3.base / "noisy.csv"
    write_log(path, arm3.desc.joint_names, arm3.t, arm3.q + rng.normal(0, Q_NOISE, arm3.q.shape),
              arm3.u + rng.normal(0, 1, arm3.u.shape) * U_NOISE * u_rms)
    return path


def test_a_non_physical_least_squares_fit_is_written_projected_with_a_warning(
        arm3: Case, noisy_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--no-consistent on a noisy log: the least-squares pi is not physical; the written
    model is its projection onto the physical set (every pseudo-inertia positive
    definite), it loads without an InertiaWarning, and one warning line says so (before:
    exit 2 and no model)."""
    import warnings

    from ctcgen.cli import main
    from ctcgen.description.robot import InertiaWarning
    from ctcgen.description.yaml_format import to_yaml

    robot = tmp_path / "arm3.yaml"
    robot.write_text(to_yaml(arm3.desc))
    out = tmp_path / "id.yaml"
    code = main(["identify", str(robot), "--data", str(noisy_log), "-o", str(out), "-q",
                 "--no-consistent"])
    err = capsys.readouterr().err
    assert code == 0 and out.exists(), err
    lines = [x for x in err.strip().splitlines() if "not physical" in x]
    assert len(lines) == 1 and lines[0].startswith("warning: the least-squares parameters")
    assert "projected onto the physical ones" in lines[0] and "--consistent" in lines[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", InertiaWarning)
        back = ctcgen.load_description(out)
    pi = RecursiveFormulation.of(back).parameters()
    for i in range(arm3.desc.nq):
        assert np.linalg.eigvalsh(pseudo_inertia(pi[10 * i:10 * i + 10]))[0] > 0
    assert np.all(pi[10 * arm3.desc.nq:] >= 0)


def test_a_solution_on_the_cone_s_boundary_is_projected_inside() -> None:
    """The solver's solution may sit on the cone's boundary, a pseudo-inertia eigenvalue
    roundoff below zero (the issue's Kinova: -1.44e-10): with_parameters refuses such a
    body, project_physical moves it inside (eigenvalues >= the margin) by about that
    roundoff, and the result is written."""
    from ctcgen.commands.identify import MARGIN, project_physical, with_parameters

    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    pi = RecursiveFormulation.of(desc).parameters().copy()
    body = slice(10, 20)  # the upper arm: make its J singular, then a little indefinite
    J = pseudo_inertia(pi[body])
    w, V = np.linalg.eigh(J)
    w[0] = -1.44e-10
    J = (V * w) @ V.T
    sigma = J[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    pi[body] = [J[3, 3], *J[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1],
                inertia[0, 2], inertia[1, 2], inertia[2, 2]]
    assert with_parameters(desc, pi)[0] is None  # refused before the projection
    scales = np.ones_like(pi)
    fixed, moved = project_physical(pi, scales)
    assert moved and moved[0].startswith("1 (")
    assert np.linalg.eigvalsh(pseudo_inertia(fixed[body]))[0] >= MARGIN * (1 - 1e-6)
    np.testing.assert_allclose(fixed, pi, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(fixed[:10], pi[:10])  # physical bodies untouched
    identified, problems, _ = with_parameters(desc, fixed)
    assert identified is not None and problems == []


# ----------------------------------------------------------------------------- URDF


def test_urdf_robot(tmp_path: Path) -> None:
    case = Case(ROOT / "examples" / "rrbot.urdf", tmp_path)
    r = ctcgen.identify(case.desc, [case.exact])
    assert relative(r.pi_b_ls, case.pi_b_true) < 1e-6
    out = tmp_path / "rrbot.yaml"
    r.write_yaml(out)
    back = ctcgen.load_description(out)
    assert back.joint_names == case.desc.joint_names
    np.testing.assert_allclose(RecursiveFormulation.of(back).parameters(), r.pi, rtol=1e-9,
                               atol=1e-12)


# ----------------------------------------------------------------------------- the CLI


def test_cli_writes_the_description_report_and_plot(arm3: Case, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    require("matplotlib")
    from ctcgen.cli import main

    log = tmp_path / "log.csv"  # with the columns a simulation log also has
    cols = ["t"] + [f"{s}_{j}" for s in ("q", "qd", "qdd", "u", "q_ref")
                    for j in arm3.desc.joint_names]
    data = np.column_stack([arm3.t, arm3.q, arm3.qd, arm3.qdd, arm3.u, arm3.q])
    np.savetxt(log, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    out, report, png = tmp_path / "id.yaml", tmp_path / "report.md", tmp_path / "fit.png"
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data", str(log), "-o",
                 str(out), "--report", str(report), "--plot", str(png), "-q"])  # the example
    assert code == 0, capsys.readouterr().err
    assert ctcgen.load_description(out).name == "arm3"
    text = report.read_text()
    assert "columns not used: q_ref_yaw, q_ref_shoulder, q_ref_extend" in text
    assert png.stat().st_size > 1000
    # a file that ctcgen did not write is not overwritten without --force
    mine = tmp_path / "mine.yaml"
    mine.write_text("name: mine\n")
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data", str(log), "-o",
                 str(mine), "-q"])
    assert code == 2 and mine.read_text() == "name: mine\n"


# ----------------------------------------------------------------------------- bad logs

def test_a_cutoff_needs_a_log_to_filter(tmp_path: Path) -> None:
    path = sine_log(tmp_path, np.arange(0.0, 1.0, 0.01), derivatives=True)
    with pytest.raises(LogError, match=r"log.csv:2: a cut-off was given but no log is filtered"):
        ctcgen.identify(ROOT / "examples" / "double_pendulum.yaml", [path], cutoff=5.0)


def test_too_few_samples_for_the_base_parameters(tmp_path: Path) -> None:
    path = sine_log(tmp_path, np.arange(0.0, 0.1, 0.01), derivatives=True)  # 10 samples, NB 11
    with pytest.raises(LogError, match=r"log.csv:11: 10 samples in all .* more than 11, the "
                                       r"number of base parameters"):
        ctcgen.identify(ROOT / "examples" / "double_pendulum.yaml", [path])


def test_a_log_that_does_not_excite_the_robot(tmp_path: Path) -> None:
    t = np.arange(0.0, 2.0, 0.01)
    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    q = np.tile([0.3, 0.1], (len(t), 1))  # at rest
    path = tmp_path / "rest.csv"
    write_log(path, desc.joint_names, t, q, q, 0 * q, 0 * q)
    with pytest.raises(IdentificationError, match=r"do not (move|determine)"):
        ctcgen.identify(desc, [path])


def test_import_ctcgen_does_not_import_the_solvers() -> None:
    code = ("import sys, ctcgen, ctcgen.commands.identify, ctcgen.commands.logs; "
            "print(sorted(m for m in ('cvxpy', 'scipy', 'casadi', 'sympy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_a_moving_link_that_would_break_the_triangle_inequality_takes_the_whole_body() -> None:
    """arm3's forearm carries the tool (a fixed joint): a change of the body's I_xx that
    leaves the body physical but the forearm alone within positive semi-definite and
    outside the triangle inequality (I_xx + I_yy < I_zz about its COM) is written onto
    the forearm with the whole body, so the YAML loads without an InertiaWarning."""
    import warnings

    from ctcgen.commands.identify import with_parameters
    from ctcgen.description.robot import InertiaWarning
    from ctcgen.description.yaml_format import parse_description, to_yaml

    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    pi = RecursiveFormulation.of(desc).parameters().copy()
    pi[10 * 2 + 4] -= 0.00075  # body 2 (forearm + tool): I_xx about the forearm's origin
    identified, problems, moved = with_parameters(desc, pi)
    assert problems == [] and identified.joint_names == desc.joint_names
    assert moved == ["forearm"]
    assert [lk.mass for lk in identified.links if lk.name == "tool"] == [0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", InertiaWarning)
        back = parse_description(to_yaml(identified), "identified")
    np.testing.assert_allclose(RecursiveFormulation.of(back).parameters(), pi, rtol=1e-9,
                               atol=1e-12)


# ----------------------------------------------------------------------------- held out


def held_out_log(case: Case, path: Path, noise: int | None = None) -> tuple[np.ndarray, ...]:
    """path: a log of the true robot on another trajectory (multisine seed 2), exact (with
    qd, qdd) or, with a ``noise`` seed, as noisy as ``noisy_log`` (no qd, qdd)."""
    q, qd, qdd = multisine(case.desc, 2, case.t)
    u = case.true_kernel.inverse_dynamics(q, qd, qdd)
    if noise is None:
        write_log(path, case.desc.joint_names, case.t, q, u, qd, qdd)
    else:
        rng = np.random.default_rng(noise)
        u_rms = np.sqrt(np.mean(u ** 2, axis=0))
        write_log(path, case.desc.joint_names, case.t, q + rng.normal(0, Q_NOISE, q.shape),
                  u + rng.normal(0, 1, u.shape) * U_NOISE * u_rms)
    return q, qd, qdd, u


def test_the_held_out_prediction_of_the_exact_model_is_exact(arm3: Case, tmp_path: Path) -> None:
    """Fitted on an exact log, validated on an exact log of another trajectory: the
    identified model (pi_b to 1e-6 of the truth) predicts it to 1e-6 of u's RMS; the
    description's error and u's RMS agree with the numpy reference RNEA (rtol 1e-9)."""
    from ctcgen.model.reference import rnea

    path = tmp_path / "held.csv"
    q, qd, qdd, u = held_out_log(arm3, path)
    r = ctcgen.identify(arm3.desc, [arm3.exact], consistent=False, validate=[path])
    assert len(r.validation) == 1 and r.logs == (str(arm3.exact),)
    v = r.validation[0]
    assert v.path == str(path) and v.samples == len(arm3.t)
    np.testing.assert_allclose(v.rms_u, np.sqrt(np.mean(u ** 2, axis=0)), rtol=1e-9)
    expected = np.sqrt(np.mean((u - rnea(arm3.desc, q, qd, qdd)) ** 2, axis=0))
    np.testing.assert_allclose(v.rms_description, expected, rtol=1e-9)
    assert np.all(v.relative < 1e-6) and np.all(v.relative_description > 1e-3)
    assert np.all(v.ratio > 1e3)
    text = r.report()
    section = text.split("## Held-out prediction", 1)[1]
    assert f"| `held.csv`:2-{len(arm3.t) + 1} | {arm3.desc.joint_names[0]} |" in section
    assert v.lines == (2, len(arm3.t) + 1)
    assert "No held-out log" not in text


def test_the_identified_model_predicts_a_noisy_held_out_log_better(
        arm3: Case, noisy_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI on noisy logs of the true robot (filtered, no qd/qdd): on the held-out
    trajectory the identified model's error is several times below the description's on
    every joint, and both the report and the printed summary say so."""
    from ctcgen.cli import main
    from ctcgen.description.yaml_format import to_yaml

    robot = tmp_path / "arm3.yaml"
    robot.write_text(to_yaml(arm3.desc))
    held = tmp_path / "held.csv"
    held_out_log(arm3, held, noise=8)
    out, report = tmp_path / "id.yaml", tmp_path / "report.md"
    code = main(["identify", str(robot), "--data", str(noisy_log), "--validate", str(held),
                 "-o", str(out), "--report", str(report), "--no-consistent"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    line = [x for x in captured.out.splitlines() if x.startswith("held-out ")]
    assert len(line) == 1 and str(held) in line[0]
    text = report.read_text().split("## Held-out prediction", 1)[1]
    rows = [x.split("|") for x in text.splitlines() if x.startswith("| `held.csv`:")]
    assert len(rows) == arm3.desc.nq
    for row in rows:
        description, identified, ratio = float(row[6]), float(row[7]), float(row[10])
        assert identified < description / 5 and ratio > 5
        # identified: near the noise left after the low-pass (2 % of u before it)
        assert float(row[9]) < 1.5


def test_without_validate_the_report_says_no_held_out_log(arm3: Case) -> None:
    r = ctcgen.identify(arm3.desc, [arm3.exact], consistent=False)
    assert r.validation == ()
    section = r.report().split("## Held-out prediction", 1)[1]
    assert section.strip().startswith("No held-out log was given (--validate LOG)")


def test_a_bad_validate_log_errors_as_data_does(arm3: Case, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t," + ",".join(f"q_{j}" for j in arm3.desc.joint_names) + "\n0,0,0,0\n")
    with pytest.raises(LogError) as as_data:
        ctcgen.identify(arm3.desc, [bad], consistent=False)
    with pytest.raises(LogError) as as_validate:
        ctcgen.identify(arm3.desc, [arm3.exact], consistent=False, validate=[bad])
    assert str(as_validate.value) == str(as_data.value)
    assert str(as_data.value).startswith(f"{bad}:1: missing column")
    from ctcgen.cli import main

    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data", str(arm3.exact),
                 "--validate", str(bad), "-o", str(tmp_path / "id.yaml"), "-q"])
    assert code != 0 and not (tmp_path / "id.yaml").exists()
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data", str(arm3.exact),
                 "--holdout", "1", "-o", str(tmp_path / "id.yaml"), "-q"])
    assert code == 2 and not (tmp_path / "id.yaml").exists()


def test_holdout_fits_the_first_rows_and_validates_on_the_last(arm3: Case) -> None:
    """--holdout 0.25 on the exact log: the fit sees the first 75 % of the rows (the same
    pi_b as fitting those rows alone), the held-out part is the last 25 % (file lines),
    and the exact model predicts it to 1e-6 of u's RMS."""
    n = len(arm3.t)
    cut = round(0.75 * n)
    r = ctcgen.identify(arm3.desc, [arm3.exact], consistent=False, holdout=0.25)
    head = ctcgen.identify(arm3.desc, [Log(str(arm3.exact), arm3.desc.joint_names,
                                           arm3.t[:cut], arm3.q[:cut], arm3.qd[:cut],
                                           arm3.qdd[:cut], arm3.u[:cut],
                                           np.arange(2, cut + 2))], consistent=False)
    assert r.samples == cut
    np.testing.assert_allclose(r.pi_b_ls, head.pi_b_ls, rtol=1e-9)
    (v,) = r.validation
    assert v.samples == n - cut and v.lines == (cut + 2, n + 1)
    np.testing.assert_allclose(v.rms_u, np.sqrt(np.mean(arm3.u[cut:] ** 2, axis=0)),
                               rtol=1e-9)
    assert np.all(v.relative < 1e-6) and np.all(v.ratio > 1e3)
    with pytest.raises(IdentificationError, match=r"holdout 1: expected a fraction"):
        ctcgen.identify(arm3.desc, [arm3.exact], holdout=1.0)
