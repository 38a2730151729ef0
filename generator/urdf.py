"""URDF -> :class:`RobotDescription`, and back.

Parsing uses ``urdf_parser_py`` (the ROS project's reference Python parser; light:
lxml and PyYAML only). The text is first checked with ``defusedxml``, which refuses
DTDs, entity definitions and external references, so entity-expansion bombs never
reach a parser. The parsed model is turned into the same node tree a YAML file
gives, with the URDF's line numbers, so every validation rule of
:mod:`ctcgen.description` applies unchanged and points into the URDF.

Mapping (see docs/urdf.md):
- ``continuous`` -> revolute without position limits; ``fixed`` stays fixed (merged
  into the parent link when the dynamics are derived);
- ``<dynamics damping friction>`` -> viscous and Coulomb friction;
- ``<inertial>``: the inertia is rotated from the inertial frame into the link
  frame; links without ``<inertial>`` have zero mass;
- ``<limit effort>`` <= 0 and ``lower >= upper`` mean "no limit";
- a root link named ``world`` is the world frame;
- ``floating``, ``planar`` and mimic joints are refused (every joint must be
  actuated); ``mimic="independent"`` treats a mimic joint as its own actuated joint,
  as Pinocchio's URDF parser does by default.
"""
from __future__ import annotations

import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from .description import (MAX_FILE_BYTES, WORLD, FieldReader, Node, RobotDescription,
                          describe_nodes, read_text)
from .errors import DescriptionError, Problem
from .kinematics import rpy_matrix

MIMIC_MODES = ("reject", "independent")


def _num(x: float) -> str:
    return repr(float(x))


def _problem(path: str, line: int, field: str, problem: str, fix: str) -> DescriptionError:
    return DescriptionError([Problem(path, line, 1, field, problem, fix)])


def _check_xml(text: str, path: str) -> None:
    """Refuse malformed XML, DTDs and entities before any parser expands them."""
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    try:
        DET.fromstring(text.encode("utf-8"))
    except DefusedXmlException as exc:
        line = _first_line(text, ("<!ENTITY", "<!DOCTYPE"))
        raise _problem(path, line, "(xml)", f"{type(exc).__name__}: DTDs and entities are "
                       "not allowed in a URDF", "remove the <!DOCTYPE> and <!ENTITY> "
                       "declarations") from None
    except ET.ParseError as exc:
        line, col = exc.position
        raise DescriptionError([Problem(path, line, col + 1, "(xml)",
                                        f"malformed XML: {str(exc).split(':')[0]}",
                                        "check that every tag is closed and quoted")]) from None


def _first_line(text: str, needles: tuple[str, ...]) -> int:
    for i, line in enumerate(text.splitlines(), 1):
        if any(n in line for n in needles):
            return i
    return 1


def _lines(text: str) -> dict[tuple[str, str], int]:
    """(tag, name) -> line of each <link>/<joint> element."""
    out: dict[tuple[str, str], int] = {}
    for i, line in enumerate(text.splitlines(), 1):
        for m in re.finditer(r"<(link|joint)\s[^>]*?name\s*=\s*[\"']([^\"']*)[\"']", line):
            out.setdefault((m.group(1), m.group(2)), i)
    return out


def _c_identifier(name: str) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name).lstrip("_") or "robot"  # _x: reserved in C
    return ident if not ident[0].isdigit() else f"r_{ident}"


def urdf_nodes(text: str, path: str, *, mimic: str = "reject",
               name: str | None = None) -> Node:
    """Parse URDF ``text`` into the node tree of a description (with URDF lines)."""
    if mimic not in MIMIC_MODES:
        raise ValueError(f"mimic must be one of {MIMIC_MODES}")
    _check_xml(text, path)
    from urdf_parser_py import urdf as U
    from urdf_parser_py.xml_reflection import core

    lines = _lines(text)
    ignored: list[str] = []
    saved = core.on_error
    core.on_error = ignored.append  # unknown attributes (e.g. Gazebo's) are not ours to judge
    try:
        robot = U.URDF.from_xml_string(text)
    except Exception as exc:  # urdf_parser_py raises its ParseError and plain ones
        message = " ".join(str(exc).split())
        m = re.search(r"(link|joint)\[@name='([^']*)'\]", message)
        line = lines.get((m.group(1), m.group(2)), 1) if m else 1
        quoted = re.search(r"'([^']+)'", message)
        if not m and quoted:  # e.g. "could not convert string to float: 'heavy'"
            line = _first_line(text, (f'"{quoted.group(1)}"', f"'{quoted.group(1)}'"))
        detail = message.split(":", 1)[-1].strip() if "ParseError" in message else message
        raise _problem(path, line, "(urdf)", f"cannot read the URDF: {detail}",
                       "fix the element named there") from None
    finally:
        core.on_error = saved

    def node(value: Any, line: int) -> Node:
        return Node(value, line, 1)

    def mapping(d: dict[str, Node], line: int) -> Node:
        return Node(d, line, 1, {k: (v.line, v.col) for k, v in d.items()})

    def vec(values: Any, line: int) -> Node:
        return node([node(_num(v), line) for v in values], line)

    problems: list[Problem] = []
    child_links = {j.child for j in robot.joints if j.child}
    roots = [lk.name for lk in robot.links if lk.name not in child_links]
    world_root = roots == [WORLD]
    links = []
    for lk in robot.links:
        line = lines.get(("link", lk.name), 1)
        if lk.name == WORLD and world_root:
            if lk.inertial is not None and lk.inertial.mass:
                problems.append(Problem(path, line, 1, f"link {lk.name!r}",
                                        "the world link carries mass", "remove its <inertial>"))
            continue
        d: dict[str, Node] = {"name": node(lk.name, line)}
        inertial = lk.inertial
        if inertial is None:
            d["mass"] = node("0.0", line)
        else:
            origin = inertial.origin
            xyz = origin.xyz if origin is not None and origin.xyz is not None else [0, 0, 0]
            rpy = origin.rpy if origin is not None and origin.rpy is not None else [0, 0, 0]
            i = inertial.inertia
            if i is None:
                inertia0 = np.zeros((3, 3))
            else:
                inertia0 = np.array([[i.ixx, i.ixy, i.ixz], [i.ixy, i.iyy, i.iyz],
                                     [i.ixz, i.iyz, i.izz]], dtype=float)
            R = rpy_matrix(tuple(float(v) for v in rpy))
            inertia = R @ inertia0 @ R.T if any(rpy) else inertia0
            d["mass"] = node(_num(inertial.mass or 0.0), line)
            d["com"] = vec(xyz, line)
            keys = {"ixx": (0, 0), "iyy": (1, 1), "izz": (2, 2), "ixy": (0, 1), "ixz": (0, 2),
                    "iyz": (1, 2)}
            d["inertia"] = mapping({k: node(_num(inertia[a, b]), line)
                                    for k, (a, b) in keys.items()}, line)
        links.append(mapping(d, line))

    joints = []
    for j in robot.joints:
        line = lines.get(("joint", j.name), 1)
        where = f"joint {j.name!r}"
        if j.type in ("floating", "planar"):
            problems.append(Problem(path, line, 1, where,
                                    f"a {j.type} joint is not actuated; computed-torque control "
                                    "needs every joint actuated (fixed base, revolute or "
                                    "prismatic joints)", "remove it, or make it fixed"))
            continue
        if j.mimic is not None and mimic == "reject":
            problems.append(Problem(path, line, 1, where,
                                    f"mimics joint {j.mimic.joint!r}: computed-torque control "
                                    "needs every joint actuated independently",
                                    "remove the <mimic>, or pass --mimic independent to treat "
                                    "it as its own actuated joint"))
            continue
        if not j.parent or not j.child:
            problems.append(Problem(path, line, 1, where, "missing <parent link> or <child link>",
                                    "write <parent link=\"...\"/> and <child link=\"...\"/>"))
            continue
        jtype = "revolute" if j.type == "continuous" else j.type
        d = {"name": node(j.name, line), "type": node(jtype, line),
             "parent": node(WORLD if (j.parent == WORLD and world_root) else j.parent, line),
             "child": node(j.child, line)}
        if j.origin is not None:
            d["origin"] = mapping({"xyz": vec(j.origin.xyz or [0, 0, 0], line),
                                   "rpy": vec(j.origin.rpy or [0, 0, 0], line)}, line)
        if jtype != "fixed":
            d["axis"] = vec(j.axis if j.axis is not None else [1.0, 0.0, 0.0], line)
        dyn = j.dynamics
        if dyn is not None and jtype != "fixed":
            d["friction"] = mapping({"viscous": node(_num(dyn.damping or 0.0), line),
                                     "coulomb": node(_num(dyn.friction or 0.0), line)}, line)
        lim = j.limit
        if lim is not None and jtype != "fixed":
            ld: dict[str, Node] = {}
            if lim.effort and lim.effort > 0:
                ld["effort"] = node(_num(lim.effort), line)
            if lim.velocity and lim.velocity > 0:
                ld["velocity"] = node(_num(lim.velocity), line)
            if (j.type != "continuous" and lim.lower is not None and lim.upper is not None
                    and lim.lower < lim.upper):
                ld["lower"], ld["upper"] = node(_num(lim.lower), line), node(_num(lim.upper), line)
            if ld:
                d["limits"] = mapping(ld, line)
        joints.append(mapping(d, line))
    if problems:
        raise DescriptionError(problems)
    top = {"name": node(name or _c_identifier(robot.name or "robot"), 1),
           "links": node(links, 1), "joints": node(joints, 1)}
    return mapping(top, 1)


def load_urdf(path: str | os.PathLike[str], *, strict: bool = False, mimic: str = "reject",
              name: str | None = None, merge: Any = None) -> RobotDescription:
    """Read a URDF file into a validated :class:`RobotDescription`; ``merge`` (from
    :func:`ctcgen.description.overlay_merger`) changes the node tree first."""
    text, shown = read_text(path)
    root = urdf_nodes(text, shown, mimic=mimic, name=name)
    if merge is not None:
        merge(root)
    reader = FieldReader(shown)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            desc = describe_nodes(reader, root, shown, strict)
    except DescriptionError as exc:
        raise DescriptionError([_urdf_field(p, root) for p in exc.problems]) from None
    for w in caught:
        text = re.sub(r": (links|joints)\[(\d+)\]", lambda m: ": " + _element(root, m), str(w.message))
        warnings.warn(text, w.category, stacklevel=2)
    return desc


def _element(root: Node, m: re.Match[str]) -> str:
    items = root.value[m.group(1)].value
    index = int(m.group(2))
    name = items[index].value["name"].value if index < len(items) else index
    return f"{m.group(1)[:-1]} {name!r}"


def _urdf_field(p: Problem, root: Node) -> Problem:
    """``joints[3].axis`` -> ``joint 'elbow'.axis``: URDF elements go by name."""
    import dataclasses

    m = re.match(r"^(links|joints)\[(\d+)\](.*)$", p.field)
    if not m:
        return p
    return dataclasses.replace(p, field=_element(root, m) + m.group(3))


# --------------------------------------------------------------------------- export


def to_urdf(desc: RobotDescription) -> str:
    """A URDF of ``desc`` (armature and the controller section have no URDF form:
    they are written as comments)."""
    robot = ET.Element("robot", name=desc.name)
    robot.append(ET.Comment(f" generated by ctcgen from {desc.source} "))
    if desc.root == WORLD:
        ET.SubElement(robot, "link", name=WORLD)
    for lk in desc.links:
        link = ET.SubElement(robot, "link", name=lk.name)
        if lk.mass > 0:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz=" ".join(map(_num, lk.com)), rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=_num(lk.mass))
            ixx, iyy, izz, ixy, ixz, iyz = lk.inertia
            ET.SubElement(inertial, "inertia", ixx=_num(ixx), ixy=_num(ixy), ixz=_num(ixz),
                          iyy=_num(iyy), iyz=_num(iyz), izz=_num(izz))
    for j in desc.joints:
        joint = ET.SubElement(robot, "joint", name=j.name, type=j.type)
        ET.SubElement(joint, "parent", link=j.parent)
        ET.SubElement(joint, "child", link=j.child)
        ET.SubElement(joint, "origin", xyz=" ".join(map(_num, j.xyz)),
                      rpy=" ".join(map(_num, j.rpy)))
        if j.type == "fixed":
            continue
        ET.SubElement(joint, "axis", xyz=" ".join(map(_num, j.axis)))
        if j.viscous or j.coulomb:
            ET.SubElement(joint, "dynamics", damping=_num(j.viscous), friction=_num(j.coulomb))
        limit = {"effort": _num(j.effort) if math.isfinite(j.effort) else "0",
                 "velocity": _num(j.velocity) if math.isfinite(j.velocity) else "0"}
        if math.isfinite(j.lower) and math.isfinite(j.upper):
            limit.update(lower=_num(j.lower), upper=_num(j.upper))
        ET.SubElement(joint, "limit", **limit)
        if j.armature:
            joint.append(ET.Comment(f" armature {_num(j.armature)} (not part of URDF) "))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"


__all__ = ["load_urdf", "to_urdf", "urdf_nodes", "MIMIC_MODES", "MAX_FILE_BYTES"]
