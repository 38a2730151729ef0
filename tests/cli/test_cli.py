"""The command line: exit codes, output, and what it writes."""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from ctcgen.cli import main

from helpers import ROOT, require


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


# ----------------------------------------------------------------- errors a user can fix


def _root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.mark.parametrize("case", ["existing file", "under a file", "under /proc",
                                  "read-only folder"])
def test_unwritable_output_folder_is_a_usage_error_naming_it(
        case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    if case == "existing file":
        out, why = afile, "-o is an existing file, not a folder"
    elif case == "under a file":
        out, why = afile / "out", f"{afile} is a file, not a folder"
    elif case == "under /proc":  # refuses new entries even to root
        if not Path("/proc/self").is_dir():
            pytest.skip("no /proc")
        out, why = Path("/proc/ctcgen-test/out"), "cannot create this folder (-o): /proc:"
    else:
        if _root():
            pytest.skip("root writes into read-only folders; the /proc case covers root")
        (tmp_path / "ro").mkdir(mode=0o555)
        out, why = tmp_path / "ro" / "out", "Permission denied"
    for command in ("build", "verify", "simulate"):
        assert main([command, "examples/pendulum.yaml", "-o", str(out), "-q"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"ctcgen: error: {out}: ") and why in err, err
        assert err.count("\n") == 1 and ".tmp-" not in err and "internal" not in err
    assert afile.read_text() == "mine\n"


def test_failed_write_into_an_existing_folder_names_it(capsys: pytest.CaptureFixture[str]) -> None:
    """The folder exists (so it is not probed: an up-to-date build only reads), the write
    fails late: the message names the folder, not the temporary one beside it."""
    if not Path("/proc/sys").is_dir():
        pytest.skip("no /proc/sys")
    assert main(["build", "examples/pendulum.yaml", "-o", "/proc/sys", "-q",
                 "--no-compile"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ctcgen: error: /proc/sys: cannot write the output folder (-o): ")
    assert ".tmp-" not in err and err.count("\n") == 1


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


@pytest.mark.parametrize("n", ["-5", "0", "ten"])
def test_verify_needs_a_positive_number_of_states(n: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["verify", "examples/pendulum.yaml", "-n", n])
    assert exc.value.code == 2
    assert "argument -n/--states: " in capsys.readouterr().err


@pytest.mark.parametrize("option, path, why", [
    ("--plot", "figure.xyz", "--plot has extension '.xyz'; use one of "),
    ("--plot", "figure", "--plot has no extension; use one of "),
    ("--plot", "afile/figure.png", "is a file, not a folder"),
    ("--plot", ".", "--plot is a folder; give a file name"),
    ("--plot", "/proc/ctcgen-figure.png", "cannot write this file (--plot): /proc: "),
    ("--csv", "afile/samples.csv", "is a file, not a folder"),
    ("--csv", ".", "--csv is a folder; give a file name"),
])
def test_plot_and_csv_paths_are_checked_before_the_simulation(
        option: str, path: str, why: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    require("matplotlib")
    if path.startswith("/proc/") and not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    (tmp_path / "afile").write_text("")
    target = str(tmp_path / path)  # an absolute path stays itself
    out = tmp_path / "build"
    assert main(["simulate", "examples/pendulum.yaml", "-o", str(out), "-q",
                 option, target]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ctcgen: error: {Path(target)}: ") and why in err, err
    assert not out.exists()  # refused before building, let alone simulating
    if option == "--plot" and path.endswith(".xyz"):
        assert ".png" in err and ".pdf" in err and ".svg" in err


@pytest.mark.parametrize("command, src", [("import", "examples/rrbot.urdf"),
                                          ("export-urdf", "examples/pendulum.yaml")])
def test_conversions_never_replace_their_input(command: str, src: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    copy = tmp_path / Path(src).name
    copy.write_bytes((ROOT / src).read_bytes())
    for out in (copy, tmp_path / "." / copy.name):
        for extra in ([], ["--force"]):
            assert main([command, str(copy), "-o", str(out), "-q", *extra]) == 2
            err = capsys.readouterr().err
            assert f"-o is the input file {copy}" in err, err
    assert copy.read_bytes() == (ROOT / src).read_bytes()


@pytest.mark.parametrize("command, src, out_name", [
    ("import", "examples/rrbot.urdf", "robot.yaml"),
    ("export-urdf", "examples/pendulum.yaml", "robot.urdf")])
def test_conversions_overwrite_only_their_own_files_without_force(
        command: str, src: str, out_name: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / out_name
    out.write_text("# my own notes\n")
    assert main([command, src, "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "was not written by ctcgen" in err and "--force" in err
    assert out.read_text() == "# my own notes\n"
    assert main([command, src, "-o", str(out), "-q", "--force"]) == 0
    written = out.read_text()
    assert main([command, src, "-o", str(out), "-q"]) == 0  # ctcgen's own: replaced
    assert out.read_text() == written


# ----------------------------------------------------------------- what a build leaves behind


def test_only_writes_at_the_output_folder_are_blamed_on_it(tmp_path: Path) -> None:
    from ctcgen.core.errors import UsageError
    from ctcgen.core.files import writing_into

    out = tmp_path / "gen" / "robot"
    for name in (out / "robot.c", tmp_path / "gen" / ".robot.tmp-x1y2", tmp_path / "gen"):
        blamed = (f"^{re.escape(str(out))}: cannot write the output folder \\(-o\\): "
                  "Permission denied; ")
        with pytest.raises(UsageError, match=blamed), writing_into(out):
            raise PermissionError(13, "Permission denied", str(name))
    for name in (tmp_path / "elsewhere" / "file", tmp_path / "gen" / "other" / "deep", None):
        with pytest.raises(PermissionError), writing_into(out):
            raise PermissionError(13, "Permission denied", name)
