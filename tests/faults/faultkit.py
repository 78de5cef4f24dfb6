"""Helpers of the fault catalogue's tests (inputs are made by the tests, never committed)."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"
HOKUYO = DATA / "ccny-hokuyo"


def clf_lines(path: Path) -> list[str]:
    return path.read_text(encoding="latin-1").splitlines()


def flaser_index(lines: list[str], k: int = 0) -> int:
    """Index of the k-th FLASER line."""
    return [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][k]


def write_lines(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    return path


def write_ros1_bag(path: Path, n: int = 5, beams: int = 30) -> Path:
    """A small ROS 1 bag of LaserScan messages, written with rosbags."""
    import numpy as np
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    LaserScan = ts.types["sensor_msgs/msg/LaserScan"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    with Writer(path) as w:
        conn = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        for k in range(n):
            msg = LaserScan(
                Header(k, Time(100 + k, 0), "laser"),
                -1.0,
                1.0,
                2.0 / (beams - 1),
                0.0,
                0.1,
                0.1,
                10.0,
                np.full(beams, 2.0 + 0.01 * k, dtype=np.float32),
                np.zeros(0, dtype=np.float32),
            )
            w.write(conn, (100 + k) * 1_000_000_000, ts.serialize_ros1(msg, "sensor_msgs/msg/LaserScan"))
    return path


def fail_at_message(streams, n: int, action):
    """``streams`` (navscope.foxglove.export.streams) wrapped so that ``action()`` runs when the export makes
    its ``n``-th message (a kill, a full disk), as the export's own loop meets it."""
    count = [0]

    def counted(build):
        def message(k):
            count[0] += 1
            if count[0] == n:
                action()
            return build(k)

        return message

    def wrapped(scene):
        out = streams(scene)
        for s in out:
            s.build = counted(s.build)
        return out

    return wrapped
