"""ctcgen check (ctcgen.cli.check): the joints it reports, and the control-rate report."""
from __future__ import annotations

import pytest

from ctcgen.cli import main


def test_check_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "examples/arm3.yaml"]) == 0
    assert "3 actuated joint(s): yaw, shoulder, extend" in capsys.readouterr().out
