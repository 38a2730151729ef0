"""``ctcgen expand``: the expansion every command reads, written out, so that a message
about ``FILE (expanded):LINE`` can be looked up; never over a file ctcgen did not write."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.description import load_description

from helpers import ROOT, require, run_cli

require("xacro")

FIXTURES = ROOT / "tests" / "fixtures" / "xacro"


def test_expand_writes_what_the_commands_read(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    xacro = tmp_path / "arm.urdf.xacro"
    xacro.write_text((FIXTURES / "arm.urdf.xacro").read_text().replace(
        '<mass value="0.25"/>', '<mass value="-0.25"/>'))
    package = ["--package", f"arm_parts={FIXTURES / 'arm_parts'}"]
    code, err = run_cli(capsys, "check", str(xacro), *package)
    assert code == 2 and f"{xacro} (expanded):47:13: link 'tool'.mass" in err
    out = tmp_path / "arm.urdf"
    code, err = run_cli(capsys, "expand", str(xacro), "-o", str(out), *package, "-q")
    assert code == 0, err
    assert out.read_text().splitlines()[46].strip() == '<mass value="-0.25"/>'  # line 47
    fixed = out.read_text().replace('"-0.25"', '"0.25"')
    out.write_text(fixed)  # the expansion of the fixture itself, which is arm.urdf
    assert load_description(out).sha256 == load_description(FIXTURES / "arm.urdf").sha256
    assert run_cli(capsys, "expand", str(xacro), "-o", str(out), *package, "-q")[0] == 0
    mine = tmp_path / "mine.urdf"
    mine.write_text("<robot/>")
    code, err = run_cli(capsys, "expand", str(xacro), "-o", str(mine), *package)
    assert code == 2 and "not written by ctcgen" in err and mine.read_text() == "<robot/>"
    code, err = run_cli(capsys, "expand", str(FIXTURES / "arm.urdf"), "-o", str(mine))
    assert code == 2 and "not xacro (this is urdf)" in err
