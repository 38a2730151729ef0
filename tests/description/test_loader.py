"""ctcgen.description.loader: the reader is chosen by the content (a suffix says nothing),
standard input is ``-``, the overlay and the settling time are merged onto either
reader's result, and the result equals the reader called directly."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description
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
