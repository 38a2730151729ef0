"""ROS bags for identification: ``sensor_msgs/JointState`` messages -> :class:`Log`.

:func:`read_bag` reads a rosbag2 recording (the folder ``ros2 bag record`` writes, with
its ``metadata.yaml``, or its ``.mcap`` or ``.db3`` file alone) or a ROS 1 ``.bag`` with
the pure-Python ``rosbags`` package (no ROS installation), and returns the same
:class:`~ctcgen.commands.logs.Log` as a CSV log gives (:func:`~ctcgen.commands.logs.read_log`),
one per contiguous segment, so that the rest of identification is the CSV path's.

What it does with a real recording, every step stated in the report (:attr:`BagLog.notes`):

- joints are matched by name (any order, per message); joints the description lacks
  are ignored and listed; a robot joint missing from a message that holds others is an
  error naming it; messages holding none of the robot's joints (another publisher on
  the same topic) are skipped and counted;
- time is the header stamp (default) or the receive time (the bag's own timestamp,
  ``time="receive"``); messages whose header stamp is zero (not stamped) or whose
  values of the robot's joints are not finite are dropped; the rest are sorted by time
  (out-of-order messages counted, with where) and a repeated stamp keeps its first
  message (the repeats dropped, counted);
- an interval longer than ``max_gap`` (default :data:`GAP_INTERVALS` sample intervals,
  :func:`nominal_interval`) splits the log into segments, each filtered on its own (the
  filters' trim at both ends of each), and is never interpolated across; a segment too short for the
  filters is left out (reported);
- when the stamps of a segment are not uniform (intervals further than
  :data:`~ctcgen.commands.logs.UNIFORM_TOLERANCE` from the sample interval: jitter, a
  missed message), q and u are resampled onto a uniform grid of that interval by linear
  interpolation (so across at most ``max_gap``); a uniform segment is used as recorded;
- velocity is read but, as a CSV's lone ``qd_`` columns, estimated again with the
  acceleration (JointState has none); an empty velocity array is common and fine; an
  empty effort array is an error (the fit needs the effort).

:func:`read_logs` reads CSV logs and bags alike and applies the effort convention
(:class:`EffortConvention`: ``--effort-scale`` and the overlay's per-joint
``logged_effort``) to every log.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import IdentificationError, LogError
from ..core.progress import Progress
from ..description.overlay import LoggedEffort
from ..description.robot import RobotDescription
from .logs import SAVGOL_ORDER, UNIFORM_TOLERANCE, Log, automatic_cutoff, filter_span, read_log

#: The message type read.
JOINT_STATE = "sensor_msgs/msg/JointState"
#: The topic read unless another is named (``--topic``).
DEFAULT_TOPIC = "/joint_states"
#: Where a sample's time comes from: the message's header stamp, or when the recorder
#: received it (the bag's timestamp).
TIME_SOURCES = ("header", "receive")
#: The longest interval bridged by interpolation, in sample intervals (``max_gap``'s
#: default): up to GAP_INTERVALS - 1 missed messages in a row; longer gaps split the log.
GAP_INTERVALS = 4.0
#: File suffixes read as bags (a folder with a metadata.yaml is one too).
BAG_SUFFIXES = (".bag", ".mcap", ".db3")
#: How many places a note lists before "...".
SHOWN = 5


class BagError(LogError):
    """A bag that cannot be used: ``FILE: problem; fix`` (or ``FILE: message N of
    TOPIC: ...`` for one message), exit 2."""

    def __init__(self, path: str, problem: str, fix: str = "", message: int | None = None):
        super().__init__(path, message or 0, problem, fix)
        where = f"{path}: " if message is None else f"{path}: message {message}: "
        self.args = (where + (f"{problem}; {fix}" if fix else problem),)


def is_bag(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a bag (by its suffix, or a folder with a metadata.yaml)
    rather than a CSV log."""
    p = Path(path)
    return p.suffix.lower() in BAG_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").is_file())


@dataclass(frozen=True, eq=False)
class BagLog:
    """A bag as read: its contiguous segments as logs (joints in the description's q
    order) and what was done to get them, one line each for the report."""

    path: str
    logs: tuple[Log, ...]
    notes: tuple[str, ...]


@dataclass(frozen=True)
class EffortConvention:
    """The logged effort -> the joint effort u: u_j = scale * factor_j * logged_j with
    factor_j the overlay's ``logged_effort`` of joint j (sign * gear_ratio * scale, 1
    where none is given); ``scale`` is ``--effort-scale``."""

    scale: float = 1.0
    joints: Mapping[str, LoggedEffort] = field(default_factory=dict)

    def factors(self, joint_names: Sequence[str]) -> np.ndarray:
        """The factor of each joint (nq,)."""
        return np.array([self.scale * (self.joints[j].factor if j in self.joints else 1.0)
                         for j in joint_names])

    @property
    def identity(self) -> bool:
        return self.scale == 1.0 and all(e.factor == 1.0 for e in self.joints.values())

    def note(self, joint_names: Sequence[str]) -> str:
        """One line for the report."""
        if self.identity:
            return "effort: u as logged (the total joint effort)"
        parts = []
        for j in joint_names:
            e = self.joints.get(j)
            terms = [f"{self.scale:g} (--effort-scale)"] if self.scale != 1.0 else []
            if e is not None:
                terms += [f"{e.scale:g} (scale)"] if e.scale != 1.0 else []
                terms += [f"{e.gear_ratio:g} (gear ratio)"] if e.gear_ratio != 1.0 else []
                terms += ["-1 (sign)"] if e.sign < 0 else []
            factor = self.scale * (e.factor if e is not None else 1.0)
            parts.append(f"{j} {factor:g}" + (f" = {' x '.join(terms)}" if len(terms) > 1
                                              else f" {terms[0].split(' ', 1)[1]}"
                                              if terms else ""))
        where = sorted({Path(e.where.rsplit(":", 2)[0]).name for e in self.joints.values()
                        if e.where})
        return ("effort: u = factor x the logged effort, per joint: " + "; ".join(parts)
                + (f" (logged_effort from {', '.join(where)})" if where else ""))


def read_logs(paths: Sequence[Log | str | os.PathLike[str]], desc: RobotDescription, *,
              topic: str = DEFAULT_TOPIC, time: str = "header", max_gap: float | None = None,
              cutoff: float | None = None, effort: EffortConvention | None = None,
              progress: Progress | None = None) -> tuple[list[Log], list[str]]:
    """The logs of ``paths`` (CSV files, bags, or :class:`Log` values as they are),
    bags split into their segments, with ``effort`` applied to each; and the notes of
    the bags and of the effort convention for the report."""
    logs: list[Log] = []
    notes: list[str] = []
    given: set[int] = set()  # the logs passed as Log values (theirs: not changed in place)
    for p in paths:
        if isinstance(p, Log):
            given.add(id(p))
            logs.append(p)
        elif is_bag(p):
            bag = read_bag(p, desc, topic=topic, time=time, max_gap=max_gap, cutoff=cutoff)
            logs += bag.logs
            notes += bag.notes
        else:
            logs.append(read_log(p, desc, progress))
    effort = effort or EffortConvention()
    unknown = sorted(set(effort.joints) - set(desc.joint_names))
    if unknown:
        raise IdentificationError(f"logged_effort for {', '.join(unknown)}, not joints of "
                                  f"{desc.name}: name joints of {', '.join(desc.joint_names)}")
    if not effort.identity:
        k = effort.factors(desc.joint_names)
        # in place for the logs read here: a long log's u is not held twice
        logs = [dataclasses.replace(lg, u=lg.u * k) if id(lg) in given
                else dataclasses.replace(lg, u=np.multiply(lg.u, k, out=lg.u)) for lg in logs]
        notes.append(effort.note(desc.joint_names))
    elif any(not isinstance(p, Log) and is_bag(p) for p in paths):
        notes.append(effort.note(desc.joint_names))
    return logs, notes


def _places(numbers: Sequence[int] | np.ndarray) -> str:
    shown = ", ".join(str(int(x)) for x in list(numbers)[:SHOWN])
    return shown + (", ..." if len(numbers) > SHOWN else "")


def _kind(path: Path) -> str:
    if path.suffix.lower() == ".bag":
        return "ROS 1 bag"
    if path.suffix.lower() == ".mcap":
        return "rosbag2 file (MCAP)"
    if path.suffix.lower() == ".db3":
        return "rosbag2 file (sqlite3)"
    return "rosbag2 folder"


def _errors() -> tuple[type[BaseException], ...]:
    """What rosbags raises for a file it cannot read (and the corrupt data under it)."""
    import struct

    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    return (AnyReaderError, Reader1Error, Reader2Error, SerdeError, OSError, ValueError,
            KeyError, IndexError, struct.error)


def _open(path: Path, shown: str) -> Any:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BagError(shown, "reading bags needs the rosbags package",
                       "pip install 'ctcgen[identify]'") from None
    if not path.exists():
        raise BagError(shown, "no such file or folder", "give the path of a recorded bag")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise BagError(shown, "a folder without metadata.yaml", "give the folder that ros2 bag "
                       "record wrote, or its .mcap or .db3 file")
    try:
        # bags without message definitions (sqlite3 before ROS 2 Iron) use the standard ones
        return AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
    except _errors() as exc:  # rosbags' reader errors name the problem
        raise BagError(shown, f"cannot read the bag ({_reason(exc)})",
                       "give a ROS 1 .bag, or a rosbag2 folder, .mcap or .db3") from None


def _reason(exc: BaseException) -> str:
    text = " ".join(str(a) for a in exc.args) or type(exc).__name__
    return text.strip().rstrip(".")


def read_bag(path: str | os.PathLike[str], desc: RobotDescription, *,
             topic: str = DEFAULT_TOPIC, time: str = "header", max_gap: float | None = None,
             cutoff: float | None = None) -> BagLog:
    """Read the ``sensor_msgs/JointState`` messages of ``topic`` in a bag as logs of
    ``desc``'s joints (see the module doc for what is done to them).

    Parameters
    ----------
    path : path-like
        A rosbag2 folder (with metadata.yaml), a .mcap or .db3 file, or a ROS 1 .bag.
    desc : RobotDescription
        Whose joints are read (by name).
    topic : str
        The JointState topic.
    time : {"header", "receive"}
        The header stamps, or the bag's receive timestamps.
    max_gap : float, optional
        The longest interval [s] bridged by interpolation (default GAP_INTERVALS
        sample intervals); longer ones split the log.
    cutoff : float, optional
        The low-pass cut-off [Hz] identification will use (default: per segment, as
        :func:`~ctcgen.commands.logs.estimate` chooses it): segments too short for
        the filters at it are left out.

    Returns
    -------
    BagLog

    Raises
    ------
    BagError
        One line naming the file (and the message) and the fix: not a bag, no such
        topic (the topics there are listed), not JointState, no messages, a robot
        joint missing, no effort, too few samples.
    """
    if time not in TIME_SOURCES:
        raise ValueError(f"time must be one of {TIME_SOURCES}, got {time!r}")
    p = Path(path)
    shown = os.fspath(path)
    reader = _open(p, shown)
    try:
        reader.open()
    except _errors() as exc:
        raise BagError(shown, f"cannot read the bag ({_reason(exc)})",
                       "give a ROS 1 .bag, or a rosbag2 folder, .mcap or .db3") from None
    try:
        topics = reader.topics
        listing = ", ".join(f"{name} ({info.msgtype}, {info.msgcount} messages)"
                            for name, info in sorted(topics.items())) or "none"
        if topic not in topics:
            states = [n for n, i in sorted(topics.items()) if i.msgtype == JOINT_STATE]
            fix = (f"give --topic {states[0]}" if states else
                   "record the robot's sensor_msgs/JointState topic")
            raise BagError(shown, f"no topic {topic} in the bag; its topics: {listing}", fix)
        info = topics[topic]
        if info.msgtype != JOINT_STATE:
            states = [n for n, i in sorted(topics.items()) if i.msgtype == JOINT_STATE]
            raise BagError(shown, f"topic {topic} holds {info.msgtype}, not {JOINT_STATE}",
                           f"give --topic {states[0]}" if states else
                           "record the robot's sensor_msgs/JointState topic")
        connections = [c for c in reader.connections if c.topic == topic]
        raw = _collect(reader, connections, desc, shown, topic)
    except BagError:
        raise
    except _errors() as exc:  # a corrupt file or message: rosbags names it
        raise BagError(shown, f"cannot read topic {topic} ({_reason(exc)})",
                       "check the recording (ros2 bag info / rosbag info)") from None
    finally:
        reader.close()
    return _segments(raw, desc, shown, _kind(p), topic, time, max_gap, cutoff)


@dataclass
class _Raw:
    """The messages of the robot's joints, in the bag's order: receive time and header
    stamp [ns] of those with finite values (n,), and their ``rows`` (n,) in q and u (m,
    nq), which hold every message of the robot's joints (m >= n: with the ones that are
    not finite); whether every message had velocity, and counts."""

    number: np.ndarray  # message number on the topic, 1-based (n,)
    receive: np.ndarray
    stamp: np.ndarray
    rows: np.ndarray
    q: np.ndarray
    u: np.ndarray
    total: int = 0
    velocity: bool = True
    other: int = 0  # messages without any of the robot's joints
    extra: tuple[str, ...] = ()
    orders: tuple[tuple[str, ...], ...] = ()
    nonfinite: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


@dataclass(frozen=True)
class _Layout:
    """Where a JointState's values lie in its serialised bytes, for every message of the
    same length whose bytes from the stamp's end to the position values (frame id,
    joint names, the position count) and whose velocity and effort counts equal the
    first one's: the stamp's seconds and nanoseconds, and per array its first byte and
    length (little-endian float64)."""

    size: int
    fixed: tuple[int, int]  # the bytes that must equal the template's (names ...)
    counts: tuple[int, int]  # the velocity and effort counts' offsets
    template: bytes
    sec: int
    position: int
    velocity: int
    effort: int
    m: int  # the number of names (and of positions)
    nv: int  # velocities (0 or m)

    def matches(self, data: bytes | memoryview) -> bool:
        a, b = self.fixed
        v, e = self.counts
        t = self.template
        return (len(data) == self.size and data[a:b] == t[a:b] and data[v:v + 4] == t[v:v + 4]
                and data[e:e + 4] == t[e:e + 4])


def _layout(data: bytes, msg: Any, ros2: bool) -> _Layout | None:
    """The layout of the serialised JointState ``data`` (CDR little-endian for ROS 2,
    the ROS 1 serialisation otherwise), checked against its deserialised ``msg``: None
    when the values read at the offsets found are not ``msg``'s (big-endian CDR, or a
    layout this does not know), and the general path reads every message."""
    import struct

    data = bytes(data)
    base = 4 if ros2 else 0  # CDR: a 4-byte encapsulation header; offsets align after it
    if ros2 and data[:2] != b"\x00\x01":
        return None

    def align(pos: int, n: int) -> int:
        return base + -(-(pos - base) // n) * n if ros2 else pos

    try:
        pos = base + (0 if ros2 else 4)  # ROS 1: the header's seq first
        sec = pos
        pos += 8
        fixed_start = pos
        pos = align(pos, 4)
        pos += 4 + struct.unpack_from("<I", data, pos)[0]  # frame_id
        pos = align(pos, 4)
        count = struct.unpack_from("<I", data, pos)[0]
        pos += 4
        for _ in range(count):
            pos = align(pos, 4)
            pos += 4 + struct.unpack_from("<I", data, pos)[0]
        starts, counts, offsets = [], [], []
        for _ in range(3):
            pos = align(pos, 4)
            counts.append(pos)
            n = struct.unpack_from("<I", data, pos)[0]
            pos += 4
            if n:
                pos = align(pos, 8)
            starts.append(pos)
            offsets.append(n)
            pos += 8 * n
    except struct.error:
        return None
    if pos != len(data):
        return None
    m = len(msg.name)
    out = _Layout(len(data), (fixed_start, starts[0]), (counts[1], counts[2]), data, sec,
                  starts[0], starts[1], starts[2], m, offsets[1])
    # read back as the bulk decoder will: equal to rosbags' values, bit for bit
    row = np.frombuffer(data, dtype=np.uint8)[None, :]
    got = _decode(row, out)
    s = msg.header.stamp
    if (offsets[0] != m or offsets[2] != m or offsets[1] not in (0, m)
            or int(got[0][0]) != int(s.sec) * 1_000_000_000 + int(s.nanosec)
            or not np.array_equal(got[1][0], np.asarray(msg.position, float), equal_nan=True)
            or not np.array_equal(got[2][0], np.asarray(msg.effort, float), equal_nan=True)):
        return None
    return out


def _decode(rows: np.ndarray, layout: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stamps [ns] (n,), positions and efforts (n, m) of messages of ``layout``,
    ``rows`` (n, size) their bytes."""
    def doubles(at: int, count: int) -> np.ndarray:
        return np.ascontiguousarray(rows[:, at:at + 8 * count]).view("<f8").astype(float)

    stamp = np.ascontiguousarray(rows[:, layout.sec:layout.sec + 8])
    sec = stamp[:, :4].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = stamp[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)
    return (sec * 1_000_000_000 + nsec, doubles(layout.position, layout.m),
            doubles(layout.effort, layout.m))


#: Messages of one layout decoded at once by the bulk decoder.
DECODE_BLOCK = 65536


def _collect(reader: Any, connections: list[Any], desc: RobotDescription, shown: str,
             topic: str, bulk: bool = True) -> _Raw:
    """The robot's joints of every message: each message deserialised by rosbags, except
    (``bulk``) the messages of the first usable message's byte layout (:class:`_Layout`:
    the same joint names, in the same order, and the same array lengths), whose bytes
    are decoded together with numpy; the same values, bit for bit, and the same
    checks."""
    names = desc.joint_names
    wanted = set(names)
    maps: dict[tuple[str, ...], np.ndarray | None] = {}
    number, receive, stamp, qs, us = [], [], [], [], []
    extra: dict[str, None] = {}
    orders: dict[tuple[str, ...], None] = {}
    velocity, other, k = True, 0, 0
    seen_names: dict[str, None] = {}
    layout: _Layout | None = None
    tried = not bulk
    fast: list[bytes] = []  # messages of the layout, not yet decoded
    fast_number: list[int] = []
    fast_receive: list[int] = []
    decoded: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    fast_cols: np.ndarray | None = None

    def flush() -> None:
        if fast:
            assert layout is not None and fast_cols is not None
            rows = np.frombuffer(b"".join(fast), dtype=np.uint8).reshape(len(fast), -1)
            ns, q, u = _decode(rows, layout)
            decoded.append((np.array(fast_number), np.array(fast_receive, dtype=np.int64), ns,
                            q[:, fast_cols], u[:, fast_cols]))
            fast.clear()
            fast_number.clear()
            fast_receive.clear()

    for connection, timestamp, data in reader.messages(connections=connections):
        k += 1
        if layout is not None and layout.matches(data):
            fast.append(bytes(data))
            fast_number.append(k)
            fast_receive.append(int(timestamp))
            if len(fast) >= DECODE_BLOCK:
                flush()
            continue
        msg = reader.deserialize(data, connection.msgtype)
        key = tuple(msg.name)
        if key not in maps:
            seen_names.update(dict.fromkeys(key))
            index = {n: i for i, n in enumerate(key)}
            if len(index) != len(key):
                twice = sorted({n for n in key if key.count(n) > 1})
                raise BagError(shown, f"joint {', '.join(twice)} named twice in one message",
                               "fix the publisher's joint names", k)
            present = [n for n in names if n in index]
            if not present:
                maps[key] = None
            else:
                missing = [n for n in names if n not in index]
                if missing:
                    raise BagError(shown, f"no joint {', '.join(missing)} in a message of "
                                   f"{topic} that holds {', '.join(key)}",
                                   "record every joint of the robot in each message (or "
                                   "identify a description of the recorded joints)", k)
                maps[key] = np.array([index[n] for n in names])
                orders[key] = None
                extra.update(dict.fromkeys(n for n in key if n not in wanted))
        cols = maps[key]
        if cols is None:
            other += 1
            continue
        m = len(key)
        position, vel, eff = (np.asarray(x, dtype=float) for x in
                              (msg.position, msg.velocity, msg.effort))
        for what, arr in (("position", position), ("velocity", vel), ("effort", eff)):
            if len(arr) not in ((m,) if what == "position" else (0, m)):
                raise BagError(shown, f"{len(arr)} {what} values for {m} joint names",
                               "publish one value per named joint", k)
        if len(eff) == 0:
            raise BagError(shown, f"JointState without effort values (on {topic})",
                           "identification needs the joint efforts: record the driver's "
                           "JointState with effort, or a topic that has it", k)
        velocity = velocity and len(vel) == m
        number.append(k)
        receive.append(int(timestamp))
        s = msg.header.stamp
        stamp.append(int(s.sec) * 1_000_000_000 + int(s.nanosec))
        qs.append(position[cols])
        us.append(eff[cols])
        if not tried:  # the first usable message sets the layout decoded in bulk
            tried = True
            layout = _layout(data, msg, bool(reader.is2))
            fast_cols = cols
            if layout is not None:
                velocity = velocity and layout.nv == m
    flush()
    if k == 0:
        raise BagError(shown, f"topic {topic} has no messages", "record the robot moving")
    if not orders:
        close = [f"{n!r} (found {c[0]!r})" for n in names
                 if (c := difflib.get_close_matches(n, list(seen_names), n=1, cutoff=0.6))]
        raise BagError(shown, f"no joint of {desc.name} ({', '.join(names)}) in the "
                       f"{k} messages of {topic}; they name {', '.join(seen_names) or 'none'}"
                       + (f"; did you mean: {', '.join(close)}" if close else ""),
                       "give the description of the recorded robot (joint names as "
                       "published)")
    nq = len(names)
    parts = [(np.array(number, dtype=int), np.array(receive, dtype=np.int64),
              np.array(stamp, dtype=np.int64), np.array(qs).reshape(-1, nq),
              np.array(us).reshape(-1, nq)), *decoded]
    qs.clear()
    us.clear()
    decoded.clear()
    n, rec, st = (np.concatenate(x) for x in list(zip(*parts))[:3])
    order = np.argsort(n, kind="stable")  # the bag's order
    n, rec, st = n[order], rec[order], st[order]
    # q and u filled in the bag's order part by part, each part freed once placed (the
    # messages are held once, not twice)
    dest = np.empty_like(order)
    dest[order] = np.arange(len(order))
    q, u = np.empty((len(n), nq)), np.empty((len(n), nq))
    at = 0
    parts.reverse()
    while parts:
        part = parts.pop()
        m = len(part[0])
        q[dest[at:at + m]], u[dest[at:at + m]] = part[3], part[4]
        at += m
        del part
    del dest, order
    finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(u), axis=1)
    return _Raw(n[finite], rec[finite], st[finite], np.flatnonzero(finite), q, u, k,
                velocity, other, tuple(extra), tuple(orders), n[~finite])


def _segments(raw: _Raw, desc: RobotDescription, shown: str, kind: str, topic: str,
              time: str, max_gap: float | None, cutoff: float | None) -> BagLog:
    name = Path(shown).name
    notes = [f"`{name}`: {kind}, topic {topic} ({JOINT_STATE}), {raw.total} messages; time "
             f"from the {'header stamps' if time == 'header' else 'receive times (the bag)'}"]
    orders = "; ".join(", ".join(o) for o in raw.orders[:2]) + (
        f"; ... ({len(raw.orders)} orders)" if len(raw.orders) > 2 else "")
    notes.append(f"  - joints by name; order in the messages: {orders}" +
                 (f"; not in the description (ignored): {', '.join(raw.extra)}"
                  if raw.extra else ""))
    ignored = [f"joint {j} (not in the description)" for j in raw.extra]
    if raw.velocity:
        ignored.append("velocity (estimated again with the acceleration, which JointState "
                       "lacks)")
    if raw.other:
        notes.append(f"  - {raw.other} messages without the robot's joints skipped")
    if len(raw.nonfinite):
        notes.append(f"  - {len(raw.nonfinite)} messages with a value that is not finite "
                     f"dropped (messages {_places(raw.nonfinite)})")
    # the messages kept and their order are decided on the 1-D arrays (rows: where each
    # message's q and u lie in raw.q and raw.u), then q and u gathered once, in place
    number, rows = raw.number, raw.rows
    ns = raw.stamp if time == "header" else raw.receive
    raw.number = raw.rows = raw.stamp = raw.receive = np.zeros(0, dtype=np.int64)  # freed
    if time == "header":
        zero = ns == 0
        if np.all(zero):
            raise BagError(shown, f"the header stamps of {topic} are all zero (the "
                           "publisher does not stamp its messages)", "use --time receive")
        if np.any(zero):
            notes.append(f"  - {int(zero.sum())} messages without a header stamp (zero) "
                         f"dropped (messages {_places(number[zero])})")
            number, rows, ns = number[~zero], rows[~zero], ns[~zero]
    # out of order: a stamp before one that came earlier in the bag
    late = np.zeros(len(ns), dtype=bool)
    late[1:] = ns[1:] < np.maximum.accumulate(ns[:-1])
    if np.any(late):
        notes.append(f"  - {int(late.sum())} messages out of order (stamped before an "
                     f"earlier message: messages {_places(number[late])}), sorted by time")
    order = np.argsort(ns, kind="stable")
    number, rows, ns = number[order], rows[order], ns[order]
    repeat = np.concatenate([[False], np.diff(ns) == 0])
    if np.any(repeat):
        notes.append(f"  - {int(repeat.sum())} messages repeat the stamp of the one before "
                     f"(dropped, the first kept: messages {_places(number[repeat])})")
        number, rows, ns = number[~repeat], rows[~repeat], ns[~repeat]
    if len(ns) < 3:
        raise BagError(shown, f"{len(ns)} usable messages on {topic}; the fit needs many",
                       "record the robot moving along an excitation trajectory")
    # t from 0 at the first sample: a stamp since 1970 in seconds would keep only 0.2 us
    t_all = (ns - ns[0]).astype(float) * 1e-9
    notes[0] += f" (t = 0 at {int(ns[0]) // 10**9}.{int(ns[0]) % 10**9:09d} s)"
    dt = np.diff(t_all)
    step = nominal_interval(t_all)
    bound = GAP_INTERVALS * step if max_gap is None else float(max_gap)
    if not bound >= step:
        raise BagError(shown, f"--max-gap {bound:g} s is shorter than the sample interval "
                       f"{step:.6g} s", f"give at least {step:.3g}, e.g. {4 * step:.3g}")
    gaps = np.flatnonzero(dt > bound)
    rule = (f"{bound * 1e3:.4g} ms = {GAP_INTERVALS:g} sample intervals"
            if max_gap is None else f"{bound * 1e3:.4g} ms (--max-gap)")
    if len(gaps):
        where = ", ".join(f"{dt[g]:.4g} s after message {number[g]}"
                          for g in gaps[:SHOWN]) + (", ..." if len(gaps) > SHOWN else "")
        notes.append(f"  - {len(gaps)} gap{'s' if len(gaps) > 1 else ''} longer than {rule} "
                     f"({where}): not interpolated; the log is split into {len(gaps) + 1} "
                     f"segments, each filtered on its own")
    starts = np.concatenate([[0], gaps + 1])
    stops = np.concatenate([gaps + 1, [len(ns)]])
    q, u = gather_in_place(raw.q, rows), gather_in_place(raw.u, rows)
    del rows
    logs: list[Log] = []
    segment_notes: list[str] = []
    for a, b in zip(starts, stops):
        label = f"messages {number[a]}-{number[b - 1]}"
        t, qs, us = t_all[a:b], q[a:b], u[a:b]
        lines = number[a:b]
        if len(t) >= 2:
            d = np.diff(t)
            median = float(np.median(d))  # estimate's test of uniform sampling
            off = np.abs(d - median) > UNIFORM_TOLERANCE * median
            if np.any(off):
                h = nominal_interval(t)
                grid = t[0] + h * np.arange(math.floor((t[-1] - t[0]) / h * (1 + 1e-12)) + 1)
                at = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
                qs = np.column_stack([np.interp(grid, t, qs[:, j]) for j in range(qs.shape[1])])
                us = np.column_stack([np.interp(grid, t, us[:, j]) for j in range(us.shape[1])])
                k = np.rint((t - t[0]) / h)
                jitter = t - t[0] - k * h
                segment_notes.append(
                    f"  - {label}: stamps not uniform ({int(off.sum())} intervals off their "
                    f"median by more than {UNIFORM_TOLERANCE:.1%}; from "
                    f"{float(d.min()) * 1e3:.4g} to {float(d.max()) * 1e3:.4g} ms; the stamps "
                    f"off its grid by {float(np.std(jitter)) * 1e3:.3g} ms RMS, at most "
                    f"{float(np.max(np.abs(jitter))) * 1e3:.3g} ms): q and u resampled onto a "
                    f"uniform {h * 1e3:.6g} ms grid by linear interpolation ({len(t)} messages "
                    f"-> {len(grid)} samples)" +
                    ("; **the stamps jitter by more than a third of the interval: the "
                     "interval may be misjudged** (check the stamps, or try --time receive)"
                     if np.max(np.abs(jitter)) > h / 3 else ""))
                t, lines = grid, lines[at]
        seg_path = shown if len(starts) == 1 else f"{shown}[{label}]"
        log = Log(seg_path, desc.joint_names, t, np.ascontiguousarray(qs), None, None,
                  np.ascontiguousarray(us), np.asarray(lines, dtype=int), tuple(ignored))
        need = _needed(log, cutoff)
        if log.n < need:
            segment_notes.append(f"  - {label} ({log.n} samples, {t[-1] - t[0]:.4g} s) left "
                                 f"out: the filters need at least {need}")
            continue
        logs.append(log)
    notes += segment_notes
    if not logs:
        raise BagError(shown, f"no segment of {topic} long enough for the filters (gaps "
                       f"longer than {rule} split it into {len(starts)})",
                       "record without gaps, or give a longer --max-gap")
    return BagLog(shown, tuple(logs), tuple(notes))


#: Rows moved at once by :func:`gather_in_place`.
GATHER_BLOCK = 65536


def gather_in_place(x: np.ndarray, rows: np.ndarray, block: int = GATHER_BLOCK) -> np.ndarray:
    """``x[rows]`` written over x's own first len(rows) rows, and returned as that view of
    ``x``: a block of rows [i0, i1) at a time, each block ending where no later row is
    read from before it (min(rows[i1:]) >= i1; rows that drop some of x's and move a few
    locally, as a bag's repeated or swapped messages do, have such ends everywhere), so
    that a block never overwrites what a later one reads. Memory: one block beyond x
    (the whole x[rows] when ``rows`` reorders x throughout)."""
    n = len(rows)
    if n == 0:
        return x[:0]
    later = np.minimum.accumulate(rows[::-1])[::-1]  # later[i] = min(rows[i:])
    ends = np.append(np.flatnonzero(later >= np.arange(n))[1:], n)  # safe block ends
    i0 = 0
    while i0 < n:
        i1 = int(ends[min(int(np.searchsorted(ends, i0 + block)), len(ends) - 1)])
        x[i0:i1] = x[rows[i0:i1]]
        i0 = i1
    return x[:n]


def nominal_interval(t: np.ndarray) -> float:
    """The recording's sample interval [s] from its sample times ``t`` (sorted, at least
    two): each sample is put on the grid t[0] + k h (k = round((t - t[0]) / h)) and h is
    the least-squares slope of t over k, over the first 32, 64, ... samples in turn, from
    the median interval; unlike that median, it does not move with the jitter, and a
    missed message (k skips one) does not bias it."""
    h = float(np.median(np.diff(t)))
    m = 16
    while m < len(t):
        m = min(2 * m, len(t))
        k = np.rint((t[:m] - t[0]) / h)
        if np.ptp(k) == 0:
            break
        h = float(np.polyfit(k, t[:m], 1)[0])
    return h


def _needed(log: Log, cutoff: float | None) -> int:
    """The fewest samples :func:`~ctcgen.commands.logs.estimate` accepts for ``log``:
    2 trim + 2 (its trim, at ``cutoff`` or the cut-off it would pick for this log)."""
    if log.n < 2 * (SAVGOL_ORDER + 2):
        return 2 * (SAVGOL_ORDER + 2)
    rate = 1.0 / float(np.median(np.diff(log.t)))
    fc = automatic_cutoff(log, rate)[0] if cutoff is None else float(cutoff)
    if not 0.0 < fc < 0.5 * rate:
        return 0  # estimate reports the cut-off itself
    return 2 * filter_span(rate, fc)[1] + 2

__all__ = ["BAG_SUFFIXES", "DEFAULT_TOPIC", "GAP_INTERVALS", "JOINT_STATE", "TIME_SOURCES",
           "BagError", "BagLog", "EffortConvention", "is_bag", "nominal_interval", "read_bag",
           "read_logs"]
