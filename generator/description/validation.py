"""Every rule of the robot description: a :class:`Node` tree -> :class:`RobotDescription`.

YAML files (:mod:`ctcgen.description.yaml_format`) and URDFs (:mod:`ctcgen.description.urdf`) both
arrive here
as node trees with their file positions, so each rule is written once and every
problem points into the file it came from. :func:`describe_nodes` reports all
problems at once, sorted by the caller; warnings become :class:`InertiaWarning`.
"""
from __future__ import annotations

import difflib
import keyword
import math
import re
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, TypeVar

import numpy as np

from ..core.errors import DescriptionError
from ..core.settling import settling_constant
from ..core.spatial import snap_angle, snap_component
from .nodes import FieldReader, Node, number_problem
from .robot import (
    JOINT_TYPES,
    WORLD,
    Controller,
    InertiaWarning,
    Joint,
    JointUncertainty,
    Link,
    LinkUncertainty,
    Payload,
    RobotDescription,
    Snapped,
    Uncertainty,
    c_name,
)

T = TypeVar("T")

_C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Link and joint names: any printable text (dots, dashes, spaces, "/", non-ASCII letters)
# without control characters or surrounding space, at most 200 characters. They reach C
# only through c_name(), which is checked for collisions.
_BAD_CHARS = "\\x00-\\x1f\\x7f-\\x9f\\u2028\\u2029"
_SAFE_NAME = re.compile(rf"^[^\s{_BAD_CHARS}](?:[^{_BAD_CHARS}]{{0,198}}[^\s{_BAD_CHARS}])?$")
_NAME_RULE = "use printable characters without leading or trailing space, at most 200"


_C_RESERVED = set(keyword.kwlist) | {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "enum",
    "extern", "float", "goto", "int", "long", "register", "short", "signed", "sizeof", "static",
    "struct", "switch", "typedef", "union", "unsigned", "void", "volatile", "inline", "restrict",
}
#: Robot names that would shadow something when used as a file or folder name. The
#: compiler finds NAME.h through -I, so a header named like a standard or POSIX one hides
#: it from every <...> include (C11, POSIX and the headers glibc and Python.h pull in).
C_HEADERS = frozenset([
    "assert", "complex", "ctype", "errno", "fenv", "float", "inttypes", "iso646", "limits",
    "locale", "math", "setjmp", "signal", "stdalign", "stdarg", "stdatomic", "stdbool",
    "stddef", "stdint", "stdio", "stdlib", "stdnoreturn", "string", "tgmath", "threads", "time",
    "uchar", "wchar", "wctype", "aio", "alloca", "cpio", "dirent", "dlfcn", "endian", "fcntl",
    "features", "fnmatch", "ftw", "getopt", "glob", "grp", "iconv", "langinfo", "libgen",
    "malloc", "memory", "monetary", "mqueue", "ndbm", "netdb", "nl_types", "poll", "pthread",
    "pwd", "regex", "sched", "search", "semaphore", "spawn", "strings", "stropts", "syslog",
    "tar", "termios", "unistd", "utime", "utmpx", "wordexp", "crypt", "error", "execinfo",
    "ieee754", "link", "mntent", "pty", "sgtty", "shadow", "stdc", "ttyent", "values", "xlocale"
])
#: ... and a package folder named like a module hides it when generated/ is on sys.path:
#: the standard library, ctcgen itself and its dependencies (lower case: file systems
#: may ignore case).
PYTHON_MODULES = frozenset({m.lower() for m in getattr(__import__("sys"), "stdlib_module_names",
                                                       ())} | {
    "ctcgen", "numpy", "sympy", "casadi", "cffi", "setuptools", "jinja2", "yaml", "tqdm",
    "urdf_parser_py", "defusedxml", "matplotlib", "pytest", "hypothesis", "scipy", "mujoco",
    "pinocchio", "example_robot_data", "mpmath", "markupsafe", "pycparser", "pip", "lxml",
    "pkg_resources", "distutils", "_cffi_backend", "typing_extensions"})


def describe_nodes(reader: FieldReader, root: Node, path: str, strict: bool) -> RobotDescription:
    """Validate a node tree (from YAML or URDF) into a description; every problem is
    raised at once, warnings are issued as :class:`InertiaWarning`."""
    desc = _build(reader, root, path, strict)
    if reader.problems or desc is None:
        raise DescriptionError(reader.problems)
    for message in reader.warnings:
        warnings.warn(message, InertiaWarning, stacklevel=3)
    return desc


def _build(r: FieldReader, root: Node, path: str, strict: bool) -> RobotDescription | None:
    top = {"name": True, "gravity": False, "links": True, "joints": True, "controller": False,
           "uncertainty": False}
    if not r.mapping(root, "", top, "name: pendulum"):
        return None
    doc: dict[str, Node] = root.value

    name = None
    if "name" in doc:
        name = r.name(doc["name"], "name", _C_IDENT,
                      "use letters, digits and _ (a C identifier), e.g. name: my_arm")
        problem = robot_name_problem(name) if name is not None else None
        if name is not None and problem is not None:
            r.error(doc["name"], "name", problem,
                    f"choose another robot name, e.g. name: {name.strip('_') or 'robot'}_arm "
                    "(for a URDF: in an --overlay)")
            name = None

    gravity = (0.0, 0.0, -9.81)
    if "gravity" in doc:
        gravity = r.vector(doc["gravity"], "gravity", "[0, 0, -9.81]") or gravity

    links = _links(r, doc.get("links"), strict)
    joints_raw = _joints(r, doc.get("joints"))
    tree = _tree(r, root, links, joints_raw) \
        if links is not None and joints_raw is not None else None
    # The controller and the uncertainty are checked even when the rest has problems
    # (every problem at once), with the actuated joints as far as they can be told.
    actuated = [rj.joint.name for rj in joints_raw if rj.joint.type != "fixed"] \
        if joints_raw is not None else _actuated_names(doc.get("joints"))
    controller = _controller(r, doc.get("controller"),
                             len(actuated) if actuated is not None else None)
    uncertainty = None
    if "uncertainty" in doc and links is not None and actuated is not None:
        uncertainty = _uncertainty(r, doc["uncertainty"], root.key_pos["uncertainty"], links,
                                   actuated)
    if name is None or links is None or joints_raw is None or tree is None or \
            controller is None or ("uncertainty" in doc and uncertainty is None):
        return None
    ordered, root_name = tree
    desc = RobotDescription(name=name, source=path, gravity=gravity, links=tuple(links),
                            joints=tuple(ordered), controller=controller, root=root_name,
                            uncertainty=uncertainty,
                            snapped=tuple(sorted(r.snapped, key=lambda s: (s.line, s.col))))
    _check_inertia_carried(r, desc, joints_raw)
    return desc


def robot_name_problem(name: str) -> str | None:
    """Why ``name`` (a C identifier) cannot name a robot, or None.

    The name prefixes every C symbol and names the generated files (NAME.h, NAME.c)
    and the Python package folder, so it must not collide with C or Python names.
    """
    if name in _C_RESERVED or name.lower() in _C_RESERVED:
        return f"{name!r} is a reserved word in C or Python"
    if name.startswith("_"):
        return (f"{name!r} starts with _ (C reserves such names for the compiler and the "
                "standard library)")
    if name.lower() in C_HEADERS:
        return (f"{name!r} is the name of a standard C header: the generated {name}.h would "
                f"hide <{name.lower()}.h> from the compiler")
    if name.lower() in PYTHON_MODULES:
        return (f"{name!r} is the name of a Python module: the generated package {name}/ "
                f"would hide it when its folder is on sys.path")
    return None


def _read_list(r: FieldReader, node: Node | None, section: str, keys: dict[str, bool],
               example: str, item_example: str,
               read: Callable[[str, Node], T | None]) -> list[T] | None:
    """``read(place, entry)`` of every entry of the non-empty list ``section`` that is a
    mapping with ``keys``; None (every problem reported) if any entry is not, or reads as
    None, or the section is not such a list."""
    if node is None:
        return None
    if not isinstance(node.value, list) or not node.value:
        r.error(node, section, f"expected a non-empty list of {section}",
                f"write e.g. {example}")
        return None
    out: list[T] = []
    ok = True
    for i, item in enumerate(node.value):
        where = f"{section}[{i}]"
        value = read(where, item) if r.mapping(item, where, keys, item_example) else None
        if value is None:
            ok = False
        else:
            out.append(value)
    return out if ok else None


def _unique_name(r: FieldReader, d: dict[str, Node], where: str, kind: str,
                 seen: dict[str, Node]) -> str | None:
    """The entry's ``name``, valid and unique among the ``kind``s in ``seen`` (which it
    joins), or None (reported). A link may not be called world; two joints may not
    share a C form (``c_name``: their C comments and names would collide)."""
    if "name" not in d:
        return None
    name = r.name(d["name"], f"{where}.name", _SAFE_NAME, _NAME_RULE)
    if name is None:
        return None
    ident = "\0" + c_name(name)  # C forms share ``seen`` behind a NUL (not in names)
    if kind == "link" and name == WORLD:
        r.error(d["name"], f"{where}.name", "'world' is reserved for the fixed frame",
                "rename the link")
    elif kind == "joint" and name not in seen and ident in seen:
        other = seen[ident]
        r.error(d["name"], f"{where}.name",
                f"joint {name!r} and joint {other.value!r} (line {other.line}) are both "
                f"{c_name(name)!r} in the generated C", "rename one of them")
    elif name in seen:
        r.error(d["name"], f"{where}.name",
                f"duplicate {kind} name {name!r} (first at line {seen[name].line})",
                f"give every {kind} a unique name")
    else:
        seen[name] = d["name"]
        if kind == "joint":
            seen[ident] = d["name"]
        return name
    return None


def _links(r: FieldReader, node: Node | None, strict: bool) -> list[Link] | None:
    seen: dict[str, Node] = {}

    def read(where: str, item: Node) -> Link | None:
        d = item.value
        name = _unique_name(r, d, where, "link", seen)
        mass = r.number(d["mass"], f"{where}.mass", minimum=0.0, example="1.0") \
            if "mass" in d else None
        com: tuple[float, ...] | None = (0.0, 0.0, 0.0)
        if "com" in d:
            com = r.vector(d["com"], f"{where}.com", "[0, 0, -0.5]")
        inertia = _inertia(r, d.get("inertia"), f"{where}.inertia")
        if name is None or mass is None or com is None or inertia is None:
            return None
        link = Link(name, mass, com, inertia, item.line)  # type: ignore[arg-type]
        return link if _check_link_inertia(r, item, where, link, strict) else None

    return _read_list(r, node, "links", {"name": True, "mass": True, "com": False,
                                         "inertia": False},
                      "links: [{name: rod, mass: 1.0}]", "{name: rod, mass: 1.0}", read)


def _inertia(r: FieldReader, node: Node | None, where: str) -> tuple[float, ...] | None:
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    if node is None:
        return (0.0,) * 6
    if not r.mapping(node, where, dict.fromkeys(names, False), "{ixx: 0.01, iyy: 0.01, izz: 0.01}"):
        return None
    values = []
    for k in names:
        if k in node.value:
            v = r.number(node.value[k], f"{where}.{k}", example="0.01")
            if v is None:
                return None
            values.append(v)
        else:
            values.append(0.0)
    return tuple(values)


#: Roundoff allowed in the principal moments, relative to the largest one (and at least
#: this much in kg m^2): a rigid body's tensor written to a few digits stays accepted.
INERTIA_TOLERANCE = 1e-12


@dataclass(frozen=True)
class InertiaProblem:
    """What :func:`check_inertia` found: the value at fault (``key``: "mass" or
    "inertia"), the problem and its fix; ``consistency``: the tensor is positive
    semi-definite but breaks a triangle inequality (a link's: a warning unless --strict;
    a payload's: refused)."""

    key: str
    problem: str
    fix: str
    consistency: bool = False


def check_inertia(mass: float, inertia: tuple[float, ...] | np.ndarray, noun: str,
                  name: str | None = None) -> InertiaProblem | None:
    """The first rule a rigid body's finite ``mass`` >= 0 and ``inertia`` (ixx, iyy, izz,
    ixy, ixz, iyz about its centre of mass) break, or None: zero mass
    carries zero inertia, the tensor is positive semi-definite, and its principal
    moments satisfy I1 + I2 >= I3 (each within :data:`INERTIA_TOLERANCE`). ``noun``
    ("link", "payload") and ``name`` word the messages. The rule of the description's
    links and payloads and of ``Kernel.add_payload``."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if mass == 0.0 and np.any(tensor != 0.0):
        return InertiaProblem("mass", f"a {noun} with zero mass must have zero inertia "
                              "(massless frame)", f"give the {noun} its mass, or remove its "
                              "inertia")
    eig = np.linalg.eigvalsh(tensor)
    tol = INERTIA_TOLERANCE * max(1.0, float(np.max(np.abs(eig))))
    if eig[0] < -tol:
        return InertiaProblem("inertia", f"inertia is not positive semi-definite (principal "
                              f"moments {_fmt(eig)})",
                              "check the signs of ixy, ixz, iyz and the diagonal")
    for a, b, c in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
        if eig[a] + eig[b] < eig[c] - tol:
            who = f"{noun} {name!r}" if name is not None else noun
            return InertiaProblem("inertia", f"{who}: principal moments {_fmt(eig)} break the "
                                  f"triangle inequality I{a + 1} + I{b + 1} >= I{c + 1}",
                                  "fix the inertia data (no rigid body has these moments)",
                                  consistency=True)
    return None


def payload_problem(mass: float, com: tuple[float, ...] | np.ndarray,
                    inertia: tuple[float, ...] | np.ndarray) -> str | None:
    """Why a payload (``mass`` [kg], ``com`` (3,), ``inertia`` (6,) ixx iyy izz ixy ixz iyz
    about its centre of mass) is not a rigid body that can be added to a link, as
    ``FIELD: problem; fix``, or None: the rules of the description's numbers
    (finite, mass >= 0) and of :func:`check_inertia`, the triangle inequality included
    (``Kernel.add_payload``; the C ``NAME_params_add_payload`` applies the same rules
    within a tolerance at least as wide)."""
    values: list[tuple[str, float, float | None, str]] = [("mass", float(mass), 0.0, "1.0")]
    values += [(f"com[{i}]", float(v), None, "0.0") for i, v in enumerate(com)]
    values += [(f"inertia[{i}]", float(v), None, "0.01") for i, v in enumerate(inertia)]
    for field, value, minimum, example in values:
        found = number_problem(value, repr(value), minimum=minimum, example=example)
        if found is not None:
            return f"{field}: {found[0]}; {found[1]}"
    inertia_found = check_inertia(float(mass), inertia, "payload")
    if inertia_found is not None:
        return f"{inertia_found.key}: {inertia_found.problem}; {inertia_found.fix}"
    return None


def _check_link_inertia(r: FieldReader, item: Node, where: str, link: Link, strict: bool) -> bool:
    node = item.value.get("inertia", item)
    found = check_inertia(link.mass, link.inertia, "link", link.name)
    if found is None:
        return True
    if not found.consistency:
        r.error(item.value["mass"] if found.key == "mass" else node, f"{where}.{found.key}",
                found.problem, found.fix)
        return False
    if strict:
        r.error(node, f"{where}.inertia", found.problem + " (--strict)",
                "fix the inertia data, or build without --strict")
        return False
    r.warnings.append(f"{r.path}:{node.line}:{node.col}: {where}.inertia: {found.problem}; "
                      "the data is not physically consistent")
    return True


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


@dataclass
class _RawJoint:
    joint: Joint
    node: Node


def _joints(r: FieldReader, node: Node | None) -> list[_RawJoint] | None:
    seen: dict[str, Node] = {}

    def read(where: str, item: Node) -> _RawJoint | None:
        j = _joint(r, item, where, seen)
        return None if j is None else _RawJoint(j, item)

    keys = {"name": True, "type": True, "parent": True, "child": True, "origin": False,
            "axis": False, "friction": False, "armature": False, "limits": False}
    return _read_list(r, node, "joints", keys,
                      "joints: [{name: hinge, type: revolute, parent: world, child: rod, "
                      "axis: [0, 1, 0]}]", "{name: hinge, type: revolute, parent: world, ...}",
                      read)


def _joint(r: FieldReader, item: Node, where: str, seen: dict[str, Node]) -> Joint | None:
    d = item.value
    ok = True
    name = _unique_name(r, d, where, "joint", seen)
    jtype = None
    if "type" in d:
        t = d["type"]
        if isinstance(t.value, str) and t.value in JOINT_TYPES:
            jtype = t.value
        else:
            shown = t.value if isinstance(t.value, str) else t.kind
            close = difflib.get_close_matches(str(shown), JOINT_TYPES, n=1)
            extra = " (floating, planar and continuous-base joints are not actuated joints)" \
                if shown in ("floating", "planar") else ""
            r.error(t, f"{where}.type", f"unknown joint type {shown!r}{extra}",
                    f"did you mean {close[0]!r}?" if close else
                    "write revolute, prismatic or fixed")
    parent = r.name(d["parent"], f"{where}.parent", _SAFE_NAME, "name a link or world") \
        if "parent" in d else None
    child = r.name(d["child"], f"{where}.child", _SAFE_NAME, "name a link") \
        if "child" in d else None

    xyz: tuple[float, ...] | None = (0.0, 0.0, 0.0)
    rpy: tuple[float, ...] | None = (0.0, 0.0, 0.0)
    if "origin" in d:
        o = d["origin"]
        if r.mapping(o, f"{where}.origin", {"xyz": False, "rpy": False},
                     "{xyz: [0, 0, 0.1], rpy: [0, 0, 0]}"):
            if "xyz" in o.value:
                xyz = r.vector(o.value["xyz"], f"{where}.origin.xyz", "[0, 0, 0.1]")
            if "rpy" in o.value:
                rpy = r.vector(o.value["rpy"], f"{where}.origin.rpy", "[0, 0, pi/2]")
                if rpy is not None:
                    rpy = _snapped_angles(r, o.value["rpy"], rpy, _place(name, where))
        else:
            xyz = None

    axis: tuple[float, ...] | None = (0.0, 0.0, 1.0)
    if "axis" in d:
        axis = r.vector(d["axis"], f"{where}.axis", "[0, 0, 1]")
        if axis is not None:
            norm = math.sqrt(sum(a * a for a in axis))
            if norm >= 1e-12 and any(snap_component(a, norm) for a in axis):
                axis = _snapped_components(r, d["axis"], axis, norm, _place(name, where))
                norm = math.sqrt(sum(a * a for a in axis))
            if norm < 1e-12:
                r.error(d["axis"], f"{where}.axis", "axis is the zero vector",
                        "write a direction, e.g. axis: [0, 0, 1]")
                axis = None
            elif abs(norm - 1.0) > 4e-16:  # already unit vectors keep their exact bits
                axis = tuple(a / norm for a in axis)
    elif jtype in ("revolute", "prismatic"):
        r.error(item, f"{where}.axis", f"a {jtype} joint needs an axis", "add axis: [0, 0, 1]")
        axis = None

    viscous = coulomb = 0.0
    if "friction" in d:
        f = d["friction"]
        if r.mapping(f, f"{where}.friction", {"viscous": False, "coulomb": False},
                     "{viscous: 0.1, coulomb: 0.05}"):
            if "viscous" in f.value:
                viscous = r.number(f.value["viscous"], f"{where}.friction.viscous",
                                   minimum=0.0, example="0.1")  # type: ignore[assignment]
            if "coulomb" in f.value:
                coulomb = r.number(f.value["coulomb"], f"{where}.friction.coulomb",
                                   minimum=0.0, example="0.05")  # type: ignore[assignment]
        else:
            ok = False
    armature = 0.0
    if "armature" in d:
        armature = r.number(d["armature"], f"{where}.armature", minimum=0.0,
                            example="0.001")  # type: ignore[assignment]

    effort, lower, upper, velocity = math.inf, -math.inf, math.inf, math.inf
    if "limits" in d:
        lim = d["limits"]
        if r.mapping(lim, f"{where}.limits",
                     {"effort": False, "lower": False, "upper": False, "velocity": False},
                     "{effort: 20, lower: -pi, upper: pi, velocity: 5}"):
            v = lim.value
            if "effort" in v:
                effort = r.number(v["effort"], f"{where}.limits.effort", minimum=0.0,
                                  strict_min=True, example="20")  # type: ignore[assignment]
            if "velocity" in v:
                velocity = r.number(v["velocity"], f"{where}.limits.velocity", minimum=0.0,
                                    strict_min=True, example="5")  # type: ignore[assignment]
            if "lower" in v:
                lower = r.number(v["lower"], f"{where}.limits.lower",
                                 example="-pi")  # type: ignore[assignment]
            if "upper" in v:
                upper = r.number(v["upper"], f"{where}.limits.upper",
                                 example="pi")  # type: ignore[assignment]
            if lower is not None and upper is not None and not lower < upper:
                r.error(v.get("upper", lim), f"{where}.limits.upper",
                        f"upper limit {upper:g} is not above lower limit {lower:g}",
                        "write lower < upper")
                ok = False
        else:
            ok = False

    values = (name, jtype, parent, child, xyz, rpy, axis, viscous, coulomb, armature, effort,
              lower, upper, velocity)
    if not ok or any(v is None for v in values):
        return None
    return Joint(name, jtype, parent, child, xyz, rpy, axis,  # type: ignore[arg-type]
                 viscous, coulomb, armature, effort, lower, upper, velocity,
                 -1, item.line)


def _place(name: str | None, where: str) -> str:
    return f"joint {name!r}" if name is not None else where


def _snapped_angles(r: FieldReader, node: Node, rpy: tuple[float, ...],
                    place: str) -> tuple[float, ...]:
    """``rpy`` with each angle within ANGLE_SNAP of a multiple of pi/2 read as that
    multiple, each one recorded in ``r.snapped``."""
    out = []
    for i, (x, item) in enumerate(zip(rpy, node.value, strict=True)):
        found = snap_angle(x)
        if found is not None:
            r.snapped.append(Snapped(f"{place}.origin.rpy[{i}]", x, found[0], found[1],
                                     item.line, item.col, item.path))
        out.append(x if found is None else found[0])
    return tuple(out)


def _snapped_components(r: FieldReader, node: Node, axis: tuple[float, ...], norm: float,
                        place: str) -> tuple[float, ...]:
    """``axis`` with each component within ANGLE_SNAP (of its length) of 0 read as 0,
    each one recorded in ``r.snapped``."""
    out = []
    for i, (x, item) in enumerate(zip(axis, node.value, strict=True)):
        snapped = snap_component(x, norm)
        if snapped:
            r.snapped.append(Snapped(f"{place}.axis[{i}]", x, 0.0, "0", item.line, item.col,
                                     item.path))
        out.append(0.0 if snapped else x)
    return tuple(out)


def _tree(r: FieldReader, root: Node, links: list[Link],
          raw: list[_RawJoint]) -> tuple[list[Joint], str] | None:
    """Check that links and joints form one tree; return joints in tree order."""
    link_names = [lk.name for lk in links]
    known = set(link_names)
    ok = True
    parent_joint: dict[str, _RawJoint] = {}
    for rj in raw:
        j, d = rj.joint, rj.node.value
        if j.parent != WORLD and j.parent not in known:
            close = difflib.get_close_matches(j.parent, [*link_names, WORLD], n=1)
            r.error(d["parent"], f"{_where(rj, raw)}.parent", f"unknown link {j.parent!r}",
                    f"did you mean {close[0]!r}?" if close else "name a link or world")
            ok = False
        if j.child not in known:
            close = difflib.get_close_matches(j.child, link_names, n=1)
            problem = "world cannot be a child" if j.child == WORLD else f"unknown link {j.child!r}"
            r.error(d["child"], f"{_where(rj, raw)}.child", problem,
                    f"did you mean {close[0]!r}?" if close else "name a link")
            ok = False
            continue
        if j.child == j.parent:
            r.error(d["child"], f"{_where(rj, raw)}.child",
                    "a joint cannot connect a link to itself", "name two different links")
            ok = False
            continue
        if j.child in parent_joint:
            first = parent_joint[j.child]
            r.error(d["child"], f"{_where(rj, raw)}.child",
                    f"link {j.child!r} already has parent joint {first.joint.name!r} "
                    f"(line {first.node.line}); a tree gives each link one parent",
                    "attach the link by one joint only")
            ok = False
            continue
        parent_joint[j.child] = rj
    if not ok:
        return None

    roots = [n for n in link_names if n not in parent_joint]
    uses_world = any(rj.joint.parent == WORLD for rj in raw)
    link_items = dict(zip(link_names, enumerate(root.value["links"].value)))
    if len(roots) + (1 if uses_world else 0) > 1:
        base = "world" if uses_world else repr(roots[0])
        for extra in roots[(0 if uses_world else 1):]:
            i, item = link_items[extra]
            r.error(item, f"links[{i}]",
                    f"link {extra!r} has no parent joint, so the tree has two roots "
                    f"({base} and {extra!r})",
                    f"attach {extra!r} with a joint, e.g. a fixed joint from {base}")
        return None
    if not roots and not uses_world:
        first = raw[0]
        r.error(first.node, "joints", "the joints form a cycle: every link has a parent",
                "make one joint's parent world")
        return None
    root_name = WORLD if uses_world else roots[0]

    # Depth-first order from the root, siblings in file order.
    children: dict[str, list[_RawJoint]] = {}
    for rj in raw:
        children.setdefault(rj.joint.parent, []).append(rj)
    ordered: list[Joint] = []
    stack = list(reversed(children.get(root_name, [])))
    visited: set[str] = set()
    while stack:
        rj = stack.pop()
        visited.add(rj.joint.child)
        ordered.append(rj.joint)
        stack.extend(reversed(children.get(rj.joint.child, [])))
    unreached = [rj for rj in raw if rj.joint.child not in visited]
    if unreached:
        for rj in unreached:
            r.error(rj.node, _where(rj, raw),
                    f"joint {rj.joint.name!r} is not connected to {root_name} "
                    "(its links form a cycle)", "break the cycle; a link has one parent joint")
        return None
    index = 0
    numbered: list[Joint] = []
    for j in ordered:
        if j.type == "fixed":
            numbered.append(_replace(j, index=-1))
        else:
            numbered.append(_replace(j, index=index))
            index += 1
    if index == 0:
        r.error(root.value["joints"], "joints",
                "no revolute or prismatic joint: nothing to control", "add an actuated joint")
        return None
    return numbered, root_name


def _where(rj: _RawJoint, raw: list[_RawJoint]) -> str:
    return f"joints[{raw.index(rj)}]"


def _replace(j: Joint, **changes: Any) -> Joint:
    data = {**asdict(j), **changes}
    return Joint(**data)


def _actuated_names(node: Node | None) -> list[str] | None:
    """The names of the joints that are not fixed, read from the raw ``joints`` list
    (some of whose entries have problems), or None when an entry's name or type cannot
    be read."""
    if node is None or not isinstance(node.value, list):
        return None
    names = []
    for item in node.value:
        d = item.value if isinstance(item.value, dict) else {}
        name, jtype = d.get("name"), d.get("type")
        if name is None or jtype is None or not isinstance(name.value, str) or \
                jtype.value not in JOINT_TYPES:
            return None
        if jtype.value != "fixed":
            names.append(name.value)
    return names


def _controller(r: FieldReader, node: Node | None, nq: int | None) -> Controller | None:
    """``controller:``; ``nq`` None when the number of actuated joints is not known (the
    joints have problems): a list of settling times is then checked value by value."""
    if node is None:
        return Controller((1.0,) * nq, 0.02) if nq is not None else None
    if not r.mapping(node, "controller", {"settling_time": False, "threshold": False},
                     "{settling_time: 1.0, threshold: 0.02}"):
        return None
    d = node.value
    t_s: tuple[float, ...] | None = (1.0,) * (nq or 1)
    if "settling_time" in d:
        ts = d["settling_time"]
        if isinstance(ts.value, list):
            if nq is not None and len(ts.value) != nq:
                r.error(ts, "controller.settling_time",
                        f"expected one value or {nq} (one per actuated joint), got {len(ts.value)}",
                        f"write settling_time: 1.0 or a list of {nq} values")
                t_s = None
            else:
                values = [r.number(v, f"controller.settling_time[{i}]", minimum=0.0,
                                   strict_min=True, example="1.0") for i, v in enumerate(ts.value)]
                t_s = None if any(v is None for v in values) else \
                    tuple(v for v in values if v is not None)
        else:
            v = r.number(ts, "controller.settling_time", minimum=0.0, strict_min=True,
                         example="1.0")
            t_s = None if v is None else (v,) * (nq or 1)
    threshold: float | None = 0.02
    if "threshold" in d:
        threshold = r.number(d["threshold"], "controller.threshold", minimum=0.0,
                             strict_min=True, example="0.02")
        if threshold is not None and threshold >= 1.0:
            r.error(d["threshold"], "controller.threshold",
                    f"must be below 1 (a fraction of the initial error), got {threshold:g}",
                    "write e.g. threshold: 0.02 for 2 %")
            threshold = None
    if t_s is None or threshold is None:
        return None
    if not _gains_finite(r, d.get("settling_time"), t_s, threshold) or nq is None:
        return None
    return Controller(t_s, threshold)


#: Largest gain kp = (P / t_s)^2 the kernels can hold: float's largest finite value, so
#: the same settling times are accepted for double and float builds.
MAX_GAIN = float(np.finfo(np.float32).max)


def _gains_finite(r: FieldReader, node: Node | None, t_s: tuple[float, ...],
                  threshold: float) -> bool:
    """Refuse settling times so small that kp = (P / t_s)^2 overflows (kv = 2 P / t_s
    is then finite too): computed_torque would return inf."""
    P = settling_constant(threshold)
    t_min = P / math.sqrt(MAX_GAIN)
    ok = True
    items: list[Node] | None = node.value \
        if node is not None and isinstance(node.value, list) else None
    for i, t in enumerate(t_s):
        w0 = P / t
        if w0 * w0 <= MAX_GAIN:
            continue
        where = f"controller.settling_time[{i}]" if items is not None \
            else "controller.settling_time"
        at = items[i] if items is not None else node
        r.error(at if at is not None else (1, 1), where,
                f"settling time {t:g} s gives gains kp = (P/t_s)^2 = {w0 * w0:.3g} that are "
                "not finite in float", f"write a settling time of at least {t_min:.3g} s")
        ok = False
        if items is None:
            break
    return ok


def _check_inertia_carried(r: FieldReader, desc: RobotDescription, raw: list[_RawJoint]) -> None:
    """Each actuated joint must move something with inertia, else M is singular."""
    by_name = {lk.name: lk for lk in desc.links}
    items = {rj.joint.name: (i, rj.node) for i, rj in enumerate(raw)}
    for j in desc.actuated:
        moved = [by_name[n] for n in desc.subtree_links(j)]
        carried = sum(lk.mass + float(np.trace(lk.inertia_matrix())) for lk in moved) + j.armature
        if carried == 0.0:
            i, item = items[j.name]
            r.error(item, f"joints[{i}]",
                    f"joint {j.name!r} moves no mass or inertia, so the mass matrix is singular",
                    "give its child link mass and inertia, add armature, or make it fixed")


def _uncertainty(r: FieldReader, node: Node, pos: tuple[int, int], links: list[Link],
                 actuated: list[str]) -> Uncertainty | None:
    """``uncertainty:``, what the model may get wrong (the robust law's bound)::

        uncertainty:
          links: {forearm: {mass: 0.2}, hand: {mass: {absolute: 0.3}}}  # +-20 %, +-0.3 kg
          joints: {elbow: {viscous: 0.05, coulomb: 0.1}}                 # +- these
          payload: {link: hand, mass: 2.0, com: [0, 0, 0.05]}            # 0 to 2 kg
          boundary_layer: 0.01                                           # epsilon

    A link's mass (and its inertia with it) may be off by a fraction below 1, or by an
    absolute mass below its own; None (every problem reported) when anything is wrong.
    ``pos``: where the key is, for problems found at build time; ``actuated``: the names
    of the joints that are not fixed.
    """
    example = "{links: {forearm: {mass: 0.2}}}"
    if not r.mapping(node, "uncertainty", {"links": False, "joints": False, "payload": False,
                                           "boundary_layer": False}, example):
        return None
    d = node.value
    ok = True
    by_name = {lk.name: lk for lk in links}
    link_items: list[LinkUncertainty] = []
    if "links" in d:
        for name, where, item in _named(r, d["links"], "uncertainty.links", "link",
                                        list(by_name), {"mass": True}, "{forearm: {mass: 0.2}}",
                                        "{mass: 0.2}"):
            relative = _mass_uncertainty(r, item.value["mass"], f"{where}.mass",
                                         by_name[name].mass) if "mass" in item.value else None
            if relative is None:
                ok = False
            else:
                link_items.append(LinkUncertainty(name, relative))
        ok &= not _unread(d["links"])
    joint_items: list[JointUncertainty] = []
    if "joints" in d:
        for name, where, item in _named(r, d["joints"], "uncertainty.joints", "actuated joint",
                                        actuated, {"viscous": False, "coulomb": False},
                                        "{elbow: {viscous: 0.05}}",
                                        "{viscous: 0.05, coulomb: 0.1}"):
            values = {k: r.number(item.value[k], f"{where}.{k}", minimum=0.0, example="0.05")
                      if k in item.value else 0.0 for k in ("viscous", "coulomb")}
            if any(v is None for v in values.values()):
                ok = False
            else:
                joint_items.append(JointUncertainty(name, values["viscous"] or 0.0,
                                                    values["coulomb"] or 0.0))
        ok &= not _unread(d["joints"])
    payload = None
    if "payload" in d:
        payload = _payload(r, d["payload"], list(by_name))
        ok &= payload is not None
    boundary_layer = None
    if "boundary_layer" in d:
        boundary_layer = r.number(d["boundary_layer"], "uncertainty.boundary_layer",
                                  minimum=0.0, strict_min=True, example="0.01")
        ok &= boundary_layer is not None
    if not ok:
        return None
    return Uncertainty(tuple(link_items), tuple(joint_items), payload, boundary_layer, *pos,
                       path=node.path)


def _unread(node: Node) -> bool:
    """Whether a mapping of names was refused as a whole (not a mapping: reported)."""
    return not isinstance(node.value, dict)


def _named(r: FieldReader, node: Node, where: str, kind: str, known: list[str],
           keys: dict[str, bool], example: str, item_example: str) -> list[tuple[str, str, Node]]:
    """(name, place, mapping) of each entry of the mapping ``node`` whose name is one of
    ``known`` and whose value is a mapping with ``keys``; the others are reported."""
    if not isinstance(node.value, dict):
        r.error(node, where, f"expected a mapping of {kind} names, got a {node.kind}",
                f"write e.g. {example}")
        return []
    out = []
    for name, item in node.value.items():
        place = f"{where}.{name}"
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            r.error(node.key_pos[name], place, f"no {kind} named {name!r}",
                    f"did you mean {close[0]!r}?" if close else
                    f"write one of {', '.join(known) or '(none)'}", path=item.path)
            continue
        if r.mapping(item, place, keys, item_example) and all(
                k in item.value for k, required in keys.items() if required):
            out.append((name, place, item))
    return out


def _mass_uncertainty(r: FieldReader, node: Node, where: str, mass: float) -> float | None:
    """A link's mass uncertainty as a fraction of its mass: ``0.2`` or ``{relative: 0.2}``
    (below 1), or ``{absolute: 0.3}`` kg (below the link's mass)."""
    if isinstance(node.value, dict):
        if not r.mapping(node, where, {"relative": False, "absolute": False},
                         "{absolute: 0.3}"):
            return None
        given = [k for k in ("relative", "absolute") if k in node.value]
        if len(given) != 1:
            r.error(node, where, "give exactly one of relative and absolute",
                    "write e.g. mass: {absolute: 0.3} (kg) or mass: 0.2 (a fraction)")
            return None
        kind = given[0]
        at = node.value[kind]
        value = r.number(at, f"{where}.{kind}", minimum=0.0, example="0.3")
        if value is None:
            return None
        if kind == "absolute":
            if mass == 0.0:
                r.error(at, f"{where}.absolute", "the link has no mass to be off by a part of",
                        "describe the unknown mass as a payload: {link: ..., mass: ...}")
                return None
            if value >= mass:
                r.error(at, f"{where}.absolute", f"+-{value:g} kg is not below the link's "
                        f"mass {mass:g} kg (the true mass could be 0 or less)",
                        f"write less than {mass:g}, or describe it as a payload")
                return None
            return value / mass
        where, node = f"{where}.relative", at
    else:
        value = r.number(node, where, minimum=0.0, example="0.2")
        if value is None:
            return None
    if value >= 1.0:
        r.error(node, where, f"a fraction of the mass must be below 1, got {value:g} (the true "
                "mass could be 0 or less)", "write e.g. 0.2 for +-20 %, or mass: {absolute: "
                "KG}")
        return None
    return value


def _payload(r: FieldReader, node: Node, links: list[str]) -> Payload | None:
    """``payload: {link: hand, mass: 2.0, com: [0, 0, 0.05], inertia: {...}}``: 0 to
    ``mass`` kg on ``link``; com (link frame) and inertia (about the com) default to 0."""
    return read_payload(r, node, links, "uncertainty.payload")


def read_payload(r: FieldReader, node: Node, links: list[str], where: str) -> Payload | None:
    """A payload ``{link: hand, mass: 2.0, com: [0, 0, 0.05], inertia: {...}}`` at
    ``where`` (the uncertainty's, an overlay's ``payloads``): ``link`` one of ``links``
    (else "did you mean"), mass > 0, com (link frame) and inertia (about the com, link
    axes) default 0 and must be a rigid body's (:func:`check_inertia`); None, every
    problem in ``r``, when any is wrong."""
    if not r.mapping(node, where, {"link": True, "mass": True, "com": False,
                                   "inertia": False}, "{link: hand, mass: 2.0}"):
        return None
    d = node.value
    link = None
    if "link" in d:
        item = d["link"]
        if isinstance(item.value, str) and item.value in links:
            link = item.value
        else:
            shown = item.value if isinstance(item.value, str) else f"a {item.kind}"
            close = difflib.get_close_matches(str(shown), links, n=1)
            r.error(item, f"{where}.link", f"no link named {shown!r}" if isinstance(
                item.value, str) else f"expected a link name, got {shown}",
                f"did you mean {close[0]!r}?" if close else f"write one of {', '.join(links)}")
    mass = r.number(d["mass"], f"{where}.mass", minimum=0.0, strict_min=True,
                    example="2.0") if "mass" in d else None
    com: tuple[float, ...] | None = (0.0, 0.0, 0.0)
    if "com" in d:
        com = r.vector(d["com"], f"{where}.com", "[0, 0, 0.05]")
    inertia = _inertia(r, d.get("inertia"), f"{where}.inertia")
    if link is None or mass is None or com is None or inertia is None:
        return None
    found = check_inertia(mass, inertia, "payload")
    if found is not None:
        r.error(d.get(found.key, node), f"{where}.{found.key}", found.problem, found.fix)
        return None
    return Payload(link, mass, com, inertia)  # type: ignore[arg-type]
