"""ruff and mypy pass, with the settings stated in pyproject.toml ([tool.ruff], [tool.mypy]).

Both tools are pinned in the ``test`` extra, which CI (.ci/run) installs, so CI runs them here.
Each runs as configured, from the repo root, over what the configuration names (ruff: the
repo; mypy: generator/ and bindings/); the test fails on any finding outside PENDING.
"""
from __future__ import annotations

import importlib.util
import re
import subprocess
import sys

import pytest

from helpers import ROOT

#: Files that other branches are refactoring: their findings are fixed after those branches
#: merge, and until then they are not held against this test (the tools still run on them).
#: The lead empties this list after the merges; once it is empty, the tools must exit 0.
PENDING = [
    "generator/emit.py",
    "bindings/build.py",
]

#: A finding's line as both tools print it: "path:line:...".
FINDING = re.compile(r"^(?P<path>[\w./-]+\.py):\d+:")


def _pending(path: str) -> bool:
    return any(path == p or (p.endswith("/") and path.startswith(p)) for p in PENDING)


def _run(tool: str, *args: str) -> None:
    if importlib.util.find_spec(tool) is None:
        pytest.skip(f"{tool} is not installed (pip install -e '.[test]' installs it)")
    proc = subprocess.run([sys.executable, "-m", tool, *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    output = proc.stdout + proc.stderr
    findings = [m.group("path") for m in map(FINDING.match, output.splitlines()) if m]
    # 0: clean; 1: findings (held against the test below unless all pending); else the
    # tool itself failed (bad configuration, crash).
    assert proc.returncode in (0, 1), f"{tool} failed (exit {proc.returncode}):\n{output}"
    held = sorted({path for path in findings if not _pending(path)})
    assert not held, f"{tool} findings in {', '.join(held)}:\n{output}"
    assert proc.returncode == 0 or findings, f"{tool} exit 1 without a finding:\n{output}"


def test_ruff_finds_nothing() -> None:
    _run("ruff", "check", "--output-format", "concise", ".")


@pytest.mark.slow  # about 20 s without mypy's cache (CI's case)
def test_mypy_finds_nothing() -> None:
    _run("mypy")
