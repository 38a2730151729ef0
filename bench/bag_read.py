"""Reading JointState bags (issue 25, section 3): messages per second, rosbags'
per-message deserialisation against the bulk decoder (``bags._collect(bulk=True)``).

    python bench/bag_read.py [--messages 200000] [--joints 7] [--storages mcap sqlite3 ros1]
                             [--work DIR]

Writes, per storage, a bag of one /joint_states topic (rosbags' Writer, messages
serialised by rosbags: 7 joints in a fixed order plus a gripper joint the description
lacks, position, velocity and effort, 1 kHz header stamps), then reads it with
``ctcgen.commands.bags.read_bag`` twice, the general path (every message deserialised by
rosbags) and the bulk path (the messages of the first message's byte layout decoded
together by numpy), checks that both give the same logs bit for bit, and prints the
wall time and messages per second of each.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def write(path: Path, kind: str, n: int, names: list[str]) -> Path:
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    msgtype = "sensor_msgs/msg/JointState"
    start = 1_700_000_000 * 10 ** 9
    t = np.arange(n) * 1e-3
    m = len(names)
    w = 2 * np.pi * 0.25 * np.arange(1, m + 1)
    q = 0.5 * np.sin(np.outer(t, w) / m)
    u = 3.0 * np.cos(np.outer(t, w) / m)

    def serialise(k: int) -> bytes:
        ns = start + k * 1_000_000
        stamp = Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)
        header = Header(seq=k, stamp=stamp, frame_id="") if ros1 else \
            Header(stamp=stamp, frame_id="")
        js = JointState(header=header, name=names, position=q[k], velocity=0.1 * q[k],
                        effort=u[k])
        return store.serialize_ros1(js, msgtype) if ros1 else store.serialize_cdr(js, msgtype)

    if ros1:
        path = path.with_suffix(".bag")
        with Writer1(path) as wr:
            c = wr.add_connection("/joint_states", msgtype, typestore=store)
            for k in range(n):
                wr.write(c, start + k * 1_000_000 + 200_000, serialise(k))
        return path
    plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
    with Writer2(path, version=9, storage_plugin=plugin) as wr:
        c = wr.add_connection("/joint_states", msgtype, typestore=store)
        for k in range(n):
            wr.write(c, start + k * 1_000_000 + 200_000, serialise(k))
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--joints", type=int, default=7)
    ap.add_argument("--storages", nargs="+", default=["mcap", "sqlite3", "ros1"])
    ap.add_argument("--work", type=Path)
    args = ap.parse_args()
    import dataclasses

    import ctcgen.commands.bags as bags
    from ctcgen.description.robot import RobotDescription  # noqa: F401

    sys.path.insert(0, str(ROOT / "tests"))
    work = args.work or Path(tempfile.mkdtemp(prefix="ctcgen-bench-bag-"))
    work.mkdir(parents=True, exist_ok=True)

    class Desc:  # read_bag needs the joint names and the robot's name only here
        name = "bench"
        joint_names = tuple(f"j{i}" for i in range(args.joints))
    names = [*Desc.joint_names, "gripper"]
    print(f"{args.messages} JointState messages, {args.joints} joints (+1 not in the "
          f"description)")
    general = bags._collect
    for kind in args.storages:
        start = time.perf_counter()
        path = write(work / f"bag_{kind}", kind, args.messages, names)
        written = time.perf_counter() - start
        times: dict[bool, float] = {}
        raws: dict[bool, object] = {}
        for bulk in (False, True):
            def collect(*a, _bulk=bulk, _raws=raws, **k):  # type: ignore[no-untyped-def]
                out = general(*a, bulk=_bulk, **k)
                _raws[_bulk] = out
                return out
            bags._collect = collect
            start = time.perf_counter()
            bags.read_bag(path, Desc, cutoff=5.0)  # type: ignore[arg-type]
            times[bulk] = time.perf_counter() - start
        bags._collect = general
        same = all(np.array_equal(getattr(raws[True], f.name), getattr(raws[False], f.name))
                   for f in dataclasses.fields(raws[True]) if isinstance(
                       getattr(raws[True], f.name), np.ndarray))
        print(f"{kind:8s}: written in {written:.1f} s; read: per message "
              f"{times[False]:.2f} s ({args.messages / times[False]:,.0f} messages/s), "
              f"bulk {times[True]:.2f} s ({args.messages / times[True]:,.0f} messages/s), "
              f"x {times[False] / times[True]:.1f}; same values: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
