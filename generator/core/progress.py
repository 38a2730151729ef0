"""Stage timings on stderr, shared by every command (build, verify, show, simulate)."""
from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO


def _cpu_seconds() -> float:
    """CPU seconds so far of this process and of the children it has waited for."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class Progress:
    """Stage timings on stderr (``derive 0.41 s``); silent when ``quiet``.

    Within a stage, :meth:`step` reports a step (``  inverse_dynamics: 3089 operations``)
    on a line of its own; the stage's time then closes it on its own line too. :meth:`ticking`
    reports, while a long step runs, every ``every`` seconds how long it has run."""

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}
        #: CPU seconds of each stage: this process's (all threads) and its waited-for
        #: children's (the compilers)
        self.cpu: dict[str, float] = {}
        self._open: str | None = None  # the stage whose "name ..." line is unfinished
        self._stepped = False
        self._lock = threading.Lock()

    @contextmanager
    def stage(self, name: str, what: str = "") -> Iterator[None]:
        if not self.quiet:
            print(f"{name:<9} {what}".rstrip() + " ...", end="", file=self.stream, flush=True)
        self._open, self._stepped = name, False
        start, cpu = time.perf_counter(), _cpu_seconds()
        try:
            yield
        except BaseException:
            self._close(name, "failed")
            raise
        self.times[name] = time.perf_counter() - start
        self.cpu[name] = _cpu_seconds() - cpu
        self._close(name, f"{self.times[name]:.2f} s")

    def _close(self, name: str, end: str) -> None:
        with self._lock:
            if not self.quiet:
                text = f"{name:<9} {end}" if self._stepped else f" {end}"
                print(text, file=self.stream, flush=True)
            self._open, self._stepped = None, False

    def step(self, text: str) -> None:
        """One step of the open stage (or a line of its own outside one)."""
        with self._lock:
            if self.quiet:
                return
            if self._open is not None and not self._stepped:
                print(file=self.stream)
            self._stepped = self._open is not None
            print(f"  {text}", file=self.stream, flush=True)

    @contextmanager
    def ticking(self, what: str, every: float = 30.0,
                first: float | None = None) -> Iterator[None]:
        """While the block runs, ``what: 30 s so far`` every ``every`` seconds (the first
        time after ``first`` seconds, default ``every``)."""
        if self.quiet:
            yield
            return
        done = threading.Event()
        start = time.perf_counter()

        def tick() -> None:
            wait = every if first is None else first
            while not done.wait(wait):
                self.step(f"{what}: {time.perf_counter() - start:.0f} s so far")
                wait = every

        thread = threading.Thread(target=tick, daemon=True)
        thread.start()
        try:
            yield
        finally:
            done.set()
            thread.join()

    @contextmanager
    def own_stream(self) -> Iterator[None]:
        """While the block runs, write to a duplicate of the stream's file descriptor
        when it is stdout's or stderr's: the extension's compile sends descriptors 1 and 2
        to its log meanwhile, and :meth:`ticking` reports from another thread."""
        try:
            fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):
            fd = None
        if self.quiet or fd not in (1, 2):
            yield
            return
        saved = self.stream
        self.stream = os.fdopen(os.dup(fd), "w", encoding=getattr(saved, "encoding", None))
        try:
            yield
        finally:
            self.stream.close()
            self.stream = saved

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, file=self.stream, flush=True)
