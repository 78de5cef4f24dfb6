"""A run in Foxglove: the exported MCAP read back with the mcap reader and decoded with the SDK's schemas, the
layout, the incidents reader, the live server on loopback, and the CLI commands; on a short simulated run with
a wall hit and, when the shared data are present, on the start of the Intel CARMEN log."""

from __future__ import annotations

import base64
import functools
import json
import math
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from navscope.errors import InputError
from navscope.evaluate import evaluate_run
from navscope.foxglove import export_foxglove, load_scene, read_incidents, streams
from navscope.foxglove.export import CAUSE_COLOURS, frame_of, laser_frame_of, log_times, map_points, map_topic
from navscope.foxglove.incidents import reference_pose_at
from navscope.foxglove.layout import layout_topics
from navscope.foxglove.live import LiveServer
from navscope.nav import run_solutions
from navscope.sim import simulate
from navscope.singularity import detect_run
from navscope.singularity.records import FORMAT_VERSION, Incident, read_singularities

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"

WALL_WORLD = """
name: wall-hit
walls:
  - [[0, 0], [8, 0], [8, 5], [0, 5], [0, 0]]
obstacles:
  - {box: {center: [3.0, 3.8], size: [0.6, 0.4], yaw: 0.3}}
  - {cylinder: {center: [5.0, 1.0], radius: 0.2}}
route:
  start: [1.0, 2.5, 0.0]
  waypoints: [[9.0, 2.5]]    # behind the east wall: the robot runs into it and keeps pushing
  speed: 0.5
  push_time: 4.0
"""
SIM_SOLUTIONS = ["ground-truth", "encoder", "ins", "vo-interp-at"]
NS = 1_000_000_000


# ------------------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="session")
def sim_run(tmp_path_factory) -> Path:
    """A wall hit in a small room: simulate 16 s, run, evaluate, identify the singularities."""
    ds = simulate(WALL_WORLD, seed=0, duration=16.0)
    run = run_solutions(ds, tmp_path_factory.mktemp("fox") / "run", solutions=SIM_SOLUTIONS)
    evaluate_run(run)
    detect_run(run, dataset=ds)
    return Path(run)


@pytest.fixture(scope="session")
def sim_export(sim_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("fox-out") / "run.mcap"
    seen: list[tuple[str, int, int]] = []
    res = export_foxglove(sim_run, out, progress=lambda stage, d, t: seen.append((stage, d, t)))
    return res, seen


@pytest.fixture(scope="session")
def intel_run(tmp_path_factory) -> Path:
    """The first 150 scans of the Intel Research Lab log (no ground truth), encoder and one VO variant."""
    if not INTEL.is_file():
        pytest.skip(f"real data not available: {INTEL} is absent")
    tmp = tmp_path_factory.mktemp("fox-intel")
    lines, n = [], 0
    with INTEL.open(encoding="utf-8", errors="replace") as f:
        for line in f:
            lines.append(line)
            n += line.startswith("FLASER")
            if n >= 150:
                break
    clf = tmp / "intel-start.clf"
    clf.write_text("".join(lines), encoding="utf-8")
    run = run_solutions(clf, tmp / "run", solutions=["encoder", "vo-plicp-at"])
    detect_run(run)
    return Path(run)


# ------------------------------------------------------------------------------------------ reading back
def _read(path: Path) -> dict:
    """Channels, schemas, statistics and every message decoded: protobuf through the schema stored in the
    file (the SDK's), JSON as JSON."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    factory = DecoderFactory()
    out: dict = {"channels": {}, "messages": {}, "log_times": {}}
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        out["statistics"] = summary.statistics
        out["metadata"] = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        decoders = {}
        for cid, ch in summary.channels.items():
            sc = summary.schemas[ch.schema_id]
            out["channels"][ch.topic] = (ch.message_encoding, sc.name, sc.encoding, sc.data)
            decoders[cid] = (
                factory.decoder_for(ch.message_encoding, sc)
                if ch.message_encoding == "protobuf"
                else (lambda data: json.loads(data))
            )
        for _, ch, msg in reader.iter_messages(log_time_order=False):
            out["messages"].setdefault(ch.topic, []).append(decoders[ch.id](msg.data))
            out["log_times"].setdefault(ch.topic, []).append(msg.log_time)
    return out


@pytest.fixture(scope="session")
def sim_read(sim_export):
    return _read(sim_export[0].mcap)


def _sdk_schema(name: str):
    import foxglove.messages as fm

    return getattr(fm, name.split(".", 1)[1]).get_schema()


def _stamp(m) -> int:
    return int(m.timestamp.seconds) * NS + int(m.timestamp.nanos)


def test_every_channel_has_its_foxglove_schema_and_encoding(sim_run, sim_read):
    ch = sim_read["channels"]
    expected = {
        "/tf": "foxglove.FrameTransforms",
        "/scan": "foxglove.LaserScan",
        "/map/ground_truth": "foxglove.PointCloud",
        "/incidents": "foxglove.SceneUpdate",
        "/incidents/log": "foxglove.Log",
        "/events": "foxglove.SceneUpdate",
        "/events/log": "foxglove.Log",
    }
    for n in SIM_SOLUTIONS:
        expected[f"/{n}/path"] = "foxglove.PosesInFrame"
        expected[f"/{n}/odometry"] = "foxglove.Odometry"
        if n != "ground-truth":
            expected[f"/{n}/scan"] = "foxglove.LaserScan"
            expected[f"/{n}/error"] = "navscope.PoseError"
            expected[map_topic(n)] = "foxglove.PointCloud"
    assert set(ch) == set(expected)
    for topic, name in expected.items():
        enc, sname, senc, data = ch[topic]
        assert sname == name, topic
        if name.startswith("foxglove."):
            sdk = _sdk_schema(name)
            assert (enc, senc) == ("protobuf", sdk.encoding) == ("protobuf", "protobuf"), topic
            assert bytes(data) == bytes(sdk.data), f"{topic}: not the SDK's own schema"
        else:
            assert (enc, senc) == ("json", "jsonschema")
            assert json.loads(data)["title"] == "navscope.PoseError"


def test_counts_and_time_ranges_equal_the_runs(sim_run, sim_export, sim_read):
    res, progress = sim_export
    scene = load_scene(sim_run)
    msgs, lt = sim_read["messages"], sim_read["log_times"]
    scans = np.load(sim_run / "scans.npz")
    t_scan = (np.rint(scans["t"] * 1e9)).astype(np.int64)
    assert len(msgs["/scan"]) == len(msgs["/tf"]) == t_scan.size > 100
    assert [_stamp(m) for m in msgs["/scan"]] == t_scan.tolist() == lt["/scan"]
    import pyarrow.parquet as pq

    from navscope.trajectory import read_tum

    for n in SIM_SOLUTIONS:
        tr = read_tum(sim_run / "trajectories" / f"{n}.tum")
        assert [_stamp(m) for m in msgs[f"/{n}/odometry"]] == np.rint(tr.t * 1e9).astype(np.int64).tolist()
        last = msgs[f"/{n}/odometry"][-1].pose.position
        assert (last.x, last.y) == pytest.approx((tr.poses[-1, 0], tr.poses[-1, 1]), abs=1e-9)
        # one path per second of scans, the last holding every kept pose up to the end
        assert len(msgs[f"/{n}/path"]) == math.floor((scans["t"][-1] - scans["t"][0]) / 1.0) + 1 + (
            (scans["t"][-1] - scans["t"][0]) % 1.0 > 0
        )
        end = msgs[f"/{n}/path"][-1].poses[-1].position
        assert (end.x, end.y) == pytest.approx((tr.poses[-1, 0], tr.poses[-1, 1]), abs=1e-9)
        mid = msgs[f"/{n}/path"][len(msgs[f"/{n}/path"]) // 2]  # ends at the last pose not after its stamp
        last = int(np.flatnonzero(tr.t <= _stamp(mid) / 1e9 + 1e-9)[-1])
        assert (mid.poses[-1].position.x, mid.poses[-1].position.y) == pytest.approx(
            tuple(tr.poses[last, :2]), abs=1e-9
        )
        assert 1 < len(mid.poses) < last + 1  # decimated
        if n != "ground-truth":
            tab = pq.read_table(sim_run / "errors" / f"{n}.parquet").to_pydict()
            errs = msgs[f"/{n}/error"]
            assert len(errs) == len(tab["t"])
            k = int(np.argmax(np.abs(tab["err_heading_deg"])))
            assert errs[k]["heading_deg"] == pytest.approx(tab["err_heading_deg"][k], abs=1e-9)
            assert errs[k]["along_track_m"] == pytest.approx(tab["err_long_m"][k], abs=1e-12)
            assert errs[k]["cross_track_m"] == pytest.approx(tab["err_lat_m"][k], abs=1e-12)
    assert len(msgs["/incidents/log"]) == len(scene.incidents) > 0
    assert len(msgs["/events/log"]) == len(scene.meta["events"]) > 0
    st = sim_read["statistics"]
    t0, t1 = scene.t_range
    assert (st.message_start_time, st.message_end_time) == (round(t0 * 1e9), round(t1 * 1e9))
    assert st.message_count == sum(res.counts.values()) == progress[-1][1] == progress[-1][2]
    assert progress[0] == ("messages", 0, progress[-1][2]) and {p[0] for p in progress} == {"messages"}
    assert {k: len(v) for k, v in msgs.items()} == res.counts
    assert sim_read["metadata"]["navscope"]["solutions"] == ",".join(SIM_SOLUTIONS)


def test_transforms_scans_and_maps(sim_run, sim_read):
    scene = load_scene(sim_run)
    msgs = sim_read["messages"]
    tf = msgs["/tf"][len(msgs["/tf"]) // 2]
    t = _stamp(tf.transforms[0]) / 1e9
    assert all(_stamp(x) == _stamp(tf.transforms[0]) for x in tf.transforms)
    by_child = {x.child_frame_id: x for x in tf.transforms}
    for n in SIM_SOLUTIONS:
        p = scene.trajectories[n].interpolate(np.array([t]))[0]
        b = by_child[frame_of(n)]
        assert b.parent_frame_id == "world"
        assert (b.translation.x, b.translation.y) == pytest.approx((p[0], p[1]), abs=1e-6)
        assert 2 * math.atan2(b.rotation.z, b.rotation.w) == pytest.approx(math.remainder(p[2], math.tau), abs=1e-6)
        las = by_child[laser_frame_of(n)]
        assert las.parent_frame_id == frame_of(n)
        assert (las.translation.x, las.translation.y) == pytest.approx(tuple(scene.mount[:2]), abs=1e-12)
    scans = np.load(sim_run / "scans.npz")
    s = msgs["/scan"][7]
    assert s.frame_id == laser_frame_of("ground-truth")
    assert msgs["/vo-interp-at/scan"][7].frame_id == laser_frame_of("vo-interp-at")
    r = scans["ranges"][7].astype(float)
    ok = (r > scans["range_min"]) & (r < scans["range_max"])
    got = np.array(s.ranges)
    assert got.size == r.size and np.allclose(got[ok], r[ok]) and np.all(np.isnan(got[~ok]))
    assert s.start_angle == pytest.approx(float(scans["angle_min"]))
    assert s.end_angle == pytest.approx(float(scans["angle_min"] + scans["angle_increment"] * (r.size - 1)))
    for n in SIM_SOLUTIONS:
        pc = msgs[map_topic(n)][0]
        pts = np.frombuffer(pc.data, dtype="<f4").reshape(-1, 4)
        want = map_points(scene, n)
        assert pc.point_stride == 16 and [f.name for f in pc.fields] == ["x", "y", "z", "hits"]
        assert pts.shape[0] == want.shape[0] > 100
        assert np.allclose(pts[:, [0, 1, 3]], want, atol=1e-5)

    # the true map lies on the room's walls (0..8 x 0..5, 10 cm thick) and obstacles: most returns within
    # 10 cm of a wall's centre line; the encoder's map is smeared by the wall hit
    def on_walls(topic: str) -> float:
        pts = np.frombuffer(msgs[topic][0].data, dtype="<f4").reshape(-1, 4)
        d = np.minimum.reduce([np.abs(pts[:, 0]), np.abs(pts[:, 0] - 8), np.abs(pts[:, 1]), np.abs(pts[:, 1] - 5)])
        return float((pts[:, 3] * (d < 0.1)).sum() / pts[:, 3].sum())

    assert on_walls("/map/ground_truth") > 0.9 > on_walls("/map/encoder") + 0.05


def test_incident_entities_sit_at_the_incidents_poses(sim_run, sim_read):
    from navscope.trajectory import read_tum

    incs = read_incidents(sim_run, {"ground-truth": read_tum(sim_run / "trajectories" / "ground-truth.tum")})
    ents = [e for u in sim_read["messages"]["/incidents"] for e in u.entities]
    assert [e.id for e in ents] == [i.id for i in incs]
    logs = sim_read["messages"]["/incidents/log"]
    assert any(i.cause == "wall-contact" and "encoder" in i.solutions for i in incs)
    for e, i, lg in zip(ents, incs, logs):
        assert _stamp(e) == round(i.t_start_s * 1e9) == _stamp(lg)
        life = e.lifetime.seconds + e.lifetime.nanos / 1e9
        assert life == pytest.approx(max(i.t_end_s - i.t_start_s, 1.0), abs=1e-6)
        c = e.cylinders[0]
        assert (c.pose.position.x, c.pose.position.y) == pytest.approx((i.x_m, i.y_m), abs=1e-9)
        assert (c.color.r, c.color.g, c.color.b) == pytest.approx(CAUSE_COLOURS[i.cause], abs=1e-6)
        assert i.cause in e.texts[0].text and f"{i.severity:.1f}" in e.texts[0].text
        assert all(s in e.texts[0].text for s in i.solutions)
        assert i.cause in lg.message and lg.level >= 2
    # placed at the ground-truth pose at the incident's start
    gt = read_tum(sim_run / "trajectories" / "ground-truth.tum")
    for i in incs:
        p = gt.interpolate(np.array([i.t_start_s]))[0]
        assert (i.x_m, i.y_m) == pytest.approx((p[0], p[1]), abs=1e-9)
    ev = json.loads((sim_run / "run.json").read_text())["events"]
    ents = [e for u in sim_read["messages"]["/events"] for e in u.entities]
    got = np.array(sorted((e.cylinders[0].pose.position.x, e.cylinders[0].pose.position.y) for e in ents))
    assert np.allclose(got, sorted((e["pose"]["x_m"], e["pose"]["y_m"]) for e in ev), atol=1e-9)
    assert {e.texts[0].text.split()[1] for e in ents} == {e["kind"] for e in ev}


def test_layout_has_3d_plot_and_log_panels_on_existing_topics(sim_export, sim_read):
    res, _ = sim_export
    assert res.layout == res.mcap.with_name("run.layout.json")
    lay = json.loads(res.layout.read_text(encoding="utf-8"))
    assert {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"} <= set(lay)
    kinds = {pid.split("!")[0] for pid in lay["configById"]}
    assert kinds == {"3D", "Plot", "RosOut"}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(lay["layout"])) == sorted(lay["configById"])
    topics = layout_topics(lay)
    assert topics <= set(sim_read["channels"])
    cfg3d = lay["configById"]["3D!navscope"]
    assert {"/scan", "/map/ground_truth", "/incidents"} <= set(cfg3d["topics"])
    assert all(f"/{n}/path" in cfg3d["topics"] for n in SIM_SOLUTIONS)
    assert cfg3d["followTf"] == frame_of("ground-truth")
    plotted = [p["value"] for pid, c in lay["configById"].items() if pid.startswith("Plot") for p in c["paths"]]
    assert "/vo-interp-at/error.heading_deg" in plotted and "/encoder/error.along_track_m" in plotted
    assert lay["configById"]["RosOut!navscope-log"]["topicToRender"] == "/incidents/log"


# ------------------------------------------------------------------------------------------ incidents
def test_an_older_file_of_events_is_refused_with_the_command(tmp_path):
    """A singularities.json of an older navscope (per-solution events only, no format_version) is not guessed
    at: the export stops and names the command that writes it again."""
    evs = [{"id": "S001", "solution": "vo-a", "cause": "wall-contact", "t_start_s": 10.0, "t_end_s": 12.0}]
    (tmp_path / "singularities.json").write_text(json.dumps({"events": evs, "score": None}))
    with pytest.raises(InputError, match=r"singularities\.json: singularities of an older navscope.*`navscope sing"):
        read_incidents(tmp_path, {})


def test_incidents_are_read_typed_and_placed_by_the_reference(tmp_path):
    from navscope.trajectory import Trajectory

    enc = Trajectory(np.array([0.0, 10.0]), np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]]), name="encoder")
    a = Incident(
        "A", 5.0, 6.0, 5.0, 6.0, 1.0, 2.0, "wheel-slip", 2.5, ("encoder",), ("meta-data",), stressors=("floor",)
    )
    b = Incident("B", 2.0, 2.5, 2.0, 2.5, None, None, "outliers", 1.0, ("vo-x",), ("meta-data",))
    doc = {"format_version": FORMAT_VERSION, "incidents": [a.to_dict(), b.to_dict()], "events": [], "t0_s": 0.0}
    (tmp_path / "singularities.json").write_text(json.dumps(doc))
    got = read_incidents(tmp_path, {"encoder": enc})
    assert [(i.id, i.x_m, i.y_m) for i in got] == [("B", 2.0, 0.0), ("A", 1.0, 2.0)]  # encoder at t=2: x=2
    assert got[1] == a and got[1].stressors == ("floor",) and reference_pose_at({}, 1.0) is None
    doc["incidents"][0]["t_end_s"] = 1.0
    (tmp_path / "singularities.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"singularities.json: incident 0: 't_end_s' \(1.0\) is before"):
        read_incidents(tmp_path, {})
    doc["incidents"][0]["t_end_s"], doc["incidents"][0]["severity"] = 6.0, "high"
    (tmp_path / "singularities.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="incident 0: 'severity' must be a finite number"):
        read_incidents(tmp_path, {})
    for bad, msg in (
        (["not an object"], r"singularities.json: incident 0: expected an object"),
        ({"I1": {}}, r"singularities.json: 'incidents' must be a list \(got dict\)"),
    ):
        (tmp_path / "singularities.json").write_text(json.dumps({**doc, "incidents": bad}))
        with pytest.raises(InputError, match=msg):
            read_incidents(tmp_path, {})
    (tmp_path / "singularities.json").write_text('{\n  "incidents": [,]\n}')
    with pytest.raises(InputError, match=r"singularities.json:2: not valid JSON"):
        read_incidents(tmp_path, {})


def test_log_times_strictly_increase_and_keep_true_stamps_otherwise():
    t = np.array([1.0, 2.0, 2.0, 1.5, 3.0, 3.0 + 2e-9])
    got = log_times(t)
    assert got.tolist() == [1 * NS, 2 * NS, 2 * NS + 1, 2 * NS + 2, 3 * NS, 3 * NS + 2]


# ------------------------------------------------------------------------------------------ real log
def test_real_log_run_without_ground_truth(intel_run, tmp_path):
    res = export_foxglove(intel_run, tmp_path / "intel.mcap")
    back = _read(res.mcap)
    topics = set(back["channels"])
    assert {
        "/tf",
        "/scan",
        "/vo-plicp-at/scan",
        "/encoder/path",
        "/vo-plicp-at/path",
        "/encoder/odometry",
        "/map/encoder",
        "/map/vo-plicp-at",
    } <= topics
    assert not any(t.endswith("/error") or t == "/map/ground_truth" or t.startswith("/events") for t in topics)
    scans = np.load(intel_run / "scans.npz")
    assert [_stamp(m) for m in back["messages"]["/scan"]] == np.rint(scans["t"] * 1e9).astype(np.int64).tolist()
    assert back["messages"]["/scan"][0].frame_id == laser_frame_of("encoder")
    lt = back["log_times"]["/scan"]
    assert all(b > a for a, b in zip(lt, lt[1:]))
    lay = json.loads(res.layout.read_text())
    assert layout_topics(lay) <= topics
    assert lay["configById"]["3D!navscope"]["followTf"] == frame_of("encoder")
    assert len(back["messages"].get("/incidents/log", [])) == len(read_singularities(intel_run).incidents)


# ------------------------------------------------------------------------------------------ live server
def _connect(port: int):
    from websockets.sync.client import connect

    return connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=5)


def _until_every_channel(ws, timeout: float = 10.0):
    """Subscribe to every channel the server advertises and collect one decoded message per channel; returns
    (server info, channels by id, first message per channel id)."""
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory

    channels: dict[int, dict] = {}
    got: dict[int, object] = {}
    subs: dict[int, int] = {}
    factory = DecoderFactory()
    deadline = time.monotonic() + timeout
    server_info = None
    while time.monotonic() < deadline and (not channels or len(got) < len(channels)):
        try:
            frame = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        except TimeoutError:
            break
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg.get("op") == "serverInfo":
                server_info = msg
            elif msg.get("op") == "advertise":
                new = []
                for c in msg["channels"]:
                    channels[c["id"]] = c
                    subs[len(subs) + 1] = c["id"]
                    new.append({"id": len(subs), "channelId": c["id"]})
                ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
        elif frame[0] == 1:  # message data: opcode, subscription id (u32), log time (u64), payload
            sub = int.from_bytes(frame[1:5], "little")
            cid = subs[sub]
            if cid in got:
                continue
            c = channels[cid]
            if c["encoding"] == "protobuf":
                sc = Schema(id=cid, name=c["schemaName"], encoding="protobuf", data=base64.b64decode(c["schema"]))
                got[cid] = factory.decoder_for("protobuf", sc)(frame[13:])
            else:
                got[cid] = json.loads(frame[13:])
    return server_info, channels, got


def _playback_request(pause: bool, seek_ns: int | None = None, speed: float = 1.0, request_id: str = "r1") -> bytes:
    """A client playback control request (binary opcode 3): command (0 play, 1 pause), speed (f32), seek
    flag and time (u64), request id (u32 length + UTF-8)."""
    import struct

    rid = request_id.encode()
    return struct.pack("<BBfBQI", 3, 1 if pause else 0, speed, seek_ns is not None, seek_ns or 0, len(rid)) + rid


def _playback_state(frame: bytes) -> dict:
    """The server's playback state (binary opcode 5): status (0 playing, 1 paused, 2 buffering, 3 ended),
    current time (u64), speed (f32), did-seek flag, request id (u32 length + UTF-8)."""
    import struct

    status, now, speed, did_seek, n = struct.unpack_from("<BQfBI", frame, 1)
    return {
        "status": status,
        "current_time": now,
        "speed": speed,
        "did_seek": bool(did_seek),
        "request_id": frame[19 : 19 + n].decode(),
    }


def test_live_server_on_loopback(sim_run, sim_read):
    from websockets.exceptions import ConnectionClosed

    srv = LiveServer(sim_run, port=0, rate=50.0)
    try:
        assert srv.port > 0
        with _connect(srv.port) as ws:
            assert ws.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
            info, channels, got = _until_every_channel(ws)
            assert info is not None and "time" in info.get("capabilities", [])
            topics = {c["topic"]: c for c in channels.values()}
            assert set(topics) == set(sim_read["channels"])
            for topic, c in topics.items():
                assert c["schemaName"] == sim_read["channels"][topic][1]
            missing = [channels[c]["topic"] for c in channels if c not in got]
            assert not missing, f"no message on {missing}"
            scan = got[topics["/scan"]["id"]]
            assert scan.frame_id == laser_frame_of("ground-truth") and len(scan.ranges) > 100
            # the app's playback control: pause, then seek to 12 s and play at twice the speed
            ws.send(_playback_request(pause=True))
            while True:  # what the server sent before the pause
                try:
                    ws.recv(timeout=0.3)
                except TimeoutError:
                    break
            n = srv.published
            time.sleep(0.3)
            assert srv.published == n, "still sending while paused"
            ws.send(_playback_request(pause=False, seek_ns=12 * NS, speed=2.0, request_id="r2"))
            deadline = time.monotonic() + 5.0
            state, later = None, []
            while time.monotonic() < deadline and not later:
                frame = ws.recv(timeout=2.0)
                if isinstance(frame, bytes) and frame[0] == 5:  # playback state
                    st = _playback_state(frame)
                    if st["request_id"] == "r2":
                        state = st
                elif (
                    isinstance(frame, bytes)
                    and frame[0] == 1
                    and state is not None
                    and int.from_bytes(frame[5:13], "little") >= 12 * NS
                ):
                    later.append(frame)
            assert state == {"status": 0, "current_time": 12 * NS, "speed": 2.0, "did_seek": True, "request_id": "r2"}
            assert later and srv.current_time >= 12 * NS and srv._speed == 2.0
            t = time.monotonic()
            srv.stop()
            stopped = time.monotonic() - t
            with pytest.raises(ConnectionClosed):  # the server closed the connection
                deadline = time.monotonic() + 1.0
                while time.monotonic() < deadline:
                    ws.recv(timeout=1.0)
    finally:
        srv.stop()
    assert stopped < 1.0
    assert not srv._thread.is_alive()


def test_live_server_bad_rate_and_taken_port(sim_run):
    from navscope.errors import InputError

    with pytest.raises(InputError, match="--rate"):
        LiveServer(sim_run, port=0, rate=0.0)
    srv = LiveServer(sim_run, port=0, rate=1.0, autostart=False)
    try:
        with pytest.raises(InputError, match=f"cannot start the Foxglove server on 127.0.0.1:{srv.port}"):
            LiveServer(sim_run, port=srv.port)
    finally:
        srv.stop()


# ------------------------------------------------------------------------------------------ CLI
def test_cli_export_and_view(sim_run, tmp_path):
    from typer.testing import CliRunner

    from navscope.cli import app

    out = CliRunner().invoke(app, ["export", str(sim_run), "--foxglove", str(tmp_path / "x.mcap")])
    assert out.exit_code == 0, out.output
    assert (tmp_path / "x.mcap").is_file() and (tmp_path / "x.layout.json").is_file()
    bad = CliRunner().invoke(app, ["export", str(tmp_path / "nothing"), "--foxglove", str(tmp_path / "y.mcap")])
    assert bad.exit_code == 2 and "run.json" in bad.output
    bad = CliRunner().invoke(app, ["export", str(sim_run), "--foxglove", str(tmp_path / "y.txt")])
    assert bad.exit_code == 2 and ".mcap" in bad.output
    bad = CliRunner().invoke(app, ["view", str(sim_run), "--port", "0", "--rate", "-1"])
    assert bad.exit_code == 2 and "--rate" in bad.output


def test_view_ends_cleanly_on_interrupt(sim_run):
    """`navscope view` is serve_run: an interrupt (Ctrl-C) stops the server and returns."""
    import _thread

    from navscope.foxglove import serve_run

    started = threading.Event()
    servers = []
    backstop = threading.Event()  # ends the serve loop if the interrupt were lost, so the test fails, not hangs
    backstop_timer = threading.Timer(10.0, backstop.set)
    backstop_timer.daemon = True

    def on_start(srv):
        servers.append(srv)
        started.set()
        threading.Timer(0.2, _thread.interrupt_main).start()
        backstop_timer.start()

    # the handler a fresh `navscope view` process has (a library loaded earlier in this worker, an asyncio
    # runner for one, may have left another one installed)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        t = time.monotonic()
        serve_run(sim_run, port=0, rate=10.0, on_start=on_start, stop=backstop)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not backstop.is_set(), "the interrupt did not stop the server"
    assert started.is_set() and time.monotonic() - t < 3.0
    assert not servers[0]._thread.is_alive()
    backstop_timer.cancel()


def test_streams_of_a_run_leave_out_empty_topics(sim_run):
    names = {s.topic for s in streams(load_scene(sim_run))}
    assert "/ground-truth/error" not in names and "/map/ground_truth" in names


# ------------------------------------------------------------------------------------------ README, report
README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_foxglove_commands_run_as_written(sim_run):
    """The README's two commands on a run: export writes the file and the layout; view serves until Ctrl-C
    (SIGINT) and then ends with exit code 0."""
    import re
    import shlex
    import signal
    import subprocess
    import sys

    from typer.testing import CliRunner

    from navscope.cli import app

    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Look at a run in Foxglove") :]
    block = re.search(r"```bash\n(.*?)```", section, flags=re.S).group(1)
    cmds = [shlex.split(line.split("#", 1)[0].replace("RUN", str(sim_run))) for line in block.strip().splitlines()]
    assert [c[:2] for c in cmds] == [["navscope", "export"], ["navscope", "view"]]
    out = CliRunner().invoke(app, cmds[0][1:])
    assert out.exit_code == 0, out.output
    mcap = Path(cmds[0][cmds[0].index("--foxglove") + 1])
    assert mcap.is_file() and mcap.with_name(mcap.stem + ".layout.json").is_file()
    argv = cmds[1][1:]
    argv[argv.index("--port") + 1] = "0"  # any free port: the test must not depend on 8765 being free
    # Ctrl-C's default disposition in the child, as in a terminal (a test runner started in the background of a
    # non-interactive shell has SIGINT ignored, and a child would inherit that)
    proc = subprocess.Popen(
        [sys.executable, "-m", "navscope.cli", *argv],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        line = ""
        deadline = time.monotonic() + 20.0
        while "serving" not in line and time.monotonic() < deadline and proc.poll() is None:
            line = proc.stderr.readline()
        assert "serving" in line and "ws://127.0.0.1:" in line, line
        proc.send_signal(signal.SIGINT)
        t = time.monotonic()
        rc = proc.wait(timeout=5.0)
        assert time.monotonic() - t < 2.0
        rest = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 0 and "stopped after" in rest, rest


def test_report_names_the_export_command(sim_run):
    import shlex

    from navscope.report.build import collect_report_data

    cmd = collect_report_data(sim_run)["meta"]["foxglove_export"]
    run = str(sim_run.resolve())
    assert shlex.split(cmd) == ["navscope", "export", run, "--foxglove", run + ".mcap"]
    js = (Path(__file__).resolve().parents[1] / "python" / "navscope" / "report" / "assets" / "report.js").read_text()
    assert "D.meta.foxglove_export" in js


# ------------------------------------------------------------------------------------------ the wire form
# The export encodes its most frequent messages itself (navscope.foxglove.wire); the SDK's own objects and
# their encode() are the reference: the same bytes for any value (zeros, negative zeros, NaNs, infinities).
_FLOATS = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, math.nan, math.inf, -math.inf, 5e-324, 1e300]),
    st.floats(allow_nan=True, allow_infinity=True),
)
_TURNS = st.one_of(st.sampled_from([0.0, -0.0, math.pi, -math.pi, math.tau]), st.floats(-1e6, 1e6))
_STAMPS = st.one_of(st.sampled_from([0, 1, NS - 1, NS, 127 * NS, 128 * NS]), st.integers(0, (2**32 - 1) * NS))
_NAMES = st.text(max_size=20)


def _sdk_pose(x: float, y: float, theta: float, z: float = 0.0):
    from foxglove.messages import Pose, Quaternion, Vector3

    return Pose(
        position=Vector3(x=x, y=y, z=z),
        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0)),
    )


def _sdk_stamp(t_ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(t_ns // NS, t_ns % NS)


def _sdk_transform(t_ns: int, parent: str, child: str, x: float, y: float, theta: float):
    from foxglove.messages import FrameTransform, Quaternion, Vector3

    return FrameTransform(
        timestamp=_sdk_stamp(t_ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=x, y=y, z=0.0),
        rotation=Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0)),
    )


@given(_STAMPS, _NAMES, _NAMES, _FLOATS, _FLOATS, _TURNS, _FLOATS)
def test_one_message_in_wire_form_is_the_sdks_encoding(t_ns, frame, child, x, y, theta, z):
    from foxglove.messages import FrameTransforms, LaserScan, Odometry, PosesInFrame

    from navscope.foxglove import wire

    stamp = wire.message_field(1, wire.timestamp(t_ns))
    pose = wire.planar_pose(x, y, theta, z)
    odo = Odometry(timestamp=_sdk_stamp(t_ns), frame_id=frame, body_frame_id=child, pose=_sdk_pose(x, y, theta, z))
    assert (
        stamp + wire.string_field(2, frame) + wire.string_field(3, child) + wire.message_field(4, pose) == odo.encode()
    )
    path = PosesInFrame(timestamp=_sdk_stamp(t_ns), frame_id=frame, poses=[_sdk_pose(x, y, theta, z)] * 2)
    assert stamp + wire.string_field(2, frame) + wire.message_field(3, pose) * 2 == path.encode()
    tf = FrameTransforms(transforms=[_sdk_transform(t_ns, frame, child, x, y, theta)])
    assert wire.message_field(1, stamp + wire.transform_fields(frame, child, x, y, theta)) == tf.encode()
    ranges = [x, y, z, theta]
    scan = LaserScan(
        timestamp=_sdk_stamp(t_ns), frame_id=frame, pose=_sdk_pose(0.0, 0.0, 0.0), start_angle=x, end_angle=y,
        ranges=ranges,
    )  # fmt: skip
    raw = np.array(ranges, dtype="<f8").tobytes()
    mine = stamp + wire.string_field(2, frame) + wire.message_field(3, wire.planar_pose(0.0, 0.0, 0.0))
    assert mine + wire.double_field(4, x) + wire.double_field(5, y) + wire.packed_doubles(6, raw) == scan.encode()
    assert wire.packed_doubles(6, b"") == LaserScan(ranges=[]).encode() == b""


@given(st.integers(0, 2**63 - 1))
def test_varints_one_at_a_time_and_many_at_once_agree(n):
    from navscope.foxglove import wire

    many = np.array([n, 0, 127, 128, n // 3, 2**32, n], dtype=np.int64)
    assert wire.messages([wire.uvarints(many)]) == [wire.varint(int(v)) for v in many]
    assert wire.varint(n)[-1] < 128 and all(b >= 128 for b in wire.varint(n)[:-1])
    assert sum((b & 0x7F) << (7 * i) for i, b in enumerate(wire.varint(n))) == n


@given(
    st.lists(st.tuples(_STAMPS, _FLOATS, _FLOATS, _TURNS, st.booleans(), st.booleans()), min_size=1, max_size=40),
    _NAMES,
)
def test_many_messages_in_wire_columns_are_the_sdks_encoding(rows, frame):
    """The block form the export writes (odometry, scans, transforms): one message per row, each field a
    column of bytes of which each message holds its own part."""
    from foxglove.messages import FrameTransforms, Odometry

    from navscope.foxglove import wire

    t, x, y, th = (np.array([r[i] for r in rows]) for i in range(4))
    there, also = (np.array([r[i] for r in rows], dtype=bool) for i in (4, 5))
    n = len(rows)
    stamp = wire.timestamps(1, t.astype(np.int64))
    frames = wire.string_field(2, "world") + wire.string_field(3, frame)
    odo = wire.messages([stamp, wire.const(n, frames), wire.message_fields(4, [wire.turned_fields(1, 2, x, y, th)])])
    for k, r in enumerate(rows):
        want = Odometry(timestamp=_sdk_stamp(r[0]), frame_id="world", body_frame_id=frame, pose=_sdk_pose(*r[1:4]))
        assert odo[k] == want.encode()
    moved = wire.turned_fields(4, 5, x, y, th)
    laser = wire.transform_fields(frame, "laser", 0.1, 0.0, 0.0)
    tf = wire.messages(
        [
            wire.message_fields(1, [stamp, wire.const(n, frames), moved], present=there),
            wire.message_fields(1, [stamp, wire.const(n, laser)], present=there),
            wire.message_fields(1, [stamp, wire.const(n, frames), moved], present=also),
        ]
    )
    for k, r in enumerate(rows):
        pose = _sdk_transform(r[0], "world", frame, *r[1:4])
        mount = _sdk_transform(r[0], frame, "laser", 0.1, 0.0, 0.0)
        want = [pose, mount] * r[4] + [pose] * r[5]
        assert tf[k] == FrameTransforms(transforms=want).encode()


@given(st.lists(_STAMPS, min_size=1, max_size=20), st.integers(0, 60), _FLOATS, _NAMES)
def test_scans_in_wire_columns_are_the_sdks_encoding(stamps, beams, value, frame):
    """A block of scans: a varying head (the stamps' varints) and a long fixed tail (the ranges, joined to
    each message's head) or a short one (taken through the mask with the head)."""
    from foxglove.messages import LaserScan

    from navscope.foxglove import wire

    n = len(stamps)
    r = np.linspace(0.0, 30.0, n * beams).reshape(n, beams)
    r[:, ::3] = value
    raw = np.ascontiguousarray(r, dtype="<f8").view(np.uint8)
    tag = wire.varint(6 << 3 | 2) + wire.varint(8 * beams) if beams else b""
    middle = wire.string_field(2, frame) + wire.double_field(4, value) + tag
    got = wire.messages([wire.timestamps(1, np.array(stamps)), wire.const(n, middle), (raw, None)])
    for k, t_ns in enumerate(stamps):
        want = LaserScan(timestamp=_sdk_stamp(t_ns), frame_id=frame, start_angle=value, ranges=r[k].tolist())
        assert got[k] == want.encode()


def test_the_protobuf_topics_are_the_sdks_encoding_of_the_runs_messages(sim_run, sim_export):
    """Every message of the topics the export encodes itself, against the SDK's objects built from the run
    as the export once built them (the scene's stamps, poses, ranges and mount)."""
    from foxglove.messages import FrameTransforms, LaserScan, Odometry, PosesInFrame
    from mcap.reader import make_reader

    from navscope.foxglove import wire
    from navscope.nav.solutions import poses_at

    scene = load_scene(sim_run)
    raw: dict[str, list[bytes]] = {}
    with sim_export[0].mcap.open("rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            raw.setdefault(ch.topic, []).append(bytes(msg.data))
    sc = scene.scans
    r = sc["ranges"].astype(float)
    ok = (r > float(sc["range_min"])) & (r < float(sc["range_max"]))
    r = np.where(ok, r, np.nan)
    a0 = float(sc["angle_min"])
    a1 = a0 + float(sc["angle_increment"]) * (r.shape[1] - 1)
    stamps = [round(float(t) * 1e9) for t in sc["t"]]
    for k in range(0, len(stamps), 7):
        want = LaserScan(
            timestamp=_sdk_stamp(stamps[k]), frame_id=laser_frame_of("ground-truth"), pose=_sdk_pose(0.0, 0.0, 0.0),
            start_angle=a0, end_angle=a1, ranges=r[k].tolist(),
        )  # fmt: skip
        assert raw["/scan"][k] == want.encode()
    mx, my, mth = (float(v) for v in scene.mount)
    cols = {n: poses_at(tr.t, tr.poses, scene.ticks) for n, tr in scene.trajectories.items()}
    for k in range(0, len(stamps), 5):
        ts = []
        for n in scene.solutions:
            if scene.trajectories[n].t[0] - 1e-9 <= sc["t"][k] <= scene.trajectories[n].t[-1] + 1e-9:
                x, y, th = cols[n][k].tolist()
                ts += [_sdk_transform(stamps[k], "world", frame_of(n), x, y, th)]
                ts += [_sdk_transform(stamps[k], frame_of(n), laser_frame_of(n), mx, my, mth)]
        assert raw["/tf"][k] == FrameTransforms(transforms=ts).encode()
    for n in scene.solutions:
        tr = scene.trajectories[n]
        for k in range(0, len(tr.t), 3):
            x, y, th = tr.poses[k].tolist()
            want = Odometry(
                timestamp=_sdk_stamp(round(float(tr.t[k]) * 1e9)), frame_id="world", body_frame_id=frame_of(n),
                pose=_sdk_pose(x, y, th),
            )  # fmt: skip
            assert raw[f"/{n}/odometry"][k] == want.encode()
        kept = {wire.planar_pose(*p) for p in tr.poses.tolist()}
        for data in raw[f"/{n}/path"]:  # each path read back and encoded again by the SDK: the same bytes
            m = _decode(PosesInFrame, data)
            poses = [_sdk_pose_of(p) for p in m.poses]
            want = PosesInFrame(timestamp=_sdk_stamp(_stamp(m)), frame_id="world", poses=poses)
            assert data == want.encode() and m.frame_id == "world"
            assert {p.encode() for p in poses} <= kept  # poses of the solution, as the SDK encodes them


@functools.cache
def _decoder(cls):
    """A decoder of the SDK's type ``cls``: the protobuf runtime with the SDK's schema."""
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory

    sc = cls.get_schema()
    return DecoderFactory().decoder_for("protobuf", Schema(id=1, name=sc.name, encoding=sc.encoding, data=sc.data))


def _decode(cls, data: bytes):
    return _decoder(cls)(data)


def _sdk_pose_of(p):
    """The SDK's Pose of a decoded one, value for value."""
    from foxglove.messages import Pose, Quaternion, Vector3

    q, v = p.orientation, p.position
    return Pose(position=Vector3(x=v.x, y=v.y, z=v.z), orientation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w))


def test_error_messages_are_json_dumps_of_the_finite_values(sim_run):
    """The error JSON, made a block at a time, is ``json.dumps`` of each message's stamp and its finite values
    (a NaN or an infinite value left out: JSON has none), whether a block has missing values or not."""
    scene = load_scene(sim_run)
    name = "encoder"
    err = scene.errors[name]
    err["err_pos_m"] = np.asarray(err["err_pos_m"], float).copy()
    err["err_pos_m"][3] = np.nan
    err["err_pos_m"][4] = np.inf
    keys = {"along_track_m": "err_long_m", "cross_track_m": "err_lat_m", "heading_deg": "err_heading_deg"}
    keys |= {"position_m": "err_pos_m", "x_m": "err_x_m", "y_m": "err_y_m"}
    for s in streams(scene):
        if s.topic.endswith("/error"):
            e = scene.errors[s.topic.split("/")[1]]
            for k in range(len(s.times)):
                t_ns = round(float(e["t"][k]) * 1e9)
                want = {"timestamp": {"sec": t_ns // NS, "nsec": t_ns % NS}}
                want |= {key: float(e[col][k]) for key, col in keys.items() if col in e and np.isfinite(e[col][k])}
                assert s.build(k) == json.dumps(want).encode()
            if s.topic == f"/{name}/error":
                assert b"position_m" not in s.build(3) + s.build(4) and b"position_m" in s.build(5)


def test_stamps_a_foxglove_timestamp_cannot_hold_are_refused_with_the_file(sim_run, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(sim_run, run)
    tum = run / "trajectories" / "encoder.tum"
    rows = [line.split() for line in tum.read_text().splitlines() if line and not line.startswith("#")]
    tum.write_text("".join(f"{float(r[0]) + 5e9:.9f} {' '.join(r[1:])}\n" for r in rows))
    with pytest.raises(InputError, match=r"encoder\.tum: stamps after 4294967295 s, the latest a Foxglove timestamp"):
        export_foxglove(run, tmp_path / "late.mcap")
    assert not (tmp_path / "late.mcap").exists()


def test_a_map_counts_every_return_placed_as_scan_points_places_it(sim_run):
    """map_points (dense, by broadcasting) against the returns of navscope.viz.figures.ScanPoints counted per
    cell with np.unique: the same cells and hits, for a solution over the whole log and for one that spans
    only its middle (some scans outside)."""
    from navscope.nav.solutions import poses_at
    from navscope.trajectory import Trajectory
    from navscope.viz.figures import ScanPoints

    scene = load_scene(sim_run)
    tr = scene.trajectories["encoder"]
    k = len(tr.t)
    scene.trajectories["middle"] = Trajectory(tr.t[k // 4 : k // 2], tr.poses[k // 4 : k // 2], name="middle")
    t = np.asarray(scene.scans["t"], float)
    scene.scans = {key: np.asarray(scene.scans[key]) for key in scene.scans}
    r = scene.scans["ranges"] = scene.scans["ranges"].astype(float)
    r[3, :5] = [np.nan, np.inf, -np.inf, 0.0, float(scene.scans["range_max"])]  # not returns
    r[5, :] = np.nan  # a scan without a return
    for name in ("encoder", "ground-truth", "middle"):
        tr = scene.trajectories[name]
        inside = (t >= tr.t.min() - 1e-9) & (t <= tr.t.max() + 1e-9)
        pts = ScanPoints(scene.scans).world(poses_at(tr.t, tr.poses, t[inside]), scene.mount, scans=inside)
        cells, hits = np.unique(np.floor(pts / 0.05).astype(np.int64), axis=0, return_counts=True)
        want = np.column_stack([(cells + 0.5) * 0.05, hits.astype(float)])
        got = map_points(scene, name)
        assert np.array_equal(got, want), name
        assert got[:, 2].sum() == pts.shape[0] > 1000
    assert 0 < map_points(scene, "middle")[:, 2].sum() < map_points(scene, "encoder")[:, 2].sum()
