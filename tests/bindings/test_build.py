"""ctcgen.bindings.build: finding a C compiler ($CC split as a shell would, then cc, gcc,
clang, and the one Python was built with), a missing one said in one line with the way
on (--no-compile), and a failed compile that leaves no output."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ctcgen.cli import main

from helpers import ROOT, require_tool


@pytest.fixture(autouse=True)
def _in_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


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


def _ctcgen(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    """ctcgen in a fresh interpreter with exactly the environment ``env`` (plus what
    Python needs to find ctcgen)."""
    keep = {k: v for k, v in os.environ.items() if k in ("HOME", "PYTHONPATH", "LANG")}
    return subprocess.run([sys.executable, "-m", "ctcgen.cli", *args], cwd=ROOT,
                          env={**keep, **env}, capture_output=True, text=True, timeout=300)


def test_no_c_compiler_says_so_and_how_to_go_on(tmp_path: Path) -> None:
    empty = tmp_path / "bin"
    empty.mkdir()
    out = tmp_path / "out"
    proc = _ctcgen(["build", "examples/pendulum.yaml", "-o", str(out), "-q"],
                   {"PATH": str(empty)})
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("\n") == 1 and "internal error" not in proc.stderr
    # (and the compiler Python was built with, when it is none of these)
    assert re.fullmatch(r"ctcgen: error: no C compiler found \(looked for \$CC, cc, gcc, "
                        r"clang(, [\w.+-]+)?\): install gcc, or build with --no-compile\n",
                        proc.stderr), proc.stderr
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".tmp" in p.name]
    # commands that run the kernel have no --no-compile to suggest
    for command in ("verify", "simulate"):
        proc = _ctcgen([command, "examples/pendulum.yaml", "-o", str(out), "-q"],
                       {"PATH": str(empty)})
        assert proc.returncode == 1 and proc.stderr.startswith(
            "ctcgen: error: no C compiler found (looked for $CC, cc, gcc, clang")
        assert proc.stderr.endswith(f"): install gcc ({command} runs the compiled kernel)\n")
    assert not out.exists()
    # the fix it names works: --no-compile needs no compiler
    proc = _ctcgen(["build", "examples/pendulum.yaml", "-o", str(out), "-q", "--no-compile"],
                   {"PATH": str(empty)})
    assert proc.returncode == 0, proc.stderr
    assert (out / "pendulum.c").is_file()


def test_cc_naming_a_missing_program_says_so(tmp_path: Path) -> None:
    proc = _ctcgen(["build", "examples/pendulum.yaml", "-o", str(tmp_path / "out"), "-q"],
                   {"PATH": os.environ["PATH"], "CC": "/no/such/cc -O1"})
    assert proc.returncode == 1
    assert proc.stderr == ("ctcgen: error: no C compiler found ($CC is '/no/such/cc -O1', not "
                           "a program on the PATH): set CC to an installed compiler (or unset "
                           "it), or build with --no-compile\n")


def test_cc_with_arguments_is_split_like_a_shell_would(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from ctcgen.bindings.build import find_compiler

    monkeypatch.setenv("CC", "gcc -O1 '-DX=a b'")
    assert find_compiler() == ["gcc", "-O1", "-DX=a b"]


def test_without_pythons_own_compiler_the_first_found_builds(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Python may have been built with a compiler this machine lacks: ctcgen falls back
    to cc, gcc or clang, for its own syntax check and for setuptools' build alike."""
    import sysconfig

    import ctcgen
    from ctcgen.bindings import build

    require_tool("cc")
    real = sysconfig.get_config_var
    monkeypatch.setattr(build.sysconfig, "get_config_var",
                        lambda name: "no-such-cc-4711 -pthread" if name == "CC" else real(name))
    monkeypatch.delenv("CC", raising=False)
    assert build.find_compiler() == ["cc"]
    ctcgen.build("examples/pendulum.yaml", tmp_path / "p", force=True)
    assert ctcgen.load(tmp_path / "p").mass_matrix([0.3]).shape == (1, 1)
    assert "CC" not in os.environ
