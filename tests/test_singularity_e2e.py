"""End to end on short simulated worlds: simulate, run the solutions, identify the singularities."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from navscope.nav import run_solutions
from navscope.sim import simulate
from navscope.singularity import SingularityMonitor, detect_run
from navscope.singularity._rundir import load_run
from navscope.singularity.meta import monitor_inputs

SOLS = ["ground-truth", "encoder", "ins", "vo-interp-at"]
VO = "vo-interp-at"

WALL_WORLD = """
name: wall-hit
walls:
  - [[0, 0], [8, 0], [8, 5], [0, 5], [0, 0]]
obstacles:
  - {box: {center: [3.0, 3.8], size: [0.6, 0.4], yaw: 0.3}}
  - {cylinder: {center: [5.0, 1.0], radius: 0.2}}
  - {box: {center: [6.5, 4.2], size: [0.5, 0.5], yaw: 0.6}}
route:
  start: [1.0, 2.5, 0.0]
  waypoints: [[9.0, 2.5]]    # behind the east wall: the robot runs into it and keeps pushing
  speed: 0.5
  push_time: 4.0
"""

DROPOUT_WORLD = """
name: dropout-room
walls:
  - [[0, 0], [8, 0], [8, 6], [0, 6], [0, 0]]
obstacles:
  - {box: {center: [4.0, 3.0], size: [0.8, 0.5], yaw: 0.3}}
  - {cylinder: {center: [6.0, 1.5], radius: 0.2}}
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[4.5, 1.2], [6.8, 3.0], [5.5, 5.0]]
  speed: 0.5
faults:
  - {sensor: laser, at: 6.0, duration: 1.0, kind: dropout}
"""


def _run(tmp_path, world, duration, name, seed=0, solutions=SOLS):
    ds = simulate(world, seed=seed, duration=duration)
    run = run_solutions(ds, tmp_path / name, solutions=solutions)
    return ds, run


@pytest.fixture(scope="module")
def wall_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("wall"), WALL_WORLD, 18.0, "wall")


def _of(res, sol, cause=None):
    return [e for e in res.events if e.solution == sol and (cause is None or e.cause == cause)]


def test_corridor_weak_direction_along_its_axis(tmp_path):
    ds, run = _run(tmp_path, "corridor", 15.0, "corridor")
    res = detect_run(run, dataset=ds)
    deg = _of(res, VO, "degenerate-geometry")
    assert deg, res.events
    e = max(deg, key=lambda e: e.t_end_s - e.t_start_s)
    assert e.details["axis"] == "x" and "meta-data" in e.detectors
    assert abs(e.details["direction_world"][0]) > 0.97
    assert e.t_end_s - e.t_start_s > 8.0  # flagged for most of the drive down the corridor


def test_feature_rich_room_nothing(tmp_path):
    ds, run = _run(tmp_path, "box-room", 20.0, "room", solutions=["ground-truth", "encoder", "ins", VO, "vo-plicp-at"])
    res = detect_run(run, dataset=ds)
    assert not [e for e in res.events if e.solution.startswith("vo-")], res.events
    assert not [e for e in res.events if e.cause == "unexplained"]


def test_wall_contact_with_ground_truth(wall_run):
    ds, run = wall_run
    contact = [e for e in ds.events if e.kind == "contact"]
    assert contact, "the route must run the robot into the wall"
    res = detect_run(run, score=True, dataset=ds)
    enc = _of(res, "encoder", "wall-contact")
    assert len(enc) == 1
    e = enc[0]
    assert "ground-truth" in e.detectors and "meta-data" in e.detectors
    c = contact[0]
    assert c.t_start - 0.5 <= e.t_start_s <= c.t_start + 1.0
    assert abs(e.pose.x_m - 7.6) < 0.4  # against the east wall (x = 8 minus half the robot)
    s = res.score["detectors"]["ground-truth"]["solutions"]["encoder"]
    assert s["recall"] == 1.0 and s["precision"] == 1.0 and s["cause_accuracy"] == 1.0


def test_wall_contact_from_meta_data_alone(wall_run, tmp_path):
    ds, run = wall_run
    blind = tmp_path / "blind"
    shutil.copytree(run, blind)
    (blind / "trajectories" / "ground-truth.tum").unlink()
    for p in (blind / "errors").glob("*"):
        p.unlink()
    (blind / "evaluation.json").unlink(missing_ok=True)  # written only when another test evaluated the run
    info = json.loads((blind / "run.json").read_text())
    info["has_ground_truth"] = False
    info["solutions"] = [s for s in info["solutions"] if s != "ground-truth"]
    (blind / "run.json").write_text(json.dumps(info))
    res = detect_run(blind)
    enc = _of(res, "encoder")
    assert len(enc) == 1 and enc[0].cause == "wall-contact" and enc[0].detectors == ("meta-data",)
    assert "blocked" in enc[0].indicators


def test_laser_dropout_from_world_file_found_and_named(tmp_path):
    ds, run = _run(tmp_path, DROPOUT_WORLD, 14.0, "dropout")
    fault = [e for e in ds.events if e.kind == "laser_fault"]
    assert fault and fault[0].detail.get("fault") == "dropout"
    res = detect_run(run, score=True, dataset=ds)
    drop = _of(res, VO, "sensor-dropout")
    assert len(drop) == 1
    assert 5.8 <= drop[0].t_start_s <= 6.2 and 6.8 <= drop[0].t_end_s <= 7.4
    assert "sensor-dropout" in drop[0].indicators
    assert res.score["detectors"]["meta-data"]["solutions"][VO]["recall"] == 1.0


def test_online_monitor_agrees_with_offline_detector(wall_run):
    ds, run = wall_run
    res = detect_run(run, dataset=ds)
    rd = load_run(run)
    from navscope.singularity.detect import tilt_series

    tilt = tilt_series(rd, dataset=ds)
    mon = SingularityMonitor(VO, mount=rd.laser_mount)
    online = []
    last_t = None
    for kw in monitor_inputs(rd, VO, tilt):
        for ev in mon.update(**kw):
            online.append(ev)
            assert kw["meta"]["t"] - ev["t_end"] <= mon.delay * 0.1 + 1e-6  # at most `hold` scans late
        last_t = kw["meta"]["t"]
    online += mon.flush()
    assert last_t is not None and online
    offline = [e for e in res.events if "meta-data" in e.detectors]
    # every offline meta-data event is an online one, window and cause (fusion only adds ground-truth parts);
    # the online ones missing offline are single pairs just over the bar that fusion joined to no other
    # detector's finding, which detect() leaves out (min_severity_single)
    key = lambda e: (e["solution"], e["cause"], round(e["t_start"], 3))  # noqa: E731
    off = {(e.solution, e.cause, round(e.t_start_s, 3)) for e in offline}
    assert off <= set(map(key, online))
    for e in online:
        if key(e) not in off:
            assert e["details"]["n_steps"] == 1 and e["severity"] < 1.5, e


DATA = __import__("pathlib").Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.mark.skipif(not (DATA / "fr079" / "fr079.clf").is_file(), reason="real logs not present in ../shared/data")
def test_real_log_with_relations_as_the_reference(tmp_path):
    run = run_solutions(DATA / "fr079" / "fr079.clf", tmp_path / "fr079", solutions=["encoder", VO])
    res = detect_run(run, relations=DATA / "fr079" / "fr079.relations", score=True)
    evs = res.events
    assert evs and res.score["reference"] == "relations"
    gt = [e for e in evs if "relations" in e.detectors]
    meta = [e for e in evs if "meta-data" in e.detectors]
    assert gt and meta
    assert not [e for e in evs if "ground-truth" in e.detectors]  # there is no ground truth in a real log
    assert not [i for i in res.incidents if "ground-truth" in i.detectors]
    for e in gt:
        d = e.details["relations"]
        d = d if isinstance(d, dict) else d[0]
        assert d["reference"] == "relations"
    # times relative to the first scan
    assert res.incidents and min(i.t_start_rel_s for i in res.incidents) >= -1.0
    sc = res.score["detectors"]["meta-data"]["overall"]
    assert sc["expected_events"] > 0 and sc["precision"] is not None
    # raw wheel odometry of a real robot breaks far more often than the scan matcher
    assert len([e for e in gt if e.solution == "encoder"]) > len([e for e in gt if e.solution == VO])


BUMP_WORLD = """
name: bump-room
walls:
  - [[0, 0], [9, 0], [9, 5], [0, 5], [0, 0]]
obstacles:
  - {box: {center: [4.0, 4.0], size: [0.6, 0.4], yaw: 0.3}}
floor:
  - {bump: {center: [4.0, 2.0], radius: 0.35, height: 0.03}}
route:
  start: [1.0, 2.0, 0.0]
  waypoints: [[7.5, 2.0]]
  speed: 0.5
"""


def test_tilt_from_the_run_directory_alone(tmp_path):
    ds = simulate(BUMP_WORLD, seed=0, duration=14.0)
    run = run_solutions(ds, tmp_path / "bump", solutions=["ground-truth", "encoder", VO])
    rd = load_run(run)
    from navscope.singularity.detect import tilt_series

    # the run was made from a dataset in memory: no dataset file to reopen, the IMU comes from RUN/imu.npz
    assert rd.run["dataset"] is None and rd.run["imu"] == "imu.npz" and rd.imu is not None
    alone = tilt_series(rd)
    with_ds = tilt_series(rd, dataset=ds)
    assert alone is not None and with_ds is not None
    assert np.array_equal(alone[0], with_ds[0]) and np.allclose(alone[1], with_ds[1])
    bumps = [e for e in ds.events if e.kind == "bump"]
    assert bumps
    on = (alone[0] >= bumps[0].t_start) & (alone[0] <= bumps[0].t_end + 0.5)
    assert alone[1][on].max() > 0.03 > alone[1][alone[0] < bumps[0].t_start - 1.0].max()
    # without imu.npz and no dataset in memory: no tilt indicator rather than a failure (the dataset file is
    # never reopened)
    (run / "imu.npz").unlink()
    assert tilt_series(load_run(run)) is None
