"""Closed-loop simulation: the note's claims, checked on the generated C loop."""
from __future__ import annotations

import json
import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from ctcgen.commands.scenario import load_scenario
from ctcgen.commands.simulate import simulate, simulate_reference
from ctcgen.control.gains import gains
from ctcgen.core.settling import settling_constant
from ctcgen.description import load_description

from helpers import ROOT, at_root, numbers_only_cflags, require, robot_data, scenario_from_text


def test_settling_constant_solves_the_note_equation() -> None:
    for threshold in (0.02, 0.05, 0.001):
        P = settling_constant(threshold)
        assert (1 + P) == pytest.approx(threshold * math.exp(P), rel=1e-13)
    assert settling_constant(0.02) == pytest.approx(5.8339, abs=5e-5)
    g = gains([1.0, 2.0])
    np.testing.assert_allclose(g.kv, 2 * np.sqrt(g.kp))
    with pytest.raises(ValueError, match=r"settling times must be finite and > 0, got \[0\.\]"):
        gains([0.0])


def test_error_follows_the_critically_damped_curve(built, tmp_path: Path) -> None:
    """Exact model, continuous control: e(t) = e0 (1 + w0 t) exp(-w0 t) per joint,
    2 % at T_s, no overshoot, although the joints are dynamically coupled."""
    k = built("double_pendulum")
    sc = scenario_from_text(tmp_path, """
horizon: 2.0
dt: 0.0005
control_rate: continuous
initial: {q: [0.3, -0.2]}
reference: [{constant: 0.0}]
""", robot="double_pendulum")
    res = simulate(k, sc)
    t_s = np.array([0.8, 0.6])  # examples/double_pendulum.yaml
    w0 = settling_constant(0.02) / t_s
    e0 = np.array([0.3, -0.2])
    expected = e0 * (1 + w0 * res.t[:, None]) * np.exp(-w0 * res.t[:, None])
    np.testing.assert_allclose(res.q - res.q_ref, expected, rtol=0, atol=1e-9)
    for i in range(2):
        ratio = np.abs(res.q[:, i] / e0[i])
        crossed = res.t[np.nonzero(ratio > 0.02)[0][-1] + 1]
        assert crossed == pytest.approx(t_s[i], rel=0.01)
        assert np.all(np.sign(res.q[:, i]) == np.sign(e0[i]))  # never overshoots


def test_note_experiment(built) -> None:
    """Bottom -> upright -> push -> bottom: settles to 2 % within T_s +- 1 % after each step
    (1 kHz zero-order hold), recovers from the push, no overshoot on the steps."""
    k = built("pendulum")
    sc = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml",
                       load_description(ROOT / "examples" / "pendulum.yaml"))
    res = simulate(k, sc)
    (s,) = res.summary
    assert [round(step[0], 6) for step in s.settling] == [0.5, 6.0]
    for _, measured, overshoot in s.settling:
        assert measured == pytest.approx(1.0, rel=0.01)
        assert overshoot < 0.01
    assert s.disturbance_deviation is not None and s.disturbance_deviation > 0.05
    before_return = (res.t > 5.0) & (res.t < 6.0)
    assert np.max(np.abs(res.q[before_return, 0] - math.pi)) < 1e-3  # upright again
    assert s.final_error < 1e-4
    text = "\n".join(res.summary_lines())
    assert "largest deviation after the disturbance" in text and "settled to 2 %" in text


def test_c_loop_matches_reference_simulator(built, tmp_path: Path) -> None:
    k = built("pendulum")
    sc = scenario_from_text(tmp_path, """
horizon: 1.5
dt: 0.002
control_rate: 100
reference: [{joint: hinge, steps: [{t: 0.1, q: 2.0}]}]
disturbances: [{joint: hinge, start: 1.0, end: 1.1, effort: 3.0}]
""")
    c = simulate(k, sc)
    ref = simulate_reference(load_description(ROOT / "examples" / "pendulum.yaml"), sc)
    np.testing.assert_allclose(c.q, ref.q, atol=1e-8)
    np.testing.assert_allclose(c.u, ref.u, atol=1e-6)


@pytest.mark.slow
def test_c_loop_matches_reference_with_model_mismatch(built, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The plant (arm3 with a heavier forearm and more damping) is built here at
    numbers_only_cflags: the same IEEE results as the default flags, which the model's
    kernel (conftest's ``built``) has."""
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("arm3"))
    k = built("arm3")
    sc = scenario_from_text(tmp_path, """
horizon: 0.4
dt: 0.002
control_rate: continuous
initial: {q: [0.1, 0.2, 0.05]}
reference:
  - {joint: yaw, sinusoid: {amplitude: 0.3, frequency: 1.0}}
  - {joint: shoulder, quintic: {t0: 0.0, t1: 0.3, q1: 0.6}}
  - {joint: extend, constant: 0.1}
plant:
  links: {forearm: {mass_scale: 1.2}}
  joints: {extend: {viscous: 8.0}}
""", robot="arm3")
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    c = simulate(k, sc, description=desc, plant_dir=tmp_path / "plants")
    from ctcgen.commands.scenario import plant_description

    ref = simulate_reference(desc, sc, plant=plant_description(desc, sc.plant))
    np.testing.assert_allclose(c.q, ref.q, atol=1e-7)


def test_disturbance_is_rejected(built, tmp_path: Path) -> None:
    k = built("pendulum")
    sc = scenario_from_text(tmp_path, """
horizon: 3.0
initial: {q: [3.141592653589793]}
reference: [{constant: pi}]
disturbances: [{joint: hinge, start: 0.5, end: 0.6, effort: 8.0}]
""")
    res = simulate(k, sc)
    (s,) = res.summary
    assert 0.05 < s.disturbance_deviation < 0.5
    assert s.final_error < 1e-3


def test_saturation_slows_the_response(built, tmp_path: Path) -> None:
    """The law ignores effort limits (the note, sec. 3): clamped, the step takes longer."""
    k = built("pendulum")
    text = """
horizon: 4.0
reference: [{joint: hinge, steps: [{t: 0.5, q: pi}]}]
saturation: SAT
"""
    free = simulate(k, scenario_from_text(tmp_path, text.replace("SAT", "false"))).summary[0]
    clamped = simulate(k, scenario_from_text(tmp_path, text.replace("SAT", "true")))
    s = clamped.summary[0]
    assert free.peak_effort > 30.0  # the unclamped law asks for more than the 20 N m limit
    assert s.peak_effort == pytest.approx(20.0)
    assert s.time_saturated > 0.0
    assert s.settling[0][1] > free.settling[0][1] * 1.01
    assert "at the limit (clamped) for" in "\n".join(clamped.summary_lines())


def test_model_mismatch_leaves_a_tracking_error(built, tmp_path: Path) -> None:
    """A plant 20 % heavier than the model: the error no longer vanishes at a pose
    where gravity acts (the note: the law needs a good model)."""
    k = built("pendulum")
    text = """
horizon: 5.0
reference: [{joint: hinge, steps: [{t: 0.2, q: pi/2}]}]
"""
    exact = simulate(k, scenario_from_text(tmp_path, text)).summary[0]
    heavy = simulate(k, scenario_from_text(tmp_path,
                                           text + "plant: {links: {rod: {mass_scale: 1.2}}}\n"),
                     description=ROOT / "examples" / "pendulum.yaml",
                     plant_dir=tmp_path / "plants").summary[0]
    assert exact.final_error < 1e-6
    assert heavy.final_error > 1e-3
    assert heavy.rms_error > exact.rms_error


def test_building_a_plant_reports_progress(built, tmp_path: Path,
                                          capfd: pytest.CaptureFixture[str]) -> None:
    """``simulate`` with a plant that differs from the model builds it, only the functions
    a run and its log call (not the derivatives): stderr says so and shows the
    build's stages; -q silences them; a second run reuses the plant and says that."""
    from ctcgen.cli import main

    k = built("pendulum")
    sc = tmp_path / "heavy.yaml"
    sc.write_text("horizon: 0.5\nreference: [{joint: hinge, steps: [{t: 0.1, q: 0.5}]}]\n"
                  "plant: {links: {rod: {mass_scale: 1.25}}}\n")
    argv = ["simulate", "examples/pendulum.yaml", "-o", str(k.out_dir), "-s", str(sc)]
    with at_root():
        assert main([*argv, "-q"]) == 0
        assert capfd.readouterr().err == ""  # -q: nothing on stderr (the plant was built)
        plants = Path(k.out_dir).resolve().parent / ".plants"
        (folder,) = [p for p in plants.iterdir() if p.name.startswith("pendulum_plant-")]
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["options"]["functions"] == ["forward_dynamics", "mass_matrix",
                                                    "inverse_dynamics", "regressor"]
        assert "inverse_dynamics_derivatives" not in {f["name"] for f in manifest["functions"]}
        shutil.rmtree(folder)  # built again, now with the progress shown
        assert main(argv) == 0
        err = capfd.readouterr().err
        head = "plant     the scenario's plant differs from the model: its build in"
        assert f"{head} {folder}" in err
        for stage in ("generate", "compile"):
            assert re.search(rf"(?m)^{stage} .* s$", err), err
        assert main(argv) == 0  # the plant is reused
        assert f"up to date {folder}" in capfd.readouterr().err


def test_semi_implicit_euler_is_close_to_rk4(built, tmp_path: Path) -> None:
    k = built("pendulum")
    text = "horizon: 2.0\nintegrator: {i}\nreference: [{{steps: [{{t: 0.1, q: 1.0}}]}}]\n"
    a = simulate(k, scenario_from_text(tmp_path, text.format(i="rk4")))
    b = simulate(k, scenario_from_text(tmp_path, text.format(i="semi_implicit_euler")))
    assert np.max(np.abs(a.q - b.q)) < 2e-2
    assert np.max(np.abs(a.q - b.q)) > 0  # really another integrator


def test_cli_simulate_writes_plot_and_csv(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    monkeypatch.chdir(ROOT)
    png, csv = tmp_path / "p.png", tmp_path / "p.csv"
    assert main(["simulate", "examples/pendulum.yaml", "-s", "examples/pendulum_scenario.yaml",
                 "-o", str(tmp_path / "k"), "--plot", str(png), "--csv", str(csv), "-q"]) == 0
    out = capsys.readouterr().out
    assert "step at 0.5 s: settled to 2 % in" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (9001, 7)
    assert csv.read_text().splitlines()[0] == ("t,q_hinge,qd_hinge,qdd_hinge,u_hinge,"
                                               "q_ref_hinge,disturbance_hinge")
    # qdd is the plant's (here the model's) forward dynamics at (q, qd, u + disturbance)
    # of each row, bitwise: every number is written with 17 significant digits
    import ctcgen

    t, q, qd, qdd, u, d = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 6]
    k = ctcgen.load(tmp_path / "k")
    np.testing.assert_array_equal(qdd, k.forward_dynamics(q[:, None], qd[:, None],
                                                          (u + d)[:, None])[:, 0])
    assert float(csv.read_text().splitlines()[2].split(",")[0]) == t[1] == 0.001


def test_closed_loop_matches_mujoco(built) -> None:
    """MuJoCo (RK4, same step, the law evaluated from its own M and bias forces)
    simulates the note's experiment and must land on the same trajectory."""
    mujoco = require("mujoco")
    k = built("pendulum")
    sc = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml",
                       load_description(ROOT / "examples" / "pendulum.yaml"))
    res = simulate(k, sc)
    model = mujoco.MjModel.from_xml_string("""
<mujoco><option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody><body><joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
    <inertial pos="0 0 -0.5" mass="1" diaginertia="0.0833333333333333 0.0833333333333333 1e-9"/>
  </body></worldbody><actuator><motor joint="hinge"/></actuator></mujoco>""")
    data = mujoco.MjData(model)
    M = np.zeros((1, 1))
    g = k.default_gains()
    q = np.zeros(sc.n_steps + 1)
    for i in range(sc.n_steps):
        q[i] = data.qpos[0]
        mujoco.mj_forward(model, data)
        try:
            mujoco.mj_fullM(model, data, M)
        except TypeError:  # MuJoCo < 3.4
            mujoco.mj_fullM(model, M, data.qM)
        v = res.qdd_ref[i, 0] - g.kp[0] * (data.qpos[0] - res.q_ref[i, 0]) \
            - g.kv[0] * (data.qvel[0] - res.qd_ref[i, 0])
        data.ctrl[0] = M[0, 0] * v + data.qfrc_bias[0] - data.qfrc_passive[0] \
            + res.disturbance[i, 0]
        mujoco.mj_step(model, data)
    q[-1] = data.qpos[0]
    np.testing.assert_allclose(res.q[:, 0], q, atol=1e-9)


def test_long_runs_show_progress(built, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    import ctcgen.commands.simulate as sim

    monkeypatch.setattr(sim, "PROGRESS_AFTER", 0.0)
    k = built("pendulum")
    res = simulate(k, scenario_from_text(tmp_path, "horizon: 20.0\n"), progress=True)
    assert res.q.shape == (20001, 1)
    assert "simulate" in capsys.readouterr().err


# --------------------------------------------------------------------------- stiff damping

LIGHT = """name: light
gravity: [0, 0, 0]
links:
  - name: rod
    mass: 0.01
    com: [0, 0, 0]
    inertia: {ixx: 1e-4, iyy: 1e-4, izz: 1e-4}
joints:
  - name: wrist
    type: revolute
    parent: world
    child: rod
    axis: [0, 0, 1]
    friction: {viscous: 0.02}     # b/m = 200 /s
controller:
  settling_time: 1.0
"""


@pytest.fixture(scope="module")
def light(tmp_path_factory: pytest.TempPathFactory):
    """A light, damped joint (b/m = 200 /s): (description path, kernel)."""
    import ctcgen

    base = tmp_path_factory.mktemp("light")
    path = base / "light.yaml"
    path.write_text(LIGHT)
    ctcgen.build(path, base / "light", force=True)
    return path, ctcgen.load(base / "light")


def _light_scenario(path: Path, text: str):
    sc = path.parent / "sc.yaml"
    sc.write_text(text)
    return load_scenario(sc, load_description(path))


def test_auto_integrator_follows_the_damping(light, built) -> None:
    path, k = light
    fast = simulate(k, _light_scenario(path, "horizon: 0.2\ndt: 0.001\n"))
    slow = simulate(k, _light_scenario(path, "horizon: 0.2\ndt: 0.01\n"))
    assert fast.scenario.integrator == "rk4"  # b dt/m = 0.2
    assert slow.scenario.integrator == "implicit"  # b dt/m = 2
    assert simulate(built("pendulum"), None).scenario.integrator == "rk4"


def test_implicit_uses_the_plants_damping(light) -> None:
    """A plant with ten times the damping: implicit at b dt/m = 2 lands near a fine
    RK4 run of the same plant, and far from the controller's own damping."""
    path, k = light
    text = ("horizon: 1.0\ndt: {dt}\ncontrol_rate: 100\nintegrator: {i}\n"
            "reference: [{{steps: [{{t: 0.0, q: 1.0}}]}}]\nplant: {{joints: {{wrist: "
            "{{viscous: {b}}}}}}}\n")
    plants = path.parent / "plants"
    fine = simulate(k, _light_scenario(path, text.format(dt=1e-5, i="rk4", b=0.2)),
                    plant_dir=plants)
    implicit = simulate(k, _light_scenario(path, text.format(dt=1e-3, i="implicit", b=0.2)),
                        plant_dir=plants)
    own = simulate(k, _light_scenario(path, text.format(dt=1e-3, i="implicit", b=0.02)),
                   plant_dir=plants)
    dq = np.max(np.abs(implicit.q[:, 0] - fine.q[::100, 0]))
    assert dq < 0.02
    assert np.max(np.abs(own.q[:, 0] - fine.q[::100, 0])) > 5 * dq


def test_forced_rk4_divergence_names_the_joint(light, capsys: pytest.CaptureFixture[str]) -> None:
    """RK4 at b dt/m = 4 (> 2.785) blows up: exit 2, the joint, its b/m, the stable step
    and the options; the mass matrix is not blamed."""
    from ctcgen.cli import main
    from ctcgen.core.errors import SimulationDiverged

    path, k = light
    text = "horizon: 5.0\ndt: 0.02\nintegrator: rk4\nreference: [{steps: [{t: 0.1, q: 1.0}]}]\n"
    with pytest.raises(SimulationDiverged) as err:
        simulate(k, _light_scenario(path, text))
    message = str(err.value)
    for part in ("diverged", "joint wrist has b/m = 200 /s",
                 "rk4 is stable only for dt < 0.0139 s", "integrator: implicit",
                 "dt: 0.01 or less"):
        assert part in message
    assert "mass matrix" not in message
    sc = path.parent / "diverge.yaml"
    sc.write_text(text)
    assert main(["simulate", str(path), "-s", str(sc), "-o", str(k.out_dir), "-q"]) == 2
    err_text = capsys.readouterr().err
    assert "ctcgen: error: simulate: the run diverged" in err_text
    assert "internal error" not in err_text and "mass matrix" not in err_text
    # shorter: |qd| has grown 1e10-fold but not yet reached the C loop's bound
    with pytest.raises(SimulationDiverged, match=r"the run is diverging by t = 2 s .* joint "
                                                 r"wrist has b/m = 200 /s"):
        simulate(k, _light_scenario(path, text.replace("horizon: 5.0", "horizon: 2.0")))


# --------------------------------------------------------------------------- control rate


def test_control_rate_report_predicts_the_c_loop(light) -> None:
    """Light damped joint at 50 Hz: the report's settling time is the C loop's."""
    from ctcgen.control.rates import damping, rate_report

    path, k = light
    report = rate_report(damping(k.manifest, k.mass_matrix), [1.0], 0.02, 50.0)
    (j,) = report.joints
    assert j.rate == pytest.approx(200.0, rel=1e-9) and j.bT_m == pytest.approx(4.0)
    assert j.stable and not report.ok and j.drift is not None and j.drift > 0.5
    res = simulate(k, _light_scenario(path, "horizon: 6.0\ndt: 0.0005\ncontrol_rate: 50\n"
                                            "reference: [{steps: [{t: 0.0, q: 1.0}]}]\n"))
    measured = res.summary[0].settling[0][1]
    assert measured == pytest.approx(j.t_s_sampled, rel=2e-3)
    assert rate_report(damping(k.manifest, k.mass_matrix), [1.0], 0.02, 1000.0).ok


def test_check_and_simulate_warn_about_a_slow_rate(light, capsys: pytest.CaptureFixture[str]
                                                   ) -> None:
    from ctcgen.cli import main

    path, k = light
    assert main(["check", str(path), "--control-rate", "50"]) == 0
    out, err = capsys.readouterr()
    assert "control at 50 Hz" in out and "wrist" in out
    assert "warning: joint wrist settles in 2.762 s instead of 1 s at 50 Hz" in err
    assert main(["check", str(path)]) == 0  # 1 kHz: within 5 %
    out, err = capsys.readouterr()
    assert "control at 1000 Hz" in out and "warning" not in err
    assert main(["simulate", str(path), "-o", str(k.out_dir), "--control-rate", "50"]) == 0
    out, err = capsys.readouterr()
    assert "control at 50 Hz" in out and "warning: joint wrist settles in" in err
    assert main(["simulate", str(path), "-o", str(k.out_dir), "--control-rate", "300"]) == 2
    assert "--control-rate 300: the control period must be a whole number" in \
        capsys.readouterr().err
    for bad in ("0", "-5", "nan"):
        assert main(["check", str(path), "--control-rate", bad]) == 2
        assert f"--control-rate {bad}: expected a rate in Hz, > 0" in capsys.readouterr().err


def test_firmware_readme_has_the_control_rate_table(light) -> None:
    _, k = light
    text = (Path(k.out_dir) / "firmware" / "README.md").read_text()
    assert "## Control rate" in text and "| wrist | 200 | 0.2 |" in text


# --------------------------------------------------------------------------- scenario gains


#: SciPy reference runs by scenario (its source path left out): the three spellings of
#: one settling time below parse to equal scenarios, whose reference is the same
#: deterministic computation (about 11 CPU s each), so it runs once; a spelling that parsed
#: to anything else would differ in a field and get a run of its own.
_REFERENCES: dict[str, object] = {}


@pytest.mark.parametrize("value", ["0.5", "[0.5]", "{hinge: 0.5}"])
def test_scenario_settling_time_sets_the_gains(built, tmp_path: Path, value: str) -> None:
    import dataclasses

    k = built("pendulum")
    sc = scenario_from_text(tmp_path, f"horizon: 2.0\ncontroller: {{settling_time: {value}}}\n"
                             "reference: [{steps: [{t: 0.1, q: 1.0}]}]\n")
    assert sc.settling_time == (0.5,)
    res = simulate(k, sc)
    (s,) = res.summary
    assert s.requested_t_s == 0.5
    assert s.settling[0][1] == pytest.approx(0.5, rel=0.01)  # the description says 1 s
    key = repr(dataclasses.replace(sc, source=""))  # every field, by value
    if key not in _REFERENCES:
        _REFERENCES[key] = simulate_reference(
            load_description(ROOT / "examples" / "pendulum.yaml"), sc)
    assert np.max(np.abs(res.q - _REFERENCES[key].q)) < 1e-7


# --------------------------------------------------------------------------- the Allegro hand


#: The Allegro hand's build flags (part of its fingerprint: the same in every test here).
_ALLEGRO_CFLAGS = numbers_only_cflags("allegro_hand_right")


@pytest.fixture(scope="module")
def _allegro(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The hand's URDF and its build, made here with only what simulate and tune call
    (``build --functions simulate,inverse_dynamics``: the loop, M, the forward dynamics,
    the law and the gains, and the inverse dynamics that tune's check of the reference
    calls; 4 CPU s, not 14), which the commands then find up to date and reuse."""
    import ctcgen

    urdf = robot_data("allegro_hand_description/urdf/allegro_right_hand.urdf")
    out = tmp_path_factory.mktemp("allegro") / "k"
    with pytest.MonkeyPatch.context() as mp, warnings.catch_warnings():
        mp.setenv("CTCGEN_CFLAGS", _ALLEGRO_CFLAGS)
        warnings.simplefilter("ignore")  # its inertias' triangle inequality: the tests' own
        ctcgen.build(urdf, out, functions=("simulate", "inverse_dynamics"))
    return urdf, out


@pytest.fixture
def allegro(_allegro: tuple[Path, Path], monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """example-robot-data's Allegro hand (b/m up to ~1e6 /s): (URDF, build folder), the
    build shared by the tests here. They check messages and the loop's behaviour, not
    speed: the extension compiles at -O0 with one copy of the code (numbers_only_cflags,
    the same numbers as the default flags), the same flags in every test, since they are
    part of the build's fingerprint."""
    monkeypatch.setenv("CTCGEN_CFLAGS", _ALLEGRO_CFLAGS)
    return _allegro


@pytest.mark.slow
def test_allegro_default_scenario_simulates(allegro, capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    urdf, out = allegro
    assert main(["simulate", str(urdf), "-o", str(out), "-q"]) == 0
    text, err = capsys.readouterr()
    assert "(implicit)" in text and "joint joint_15.0" in text
    assert "warning: joint joint_3.0 does not settle within 20 T_s at 1000 Hz" in err
    assert "internal error" not in err and "mass matrix" not in err


def test_allegro_forced_rk4_diverges(allegro, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    urdf, out = allegro
    sc = tmp_path / "rk4.yaml"
    sc.write_text("horizon: 0.5\nintegrator: rk4\nreference: [{steps: [{t: 0.1, q: 0.3}]}]\n")
    assert main(["simulate", str(urdf), "-s", str(sc), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "simulate: the run diverged after t = " in err
    assert "joint joint_3.0 has b/m = 1.76e+06 /s" in err and "integrator: implicit" in err
    assert "internal error" not in err and "mass matrix" not in err


@pytest.mark.filterwarnings("ignore::ctcgen.description.robot.InertiaWarning")
def test_tune_on_the_allegro_flags_settling_times_the_rate_cannot_deliver(
        allegro, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The hand's joints have b T/m = 20 .. 1800 at 1 kHz: the held friction compensation
    makes the sampled loop settle many times slower than T_s, whatever T_s is. tune's table
    gives the measured settling time beside T_s (the same as ctcgen.simulate measures)
    with "!", and a note names the joints, the rate report's drift and the fix; the JSON
    says delivered: false."""
    import dataclasses
    import json

    import ctcgen
    from ctcgen.cli import main
    from ctcgen.commands.scenario import PlantSpec

    urdf, out = allegro
    sc = tmp_path / "steps.yaml"
    sc.write_text("horizon: 3.0\nreference:\n"
                  "  - {joint: joint_0.0, steps: [{t: 0.2, q: 0.2}]}\n"
                  "  - {joint: joint_12.0, steps: [{t: 0.2, q: 0.5}]}\n")
    js = tmp_path / "t.json"
    assert main(["tune", str(urdf), "-o", str(out), "-s", str(sc), "--common", "--json",
                 str(js), "-q"]) == 0
    text = capsys.readouterr().out
    data = json.loads(js.read_text())
    t_s = data["settling_time"]["joint_0.0"]
    # measured on the answer's run, as simulate measures it
    desc = ctcgen.load_description(urdf)
    scenario = load_scenario(sc, desc)
    kernel = ctcgen.load(out)
    res = simulate(kernel, dataclasses.replace(
        scenario, settling_time=tuple(data["settling_time"].values()), saturation=False,
        plant=PlantSpec()), description=desc)
    for i in (0, 12):
        (step,) = res.summary[i].steps
        got = data["settled"][desc.joint_names[i]]
        assert (got is None and step.settling_time is None) or \
            got == pytest.approx(step.settling_time, rel=1e-12)
    assert step.settling_time is not None and step.settling_time > 2 * t_s  # joint_12.0
    assert data["delivered"]["joint_0.0"] is False and data["delivered"]["joint_12.0"] is False
    (row,) = [line for line in text.splitlines() if line.strip().startswith("joint_12.0 ")]
    assert f"{data['settled']['joint_12.0']:.4f} !" in row
    (note,) = [line for line in text.splitlines() if "does not deliver" in line]
    assert note.startswith("note: the sampled loop at 1000 Hz does not deliver the settling "
                           "times of 16 joints: joint_0.0 (")
    assert re.search(r"joint_0\.0 \(.*predicted drift \+1[67]\d\d % in the worst case", note)
    assert "raise the control rate" in note


def test_c_loop_implicit_with_a_plant_needs_its_mass_matrix_and_damping(light) -> None:
    """NAME_IMPLICIT with opt->plant but without the plant's M or b: NAME_ERR_ARGUMENT
    (never this model's damping for another plant, silently)."""
    _, k = light
    ffi, lib, name = k._ffi, k._lib, k.name
    n = 10
    opt = ffi.new(f"{name}_sim_options_t *")
    opt.dt, opt.n_steps, opt.control_every = 1e-3, n, 1
    opt.integrator = lib.LIGHT_IMPLICIT
    g = k.default_gains()
    arrays = [np.zeros(n + 1) for _ in range(3)] + [np.zeros(n + 1) for _ in range(4)]
    buf = [ffi.from_buffer("double[]", a) for a in arrays]
    x0 = ffi.new("double[1]")

    def run() -> int:
        return getattr(lib, f"{name}_simulate")(opt, g.struct, x0, x0, buf[0], buf[1], buf[2],
                                                ffi.NULL, buf[3], buf[4], buf[5], buf[6])

    assert run() == lib.LIGHT_OK  # this model: its own M and b
    opt.plant = ffi.addressof(lib, f"{name}_forward_dynamics")
    assert run() == lib.LIGHT_ERR_ARGUMENT
    opt.plant_mass_matrix = ffi.addressof(lib, f"{name}_mass_matrix")
    assert run() == lib.LIGHT_ERR_ARGUMENT
    b = ffi.new("double[1]", [0.02])
    opt.plant_viscous = b
    assert run() == lib.LIGHT_OK


def test_default_scenario_moves_every_joint_within_its_limits() -> None:
    """A joint whose range is narrower than the default step (the Allegro hand's
    joint_0.0: +-0.47 rad) still steps, to halfway towards its farther limit."""
    import dataclasses

    from ctcgen.commands.scenario import DEFAULT_STEP, default_scenario
    from ctcgen.description import parse_description

    text = (ROOT / "examples" / "double_pendulum.yaml").read_text()
    desc = parse_description(text)
    narrow = list(desc.actuated)
    joints = list(desc.joints)
    limits = [(-0.47, 0.47), (-0.1, 0.3)]
    for (lo, hi), j in zip(limits, narrow):
        joints[desc.joints.index(j)] = dataclasses.replace(j, lower=lo, upper=hi)
    desc = dataclasses.replace(desc, joints=tuple(joints))
    scenario = default_scenario(desc)
    targets = [t.params["steps"][0][1] for t in scenario.trajectories]
    assert scenario.q0 == (0.0, 0.0)
    assert targets == pytest.approx([0.235, 0.15])
    for (lo, hi), start, target in zip(limits, scenario.q0, targets):
        assert lo <= target <= hi and target != start
    wide = default_scenario(parse_description(text))
    assert [t.params["steps"][0][1] for t in wide.trajectories] == [DEFAULT_STEP, DEFAULT_STEP]
