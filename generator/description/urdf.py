"""URDF -> :class:`RobotDescription`, and back.

A URDF carries much that has no bearing on the dynamics: visuals, collisions, materials,
meshes, ``<gazebo>``, ``<transmission>``, ``<ros2_control>``, ``<safety_controller>``,
``<calibration>``, vendor extensions. ctcgen reads only the dynamics subset,

    robot[name] / link[name] / inertial / origin[xyz rpy], mass[value], inertia[ixx ... izz]
    robot / joint[name type] / origin, parent[link], child[link], axis[xyz],
                               limit[effort velocity lower upper], dynamics[damping friction],
                               mimic[joint]

and ignores everything else, so that no visual or simulator detail (a ``<mesh>`` without
a file, a colour-less material, an unknown tag) can make a robot unbuildable. The text
is first checked with ``defusedxml``, which refuses DTDs, entity definitions and
external references, so entity-expansion bombs never reach a parser; the subset is
then read with the standard library's expat parser, which gives the line and column
of every element, and each attribute is located in its start tag. The result is the
same node tree a YAML file gives, with the URDF's positions, so every validation rule
of :mod:`ctcgen.description.validation` applies unchanged and points into the URDF.

Mapping (see docs/urdf.md), as in urdfdom (ROS's C++ parser, which Pinocchio uses):
- ``continuous`` -> revolute without position limits; ``fixed`` stays fixed (merged
  into the parent link when the dynamics are derived);
- ``<dynamics damping friction>`` -> viscous and Coulomb friction;
- ``<inertial>``: the inertia is rotated from the inertial frame into the link
  frame; links without ``<inertial>`` have zero mass; an ``<inertial>`` without
  ``<inertia>`` has zero rotational inertia;
- a missing ``<origin>`` (or ``xyz``, ``rpy``) is zero, a missing ``<axis>`` is x;
- ``<limit effort>`` <= 0 and ``lower >= upper`` mean "no limit";
- of repeated elements (two ``<origin>`` in a joint), the first counts;
- a root link named ``world`` is the world frame;
- ``floating``, ``planar`` and mimic joints are refused (every joint must be
  actuated); ``mimic="independent"`` treats a mimic joint as its own actuated joint,
  as Pinocchio's URDF parser does by default. A fixed joint's ``<mimic>`` has no
  effect: it is ignored, with an :class:`~ctcgen.description.robot.IgnoredWarning`.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any
from xml.parsers import expat

import numpy as np

from ..core.errors import DescriptionError, Problem
from ..core.spatial import matmul, rpy_matrix
from .nodes import MAX_FILE_BYTES, FieldReader, Node, check_xml, read_text
from .robot import WORLD, IgnoredWarning, RobotDescription
from .validation import describe_nodes

MIMIC_MODES = ("reject", "independent")
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

# The dynamics subset: element path -> the attributes read there. Everything else is
# skipped with its whole subtree.
_READ: dict[tuple[str, ...], tuple[str, ...]] = {
    ("robot",): ("name",),
    ("robot", "link"): ("name",),
    ("robot", "link", "inertial"): (),
    ("robot", "link", "inertial", "origin"): ("xyz", "rpy"),
    ("robot", "link", "inertial", "mass"): ("value",),
    ("robot", "link", "inertial", "inertia"): ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
    ("robot", "joint"): ("name", "type"),
    ("robot", "joint", "origin"): ("xyz", "rpy"),
    ("robot", "joint", "parent"): ("link",),
    ("robot", "joint", "child"): ("link",),
    ("robot", "joint", "axis"): ("xyz",),
    ("robot", "joint", "limit"): ("effort", "velocity", "lower", "upper"),
    ("robot", "joint", "dynamics"): ("damping", "friction"),
    ("robot", "joint", "mimic"): ("joint",),
}
# A decimal number as urdfdom reads it (no Python-only forms such as "1_000" or "nan").
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _num(x: float) -> str:
    return repr(float(x))


def _problem(path: str, line: int, field: str, problem: str, fix: str,
             col: int = 1) -> DescriptionError:
    return DescriptionError([Problem(path, line, col, field, problem, fix)])


def _c_identifier(name: str) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name).lstrip("_") or "robot"  # _x: reserved in C
    return ident if not ident[0].isdigit() else f"r_{ident}"


@dataclass
class _Element:
    """One element of the dynamics subset, with the 1-based position of its ``<`` and
    of each attribute it has."""

    tag: str
    line: int
    col: int
    attrs: dict[str, str]
    attr_pos: dict[str, tuple[int, int]]
    children: list[_Element] = field(default_factory=list)

    def first(self, tag: str) -> _Element | None:
        return next((c for c in self.children if c.tag == tag), None)

    def pos(self, attr: str | None = None) -> tuple[int, int]:
        return self.attr_pos.get(attr, (self.line, self.col)) if attr else (self.line, self.col)


def _read_subset(text: str, path: str) -> _Element:
    """The dynamics subset of a well-formed URDF, as a tree of :class:`_Element`."""
    data = text.encode("utf-8")
    lines = data.split(b"\n")
    starts = [0]
    for ln in lines[:-1]:
        starts.append(starts[-1] + len(ln) + 1)
    parser = expat.ParserCreate()
    stack: list[_Element | None] = []
    tags: list[str] = []
    root: list[_Element] = []
    problems: list[Problem] = []

    def position(line: int, byte_col: int) -> tuple[int, int]:  # expat columns are bytes
        return line, len(lines[line - 1][:byte_col].decode("utf-8", "replace")) + 1

    def start(tag: str, attrs: dict[str, str]) -> None:
        tags.append(tag)
        where = tuple(tags)
        line, col = position(parser.CurrentLineNumber, parser.CurrentColumnNumber)
        if tag.startswith("xacro:") and not problems:
            problems.append(Problem(path, line, col, "(urdf)", f"<{tag}> is xacro, not URDF",
                                    "expand the file first: xacro robot.urdf.xacro > "
                                    "robot.urdf"))
        keep = where in _READ and (not stack or stack[-1] is not None)
        if len(tags) == 1 and tag != "robot":
            problems.append(Problem(path, line, col, "(urdf)",
                                    f"the root element is <{tag}>, not <robot>",
                                    "a URDF is one <robot> element"))
        if not keep:
            stack.append(None)
            return
        wanted = {k: v for k, v in attrs.items() if k in _READ[where]}
        offset = starts[parser.CurrentLineNumber - 1] + parser.CurrentColumnNumber
        tag_end = data.find(b">", offset)  # '>' may appear in quoted values: fine for a search
        raw = data[offset:tag_end if tag_end >= 0 else len(data)]
        attr_pos = {}
        for k in wanted:
            m = re.search(rb"\s" + re.escape(k.encode()) + rb"\s*=", raw)
            if m:
                at = offset + m.start() + 1
                ln = parser.CurrentLineNumber + raw.count(b"\n", 0, m.start() + 1)
                attr_pos[k] = position(ln, at - starts[ln - 1])
        el = _Element(tag, line, col, wanted, attr_pos)
        if stack:
            stack[-1].children.append(el)  # type: ignore[union-attr]
        else:
            root.append(el)
        stack.append(el)

    def end(tag: str) -> None:
        tags.pop()
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.Parse(data, True)  # well-formed: _check_xml parsed it already
    if problems:
        raise DescriptionError(problems[:1])
    return root[0]


#: Why an element outside the dynamics subset does not matter, for ``ctcgen check``.
_IGNORED_WHY = {"visual": "geometry, not dynamics", "collision": "geometry, not dynamics",
                "material": "appearance", "gazebo": "simulator settings",
                "transmission": "actuator interface (the effort limit is <limit effort>)",
                "ros2_control": "actuator interface (the effort limit is <limit effort>)",
                "safety_controller": "the ROS controller's soft limits",
                "calibration": "encoder references"}


def ignored_elements(text: str) -> tuple[str, ...]:
    """What a well-formed URDF holds outside the dynamics subset, one line per element
    path (``<link>/<visual> x6 (first at line 12): geometry, not dynamics``): the
    subtrees the reader skips."""
    parser = expat.ParserCreate()
    tags: list[str] = []
    kept: list[bool] = []
    found: dict[tuple[str, ...], list[int]] = {}

    def start(tag: str, attrs: dict[str, str]) -> None:
        tags.append(tag)
        where = tuple(tags)
        inside = not kept or kept[-1]
        keep = where in _READ and inside
        if inside and not keep:
            found.setdefault(where[1:], []).append(parser.CurrentLineNumber)
        kept.append(keep)

    def end(tag: str) -> None:
        tags.pop()
        kept.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.Parse(text.encode("utf-8"), True)
    out = []
    for where, lines in found.items():
        shown = "/".join(f"<{t}>" for t in where)
        why = _IGNORED_WHY.get(where[-1], "not part of the dynamics subset")
        count = f" x{len(lines)}" if len(lines) > 1 else ""
        out.append(f"{shown}{count} (first at line {lines[0]}): {why}")
    return tuple(out)


def _number(el: _Element, attr: str, path: str, where: str, problems: list[Problem],
            default: float | None = None) -> float | None:
    text = el.attrs.get(attr)
    line, col = el.pos(attr)
    if text is None:
        if default is None:
            problems.append(Problem(path, line, col, f"{where}", f"<{el.tag}> has no {attr}",
                                    f"write <{el.tag} {attr}=\"...\"/>"))
        return default
    if not _NUMBER.match(text.strip()):
        problems.append(Problem(path, line, col, f"{where}.{attr}",
                                f"{text!r} is not a number", "write a decimal number, "
                                "e.g. 0.25 or 1e-3"))
        return None
    return float(text)


def _vector(el: _Element | None, attr: str, path: str, where: str, problems: list[Problem],
            default: tuple[float, float, float]) -> tuple[float, float, float] | None:
    if el is None or attr not in el.attrs:
        return default
    line, col = el.pos(attr)
    parts = el.attrs[attr].split()
    if len(parts) != 3 or not all(_NUMBER.match(p) for p in parts):
        problems.append(Problem(path, line, col, f"{where}.{attr}",
                                f"{el.attrs[attr]!r} is not three numbers",
                                f"write {attr}=\"x y z\", e.g. {attr}=\"0 0 1\""))
        return None
    x, y, z = parts
    return float(x), float(y), float(z)


def urdf_nodes(text: str, path: str, *, mimic: str = "reject",
               name: str | None = None) -> Node:
    """Parse URDF ``text`` into the node tree of a description (with URDF positions)."""
    if mimic not in MIMIC_MODES:
        raise ValueError(f"mimic must be one of {MIMIC_MODES}")
    check_xml(text, path)
    robot = _read_subset(text, path)

    def node(value: Any, pos: tuple[int, int]) -> Node:
        return Node(value, pos[0], pos[1])

    def mapping(d: dict[str, Node], pos: tuple[int, int]) -> Node:
        return Node(d, pos[0], pos[1], {k: (v.line, v.col) for k, v in d.items()})

    def vec(values: Any, pos: tuple[int, int]) -> Node:
        return node([node(_num(v), pos) for v in values], pos)

    problems: list[Problem] = []
    link_els = [c for c in robot.children if c.tag == "link"]
    joint_els = [c for c in robot.children if c.tag == "joint"]
    for el in link_els + joint_els:
        if "name" not in el.attrs:
            problems.append(Problem(path, el.line, el.col, f"<{el.tag}>",
                                    f"a <{el.tag}> without a name",
                                    f"write <{el.tag} name=\"...\">"))
    if problems:
        raise DescriptionError(problems)
    if not joint_els:
        raise _problem(path, robot.line, "(urdf)", "the URDF has no <joint>: there is nothing "
                       "to actuate", "computed-torque control needs at least one revolute or "
                       "prismatic joint", robot.col)
    child_links = {c.attrs["link"] for j in joint_els if (c := j.first("child")) is not None
                   and "link" in c.attrs}
    roots = [lk.attrs["name"] for lk in link_els if lk.attrs["name"] not in child_links]
    world_root = roots == [WORLD]
    links = []
    for lk in link_els:
        lname = lk.attrs["name"]
        where = f"link {lname!r}"
        npos = lk.pos("name")
        inertial = lk.first("inertial")
        mass_el = inertial.first("mass") if inertial is not None else None
        if lname == WORLD and world_root:
            if mass_el is not None and _number(mass_el, "value", path, where, [], 0.0):
                problems.append(Problem(path, lk.line, lk.col, where,
                                        "the world link carries mass", "remove its <inertial>"))
            continue
        d: dict[str, Node] = {"name": node(lname, npos)}
        if inertial is None:
            d["mass"] = node("0.0", lk.pos())
        elif mass_el is None:
            problems.append(Problem(path, inertial.line, inertial.col, where,
                                    "<inertial> has no <mass>", "write <mass value=\"...\"/> "
                                    "in it, or remove the <inertial> for a massless frame"))
            continue
        else:
            origin = inertial.first("origin")
            xyz = _vector(origin, "xyz", path, where + ".inertial.origin", problems, (0, 0, 0))
            rpy = _vector(origin, "rpy", path, where + ".inertial.origin", problems, (0, 0, 0))
            mass = _number(mass_el, "value", path, where + ".mass", problems)
            i = inertial.first("inertia")
            keys = {"ixx": (0, 0), "iyy": (1, 1), "izz": (2, 2), "ixy": (0, 1), "ixz": (0, 2),
                    "iyz": (1, 2)}
            values = {k: (_number(i, k, path, where + ".inertia", problems) if i is not None
                          else 0.0) for k in keys}
            if xyz is None or rpy is None or mass is None or None in values.values():
                continue
            inertia0 = np.zeros((3, 3))
            for k, (a, b) in keys.items():
                inertia0[a, b] = inertia0[b, a] = values[k]
            roll, pitch, yaw = rpy
            R = rpy_matrix((float(roll), float(pitch), float(yaw)))
            inertia = matmul(matmul(R, inertia0), R.T) if any(rpy) else inertia0
            ipos = i.pos() if i is not None else inertial.pos()
            d["mass"] = node(_num(mass), mass_el.pos("value"))
            d["com"] = vec(xyz, origin.pos("xyz") if origin is not None else inertial.pos())
            d["inertia"] = mapping({k: node(_num(inertia[a, b]), i.pos(k) if i is not None and
                                             not any(rpy) else ipos)
                                    for k, (a, b) in keys.items()}, ipos)
        links.append(mapping(d, lk.pos()))

    joints = []
    for j in joint_els:
        jname = j.attrs["name"]
        pos = j.pos()
        where = f"joint {jname!r}"
        jtype_urdf = j.attrs.get("type")
        if jtype_urdf not in JOINT_TYPES:
            got = f"type {jtype_urdf!r}" if jtype_urdf is not None else "no type"
            problems.append(Problem(path, *j.pos("type"), where + ".type",
                                    f"{got}: a URDF joint is one of {', '.join(JOINT_TYPES)}",
                                    "write e.g. type=\"revolute\""))
            continue
        if jtype_urdf in ("floating", "planar"):
            problems.append(Problem(path, *pos, where,
                                    f"a {jtype_urdf} joint is not actuated; computed-torque "
                                    "control needs every joint actuated (fixed base, revolute "
                                    "or prismatic joints)", "remove it, or make it fixed"))
            continue
        mimic_el = j.first("mimic")
        if mimic_el is not None and jtype_urdf == "fixed":
            # A fixed joint has no coordinate to couple: the tag is a leftover (a gripper
            # made rigid) and is ignored, as urdfdom and Pinocchio do.
            warnings.warn(f"{path}:{mimic_el.line}:{mimic_el.col}: {where}.mimic: a fixed "
                          f"joint's <mimic> (of joint {mimic_el.attrs.get('joint', '?')!r}) "
                          "has no effect; ignored", IgnoredWarning, stacklevel=2)
            mimic_el = None
        if mimic_el is not None and mimic == "reject":
            problems.append(Problem(path, *pos, where,
                                    f"mimics joint {mimic_el.attrs.get('joint', '?')!r}: "
                                    "computed-torque control needs every joint actuated "
                                    "independently", "remove the <mimic>, or pass --mimic "
                                    "independent to treat it as its own actuated joint"))
            continue
        parent, child = j.first("parent"), j.first("child")
        missing = [t for t, e in (("parent", parent), ("child", child))
                   if e is None or "link" not in e.attrs]
        if missing:
            problems.append(Problem(path, *pos, where,
                                    f"no <{missing[0]} link=\"...\"/>",
                                    "write <parent link=\"...\"/> and <child link=\"...\"/>"))
            continue
        assert parent is not None and child is not None
        jtype = "revolute" if jtype_urdf == "continuous" else jtype_urdf
        pname = parent.attrs["link"]
        d = {"name": node(jname, j.pos("name")), "type": node(jtype, j.pos("type")),
             "parent": node(WORLD if (pname == WORLD and world_root) else pname,
                            parent.pos("link")),
             "child": node(child.attrs["link"], child.pos("link"))}
        before = len(problems)  # report every problem of the joint, then skip it
        origin = j.first("origin")
        if origin is not None:
            xyz = _vector(origin, "xyz", path, where + ".origin", problems, (0, 0, 0))
            rpy = _vector(origin, "rpy", path, where + ".origin", problems, (0, 0, 0))
            d["origin"] = mapping({"xyz": vec(xyz or (0, 0, 0), origin.pos("xyz")),
                                   "rpy": vec(rpy or (0, 0, 0), origin.pos("rpy"))}, origin.pos())
        if jtype != "fixed":
            axis_el = j.first("axis")
            axis = _vector(axis_el, "xyz", path, where + ".axis", problems, (1.0, 0.0, 0.0))
            axis_pos = axis_el.pos("xyz") if axis_el is not None else pos
            d["axis"] = vec(axis or (1.0, 0.0, 0.0), axis_pos)
            dyn = j.first("dynamics")
            if dyn is not None:
                damping = _number(dyn, "damping", path, where + ".dynamics", problems, 0.0)
                friction = _number(dyn, "friction", path, where + ".dynamics", problems, 0.0)
                d["friction"] = mapping(
                    {"viscous": node(_num(damping or 0.0), dyn.pos("damping")),
                     "coulomb": node(_num(friction or 0.0), dyn.pos("friction"))}, dyn.pos())
            lim = j.first("limit")
            if lim is not None:
                numbers = {k: _number(lim, k, path, where + ".limit", problems, math.nan)
                           for k in ("effort", "velocity", "lower", "upper")}
                bounds = {k: v for k, v in numbers.items() if v is not None}
                if len(bounds) < len(numbers):  # a bad number: reported; use none of them
                    bounds = dict.fromkeys(numbers, math.nan)
                ld: dict[str, Node] = {}
                for k in ("effort", "velocity"):
                    if bounds[k] > 0:  # NaN (absent) compares False
                        ld[k] = node(_num(bounds[k]), lim.pos(k))
                lower = bounds["lower"] if not math.isnan(bounds["lower"]) else 0.0
                upper = bounds["upper"] if not math.isnan(bounds["upper"]) else 0.0
                if jtype_urdf != "continuous" and lower < upper:
                    ld["lower"] = node(_num(lower), lim.pos("lower"))
                    ld["upper"] = node(_num(upper), lim.pos("upper"))
                if ld:
                    d["limits"] = mapping(ld, lim.pos())
        if len(problems) == before:
            joints.append(mapping(d, pos))
    if problems:
        raise DescriptionError(problems)
    top = {"name": node(name or _c_identifier(robot.attrs.get("name") or "robot"), robot.pos()),
           "links": node(links, robot.pos()), "joints": node(joints, robot.pos())}
    return mapping(top, robot.pos())


def load_urdf(path: str | os.PathLike[str], *, strict: bool = False, mimic: str = "reject",
              name: str | None = None, merge: Any = None) -> RobotDescription:
    """Read a URDF file into a validated :class:`RobotDescription`; ``merge`` (from
    :func:`ctcgen.description.overlay.overlay_merger`) changes the node tree first, and its problems
    are reported with the description's."""
    text, shown = read_text(path)
    return urdf_description(text, shown, strict=strict, mimic=mimic, name=name, merge=merge)


def urdf_description(text: str, shown: str, *, strict: bool = False, mimic: str = "reject",
                     name: str | None = None, merge: Any = None) -> RobotDescription:
    """:func:`load_urdf` of URDF ``text``; ``shown`` names it in messages. What the
    reader skipped is in the description's ``ignored`` (:func:`ignored_elements`)."""
    text_in = text
    root = urdf_nodes(text, shown, mimic=mimic, name=name)
    reader = FieldReader(shown)
    if merge is not None:
        reader.problems += merge(root)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            desc = describe_nodes(reader, root, shown, strict)
    except DescriptionError as exc:
        raise DescriptionError([_urdf_field(p, root) for p in exc.problems]) from None
    for w in caught:
        text = re.sub(r": (links|joints)\[(\d+)\]", lambda m: ": " + _element(root, m),
                      str(w.message))
        warnings.warn(text, w.category, stacklevel=2)
    return dataclasses.replace(desc, ignored=ignored_elements(text_in))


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
    they are written as comments, the controller's settling times and threshold after
    the header)."""
    robot = ET.Element("robot", name=desc.name)
    robot.append(ET.Comment(f" generated by ctcgen from {desc.source} "))
    c = desc.controller  # --settling-time and an overlay's controller included
    robot.append(ET.Comment(
        f" controller (not part of URDF; give it back in an overlay): settling_time "
        f"[{', '.join(map(_num, c.settling_time))}] s, threshold {_num(c.threshold)} "))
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
        ET.SubElement(joint, "limit", limit)
        if j.armature:
            joint.append(ET.Comment(f" armature {_num(j.armature)} (not part of URDF) "))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"


__all__ = ["MAX_FILE_BYTES", "MIMIC_MODES", "load_urdf", "to_urdf", "urdf_nodes"]
