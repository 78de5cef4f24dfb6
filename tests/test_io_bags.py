"""ROS 1 and ROS 2 bags: the real Hokuyo bag (broken index records), topics by type, writer round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navscope.errors import InputError
from navscope.io import convert, detect_format, load, save
from navscope.io.synthetic import synthetic_dataset

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
HOKUYO = DATA / "ccny-hokuyo" / "hokuyo-demo.bag"
needs_hokuyo = pytest.mark.skipif(not HOKUYO.exists(), reason=f"real data not available: {HOKUYO} is absent")


@needs_hokuyo
def test_hokuyo_bag_all_scans_despite_broken_index():
    ds = load(HOKUYO)
    assert ds.meta["format"] == "ros1"
    assert len(ds.scans) == 360 and ds.scans.n_beams == 681
    assert ds.scans.angle_min == pytest.approx(-2.0862, abs=1e-4)
    assert ds.scans.angle_increment == pytest.approx(0.006136, abs=1e-6)
    assert ds.scans.range_min == pytest.approx(0.02) and ds.scans.range_max == pytest.approx(5.6)
    assert ds.scans.frame_id == "/laser"
    assert ds.scans.t[-1] - ds.scans.t[0] == pytest.approx(35.8, abs=0.2)
    assert ds.odom is None and ds.ground_truth is None
    # what happened is said exactly
    assert ds.meta["bag"]["reader"].startswith("record walk (rosbags failed")
    assert any("index records have a wrong data_len" in w for w in ds.meta["warnings"])
    # the same values as rosbags' own ROS 1 deserializer gives for these messages
    from rosbags.typesys import Stores, get_typestore

    from navscope.io.rosbag import walk_ros1_bag

    conns, msgs, _ = walk_ros1_bag(HOKUYO)
    ts = get_typestore(Stores.ROS1_NOETIC)
    for k in (0, 179, 359):
        m = ts.deserialize_ros1(msgs[k][3], "sensor_msgs/msg/LaserScan")
        np.testing.assert_array_equal(ds.scans.ranges[k], m.ranges.astype(float))
        assert ds.scans.t[k] == pytest.approx(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, abs=1e-9)


@needs_hokuyo
def test_truncated_ros1_bag_reads_what_it_can_and_says_what_not(tmp_path):
    cut = tmp_path / "cut.bag"
    data = HOKUYO.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.7)])
    ds = load(cut)
    assert 0 < len(ds.scans) < 360
    assert any("runs past the file" in w for w in ds.meta["warnings"])


def _ros1_bag(path: Path, with_laser: bool = True) -> Path:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    with Writer(path) as w:
        c_scan = w.add_connection("/base_scan", "sensor_msgs/msg/LaserScan", typestore=ts) if with_laser else None
        c_odom = w.add_connection("/wheel/odometry", "nav_msgs/msg/Odometry", typestore=ts)
        c_gt = w.add_connection("/base_pose_ground_truth", "nav_msgs/msg/Odometry", typestore=ts)
        c_imu = w.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=ts)
        c_str = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        P, Q, V = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
        for k in range(6):
            stamp = Time(sec=50 + k, nanosec=250_000_000)
            ns = (50 + k) * 10**9 + 250_000_000
            h = Header(seq=k, stamp=stamp, frame_id="base_laser")
            if c_scan is not None:
                scan = T["sensor_msgs/msg/LaserScan"](
                    header=h,
                    angle_min=-1.0,
                    angle_max=1.0,
                    angle_increment=0.5,
                    time_increment=0.0,
                    scan_time=0.1,
                    range_min=0.1,
                    range_max=4.0,
                    ranges=np.array([1.0, 2.0, 3.0, 4.0, k + 0.5], dtype=np.float32),
                    intensities=np.array([], dtype=np.float32),
                )
                w.write(c_scan, ns, ts.serialize_ros1(scan, "sensor_msgs/msg/LaserScan"))
            for conn, x in ((c_odom, k * 0.1), (c_gt, k * 0.2)):
                pose = T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](
                        position=P(x=x, y=0.0, z=0.0),
                        orientation=Q(x=0.0, y=0.0, z=np.sin(0.05 * k), w=np.cos(0.05 * k)),
                    ),
                    covariance=np.zeros(36),
                )
                tw = T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=V(x=1.0, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=0.1)),
                    covariance=np.zeros(36),
                )
                od = T["nav_msgs/msg/Odometry"](
                    header=Header(seq=k, stamp=stamp, frame_id="odom"), child_frame_id="base", pose=pose, twist=tw
                )
                w.write(conn, ns, ts.serialize_ros1(od, "nav_msgs/msg/Odometry"))
            imu = T["sensor_msgs/msg/Imu"](
                header=Header(seq=k, stamp=stamp, frame_id="imu"),
                orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.zeros(9),
                angular_velocity=V(x=0.0, y=0.0, z=0.01 * k),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=V(x=0.0, y=0.0, z=9.8),
                linear_acceleration_covariance=np.zeros(9),
            )
            w.write(c_imu, ns, ts.serialize_ros1(imu, "sensor_msgs/msg/Imu"))
            w.write(c_str, ns, ts.serialize_ros1(T["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    return path


def test_ros1_bag_topics_by_type_and_override(tmp_path):
    p = _ros1_bag(tmp_path / "sim.bag")
    assert detect_format(p) == "ros1"
    ds = load(p)
    assert ds.meta["bag"]["reader"] == "rosbags"
    assert len(ds.scans) == 6 and ds.scans.n_beams == 5
    np.testing.assert_allclose(ds.scans.t, 50.25 + np.arange(6))
    np.testing.assert_array_equal(ds.scans.ranges[:, 4], np.arange(6) + 0.5)
    assert not ds.scans.valid_mask()[0, 3]  # 4.0 = range_max: no return
    np.testing.assert_allclose(ds.odom.poses[:, 0], 0.1 * np.arange(6))
    np.testing.assert_allclose(ds.odom.poses[:, 2], 0.1 * np.arange(6))
    np.testing.assert_allclose(ds.odom.extra["vx"], 1.0)
    np.testing.assert_allclose(ds.ground_truth.poses[:, 0], 0.2 * np.arange(6))
    np.testing.assert_allclose(ds.imu.gyro[:, 2], 0.01 * np.arange(6))
    assert ds.meta["unused_topics"] == ["/chatter"]
    ds2 = load(p, topics={"scans": "/base_scan", "odom": "/base_pose_ground_truth"})
    np.testing.assert_allclose(ds2.odom.poses[:, 0], 0.2 * np.arange(6))
    with pytest.raises(InputError, match="'/chatter' is std_msgs/msg/String|no topic '/chatter'"):
        load(p, topics={"scans": "/chatter"})


def test_bag_without_laser_topic(tmp_path):
    p = _ros1_bag(tmp_path / "nolaser.bag", with_laser=False)
    with pytest.raises(
        InputError,
        match=r"nolaser\.bag: no sensor_msgs/LaserScan topic in this bag \(topics: .*/wheel/odometry \(nav_msgs/msg/Odometry\)",
    ):
        load(p)
    ds = load(p, lenient=True)  # odometry and IMU still read; the missing laser is said
    assert ds.scans is None and len(ds.odom) == 6
    assert any("no LaserScan topic" in w for w in ds.meta["warnings"])
    assert load(p, topics={"odom": "/wheel/odometry"}).scans is None  # asked for odometry only: no error
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    only = tmp_path / "chatter.bag"
    with Writer(only) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        w.write(c, 1, ts.serialize_ros1(ts.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    with pytest.raises(
        InputError,
        match=r"chatter\.bag: no LaserScan, Odometry, Imu or JointState topic .*/chatter \(std_msgs/msg/String\)",
    ):
        load(only)


def test_ros2_bag_writer_round_trip_and_convert(tmp_path):
    ds = synthetic_dataset(40, 90, seed=7)
    out = save(ds, tmp_path / "bag2")
    assert out.is_dir() and (out / "metadata.yaml").exists()
    assert detect_format(out) == "ros2"
    back = load(out)
    assert back.meta["format"] == "ros2"
    np.testing.assert_array_equal(back.scans.ranges, ds.scans.ranges.astype(np.float32).astype(float))
    assert back.scans.angle_increment == ds.scans.angle_increment
    np.testing.assert_allclose(back.ground_truth.poses, ds.ground_truth.poses, atol=1e-12)
    np.testing.assert_allclose(back.ground_truth.extra["slip"], ds.ground_truth.extra["slip"])
    np.testing.assert_array_equal(back.imu.accel, ds.imu.accel)
    assert [e.to_dict() for e in back.events] == [e.to_dict() for e in ds.events]
    assert back.meta["world"] == ds.meta["world"]
    # rosbags reads the bag it wrote, with standard types
    from rosbags.rosbag2 import Reader

    with Reader(out) as r:
        assert {c.topic: c.msgtype for c in r.connections}["/scan"] == "sensor_msgs/msg/LaserScan"
        assert sum(c.msgcount for c in r.connections) == sum(len(s) for s in ds.streams().values())
    # bag -> MCAP -> same streams
    m = convert(out, tmp_path / "from_bag.mcap")
    again = load(m)
    np.testing.assert_array_equal(again.scans.ranges, back.scans.ranges)
    assert [e.kind for e in again.events] == [e.kind for e in ds.events]
    with pytest.raises(InputError, match="exists already"):
        save(ds, out)


@needs_hokuyo
def test_hokuyo_converts_to_mcap_and_carmen(tmp_path):
    m = convert(HOKUYO, tmp_path / "h.mcap")
    a = load(m)
    assert len(a.scans) == 360 and a.scans.n_beams == 681
    c = convert(HOKUYO, tmp_path / "h.clf")
    b = load(c)
    assert len(b.scans) == 360 and b.scans.n_beams == 681
    assert b.scans.angle_min == pytest.approx(a.scans.angle_min, abs=1e-6)
    np.testing.assert_array_equal(b.scans.valid_mask(), a.scans.valid_mask())


def test_ros2_bag_with_mcap_storage(tmp_path):
    from navscope.io.rosbag import write_ros2_bag

    ds = synthetic_dataset(15, 12, seed=8)
    out = write_ros2_bag(ds, tmp_path / "bagm", storage="mcap")
    inner = out / "bagm.mcap"
    assert inner.exists()
    for p, fmt in ((out, "ros2"), (inner, "mcap")):  # the folder via rosbags, the storage file directly
        back = load(p)
        assert back.meta["format"] == fmt
        np.testing.assert_array_equal(back.scans.ranges, ds.scans.ranges.astype(np.float32).astype(float))
        assert [e.kind for e in back.events] == [e.kind for e in ds.events]  # from the folder's metadata.yaml
        assert back.meta["world_name"] == "synthetic"


def test_zero_header_stamps_fall_back_to_receive_times(tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    p = tmp_path / "zero.bag"
    with Writer(p) as w:
        c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        for k in range(4):
            h = T["std_msgs/msg/Header"](seq=k, stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="l")
            m = T["sensor_msgs/msg/LaserScan"](
                header=h,
                angle_min=-1.0,
                angle_max=1.0,
                angle_increment=1.0,
                time_increment=0.0,
                scan_time=0.1,
                range_min=0.1,
                range_max=5.0,
                ranges=np.ones(3, dtype=np.float32),
                intensities=np.array([], dtype=np.float32),
            )
            w.write(c, 7 * 10**9 + k * 10**8, ts.serialize_ros1(m, "sensor_msgs/msg/LaserScan"))
    ds = load(p)
    np.testing.assert_allclose(ds.scans.t, 7.0 + 0.1 * np.arange(4))
    assert any("every header stamp is zero" in w for w in ds.meta["warnings"])


def test_backward_stamps_keep_acquisition_order_in_every_tool(tmp_path):
    """Log times are made increasing, so readers that sort by log time still see the file order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from navscope.dataset import Dataset, PoseStream, Scans

    t = np.array([10.0, 10.2, 10.1, 10.1, 10.4, 10.3, 10.6])
    r = np.arange(7 * 3, dtype=float).reshape(7, 3)
    ds = Dataset(
        scans=Scans(t, r, -1.0, 1.0, 0.0, 100.0),
        odom=PoseStream(t.copy(), np.column_stack([np.arange(7.0), np.zeros((7, 2))])),
    )
    bag = save(ds, tmp_path / "bag")
    mc = save(ds, tmp_path / "d.mcap")
    for p in (bag, mc):
        back = load(p)
        np.testing.assert_allclose(back.scans.t, t, atol=1e-9)
        np.testing.assert_array_equal(back.scans.ranges[:, 0], r[:, 0])
        assert back.meta["quirks"]["backward_stamps"] == 2 and back.meta["quirks"]["duplicate_stamps"] == 1
        with AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as rd:
            conns = [c for c in rd.connections if c.topic == "/scan"]
            firsts = [float(rd.deserialize(raw, c.msgtype).ranges[0]) for c, _, raw in rd.messages(connections=conns)]
        assert firsts == list(r[:, 0])  # rosbags' time-ordered iteration gives the acquisition order
