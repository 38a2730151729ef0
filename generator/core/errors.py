"""Exception hierarchy of ctcgen.

Every error a user can cause is a :class:`CtcgenError`; the CLI prints it as
one line per problem and exits with 2 (bad input) or 1 (build failure).
"""
from __future__ import annotations

from dataclasses import dataclass


class CtcgenError(Exception):
    """Base class of all errors ctcgen reports to users."""

    exit_code = 1


@dataclass(frozen=True)
class Problem:
    """One problem in a description file: ``file:line:col: field: problem; fix``."""

    path: str
    line: int
    col: int
    field: str
    problem: str
    fix: str = ""

    def __str__(self) -> str:
        text = f"{self.path}:{self.line}:{self.col}: {self.field}: {self.problem}"
        return f"{text}; {self.fix}" if self.fix else text


class DescriptionError(CtcgenError):
    """A description file has one or more problems (all of them are listed), file by
    file (a description and its overlay), each file's by line."""

    exit_code = 2

    def __init__(self, problems: list[Problem]):
        self.problems = sorted(problems, key=lambda p: (p.path, p.line, p.col, p.field))
        super().__init__("\n".join(str(p) for p in self.problems))


class UsageError(CtcgenError):
    """Wrong command-line usage or arguments."""

    exit_code = 2


class DerivationError(CtcgenError):
    """The symbolic derivation failed."""


class CodegenError(CtcgenError):
    """Code generation or template rendering failed."""


class BuildError(CtcgenError):
    """The C compiler failed; carries the command, the log path and the first error line."""

    def __init__(self, command: str, log_path: str, first_error: str):
        self.command = command
        self.log_path = log_path
        self.first_error = first_error
        super().__init__(f"C compilation failed: {first_error} (full log: {log_path})")


class VerificationError(CtcgenError):
    """Compiled kernels disagree with the symbolic reference."""


class CompilerNotFoundError(BuildError):
    """No C compiler to build the extension with (exit 1: the build could not run).

    The message is ``problem: fix`` and then ``alternative``, the way on without a
    compiler (by default ``--no-compile``; commands that run the kernel have none).
    """

    def __init__(self, problem: str, fix: str,
                 alternative: str = ", or build with --no-compile"):
        self.problem, self.fix = problem, fix
        self.command, self.log_path, self.first_error = "", "", problem
        CtcgenError.__init__(self, f"{problem}: {fix}{alternative}")


class SimulationDiverged(CtcgenError):
    """A closed-loop run blew up (the state left any sane bound): the integrator's step
    is too long for the model's damping or gains; the message names the joint and
    the options."""

    exit_code = 2


class LogError(CtcgenError):
    """A measurement log (``ctcgen identify --data``) cannot be used: one line,
    ``FILE:LINE: problem; fix`` (exit 2)."""

    exit_code = 2

    def __init__(self, path: str, line: int, problem: str, fix: str = ""):
        self.path, self.line, self.problem, self.fix = path, line, problem, fix
        text = f"{path}:{line}: {problem}"
        super().__init__(f"{text}; {fix}" if fix else text)


class IdentificationError(CtcgenError):
    """The logs do not determine the parameters (too little excitation), or the fit
    cannot be written as a description (exit 2: the data or the options are at fault)."""

    exit_code = 2
