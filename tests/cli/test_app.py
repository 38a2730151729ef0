"""ctcgen.cli.app: main()'s exit codes and what it prints for each kind of failure (bad
usage, a missing file, an empty path, an OS error naming its file, an internal error with
a traceback only on request, a closed pipe), the help of every subcommand and option, and
the registration of each subcommand module. Each subcommand's behaviour is in
tests/cli/test_<module>.py."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pytest

from ctcgen.cli import main
from ctcgen.cli.app import _parser

from helpers import ROOT, subparsers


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


@pytest.mark.parametrize("args", [["build", "examples/pendulum.yaml", "-o", ""],
                                  ["simulate", "examples/pendulum.yaml", "--plot", ""],
                                  ["check", ""]])
def test_an_empty_path_is_refused_not_taken_as_the_current_folder(
        args: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert "is empty; give a path" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["examples"]


def test_every_subcommand_and_option_has_help(capsys: pytest.CaptureFixture[str]) -> None:
    top = _parser()
    subs = subparsers(top)
    assert set(subs) >= {"build", "check", "show", "simulate", "verify", "import", "export-urdf",
                         "identify"}
    for name, sp in [("ctcgen", top), *subs.items()]:
        assert sp.description, f"{name}: no description"
        for action in sp._actions:
            if isinstance(action, argparse._SubParsersAction):
                for choice in action._choices_actions:
                    assert choice.help, f"subcommand {choice.dest}: no help"
                continue
            assert action.help and action.help != argparse.SUPPRESS, \
                f"{name} {'/'.join(action.option_strings) or action.dest}: no help"
    for name, sp in subs.items():
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        out = " ".join(capsys.readouterr().out.split())
        assert " ".join(sp.description.split()) in out


def test_every_subcommand_module_is_registered_once() -> None:
    """Each module of generator/cli/ besides app, options and the package's own is one
    subcommand of ``app.COMMANDS``, whose parser is the one ``ctcgen --help`` lists, in
    that order."""
    from ctcgen.cli import app

    modules = sorted(p.stem for p in (ROOT / "generator" / "cli").glob("*.py")
                     if p.stem not in ("__init__", "__main__", "app", "options"))
    assert sorted(c.__name__.rsplit(".", 1)[1] for c in app.COMMANDS) == modules
    names = [c.NAME for c in app.COMMANDS]
    assert len(set(names)) == len(names)
    assert list(subparsers(_parser())) == names
    for command in app.COMMANDS:
        assert callable(command.run) and command.DESCRIPTION and command.HELP
