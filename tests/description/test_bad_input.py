"""Bad robot descriptions are rejected with one located message per problem.

Every ``tests/fixtures/bad/*.yaml`` fixture breaks one validation rule (``several_problems``
breaks several). Its leading comment lines say what ``ctcgen check`` must print:

    # expect: tests/fixtures/bad/negative_mass.yaml:6:11: links[0].mass: must be >= 0
    # strict          (optional: run with --strict)

Each ``# expect:`` text must occur in stderr, so the line, column and field path
are tested, not just the wording; every error line must contain one of them, so
no unexpected or duplicate message goes unnoticed. Paths are printed relative to
the working directory, so every command runs from the repository root.

``tests/fixtures/bad_overlay/*.yaml`` are overlays with several kinds of problem, checked the
same way (``check DESCRIPTION --overlay FIXTURE``), the description named by their
``# on:`` line: every problem in one run, not one kind per run.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from ctcgen.cli import main

from helpers import CPU_GUARD_S, ROOT, cpu_seconds, robot_data

BAD = Path("tests/fixtures/bad")  # relative to ROOT, as the messages print it
FIXTURES = sorted((ROOT / BAD).glob("*.yaml"))

# file:line:col: field: problem[; fix]
ERROR_LINE = re.compile(r"^(?P<path>[^:]+):(?P<line>[1-9]\d*):(?P<col>[1-9]\d*): "
                        r"(?P<field>[^:]+): (?P<problem>\S.*)$")


def header(path: Path) -> tuple[list[str], bool]:
    """The ``# expect:`` texts and the ``# strict`` flag of a fixture's leading comments."""
    text = path.read_bytes().decode("utf-8", errors="replace")  # not_utf8.yaml is not UTF-8
    expects, strict = [], False
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        body = line[1:].strip()
        if body.startswith("expect:"):
            expects.append(body[len("expect:"):].strip())
        elif body == "strict":
            strict = True
    return expects, strict


@pytest.fixture(autouse=True)
def at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    """``ctcgen ARGV``: exit code and stderr."""
    capsys.readouterr()
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: p.stem)
def test_check_reports_every_expected_problem(path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    expects, strict = header(path)
    assert expects, f"{path.name} has no '# expect:' line"
    rel = str(BAD / path.name)
    start = cpu_seconds()
    code, err = run(capsys, "check", rel, *(["--strict"] if strict else []))
    assert cpu_seconds() - start < CPU_GUARD_S  # a hang guard, not a benchmark

    assert code == 2, err
    _check_errors(err, expects, rel)


def _check_errors(err: str, expects: list[str], rel: str) -> None:
    """Every ``expects`` text in ``err``; every error line one of them, in ``rel``,
    ``path:line:col: field: problem``, sorted by line."""
    for text in expects:
        assert text in err, f"missing {text!r} in:\n{err}"
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if line.strip() and not line.startswith("warning:")]
    assert errors, "no error was printed"
    for line in errors:
        m = ERROR_LINE.match(line)
        assert m, f"not 'path:line:col: field: problem': {line!r}"
        assert m["path"] == rel
        assert any(text in line for text in expects), f"unexpected message: {line!r}"
    positions = [tuple(int(g) for g in ERROR_LINE.match(line).group("line", "col"))
                 for line in errors]
    assert positions == sorted(positions), "problems are not sorted by line"


BAD_OVERLAY = Path("tests/fixtures/bad_overlay")
OVERLAY_FIXTURES = sorted((ROOT / BAD_OVERLAY).glob("*.yaml"))


def _overlay_target(path: Path) -> str:
    """The description a ``tests/fixtures/bad_overlay`` fixture's ``# on:`` line names: a path
    from the repository root, or ``example-robot-data:REL`` (skipped without it)."""
    text = path.read_text()
    (on,) = [line[len("# on:"):].strip() for line in text.splitlines() if line.startswith("# on:")]
    if not on.startswith("example-robot-data:"):
        return on
    return str(robot_data(on.split(":", 1)[1]))


@pytest.mark.parametrize(("folder", "fixtures"), [(BAD, FIXTURES),
                                                  (BAD_OVERLAY, OVERLAY_FIXTURES)])
def test_every_fixture_runs_and_adds_a_case(folder: Path, fixtures: list[Path]) -> None:
    """Every file in the folder is a fixture the parametrised tests run (one saved under
    another suffix would silently never run), each with '# expect:' lines, and no two
    expect the same messages (a copy adds no case)."""
    assert sorted((ROOT / folder).iterdir()) == fixtures
    expected = {p.name: tuple(sorted(header(p)[0])) for p in fixtures}
    assert [name for name, texts in expected.items() if not texts] == []
    same = sorted(name for name, texts in expected.items()
                  if list(expected.values()).count(texts) > 1)
    assert same == []


@pytest.mark.parametrize("path", OVERLAY_FIXTURES, ids=lambda p: p.stem)
def test_an_overlay_reports_every_problem_at_once(path: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """``tests/fixtures/bad_overlay/*.yaml``: overlays with several kinds of problem (unknown
    keys and joints, bad values, settling times), each fixture on the description its
    ``# on:`` line names; one run of ``check --overlay`` prints every problem, one line
    each in the overlay, sorted by line, and build writes nothing."""
    expects, _ = header(path)
    assert expects, f"{path.name} has no '# expect:' line"
    rel, target = str(BAD_OVERLAY / path.name), _overlay_target(path)
    code, err = run(capsys, "check", target, "--overlay", rel)
    assert code == 2, err
    _check_errors(err, expects, rel)
    out = tmp_path / "out"
    code, err = run(capsys, "build", target, "--overlay", rel, "-o", str(out), "-q")
    assert code == 2, err
    _check_errors(err, expects, rel)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: p.stem)
def test_build_refuses_and_writes_nothing(path: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    _, strict = header(path)
    out = tmp_path / "out"
    code, err = run(capsys, "build", str(BAD / path.name), "-o", str(out), "-q",
                    *(["--strict"] if strict else []))

    assert code == 2, err
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["alias_bomb", "expr_huge_power"])
def test_hostile_input_is_rejected_quickly(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """A hang guard, not a benchmark: these must be refused, never expanded or computed."""
    start = cpu_seconds()
    code, _ = run(capsys, "check", str(BAD / f"{name}.yaml"))
    used = cpu_seconds() - start

    assert code == 2
    assert used < CPU_GUARD_S, f"{name} took {used:.2f} s of CPU"


def test_triangle_inequality_is_only_a_warning_without_strict(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run(capsys, "check", str(BAD / "triangle_inequality.yaml"))

    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, err
    assert "triangle_inequality.yaml:9:14: links[0].inertia:" in warnings[0]
    assert "link 'rod'" in warnings[0]
    assert "I1 + I2 >= I3" in warnings[0]
