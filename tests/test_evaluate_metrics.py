"""The evaluation metrics on hand-made trajectories whose errors are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from navscope.evaluate import metrics as M
from navscope.trajectory import Trajectory, compose, relative, wrap_angle


def circle(n=600, dt=0.1, v=0.5, w=0.1, t0=50.0):
    """Constant speed v (m/s) and turn rate w (rad/s): body poses on a circle."""
    t = t0 + dt * np.arange(n)
    s = t - t0
    r = v / w
    th = w * s
    return Trajectory(t, np.column_stack([r * np.sin(th), r * (1 - np.cos(th)), wrap_angle(th)]), name="gt")


def line(length=1000.0, ds=0.1, v=1.0):
    n = int(round(length / ds)) + 1
    x = ds * np.arange(n)
    return Trajectory(x / v, np.column_stack([x, np.zeros(n), np.zeros(n)]), name="gt")


def exact(est, gt):
    return M.associate(est, gt, method="interpolate")


def test_constant_lateral_offset_in_robot_frame():
    gt = circle()
    est = Trajectory(gt.t, compose(gt.poses, (0.0, 0.3, 0.0)))
    a = exact(est, gt)
    assert len(a) == len(gt)
    e = M.error_series(a.est, a.ref)
    np.testing.assert_allclose(e["err_lat_m"], 0.3, atol=1e-12)
    np.testing.assert_allclose(e["err_long_m"], 0.0, atol=1e-12)
    np.testing.assert_allclose(e["err_pos_m"], 0.3, atol=1e-12)
    np.testing.assert_allclose(e["err_heading_deg"], 0.0, atol=1e-12)
    # world-frame components rotate with the heading: (-0.3 sin th, 0.3 cos th)
    np.testing.assert_allclose(e["err_x_m"], -0.3 * np.sin(gt.theta), atol=1e-12)
    np.testing.assert_allclose(e["err_y_m"], 0.3 * np.cos(gt.theta), atol=1e-12)
    s = M.ate(a, "none")["trans_m"]
    assert s["rmse"] == pytest.approx(0.3, abs=1e-12) and s["max"] == pytest.approx(0.3, abs=1e-12)
    assert s["std"] == pytest.approx(0.0, abs=1e-12)


def test_longitudinal_offset_and_heading_bias():
    gt = circle()
    est = Trajectory(gt.t, compose(gt.poses, (-0.2, 0.0, 0.05)))
    e = M.error_series(est.poses, gt.poses)
    np.testing.assert_allclose(e["err_long_m"], -0.2, atol=1e-12)
    np.testing.assert_allclose(e["err_lat_m"], 0.0, atol=1e-12)
    np.testing.assert_allclose(e["err_heading_deg"], np.degrees(0.05), atol=1e-12)


def test_heading_error_is_wrapped():
    gt = Trajectory([0, 1], [[0, 0, np.pi - 0.01], [1, 0, -np.pi + 0.01]])
    est = Trajectory([0, 1], [[0, 0, -np.pi + 0.01], [1, 0, np.pi - 0.01]])
    e = M.error_series(est.poses, gt.poses)
    np.testing.assert_allclose(e["err_heading_deg"], np.degrees([0.02, -0.02]), atol=1e-12)


def test_rigid_world_offset_is_removed_by_alignment():
    gt = circle()
    T = np.array([2.0, -1.0, 0.7])
    est = gt.transformed(T)
    a = exact(est, gt)
    raw = M.ate(a, "none")["trans_m"]["rmse"]
    assert raw > 1.0
    for mode in ("se2", "first"):
        res = M.ate(a, mode)
        assert res["trans_m"]["rmse"] < 1e-9
        assert res["rot_deg"]["max"] < 1e-7
        np.testing.assert_allclose(compose(res["transform"], T), 0.0, atol=1e-9)


def test_se2_alignment_is_the_least_squares_solution():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 2)) * 5
    T = np.array([0.4, -3.0, -2.5])
    c, s = np.cos(T[2]), np.sin(T[2])
    dst = src @ np.array([[c, -s], [s, c]]).T + T[:2] + rng.normal(0, 0.05, (50, 2))
    sol = M.umeyama_se2(src, dst)

    def cost(p):
        c, s = np.cos(p[2]), np.sin(p[2])
        return np.sum((dst - (src @ np.array([[c, -s], [s, c]]).T + p[:2])) ** 2)

    base = cost(sol)
    for d in np.eye(3) * 1e-4:
        assert cost(sol + d) > base and cost(sol - d) > base
    np.testing.assert_allclose(sol, T, atol=0.05)


def test_heading_bias_growing_linearly():
    """Same positions on a straight line, heading error k t: err_heading = k t; RPE rotation = k dt per frame;
    RPE translation = 2 v dt |sin(k t_i / 2)| in closed form."""
    dt, v, k = 0.1, 1.0, 0.002
    gt = line(length=60.0, ds=v * dt, v=v)
    est = Trajectory(gt.t, np.column_stack([gt.poses[:, :2], k * gt.t]))
    a = exact(est, gt)
    e = M.error_series(a.est, a.ref)
    np.testing.assert_allclose(e["err_heading_deg"], np.degrees(k * gt.t), atol=1e-12)
    r = M.rpe(a.est, a.ref, a.t, delta=1, unit="frames")
    assert r["n"] == len(gt) - 1
    assert r["rot_deg"]["mean"] == pytest.approx(np.degrees(k * dt), rel=1e-9)
    assert r["rot_deg"]["std"] == pytest.approx(0.0, abs=1e-9)
    expected = 2 * v * dt * np.abs(np.sin(k * gt.t[:-1] / 2))
    assert r["trans_m"]["rmse"] == pytest.approx(np.sqrt(np.mean(expected**2)), rel=1e-9)
    assert r["trans_m"]["max"] == pytest.approx(expected.max(), rel=1e-9)
    # seconds delta = 1 s = 10 frames here: rotation error 10 k dt
    r1 = M.rpe(a.est, a.ref, a.t, delta=1.0, unit="seconds")
    assert r1["rot_deg"]["mean"] == pytest.approx(np.degrees(k * 1.0), rel=1e-6)


def test_kitti_scale_drift_is_its_percentage():
    """Estimated positions (1 + s) x the true ones on a straight line: every segment's error is s L."""
    gt = line(1000.0, ds=0.5)
    s = 0.02
    est = Trajectory(gt.t, np.column_stack([(1 + s) * gt.poses[:, 0], gt.poses[:, 1:]]))
    a = exact(est, gt)
    k = M.kitti_segments(a.est, a.ref)
    assert k["lengths_m"] == [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0]
    # the segment ends at the first sample beyond L: the error is s (L + 0.5) / L
    per = k["per_length"]
    for L in k["lengths_m"]:
        assert per[f"{L:g}"]["t_err_pct"] == pytest.approx(100 * s * (L + 0.5) / L, rel=1e-9)
        assert per[f"{L:g}"]["r_err_deg_per_m"] == pytest.approx(0.0, abs=1e-12)
    assert k["t_err_pct"] == pytest.approx(100 * s, rel=0.01)
    # number of segments: starts every 10 samples (5 m) with a full L after them
    assert per["800"]["n"] == len(np.arange(0, len(gt), 10)[np.arange(0, len(gt), 10) * 0.5 + 800 < 1000])


def test_kitti_short_run_uses_scaled_lengths_and_rotation_drift():
    gt = line(50.0, ds=0.05)
    kr = 0.01  # rad per metre of heading drift
    est = Trajectory(gt.t, np.column_stack([gt.poses[:, :2], kr * gt.poses[:, 0]]))
    k = M.kitti_segments(est.poses, gt.poses)
    assert k["lengths_m"] == [5.0, 10.0, 15.0, 20.0, 25.0]
    assert k["r_err_deg_per_m"] == pytest.approx(np.degrees(kr), rel=0.02)
    assert M.kitti_lengths(5000.0) == list(M.KITTI_LENGTHS)
    assert M.kitti_lengths(350.0) == [100.0, 200.0, 300.0]
    assert M.kitti_lengths(0.1) == []


def test_stats_population_std():
    s = M.stats([1.0, 2.0, 3.0, 4.0])
    assert s["std"] == pytest.approx(np.sqrt(1.25))
    assert s["rmse"] == pytest.approx(np.sqrt(7.5))
    assert (s["median"], s["min"], s["max"], s["mean"]) == (2.5, 1.0, 4.0, 2.5)
    assert all(np.isnan(v) for v in M.stats([]).values())


def test_interpolated_association_and_gaps():
    """Reference at 100 Hz, estimate at 10 Hz between its stamps: the reference is interpolated exactly for
    uniform motion; estimate stamps outside the span or across a long gap of the reference are left out."""
    t_ref = np.arange(0.0, 10.0 + 1e-9, 0.01)
    gt = Trajectory(t_ref, np.column_stack([0.5 * t_ref, 0.2 * t_ref, 0.05 * t_ref]))
    keep = (t_ref < 4.0) | (t_ref > 6.0)
    gt_gap = Trajectory(t_ref[keep], gt.poses[keep])
    t_est = np.arange(-0.5, 10.5, 0.1) + 0.005
    est = Trajectory(t_est, np.column_stack([0.5 * t_est, 0.2 * t_est, 0.05 * t_est]))
    a = M.associate(est, gt)
    assert a.t.min() >= 0 and a.t.max() <= 10.0
    assert len(a) == np.sum((t_est >= 0) & (t_est <= 10.0))
    np.testing.assert_allclose(a.est, a.ref, atol=1e-12)
    b = M.associate(est, gt_gap, max_gap=0.5)
    lo, hi = t_ref[keep][t_ref[keep] < 5].max(), t_ref[keep][t_ref[keep] > 5].min()  # the hole's ends
    assert not np.any((b.t > lo) & (b.t < hi))
    assert len(b) == len(a) - np.sum((t_est > lo) & (t_est < hi))
    np.testing.assert_allclose(b.est, b.ref, atol=1e-12)
    # invalid estimate samples are never associated
    est.valid[:20] = False
    assert M.associate(est, gt).est_index.min() >= 20


def test_completeness_counts_gaps():
    t = np.arange(0.0, 100.0 + 1e-9, 0.1)
    est = Trajectory(t, np.zeros((t.size, 3)))
    assert M.completeness(est, 0.0, 100.0) == pytest.approx(1.0)
    est.valid[(t > 30.05) & (t < 39.95)] = False  # 30.0 and 40.0 remain: 30.0 holds for one period
    assert M.completeness(est, 0.0, 100.0) == pytest.approx(1 - 9.9 / 100, abs=1e-9)
    one = Trajectory(t, np.zeros((t.size, 3)))
    one.valid[500] = False  # a single missing sample: one period of 0.1 s
    assert M.completeness(one, 0.0, 100.0) == pytest.approx(1 - 0.1 / 100, abs=1e-9)
    # the last sample holds for a period: a solution ending one period before the span still covers it
    assert M.completeness(Trajectory(t[:-1], np.zeros((t.size - 1, 3))), 0.0, 100.0) == pytest.approx(1.0)
    late = Trajectory(t[t >= 50.0], np.zeros((np.sum(t >= 50.0), 3)))
    assert M.completeness(late, 0.0, 100.0) == pytest.approx(0.5, abs=1e-9)


# --------------------------------------------------------------------------------------------- relations
def _relations_from(traj, rng, k=200, max_lag=40):
    i = rng.integers(0, len(traj) - max_lag - 1, k)
    j = i + rng.integers(1, max_lag, k)
    return traj.t[i], traj.t[j], relative(traj.poses[i], traj.poses[j])


def test_relations_from_ground_truth_give_zero_error_and_inverse_convention_does_not():
    gt = circle(n=800, dt=0.5)
    rng = np.random.default_rng(2)
    t1, t2, rel = _relations_from(gt, rng)
    m = M.relations_metric(gt, t1, t2, rel)
    assert m["matched"] == len(t1)
    assert m["all"]["trans_m"]["max"] < 1e-9 and m["all"]["rot_deg"]["max"] < 1e-7
    # the inverse convention (pose at t1 in the frame at t2) is wrong: large errors
    bad = M.relations_metric(
        gt, t1, t2, relative(gt.poses[np.searchsorted(gt.t, t2)], gt.poses[np.searchsorted(gt.t, t1)])
    )
    assert bad["all"]["trans_m"]["mean"] > 1.0
    # swapping t1 and t2 in the file without inverting rel is also an error
    swapped = M.relations_metric(gt, t2, t1, rel)
    assert swapped["all"]["trans_m"]["mean"] > 1.0


def test_relations_metric_closed_form_local_and_all():
    """An estimate whose every step has a heading error of e rad: a relation over n steps has a rotational
    error of n e, and local (<= 10 s) relations are separated from long ones."""
    gt = line(200.0, ds=1.0, v=1.0)
    e = 0.001
    inc = gt.increments().copy()
    inc[:, 2] += e
    est = Trajectory.from_increments(gt.t, inc)
    t1 = np.array([0.0, 10.0, 20.0, 100.0])
    t2 = np.array([5.0, 20.0, 120.0, 180.0])
    idx1, idx2 = t1.astype(int), t2.astype(int)
    rel = relative(gt.poses[idx1], gt.poses[idx2])
    m = M.relations_metric(est, t1, t2, rel)
    assert m["local"]["n"] == 2 and m["all"]["n"] == 4
    np.testing.assert_allclose(m["local"]["rot_deg"]["mean"], np.degrees(e * 7.5), rtol=1e-9)
    np.testing.assert_allclose(m["all"]["rot_deg"]["max"], np.degrees(e * 100), rtol=1e-9)

    # translational error of n steps of 1 m with heading k e: |sum_k (cos ke - 1, sin ke)|
    def trans(n):
        a = e * np.arange(n)
        return np.hypot(np.sum(np.cos(a)) - n, np.sum(np.sin(a)))

    np.testing.assert_allclose(m["local"]["trans_m"]["max"], trans(10), rtol=1e-9)
    r = M.relations_errors(est, t1, t2, rel)
    np.testing.assert_allclose(r["trans"], [trans(5), trans(10), trans(100), trans(80)], rtol=1e-9)
    np.testing.assert_allclose(m["all"]["trans_m"]["std"], np.std(r["trans"]), rtol=1e-12)


def test_relations_stamp_tolerance_and_file_order():
    """Stamps are matched within the tolerance; trajectories whose stamps step backwards are matched in file
    order (no sorting), the first of equal stamps winning."""
    t = np.array([0.0, 1.0, 2.0, 1.5, 3.0, 3.0, 4.0])  # steps back, and a duplicate
    poses = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [9, 9, 0], [3, 0, 0], [7, 7, 0], [4, 0, 0]], float)
    tr = Trajectory(t, poses)
    assert list(M.match_stamps(t, [1.0004, 1.5, 3.0, 2.0015, 5.0])) == [1, 3, 4, -1, -1]
    rel = np.array([[2.0, 0, 0], [2.0, 0, 0], [1.0, 0, 0]])
    m = M.relations_errors(tr, [0.0, 1.0008, 2.0], [2.0, 3.0, 3.0], rel)
    assert m["matched"].tolist() == [True, True, True]
    np.testing.assert_allclose(m["trans"], 0.0, atol=1e-12)
    strict = M.relations_metric(tr, [0.0, 1.0008], [2.0, 3.0], rel[:2], tol=5e-4)
    assert strict["matched"] == 1 and strict["n_relations"] == 2
    # interpolated lookup (Cartographer's way) gives the pose between samples
    smooth = line(20.0, ds=1.0)
    r = M.relations_errors(smooth, [0.5], [10.25], [[9.75, 0, 0]], match="interpolate")
    assert r["matched"][0] and r["trans"][0] == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------------------------- invariances
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_pose = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-np.pi, np.pi))


@settings(max_examples=25, deadline=None)
@given(T=_pose, seed=st.integers(0, 10_000))
def test_world_frame_changes_do_not_change_aligned_ate_rpe_or_relations(T, seed):
    rng = np.random.default_rng(seed)
    n = 80
    t = np.arange(n) * 0.1
    inc = np.column_stack([rng.uniform(0.05, 0.2, n - 1), rng.normal(0, 0.01, n - 1), rng.normal(0, 0.05, n - 1)])
    gt = Trajectory.from_increments(t, inc)
    est = Trajectory.from_increments(t, inc + rng.normal(0, [0.01, 0.005, 0.01], inc.shape))
    moved = est.transformed(T)
    a, b = M.associate(est, gt), M.associate(moved, gt)
    assert M.ate(b, "se2")["trans_m"]["rmse"] == pytest.approx(M.ate(a, "se2")["trans_m"]["rmse"], rel=1e-7, abs=1e-9)
    assert M.ate(b, "first")["trans_m"]["rmse"] == pytest.approx(
        M.ate(a, "first")["trans_m"]["rmse"], rel=1e-7, abs=1e-9
    )
    ra, rb = M.rpe(a.est, a.ref, a.t, 3), M.rpe(b.est, b.ref, b.t, 3)
    assert rb["trans_m"]["rmse"] == pytest.approx(ra["trans_m"]["rmse"], rel=1e-7, abs=1e-10)
    i = np.arange(0, n - 5, 3)
    rel = relative(gt.poses[i], gt.poses[i + 5])
    m1 = M.relations_metric(est, t[i], t[i + 5], rel)
    m2 = M.relations_metric(moved, t[i], t[i + 5], rel)
    assert m2["all"]["trans_m"]["mean"] == pytest.approx(m1["all"]["trans_m"]["mean"], rel=1e-7, abs=1e-10)
    # se2 alignment is optimal: never worse than first-pose alignment
    assert M.ate(a, "se2")["trans_m"]["rmse"] <= M.ate(a, "first")["trans_m"]["rmse"] + 1e-12


def test_kitti_segment_starts_by_time_are_rate_independent():
    gt = line(300.0, ds=0.02, v=1.0)  # 50 Hz
    s = 0.01
    est = np.column_stack([(1 + s) * gt.poses[:, 0], gt.poses[:, 1:]])
    fast = M.kitti_segments(est, gt.poses, t=gt.t, step_seconds=1.0)
    slow = M.kitti_segments(est[::5], gt.poses[::5], t=gt.t[::5], step_seconds=1.0)  # 10 Hz
    # starts at 0, 1, ..., 199 s: a 100 m segment needs a sample strictly beyond d_first + 100 m (path: 300 m)
    assert fast["per_length"]["100"]["n"] == slow["per_length"]["100"]["n"] == 200
    assert fast["t_err_pct"] == pytest.approx(100 * s, rel=2e-3)
    assert slow["t_err_pct"] == pytest.approx(100 * s, rel=2e-3)
    assert M.kitti_segments(est, gt.poses)["per_length"]["100"]["n"] == 1000  # every 10 samples = 0.2 s


def test_completeness_over_reference_instants_ignores_gaps_of_the_data():
    """A real log's scans have gaps of their own (dropped scans, keyframes): counted over the scan instants,
    a solution that estimates every scan is complete, and each scan it misses costs one instant."""
    rng = np.random.default_rng(4)
    scans = np.concatenate([np.arange(0.0, 10.0, 0.1), 15.0 + np.arange(0.0, 10.0, 0.1)])  # 5 s without data
    scans = scans + rng.uniform(0, 0.01, scans.size)
    full = Trajectory(scans, np.zeros((scans.size, 3)))
    assert M.completeness(full, scans[0], scans[-1], ref_t=scans) == 1.0
    assert M.completeness(full, scans[0], scans[-1]) < 0.85  # over time, the data's gap would count
    miss = Trajectory(scans, np.zeros((scans.size, 3)))
    miss.valid[rng.choice(np.arange(1, scans.size), 10, replace=False)] = False
    assert M.completeness(miss, scans[0], scans[-1], ref_t=scans) == pytest.approx(1 - 10 / scans.size)
    # a faster solution (5x the scan rate) covers every scan instant between its own samples
    fine = np.arange(0.0, 25.2, 0.02)
    fast = Trajectory(fine, np.zeros((fine.size, 3)))
    assert M.completeness(fast, scans[0], scans[-1], ref_t=scans) == 1.0
