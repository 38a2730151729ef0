"""ctcgen.cli.app: main()'s exit codes and what it prints for each kind of failure (bad
usage, a missing file, an OS error naming its file, an internal error with a traceback
only on request, a closed pipe). Each subcommand's behaviour is in test_cli.py; the
parser's help and registrations in test_cli_text.py."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from ctcgen.cli import main

from helpers import ROOT


@pytest.fixture(autouse=True)
def _in_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


def test_missing_file_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "no/such.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("no/such.yaml:1:1: (file): cannot read")


def test_bad_usage_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["build"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["build", "examples/pendulum.yaml", "--precision", "half"])
    assert exc.value.code == 2


def test_internal_errors_stay_internal_with_a_traceback_on_request(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import ctcgen.cli.app as cli

    def broken(args: object) -> int:
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "_dispatch", broken)
    assert main(["check", "examples/pendulum.yaml"]) == 1
    err = capsys.readouterr().err
    assert err == "ctcgen: internal error: RuntimeError: a bug (--debug for the traceback)\n"
    assert main(["--debug", "check", "examples/pendulum.yaml"]) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err


@pytest.mark.parametrize("error, code", [
    (PermissionError(13, "Permission denied", "/some/where/file"), 2),
    (OSError(28, "No space left on device", "/some/where/file"), 1)])
def test_os_errors_name_their_file_and_are_not_internal(
        error: OSError, code: int, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    import ctcgen.cli.app as cli

    def failing(args: object) -> int:
        raise error

    monkeypatch.setattr(cli, "_dispatch", failing)
    assert main(["check", "examples/pendulum.yaml"]) == code
    assert capsys.readouterr().err == f"ctcgen: error: /some/where/file: {error.strerror}\n"


def test_output_cut_short_by_the_reader_is_not_an_internal_error(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """`ctcgen show ... | head -1`: a closed pipe ends the command quietly (exit 141)."""
    with open(tmp_path / "stdout", "w") as sink:

        class ClosedPipe:
            def write(self, text: str) -> int:
                raise BrokenPipeError(32, "Broken pipe")

            def flush(self) -> None:
                pass

            def fileno(self) -> int:
                return sink.fileno()

        monkeypatch.setattr(sys, "stdout", ClosedPipe())
        code = main(["show", str(ROOT / "examples" / "double_pendulum.yaml"), "-q"])
        monkeypatch.undo()
    assert code == 141
    err = capsys.readouterr().err
    assert "internal error" not in err and "Broken pipe" not in err
