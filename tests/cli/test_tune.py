"""ctcgen tune (ctcgen.cli.tune): its flags checked before the build, and its file errors."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.cli.app import main

from helpers import at_root


def _cli(built, name: str, *args: str) -> int:
    """``ctcgen tune`` from the repo root on the session's build of examples/NAME."""
    out = str(built(name).out_dir)
    with at_root():
        return main(["tune", f"examples/{name}.yaml", "-o", out, "-q", *args])


@pytest.mark.parametrize("args, message", [
    (["--margin", "1"], "--margin 1: expected a number in [0, 1), e.g. 0.1"),
    (["--margin", "-0.1"], "--margin -0.1: expected a number in [0, 1)"),
    (["--margin", "x"], "argument --margin: invalid float value: 'x'"),
    (["--tolerance", "0"], "--tolerance 0: expected a time > 0 in s"),
    (["--common", "--per-joint"], "argument --per-joint: not allowed with argument --common"),
    (["--plot", "t.xyz"], "t.xyz: --plot has extension '.xyz'; use one of"),
    (["--write-overlay", "t.txt"], "t.txt: --write-overlay has extension '.txt'; use one of"),
    (["--write-overlay", "examples/pendulum.yaml"],
     "examples/pendulum.yaml: --write-overlay is the robot description"),
    (["--json", ""], "--json is empty; give a path"),
])
def test_bad_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
                   message: str) -> None:
    out = tmp_path / "k"
    with at_root():
        try:
            code = main(["tune", "examples/pendulum.yaml", "-o", str(out), "-s",
                         "examples/pendulum_scenario.yaml", *args])
        except SystemExit as exc:  # argparse's own errors (after the usage lines)
            code = exc.code
    assert code == 2
    err = [line for line in capsys.readouterr().err.splitlines()
           if not line.startswith(("usage:", " "))]
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()  # checked before the build


def test_missing_scenario_and_foreign_overlay(built, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert _cli(built, "pendulum", "-s", str(tmp_path / "nope.yaml")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith(
        "nope.yaml:1:1: (file): cannot read: No such file or directory; check the path")
    mine = tmp_path / "mine.yaml"
    mine.write_text("controller: {settling_time: 2.0}\n")
    assert _cli(built, "pendulum", "-s", "examples/pendulum_scenario.yaml",
                "--write-overlay", str(mine)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was not written by ctcgen tune" in err[0]
    assert mine.read_text() == "controller: {settling_time: 2.0}\n"
    with pytest.raises(SystemExit) as exc:  # --scenario is required
        main(["tune", "examples/pendulum.yaml"])
    assert exc.value.code == 2
    assert "the following arguments are required: -s/--scenario" in capsys.readouterr().err
