"""ctcgen.description.nodes: the YAML reader's Node trees carry the 1-based line and
column of each value and key, FieldReader collects every problem (not the first) at
those positions, and the guards (tags, duplicate keys, depth, encoding) refuse with a
located problem. Exact expected values, worked out from the texts below."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from ctcgen.core.errors import DescriptionError, Problem
from ctcgen.description.nodes import (
    MAX_DEPTH,
    FieldReader,
    compose_document,
    number_problem,
    read_text,
)

TEXT = "name: arm\nlinks:\n  - mass: 2*3\n    com: [0, 0.5]\n"


def _compose(text: str) -> tuple[FieldReader, object]:
    reader = FieldReader("f.yaml")
    return reader, compose_document(text, "f.yaml", reader, "write a robot")


def test_nodes_carry_line_and_column_of_values_and_keys() -> None:
    reader, root = _compose(TEXT)
    assert reader.problems == []
    assert root.kind == "mapping" and (root.line, root.col) == (1, 1)
    assert root.key_pos == {"name": (1, 1), "links": (2, 1)}
    name, links = root.value["name"], root.value["links"]
    assert (name.value, name.line, name.col, name.kind) == ("arm", 1, 7, "scalar")
    assert links.kind == "list" and (links.line, links.col) == (3, 3)
    link = links.value[0]
    assert link.key_pos == {"mass": (3, 5), "com": (4, 5)}
    assert [(v.value, v.line, v.col) for v in link.value["com"].value] == \
        [("0", 4, 11), ("0.5", 4, 14)]


def test_field_reader_collects_every_problem_at_its_position() -> None:
    reader, root = _compose(TEXT)
    link = root.value["links"].value[0]
    assert reader.number(link.value["mass"], "links[0].mass", minimum=0.0) == 6.0
    assert reader.vector(link.value["com"], "links[0].com") is None
    assert reader.mapping(link, "links[0]", {"mass": True, "comm": False, "inertia": True},
                          "{mass: 1}")
    assert reader.number(root.value["name"], "name") is None
    assert [str(p) for p in reader.problems] == [
        "f.yaml:4:10: links[0].com: expected 3 numbers, got 2 numbers; write e.g. [0, 0, 1]",
        "f.yaml:4:5: links[0].com: unknown key; did you mean 'comm'?",
        "f.yaml:3:5: links[0]: missing required key 'inertia'; add inertia: ...",
        "f.yaml:1:7: name: unknown name 'arm'; allowed names are e, pi, tau; write e.g. 1.0",
    ]


def test_number_problem_is_the_rule_for_every_number() -> None:
    assert number_problem(0.0, "0", minimum=0.0) is None
    assert number_problem(0.0, "0", minimum=0.0, strict_min=True) == \
        ("must be > 0, got 0", "write a value > 0")
    assert number_problem(-0.5, "-1/2", minimum=0.0) == \
        ("must be >= 0, got -0.5", "write a value >= 0")
    assert number_problem(math.inf, ".inf", example="2.0") == \
        (".inf is not a finite number", "write e.g. 2.0")
    reader, root = _compose("a: .nan\n")
    assert reader.number(root.value["a"], "a") is None
    assert [str(p) for p in reader.problems] == \
        ["f.yaml:1:4: a: .nan is not a finite number; write e.g. 1.0"]


def test_tags_and_duplicate_keys_are_problems_not_values() -> None:
    reader, root = _compose("a: !!python/name:os.system x\nb: 1\nb: 2\n")
    assert root.value["a"].rejected and root.value["a"].value is None
    assert [(p.line, p.col, p.field) for p in reader.problems] == [(1, 4, "a"), (3, 1, "b")]
    assert "is not allowed" in reader.problems[0].problem
    reader.error(root.value["a"], "a", "a second message about a rejected value")
    assert len(reader.problems) == 2  # a rejected node is reported once


def test_syntax_errors_depth_and_encoding_are_located() -> None:
    with pytest.raises(DescriptionError) as info:
        _compose("a: [1, 2\nb: 3\n")
    (p,) = info.value.problems
    assert (p.path, p.field) == ("f.yaml", "(syntax)") and p.problem.startswith("YAML syntax")
    deep = "a: " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1) + "\n"
    with pytest.raises(DescriptionError) as info:  # the document's mapping is level 1
        _compose(deep)
    assert info.value.problems == [Problem("f.yaml", 1, 3 + MAX_DEPTH, "(syntax)",
                                           f"YAML nests more than {MAX_DEPTH} levels deep",
                                           "a robot description nests a few levels")]
    with pytest.raises(DescriptionError) as info:
        _compose("")
    assert info.value.problems == [Problem("f.yaml", 1, 1, "(document)", "file is empty",
                                           "write a robot")]


def test_read_text_locates_a_byte_that_is_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "x.yaml"
    path.write_bytes(b"name: a\nlinks: \xff\n")
    with pytest.raises(DescriptionError) as info:
        read_text(path)
    (p,) = info.value.problems
    assert (p.path, p.line, p.col, p.field) == (str(path), 2, 8, "(file)")
    assert p.problem.startswith("not UTF-8 text")
    path.write_text("name: b\n")
    assert read_text(path) == ("name: b\n", str(path))
    with pytest.raises(DescriptionError, match="cannot read"):
        read_text(tmp_path / "missing.yaml")
