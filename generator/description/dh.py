"""The ``dh:`` form of the YAML description: a Denavit-Hartenberg table -> the node tree of
links and joints, so that every rule of :mod:`ctcgen.description.validation` and every
overlay applies, and every problem points at the row and column the user wrote.

A datasheet or the Robotics Toolbox (``DHRobot`` with ``RevoluteDH``/``PrismaticDH``, or
``RevoluteMDH``/``PrismaticMDH``) gives, per joint, the columns a, alpha, d, theta and the
joint type, plus the link's mass, centre of mass and inertia in the link's DH frame::

    name: puma560
    convention: standard          # required: standard | modified (Craig)
    base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}     # optional: world -> frame 0
    tool: {xyz: [0, 0, 0.1], rpy: [0, 0, 0]}   # optional: frame n -> a massless link tool
    dh:
      - {joint: j1, link: link1, type: revolute, a: 0, alpha: pi/2, d: 0, theta: 0,
         mass: 0, com: [0, 0, 0], inertia: {iyy: 0.35}, armature: 0.78,
         friction: {viscous: 5.8, coulomb: 26}, limits: {lower: -2.79, upper: 2.79}}

The joint variable q adds to theta (revolute) or d (prismatic): theta and d are the
constant parts (the toolbox's ``offset``); ``flip: true`` subtracts it (the toolbox's
``flip``: the joint axis is -z). Frame equations (T_i: frame i in frame i-1):

- standard: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); joint i moves about/along
  z_{i-1}; link i's data are in frame i (at the link's far end);
- modified: T_i = Rx(alpha_i) Tx(a_i) Rz(theta_i) Tz(d_i); joint i moves about/along
  z_i; link i's data are in frame i (at the joint).

Conversion. A description's joint frame is its parent frame moved by a constant origin
(xyz, rpy) and then by the joint motion, and its link frame is the joint frame. In the
modified convention this is the DH frame itself: joint i's origin is
Rx(alpha_i) Tx(a_i) Rz(theta_i) Tz(d_i), and the link data are used as written. In the
standard convention the constant part of T_i comes after the motion, so link i's frame
in the description is frame i-1 turned by joint i (z along joint i's axis), joint i+1's
origin is P_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (xyz (a cos theta, a sin theta, d),
rpy (alpha, 0, theta)), and link i's COM and inertia are moved from frame i by P_i;
a massless link ``flange`` carries frame n (origin P_n). ``base`` and ``tool`` become
fixed joints (to massless links ``base`` and ``tool``).
"""
from __future__ import annotations

import difflib
import math
import re
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..core.errors import DescriptionError, Problem
from ..core.spatial import SNAP, matmul, rpy_matrix
from .nodes import FieldReader, Node, compose_document
from .robot import RobotDescription
from .validation import describe_nodes

CONVENTIONS = ("standard", "modified")
#: The kinematic columns every row must give (0 included: a datasheet's blank is a 0
#: only when the reader knows it is).
COLUMNS = ("a", "alpha", "d", "theta", "type")
ROW_KEYS = ("joint", "link", *COLUMNS, "flip", "mass", "com", "inertia", "friction",
            "armature", "limits")
TOP_KEYS = ("name", "convention", "gravity", "base", "tool", "dh", "controller",
            "uncertainty")
_COLUMN_FIX = {"a": "a: 0.4318 (m, along x)", "alpha": "alpha: pi/2 (rad, about x)",
               "d": "d: 0.15 (m, along z)", "theta": "theta: 0 (rad, about z; the joint "
               "angle's offset for a revolute joint)", "type": "type: revolute (or prismatic)",
               "mass": "mass: 1.0 (kg; 0 for a massless link)"}
#: The Robotics Toolbox's link attributes, and what a row says instead.
_TOOLBOX_NAMES = {
    "offset": "the offset is theta (revolute) or d (prismatic): write it there",
    "sigma": "write type: revolute or type: prismatic",
    "m": "write mass: ...", "r": "write com: [x, y, z]",
    "I": "write inertia: {ixx: ..., iyy: ..., izz: ..., ixy: ..., ixz: ..., iyz: ...}",
    "Jm": "motor inertia seen at the joint is armature: Jm * G**2",
    "G": "the gear ratio scales motor-side values: armature Jm*G**2, "
         "friction.viscous B*G**2, friction.coulomb |G|*Tc",
    "B": "write friction: {viscous: B * G**2}",
    "Tc": "write friction: {coulomb: abs(G) * Tc} (one value: Coulomb friction is symmetric)",
    "qlim": "write limits: {lower: ..., upper: ...}",
}


@dataclass(frozen=True)
class Places:
    """Where each converted link and joint came from, as the user wrote it: ``dh[3]``,
    ``base``, ``flange``, ``tool`` (by index in the node tree's lists)."""

    links: tuple[str, ...]
    joints: tuple[str, ...]
    joint_names: tuple[str, ...]


def is_dh(root: Node) -> bool:
    """Whether a YAML description's node tree is the ``dh:`` form."""
    return isinstance(root.value, dict) and "dh" in root.value


def is_dh_text(text: str, shown: str) -> bool:
    """Whether YAML ``text`` is a description in the ``dh:`` form (False for text that
    does not parse: loading it reports why)."""
    try:
        return is_dh(compose_document(text, shown, FieldReader(shown), ""))
    except DescriptionError:
        return False


def _num(x: float) -> str:
    return repr(float(x) + 0.0)  # + 0.0: no "-0.0" in the tree


def _snap(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    for exact in (0.0, 1.0, -1.0):
        out[np.abs(out - exact) <= SNAP] = exact
    return out


def _rx(alpha: float) -> np.ndarray:
    c, s = math.cos(alpha), math.sin(alpha)
    return _snap(np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]))


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return _snap(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw with R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's), also at pitch +-pi/2
    (then yaw = 0)."""
    sp = -float(R[2, 0])
    cp = math.hypot(float(R[0, 0]), float(R[1, 0]))
    pitch = math.atan2(sp, cp)
    if cp > 1e-12:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    roll = math.atan2(R[0, 1], R[1, 1]) if sp > 0 else math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, 0.0


def _rpy_xz(alpha: float, theta: float) -> tuple[float, float, float]:
    """rpy of Rx(alpha) Rz(theta), exact when either angle is 0."""
    if theta == 0.0:
        return alpha, 0.0, 0.0
    if alpha == 0.0:
        return 0.0, 0.0, theta
    return rpy_of(matmul(_rx(alpha), _rz(theta)))


class _Tree:
    """Builds nodes at a position (the place in the user's file they stand for)."""

    @staticmethod
    def node(value: object, at: Node) -> Node:
        return Node(value, at.line, at.col)

    @staticmethod
    def mapping(d: dict[str, Node], at: Node) -> Node:
        return Node(d, at.line, at.col, {k: (v.line, v.col) for k, v in d.items()})

    def vec(self, values: tuple[float, ...] | np.ndarray, at: Node) -> Node:
        return self.node([self.node(_num(v), at) for v in values], at)

    def origin(self, xyz: tuple[float, ...] | np.ndarray, rpy: tuple[float, ...],
               at: Node) -> Node:
        return self.mapping({"xyz": self.vec(xyz, at), "rpy": self.vec(rpy, at)}, at)


def _columns(r: FieldReader, row: Node, where: str) -> dict[str, float] | None:
    """The numbers a, alpha, d, theta of a row, each reported where it is wrong."""
    out: dict[str, float] = {}
    ok = True
    for col in ("a", "alpha", "d", "theta"):
        node = row.value.get(col)
        if node is None:
            ok = False
            continue  # reported with the other missing columns
        value = r.number(node, f"{where}.{col}", example="0")
        if value is None:
            ok = False
        else:
            out[col] = value
    return out if ok else None


def _quiet_numbers(node: Node | None, keys: tuple[str, ...] | None) -> list[float] | None:
    """The numbers of a COM (``keys`` None: a list of 3) or inertia mapping, or None when
    any is not a valid number (validation then reports it at its place)."""
    probe = FieldReader("")
    if node is None:
        return None
    if keys is None:
        v = probe.vector(node, "")
        return None if v is None or probe.problems else list(v)
    if not isinstance(node.value, dict) or any(k not in keys for k in node.value):
        return None
    values = [probe.number(node.value[k], "") if k in node.value else 0.0 for k in keys]
    if probe.problems or any(v is None for v in values):
        return None
    return [float(v) for v in values if v is not None]


_INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def _moved_link_data(t: _Tree, row: Node, R: np.ndarray, p: np.ndarray,
                     d: dict[str, Node]) -> None:
    """Link data given in DH frame i written in the description's link frame, x -> R x + p
    (standard convention); values that are not numbers pass unchanged (validation
    reports them)."""
    com_node, inertia_node = row.value.get("com"), row.value.get("inertia")
    com = [0.0, 0.0, 0.0] if com_node is None else _quiet_numbers(com_node, None)
    inertia = [0.0] * 6 if inertia_node is None else _quiet_numbers(inertia_node,
                                                                    _INERTIA_KEYS)
    if com is None or inertia is None:
        for key, node in (("com", com_node), ("inertia", inertia_node)):
            if node is not None:
                d[key] = node
        return
    c = matmul(R, np.array(com)) + p
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moved = matmul(matmul(R, tensor), R.T)
    moved = 0.5 * (moved + moved.T)
    at_com = com_node if com_node is not None else row
    at_inertia = inertia_node if inertia_node is not None else row
    d["com"] = t.vec(c, at_com)
    d["inertia"] = t.mapping({k: t.node(_num(moved[a, b]), at_inertia) for k, (a, b) in zip(
        _INERTIA_KEYS, ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))}, at_inertia)


def _fixed_origin(r: FieldReader, node: Node, where: str) -> bool:
    """``base:``/``tool:`` is ``{xyz, rpy}`` (its numbers are checked by validation)."""
    return r.mapping(node, where, {"xyz": False, "rpy": False},
                     "{xyz: [0, 0, 0.1], rpy: [0, 0, 0]}")


def dh_nodes(r: FieldReader, root: Node) -> tuple[Node, Places]:
    """The links/joints node tree of a ``dh:`` description; problems of the table itself
    (an unknown convention, a missing column, a column that is not a number) are added
    to ``r.problems`` and the rest is still converted, so that validation reports every
    other problem too."""
    t = _Tree()
    doc: dict[str, Node] = root.value
    both = [k for k in ("links", "joints") if k in doc]
    if both:
        raise DescriptionError([Problem(r.path, *root.key_pos[k], k,
                                        f"a description gives either dh: or {k}:, not both",
                                        "write the robot as a DH table (dh:) or as links and "
                                        "joints") for k in both])
    r.mapping(root, "", {k: k in ("name", "dh") for k in TOP_KEYS}, "convention: standard")
    convention = None
    conv = doc.get("convention")
    if conv is not None:
        if isinstance(conv.value, str) and conv.value in CONVENTIONS:
            convention = conv.value
        else:
            shown = conv.value if isinstance(conv.value, str) else f"a {conv.kind}"
            hint = {"craig": "modified", "mdh": "modified", "dh": "standard",
                    "sdh": "standard", "classic": "standard", "distal": "standard",
                    "proximal": "modified"}.get(str(shown).lower())
            close = difflib.get_close_matches(str(shown), CONVENTIONS, n=1)
            r.error(conv, "convention", f"unknown convention {shown!r}",
                    f"write convention: {hint}" if hint else
                    f"did you mean {close[0]!r}?" if close else
                    "write convention: standard (T = Rz(theta) Tz(d) Tx(a) Rx(alpha)) or "
                    "modified (Craig: T = Rx(alpha) Tx(a) Rz(theta) Tz(d))")
    elif "dh" in doc:
        r.error(root, "convention", "missing: a DH table means nothing without its "
                "convention", "write convention: standard (Denavit-Hartenberg; the "
                "toolbox's RevoluteDH) or convention: modified (Craig; RevoluteMDH)")
    table = doc["dh"]
    if not isinstance(table.value, list) or not table.value:
        got = "an empty list" if isinstance(table.value, list) else f"a {table.kind}"
        r.error(table, "dh", f"expected a non-empty list of rows, got {got}",
                "write dh: [{a: 0, alpha: pi/2, d: 0.1, theta: 0, type: revolute, "
                "mass: 1.0}, ...]")
        raise DescriptionError(r.problems)  # nothing to convert: the rest says nothing more
    rows = table.value
    good: list[tuple[Node, dict[str, float] | None]] = []
    for i, row in enumerate(rows):
        where = f"dh[{i}]"
        if isinstance(row.value, list):
            r.error(row, where, f"a row is a mapping of named columns, got a list of "
                    f"{len(row.value)} values", "write {a: ..., alpha: ..., d: ..., "
                    "theta: ..., type: revolute, mass: ...}")
            continue
        if not r.mapping(row, where, dict.fromkeys((*ROW_KEYS, *_TOOLBOX_NAMES), False),
                         "{a: 0, alpha: pi/2, d: 0.1, theta: 0, type: revolute, mass: 1}"):
            continue
        for key in row.value:
            if key in _TOOLBOX_NAMES:
                r.error(row.key_pos[key], f"{where}.{key}", "a Robotics Toolbox name, "
                        "not a column of a row", _TOOLBOX_NAMES[key])
        for col in (*COLUMNS, "mass"):
            if col not in row.value:
                r.error(row, f"{where}.{col}", "missing", f"write {_COLUMN_FIX[col]}")
        jtype = row.value.get("type")
        if jtype is not None and jtype.value not in ("revolute", "prismatic"):
            shown = jtype.value if isinstance(jtype.value, str) else f"a {jtype.kind}"
            close = difflib.get_close_matches(str(shown), ["revolute", "prismatic"], n=1)
            r.error(jtype, f"{where}.type", f"{shown!r} is not a DH joint type" +
                    (" (a fixed transform is base: or tool:)" if shown == "fixed" else ""),
                    f"did you mean {close[0]!r}?" if close else
                    "write type: revolute or type: prismatic")
            jtype.rejected = True
        flip = row.value.get("flip")
        if flip is not None and flip.value not in ("true", "false"):
            r.error(flip, f"{where}.flip", f"expected true or false, got {flip.value!r}"
                    if isinstance(flip.value, str) else f"expected true or false, got a "
                    f"{flip.kind}", "write flip: true (q turns the other way) or leave it out")
        good.append((row, _columns(r, row, where)))

    links: list[Node] = []
    joints: list[Node] = []
    link_places: list[str] = []
    joint_places: list[str] = []
    joint_names: list[str] = []
    parent = t.node("world", root)

    def add_fixed(name: str, at: Node, origin: Node | None, place: str) -> None:
        nonlocal parent
        links.append(t.mapping({"name": t.node(name, at), "mass": t.node("0.0", at)}, at))
        link_places.append(place)
        d = {"name": t.node(name, at), "type": t.node("fixed", at), "parent": parent,
             "child": t.node(name, at)}
        if origin is not None:
            d["origin"] = origin
        joints.append(t.mapping(d, at))
        joint_places.append(place)
        joint_names.append(name)
        parent = t.node(name, at)

    base = doc.get("base")
    if base is not None and _fixed_origin(r, base, "base"):
        add_fixed("base", base, base, "base")
    # the constant transform still to come before the next joint (standard convention)
    pending: tuple[np.ndarray, tuple[float, float, float]] | None = None
    for i, (row, cols) in enumerate(good):
        place = rows.index(row)
        where = f"dh[{place}]"
        v = row.value
        jname = v.get("joint") or t.node(f"joint{place + 1}", row)
        lname = v.get("link") or t.node(f"link{place + 1}", row)
        k = cols or {"a": 0.0, "alpha": 0.0, "d": 0.0, "theta": 0.0}
        a, alpha, d_, theta = k["a"], k["alpha"], k["d"], k["theta"]
        flipped = "flip" in v and v["flip"].value == "true"
        jd: dict[str, Node] = {"name": jname,
                               "type": v.get("type") or Node("revolute", row.line, row.col,
                                                             rejected=True),
                               "parent": parent, "child": lname,
                               "axis": t.vec((0.0, 0.0, -1.0 if flipped else 1.0), row)}
        ld: dict[str, Node] = {"name": lname}
        if "mass" in v:
            ld["mass"] = v["mass"]
        else:
            ld["mass"] = Node("0.0", row.line, row.col, rejected=True)
        if convention == "modified":
            Rx = _rx(alpha)
            xyz = (a, float(Rx[1, 2]) * d_, float(Rx[2, 2]) * d_)
            jd["origin"] = t.origin(xyz, _rpy_xz(alpha, theta), row)
            for key in ("com", "inertia"):
                if key in v:
                    ld[key] = v[key]
        else:
            if pending is not None:
                jd["origin"] = t.origin(*pending, row)
            R = _snap(rpy_matrix((alpha, 0.0, theta)))
            c, s = float(_rz(theta)[0, 0]), float(_rz(theta)[1, 0])
            p = np.array([a * c, a * s, d_])
            pending = (p, (alpha, 0.0, theta))
            _moved_link_data(t, row, R, p, ld)
        for key in ("friction", "armature", "limits"):
            if key in v:
                jd[key] = v[key]
        links.append(t.mapping(ld, row))
        link_places.append(where)
        joints.append(t.mapping(jd, row))
        # a row without its mass is reported as such, not as a joint that moves nothing
        joints[-1].rejected = "mass" not in v
        joint_places.append(where)
        joint_names.append(jname.value if isinstance(jname.value, str) else "")
        parent = lname
        if i == len(good) - 1 and convention == "standard" and pending is not None:
            add_fixed("flange", row, t.origin(*pending, row), "flange")
    tool = doc.get("tool")
    if tool is not None and _fixed_origin(r, tool, "tool") and good:
        add_fixed("tool", tool, tool, "tool")

    top: dict[str, Node] = {}
    if "name" in doc:
        top["name"] = doc["name"]
    for key in ("gravity", "controller", "uncertainty"):
        if key in doc:
            top[key] = doc[key]
    top["links"] = t.node(links, table)
    top["joints"] = t.node(joints, table)
    tree = Node(top, root.line, root.col,
                {**{k: root.key_pos[k] for k in top if k in root.key_pos},
                 "links": root.key_pos.get("dh", (1, 1)),
                 "joints": root.key_pos.get("dh", (1, 1))})
    return tree, Places(tuple(link_places), tuple(joint_places), tuple(joint_names))


_INDEXED = re.compile(r"^(links|joints)\[(\d+)\](.*)$")
_IN_TEXT = re.compile(r": (links|joints)\[(\d+)\]([.\w]*)")
_RENAMED = {".name": "", ".child": ".link", ".origin": ""}


def _place(places: Places, kind: str, index: int, rest: str) -> str:
    group = places.links if kind == "links" else places.joints
    place = group[index] if index < len(group) else f"{kind}[{index}]"
    if place.startswith("dh[") and kind == "joints" and rest.startswith(".name"):
        return place + ".joint" + rest[len(".name"):]
    if place.startswith("dh[") and kind == "links" and rest.startswith(".name"):
        return place + ".link" + rest[len(".name"):]
    if not place.startswith("dh[") and rest.startswith(".origin"):
        return place + rest[len(".origin"):]
    return place + rest


def _renamed(p: Problem, shown: str, places: Places) -> Problem:
    """``joints[3].friction`` -> ``dh[2].friction``, as the user wrote it; a value an
    overlay gave keeps the overlay's own place (``joints.elbow.friction``)."""
    m = _INDEXED.match(p.field)
    if m:
        kind, index, rest = m.group(1), int(m.group(2)), m.group(3)
        if p.path != shown and kind == "joints" and index < len(places.joint_names):
            return replace(p, field=f"joints.{places.joint_names[index]}{rest}")
        return replace(p, field=_place(places, kind, index, rest))
    if p.field in ("links", "joints"):
        return replace(p, field="dh")
    return p


def dh_description(r: FieldReader, tree: Node, places: Places, shown: str,
                   strict: bool) -> RobotDescription:
    """:func:`describe_nodes` of a converted table, its problems and warnings named by
    the rows (``dh[2].mass``)."""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            desc = describe_nodes(r, tree, shown, strict)
    except DescriptionError as exc:
        raise DescriptionError([_renamed(p, shown, places) for p in exc.problems]) from None
    for w in caught:
        text = _IN_TEXT.sub(lambda m: ": " + _place(places, m.group(1), int(m.group(2)),
                                                    m.group(3)), str(w.message))
        warnings.warn(text, w.category, stacklevel=3)
    return desc
