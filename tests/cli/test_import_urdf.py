"""ctcgen import (ctcgen.cli.import_urdf): a URDF written as YAML, losslessly."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.cli import main
from ctcgen.description import load_description

from helpers import ROOT


def test_import_is_lossless(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    out = tmp_path / "rrbot.yaml"
    assert main(["import", "examples/rrbot.urdf", "-o", str(out), "-q"]) == 0
    text = out.read_text()
    assert text.startswith("# Imported by ctcgen") and "examples/rrbot.urdf" in text.splitlines()[0]
    assert load_description(out).sha256 == load_description(ROOT / "examples" / "rrbot.urdf").sha256
