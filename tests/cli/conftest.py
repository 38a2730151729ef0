"""Every test of the command line runs in the repo root, as a user in a checkout would
(paths such as examples/pendulum.yaml, builds under generated/ found by name)."""
from __future__ import annotations

import pytest

from helpers import ROOT


@pytest.fixture(autouse=True)
def _in_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
