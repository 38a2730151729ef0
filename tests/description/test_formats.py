"""ctcgen.description.formats: the format told by the text alone (the root element, xacro
markup, YAML otherwise), the formats ctcgen does not read refused in one line, malformed
XML at its place, and standard input read once."""
from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from ctcgen.core.errors import DescriptionError
from ctcgen.description import formats, load_description
from ctcgen.description.urdf import load_urdf

from helpers import ROOT

URDF = ROOT / "examples" / "rrbot.urdf"


def test_the_root_element_and_xacro_markup_tell_the_format() -> None:
    expanded = URDF.read_text().replace('<robot name="rrbot"', '<robot name="rrbot" '
                                        'xmlns:xacro="http://www.ros.org/wiki/xacro"')
    assert formats.detect(expanded) == "urdf"  # xacro's namespace alone: an expanded URDF
    assert formats.detect(expanded.replace('name="elbow"', 'name="${prefix}elbow"')) == "xacro"
    prolog = '\ufeff<?xml version="1.0"?>\n<!-- a comment -->\n<!DOCTYPE mujoco>\n'
    assert formats.detect(prolog + "<mujoco/>") == "mjcf"
    assert formats.detect(prolog.replace("mujoco", "sdf") + "<sdf/>") == "sdf"
    assert formats.detect("name: pendulum\njoints: []\n") == "yaml"


@pytest.mark.parametrize("text, message", [
    ('<sdf version="1.7"><model name="m"/></sdf>',
     "robot.x:1:1: (format): this is an SDFormat <sdf> model, which ctcgen does not read; "
     "convert it to a URDF: gz sdf -p model.sdf > model.urdf"),
    ("<model><link/></model>",
     "robot.x:1:1: (format): this is an XML document with the root element <model>, which "
     "ctcgen does not read; ctcgen reads a URDF (<robot>)"),
    ("<robot><link></robot>", "robot.x:1:16: (xml): malformed XML: mismatched tag"),
], ids=["sdf", "unknown_root", "malformed"])
def test_an_unread_format_is_one_line(text: str, message: str, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    Path("robot.x").write_text(text)
    with pytest.raises(DescriptionError) as info:
        load_description("robot.x")
    assert str(info.value).startswith(message) and len(str(info.value).splitlines()) == 1


def test_standard_input_is_read_once(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(formats, "_STDIN", {})
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(URDF.read_bytes())))
    first = load_description("-")
    assert first == load_urdf(URDF).__class__(**{**vars(load_urdf(URDF)), "source": "<stdin>"})
    assert load_description("-") == first  # served from memory: the pipe is drained
    monkeypatch.setattr(formats, "_STDIN", {})
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"  \n")))
    with pytest.raises(DescriptionError, match=r"^<stdin>:1:1: \(file\): standard input is "
                                               r"empty"):
        load_description("-")
