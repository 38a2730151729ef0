"""The command line: exit codes, output, and what it writes."""
from __future__ import annotations

from pathlib import Path

import pytest

from conftest import ROOT
from ctcgen.cli import main


@pytest.fixture(autouse=True)
def _in_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


def test_check_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "examples/arm3.yaml"]) == 0
    assert "3 actuated joint(s): yaw, shoulder, extend" in capsys.readouterr().out


def test_build_verify_and_progress(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "pend"
    assert main(["build", "examples/pendulum.yaml", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    for stage in ("describe", "derive", "lower", "generate", "compile"):
        assert stage in err
    assert " s\n" in err  # timings
    assert (out / "pendulum.c").is_file() and (out / "manifest.json").is_file()
    assert list(out.glob("_pendulum_cffi_*"))
    assert main(["build", "examples/pendulum.yaml", "-o", str(out)]) == 0
    assert "up to date" in capsys.readouterr().err
    assert main(["verify", "examples/pendulum.yaml", "-o", str(out), "-q", "-n", "50"]) == 0
    text = capsys.readouterr().out
    assert "verify: ok" in text and "forward_dynamics" in text


def test_quiet_build_prints_nothing_on_stderr(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["build", "examples/pendulum.yaml", "-o", str(tmp_path / "o"), "-q",
                 "--no-compile"]) == 0
    assert capsys.readouterr().err == ""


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


def test_compiler_failure_is_reported_and_leaves_no_output(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O2 -DTHIS_IS=broken -include /no/such/header.h")
    out = tmp_path / "out"
    assert main(["build", "examples/pendulum.yaml", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "C compilation failed" in err and "full log:" in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]
