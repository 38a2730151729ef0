"""ctcgen.bindings.pool: the compiler pool a build feeds while it derives: the costliest
waiting task first, a failed compile raised with its log, and on close nothing left
running (the compilers killed and reaped)."""
from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import pytest

from ctcgen.bindings.pool import CompilerPool, Task
from ctcgen.core.errors import BuildError


def test_the_costliest_waiting_task_runs_first_within_the_limit() -> None:
    order: list[str] = []
    gate = threading.Event()
    with CompilerPool(threads=2, limit=1) as pool:
        try:
            first = pool.submit(Task("first", 0, call=gate.wait))  # holds the only place
            while first.started is None:
                time.sleep(0.01)
            tasks = [pool.submit(Task(label, cost, call=lambda label=label: order.append(label)))
                     for label, cost in (("small", 1), ("large", 3), ("middle", 2))]
            time.sleep(0.05)
            assert order == []  # limit 1: nothing else starts beside it
        finally:
            gate.set()
        pool.wait([first, *tasks])
    assert order == ["large", "middle", "small"]


def test_a_failed_compile_raises_with_its_log(tmp_path: Path) -> None:
    script = ("import sys; print('unit.c:3:1: error: expected expression', file=sys.stderr); "
              "sys.exit(1)")
    log = tmp_path / "out" / "robot-build.log"  # its folder made as the log is written
    with CompilerPool(threads=1) as pool:
        ok = pool.submit(Task("ok", 2, command=[sys.executable, "-c", "pass"]))
        bad = pool.submit(Task("bad", 1, command=[sys.executable, "-c", script], log=log))
        with pytest.raises(BuildError) as info:
            pool.wait([ok, bad])
    assert info.value.first_error == "unit.c:3:1: error: expected expression"
    assert info.value.log_path == str(log)
    text = log.read_text()
    assert text.startswith(f"{sys.executable} -c ") and "error: expected expression" in text
    assert ok.cpu is not None and ok.error is None  # its own compiler's CPU seconds


def test_close_kills_and_reaps_what_runs_and_drops_what_waits(tmp_path: Path) -> None:
    log = tmp_path / "robot-build.log"
    pool = CompilerPool(threads=1)
    running = pool.submit(Task("slow", 2, command=[sys.executable, "-c",
                                                   "import time; time.sleep(120)"], log=log))
    waiting = pool.submit(Task("next", 1, command=[sys.executable, "-c", "pass"], log=log))
    for _ in range(500):
        proc = pool._running.get(running)
        if proc is not None:
            break
        time.sleep(0.01)
    assert proc is not None
    pool.close()
    assert running.done.is_set() and waiting.done.is_set()
    assert proc.returncode is not None and proc.returncode != 0  # killed, and reaped
    assert not Path(f"/proc/{proc.pid}").exists() or sys.platform != "linux"
    assert waiting.started is None and running.error is None  # a killed task is no failure
    assert not log.exists()
    pool.check()  # nothing to raise
    with pytest.raises(RuntimeError):
        pool.submit(Task("late", 1, call=lambda: None))


def test_cancel_drops_a_waiting_task_and_forgets_a_killed_one() -> None:
    gate = threading.Event()
    with CompilerPool(threads=1) as pool:
        held = pool.submit(Task("held", 3, call=gate.wait))
        try:
            while held.started is None:
                time.sleep(0.01)
            dropped = pool.submit(Task("dropped", 1, command=[sys.executable, "-c", "pass"]))
            pool.cancel(dropped)
            assert dropped.done.is_set() and dropped.started is None
        finally:
            gate.set()
        pool.wait([held])
        slow = pool.submit(Task("slow", 1, command=[sys.executable, "-c",
                                                    "import time; time.sleep(120)"]))
        while pool._running.get(slow) is None:
            time.sleep(0.01)
        pool.cancel(slow)  # killed: its exit status is not an error
        assert slow.done.is_set() and slow.error is None
        pool.check()
