"""``ctcgen check``: validate a description, then the control-rate report."""
from __future__ import annotations

import argparse
from typing import Any

from .options import (
    add_control_rate,
    add_robot,
    load,
    rate_report,
)

NAME = "check"
#: ``ctcgen --help``'s line.
HELP = "validate a description and report every problem"
#: What ``ctcgen check --help`` says first.
DESCRIPTION = ("Validate a description and report every problem, one line each with file, line, "
               "column and the fix; builds nothing. A valid one is listed as read (each "
               "joint and body, one line each), the angles read as an exact multiple of pi/2 "
               "(file:line, as written, as read) and what the reader ignored.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p)
    add_control_rate(p, "the default scenario's, 1000 Hz")
    return p


def run(args: argparse.Namespace) -> int:
    from ..description.summary import ignored_lines, read_lines, snapped_lines
    from ..model.recursive import numeric_mass_matrix
    from ..pipeline.stages import check_description, shown_path

    desc = load(args)
    mass_matrix = numeric_mass_matrix(desc)  # for the M test and the rate report
    check_description(desc, mass_matrix)
    if not args.quiet:
        print(f"{shown_path(args.file)}: ok: robot {desc.name!r}, {desc.nq} actuated joint(s): "
              f"{', '.join(desc.joint_names)}")
        print("read:")
        print("\n".join(f"  {line}" for line in read_lines(desc)))
        print("read as exact (within 1e-10 of a multiple of pi/2, or of 0):")
        print("\n".join(f"  {line}" for line in snapped_lines(desc)))
        print("ignored:")
        print("\n".join(f"  {line}" for line in ignored_lines(desc)))
    rate_report(desc, None, args, mass_matrix=mass_matrix)
    return 0
