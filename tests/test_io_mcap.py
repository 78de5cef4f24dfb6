"""The MCAP reference container: lossless round trip, standard schemas that rosbags and mcap-ros2 decode."""

from __future__ import annotations

import numpy as np
import pytest

from navscope.dataset import Dataset, PoseStream, Scans
from navscope.errors import InputError
from navscope.io import detect_format, load, save
from navscope.io._common import join_ns, split_ns
from navscope.io.synthetic import synthetic_dataset


def _q(t):
    return join_ns(*split_ns(t))


def _assert_same(a: Dataset, b: Dataset) -> None:
    assert set(a.streams()) == set(b.streams())
    # stamps to the nanosecond, ranges to float32: the widths of the ROS message fields
    np.testing.assert_array_equal(b.scans.t, _q(a.scans.t))
    np.testing.assert_array_equal(b.scans.ranges, a.scans.ranges.astype(np.float32).astype(float))
    for k in ("angle_min", "angle_increment", "range_min", "range_max", "frame_id"):
        assert getattr(b.scans, k) == getattr(a.scans, k), k
    for name in ("odom", "ins", "ground_truth"):
        pa, pb = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(pb.t, _q(pa.t))
        np.testing.assert_allclose(pb.poses, pa.poses, atol=1e-12)
        assert pb.frame_id == pa.frame_id
        assert set(pb.extra) == set(pa.extra), name
        for k in pa.extra:
            np.testing.assert_allclose(pb.extra[k], pa.extra[k], atol=1e-12)
    np.testing.assert_array_equal(b.wheels.position, a.wheels.position)
    np.testing.assert_array_equal(b.wheels.velocity, a.wheels.velocity)
    assert b.wheels.names == a.wheels.names
    np.testing.assert_array_equal(b.imu.gyro, a.imu.gyro)
    np.testing.assert_array_equal(b.imu.accel, a.imu.accel)
    np.testing.assert_array_equal(b.imu.t, _q(a.imu.t))
    assert [e.to_dict() for e in b.events] == [e.to_dict() for e in a.events]
    for k in ("world", "world_name", "seed", "version", "models", "provenance", "source"):
        assert b.meta[k] == a.meta[k], k


def test_round_trip_every_stream_meta_and_events(tmp_path):
    ds = synthetic_dataset(150, 181, seed=4)
    p = save(ds, tmp_path / "d.mcap")
    assert detect_format(p) == "mcap"
    back = load(p)
    _assert_same(ds, back)
    assert back.laser_mount == (0.1, 0.0, 0.0)
    assert back.meta["format"] == "mcap"
    # invalid beams stay invalid
    np.testing.assert_array_equal(back.scans.valid_mask(), ds.scans.valid_mask())
    # writing what was read gives the same message bytes (the round trip is a fixed point), except the last bit
    # of Odometry quaternions (yaw -> quaternion -> yaw is exact only to an ulp)
    p2 = save(back, tmp_path / "e.mcap")
    _assert_same(back, load(p2))
    from mcap.reader import make_reader

    def payloads(path):
        with open(path, "rb") as fh:
            return [
                (c.topic, m.sequence, m.log_time, m.data)
                for _, c, m in make_reader(fh).iter_messages(log_time_order=False)
            ]

    a, b = payloads(p), payloads(p2)
    assert [x[:3] for x in a] == [x[:3] for x in b]
    assert [x for x in a if x[0] in ("/scan", "/wheels", "/imu")] == [
        x for x in b if x[0] in ("/scan", "/wheels", "/imu")
    ]


def test_rosbags_reads_our_file(tmp_path):
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    ds = synthetic_dataset(40, 90, seed=1)
    p = save(ds, tmp_path / "d.mcap")
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    seen: dict[str, list] = {}
    with AnyReader([Path(p)], default_typestore=typestore) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            "/scan": "sensor_msgs/msg/LaserScan",
            "/odom": "nav_msgs/msg/Odometry",
            "/wheels": "sensor_msgs/msg/JointState",
            "/imu": "sensor_msgs/msg/Imu",
            "/ins": "nav_msgs/msg/Odometry",
            "/ground_truth": "nav_msgs/msg/Odometry",
        }
        for conn, _, raw in reader.messages():
            seen.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    scans = seen["/scan"]
    assert len(scans) == 40
    np.testing.assert_array_equal(np.array([m.ranges for m in scans]), ds.scans.ranges.astype(np.float32))
    assert scans[5].header.frame_id == "laser"
    assert scans[5].header.stamp.sec + scans[5].header.stamp.nanosec * 1e-9 == pytest.approx(ds.scans.t[5], abs=1e-9)
    assert scans[0].angle_min == pytest.approx(ds.scans.angle_min, abs=1e-6)
    assert scans[0].range_max == pytest.approx(30.0)
    odom = seen["/odom"]
    yaw = [2 * np.arctan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odom]
    np.testing.assert_allclose(np.angle(np.exp(1j * (np.array(yaw) - ds.odom.poses[:, 2]))), 0, atol=1e-12)
    np.testing.assert_allclose([m.pose.pose.position.x for m in odom], ds.odom.poses[:, 0])
    np.testing.assert_allclose([m.twist.twist.linear.x for m in odom], ds.odom.extra["vx"])
    assert seen["/wheels"][3].name == ["left_wheel", "right_wheel"]
    np.testing.assert_allclose(seen["/wheels"][3].position, ds.wheels.position[3])
    np.testing.assert_allclose([m.angular_velocity.z for m in seen["/imu"]], ds.imu.gyro[:, 2])
    assert seen["/imu"][0].orientation_covariance[0] == -1.0


def test_mcap_ros2_decoder_reads_our_file_and_metadata(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    ds = synthetic_dataset(20, 30, seed=2)
    p = save(ds, tmp_path / "d.mcap")
    with open(p, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        gt = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/ground_truth"])]
        assert len(gt) == 20
        assert gt[2].pose.pose.position.z == pytest.approx(ds.ground_truth.extra["z"][2])
        assert gt[2].header.frame_id == "world"
    with open(p, "rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        att = {a.name: a for a in reader.iter_attachments()}
    assert meta["navscope"]["format"] == "navscope-dataset"
    assert meta["navscope"]["seed"] == "2"
    assert meta["navscope.events"]["count"] == "3"
    assert att["world.yaml"].data.decode() == ds.meta["world"]
    assert att["events.json"].media_type == "application/json"


def test_acquisition_order_survives_backward_stamps(tmp_path):
    t = np.array([0.0, 0.1, 0.2, 0.15, 0.3, 0.3, 0.4])
    r = np.arange(7 * 4, dtype=float).reshape(7, 4)
    ds = Dataset(scans=Scans(t, r, -1.0, 0.5, 0.0, 100.0), odom=PoseStream(t, np.zeros((7, 3))))
    back = load(save(ds, tmp_path / "b.mcap"))
    np.testing.assert_array_equal(back.scans.t, t)  # file order, not sorted
    np.testing.assert_array_equal(back.scans.ranges, r)
    assert back.meta["quirks"]["backward_stamps"] == 1
    assert back.meta["quirks"]["duplicate_stamps"] == 1
    assert any("backward" in w for w in back.meta["warnings"])
    assert back.wheels is None and back.imu is None and back.ground_truth is None  # absent, not zero-filled


def test_foreign_mcap_topics_by_type_and_override(tmp_path):
    """A ROS 2 MCAP written by another tool (mcap-ros2-support's generic encoder), with its own topic names."""
    from mcap_ros2.writer import Writer

    from navscope.io._cdr import MSGDEFS

    p = tmp_path / "foreign.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        scan_s = w.register_msgdef("sensor_msgs/msg/LaserScan", MSGDEFS["sensor_msgs/msg/LaserScan"])
        odom_s = w.register_msgdef("nav_msgs/msg/Odometry", MSGDEFS["nav_msgs/msg/Odometry"])
        for k in range(5):
            stamp = {"sec": 100 + k, "nanosec": 5000}
            w.write_message(
                "/front/scan",
                scan_s,
                {
                    "header": {"stamp": stamp, "frame_id": "front_laser" if k % 2 else "fl"},
                    "angle_min": -1.0,
                    "angle_max": 1.0,
                    "angle_increment": 0.5,
                    "time_increment": 0.0,
                    "scan_time": 0.1,
                    "range_min": 0.1,
                    "range_max": 10.0,
                    "ranges": [1.0 + k, 2.0, 3.0, 4.0, 5.0],
                    "intensities": [],
                },
                log_time=(100 + k) * 10**9,
            )
            for topic, x in (("/wheel_odom", k), ("/sim/ground_truth", 10 * k)):
                w.write_message(
                    topic,
                    odom_s,
                    {
                        "header": {"stamp": stamp, "frame_id": "odom"},
                        "child_frame_id": "base",
                        "pose": {
                            "pose": {
                                "position": {"x": float(x), "y": 0.0, "z": 0.0},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                            },
                            "covariance": [0.0] * 36,
                        },
                        "twist": {
                            "twist": {
                                "linear": {"x": 0.0, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": 0.0},
                            },
                            "covariance": [0.0] * 36,
                        },
                    },
                    log_time=(100 + k) * 10**9,
                )
        w.finish()
    ds = load(p)
    assert len(ds.scans) == 5 and ds.scans.n_beams == 5  # variable frame_id lengths: two layouts, one stream
    np.testing.assert_array_equal(ds.scans.ranges[:, 0], [1, 2, 3, 4, 5])
    np.testing.assert_allclose(ds.scans.t, 100 + np.arange(5) + 5e-6)
    np.testing.assert_array_equal(ds.odom.poses[:, 0], np.arange(5))
    np.testing.assert_array_equal(ds.ground_truth.poses[:, 0], 10 * np.arange(5))
    swapped = load(p, topics={"scans": "/front/scan", "odom": "/sim/ground_truth"})
    np.testing.assert_array_equal(swapped.odom.poses[:, 0], 10 * np.arange(5))
    assert swapped.ground_truth is None
    with pytest.raises(InputError, match="no topic '/nope'"):
        load(p, topics={"scans": "/nope"})
    with pytest.raises(InputError, match="is nav_msgs/msg/Odometry, not sensor_msgs/msg/LaserScan"):
        load(p, topics={"scans": "/wheel_odom"})


def test_truncated_and_garbage_mcap(tmp_path):
    p = save(synthetic_dataset(300, 360, seed=3), tmp_path / "d.mcap")
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"cut\.mcap: record .* at byte \d+ claims \d+ bytes"):
        load(cut)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data[:8] + b"\xff" * 100)
    with pytest.raises(InputError, match="bad.mcap"):
        load(bad)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty file"):
        load(empty)


def test_lenient_reads_the_complete_part_of_a_cut_file(tmp_path):
    ds = synthetic_dataset(2000, 360, seed=3, imu_per_scan=1)
    p = save(ds, tmp_path / "d.mcap")
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    part = load(cut, lenient=True)
    assert 0 < len(part.scans) < 2000
    np.testing.assert_array_equal(
        part.scans.ranges, ds.scans.ranges[: len(part.scans)].astype(np.float32).astype(float)
    )
    assert any("truncated" in w and "rest skipped" in w for w in part.meta["warnings"])


def test_unwritable_streams_are_named(tmp_path):
    ds = synthetic_dataset(5, 4, seed=0)
    ds.odom.t[2] = np.nan
    with pytest.raises(InputError, match=r"d\.mcap: cannot write stream odom: .*1 non-finite stamps"):
        save(ds, tmp_path / "d.mcap")
    assert not (tmp_path / "d.mcap").exists()


_FUZZ_FILE: dict[str, bytes] = {}


def _fuzz_bytes(tmp_dir) -> bytes:
    if "mcap" not in _FUZZ_FILE:
        _FUZZ_FILE["mcap"] = save(synthetic_dataset(12, 8, seed=1), tmp_dir / "fuzz_src.mcap").read_bytes()
    return _FUZZ_FILE["mcap"]


from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(
    flips=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), min_size=1, max_size=8),
    cut=st.one_of(st.none(), st.floats(0, 1)),
)
# a flip that leaves one message decoded on its own (read-only) in a stream whose header stamps are all zero
@example(flips=[(0.5947645260681169, 0)], cut=None)
def test_damaged_mcap_gives_clean_errors_or_clean_partial_reads(tmp_path, flips, cut):
    data = bytearray(_fuzz_bytes(tmp_path))
    for where, value in flips:
        data[int(where * len(data))] = value
    if cut is not None:
        data = data[: int(cut * len(data))]
    p = tmp_path / "fuzz.mcap"
    p.write_bytes(bytes(data))
    for lenient in (False, True):
        try:
            ds = load(p, lenient=lenient)
        except InputError as exc:
            assert "fuzz.mcap" in str(exc)
            continue
        for s in ds.streams().values():
            assert len(s.t) == len(s)


def test_scanners_with_a_varying_beam_count(tmp_path):
    """A stream needs one beam geometry: strict reading names the odd message, lenient keeps the usual count."""
    from mcap_ros2.writer import Writer

    from navscope.io._cdr import MSGDEFS

    p = tmp_path / "vary.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        s = w.register_msgdef("sensor_msgs/msg/LaserScan", MSGDEFS["sensor_msgs/msg/LaserScan"])
        for k, nb in enumerate([5, 4, 4, 4, 6, 4]):
            w.write_message(
                "/scan",
                s,
                {
                    "header": {"stamp": {"sec": k, "nanosec": 0}, "frame_id": "l"},
                    "angle_min": -1.0,
                    "angle_max": 1.0,
                    "angle_increment": 0.5,
                    "time_increment": 0.0,
                    "scan_time": 0.1,
                    "range_min": 0.1,
                    "range_max": 10.0,
                    "ranges": [1.0] * nb,
                    "intensities": [],
                },
                log_time=k * 10**9,
            )
        w.finish()
    with pytest.raises(InputError, match=r"vary\.mcap: topic /scan: message 1 has 4 beams .* the first has 5"):
        load(p)
    ds = load(p, lenient=True)
    assert ds.scans.n_beams == 4
    np.testing.assert_array_equal(ds.scans.t, [1, 2, 3, 5])
    assert any("2 scans with another beam geometry skipped" in w for w in ds.meta["warnings"])


def test_a_broken_message_is_named_and_skipped_when_lenient(tmp_path):
    from mcap.writer import Writer

    from navscope.io._cdr import MSGDEFS
    from navscope.io.mcap_io import encode_stream

    ds = synthetic_dataset(3, 6, seed=0)
    arr = encode_stream("scans", ds.scans)
    msgs = [arr[k].tobytes() for k in range(3)]
    msgs[1] = msgs[1][:30]  # cut inside the ranges
    p = tmp_path / "broken.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        sid = w.register_schema("sensor_msgs/msg/LaserScan", "ros2msg", MSGDEFS["sensor_msgs/msg/LaserScan"].encode())
        cid = w.register_channel("/scan", "cdr", sid)
        for k, m in enumerate(msgs):
            w.add_message(cid, log_time=k, data=m, publish_time=k)
        w.finish()
    with pytest.raises(
        InputError, match=r"broken\.mcap: topic /scan: message 1 \(of 3\): sensor_msgs/msg/LaserScan: message truncated"
    ):
        load(p)
    ds2 = load(p, lenient=True)
    assert len(ds2.scans) == 2
    np.testing.assert_array_equal(ds2.scans.ranges, ds.scans.ranges[[0, 2]].astype(np.float32).astype(float))
    assert any("1 undecodable messages skipped" in w for w in ds2.meta["warnings"])


def test_the_written_file_as_the_mcap_package_reads_it(tmp_path):
    """Every message at its stream's place: log and publish time the receive stamp, sequence numbers 1..n per
    channel, one schema per message type, the ros2 profile, the navscope records and attachments."""
    from mcap.reader import make_reader

    ds = synthetic_dataset(n_scans=30, n_beams=21, seed=4)
    p = save(ds, tmp_path / "a.mcap")
    with open(p, "rb") as fh:
        r = make_reader(fh)
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        seqs: dict[str, list[int]] = {}
        for _, ch, m in r.iter_messages(log_time_order=False):
            assert m.publish_time == m.log_time
            seqs.setdefault(ch.topic, []).append(m.sequence)
        names = {m.name for m in r.iter_metadata()}
        attachments = {a.name for a in r.iter_attachments()}
    assert summary is not None and summary.statistics is not None
    assert sorted(s.name for s in summary.schemas.values()) == sorted(
        {"sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu"}
    )
    for name, stream in ds.streams().items():
        assert seqs[f"/{name}" if name != "scans" else "/scan"] == list(range(1, len(stream) + 1)), name
    assert names == {"navscope", "navscope.events"}
    assert {"events.json"} <= attachments


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_compression_gives_the_same_messages(tmp_path, compression):
    from mcap.reader import make_reader

    from navscope.io.mcap_io import write_mcap

    ds = synthetic_dataset(n_scans=25, n_beams=11, seed=5)

    def messages(path):
        with open(path, "rb") as fh:
            return [
                (c.topic, m.sequence, m.log_time, m.publish_time, m.data)
                for _, c, m in make_reader(fh).iter_messages(log_time_order=False)
            ]

    ref = messages(write_mcap(ds, tmp_path / "z.mcap"))
    p = write_mcap(ds, tmp_path / f"{compression}.mcap", compression=compression, chunk_size=2048)
    assert messages(p) == ref
    _assert_same(ds, load(p))
    with pytest.raises(ValueError, match="compression"):
        write_mcap(ds, tmp_path / "b.mcap", compression="brotli")


def test_a_file_numbered_from_zero_still_reads_in_its_sequence_order(tmp_path):
    """Files written before the Foxglove SDK wrote them number each stream's messages from 0."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    ds = synthetic_dataset(n_scans=12, n_beams=9, seed=6)
    p = save(ds, tmp_path / "new.mcap")
    old = tmp_path / "old.mcap"
    with open(p, "rb") as fh, open(old, "wb") as out:
        r = make_reader(fh)
        w = Writer(out)
        w.start(profile="ros2", library="navscope")
        summary = r.get_summary()
        assert summary is not None
        sch = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        chans = {
            cid: w.register_channel(c.topic, c.message_encoding, sch[c.schema_id])
            for cid, c in summary.channels.items()
        }
        for _, c, m in r.iter_messages(log_time_order=False):
            w.add_message(chans[c.id], m.log_time, m.data, m.publish_time, sequence=m.sequence - 1)
        for md in r.iter_metadata():
            w.add_metadata(md.name, md.metadata)
        for a in r.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        w.finish()
    _assert_same(ds, load(old))


def test_a_full_disk_is_an_oserror_naming_the_file_and_leaves_nothing(full_disk):
    """A real full disk: a 64 KiB tmpfs (needs the right to mount; skipped otherwise)."""
    mnt = full_disk("64k")
    with pytest.raises(OSError) as exc:
        save(synthetic_dataset(n_scans=2000, n_beams=361, seed=1), mnt / "x.mcap")
    assert exc.value.filename == str(mnt / "x.mcap")
    assert "No space left on device" in str(exc.value)
    assert list(mnt.iterdir()) == []
