"""Compiler processes fed while a build goes on: the extension's units are compiled as soon
as their C exists, beside the derivation and generation that make the rest.

A :class:`CompilerPool` holds a queue of tasks (a compiler command, or a Python callable
such as resources.json's measurement) and threads that run them, the costliest first of
those waiting, at most :attr:`CompilerPool.limit` at once. ``ctcgen build`` opens one before
it derives the kernels, with one job fewer than :func:`ctcgen.bindings.build.jobs` while its
own Python works (that thread needs a core of its own: on two cores, one compiler), and
all of them once only the compile is left (:meth:`CompilerPool.set_limit`).

Failures: a command that exits non-zero raises :class:`~ctcgen.core.errors.BuildError`
(the command, its log written beside the output folder, the compiler's first error line)
in the thread that next calls :meth:`CompilerPool.check` or :meth:`CompilerPool.wait`;
:meth:`CompilerPool.close` (on any exit of the build: an error, Ctrl-C) drops what is
queued, kills the compilers still running and waits for them, so that nothing is left
running or writing once the build's ``finally`` removes its temporary folders.
"""
from __future__ import annotations

import contextlib
import heapq
import os
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ctcgen.core.errors import BuildError


def _own_cpu() -> float:
    """CPU seconds of this process so far (all threads; not its children)."""
    t = os.times()
    return t.user + t.system


@dataclass(eq=False)
class Task:
    """One compile (``command``, writing ``output``) or one callable (``call``), and what
    became of it: ``error`` (a BuildError), and for the record (``bench/tree_build.py``
    reads it) ``released_cpu`` (this process's CPU seconds when it was submitted),
    ``started`` and ``ended`` (wall clock, ``time.perf_counter``) and ``cpu`` (the
    compiler's own CPU seconds; None for a callable)."""

    label: str
    cost: float
    command: list[str] | None = None
    output: Path | None = None
    call: Callable[[], object] | None = None
    log: Path | None = None
    released_cpu: float = 0.0
    started: float | None = None
    ended: float | None = None
    cpu: float | None = None
    error: BaseException | None = None
    cancelled: bool = False
    done: threading.Event = field(default_factory=threading.Event)


class CompilerPool:
    """Compile tasks, the costliest waiting first, ``limit`` at once, on up to ``threads``
    threads (the most ``limit`` may be raised to). Use it as a context manager, or call
    :meth:`close` in a ``finally``."""

    def __init__(self, threads: int, limit: int | None = None):
        self.threads = max(1, threads)
        self.limit = max(1, min(self.threads, limit or self.threads))
        #: every task submitted, in order (the record of the build's compiles)
        self.tasks: list[Task] = []
        self._queue: list[tuple[float, int, Task]] = []
        self._running: dict[Task, subprocess.Popen[bytes] | None] = {}
        self._cv = threading.Condition()
        self._closed = False
        self._workers = [threading.Thread(target=self._work, daemon=True,
                                          name=f"ctcgen-compile-{i}")
                         for i in range(self.threads)]
        for w in self._workers:
            w.start()

    def __enter__(self) -> CompilerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_limit(self, limit: int) -> None:
        """Run up to ``limit`` tasks at once from now on (at most ``threads``)."""
        with self._cv:
            self.limit = max(1, min(self.threads, limit))
            self._cv.notify_all()

    def submit(self, task: Task) -> Task:
        """Queue ``task`` (cost: larger runs earlier among those waiting)."""
        task.released_cpu = _own_cpu()
        with self._cv:
            if self._closed:
                raise RuntimeError("submit to a closed CompilerPool")
            self.tasks.append(task)
            heapq.heappush(self._queue, (-task.cost, len(self.tasks), task))
            self._cv.notify_all()
        return task

    def cancel(self, task: Task) -> None:
        """Drop ``task`` if it waits; kill its compiler if it runs (its result unwanted)."""
        with self._cv:
            task.cancelled = True
            if any(t is task for _, _, t in self._queue):
                self._queue = [e for e in self._queue if e[2] is not task]
                heapq.heapify(self._queue)
                task.done.set()
                return
            proc = self._running.get(task)
        if proc is not None:
            _kill(proc)
        task.done.wait()
        task.error = None  # not wanted: its failure (killed) is no failure of the build

    def check(self) -> None:
        """Raise the error of the first task that failed so far, if any."""
        for task in list(self.tasks):
            if task.done.is_set() and task.error is not None:
                raise task.error

    def wait(self, tasks: Iterable[Task]) -> None:
        """Wait until ``tasks`` are done; raise the first failure (of any task) as soon
        as there is one."""
        pending = list(tasks)
        while pending:
            self.check()
            pending[0].done.wait(0.2)
            pending = [t for t in pending if not t.done.is_set()]
        self.check()

    def close(self) -> None:
        """Drop the queued tasks, kill the running compilers and wait for them and the
        threads."""
        with self._cv:
            self._closed = True
            for _, _, task in self._queue:
                task.done.set()
            self._queue.clear()
            running = [p for p in self._running.values() if p is not None]
            self._cv.notify_all()
        for proc in running:
            _kill(proc)
        for w in self._workers:
            w.join()

    def _work(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (not self._queue or len(self._running) >= self.limit):
                    self._cv.wait()
                if self._closed:
                    return
                task = heapq.heappop(self._queue)[2]
                self._running[task] = None
            try:
                task.started = time.perf_counter()
                if task.call is not None:
                    task.call()
                else:
                    self._run(task)
            except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
                task.error = exc
            finally:
                task.ended = time.perf_counter()
                with self._cv:
                    self._running.pop(task, None)
                    self._cv.notify_all()
                task.done.set()

    def _unwanted(self, task: Task) -> bool:
        """Whether ``task``'s result is no longer wanted (the pool closed, it cancelled)."""
        return self._closed or task.cancelled

    def _run(self, task: Task) -> None:
        """Run the task's command, its output in temporary files; on failure write the log
        (the command, then what it printed) and raise BuildError."""
        assert task.command is not None
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            with self._cv:
                if self._unwanted(task):
                    return
                proc = subprocess.Popen(task.command, stdout=out, stderr=err,
                                        stdin=subprocess.DEVNULL)
                self._running[task] = proc
            _, status, usage = os.wait4(proc.pid, 0)
            proc.returncode = os.waitstatus_to_exitcode(status)
            task.cpu = usage.ru_utime + usage.ru_stime
            if proc.returncode == 0:
                return
            out.seek(0)
            err.seek(0)
            stdout = out.read().decode(errors="replace")
            stderr = err.read().decode(errors="replace")
        with self._cv:
            if self._unwanted(task):
                return  # killed by close or cancel: its result is not wanted
        shown = " ".join(task.command)
        if task.log is not None:
            task.log.parent.mkdir(parents=True, exist_ok=True)
            task.log.write_text(shown + "\n" + stdout + stderr, encoding="utf-8")
        first = next((ln for ln in stderr.splitlines() if "error" in ln),
                     stderr.strip().splitlines()[0] if stderr.strip() else
                     f"exit status {proc.returncode}")
        raise BuildError(shown, str(task.log), first)


def _kill(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(OSError):  # it has exited already
        proc.kill()


__all__ = ["CompilerPool", "Task"]
