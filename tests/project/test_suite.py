"""The test suite's own rules: CI runs every test (slow ones included), tests import
their helpers from tests/helpers.py, not from conftest; a missing reference fails under
CI=true instead of skipping; every module has its tests in the mirrored folder, or is
named in an allow-list that says where its tests are instead."""
from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import pytest

import helpers
from helpers import ROOT

HERE = ROOT / "tests"


def test_ci_and_the_defaults_deselect_nothing() -> None:
    """The slow marker is registered (--strict-markers refuses a misspelt one) and
    neither pytest's defaults nor .ci/run's pytest command leave tests out."""
    opts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert any(m.startswith("slow:") for m in opts["markers"])
    addopts = shlex.split(opts["addopts"])
    assert "--strict-markers" in addopts
    commands = [line for line in (ROOT / ".ci" / "run").read_text().splitlines()
                if re.search(r"\bpytest\b", line) and not line.lstrip().startswith("#")]
    assert commands, ".ci/run runs no pytest"
    for args in [addopts, *(shlex.split(c.split("pytest", 1)[1]) for c in commands)]:
        assert not {"-m", "-k", "--deselect", "--ignore"} & {a.split("=")[0] for a in args}, args


def test_tests_import_helpers_not_conftest() -> None:
    offenders = [str(p.relative_to(HERE)) for p in sorted(HERE.rglob("*.py"))
                 if re.search(r"^\s*(from conftest import|import conftest)", p.read_text(),
                              re.MULTILINE)]
    assert offenders == []


def test_tests_do_not_import_other_test_modules() -> None:
    """What several test files share lives in tests/helpers.py: a test module imported by
    another one is found only when pytest happened to put its folder on sys.path, so the
    importer fails when its own folder runs alone."""
    offenders = [str(p.relative_to(HERE)) for p in sorted(HERE.rglob("*.py"))
                 if re.search(r"^\s*(from test_\w+ import|import test_\w+)", p.read_text(),
                              re.MULTILINE)]
    assert offenders == []


# ------------------------------------------------------------------ references in CI


@pytest.fixture
def fake_reference(monkeypatch: pytest.MonkeyPatch) -> str:
    """A module and a program that do not exist, registered as references."""
    monkeypatch.setitem(helpers.MODULES, "ctcgen_no_such_reference", "pip: the fake's way")
    monkeypatch.setitem(helpers.TOOLS, "ctcgen-no-such-tool", "apt: the fake-tool package")
    return "ctcgen_no_such_reference"


@pytest.mark.parametrize("ci", ["true", "1"])
def test_a_missing_reference_fails_under_ci(fake_reference: str, ci: str,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CI", ci)
    with pytest.raises(pytest.fail.Exception) as info:
        helpers.require(fake_reference)
    assert str(info.value).startswith("CI=true: Python module 'ctcgen_no_such_reference' (No "
                                      "module named 'ctcgen_no_such_reference') is missing "
                                      "(pip: the fake's way); a test of an independent "
                                      "reference must not skip in CI")
    with pytest.raises(pytest.fail.Exception,
                       match=r"^CI=true: ctcgen-no-such-tool \(not on PATH\) is missing "
                             r"\(apt: the fake-tool package\)"):
        helpers.require_tool("ctcgen-no-such-tool")
    with pytest.raises(pytest.fail.Exception, match=r"example-robot-data's .*no_such\.urdf"):
        helpers.robot_data("no_such.urdf")


@pytest.mark.parametrize("ci", [None, "", "false"])
def test_a_missing_reference_skips_outside_ci(fake_reference: str, ci: str | None,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    with pytest.raises(pytest.skip.Exception) as info:
        helpers.require(fake_reference)
    assert str(info.value) == ("Python module 'ctcgen_no_such_reference' (No module named "
                               "'ctcgen_no_such_reference') is missing (pip: the fake's way)")
    with pytest.raises(pytest.skip.Exception, match=r"^ctcgen-no-such-tool \(not on PATH\)"):
        helpers.require_tool("ctcgen-no-such-tool")


def test_a_present_reference_is_returned(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CI", "true")
    import sympy

    assert helpers.require("sympy") is sympy
    helpers.require_tool("gcc")  # present: returns
    with pytest.raises(KeyError, match="MODULES has no entry for 'json'"):
        helpers.require("json")  # every reference says how .ci/run installs it
    with pytest.raises(KeyError, match="TOOLS has no entry for \\['ls'\\]"):
        helpers.require_tool("ls")


def test_references_are_not_skipped_by_hand() -> None:
    """No test skips for a missing reference except through helpers.require*: no
    importorskip, no skip after shutil.which or a caught PackageNotFoundError."""
    pattern = re.compile(r"pytest\.importorskip\(|which\([^)]*\) is None:\s*\n\s*pytest\.skip|"
                         r"PackageNotFoundError:\s*\n\s*pytest\.skip")
    offenders = [str(p.relative_to(HERE)) for p in sorted(HERE.rglob("test_*.py"))
                 if pattern.search(p.read_text())]
    assert offenders == []


def test_every_reference_the_tests_ask_for_is_registered() -> None:
    """The names the tests pass to require / require_tool (need, in test_firmware) as
    literals are in MODULES / TOOLS, so none raises KeyError only where it runs."""
    calls = re.compile(r"\b(require|require_tool|need)\(([^()]*)\)")
    asked: dict[str, set[str]] = {"require": set(), "require_tool": set()}
    for path in sorted(HERE.rglob("test_*.py")):
        for kind, args in calls.findall(path.read_text()):
            names = set(re.findall(r"\"([^\"]+)\"", args))
            asked["require" if kind == "require" else "require_tool"] |= names
    assert {"pinocchio", "mujoco", "sympy"} <= asked["require"]  # the scan sees them
    assert {"arm-none-eabi-gcc", "qemu-system-arm", "valgrind"} <= asked["require_tool"]
    fakes = {"ctcgen_no_such_reference", "ctcgen-no-such-tool", "json", "ls"}  # tests above
    assert sorted(asked["require"] - set(helpers.MODULES) - fakes) == []
    assert sorted(asked["require_tool"] - set(helpers.TOOLS) - fakes) == []


def test_ci_run_installs_what_the_references_need() -> None:
    """Every apt package helpers.TOOLS names is in .ci/run's apt-get line, and .ci/run
    sets CI=true for its pytest."""
    text = (ROOT / ".ci" / "run").read_text()
    for tool, how in helpers.TOOLS.items():
        if how.startswith("apt:"):
            package = re.search(r"Debian package (\S+)", how).group(1)
            assert re.search(rf"\s{re.escape(package)}(\s|$)", text), (tool, package)
    assert re.search(r"^export CI=true\b", text, re.MULTILINE)


# ------------------------------------------------------------------ tests mirror the packages

#: Modules without tests/<stage>/test_<module>.py, each with where its tests are. Keep it
#: empty: a new module comes with its test file (test_every_module_has_its_tests).
WITHOUT_OWN_TEST_FILE: dict[str, str] = {}


def _modules() -> list[str]:
    """Every module of the package by its path without .py: STAGE/NAME
    (generator/STAGE/NAME.py, bindings/NAME.py) or STAGE/SUB/NAME in a sub-package,
    __init__ and __main__ left out."""
    files = [(p, p.relative_to(ROOT / "generator")) for p in ROOT.glob("generator/*/**/*.py")]
    files += [(p, p.relative_to(ROOT)) for p in ROOT.glob("bindings/*.py")]
    return sorted(str(rel.with_suffix("")) for p, rel in files
                  if p.stem not in {"__init__", "__main__"} and "__pycache__" not in rel.parts)


def _test_file(module: str) -> Path:
    """tests/STAGE/test_NAME.py for STAGE/NAME; tests/STAGE/SUB/test_NAME.py for
    STAGE/SUB/NAME."""
    *folders, name = module.split("/")
    return HERE.joinpath(*folders, f"test_{name}.py")


def test_every_module_has_its_tests() -> None:
    """tests/STAGE/test_NAME.py for each module generator/STAGE/NAME.py (bindings/NAME.py:
    tests/bindings/), where a reader looks for them; the allow-list names the exceptions
    and where their tests are, and holds no module that has its file (or no longer exists)."""
    modules = _modules()
    assert len(modules) > 30  # the glob found the package
    assert "control/laws/feedforward" in modules  # and its sub-packages
    missing = [m for m in modules if not _test_file(m).is_file()]
    unlisted = [m for m in missing if m not in WITHOUT_OWN_TEST_FILE]
    assert unlisted == [], (f"modules without tests/STAGE/test_NAME.py: {unlisted}; add the "
                            "test file (or, with a reason, an entry in "
                            "WITHOUT_OWN_TEST_FILE)")
    stale = sorted(set(WITHOUT_OWN_TEST_FILE) - set(missing))
    assert stale == [], (f"WITHOUT_OWN_TEST_FILE names modules that have a test file or "
                         f"are gone: {stale}; remove them from the list")


def test_test_files_are_imported_by_their_path() -> None:
    """Test files of one name in two folders (tests/cli/test_build.py beside
    tests/bindings/test_build.py; tests/control/laws/test_adaptive.py beside
    tests/control/test_adaptive.py) are two modules: pytest imports them by path
    (--import-mode=importlib in addopts; tests/ has no __init__.py), with tests/ on
    sys.path (pythonpath) for the helpers; collecting two same-named files finds both."""
    import subprocess
    import sys

    opts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "--import-mode=importlib" in shlex.split(opts["addopts"])
    assert opts["pythonpath"] == ["tests"]
    assert not list(HERE.rglob("__init__.py"))
    names = [p.name for p in HERE.rglob("test_*.py") if "fixtures" not in p.parts]
    assert {"test_build.py", "test_adaptive.py"} <= {n for n in names if names.count(n) > 1}
    same = ["tests/cli/test_build.py", "tests/bindings/test_build.py"]
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-n", "0",
                           "-p", "no:cacheprovider", *same], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert {line.split("::")[0] for line in proc.stdout.splitlines() if "::" in line} == set(same)


def test_the_derivation_cache_keys_by_the_whole_description_and_every_option() -> None:
    """helpers.memoised, which conftest.py wraps the derivations with: the same
    description and options give the cached result (a copy each time: an edit stays
    the caller's), a quiet progress too; a progress that prints, another option,
    another source path and a -0.0 for a 0.0 (equal as floats, not in the C) each run the
    function again; so does every call under CTCGEN_TEST_NO_CACHE=1."""
    import dataclasses
    import io

    from ctcgen.core.progress import Progress
    from ctcgen.description import load_description
    from ctcgen.model import dynamics
    from ctcgen.pipeline import stages

    ran: list[str] = []

    def derive(desc: object, formulation: str = "auto", progress: object = None) -> dict:
        ran.append(formulation)
        return {"formulation": formulation}

    cached = helpers.memoised(derive, copy=dict)
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    first = cached(desc)
    first["formulation"] = "edited"
    assert cached(desc) == {"formulation": "auto"}
    assert cached(desc, progress=Progress(quiet=True)) == {"formulation": "auto"}
    assert len(ran) == (3 if helpers.NO_CACHE else 1)
    link = desc.links[-1]
    assert link.com[0] == 0.0
    zero = dataclasses.replace(link, com=(-0.0, *link.com[1:]))
    signed = dataclasses.replace(desc, links=(*desc.links[:-1], zero))
    assert signed == desc and signed.sha256 != desc.sha256
    for call in (lambda: cached(desc, progress=Progress(stream=io.StringIO())),
                 lambda: cached(desc, "recursive"),
                 lambda: cached(dataclasses.replace(desc, source="other.yaml")),
                 lambda: cached(signed)):
        before = len(ran)
        call()
        assert len(ran) == before + 1
    # and the pipeline's derivations are the wrapped ones
    assert stages.derive_kernels.__wrapped__ is not None  # type: ignore[attr-defined]
    assert dynamics.derive.__wrapped__ is not None  # type: ignore[attr-defined]
    assert stages.derive is dynamics.derive
