"""Feedforward plus PD (ctcgen.control.laws.feedforward): its C against its
formula on the numeric Newton-Euler reference, its closed loop to a set point, the
firmware host build with it (the checks are tests/helpers.py's, shared with
pd_gravity)."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.control.laws.feedforward import LAW

from helpers import law_firmware_host_build, law_matches_reference, law_settles_to_a_set_point


@pytest.mark.parametrize("name", ["pendulum", "arm3"])
def test_c_matches_numeric_reference(built, name: str) -> None:
    law_matches_reference(built, LAW, name)


@pytest.mark.parametrize("name", ["pendulum", "arm3"])
def test_closed_loop_settles_to_a_set_point(built, name: str) -> None:
    law_settles_to_a_set_point(built, LAW, name)


def test_firmware_host_build(tmp_path: Path) -> None:
    law_firmware_host_build(LAW, tmp_path)
