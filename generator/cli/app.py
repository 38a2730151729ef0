"""``ctcgen`` command line: composes the stages, nothing more.

One module per subcommand (``NAME``, ``HELP``, ``DESCRIPTION``, ``add_parser(sub)``,
``run(args) -> int``), registered in :data:`COMMANDS`; what they share is
:mod:`ctcgen.cli.options`.

Exit codes: 0 success, 2 bad input or usage, 1 build failure or a failed check.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import os
import sys
import traceback
import warnings
from collections.abc import Sequence

from .. import __version__
from ..core.errors import CtcgenError, DescriptionError, LogError, UsageError
from . import (
    build,
    check,
    excite,
    expand,
    export_urdf,
    identify,
    import_urdf,
    show,
    simulate,
    tune,
    verify,
)
from .options import Parser

#: The subcommands, in the order ``ctcgen --help`` lists them.
COMMANDS = (build, check, show, simulate, tune, verify, excite, import_urdf, export_urdf,
            identify, expand)


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="ctcgen", description="Robot description -> verified C kernels for "
                                          "computed-torque control.")
    p.add_argument("--version", action="version", version=f"ctcgen {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (tests call ``main([...])``)."""
    args = _parser().parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            code = _dispatch(args)
        # A description loaded twice (by the command and by build) warns twice: once is enough.
        for message in dict.fromkeys(str(w.message) for w in caught):
            print(f"warning: {message}", file=sys.stderr)
        return code
    except (DescriptionError, LogError) as exc:
        for line in str(exc).splitlines():
            print(line, file=sys.stderr)
        return exc.exit_code
    except CtcgenError as exc:
        print(f"ctcgen: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("ctcgen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `ctcgen show ... | head`: the reader left; not an error of ours
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as the shell's own tools
    except OSError as exc:  # the file system or the machine, not ctcgen: say which file
        if args.debug:
            traceback.print_exc()
        where = f"{exc.filename}: " if exc.filename is not None else ""
        print(f"ctcgen: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2 if exc.errno in _USER_ERRNOS else 1
    except Exception as exc:  # noqa: BLE001 -- last resort: one line, traceback on request
        if args.debug:
            traceback.print_exc()
        print(f"ctcgen: internal error: {type(exc).__name__}: {exc} (--debug for the traceback)",
              file=sys.stderr)
        return 1


#: OSErrors about a path the user gave (exit 2); others (a full disk, I/O) exit 1.
_USER_ERRNOS = {errno.ENOENT, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR,
                errno.EISDIR, errno.EEXIST, errno.ENAMETOOLONG, errno.ELOOP}


def _dispatch(args: argparse.Namespace) -> int:
    # Path("") would be "."
    for option in ("file", "out", "scenario", "plot", "csv", "json", "build_dir", "report",
                   "animate", "write_overlay"):
        if getattr(args, option, None) == "":
            flag = option if option == "file" else f"--{option.replace('_', '-')}"
            raise UsageError(f"{flag} is empty; give a path")
    (command,) = [c for c in COMMANDS if c.NAME == args.command]
    return int(command.run(args))


if __name__ == "__main__":
    sys.exit(main())
