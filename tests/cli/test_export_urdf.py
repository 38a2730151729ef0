"""ctcgen export-urdf (ctcgen.cli.export_urdf): what URDF cannot hold is written as
comments, with the overlay and --settling-time applied."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.cli import main
from ctcgen.description import load_description

from helpers import ROOT


def test_show_and_export_take_the_overlay(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    ov = tmp_path / "o.yaml"
    ov.write_text("joints:\n  hinge: {armature: 0.5}\n")
    pendulum = str(ROOT / "examples" / "pendulum.yaml")
    assert main(["show", pendulum, "--overlay", str(ov)]) == 0
    out = capsys.readouterr().out
    assert "0.833333" in out  # M = m l^2 / 3 + armature
    urdf = tmp_path / "p.urdf"
    assert main(["export-urdf", pendulum, "--overlay", str(ov), "--settling-time", "0.2",
                 "-o", str(urdf), "-q"]) == 0
    # the overlay's armature, which URDF cannot hold, is written as a comment on its joint
    assert "    <!-- armature 0.5 (not part of URDF) -->\n  </joint>" in urdf.read_text()
    # --settling-time is not dropped: the controller, which URDF cannot hold either, is a
    # comment with the given settling time (the description's is 1.0)
    assert ("<!-- controller (not part of URDF; give it back in an overlay): settling_time "
            "[0.2] s, threshold 0.02 -->") in urdf.read_text()
    back, plain = load_description(urdf), load_description(pendulum)
    assert back.links == plain.links and back.joint_names == plain.joint_names
