"""The hardened YAML reader: text -> :class:`Node` trees with line and column, and
:class:`FieldReader`, the schema checks that collect every problem.

Used by the description (:mod:`ctcgen.description.yaml_format`), its overlays
(:mod:`ctcgen.description.overlay`), scenarios (:mod:`ctcgen.commands.scenario`) and the URDF
reader, which
builds the same trees from XML. Guards: the file size (MAX_FILE_BYTES), the nesting
depth (MAX_DEPTH, checked before PyYAML's recursive composer runs), the number of
values after alias expansion (MAX_NODES), and only the standard tags. XML (URDF, MJCF, ...)
is checked by :func:`check_xml` before any parser that expands entities sees it.
"""
from __future__ import annotations

import difflib
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from ..core.errors import DescriptionError, Problem
from ..core.expressions import ExpressionError, evaluate
from .robot import Snapped

#: How standard input is named in messages and manifests (its path is ``-``).
STDIN_SHOWN = "<stdin>"
MAX_FILE_BYTES = 4 * 1024 * 1024
MAX_NODES = 200_000
MAX_DEPTH = 64
_STANDARD_TAGS = {
    "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null", "tag:yaml.org,2002:map",
    "tag:yaml.org,2002:seq",
}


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
        outer = (*outer, id(node))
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


class FieldReader:
    """Schema checks on :class:`Node` trees; collects every problem."""

    def __init__(self, path: str):
        self.path = path
        self.problems: list[Problem] = []
        self.warnings: list[str] = []
        #: values read as the exact number they are within ANGLE_SNAP of (validation's)
        self.snapped: list[Snapped] = []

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
            self.error(node, where, f"expected a number, got a {node.kind}",
                       f"write e.g. {example}")
            return None
        text = node.value.strip()
        if text.lower() in {"nan", ".nan", "inf", ".inf", "-inf", "-.inf", "+inf", "+.inf"}:
            found = number_problem(math.nan, text, example=example)
            assert found is not None
            self.error(node, where, *found)
            return None
        try:
            value = evaluate(text)
        except ExpressionError as exc:
            self.error(node, where, str(exc), f"write e.g. {example}")
            return None
        problem = number_problem(value, text, minimum=minimum, strict_min=strict_min,
                                 example=example)
        if problem is not None:
            self.error(node, where, *problem)
            return None
        return value

    def vector(self, node: Node, where: str,
               example: str = "[0, 0, 1]") -> tuple[float, float, float] | None:
        if not isinstance(node.value, list) or len(node.value) != 3:
            count = len(node.value) if isinstance(node.value, list) else 0
            got = (f"{count} number" + ("" if count == 1 else "s")) \
                if isinstance(node.value, list) else f"a {node.kind}"
            self.error(node, where, f"expected 3 numbers, got {got}", f"write e.g. {example}")
            return None
        x, y, z = [self.number(v, f"{where}[{i}]", example="0.0")
                   for i, v in enumerate(node.value)]
        if x is None or y is None or z is None:
            return None
        return float(x), float(y), float(z)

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


def number_problem(value: float, shown: str, *, minimum: float | None = None,
                   strict_min: bool = False, example: str = "1.0") -> tuple[str, str] | None:
    """Why ``value`` (written ``shown``) is not an accepted number: (problem, fix), or
    None. The rule of every number of a description, and of the values the Python
    kernel's helpers take (``Kernel.add_payload``)."""
    if not math.isfinite(value):
        return f"{shown} is not a finite number", f"write e.g. {example}"
    if minimum is not None and (value < minimum or (strict_min and value == minimum)):
        rel = ">" if strict_min else ">="
        return f"must be {rel} {minimum:g}, got {value:g}", f"write a value {rel} {minimum:g}"
    return None


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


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


def check_xml(text: str, shown: str) -> Any:
    """The root element of XML ``text`` (an ``xml.etree`` element), parsed by
    ``defusedxml``, which refuses DTDs, entity definitions and external references
    before anything expands them; malformed XML is refused at its line and column."""
    import xml.etree.ElementTree as ET

    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    try:
        return DET.fromstring(text.encode("utf-8"))
    except DefusedXmlException as exc:
        line = next((i for i, ln in enumerate(text.splitlines(), 1)
                     if "<!ENTITY" in ln or "<!DOCTYPE" in ln), 1)
        raise DescriptionError([Problem(shown, line, 1, "(xml)",
                                        f"{type(exc).__name__}: DTDs and entities are not "
                                        "allowed in a robot description",
                                        "remove the <!DOCTYPE> and <!ENTITY> declarations")]
                               ) from None
    except ET.ParseError as exc:
        line, col = exc.position
        raise DescriptionError([Problem(shown, line, col + 1, "(xml)",
                                        f"malformed XML: {str(exc).split(':')[0]}",
                                        "check that every tag is closed and quoted")]) from None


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
                assert mark is not None  # the parser marks every event it emits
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
