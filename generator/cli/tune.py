"""``ctcgen tune``: the shortest settling times within the effort limits."""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ..core.errors import UsageError
from ..core.files import check_output_dir, check_output_file, writing_into, written_by_ctcgen
from .options import (
    add_formulation,
    add_params,
    add_precision,
    add_robot,
    kernel_needed,
    load,
    loading,
    plot_formats,
    rate_report,
    reuse,
)

NAME = "tune"
#: ``ctcgen --help``'s line.
HELP = "the shortest settling times within the effort limits for a scenario"
#: What ``ctcgen tune --help`` says first.
DESCRIPTION = ("Build if needed and find the shortest settling times (one per joint, or one "
               "common value) whose computed-torque effort, simulated for a scenario on the "
               "nominal model in the generated C loop, stays within (1 - margin) x each joint's "
               "effort limit; print the table, optionally write it as JSON, as an overlay that "
               "`build` takes, and a plot of peak effort against T_s (docs/control.md).")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p, reuse=True)
    p.add_argument("-s", "--scenario", required=True,
                   help="scenario file (YAML): its reference, initial state, step, rate and "
                        "disturbances")
    p.add_argument("-o", "--out", help="folder of the build (default generated/NAME)")
    add_precision(p, reuse=True)
    add_formulation(p, reuse=True)
    add_params(p, reuse=True)
    # defaults: ctcgen.commands.tune.MARGIN and TOLERANCE (not imported here: start-up time)
    p.add_argument("--margin", type=float, default=None,
                   help="keep |u| <= (1 - MARGIN) x each effort limit; in [0, 1) "
                        "(default 0.1)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--per-joint", dest="mode", action="store_const", const="per_joint",
                       default="per_joint",
                       help="one settling time per joint with a limit, each as short as its "
                            "own limit allows with the others' fixed (default)")
    group.add_argument("--common", dest="mode", action="store_const", const="common",
                       help="one settling time for every joint")
    p.add_argument("--tolerance", type=float, default=None, metavar="SECONDS",
                   help="absolute tolerance on each settling time (default 0.001 s)")
    p.add_argument("--json", metavar="OUT.json", help="write the table (settling_time, "
                   "peak_effort, binding_joint, ... by joint; see docs/control.md)")
    p.add_argument("--plot", metavar="PNG", help="write peak effort against T_s per joint, "
                   "with the limits (needs matplotlib)")
    p.add_argument("--write-overlay", metavar="OUT.yaml",
                   help="write the settling times as an overlay: ctcgen build ROBOT "
                        "--overlay OUT.yaml")
    p.add_argument("--force", action="store_true",
                   help="let --write-overlay replace a file that ctcgen tune did not write")
    return p


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from ctcgen.bindings.kernel import load_kernel

    from ..commands.scenario import load_scenario
    from ..commands.tune import MARGIN, OVERLAY_MARKER, TOLERANCE, check_options, tune
    from ..core.progress import Progress
    from ..pipeline.stages import build, default_out_dir

    margin = MARGIN if args.margin is None else args.margin
    tolerance = TOLERANCE if args.tolerance is None else args.tolerance
    check_options(margin, args.mode, tolerance)
    if args.write_overlay:
        target = Path(args.write_overlay)
        if Path(os.path.abspath(target)) == Path(os.path.abspath(args.file)):
            raise UsageError(f"{args.write_overlay}: --write-overlay is the robot description; "
                             "give another path")
        check_output_file(target, "--write-overlay", {"yaml": "YAML", "yml": "YAML"})
        if target.exists() and not args.force and not written_by_ctcgen(target,
                                                                         OVERLAY_MARKER):
            raise UsageError(f"{args.write_overlay}: exists and was not written by ctcgen tune "
                             f"(no '{OVERLAY_MARKER}' header); refusing to overwrite it: give "
                             "another path, or --force")
    if args.json:
        check_output_file(args.json, "--json")
    if args.plot:  # checked now, not after the search
        check_output_file(args.plot, "--plot", plot_formats())
    out, opts = reuse(args)
    desc = load(args, **loading(opts))
    scenario = load_scenario(args.scenario, desc)
    out = check_output_dir(out or default_out_dir(desc))
    with writing_into(out), kernel_needed("tune"):
        build(args.file, out, quiet=args.quiet, **opts)
    kernel = load_kernel(out)
    result = tune(kernel, scenario, desc, margin=margin, mode=args.mode,
                  tolerance=tolerance, curves=bool(args.plot),
                  progress=Progress(args.quiet))
    for line in result.lines():
        print(line)
    # the tuned settling times at the scenario's control rate (drift, stability)
    rate_report(desc, kernel, args, dataclasses.replace(
        scenario, settling_time=tuple(float(t) for t in result.settling_time)))
    command = (f"ctcgen tune {args.file} --scenario {args.scenario} --margin {margin:g} "
               f"--{args.mode.replace('_', '-')} --tolerance {tolerance:g}")
    figure = result.figure(f"{desc.name}: peak effort against the settling time "
                           f"({Path(args.scenario).name})") if args.plot else None
    if args.json:
        result.write_json(args.json, robot=desc.name, description=args.file,
                          scenario=args.scenario)
        print(f"wrote {args.json}")
    if args.write_overlay:
        result.write_overlay(args.write_overlay, command)
        print(f"wrote {args.write_overlay}")
    if figure is not None:
        from ..core.files import atomic_write

        atomic_write(args.plot, lambda fh: figure.savefig(
            fh, format=Path(args.plot).suffix[1:] or "png"), binary=True)
        print(f"wrote {args.plot}")
    return 0
