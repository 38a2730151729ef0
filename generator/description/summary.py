"""What a reader read, one line each, from the :class:`RobotDescription` alone (so the same
for every format), what it read as an exact multiple of pi/2 (:func:`snapped_lines`) and
what it left out (the reader's :attr:`RobotDescription.ignored`): ``ctcgen check`` prints
them, so a user sees what ctcgen will model before building."""
from __future__ import annotations

import math

from .robot import UNITS, WORLD, RobotDescription


def _g(x: float) -> str:
    return f"{x:.6g}"


def _vec(v: tuple[float, ...]) -> str:
    return "[" + ", ".join(_g(x) for x in v) + "]"


def read_lines(desc: RobotDescription) -> list[str]:
    """One line per joint (type, axis, limits, friction, armature, effort limit; fixed
    joints: the links they join) and per body (mass, COM in its link frame), in tree
    order, plus gravity."""
    lines = [f"gravity {_vec(desc.gravity)} m/s^2"]
    for j in desc.joints:
        parent = "world" if j.parent == WORLD else repr(j.parent)
        if j.type == "fixed":
            lines.append(f"joint {j.name!r}: fixed, {parent} -> {j.child!r}")
            continue
        unit = UNITS[j.unit]
        lower = _g(j.lower) if math.isfinite(j.lower) else "-inf"
        upper = _g(j.upper) if math.isfinite(j.upper) else "inf"
        effort = f"{_g(j.effort)} {unit['effort']}" if math.isfinite(j.effort) else "none"
        velocity = f"{_g(j.velocity)} {j.unit}/s" if math.isfinite(j.velocity) else "none"
        lines.append(
            f"joint {j.name!r} (q[{j.index}]): {j.type}, {parent} -> {j.child!r}, axis "
            f"{_vec(j.axis)}, range [{lower}, {upper}] {j.unit}, effort limit {effort}, "
            f"velocity limit {velocity}, friction viscous {_g(j.viscous)} "
            f"{unit['viscous']} coulomb {_g(j.coulomb)} {unit['effort']}, armature "
            f"{_g(j.armature)} {unit['inertia']}")
    for lk in desc.links:
        if lk.mass == 0.0:
            lines.append(f"body {lk.name!r}: massless frame")
        else:
            lines.append(f"body {lk.name!r}: mass {_g(lk.mass)} kg, COM {_vec(lk.com)} m, "
                         f"inertia (ixx iyy izz ixy ixz iyz) {_vec(lk.inertia)} kg m^2")
    return lines


def snapped_lines(desc: RobotDescription) -> list[str]:
    """One line per joint origin angle or axis component read as an exact multiple of
    pi/2 or 0 (:class:`~ctcgen.description.robot.Snapped`: file:line:col, as written,
    as read); a line that says so when there is none."""
    return [s.line_text(desc.source) for s in desc.snapped] or [
        "nothing: every angle and axis as written"]


def ignored_lines(desc: RobotDescription) -> list[str]:
    """The reader's list of what it left out; for a format whose every key is read (the
    YAML description, its dh: form) a line that says so."""
    return list(desc.ignored) or ["nothing: everything in the file was read"]
