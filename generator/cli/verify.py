"""``ctcgen verify``: the compiled kernels against independent references."""
from __future__ import annotations

import argparse
from typing import Any

from ..core.files import check_output_dir, writing_into
from .options import (
    add_formulation,
    add_params,
    add_precision,
    add_robot,
    kernel_needed,
    load,
    loading,
    positive_int,
    reuse,
)

NAME = "verify"
#: ``ctcgen --help``'s line.
HELP = ("compare the compiled kernels with independent references (numeric Newton-Euler; SymPy "
        "up to 4 joints)")
#: What ``ctcgen verify --help`` says first.
DESCRIPTION = ("Build if needed and compare every compiled function with an independent "
               "reference at random and edge states; exit 1 when one is beyond the tolerance.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p, reuse=True)
    p.add_argument("-o", "--out", help="folder of the build (default generated/NAME)")
    add_precision(p, reuse=True)
    p.add_argument("-n", "--states", type=positive_int, default=1000,
                   help="random states, at least 1 (default 1000); 8 edge states are added (q at "
                        "zero, at the limits and at large angles, each at rest and moving), so "
                        "the report counts N + 8")
    p.add_argument("--reference", choices=("auto", "numeric", "sympy"), default="auto",
                   help="numeric Newton-Euler always; the SymPy model too up to 4 joints "
                        "(auto, default), never (numeric) or whatever the size (sympy: slow)")
    add_formulation(p, reuse=True)
    add_params(p, reuse=True)
    return p


def run(args: argparse.Namespace) -> int:
    from ctcgen.bindings.kernel import load_kernel

    from ..commands.verify import verify
    from ..core.progress import Progress
    from ..pipeline.stages import build, default_out_dir

    out, opts = reuse(args)
    desc = load(args, **loading(opts))
    out = check_output_dir(out or default_out_dir(desc))
    with writing_into(out), kernel_needed("verify"):
        build(args.file, out, quiet=args.quiet, **opts)
    report = verify(load_kernel(out), desc, n=args.states, policy=args.reference,
                    progress=Progress(args.quiet))
    for line in report.lines():
        print(line)
    cost = sum(r.seconds or 0.0 for r in report.references) + report.seconds
    print(f"verify: {'ok' if report.ok else 'FAILED'} ({report.states} states, {cost:.1f} s)")
    return 0 if report.ok else 1
