"""ctcgen.core.errors: the one-line forms the CLI prints (``file:line:col: field:
problem; fix``), problems sorted file by file and line by line, and the exit code of each
kind of error (2: the input or the options are at fault; 1: the build could not run)."""
from __future__ import annotations

import pytest

from ctcgen.core import errors as E


def test_a_problem_is_one_line_with_its_fix_when_it_has_one() -> None:
    assert str(E.Problem("a.yaml", 3, 7, "links[0].mass", "must be > 0", "write 1.0")) == \
        "a.yaml:3:7: links[0].mass: must be > 0; write 1.0"
    assert str(E.Problem("a.yaml", 3, 7, "mass", "must be > 0")) == "a.yaml:3:7: mass: must be > 0"


def test_description_errors_list_every_problem_by_file_then_line() -> None:
    found = [E.Problem("robot.yaml", 9, 1, "b", "late"), E.Problem("ov.yaml", 2, 5, "x", "o"),
             E.Problem("robot.yaml", 2, 9, "a", "col 9"),
             E.Problem("robot.yaml", 2, 3, "z", "col 3")]
    err = E.DescriptionError(found)
    assert str(err).splitlines() == ["ov.yaml:2:5: x: o", "robot.yaml:2:3: z: col 3",
                                     "robot.yaml:2:9: a: col 9", "robot.yaml:9:1: b: late"]
    assert err.exit_code == 2 and [p.field for p in err.problems] == ["x", "z", "a", "b"]


def test_build_errors_carry_the_command_and_the_log() -> None:
    err = E.BuildError("gcc -c x.c", "/tmp/build.log", "x.c:1: error: expected ';'")
    assert (err.command, err.log_path, err.exit_code) == ("gcc -c x.c", "/tmp/build.log", 1)
    assert str(err) == ("C compilation failed: x.c:1: error: expected ';' (full log: "
                        "/tmp/build.log)")
    missing = E.CompilerNotFoundError("no C compiler found", "install gcc")
    assert str(missing) == "no C compiler found: install gcc, or build with --no-compile"
    assert isinstance(missing, E.BuildError) and missing.first_error == "no C compiler found"
    assert str(E.CompilerNotFoundError("no cc", "install gcc", "")) == "no cc: install gcc"


def test_log_errors_name_file_and_line() -> None:
    assert str(E.LogError("log.csv", 12, "q0 is not a number", "fix the row")) == \
        "log.csv:12: q0 is not a number; fix the row"
    assert str(E.LogError("log.csv", 1, "no header")) == "log.csv:1: no header"


@pytest.mark.parametrize(("kind", "code"), [
    (E.DescriptionError, 2), (E.UsageError, 2), (E.SimulationDiverged, 2), (E.LogError, 2),
    (E.IdentificationError, 2), (E.DerivationError, 1), (E.CodegenError, 1),
    (E.BuildError, 1), (E.VerificationError, 1), (E.CompilerNotFoundError, 1),
])
def test_exit_codes(kind: type, code: int) -> None:
    """2 where the user's input or options are at fault, 1 where ctcgen could not run;
    every error a user can cause is a CtcgenError (the CLI catches only those)."""
    assert issubclass(kind, E.CtcgenError) and kind.exit_code == code
