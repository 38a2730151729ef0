"""ctcgen.commands.logs: reading logs (every bad log gets one line with its file, line
and fix), the filter's checks (uniform sampling) and the equations it leaves out near
velocity reversals. The fit itself is in test_identify.py."""
from __future__ import annotations

import re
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


# ------------------------------------------------------- real logs (issue 25, section 0)


def model_log(path: Path, robot: str, t: np.ndarray, *, seed: int = 0,
              noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """path: a log of examples/ROBOT.yaml along a multisine (3 harmonics of 0.5 Hz per
    joint, within its position and velocity limits, 1 rad / 0.5 rad/s where it has
    none), u the description's own inverse dynamics (CasADi, no build), noise q 1e-5,
    u 0.5 % of its RMS; no qd, qdd. Returns q and u as written."""
    import casadi as ca

    from ctcgen.model.recursive import RecursiveFormulation

    desc = ctcgen.load_description(ROOT / "examples" / f"{robot}.yaml")
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * 0.5 * np.arange(1, 4)
    nq = desc.nq
    q, qd, qdd = (np.zeros((len(t), nq)) for _ in range(3))
    for k, j in enumerate(desc.actuated):
        finite = np.isfinite(j.lower) and np.isfinite(j.upper)
        mid = 0.5 * (j.lower + j.upper) if finite else 0.0
        amp = 0.3 * (j.upper - j.lower) if finite else 1.0
        vmax = j.velocity if 0 < j.velocity < np.inf else 0.5
        a, b = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        s_ = min(amp / np.sum(np.hypot(a, b)), 0.8 * vmax / np.sum(np.hypot(a, b) * w))
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        q[:, k] = mid + s_ * (s @ a + c @ b)
        qd[:, k] = s_ * (c @ (a * w) - s @ (b * w))
        qdd[:, k] = -s_ * (s @ (a * w * w) + c @ (b * w * w))
    form = RecursiveFormulation.of(desc)
    x, v, acc = (ca.SX.sym(n, nq) for n in ("q", "qd", "qdd"))
    f = ca.Function("id", [x, v, acc], [form.inverse_dynamics(x, v, acc)])
    u = np.array(f.map(len(t))(q.T, qd.T, qdd.T)).T
    if noise:
        q = q + rng.normal(0, 1e-5, q.shape)
        u = u + rng.normal(0, 1, u.shape) * 0.005 * np.sqrt(np.mean(u ** 2, axis=0))
    write_log(path, desc.joint_names, t, q, u)
    return q, u


def test_a_csv_with_a_utf8_byte_order_mark_is_read(tmp_path: Path) -> None:
    """Spreadsheets write a BOM before the header: it was read as part of 't' ("missing
    column t")."""
    path = tmp_path / "log.csv"
    path.write_text(HEADER + "\n" + "\n".join(_rows(3)) + "\n", encoding="utf-8-sig")
    assert path.read_bytes().startswith(b"\xef\xbb\xbft,")
    log = read_log(path, ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml"))
    np.testing.assert_array_equal(log.t, [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(log.lines, [2, 3, 4])


def test_a_log_read_in_chunks_equals_one_read_at_once(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """read_log parses READ_CHUNK rows at a time (numpy's parser, comments and blank lines
    between them): the arrays and the file lines are those of one chunk."""
    from ctcgen.commands import logs

    path = tmp_path / "log.csv"
    q, _ = model_log(path, "double_pendulum", np.arange(0.0, 1.0, 0.001))
    text = path.read_text().splitlines()
    text.insert(300, "# a comment")
    text.insert(700, "")
    path.write_text("\n".join(text) + "\n")
    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    whole = read_log(path, desc)
    monkeypatch.setattr(logs, "READ_CHUNK", 97)
    chunked = read_log(path, desc)
    for name in ("t", "q", "u", "lines"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))
    np.testing.assert_array_equal(whole.q, q)  # repr round-trips
    assert whole.lines[298] == 300 and whole.lines[299] == 302 and whole.lines[-1] == 1003


@pytest.mark.parametrize("case", ["degrees", "milliseconds", "jump"])
def test_logs_in_wrong_units_or_with_a_glitch_are_refused_naming_file_line_and_column(
        case: str, tmp_path: Path) -> None:
    """q in degrees (far outside arm3's limits), t in ms (a 1 kHz log "at 1 Hz"), a +1 rad
    step in one q column from one row on: each gave a badly wrong model with exit 0
    (the step raised the automatic cut-off to the cap, 20 % of the rate)."""
    t = np.arange(0.0, 4.0, 0.001)
    path = tmp_path / "log.csv"
    q, u = model_log(path, "arm3", t)
    names = ("yaw", "shoulder", "extend")
    if case == "degrees":
        q = q.copy()
        q[:, :2] = np.degrees(q[:, :2])
        expect = (r"log.csv:(\d+): q_(yaw|shoulder) = [-\d.]+ is outside the joint's limits "
                  r"\[[-\d.]+, [\d.]+\] rad .*\(in degrees\? in radians it lies within the "
                  r"limits\); write q in rad")
    elif case == "milliseconds":
        t = 1000 * t
        expect = (r"log.csv:3: t: the median sample interval is 1 s \(1 Hz\) \(t in "
                  r"milliseconds\? then divide it by 1000\)")
    else:
        q = q.copy()
        q[1234:, 1] += 1.0
        expect = (r"log.csv:1236: q_shoulder jumps by \+0.99\d+ rad from the previous sample "
                  r"\(line 1235\) in 0.001 s, more than 5 times what its velocity limit 3 rad/s "
                  r"allows")
    write_log(path, names, t, q, u)
    with pytest.raises(LogError, match=expect) as err:
        ctcgen.identify(ROOT / "examples" / "arm3.yaml", [path])
    if case == "degrees":
        found = re.search(r"log.csv:(\d+): q_(\w+) = ", str(err.value))
        line, joint = int(found.group(1)), found.group(2)
        row = path.read_text().splitlines()[line - 1].split(",")
        limit = {"yaw": np.pi, "shoulder": 2.0}[joint]
        value = float(row[1 + names.index(joint)])
        assert abs(value) > 1.1 * limit  # that line's value is outside the limits
        shown = float(re.search(r" = ([-\d.e+]+) is", str(err.value)).group(1))
        assert abs(value - shown) <= 1e-5 * abs(value)  # as printed, 6 digits
    assert "\n" not in str(err.value)


def test_positions_a_little_beyond_the_limits_are_warned_not_refused() -> None:
    """arm3's extend [0, 0.2] m logged up to 0.26 m (beyond by 30 % of the range, an
    offset or wrong limits): a warning naming the file, line and column; beyond by more
    than the range itself (or in mm), refused."""
    from ctcgen.commands.logs import Log, check_log

    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    t = np.arange(0.0, 2.0, 0.001)
    q = np.column_stack([0.3 * np.sin(t), 0.2 * np.sin(t), 0.13 + 0.13 * np.sin(t)])
    lines = np.arange(2, len(t) + 2)
    notes = check_log(Log("log.csv", desc.joint_names, t, q, None, None, q, lines), desc)
    first = int(np.flatnonzero(q[:, 2] > 0.22)[0])
    assert notes == [f"log.csv:{first + 2}: q_extend = {q[first, 2]:.6g} is outside the joint's "
                     "limits [0, 0.2] m (the log spans [0.13, 0.26]): an offset, or limits "
                     "that the description has wrong?"]
    far = q.copy()
    far[:, 2] += 0.2
    with pytest.raises(LogError, match=r"^log.csv:\d+: q_extend = .* is outside the joint's "
                                       r"limits \[0, 0.2\] m"):
        check_log(Log("log.csv", desc.joint_names, t, far, None, None, q, lines), desc)
    mm = q.copy()
    mm[:, 2] = 1000 * (0.1 + 0.08 * np.sin(t))  # within the limits, in mm
    with pytest.raises(LogError, match=r"\(in mm\? in m it lies within the limits\)"):
        check_log(Log("log.csv", desc.joint_names, t, mm, None, None, q, lines), desc)


def test_jumps_without_a_velocity_limit(tmp_path: Path) -> None:
    """The double pendulum has no velocity limits: a one-sample spike is a jump, a joint
    that rests for 2 s and then moves at 3 rad/s (a fast start) is not."""
    from ctcgen.commands.logs import Log, check_log

    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    t = np.arange(0.0, 4.0, 0.001)
    rng = np.random.default_rng(0)
    move = np.where(t < 2, 0.0, 3.0 * (t - 2) - 3.0 * 0.05 * (1 - np.exp(-(t - 2) / 0.05)))
    q = np.column_stack([move, 0.2 * np.sin(t)]) + rng.normal(0, 1e-5, (len(t), 2))
    lines = np.arange(2, len(t) + 2)
    log = Log("log.csv", desc.joint_names, t, q, None, None, q, lines)
    assert check_log(log, desc) == []
    spiked = q.copy()
    spiked[3000, 1] += 0.5
    with pytest.raises(LogError, match=r"^log.csv:3002: q_elbow jumps by \+0.49\d* rad .*"
                                       r"20 times its 99th-percentile step; 1 more, the next "
                                       r"at line 3003"):
        check_log(Log("log.csv", desc.joint_names, t, spiked, None, None, q, lines), desc)


def test_a_joint_that_sets_the_cut_off_alone_is_named(tmp_path: Path) -> None:
    """One column with much more high-frequency content than the others (noise, or small
    glitches below the jump test) sets the automatic cut-off for the whole log: said."""
    from ctcgen.commands.logs import estimate

    t = np.arange(0.0, 4.0, 0.001)
    path = tmp_path / "log.csv"
    q, u = model_log(path, "double_pendulum", t, noise=False)
    q = q.copy()
    q[:, 1] += 0.02 * np.sin(2 * np.pi * 30 * t)  # a 30 Hz vibration on the elbow only
    write_log(path, ("shoulder", "elbow"), t, q, u)
    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    s = estimate(read_log(path, desc))
    assert len(s.filter.notes) == 1
    note = s.filter.notes[0]
    assert note.startswith(f"{path}: q_elbow ") and "--cutoff" in note
    assert s.filter.cutoff > 100.0  # 5 x 30 Hz (or the cap)
    quiet = estimate(read_log(path, desc), cutoff=5.0)
    assert quiet.filter.notes == ()


def test_efforts_off_by_a_factor_or_sign_are_warned_naming_file_and_column(
        tmp_path: Path) -> None:
    from ctcgen.commands.identify import IdentificationWarning

    t = np.arange(0.0, 6.0, 0.001)
    path = tmp_path / "log.csv"
    q, u = model_log(path, "double_pendulum", t)
    robot = ROOT / "examples" / "double_pendulum.yaml"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentificationWarning)
        r = ctcgen.identify(robot, [path])
    assert r.notes == ()
    u = u.copy()
    u[:, 0] *= 1000.0  # mN m
    u[:, 1] *= -1.0
    write_log(path, ("shoulder", "elbow"), t, q, u)
    with pytest.warns(IdentificationWarning) as record:
        r = ctcgen.identify(robot, [path])
    texts = [str(w.message) for w in record]
    shoulder = [x for x in texts if x.startswith(f"{path}: u_shoulder: the effort is ")]
    assert len(shoulder) == 1 and "times the description's prediction: other units" in shoulder[0]
    factor = float(shoulder[0].split("the effort is ")[1].split(" ")[0])
    assert 900 < factor < 1100, shoulder  # the description's prediction has no noise
    elbow = [x for x in texts if x.startswith(f"{path}: u_elbow: the effort is -")]
    assert len(elbow) == 1 and "the opposite sign convention" in elbow[0], texts


def test_a_joint_that_does_not_move_is_reported_per_parameter(tmp_path: Path) -> None:
    """The elbow held still (noise only): its friction and armature base parameters are
    reported as not identified (their columns are zero once its equations near qd = 0 are
    left out), the rest is identified and the model is written, not refused."""
    from ctcgen.commands.identify import IdentificationWarning

    t = np.arange(0.0, 6.0, 0.001)
    path = tmp_path / "log.csv"
    q, u = model_log(path, "double_pendulum", t)
    q = q.copy()
    q[:, 1] = 0.4 + np.random.default_rng(2).normal(0, 1e-5, len(t))
    write_log(path, ("shoulder", "elbow"), t, q, u)
    with pytest.warns(IdentificationWarning) as record:
        r = ctcgen.identify(ROOT / "examples" / "double_pendulum.yaml", [path])
    texts = " | ".join(str(w.message) for w in record)
    assert f"{path}: q_elbow does not move" in texts
    names = r.base.base_names
    elbow = [k for k, n in enumerate(names) if n.endswith("_elbow")
             and n.split("_")[0] in ("viscous", "coulomb", "armature")]
    assert elbow and r.determined is not None
    assert not np.any(r.determined[elbow])
    shoulder = [k for k, n in enumerate(names) if n in ("viscous_shoulder", "coulomb_shoulder")]
    assert np.all(r.determined[shoulder])
    assert r.description is not None
    report = r.report()
    assert "## Warnings" in report and "**no**" in report
