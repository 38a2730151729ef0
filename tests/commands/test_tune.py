"""ctcgen tune: the shortest settling times within the effort limits.

Each answer is checked by simulating it again through ``ctcgen.commands.simulate`` (the
command's own path, not tune's runner): within the caps at the answer, and over the
binding joint's cap with that settling time 2 % shorter. The pendulum's answer is
also checked against its closed form.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.cli.app import _parser, main
from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.tune import (
    MARGIN,
    MAX_DOUBLINGS,
    OVERLAY_MARKER,
    SCAN,
    TOLERANCE,
    Evaluation,
    TuneError,
    _excess,
    _infeasible,
    _Runner,
    _smallest,
    tune,
)
from ctcgen.core.errors import UsageError
from ctcgen.core.settling import settling_constant
from ctcgen.description import load_description

from helpers import ROOT, at_root, numbers_only_cflags

PENDULUM_SCENARIO = ROOT / "examples" / "pendulum_scenario.yaml"
ARM_SCENARIO = ROOT / "examples" / "arm3_scenario.yaml"


def _setup(built, name: str, scenario: Path):
    kernel = built(name)
    desc = load_description(ROOT / "examples" / f"{name}.yaml")
    return kernel, desc, load_scenario(scenario, desc)


def _peaks(kernel, scenario, desc, settling_time) -> np.ndarray:
    """Peak |u| per joint of the scenario at ``settling_time``, through ctcgen.simulate
    (nominal plant, no saturation: what tune measures)."""
    sc = dataclasses.replace(scenario, settling_time=tuple(float(t) for t in settling_time),
                             saturation=False)
    res = ctcgen.simulate(kernel, sc, description=desc)
    return np.array([s.peak_effort for s in res.summary])


def _check_answer(kernel, scenario, desc, result) -> None:
    """Within every cap at the answer; each binding joint over its cap 2 % shorter."""
    cap = result.cap
    peaks = _peaks(kernel, scenario, desc, result.settling_time)
    np.testing.assert_allclose(peaks, result.peak_effort, rtol=1e-12)
    limited = np.isfinite(cap)
    assert np.all(peaks[limited] <= cap[limited]), (peaks, cap)
    names = list(result.joint_names)
    shortened = {}
    for i, binds in enumerate(result.binding_joint):
        if binds is None:
            continue
        ts = np.array(result.settling_time)
        if result.mode == "common":
            ts *= 0.98
        else:
            ts[i] *= 0.98
        b = names.index(binds)
        shortened[names[i]] = p = _peaks(kernel, scenario, desc, ts)
        assert p[b] > cap[b], f"{names[i]} 2 % shorter: {binds} still within its cap"
    assert shortened, "no joint binds"


@pytest.mark.parametrize("mode", ["common", "per_joint"])
@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_pendulum_experiment(built, mode: str, margin: float) -> None:
    kernel, desc, scenario = _setup(built, "pendulum", PENDULUM_SCENARIO)
    result = tune(kernel, scenario, desc, margin=margin, mode=mode)
    _check_answer(kernel, scenario, desc, result)
    # Closed form: the peak is right after a step of pi from rest, where G and the
    # friction vanish (sin 0 = sin pi = 0): |u| = M kp pi, M = m l^2 / 3 = 1/3 kg m^2,
    # kp = (P / T)^2, so T = P sqrt(M pi / cap).
    P = settling_constant(desc.controller.threshold)
    T = P * math.sqrt(math.pi / 3 / ((1 - margin) * 20.0))
    assert T - 1e-6 <= result.settling_time[0] <= T + TOLERANCE
    assert result.binding_joint == ("hinge",)
    assert result.peak_time[0] in (pytest.approx(0.5), pytest.approx(6.0))
    assert any("disturbances" in n for n in result.notes)


def test_reported_settling_time_is_the_measured_one(built) -> None:
    """The table's "settled" is what ``ctcgen simulate`` measures on the answer's run
    (the longest of the joint's steps, same numbers to 1e-12), and on the pendulum at
    1 kHz (T_s = 1400 control periods) it is T_s within 0.2 %: delivered, no note."""
    from ctcgen.commands.scenario import PlantSpec

    kernel, desc, scenario = _setup(built, "pendulum", PENDULUM_SCENARIO)
    result = tune(kernel, scenario, desc, mode="common")
    sc = dataclasses.replace(scenario, settling_time=tuple(float(t) for t in
                                                          result.settling_time),
                             saturation=False, plant=PlantSpec())
    res = ctcgen.simulate(kernel, sc, description=desc)
    expected = [max(st.settling_time for st in s.steps) for s in res.summary]
    np.testing.assert_allclose(result.settled, expected, rtol=1e-12)
    assert abs(result.settled[0] / result.settling_time[0] - 1) < 2e-3
    assert result.delivered() == (True,) and result.rate_notes() == ()
    assert result.rates is not None and result.rates.rate_hz == 1000.0
    (row,) = [line for line in result.lines() if line.strip().startswith("hinge")]
    assert f"{result.settled[0]:.4f}" in row and "!" not in row
    data = result.to_dict()
    assert data["settled"] == {"hinge": pytest.approx(expected[0], rel=1e-12)}
    assert data["delivered"] == {"hinge": True} and data["control_rate"] == 1000.0


@pytest.mark.parametrize("mode", ["common", "per_joint"])
def test_arm(built, mode: str) -> None:
    kernel, desc, scenario = _setup(built, "arm3", ARM_SCENARIO)
    result = tune(kernel, scenario, desc, mode=mode)
    _check_answer(kernel, scenario, desc, result)
    if mode == "common":
        assert len(set(result.settling_time)) == 1
        assert len(set(result.binding_joint)) == 1
        return
    # per joint: no T_i longer than the common answer, and no T_i can be shortened by
    # the tolerance alone: its binding joint goes over its cap
    common = tune(kernel, scenario, desc, mode="common")
    assert np.all(result.settling_time <= common.settling_time)
    assert len(set(result.settling_time)) > 1
    for i in range(desc.nq):
        ts = np.array(result.settling_time)
        ts[i] -= TOLERANCE
        j = desc.joint_names.index(result.binding_joint[i])
        assert _peaks(kernel, scenario, desc, ts)[j] > result.cap[j]


def test_a_limit_that_does_not_bind_leaves_the_floor(built, tmp_path: Path) -> None:
    """arm3's shoulder following a quintic from rest: its effort is mostly feed-forward
    and stays within the cap however short its T_s: it gets the floor (10 control
    periods), without a binding joint, and the table says so."""
    text = ARM_SCENARIO.read_text().replace(
        "steps: [{t: 0.2, q: 0.8}, {t: 2.2, q: 0.0}]", "quintic: {t0: 0.2, t1: 1.2, q1: 0.8}")
    path = tmp_path / "quintic.yaml"
    path.write_text(text.replace("robot: arm3.yaml", f"robot: {ROOT / 'examples/arm3.yaml'}"))
    kernel, desc, scenario = _setup(built, "arm3", path)
    result = tune(kernel, scenario, desc, mode="per_joint")
    assert result.floor == pytest.approx(0.01)
    assert result.settling_time[1] == pytest.approx(0.01)
    assert result.binding_joint[1] is None
    assert any(line.startswith("note: shoulder: within its cap down to the floor")
               for line in result.lines())
    peaks = _peaks(kernel, scenario, desc, result.settling_time)
    assert np.all(peaks <= result.cap)


def test_reference_that_no_settling_time_can_follow(built) -> None:
    """The pendulum held horizontal needs m g l/2 = 4.905 N m of gravity alone: with a
    cap of 0.2 x 20 = 4 N m no T_s follows it; the message names the joint and time."""
    kernel, desc, scenario = _setup(built, "pendulum", PENDULUM_SCENARIO)
    sc = dataclasses.replace(scenario, trajectories=(dataclasses.replace(
        scenario.trajectories[0], params={"steps": [(0.5, math.pi / 2)]}),), disturbances=())
    with pytest.raises(TuneError) as exc:
        tune(kernel, sc, desc, margin=0.8)
    text = str(exc.value)
    assert text.startswith("joint hinge: the reference needs |u| = 4.905 at t = 0.5 s")
    assert "over (1 - 0.8) x its limit = 4" in text


def _synthetic(peak):
    """A 1-D problem for ``_smallest``: peak(T) of one joint with cap 1, and a log of
    the settling times it was run at."""
    tried: list[float] = []

    def run(T: float) -> Evaluation:
        tried.append(T)
        return Evaluation((T,), np.array([peak(T)]), np.array([0.25]), False)

    def excess(ev: Evaluation) -> float:
        return _excess(ev, np.array([1.0]), [0])

    return run, excess, tried


def _fail(T: float, ev: Evaluation) -> TuneError:
    return _infeasible(T, ev, ("j",), np.array([1.0]), [0], "one common settling time")


@pytest.mark.parametrize("start", [0.05, 1.0, 30.0])
def test_search_on_a_known_curve(start: float) -> None:
    """peak = (0.4 / T)^2: the answer is 0.4 s; from any start, within the tolerance
    above it. Runs: the scan (doublings up, or steps of SCAN down, to the first
    T over the cap), then at most 4 to shrink the bracket (the interpolation in log T
    is exact here, each estimate probed on both sides)."""
    run, excess, tried = _synthetic(lambda T: (0.4 / T) ** 2)
    found = _smallest(run, excess, start, 0.01, 1000.0, TOLERANCE, infeasible=_fail)
    assert 0.4 <= found.T <= 0.4 + TOLERANCE
    assert found.bad is not None and found.bad.settling_time[0] >= found.T - TOLERANCE
    scan = math.ceil(abs(math.log(start / 0.4)) / -math.log(SCAN if start > 0.4 else 0.5)) + 1
    assert len(tried) <= scan + 4, tried


def test_search_is_not_fooled_below_the_first_bracket() -> None:
    """Over the cap only for T in (0.5, 0.6): scanning down from 1 s by 0.8 finds
    0.512 over, and the answer is the upper edge of that band, 0.6 s; the feasible
    settling times below 0.5 s are not looked for (the module's docstring says so)."""
    run, excess, _ = _synthetic(lambda T: 2.0 if 0.5 < T < 0.6 else 0.5)
    found = _smallest(run, excess, 1.0, 0.01, 1000.0, TOLERANCE, infeasible=_fail)
    assert 0.6 <= found.T <= 0.6 + TOLERANCE


def test_search_within_the_caps_everywhere_stops_at_the_floor() -> None:
    run, excess, _ = _synthetic(lambda T: 0.5)
    found = _smallest(run, excess, 1.0, 0.01, 1000.0, TOLERANCE, infeasible=_fail)
    assert found.T == 0.01 and found.bad is None


def test_search_over_the_caps_everywhere_names_joint_time_and_effort() -> None:
    run, excess, tried = _synthetic(lambda T: 3.0)
    with pytest.raises(TuneError) as exc:
        _smallest(run, excess, 1.0, 0.01, 1024.0, TOLERANCE, infeasible=_fail)
    assert tried[-1] == 1024.0 and len(tried) == MAX_DOUBLINGS + 1
    assert str(exc.value) == (
        "one common settling time: joint j needs |u| = 3 at t = 0.25 s even with T_s = "
        "1024 s (10 doublings), over its cap 1: check the initial state and the "
        "disturbances, lower the margin or raise the limit")


def test_effort_need_not_fall_as_settling_times_grow(built) -> None:
    """The pendulum started spinning at 300 rad/s, reference hanging at rest: at t = 0
    the law asks qd0 (b - M kv) = 300 (0.1 - kv / 3): over the 18 N m cap both for
    short T_s (braking) and for very long ones (friction compensation, 30 N m). tune
    finds the window between and the answer is within the caps."""
    kernel, desc, scenario = _setup(built, "pendulum", PENDULUM_SCENARIO)
    sc = dataclasses.replace(scenario, horizon=0.5, qd0=(300.0,), trajectories=(),
                             disturbances=())
    result = tune(kernel, sc, desc, mode="common")
    assert 1.0 < result.settling_time[0] < 1024.0
    assert result.peak_effort[0] <= result.cap[0]
    assert _peaks(kernel, sc, desc, [1024.0])[0] > result.cap[0]
    _check_answer(kernel, sc, desc, result)


def test_joints_without_a_limit_are_reported(built, tmp_path: Path) -> None:
    """The double pendulum with the elbow's limit removed: per joint it keeps its
    settling time (0.6 s) and the table says "no limit"; --common gives it the common
    value. Without any limit tuning is refused."""
    text = (ROOT / "examples" / "double_pendulum.yaml").read_text()
    assert text.count("limits: {effort: 20}") == 1
    robot = tmp_path / "double_pendulum.yaml"
    robot.write_text(text.replace("limits: {effort: 20}", "limits: {}"))
    scenario_path = tmp_path / "steps.yaml"
    scenario_path.write_text("horizon: 3.0\nreference:\n  - steps: [{t: 0.2, q: 0.6}]\n")
    with pytest.MonkeyPatch.context() as mp:  # numbers and messages, not speed
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags("double_pendulum"))
        ctcgen.build(robot, tmp_path / "k", resources=False)
    kernel = ctcgen.load(tmp_path / "k")
    desc = load_description(robot)
    scenario = load_scenario(scenario_path, desc)

    per = tune(kernel, scenario, desc, mode="per_joint")
    assert per.tuned == (True, False)
    assert per.settling_time[1] == 0.6 and per.binding_joint == ("shoulder", None)
    (row,) = [line for line in per.lines() if line.strip().startswith("elbow")]
    assert "no limit" in row and "(kept at 0.6 s)" in row
    assert any("no effort limit: elbow; kept at" in line for line in per.lines())
    _check_answer(kernel, scenario, desc, per)

    common = tune(kernel, scenario, desc, mode="common")
    assert common.settling_time[0] == common.settling_time[1]
    assert any("no effort limit: elbow; these joints take the common settling time too"
               in line for line in common.lines())
    data = common.to_dict()
    assert data["effort_limit"]["elbow"] is None and data["effort_cap"]["elbow"] is None

    none = tmp_path / "none.yaml"
    none.write_text(robot.read_text().replace("limits: {effort: 40}", "limits: {}"))
    with pytest.raises(UsageError, match="no joint has an effort limit"):
        tune(kernel, scenario, load_description(none))


def _cli(built, name: str, *args: str) -> int:
    """``ctcgen tune`` from the repo root on the session's build of examples/NAME."""
    out = str(built(name).out_dir)
    with at_root():
        return main(["tune", f"examples/{name}.yaml", "-o", out, "-q", *args])


def test_cli_json_overlay_and_plot(built, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    js, overlay, png = tmp_path / "t.json", tmp_path / "t.yaml", tmp_path / "t.png"
    assert _cli(built, "pendulum", "--scenario", "examples/pendulum_scenario.yaml",
                "--margin", "0.1", "--common", "--json", str(js), "--write-overlay",
                str(overlay), "--plot", str(png)) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("tune (one common settling time): the shortest settling times "
                               "with |u| <= (1 - 0.1) x the effort limit, to 1 ms;")
    assert lines[1].startswith("  T_s: the gains' settling time; settled: measured in the "
                               "simulated loop")
    assert lines[2].split() == ["joint", "T_s", "[s]", "settled", "[s]", "peak", "|u|", "at",
                                "t", "[s]", "limit", "binds"]
    data = json.loads(js.read_text())
    assert {"settling_time", "peak_effort", "binding_joint", "effort_limit", "mode",
            "margin", "tolerance", "simulations"} <= set(data)
    assert data["mode"] == "common" and data["margin"] == 0.1 and data["tolerance"] == 0.001
    assert set(data["settling_time"]) == {"hinge"} and data["binding_joint"] == {"hinge": "hinge"}
    t_s = data["settling_time"]["hinge"]
    assert f"{t_s:.4f}" in lines[3] and data["effort_limit"] == {"hinge": 20.0}
    assert data["peak_effort"]["hinge"] <= 18.0
    assert data["scenario"] == "examples/pendulum_scenario.yaml"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # the overlay is accepted by build: the description's settling time becomes t_s
    # exactly, and simulate (which takes the description's) stays within the cap
    assert overlay.read_text().startswith(f"# {OVERLAY_MARKER}")
    k = tmp_path / "k"
    with at_root():
        assert main(["build", "examples/pendulum.yaml", "--overlay", str(overlay), "-o", str(k),
                     "-q"]) == 0
        manifest = json.loads((k / "manifest.json").read_text())
        assert manifest["controller"]["settling_time"] == [t_s]
        assert main(["simulate", "examples/pendulum.yaml", "--overlay", str(overlay), "-o",
                     str(k), "-s", "examples/pendulum_scenario.yaml", "--json",
                     str(tmp_path / "s.json"), "-q"]) == 0
    sim = json.loads((tmp_path / "s.json").read_text())
    assert sim["joints"][0]["requested_settling_time"] == t_s
    assert sim["joints"][0]["peak_effort"] == pytest.approx(data["peak_effort"]["hinge"],
                                                            rel=1e-12)
    capsys.readouterr()
    # a second run may replace the overlay it wrote
    assert _cli(built, "pendulum", "-s", "examples/pendulum_scenario.yaml",
                "--write-overlay", str(overlay)) == 0


def test_figure_has_a_panel_per_joint(built) -> None:
    kernel, desc, scenario = _setup(built, "arm3", ARM_SCENARIO)
    result = tune(kernel, scenario, desc, mode="per_joint", curves=True)
    fig = result.figure()
    labels = [ax.get_label() for ax in fig.axes]
    assert labels == [f"{n}:peak effort" for n in desc.joint_names]
    for c in result.curves:
        assert result.settling_time[c.joint] in c.settling_time
        # the curve passes through the answer, with the answer's peak
        at = list(c.settling_time).index(result.settling_time[c.joint])
        assert c.peak[at] == result.peak_effort[c.joint]
    with pytest.raises(ValueError, match="curves"):
        tune(kernel, scenario, desc, mode="common").figure()


def test_infeasible_exits_1_and_writes_nothing(built, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "horizontal.yaml"
    scenario.write_text(f"robot: {ROOT / 'examples/pendulum.yaml'}\nhorizon: 2.0\n"
                        "reference:\n  - steps: [{t: 0.5, q: pi/2}]\n")
    outputs = [tmp_path / "t.json", tmp_path / "t.yaml", tmp_path / "t.png"]
    assert _cli(built, "pendulum", "-s", str(scenario), "--margin", "0.8", "--json",
                str(outputs[0]), "--write-overlay", str(outputs[1]), "--plot",
                str(outputs[2])) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "ctcgen: error: joint hinge: the reference needs |u| = 4.905 at t = 0.5 s")
    assert not any(p.exists() for p in outputs)


def test_help_states_the_defaults() -> None:
    (sub,) = [a for a in _parser()._actions if a.dest == "command"]
    actions = {a.dest: a for a in sub.choices["tune"]._actions}
    assert f"(default {MARGIN:g})" in actions["margin"].help
    assert f"(default {TOLERANCE:g} s)" in actions["tolerance"].help


def test_api_checks_its_options(built) -> None:
    kernel, desc, scenario = _setup(built, "pendulum", PENDULUM_SCENARIO)
    for kwargs, text in (({"margin": 1.0}, "--margin"), ({"mode": "both"}, "mode 'both'"),
                         ({"tolerance": -1.0}, "--tolerance")):
        with pytest.raises(UsageError, match=text):
            ctcgen.tune(kernel, scenario, desc, **kwargs)


def test_a_run_that_diverges_counts_as_infinite_effort(built) -> None:
    """T_s = 1 ms at dt = 1 ms (w0 dt = 5.8, far below the floor of 10 control
    periods): the sampled loop is unstable and the C loop stops with
    NAME_ERR_DIVERGED; the runner reports infinite peaks, not an error."""
    kernel, _, scenario = _setup(built, "pendulum", PENDULUM_SCENARIO)
    ev = _Runner(kernel, scenario)([0.001])
    assert ev.diverged and ev.peak[0] == math.inf
    assert not _Runner(kernel, scenario)([1.0]).diverged


def test_a_build_without_what_tune_and_excite_call_is_refused_in_one_line(
        tmp_path: Path) -> None:
    """A build of the law alone (``build --functions computed_torque``): ``tune`` and
    ``excite`` refuse before any work, naming at once every function they lack and the
    ``--functions`` that builds them too (not the first missing method mid-run)."""
    import os

    from ctcgen.commands.excite import excite

    from helpers import build_functions, numbers_only_cflags

    os.environ["CTCGEN_CFLAGS"] = numbers_only_cflags("pendulum")
    try:
        k = build_functions("pendulum", tmp_path / "out", "computed_torque")
    finally:
        del os.environ["CTCGEN_CFLAGS"]
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    scenario = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc)
    with pytest.raises(UsageError) as tuned:
        tune(k, scenario, desc)
    assert str(tuned.value) == (
        f"tune: {k.out_dir} has no simulate and no inverse_dynamics and no mass_matrix (built "
        "with --functions computed_torque); tuning needs them: rebuild with --functions "
        "simulate,inverse_dynamics")
    with pytest.raises(UsageError) as excited:
        excite(desc, kernel=k)
    assert str(excited.value) == (
        f"excite: {k.out_dir} has no base_regressor and no inverse_dynamics (built with "
        "--functions computed_torque); the optimisation needs them: rebuild with --functions "
        "computed_torque,base_regressor,inverse_dynamics")
