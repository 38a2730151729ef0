"""ctcgen.description.validation: bad robot descriptions are rejected with one located
message per problem.

Every ``tests/fixtures/bad/*.yaml`` fixture breaks one validation rule (``several_problems``
breaks several). Its leading comment lines say what ``ctcgen check`` must print:

    # expect: tests/fixtures/bad/negative_mass.yaml:6:11: links[0].mass: must be >= 0
    # strict          (optional: run with --strict)

Each ``# expect:`` text must occur in stderr, so the line, column and field path
are tested, not just the wording; every error line must contain one of them, so
no unexpected or duplicate message goes unnoticed. Paths are printed relative to
the working directory, so every command runs from the repository root.
The overlays' fixtures (tests/fixtures/bad_overlay) are in test_overlay.py.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import (
    CPU_GUARD_S,
    ROOT,
    check_fixture_folder,
    check_located_errors,
    cpu_seconds,
    fixture_header,
    run_cli,
)

BAD = Path("tests/fixtures/bad")  # relative to ROOT, as the messages print it
FIXTURES = sorted((ROOT / BAD).glob("*.yaml"))


def test_every_fixture_runs_and_adds_a_case() -> None:
    check_fixture_folder(BAD, FIXTURES)


@pytest.fixture(autouse=True)
def at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: p.stem)
def test_check_reports_every_expected_problem(path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    expects, strict = fixture_header(path)
    assert expects, f"{path.name} has no '# expect:' line"
    rel = str(BAD / path.name)
    start = cpu_seconds()
    code, err = run_cli(capsys, "check", rel, *(["--strict"] if strict else []))
    assert cpu_seconds() - start < CPU_GUARD_S  # a hang guard, not a benchmark

    assert code == 2, err
    check_located_errors(err, expects, rel)


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: p.stem)
def test_build_refuses_and_writes_nothing(path: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    _, strict = fixture_header(path)
    out = tmp_path / "out"
    code, err = run_cli(capsys, "build", str(BAD / path.name), "-o", str(out), "-q",
                    *(["--strict"] if strict else []))

    assert code == 2, err
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["alias_bomb", "expr_huge_power"])
def test_hostile_input_is_rejected_quickly(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """A hang guard, not a benchmark: these must be refused, never expanded or computed."""
    start = cpu_seconds()
    code, _ = run_cli(capsys, "check", str(BAD / f"{name}.yaml"))
    used = cpu_seconds() - start

    assert code == 2
    assert used < CPU_GUARD_S, f"{name} took {used:.2f} s of CPU"


def test_triangle_inequality_is_only_a_warning_without_strict(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_cli(capsys, "check", str(BAD / "triangle_inequality.yaml"))

    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, err
    assert "triangle_inequality.yaml:9:14: links[0].inertia:" in warnings[0]
    assert "link 'rod'" in warnings[0]
    assert "I1 + I2 >= I3" in warnings[0]
