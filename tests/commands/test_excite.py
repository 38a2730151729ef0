"""``ctcgen excite``, the ``fourier`` reference and the LOG.csv columns of ``simulate
--csv``: what identification reads (docs/identification.md)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ctcgen.commands.excite import EFFORT_SHARE, VELOCITY_SHARE, excite, log_condition
from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.simulate import build_plant, simulate
from ctcgen.commands.simulation.summary import CSV_COLUMNS, write_csv
from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description

from helpers import ROOT, numbers_only_cflags

ARM3 = ROOT / "examples" / "arm3.yaml"
#: Small, so that the module stays fast: 3 harmonics, two periods of 2 s, 2 starts.
SMALL = {"harmonics": 3, "periods": 2, "duration": 4.0, "restarts": 2, "seed": 1}


def _scenario(tmp_path: Path, text: str, robot: str = "double_pendulum"):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return load_scenario(path, load_description(ROOT / "examples" / f"{robot}.yaml"))


@pytest.fixture(scope="module")
def arm3(built):
    return built("arm3")


@pytest.fixture(scope="module")
def double_pendulum(built):
    return built("double_pendulum")


@pytest.fixture(scope="module")
def excitation(arm3):
    return excite(ARM3, kernel=arm3, **SMALL)


def test_fourier_reference_is_the_series_and_its_derivatives(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, """
horizon: 8.0
dt: 0.0005
reference:
  - {joint: shoulder, fourier: {period: 4.0, offset: 0.1, a: [0.5, -0.2, 0.1], b: [0.1, 0.3, 0]}}
  - {joint: elbow, fourier: {period: 2, a: [1.0], b: [-0.5]}}
""")
    q, qd, qdd = sc.reference(2)
    t, dt = sc.times(), sc.dt
    w = 2 * math.pi / 4.0
    expected = 0.1 + sum(a / (w * k) * np.sin(w * k * t) - b / (w * k) * np.cos(w * k * t)
                         for k, a, b in ((1, 0.5, 0.1), (2, -0.2, 0.3), (3, 0.1, 0.0)))
    np.testing.assert_allclose(q[:, 0], expected, rtol=0, atol=1e-14)
    # qd and qdd are the derivatives: central differences agree to O(dt^2)
    np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * dt), qd[1:-1], rtol=0, atol=1e-6)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) / (2 * dt), qdd[1:-1], rtol=0, atol=1e-5)
    # periodic: one period later, the same state
    n = round(4.0 / dt)
    np.testing.assert_allclose(q[n:], q[:-n], rtol=0, atol=1e-12)
    assert qd[0, 1] == pytest.approx(1.0) and q[0, 1] == pytest.approx(0.5 / math.pi)


@pytest.mark.parametrize(("reference", "message"), [
    ("{fourier: {period: 4, a: [1, 2], b: [1]}}",
     "scenario.yaml:3:41: reference[0].fourier.b: a has 2 harmonics and b 1; they must have "
     "one length"),
    ("{fourier: {period: 0, a: [1], b: [1]}}",
     "scenario.yaml:3:24: reference[0].fourier.period: must be > 0, got 0"),
    ("{fourier: {period: 4, a: 1, b: [1]}}",
     "scenario.yaml:3:30: reference[0].fourier.a: expected a list of numbers (one per "
     "harmonic)"),
    ("{fourier: {period: 4, a: [1, x], b: [1, 2]}}", "reference[0].fourier.a[1]:"),
    ("{fourier: {period: 4, a: [1]}}",
     "scenario.yaml:3:15: reference[0].fourier: missing required key 'b'"),
    ("{fourier: {period: 4, a: [1], b: [1], phase: 2}}",
     "reference[0].fourier.phase: unknown key"),
    ("{fourier: {period: 4, a: [], b: []}}", "reference[0].fourier.a: expected a list"),
])
def test_bad_fourier_references_are_reported(tmp_path: Path, reference: str,
                                             message: str) -> None:
    with pytest.raises(DescriptionError) as err:
        _scenario(tmp_path, f"horizon: 1\nreference:\n  - {reference}\n")
    assert message in str(err.value)


def test_excitation_keeps_within_the_limits_on_a_dense_grid(excitation, arm3,
                                                            double_pendulum) -> None:
    e = excitation
    t = np.linspace(0.0, e.period, 40_001)
    q, qd, qdd = e.sample(t)
    u = arm3.inverse_dynamics(q, qd, qdd)
    for i, lim in enumerate(e.limits):
        lo, hi = lim.bounds
        assert lim.lower < lo and hi < lim.upper  # the margins
        assert lo - 1e-9 <= q[:, i].min() and q[:, i].max() <= hi + 1e-9, lim.name
        assert np.max(np.abs(qd[:, i])) <= VELOCITY_SHARE * lim.velocity * (1 + 1e-6), lim.name
        assert lim.effort is not None
        assert np.max(np.abs(u[:, i])) <= EFFORT_SHARE * lim.effort * (1 + 1e-3), lim.name
    # a joint without limits gets the defaults, and says so
    dp = excite(ROOT / "examples" / "double_pendulum.yaml", harmonics=2, periods=1,
                duration=2.0, restarts=1, kernel=double_pendulum)
    assert [lim.defaults for lim in dp.limits] == [("position", "velocity")] * 2
    assert dp.limits[0].lower == -math.pi and dp.limits[0].velocity == 2.0
    assert np.max(np.abs(dp.sample(t)[1])) <= VELOCITY_SHARE * 2.0 * (1 + 1e-6)


def test_optimised_cond_is_below_the_random_starts(excitation, arm3) -> None:
    e = excitation
    assert len(e.starts) == SMALL["restarts"]
    assert all(after <= before for before, after in e.starts)
    assert e.cond < min(before for before, _ in e.starts)
    assert e.cond < e.cond_start / 5
    assert e.cond == min(after for _, after in e.starts)
    # the reported number is the criterion at the samples, recomputed from the series
    t = np.arange(e.samples) * (e.period / e.samples)
    Yb = arm3.base_regressor(*e.sample(t))
    assert math.exp(log_condition(Yb)) == pytest.approx(e.cond_unscaled, rel=1e-9)
    assert e.nb == arm3.sizes["nb"] == 20
    # reproducible: the same seed gives the same trajectory
    again = excite(ARM3, kernel=arm3, **{**SMALL, "restarts": 1})
    twice = excite(ARM3, kernel=arm3, **{**SMALL, "restarts": 1})
    np.testing.assert_array_equal(again.a, twice.a)
    np.testing.assert_array_equal(again.offset, twice.offset)


def test_written_scenario_runs_and_its_csv_is_the_log_format(
        excitation, arm3, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    e = excitation
    path = tmp_path / "runs" / "excite.yaml"
    e.write(path, "ctcgen excite examples/arm3.yaml -o excite.yaml")
    text = path.read_text()
    assert text.startswith("# Excitation trajectory written by ctcgen")
    assert "\nrobot: " in text and str(tmp_path) not in text.split("\nrobot:")[0]
    desc = load_description(ARM3)
    sc = load_scenario(path, desc)
    assert Path(sc.robot).resolve() == ARM3  # relative to the scenario's folder
    assert sc.horizon == e.duration and sc.dt == e.dt and sc.control_rate == e.control_rate
    assert sc.settling_time == desc.controller.settling_time
    # the trajectory is reproduced exactly, and the run starts on it
    q_ref, qd_ref, qdd_ref = sc.reference(3)
    expected = e.sample(sc.times())
    for got, want in zip((q_ref, qd_ref, qdd_ref), expected):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(sc.q0, q_ref[0])
    np.testing.assert_array_equal(sc.qd0, qd_ref[0])

    monkeypatch.chdir(ROOT)
    csv = tmp_path / "log.csv"
    assert main(["simulate", "examples/arm3.yaml", "-s", str(path), "-o", str(arm3.out_dir),
                 "--csv", str(csv), "-q"]) == 0
    header = csv.read_text().splitlines()[0].split(",")
    names = desc.joint_names
    assert header == ["t"] + [f"{c}_{n}" for c in CSV_COLUMNS for n in names]
    assert header[:13] == ["t"] + [f"{c}_{n}" for c in ("q", "qd", "qdd", "u") for n in names]
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    t, q, qd, qdd, u = rows[:, 0], rows[:, 1:4], rows[:, 4:7], rows[:, 7:10], rows[:, 10:13]
    assert rows.shape == (sc.n_steps + 1, 19)
    np.testing.assert_allclose(t, sc.times(), rtol=0, atol=1e-12)
    # qdd: the plant's forward dynamics at each sample, and the slope of qd
    np.testing.assert_array_equal(qdd, arm3.forward_dynamics(q, qd, u))
    # over the step that follows (to O(dt): u is held over it), away from a velocity
    # reversal, where Coulomb friction makes qdd jump
    slope = (qd[2:] - qd[1:-1]) / sc.dt
    sign = np.sign(qd)
    smooth = np.all((sign[2:] == sign[1:-1]) & (sign[:-2] == sign[1:-1])
                    & (np.abs(qd[1:-1]) > 0.02 * np.max(np.abs(qd), axis=0)), axis=1)
    assert np.count_nonzero(smooth) > 0.9 * len(smooth)
    scale = np.max(np.abs(qdd), axis=0)
    assert np.all(np.max(np.abs(slope - qdd[1:-1])[smooth], axis=0) < 0.02 * scale)
    # tracking starts with zero error (the initial state is on the trajectory)
    np.testing.assert_array_equal(q[0], q_ref[0])
    assert np.max(np.abs(q - q_ref)) < 0.01


def test_csv_qdd_is_the_plant_s_and_identifies_its_base_parameters(
        excitation, arm3, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The issue's demo in small: a "true" robot (masses +-20 %, COMs shifted, more
    friction and armature) runs the excitation (with a push); from the log, the plant's
    inverse dynamics gives back u + disturbance, and least squares on the model's base
    regressor gives back the plant's base parameters. (The plant compiles at
    numbers_only_cflags: the same numbers as the default flags.)"""
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("arm3", "arm3_plant"))
    text = ARM3.read_text()
    for old, new in (("mass: 1.5", "mass: 1.8"), ("mass: 0.7", "mass: 0.56"),
                     ("com: [0.15, 0.01, 0]", "com: [0.17, 0.0, 0.01]"),
                     ("com: [0.1, 0, 0.005]", "com: [0.09, 0.01, 0.0]"),
                     ("viscous: 5.0, coulomb: 1.0", "viscous: 6.0, coulomb: 1.5"),
                     ("armature: 0.05", "armature: 0.08")):
        assert old in text
        text = text.replace(old, new)
    true = tmp_path / "arm3_true.yaml"
    true.write_text(text)
    path = tmp_path / "excite.yaml"
    excitation.write(path)
    with path.open("a") as fh:
        fh.write("plant: {description: arm3_true.yaml}\n"
                 "disturbances: [{joint: extend, start: 1.0, end: 1.2, effort: 5.0}]\n")
    desc = load_description(ARM3)
    sc = load_scenario(path, desc)
    res = simulate(arm3, sc, description=desc, plant_dir=tmp_path / "plants")
    plant = build_plant(desc, sc, arm3, tmp_path / "plants")
    effort = res.u + res.disturbance
    assert np.any(res.disturbance != 0)
    np.testing.assert_array_equal(res.qdd, plant.forward_dynamics(res.q, res.qd, effort))
    model = arm3.forward_dynamics(res.q, res.qd, effort)
    assert np.max(np.abs(model - res.qdd)) > 0.1  # the model's would be another log

    csv = tmp_path / "log.csv"
    write_csv(res, csv)
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    q, qd, qdd, u, d = (rows[:, 1 + 3 * i:4 + 3 * i] for i in (0, 1, 2, 3, 5))
    np.testing.assert_array_equal(qdd, res.qdd)  # 17 digits: read back bitwise
    # what identification relies on: the plant's inverse dynamics at the log's states
    back = plant.inverse_dynamics(q, qd, qdd)
    scale = np.max(np.abs(u + d), axis=0)
    assert np.max(np.abs(back - (u + d)) / scale) < 1e-9
    assert np.max(np.abs(arm3.inverse_dynamics(q, qd, qdd) - (u + d)) / scale) > 1e-2
    # and least squares on the model's base regressor recovers the plant's base parameters
    Y = arm3.base_regressor(q[::10], qd[::10], qdd[::10]).reshape(-1, arm3.sizes["nb"])
    found = np.linalg.lstsq(Y, (u + d)[::10].ravel(), rcond=None)[0]
    truth = arm3.base_parameters.to_base(plant.default_params)
    assert np.max(np.abs(found - truth) / np.maximum(np.abs(truth), 1e-3)) < 1e-6


def test_cli_excite_writes_the_scenario_atomically(
        double_pendulum, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    monkeypatch.chdir(ROOT)
    folder = tmp_path / "out"
    out = folder / "excite.yaml"
    args = ["excite", "examples/double_pendulum.yaml", "-o", str(out), "--harmonics", "2",
            "--periods", "1", "--duration", "2", "--restarts", "1",
            "--build-dir", str(double_pendulum.out_dir)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "optimised" in printed and f"wrote {out}" in printed
    assert "shoulder [rad]: q in" in printed and "(default position, velocity limits)" in printed
    assert sorted(p.name for p in folder.iterdir()) == ["excite.yaml"]  # no temporary left
    text = out.read_text()
    assert "ctcgen excite examples/double_pendulum.yaml" in text.splitlines()[0]
    assert "(position and velocity: default)" in text
    sc = load_scenario(out, load_description(ROOT / "examples" / "double_pendulum.yaml"))
    assert [tr.kind for tr in sc.trajectories] == ["fourier", "fourier"]
    assert len(sc.trajectories[0].params["a"]) == 2 and sc.horizon == 2.0
    # rerun: overwrites its own file, with the same content
    assert main([*args, "-q"]) == 0
    assert out.read_text() == text


@pytest.mark.parametrize(("extra", "message"), [
    (["--harmonics", "0"], "argument --harmonics: must be at least 1, got 0"),
    (["--duration", "-1"], "--duration: must be a number > 0"),
    (["--duration", "1.0005"], "is not a whole number of steps"),
    (["--control-rate", "300"], "is not a whole number of steps of 0.001 s"),
    (["--samples", "3"], "samples must be a whole number >= 21"),
])
def test_cli_excite_refuses_bad_options(double_pendulum, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str], extra: list[str],
                                        message: str) -> None:
    from ctcgen.cli import main

    monkeypatch.chdir(ROOT)
    out = tmp_path / "excite.yaml"
    try:
        code = main(["excite", "examples/double_pendulum.yaml", "-o", str(out), "-q",
                     "--build-dir", str(double_pendulum.out_dir), *extra])
    except SystemExit as exc:  # argparse's checks
        code = exc.code  # type: ignore[assignment]
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_excite_checks_its_kernel(arm3) -> None:
    from ctcgen.core.errors import UsageError

    with pytest.raises(UsageError, match="was not built from this description"):
        excite(ROOT / "examples" / "double_pendulum.yaml", kernel=arm3, **SMALL)
    with pytest.raises(UsageError, match="unknown criterion 'best'"):
        excite(ARM3, kernel=arm3, criterion="best", **SMALL)


def test_qdd_of_a_failed_run_is_nan_where_the_state_is(arm3, tmp_path: Path) -> None:
    """The samples after a failing step are NaN (NAME_simulate): their qdd is NaN too,
    the others' the plant's forward dynamics, and the CSV writes them as nan."""
    import dataclasses

    from ctcgen.commands.simulate import plant_acceleration

    rng = np.random.default_rng(3)
    q, qd, u = (rng.uniform(-1, 1, (6, 3)) for _ in range(3))
    q[4:] = np.nan
    qdd = plant_acceleration(arm3.forward_dynamics, q, qd, u)
    assert np.all(np.isnan(qdd[4:])) and np.all(np.isfinite(qdd[:4]))
    np.testing.assert_array_equal(qdd[:4], arm3.forward_dynamics(q[:4], qd[:4], u[:4]))
    sc = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml",
                       load_description(ROOT / "examples" / "pendulum.yaml"))
    from ctcgen.commands.simulation.results import SimulationResult

    res = SimulationResult(np.arange(6.0), q, qd, u, q, qd, qdd, np.zeros_like(q),
                           ("yaw", "shoulder", "extend"), sc)
    write_csv(dataclasses.replace(res, qdd=qdd), tmp_path / "failed.csv")
    last = (tmp_path / "failed.csv").read_text().splitlines()[-1].split(",")
    assert last[1:4] == ["nan"] * 3 and last[7:10] == ["nan"] * 3
    write_csv(res, tmp_path / "by_hand.csv")  # no qdd: its columns are left out
    assert "qdd_" not in (tmp_path / "by_hand.csv").read_text().splitlines()[0]


def test_excite_without_scipy_says_what_to_install(arm3, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from ctcgen.core.errors import CtcgenError

    monkeypatch.setitem(sys.modules, "scipy.optimize", None)  # import fails
    with pytest.raises(CtcgenError, match=r"excite needs SciPy .*ctcgen\[identify\]"):
        excite(ARM3, kernel=arm3, **SMALL)


# --------------------------------------------------------------------------- the optimiser


def _problem(kernel, robot: Path = ARM3):
    from ctcgen.commands.excite import _Problem, joint_limits

    return _Problem(kernel, joint_limits(load_description(robot)), 2.0, 3, 64)


def test_gradient_is_the_objective_s_derivative(arm3) -> None:
    """The analytic gradient of log cond(W D^-1) (through W^T W's eigenvectors and the
    regressor's derivatives along the trajectory) and the effort constraints' Jacobian
    (dY_b pi_b) against central differences of the functions themselves, at a random
    start and at a point of the path (arm3: revolute and prismatic joints, Coulomb
    friction, effort limits)."""
    problem = _problem(arm3)
    rng = np.random.default_rng(5)
    for x in (problem.random_start(rng), problem.random_start(rng) * 0.7):
        grad, jac = problem.gradient(x), problem.effort_jacobian(x)
        h, eye = 1e-5, np.eye(x.size)
        fd = np.array([(problem.log_cond(x + h * e) - problem.log_cond(x - h * e)) / (2 * h)
                       for e in eye])
        jfd = np.array([(problem.effort_margin(x + h * e) - problem.effort_margin(x - h * e))
                        / (2 * h) for e in eye]).T
        assert np.max(np.abs(grad - fd)) <= 1e-6 * np.max(np.abs(fd))
        assert np.max(np.abs(jac - jfd)) <= 1e-7 * np.max(np.abs(jfd))
        # the objective is the SVD's log cond, to rounding
        assert problem.log_cond(x) == pytest.approx(problem.exact_log_cond(x), rel=1e-9)


def test_objective_is_the_condition_number_with_its_singular_vectors() -> None:
    """log cond through W = Q R and R's SVD: the tall W's, with the right singular
    vectors of the extreme singular values; inf when W has fewer rows than columns or is
    not finite."""
    from ctcgen.commands.excite import log_condition_vectors

    rng = np.random.default_rng(2)
    U, _ = np.linalg.qr(rng.normal(size=(90, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    for top in (1e2, 1e4, 1e6):
        s = np.geomspace(top, 1.0, 6)
        W = (U * s) @ V.T
        f, _, (lo, hi) = log_condition_vectors(W.reshape(30, 3, 6))
        assert f == pytest.approx(math.log(top), rel=1e-9)
        assert f == pytest.approx(log_condition(W), rel=1e-9)
        assert abs(lo @ V[:, -1]) == pytest.approx(1.0, rel=1e-9)
        assert abs(hi @ V[:, 0]) == pytest.approx(1.0, rel=1e-9)
    W[:, 2] = 0.0  # singular: cond at rounding level
    assert log_condition_vectors(W)[0] > math.log(1e12) and log_condition(W) > math.log(1e12)
    assert log_condition_vectors(W[:5])[0] == math.inf  # fewer rows than columns
    W[0, 0] = np.nan
    assert log_condition_vectors(W)[0] == math.inf


def test_analytic_gradients_end_no_worse_than_finite_differences(arm3) -> None:
    """From the same start, SLSQP with the analytic gradients ends at a cond within 1.3x
    (0.25 in log cond) of where it ends with SciPy's finite differences of the SVD's log
    cond (what ctcgen 0.1 did), and both results keep within the limits on the dense grid
    and lower log cond by more than 1. Both end in local minima of a nonconvex problem,
    and which one a run reaches moves with the last bits of the kernels' numbers (on arm3
    with NAME.c's own sincos: 6.75 analytic, 6.59 finite differences, from 8.09; with
    libm's cos and sin the analytic run had ended lower): "no worse" from one start is
    not a property of the gradients."""
    from scipy.optimize import minimize

    from ctcgen.commands.excite import _optimise
    from ctcgen.core.blas import single_threaded_blas
    from ctcgen.core.progress import Progress

    problem = _problem(arm3)
    A, c = problem.linear()
    constraints = [{"type": "ineq", "fun": lambda x: A @ x + c, "jac": lambda x: A},
                   {"type": "ineq", "fun": problem.effort_margin,
                    "jac": problem.effort_jacobian}]
    found = {}
    with single_threaded_blas():
        for analytic in (True, False):
            (f, x, f0), _ = _optimise(problem, constraints, minimize, 1, 1,
                                           Progress(quiet=True), analytic=analytic)
            assert problem.worst(x) <= 1.0 and f < f0 - 1.0
            found[analytic] = f
    assert found[True] <= found[False] + 0.25, found

