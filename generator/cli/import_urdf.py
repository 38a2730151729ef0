"""``ctcgen import``: a description in another format (a URDF, ...) converted into YAML."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .. import __version__
from ..core.errors import UsageError
from .options import (
    add_robot,
    check_conversion_target,
    extra,
)

#: The header comment of the YAML files ``import`` writes: an existing file without it
#: is the user's own and is not overwritten without --force.
IMPORT_MARKER = "Imported by ctcgen"
NAME = "import"
#: ``ctcgen --help``'s line.
HELP = "convert a URDF (or another format) into a YAML description (lossless)"
#: What ``ctcgen import --help`` says first.
DESCRIPTION = ("Convert a URDF (or another format ctcgen reads, told by its content) into a "
               "YAML description, losing nothing that the dynamics use; edit it from then on.")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help=HELP, description=DESCRIPTION)
    add_robot(p)
    p.add_argument("-o", "--out", required=True, help="YAML file to write")
    p.add_argument("--name", help="robot name (default: the URDF's, as a C identifier)")
    p.add_argument("--force", action="store_true",
                   help="overwrite OUT even if ctcgen did not write it")
    return p


def run(args: argparse.Namespace) -> int:
    from ..core.files import atomic_write
    from ..description.dh import is_dh_text
    from ..description.formats import detect, read_source
    from ..description.loader import load_description
    from ..description.yaml_format import to_yaml

    text, shown = read_source(args.file)
    if detect(text) == "yaml" and not is_dh_text(text, shown):
        raise UsageError(f"{shown}: already a YAML description; import converts other "
                         "formats (a URDF, a DH table, ...) into one")
    check_conversion_target(args, IMPORT_MARKER)
    desc = load_description(args.file, strict=args.strict, mimic=args.mimic, name=args.name,
                            overlay=args.overlay, settling_time=args.settling_time,
                            extra=extra(args))
    header = (f"{IMPORT_MARKER} {__version__} from {desc.source}\n"
              f"(ctcgen import {Path(args.file).name}); edit freely: this file is the source now.")
    atomic_write(args.out, lambda fh: fh.write(to_yaml(desc, header)))
    if not args.quiet:
        print(f"wrote {args.out}: robot {desc.name!r}, {desc.nq} actuated joint(s)")
    return 0
