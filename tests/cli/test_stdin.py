"""Standard input end to end: ``ctcgen build - -o out`` with a URDF piped in, as
``ros2 param get /robot_state_publisher robot_description --hide-type | ctcgen build -``
does; the build, check and show name it ``<stdin>``; a terminal is refused at once."""
from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from ctcgen.description import formats, load_description

from helpers import ROOT, require, run_cli

URDF = ROOT / "examples" / "rrbot.urdf"


def _pipe(monkeypatch: pytest.MonkeyPatch, data: bytes) -> None:
    monkeypatch.setattr(formats, "_STDIN", {})
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))


def test_a_urdf_piped_into_build(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """``cat robot.urdf | ctcgen build - -o out`` from a shell (a subprocess: the real
    pipe), then check and show of the same text piped in again, on the build."""
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "ctcgen.cli", "build", "-", "-o", str(out),
                          "--no-compile", "--no-resources"], input=URDF.read_bytes(),
                         capture_output=True, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr.decode()
    assert "describe  <stdin>" in run.stderr.decode()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["source"] == "<stdin>"
    assert manifest["source_sha256"] == load_description(URDF).sha256
    stamp = json.loads((out / ".ctcgen-stamp").read_text())
    assert "source" not in stamp["paths"]  # no file to locate
    from ctcgen.cli import main

    _pipe(monkeypatch, URDF.read_bytes())
    capsys.readouterr()

    assert main(["check", "-"]) == 0
    assert capsys.readouterr().out.startswith("<stdin>: ok: robot 'rrbot', 2 actuated joint(s)")
    _pipe(monkeypatch, URDF.read_bytes())
    assert main(["show", "-", "-o", str(out)]) == 0
    assert capsys.readouterr().out.startswith("# rrbot: M(q) qdd")


def test_a_terminal_is_refused_rather_than_waited_on(monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    class Terminal(io.BytesIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(formats, "_STDIN", {})
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(Terminal()))
    code, err = run_cli(capsys, "check", "-")
    assert code == 2 and err.startswith("<stdin>:1:1: (file): standard input is a terminal, "
                                        "not a description; pipe one in, e.g. ros2 param get")
    assert len(err.strip().splitlines()) == 1


def test_a_xacro_piped_in_includes_from_the_working_folder(
        monkeypatch: pytest.MonkeyPatch) -> None:
    require("xacro")
    fixtures = ROOT / "tests" / "fixtures" / "xacro"
    monkeypatch.chdir(fixtures)
    _pipe(monkeypatch, (fixtures / "arm.urdf.xacro").read_text().replace(
        "$(find arm_parts)", "arm_parts").encode())
    desc = load_description("-")
    assert desc.source == "<stdin>"
    assert desc.sha256 == load_description(fixtures / "arm.urdf").sha256


@pytest.mark.parametrize("prefix, fix", [("String value is: ", "add --hide-type"),
                                         ("data: ", "add --field data")])
def test_ros_output_with_its_wrapping_says_the_option(prefix: str, fix: str,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    """``ros2 param get`` without --hide-type, ``ros2 topic echo`` without --field data:
    one line naming the option, not a YAML syntax error at line 60."""
    _pipe(monkeypatch, prefix.encode() + URDF.read_bytes())
    code, err = run_cli(capsys, "check", "-")
    assert code == 2 and err.startswith("<stdin>:1:1: (file): this is ros2 ") and fix in err
    assert len(err.strip().splitlines()) == 1
