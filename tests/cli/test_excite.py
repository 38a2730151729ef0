"""ctcgen excite (ctcgen.cli.excite): errors leave no output."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import ROOT

ARM3 = ROOT / "examples" / "arm3.yaml"


def test_cli_excite_errors_leave_no_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "excite.yaml"
    assert main(["excite", "no_such_robot.yaml", "-o", str(out), "-q"]) == 2
    assert "no_such_robot.yaml" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "generated").exists()
    # a file that ctcgen did not write is not replaced (without --force)
    out.write_text("mine\n")
    assert main(["excite", str(ROOT / "examples" / "double_pendulum.yaml"), "-o", str(out),
                 "-q"]) == 2
    assert "was not written by ctcgen excite" in capsys.readouterr().err
    assert out.read_text() == "mine\n"
    # nor the description itself
    assert main(["excite", str(ARM3), "-o", str(ARM3), "-q"]) == 2
    assert "-o is the robot description" in capsys.readouterr().err
