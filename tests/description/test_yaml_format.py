"""ctcgen.description.yaml_format: to_yaml writes a description that parse_description
reads back equal (every float bit for bit), for every example and the URDF example,
and parse_description reports problems at the text's positions."""
from __future__ import annotations

import dataclasses

import pytest

from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description
from ctcgen.description.yaml_format import parse_description, to_yaml

from helpers import ROOT

SOURCES = sorted(p.name for p in (ROOT / "examples").iterdir()
                 if p.suffix in {".yaml", ".urdf"} and not p.stem.endswith("_scenario"))


@pytest.mark.parametrize("name", SOURCES)
def test_to_yaml_reads_back_equal(name: str) -> None:
    desc = load_description(ROOT / "examples" / name)
    text = to_yaml(desc, header=f"from {name}\n\nsecond line")
    assert text.splitlines()[:3] == [f"# from {name}", "#", "# second line"]
    again = parse_description(text, "again.yaml")
    assert again.source == "again.yaml"  # the path given, for messages
    assert dataclasses.replace(again, source=desc.source) == desc
    assert again.sha256 == desc.sha256


def test_floats_round_trip_bit_for_bit() -> None:
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    link = desc.links[0]
    odd = dataclasses.replace(link, mass=0.1 + 0.2, com=(1 / 3, -2e-300, 12345.678901234567))
    desc = dataclasses.replace(desc, links=(odd, *desc.links[1:]))
    back = parse_description(to_yaml(desc), "odd.yaml").links[0]
    assert back.mass == 0.30000000000000004 and back.mass.hex() == (0.1 + 0.2).hex()
    assert [x.hex() for x in back.com] == [x.hex() for x in odd.com]


def test_problems_are_reported_at_the_texts_positions() -> None:
    text = (ROOT / "examples" / "pendulum.yaml").read_text()
    lines = text.splitlines()
    (row,) = [i for i, line in enumerate(lines) if line.strip().startswith("mass:")][:1]
    col = lines[row].index("mass:") + len("mass: ") + 1
    lines[row] = lines[row][:col - 1] + "-1"
    with pytest.raises(DescriptionError) as info:
        parse_description("\n".join(lines) + "\n", "p.yaml")
    (p,) = info.value.problems
    assert (p.path, p.line, p.col, p.problem) == ("p.yaml", row + 1, col, "must be >= 0, got -1")
