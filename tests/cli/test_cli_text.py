"""What the command line says: help for everything, warnings once, counts that agree."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from ctcgen.cli.app import _parser, main

from helpers import ROOT


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_every_subcommand_and_option_has_help(capsys: pytest.CaptureFixture[str]) -> None:
    top = _parser()
    subs = _subparsers(top)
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


def test_warnings_are_printed_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    """simulate loads the description and build loads it again: one InertiaWarning."""
    text = (ROOT / "examples" / "pendulum.yaml").read_text()
    assert "izz: 0.0" in text
    robot = tmp_path / "odd.yaml"
    robot.write_text(text.replace("izz: 0.0", "izz: 0.5"))  # ixx + iyy < izz
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(robot), "-o", str(tmp_path / "k"), "-q"]) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, err
    assert "triangle" in warnings[0]


def test_verify_states_default_and_printed_count_agree(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The help of -n names its default and how many edge states the report adds."""
    (n_action,) = [a for a in _subparsers(_parser())["verify"]._actions if a.dest == "states"]
    assert f"default {n_action.default}" in n_action.help
    edge = int(re.search(r"report counts N \+ (\d+)", n_action.help).group(1))
    monkeypatch.chdir(ROOT)
    assert main(["verify", "examples/pendulum.yaml", "-o", str(tmp_path / "k"), "-q",
                 "-n", "20"]) == 0
    out = capsys.readouterr().out
    assert f"{20 + edge} states" in out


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
    assert list(_subparsers(_parser())) == names
    for command in app.COMMANDS:
        assert callable(command.run) and command.DESCRIPTION and command.HELP
