"""Measurement logs for identification: LOG.csv -> :class:`Log`, and the filters that
estimate what a log lacks.

A log is a CSV file: a header, then one row per sample::

    t,q_shoulder,q_elbow,u_shoulder,u_elbow
    0.000,0.1,-0.2,1.52,0.31
    ...

``t`` [s], then per joint (names as in the description) ``q_<joint>`` [rad or m],
optionally ``qd_<joint>`` and ``qdd_<joint>``, and ``u_<joint>``, the total joint
effort [N m or N] (everything the actuator applied: a log of ``ctcgen simulate --csv``
holds u without the scenario's external disturbance, which is a separate column).
Columns are matched by name, in any order; other columns (``q_ref_<joint>``,
``disturbance_<joint>``, ...) are ignored and listed by the report. Lines starting with
``#`` and blank lines are skipped. Every problem is a :class:`~ctcgen.core.errors.LogError`,
``FILE:LINE: problem; fix``.

When qd and qdd are given for every joint they are used as they are. Otherwise
:func:`estimate` low-passes q with a zero-phase filter (SciPy's Butterworth through
``sosfiltfilt``, second-order sections) and differentiates it with a Savitzky-Golay filter (SciPy's
``savgol_filter``, deriv 1 and 2); the fit then applies the same low-pass to u and to
the regressor's columns (:meth:`Samples.smooth`) and drops the samples near both ends
where the filters have transients, and each joint's equations near its velocity
reversals, where Coulomb friction switches and a joint may stick (:data:`SLOW_SHARE`,
``Samples.use``). The log must then be uniformly sampled. The estimates are not held:
:meth:`Samples.rows` computes any rows of them, a block of ESTIMATE_BLOCK rows at a
time with a margin of FILTER_PERIODS periods of the cut-off (a log of one block is
filtered whole), so that identification's memory grows only with the log as read.
"""
from __future__ import annotations

import csv
import dataclasses
import difflib
import functools
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.errors import LogError
from ..core.progress import Progress
from ..description.robot import RobotDescription

#: Columns whose values the fit uses, by prefix (``q`` + ``_`` + the joint's name).
SIGNALS = ("q", "qd", "qdd", "u")
#: Sample intervals may differ from their median by this fraction at most (filtering).
UNIFORM_TOLERANCE = 1e-3
#: The default low-pass cut-off: CUTOFF_FACTOR times the frequency below which
#: CUTOFF_POWER of the power of q lies, at most CUTOFF_FRACTION of the sample rate.
CUTOFF_FACTOR = 5.0
CUTOFF_POWER = 0.999
CUTOFF_FRACTION = 0.2
#: Butterworth order (sosfiltfilt applies it twice: order 8 magnitude, zero phase).
BUTTER_ORDER = 4
#: Savitzky-Golay polynomial order.
SAVGOL_ORDER = 3
#: In a filtered log, a joint's equations are left out of the fit where its estimated
#: |qd| is below SLOW_SHARE of its largest, and within a Savitzky-Golay window of such a
#: sample: at a velocity reversal Coulomb friction's sign(qd) switches u (and a joint
#: that sticks dwells there, its friction anywhere within +-coulomb, which a simulated
#: log shows as qd chattering about zero from one step to the next); the filtered
#: derivatives cannot follow either, and their equations would bias the fit.
SLOW_SHARE = 0.02


@dataclass(frozen=True, eq=False)
class Log:
    """One measurement log, as read: arrays of shape (N,) and (N, nq), joints in the
    description's q order; ``qd``/``qdd`` None when the file lacks them. ``lines``:
    the file line of each sample (N,); ``ignored``: the columns not used."""

    path: str
    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    qdd: np.ndarray | None
    u: np.ndarray
    lines: np.ndarray
    ignored: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """The number of samples."""
        return len(self.t)


@dataclass(frozen=True)
class Filter:
    """How :func:`estimate` filtered a log (``None`` fields: not filtered)."""

    rate: float  # sample rate [Hz]
    cutoff: float | None = None  # Butterworth cut-off [Hz]
    order: int = BUTTER_ORDER
    window: int | None = None  # Savitzky-Golay window [samples]
    polyorder: int = SAVGOL_ORDER
    trimmed: int = 0  # samples dropped at each end
    slow: tuple[float, ...] = ()  # per joint, the share of its equations left out (kept rows)
    notes: tuple[str, ...] = ()  # warnings about the automatic cut-off (one line each)

    @property
    def correlation(self) -> float:
        """How many consecutive samples share one sample's worth of noise after the
        low-pass: rate / (2 cutoff) (the Nyquist rate of the cut-off); 1 unfiltered."""
        return 1.0 if self.cutoff is None else max(1.0, 0.5 * self.rate / self.cutoff)

    def text(self) -> str:
        """One line for the report."""
        if self.cutoff is None:
            return (f"none: qd and qdd as logged ({self.rate:.6g} Hz mean sample rate)")
        slow = ", ".join(f"{100 * x:.3g} %" for x in self.slow)
        return (f"zero-phase Butterworth low-pass (order {self.order}, applied forward and "
                f"backward by scipy.signal.sosfiltfilt) at {self.cutoff:.3g} Hz on q, then "
                f"Savitzky-Golay (scipy.signal.savgol_filter, order {self.polyorder}, window "
                f"{self.window} samples) for q, qd, qdd; the same low-pass on u and on the "
                f"regressor's columns; {self.rate:.6g} Hz sampling, {self.trimmed} samples "
                f"dropped at each end; the std counts the residuals as correlated over "
                f"{self.correlation:.3g} samples; equations left out near velocity reversals "
                f"(|qd| below {100 * SLOW_SHARE:g} % of its peak, and a window around), per "
                f"joint: {slow}")


@dataclass(frozen=True, eq=False)
class Estimates:
    """The estimates of rows [a, b) of a log (:meth:`Samples.rows`): q, qd, qdd (b - a,
    nq) and ``use`` ((b - a, nq) bool, None: every equation; see SLOW_SHARE)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    use: np.ndarray | None


#: Rows that :func:`estimate` and :meth:`Samples.rows` filter at once: a longer log is
#: filtered in blocks of this many rows, each with a margin of FILTER_PERIODS periods of
#: the cut-off (and two Savitzky-Golay windows) on either side, so that the memory does
#: not grow with the log; a log of at most this many rows is filtered whole.
ESTIMATE_BLOCK = 65_536
#: The margin of a block, in periods of the cut-off: the Butterworth filter's slowest
#: pole decays by exp(-2.4) per period, so that its transient at the block's edges has
#: decayed below roundoff (exp(-38)) in the block's rows.
FILTER_PERIODS = 16


@dataclass(frozen=True, eq=False)
class Samples:
    """One log as the fit uses it, after :func:`estimate`: t (N,), u (as logged) (N,
    nq), the file line of each sample (N,), and q, qd, qdd (N, nq), as logged or
    estimated. Estimated ones are not held: :meth:`rows` computes the rows [a, b) from
    the logged q (``raw``) with a margin, and the attributes ``q``, ``qd``, ``qdd`` and
    ``use`` (the whole log's) compute them once when read. ``keep``: the samples that
    the fit uses (the filters' edges dropped); ``use`` (N, nq) bool, per sample and
    joint whether the fit uses that joint's equation (None: all; see SLOW_SHARE) and
    :meth:`used`, its kept rows; :meth:`smooth`, the low-pass filter that the fit
    applies to u and, alike, to the columns of the regressor (Gautier's parallel
    filtering: filter(Y pi) = filter(Y) pi, so both sides of u = Y pi see the same
    filter). ``peak`` (nq,): each joint's largest estimated |qd| (the reference of
    SLOW_SHARE; None when qd is logged)."""

    path: str
    t: np.ndarray
    raw: np.ndarray  # q as logged (N, nq)
    logged: tuple[np.ndarray, np.ndarray] | None  # qd, qdd as logged; None: estimated
    u: np.ndarray
    lines: np.ndarray
    filter: Filter
    keep: slice = field(default_factory=lambda: slice(None))
    ignored: tuple[str, ...] = field(default=())
    peak: np.ndarray | None = None
    interval: float = 0.0  # the sample interval [s] (the median; 0 when not filtered)
    _cache: dict[int, Estimates] = field(default_factory=dict, init=False, repr=False)

    @property
    def n(self) -> int:
        """The number of samples (N)."""
        return len(self.t)

    @property
    def nq(self) -> int:
        return int(self.raw.shape[1])

    @property
    def margin(self) -> int:
        """The rows on either side of a block that :meth:`rows` filters with it."""
        f = self.filter
        if f.cutoff is None or f.window is None:
            return 0
        return math.ceil(FILTER_PERIODS * f.rate / f.cutoff) + 2 * f.window

    def _filtered(self, lo: int, hi: int, derivs: tuple[int, ...] = (0, 1, 2)
                  ) -> tuple[np.ndarray, ...]:
        """q, qd, qdd (``derivs`` of them: 0 q, 1 qd, 2 qdd) of the logged q's rows [lo,
        hi) alone: low-passed (sosfiltfilt), then Savitzky-Golay (deriv 0, 1, 2)."""
        from scipy.signal import butter, savgol_filter, sosfiltfilt

        f = self.filter
        assert f.cutoff is not None and f.window is not None
        # second-order sections: the (b, a) form loses ~1e-10 of the signal at cut-offs
        # of 1 % of the rate (its coefficients cancel), enough to move ill-determined
        # parameters
        q_f = sosfiltfilt(butter(f.order, f.cutoff, fs=f.rate, output="sos"),
                          self.raw[lo:hi], axis=0)
        step, window = self.interval, f.window

        def sg(x: np.ndarray, deriv: int) -> np.ndarray:
            return np.asarray(savgol_filter(x, window, f.polyorder, deriv=deriv,
                                            delta=step, axis=0))

        return tuple(sg(q_f, d) for d in derivs)

    def rows(self, a: int, b: int) -> Estimates:
        """The estimates of rows [a, b) (0 <= a < b <= N). The log is estimated in
        blocks of ESTIMATE_BLOCK rows, each filtered with :attr:`margin` rows on either
        side (the log's own ends where they are nearer) and its rows kept, so the same
        rows always get the same values, whichever [a, b) asks for them; a log of at
        most ESTIMATE_BLOCK rows is one block, filtered whole. The last two blocks are
        kept for the next call."""
        if self.logged is not None:
            return Estimates(self.raw[a:b], self.logged[0][a:b], self.logged[1][a:b], None)
        parts = []
        for k in range(a // ESTIMATE_BLOCK, (b - 1) // ESTIMATE_BLOCK + 1):
            start = k * ESTIMATE_BLOCK
            est = self._block(k)
            parts.append((est, slice(max(a, start) - start, min(b, start + len(est.q)) - start)))
        if len(parts) == 1:
            est, r = parts[0]
            assert est.use is not None
            return Estimates(est.q[r], est.qd[r], est.qdd[r], est.use[r])
        return Estimates(*(np.concatenate([getattr(e, x)[r] for e, r in parts])
                           for x in ("q", "qd", "qdd", "use")))

    def _block(self, k: int, velocity: bool = False) -> Estimates:
        """The estimates of block k (rows k ESTIMATE_BLOCK ... of the log); ``velocity``:
        qd and use only (q and qdd empty, not cached)."""
        if k in self._cache:
            return self._cache[k]
        a, b = k * ESTIMATE_BLOCK, min(self.n, (k + 1) * ESTIMATE_BLOCK)
        m = self.margin
        lo, hi = max(0, a - m), min(self.n, b + m)
        assert self.peak is not None and self.filter.window is not None
        s = slice(a - lo, b - lo)
        if velocity:
            qd, = self._filtered(lo, hi, (1,))
            use = ~near_slow(qd, self.filter.window, self.peak)
            nothing = np.empty((0, self.nq))
            return Estimates(nothing, qd[s], nothing, use[s])
        q, qd, qdd = self._filtered(lo, hi)
        use = ~near_slow(qd, self.filter.window, self.peak)
        est = Estimates(q[s], qd[s], qdd[s], use[s])
        while len(self._cache) >= 2:
            del self._cache[next(iter(self._cache))]
        self._cache[k] = est
        return est

    @functools.cached_property
    def _whole(self) -> Estimates:
        return self.rows(0, self.n)

    @property
    def q(self) -> np.ndarray:
        """q (N, nq), as logged or estimated (the whole log's: see :meth:`rows`)."""
        return self._whole.q

    @property
    def qd(self) -> np.ndarray:
        """qd (N, nq), as logged or estimated."""
        return self._whole.qd

    @property
    def qdd(self) -> np.ndarray:
        """qdd (N, nq), as logged or estimated."""
        return self._whole.qdd

    @property
    def use(self) -> np.ndarray | None:
        """(N, nq) bool, the equations the fit uses; None: every one."""
        return self._whole.use

    def used(self) -> np.ndarray:
        """``use`` of the kept samples, (n_kept, nq) bool."""
        n = len(self.t[self.keep])
        use = self.use
        if use is None:
            return np.ones((n, self.nq), dtype=bool)
        return use[self.keep]

    def smooth(self, x: np.ndarray, axis: int = 0) -> np.ndarray:
        """The zero-phase low-pass filter along ``axis`` (the samples) of ``x``; ``x``
        itself when the log is not filtered. Each signal is filtered on its own, so the
        layout changes no number; a C-contiguous ``x`` with the samples last (axis -1) is
        the fastest (scipy's sosfilt copies other layouts)."""
        f = self.filter
        if f.cutoff is None:
            return x
        from scipy.signal import butter, sosfiltfilt

        sos = butter(f.order, f.cutoff, fs=f.rate, output="sos")
        return np.asarray(sosfiltfilt(sos, x, axis=axis))


def blocks(start: int, stop: int, size: int) -> list[tuple[int, int]]:
    """[start, stop) cut into consecutive (a, b) of ``size`` rows (the last shorter)."""
    return [(a, min(a + size, stop)) for a in range(start, stop, max(1, size))]


#: Rows parsed at once by :func:`read_log` (the memory it holds beyond the log's arrays).
READ_CHUNK = 65536


def read_log(path: str | os.PathLike[str], desc: RobotDescription,
             progress: Progress | None = None) -> Log:
    """Read and check a log of ``desc``'s joints, in chunks of READ_CHUNK rows (only the
    columns the fit uses are kept; a UTF-8 byte-order mark is skipped).

    Raises
    ------
    LogError
        ``FILE:LINE: problem; fix`` for the first problem: no header, a missing,
        duplicated or partly given column, a row with the wrong number of fields, a
        value that is not a finite number, a time that does not increase, fewer than
        two samples.
    """
    shown = os.fspath(path)
    names = desc.joint_names
    try:
        size = os.path.getsize(path)
        with open(path, encoding="utf-8-sig", newline="") as fh:
            return _read(fh, shown, names, size, progress)
    except UnicodeDecodeError as exc:
        raise LogError(shown, 1, f"not UTF-8 text ({exc.reason})",
                       "write the log as a CSV text file") from None


def _read(fh: Any, shown: str, names: tuple[str, ...], size: int,
          progress: Progress | None) -> Log:
    line_no, header_line, header = 0, 0, None
    for text in fh:
        line_no += 1
        if _skipped(text):
            continue
        try:
            header = next(csv.reader([text]))
        except csv.Error as exc:
            raise LogError(shown, line_no, f"not a CSV file ({exc})",
                           "write one row per sample") from None
        header_line = line_no
        break
    if header is None:
        raise LogError(shown, 1, "empty: no header",
                       f"write a header such as t,{','.join(f'q_{j}' for j in names)},"
                       f"{','.join(f'u_{j}' for j in names)} and one row per sample")
    head_line = header_line
    header = [h.strip() for h in header]
    seen: dict[str, int] = {}
    for k, h in enumerate(header):
        if h in seen:
            raise LogError(shown, head_line, f"column {h!r} appears twice (columns "
                                             f"{seen[h] + 1} and {k + 1})",
                           "keep one of them")
        seen[h] = k
    wanted = {"t": "t"} | {f"{s}_{j}": s for s in SIGNALS for j in names}
    unknown = [h for h in header if h not in wanted]
    required = ["t"] + [f"{s}_{j}" for s in ("q", "u") for j in names]
    lacking = [c for c in required if c not in seen]
    if lacking:
        hints = [f"{c!r} (found {close[0]!r})" for c in lacking
                 if (close := difflib.get_close_matches(c, unknown, n=1, cutoff=0.8))]
        raise LogError(shown, head_line, f"missing column{'s' if len(lacking) > 1 else ''} "
                       f"{', '.join(lacking)}" + (f"; did you mean: {', '.join(hints)}"
                                                  if hints else ""),
                       f"the header needs t, q_<joint> and u_<joint> for the joints "
                       f"{', '.join(names)} (names as in the description)")
    optional = {}
    for s in ("qd", "qdd"):
        given = [j for j in names if f"{s}_{j}" in seen]
        if given and len(given) < len(names):
            missing = [f"{s}_{j}" for j in names if j not in given]
            raise LogError(shown, head_line, f"{s} given for some joints only: no "
                           f"{', '.join(missing)}", f"give {s}_<joint> for every joint or "
                                                    "for none (then it is estimated)")
        optional[s] = bool(given)
    both = optional["qd"] and optional["qdd"]
    kept = ["t"] + [f"{s}_{j}" for s in (("q", "qd", "qdd", "u") if both else ("q", "u"))
                    for j in names]
    usecols = [seen[c] for c in kept]
    parts: list[np.ndarray] = []
    line_parts: list[np.ndarray] = []
    chunk: list[str] = []
    numbers: list[int] = []
    done = 0

    def flush() -> None:
        nonlocal done
        if chunk:
            parts.append(_parse(chunk, numbers, header, usecols, shown))
            line_parts.append(np.array(numbers, dtype=np.int64))
            done += sum(len(x) for x in chunk)
            chunk.clear()
            numbers.clear()
            if progress is not None and size > 50 * 2 ** 20:
                progress.step(f"{shown}: {done / 2 ** 20:.0f} of {size / 2 ** 20:.0f} MB read")

    for text in fh:
        line_no += 1
        if _skipped(text):
            continue
        chunk.append(text)
        numbers.append(line_no)
        if len(chunk) >= READ_CHUNK:
            flush()
    flush()
    lines = np.concatenate(line_parts) if line_parts else np.empty(0, dtype=np.int64)
    line_parts.clear()
    n_rows = len(lines)
    if n_rows < 2:
        raise LogError(shown, int(lines[-1]) if len(lines) else head_line,
                       f"{n_rows} sample{'' if n_rows == 1 else 's'}; the fit needs many",
                       "log the robot moving along an excitation trajectory")
    # one contiguous array per signal, filled part by part as each part is freed (so
    # that the log is held once, not twice, while it is assembled)
    nq = len(names)
    signals = 4 if both else 2
    t = np.empty(n_rows)
    columns = [np.empty((n_rows, nq)) for _ in range(signals)]
    at = 0
    parts.reverse()
    while parts:
        part = parts.pop()
        m = len(part)
        t[at:at + m] = part[:, 0]
        for k, x in enumerate(columns):
            x[at:at + m] = part[:, 1 + k * nq:1 + (k + 1) * nq]
        at += m
        del part
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if len(bad):
        r = int(bad[0])
        raise LogError(shown, int(lines[r + 1]), f"t = {t[r + 1]:.10g} s is not after the "
                       f"previous sample's t = {t[r]:.10g} s (line {lines[r]})",
                       "sort the rows by time and drop repeated samples")
    unused = [h for h in header if h in unknown]
    if not both:  # a lone qd (or qdd) is estimated again with the other, for one phase
        unused += [h for h in header if wanted.get(h) in ("qd", "qdd")]
    if both:
        return Log(shown, names, t, columns[0], columns[1], columns[2], columns[3], lines,
                   tuple(unused))
    return Log(shown, names, t, columns[0], None, None, columns[1], lines, tuple(unused))


def _skipped(text: str) -> bool:
    """A blank line or a comment (``#``)."""
    stripped = text.strip()
    return not stripped or stripped.startswith("#")


def _parse(chunk: list[str], numbers: list[int], header: list[str], usecols: list[int],
           shown: str) -> np.ndarray:
    """The columns ``usecols`` of the rows ``chunk`` (file lines ``numbers``), (n, k):
    numpy's C parser, and where it fails the row-by-row check that names the line."""
    width = len(header)
    counts = [text.count(",") + 1 for text in chunk]
    if all(c == width for c in counts) and not any('"' in text for text in chunk):
        try:
            data = np.loadtxt(chunk, delimiter=",", usecols=usecols, ndmin=2, dtype=float,
                              comments=None)
        except ValueError:
            data = None
        if data is not None and np.all(np.isfinite(data)):
            return data
    out = np.empty((len(chunk), len(usecols)))
    for r, row in enumerate(csv.reader(chunk)):
        line = numbers[r]
        if len(row) != width:
            raise LogError(shown, line, f"{len(row)} fields, the header has {width}",
                           "write one value per column")
        for k, text in enumerate(row):
            try:
                x = float(text)
            except ValueError:
                raise LogError(shown, line, f"{header[k]}: {text.strip()!r} is not a number",
                               "write a decimal number") from None
            if not math.isfinite(x):
                raise LogError(shown, line, f"{header[k]}: {text.strip()} is not a finite "
                               "number", "drop the row or fill in the value")
        out[r] = [float(row[k]) for k in usecols]
    return out


#: A joint's positions may leave its limits by this fraction of its range (a warning
#: beyond), and are refused beyond LIMIT_REFUSE of it, or beyond LIMIT_SLACK when in
#: degrees (mm) they would lie within the limits.
LIMIT_SLACK = 0.1
LIMIT_REFUSE = 1.0
#: ... where the motion in degrees (mm) spans this fraction of the range at least.
UNIT_SPAN = 0.02
#: Sample rates below this [Hz] cannot give a robot's accelerations (t is not in s?).
MIN_RATE = 20.0
#: A step of q in one sample is a jump (a glitch) when it exceeds JUMP_FACTOR times what
#: the joint's velocity limit allows in that interval, JUMP_NOISE times the 99th
#: percentile of the joint's steps (noise at a high sample rate is not a jump) and
#: JUMP_NOISE times the smaller of the steps before and after it (it is abrupt).
JUMP_FACTOR = 5.0
JUMP_NOISE = 20.0
#: The log's peak |qd| (its differences) may exceed the velocity limit this many times.
VELOCITY_SLACK = 3.0


def _limited(x: float) -> bool:
    return 0.0 < x < math.inf


def check_log(log: Log, desc: RobotDescription) -> list[str]:
    """What a log's values say about its units and glitches, before any filter: raises
    a :class:`~ctcgen.core.errors.LogError` naming the file, line and column for a
    sample rate below MIN_RATE (t in ms?), positions beyond a joint's limits by more
    than LIMIT_REFUSE of its range, or by LIMIT_SLACK where in degrees (mm) they would
    lie within them, and jumps of q in one sample (JUMP_FACTOR, JUMP_NOISE); returns
    warnings (one line each, ``FILE[:LINE]: column: ...``) for positions beyond the
    limits by LIMIT_SLACK and a velocity far above the joint's limit. Applies to a
    :class:`Log` from any reader."""
    notes: list[str] = []
    if log.n < 2:
        raise LogError(log.path, int(log.lines[-1]) if log.n else 1, f"{log.n} samples; the "
                       "fit needs many", "log the robot moving along an excitation trajectory")
    dt = np.diff(log.t)
    step = float(np.median(dt))
    rate = 1.0 / step
    if rate < MIN_RATE:
        ms = " (t in milliseconds? then divide it by 1000)" if step >= 0.5 else ""
        raise LogError(log.path, int(log.lines[1]), f"t: the median sample interval is "
                       f"{step:.6g} s ({rate:.3g} Hz){ms}, too slow for a robot's "
                       f"accelerations (at least {MIN_RATE:g} Hz)",
                       "write t in seconds, and log at 100 Hz or more")
    for k, j in enumerate(desc.actuated):
        col = f"q_{j.name}"
        q = log.q[:, k]
        if math.isfinite(j.lower) and math.isfinite(j.upper) and j.upper > j.lower:
            span = j.upper - j.lower
            slack = LIMIT_SLACK * span
            out = np.flatnonzero((q < j.lower - slack) | (q > j.upper + slack))
            if len(out):
                r = int(out[0])
                lo, hi = float(np.min(q)), float(np.max(q))
                scale = {"rad": math.pi / 180.0, "m": 1e-3}[j.unit]
                # in degrees (mm) the motion would lie within the limits, and span
                # UNIT_SPAN of their range at least (small values fit in any unit)
                converted = (lo * scale >= j.lower - slack and hi * scale <= j.upper + slack
                             and (hi - lo) * scale >= UNIT_SPAN * span)
                cause = ((" (in degrees? in radians it lies within the limits)" if j.unit == "rad"
                          else " (in mm? in m it lies within the limits)") if converted else "")
                text = (f"{col} = {q[r]:.6g} is outside the joint's limits [{j.lower:.6g}, "
                        f"{j.upper:.6g}] {j.unit} (the log spans [{lo:.6g}, {hi:.6g}]){cause}")
                far = lo < j.lower - LIMIT_REFUSE * span or hi > j.upper + LIMIT_REFUSE * span
                if converted or far:
                    raise LogError(log.path, int(log.lines[r]), text,
                                   f"write q in {j.unit}, or correct the limits in the "
                                   "description")
                notes.append(f"{log.path}:{int(log.lines[r])}: {text}: an offset, or limits "
                             "that the description has wrong?")
        steps = np.abs(np.diff(q))
        if not len(steps):
            continue
        limit = JUMP_NOISE * float(np.percentile(steps, 99))
        if _limited(j.velocity):
            limit = max(limit, JUMP_FACTOR * j.velocity * float(np.max(dt)))
        # a glitch is also abrupt: JUMP_NOISE times the smaller of its neighbouring steps
        # (a joint that rests, then moves fast, speeds up over several samples)
        neighbour = np.minimum(np.r_[np.inf, steps[:-1]], np.r_[steps[1:], np.inf])
        jumps = np.flatnonzero((steps > limit) & (steps > JUMP_NOISE * neighbour))
        if len(jumps):
            r = int(jumps[0])
            more = (f"; {len(jumps) - 1} more, the next at line "
                    f"{int(log.lines[jumps[1] + 1])}" if len(jumps) > 1 else "")
            why = (f"{JUMP_FACTOR:g} times what its velocity limit {j.velocity:g} "
                   f"{j.unit}/s allows" if _limited(j.velocity) else
                   f"{JUMP_NOISE:g} times its 99th-percentile step")
            raise LogError(log.path, int(log.lines[r + 1]), f"{col} jumps by "
                           f"{q[r + 1] - q[r]:+.6g} {j.unit} from the previous sample "
                           f"(line {int(log.lines[r])}) in {dt[r]:.3g} s, more than {why}"
                           f"{more}: a glitch (or an angle wrapped at +-pi)",
                           "fix or drop those rows (unwrap a wrapped angle), or split the "
                           "log there")
        lag = max(1, round(0.01 * rate))  # over 10 ms: the noise of q hardly counts
        if _limited(j.velocity) and len(q) > lag:
            peak = float(np.max(np.abs(q[lag:] - q[:-lag]) / (log.t[lag:] - log.t[:-lag])))
            if peak > VELOCITY_SLACK * j.velocity:
                notes.append(f"{log.path}: {col}: moves at up to {peak:.3g} {j.unit}/s, "
                             f"{peak / j.velocity:.3g} times the velocity limit "
                             f"{j.velocity:g}: q not in {j.unit}, or t not in s?")
    return notes


#: A joint whose positions span less than STILL_NOISE times their noise (estimated from
#: second differences) does not move in the log.
STILL_NOISE = 50.0


def still_joints(log: Log) -> list[int]:
    """The joints (indices in q) that do not move in ``log``: the peak-to-peak of q below
    STILL_NOISE times its noise, std(second difference) / sqrt(6) (a smooth motion's
    second differences are a dt^2, far below a sensor's noise)."""
    if log.n < 3:
        return list(range(log.q.shape[1]))
    if log.n <= ESTIMATE_BLOCK:
        noise = np.std(np.diff(log.q, n=2, axis=0), axis=0) / math.sqrt(6.0)
    else:  # a column at a time: no second copy of the whole log
        noise = np.array([np.std(np.diff(log.q[:, k], n=2)) for k in range(log.q.shape[1])]
                         ) / math.sqrt(6.0)
    span = np.ptp(log.q, axis=0)
    return [int(k) for k in np.flatnonzero(span <= STILL_NOISE * noise)]


def default_cutoff(q: np.ndarray, rate: float) -> float:
    """The default low-pass cut-off [Hz] for positions ``q`` (N, nq) sampled at ``rate``
    [Hz]: CUTOFF_FACTOR times the frequency below which CUTOFF_POWER of the power of q
    lies (Welch's periodogram, ``scipy.signal.welch``, linear trend removed; the largest
    over the joints), at most CUTOFF_FRACTION of the rate. The motion then passes
    unchanged, and the sensor noise above it, which differentiation amplifies, does not."""
    bands = joint_bands(q, rate)
    return min(CUTOFF_FACTOR * float(np.max(bands)), CUTOFF_FRACTION * rate)


#: The segment length of Welch's periodogram (samples), and the segments transformed at
#: once in a log longer than ESTIMATE_BLOCK.
WELCH_SEGMENT = 4096
WELCH_BLOCK = 64


def joint_bands(q: np.ndarray, rate: float) -> np.ndarray:
    """Per joint (nq,), the frequency [Hz] below which CUTOFF_POWER of the power of its q
    lies (the lowest nonzero frequency of the periodogram for a joint that does not move)."""
    from scipy.signal import detrend, welch

    nperseg = min(len(q), WELCH_SEGMENT)
    f: np.ndarray = np.fft.rfftfreq(nperseg, 1.0 / rate)  # welch's frequencies
    if len(q) <= ESTIMATE_BLOCK:
        f, P = welch(detrend(q, axis=0), fs=rate, nperseg=nperseg, axis=0)
    else:  # a column at a time, WELCH_BLOCK segments at once: the same mean periodogram
        step = nperseg - nperseg // 2  # welch's default overlap, half a segment
        count = (len(q) - nperseg) // step + 1  # the segments welch averages
        columns = []
        for k in range(q.shape[1]):
            x = detrend(q[:, k])
            power = np.zeros(len(f))
            for a, b in blocks(0, count, WELCH_BLOCK):
                f, Pk = welch(x[a * step:(b - 1) * step + nperseg], fs=rate, nperseg=nperseg)
                power = power + Pk * (b - a)
            columns.append(power / count)
        P = np.stack(columns, axis=1)
    cumulative = np.cumsum(P, axis=0)
    total = cumulative[-1]
    bands = np.full(q.shape[1], float(f[1]))
    for k in range(q.shape[1]):
        if total[k] > 0:
            bands[k] = max(float(f[np.searchsorted(cumulative[:, k], CUTOFF_POWER * total[k])]),
                           float(f[1]))
    return bands


def automatic_cutoff(log: Log, rate: float) -> tuple[float, list[str]]:
    """The cut-off [Hz] that :func:`estimate` picks for ``log`` at ``rate`` without
    --cutoff (joints that do not move left out), and its warnings."""
    notes: list[str] = []
    bands = joint_bands(log.q, rate)
    still = still_joints(log)
    if len(still) < len(bands):  # a joint that does not move has only noise's band
        bands[still] = 0.0
    fc = min(CUTOFF_FACTOR * float(np.max(bands)), CUTOFF_FRACTION * rate)
    top = int(np.argmax(bands))
    others = np.delete(bands, top)
    column = f"q_{log.joint_names[top]}"
    if CUTOFF_FACTOR * bands[top] >= CUTOFF_FRACTION * rate:
        notes.append(f"{log.path}: {column}: {100 * CUTOFF_POWER:g} % of its power lies "
                     f"below {bands[top]:.3g} Hz, so the automatic cut-off is capped at "
                     f"{100 * CUTOFF_FRACTION:g} % of the sample rate ({fc:.3g} Hz): noise, "
                     f"steps or glitches in {column}? give --cutoff HZ")
    elif len(others) and bands[top] > 5.0 * float(np.max(others)):
        notes.append(f"{log.path}: {column} alone sets the automatic cut-off "
                     f"{fc:.3g} Hz (its band {bands[top]:.3g} Hz, the other joints' at "
                     f"most {float(np.max(others)):.3g} Hz): noise or a glitch in "
                     f"{column}? give --cutoff HZ")
    return fc, notes


def filter_span(rate: float, fc: float) -> tuple[int, int]:
    """The Savitzky-Golay window and the samples that :func:`estimate` drops at each end,
    at ``rate`` and the cut-off ``fc`` [Hz]."""
    # The Savitzky-Golay window spans about half a period of the cut-off (odd, and
    # longer than the polynomial), so that it adds little filtering of its own.
    window = max(SAVGOL_ORDER + 2, round(0.5 * rate / fc) | 1)
    # The Butterworth transients last a few periods of the cut-off: drop 3 of them.
    return window, math.ceil(3.0 * rate / fc) + window // 2


def estimate(log: Log, cutoff: float | None = None) -> Samples:
    """The samples the fit uses: the log's own qd and qdd when it has them (nothing is
    filtered), else q low-passed at ``cutoff`` [Hz] (default :func:`default_cutoff` of
    the log) by a zero-phase Butterworth filter and Savitzky-Golay estimates of q, qd,
    qdd from it; :meth:`Samples.smooth` is then that low-pass, and ``keep`` leaves out
    the samples near the ends where the filters have transients.

    A log with qd and qdd ignores ``cutoff``.

    Raises
    ------
    LogError
        When the log must be filtered and is not uniformly sampled (intervals within
        UNIFORM_TOLERANCE of their median), the cut-off is not below the Nyquist
        frequency, or too few samples remain after the trim.
    """
    dt = np.diff(log.t)
    rate = 1.0 / float(np.median(dt))
    if log.qd is not None and log.qdd is not None:
        return Samples(log.path, log.t, log.q, (log.qd, log.qdd), log.u, log.lines,
                       Filter(rate=(log.n - 1) / float(log.t[-1] - log.t[0])),
                       ignored=log.ignored)
    step = float(np.median(dt))
    off = np.flatnonzero(np.abs(dt - step) > UNIFORM_TOLERANCE * step)
    del dt
    if len(off):
        r = int(off[0])
        raise LogError(log.path, int(log.lines[r + 1]), f"sample interval "
                       f"{log.t[r + 1] - log.t[r]:.6g} s differs from the median {step:.6g} "
                       f"s by more than {UNIFORM_TOLERANCE:.1%}: the filters need uniform "
                       f"sampling", "resample the log onto a uniform time grid, or log qd_ "
                       "and qdd_ too")
    if cutoff is None:
        fc, notes = automatic_cutoff(log, rate)
    else:
        fc, notes = float(cutoff), []
    if not 0.0 < fc < 0.5 * rate:
        raise LogError(log.path, int(log.lines[0]), f"cut-off {fc:g} Hz is not between 0 and "
                       f"the Nyquist frequency {0.5 * rate:g} Hz of this log",
                       f"give e.g. --cutoff {default_cutoff(log.q, rate):.3g}")
    window, trim = filter_span(rate, fc)
    if log.n <= 2 * trim + 1:
        raise LogError(log.path, int(log.lines[-1]), f"{log.n} samples; the filters need "
                       f"more than {2 * trim + 1} ({trim} are dropped at each end at "
                       f"{fc:g} Hz)", "log a longer run, or give qd_ and qdd_ columns")
    smp = Samples(log.path, log.t, log.q, None, log.u, log.lines,
                  Filter(rate, fc, BUTTER_ORDER, window, SAVGOL_ORDER, trim, (), tuple(notes)),
                  slice(trim, log.n - trim), log.ignored, interval=step)
    # the largest |qd| (all rows), then the share of each joint's kept equations left out
    # near its velocity reversals: block by block (one block: the whole log)
    peak = np.zeros(log.q.shape[1])
    m = smp.margin
    for a, b in blocks(0, log.n, ESTIMATE_BLOCK):
        lo, hi = max(0, a - m), min(log.n, b + m)
        qd, = smp._filtered(lo, hi, (1,))
        peak = np.maximum(peak, np.max(np.abs(qd[a - lo:b - lo]), axis=0))
    smp = dataclasses.replace(smp, peak=peak)
    used = np.zeros(log.q.shape[1], dtype=np.int64)
    for k, (a, b) in enumerate(blocks(0, log.n, ESTIMATE_BLOCK)):  # rows()'s blocks: qd only
        use = smp._block(k, velocity=True).use
        assert use is not None
        used += np.sum(use[max(trim, a) - a:max(0, min(log.n - trim, b) - a)], axis=0)
    slow = tuple(float(x) for x in 1.0 - used / (log.n - 2 * trim))
    return dataclasses.replace(smp, filter=dataclasses.replace(smp.filter, slow=slow))


def near_slow(qd: np.ndarray, window: int, peak: np.ndarray | None = None) -> np.ndarray:
    """(N, nq) bool: within ``window`` samples of a sample where the joint's |qd| is
    below SLOW_SHARE of ``peak`` (nq,), its largest |qd| (default: of ``qd`` (N, nq), the
    estimated velocity)."""
    if peak is None:
        peak = np.max(np.abs(qd), axis=0)
    slow = (np.abs(qd) < SLOW_SHARE * peak).astype(float)
    kernel = np.ones(2 * window + 1)
    spread = np.stack([np.convolve(slow[:, j], kernel, mode="same")
                       for j in range(qd.shape[1])], axis=1) if len(qd) else slow
    return np.asarray(spread > 0.5)


def write_log(path: str | os.PathLike[str], joint_names: tuple[str, ...], t: np.ndarray,
              q: np.ndarray, u: np.ndarray, qd: np.ndarray | None = None,
              qdd: np.ndarray | None = None) -> None:
    """Write a log that :func:`read_log` reads (atomically): t, q, [qd, qdd,] u."""
    from ..core.files import atomic_write

    parts = [("q", q)] + ([("qd", qd)] if qd is not None else []) + \
        ([("qdd", qdd)] if qdd is not None else []) + [("u", u)]
    cols = ["t"] + [f"{s}_{j}" for s, _ in parts for j in joint_names]
    data = np.column_stack([t] + [x for _, x in parts])

    def write(fh: object) -> None:
        w = csv.writer(fh, lineterminator="\n")  # type: ignore[arg-type]
        w.writerow(cols)
        for row in data:
            w.writerow([repr(float(x)) for x in row])

    atomic_write(path, write)
