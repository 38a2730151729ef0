"""ctcgen verify (ctcgen.cli.verify): -n and the count the report prints."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from ctcgen.cli import main
from ctcgen.cli.app import _parser

from helpers import ROOT, subparsers


@pytest.mark.parametrize("n", ["-5", "0", "ten"])
def test_verify_needs_a_positive_number_of_states(n: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["verify", "examples/pendulum.yaml", "-n", n])
    assert exc.value.code == 2
    assert "argument -n/--states: " in capsys.readouterr().err


def test_verify_states_default_and_printed_count_agree(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The help of -n names its default and how many edge states the report adds."""
    (n_action,) = [a for a in subparsers(_parser())["verify"]._actions if a.dest == "states"]
    assert f"default {n_action.default}" in n_action.help
    edge = int(re.search(r"report counts N \+ (\d+)", n_action.help).group(1))
    monkeypatch.chdir(ROOT)
    assert main(["verify", "examples/pendulum.yaml", "-o", str(tmp_path / "k"), "-q",
                 "-n", "20"]) == 0
    out = capsys.readouterr().out
    assert f"{20 + edge} states" in out
