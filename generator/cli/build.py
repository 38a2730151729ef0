"""``ctcgen build``: derive, generate the C and compile the extension."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..codegen.resources import TARGETS
from ..core.files import check_output_dir, writing_into
from .options import (
    add_formulation,
    add_params,
    add_precision,
    add_robot,
    comma_list,
    extra,
    load,
)

NAME = "build"
#: ``ctcgen --help``'s line.
HELP = "derive, generate C and compile the Python extension"
#: What ``ctcgen build --help`` says first.
DESCRIPTION = ("Derive the dynamics, generate the C kernels and the firmware example, and "
               "compile the Python extension; skipped when the output is up to date.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p)
    p.add_argument("-o", "--out", help="output folder (default generated/NAME)")
    add_precision(p)
    p.add_argument("--no-compile", action="store_true", help="write the C sources only")
    p.add_argument("--force", action="store_true",
                   help="rebuild even if up to date, and overwrite files in the folder that "
                        "ctcgen did not write (or another robot's build)")
    add_formulation(p)
    add_params(p)
    p.add_argument("--resources", action=argparse.BooleanOptionalAction, default=None,
                   help="measure every public function's stack and code size for "
                        "resources.json (a second compile of NAME.c at -O2, beside the "
                        "extension's). Default: yes, unless a function has more than 10000 "
                        "operations (a large tree), where it would double the build's time, "
                        "or the extension is compiled and its functions have more than 15000 "
                        "operations in all (a 6-7-joint arm: a quarter of the build's time)")
    p.add_argument("--functions", type=comma_list, metavar="NAME[,NAME...]", default=None,
                   help="build only these functions of NAME.h (and the ones they need, "
                        "e.g. computed_torque brings the gains functions; listed as the "
                        "build starts): header, extension, verify and simulate follow; "
                        "default: every function (or the overlay's build: {functions: "
                        "[...]})")
    p.add_argument("--resources-targets", type=_targets, default=(), metavar="TARGET[,...]",
                   help="also measure them with a cross compiler, in resources.json's "
                        f"\"targets\" ({', '.join(TARGETS)}: {TARGETS['cortex-m4'][0]} "
                        f"{' '.join(TARGETS['cortex-m4'][1])}); implies --resources")
    return p


def _targets(text: str) -> tuple[str, ...]:
    """``--resources-targets``' value: names of TARGETS, comma-separated."""
    names = tuple(t for t in comma_list(text) if t)
    for t in names:
        if t not in TARGETS:
            raise argparse.ArgumentTypeError(
                f"unknown target {t!r}; choose from {', '.join(TARGETS)}")
    return names


def run(args: argparse.Namespace) -> int:
    from ..pipeline.stages import build, default_out_dir

    out = Path(args.out) if args.out else default_out_dir(load(args))
    check_output_dir(out)
    with writing_into(out):
        result = build(args.file, args.out, precision=args.precision,
                       compile=not args.no_compile, force=args.force, strict=args.strict,
                       quiet=args.quiet, formulation=args.formulation, mimic=args.mimic,
                       overlay=args.overlay, settling_time=args.settling_time,
                       params=args.params, resources=args.resources, extra=extra(args),
                       resources_targets=args.resources_targets, functions=args.functions)
    if not args.quiet:
        print(f"{result.out_dir}", file=sys.stdout)
    return 0
