"""``ctcgen identify --data BAG``: ROS bags of sensor_msgs/JointState -> the same logs
as the CSV path -> the same identification.

The bags are written with the rosbags writer (rosbag2 with the sqlite3 and the MCAP
storage, and ROS 1), the way a ROS system records them: a "true" arm3 (masses x0.8 /
x1.2, COMs moved by about 1 cm, friction and armature the description lacks) moves
along a multi-sine trajectory; each message holds q and the true robot's effort at its
header stamp (its inverse dynamics there, through CasADi: no build), the joints in a
shuffled order with a gripper joint the description lacks, and the recording has what
real ones have: messages from another publisher on the topic, unstamped messages,
repeated and out-of-order stamps, and, in the jittered bag, stamps off the grid by up
to 30 % of the interval, missed messages and a gap of 0.3 s.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands.bags import BagError, read_bag
from ctcgen.commands.identify import _base_regressor
from ctcgen.commands.logs import read_log, write_log
from ctcgen.core.errors import DescriptionError
from ctcgen.model.recursive import RecursiveFormulation

from helpers import ROOT, require, true_robot, without_friction

require("rosbags")
require("scipy")
require("cvxpy")

RATE = 1000.0  # Hz
DURATION = 8.0  # s
START = 1_766_000_000 * 10**9  # ns: the header stamp of the first sample (2025)
EXTRA = "gripper_finger"  # a joint the description lacks


class Run:
    """The true arm3 along a multi-sine: q(t) and its effort u(t) at any times."""

    def __init__(self) -> None:
        given = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
        self.desc = without_friction(given)
        form = RecursiveFormulation.of(true_robot(given))
        self.pi_b_true = form.base_parameters().to_base(form.parameters())
        self.regressor = _base_regressor(form)
        rng = np.random.default_rng(3)
        self.w = 2 * np.pi * 0.25 * np.arange(1, 6)
        self.coef = []
        for j in self.desc.actuated:
            lo, hi = (j.lower, j.upper) if np.isfinite(j.lower) else (-1.5, 1.5)
            a, b = rng.normal(0, 1, 5) / np.arange(1, 6), rng.normal(0, 1, 5) / np.arange(1, 6)
            scale = 0.2 * (hi - lo) / np.sum(np.hypot(a, b))
            self.coef.append((0.5 * (lo + hi), scale * a, scale * b))

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q and u (N, nq) at the times t (N,)."""
        s, c = np.sin(np.outer(t, self.w)), np.cos(np.outer(t, self.w))
        w = self.w
        q = np.column_stack([m + s @ a + c @ b for m, a, b in self.coef])
        qd = np.column_stack([c @ (a * w) - s @ (b * w) for _, a, b in self.coef])
        qdd = np.column_stack([-(s @ (a * w * w) + c @ (b * w * w)) for _, a, b in self.coef])
        u = np.einsum("njb,b->nj", self.regressor(q, qd, qdd), self.pi_b_true)
        return q, u


@dataclasses.dataclass
class Message:
    receive: int  # ns
    stamp: int  # ns, 0: not stamped
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def messages(run: Run, stamps_ns: np.ndarray, *, velocity: bool, rng: np.random.Generator,
             factor: np.ndarray | None = None) -> list[Message]:
    """One JointState per stamp (shuffled joint order, the gripper joint added), in
    receive order, with the clutter of a real recording: every 500th message also comes
    from another publisher (the gripper alone) and unstamped (zero) garbage; every 700th
    stamp repeated, every 600th again with a NaN effort; every 900th pair swapped (stamps
    out of order in the bag)."""
    t = (stamps_ns - START).astype(float) * 1e-9
    q, u = run.at(t)
    if factor is not None:
        u = u / factor
    names = list(run.desc.joint_names)
    out: list[Message] = []
    for k, ns in enumerate(stamps_ns):
        order = rng.permutation(len(names) + 1)
        names_k = [*names, EXTRA]
        pos = np.append(q[k], 0.01 * k)
        eff = np.append(u[k], 0.5)
        m = Message(int(ns) + 200_000, int(ns), [names_k[i] for i in order], pos[order],
                    (np.append(q[k] * 0, 0.0)[order] if velocity else np.zeros(0)), eff[order])
        out.append(m)
        if k % 500 == 250:
            out.append(Message(m.receive + 1000, m.stamp, [EXTRA], np.array([0.3]),
                               np.zeros(0), np.array([0.1])))
            out.append(Message(m.receive + 2000, 0, list(m.names), m.position + 1.0,
                               m.velocity, m.effort + 5.0))
        if k % 700 == 350:
            out.append(dataclasses.replace(m, receive=m.receive + 3000))
        if k % 600 == 300:  # a driver's NaN effort (at a stamp already taken)
            out.append(dataclasses.replace(m, receive=m.receive + 4000,
                                           effort=np.where(order == 0, np.nan, m.effort)))
    for k in range(100, len(out) - 1, 900):  # the header stamps of two messages swapped
        a, b = out[k], out[k + 1]
        if a.stamp and b.stamp and len(a.names) == len(b.names):
            out[k] = dataclasses.replace(b, receive=a.receive)
            out[k + 1] = dataclasses.replace(a, receive=b.receive)
    return out


def write_bag(path: Path, kind: str, msgs: list[Message], topic: str = "/joint_states") -> Path:
    """Write ``msgs`` as a bag: kind "sqlite3" or "mcap" (rosbag2 folder; the file
    inside is returned for "mcap-file"), or "ros1"."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    twist = store.types["geometry_msgs/msg/Twist"]
    vec = store.types["geometry_msgs/msg/Vector3"]
    msgtype = "sensor_msgs/msg/JointState"

    def serialise(m: Message, seq: int) -> bytes:
        header = Header(seq=seq, stamp=Time(sec=m.stamp // 10**9, nanosec=m.stamp % 10**9),
                        frame_id="") if ros1 else \
            Header(stamp=Time(sec=m.stamp // 10**9, nanosec=m.stamp % 10**9), frame_id="")
        js = JointState(header=header, name=m.names, position=np.asarray(m.position, float),
                        velocity=np.asarray(m.velocity, float),
                        effort=np.asarray(m.effort, float))
        return store.serialize_ros1(js, msgtype) if ros1 else store.serialize_cdr(js, msgtype)

    def serialise_twist() -> bytes:
        tw = twist(linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
        return store.serialize_ros1(tw, "geometry_msgs/msg/Twist") if ros1 else \
            store.serialize_cdr(tw, "geometry_msgs/msg/Twist")

    if ros1:
        path = path.with_suffix(".bag")
        with Writer1(path) as w:
            c = w.add_connection(topic, msgtype, typestore=store)
            c2 = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=store)
            w.write(c2, msgs[0].receive, serialise_twist())
            for i, m in enumerate(msgs):
                w.write(c, m.receive, serialise(m, i))
        return path
    plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        c = w.add_connection(topic, msgtype, typestore=store)
        c2 = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=store)
        w.write(c2, msgs[0].receive, serialise_twist())
        for i, m in enumerate(msgs):
            w.write(c, m.receive, serialise(m, i))
    if kind == "mcap-file":
        return next(path.glob("*.mcap"))
    return path


@pytest.fixture(scope="module")
def run() -> Run:
    return Run()


def uniform_stamps() -> np.ndarray:
    return START + np.arange(int(DURATION * RATE)) * int(1e9 / RATE)


def jittered_stamps(rng: np.random.Generator) -> np.ndarray:
    """Stamps off the 1 ms grid by up to +-0.1 ms (a driver that is not real-time),
    every 97th message missed (and two in a row at every 389th), and no message for
    0.3 s from t = 4 s."""
    k = np.arange(int(DURATION * RATE))
    t = k / RATE + rng.uniform(-0.1, 0.1, len(k)) / RATE
    keep = (k % 97 != 5) & (k % 389 != 7) & (k % 389 != 8) & ~((t > 4.0) & (t < 4.3))
    return START + np.round(t[keep] * 1e9).astype(np.int64)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("bags")


@pytest.fixture(scope="module")
def clean(run: Run, folder: Path) -> dict[str, Path]:
    """The uniform run as the CSV a user would write and as bags of each storage."""
    stamps = uniform_stamps()
    msgs = messages(run, stamps, velocity=True, rng=np.random.default_rng(0))
    t = (stamps - START).astype(float) * 1e-9
    q, u = run.at(t)
    csv = folder / "clean.csv"
    write_log(csv, run.desc.joint_names, t, q, u)
    out = {"csv": csv}
    for kind in ("sqlite3", "mcap", "ros1"):
        out[kind] = write_bag(folder / f"clean_{kind}", kind, msgs)
    return out


@pytest.fixture(scope="module")
def jittered(run: Run, folder: Path) -> dict[str, Path]:
    stamps = jittered_stamps(np.random.default_rng(1))
    msgs = messages(run, stamps, velocity=False, rng=np.random.default_rng(2))
    return {kind: write_bag(folder / f"jitter_{kind}", kind, msgs)
            for kind in ("sqlite3", "mcap-file", "ros1")}


# ------------------------------------------------------------------ reading


def test_a_clean_bag_reads_as_the_csv_log_of_the_same_samples(run: Run, clean: dict[str, Path]
                                                               ) -> None:
    csv = read_log(clean["csv"], run.desc)
    for kind in ("sqlite3", "mcap", "ros1"):
        bag = read_bag(clean[kind], run.desc)
        assert len(bag.logs) == 1, bag.notes
        log = bag.logs[0]
        # the same values, bit for bit: shuffled names mapped back, clutter dropped
        assert np.array_equal(log.q, csv.q) and np.array_equal(log.u, csv.u), kind
        assert np.allclose(log.t, csv.t, rtol=0, atol=1e-12)
        assert log.qd is None and log.qdd is None
        assert f"joint {EXTRA} (not in the description)" in log.ignored
        text = "\n".join(bag.notes)
        n = len(uniform_stamps())
        assert f"not in the description (ignored): {EXTRA}" in text
        assert f"{n // 500} messages without the robot's joints skipped" in text
        assert f"{n // 500} messages without a header stamp (zero) dropped" in text
        assert f"{n // 700} messages repeat the stamp" in text
        assert f"{n // 600} messages with a value that is not finite dropped" in text
        assert "out of order" in text and "sorted by time" in text
        assert "resampled" not in text and "gap" not in text


def test_every_storage_gives_the_same_log(run: Run, jittered: dict[str, Path]) -> None:
    logs = [read_bag(jittered[k], run.desc).logs for k in ("sqlite3", "mcap-file", "ros1")]
    for other in logs[1:]:
        assert len(other) == len(logs[0]) == 2
        for a, b in zip(logs[0], other):
            assert np.array_equal(a.t, b.t) and np.array_equal(a.q, b.q)
            assert np.array_equal(a.u, b.u) and np.array_equal(a.lines, b.lines)


def test_jitter_is_resampled_and_a_long_gap_splits_the_log(run: Run, jittered: dict[str, Path]
                                                           ) -> None:
    bag = read_bag(jittered["mcap-file"], run.desc)
    text = "\n".join(bag.notes)
    assert "1 gap longer than 4 ms = 4 sample intervals" in text
    assert "split into 2 segments" in text
    assert text.count("resampled onto a uniform 1 ms grid by linear interpolation") == 2
    first, second = bag.logs
    assert first.t[-1] < 4.0 < 4.3 < second.t[0]  # nothing interpolated across the gap
    for log in bag.logs:
        dt = np.diff(log.t)
        assert np.allclose(dt, dt[0], rtol=1e-9)
        # linear interpolation of the run between stamps at most 1.3 ms apart (two missed
        # messages): the error is below max|qdd| h^2 / 8, h = 3.6 ms
        q, _ = run.at(log.t)
        assert np.max(np.abs(log.q - q)) < 2e-4
    # a gap bound of 1 s interpolates across it: one segment
    assert len(read_bag(jittered["mcap-file"], run.desc, max_gap=1.0).logs) == 1


def test_receive_time_is_an_option(run: Run, clean: dict[str, Path]) -> None:
    bag = read_bag(clean["mcap"], run.desc, time="receive")
    assert "receive times" in bag.notes[0]
    # receive times are the stamps + 0.2 ms and the clutter's own times
    log = bag.logs[0]
    assert log.n > 0.99 * len(uniform_stamps())


# ------------------------------------------------------------------ identification


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-3 * np.max(np.abs(b)))


def prediction_error(run: Run, pi_b: np.ndarray) -> float:
    """RMS of the effort predicted with ``pi_b`` along the run (every 5 ms, exact q, qd,
    qdd) against the true effort, relative to the true effort's RMS (all joints)."""
    t = np.arange(0.0, DURATION, 0.005)
    s, c = np.sin(np.outer(t, run.w)), np.cos(np.outer(t, run.w))
    w = run.w
    q = np.column_stack([m + s @ a + c @ b for m, a, b in run.coef])
    qd = np.column_stack([c @ (a * w) - s @ (b * w) for _, a, b in run.coef])
    qdd = np.column_stack([-(s @ (a * w * w) + c @ (b * w * w)) for _, a, b in run.coef])
    Y = run.regressor(q, qd, qdd)
    u = np.einsum("njb,b->nj", Y, run.pi_b_true)
    return float(np.sqrt(np.mean((np.einsum("njb,b->nj", Y, pi_b) - u) ** 2)
                         / np.mean(u ** 2)))


@pytest.mark.slow
def test_a_bag_identifies_as_its_csv_does(run: Run, clean: dict[str, Path]) -> None:
    csv = ctcgen.identify(run.desc, [clean["csv"]], consistent=False)
    bag = ctcgen.identify(run.desc, [clean["mcap"]], consistent=False)
    assert np.max(relative(bag.pi_b, csv.pi_b)) < 1e-9
    assert prediction_error(run, bag.pi_b) < 1e-2
    report = bag.report()
    assert "topic /joint_states (sensor_msgs/msg/JointState)" in report
    assert "effort: u as logged" in report
    assert f"joint {EXTRA} (not in the description)" in report


@pytest.mark.slow
def test_a_jittered_bag_with_gaps_identifies_the_true_robot(run: Run, clean: dict[str, Path],
                                                            jittered: dict[str, Path]) -> None:
    """The jittered bag (resampled, split at its gap) against the CSV of the uniform
    run: the filters' own error on this (not optimised) trajectory dominates both."""
    csv = ctcgen.identify(run.desc, [clean["csv"]])
    bag = ctcgen.identify(run.desc, [jittered["sqlite3"]])
    assert len(bag.logs) == 2 and bag.description is not None
    err_csv = relative(csv.pi_b, run.pi_b_true)
    err_bag = relative(bag.pi_b, run.pi_b_true)
    pred_csv, pred_bag = prediction_error(run, csv.pi_b), prediction_error(run, bag.pi_b)
    print(f"pi_b relative error median/max: CSV (uniform) {np.median(err_csv):.3g}/"
          f"{err_csv.max():.3g}, bag (jitter, gaps) {np.median(err_bag):.3g}/"
          f"{err_bag.max():.3g}; effort prediction error: CSV {pred_csv:.3g}, bag "
          f"{pred_bag:.3g}; condition number: CSV {csv.cond:.3g}, bag {bag.cond:.3g}")
    assert pred_bag < 1e-2 and pred_bag < 3 * pred_csv
    assert np.median(err_bag) < 3 * np.median(err_csv)


# ------------------------------------------------------------------ effort convention


@pytest.mark.slow
def test_current_and_motor_side_effort_are_converted(run: Run, folder: Path,
                                                     clean: dict[str, Path]) -> None:
    """A driver that logs the motor current of yaw (torque constant 0.05 N m/A, gear
    100, opposite sign) and shoulder's motor torque (gear 50), every value in mN m or
    mN: the overlay and --effort-scale 1000 give back the clean bag's fit."""
    from ctcgen.cli import main

    factor = np.array([-0.05 * 100, 50.0, 1.0]) * 1e-3
    stamps = uniform_stamps()
    msgs = messages(run, stamps, velocity=False, rng=np.random.default_rng(0), factor=factor)
    bag = write_bag(folder / "current", "mcap", msgs)
    overlay = folder / "driver.yaml"
    overlay.write_text("joints:\n"
                       "  yaw:\n"
                       "    logged_effort: {scale: 0.05, gear_ratio: 100, sign: -1}\n"
                       "  shoulder:\n"
                       "    logged_effort: {gear_ratio: 50}\n")
    report = folder / "current.md"
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--overlay", str(overlay),
                 "--data", str(bag), "--effort-scale", "1e-3",
                 "-o", str(folder / "current.yaml"), "--report", str(report), "-q"])
    assert code == 0
    text = report.read_text()
    assert ("- effort: u = factor x the logged effort, per joint: yaw -0.005 = 0.001 "
            "(--effort-scale) x 0.05 (scale) x 100 (gear ratio) x -1 (sign); shoulder 0.05 = "
            "0.001 (--effort-scale) x 50 (gear ratio); extend 0.001 (--effort-scale) "
            "(logged_effort from driver.yaml)\n") in text
    converted = ctcgen.identify(run.desc, [bag], consistent=False, effort_scale=1e-3,
                                logged_effort=ctcgen.description.overlay.logged_effort(
                                    overlay, run.desc.joint_names))
    plain = ctcgen.identify(run.desc, [clean["mcap"]], consistent=False)
    assert np.max(relative(converted.pi_b, plain.pi_b)) < 1e-9


def test_bad_logged_effort_is_reported_at_its_place(folder: Path) -> None:
    overlay = folder / "bad_driver.yaml"
    overlay.write_text("joints:\n"
                       "  shoulder:\n"
                       "    logged_effort: {gear_ratio: 0, sign: 2, scal: 1}\n")
    with pytest.raises(DescriptionError) as info:
        ctcgen.load_description(ROOT / "examples" / "arm3.yaml", overlay=overlay)
    lines = str(info.value).splitlines()
    assert lines == [
        f"{overlay}:3:33: joints.shoulder.logged_effort.gear_ratio: must be > 0, got 0; "
        "write a value > 0",
        f"{overlay}:3:42: joints.shoulder.logged_effort.sign: must be 1 or -1, got 2; write "
        "sign: -1 for a driver whose positive effort turns the joint the negative way, else "
        "leave it out",
        f"{overlay}:3:45: joints.shoulder.logged_effort.scal: unknown key; did you mean "
        "'scale'?"]


# ------------------------------------------------------------------ bad bags


def one_line(exc: pytest.ExceptionInfo[BagError]) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_bad_bags_get_one_line_naming_file_and_fix(run: Run, folder: Path,
                                                   clean: dict[str, Path]) -> None:
    bag = clean["sqlite3"]
    with pytest.raises(BagError) as info:
        read_bag(bag, run.desc, topic="/joint_state")
    assert one_line(info) == (
        f"{bag}: no topic /joint_state in the bag; its topics: /cmd_vel "
        "(geometry_msgs/msg/Twist, 1 messages), /joint_states (sensor_msgs/msg/JointState, "
        f"{len(messages(run, uniform_stamps(), velocity=True, rng=np.random.default_rng(0)))}"
        " messages); give --topic /joint_states")
    with pytest.raises(BagError) as info:
        read_bag(bag, run.desc, topic="/cmd_vel")
    assert one_line(info) == (f"{bag}: topic /cmd_vel holds geometry_msgs/msg/Twist, not "
                              "sensor_msgs/msg/JointState; give --topic /joint_states")
    # a robot joint missing from the messages
    other = dataclasses.replace(run.desc, joints=tuple(
        dataclasses.replace(j, name="elbow") if j.name == "shoulder" else j
        for j in run.desc.joints))
    with pytest.raises(BagError) as info:
        read_bag(bag, other)
    assert one_line(info).startswith(f"{bag}: message 1: no joint elbow in a message of "
                                     "/joint_states that holds ")
    # no effort, all stamps zero, an empty topic
    rng = np.random.default_rng(0)
    base = messages(run, uniform_stamps()[:50], velocity=True, rng=rng)
    cases = {
        "no_effort": ([dataclasses.replace(m, effort=np.zeros(0)) for m in base],
                      "message 1: JointState without effort values (on /joint_states); "
                      "identification needs the joint efforts"),
        "unstamped": ([dataclasses.replace(m, stamp=0) for m in base],
                      "the header stamps of /joint_states are all zero (the publisher does "
                      "not stamp its messages); use --time receive"),
        "empty": ([], "topic /joint_states has no messages; record the robot moving"),
    }
    for name, (msgs, expected) in cases.items():
        path = write_bag(folder / f"bad_{name}", "mcap", msgs) if msgs else \
            _empty_bag(folder / f"bad_{name}")
        with pytest.raises(BagError) as info:
            read_bag(path, run.desc)
        assert one_line(info).startswith(f"{path}: {expected}"), name
    # not a bag, a folder without metadata.yaml
    junk = folder / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(BagError) as info:
        read_bag(junk, run.desc)
    assert one_line(info).startswith(f"{junk}: cannot read the bag (")
    assert one_line(info).endswith("; give a ROS 1 .bag, or a rosbag2 folder, .mcap or .db3")
    empty_dir = folder / "not_a_bag"
    empty_dir.mkdir()
    (empty_dir / "x.mcap").write_bytes(b"")
    with pytest.raises(BagError) as info:
        read_bag(empty_dir, run.desc)
    assert one_line(info) == (f"{empty_dir}: a folder without metadata.yaml; give the folder "
                              "that ros2 bag record wrote, or its .mcap or .db3 file")


def _empty_bag(path: Path) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/joint_states", "sensor_msgs/msg/JointState",
                         typestore=get_typestore(Stores.ROS2_HUMBLE))
    return path


def test_cli_bag_errors_exit_2_and_write_nothing(run: Run, folder: Path,
                                                 clean: dict[str, Path],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from ctcgen.cli import main

    out = folder / "never.yaml"
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data",
                 str(clean["ros1"]), "--topic", "/odom", "-o", str(out)])
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert f"{clean['ros1']}: no topic /odom in the bag; its topics: /cmd_vel" in err
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data",
                 str(clean["csv"]), "--topic", "/odom", "-o", str(out)])
    assert code == 2 and not out.exists()
    assert "--topic applies to bags" in capsys.readouterr().err
    code = main(["identify", str(ROOT / "examples" / "arm3.yaml"), "--data",
                 str(clean["mcap"]), "--max-gap", "0.0005", "--time", "receive", "-o", str(out)])
    assert code == 2 and not out.exists()
    assert (f"{clean['mcap']}: --max-gap 0.0005 s is shorter than the sample interval 0.001 s; "
            "give at least 0.001") in capsys.readouterr().err


# ------------------------------------------------------------------ a simulated run


SIMULATED = """\
robot: {robot}
horizon: 8.0
dt: 0.0001
control_rate: 10000
initial: {{q: [{q0}, {q1}], qd: [{qd0}, {qd1}]}}
reference:
  - joint: shoulder
    fourier: {{period: 4.0, offset: 0.2, a: [1.2, -0.6, 0.4], b: [0.5, 0.3, -0.3]}}
  - joint: elbow
    fourier: {{period: 4.0, offset: -0.4, a: [-0.9, 0.8, 0.5], b: [0.6, -0.4, 0.2]}}
plant:
  links: {{upper: {{mass_scale: 1.2}}, lower: {{mass_scale: 0.8}}}}
  joints: {{shoulder: {{viscous: 0.3, coulomb: 0.1}}, elbow: {{viscous: 0.2, coulomb: 0.15}}}}
"""


def fourier_start(offset: float, a: list[float], b: list[float], period: float
                  ) -> tuple[float, float]:
    wf = 2 * np.pi / period
    return (offset - sum(bl / (wf * (i + 1)) for i, bl in enumerate(b)), sum(a))


@pytest.mark.slow
def test_a_simulated_closed_loop_run_recorded_as_a_bag(built, tmp_path: Path) -> None:
    """The double pendulum's computed-torque loop (ctcgen's C simulator, RK4 at 10 kHz)
    drives a "true" plant (masses x1.2 / x0.8, more friction) along a multi-sine; the
    recorder takes one message per ms with its stamp off the 1 ms grid by up to 0.1 ms
    (the sample nearest a jittered time), misses some, and stops for 0.25 s once. The
    bag identifies the plant as the CSV of the uniform 1 ms samples does."""
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.commands.simulate import build_plant, simulate

    kernel = built("double_pendulum")
    robot = ROOT / "examples" / "double_pendulum.yaml"
    desc = ctcgen.load_description(robot)
    q0, qd0 = fourier_start(0.2, [1.2, -0.6, 0.4], [0.5, 0.3, -0.3], 4.0)
    q1, qd1 = fourier_start(-0.4, [-0.9, 0.8, 0.5], [0.6, -0.4, 0.2], 4.0)
    path = tmp_path / "run.yaml"
    path.write_text(SIMULATED.format(robot=robot, q0=q0, q1=q1, qd0=qd0, qd1=qd1))
    sc = load_scenario(path, desc)
    res = simulate(kernel, sc, description=desc, plant_dir=tmp_path / "plants")
    plant = build_plant(desc, sc, kernel, tmp_path / "plants")
    truth = kernel.base_parameters.to_base(plant.default_params)
    assert not np.any(res.disturbance)
    u = res.u  # what the motors applied: the controller's effort, held over 0.1 ms

    every = 10  # 1 kHz out of 10 kHz
    uniform = np.arange(0, len(res.t), every)
    csv = tmp_path / "run.csv"
    write_log(csv, desc.joint_names, res.t[uniform], res.q[uniform], u[uniform])
    rng = np.random.default_rng(5)
    picked = uniform + rng.integers(-1, 2, len(uniform))  # +-0.1 ms
    picked = picked[(picked >= 0) & (picked < len(res.t))]
    tk = res.t[picked]
    keep = (np.arange(len(picked)) % 53 != 7) & ~((tk > 3.0) & (tk < 3.25))
    picked = picked[keep]
    stamps = START + np.round(res.t[picked] * 1e9).astype(np.int64)
    msgs = []
    for k, (i, ns) in enumerate(zip(picked, stamps)):
        order = rng.permutation(3)
        names = [[*desc.joint_names, EXTRA][j] for j in order]
        msgs.append(Message(int(ns) + 150_000, int(ns), names,
                            np.append(res.q[i], 0.0)[order], np.append(res.qd[i], 0.0)[order],
                            np.append(u[i], 1.0)[order]))
        if k % 800 == 400:  # a repeated message
            msgs.append(dataclasses.replace(msgs[-1], receive=msgs[-1].receive + 500))
    bag = write_bag(tmp_path / "run_ros1", "ros1", msgs)

    from_csv = ctcgen.identify(desc, [csv])
    from_bag = ctcgen.identify(desc, [bag])
    assert len(from_bag.logs) == 2 and from_bag.description is not None
    err_csv = relative(from_csv.pi_b, truth)
    err_bag = relative(from_bag.pi_b, truth)
    print(f"simulated run: pi_b relative error median/max: CSV {np.median(err_csv):.3g}/"
          f"{err_csv.max():.3g}, bag {np.median(err_bag):.3g}/{err_bag.max():.3g}; "
          f"condition number {from_csv.cond:.3g}")
    assert np.median(err_bag) < max(2 * np.median(err_csv), 1e-3)
    assert err_bag.max() < max(2 * err_csv.max(), 1e-2)


def test_segments_too_short_for_the_filters_are_left_out(run: Run,
                                                         jittered: dict[str, Path]) -> None:
    """read_bag's bound on a segment's length is estimate's own: a log of that many
    samples is filtered, three fewer are refused (the rate's last bits may move the
    ceiling of 3 rate / cut-off by one sample); a gap bound that splits the log at every
    missed message leaves only segments too short, which is an error."""
    from ctcgen.commands.bags import _needed
    from ctcgen.commands.logs import Log, estimate

    def log(n: int) -> Log:
        t = np.arange(n) / RATE
        q, u = run.at(t)
        return Log("x", run.desc.joint_names, t, q, None, None, u, np.arange(1, n + 1))

    need = _needed(log(4000), 5.0)
    estimate(log(need), 5.0)
    with pytest.raises(ctcgen.core.errors.LogError):
        estimate(log(need - 3), 5.0)
    # two missed messages in a row split the log: 389-message segments, some shorter
    bag = read_bag(jittered["ros1"], run.desc, max_gap=0.0025, cutoff=20.0)
    text = "\n".join(bag.notes)
    assert "left out: the filters need at least" in text and len(bag.logs) > 10
    assert all(lg.n >= _needed(lg, 20.0) for lg in bag.logs)
    with pytest.raises(BagError) as info:
        read_bag(jittered["ros1"], run.desc, max_gap=0.0015, cutoff=5.0)
    assert one_line(info).startswith(f"{jittered['ros1']}: no segment of /joint_states long "
                                     "enough for the filters (gaps longer than 1.5 ms")


def test_a_bag_validates_as_its_csv_does(run: Run, clean: dict[str, Path]) -> None:
    """--validate reads a bag as --data does: the held-out prediction on the bag of the
    run equals that on its CSV (same samples, same filter), description and identified."""
    r = ctcgen.identify(run.desc, [clean["csv"]], consistent=False,
                        validate=[clean["mcap"], clean["csv"]])
    bag, csv = r.validation
    assert bag.samples == csv.samples
    for field in ("rms_u", "rms_description", "rms"):
        np.testing.assert_allclose(getattr(bag, field), getattr(csv, field), rtol=1e-6,
                                   err_msg=field)
    assert np.all(bag.ratio > 10)
    assert "topic /joint_states (sensor_msgs/msg/JointState)" in r.report()


def test_bulk_decoding_reads_what_rosbags_deserialises(run: Run, clean: dict[str, Path],
                                                       folder: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """The messages of the first message's byte layout are decoded together with numpy
    (bags._decode); every log, note and message number equals, bit for bit, what rosbags'
    per-message deserialisation gives (bags._layout made to find no layout): on the clean
    bags, whose joint order changes from message to message (the two paths mixed), and
    on bags of one fixed order with clutter (other publishers, unstamped and NaN
    messages), in blocks of 500 messages."""
    import ctcgen.commands.bags as bags

    rng = np.random.default_rng(5)
    fixed = []
    for m in messages(run, uniform_stamps()[:3000], velocity=True, rng=rng):
        order = np.argsort(m.names)
        fixed.append(dataclasses.replace(
            m, names=[m.names[i] for i in order], position=m.position[order],
            velocity=m.velocity[order] if len(m.velocity) else m.velocity,
            effort=m.effort[order]))
    paths = [clean["mcap"], clean["ros1"], write_bag(folder / "fixed_mcap", "mcap", fixed),
             write_bag(folder / "fixed_ros1", "ros1", fixed)]
    monkeypatch.setattr(bags, "DECODE_BLOCK", 500)
    decoded = []
    original = bags._decode

    def counting(rows, layout):  # type: ignore[no-untyped-def]
        decoded.append(len(rows))
        return original(rows, layout)
    monkeypatch.setattr(bags, "_decode", counting)
    for path in paths:
        decoded.clear()
        bulk = read_bag(path, run.desc, cutoff=5.0)
        in_bulk = sum(decoded) - 1  # less the template's check
        with monkeypatch.context() as m:
            m.setattr(bags, "_layout", lambda *a: None)
            each = read_bag(path, run.desc, cutoff=5.0)
        assert bulk.notes == each.notes
        assert len(bulk.logs) == len(each.logs)
        for a, b in zip(bulk.logs, each.logs):
            for name in ("t", "q", "u", "lines"):
                assert np.array_equal(getattr(a, name), getattr(b, name)), (path, name)
        share = in_bulk / len(bulk.logs[0].t)
        assert share > (0.9 if "fixed" in path.name else 0.01), (path, share)


def test_a_long_bag_is_read_holding_its_samples_once(run: Run, folder: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """numpy's and Python's allocations (tracemalloc) while reading MCAP bags of 4000 and
    16000 messages of arm3 (the joints in one order, so that the messages are decoded in
    bulk, in blocks of 1024; the clutter of ``messages``: other publishers, unstamped,
    repeated, swapped and NaN messages): 4 times the messages add fewer than 14 doubles
    per added message (measured 11.3, of which the log's own t, q, u and lines are 8). With
    q and u copied at each step (concatenated, put in the bag's order, the finite ones,
    the stamped ones, sorted by time, the repeats dropped) instead of assembled once and
    gathered in place, it was 16.9, and this test failed."""
    import tracemalloc

    from ctcgen.commands import bags

    monkeypatch.setattr(bags, "DECODE_BLOCK", 1024)
    peaks = {}
    for n in (4000, 16000):
        msgs = messages(run, START + np.arange(n) * 1_000_000, velocity=True,
                        rng=np.random.default_rng(1))
        fixed = []
        for m in msgs:  # the publisher's order, the same in every message
            i = np.argsort(m.names)
            fixed.append(dataclasses.replace(
                m, names=[m.names[k] for k in i], position=m.position[i],
                velocity=m.velocity[i] if len(m.velocity) else m.velocity, effort=m.effort[i]))
        path = write_bag(folder / f"long{n}", "mcap", fixed)
        read_bag(path, run.desc)  # imports and caches, not traced
        tracemalloc.start()
        try:
            bag = read_bag(path, run.desc)
            peaks[n] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert [lg.n for lg in bag.logs] == [n]
    per_message = (peaks[16000] - peaks[4000]) / 12000 / 8
    assert per_message < 14, per_message


def test_gather_in_place_is_the_fancy_index() -> None:
    """bags.gather_in_place(x, rows) equals x[rows], bit for bit, and is a view of x: for
    rows that drop some and swap neighbours (a bag's repeats and out-of-order stamps),
    for rows that reverse x (no block end but the last: one block), the identity and
    none; blocks of 64 rows."""
    from ctcgen.commands.bags import gather_in_place

    rng = np.random.default_rng(2)
    x = rng.normal(size=(1000, 3))
    local = np.flatnonzero(rng.uniform(size=1000) > 0.1)
    for k in range(3, len(local) - 1, 37):
        local[k], local[k + 1] = local[k + 1], local[k]
    for rows in (local, np.arange(999, -1, -1), np.arange(1000), np.zeros(0, dtype=np.int64)):
        y = x.copy()
        out = gather_in_place(y, rows, block=64)
        assert np.shares_memory(out, y) or len(rows) == 0
        np.testing.assert_array_equal(out, x[rows])
