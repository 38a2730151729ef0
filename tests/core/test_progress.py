"""ctcgen.core.progress: the exact lines a build prints for its stages and steps, the CPU
seconds it records, silence when quiet, and the ticking reports of a long step."""
from __future__ import annotations

import io
import re
import time

import pytest

from ctcgen.core.progress import Progress


def test_stage_and_steps_print_these_lines() -> None:
    out = io.StringIO()
    p = Progress(stream=out)
    with p.stage("derive", "the model"):
        pass
    with p.stage("codegen"):
        p.step("mass_matrix: 12 operations")
        p.step("gravity_vector: 3 operations")
    p.say("done")
    text = re.sub(r"\d+\.\d\d s", "T s", out.getvalue())
    assert text == ("derive    the model ... T s\n"
                    "codegen ...\n"
                    "  mass_matrix: 12 operations\n"
                    "  gravity_vector: 3 operations\n"
                    "codegen   T s\n"
                    "done\n")
    assert set(p.times) == set(p.cpu) == {"derive", "codegen"}
    assert all(t >= 0 for t in p.times.values())


def test_a_failed_stage_says_so_and_records_no_time() -> None:
    out = io.StringIO()
    p = Progress(stream=out)
    with pytest.raises(KeyError), p.stage("compile"):
        raise KeyError("x")
    assert out.getvalue() == "compile ... failed\n" and p.times == {}


def test_cpu_seconds_count_the_work_of_the_stage(monkeypatch: pytest.MonkeyPatch) -> None:
    """A stage records the CPU seconds its clock (this process and its waited-for children)
    advanced inside it: a fake clock, so that the clock's 10 ms ticks do not matter."""
    from ctcgen.core import progress

    readings = iter([10.0, 10.25])
    monkeypatch.setattr(progress, "_cpu_seconds", lambda: next(readings))
    p = Progress(quiet=True)
    with p.stage("spin"):
        pass
    assert p.cpu["spin"] == 0.25


def test_the_cpu_clock_counts_this_process() -> None:
    """The real clock advances by the work done, to within its tick (os.times: 10 ms)."""
    from ctcgen.core.progress import _cpu_seconds

    start = _cpu_seconds()
    end = time.process_time() + 0.2
    while time.process_time() < end:
        pass
    assert _cpu_seconds() - start >= 0.2 - 0.02


def test_quiet_prints_nothing() -> None:
    out = io.StringIO()
    p = Progress(quiet=True, stream=out)
    with p.stage("derive"), p.ticking("waiting", every=0.01):
        p.step("x")
        time.sleep(0.05)
    p.say("y")
    assert out.getvalue() == ""


def test_ticking_reports_while_the_block_runs() -> None:
    out = io.StringIO()
    p = Progress(stream=out)
    with p.ticking("compiling", every=0.02, first=0.01):
        time.sleep(0.2)
    lines = out.getvalue().splitlines()
    assert len(lines) >= 2
    assert all(re.fullmatch(r"  compiling: \d+ s so far", line) for line in lines), lines
    n = len(lines)
    time.sleep(0.1)
    assert len(out.getvalue().splitlines()) == n  # stopped with the block
