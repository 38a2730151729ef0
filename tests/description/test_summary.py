"""ctcgen.description.summary: what ``check`` lists as read (one line per joint and body,
from the description alone, so the same for every format) and as ignored (the reader's
list; a format whose every key is read says so)."""
from __future__ import annotations

from pathlib import Path

from ctcgen.description import load_description
from ctcgen.description.summary import ignored_lines, read_lines

from helpers import ROOT


def test_every_joint_and_body_is_one_line_in_its_units() -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    lines = read_lines(desc)
    assert lines[0] == "gravity [0, 0, -9.81] m/s^2"
    joints = [ln for ln in lines if ln.startswith("joint ")]
    bodies = [ln for ln in lines if ln.startswith("body ")]
    assert len(joints) == len(desc.joints) and len(bodies) == len(desc.links)
    (extend,) = [ln for ln in joints if ln.startswith("joint 'extend'")]
    assert "prismatic" in extend and "range [0, 0.2] m" in extend and "effort limit 100 N" \
        in extend and "viscous 5 N s/m" in extend and "armature 0.05 kg" in extend
    assert ignored_lines(desc) == ["nothing: everything in the file was read"]


def test_a_continuous_joint_and_the_urdf_readers_ignored_elements(tmp_path: Path) -> None:
    text = (ROOT / "examples" / "rrbot.urdf").read_text()
    text = text.replace('<link name="base">', '<link name="base"><visual><geometry><box size='
                        '"1 1 1"/></geometry></visual><visual/>', 1)
    text = text.replace("</robot>", '<gazebo reference="base"/></robot>')
    path = tmp_path / "rrbot.urdf"
    path.write_text(text)
    desc = load_description(path)
    (shoulder,) = [ln for ln in read_lines(desc) if ln.startswith("joint 'shoulder'")]
    assert "range [-inf, inf] rad" in shoulder and "(q[0])" in shoulder
    ignored = ignored_lines(desc)
    assert any("<visual> x2" in ln for ln in ignored), ignored
    assert any("<gazebo>" in ln for ln in ignored), ignored
