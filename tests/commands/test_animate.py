"""Animations of a run (issue 17): the kinematics against Pinocchio, the files (GIF, HTML,
MP4 when ffmpeg is there), the drawn pendulum upright while it balances, a tree's
branches, and the options refused before the simulation runs.
"""
from __future__ import annotations

import base64
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.cli import main
from ctcgen.commands import animate as anim_module
from ctcgen.commands.animate import (
    FORMATS,
    animate,
    figure_at,
    forward_kinematics,
    frame_count,
    skeleton,
)
from ctcgen.commands.scenario import Disturbance, PlantSpec, Scenario, Trajectory
from ctcgen.commands.simulation.results import SimulationResult
from ctcgen.description.loader import load_description

from helpers import ROOT, build_example, require, robot_data

require("matplotlib")
Image = require("PIL.Image")

SCENARIO = ROOT / "examples" / "pendulum_scenario.yaml"


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory: pytest.TempPathFactory) -> tuple[SimulationResult, object]:
    """The note's experiment, run in the generated C loop."""
    out = build_example("pendulum", tmp_path_factory.mktemp("anim") / "pendulum")
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    return ctcgen.simulate(out, SCENARIO, description=desc), desc


def _synthetic(desc, horizon: float = 1.0, dt: float = 0.01,
               disturbances: tuple[Disturbance, ...] = ()) -> SimulationResult:
    """A run of ``desc`` that needs no build: every joint sweeps half its range."""
    nq = desc.nq
    sc = Scenario(horizon=horizon, dt=dt, control_every=1, integrator="rk4", q0=(0.0,) * nq,
                  qd0=(0.0,) * nq, trajectories=tuple(
                      Trajectory(j, "steps", {"steps": [(0.1, 0.3)]})
                      for j in range(nq)),
                  disturbances=disturbances, saturation=False, plant=PlantSpec())
    t = sc.times()
    lo = np.array([j.lower if np.isfinite(j.lower) else -1.0 for j in desc.actuated])
    hi = np.array([j.upper if np.isfinite(j.upper) else 1.0 for j in desc.actuated])
    s = 0.5 - 0.5 * np.cos(np.pi * t / horizon)
    q = lo + 0.25 * (hi - lo) + 0.5 * (hi - lo) * s[:, None]
    q_ref, qd_ref, qdd_ref = sc.reference(nq)
    z = np.zeros_like(q)
    return SimulationResult(t, q, z, z, q_ref, qd_ref, qdd_ref, sc.disturbance(nq),
                            desc.joint_names, sc)


def _line(fig, gid: str):
    found = [a for a in fig.findobj() if a.get_gid() == gid and hasattr(a, "get_data_3d")]
    assert len(found) == 1, gid
    return np.array(found[0].get_data_3d()).T  # (points, 3)


# --------------------------------------------------------------------------- kinematics


def _robots_dir() -> Path:
    return robot_data()


@pytest.mark.parametrize("robot", ["rrbot", "panda", "ur5"])
def test_frames_match_pinocchio(robot: str) -> None:
    pin = require("pinocchio")
    if robot == "rrbot":
        urdf, mimic = ROOT / "examples" / "rrbot.urdf", "reject"
    else:
        sub = {"panda": "panda_description/urdf/panda.urdf",
               "ur5": "ur_description/urdf/ur5_robot.urdf"}[robot]
        urdf, mimic = _robots_dir() / sub, "independent" if robot == "panda" else "reject"
    desc = load_description(urdf, mimic=mimic)
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (12, desc.nq))
    poses = forward_kinematics(desc, q)
    names = list(model.names)
    checked = 0
    for k in range(len(q)):
        pq = pin.neutral(model)
        for i, name in enumerate(desc.joint_names):
            jm = model.joints[names.index(name)]
            if jm.nq == 2:
                pq[jm.idx_q:jm.idx_q + 2] = np.cos(q[k, i]), np.sin(q[k, i])
            else:
                pq[jm.idx_q] = q[k, i]
        pin.forwardKinematics(model, data, pq)
        pin.updateFramePlacements(model, data)
        for li, link in enumerate(poses.links):
            frame = data.oMf[model.getFrameId(link, pin.BODY)]
            np.testing.assert_allclose(poses.position[k, li], frame.translation, rtol=0,
                                       atol=1e-9)
            np.testing.assert_allclose(poses.rotation[k, li], frame.rotation, rtol=0,
                                       atol=1e-9)
            checked += 1
        for ji, joint in enumerate(desc.joints):
            if joint.type == "fixed":
                continue
            # Pinocchio's joint placement moves with the joint (ours is the joint frame
            # before its motion): a prismatic joint's is q along the axis further on
            placement = data.oMi[names.index(joint.name)]
            axis = placement.rotation @ np.array(joint.axis)
            travel = q[k, joint.index] if joint.type == "prismatic" else 0.0
            np.testing.assert_allclose(poses.joint_position[k, ji],
                                       placement.translation - travel * axis, rtol=0,
                                       atol=1e-9)
            np.testing.assert_allclose(poses.joint_axis[k, ji], axis, rtol=0, atol=1e-9)
    assert checked >= len(q) * 3


def test_prismatic_joint_moves_its_child_along_the_axis() -> None:
    desc = load_description(ROOT / "examples" / "hand.yaml")
    slide = next(j for j in desc.joints if j.type == "prismatic")
    q = np.zeros((2, desc.nq))
    q[1, slide.index] = 0.01
    poses = forward_kinematics(desc, q)
    child = poses.links.index(slide.child)
    moved = poses.position[1, child] - poses.position[0, child]
    np.testing.assert_allclose(moved, 0.01 * poses.joint_axis[0, desc.joints.index(slide)],
                               atol=1e-15)


# --------------------------------------------------------------------------- the files


def test_gif_has_the_frames_at_real_time(pendulum, tmp_path: Path) -> None:
    result, desc = pendulum
    out = tmp_path / "sub" / "pendulum.gif"
    n = animate(result, desc, out, fps=10, speed=2.0)
    assert n == frame_count(result, 10, 2.0) == 46  # 9 s at 2x: 4.5 s of 10 fps, + 1
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == n
        assert max(im.size) == anim_module.SIZE and im.size[0] % 2 == im.size[1] % 2 == 0
        total = 0
        for i in range(im.n_frames):
            im.seek(i)
            total += im.info["duration"]
    assert total == pytest.approx(n * 100, abs=10)  # ms: 10 fps, whatever the rounding
    assert not [p for p in out.parent.iterdir() if p.name != "pendulum.gif"]  # no temp left


def test_gif_delays_keep_30_fps_real_time(tmp_path: Path) -> None:
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    result = _synthetic(desc, horizon=1.0)
    out = tmp_path / "p.gif"
    n = animate(result, desc, out)
    with Image.open(out) as im:
        delays = []
        for i in range(im.n_frames):
            im.seek(i)
            delays.append(im.info["duration"])
    assert n == 31 and set(delays) <= {30, 40}
    assert sum(delays) == pytest.approx(1000 * n / 30, abs=10)


def test_html_is_a_self_contained_page(tmp_path: Path) -> None:
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    result = _synthetic(desc, horizon=1.0)
    out = tmp_path / "p.html"
    n = animate(result, desc, out, fps=5)
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    frames = re.findall(r'"data:image/png;base64,([^"]*)"', text.replace("\\\n", ""))
    assert len(frames) == n == 6
    png = base64.b64decode(frames[0])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert "http" not in text and "<link" not in text and "fa-" not in text


def test_mp4_when_ffmpeg_is_there(tmp_path: Path, monkeypatch) -> None:
    import subprocess

    import matplotlib

    if not anim_module.ffmpeg_available():
        try:  # the static ffmpeg of imageio-ffmpeg, where that is installed
            import imageio_ffmpeg
        except ImportError:
            # not a reference: MP4 is an optional output (.ci/run installs no ffmpeg);
            # the GIF tests above cover the animation itself
            pytest.skip("ffmpeg is not installed: MP4 output needs it (GIFs are tested)")
        monkeypatch.setitem(matplotlib.rcParams, "animation.ffmpeg_path",
                            imageio_ffmpeg.get_ffmpeg_exe())
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    out = tmp_path / "p.mp4"
    n = animate(_synthetic(desc), desc, out, fps=10, size="320x240")
    assert out.read_bytes()[4:8] == b"ftyp"
    decoded = subprocess.run([matplotlib.rcParams["animation.ffmpeg_path"], "-i", str(out),
                              "-f", "null", "-"], capture_output=True, text=True)
    frames = re.findall(r"frame=\s*(\d+)", decoded.stderr)
    assert frames and int(frames[-1]) == n == 11
    assert "320x240" in decoded.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["p.mp4"]


def test_mp4_without_ffmpeg_is_refused_in_one_line(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setattr(anim_module, "ffmpeg_available", lambda: False)
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    with pytest.raises(ctcgen.core.errors.UsageError, match=r"needs ffmpeg.*write \.gif or \.html"):
        animate(_synthetic(desc), desc, tmp_path / "p.mp4")
    assert not list(tmp_path.iterdir())


def test_long_renders_show_a_progress_bar(monkeypatch, tmp_path: Path, capsys) -> None:
    monkeypatch.setattr(anim_module, "PROGRESS_AFTER", 0.0)
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    animate(_synthetic(desc), desc, tmp_path / "p.gif", fps=10, progress=True)
    assert "animate" in capsys.readouterr().err
    animate(_synthetic(desc), desc, tmp_path / "p.gif", fps=10)  # progress=False: silent
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------- what is drawn


def test_pendulum_is_drawn_upright_while_it_balances(pendulum) -> None:
    result, desc = pendulum
    (hinge_z, com_z) = _line(figure_at(result, desc, 0.0), "link:rod")[:, 2]
    assert com_z == pytest.approx(-0.5, abs=1e-9) and hinge_z == 0.0  # hanging at rest
    rod = _line(figure_at(result, desc, 5.5), "link:rod")  # after the step and the push
    assert rod[1, 2] == pytest.approx(0.5, abs=1e-3)  # the COM 0.5 m above the pivot
    assert rod[0] == pytest.approx([0.0, 0.0, 0.0])
    ghost = _line(figure_at(result, desc, 5.5), "reference")
    assert ghost[1, 2] == pytest.approx(0.5, abs=1e-12)  # q_ref = pi exactly


def test_disturbance_marker_only_while_it_acts(pendulum) -> None:
    result, desc = pendulum
    assert _line(figure_at(result, desc, 3.05), "disturbance").shape == (1, 3)
    assert _line(figure_at(result, desc, 3.2), "disturbance").shape == (0, 3)
    texts = [a.get_text() for a in figure_at(result, desc, 3.05).findobj()
             if a.get_gid() == "disturbance" and hasattr(a, "get_text")]
    assert texts == ["push 8 N m on hinge"]


def test_hand_fingers_are_distinct_branches() -> None:
    desc = load_description(ROOT / "examples" / "hand.yaml")
    result = _synthetic(desc)
    fig = figure_at(result, desc, 0.7)
    links = [a for a in fig.findobj() if str(a.get_gid()).startswith("link:")]
    assert sorted(a.get_gid()[5:] for a in links) == sorted(lk.name for lk in desc.links)
    palm = _line(fig, "link:palm")
    ends = palm[np.isfinite(palm).all(axis=1)]
    # the palm holds the finger and the thumb at distinct points, besides its COM
    assert len({tuple(np.round(p, 12)) for p in ends}) == 4
    tips = [_line(fig, f"link:{name}")[-1] for name in ("finger_distal", "thumb_tip")]
    assert np.linalg.norm(tips[0] - tips[1]) > 0.01
    assert len([a for a in fig.findobj() if str(a.get_gid()).startswith("com:")]) == 5
    skel = skeleton(desc)
    assert len(skel.segments) == len(desc.links)


@pytest.mark.filterwarnings("ignore::ctcgen.description.robot.InertiaWarning")  # the Allegro's data
@pytest.mark.parametrize("name", ["double_pendulum", "arm3", "rrbot", "panda", "allegro"])
def test_other_robots_animate(name: str, tmp_path: Path) -> None:
    urdfs = {"panda": ("panda_description/urdf/panda.urdf", "independent"),
             "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", "reject")}
    if name in urdfs:
        sub, mimic = urdfs[name]
        desc = load_description(_robots_dir() / sub, mimic=mimic)
    else:
        suffix = ".urdf" if name == "rrbot" else ".yaml"
        desc = load_description(ROOT / "examples" / f"{name}{suffix}")
    result = _synthetic(desc, horizon=0.5)
    assert animate(result, desc, tmp_path / "a.gif", fps=10) == 6
    fig = figure_at(result, desc, 0.5)
    drawn = [a for a in fig.findobj() if str(a.get_gid()).startswith("link:")]
    assert len(drawn) == len(skeleton(desc).links) >= desc.nq


def _drawn_box(fig, prefixes: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The frame's size [px] and the pixel box of the drawn 3-D lines whose gid starts
    with one of ``prefixes``, projected by the axes' own camera."""
    from mpl_toolkits.mplot3d import proj3d

    fig.canvas.draw()
    (ax,) = [a for a in fig.axes if hasattr(a, "get_proj")]
    pts = np.concatenate([np.array(a.get_data_3d()).T for a in fig.findobj()
                          if hasattr(a, "get_data_3d") and str(a.get_gid()).startswith(
                              prefixes)])
    pts = pts[np.isfinite(pts).all(axis=1)]
    xs, ys, _ = proj3d.proj_transform(*pts.T, ax.get_proj())
    px = ax.transData.transform(np.column_stack([xs, ys]))
    size = fig.get_size_inches() * fig.dpi
    return size, np.array([px.min(axis=0), px.max(axis=0)])


ROBOT = ("link:", "com:", "reference")


@pytest.mark.filterwarnings("ignore::ctcgen.description.robot.InertiaWarning")
@pytest.mark.parametrize("name", ["baxter", "ur5", "pendulum"])
def test_the_robot_fills_the_frame(name: str) -> None:
    """Baxter (19 joints, about 2 m) was a third of a 320 x 320 frame: now the frame's
    shape follows the robot's extent over the run as the camera sees it (the longer side
    SIZE px), the robot stays inside the frame's robot region (ROBOT_REGION) at every
    instant, and what is drawn over the run (the robot, its ghost, the axes' arrows, the
    world frame) spans at least 85 % of the region in width or in height (the rest: the
    5 % padding of the view's box on each side), at the default size, --size N and WxH."""
    if name == "pendulum":
        desc = load_description(ROOT / "examples" / "pendulum.yaml")
    else:
        sub = {"baxter": "baxter_description/urdf/baxter.urdf",
               "ur5": "ur_description/urdf/ur5_robot.urdf"}[name]
        desc = load_description(_robots_dir() / sub, mimic="independent")
    result = _synthetic(desc, horizon=1.0, dt=0.1)
    x0, y0, x1, y1 = anim_module.ROBOT_REGION
    for size, expect in ((None, None), ("640x360", (640, 360)), ("301", None)):
        boxes = []
        for t in result.t:  # the camera is the whole run's: every instant inside
            fig = figure_at(result, desc, t, size=size)
            (w, h), box = _drawn_box(fig, ROBOT)
            assert box[0, 0] >= x0 * w - 1 and box[1, 0] <= x1 * w + 1
            assert box[0, 1] >= y0 * h - 1 and box[1, 1] <= y1 * h + 1
            boxes.append(_drawn_box(fig, (*ROBOT, "axes", "world:"))[1])
        if expect is not None:
            assert (w, h) == expect
        else:
            assert max(w, h) == (anim_module.SIZE if size is None else 301)
            assert min(w, h) % 2 == 0  # the side that follows the robot: even
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        span = (hi - lo) / [(x1 - x0) * w, (y1 - y0) * h]
        assert np.max(span) > 0.85, (size, span)


# --------------------------------------------------------------------------- the CLI


@pytest.mark.parametrize("args, message", [
    (["--animate", "{tmp}/a.png"], "--animate has extension '.png'; use one of .gif, .html, "
                                   ".mp4"),
    (["--animate", "{tmp}/a"], "--animate has no extension"),
    (["--animate", "{tmp}"], "--animate is a folder"),
    (["--animate", "{tmp}/file.txt/a.gif"], "is a file, not a folder"),
    (["--animate", "{tmp}/a.gif", "--fps", "60"], "a GIF plays at most 50 fps"),
    (["--fps", "10"], "--fps set the animation: add --animate OUT"),
    (["--animate", "{tmp}/a.mp4"], "needs ffmpeg"),
    (["--animate", "{tmp}/a.gif", "--size", "big"], "--size big: expected N (the longer "
                                                     "side) or WxH in pixels"),
    (["--animate", "{tmp}/a.gif", "--size", "20x20"], "--size 20x20: each side must be 64 "
                                                      "to 4096 px"),
    (["--animate", "{tmp}/a.gif", "--size", "640x0"], "each side must be 64 to 4096 px"),
    (["--animate", "{tmp}/a.mp4", "--size", "641x480"], "an .mp4 (H.264, 4:2:0) needs even "
                                                        "sides; use --size 642x480"),
    (["--animate", "{tmp}/a.mp4", "--size", "481"], "needs even sides; use --size 482"),
    (["--size", "640"], "--size set the animation: add --animate OUT"),
])
def test_bad_animation_options_are_refused_before_the_simulation(
        args: list[str], message: str, tmp_path: Path, monkeypatch, capsys) -> None:
    import ctcgen.commands.simulate as simulate_module

    def no_run(*a, **k):
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(simulate_module, "simulate", no_run)
    monkeypatch.setattr(anim_module, "ffmpeg_available", lambda: False)
    (tmp_path / "file.txt").write_text("x")
    build = tmp_path / "build"
    argv = ["simulate", str(ROOT / "examples" / "pendulum.yaml"), "-o", str(build),
            "-s", str(SCENARIO), "-q"] + [a.format(tmp=tmp_path) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not build.exists()  # not even built
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


@pytest.mark.parametrize("view", ["1", "a,b", "0,91", "nan,0", "1,2,3"])
def test_bad_view_is_a_usage_error(view: str, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "x.yaml", "--animate", "a.gif", "--view", view])
    assert exc.value.code == 2
    assert "--view" in capsys.readouterr().err


def test_cli_writes_the_animation(pendulum, tmp_path: Path, capsys) -> None:
    out = tmp_path / "build"
    gif = tmp_path / "p.gif"
    assert main(["simulate", str(ROOT / "examples" / "pendulum.yaml"), "-o", str(out),
                 "-s", str(SCENARIO), "-q", "--animate", str(gif), "--fps", "5",
                 "--speed", "3", "--view=-90,0"]) == 0
    assert f"wrote {gif} (16 frames" in capsys.readouterr().out
    with Image.open(gif) as im:
        assert im.n_frames == 16


def test_formats_and_api() -> None:
    assert set(FORMATS) == {"gif", "mp4", "html"}
    assert ctcgen.commands.animate.animate is animate
    with pytest.raises(ctcgen.core.errors.UsageError, match="--speed"):
        anim_module.check_options(speed=0.0)
    with pytest.raises(ctcgen.core.errors.UsageError, match="--fps"):
        anim_module.check_options(fps=2.5)  # type: ignore[arg-type]
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    with pytest.raises(ValueError, match="columns"):
        forward_kinematics(desc, np.zeros((3, 2)))
    assert anim_module.default_view(desc) == (-70.0, 15.0)  # along the hinge's axis y
    arm = load_description(ROOT / "examples" / "arm3.yaml")
    assert anim_module.default_view(arm) == anim_module.VIEW
    # a result that is a single sample is one frame
    one = _synthetic(desc)
    one = dataclasses.replace(one, t=one.t[:1], q=one.q[:1], q_ref=one.q_ref[:1],
                              disturbance=one.disturbance[:1])
    assert frame_count(one) == 1
