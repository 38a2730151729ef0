"""Overlays: a YAML file (and ``--settling-time``) merged onto a description's node
tree before it is validated, so that its values are checked by the description's own
rules and reported at their place in the overlay file."""
from __future__ import annotations

import difflib
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..core.errors import DescriptionError, Problem
from .nodes import FieldReader, Node, compose_document, read_text

OVERLAY_JOINT_KEYS = ("armature", "friction", "limits", "logged_effort")
OVERLAY_KEYS = ("name", "gravity", "controller", "uncertainty", "joints", "payloads", "build")
#: The overlay's ``build:`` settings: options of the build, not of the description
#: (:func:`overlay_functions`), left out of the merge.
BUILD_KEYS = ("functions",)
#: A joint's ``logged_effort`` (identification's logs, not the description): the joint
#: effort is sign * gear_ratio * scale * the logged value.
LOGGED_EFFORT_KEYS = ("scale", "gear_ratio", "sign")


@dataclass(frozen=True)
class LoggedEffort:
    """How a joint's logged effort relates to the joint effort u of the description
    (drivers that report a motor current or the motor-side torque): u = sign *
    gear_ratio * scale * logged. ``scale`` converts the logged unit to the motor's
    torque or force (e.g. a torque constant [N m/A]), ``gear_ratio`` the motor side
    to the joint side (efficiency 1); ``where``: FILE:LINE:COL of the setting."""

    scale: float = 1.0
    gear_ratio: float = 1.0
    sign: float = 1.0
    where: str = ""

    @property
    def factor(self) -> float:
        """sign * gear_ratio * scale."""
        return self.sign * self.gear_ratio * self.scale


#: What an overlay merger does: merge onto the node tree in place and return the
#: problems of the overlay that the description's checks do not see (unknown keys and
#: joints), for the loader to report with the description's own, all at once.
Merger = Callable[[Node], list[Problem]]


def overlay_merger(overlay: str | os.PathLike[str] | None,
                   settling_time: float | Sequence[float] | None = None) -> Merger | None:
    """A function that merges ``overlay`` (a YAML file) and then ``settling_time`` onto
    a description's node tree, in place; None when there is nothing to merge.

    The overlay has the description's keys ``name``, ``gravity``, ``controller`` and
    ``uncertainty``, and ``joints``: a mapping from joint name to ``armature``, ``friction`` and
    ``limits``, and ``payloads``: a list of rigid payloads ``{link: LINK, mass: KG, com:
    [x, y, z], inertia: {ixx: ..}}`` (com in LINK's frame, inertia about the com), each
    added as a link of its own fixed to LINK (:func:`_merge_payloads`). Mappings are
    merged key by key (the overlay wins), other values are replaced. Its values keep
    their file and position, so the description's checks report them in the overlay.
    An unknown key or joint is left out of the merge and returned as a problem, so that
    the loader reports it with every problem of the merged values at once; only a file
    that cannot be read or parsed as YAML, or is not a mapping, raises here.
    """
    if overlay is None and settling_time is None:
        return None
    tree = None
    early: list[Problem] = []
    if overlay is not None:
        tree, reader = _read_overlay(overlay)
        if not reader.mapping(tree, "", dict.fromkeys(OVERLAY_KEYS, False),
                              "controller: {settling_time: 0.5}"):
            raise DescriptionError(reader.problems)
        early = reader.problems  # unknown keys: left out of the merge
        for key in [k for k in tree.value if k not in OVERLAY_KEYS or k == "build"]:
            del tree.value[key]
    ts_node = None
    if settling_time is not None:
        values = [float(t) for t in np.atleast_1d(np.asarray(settling_time, dtype=float))]
        items = [Node(repr(v), 1, 1, path="--settling-time") for v in values]
        ts_node = items[0] if len(items) == 1 else Node(items, 1, 1, path="--settling-time")

    def merge(root: Node) -> list[Problem]:
        if not isinstance(root.value, dict):
            return list(early)  # the description's own checks report the rest
        problems = list(early)
        if tree is not None:
            problems += _merge_overlay(root, tree)
        if ts_node is not None:
            controller = root.value.get("controller")
            if controller is None or not isinstance(controller.value, dict):
                controller = Node({}, 1, 1, path="--settling-time")
                root.value["controller"] = controller
                root.key_pos["controller"] = (1, 1)
            controller.value["settling_time"] = ts_node
            controller.key_pos["settling_time"] = (1, 1)
        return problems

    return merge


def _set_path(node: Node, path: str) -> None:
    node.path = path
    if isinstance(node.value, dict):
        for sub in node.value.values():
            _set_path(sub, path)
    elif isinstance(node.value, list):
        for sub in node.value:
            _set_path(sub, path)


def _merge_overlay(root: Node, tree: Node) -> list[Problem]:
    """Merge ``tree`` onto ``root``; the problems of what could not be merged."""
    problems: list[Problem] = []
    doc = root.value
    for key, node in tree.value.items():
        if key == "payloads":
            problems += _merge_payloads(root, node)
            continue
        if key != "joints":
            _merge_into(root, key, node, tree.key_pos[key])
            continue
        if not isinstance(node.value, dict):
            problems.append(Problem(node.path or "", node.line, node.col, "joints",
                                    f"expected a mapping from joint name to settings, got a "
                                    f"{node.kind}", "write e.g. joints: {elbow: {armature: 0.01}}"))
            continue
        base = doc.get("joints")
        by_name: dict[str, Node] = {}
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
            for field, value in settings.value.items():
                if field == "logged_effort":  # the logs' convention: not the description's
                    problems += _logged_effort(value, f"{where}.{field}")[1]
                    continue
                if field not in OVERLAY_JOINT_KEYS:
                    close = difflib.get_close_matches(field, OVERLAY_JOINT_KEYS, n=1)
                    line, col = settings.key_pos[field]
                    problems.append(Problem(
                        value.path or "", line, col, f"{where}.{field}",
                        "an overlay sets only armature, friction, limits and logged_effort "
                        "of a joint",
                        f"did you mean {close[0]!r}?" if close else
                        "change the joint itself in the description"))
                    continue
                _merge_into(target, field, value, settings.key_pos[field])
    return problems


def _merge_payloads(root: Node, node: Node) -> list[Problem]:
    """Each payload of ``payloads: [{link: tool0, mass: 0.7, com: [..], inertia: {..}}]``
    appended to the node tree as a link ``<LINK>_payload`` (``_payload_2``, ...: a name
    the description does not use) with the payload's mass, com and inertia, and a fixed
    joint ``<that name>_mount`` from LINK to it at LINK's origin: the description's
    merged body then holds it exactly (parallel-axis theorem), as
    ``NAME_params_add_payload`` adds it at run time. Checked first (link known, mass >
    0, a rigid body's inertia); the problems of those not merged."""
    from .validation import read_payload

    doc = root.value
    links, joints = doc.get("links"), doc.get("joints")
    if not (isinstance(doc, dict) and links is not None and isinstance(links.value, list)
            and joints is not None and isinstance(joints.value, list)):
        return []  # the description's own checks report its links and joints
    taken = set()
    for item in links.value + joints.value:
        name = item.value.get("name") if isinstance(item.value, dict) else None
        if name is not None and isinstance(name.value, str):
            taken.add(name.value)
    link_names = [n.value["name"].value for n in links.value if isinstance(n.value, dict)
                  and isinstance(n.value.get("name", Node(None, 0, 0)).value, str)]
    reader = FieldReader(node.path or "")
    example = "payloads: [{link: tool0, mass: 0.7, com: [0, 0, 0.05]}]"
    if not isinstance(node.value, list):
        reader.error(node, "payloads", f"expected a list of payloads, got a {node.kind}",
                     f"write e.g. {example}")
        return reader.problems
    for k, item in enumerate(node.value):
        payload = read_payload(reader, item, link_names, f"payloads[{k}]")
        if payload is None:
            continue
        name, count = f"{payload.link}_payload", 1
        while name in taken or f"{name}_mount" in taken:
            count += 1
            name = f"{payload.link}_payload_{count}"
        taken.update((name, f"{name}_mount"))

        def leaf(value: object, item: Node = item) -> Node:
            return Node(value if isinstance(value, str) else repr(float(value)),  # type: ignore[arg-type]
                        item.line, item.col, path=item.path)

        def mapping(values: dict[str, Node], item: Node = item) -> Node:
            return Node(values, item.line, item.col, dict.fromkeys(values, (item.line, item.col)),
                        path=item.path)

        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        links.value.append(mapping({
            "name": leaf(name), "mass": leaf(payload.mass),
            "com": Node([leaf(c) for c in payload.com], item.line, item.col, path=item.path),
            "inertia": mapping({k: leaf(v) for k, v in zip(keys, payload.inertia)})}))
        joints.value.append(mapping({"name": leaf(f"{name}_mount"), "type": leaf("fixed"),
                                     "parent": leaf(payload.link), "child": leaf(name)}))
    return reader.problems


def _merge_into(parent: Node, key: str, node: Node, pos: tuple[int, int]) -> None:
    """parent[key] = node, or key by key when both are mappings."""
    old = parent.value.get(key)
    if old is not None and isinstance(old.value, dict) and isinstance(node.value, dict):
        for sub, value in node.value.items():
            _merge_into(old, sub, value, node.key_pos[sub])
        return
    parent.value[key] = node
    parent.key_pos[key] = pos


def _logged_effort(node: Node, where: str) -> tuple[LoggedEffort | None, list[Problem]]:
    """A joint's ``logged_effort: {scale: K, gear_ratio: N, sign: -1}`` (each optional),
    checked: scale and gear_ratio > 0, sign 1 or -1."""
    reader = FieldReader(node.path or "")
    example = "{scale: 0.068, gear_ratio: 100, sign: -1}"
    if not reader.mapping(node, where, dict.fromkeys(LOGGED_EFFORT_KEYS, False), example):
        return None, reader.problems
    values: dict[str, float] = {}
    for key in LOGGED_EFFORT_KEYS:
        sub = node.value.get(key)
        if sub is None:
            continue
        if key == "sign":
            x = reader.number(sub, f"{where}.{key}", example="-1")
        else:
            x = reader.number(sub, f"{where}.{key}", minimum=0.0, strict_min=True,
                              example="100" if key == "gear_ratio" else "0.068")
        if x is None:
            continue
        if key == "sign" and x not in (1.0, -1.0):
            reader.error(sub, f"{where}.{key}", f"must be 1 or -1, got {x:g}",
                         "write sign: -1 for a driver whose positive effort turns the joint "
                         "the negative way, else leave it out")
            continue
        values[key] = x
    if reader.problems:
        return None, reader.problems
    return LoggedEffort(where=f"{node.path}:{node.line}:{node.col}", **values), []


def _read_overlay(overlay: str | os.PathLike[str]) -> tuple[Node, FieldReader]:
    """The overlay file's YAML node tree (each node's path set) and its reader; a file
    that cannot be read or parsed raises."""
    text, shown = read_text(overlay)
    reader = FieldReader(shown)
    tree = compose_document(text, shown, reader, "write e.g. controller: {settling_time: 0.5}")
    if reader.problems:
        raise DescriptionError(reader.problems)
    _set_path(tree, shown)
    return tree, reader


def overlay_functions(overlay: str | os.PathLike[str]) -> OverlayFunctions | None:
    """The functions ``build: {functions: [a, b]}`` of ``overlay`` asks for (what
    ``build --functions a,b`` gives), with where they are written, or None when it has no
    such setting.

    Raises
    ------
    DescriptionError
        A ``build`` that is not a mapping, a key of it that is not in BUILD_KEYS, or a
        ``functions`` that is not a list of names (one line each, at their place).
    """
    tree, reader = _read_overlay(overlay)
    build = tree.value.get("build") if isinstance(tree.value, dict) else None
    if build is None:
        return None
    shown = build.path or ""
    if not reader.mapping(build, "build", dict.fromkeys(BUILD_KEYS, False),
                          "build: {functions: [computed_torque, forward_dynamics]}"):
        raise DescriptionError(reader.problems)
    if reader.problems:
        raise DescriptionError(reader.problems)
    node = build.value.get("functions")
    if node is None:
        return None
    items = node.value if isinstance(node.value, list) else None
    if items is None or not items or not all(isinstance(i.value, str) for i in items):
        raise DescriptionError([Problem(
            shown, node.line, node.col, "build.functions",
            f"expected a list of function names, got a {node.kind}",
            "write e.g. build: {functions: [computed_torque, forward_dynamics]}")])
    return OverlayFunctions(tuple(i.value for i in items),
                            f"{shown}:{node.line}:{node.col}: build.functions")


@dataclass(frozen=True)
class OverlayFunctions:
    """An overlay's ``build: {functions: [...]}``: the names, and ``where``
    (FILE:LINE:COL: build.functions) for messages about them."""

    names: tuple[str, ...]
    where: str


def logged_effort(overlay: str | os.PathLike[str] | None,
                  joint_names: Sequence[str]) -> dict[str, LoggedEffort]:
    """The ``joints.NAME.logged_effort`` settings of ``overlay`` (a YAML file; None:
    none), by joint name, for the joints of ``joint_names``.

    Raises
    ------
    DescriptionError
        Every problem of those settings (the description's loading with the same
        overlay reports them too, with the rest).
    """
    if overlay is None:
        return {}
    tree, _ = _read_overlay(overlay)
    joints = tree.value.get("joints") if isinstance(tree.value, dict) else None
    out: dict[str, LoggedEffort] = {}
    problems: list[Problem] = []
    if joints is None or not isinstance(joints.value, dict):
        return out
    for name, settings in joints.value.items():
        if name not in joint_names or not isinstance(settings.value, dict):
            continue  # the description's loading reports these
        node = settings.value.get("logged_effort")
        if node is None:
            continue
        found, more = _logged_effort(node, f"joints.{name}.logged_effort")
        problems += more
        if found is not None:
            out[name] = found
    if problems:
        raise DescriptionError(problems)
    return out
