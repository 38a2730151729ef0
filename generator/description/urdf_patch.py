"""The dynamic parameters of a description written back into the user's own URDF.

:func:`patch_urdf` edits the text of a URDF in place: for each link whose mass, COM or
inertia differ from what the file says, the values of its ``<inertial>`` (``<mass
value>``, ``<origin xyz>``, ``<inertia ixx .. izz>``; the inertia expressed in the
file's own inertial frame, its ``rpy`` kept); for each moving joint whose friction
differs, its ``<dynamics damping friction>``. Everything else (visuals, meshes,
``<ros2_control>``, comments, attribute order and quoting, indentation, line endings)
stays byte for byte: the edits are located through expat's byte positions in the file
and replace attribute values only, or insert (a missing ``<inertial>``, ``<origin>``,
``<dynamics>`` or attribute, indented like its siblings) or remove (the ``<inertial>``
of a link that became massless) whole elements. What a URDF cannot hold, each joint's
armature, goes into an overlay (:func:`overlay_text`, docs/description.md "Overlays"):
``ctcgen build PATCHED.urdf --overlay PATCHED.ctcgen.yaml`` is then the description.

Numbers are written as Python's repr (read back, the same double). The values are compared
with what the file itself says (not with the description the fit started from, which an
overlay may have changed), so an unchanged link or joint keeps its bytes too. The file
must have the description's links and joints (by name).
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.parsers import expat

import numpy as np

from ..core.errors import UsageError
from ..core.spatial import rpy_matrix
from .robot import Joint, Link, RobotDescription


@dataclass
class _Span:
    """One element of the file: its tag, byte range (``start`` at '<', ``end`` after
    its last '>'), the end of its start tag and its children."""

    tag: str
    start: int
    head_end: int
    end: int = -1
    attrs: dict[str, str] = field(default_factory=dict)
    children: list[_Span] = field(default_factory=list)

    def first(self, tag: str) -> _Span | None:
        return next((c for c in self.children if c.tag == tag), None)


def _tag_end(data: bytes, start: int) -> int:
    """The index after the '>' closing the tag that starts at ``start`` (quotes skipped)."""
    quote = 0
    for i in range(start, len(data)):
        ch = data[i]
        if quote:
            if ch == quote:
                quote = 0
        elif ch in b"\"'":
            quote = ch
        elif ch == ord(">"):
            return i + 1
    raise ValueError("unterminated tag")


def _parse(data: bytes, path: str) -> _Span:
    """The robot's element tree with byte positions (links, joints and their children
    down to two levels)."""
    parser = expat.ParserCreate()
    stack: list[_Span] = []
    root: list[_Span] = []

    def refuse(*_: object) -> None:
        raise UsageError(f"{path}: has a DTD or entity declarations; --patch edits plain "
                         "URDF only")

    def start(tag: str, attrs: dict[str, str]) -> None:
        at = parser.CurrentByteIndex
        el = _Span(tag, at, _tag_end(data, at), attrs=dict(attrs))
        if stack:
            stack[-1].children.append(el)
        else:
            root.append(el)
        stack.append(el)

    def end(tag: str) -> None:
        el = stack.pop()
        at = parser.CurrentByteIndex
        el.end = _tag_end(data, at) if data.startswith(b"</", at) else el.head_end

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise UsageError(f"{path}:{exc.lineno}:{exc.offset + 1}: not well-formed XML "
                         f"({expat.ErrorString(exc.code)}); --patch needs the URDF the "
                         "description was read from") from None
    if not root or root[0].tag != "robot":
        raise UsageError(f"{path}: the root element is not <robot>; --patch needs a URDF")
    return root[0]


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v: object) -> str:
    return " ".join(_num(x) for x in v)  # type: ignore[attr-defined]


class _Edits:
    """Byte-range replacements of ``data``, applied at once."""

    def __init__(self, data: bytes):
        self.data = data
        self.edits: list[tuple[int, int, bytes]] = []

    def attr(self, el: _Span, name: str, value: str) -> None:
        """Set attribute ``name`` of ``el`` to ``value``: its value replaced where the
        start tag has it, else the attribute appended before the tag's end."""
        head = self.data[el.start:el.head_end]
        m = re.search(rb"\s" + re.escape(name.encode()) + rb"\s*=\s*(\"[^\"]*\"|'[^']*')", head)
        if m:
            a, b = el.start + m.start(1) + 1, el.start + m.end(1) - 1
            self.edits.append((a, b, _escape(value)))
        else:
            close = el.head_end - (2 if head.endswith(b"/>") else 1)
            while close > el.start and self.data[close - 1:close].isspace():
                close -= 1
            self.edits.append((close, close, b" " + name.encode() + b'="' + _escape(value)
                               + b'"'))

    def insert_child(self, parent: _Span, text: str, first: bool = False) -> None:
        """Insert the element ``text`` into ``parent`` (first or last), on a line of its
        own indented as its children are (or one step deeper than ``parent``), or beside
        them where they share the parent's line."""
        indent, newline = self._indent(parent)
        body = text.encode()
        if parent.head_end == parent.end:  # <x/>: open it
            tag = parent.tag.encode()
            head = self.data[parent.start:parent.head_end - 2].rstrip()
            outer = self._line_indent(parent.start)
            self.edits.append((parent.start, parent.end, head + b">" + newline + indent + body
                               + newline + outer + b"</" + tag + b">"))
            return
        at = parent.head_end if first or not parent.children else parent.children[-1].end
        if parent.children and b"\n" not in self.data[parent.head_end:parent.children[0].start]:
            self.edits.append((at, at, body))  # children on the parent's line: so is this one
            return
        self.edits.append((at, at, newline + indent + body))

    def remove(self, el: _Span) -> None:
        """Remove ``el`` with the blank that precedes it on its line (and the line break
        before, when it was alone on its line)."""
        a = el.start
        while a > 0 and self.data[a - 1:a] in (b" ", b"\t"):
            a -= 1
        if a > 0 and self.data[a - 1:a] == b"\n":
            a -= 1
            if a > 0 and self.data[a - 1:a] == b"\r":
                a -= 1
        self.edits.append((a, el.end, b""))

    def _line_indent(self, at: int) -> bytes:
        line_start = self.data.rfind(b"\n", 0, at) + 1
        m = re.match(rb"[ \t]*", self.data[line_start:at])
        return m.group(0) if m else b""

    def _indent(self, parent: _Span) -> tuple[bytes, bytes]:
        newline = b"\r\n" if b"\r\n" in self.data else b"\n"
        if parent.children:
            return self._line_indent(parent.children[0].start), newline
        outer = self._line_indent(parent.start)
        step = b"\t" if outer.startswith(b"\t") else b"  "
        return outer + step, newline

    def apply(self) -> bytes:
        out, last = [], len(self.data)
        for a, b, text in sorted(self.edits, key=lambda e: (e[0], e[1]), reverse=True):
            if b > last:
                raise AssertionError("overlapping edits")
            out.append(self.data[b:last])
            out.append(text)
            last = a
        out.append(self.data[:last])
        return b"".join(reversed(out))


def _escape(value: str) -> bytes:
    return value.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;").encode()


def _floats(text: str | None, n: int) -> tuple[float, ...]:
    if text is None:
        return (0.0,) * n
    parts = text.split()
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        return (math.nan,) * n
    return values if len(values) == n else (math.nan,) * n


def _inertial(edits: _Edits, link_el: _Span, link: Link) -> None:
    """Rewrite (or add, or remove) the ``<inertial>`` of ``link_el`` for ``link``."""
    inertial = link_el.first("inertial")
    massless = link.mass == 0 and not any(link.com) and not any(link.inertia)
    if massless:
        if inertial is not None:
            edits.remove(inertial)
        return
    origin = inertial.first("origin") if inertial is not None else None
    rpy = _floats(origin.attrs.get("rpy") if origin is not None else None, 3)
    if not all(math.isfinite(r) for r in rpy):
        rpy = (0.0, 0.0, 0.0)
    R = rpy_matrix((rpy[0], rpy[1], rpy[2]))
    I0 = R.T @ link.inertia_matrix() @ R if any(rpy) else link.inertia_matrix()
    I0 = 0.5 * (I0 + I0.T)
    values = {"ixx": I0[0, 0], "ixy": I0[0, 1], "ixz": I0[0, 2], "iyy": I0[1, 1],
              "iyz": I0[1, 2], "izz": I0[2, 2]}
    if inertial is None:
        inertia = " ".join(f'{k}="{_num(v)}"' for k, v in values.items())
        text = (f'<inertial><origin xyz="{_vec(link.com)}" rpy="0 0 0"/><mass '
                f'value="{_num(link.mass)}"/><inertia {inertia}/></inertial>')
        edits.insert_child(link_el, text, first=True)
        return
    if origin is None:
        edits.insert_child(inertial, f'<origin xyz="{_vec(link.com)}" rpy="0 0 0"/>',
                           first=True)
    else:
        edits.attr(origin, "xyz", _vec(link.com))
    mass = inertial.first("mass")
    if mass is None:
        edits.insert_child(inertial, f'<mass value="{_num(link.mass)}"/>')
    else:
        edits.attr(mass, "value", _num(link.mass))
    inertia_el = inertial.first("inertia")
    if inertia_el is None:
        edits.insert_child(inertial, "<inertia " + " ".join(
            f'{k}="{_num(v)}"' for k, v in values.items()) + "/>")
    else:
        for k, v in values.items():
            edits.attr(inertia_el, k, _num(v))


def _dynamics(edits: _Edits, joint_el: _Span, joint: Joint) -> None:
    """Rewrite (or add) the ``<dynamics damping friction>`` of ``joint_el``."""
    dyn = joint_el.first("dynamics")
    if dyn is None:
        edits.insert_child(joint_el, f'<dynamics damping="{_num(joint.viscous)}" '
                                     f'friction="{_num(joint.coulomb)}"/>')
        return
    edits.attr(dyn, "damping", _num(joint.viscous))
    edits.attr(dyn, "friction", _num(joint.coulomb))


def _file_values(link_el: _Span) -> tuple[float, np.ndarray, np.ndarray]:
    """What the file says of a link: mass, COM (3,) and inertia about the COM (3, 3) in
    the link frame (NaN where a value does not parse)."""
    inertial = link_el.first("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    origin, mass, inertia = (inertial.first(t) for t in ("origin", "mass", "inertia"))
    xyz = _floats(origin.attrs.get("xyz") if origin is not None else None, 3)
    rpy = _floats(origin.attrs.get("rpy") if origin is not None else None, 3)
    m = _floats(mass.attrs.get("value") if mass is not None else None, 1)[0]
    i = {k: _floats(inertia.attrs.get(k, "nan") if inertia is not None else "nan", 1)[0]
         for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I0 = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                   [i["ixz"], i["iyz"], i["izz"]]])
    if all(math.isfinite(r) for r in rpy) and any(rpy):
        R = rpy_matrix((rpy[0], rpy[1], rpy[2]))
        I0 = R @ I0 @ R.T
    return m, np.array(xyz), I0


def _close(a: object, b: object) -> bool:
    """Equal to rounding (the file's inertia rotated by its rpy and back)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(x - y) <= 1e-12 * max(1e-300, float(np.max(np.abs(y)))))) \
        if np.all(np.isfinite(x)) else False


def patch_urdf(text: str, path: str, identified: RobotDescription
               ) -> tuple[str, tuple[str, ...]]:
    """``text`` (the URDF ``path``) with the links' and joints' dynamic parameters of
    ``identified`` where they differ from what the file says: (the patched text, the
    names of the links and joints changed).

    Raises
    ------
    UsageError
        When the file is not plain, well-formed URDF, or lacks a link or joint of the
        description.
    """
    data = text.encode("utf-8")
    robot = _parse(data, path)
    links = {el.attrs.get("name"): el for el in robot.children if el.tag == "link"}
    joints = {el.attrs.get("name"): el for el in robot.children if el.tag == "joint"}
    missing = [f"link {lk.name!r}" for lk in identified.links if lk.name not in links]
    missing += [f"joint {j.name!r}" for j in identified.joints
                if j.type != "fixed" and j.name not in joints]
    if missing:
        raise UsageError(f"{path}: has no {', '.join(missing)} of the description "
                         f"{identified.name!r}; --patch the URDF that ROBOT was read from")
    edits, changed = _Edits(data), []
    for lk in identified.links:
        m, com, inertia = _file_values(links[lk.name])
        if _close(m, lk.mass) and _close(com, lk.com) and _close(inertia, lk.inertia_matrix()):
            continue
        _inertial(edits, links[lk.name], lk)
        changed.append(lk.name)
    for j in identified.joints:
        if j.type == "fixed":
            continue
        dyn = joints[j.name].first("dynamics")
        attrs = dyn.attrs if dyn is not None else {}
        damping = _floats(attrs.get("damping", "0"), 1)[0]
        friction = _floats(attrs.get("friction", "0"), 1)[0]
        if _close(damping, j.viscous) and _close(friction, j.coulomb):
            continue
        _dynamics(edits, joints[j.name], j)
        changed.append(j.name)
    return edits.apply().decode("utf-8"), tuple(changed)


def overlay_text(identified: RobotDescription, header: str = "") -> str:
    """The overlay that holds what a URDF cannot: every moving joint's armature."""
    lines = [f"# {ln}".rstrip() for ln in header.splitlines()] if header else []
    lines.append("joints:")
    for j in identified.joints:
        if j.type != "fixed":
            lines.append(f"  {_quoted(j.name)}: {{armature: {_num(j.armature)}}}")
    return "\n".join(lines) + "\n"


def overlay_path(out: str | os.PathLike[str]) -> Path:
    """The overlay written beside the patched URDF ``out``: NAME.ctcgen.yaml for
    NAME.urdf."""
    out = Path(out)
    stem = out.name.removesuffix(".urdf")
    return out.with_name(stem + ".ctcgen.yaml")


def check_patch_target(out: str | os.PathLike[str], inputs: tuple[str, ...], force: bool,
                       marker: str) -> None:
    """``-o`` with ``--patch``: neither an input (the robot, the URDF, a log) nor, unless
    ``force``, a file that an earlier ``--patch`` did not write (its overlay beside it
    carries ``marker``)."""
    from ..core.files import check_output_file, written_by_ctcgen

    out = Path(out)
    for src in inputs:
        if os.path.abspath(out) == os.path.abspath(src) or (
                out.exists() and Path(src).exists() and out.samefile(src)):
            raise UsageError(f"{out}: -o is the input file {src}; give another -o (the patched "
                             "URDF is a new file beside yours)")
    check_output_file(out, "-o")
    overlay = overlay_path(out)
    check_output_file(overlay, "-o's overlay")
    ours = written_by_ctcgen(overlay, marker)
    for path in (out, overlay):
        if path.exists() and not force and not ours:
            raise UsageError(f"{path}: exists and was not written by ctcgen identify --patch "
                             f"(no '{marker}' overlay beside it); refusing to overwrite it: "
                             "give another -o, or --force to overwrite")


def xacro_hints(sources: dict[str, str], expanded: str, shown: str,
                identified: RobotDescription) -> list[str]:
    """Where a xacro's value can be traced to a property, the property to change: a
    ``<xacro:property name="P" value="NUMBER"/>`` used as the whole ``${P}`` of a
    ``<mass value>`` or a ``<dynamics damping|friction>``, whose number is what the
    expansion says of links or joints that the fit changed. One line each,
    ``FILE:LINE: property P = OLD: ... -> NEW``."""
    from .urdf import urdf_description

    original = urdf_description(expanded, shown)
    prop = re.compile(r"<xacro:property\s[^>]*?name\s*=\s*[\"']([A-Za-z_]\w*)[\"'][^>]*?"
                      r"value\s*=\s*[\"']\s*([-+0-9.eE]+)\s*[\"']")
    uses = {"mass": re.compile(r"<mass\s[^>]*?value\s*=\s*[\"']\$\{(\w+)\}[\"']"),
            "damping": re.compile(r"<dynamics\s[^>]*?damping\s*=\s*[\"']\$\{(\w+)\}[\"']"),
            "friction": re.compile(r"<dynamics\s[^>]*?friction\s*=\s*[\"']\$\{(\w+)\}[\"']")}
    # one level of macros: <xacro:rod mass="${upper_mass}"/> of a macro whose
    # <mass value="${mass}"/> uses its parameter directly
    used = {k: {n for src in sources.values() for n in rx.findall(src)}
            for k, rx in uses.items()}
    for src in sources.values():
        for tag in re.finditer(r"<xacro:[\w.]+\s[^>]*>", src):
            for param, prop_name in re.findall(r"\b(\w+)\s*=\s*[\"']\$\{(\w+)\}[\"']",
                                               tag.group(0)):
                for names in used.values():
                    if param in names:
                        names.add(prop_name)
    hints = []
    for path, body in sources.items():
        for m in prop.finditer(body):
            name, text = m.group(1), m.group(2)
            try:
                value = float(text)
            except ValueError:
                continue
            kinds = {k for k, names in used.items() if name in names}
            changes = []
            for kind in sorted(kinds):
                if kind == "mass":
                    pairs = [(lk.name, original.link(lk.name).mass, lk.mass)
                             for lk in identified.links
                             if any(o.name == lk.name for o in original.links)]
                else:
                    attr = "viscous" if kind == "damping" else "coulomb"
                    old = {j.name: getattr(j, attr) for j in original.joints}
                    pairs = [(j.name, old[j.name], getattr(j, attr)) for j in identified.joints
                             if j.name in old and j.type != "fixed"]
                changes += [f"{kind} of {n} {b:.6g}" for n, a, b in pairs
                            if a == value and not _close(a, b)]
            if changes:
                line = body.count("\n", 0, m.start()) + 1
                hints.append(f"{path}:{line}: xacro property {name} = {text}: identified "
                             + ", ".join(changes))
    return hints


def write_patched(urdf: str | os.PathLike[str], out: str | os.PathLike[str],
                  identified: RobotDescription, header: str,
                  extra: dict[str, Any] | None = None
                  ) -> tuple[Path, tuple[str, ...], list[str]]:
    """Patch the URDF file ``urdf`` (:func:`patch_urdf`) into ``out`` and write the
    overlay (:func:`overlay_text`, with ``header``) beside it, each atomically: (the
    overlay's path, the links and joints changed, the xacro properties to change). A
    xacro ``urdf`` is expanded (``extra``: its arguments and packages) and the expansion
    patched; the overlay's header lists the xacro properties to change
    (:func:`xacro_hints`; none for a URDF)."""
    from ..core.files import atomic_write

    urdf = Path(urdf)
    try:
        raw = urdf.read_bytes()
    except OSError as exc:
        raise UsageError(f"{urdf}: --patch: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"{urdf}: --patch: not UTF-8 text") from None
    hints: list[str] = []
    from .formats import detect

    if detect(text, str(urdf)) == "xacro":
        from .xacro_format import ARGS, PACKAGES, expand

        sources: dict[str, str] = {}
        text = expand(text, str(urdf), (extra or {}).get(ARGS) or {},
                      (extra or {}).get(PACKAGES) or {}, sources)
        hints = xacro_hints(sources, text, str(urdf), identified)
        header += (f"\n{Path(out).name}: the expansion of {urdf.name}, patched; to keep the "
                   f"xacro, change it:" + "".join(f"\n  {h}" for h in hints) if hints else
                   f"\n{Path(out).name}: the expansion of {urdf.name}, patched (no value "
                   "traced to a xacro property: change the xacro where it makes them)")
    patched, changed = patch_urdf(text, str(urdf), identified)
    overlay = overlay_path(out)
    body = overlay_text(identified, header + f"\nArmature of {Path(out).name}, which URDF "
                        f"cannot hold: ctcgen build {Path(out).name} --overlay {overlay.name}")
    atomic_write(out, lambda fh: fh.write(patched.encode("utf-8")), binary=True)
    atomic_write(overlay, lambda fh: fh.write(body))
    return overlay, changed, hints


def _quoted(text: str) -> str:
    import json

    return json.dumps(text)


__all__ = ["check_patch_target", "overlay_path", "overlay_text", "patch_urdf",
           "write_patched", "xacro_hints"]
