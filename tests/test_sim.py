"""The testbed: physics-driven motion, sensors and the event log (short runs of small worlds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navscope import Dataset
from navscope.sim import sensors as sn
from navscope.sim import simulate, simulate_to_file
from navscope.trajectory import compose, wrap_angle

EMPTY_ROOM = """\
name: empty-room
walls:
  - [[0, 0], [8, 0], [8, 6], [0, 6], [0, 0]]
route:
  start: [3.0, 2.5, 0.4]
  waypoints: [[5.0, 3.0]]
"""

WALL_HIT = """\
name: wall-hit
walls:
  - [[0, 0], [4, 0], [4, 2], [0, 2], [0, 0]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[6.0, 1.0], [1.5, 1.5]]
  speed: 0.5
  push_time: 4.0
"""


def _aligned_odom(ds: Dataset) -> np.ndarray:
    """Encoder odometry expressed in the world, anchored at the first ground-truth pose."""
    return compose(ds.ground_truth.poses[0], ds.odom.poses)


def _drift(ds: Dataset) -> np.ndarray:
    od = _aligned_odom(ds)
    gt = ds.ground_truth.poses
    return np.hypot(od[:, 0] - gt[:, 0], od[:, 1] - gt[:, 1])


@pytest.fixture(scope="module")
def box_room() -> Dataset:
    return simulate("box-room", seed=3)


@pytest.fixture(scope="module")
def slippery() -> Dataset:
    return simulate("slippery", seed=3)


@pytest.fixture(scope="module")
def dm_mapping() -> Dataset:
    return simulate("dm-mapping", seed=1)


@pytest.fixture(scope="module")
def wall_hit() -> Dataset:
    return simulate(WALL_HIT, seed=0)


# ------------------------------------------------------------------------------------------------ motion
def test_box_room_reaches_every_waypoint(box_room):
    gt = box_room.ground_truth
    wps = np.array([w["waypoint"] for w in box_room.meta["route"]["waypoints"]])
    tol = 0.3
    for i, (x, y) in enumerate(wps):
        d = np.hypot(gt.poses[:, 0] - x, gt.poses[:, 1] - y).min()
        assert d < tol + 0.02, f"waypoint {i} ({x}, {y}) missed by {d:.2f} m"
    assert all(w["reached"] and not w["gave_up"] for w in box_room.meta["route"]["waypoints"])
    # the robot drove at about the cruise speed, not faster than a P2AT can
    speed = np.hypot(gt.extra["vx"], gt.extra["vy"])
    assert 0.4 < speed.max() < 0.72
    # it stays on the floor
    assert np.all(np.abs(gt.extra["z"] - 0.11) < 0.01)
    assert not [e for e in box_room.events if e.kind == "contact"]


def test_streams_shapes_and_models(box_room):
    ds = box_room
    n = len(ds.ground_truth)
    assert len(ds.odom) == len(ds.wheels) == len(ds.imu) == n
    assert np.allclose(np.diff(ds.ground_truth.t), 0.02)
    assert np.allclose(np.diff(ds.scans.t), 0.1)
    assert ds.scans.n_beams == 181 and math.isclose(ds.scans.fov, math.pi)
    assert ds.scans.range_max == 20.0 and ds.scans.range_min == 0.1
    assert np.allclose(np.diff(ds.ins.t), 0.2)
    for key in ("z", "roll", "pitch"):
        assert key in ds.ground_truth.extra and key in ds.ins.extra
    models = ds.meta["models"]
    for key in ("robot", "laser", "encoders", "imu", "ins"):
        assert key in models
    assert ds.laser_mount == (0.15, 0.0, 0.0)
    assert 12.0 <= models["robot"]["mass"] <= 14.0
    assert ds.meta["world_name"] == "box-room" and ds.meta["seed"] == 3 and "walls:" in ds.meta["world"]
    # laser ranges are quantised to 1 cm
    r = ds.scans.ranges
    assert np.allclose(r * 100, np.round(r * 100), atol=1e-6)


def test_laser_ranges_match_the_analytic_distances_before_noise():
    ds = simulate(EMPTY_ROOM, seed=0, duration=0.1, overrides={"laser.noise": 0.0})
    x, y, th = ds.ground_truth.poses[0]
    mx, my, myaw = ds.laser_mount
    lx, ly = x + math.cos(th) * mx - math.sin(th) * my, y + math.sin(th) * mx + math.cos(th) * my
    a = th + myaw + ds.scans.angles
    c, s = np.cos(a), np.sin(a)
    # inner faces of the 0.1 m thick walls around [0, 8] x [0, 6]
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (7.95 - lx) / c, (0.05 - lx) / c)
        ty = np.where(s > 0, (5.95 - ly) / s, (0.05 - ly) / s)
    expected = np.minimum(np.where(np.abs(c) > 1e-12, tx, np.inf), np.where(np.abs(s) > 1e-12, ty, np.inf))
    got = ds.scans.ranges[0]
    assert np.all(ds.scans.valid_mask()[0])
    assert np.max(np.abs(got - expected)) < 0.01


def test_laser_noise_is_the_configured_sigma():
    quiet = simulate(EMPTY_ROOM, seed=0, duration=0.5, overrides={"laser.noise": 0.0})
    noisy = simulate(EMPTY_ROOM, seed=0, duration=0.5, overrides={"laser.noise": 0.05})
    diff = (noisy.scans.ranges - quiet.scans.ranges).ravel()
    assert 0.045 < diff.std() < 0.055
    # the motion does not depend on the sensor parameters
    assert np.array_equal(quiet.ground_truth.poses, noisy.ground_truth.poses)


def test_no_return_is_range_max_and_invalid():
    ds = simulate("corridor", seed=0, duration=0.3)
    r = ds.scans.ranges
    # looking down a 50 m corridor, the beams along its axis return nothing
    assert np.any(r == 20.0)
    assert not ds.scans.valid_mask()[r == 20.0].any()


# ------------------------------------------------------------------------------------------------ wall hit
def test_wall_hit_gives_a_contact_and_encoder_error_grows_while_the_robot_stands(wall_hit):
    ds = wall_hit
    contacts = [e for e in ds.events if e.kind == "contact"]
    assert len(contacts) == 1
    c = contacts[0]
    assert c.t_end - c.t_start > 3.0 and c.magnitude > 50.0
    assert c.pose[0] > 3.5  # against the wall at x = 4
    assert any("wall" in g for g in c.detail["with"])
    gt = ds.ground_truth
    i0, i1 = np.searchsorted(gt.t, [c.t_start + 0.5, c.t_end - 0.5])
    moved_gt = np.hypot(*(gt.poses[i1, :2] - gt.poses[i0, :2]))
    od = _aligned_odom(ds)
    moved_odo = np.hypot(*(od[i1, :2] - od[i0, :2]))
    assert moved_gt < 0.02
    assert moved_odo > 1.0
    drift = _drift(ds)
    assert drift[i1] - drift[i0] > 1.0
    # the wheels kept turning: a slip event over the push
    slips = [e for e in ds.events if e.kind == "slip" and e.t_start < c.t_end and e.t_end > c.t_start]
    assert slips and max(e.magnitude for e in slips) > 0.3
    # the route went on: the next waypoint was reached
    wps = ds.meta["route"]["waypoints"]
    assert wps[0]["gave_up"] and wps[1]["reached"]


EXACT_ENCODERS = {"encoders.scale_error": 0.0, "encoders.track_error": 0.0, "encoders.diameter_ratio": 1.0}


def test_slippery_floor_drifts_more_than_box_room(box_room, slippery):
    # with the default (systematically wrong) odometry both drift, by amounts of the same order as the slip's,
    # which may add or cancel; with exact encoders and the same start and speed, all of the drift is the
    # physics' wheel slip
    exact = {**EXACT_ENCODERS, "operator.variability": 0.0}
    d_box0 = _drift(simulate("box-room", seed=0, overrides=exact))
    d_slip0 = _drift(simulate("slippery", seed=0, overrides=exact))
    assert d_slip0[-1] > 5.0 * d_box0[-1]
    assert d_slip0.mean() > 3.0 * d_box0.mean()
    # and the same route was driven
    assert abs(box_room.duration() - slippery.duration()) < 5.0


def test_encoder_systematic_errors_borenstein(box_room):
    enc = box_room.meta["models"]["encoders"]
    # drawn per robot around the nominal values of an uncalibrated P2AT-class robot
    assert 0.9 < enc["E_b"] < 1.0 and 1.0 < enc["E_d"] < 1.01
    assert enc["configured_track"] == pytest.approx(enc["E_b"] * enc["effective_track"])
    other = simulate("box-room", seed=4, duration=2.0).meta["models"]["encoders"]
    assert other["E_b"] != enc["E_b"] and other["E_d"] != enc["E_d"]
    base = {**EXACT_ENCODERS, "operator.variability": 0.0}
    exact = simulate("box-room", seed=3, overrides=base)
    e_b = -0.05
    wide = simulate("box-room", seed=3, overrides={**base, "encoders.track_error": e_b})
    e_d = 1.01
    ratio = simulate("box-room", seed=3, overrides={**base, "encoders.diameter_ratio": e_d})
    # the same physics (the odometry model does not drive the robot)
    assert np.array_equal(exact.ground_truth.poses, wide.ground_truth.poses)
    h0 = np.unwrap(exact.odom.poses[:, 2])
    # E_b: the heading error grows with the amount turned, by (1 / E_b - 1) of it
    truth = np.unwrap(exact.ground_truth.poses[:, 2]) - exact.ground_truth.poses[0, 2]
    err0 = h0 - truth
    err_b = np.unwrap(wide.odom.poses[:, 2]) - truth
    turned = np.cumsum(np.abs(np.diff(truth, prepend=truth[0])))
    assert turned[-1] > 1.5 * math.pi
    slope = np.polyfit(truth, err_b - err0, 1)[0]
    assert slope == pytest.approx(1.0 / (1.0 + e_b) - 1.0, rel=0.02)
    assert abs(err_b[-1]) > 3.0 * abs(err0[-1]) and abs(err_b[-1]) > 0.03 * abs(truth[-1])
    # E_d: a straight drive looks like a curve, 2 (E_d - 1) / (E_d + 1) / b rad per metre driven
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(exact.odom.poses[:, :2], axis=0).T))])
    b = ratio.meta["models"]["odometry"]["configured_track"]
    curve = np.unwrap(ratio.odom.poses[:, 2]) - h0
    assert curve[-1] == pytest.approx(2 * (e_d - 1) / (e_d + 1) / b * s[-1], rel=0.05)
    assert curve[-1] > 0.02


# ------------------------------------------------------------------------------------------------ INS, encoders
def test_ins_heading_error_grows_with_the_amount_turned(box_room):
    ds = box_room
    gt_t = ds.ground_truth.t
    k = np.searchsorted(gt_t, ds.ins.t)
    true_yaw = ds.ground_truth.poses[k, 2]
    err = wrap_angle(ds.ins.poses[:, 2] - true_yaw)
    d_true = np.abs(wrap_angle(np.diff(true_yaw)))
    d_err = np.abs(np.diff(err))
    # per tick, the heading error changes only in proportion to the rotation (|N(mu, 0.05)| < 0.3)
    assert np.all(d_err <= 0.3 * d_true + 1e-9)
    # turning ticks add far more heading error than straight ones
    straight = d_true < 0.005
    turning = d_true > 0.05
    assert straight.sum() > 20 and turning.sum() > 10
    assert d_err[turning].mean() > 10 * d_err[straight].mean()


def test_ins_model_statistics_follow_sigma_sqrt_sum_of_squares():
    rng = np.random.default_rng(7)
    n = 200
    model = sn.InsModel(drifting=False)
    # one turn of pi/2 in 20 ticks and a straight drive of 5 m
    yaw = np.concatenate([np.linspace(0, math.pi / 2, 21), np.full(20, math.pi / 2)])
    rpy = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw])
    pos = np.zeros((len(yaw), 3))
    pos[21:, 1] = np.linspace(0.25, 5.0, 20)
    errs = []
    for _ in range(n):
        p, a, _b = sn.ins(pos, rpy, model, rng)
        errs.append(a[-1, 2] - yaw[-1])
    expected = 0.05 * math.sqrt(20 * (math.pi / 2 / 20) ** 2)
    assert abs(np.std(errs) / expected - 1.0) < 0.15
    # a larger turn, a larger error
    errs2 = []
    yaw2 = np.linspace(0, 2 * math.pi, 41)
    rpy2 = np.column_stack([np.zeros_like(yaw2), np.zeros_like(yaw2), yaw2])
    for _ in range(n):
        _p, a, _b = sn.ins(np.zeros((41, 3)), rpy2, model, rng)
        errs2.append(wrap_angle(a[-1, 2] - yaw2[-1]))
    assert np.std(errs2) > 1.5 * np.std(errs)


def test_encoders_tick_resolution_and_scale_error(box_room):
    w = box_room.wheels
    res = box_room.meta["models"]["encoders"]["resolution"]
    ticks = w.position / res
    assert np.allclose(ticks, np.round(ticks), atol=1e-6)
    scale = np.array(box_room.meta["models"]["encoders"]["scale"])
    assert np.all(np.abs(scale) <= 0.005) and np.any(scale != 0)


# ------------------------------------------------------------------------------------------------ dm-mapping
def test_dm_mapping_run_and_its_events(dm_mapping):
    ds = dm_mapping
    T = ds.duration()
    assert 220 < T < 290
    kinds = {e.kind for e in ds.events}
    assert {"contact", "slip", "bump", "tilt", "laser_fault", "mover_in_view"} <= kinds
    contacts = [e for e in ds.events if e.kind == "contact" and e.magnitude > 100]
    assert len(contacts) == 1
    assert 0.65 * T < contacts[0].t_start < 0.85 * T
    # the dropout: every beam is "no return" for the fault's scans
    fault = [e for e in ds.events if e.kind == "laser_fault"][0]
    a, b = fault.detail["scans"]
    assert b - a == 10 and np.all(ds.scans.ranges[a:b] == 20.0)
    assert not ds.scans.valid_mask()[a:b].any()
    # bumps tilt the body (and its scan plane) by several degrees
    bumps = [e for e in ds.events if e.kind == "bump"]
    assert len(bumps) >= 3 and max(e.detail["peak_pitch"] for e in bumps) > 0.08
    tilts = [e for e in ds.events if e.kind == "tilt"]
    assert all(any(b.t_start - 0.5 <= t.t_start <= b.t_end for b in bumps) for t in tilts)
    # nose down, the tilted scan plane sees the floor
    assert max(t.detail["floor_beams"] for t in tilts) > 50
    assert min(t.detail["floor_beams"] for t in tilts) == 0
    # movers are seen by the laser
    movers = [e for e in ds.events if e.kind == "mover_in_view"]
    assert {e.detail["mover"] for e in movers} == {0, 1}
    assert all(e.detail["min_range"] <= 20.0 for e in movers)
    for e in ds.events:
        assert e.t_end >= e.t_start and len(e.pose) == 3


# ------------------------------------------------------------------------------------------------ reproducibility
def test_same_world_and_seed_give_identical_arrays():
    a = simulate("dm-mapping", seed=5, duration=6.0)
    b = simulate("dm-mapping", seed=5, duration=6.0)
    c = simulate("dm-mapping", seed=6, duration=6.0)
    for name in ("scans", "odom", "wheels", "imu", "ins", "ground_truth"):
        sa, sb = getattr(a, name), getattr(b, name)
        for field in ("t", "ranges", "poses", "position", "gyro", "accel"):
            if hasattr(sa, field):
                assert np.array_equal(getattr(sa, field), getattr(sb, field)), f"{name}.{field}"
    assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]
    assert not np.array_equal(a.scans.ranges, c.scans.ranges)
    # seeds vary the trial (start pose, operator speed) a little; without operator variability only the sensors
    d_gt = np.abs(a.ground_truth.poses - c.ground_truth.poses).max()
    assert 1e-4 < d_gt < 0.5
    a0 = simulate("dm-mapping", seed=5, duration=3.0, overrides={"operator.variability": 0})
    c0 = simulate("dm-mapping", seed=6, duration=3.0, overrides={"operator.variability": 0})
    assert np.array_equal(a0.ground_truth.poses, c0.ground_truth.poses)
    assert not np.array_equal(a0.odom.poses, c0.odom.poses)


def test_same_world_and_seed_give_the_same_file_byte_for_byte(tmp_path):
    a = simulate_to_file("box-room", seed=3, out=tmp_path / "a.mcap", duration=4.0)
    b = simulate_to_file("box-room", seed=3, out=tmp_path / "b.mcap", duration=4.0)
    c = simulate_to_file("box-room", seed=4, out=tmp_path / "c.mcap", duration=4.0)
    assert a.read_bytes() == b.read_bytes()  # nothing in the container depends on the wall clock
    assert a.read_bytes() != c.read_bytes()


def test_overrides_change_what_they_name():
    base = simulate("box-room", seed=0, duration=4.0)
    fast = simulate("box-room", seed=0, duration=4.0, overrides={"laser.rate": 20.0})
    assert len(fast.scans) == 2 * len(base.scans) - 1
    slow = simulate("box-room", seed=0, duration=4.0, overrides={"drive.speed": 0.25})
    dist = lambda ds: np.sum(np.hypot(*np.diff(ds.ground_truth.poses[:, :2], axis=0).T))  # noqa: E731
    assert dist(slow) < 0.7 * dist(base)
    icy = simulate("box-room", seed=0, duration=4.0, overrides={"floor.friction": 0.1})
    assert icy.meta["physics"]["floor_friction"] == 0.1
    assert not np.array_equal(icy.ground_truth.poses, base.ground_truth.poses)


def test_simulate_to_file_writes_a_dataset_that_reads_back(tmp_path):
    from navscope import io

    out = simulate_to_file("box-room", seed=2, out=tmp_path / "box.mcap", duration=3.0, rate_laser=10.0, progress=False)
    assert out.exists() and out.stat().st_size > 0
    ds = io.load(out)
    ref = simulate("box-room", seed=2, duration=3.0)
    assert len(ds.scans) == len(ref.scans)
    assert np.allclose(ds.scans.ranges, ref.scans.ranges, atol=1e-5)
    assert np.allclose(ds.ground_truth.poses, ref.ground_truth.poses, atol=1e-6)
    assert ds.meta.get("world_name") == "box-room"


def test_cli_simulate_writes_the_file_and_refuses_bad_worlds(tmp_path):
    from typer.testing import CliRunner

    from navscope.cli import app

    runner = CliRunner()
    out = tmp_path / "c.mcap"
    res = runner.invoke(
        app,
        [
            "simulate",
            "--world",
            "corridor",
            "--seed",
            "1",
            "--out",
            str(out),
            "--duration",
            "2",
            "--set",
            "laser.noise=0.01",
        ],
    )
    assert res.exit_code == 0, res.output
    assert out.exists() and out.stat().st_size > 1000
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nwalls:\n  - [[0, 0]]\nroute: {start: [1, 1, 0], waypoints: [[2, 2]]}\n")
    res = runner.invoke(app, ["simulate", "--world", str(bad), "--out", str(tmp_path / "x.mcap")])
    assert res.exit_code == 2
    assert "walls[0]" in res.output and "at least 2 points" in res.output
    res = runner.invoke(
        app, ["simulate", "--world", "corridor", "--out", str(tmp_path / "y.mcap"), "--set", "laser.noise"]
    )
    assert res.exit_code == 2 and "KEY=VALUE" in res.output


def test_degenerate_views_of_corridor_and_round_room(box_room):
    corridor = simulate("corridor", seed=0, duration=10.0)
    ev = [e for e in corridor.events if e.kind == "degenerate_view"]
    assert ev and ev[0].detail["axis"] == "x" and ev[0].t_end - ev[0].t_start > 8.0
    room = simulate("round-room", seed=0, duration=10.0)
    ev = [e for e in room.events if e.kind == "degenerate_view"]
    assert ev and ev[0].detail["axis"] == "rotation"
    assert not [e for e in box_room.events if e.kind == "degenerate_view"]


FAULTS = """\
name: faults
walls:
  - [[0, 0], [10, 0], [10, 6], [0, 6], [0, 0]]
movers:
  - {box: {size: [0.4, 0.3]}, path: [[6, 1], [8, 1], [8, 5], [6, 5]], speed: 0.6, loop: true}
route:
  start: [1.0, 3.0, 0.0]
  waypoints: [[4.0, 3.0]]
  speed: 0.3
faults:
  - {sensor: laser, at: 0.5, duration: 0.5, kind: dropout}
  - {sensor: laser, at: 1.5, duration: 0.5, kind: freeze}
  - {sensor: laser, at: 2.5, duration: 0.5, kind: noise, magnitude: 0.1}
  - {sensor: laser, at: 3.5, duration: 0.5, kind: partial, magnitude: 0.5}
"""


def test_every_laser_fault_kind_and_a_looping_box_mover():
    ds = simulate(FAULTS, seed=4, duration=5.0)
    no_faults = FAULTS[: FAULTS.index("faults:")]
    clean = simulate(no_faults, seed=4, duration=5.0, overrides={"laser.noise": 0.0})
    faults = {e.detail["fault"]: e for e in ds.events if e.kind == "laser_fault"}
    assert set(faults) == {"dropout", "freeze", "noise", "partial"}
    r = ds.scans.ranges
    a, b = faults["dropout"].detail["scans"]
    assert b - a == 5 and np.all(r[a:b] == 20.0)
    a, b = faults["freeze"].detail["scans"]
    assert np.all(r[a:b] == r[a - 1])
    a, b = faults["noise"].detail["scans"]
    assert 0.07 < np.std(r[a:b] - clean.scans.ranges[a:b]) < 0.13
    a, b = faults["partial"].detail["scans"]
    lost = np.mean(r[a:b] == 20.0)
    assert 0.35 < lost < 0.65
    # outside the faults the scans are the normal noisy ones
    assert np.std(r[12:15] - clean.scans.ranges[12:15]) < 0.01
    movers = [e for e in ds.events if e.kind == "mover_in_view"]
    assert movers and movers[0].detail["mover"] == 0


def test_the_design_example_world_runs_with_every_key():
    from test_sim_world import GOOD

    ds = simulate(GOOD, seed=0, duration=42.0)
    kinds = {e.kind for e in ds.events}
    # the box at (5, 1) stands on the route: the robot runs into it, pushes, and the route goes on
    contact = [e for e in ds.events if e.kind == "contact"]
    assert contact and "obstacle0" in contact[0].detail["with"]
    assert ds.meta["route"]["waypoints"][0]["gave_up"]
    assert "laser_fault" in kinds
    # both waypoints lie behind the box or a wall: the route ends and the robot stands
    assert ds.meta["route"]["waypoints"][1]["gave_up"]
    assert np.ptp(ds.ground_truth.poses[-500:, 0]) < 1e-3
