"""What the subcommands share (ctcgen.cli.options): the value types of options and the
conversions' output checks (import, export-urdf)."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from ctcgen.cli import main

from helpers import ROOT


@pytest.mark.parametrize("command, src", [("import", "examples/rrbot.urdf"),
                                          ("export-urdf", "examples/pendulum.yaml")])
def test_conversions_never_replace_their_input(command: str, src: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    copy = tmp_path / Path(src).name
    copy.write_bytes((ROOT / src).read_bytes())
    for out in (copy, tmp_path / "." / copy.name):
        for extra in ([], ["--force"]):
            assert main([command, str(copy), "-o", str(out), "-q", *extra]) == 2
            err = capsys.readouterr().err
            assert f"-o is the input file {copy}" in err, err
    assert copy.read_bytes() == (ROOT / src).read_bytes()


@pytest.mark.parametrize("command, src, out_name", [
    ("import", "examples/rrbot.urdf", "robot.yaml"),
    ("export-urdf", "examples/pendulum.yaml", "robot.urdf")])
def test_conversions_overwrite_only_their_own_files_without_force(
        command: str, src: str, out_name: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / out_name
    out.write_text("# my own notes\n")
    assert main([command, src, "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "was not written by ctcgen" in err and "--force" in err
    assert out.read_text() == "# my own notes\n"
    assert main([command, src, "-o", str(out), "-q", "--force"]) == 0
    written = out.read_text()
    assert main([command, src, "-o", str(out), "-q"]) == 0  # ctcgen's own: replaced
    assert out.read_text() == written


def test_option_value_types_parse_and_refuse_with_the_fix() -> None:
    """--view, --settling-time, a count and a positive number: the parsed values, and a
    message that says what to write for a bad one."""
    from ctcgen.cli.options import positive_float, positive_int, settling_times, view

    assert view("-60,20") == (-60.0, 20.0)
    assert settling_times("0.5,0.3") == [0.5, 0.3] and settling_times("2") == [2.0]
    assert positive_int("7") == 7 and positive_float("1e-3") == 1e-3
    for parse, text, message in (
            (view, "-60", "expected azimuth,elevation in degrees, e.g. --view=-60,20"),
            (view, "0,95", "the elevation within [-90, 90] degrees"),
            (settling_times, "0.5;0.3", "write e.g. --settling-time 0.5 or --settling-time "
                                        "0.5,0.3"),
            (positive_int, "0", "must be at least 1, got 0"),
            (positive_float, "inf", "must be a number > 0, got inf")):
        with pytest.raises(argparse.ArgumentTypeError, match=re.escape(message)):
            parse(text)
