"""The simulation's figure, summary wording and JSON summary (issue 12, section 7).

Most tests run on synthetic results (the note's critically damped error curve, no
compiler needed), so that 16 joints cost nothing; one runs the real CLI.
"""
from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from ctcgen.commands.scenario import Disturbance, PlantSpec, Scenario, Trajectory
from ctcgen.commands.simulation.figures import figure, plot
from ctcgen.commands.simulation.results import SimulationResult
from ctcgen.commands.simulation.summary import summarize, summary_dict, summary_lines
from ctcgen.core.settling import settling_constant

from helpers import ROOT, require

require("matplotlib")


def _result(nq: int, *, threshold: float = 0.02, t_s: float = 0.3, horizon: float = 1.2,
            steps: tuple[tuple[float, float], ...] = ((0.2, 0.5),),
            disturbances: tuple[Disturbance, ...] = (), effort: float | None = 5.0,
            peak: float = 1.0, saturation: bool = False) -> SimulationResult:
    """A run whose error after each step is e0 (1 + w0 t) exp(-w0 t) (the note's
    critically damped response) on every joint; u is a decaying spike of ``peak``."""
    dt = 1e-3
    sc = Scenario(horizon=horizon, dt=dt, control_every=1, integrator="rk4", q0=(0.0,) * nq,
                  qd0=(0.0,) * nq,
                  trajectories=tuple(Trajectory(j, "steps", {"steps": list(steps)})
                                     for j in range(nq)),
                  disturbances=disturbances, saturation=saturation, plant=PlantSpec())
    t = sc.times()
    q_ref, qd_ref, qdd_ref = sc.reference(nq)
    w0 = settling_constant(threshold) / t_s
    q = np.zeros(nq)[None].repeat(t.size, 0)
    u = np.zeros_like(q)
    before = 0.0
    for t_step, value in steps:
        tau = np.clip(t - t_step, 0.0, None)
        on = t >= t_step - 1e-12
        decay = (1 + w0 * tau) * np.exp(-w0 * tau)
        q[on] = (value - (value - before) * decay[on])[:, None]
        u[on] += (peak * math.copysign(1.0, value - before) * np.exp(-10 * tau[on]))[:, None]
        before = value
    if effort is not None and saturation:
        u = np.clip(u, -effort, effort)
    names = tuple(f"j{i}" for i in range(nq))
    res = SimulationResult(t, q, np.zeros_like(q), u, q_ref, qd_ref, qdd_ref,
                           sc.disturbance(nq), names, sc)
    manifest = {"joints": [{"name": n, "unit": "rad", "effort": effort} for n in names],
                "controller": {"settling_time": [t_s] * nq, "threshold": threshold}}
    import dataclasses

    return dataclasses.replace(res, summary=tuple(summarize(res, manifest)))


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def _axes(fig, joint: str, what: str):
    (ax,) = [a for a in fig.axes if a.get_label() == f"{joint}:{what}"]
    return ax


@pytest.mark.parametrize("nq, cols", [(1, 1), (4, 4), (5, 3), (9, 3), (16, 4)])
def test_plot_is_a_grid_of_legible_size(tmp_path: Path, nq: int, cols: int) -> None:
    """Today's one-column-per-joint figure was 5445 px wide for 9 joints, 9680 px for 16."""
    res = _result(nq)
    png = tmp_path / "p.png"
    plot(res, png, "test")
    width, height = _png_size(png)
    assert 600 <= width <= 2400 and 500 <= height <= 2400, (width, height)
    fig = figure(res)
    lefts = {round(_axes(fig, f"j{i}", "position").get_position().x0, 3) for i in range(nq)}
    assert len(lefts) == cols <= 4
    # every joint's panel keeps a readable width (not squeezed to fit)
    for i in range(nq):
        box = _axes(fig, f"j{i}", "error").get_window_extent()
        assert box.width >= 250 and box.height >= 60, (i, box)
    sizes = [t.get_fontsize() for ax in fig.axes for t in ax.get_yticklabels()]
    assert min(sizes) >= 8


def test_disturbance_is_shaded_only_on_its_joint() -> None:
    res = _result(3, disturbances=(Disturbance(1, 0.8, 0.9, 2.0),))
    fig = figure(res)
    for i in range(3):
        for what in ("position", "error", "effort"):
            spans = [p for p in _axes(fig, f"j{i}", what).patches
                     if p.get_gid() == "disturbance"]
            assert len(spans) == (1 if i == 1 else 0), (i, what)
            for p in spans:
                x = p.get_path().transformed(p.get_patch_transform()).vertices[:, 0]
                assert min(x) == pytest.approx(0.8) and max(x) == pytest.approx(0.9)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "disturbance" in legend


def test_settling_band_and_step_times_are_drawn() -> None:
    """Band: q_ref +- threshold x the step from each step to the next (or the end)."""
    res = _result(2, threshold=0.05, steps=((0.2, 0.5), (0.8, -0.3)))
    fig = figure(res)
    ax = _axes(fig, "j0", "position")
    bands = [c for c in ax.collections if c.get_gid() == "settling band"]
    assert len(bands) == 2
    for band, (t0, t1, ref, size) in zip(bands, [(0.2, 0.8, 0.5, 0.5), (0.8, 1.2, -0.3, 0.8)]):
        xy = np.concatenate([p.vertices for p in band.get_paths()])
        assert xy[:, 0].min() == pytest.approx(t0) and xy[:, 0].max() == pytest.approx(t1,
                                                                                   abs=1e-3)
        assert xy[:, 1].min() == pytest.approx(ref - 0.05 * size)
        assert xy[:, 1].max() == pytest.approx(ref + 0.05 * size)
    for what in ("position", "error", "effort"):
        marks = [ln.get_xdata()[0] for ln in _axes(fig, "j1", what).lines
                 if ln.get_gid() == "step"]
        assert marks == pytest.approx([0.2, 0.8])
    settled = [ln.get_xdata()[0] for ln in _axes(fig, "j0", "error").lines
               if ln.get_gid() == "settled"]
    assert settled == pytest.approx([0.2 + 0.3, 0.8 + 0.3], abs=2e-3)


def test_labels_carry_the_real_threshold() -> None:
    res = _result(1, threshold=0.05)
    fig = figure(res)
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "5 %" in legend and "2 %" not in legend
    assert _axes(fig, "j0", "position").get_title() == "j0: T_s 0.3 s, |u| ≤ 5 N m"
    text = "\n".join(summary_lines(res))
    assert "settled to 5 % in 0.300 s" in text and "2 %" not in text


def test_unsettled_steps_say_so_in_words() -> None:
    """Not 'settled to 2 % in not settled': the error left, where the window ended."""
    res = _result(1, horizon=0.4)  # T_s 0.3 s, step at 0.2 s: the run ends first
    text = "\n".join(summary_lines(res))
    assert "not settled" not in text
    e_end = float(abs(res.q[-1, 0] - res.q_ref[-1, 0]))
    assert (f"step at 0.2 s: did not settle to 2 % within the run (error {e_end:.3g} rad at "
            f"the end, {100 * e_end / 0.5:.3g} % of the step)") in text
    fig = figure(res)  # the error axis, zoomed on the band, still shows the error left
    assert _axes(fig, "j0", "error").get_ylim()[1] >= e_end
    res = _result(1, horizon=1.0, steps=((0.2, 0.5), (0.4, 0.0)))
    text = "\n".join(summary_lines(res))
    assert "step at 0.2 s: did not settle to 2 % before the next step at 0.4 s (error" in text
    assert "step at 0.4 s: settled to 2 % in 0.300 s" in text
    res = _result(1, horizon=1.0, disturbances=(Disturbance(0, 0.35, 0.4, 1.0),))
    assert "before the disturbance at 0.35 s" in "\n".join(summary_lines(res))


def test_effort_wording_follows_the_limit() -> None:
    """No 'at or over the limit for 0.000 s' for a joint that never reached it."""
    within = "\n".join(summary_lines(_result(1, effort=5.0, peak=1.0)))
    assert "peak effort 1, within the limit 5 (20 % of it)" in within
    assert "0.000 s" not in within and "over the limit" not in within
    assert "no effort limit given" in "\n".join(summary_lines(_result(1, effort=None)))
    over = _result(1, effort=0.5, peak=1.0)
    s = over.summary[0]
    assert s.time_saturated == pytest.approx(math.log(2) / 10, abs=2e-3)  # 1 e^-10t > 0.5
    assert f"over the limit for {s.time_saturated:.3f} s" in "\n".join(summary_lines(over))
    clamped = _result(1, effort=0.5, peak=1.0, saturation=True)
    assert clamped.summary[0].time_saturated == pytest.approx(s.time_saturated)
    assert (f"peak effort 0.5 (limit 0.5), at the limit (clamped) for {s.time_saturated:.3f} s"
            in "\n".join(summary_lines(clamped)))


#: The keys of the JSON summary; changing them means raising SUMMARY_FORMAT.
RUN_KEYS = {"horizon", "dt", "n_steps", "integrator", "control_rate", "saturation",
            "plant_is_model", "scenario", "wall_time", "disturbances", "law"}
JOINT_KEYS = {"name", "unit", "requested_settling_time", "threshold", "steps", "peak_effort",
              "effort_limit", "time_at_limit", "rms_error", "final_error",
              "disturbance_deviation"}
STEP_KEYS = {"t", "from", "to", "settled", "settling_time", "overshoot_percent", "window_end",
             "window_ended_by", "error_at_window_end"}


def test_summary_dict_has_stable_keys_and_json_values() -> None:
    res = _result(2, horizon=0.4, disturbances=(Disturbance(0, 0.3, 0.35, 1.0),))
    data = json.loads(json.dumps(summary_dict(res, robot="r"), allow_nan=False))
    assert set(data) == {"format", "ctcgen", "run", "joints"} and data["format"] == 1
    assert set(data["run"]) == RUN_KEYS | {"robot"}
    for joint, s in zip(data["joints"], res.summary):
        assert set(joint) == JOINT_KEYS
        (step,) = joint["steps"]
        assert set(step) == STEP_KEYS
        assert step["settled"] is False and step["settling_time"] is None
        assert step["window_ended_by"] == "disturbance" and step["window_end"] == 0.3
        assert joint["peak_effort"] == s.peak_effort and joint["final_error"] == s.final_error
    assert data["joints"][0]["disturbance_deviation"] == res.summary[0].disturbance_deviation
    assert res.summary[0].disturbance_deviation > 0  # the push moved the joint
    assert data["run"]["disturbances"] == [{"joint": "j0", "start": 0.3, "end": 0.35,
                                            "effort": 1.0}]


def test_cli_simulate_json_plot_and_threshold(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """A real run: a pendulum with a 5 % band; --json matches the printed summary."""
    from ctcgen.cli import main

    text = (ROOT / "examples" / "pendulum.yaml").read_text().replace("threshold: 0.02",
                                                                     "threshold: 0.05")
    robot = tmp_path / "pendulum.yaml"
    robot.write_text(text)
    out_json, png = tmp_path / "s.json", tmp_path / "p.png"
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(robot), "-o", str(tmp_path / "k"), "-q", "--json",
                 str(out_json), "--plot", str(png)]) == 0
    printed = capsys.readouterr().out
    assert "settled to 5 % in" in printed and "2 %" not in printed
    assert f"wrote {out_json}" in printed
    data = json.loads(out_json.read_text())
    assert data["run"]["robot"] == "pendulum" and data["run"]["n_steps"] == 2500
    (joint,) = data["joints"]
    assert set(joint) == JOINT_KEYS and joint["threshold"] == 0.05
    (step,) = joint["steps"]
    assert step["t"] == 0.5 and step["settled"] is True
    assert step["settling_time"] == pytest.approx(1.0, rel=0.01)  # T_s of the description
    assert f"settled to 5 % in {step['settling_time']:.3f} s" in printed
    assert joint["effort_limit"] == 20.0 and joint["time_at_limit"] == 0.0
    assert "within the limit 20" in printed
    assert _png_size(png)[0] <= 2400
