"""What the subcommands share: the parser class, the value types of options, the option
groups (robot, formulation, params, precision, control rate), the description's loading,
the reuse of a build's recorded options, and the control-rate report.
"""
from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from ..core.errors import CompilerNotFoundError, CtcgenError, UsageError
from ..core.files import check_output_file, written_by_ctcgen

if TYPE_CHECKING:  # the stages are imported when a command needs them (start-up time)
    from ctcgen.bindings.kernel import Kernel

    from ..commands.scenario import Scenario
    from ..control.rates import MassMatrix
    from ..description.robot import RobotDescription


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        print(f"ctcgen: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return value


def comma_list(text: str) -> list[str]:
    """An option's value of names separated by commas, each stripped (empty ones kept,
    for the caller's check to name)."""
    return [part.strip() for part in text.split(",")]


def view(text: str) -> tuple[float, float]:
    """``--view=-60,20``: azimuth and elevation in degrees."""
    parts = text.split(",")
    try:
        az, el = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected azimuth,elevation in degrees, e.g. --view=-60,20") from None
    if not (abs(az) < float("inf") and -90.0 <= el <= 90.0):
        raise argparse.ArgumentTypeError(
            f"{text!r}: the azimuth must be finite and the elevation within [-90, 90] "
            "degrees, e.g. --view=-60,20")
    return az, el


def settling_times(text: str) -> list[float]:
    """``--settling-time 0.5`` or ``0.5,0.3``: numbers (their range is checked with
    the description)."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a number or a comma-separated list of numbers "
            "(write e.g. --settling-time 0.5 or --settling-time 0.5,0.3)") from None
    return values


def laws(text: str) -> list[str]:
    """--law's value: one law or several, comma-separated, each once."""
    from ..commands.scenario import law_problem

    laws = comma_list(text)
    for law in laws:
        problem = law_problem(law)
        if problem is not None:
            raise argparse.ArgumentTypeError(problem)
    if len(set(laws)) != len(laws):
        raise argparse.ArgumentTypeError(f"{text!r} names a law twice")
    return laws


def add_robot(sp: argparse.ArgumentParser, reuse: bool = False) -> None:
    # reuse: options left out are those recorded by the build in -o DIR (None here)
    recorded = " (default: as recorded by the build, else %s)" if reuse else " (default %s)"
    sp.add_argument("file", help="robot description: YAML, URDF or xacro, told by its "
                                 "content; - reads standard input")
    sp.add_argument("--strict", action="store_true", default=None if reuse else False,
                    help="inertia that breaks the triangle inequalities is an error")
    sp.add_argument("--mimic", choices=("reject", "independent"),
                    default=None if reuse else "reject",
                    help="URDF mimic joints: refuse or treat each as its own actuated "
                         "joint" + recorded % "reject")
    sp.add_argument("--overlay", metavar="YAML", default=None,
                    help="YAML merged onto the description: name, gravity, controller, "
                         "per-joint armature, friction, limits (see docs/description.md)")
    sp.add_argument("--settling-time", metavar="T[,T...]", type=settling_times,
                    default=None, help="settling times [s], one or one per joint; replace "
                                       "the description's")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    add_xacro(sp)


# xacro (docs/formats.md#xacro): its arguments and the ROS packages of $(find NAME)
def xacro_arg(text: str) -> tuple[str, str]:
    """``--xacro-arg NAME:=VALUE``, as ``xacro`` takes it on its command line."""
    name, sep, value = text.partition(":=")
    if not sep or not name.strip() or not name.strip().isidentifier():
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME:=VALUE, e.g. "
                                         "--xacro-arg prefix:=left_")
    return name.strip(), value.strip()


def package_dir(text: str) -> tuple[str, str]:
    """``--package NAME=DIR``: a ROS package's folder, for $(find NAME) and package://."""
    name, sep, folder = text.partition("=")
    if not sep or not name or not folder:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=DIR, e.g. "
                                         "--package my_robot_description=src/my_robot_description")
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"{text!r}: {folder} is not a folder (give the "
                                         f"folder of package {name}, which holds its "
                                         "package.xml)")
    return name, folder


def add_xacro(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--xacro-arg", metavar="NAME:=VALUE", type=xacro_arg, action="append",
                    default=None, help="a xacro argument ($(arg NAME)); repeatable")
    sp.add_argument("--package", metavar="NAME=DIR", type=package_dir, action="append",
                    default=None, help="the folder of ROS package NAME, for a xacro's "
                                       "$(find NAME) and package://NAME/ (before "
                                       "AMENT_PREFIX_PATH and ROS_PACKAGE_PATH); repeatable")


def extra(args: argparse.Namespace) -> dict[str, Any] | None:
    """The format options given on the command line (``ReadOptions.extra``), or None."""
    given: dict[str, Any] = {}
    if getattr(args, "xacro_arg", None):
        given["xacro_args"] = dict(args.xacro_arg)
    if getattr(args, "package", None):
        given["packages"] = dict(args.package)
    return given or None


def add_formulation(sp: argparse.ArgumentParser, reuse: bool = False) -> None:
    sp.add_argument("--formulation", choices=("auto", "recursive", "lagrangian"),
                    default=None if reuse else "auto",
                    help="kernels from recursive Newton-Euler/CRBA, the SymPy Lagrangian, "
                         "or per function the cheaper (auto" +
                         (", or as recorded by the build)" if reuse else ", default)"))


def add_params(sp: argparse.ArgumentParser, reuse: bool = False) -> None:
    sp.add_argument("--params", choices=("literal", "runtime"),
                    default=None if reuse else "literal",
                    help="dynamic parameters pi baked into the C as literals (literal" +
                         (", or as recorded by the build)" if reuse else ", default") +
                         ", fastest), or read at run time from a NAME_params_t that every "
                         "function of the model takes first (runtime: load identified "
                         "values or a payload without regenerating)")


def add_precision(sp: argparse.ArgumentParser, reuse: bool = False) -> None:
    sp.add_argument("--precision", choices=("double", "float"),
                    default=None if reuse else "double",
                    help="real type of the kernels (double" +
                         (", or as recorded by the build)" if reuse else ", default)"))


def add_control_rate(sp: argparse.ArgumentParser, default: str) -> None:
    sp.add_argument("--control-rate", type=float, metavar="HZ",
                    help="controller rate for the per-joint sampled-loop report "
                         f"(default: {default})")


def load(args: argparse.Namespace, **options: object) -> RobotDescription:
    """The description named on the command line, with its overlay and settling times."""
    from ..description.loader import load_description

    opts = {"strict": args.strict, "mimic": args.mimic, "overlay": args.overlay,
            "settling_time": args.settling_time, "extra": extra(args), **options}
    return load_description(args.file, **opts)


def reuse(args: argparse.Namespace) -> tuple[Path | None, dict[str, Any]]:
    """The build's folder (if known yet) and the options for verify/simulate: those given,
    else those recorded by the build there; says which given ones differ."""
    from ..pipeline.stages import reuse_options

    given = {k: getattr(args, k) for k in ("precision", "formulation", "mimic", "strict",
                                            "overlay", "settling_time", "params")}
    given["extra"] = extra(args)
    out, opts, notes = reuse_options(args.file, args.out, given)
    if not args.quiet:
        for note in notes:
            print(note, file=sys.stderr)
    return out, opts


def loading(opts: dict[str, Any]) -> dict[str, Any]:
    return {k: opts[k] for k in ("strict", "mimic", "overlay", "settling_time", "extra")}


@contextmanager
def kernel_needed(command: str) -> Iterator[None]:
    """Commands that run the compiled kernel cannot do without a compiler: say so,
    rather than suggest --no-compile, which they do not have."""
    try:
        yield
    except CompilerNotFoundError as exc:
        raise CompilerNotFoundError(exc.problem, exc.fix,
                                    f" ({command} runs the compiled kernel)") from None


def plot_formats() -> dict[str, str]:
    """The file types matplotlib can write (extension -> description)."""
    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError:
        raise UsageError("--plot needs matplotlib: pip install 'ctcgen[plot]'") from None
    return FigureCanvasBase.get_supported_filetypes()


def check_conversion_target(args: argparse.Namespace, marker: str) -> None:
    """``-o`` of import / export-urdf: never the input itself, and not a file ctcgen did
    not write (its header carries ``marker``) unless --force."""
    out, src = Path(args.out), Path(args.file)
    if (out.exists() and src.exists() and out.samefile(src)) or \
            Path(os.path.abspath(out)) == Path(os.path.abspath(src)):
        raise UsageError(f"{args.out}: -o is the input file {args.file}; writing it would "
                         f"replace the description being converted: give another -o")
    check_output_file(out, "-o")
    if out.exists() and not args.force and not written_by_ctcgen(out, marker):
        raise UsageError(f"{args.out}: exists and was not written by ctcgen (no "
                         f"'{marker}' header); refusing to overwrite it: give another -o, "
                         f"or --force to overwrite")


def with_control_rate(scenario: Scenario, rate: float) -> Scenario:
    import dataclasses

    steps = 1.0 / (rate * scenario.dt) if rate > 0 else 0.0
    if not (rate > 0 and round(steps) >= 1 and abs(steps - round(steps)) <= 1e-6 * steps):
        raise UsageError(f"--control-rate {rate:g}: the control period must be a whole number "
                         f"of integrator steps of {scenario.dt:g} s; use e.g. "
                         f"--control-rate {1 / scenario.dt:g}")
    return dataclasses.replace(scenario, control_every=round(steps))


def rate_report(desc: RobotDescription, kernel: Kernel | None, args: argparse.Namespace,
                 scenario: Scenario | None = None, mass_matrix: MassMatrix | None = None
                 ) -> None:
    """Print the per-joint control-rate report (stdout) and its warnings (stderr); M(q)
    from ``kernel``, else ``mass_matrix`` (or the description's CRBA)."""
    from ..commands.scenario import DEFAULT_CONTROL_EVERY, DEFAULT_DT
    from ..control.rates import damping, description_damping, rate_report

    if scenario is not None:
        rate = scenario.control_rate
        if rate is None:
            return  # continuous control: no sampling
        t_s = scenario.settling_time or desc.controller.settling_time
    else:
        rate = args.control_rate if args.control_rate is not None else \
            1.0 / (DEFAULT_CONTROL_EVERY * DEFAULT_DT)
        if not (0 < rate < float("inf")):
            raise UsageError(f"--control-rate {args.control_rate:g}: expected a rate in Hz, "
                             "> 0; use e.g. --control-rate 1000")
        t_s = desc.controller.settling_time
    try:
        model = damping(kernel.manifest, kernel.mass_matrix) \
            if kernel is not None and hasattr(kernel, "mass_matrix") else \
            description_damping(desc, mass_matrix)  # (a build without M: --functions)
    except CtcgenError as exc:
        print(f"warning: {exc}", file=sys.stderr)
        return
    report = rate_report(model, t_s, desc.controller.threshold, rate)
    if not args.quiet:
        for line in report.lines():
            print(line)
    for line in report.warnings():
        print(f"warning: {line}", file=sys.stderr)
