"""``ctcgen expand``: a xacro's expansion written as the URDF ctcgen reads."""
from __future__ import annotations

import argparse
from typing import Any

from .options import (
    add_xacro,
    check_conversion_target,
    extra,
)

#: The header comment of the expansions ctcgen writes (``xacro_format.expand``): an
#: existing file without it is the user's own and is not overwritten without --force.
EXPAND_MARKER = "Expanded by ctcgen with xacro"
NAME = "expand"
#: ``ctcgen --help``'s line.
HELP = "write a xacro's expansion (the URDF ctcgen reads from it)"
#: What ``ctcgen expand --help`` says first.
DESCRIPTION = ("Expand a xacro file as every command does (--xacro-arg, --package, "
               "AMENT_PREFIX_PATH, ROS_PACKAGE_PATH) and write the URDF: the file whose "
               "lines a message about 'FILE (expanded)' names. No ROS installation needed.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    p.add_argument("file", help="the xacro file; - reads standard input")
    p.add_argument("-o", "--out", required=True, help="URDF file to write")
    add_xacro(p)
    p.add_argument("--force", action="store_true",
                   help="overwrite OUT even if ctcgen did not write it")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    return p


def run(args: argparse.Namespace) -> int:
    from ..core.errors import UsageError
    from ..core.files import atomic_write
    from ..description.formats import detect, read_source
    from ..description.xacro_format import ARGS, PACKAGES, expand

    text, shown = read_source(args.file)
    kind = detect(text, shown)
    if kind != "xacro":
        raise UsageError(f"{shown}: not xacro (this is {kind}); expand takes a xacro file, "
                         "and every command reads the other formats as they are")
    check_conversion_target(args, EXPAND_MARKER)
    given = extra(args) or {}
    expanded = expand(text, shown, given.get(ARGS) or {}, given.get(PACKAGES) or {})
    atomic_write(args.out, lambda fh: fh.write(expanded))
    if not args.quiet:
        print(f"wrote {args.out}")
    return 0
