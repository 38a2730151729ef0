"""``ctcgen identify``: the dynamic parameters fitted to logs."""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ..core.errors import UsageError
from ..core.files import check_output_file
from .options import (
    add_robot,
    check_conversion_target,
    load,
    plot_formats,
)

NAME = "identify"
#: ``ctcgen --help``'s line.
HELP = "fit the dynamic parameters to logs; write the identified description"
#: What ``ctcgen identify --help`` says first.
DESCRIPTION = ("Fit the dynamic parameters (masses, first moments, inertias, friction, armature) "
               "to measurement logs: weighted least squares on the base regressor, then a "
               "physically consistent fit; write the description with the identified values, and "
               "optionally a report and a figure (docs/identification.md).")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p)
    p.add_argument("--data", metavar="LOG.csv", action="append", required=True,
                   help="a log: t, q_<joint>, [qd_<joint>, qdd_<joint>,] u_<joint> (the "
                        "total joint effort), SI units; repeat for more logs")
    p.add_argument("-o", "--out", required=True, help="identified description (YAML) to write")
    p.add_argument("--consistent", action=argparse.BooleanOptionalAction, default=True,
                   help="physically consistent fit (pseudo-inertias positive definite, "
                        "friction and armature >= 0; default), or least squares only "
                        "(projected onto physical parameters, with a warning, where it is "
                        "not physical)")
    p.add_argument("--report", metavar="REPORT.md", help="write the report (markdown)")
    p.add_argument("--plot", metavar="PNG", help="write measured vs predicted effort (needs "
                                                 "matplotlib)")
    p.add_argument("--cutoff", metavar="HZ", type=float,
                   help="low-pass cut-off for logs without qd and qdd (default: 5 times the "
                        "band of q, at most 20%% of the sample rate)")
    p.add_argument("--regularisation", metavar="LAMBDA", type=float, default=None,
                   help="weight of the pull towards the description's values in the "
                        "consistent fit (default 1: a prior worth one sample)")
    p.add_argument("--force", action="store_true",
                   help="overwrite OUT even if ctcgen did not write it")
    return p


def run(args: argparse.Namespace) -> int:
    from ..commands.identify import IDENTIFIED_MARKER, REGULARISATION, identify
    from ..core.progress import Progress

    check_conversion_target(args, IDENTIFIED_MARKER)
    for log in args.data:
        if Path(os.path.abspath(log)) == Path(os.path.abspath(args.out)):
            raise UsageError(f"{args.out}: -o is the log {log}; give another -o")
    if args.report:
        check_output_file(args.report, "--report")
    if args.plot:  # checked now, not after the fit
        check_output_file(args.plot, "--plot", plot_formats())
    regularisation = REGULARISATION if args.regularisation is None else args.regularisation
    if args.regularisation is not None and not args.consistent:
        raise UsageError("--regularisation applies to the consistent fit; drop it or "
                         "--no-consistent")
    if not regularisation > 0:
        raise UsageError(f"--regularisation {regularisation:g}: expected a number > 0, "
                         "e.g. 1")
    desc = load(args)
    result = identify(desc, args.data, consistent=args.consistent, cutoff=args.cutoff,
                      regularisation=regularisation, progress=Progress(args.quiet))
    text = result.yaml_text()  # refuses a model that is not physical: nothing written
    figure = result.figure() if args.plot else None
    from ..core.files import atomic_write

    atomic_write(args.out, lambda fh: fh.write(text))
    if args.report:
        result.write_report(args.report)
    if figure is not None:
        atomic_write(args.plot, lambda fh: figure.savefig(
            fh, format=Path(args.plot).suffix[1:] or "png"), binary=True)
    if not args.quiet:
        joints = ", ".join(f"{j} {a:.3g} -> {b:.3g}" for j, a, b in zip(
            desc.joint_names, result.rms_description, result.rms))
        print(f"identify: {result.base.nb} base parameters from {result.samples} samples, "
              f"condition number {result.cond:.3g}; residual RMS (description -> "
              f"identified): {joints}")
        print(f"wrote {args.out}" + "".join(f", {p}" for p in (args.report, args.plot) if p))
    return 0
