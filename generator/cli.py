"""``ctcgen`` command line: composes the stages, nothing more.

Exit codes: 0 success, 2 bad input or usage, 1 build failure or a failed check.
"""
from __future__ import annotations

import argparse
import sys
import traceback
import warnings
from pathlib import Path
from typing import Sequence

from . import __version__
from .errors import CtcgenError, DescriptionError, UsageError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"ctcgen: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ctcgen", description="Robot description -> verified C kernels for "
                                           "computed-torque control.")
    p.add_argument("--version", action="version", version=f"ctcgen {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def robot(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("file", help="robot description (YAML, or URDF: *.urdf)")
        sp.add_argument("--strict", action="store_true",
                        help="inertia that breaks the triangle inequalities is an error")
        sp.add_argument("--mimic", choices=("reject", "independent"), default="reject",
                        help="URDF mimic joints: refuse (default) or treat each as its own "
                             "actuated joint")
        sp.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")

    def formulation(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--formulation", choices=("auto", "recursive", "lagrangian"),
                        default="auto", help="kernels from recursive Newton-Euler/CRBA, the "
                        "SymPy Lagrangian, or per function the cheaper (auto, default)")

    b = sub.add_parser("build", help="derive, generate C and compile the Python extension")
    robot(b)
    b.add_argument("-o", "--out", help="output folder (default generated/NAME)")
    b.add_argument("--precision", choices=("double", "float"), default="double")
    b.add_argument("--no-compile", action="store_true", help="write the C sources only")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    formulation(b)

    c = sub.add_parser("check", help="validate a description and report every problem")
    robot(c)

    s = sub.add_parser("show", help="print M, C, G and u_f, one entry per line (closed form "
                                    "up to 2 joints; beyond, kernel sizes and the small entries)")
    robot(s)
    s.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    s.add_argument("--digits", type=int, default=6,
                   help="significant digits of the numbers (default 6)")

    m = sub.add_parser("simulate", help="run a closed-loop scenario in the generated C loop")
    robot(m)
    m.add_argument("-s", "--scenario", help="scenario file (YAML); default: a step on each joint")
    m.add_argument("-o", "--out", help="folder of the build (default generated/NAME)")
    m.add_argument("--plot", metavar="PNG", help="write the figure (needs matplotlib)")
    m.add_argument("--csv", metavar="CSV", help="write the samples")

    v = sub.add_parser("verify", help="compare the compiled kernels with independent references "
                                      "(numeric Newton-Euler; SymPy up to 4 joints)")
    robot(v)
    v.add_argument("-o", "--out", help="folder of the build (default generated/NAME)")
    v.add_argument("--precision", choices=("double", "float"), default="double")
    v.add_argument("-n", "--states", type=int, default=1000, help="random states (default 1000)")
    v.add_argument("--reference", choices=("auto", "numeric", "sympy"), default="auto",
                   help="numeric Newton-Euler always; the SymPy model too up to 4 joints "
                        "(auto, default), never (numeric) or whatever the size (sympy: slow)")
    formulation(v)

    i = sub.add_parser("import", help="convert a URDF into a YAML description (lossless)")
    robot(i)
    i.add_argument("-o", "--out", required=True, help="YAML file to write")
    i.add_argument("--name", help="robot name (default: the URDF's, as a C identifier)")

    e = sub.add_parser("export-urdf", help="write a description as URDF")
    robot(e)
    e.add_argument("-o", "--out", required=True, help="URDF file to write")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (tests call ``main([...])``)."""
    args = _parser().parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            code = _dispatch(args)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        return code
    except DescriptionError as exc:
        for line in str(exc).splitlines():
            print(line, file=sys.stderr)
        return exc.exit_code
    except CtcgenError as exc:
        print(f"ctcgen: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("ctcgen: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: one line, traceback on request
        if args.debug:
            traceback.print_exc()
        print(f"ctcgen: internal error: {type(exc).__name__}: {exc} (--debug for the traceback)",
              file=sys.stderr)
        return 1


def _dispatch(args: argparse.Namespace) -> int:
    from .description import load_description

    if args.command == "check":
        desc = load_description(args.file, strict=args.strict, mimic=args.mimic)
        if not args.quiet:
            print(f"{args.file}: ok: robot {desc.name!r}, {desc.nq} actuated joint(s): "
                  f"{', '.join(desc.joint_names)}")
        return 0
    if args.command == "show":
        return _show(args)
    if args.command == "build":
        from .pipeline import build

        result = build(args.file, args.out, precision=args.precision,
                       compile=not args.no_compile, force=args.force, strict=args.strict,
                       quiet=args.quiet, formulation=args.formulation, mimic=args.mimic)
        if not args.quiet:
            print(f"{result.out_dir}", file=sys.stdout)
        return 0
    if args.command == "verify":
        return _verify(args)
    if args.command == "simulate":
        return _simulate(args)
    if args.command == "import":
        return _import(args)
    if args.command == "export-urdf":
        return _export_urdf(args)
    raise AssertionError(args.command)


def _show(args: argparse.Namespace) -> int:
    from .description import load_description
    from .pipeline import Progress
    from .show import check_digits, show_lines

    check_digits(args.digits)
    desc = load_description(args.file, strict=args.strict, mimic=args.mimic)
    for line in show_lines(desc, digits=args.digits, latex=args.latex,
                           progress=Progress(args.quiet)):
        print(line)
    return 0


def _verify(args: argparse.Namespace) -> int:
    from ctcgen.bindings.kernel import load_kernel

    from .description import load_description
    from .pipeline import Progress, build, default_out_dir
    from .verify import verify

    desc = load_description(args.file, strict=args.strict, mimic=args.mimic)
    out = Path(args.out) if args.out else default_out_dir(desc)
    build(args.file, out, precision=args.precision, quiet=args.quiet, strict=args.strict,
          formulation=args.formulation, mimic=args.mimic)
    report = verify(load_kernel(out), desc, n=args.states, policy=args.reference,
                    progress=Progress(args.quiet))
    for line in report.lines():
        print(line)
    cost = sum(r.seconds or 0.0 for r in report.references) + report.seconds
    print(f"verify: {'ok' if report.ok else 'FAILED'} ({report.states} states, {cost:.1f} s)")
    return 0 if report.ok else 1


def _simulate(args: argparse.Namespace) -> int:
    from ctcgen.bindings.kernel import load_kernel

    from .description import load_description
    from .pipeline import build, default_out_dir
    from .scenario import default_scenario, load_scenario
    from .simulate import plot, simulate, write_csv

    desc = load_description(args.file, strict=args.strict, mimic=args.mimic)
    scenario = load_scenario(args.scenario, desc) if args.scenario else default_scenario(desc)
    out = Path(args.out) if args.out else default_out_dir(desc)
    build(args.file, out, quiet=args.quiet, strict=args.strict, mimic=args.mimic)
    result = simulate(load_kernel(out), scenario, description=desc, progress=not args.quiet)
    for line in result.summary_lines():
        print(line)
    if args.csv:
        write_csv(result, args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        title = f"{desc.name}: computed-torque control" + (
            f" ({Path(args.scenario).name})" if args.scenario else "")
        plot(result, args.plot, title)
        print(f"wrote {args.plot}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from .description import to_yaml
    from .files import atomic_write

    if not args.file.lower().endswith(".urdf"):
        raise UsageError(f"{args.file}: import reads a URDF (*.urdf)")
    from .urdf import load_urdf

    desc = load_urdf(args.file, strict=args.strict, mimic=args.mimic, name=args.name)
    header = (f"Imported by ctcgen {__version__} from {desc.source}\n"
              f"(ctcgen import {Path(args.file).name}); edit freely: this file is the source now.")
    atomic_write(args.out, lambda fh: fh.write(to_yaml(desc, header)))
    if not args.quiet:
        print(f"wrote {args.out}: robot {desc.name!r}, {desc.nq} actuated joint(s)")
    return 0


def _export_urdf(args: argparse.Namespace) -> int:
    from .description import load_description
    from .files import atomic_write
    from .urdf import to_urdf

    desc = load_description(args.file, strict=args.strict, mimic=args.mimic)
    atomic_write(args.out, lambda fh: fh.write(to_urdf(desc)))
    if not args.quiet:
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
