"""``ctcgen show``: M, C, G and u_f (or the base parameters) as text or LaTeX."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core.errors import UsageError
from .options import (
    add_robot,
    load,
)

if TYPE_CHECKING:
    from ..description.robot import RobotDescription

NAME = "show"
#: ``ctcgen --help``'s line.
HELP = ("print M, C, G and u_f, one entry per line (closed form up to 2 joints; beyond, kernel "
        "sizes and the small entries)")
#: What ``ctcgen show --help`` says first.
DESCRIPTION = ("Print the symbolic M(q), C(q, qd), G(q) and u_f(qd) of M qdd + C qd + G - u_f = "
               "u.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p)
    p.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    p.add_argument("--digits", type=int, default=6,
                   help="significant digits of the numbers (default 6)")
    p.add_argument("--base-parameters", action="store_true",
                   help="print the base parameters instead: their number NB and each as a "
                        "combination of the dynamic parameters pi (docs/identification.md)")
    p.add_argument("-o", "--out", metavar="DIR", default=None,
                   help="a build of FILE to read the plan from (its states and base "
                        "parameters; default: the one build of FILE under generated/, if "
                        "up to date; else computed as a build would)")
    return p


def run(args: argparse.Namespace) -> int:
    from ..commands.show import check_digits, show_lines
    from ..core.progress import Progress

    check_digits(args.digits)
    if args.base_parameters and args.latex:
        raise UsageError("show: --latex does not apply to --base-parameters")
    desc = load(args)
    manifest = plan_of(args, desc)
    if args.base_parameters:
        from ..commands.show import base_parameter_lines

        for line in base_parameter_lines(desc, args.digits, manifest):
            print(line)
        return 0
    for line in show_lines(desc, digits=args.digits, latex=args.latex,
                           progress=Progress(args.quiet), manifest=manifest):
        print(line)
    return 0


def plan_of(args: argparse.Namespace, desc: RobotDescription) -> dict[str, Any] | None:
    """The manifest (the plan serialised) of the build of ``desc`` in ``-o DIR``, else of
    the one build of FILE under generated/; None when there is none of ``desc`` as loaded
    (another description, overlay or settling time: its plan is not this one's). ``-o``
    naming a folder without such a build is an error."""
    from ctcgen.bindings.output import read_manifest

    from ..pipeline.stages import find_build

    out = Path(args.out) if args.out is not None else find_build(args.file)
    manifest = read_manifest(out) if out is not None and out.is_dir() else None
    if manifest is not None and manifest.get("source_sha256") == desc.sha256 and \
            "sample" in manifest and "parameters" in manifest:
        return manifest
    if args.out is not None:
        what = "no build" if manifest is None else \
            f"a build of another description (or of {args.file} before a change)"
        raise UsageError(f"show -o {args.out}: holds {what}; run ctcgen build {args.file} "
                         f"-o {args.out} first, or leave out -o")
    return None
