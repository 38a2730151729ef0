"""ruff and mypy pass, with the settings stated in pyproject.toml ([tool.ruff], [tool.mypy]).

Both tools are pinned in the ``test`` extra, which CI (.ci/run) installs, so CI runs them here.
Each runs as configured, from the repo root, over what the configuration names (ruff: the
repo; mypy: generator/ and bindings/); the test fails on any finding.
"""
from __future__ import annotations

import subprocess
import sys

import pytest

from helpers import ROOT, require


def _run(tool: str, *args: str) -> None:
    require(tool)
    proc = subprocess.run([sys.executable, "-m", tool, *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    output = proc.stdout + proc.stderr
    # 0: clean; 1: findings; anything else: the tool itself failed (configuration, crash)
    assert proc.returncode == 0, f"{tool} exit {proc.returncode}:\n{output}"


def test_ruff_finds_nothing() -> None:
    _run("ruff", "check", "--output-format", "concise", ".")


@pytest.mark.slow  # about 20 s without mypy's cache (CI's case)
def test_mypy_finds_nothing() -> None:
    _run("mypy")
