"""Animations of a closed-loop run: a 3-D stick figure of the robot, drawn from the
description's kinematics, beside the reference pose as a faint ghost.

:func:`forward_kinematics` evaluates every link frame, joint frame, joint axis and centre
of mass for a batch of q with NumPy (URDF conventions, as :mod:`ctcgen.model.kinematics`, which
builds the same frames in SymPy; the tests check these against Pinocchio's frame
placements). :func:`figure_at` draws the run at one instant (a matplotlib Figure, made
without pyplot); :func:`animate` writes the run as a GIF (Pillow), an MP4 (ffmpeg, when it
is installed) or a self-contained HTML page (matplotlib's JavaScript player, its frames
embedded as base64 PNG), atomically.

What a frame shows: each link as segments from the point where its parent joint holds it
(the link frame's origin) to each of its child joints and to its centre of mass; a sphere
at the COM whose volume follows the link's mass; each actuated joint's axis as a short
arrow; the world frame (x red, y green, z blue); the reference pose q_ref in grey; the
time; and a red marker on a joint while a disturbance pushes it.

The framing follows the robot: the axes span the bounding box of every drawn point (link
and joint frames, COMs, of q and q_ref) over the whole run, with equal scales; that box
seen from the camera decides the frame's shape (``size``: the longer side, default
:data:`SIZE` px, the other from the robot's projected extent) and the robot is zoomed to
fill the frame below the title (:data:`ROBOT_REGION`), whatever its size.
"""
from __future__ import annotations

import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import CtcgenError, UsageError
from ..core.files import atomic_write, check_output_file, umask
from ..core.spatial import rpy_matrix
from ..description.robot import WORLD, RobotDescription
from .simulation.figures import figure_class
from .simulation.results import SimulationResult

#: The file types :func:`animate` writes (extension -> what writes it).
FORMATS = {"gif": "GIF (Pillow)", "mp4": "MP4 (ffmpeg)",
           "html": "a self-contained HTML page (matplotlib's JavaScript player)"}
#: Defaults: frames per second of the file; seconds of the run per second of the file.
FPS, SPEED = 30, 1.0
#: The default camera: azimuth and elevation [deg] (matplotlib's view_init); a planar
#: robot (all joint axes parallel, not vertical) is seen along its axes instead, turned
#: by PLANAR_TURN and raised by PLANAR_ELEVATION so that depth still shows.
VIEW = (-60.0, 20.0)
PLANAR_TURN, PLANAR_ELEVATION = 20.0, 15.0
#: GIF delays are whole hundredths of a second and browsers slow down delays under
#: 2/100 s to 1/10 s: above 50 fps a GIF would not play at its rate.
GIF_MAX_FPS = 50
#: The colours of a GIF's palette (one for all frames).
GIF_COLORS = 64
#: The frame's resolution [dpi] (text sizes are in points), and its default longer side
#: [px]: the other side follows the robot's extent as the camera sees it, within
#: ASPECT_RANGE (width / height). ``size`` (``--size``) sets the longer side, or both.
FRAME_DPI = 80
SIZE = 480
ASPECT_RANGE = (0.75, 1.8)
#: ``--size`` bounds, per side [px].
SIZE_RANGE = (64, 4096)
#: Where the robot is fitted, in figure fractions (x0, y0, x1, y1): below the title, the
#: clock and the legend, above the disturbance's text.
ROBOT_REGION = (0.03, 0.06, 0.97, 0.84)
#: The diameter of the heaviest link's sphere [points]; the others' scale as mass^(1/3).
SPHERE_POINTS = 14.0
#: The largest HTML page [MB] (matplotlib's rcParams["animation.embed_limit"], 20 MB by
#: default, is raised to this; a page beyond it is refused rather than cut short).
HTML_LIMIT_MB = 200.0
#: A progress bar appears when a render is predicted to take longer than this [s].
PROGRESS_AFTER = 1.0
#: The camera fits at most about this many of the run's points into the frame.
EXTENT_POINTS = 20000
#: The joint axes' arrows and the world frame's axes, in half the robot's extent.
ARROW, WORLD_FRAME = 0.15, 0.25


# --------------------------------------------------------------------------- kinematics


@dataclass(frozen=True)
class Poses:
    """Forward kinematics of a description for n configurations (world frame, SI).

    ``links`` are the description's links in tree order (the root first when it is a
    link rather than the world); ``joints`` all its joints in tree order, fixed ones too.
    """

    links: tuple[str, ...]
    joints: tuple[str, ...]
    rotation: np.ndarray  # (n, L, 3, 3): each link frame's orientation
    position: np.ndarray  # (n, L, 3): each link frame's origin
    com: np.ndarray  # (n, L, 3): each link's centre of mass
    joint_position: np.ndarray  # (n, J, 3): each joint frame's origin (fixed in the parent)
    joint_axis: np.ndarray  # (n, J, 3): each joint's unit axis


def _axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) by ``angle`` (n,) about the unit vector ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def forward_kinematics(desc: RobotDescription, q: np.ndarray) -> Poses:
    """Every link and joint frame of ``desc`` at each row of ``q`` (n, nq) or (nq,).

    URDF conventions: a joint frame is its parent link's frame moved by the origin
    (translation xyz, then R = Rz(yaw) Ry(pitch) Rx(roll)); the child link's frame is the
    joint frame rotated about the axis by q (revolute) or moved along it by q
    (prismatic). Same frames as :func:`ctcgen.model.kinematics.frames` and as Pinocchio's
    ``data.oMf`` of the links' body frames.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[1] != desc.nq:
        raise ValueError(f"q has {q.shape[1]} columns; {desc.name} has {desc.nq} joints")
    n = q.shape[0]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    zero = np.zeros((n, 3))
    rotation: dict[str, np.ndarray] = {WORLD: eye, desc.root: eye}
    position: dict[str, np.ndarray] = {WORLD: zero, desc.root: zero}
    joint_position, joint_axis = [], []
    for j in desc.joints:  # tree order: the parent is done first
        R_p, p_p = rotation[j.parent], position[j.parent]
        R_joint = R_p @ rpy_matrix(j.rpy)
        p_joint = p_p + R_p @ np.array(j.xyz)
        axis = np.array(j.axis, dtype=float)
        a_world = R_joint @ axis
        if j.type == "revolute":
            R_c, p_c = R_joint @ _axis_rotations(axis, q[:, j.index]), p_joint
        elif j.type == "prismatic":
            R_c, p_c = R_joint, p_joint + a_world * q[:, j.index, None]
        else:
            R_c, p_c = R_joint, p_joint
        rotation[j.child], position[j.child] = R_c, p_c
        joint_position.append(p_joint)
        joint_axis.append(a_world)
    links = tuple(([] if desc.root == WORLD else [desc.root]) + [j.child for j in desc.joints])
    masses = {lk.name: lk for lk in desc.links}
    com = [position[name] + rotation[name] @ np.array(masses[name].com)
           if name in masses else position[name] for name in links]
    return Poses(links, tuple(j.name for j in desc.joints),
                 np.stack([np.broadcast_to(rotation[name], (n, 3, 3)) for name in links], 1),
                 np.stack([position[name] for name in links], 1), np.stack(com, 1),
                 np.stack(joint_position, axis=1), np.stack(joint_axis, axis=1))


# --------------------------------------------------------------------------- the figure


@dataclass(frozen=True)
class Skeleton:
    """What is drawn, as indices into the points of a frame: the link origins (L), the
    joint origins (J), the COMs (L), then the world origin; -1 breaks a polyline."""

    links: tuple[str, ...]
    segments: tuple[np.ndarray, ...]  # per link: point indices of its polyline
    masses: tuple[float, ...]  # per link [kg]
    base: np.ndarray  # the world's segments to the joints it holds (may be empty)


def skeleton(desc: RobotDescription) -> Skeleton:
    """The segments of each link: from the link's origin to each joint it holds and to
    its COM; a prismatic joint's travel (joint origin to the child's origin) is drawn
    with the child."""
    poses_links = tuple(([] if desc.root == WORLD else [desc.root]) +
                        [j.child for j in desc.joints])
    L, J = len(poses_links), len(desc.joints)
    link_index = {name: i for i, name in enumerate(poses_links)}
    world = L + J + L
    masses = {lk.name: lk.mass for lk in desc.links}
    coms = {lk.name: lk.com for lk in desc.links}
    per_link: list[list[int]] = [[] for _ in poses_links]
    base: list[int] = []
    for k, j in enumerate(desc.joints):
        child = link_index[j.child]
        if j.type == "prismatic":
            per_link[child] += [L + k, child, -1]
        parent = link_index.get(j.parent)
        if parent is None:  # held by the world
            if any(abs(x) > 0.0 for x in j.xyz):
                base += [world, L + k, -1]
        else:
            per_link[parent] += [parent, L + k, -1]
    for i, name in enumerate(poses_links):
        if masses.get(name, 0.0) > 0.0 and any(abs(x) > 0.0 for x in coms.get(name, (0, 0, 0))):
            per_link[i] += [i, L + J + i, -1]
    return Skeleton(poses_links, tuple(np.array(s[:-1] or [i], dtype=int)
                                       for i, s in enumerate(per_link)),
                    tuple(masses.get(name, 0.0) for name in poses_links),
                    np.array(base[:-1], dtype=int))


def _points(poses: Poses) -> np.ndarray:
    """(n, 2L + J + 2, 3): link origins, joint origins, COMs, world origin, NaN (index -1)."""
    n = poses.position.shape[0]
    return np.concatenate([poses.position, poses.joint_position, poses.com,
                           np.zeros((n, 1, 3)), np.full((n, 1, 3), np.nan)], axis=1)


def _arrows(poses: Poses, actuated: np.ndarray, length: float) -> np.ndarray:
    """(n, 6 per joint, 3): a polyline per actuated joint's axis (base, tip, barb, tip,
    barb, NaN), ``length`` long."""
    base = poses.joint_position[:, actuated]
    axis = poses.joint_axis[:, actuated]
    # a direction across the axis: its cross product with the world axis least along it
    least = np.eye(3)[np.argmin(np.abs(axis), axis=-1)]
    side = np.cross(axis, least)
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-300)
    tip = base + length * axis
    back = tip - 0.35 * length * axis
    parts = [base, tip, back + 0.2 * length * side, tip, back - 0.2 * length * side,
             np.full_like(base, np.nan)]
    out = np.stack(parts, axis=2)  # (n, joints, 6, 3)
    return out.reshape(out.shape[0], -1, 3)


@dataclass(frozen=True)
class _Frames:
    """Everything a run's frames draw, precomputed for every frame."""

    t: np.ndarray  # (F,) the sample times shown
    points: np.ndarray  # (F, P, 3) of q
    ghost: np.ndarray  # (F, P, 3) of q_ref
    arrows: np.ndarray  # (F, A, 3)
    pushed: np.ndarray  # (F, J) bool: a disturbance acts on the joint's axis
    push_text: tuple[str, ...]  # (F,)
    lower: np.ndarray  # (3,) the view's box [m]: every drawn point over the run, padded
    upper: np.ndarray  # (3,)
    extent: np.ndarray  # (N, 3) the points the camera fits into the frame
    half: float  # half the robot's largest extent [m]: the arrows and world frame scale by it


def _sample_indices(result: SimulationResult, fps: int, speed: float) -> np.ndarray:
    """The sample shown by each frame: frame k shows the time t0 + k speed / fps."""
    t = result.t
    if len(t) < 2:
        return np.zeros(1, dtype=int)
    count = math.floor((t[-1] - t[0]) * fps / speed + 1e-9) + 1
    wanted = t[0] + np.arange(count) * speed / fps
    idx = np.clip(np.searchsorted(t, wanted), 1, len(t) - 1)
    nearer_left = (wanted - t[idx - 1]) <= (t[idx] - wanted)
    return np.where(nearer_left, idx - 1, idx)


def _frames(result: SimulationResult, desc: RobotDescription, idx: np.ndarray,
            camera_idx: np.ndarray | None = None) -> _Frames:
    poses = forward_kinematics(desc, result.q[idx])
    ghost = forward_kinematics(desc, result.q_ref[idx])
    pts, gpts = _points(poses), _points(ghost)
    cam_poses = poses if camera_idx is None else \
        forward_kinematics(desc, result.q[camera_idx])  # a still: the animation's camera
    cam = np.concatenate([pts, gpts], 1) if camera_idx is None else np.concatenate(
        [_points(cam_poses), _points(forward_kinematics(desc, result.q_ref[camera_idx]))], 1)
    finite = cam[np.isfinite(cam).all(axis=-1)]
    lo, hi = finite.min(axis=0), finite.max(axis=0)
    half = max(0.5 * float(np.max(hi - lo)), 0.025)
    actuated = np.array([k for k, j in enumerate(desc.joints) if j.type != "fixed"], dtype=int)
    arrows = _arrows(poses, actuated, ARROW * half)
    # what is drawn besides the links: the axes' arrows and the world frame
    extra = np.concatenate([_arrows(cam_poses, actuated, ARROW * half).reshape(-1, 3),
                            np.vstack([np.zeros(3), WORLD_FRAME * half * np.eye(3)])])
    step = max(1, len(finite) // EXTENT_POINTS)
    extent = np.concatenate([finite[::step], extra[np.isfinite(extra).all(axis=-1)]])
    lo, hi = extent.min(axis=0), extent.max(axis=0)
    # padded by 5 % of the largest side, each side at least 2 % of it
    side = float(np.max(hi - lo))
    span = np.maximum(hi - lo, 0.02 * side) + 0.1 * side
    lower, upper = 0.5 * (lo + hi) - 0.5 * span, 0.5 * (lo + hi) + 0.5 * span
    dist = result.disturbance[idx]
    pushed_q = np.abs(dist) > 0.0
    pushed = np.zeros((len(idx), len(desc.joints)), dtype=bool)
    pushed[:, actuated] = pushed_q
    texts = []
    for row, on in zip(dist, pushed_q):
        texts.append(", ".join(
            f"push {row[i]:g} {desc.actuated[i].effort_unit} on {desc.actuated[i].name}"
            for i in np.nonzero(on)[0]))
    return _Frames(result.t[idx], pts, gpts, arrows, pushed, tuple(texts), lower, upper,
                   extent, half)


class _Scene:
    """A figure and its artists; :meth:`show` moves them to frame k."""

    def __init__(self, desc: RobotDescription, frames: _Frames, view: tuple[float, float],
                 title: str, cached_text: bool = True,
                 size: tuple[int | None, int | None] = (None, None)):
        Figure = figure_class()
        self.desc, self.frames = desc, frames
        self.skel = skeleton(desc)
        self.fig = fig = Figure(figsize=(4.0, 4.0), dpi=FRAME_DPI)
        _canvas_class()(fig)  # rendered by Agg, with no display
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d")
        self.ax = ax
        ax.set_axis_off()  # no panes, grid or ticks: the world frame is drawn instead
        ax.set_xlim(frames.lower[0], frames.upper[0])
        ax.set_ylim(frames.lower[1], frames.upper[1])
        ax.set_zlim(frames.lower[2], frames.upper[2])
        ax.set_box_aspect(tuple(frames.upper - frames.lower))  # equal scales
        ax.view_init(elev=view[1], azim=view[0])
        self.size = _fit(fig, ax, frames.extent, size)
        length = WORLD_FRAME * frames.half
        for k, color in enumerate(("C3", "C2", "C0")):
            end = np.zeros(3)
            end[k] = length
            ax.plot([0, end[0]], [0, end[1]], [0, end[2]], color=color, lw=1.2,
                    gid=f"world:{'xyz'[k]}")
        empty: list[float] = []
        self.base = ax.plot(empty, empty, empty, color="0.3", lw=3.0, gid="base")[0]
        self.ghost = ax.plot(empty, empty, empty, color="0.6", lw=2.0, alpha=0.45,
                             gid="reference")[0]
        self.links = [ax.plot(empty, empty, empty, color="C0", lw=2.5, solid_capstyle="round",
                              gid=f"link:{name}")[0] for name in self.skel.links]
        # a sphere at each COM, its volume proportional to the link's mass
        heavy = max(self.skel.masses, default=0.0)
        self.spheres = [ax.plot(empty, empty, empty, "o", color="C1", mec="0.2", mew=0.6,
                                ms=max(SPHERE_POINTS * (m / heavy) ** (1.0 / 3.0), 3.0),
                                gid=f"com:{name}")[0]
                        for name, m in zip(self.skel.links, self.skel.masses) if m > 0.0]
        self.axes = ax.plot(empty, empty, empty, color="C4", lw=1.2, gid="axes")[0]
        self.push = ax.plot(empty, empty, empty, "o", ms=11, mfc="none", mec="C3", mew=2.0,
                            gid="disturbance")[0]
        legend = (("robot (q)", "C0"), ("reference (q_ref)", "0.55"))
        static = [(0.5, 0.985, title, {"fontsize": 10, "ha": "center", "va": "top"})] + [
            (0.96, 0.92 - 0.045 * i, text, {"fontsize": 8, "color": color, "ha": "right",
                                             "va": "top"})
            for i, (text, color) in enumerate(legend)]
        if cached_text:
            # The title and the legend do not change: rendered once into an image, which is
            # cheaper to paint on each frame than their glyphs (text is most of a frame's
            # cost). Valid at the frame's size and dpi only, which the writers keep.
            fig.add_artist(_overlay(_text_layer(static, self.size)))
        else:
            for x, y, text, style in static:
                fig.text(x, y, text, **style)
        self.clock = fig.text(0.03, 0.92, "", fontsize=9, family="monospace", va="top",
                              gid="time")
        self.push_text = fig.text(0.03, 0.03, "", fontsize=9, color="C3", gid="disturbance")
        L, J = len(self.skel.links), len(desc.joints)
        self.joint_index = np.arange(L, L + J)
        self.com_index = [L + J + i for i, m in enumerate(self.skel.masses) if m > 0.0]
        self.ghost_index = np.concatenate([np.append(s, -1) for s in self.skel.segments] +
                                          [self.skel.base])
        self.artists = [self.base, self.ghost, *self.links, *self.spheres, self.axes,
                        self.push, self.clock, self.push_text]

    def show(self, k: int) -> list[Any]:
        """Move the artists to frame ``k``; returns them (FuncAnimation's protocol)."""
        f, skel = self.frames, self.skel
        pts = f.points[k]  # its last point is NaN: index -1 breaks a polyline
        if skel.base.size:
            self.base.set_data_3d(*pts[skel.base].T)
        for line, seg in zip(self.links, skel.segments):
            line.set_data_3d(*pts[seg].T)
        self.ghost.set_data_3d(*f.ghost[k][self.ghost_index].T)
        for sphere, i in zip(self.spheres, self.com_index):
            sphere.set_data_3d(*pts[i][:, None])
        self.axes.set_data_3d(*f.arrows[k].T)
        at = pts[self.joint_index][f.pushed[k]]
        self.push.set_data_3d(*(at.T if at.size else np.zeros((3, 0))))
        self.clock.set_text(f"t = {f.t[k]:6.2f} s")
        self.push_text.set_text(f.push_text[k])
        return self.artists


def _fit(fig: Any, ax: Any, points: np.ndarray,
         size: tuple[int | None, int | None]) -> tuple[int, int]:
    """Size ``fig`` and place ``ax`` so that ``points`` (N, 3), as the camera sees them,
    fill :data:`ROBOT_REGION` of the frame; returns the frame's (width, height) [px].

    The 3-D axes draw their box in the largest square of their position, scaled with it,
    so the points' place relative to that square does not depend on the figure's size:
    measured once, it gives the frame's shape (the longer side ``size[0]`` with
    ``size[1]`` None, default :data:`SIZE`; else ``size`` exactly) and the square's side
    and centre that fit the points."""
    from mpl_toolkits.mplot3d import proj3d  # type: ignore[import-untyped]

    fig.set_size_inches(4.0, 4.0)
    ax.set_position((0.0, 0.0, 1.0, 1.0))
    ax.apply_aspect()
    xs, ys, _ = proj3d.proj_transform(*points.T, ax.get_proj())
    px = ax.transData.transform(np.column_stack([xs, ys]))
    box = ax.get_position()  # the square, in figure fractions of the 4 x 4 inch figure
    side = box.width * 4.0 * FRAME_DPI
    centre = np.array([box.x0 + box.width / 2, box.y0 + box.height / 2]) * 4.0 * FRAME_DPI
    rel = (px - centre) / side
    (rx0, ry0), (rx1, ry1) = rel.min(axis=0), rel.max(axis=0)
    rw, rh = max(rx1 - rx0, 1e-9), max(ry1 - ry0, 1e-9)
    fx0, fy0, fx1, fy1 = ROBOT_REGION
    width, height = size
    if height is None:
        longer = width or SIZE
        aspect = min(max(rw / rh * (fy1 - fy0) / (fx1 - fx0), ASPECT_RANGE[0]),
                     ASPECT_RANGE[1])
        other = 2 * round(longer * min(aspect, 1 / aspect) / 2)  # even: H.264's 4:2:0
        width, height = (longer, other) if aspect >= 1 else (other, longer)
    assert width is not None
    fig.set_size_inches(width / FRAME_DPI, height / FRAME_DPI)
    s = min((fx1 - fx0) * width / rw, (fy1 - fy0) * height / rh)
    cx = 0.5 * (fx0 + fx1) * width - s * 0.5 * (rx0 + rx1)
    cy = 0.5 * (fy0 + fy1) * height - s * 0.5 * (ry0 + ry1)
    ax.set_position(((cx - s / 2) / width, (cy - s / 2) / height, s / width, s / height))
    return int(width), int(height)


Size = str | int | tuple[int, int] | None


def parse_size(text: Size) -> tuple[int | None, int | None]:
    """``--size``: ``N`` (the longer side, the other from the robot's extent) or ``WxH``
    [px] (a string, an int or a (width, height) pair), each within :data:`SIZE_RANGE`;
    None: the default. Raises :class:`UsageError` (one line) otherwise."""
    if text is None:
        return None, None
    if isinstance(text, tuple) and len(text) == 2:
        text = f"{text[0]}x{text[1]}"
    elif isinstance(text, int) and not isinstance(text, bool):
        text = str(text)
    m = re.fullmatch(r"\s*(\d+)\s*(?:[xX]\s*(\d+)\s*)?", str(text))
    lo, hi = SIZE_RANGE
    example = f"e.g. --size {SIZE} or --size 640x480"
    if m is None:
        raise UsageError(f"--size {text}: expected N (the longer side) or WxH in pixels, "
                         f"{example}")
    sides = [int(v) for v in m.groups() if v is not None]
    if not all(lo <= v <= hi for v in sides):
        raise UsageError(f"--size {text}: each side must be {lo} to {hi} px; {example}")
    return (sides[0], None) if len(sides) == 1 else (sides[0], sides[1])


def _text_layer(texts: list[tuple[float, float, str, dict[str, Any]]],
                size: tuple[int, int]) -> np.ndarray:
    """Texts at figure coordinates, rendered on a transparent frame-sized image (RGBA)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    layer = figure_class()(figsize=(size[0] / FRAME_DPI, size[1] / FRAME_DPI),
                            dpi=FRAME_DPI, facecolor="none")
    canvas: Any = FigureCanvasAgg(layer)
    for x, y, text, style in texts:
        layer.text(x, y, text, **style)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def _overlay(rgba: np.ndarray) -> Any:
    """An artist that paints a frame-sized RGBA image as it is (no resampling, no colour
    mapping: what ``figimage`` would do on each frame)."""
    from matplotlib.artist import Artist

    class Overlay(Artist):
        def draw(self, renderer: Any) -> None:
            gc = renderer.new_gc()
            renderer.draw_image(gc, 0, 0, rgba[::-1])
            gc.restore()

    layer = Overlay()
    layer.set_gid("title")
    layer.set_zorder(10)  # over the 3-D axes
    return layer


def _canvas_class() -> Any:
    """Agg's canvas, drawing only when asked: FuncAnimation asks for a redraw after each
    frame (``draw_idle``, for a window), and the writers render the frame again to read
    its pixels, so each frame would be rendered twice."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    class Canvas(FigureCanvasAgg):
        def draw_idle(self, *args: Any, **kwargs: Any) -> None:
            pass

    return Canvas


def default_view(desc: RobotDescription, q: np.ndarray | None = None) -> tuple[float, float]:
    """The camera when none is given: (azimuth, elevation) [deg]. A robot whose joint
    axes are all parallel at ``q`` (default zero) moves in the plane across them: it is
    seen nearly along them (from the side where the plane's axes read right-handed),
    turned by :data:`PLANAR_TURN`; any other robot from :data:`VIEW`."""
    q = np.zeros(desc.nq) if q is None else np.asarray(q, dtype=float)
    axes = forward_kinematics(desc, q).joint_axis[0][
        [k for k, j in enumerate(desc.joints) if j.type == "revolute"]]
    if len(axes) == 0 or len(axes) != desc.nq:
        return VIEW
    a = axes[0]
    if not np.allclose(np.abs(axes @ a), 1.0, atol=1e-9) or abs(a[2]) > 0.9:
        return VIEW
    # the camera on the -a side, looking along +a
    azimuth = math.degrees(math.atan2(-a[1], -a[0])) + PLANAR_TURN
    return (azimuth + 180.0) % 360.0 - 180.0, PLANAR_ELEVATION


def _view(view: Sequence[float] | None, desc: RobotDescription,
          result: SimulationResult) -> tuple[float, float]:
    if view is None:
        return default_view(desc, result.q[0] if np.isfinite(result.q[0]).all() else None)
    az, el = (float(v) for v in view)
    return az, el


def figure_at(result: SimulationResult, description: RobotDescription, t: float, *,
              view: Sequence[float] | None = None, title: str = "",
              size: Size = None) -> Any:
    """The animation's frame at the sample nearest ``t`` [s], as a matplotlib Figure
    (made without pyplot: nothing to close). The camera is the animation's (the run's
    extent at the default 30 fps and real time).

    The artists carry gids: ``link:NAME`` (its segments: a polyline, NaN between
    segments, from the link's origin to each joint it holds and to its COM),
    ``com:NAME``, ``reference`` (the ghost of q_ref), ``axes`` (the joint axes),
    ``base``, ``world:x|y|z``, ``disturbance`` and ``time``. ``size`` as for
    :func:`animate`.
    """
    check_options(view=view, size=size)
    camera = _sample_indices(result, FPS, SPEED)
    k = int(np.argmin(np.abs(result.t - t)))
    frames = _frames(result, description, np.array([k]), camera_idx=camera)
    scene = _Scene(description, frames, _view(view, description, result),
                   title or _title(description), cached_text=False, size=parse_size(size))
    scene.show(0)
    return scene.fig


def _title(desc: RobotDescription) -> str:
    return f"{desc.name}: computed-torque control"


# --------------------------------------------------------------------------- checks


def ffmpeg_available() -> bool:
    """Whether matplotlib finds ffmpeg (rcParams["animation.ffmpeg_path"], default
    "ffmpeg" on the PATH)."""
    from matplotlib import animation

    return bool(animation.writers.is_available("ffmpeg"))


def check_options(path: str | os.PathLike[str] | None = None, fps: int = FPS,
                  speed: float = SPEED, view: Sequence[float] | None = None,
                  option: str = "--animate", size: Size = None) -> None:
    """Refuse, before any work, what :func:`animate` could not write: a path whose folder
    cannot take the file or whose extension is not .gif, .mp4 or .html; .mp4 without
    ffmpeg; fps or speed not a positive number; a view that is not (azimuth,
    elevation) in degrees with the elevation within [-90, 90]; a size that
    :func:`parse_size` refuses, or odd sides for .mp4 (H.264's 4:2:0 needs even ones).

    Raises
    ------
    UsageError
        One line: the problem and what to write instead.
    """
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UsageError(f"{option} needs matplotlib: pip install 'ctcgen[plot]'") from None
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps <= 0:
        raise UsageError(f"--fps {fps}: expected a whole number of frames per second > 0, "
                         "e.g. --fps 30")
    if not (isinstance(speed, int | float) and 0 < speed < math.inf):
        raise UsageError(f"--speed {speed}: expected a number > 0 (1 is real time, 2 twice "
                         "as fast), e.g. --speed 1")
    if view is not None:
        if len(view) != 2 or not all(isinstance(v, int | float) and math.isfinite(v)
                                     for v in view):
            raise UsageError(f"--view {view}: expected azimuth,elevation in degrees, e.g. "
                             "--view=-60,20")
        if not -90.0 <= view[1] <= 90.0:
            raise UsageError(f"--view: elevation {view[1]:g} is outside [-90, 90] degrees; "
                             "e.g. --view=-60,20")
    width, height = parse_size(size)
    if path is None:
        return
    out = check_output_file(path, option, FORMATS)
    ext = out.suffix.lower().lstrip(".")
    if ext == "gif" and fps > GIF_MAX_FPS:
        raise UsageError(f"{path}: a GIF plays at most {GIF_MAX_FPS:g} fps (its delays are "
                         f"hundredths of a second, and browsers slow shorter ones down); "
                         f"use --fps {GIF_MAX_FPS:g} or less, or write .mp4 or .html")
    if ext == "mp4" and width is not None and width % 2 + (height or 0) % 2:
        even = f"{width + width % 2}" + ("" if height is None else f"x{height + height % 2}")
        raise UsageError(f"--size {size}: an .mp4 (H.264, 4:2:0) needs even sides; use "
                         f"--size {even}")
    if ext == "mp4" and not ffmpeg_available():
        raise UsageError(f"{path}: writing .mp4 needs ffmpeg, which is not on the PATH; "
                         "install it (e.g. apt install ffmpeg), or write .gif or .html")


# --------------------------------------------------------------------------- writing


def frame_count(result: SimulationResult, fps: int = FPS, speed: float = SPEED) -> int:
    """The number of frames :func:`animate` writes: one per speed / fps seconds of the
    run, the first at its start."""
    return len(_sample_indices(result, fps, speed))


def animate(result: SimulationResult, description: RobotDescription,
            path: str | os.PathLike[str], *, fps: int = FPS, speed: float = SPEED,
            view: Sequence[float] | None = None, progress: bool = False,
            title: str = "", size: Size = None) -> int:
    """Write the run as an animation; the format follows the suffix of ``path``.

    Parameters
    ----------
    result : SimulationResult
        A run of ``description`` (``ctcgen.commands.simulate``).
    description : RobotDescription
        The robot whose kinematics draw it (the controller's description).
    path : path
        ``*.gif`` (Pillow), ``*.mp4`` (ffmpeg, H.264) or ``*.html`` (a self-contained
        page: matplotlib's JavaScript player, frames as base64 PNG, no external link).
        Written atomically: a temporary sibling, then renamed.
    fps : int
        Frames per second of the file (default 30; at most 50 for GIF).
    speed : float
        Seconds of the run per second of the file (default 1: real time).
    view : (azimuth, elevation) in degrees, optional
        The camera (default: :func:`default_view`: along the axes of a planar robot,
        else (-60, 20)); it frames the robot's extent over the run.
    progress : bool
        Show a progress bar on stderr when the render takes more than a second.
    size : "N", "WxH", N or (W, H), optional
        The frame [px]: the longer side N (default :data:`SIZE`), the other from the
        robot's extent over the run as the camera sees it; or W x H exactly. Either way
        the robot is zoomed to fill the frame below the title.

    Returns
    -------
    int
        The number of frames written: one per ``speed / fps`` seconds of the run.

    Raises
    ------
    UsageError
        As :func:`check_options`, before any frame is drawn.
    """
    check_options(path, fps, speed, view, size=size)
    from matplotlib import animation

    path = Path(path)
    idx = _sample_indices(result, fps, speed)
    frames = _frames(result, description, idx)
    scene = _Scene(description, frames, _view(view, description, result),
                   title or _title(description), size=parse_size(size))
    anim = animation.FuncAnimation(scene.fig, scene.show, frames=len(idx), blit=False,
                                   repeat=False, cache_frame_data=False)
    ext = path.suffix.lower()
    # Real time: a frame every 1 / fps s; GIF's delays are rounded in the writer.
    with _progress(len(idx), progress) as callback:
        if ext == ".gif":
            with _temporary_sibling(path) as tmp:
                anim.save(tmp, writer=_gif_writer(fps, _gif_palette(scene)), dpi=FRAME_DPI,
                          progress_callback=callback)
        elif ext == ".mp4":
            writer = animation.FFMpegWriter(fps=fps, codec="h264", bitrate=-1,
                                            extra_args=["-pix_fmt", "yuv420p"])
            with _temporary_sibling(path) as tmp:
                anim.save(tmp, writer=writer, dpi=FRAME_DPI, progress_callback=callback)
        else:
            page = _html(anim, fps, callback, title or _title(description))
            atomic_write(path, lambda fh: fh.write(page))
    return len(idx)


def _pixels(fig: Any) -> np.ndarray:
    """The figure rendered by Agg: (height, width, 3) uint8."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3]


def _gif_palette(scene: _Scene) -> Any:
    """One palette for every frame (a Pillow "P" image): :data:`GIF_COLORS` colours
    chosen (octree) from a few frames spread over the run and the first one of each
    disturbance. With one palette, and no dithering, what does not move stays the same
    pixels, so the GIF stores only what changed from frame to frame."""
    from PIL import Image

    count = len(scene.frames.t)
    ks = set(np.linspace(0, count - 1, min(count, 8)).astype(int).tolist())
    pushed = scene.frames.pushed.any(axis=1)
    ks |= {int(k) for k in np.nonzero(pushed & ~np.roll(pushed, 1))[0]}
    sample = []
    for k in sorted(ks):
        scene.show(k)
        sample.append(_pixels(scene.fig).copy())
    return Image.fromarray(np.concatenate(sample, axis=0)).quantize(
        colors=GIF_COLORS, method=Image.Quantize.FASTOCTREE)


def _gif_writer(fps: int, palette: Any) -> Any:
    """A matplotlib movie writer of GIFs through Pillow, like matplotlib's PillowWriter,
    but with each frame's delay rounded so that the total keeps real time (GIF delays
    are whole hundredths of a second: 30 fps is 3, 3, 4, 3, 3, 4, ... hundredths), and
    each frame mapped onto ``palette`` as it is grabbed (one byte per pixel is kept)."""
    from matplotlib.animation import AbstractMovieWriter
    from PIL import Image

    class GifWriter(AbstractMovieWriter):
        def setup(self, fig: Any, outfile: Any, dpi: float | None = None) -> None:
            super().setup(fig, outfile, dpi)
            self.images: list[Any] = []

        def grab_frame(self, **savefig_kwargs: Any) -> None:
            self.images.append(Image.fromarray(_pixels(self.fig)).quantize(
                palette=palette, dither=Image.Dither.NONE))

        def finish(self) -> None:
            if not self.images:
                return  # a failed render: nothing to write
            ends = np.rint(np.arange(1, len(self.images) + 1) * 100.0 / self.fps)
            delays = np.diff(np.concatenate([[0.0], ends])) * 10  # ms, whole hundredths
            self.images[0].save(self.outfile, save_all=True, append_images=self.images[1:],
                                duration=[int(d) for d in delays], loop=0)

    return GifWriter(fps=fps)


#: Font Awesome icons of matplotlib's player -> text glyphs, so that the page links to
#: nothing (the template loads the icons' stylesheet from a CDN).
_ICONS = {"fa-minus": "&minus;", "fa-plus": "+", "fa-fast-backward": "&#x23EE;",
          "fa-step-backward": "&#x23F4;&#x2759;", "fa-play fa-flip-horizontal": "&#x25C0;",
          "fa-pause": "&#x23F8;", "fa-play": "&#x25B6;", "fa-step-forward": "&#x2759;&#x23F5;",
          "fa-fast-forward": "&#x23ED;"}


def _html(anim: Any, fps: int, callback: Callable[[int, int], None] | None,
          title: str) -> str:
    """The page: matplotlib's HTMLWriter with the frames embedded, made a complete
    document that loads nothing from the network."""
    import tempfile

    import matplotlib
    from matplotlib.animation import HTMLWriter

    with tempfile.TemporaryDirectory(prefix=".ctcgen-html-") as tmp, \
            matplotlib.rc_context({"animation.embed_limit": HTML_LIMIT_MB}):
        writer = HTMLWriter(fps=fps, embed_frames=True, default_mode="once")
        out = Path(tmp, "animation.html")
        anim.save(str(out), writer=writer, dpi=FRAME_DPI, progress_callback=callback)
        if getattr(writer, "_hit_limit", False):
            raise CtcgenError(f"--animate: the page would exceed {HTML_LIMIT_MB:g} MB; lower "
                              "--fps, raise --speed, or write .mp4 or .gif")
        body = out.read_text(encoding="utf-8")
    body = re.sub(r"<link[^>]*font-awesome[^>]*>", "", body)

    def glyph(m: re.Match[str]) -> str:
        return _ICONS.get(m.group(1).replace("fa ", "", 1).strip(), "&#x25A1;")

    body = re.sub(r'<i class="(fa [^"]*)"></i>', glyph, body)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{title}</title>\n</head>\n<body>\n{body}\n</body>\n</html>\n")


@contextmanager
def _temporary_sibling(path: Path) -> Iterator[str]:
    """A temporary file beside ``path`` with its suffix (the writers pick the format by
    it), moved onto ``path`` when the block succeeds, removed when it fails."""
    import tempfile

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def _progress(total: int, show: bool) -> Iterator[Callable[[int, int], None] | None]:
    """A progress callback for ``Animation.save``: a tqdm bar on stderr once the render
    is predicted to take more than :data:`PROGRESS_AFTER`."""
    if not show:
        yield None
        return
    start = time.perf_counter()
    bar: Any = None

    def callback(i: int, n: int) -> None:
        nonlocal bar
        done = i + 1
        if bar is None and done < n and (time.perf_counter() - start) * n / done > \
                PROGRESS_AFTER:
            from tqdm import tqdm

            bar = tqdm(total=n, initial=done, unit="frame", file=sys.stderr,
                       desc="animate", leave=False)
        elif bar is not None:
            bar.update(1)

    try:
        yield callback
    finally:
        if bar is not None:
            bar.close()


__all__: Sequence[str] = [
    "FORMATS",
    "Poses",
    "Skeleton",
    "animate",
    "check_options",
    "default_view",
    "ffmpeg_available",
    "figure_at",
    "forward_kinematics",
    "frame_count",
    "parse_size",
    "skeleton",
]
