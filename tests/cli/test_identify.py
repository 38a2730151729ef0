"""ctcgen identify (ctcgen.cli.identify): a bad log exits 2 with no output."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import ROOT


def test_bad_logs_in_the_cli_exit_2_with_no_output(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    path = tmp_path / "log.csv"
    path.write_text("t,q_shoulder,q_elbow,u_shoulder,u_elbow\n0,1,nan,3,4\n")
    out = tmp_path / "id.yaml"
    code = main(["identify", str(ROOT / "examples" / "double_pendulum.yaml"), "--data",
                 str(path), "-o", str(out), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert err == (f"{path}:2: q_elbow: nan is not a finite number; drop the row or fill in "
                   "the value")
