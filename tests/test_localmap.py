"""Odometry against a local map (``map = "local"``, ``vo-plicp-map``): the keyframe rule, the radius and memory
bounds, the map kept across a revisit, block-wise runs equal to one call, and the meta-data of a chained VO."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from navscope import _core
from navscope.errors import ConfigError, InputError
from navscope.icp.matching import DIAGNOSTIC_COLUMNS, ITERATION_COLUMNS
from navscope.icp.params import IcpParams
from navscope.nav import run_solutions
from navscope.nav.solutions import DEFAULT_VO, MAP_VO, VoSolution, builtin_solutions
from navscope.nav.synthetic import room_dataset
from navscope.trajectory import wrap_angle


@pytest.fixture(scope="module")
def loop():
    """More than one lap of the synthetic room's loop (about 16 m a lap at 0.4 m/s): the second lap revisits."""
    return room_dataset(duration=48.0, seed=5)


def _params(**kw):
    return IcpParams.for_variant("plicp-at", map="local", guess_policy="constant-velocity", **kw).to_core()


def _push(ds, params, blocks=(None,)):
    m = _core.MapOdometry("plicp-at", params)
    s = ds.scans
    cuts = [0, *[b for b in blocks if b is not None], len(s)]
    poses, diags = [], []
    for a, b in zip(cuts[:-1], cuts[1:]):
        p, d, it = m.extend_polar(
            np.ascontiguousarray(s.ranges[a:b]), s.angle_min, s.angle_increment, s.range_min, s.range_max
        )
        poses.append(np.asarray(p))
        diags.append(d)
    return m, np.vstack(poses), diags


def _expected_keyframes(poses, dist, angle):
    kf = [0]
    for k in range(1, len(poses)):
        last = poses[kf[-1]]
        d = np.hypot(*(poses[k, :2] - last[:2]))
        if d > dist or abs(wrap_angle(poses[k, 2] - last[2])) > angle:
            kf.append(k)
    return kf


def test_keyframe_rule_radius_and_revisit(loop):
    # keyframes are placed on the map track, which is the estimate given out with map_gain 1
    p = _params(keyframe_distance=0.4, keyframe_angle=0.3, map_radius=2.0, map_keyframes=6, map_gain=1.0)
    m, poses, _ = _push(loop, p)
    stored, active = m.keyframes
    # a keyframe at the first scan, then when the robot has moved more than 0.4 m or turned more than 0.3 rad
    # since the last one
    assert stored == _expected_keyframes(poses, 0.4, 0.3)
    # the model: at most map_keyframes keyframes, all within map_radius of the newest (the robot's last keyframe)
    assert 1 < len(active) <= 6 and active[0] == stored[-1]
    here = poses[stored[-1], :2]
    assert all(np.hypot(*(poses[k, :2] - here)) <= 2.0 for k in active)
    # the second lap matches against the first: keyframes from the first lap are in the model at the end
    lap = int(np.argmax(np.hypot(*(poses[:, :2] - poses[0, :2]).T) > 3.0))
    first_lap_end = lap + int(np.argmax(np.hypot(*(poses[lap:, :2] - poses[0, :2]).T) < 1.0))
    assert any(k < first_lap_end for k in active), (active, first_lap_end)


def test_memory_bound_drops_the_farthest(loop):
    p = _params(keyframe_distance=0.3, map_capacity=10, map_keyframes=4, map_radius=50.0, map_gain=1.0)
    m, poses, _ = _push(loop, p)
    stored, active = m.keyframes
    assert len(stored) == 10
    assert set(active) <= set(stored)
    # what is left is near the robot: the ten keyframes nearest to the last one, never more
    every = _expected_keyframes(poses, 0.3, IcpParams().keyframe_angle)
    assert len(every) > 10 and stored[-1] == every[-1]


def test_blocks_give_the_poses_of_one_call(loop):
    p = _params()
    _, one, d1 = _push(loop, p)
    _, three, d3 = _push(loop, p, blocks=(50, 51, 200))
    np.testing.assert_array_equal(one, three)
    assert len(d1[0]["pair"]) == len(loop.scans) - 1 == sum(len(d["pair"]) for d in d3)


def test_map_odometry_refuses_the_chained_policy():
    with pytest.raises(ValueError, match="map"):
        _core.MapOdometry("plicp-at", {"map": "none"})
    with pytest.raises(ValueError, match="map"):
        _core.MapOdometry("plicp-at", {"map": "global"})
    with pytest.raises(ConfigError, match="map"):
        IcpParams.make(map="global")
    with pytest.raises(ConfigError, match="map_radius"):
        IcpParams.make(map_radius=0.0)


def test_vo_plicp_map_is_a_vo_solution_with_the_same_tables(loop, tmp_path):
    assert "vo-plicp-map" in builtin_solutions() and "vo-plicp-map" in MAP_VO
    assert "vo-plicp-map" not in DEFAULT_VO
    run = run_solutions(loop, tmp_path / "r", solutions="ground-truth,vo-plicp-at,vo-plicp-map")
    meta = json.loads((run / "run.json").read_text())
    sm = meta["solution_meta"]["vo-plicp-map"]
    assert sm["params"]["map"] == "local" and meta["solution_meta"]["vo-plicp-at"]["params"]["map"] == "none"
    assert sm["local_map"]["keyframes_stored"] > 10
    for name in ("vo-plicp-at", "vo-plicp-map"):
        d = pq.read_table(run / "diagnostics" / f"{name}.parquet")
        it = pq.read_table(run / "iterations" / f"{name}.parquet")
        # one set of column names for every solution: the core's, and the columns the run adds
        assert set(d.column_names) - set(DIAGNOSTIC_COLUMNS) == {"t", "t_prev", "weak_world_x", "weak_world_y"}
        assert set(DIAGNOSTIC_COLUMNS) <= set(d.column_names), name
        assert set(ITERATION_COLUMNS) <= set(it.column_names), name
        assert d.num_rows == len(loop.scans) - 1
    d = pq.read_table(run / "diagnostics" / "vo-plicp-map.parquet").to_pydict()
    assert np.mean(d["converged"]) > 0.95
    # the increments read as a chained pair's: close to the chained estimate of the same pair
    c = pq.read_table(run / "diagnostics" / "vo-plicp-at.parquet").to_pydict()
    assert np.median(np.abs(np.subtract(d["dx"], c["dx"]))) < 0.01
    assert np.median(np.abs(np.subtract(d["dtheta"], c["dtheta"]))) < np.radians(0.5)


def test_map_policy_for_every_variant(loop, tmp_path):
    sol = VoSolution("interp-at")
    out = sol.run(loop, {"map": "local"}, None)
    assert out.meta["params"]["map"] == "local" and "local_map" in out.meta
    run = run_solutions(loop, tmp_path / "r", solutions="ground-truth,vo-nn-at", map_policy="local")
    meta = json.loads((run / "run.json").read_text())
    assert meta["solution_meta"]["vo-nn-at"]["params"]["map"] == "local"
    with pytest.raises(InputError, match="map"):
        run_solutions(loop, tmp_path / "bad", solutions="ground-truth,vo-nn-at", map_policy="global")


def test_cli_map_option(tmp_path):
    import subprocess
    import sys

    from navscope.io import save

    save(room_dataset(duration=6.0, seed=2), tmp_path / "room.mcap")
    base = [sys.executable, "-m", "navscope.cli", "run", str(tmp_path / "room.mcap"), "--solutions", "vo-plicp-at"]
    out = subprocess.run(base + ["--out", str(tmp_path / "RUN"), "--map", "local"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    meta = json.loads((tmp_path / "RUN" / "run.json").read_text())
    assert meta["solution_meta"]["vo-plicp-at"]["params"]["map"] == "local"
    bad = subprocess.run(base + ["--out", str(tmp_path / "BAD"), "--map", "global"], capture_output=True, text=True)
    assert bad.returncode == 2 and "map" in bad.stderr and not (tmp_path / "BAD").exists()
