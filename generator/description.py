"""Robot description: YAML file -> :class:`RobotDescription` (frozen, SI, validated).

This is the only module that reads YAML. Every later stage sees floats in SI
units, joints in tree order with their indices, and nothing else.

File format (see ``docs/description.md``)::

    name: pendulum                  # C identifier, prefixes every generated symbol
    gravity: [0, 0, -9.81]          # m/s^2, world frame (default)
    links:
      - name: rod
        mass: 1.0                   # kg
        com: [0, 0, -0.5]           # m, link frame
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.0}   # kg m^2 about the COM, link frame
    joints:
      - name: hinge
        type: revolute              # revolute | prismatic | fixed
        parent: world               # a link name or world
        child: rod
        origin: {xyz: [0, 0, 0], rpy: [0, 0, 0]}     # m, rad (URDF conventions)
        axis: [0, 1, 0]             # any non-zero vector, normalised
        friction: {viscous: 0.0, coulomb: 0.0}       # N m s/rad, N m (N s/m, N)
        armature: 0.0               # kg m^2 (kg), added to M's diagonal
        limits: {effort: 20, lower: -pi, upper: pi, velocity: 10}
    controller:
      settling_time: 1.0            # s, one value or one per joint
      threshold: 0.02               # settling band, fraction of the initial error

Numbers may be written as restricted arithmetic (``0.5*0.3**2``, ``pi/2``).
"""
from __future__ import annotations

import difflib
import hashlib
import json
import keyword
import math
import os
import re
import unicodedata
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
import yaml

from .errors import DescriptionError, Problem
from .expressions import ExpressionError, evaluate

MAX_FILE_BYTES = 4 * 1024 * 1024
MAX_NODES = 200_000
MAX_DEPTH = 64
JOINT_TYPES = ("revolute", "prismatic", "fixed")
WORLD = "world"
_C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Link and joint names: any printable text (dots, dashes, spaces, "/", non-ASCII letters)
# without control characters or surrounding space, at most 200 characters. They reach C
# only through c_name(), which is checked for collisions.
_BAD_CHARS = "\\x00-\\x1f\\x7f-\\x9f\\u2028\\u2029"
_SAFE_NAME = re.compile(rf"^[^\s{_BAD_CHARS}](?:[^{_BAD_CHARS}]{{0,198}}[^\s{_BAD_CHARS}])?$")
_NAME_RULE = "use printable characters without leading or trailing space, at most 200"


def c_name(name: str) -> str:
    """The C identifier form of a link or joint name: accents dropped (``ü`` -> ``u``),
    every other character outside ``[A-Za-z0-9_]`` -> ``_``, a leading digit prefixed
    with ``j_``. Python keeps the original names; generated C shows this form."""
    folded = "".join(ch for ch in unicodedata.normalize("NFKD", name)
                     if not unicodedata.combining(ch))
    ident = re.sub(r"[^A-Za-z0-9_]", "_", folded)
    return f"j_{ident}" if ident[0].isdigit() else ident


_C_RESERVED = set(keyword.kwlist) | {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "enum",
    "extern", "float", "goto", "int", "long", "register", "short", "signed", "sizeof", "static",
    "struct", "switch", "typedef", "union", "unsigned", "void", "volatile", "inline", "restrict",
}
#: Robot names that would shadow something when used as a file or folder name. The
#: compiler finds NAME.h through -I, so a header named like a standard or POSIX one hides
#: it from every <...> include (C11, POSIX and the headers glibc and Python.h pull in).
C_HEADERS = frozenset("""
    assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal
    stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath
    threads time uchar wchar wctype aio alloca cpio dirent dlfcn endian fcntl features
    fnmatch ftw getopt glob grp iconv langinfo libgen malloc memory monetary mqueue ndbm
    netdb nl_types poll pthread pwd regex sched search semaphore spawn strings
    stropts syslog tar termios unistd utime utmpx wordexp crypt
    error execinfo ieee754 link mntent pty sgtty shadow stdc ttyent values xlocale
    """.split())
#: ... and a package folder named like a module hides it when generated/ is on sys.path:
#: the standard library, ctcgen itself and its dependencies (lower case: file systems
#: may ignore case).
PYTHON_MODULES = frozenset({m.lower() for m in getattr(__import__("sys"), "stdlib_module_names",
                                                       ())} | {
    "ctcgen", "numpy", "sympy", "casadi", "cffi", "setuptools", "jinja2", "yaml", "tqdm",
    "urdf_parser_py", "defusedxml", "matplotlib", "pytest", "hypothesis", "scipy", "mujoco",
    "pinocchio", "example_robot_data", "mpmath", "markupsafe", "pycparser", "pip", "lxml",
    "pkg_resources", "distutils", "_cffi_backend", "typing_extensions"})
_STANDARD_TAGS = {
    "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null", "tag:yaml.org,2002:map",
    "tag:yaml.org,2002:seq",
}


class InertiaWarning(UserWarning):
    """Inertia that is positive semi-definite but breaks the triangle inequalities."""


# --------------------------------------------------------------------------- model


@dataclass(frozen=True)
class Link:
    """A rigid body. Inertia is about the centre of mass, in the link frame [kg m^2]."""

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # ixx, iyy, izz, ixy, ixz, iyz
    line: int = field(default=0, compare=False)

    def inertia_matrix(self) -> np.ndarray:
        """The 3x3 inertia tensor about the COM, link frame [kg m^2]."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class Joint:
    """A joint between ``parent`` and ``child``; ``index`` is its place in q (-1 if fixed)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]  # unit vector in the joint frame
    viscous: float
    coulomb: float
    armature: float
    effort: float  # math.inf when not given
    lower: float  # -math.inf when not given
    upper: float
    velocity: float
    index: int
    line: int = field(default=0, compare=False)

    @property
    def unit(self) -> str:
        """Unit of q for this joint."""
        return "m" if self.type == "prismatic" else "rad"

    @property
    def effort_unit(self) -> str:
        return "N" if self.type == "prismatic" else "N m"


@dataclass(frozen=True)
class Controller:
    """Computed-torque gains are derived from these at run time."""

    settling_time: tuple[float, ...]  # s, one per actuated joint
    threshold: float  # settling band as a fraction of the initial error


@dataclass(frozen=True)
class RobotDescription:
    """A validated, normalised robot description (SI units).

    ``joints`` is in tree order (depth first from the root, siblings in file
    order) and includes fixed joints; ``actuated`` are the joints of q, in order.
    """

    name: str
    source: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    controller: Controller
    root: str

    @property
    def actuated(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.type != "fixed")

    @property
    def nq(self) -> int:
        return len(self.actuated)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.actuated)

    def link(self, name: str) -> Link:
        return next(lk for lk in self.links if lk.name == name)

    def normalised(self) -> dict[str, Any]:
        """Plain-data form, independent of file layout, comments and line numbers."""
        data = asdict(self)
        data.pop("source")
        for item in data["links"] + data["joints"]:
            item.pop("line")
        return data

    @property
    def sha256(self) -> str:
        """Hash of the normalised description (not of the file bytes)."""
        text = json.dumps(self.normalised(), sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def subtree_links(self, joint: Joint) -> list[str]:
        """Names of the links moved by ``joint``."""
        children: dict[str, list[str]] = {}
        for j in self.joints:
            children.setdefault(j.parent, []).append(j.child)
        out, stack = [], [joint.child]
        while stack:
            name = stack.pop()
            out.append(name)
            stack.extend(children.get(name, []))
        return out


# --------------------------------------------------------------------------- YAML nodes


@dataclass
class Node:
    """A YAML value with the position (1-based) where it starts."""

    value: Any  # dict[str, Node] | list[Node] | str | None
    line: int
    col: int
    key_pos: dict[str, tuple[int, int]] = field(default_factory=dict)
    rejected: bool = False  # already reported while composing; no further messages about it
    path: str | None = None  # the file it comes from, when not the description's (an overlay)

    @property
    def kind(self) -> str:
        if isinstance(self.value, dict):
            return "mapping"
        if isinstance(self.value, list):
            return "list"
        return "null" if self.value is None else "scalar"


class _Composer:
    """Turns PyYAML's composed node graph into :class:`Node` trees, defensively."""

    def __init__(self, path: str, problems: list[Problem]):
        self.path = path
        self.problems = problems
        self.visits = 0

    def convert(self, node: yaml.Node, where: str, outer: tuple[int, ...] = ()) -> Node:
        """``outer`` holds the ids of the enclosing nodes (recursive aliases, depth)."""
        self.visits += 1
        if self.visits > MAX_NODES:
            raise _TooBig()
        line, col = node.start_mark.line + 1, node.start_mark.column + 1
        if id(node) in outer or len(outer) > MAX_DEPTH:
            problem = "a YAML alias inside its own anchor (a recursive value)" \
                if id(node) in outer else f"nested more than {MAX_DEPTH} levels deep"
            self.problems.append(Problem(self.path, line, col, where or "(document)", problem,
                                         "write the description without anchors and aliases"))
            return Node(None, line, col, rejected=True)
        outer = outer + (id(node),)
        if node.tag not in _STANDARD_TAGS:
            self.problems.append(Problem(
                self.path, line, col, where or "(document)",
                f"YAML tag {node.tag!r} is not allowed", "remove the tag and write plain data"))
            return Node(None, line, col, rejected=True)
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Node] = {}
            key_pos: dict[str, tuple[int, int]] = {}
            for knode, vnode in node.value:
                kline, kcol = knode.start_mark.line + 1, knode.start_mark.column + 1
                if not isinstance(knode, yaml.ScalarNode) or knode.tag not in _STANDARD_TAGS:
                    self.problems.append(Problem(
                        self.path, kline, kcol, where or "(document)",
                        "mapping keys must be plain names", "write e.g. name: value"))
                    continue
                key = str(knode.value)
                sub = f"{where}.{key}" if where else key
                if key in out:
                    self.problems.append(Problem(
                        self.path, kline, kcol, sub, "key appears twice",
                        "keep one of the two entries"))
                    continue
                out[key] = self.convert(vnode, sub, outer)
                key_pos[key] = (kline, kcol)
            return Node(out, line, col, key_pos)
        if isinstance(node, yaml.SequenceNode):
            return Node([self.convert(v, f"{where}[{i}]", outer)
                         for i, v in enumerate(node.value)], line, col)
        if node.tag == "tag:yaml.org,2002:null":
            return Node(None, line, col)
        return Node(str(node.value), line, col)


class _TooBig(Exception):
    pass


# --------------------------------------------------------------------------- reader


class FieldReader:
    """Schema checks on :class:`Node` trees; collects every problem."""

    def __init__(self, path: str):
        self.path = path
        self.problems: list[Problem] = []
        self.warnings: list[str] = []

    def error(self, node: Node | tuple[int, int], where: str, problem: str, fix: str = "",
              path: str | None = None) -> None:
        if isinstance(node, Node) and node.rejected:
            return
        line, col = (node.line, node.col) if isinstance(node, Node) else node
        path = path or (node.path if isinstance(node, Node) else None) or self.path
        self.problems.append(Problem(path, line, col, where, problem, fix))

    def mapping(self, node: Node, where: str, allowed: dict[str, bool], example: str) -> bool:
        """Check that ``node`` is a mapping with known keys; ``allowed`` maps key -> required."""
        if not isinstance(node.value, dict):
            self.error(node, where or "(document)", f"expected a mapping, got a {node.kind}",
                       f"write e.g. {example}")
            return False
        for key in node.value:
            if key not in allowed:
                close = difflib.get_close_matches(key, list(allowed), n=1)
                fix = f"did you mean {close[0]!r}?" if close else \
                    f"allowed keys are {', '.join(allowed)}"
                self.error(node.key_pos[key], _join(where, key), "unknown key", fix,
                           path=node.value[key].path)
        for key, required in allowed.items():
            if required and key not in node.value:
                self.error(node, where or "(document)", f"missing required key {key!r}",
                           f"add {key}: ...")
        return True

    def number(self, node: Node, where: str, *, minimum: float | None = None,
               strict_min: bool = False, example: str = "1.0") -> float | None:
        if not isinstance(node.value, str):
            self.error(node, where, f"expected a number, got a {node.kind}", f"write e.g. {example}")
            return None
        text = node.value.strip()
        if text.lower() in {"nan", ".nan", "inf", ".inf", "-inf", "-.inf", "+inf", "+.inf"}:
            self.error(node, where, f"{text} is not a finite number", f"write e.g. {example}")
            return None
        try:
            value = evaluate(text)
        except ExpressionError as exc:
            self.error(node, where, str(exc), f"write e.g. {example}")
            return None
        if minimum is not None and (value < minimum or (strict_min and value == minimum)):
            rel = ">" if strict_min else ">="
            self.error(node, where, f"must be {rel} {minimum:g}, got {value:g}",
                       f"write a value {rel} {minimum:g}")
            return None
        return value

    def vector(self, node: Node, where: str, example: str = "[0, 0, 1]") -> tuple[float, ...] | None:
        if not isinstance(node.value, list) or len(node.value) != 3:
            count = len(node.value) if isinstance(node.value, list) else 0
            got = (f"{count} number" + ("" if count == 1 else "s")) \
                if isinstance(node.value, list) else f"a {node.kind}"
            self.error(node, where, f"expected 3 numbers, got {got}", f"write e.g. {example}")
            return None
        values = [self.number(v, f"{where}[{i}]", example="0.0") for i, v in enumerate(node.value)]
        if any(v is None for v in values):
            return None
        return tuple(float(v) for v in values)  # type: ignore[arg-type]

    def name(self, node: Node, where: str, pattern: re.Pattern[str], rule: str) -> str | None:
        if not isinstance(node.value, str) or not node.value:
            self.error(node, where, f"expected a name, got a {node.kind}", "write e.g. name: link1")
            return None
        if not pattern.match(node.value):
            self.error(node, where, f"{node.value!r} is not a valid name", rule)
            return None
        return node.value

    def get(self, node: Node, key: str) -> Node | None:
        return node.value.get(key) if isinstance(node.value, dict) else None


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


# --------------------------------------------------------------------------- public API


def load_description(path: str | os.PathLike[str], *, strict: bool = False,
                     mimic: str = "reject", overlay: str | os.PathLike[str] | None = None,
                     settling_time: float | Sequence[float] | None = None) -> RobotDescription:
    """Read and validate a robot description file.

    Parameters
    ----------
    path : path-like
        A YAML description (``.yaml``/``.yml``), or a URDF (``.urdf``).
    strict : bool
        Treat inertia that breaks the triangle inequalities as an error.
    mimic : {"reject", "independent"}
        URDF mimic joints: refuse them, or make each its own actuated joint.
    overlay : path-like, optional
        A YAML overlay (name, gravity, controller, per-joint armature, friction and
        limits) merged onto the description before it is validated; its problems are
        reported at their place in the overlay file.
    settling_time : float or sequence, optional
        Replaces the settling times (one value, or one per actuated joint), after the
        overlay; checked like the description's.

    Returns
    -------
    RobotDescription

    Raises
    ------
    DescriptionError
        Listing every problem found in the file, each with line and column.
    """
    merge = overlay_merger(overlay, settling_time)
    if os.fspath(path).lower().endswith(".urdf"):
        from .urdf import load_urdf

        if merge is None:
            return load_urdf(path, strict=strict, mimic=mimic)
        return load_urdf(path, strict=strict, mimic=mimic, merge=merge)
    text, shown = read_text(path)
    return parse_description(text, shown, strict=strict, merge=merge)


# --------------------------------------------------------------------------- overlays


OVERLAY_JOINT_KEYS = ("armature", "friction", "limits")
OVERLAY_KEYS = ("name", "gravity", "controller", "joints")


def overlay_merger(overlay: str | os.PathLike[str] | None,
                   settling_time: float | Sequence[float] | None = None
                   ) -> Callable[[Node], None] | None:
    """A function that merges ``overlay`` (a YAML file) and then ``settling_time`` onto
    a description's node tree, in place; None when there is nothing to merge.

    The overlay has the description's keys ``name``, ``gravity`` and ``controller``,
    and ``joints``: a mapping from joint name to ``armature``, ``friction`` and
    ``limits``. Mappings are merged key by key (the overlay wins), other values are
    replaced. Its values keep their file and position, so the description's checks
    report them in the overlay.
    """
    if overlay is None and settling_time is None:
        return None
    tree = None
    if overlay is not None:
        text, shown = read_text(overlay)
        reader = FieldReader(shown)
        tree = compose_document(text, shown, reader, "write e.g. controller: {settling_time: 0.5}")
        if reader.problems:
            raise DescriptionError(reader.problems)
        _set_path(tree, shown)
        reader.mapping(tree, "", {k: False for k in OVERLAY_KEYS},
                       "controller: {settling_time: 0.5}")
        if reader.problems:
            raise DescriptionError(reader.problems)
    ts_node = None
    if settling_time is not None:
        values = [float(t) for t in np.atleast_1d(np.asarray(settling_time, dtype=float))]
        items = [Node(repr(v), 1, 1, path="--settling-time") for v in values]
        ts_node = items[0] if len(items) == 1 else Node(items, 1, 1, path="--settling-time")

    def merge(root: Node) -> None:
        if not isinstance(root.value, dict):
            return  # the description's own checks report it
        if tree is not None:
            _merge_overlay(root, tree)
        if ts_node is not None:
            controller = root.value.get("controller")
            if controller is None or not isinstance(controller.value, dict):
                controller = Node({}, 1, 1, path="--settling-time")
                root.value["controller"] = controller
                root.key_pos["controller"] = (1, 1)
            controller.value["settling_time"] = ts_node
            controller.key_pos["settling_time"] = (1, 1)

    return merge


def _set_path(node: Node, path: str) -> None:
    node.path = path
    if isinstance(node.value, dict):
        for sub in node.value.values():
            _set_path(sub, path)
    elif isinstance(node.value, list):
        for sub in node.value:
            _set_path(sub, path)


def _merge_overlay(root: Node, tree: Node) -> None:
    problems: list[Problem] = []
    doc = root.value
    for key, node in tree.value.items():
        if key != "joints":
            _merge_into(root, key, node, tree.key_pos[key])
            continue
        if not isinstance(node.value, dict):
            problems.append(Problem(node.path or "", node.line, node.col, "joints",
                                    f"expected a mapping from joint name to settings, got a "
                                    f"{node.kind}", "write e.g. joints: {elbow: {armature: 0.01}}"))
            continue
        base = doc.get("joints")
        by_name = {}
        if base is not None and isinstance(base.value, list):
            for item in base.value:
                name = item.value.get("name") if isinstance(item.value, dict) else None
                if name is not None and isinstance(name.value, str):
                    by_name.setdefault(name.value, item)
        for jname, settings in node.value.items():
            kline, kcol = node.key_pos[jname]
            where = f"joints.{jname}"
            target = by_name.get(jname)
            if target is None:
                close = difflib.get_close_matches(jname, list(by_name), n=1)
                problems.append(Problem(settings.path or "", kline, kcol, where,
                                        f"no joint named {jname!r} in the description",
                                        f"did you mean {close[0]!r}?" if close else
                                        f"joints are {', '.join(by_name) or '(none)'}"))
                continue
            if not isinstance(settings.value, dict):
                problems.append(Problem(settings.path or "", settings.line, settings.col, where,
                                        f"expected a mapping, got a {settings.kind}",
                                        "write e.g. {armature: 0.01, friction: {viscous: 0.1}}"))
                continue
            for key, value in settings.value.items():
                if key not in OVERLAY_JOINT_KEYS:
                    close = difflib.get_close_matches(key, OVERLAY_JOINT_KEYS, n=1)
                    line, col = settings.key_pos[key]
                    problems.append(Problem(
                        value.path or "", line, col, f"{where}.{key}",
                        "an overlay sets only armature, friction and limits of a joint",
                        f"did you mean {close[0]!r}?" if close else
                        "change the joint itself in the description"))
                    continue
                _merge_into(target, key, value, settings.key_pos[key])
    if problems:
        raise DescriptionError(problems)


def _merge_into(parent: Node, key: str, node: Node, pos: tuple[int, int]) -> None:
    """parent[key] = node, or key by key when both are mappings."""
    old = parent.value.get(key)
    if old is not None and isinstance(old.value, dict) and isinstance(node.value, dict):
        for sub, value in node.value.items():
            _merge_into(old, sub, value, node.key_pos[sub])
        return
    parent.value[key] = node
    parent.key_pos[key] = pos


def to_yaml(desc: RobotDescription, header: str = "") -> str:
    """The description as YAML that loads back to an equal description (floats are
    written with repr, so they round-trip exactly)."""
    def num(x: float) -> str:
        return repr(float(x))

    def vec(v: tuple[float, ...]) -> str:
        return "[" + ", ".join(num(x) for x in v) + "]"

    out = [f"# {line}".rstrip() for line in header.splitlines()]
    out += [f"name: {desc.name}", f"gravity: {vec(desc.gravity)}", "links:"]
    for lk in desc.links:
        ixx, iyy, izz, ixy, ixz, iyz = lk.inertia
        out += [f"  - name: {json.dumps(lk.name)}", f"    mass: {num(lk.mass)}",
                f"    com: {vec(lk.com)}",
                f"    inertia: {{ixx: {num(ixx)}, iyy: {num(iyy)}, izz: {num(izz)}, "
                f"ixy: {num(ixy)}, ixz: {num(ixz)}, iyz: {num(iyz)}}}"]
    out.append("joints:")
    for j in desc.joints:
        parent = WORLD if j.parent == WORLD else j.parent
        out += [f"  - name: {json.dumps(j.name)}", f"    type: {j.type}",
                f"    parent: {json.dumps(parent)}", f"    child: {json.dumps(j.child)}",
                f"    origin: {{xyz: {vec(j.xyz)}, rpy: {vec(j.rpy)}}}"]
        if j.type == "fixed":
            continue
        out += [f"    axis: {vec(j.axis)}",
                f"    friction: {{viscous: {num(j.viscous)}, coulomb: {num(j.coulomb)}}}",
                f"    armature: {num(j.armature)}"]
        limits = {k: getattr(j, k) for k in ("effort", "lower", "upper", "velocity")
                  if math.isfinite(getattr(j, k))}
        if limits:
            out.append("    limits: {" + ", ".join(f"{k}: {num(v)}" for k, v in limits.items())
                       + "}")
    c = desc.controller
    ts = c.settling_time
    shown = num(ts[0]) if len(set(ts)) == 1 else vec(ts)
    out += ["controller:", f"  settling_time: {shown}", f"  threshold: {num(c.threshold)}"]
    return "\n".join(out) + "\n"


def parse_description(text: str, path: str = "<string>", *, strict: bool = False,
                      merge: Callable[[Node], None] | None = None) -> RobotDescription:
    """Validate description ``text``; ``path`` is used in messages only; ``merge``
    (see :func:`overlay_merger`) changes the node tree before it is validated."""
    reader = FieldReader(path)
    root = compose_document(text, path, reader, "write a robot description, see "
                                                "examples/pendulum.yaml")
    if merge is not None:
        merge(root)
    return describe_nodes(reader, root, path, strict)


def describe_nodes(reader: FieldReader, root: Node, path: str, strict: bool) -> RobotDescription:
    """Validate a node tree (from YAML or URDF) into a description; every problem is
    raised at once, warnings are issued as :class:`InertiaWarning`."""
    desc = _build(reader, root, path, strict)
    if reader.problems or desc is None:
        raise DescriptionError(reader.problems)
    for message in reader.warnings:
        warnings.warn(message, InertiaWarning, stacklevel=3)
    return desc


def read_text(path: str | os.PathLike[str]) -> tuple[str, str]:
    """The UTF-8 text of a YAML file and the path as shown in messages.

    Raises :class:`DescriptionError` for unreadable, oversized or non-UTF-8 files.
    """
    path = os.fspath(path)
    shown = os.path.relpath(path) if not os.path.isabs(path) else path
    try:
        size = os.path.getsize(path)
        if size > MAX_FILE_BYTES:
            raise DescriptionError([Problem(shown, 1, 1, "(file)",
                                            f"file is {size} bytes, more than {MAX_FILE_BYTES}",
                                            "a robot description is a few kilobytes")])
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise DescriptionError([Problem(shown, 1, 1, "(file)", f"cannot read: {exc.strerror}",
                                        "check the path")]) from None
    try:
        return raw.decode("utf-8"), shown
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise DescriptionError([Problem(shown, line, col, "(file)",
                                        f"not UTF-8 text ({exc.reason})",
                                        "save the file as UTF-8")]) from None


def _check_depth(text: str, path: str) -> None:
    """Refuse nesting deeper than MAX_DEPTH before composing: PyYAML's parser is
    iterative, its composer recursive, so this keeps the outcome independent of the
    interpreter's recursion limit."""
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                mark = event.start_mark
                raise DescriptionError([Problem(path, mark.line + 1, mark.column + 1,
                                                "(syntax)",
                                                f"YAML nests more than {MAX_DEPTH} levels deep",
                                                "a robot description nests a few levels")])
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def compose_document(text: str, path: str, reader: FieldReader, empty_fix: str) -> Node:
    """Parse YAML ``text`` into a :class:`Node` tree, safely (no tags, bounded aliases).

    Syntax errors raise :class:`DescriptionError` at once; problems found while
    converting (tags, duplicate keys) are added to ``reader.problems``.
    """
    loader = None
    try:
        _check_depth(text, path)
        loader = yaml.SafeLoader(text)  # checks the characters of the whole text
        document = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        raise DescriptionError([Problem(path, line, col, "(syntax)",
                                        f"YAML syntax error: {exc.problem}",
                                        "check indentation, colons and quotes")]) from None
    except yaml.reader.ReaderError as exc:  # no mark; position is an index into text
        line = text.count("\n", 0, exc.position) + 1
        col = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        raise DescriptionError([Problem(path, line, col, "(syntax)",
                                        f"character {exc.character:#06x} is not allowed in YAML",
                                        "remove the character")]) from None
    except yaml.YAMLError as exc:
        raise DescriptionError([Problem(path, 1, 1, "(syntax)",
                                        "YAML error: " + " ".join(str(exc).split()),
                                        "check the file is valid YAML")]) from None
    except RecursionError:
        mark = loader.get_mark()  # type: ignore[union-attr]  # set: only parsing recurses
        raise DescriptionError([Problem(path, mark.line + 1, mark.column + 1, "(syntax)",
                                        "YAML is nested too deeply",
                                        "a robot description nests a few levels")]) from None
    finally:
        if loader is not None:
            loader.dispose()
    if document is None:
        raise DescriptionError([Problem(path, 1, 1, "(document)", "file is empty", empty_fix)])
    composer = _Composer(path, reader.problems)
    try:
        return composer.convert(document, "")
    except _TooBig:
        raise DescriptionError([Problem(path, 1, 1, "(document)",
                                        f"document expands to more than {MAX_NODES} values "
                                        "(YAML aliases?)",
                                        "write the description without anchors and aliases")]) \
            from None


# --------------------------------------------------------------------------- building


def _build(r: FieldReader, root: Node, path: str, strict: bool) -> RobotDescription | None:
    top = {"name": True, "gravity": False, "links": True, "joints": True, "controller": False}
    if not r.mapping(root, "", top, "name: pendulum"):
        return None
    doc: dict[str, Node] = root.value

    name = None
    if "name" in doc:
        name = r.name(doc["name"], "name", _C_IDENT,
                      "use letters, digits and _ (a C identifier), e.g. name: my_arm")
        problem = robot_name_problem(name) if name is not None else None
        if problem is not None:
            r.error(doc["name"], "name", problem,
                    f"choose another robot name, e.g. name: {name.strip('_') or 'robot'}_arm "
                    "(for a URDF: in an --overlay)")
            name = None

    gravity = (0.0, 0.0, -9.81)
    if "gravity" in doc:
        gravity = r.vector(doc["gravity"], "gravity", "[0, 0, -9.81]") or gravity

    links = _links(r, doc.get("links"), strict)
    joints_raw = _joints(r, doc.get("joints"))
    if name is None or links is None or joints_raw is None:
        return None
    tree = _tree(r, root, links, joints_raw)
    if tree is None:
        return None
    ordered, root_name = tree
    controller = _controller(r, doc.get("controller"), sum(1 for j in ordered if j.type != "fixed"))
    if controller is None:
        return None
    desc = RobotDescription(name=name, source=path, gravity=gravity, links=tuple(links),
                            joints=tuple(ordered), controller=controller, root=root_name)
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


def internal_name(name: str) -> str:
    """The prefix of the internal (CasADi) functions: ``name`` with runs of _ made one and
    a trailing _ dropped, since CasADi refuses such function names (``robot_``,
    ``my__robot``). Those functions are static, so this needs no collision check; it
    is ``name`` itself for every name without such underscores."""
    return re.sub(r"_+", "_", name).strip("_") or "robot"


def _links(r: FieldReader, node: Node | None, strict: bool) -> list[Link] | None:
    if node is None:
        return None
    if not isinstance(node.value, list) or not node.value:
        r.error(node, "links", "expected a non-empty list of links",
                "write e.g. links: [{name: rod, mass: 1.0}]")
        return None
    keys = {"name": True, "mass": True, "com": False, "inertia": False}
    out: list[Link] = []
    ok = True
    seen: dict[str, Node] = {}
    for i, item in enumerate(node.value):
        where = f"links[{i}]"
        if not r.mapping(item, where, keys, "{name: rod, mass: 1.0}"):
            ok = False
            continue
        d = item.value
        name = r.name(d["name"], f"{where}.name", _SAFE_NAME,
                      _NAME_RULE) if "name" in d else None
        if name is not None:
            if name == WORLD:
                r.error(d["name"], f"{where}.name", "'world' is reserved for the fixed frame",
                        "rename the link")
                name = None
            elif name in seen:
                r.error(d["name"], f"{where}.name",
                        f"duplicate link name {name!r} (first at line {seen[name].line})",
                        "give every link a unique name")
                name = None
            else:
                seen[name] = d["name"]
        mass = r.number(d["mass"], f"{where}.mass", minimum=0.0, example="1.0") \
            if "mass" in d else None
        com: tuple[float, ...] | None = (0.0, 0.0, 0.0)
        if "com" in d:
            com = r.vector(d["com"], f"{where}.com", "[0, 0, -0.5]")
        inertia = _inertia(r, d.get("inertia"), f"{where}.inertia")
        if name is None or mass is None or com is None or inertia is None:
            ok = False
            continue
        link = Link(name, mass, com, inertia, item.line)  # type: ignore[arg-type]
        if not _check_link_inertia(r, item, where, link, strict):
            ok = False
            continue
        out.append(link)
    return out if ok else None


def _inertia(r: FieldReader, node: Node | None, where: str) -> tuple[float, ...] | None:
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    if node is None:
        return (0.0,) * 6
    if not r.mapping(node, where, {k: False for k in names}, "{ixx: 0.01, iyy: 0.01, izz: 0.01}"):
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


def _check_link_inertia(r: FieldReader, item: Node, where: str, link: Link, strict: bool) -> bool:
    inertia = link.inertia_matrix()
    node = item.value.get("inertia", item)
    if link.mass == 0.0 and np.any(inertia != 0.0):
        r.error(item.value["mass"], f"{where}.mass",
                "a link with zero mass must have zero inertia (massless frame)",
                "give the link its mass, or remove its inertia")
        return False
    eig = np.linalg.eigvalsh(inertia)
    scale = max(1.0, float(np.max(np.abs(eig))))
    if eig[0] < -1e-12 * scale:
        r.error(node, f"{where}.inertia",
                f"inertia is not positive semi-definite (principal moments {_fmt(eig)})",
                "check the signs of ixy, ixz, iyz and the diagonal")
        return False
    tol = 1e-12 * scale
    for a, b, c in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
        if eig[a] + eig[b] < eig[c] - tol:
            message = (f"link {link.name!r}: principal moments {_fmt(eig)} break the triangle "
                       f"inequality I{a + 1} + I{b + 1} >= I{c + 1}")
            if strict:
                r.error(node, f"{where}.inertia", message + " (--strict)",
                        "fix the inertia data, or build without --strict")
                return False
            r.warnings.append(f"{r.path}:{node.line}:{node.col}: {where}.inertia: {message}; "
                              "the data is not physically consistent")
            break
    return True


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


@dataclass
class _RawJoint:
    joint: Joint
    node: Node


def _joints(r: FieldReader, node: Node | None) -> list[_RawJoint] | None:
    if node is None:
        return None
    if not isinstance(node.value, list) or not node.value:
        r.error(node, "joints", "expected a non-empty list of joints",
                "write e.g. joints: [{name: hinge, type: revolute, parent: world, child: rod, "
                "axis: [0, 1, 0]}]")
        return None
    keys = {"name": True, "type": True, "parent": True, "child": True, "origin": False,
            "axis": False, "friction": False, "armature": False, "limits": False}
    out: list[_RawJoint] = []
    ok = True
    seen: dict[str, Node] = {}
    for i, item in enumerate(node.value):
        where = f"joints[{i}]"
        if not r.mapping(item, where, keys, "{name: hinge, type: revolute, parent: world, ...}"):
            ok = False
            continue
        j = _joint(r, item, where, seen)
        if j is None:
            ok = False
        else:
            out.append(_RawJoint(j, item))
    return out if ok else None


def _joint(r: FieldReader, item: Node, where: str, seen: dict[str, Node]) -> Joint | None:
    d = item.value
    ok = True
    name = r.name(d["name"], f"{where}.name", _SAFE_NAME, _NAME_RULE) if "name" in d else None
    if name is not None:
        ident = "\0" + c_name(name)  # C forms share ``seen`` behind a NUL (not in names)
        if name not in seen and ident in seen:
            other = seen[ident]
            r.error(d["name"], f"{where}.name",
                    f"joint {name!r} and joint {other.value!r} (line {other.line}) are both "
                    f"{c_name(name)!r} in the generated C", "rename one of them")
            name = None
        elif name in seen:
            r.error(d["name"], f"{where}.name",
                    f"duplicate joint name {name!r} (first at line {seen[name].line})",
                    "give every joint a unique name")
            name = None
        else:
            seen[name] = seen[ident] = d["name"]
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
        else:
            xyz = None

    axis: tuple[float, ...] | None = (0.0, 0.0, 1.0)
    if "axis" in d:
        axis = r.vector(d["axis"], f"{where}.axis", "[0, 0, 1]")
        if axis is not None:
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
                 viscous, coulomb, armature, effort, lower, upper, velocity,  # type: ignore[arg-type]
                 -1, item.line)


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
            close = difflib.get_close_matches(j.parent, link_names + [WORLD], n=1)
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
            r.error(d["child"], f"{_where(rj, raw)}.child", "a joint cannot connect a link to itself",
                    "name two different links")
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


def _controller(r: FieldReader, node: Node | None, nq: int) -> Controller | None:
    if node is None:
        return Controller((1.0,) * nq, 0.02)
    if not r.mapping(node, "controller", {"settling_time": False, "threshold": False},
                     "{settling_time: 1.0, threshold: 0.02}"):
        return None
    d = node.value
    t_s: tuple[float, ...] | None = (1.0,) * nq
    if "settling_time" in d:
        ts = d["settling_time"]
        if isinstance(ts.value, list):
            if len(ts.value) != nq:
                r.error(ts, "controller.settling_time",
                        f"expected one value or {nq} (one per actuated joint), got {len(ts.value)}",
                        f"write settling_time: 1.0 or a list of {nq} values")
                t_s = None
            else:
                values = [r.number(v, f"controller.settling_time[{i}]", minimum=0.0,
                                   strict_min=True, example="1.0") for i, v in enumerate(ts.value)]
                t_s = None if any(v is None for v in values) else tuple(values)  # type: ignore
        else:
            v = r.number(ts, "controller.settling_time", minimum=0.0, strict_min=True,
                         example="1.0")
            t_s = None if v is None else (v,) * nq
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
    if not _gains_finite(r, d.get("settling_time"), t_s, threshold):
        return None
    return Controller(t_s, threshold)


#: Largest gain kp = (P / t_s)^2 the kernels can hold: float's largest finite value, so
#: the same settling times are accepted for double and float builds.
MAX_GAIN = float(np.finfo(np.float32).max)


def _gains_finite(r: FieldReader, node: Node | None, t_s: tuple[float, ...],
                  threshold: float) -> bool:
    """Refuse settling times so small that kp = (P / t_s)^2 overflows (kv = 2 P / t_s
    is then finite too): computed_torque would return inf."""
    from .control import settling_constant

    P = settling_constant(threshold)
    t_min = P / math.sqrt(MAX_GAIN)
    ok = True
    for i, t in enumerate(t_s):
        w0 = P / t
        if w0 * w0 <= MAX_GAIN:
            continue
        many = node is not None and isinstance(node.value, list)
        where = f"controller.settling_time[{i}]" if many else "controller.settling_time"
        at = node.value[i] if many else node  # type: ignore[index]
        r.error(at if at is not None else (1, 1), where,
                f"settling time {t:g} s gives gains kp = (P/t_s)^2 = {w0 * w0:.3g} that are "
                "not finite in float", f"write a settling time of at least {t_min:.3g} s")
        ok = False
        if not many:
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
