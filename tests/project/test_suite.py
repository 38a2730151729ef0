"""The test suite's own rules: CI runs every test (slow ones included), tests import
their helpers from tests/helpers.py, not from conftest."""
from __future__ import annotations

import re
import shlex
import tomllib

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
    offenders = [p.name for p in sorted(HERE.glob("*.py"))
                 if re.search(r"^\s*(from conftest import|import conftest)", p.read_text(),
                              re.MULTILINE)]
    assert offenders == []
