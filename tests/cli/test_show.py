"""ctcgen show (ctcgen.cli.show): --digits, --latex, and -o (the build whose plan it reads)."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.cli import main

from helpers import ROOT


def _show(capsys: pytest.CaptureFixture[str], *args: str) -> list[str]:
    assert main(["show", *args, "-q"]) == 0
    return capsys.readouterr().out.splitlines()


def test_digits(capsys: pytest.CaptureFixture[str]) -> None:
    out = "\n".join(_show(capsys, "examples/double_pendulum.yaml", "--digits", "3"))
    assert "M[1,1] = 0.0427\n" in out and "0.0426667" not in out
    assert "numbers to 3 significant digits" in out
    out = "\n".join(_show(capsys, "examples/double_pendulum.yaml", "--digits", "12"))
    assert "M[1,1] = 0.0426666666667\n" in out
    assert main(["show", "examples/pendulum.yaml", "--digits", "0"]) == 2
    assert "--digits 0: give 1 to 17 significant digits" in capsys.readouterr().err


def test_latex(capsys: pytest.CaptureFixture[str]) -> None:
    out = "\n".join(_show(capsys, "examples/double_pendulum.yaml", "--latex"))
    assert r"C_{1,0} = 0.08 qd_{0} \sin{\left(q_{1} \right)}" in out
    assert r"u_{f,1} = " in out


def test_show_out_must_hold_a_build_of_the_description(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    pendulum = str(ROOT / "examples" / "pendulum.yaml")
    assert main(["show", pendulum, "-o", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"show -o {tmp_path}: holds no build; run ctcgen build {pendulum} -o " in err
    # a build of another robot is not this description's plan either
    assert main(["show", pendulum, "-o", str(ROOT / "generated" / "arm3"), "-q"]) == 2
    assert "holds a build of another description" in capsys.readouterr().err
