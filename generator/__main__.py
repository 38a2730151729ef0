"""``python -m ctcgen``: the ``ctcgen`` command (the same arguments, output and exit codes)."""
from __future__ import annotations

import sys

from .cli.app import main

if __name__ == "__main__":
    sys.exit(main())
