"""The ``ctcgen`` command line: composes the stages, nothing more."""
from __future__ import annotations

from .app import main

__all__ = ["main"]
