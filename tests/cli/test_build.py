"""ctcgen build (ctcgen.cli.build): its progress, a quiet build, and what an
output folder that cannot be written gives (a usage error naming it)."""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from ctcgen.cli import main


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


def test_an_unknown_resources_target_is_a_usage_error(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """--resources-targets names the cross targets it knows (resources.TARGETS); another
    name is refused before any work (exit 2, nothing written)."""
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as stop:
        main(["build", "examples/pendulum.yaml", "-o", str(out), "-q",
              "--resources-targets", "cortex-m7"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "unknown target 'cortex-m7'; choose from cortex-m4" in err
    assert not out.exists()
