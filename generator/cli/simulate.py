"""``ctcgen simulate``: a closed-loop scenario in the generated C loop (one law, or
several compared), with its summary, figure, samples, JSON and animation."""
from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..control.laws import LAWS
from ..core.errors import UsageError
from ..core.files import check_output_dir, check_output_file, writing_into
from .options import (
    add_control_rate,
    add_formulation,
    add_params,
    add_precision,
    add_robot,
    kernel_needed,
    laws,
    load,
    loading,
    plot_formats,
    positive_float,
    positive_int,
    rate_report,
    reuse,
    view,
    with_control_rate,
)

if TYPE_CHECKING:  # imported when the command runs (start-up time)
    from ctcgen.bindings.kernel import Kernel

    from ..commands.scenario import Scenario
    from ..description.robot import RobotDescription

NAME = "simulate"
#: ``ctcgen --help``'s line.
HELP = "run a closed-loop scenario in the generated C loop"
#: What ``ctcgen simulate --help`` says first.
DESCRIPTION = ("Build if needed, run a closed-loop scenario in the generated C loop and print a "
               "summary per joint (settling time and overshoot after each step, peak effort, "
               "tracking error); optionally write a figure, the samples, the summary as JSON and "
               "an animation of the robot (GIF, MP4 or HTML).")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p, reuse=True)
    p.add_argument("-s", "--scenario", help="scenario file (YAML); default: a step on each joint")
    p.add_argument("-o", "--out", help="folder of the build (default generated/NAME)")
    add_precision(p, reuse=True)
    add_formulation(p, reuse=True)
    add_params(p, reuse=True)
    p.add_argument("--plot", metavar="PNG", help="write the figure (needs matplotlib)")
    p.add_argument("--law", metavar="LAW[,LAW...]", type=laws, default=None,
                   help=f"the control law: {', '.join(law.name for law in LAWS)} (default: "
                        "the scenario's "
                        "controller.law, else computed_torque); several, comma-separated, run "
                        "one after another on the same plant and are compared side by side in "
                        "the summary, --plot and --json")
    p.add_argument("--csv", metavar="CSV", help="write the samples")
    p.add_argument("--json", metavar="SUMMARY.json", help="write the summary's numbers (per "
                   "joint and step; see docs/simulation.md)")
    p.add_argument("--animate", metavar="OUT", help="write an animation of the run: .gif, .mp4 "
                   "(needs ffmpeg) or .html (a self-contained page); needs matplotlib")
    p.add_argument("--fps", type=positive_int, default=None,
                   help="frames per second of --animate (default 30; a GIF at most 50)")
    p.add_argument("--speed", type=positive_float, default=None,
                   help="seconds of the run per second of --animate (default 1: real time)")
    p.add_argument("--view", metavar="AZ,EL", type=view, default=None,
                   help="camera of --animate: azimuth and elevation in degrees "
                        "(default -60,20; a negative azimuth needs '=': --view=-60,20)")
    p.add_argument("--size", metavar="N|WxH", default=None,
                   help="frame of --animate in pixels: the longer side N (default 480; the "
                        "other from the robot's extent) or WxH; the robot fills it")
    p.add_argument("--plant-mujoco", metavar="MODEL", default=None,
                   help="run the law against MuJoCo's simulation of MODEL (an MJCF or a URDF "
                        "MuJoCo loads; its joints matched by name) instead of the generated "
                        "C loop's plant; needs the mujoco package (docs/simulation.md)")
    p.add_argument("--compare", action="store_true",
                   help="with --plant-mujoco: run both plants, the C loop's and MuJoCo's, "
                        "and compare them in the summary, --plot and --json")
    add_control_rate(p, "the scenario's; this option overrides it")
    return p


def run(args: argparse.Namespace) -> int:
    from ..commands.simulate import simulate
    from ..commands.simulation.figures import plot
    from ..commands.simulation.summary import write_csv, write_json

    if args.compare and not args.plant_mujoco:
        raise UsageError("--compare compares the C loop's plant with MuJoCo's: give "
                         "--plant-mujoco MODEL too")
    if (args.law is not None and len(args.law) > 1) or args.compare:
        return _simulate_laws(args)
    desc, scenario, kernel, animation = _prepare(args)
    law = args.law[0] if args.law else None
    if args.plant_mujoco:
        from ..commands.mujoco_plant import simulate_mujoco

        result = simulate_mujoco(kernel, args.plant_mujoco, scenario, description=desc,
                                 law=law, progress=not args.quiet)
    else:
        result = simulate(kernel, scenario, description=desc, progress=not args.quiet,
                          law=law)
    for line in result.summary_lines():
        print(line)
    if args.csv:
        write_csv(result, args.csv)
        print(f"wrote {args.csv}")
    if args.json:
        write_json(result, args.json, robot=desc.name, description=args.file)
        print(f"wrote {args.json}")
    if args.plot:
        what = "computed-torque" if result.law == "computed_torque" else result.law
        title = f"{desc.name}: {what} control" + (
            f" ({Path(args.scenario).name})" if args.scenario else "")
        plot(result, args.plot, title)
        print(f"wrote {args.plot}")
        _plot_estimates([result], args.plot, desc.name)
    if args.animate:
        from ..commands.animate import animate

        start = time.perf_counter()
        frames = animate(result, desc, args.animate, progress=not args.quiet, **animation)
        print(f"wrote {args.animate} ({frames} frames, {time.perf_counter() - start:.1f} s)")
    return 0


def _simulate_laws(args: argparse.Namespace) -> int:
    """``simulate --law a,b``: one run per law on the same plant, each law's summary, then
    the side-by-side comparison; --plot and --json compare them (--csv and --animate take
    one run: refused). With --compare, each law runs on both plants, the C loop's and
    MuJoCo's (--plant-mujoco)."""
    from ..commands.simulate import simulate_laws
    from ..commands.simulation.figures import plot
    from ..commands.simulation.summary import comparison_lines, write_comparison_json

    given = ",".join(args.law) if args.law else None
    for flag in ("csv", "animate"):
        if getattr(args, flag):
            what = f"--law {given}" if given and len(args.law) > 1 else "--compare"
            raise UsageError(f"--{flag} writes one run; with {what} give one law and one "
                             f"plant, or drop --{flag}")
    desc, scenario, kernel, _ = _prepare(args)
    names = args.law or [scenario.law]
    results = [] if args.plant_mujoco and not args.compare else \
        simulate_laws(kernel, scenario, names, description=desc, progress=not args.quiet)
    if args.plant_mujoco:  # each law's MuJoCo run after its C-loop run (with --compare)
        from ..commands.mujoco_plant import simulate_mujoco

        c_loop = {r.law: r for r in results}
        results = []
        for law in names:
            if law in c_loop:
                results.append(c_loop[law])
            results.append(simulate_mujoco(kernel, args.plant_mujoco, scenario,
                                           description=desc, law=law, progress=not args.quiet))
    for result in results:
        print(f"== law {result.name}")
        for line in result.summary_lines():
            print(line)
    print("==")
    for line in comparison_lines(results):
        print(line)
    if args.json:
        write_comparison_json(results, args.json, robot=desc.name, description=args.file)
        print(f"wrote {args.json}")
    if args.plot:
        title = f"{desc.name}: {', '.join(r.name for r in results)} compared" + (
            f" ({Path(args.scenario).name})" if args.scenario else "")
        plot(results, args.plot, title)
        print(f"wrote {args.plot}")
        _plot_estimates(results, args.plot, desc.name)
    return 0


def _prepare(args: argparse.Namespace) -> tuple[RobotDescription, Scenario, Kernel,
                                                 dict[str, Any]]:
    """What every simulate run sets up first: the description (with the build's recorded
    options), the scenario, the output files checked before the simulation runs (--csv,
    --json, --plot, --animate's options), the build, its kernel and the control-rate
    report. Returns (description, scenario, kernel, --animate's options)."""
    from ctcgen.bindings.kernel import load_kernel

    from ..commands.scenario import default_scenario, load_scenario
    from ..commands.simulate import require_functions
    from ..pipeline.stages import build, default_out_dir

    out, opts = reuse(args)
    desc = load(args, **loading(opts))
    scenario = load_scenario(args.scenario, desc) if args.scenario else default_scenario(desc)
    if args.control_rate is not None:
        scenario = with_control_rate(scenario, args.control_rate)
    out = check_output_dir(out or default_out_dir(desc))
    for flag in ("csv", "json"):
        if getattr(args, flag):
            check_output_file(getattr(args, flag), f"--{flag}")
    if args.plot:  # checked now, not after the simulation has run
        check_output_file(args.plot, "--plot", plot_formats())
    animation = _animation_options(args)
    with writing_into(out), kernel_needed("simulate"):
        build(args.file, out, quiet=args.quiet, **opts)
    kernel = load_kernel(out)
    for law in args.law or [scenario.law]:  # a build of some functions: what it lacks
        require_functions(kernel, law, loop=not args.plant_mujoco)
    rate_report(desc, kernel, args, scenario)
    return desc, scenario, kernel, animation


def _plot_estimates(results: Sequence[Any], path: str, robot: str) -> None:
    """Beside --plot PATH, an adaptive run's estimates of the base parameters
    (PATH_estimates.png: ctcgen.commands.simulation.figures.estimates_path; with two
    estimating laws, PATH_estimates_LAW.png each)."""
    from ..commands.simulation.figures import estimates_path, plot_estimates
    from ..commands.simulation.results import AdaptiveResult

    estimating = [r for r in results if isinstance(r, AdaptiveResult) and r.pi_hat is not None]
    for result in estimating:
        assert result.pi_hat is not None
        where = estimates_path(path)
        if len(estimating) > 1:  # --law adaptive,composite: one file per law
            where = where.with_name(f"{where.stem}_{result.law}{where.suffix}")
        plot_estimates(result, where, f"{robot}: {result.law} law, estimates of the "
                                      f"{result.pi_hat.shape[1]} base parameters")
        print(f"wrote {where}")


def _animation_options(args: argparse.Namespace) -> dict[str, Any]:
    """--animate's options, checked before the simulation runs (the path, its format,
    ffmpeg for .mp4, the size); --fps, --speed, --view and --size only with --animate."""
    given = {k: getattr(args, k) for k in ("fps", "speed", "view", "size")
             if getattr(args, k) is not None}
    if not args.animate:
        if given:
            flags = ", ".join(f"--{k}" for k in given)
            raise UsageError(f"{flags} set the animation: add --animate OUT (.gif, .mp4 or "
                             ".html), or drop them")
        return {}
    from ..commands.animate import check_options

    check_options(args.animate, **given)
    return given
