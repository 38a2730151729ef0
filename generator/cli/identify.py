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
    extra,
    load,
    plot_formats,
    positive_float,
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
    p.add_argument("--data", metavar="LOG.csv|BAG", action="append", required=True,
                   help="a log: t, q_<joint>, [qd_<joint>, qdd_<joint>,] u_<joint> (the "
                        "total joint effort), SI units; or a ROS bag of "
                        "sensor_msgs/JointState (a rosbag2 folder, its .mcap or .db3, or a "
                        "ROS 1 .bag); repeat for more logs")
    p.add_argument("--validate", metavar="LOG.csv|BAG", action="append", default=[],
                   help="a held-out log (read as --data is, not fitted): the report and the "
                        "summary give the description's and the identified model's "
                        "prediction error on it; repeat for more")
    p.add_argument("--holdout", metavar="FRACTION", type=float, default=0.0,
                   help="hold out the last FRACTION (e.g. 0.2) of each --data log's rows "
                        "(contiguous, not random): fit the rest, report the prediction "
                        "error on these as on a --validate log")
    p.add_argument("--topic", default=None,
                   help="the JointState topic of the bags (default /joint_states)")
    p.add_argument("--time", choices=("header", "receive"), default=None,
                   help="a bag sample's time: its header stamp (default) or when it was "
                        "received (recorded)")
    p.add_argument("--max-gap", metavar="S", type=positive_float, default=None,
                   help="the longest interval between a bag's samples that is interpolated "
                        "across (default 4 sample intervals); longer gaps split the log")
    p.add_argument("--effort-scale", metavar="K", type=positive_float, default=1.0,
                   help="multiply every logged effort by K (e.g. 0.001 for mN m); per joint "
                        "sign, gear ratio and scale: the overlay's joints.NAME.logged_effort")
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
    p.add_argument("--patch", metavar="ROBOT.urdf",
                   help="write the identified values into this URDF (the one ROBOT was read "
                        "from) instead: -o is then the patched URDF, byte for byte the same "
                        "but for the changed <inertial> and <dynamics>, and the armature goes "
                        "into OUT's overlay NAME.ctcgen.yaml beside it; a xacro: OUT is its "
                        "patched expansion, and the overlay names the xacro properties to "
                        "change (docs/xacro.md)")
    p.add_argument("--payload", metavar="LINK",
                   help="keep ROBOT's model (as given, or identified) and fit only the ten "
                        "inertial parameters of a rigid payload on LINK (a link behind fixed "
                        "joints, e.g. a tool flange, is fine): -o is then an overlay that adds "
                        "it (build --overlay OUT), and the report gives it as add_payload's "
                        "arguments (docs/identification.md, \"Payloads\")")
    p.add_argument("--force", action="store_true",
                   help="overwrite OUT even if ctcgen did not write it")
    return p


def run(args: argparse.Namespace) -> int:
    from ..commands.identify import IDENTIFIED_MARKER, REGULARISATION, identify
    from ..core.progress import Progress

    if args.patch:
        from ..description.urdf_patch import check_patch_target

        check_patch_target(args.out, (args.file, args.patch, *args.data, *args.validate),
                           args.force, IDENTIFIED_MARKER)
    else:
        check_conversion_target(args, IDENTIFIED_MARKER)
    for log in (*args.data, *args.validate):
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
    if args.payload is not None:
        given = [o for o, v in (("--patch", args.patch), ("--validate", args.validate),
                                ("--holdout", args.holdout), ("--plot", args.plot),
                                ("--regularisation", args.regularisation)) if v]
        if given:
            raise UsageError(f"{', '.join(given)} does not apply to --payload (which writes an "
                             "overlay and a report); drop it")
    if not 0.0 <= args.holdout < 1.0:
        raise UsageError(f"--holdout {args.holdout:g}: expected a fraction of the rows, "
                         ">= 0 and < 1, e.g. 0.2")
    desc = load(args)
    if args.payload is not None:
        return _run_payload(args, desc)
    from ..commands.bags import DEFAULT_TOPIC, is_bag
    from ..description.overlay import logged_effort

    bag_options = [o for o, v in (("--topic", args.topic), ("--time", args.time),
                                  ("--max-gap", args.max_gap)) if v is not None]
    if bag_options and not any(is_bag(p) for p in (*args.data, *args.validate)):
        raise UsageError(f"{', '.join(bag_options)} applies to bags (.bag, .mcap, .db3 or a "
                         "rosbag2 folder); no --data or --validate is one")
    result = identify(desc, args.data, consistent=args.consistent, cutoff=args.cutoff,
                      regularisation=regularisation, progress=Progress(args.quiet),
                      topic=args.topic or DEFAULT_TOPIC, time_source=args.time or "header",
                      max_gap=args.max_gap, effort_scale=args.effort_scale,
                      logged_effort=logged_effort(args.overlay, desc.joint_names),
                      validate=args.validate, holdout=args.holdout)
    text = result.yaml_text()  # refuses a model that is not physical: nothing written
    figure = result.figure() if args.plot else None
    from ..core.files import atomic_write

    overlay = None
    hints: list[str] = []  # the xacro properties to change (--patch of a xacro)
    if args.patch:
        from ..description.urdf_patch import write_patched

        assert result.description is not None  # yaml_text refused it otherwise
        overlay, _, hints = write_patched(args.patch, args.out, result.description,
                                          result.header(), extra(args))
    else:
        atomic_write(args.out, lambda fh: fh.write(text))
    if args.report:
        result.write_report(args.report)
        if hints:  # the xacro properties to change, after the report's own sections
            section = ("\n## The xacro\n\n" + f"`{args.out}` is the patched expansion of "
                       f"`{args.patch}`; to keep the xacro, change:\n\n" +
                       "".join(f"- {h}\n" for h in hints))
            report = Path(args.report).read_text(encoding="utf-8") + section
            atomic_write(args.report, lambda fh: fh.write(report))
    if figure is not None:
        atomic_write(args.plot, lambda fh: figure.savefig(
            fh, format=Path(args.plot).suffix[1:] or "png"), binary=True)
    if not args.quiet:
        joints = ", ".join(f"{j} {a:.3g} -> {b:.3g}" for j, a, b in zip(
            desc.joint_names, result.rms_description, result.rms))
        print(f"identify: {result.base.nb} base parameters from {result.samples} samples, "
              f"condition number {result.cond:.3g}; residual RMS (description -> "
              f"identified): {joints}")
        for v in result.validation:
            held = ", ".join(f"{j} {a:.3g} -> {b:.3g} ({100 * c:.3g} % of u, x {r:.3g})"
                             for j, a, b, c, r in zip(desc.joint_names, v.rms_description,
                                                      v.rms, v.relative, v.ratio))
            print(f"held-out {v.path}:{v.lines[0]}-{v.lines[1]} ({v.samples} samples): "
                  f"prediction RMS (description "
                  f"-> identified): {held}")
        for hint in hints:
            print(f"xacro: change {hint}")
        written = (args.out, overlay, args.report, args.plot)
        print("wrote " + ", ".join(str(p) for p in written if p))
    return 0


def _run_payload(args: argparse.Namespace, desc: Any) -> int:
    """``identify --payload LINK``: the payload's fit, its overlay (-o) and report."""
    from ..commands.bags import DEFAULT_TOPIC, is_bag
    from ..commands.payload import identify_payload
    from ..core.progress import Progress
    from ..description.overlay import logged_effort

    bag_options = [o for o, v in (("--topic", args.topic), ("--time", args.time),
                                  ("--max-gap", args.max_gap)) if v is not None]
    if bag_options and not any(is_bag(p) for p in args.data):
        raise UsageError(f"{', '.join(bag_options)} applies to bags (.bag, .mcap, .db3 or a "
                         "rosbag2 folder); no --data is one")
    fit = identify_payload(desc, args.payload, args.data, consistent=args.consistent,
                           cutoff=args.cutoff, progress=Progress(args.quiet),
                           topic=args.topic or DEFAULT_TOPIC, time_source=args.time or "header",
                           max_gap=args.max_gap, effort_scale=args.effort_scale,
                           logged_effort=logged_effort(args.overlay, desc.joint_names))
    fit.write_overlay(args.out)
    if args.report:
        fit.write_report(args.report)
    if not args.quiet:
        sm, _sc, _si = fit.std_rigid()
        undetermined = [n for n, d in zip(fit.parameter_names, fit.determined) if not d]
        print(f"identify: payload on {fit.link}: mass {fit.mass:.4g} +- {sm:.2g} kg, com "
              f"[{', '.join(f'{c:.4g}' for c in fit.com())}] m ({fit.link} frame), from "
              f"{fit.samples} samples; residual RMS (robot alone -> with the payload): "
              + ", ".join(f"{j} {a:.3g} -> {b:.3g}" for j, a, b in
                          zip(desc.joint_names, fit.rms_robot, fit.rms)))
        if undetermined:
            print(f"not determined by the logs (warnings above): {', '.join(undetermined)}")
        print(fit.arguments())
        print("wrote " + ", ".join(str(p) for p in (args.out, args.report) if p))
    return 0
