"""``python -m ctcgen.cli``."""
import sys

from .app import main

sys.exit(main())
