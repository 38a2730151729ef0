"""``ctcgen excite``: an excitation trajectory for identification, as a scenario."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from ..core.errors import UsageError
from ..core.files import check_output_dir, check_output_file, writing_into, written_by_ctcgen
from .options import (
    add_robot,
    kernel_needed,
    load,
    loading,
    positive_float,
    positive_int,
)

NAME = "excite"
#: ``ctcgen --help``'s line.
HELP = "optimise an excitation trajectory for identification, written as a scenario"
#: What ``ctcgen excite --help`` says first.
DESCRIPTION = ("Optimise an excitation trajectory for identification (one finite Fourier series "
               "per joint, minimising the condition number of the base regressor within the "
               "joints' position, velocity and effort limits) and write it as a scenario for "
               "`ctcgen simulate`.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p, reuse=True)
    p.add_argument("-o", "--out", required=True, metavar="SCENARIO.yaml",
                   help="scenario file to write")
    p.add_argument("--periods", type=positive_int, default=5,
                   help="periods of the trajectory within the duration (default 5)")
    p.add_argument("--harmonics", type=positive_int, default=5,
                   help="harmonics of each joint's Fourier series (default 5)")
    p.add_argument("--duration", type=positive_float, default=20.0,
                   help="the scenario's horizon [s] (default 20); period = duration / periods")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    p.add_argument("--restarts", type=positive_int, default=4,
                   help="random starts, the best kept (default 4)")
    p.add_argument("--samples", type=positive_int, default=None,
                   help="instants per period for the condition number and the limits "
                        "(default 20 per harmonic, at least 64)")
    p.add_argument("--criterion", choices=("scaled", "unscaled"), default="scaled",
                   help="minimise the condition number of the base regressor with its "
                        "columns scaled by their norms over the joints' ranges (default) or "
                        "as it is, in SI units (docs/identification.md)")
    p.add_argument("--dt", type=positive_float, default=0.001,
                   help="the scenario's integrator step [s] (default 0.001)")
    p.add_argument("--control-rate", type=positive_float, default=1000.0, metavar="HZ",
                   help="the scenario's control rate (default 1000)")
    p.add_argument("--build-dir", metavar="DIR",
                   help="folder of the robot's build, whose kernel evaluates the regressor "
                        "(default generated/NAME)")
    p.add_argument("--force", action="store_true",
                   help="overwrite OUT even if ctcgen did not write it")
    return p


def run(args: argparse.Namespace) -> int:
    from ..commands.excite import MARKER, excite
    from ..core.progress import Progress
    from ..pipeline.stages import build, default_out_dir, reuse_options

    out_file = Path(args.out)
    if Path(os.path.abspath(out_file)) == Path(os.path.abspath(args.file)):
        raise UsageError(f"{args.out}: -o is the robot description; give another -o")
    check_output_file(out_file, "-o")
    if out_file.exists() and not args.force and not written_by_ctcgen(out_file, MARKER):
        raise UsageError(f"{args.out}: exists and was not written by ctcgen excite (no "
                         f"'{MARKER}' header); refusing to overwrite it: give another -o, or "
                         "--force to overwrite")
    given = {k: getattr(args, k, None) for k in ("formulation", "mimic", "strict", "overlay",
                                                 "settling_time")}
    out, opts, notes = reuse_options(args.file, args.build_dir, {**given, "precision": None})
    if not args.quiet:
        for note in notes:
            print(note, file=sys.stderr)
    if opts["precision"] != "double":
        raise UsageError(f"{out}: holds a {opts['precision']} build; excite needs double "
                         "precision: give --build-dir another folder")
    desc = load(args, **loading(opts))
    out = check_output_dir(out or default_out_dir(desc), "--build-dir")
    with writing_into(out), kernel_needed("excite"):
        build(args.file, out, quiet=args.quiet, **opts)
    from ctcgen.bindings.kernel import load_kernel

    result = excite(desc, periods=args.periods, harmonics=args.harmonics,
                    duration=args.duration, seed=args.seed, restarts=args.restarts,
                    samples=args.samples, dt=args.dt, control_rate=args.control_rate,
                    criterion=args.criterion, kernel=load_kernel(out),
                    progress=Progress(args.quiet))
    command = (f"ctcgen excite {args.file} -o {args.out} --periods {args.periods} "
               f"--harmonics {args.harmonics} --duration {args.duration:g} --seed {args.seed} "
               f"--restarts {args.restarts}"
               + (f" --samples {args.samples}" if args.samples else "")
               + (f" --criterion {args.criterion}" if args.criterion != "scaled" else "")
               + f" --dt {args.dt:g} --control-rate {args.control_rate:g}")
    result.write(out_file, command)
    if not args.quiet:
        for line in result.summary_lines():
            print(line)
        print(f"wrote {args.out}")
    return 0
