"""ctcgen.description.overlay: ``tests/fixtures/bad_overlay/*.yaml`` are overlays with
several kinds of problem, checked as tests/fixtures/bad is (test_validation.py):
``check DESCRIPTION --overlay FIXTURE``, the description named by the fixture's ``# on:``
line; every problem in one run, not one kind per run. Paths are printed relative to the
working directory, so every command runs from the repository root."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import (
    ROOT,
    check_fixture_folder,
    check_located_errors,
    fixture_header,
    robot_data,
    run_cli,
)

BAD_OVERLAY = Path("tests/fixtures/bad_overlay")  # relative to ROOT, as the messages print it
OVERLAY_FIXTURES = sorted((ROOT / BAD_OVERLAY).glob("*.yaml"))


@pytest.fixture(autouse=True)
def at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


def _overlay_target(path: Path) -> str:
    """The description a ``tests/fixtures/bad_overlay`` fixture's ``# on:`` line names: a path
    from the repository root, or ``example-robot-data:REL`` (skipped without it)."""
    text = path.read_text()
    (on,) = [line[len("# on:"):].strip() for line in text.splitlines() if line.startswith("# on:")]
    if not on.startswith("example-robot-data:"):
        return on
    return str(robot_data(on.split(":", 1)[1]))


def test_every_fixture_runs_and_adds_a_case() -> None:
    check_fixture_folder(BAD_OVERLAY, OVERLAY_FIXTURES)


@pytest.mark.parametrize("path", OVERLAY_FIXTURES, ids=lambda p: p.stem)
def test_an_overlay_reports_every_problem_at_once(path: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """``tests/fixtures/bad_overlay/*.yaml``: overlays with several kinds of problem (unknown
    keys and joints, bad values, settling times), each fixture on the description its
    ``# on:`` line names; one run of ``check --overlay`` prints every problem, one line
    each in the overlay, sorted by line, and build writes nothing."""
    expects, _ = fixture_header(path)
    assert expects, f"{path.name} has no '# expect:' line"
    rel, target = str(BAD_OVERLAY / path.name), _overlay_target(path)
    code, err = run_cli(capsys, "check", target, "--overlay", rel)
    assert code == 2, err
    check_located_errors(err, expects, rel)
    out = tmp_path / "out"
    code, err = run_cli(capsys, "build", target, "--overlay", rel, "-o", str(out), "-q")
    assert code == 2, err
    check_located_errors(err, expects, rel)
    assert list(tmp_path.iterdir()) == []
