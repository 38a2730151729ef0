"""ctcgen.description.loader: the reader is chosen by the content (a suffix says nothing),
standard input is ``-``, the overlay and the settling time are merged onto either
reader's result, and the result equals the reader called directly."""
from __future__ import annotations

import io
import shutil
import sys
from pathlib import Path

import pytest

from ctcgen.core.errors import DescriptionError
from ctcgen.description import formats, load_description
from ctcgen.description.urdf import load_urdf
from ctcgen.description.yaml_format import parse_description

from helpers import ROOT

URDF = ROOT / "examples" / "rrbot.urdf"
YAML = ROOT / "examples" / "pendulum.yaml"


def test_the_content_chooses_the_reader(tmp_path: Path) -> None:
    for name in ("RRBOT.URDF", "rrbot.yaml", "rrbot.xml", "rrbot"):  # any name, any case
        path = tmp_path / name
        shutil.copy(URDF, path)
        assert load_description(path) == load_urdf(path)
    yaml_named_urdf = tmp_path / "pendulum.urdf"
    shutil.copy(YAML, yaml_named_urdf)
    assert load_description(yaml_named_urdf) == parse_description(YAML.read_text(),
                                                                   str(yaml_named_urdf))
    expanded = URDF.read_text().replace('<robot name="rrbot"', '<robot name="rrbot" '
                                        'xmlns:xacro="http://www.ros.org/wiki/xacro"')
    assert formats.detect(expanded) == "urdf"  # xacro's namespace alone: an expanded URDF
    assert formats.detect(expanded.replace('name="elbow"', 'name="${prefix}elbow"')) == "xacro"
    prolog = '\ufeff<?xml version="1.0"?>\n<!-- a comment -->\n<!DOCTYPE mujoco>\n'
    assert formats.detect(prolog + "<mujoco/>") == "mjcf"
    assert formats.detect(prolog.replace("mujoco", "sdf") + "<sdf/>") == "sdf"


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


@pytest.mark.parametrize("path", [URDF, YAML], ids=["urdf", "yaml"])
def test_overlay_and_settling_time_reach_either_reader(path: Path, tmp_path: Path) -> None:
    plain = load_description(path)
    joint = plain.joint_names[0]
    overlay = tmp_path / "ov.yaml"
    overlay.write_text(f"name: renamed\njoints:\n  {joint}: {{armature: 0.25}}\n"
                       "controller: {settling_time: 2.0}\n")
    merged = load_description(path, overlay=overlay)
    assert merged.name == "renamed"
    assert [j.armature for j in merged.joints if j.name == joint] == [0.25]
    assert merged.controller.settling_time == (2.0,) * plain.nq
    both = load_description(path, overlay=overlay, settling_time=0.5)  # after the overlay
    assert both.controller.settling_time == (0.5,) * plain.nq
    assert load_description(path, settling_time=0.75).controller.settling_time == \
        (0.75,) * plain.nq
    assert load_description(path).controller == plain.controller  # nothing cached


def test_a_bad_overlay_value_is_reported_in_the_overlay(tmp_path: Path) -> None:
    overlay = tmp_path / "ov.yaml"
    overlay.write_text("joints:\n  hinge: {armature: -1}\n")
    with pytest.raises(DescriptionError) as info:
        load_description(YAML, overlay=overlay)
    assert str(info.value).startswith(f"{overlay}:2:")
