"""ctcgen.commands.simulation.summary: the summary's wording of the effort against its
limit, the JSON summary's stable keys, and a real run whose --json matches the printed
summary. On synthetic results (helpers.synthetic_result: the note's critically damped
error curve) but for the real run."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from ctcgen.commands.scenario import Disturbance
from ctcgen.commands.simulation.summary import summary_dict, summary_lines

from helpers import ROOT, png_size, require, synthetic_result


def test_effort_wording_follows_the_limit() -> None:
    """No 'at or over the limit for 0.000 s' for a joint that never reached it."""
    within = "\n".join(summary_lines(synthetic_result(1, effort=5.0, peak=1.0)))
    assert "peak effort 1, within the limit 5 (20 % of it)" in within
    assert "0.000 s" not in within and "over the limit" not in within
    assert "no effort limit given" in "\n".join(summary_lines(synthetic_result(1, effort=None)))
    over = synthetic_result(1, effort=0.5, peak=1.0)
    s = over.summary[0]
    assert s.time_saturated == pytest.approx(math.log(2) / 10, abs=2e-3)  # 1 e^-10t > 0.5
    assert f"over the limit for {s.time_saturated:.3f} s" in "\n".join(summary_lines(over))
    clamped = synthetic_result(1, effort=0.5, peak=1.0, saturation=True)
    assert clamped.summary[0].time_saturated == pytest.approx(s.time_saturated)
    assert (f"peak effort 0.5 (limit 0.5), at the limit (clamped) for {s.time_saturated:.3f} s"
            in "\n".join(summary_lines(clamped)))


RUN_KEYS = {"horizon", "dt", "n_steps", "integrator", "control_rate", "saturation",
            "plant_is_model", "scenario", "wall_time", "disturbances", "law", "plant"}


JOINT_KEYS = {"name", "unit", "requested_settling_time", "threshold", "steps", "peak_effort",
              "effort_limit", "time_at_limit", "rms_error", "final_error",
              "disturbance_deviation"}


STEP_KEYS = {"t", "from", "to", "settled", "settling_time", "overshoot_percent", "window_end",
             "window_ended_by", "error_at_window_end"}


def test_summary_dict_has_stable_keys_and_json_values() -> None:
    res = synthetic_result(2, horizon=0.4, disturbances=(Disturbance(0, 0.3, 0.35, 1.0),))
    data = json.loads(json.dumps(summary_dict(res, robot="r"), allow_nan=False))
    assert set(data) == {"format", "ctcgen", "run", "joints"} and data["format"] == 1
    assert set(data["run"]) == RUN_KEYS | {"robot"} and data["run"]["plant"] == "ctcgen"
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
    require("matplotlib")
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
    assert png_size(png)[0] <= 2400
