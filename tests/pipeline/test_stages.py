"""ctcgen.pipeline.stages: the options a command reuses from a build (recorded in its
manifest, each given option winning, a note for each that differs), finding the build
of a description under generated/, and the build-time estimate; on the committed
generated/ folders, so nothing is built."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.pipeline.stages import (
    REUSED_OPTIONS,
    estimated_seconds,
    find_build,
    recorded_options,
    reuse_options,
)

from helpers import EXAMPLES, ROOT

GENERATED = ROOT / "generated"


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_committed_builds_record_the_default_options(name: str) -> None:
    assert recorded_options(GENERATED / name) == REUSED_OPTIONS
    assert find_build(ROOT / "examples" / f"{name}.yaml", GENERATED) == GENERATED / name


def test_nothing_is_found_where_no_build_is(tmp_path: Path) -> None:
    assert recorded_options(tmp_path) is None
    assert find_build(ROOT / "examples" / "rrbot.urdf", GENERATED) is None
    assert find_build(ROOT / "examples" / "pendulum.yaml", tmp_path) is None


def test_given_options_win_and_say_how_they_differ() -> None:
    path, out = ROOT / "examples" / "arm3.yaml", GENERATED / "arm3"
    folder, options, notes = reuse_options(path, out, {})
    assert (folder, options, notes) == (out, REUSED_OPTIONS, [])
    folder, options, notes = reuse_options(
        path, out, {"precision": "float", "settling_time": [0.5, 0.25, 1], "strict": True,
                    "formulation": "auto"})
    assert options == {**REUSED_OPTIONS, "precision": "float", "strict": True,
                       "settling_time": [0.5, 0.25, 1]}
    assert notes == [
        f"rebuild   {out}: --precision float differs from the build's double",
        f"rebuild   {out}: --settling-time 0.5,0.25,1 differs from the build's (none)"]


def test_the_estimate_is_the_fit_of_the_large_builds() -> None:
    assert estimated_seconds(12) == 27.0
    assert estimated_seconds(24) == pytest.approx(27.0 * 2 ** 1.25, rel=1e-15)
    # bench/tree_build.py's Baxter (19 joints: 50 CPU s), TALOS (32: 81 s) and random tree
    # of 60 (203 s), within 20 %
    assert estimated_seconds(19) == pytest.approx(50, rel=0.2)
    assert estimated_seconds(32) == pytest.approx(81, rel=0.2)
    assert estimated_seconds(60) == pytest.approx(203, rel=0.2)


def test_a_build_asked_for_a_target_is_stale_until_measured_for_it(tmp_path: Path) -> None:
    import json

    from ctcgen.pipeline.stages import resources_measured

    path = tmp_path / "resources.json"
    path.write_text(json.dumps({"compiler": "gcc 12", "code_bytes": {}}))
    assert resources_measured(tmp_path) and not resources_measured(tmp_path, ("cortex-m4",))
    path.write_text(json.dumps({"compiler": "gcc 12", "targets": {"cortex-m4": {}}}))
    assert resources_measured(tmp_path, ("cortex-m4",))
    path.write_text(json.dumps({"skipped": True, "targets": {"cortex-m4": {}}}))
    assert not resources_measured(tmp_path, ("cortex-m4",))
