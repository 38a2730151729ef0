"""Which format a description's text is in, told by what it holds, and the reader of each.

A file's suffix says little (``robot.urdf.xacro``, an MJCF ``scene.xml``, a
``robot_description`` piped in on standard input), so the format is told by the text:
the root element of an XML document (``<robot>``: URDF, or xacro when it holds xacro
markup; ``<mujoco>``: MJCF; ``<sdf>``: SDFormat), YAML otherwise. Each format is one
:class:`Format` in :data:`FORMATS`; a reader takes the text, the name shown in
messages and the :class:`ReadOptions`, and returns a validated description. A format
without a reader (``read`` None) is refused in one line that says what the text looks
like and how to convert it.

Standard input is the path ``-``; it is read once per process (:func:`read_source`),
so a command that loads the description twice sees the same text.
"""
from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..core.errors import DescriptionError, Problem, UsageError
from .nodes import MAX_FILE_BYTES, STDIN_SHOWN, check_xml, read_text
from .robot import RobotDescription

#: The path that means standard input.
STDIN = "-"


@dataclass(frozen=True)
class ReadOptions:
    """What every reader is given besides the text.

    ``strict``: inertia that breaks the triangle inequalities is an error; ``mimic``:
    "reject" or "independent" (URDF mimic joints, and couplings mapped like them);
    ``merge``: the overlay merger (:func:`ctcgen.description.overlay.overlay_merger`)
    or None; ``name``: a robot name that replaces the file's; ``extra``: options of one
    format (e.g. xacro arguments), by the format's own keys.
    """

    strict: bool = False
    mimic: str = "reject"
    merge: Callable[..., Any] | None = None
    name: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)


Reader = Callable[[str, str, ReadOptions], RobotDescription]


@dataclass(frozen=True)
class Format:
    """One description format: ``key`` as :func:`detect` returns it, what its text
    looks like (for messages), and its reader (None: refused, with ``convert``, how to
    convert it to a format ctcgen reads)."""

    key: str
    looks_like: str
    read: Reader | None = None
    convert: str = ""


def _read_yaml(text: str, shown: str, opts: ReadOptions) -> RobotDescription:
    from .yaml_format import parse_description

    return parse_description(text, shown, strict=opts.strict, merge=opts.merge)


def _read_urdf(text: str, shown: str, opts: ReadOptions) -> RobotDescription:
    from .urdf import urdf_description

    return urdf_description(text, shown, strict=opts.strict, mimic=opts.mimic,
                            name=opts.name, merge=opts.merge)


def _read_mjcf(text: str, shown: str, opts: ReadOptions) -> RobotDescription:
    from .mjcf import mjcf_description

    return mjcf_description(text, shown, strict=opts.strict, mimic=opts.mimic,
                            name=opts.name, merge=opts.merge)


def _read_xacro(text: str, shown: str, opts: ReadOptions) -> RobotDescription:
    from .xacro_format import read_xacro

    return read_xacro(text, shown, strict=opts.strict, mimic=opts.mimic, name=opts.name,
                      merge=opts.merge, extra=opts.extra)


#: Every format ctcgen tells apart, by :func:`detect`'s key. Readers are imported on use.
FORMATS: dict[str, Format] = {
    "yaml": Format("yaml", "a YAML description", _read_yaml),
    "urdf": Format("urdf", "a URDF <robot>", _read_urdf),
    "xacro": Format("xacro", "a xacro <robot> (xacro markup)", _read_xacro),
    "mjcf": Format("mjcf", "an MJCF <mujoco> model", _read_mjcf),
    "sdf": Format("sdf", "an SDFormat <sdf> model", None,
                  "convert it to a URDF: gz sdf -p model.sdf > model.urdf"),
    "xml": Format("xml", "an XML document of an unknown kind", None,
                  "ctcgen reads a URDF (<robot>), an MJCF (<mujoco>) or a YAML description"),
}

# What may come before an XML document's root element: a byte-order mark, an XML
# declaration, comments, processing instructions and a DOCTYPE (with its internal subset).
_PROLOG = re.compile(r"\A\ufeff?(?:\s+|<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^\[>]*(?:\[.*?\])?\s*>)*",
                     re.DOTALL)
#: xacro's namespace; its elements (``<xacro:macro>``) and substitutions (``${...}``,
#: ``$(...)``) make a ``<robot>`` xacro. The namespace declaration alone does not:
#: expanded URDFs keep it.
XACRO_NAMESPACE = "http://www.ros.org/wiki/xacro"
_SUBSTITUTION = re.compile(r"\$[{(]")


def detect(text: str, shown: str = "<string>") -> str:
    """The key in :data:`FORMATS` of ``text``'s format, from its content alone.

    XML is first checked for well-formedness and for DTDs and entities
    (:func:`check_xml`), so that no format's parser ever expands one.
    """
    start = _PROLOG.match(text)
    if not text[start.end() if start else 0:].startswith("<"):
        return "yaml"
    root = check_xml(text, shown)
    tag = root.tag.rsplit("}", 1)[-1]
    if tag == "robot":
        xacro = any(el.tag.startswith("{" + XACRO_NAMESPACE + "}") or
                    any(_SUBSTITUTION.search(v) for v in el.attrib.values())
                    for el in root.iter())
        return "xacro" if xacro else "urdf"
    return {"mujoco": "mjcf", "sdf": "sdf"}.get(tag, "xml")


#: Standard input's text, once read ("text"): a pipe can be read only once.
_STDIN: dict[str, str] = {}


def read_source(path: str | os.PathLike[str]) -> tuple[str, str]:
    """The text of a description and its name in messages; ``-`` is standard input
    (read once per process, then served from memory)."""
    if os.fspath(path) != STDIN:
        return read_text(path)
    if "text" not in _STDIN:
        if sys.stdin is None or sys.stdin.isatty():  # nothing piped in: do not wait for typing
            raise DescriptionError([Problem(STDIN_SHOWN, 1, 1, "(file)",
                                            "standard input is a terminal, not a description",
                                            "pipe one in, e.g. ros2 param get "
                                            "/robot_state_publisher robot_description "
                                            "--hide-type | ctcgen build - -o out")])
        raw = sys.stdin.buffer.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise DescriptionError([Problem(STDIN_SHOWN, 1, 1, "(file)",
                                            f"standard input holds more than {MAX_FILE_BYTES} "
                                            "bytes", "a robot description is a few kilobytes")])
        if not raw.strip():
            raise DescriptionError([Problem(STDIN_SHOWN, 1, 1, "(file)",
                                            "standard input is empty",
                                            "pipe a description in, e.g. ctcgen build - "
                                            "< robot.urdf")])
        try:
            _STDIN["text"] = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DescriptionError([Problem(STDIN_SHOWN, 1, 1, "(file)",
                                            f"not UTF-8 text ({exc.reason})",
                                            "pipe UTF-8 text")]) from None
        _check_ros_output(_STDIN["text"])
    return _STDIN["text"], STDIN_SHOWN


def _check_ros_output(text: str) -> None:
    """Refuse what ``ros2 param get`` / ``ros2 topic echo`` print without the option that
    leaves only the description: it would be read as (broken) YAML."""
    head = text.lstrip()[:200]
    for start, command, fix in (
            ("String value is:", "ros2 param get", "add --hide-type"),
            ("data:", "ros2 topic echo", "add --field data")):
        if head.startswith(start) and "<robot" in text:
            raise DescriptionError([Problem(
                STDIN_SHOWN, 1, 1, "(file)", f"this is {command}'s output with the "
                f"description inside ({start!r} first)", fix + ", which prints the "
                "description alone")])


#: The ``ReadOptions.extra`` keys each format takes (by FORMATS key), with the option
#: that gives each; another format given one refuses it (it would be ignored).
EXTRA_KEYS: dict[str, dict[str, str]] = {
    "xacro": {"xacro_args": "--xacro-arg", "packages": "--package"},
}


def read_description(text: str, shown: str, opts: ReadOptions) -> RobotDescription:
    """``text`` read by the reader of its format; a format without one is refused, and
    so are options of another format (``opts.extra``)."""
    fmt = FORMATS[detect(text, shown)]
    foreign = [k for k in opts.extra if opts.extra[k] and k not in EXTRA_KEYS.get(fmt.key, {})]
    if foreign:
        flags = [next((f[k] for f in EXTRA_KEYS.values() if k in f), k) for k in foreign]
        raise UsageError(f"{' and '.join(flags)}: {shown} is {fmt.looks_like}, which "
                         "takes no such option; drop it")
    if fmt.key == "xml":
        tag = check_xml(text, shown).tag.rsplit("}", 1)[-1]
        fmt = Format("xml", f"an XML document with the root element <{tag}>",
                     convert=fmt.convert)
    if fmt.read is None:
        raise DescriptionError([Problem(shown, 1, 1, "(format)",
                                        f"this is {fmt.looks_like}, which ctcgen does not "
                                        "read", fmt.convert)])
    return fmt.read(text, shown, opts)
