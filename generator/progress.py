"""Stage timings on stderr, shared by every command (build, verify, show, simulate)."""
from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO


class Progress:
    """Stage timings on stderr (``derive 0.41 s``); silent when ``quiet``."""

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str, what: str = "") -> Iterator[None]:
        if not self.quiet:
            print(f"{name:<9} {what}".rstrip() + " ...", end="", file=self.stream, flush=True)
        start = time.perf_counter()
        try:
            yield
        except BaseException:
            if not self.quiet:
                print(" failed", file=self.stream, flush=True)
            raise
        self.times[name] = time.perf_counter() - start
        if not self.quiet:
            print(f" {self.times[name]:.2f} s", file=self.stream, flush=True)

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, file=self.stream, flush=True)
