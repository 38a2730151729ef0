"""ctcgen.commands.logs: reading logs (every bad log gets one line with its file, line
and fix), the filter's checks (uniform sampling) and the equations it leaves out near
velocity reversals. The fit itself is in test_identify.py."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.logs import read_log, write_log
from ctcgen.core.errors import LogError

from helpers import ROOT, sine_log

HEADER = "t,q_shoulder,q_elbow,u_shoulder,u_elbow"
ROW = "{t},0.1,0.2,1.0,0.5"


def _rows(n: int, dt: float = 0.01) -> list[str]:
    return [ROW.format(t=round(k * dt, 6)) for k in range(n)]


BAD = {
    "empty": ("", 1, "empty: no header"),
    "missing": ("t,q_shoulder,q_elbow,u_shoulder\n" + "0,1,2,3\n0.1,1,2,3\n", 1,
                "missing column u_elbow"),
    "misspelt": ("t,q_shoulder,q_elbow,u_shoulder,u_Elbow\n" + "\n".join(_rows(3)), 1,
                 "did you mean: 'u_elbow' (found 'u_Elbow')"),
    "twice": ("t,q_shoulder,q_elbow,u_shoulder,u_elbow,q_elbow\n", 1, "appears twice"),
    "partial qd": ("t,q_shoulder,q_elbow,qd_shoulder,u_shoulder,u_elbow\n", 1,
                   "qd given for some joints only: no qd_elbow"),
    "fields": (HEADER + "\n" + "\n".join(_rows(2)) + "\n0.02,1,2,3\n", 4,
               "4 fields, the header has 5"),
    "text": (HEADER + "\n# a comment\n" + "\n".join(_rows(2)) + "\n0.02,1,x,3,4\n", 5,
             "q_elbow: 'x' is not a number"),
    "nan": (HEADER + "\n" + "0,1,nan,3,4\n", 2, "q_elbow: nan is not a finite number"),
    "time": (HEADER + "\n" + "\n".join(_rows(3)) + "\n0.01,1,2,3,4\n", 5,
             "t = 0.01 s is not after the previous sample's t = 0.02 s (line 4)"),
    "one sample": (HEADER + "\n0,1,2,3,4\n", 2, "1 sample; the fit needs many"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_logs_get_one_line_with_file_and_line(case: str, tmp_path: Path) -> None:
    text, line, words = BAD[case]
    path = tmp_path / "log.csv"
    path.write_text(text)
    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    with pytest.raises(LogError) as err:
        read_log(path, desc)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{path}:{line}: "), message
    assert words in message
    assert "; " in message  # and the fix


def test_filtering_needs_uniform_sampling(tmp_path: Path) -> None:
    t = np.arange(0.0, 5.0, 0.001)
    t[2000:] += 0.0005
    path = sine_log(tmp_path, t, derivatives=False)
    with pytest.raises(LogError, match=r"log.csv:2002: sample interval 0.0015 s differs from "
                                       r"the median 0.001 s by more than 0.1%"):
        ctcgen.identify(ROOT / "examples" / "double_pendulum.yaml", [path])


def test_filtered_logs_leave_out_each_joint_s_equations_near_its_velocity_reversals(
        tmp_path: Path) -> None:
    """Coulomb friction switches u at a reversal (and a sticking joint dwells there),
    which the filtered derivatives cannot follow: a joint's equations within a window of
    |qd| < SLOW_SHARE of its peak are not fitted; a log with qd and qdd keeps them all."""
    from ctcgen.commands.logs import SLOW_SHARE, estimate

    t = np.arange(0.0, 20.0, 0.001)
    w = 2 * np.pi * 0.25
    q = np.column_stack([np.sin(w * t), 0.3 * np.cos(2 * w * t)])
    path = tmp_path / "reversals.csv"
    write_log(path, ("shoulder", "elbow"), t, q, q)
    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    s = estimate(read_log(path, desc))
    assert s.use is not None and s.filter.window is not None
    slow = np.abs(s.qd) < SLOW_SHARE * np.max(np.abs(s.qd), axis=0)
    assert not np.any(s.use[slow])
    # far (more than a window) from every slow sample, every equation is used
    far = np.ones_like(s.use)
    for j in range(2):
        for k in np.flatnonzero(slow[:, j]):
            far[max(0, k - s.filter.window):k + s.filter.window + 1, j] = False
    assert np.all(s.use[far])
    assert 0.02 < min(s.filter.slow) and max(s.filter.slow) < 0.3
    assert "equations left out near velocity reversals" in s.filter.text()
    exact = estimate(read_log(sine_log(tmp_path, t, derivatives=True), desc))
    assert exact.use is None and exact.used().all()
