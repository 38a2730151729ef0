"""``ctcgen show``: M, C, G and u_f (or the base parameters) as text or LaTeX."""
from __future__ import annotations

import argparse
from typing import Any

from ..core.errors import UsageError
from .options import (
    add_robot,
    load,
)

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
    return p


def run(args: argparse.Namespace) -> int:
    from ..commands.show import check_digits, show_lines
    from ..core.progress import Progress

    check_digits(args.digits)
    if args.base_parameters and args.latex:
        raise UsageError("show: --latex does not apply to --base-parameters")
    desc = load(args)
    if args.base_parameters:
        from ..commands.show import base_parameter_lines

        for line in base_parameter_lines(desc, args.digits):
            print(line)
        return 0
    for line in show_lines(desc, digits=args.digits, latex=args.latex,
                           progress=Progress(args.quiet)):
        print(line)
    return 0
