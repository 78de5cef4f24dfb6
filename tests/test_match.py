"""The scan matcher from Python: accuracy on ray-cast scans, properties, the adaptive rule, degenerate
geometry, bad input and the per-iteration trace."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

import navscope
from navscope.errors import ConfigError, InputError
from navscope.icp.matching import zhang_threshold

# ------------------------------------------------------------------------------------- a ray caster
ROOM = [  # 8 x 5 room with a box, a pillar-like square and an oblique wall piece (segments x0 y0 x1 y1)
    (0, 0, 8, 0), (8, 0, 8, 5), (8, 5, 0, 5), (0, 5, 0, 0),
    (5, 1, 6, 1), (6, 1, 6, 2), (6, 2, 5, 2), (5, 2, 5, 1),
    (1, 4, 2.5, 3.2), (2.0, 0.8, 2.3, 0.8), (2.3, 0.8, 2.3, 1.1), (2.3, 1.1, 2.0, 1.1), (2.0, 1.1, 2.0, 0.8),
]  # fmt: skip


def raycast(segments, pose, n_beams=181, fov=math.pi, noise=0.0, seed=0, max_range=20.0):
    """Ranges of a planar laser at ``pose`` (x, y, theta), beams evenly over ``fov`` centred ahead."""
    seg = np.asarray(segments, dtype=float)
    x, y, th = pose
    ang = -fov / 2 + fov * np.arange(n_beams) / (n_beams - 1)
    d = np.stack([np.cos(ang + th), np.sin(ang + th)], axis=1)
    p, e = seg[:, :2], seg[:, 2:] - seg[:, :2]
    den = d[:, None, 0] * -e[None, :, 1] + d[:, None, 1] * e[None, :, 0]
    w = p[None] - np.array([x, y])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * -e[None, :, 1] + w[..., 1] * e[None, :, 0]) / den
        u = (d[:, None, 0] * w[..., 1] - d[:, None, 1] * w[..., 0]) / den
    r = np.where((t > 0) & (u >= 0) & (u <= 1), t, np.inf).min(axis=1)
    if noise:
        r = r + np.random.default_rng(seed).normal(0.0, noise, r.shape)
    r[r >= max_range] = np.inf
    return ang, r


def to_xy(ang, r):
    with np.errstate(invalid="ignore"):
        xy = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    xy[~np.isfinite(r)] = np.nan
    return xy


def relative(a, b):
    """Pose b in the frame of pose a."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))])


def pair(p_model, p_data, noise=0.0, n_beams=361, fov=math.pi):
    a, rm = raycast(ROOM, p_model, n_beams, fov, noise, seed=1)
    _, rd = raycast(ROOM, p_data, n_beams, fov, noise, seed=2)
    return to_xy(a, rd), to_xy(a, rm), relative(p_model, p_data)


def err(pose, truth):
    e = np.asarray(pose) - truth
    return math.hypot(e[0], e[1]), abs(math.degrees(math.atan2(math.sin(e[2]), math.cos(e[2]))))


# the bounds, per association: (metres, degrees)
BOUND = {"plicp": (0.002, 0.05), "interp": (0.005, 0.1), "nn": (0.01, 0.2)}
P_MODEL = (3.0, 2.6, 0.2)
P_DATA = (3.06, 2.56, 0.22)  # 7 cm and 1.1 degrees: one step of a robot at 0.7 m/s and 10 Hz


# --------------------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("variant", navscope.VARIANTS)
def test_room_pair_within_the_bounds_of_its_association(variant):
    data, model, truth = pair(P_MODEL, P_DATA)
    r = navscope.match(data, model, variant)
    dt, dth = err(r.pose, truth)
    bt, bth = BOUND[variant.split("-")[0]]
    assert r.converged and r.reason == "converged"
    assert dt < bt and dth < bth, f"{variant}: {1000 * dt:.2f} mm, {dth:.3f} deg"


@pytest.mark.parametrize("variant", navscope.VARIANTS)
def test_room_pair_with_1cm_noise_within_1cm_and_0_2_deg(variant):
    data, model, truth = pair(P_MODEL, P_DATA, noise=0.01)
    r = navscope.match(data, model, variant)
    dt, dth = err(r.pose, truth)
    assert r.converged
    assert dt < 0.01 and dth < 0.2, f"{variant}: {1000 * dt:.2f} mm, {dth:.3f} deg"


def test_point_to_point_is_biased_by_the_sampling():
    """Point-to-point pairs a data point with a model sample, not with the surface: the error shrinks as
    the beams get denser, while PLICP is exact at any density (noise-free scans)."""
    errs = {}
    for n in (181, 361, 721):
        data, model, truth = pair(P_MODEL, P_DATA, n_beams=n)
        errs[n] = {v: err(navscope.match(data, model, v).pose, truth) for v in ("nn-dist", "plicp-at")}
    assert errs[181]["nn-dist"][0] > 0.005  # several mm at 1 degree resolution
    assert errs[721]["nn-dist"][0] < 0.5 * errs[181]["nn-dist"][0]
    assert errs[721]["nn-dist"][1] < 0.5 * errs[181]["nn-dist"][1]
    assert all(errs[n]["plicp-at"][0] < 1e-5 and errs[n]["plicp-at"][1] < 1e-4 for n in errs)


def test_points_past_a_surface_end_pull_a_static_threshold_unless_rejected():
    # a corridor closed behind the robot, seen to 4 m: the side walls' far ends move ahead with the robot, so
    # the data sees the walls past the model's end points; clamped onto those end points (within interp-dist's
    # 0.1 m) they pull the estimate back; rejected (interp_ends="reject", interp-dist's default) they do not
    walls = [(-1, -1, 30, -1), (-1, 1, 30, 1), (-1, -1, -1, 1), (1.5, 0.6, 1.8, 0.6), (1.8, 0.6, 1.8, 1.0)]
    fov = 2 * math.pi * 359 / 360
    for step in (0.05, 0.1):
        a, rm = raycast(walls, (0.0, 0.0, 0.0), 361, fov, max_range=4.0)
        _, rd = raycast(walls, (step, 0.0, 0.0), 361, fov, max_range=4.0)
        truth = np.array([step, 0.0, 0.0])
        # the surfaces cut as by the default jump rule (gap_ratio 6, gap_min 0.15 m), where the effect is largest
        cut = {"gap_ratio": 6.0, "gap_min": 0.15}
        clamped = err(navscope.match(to_xy(a, rd), to_xy(a, rm), "interp-dist", interp_ends="clamp", **cut).pose, truth)
        rejected = err(navscope.match(to_xy(a, rd), to_xy(a, rm), "interp-dist", **cut).pose, truth)
        assert rejected[0] < 0.0005 and clamped[0] > 5 * rejected[0], (step, clamped, rejected)
        # interp-dist's own defaults (gap_ratio 8.5, gap_min 0.1 m, rejected ends)
        default = navscope.match(to_xy(a, rd), to_xy(a, rm), "interp-dist")
        assert default.converged and err(default.pose, truth)[0] < 0.0005, (step, err(default.pose, truth))


def test_pseudo_point_converges_linearly_and_slower_than_plicp():
    """The pseudo-point variant is a fixed-point iteration on the point-to-line cost: its steps shrink by a
    roughly constant factor (linear convergence), so it needs many more iterations than PLICP, which
    solves the point-to-line cost exactly and converges in a few."""
    data, model, truth = pair(P_MODEL, P_DATA)
    pl = navscope.match(data, model, "plicp-at")
    ip = navscope.match(data, model, "interp-dist", eps_t=1e-7, eps_theta=1e-7, max_iterations=500)
    assert pl.iterations <= 8
    assert ip.iterations >= 3 * pl.iterations
    steps = np.hypot(ip.trace["step_dx"], ip.trace["step_dy"])
    ratios = steps[3:-1][steps[3:-1] > 1e-9] / steps[2:-2][steps[3:-1] > 1e-9]
    assert np.median(ratios) > 0.3, "not a slow linear contraction"
    assert np.median(ratios) < 1.0


@settings(max_examples=25, deadline=None)
@given(
    dx=st.floats(-0.04, 0.04),
    dy=st.floats(-0.04, 0.04),
    dth=st.floats(-math.radians(1.2), math.radians(1.2)),
    variant=st.sampled_from(navscope.VARIANTS),
)
@example(dx=-0.0390625, dy=0.0, dth=0.02085905583048343, variant="nn-at")  # a minimum 1.2 beam steps away
def test_property_random_motions_in_the_basin(dx, dy, dth, variant):
    """Segment-based variants stay within their bounds for any motion of up to 4 cm and 1.2 degrees.
    Point-to-point ICP settles wherever its pairs stop changing: a local minimum of the sampled cost, about
    one beam step away (0.5 degrees, 2-3 cm at these ranges; 1.2 steps seen); the property for it is 1.5
    beam steps (the fixed pose above, a typical robot step, is within 1 cm / 0.2 degrees)."""
    p_data = (P_MODEL[0] + dx, P_MODEL[1] + dy, P_MODEL[2] + dth)
    data, model, truth = pair(P_MODEL, p_data, n_beams=361)
    r = navscope.match(data, model, variant)
    dt, dd = err(r.pose, truth)
    bt, bth = BOUND[variant.split("-")[0]] if not variant.startswith("nn") else (0.03, 1.5 * 180.0 / 360)
    assert r.converged
    assert dt < bt and dd < bth, f"{variant}: {1000 * dt:.2f} mm, {dd:.3f} deg, {r.reason}"


@settings(max_examples=20, deadline=None)
@given(
    x=st.floats(-0.04, 0.04), y=st.floats(-0.04, 0.04), th=st.floats(-0.015, 0.015),
    variant=st.sampled_from(navscope.VARIANTS),
)  # fmt: skip
def test_property_own_points_moved_recovered_exactly(x, y, th, variant):
    a, r = raycast(ROOM, P_MODEL, 361, 2 * math.pi * 359 / 360)
    model = to_xy(a, r)
    c, s = math.cos(th), math.sin(th)
    # data = model moved by the inverse of (x, y, th): the match must return (x, y, th)
    data = (model - [x, y]) @ np.array([[c, -s], [s, c]])
    res = navscope.match(data, model, variant, eps_t=1e-13, eps_theta=1e-13, max_iterations=3000)
    assert np.max(np.abs(np.asarray(res.pose) - [x, y, th])) < 1e-9, (variant, res.reason, res.pose)


# ------------------------------------------------------------------------------------ Zhang's rule
def test_zhang_branch_1_mu_below_d():
    # kept {0.02, 0.04, 0.06}; 0.5 > Dmax(I-1) = 0.3 is dropped: mu = 0.04, sigma = sqrt(0.0008 / 3)
    u = zhang_threshold([0.02, 0.04, 0.06, 0.5], 0.3, 0.1)
    sigma = math.sqrt(0.0008 / 3)
    assert u.branch == 1 and u.n_kept == 3
    assert u.mu == pytest.approx(0.04, abs=1e-15) and u.sigma == pytest.approx(sigma, abs=1e-15)
    assert u.dmax == pytest.approx(0.04 + 3 * sigma, abs=1e-15)


def test_zhang_branch_2_mu_below_3d():
    u = zhang_threshold([0.1, 0.3], 1.0, 0.1)  # mu 0.2, sigma 0.1 -> mu + 2 sigma = 0.4
    assert u.branch == 2 and u.dmax == pytest.approx(0.4, abs=1e-15)


def test_zhang_branch_3_mu_below_6d():
    u = zhang_threshold([0.3, 0.5, 2.0], 1.0, 0.1)  # 2.0 dropped; mu 0.4, sigma 0.1 -> mu + sigma = 0.5
    assert u.branch == 3 and u.dmax == pytest.approx(0.5, abs=1e-15)


def test_zhang_branch_4_valley_after_the_histogram_peak():
    # mu = 0.84 >= 6D = 0.6. Histogram of 4 bins over [0.6, 1.4] (width 0.2): counts 3, 1, 0, 1. Peak bin 0,
    # first later bin with count <= 0.6 * 3 is bin 1 -> xi = 0.6 + 1 * 0.2 = 0.8
    u = zhang_threshold([0.6, 0.65, 0.7, 0.85, 1.4], 2.0, 0.1, xi_bins=4)
    assert u.branch == 4 and u.mu == pytest.approx(0.84) and u.dmax == pytest.approx(0.8)


def test_zhang_nothing_kept_and_bad_distances():
    assert zhang_threshold([1.0, 2.0], 0.5, 0.1) is None
    with pytest.raises(InputError, match="distances"):
        zhang_threshold([0.1, -1.0], 0.5, 0.1)


# ---------------------------------------------------------------------------------- degenerate geometry
def test_corridor_weak_direction_is_the_axis():
    corridor = [(-40, -1.0, 40, -1.0), (-40, 1.2, 40, 1.2)]
    a, r = raycast(corridor, (0.0, 0.0, 0.3), 361, math.radians(270))
    xy = to_xy(a, r)
    for v in navscope.VARIANTS:
        res = navscope.match(xy, xy, v)
        # the corridor axis is the world x axis, i.e. at -0.3 rad in the scan's frame
        axis = np.array([math.cos(-0.3), math.sin(-0.3), 0.0])
        assert abs(res.weak_direction @ axis) > 0.99, (v, res.weak_direction)
        assert res.condition > 1e3
        assert res.eigenvalues[0] <= res.eigenvalues[1] <= res.eigenvalues[2]


def test_surfaces_are_not_joined_across_the_beams_down_a_corridor():
    """At interp-at's gap_ratio 9 the last points on the two walls of a 2.2 m corridor seen to 20 m are within
    the incidence allowance (9 head-on spacings), across 8 beams that returned nothing: linked, they hide the
    corridor's weak direction; interp-at's gap_holes 1 keeps them apart."""
    corridor = [(-40, -1.0, 40, -1.0), (-40, 1.2, 40, 1.2)]
    a, r = raycast(corridor, (0.0, 0.0, 0.3), 361, math.radians(270))
    xy = to_xy(a, r)
    assert np.diff(np.flatnonzero(np.isfinite(r))).max() == 9
    assert navscope.IcpParams.for_variant("interp-at").gap_holes == 1
    assert navscope.match(xy, xy, "interp-at").condition > 1e12
    assert navscope.match(xy, xy, "interp-at", gap_holes=1000).condition < 1e3


def test_round_room_weak_direction_is_rotation():
    k = np.arange(721)
    circle = [(5 * math.cos(a), 5 * math.sin(a), 5 * math.cos(b), 5 * math.sin(b))
              for a, b in zip(k[:-1] * math.pi / 360, k[1:] * math.pi / 360)]  # fmt: skip
    a, r = raycast(circle, (0.0, 0.0, 0.0), 360, 2 * math.pi * 359 / 360)
    xy = to_xy(a, r)
    for v in navscope.VARIANTS:
        res = navscope.match(xy, xy, v)
        assert abs(res.weak_direction[2]) > 0.99, (v, res.weak_direction)
        assert res.eigenvalues[0] < 1e-4 * res.eigenvalues[1]


def test_covariance_is_symmetric_positive_and_grows_with_noise():
    covs = []
    for noise in (0.003, 0.02):
        data, model, _ = pair(P_MODEL, P_DATA, noise=noise)
        r = navscope.match(data, model, "plicp-at")
        c = r.covariance
        assert np.allclose(c, c.T, rtol=1e-9, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(c) > 0)
        covs.append(np.trace(c[:2, :2]))
    assert covs[1] > 4 * covs[0]


# --------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("variant", navscope.VARIANTS)
def test_empty_all_invalid_and_tiny_scans_fail_with_a_reason(variant):
    _, model, _ = pair(P_MODEL, P_DATA)
    for data in (np.zeros((0, 2)), np.full((50, 2), np.nan), model[:2]):
        r = navscope.match(data, model, variant)
        assert not r.converged and r.reason == "too_few_correspondences"
        assert np.all(np.isfinite(r.pose))
        r = navscope.match(model, data, variant)
        assert r.reason == "too_few_correspondences" and np.all(np.isfinite(r.pose))


def test_nan_rows_are_ignored():
    data, model, truth = pair(P_MODEL, P_DATA)
    holes = data.copy()
    holes[::7] = np.nan
    r = navscope.match(holes, model, "plicp-at")
    assert r.converged and r.n_points == np.isfinite(holes[:, 0]).sum()
    assert err(r.pose, truth)[0] < 0.002


def test_far_guess_fails_cleanly():
    data, model, _ = pair(P_MODEL, P_DATA)
    for v in navscope.VARIANTS:
        r = navscope.match(data, model, v, guess=(40.0, 0.0, 0.0))
        assert not r.converged and r.reason in ("too_few_correspondences", "diverged")
        assert np.all(np.isfinite(r.pose))


def test_bad_shapes_and_values_raise_input_errors():
    _, model, _ = pair(P_MODEL, P_DATA)
    with pytest.raises(InputError, match="data_xy"):
        navscope.match(np.zeros((10, 3)), model)
    with pytest.raises(InputError, match="model_xy"):
        navscope.match(model, np.zeros(7))
    with pytest.raises(InputError, match="guess"):
        navscope.match(model, model, guess=(0.0, float("nan"), 0.0))
    with pytest.raises(InputError, match="guess"):
        navscope.match(model, model, guess=(0.0, 1.0))
    with pytest.raises(InputError, match="data_xy"):
        navscope.match("not points", model)


def test_absurd_parameters_are_refused_by_name():
    _, model, _ = pair(P_MODEL, P_DATA)
    for name, value in [("dmax", -1.0), ("max_iterations", 0), ("eps_t", float("inf")), ("min_pairs", 2),
                        ("gap_ratio", -3.0), ("nn_search", "octree"), ("max_iterations", 10**9)]:  # fmt: skip
        with pytest.raises(ConfigError, match=name):
            navscope.match(model, model, "nn-dist", **{name: value})
    with pytest.raises(ConfigError, match="no_such_parameter"):
        navscope.match(model, model, no_such_parameter=1)
    with pytest.raises(ConfigError, match="variant"):
        navscope.match(model, model, "nn-median")


# ----------------------------------------------------------------------------------------- the trace
@pytest.mark.parametrize("variant", navscope.VARIANTS)
def test_trace_invariants(variant):
    data, model, truth = pair(P_MODEL, P_DATA, noise=0.01)
    r = navscope.match(data, model, variant)
    t = r.trace
    n = r.iterations
    assert t.n_iterations == n and list(t["iteration"]) == list(range(1, n + 1))
    assert np.all(t["n_valid"] <= t["n_candidates"]) and np.all(t["n_candidates"] <= r.n_points)
    assert r.n_valid <= r.n_candidates <= r.n_points
    # the pose column integrates the steps
    assert np.allclose(np.cumsum(t["step_dx"]), t["x"] - r.guess[0], atol=1e-12)
    assert np.allclose(np.cumsum(t["step_dy"]), t["y"] - r.guess[1], atol=1e-12)
    assert np.allclose(t["x"][-1], r.pose[0]) and np.allclose(t["theta"][-1], r.pose[2])
    assert np.all(t["median_dist"] <= t["dmax"] + 1e-15) and np.all(t["mean_dist"] <= t["dmax"] + 1e-15)
    last = math.hypot(t["step_dx"][-1], t["step_dy"][-1])
    assert r.reason != "converged" or (last < 1e-4 or variant == "plicp-at")
    if variant.endswith("-dist"):
        assert np.all(t["dmax"] == navscope.IcpParams.for_variant(variant).dmax)


@pytest.mark.parametrize("variant", ["nn-at"])
def test_adaptive_dmax_follows_zhangs_rule_iteration_by_iteration(variant):
    """Recompute every iteration's threshold from the recorded poses with an independent nearest-neighbour
    search (scipy) and the rule, and compare with the trace."""
    data, model, truth = pair(P_MODEL, P_DATA, noise=0.01)
    r = navscope.match(data, model, variant)
    t = r.trace
    d_ok = data[np.isfinite(data[:, 0])]
    m_ok = model[np.isfinite(model[:, 0])]
    resolution = float(np.median(np.hypot(*np.diff(d_ok, axis=0).T)))
    tree = cKDTree(m_ok)
    dmax_prev = 20.0 * resolution
    pose = r.guess
    for i in range(r.iterations):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        moved = d_ok @ np.array([[c, s], [-s, c]]) + pose[:2]
        dist, _ = tree.query(moved)
        u = zhang_threshold(dist, dmax_prev, resolution)
        want = max(u.dmax, 1e-6)  # the core's floor of one micrometre
        assert t["dmax"][i] == pytest.approx(want, rel=1e-9, abs=1e-12), f"iteration {i + 1}"
        assert t["n_valid"][i] == int(np.sum(dist <= want))
        dmax_prev = want
        pose = (t["x"][i], t["y"][i], t["theta"][i])


# ----------------------------------------------------------------------------------------- odometry
def _log(n=6, noise=0.005):
    poses = [(2.0 + 0.08 * k, 2.4 + 0.02 * k, 0.1 + 0.03 * k) for k in range(n)]
    ranges, ang = [], None
    for k, p in enumerate(poses):
        ang, r = raycast(ROOM, p, 181, math.pi, noise, seed=k)
        ranges.append(r)
    scans = navscope.Scans(t=np.arange(n) * 0.1, ranges=np.vstack(ranges), angle_min=ang[0],
                           angle_increment=ang[1] - ang[0], range_min=0.02, range_max=20.0)  # fmt: skip
    return scans, poses


def test_odometry_contract_columns_and_composition():
    from navscope.icp.matching import DIAGNOSTIC_COLUMNS, ITERATION_COLUMNS

    scans, poses = _log()
    o = navscope.odometry(scans, "plicp-at")
    assert o.poses.shape == (6, 3) and np.all(o.poses[0] == 0)
    assert list(o.diagnostics) == list(DIAGNOSTIC_COLUMNS)
    assert list(o.iterations) == list(ITERATION_COLUMNS)
    assert all(len(v) == 5 for v in o.diagnostics.values())
    assert set(o.diagnostics["reason"]) <= set(navscope.icp.matching.REASONS)
    assert list(o.diagnostics["pair"]) == [0, 1, 2, 3, 4]
    assert np.sum(o.iterations["pair"] == 2) == o.diagnostics["iterations"][2]
    truth = relative(poses[0], poses[-1])
    dt, dth = err(o.poses[-1], truth)
    assert dt < 0.01 and dth < 0.2
    # eigenvalues ascending, valid ratio consistent
    d = o.diagnostics
    assert np.all(d["eig0"] <= d["eig1"]) and np.all(d["eig1"] <= d["eig2"])
    assert np.allclose(d["valid_ratio"], d["n_valid"] / d["n_points"])


def test_odometry_from_point_lists_and_guesses_equals_polar():
    scans, poses = _log()
    pts = [scans.points(k) for k in range(len(scans))]
    guesses = np.array([relative(poses[k - 1], poses[k]) for k in range(1, len(poses))]) + [0.01, -0.01, 0.005]
    a = navscope.odometry(scans, "interp-at", guesses)
    b = navscope.odometry(pts, "interp-at", guesses)
    assert np.allclose(a.poses, b.poses, atol=1e-9)
    assert np.allclose(a.diagnostics["guess_dx"], guesses[:, 0])
    with pytest.raises(InputError, match="guesses"):
        navscope.odometry(scans, "nn-at", guesses[:-1])
    with pytest.raises(InputError, match="scans"):
        navscope.odometry("scans.clf", "nn-at")
    with pytest.raises(InputError, match=r"scans\[1\]"):
        navscope.odometry([pts[0], np.zeros((4, 3))], "nn-at")


@pytest.mark.parametrize("variant", navscope.VARIANTS)
def test_match_equals_the_same_pair_inside_odometry(variant):
    # navscope.match (prepared parameters, a lean data scan, its result read lazily) gives what odometry gives
    # for the same pair, bit for bit: pose, counts, every array and the whole trace
    scans, poses = _log(n=3)
    pts = [scans.points(k) for k in range(3)]
    for k in (1, 2):
        g = relative(poses[k - 1], poses[k]) + [0.02, -0.01, 0.01]
        o = navscope.odometry([pts[k - 1], pts[k]], variant, g[None, :], guess_policy="encoder")
        r = navscope.match(pts[k], pts[k - 1], variant, guess=g)
        d = o.diagnostics
        assert r.pose == (d["dx"][0], d["dy"][0], d["dtheta"][0])
        assert (r.reason, r.iterations, r.n_valid, r.inliers) == (d["reason"][0], d["iterations"][0],
                                                                  d["n_valid"][0], d["inliers"][0])  # fmt: skip
        assert np.array_equal(r.eigenvalues, [d["eig0"][0], d["eig1"][0], d["eig2"][0]], equal_nan=True)
        assert np.array_equal(r.covariance[0], [d["cov_xx"][0], d["cov_xy"][0], d["cov_xt"][0]], equal_nan=True)
        assert np.array_equal(r.weak_direction, [d["weak_x"][0], d["weak_y"][0], d["weak_theta"][0]], equal_nan=True)
        assert set(r.trace) == set(o.iterations) - {"pair"}
        for c in r.trace:
            assert np.array_equal(r.trace[c], o.iterations[c], equal_nan=True), c
        # an array is built once and kept; the fields are read-only
        assert r.hessian is r.hessian and r.trace is r.trace
        with pytest.raises(AttributeError):
            r.pose = (0.0, 0.0, 0.0)  # type: ignore[misc]


def test_odometry_of_one_or_no_scan():
    scans, _ = _log(n=1)
    o = navscope.odometry(scans, "nn-at")
    assert o.poses.shape == (1, 3) and len(o.diagnostics["dx"]) == 0
    o = navscope.odometry([], "nn-at")
    assert o.poses.shape == (0, 3)


def test_streaming_matcher_equals_odometry():
    scans, _ = _log()
    o = navscope.odometry(scans, "nn-dist")
    m = navscope.ScanMatcher.from_scans(scans, "nn-dist")
    assert m.push(scans.ranges[0]) is None
    for k in range(1, len(scans)):
        r = m.push(scans.ranges[k])
        assert r is not None and np.allclose(r.pose, o.relative[k - 1], atol=1e-12)
    assert np.allclose(m.pose, o.poses[-1], atol=1e-9)
    assert m.count == len(scans)
    m.reset()
    assert m.pose == (0.0, 0.0, 0.0) and m.count == 0
    with pytest.raises(InputError, match="geometry"):
        navscope.ScanMatcher("nn-at").push(scans.ranges[0])


def test_gil_is_released_while_odometry_runs():
    scans, _ = _log(n=2)
    big = navscope.Scans(t=np.arange(400) * 0.1, ranges=np.tile(scans.ranges, (200, 1)),
                         angle_min=scans.angle_min, angle_increment=scans.angle_increment,
                         range_min=scans.range_min, range_max=scans.range_max)  # fmt: skip
    count = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    th = threading.Thread(target=spin)
    th.start()
    time.sleep(0.01)
    c0 = count[0]
    t0 = time.perf_counter()
    navscope.odometry(big, "interp-at")
    elapsed = time.perf_counter() - t0
    c1 = count[0]
    stop.set()
    th.join()
    # with the GIL held the spinning thread would stall for the whole call
    assert elapsed > 0.005 and c1 - c0 > 1000, (elapsed, c1 - c0)


@pytest.mark.parametrize("variant", navscope.VARIANTS)
def test_unmatched_points_show_in_the_rejection_ratio(variant):
    """Data points with no counterpart (a person in view of the data scan only) are candidates that the
    threshold rejects: the per-match rejection ratio reports them for every variant."""
    data, model, truth = pair(P_MODEL, P_DATA)
    person = data.copy()
    person[100:130] *= 0.4  # 30 returns from an object 60 % nearer, absent from the model
    clean = navscope.match(data, model, variant)
    r = navscope.match(person, model, variant)
    assert r.converged and err(r.pose, truth)[0] < BOUND[variant.split("-")[0]][0]
    assert r.n_candidates - r.n_valid >= 20 > clean.n_candidates - clean.n_valid
    d = navscope.odometry([model, person], variant).diagnostics
    assert d["rejection_ratio"][0] == pytest.approx(1 - r.n_valid / r.n_candidates)
