"""The robust first guess, interlace-aware matching, one set of defaults for the API and the CLI, and a matcher
that never reports a convergence it has not reached (Python side); the testbed's odometry stalls and
interlaced laser, pinned by their events and metadata."""

from __future__ import annotations

import json

import numpy as np
import pytest

import navscope
from navscope.errors import ConfigError
from navscope.icp.matching import DIAGNOSTIC_COLUMNS, HYPOTHESES, REASONS
from navscope.icp.params import VARIANT_DEFAULTS, IcpParams


# ------------------------------------------------------------------------------------------- parameters
def test_one_set_of_defaults_for_the_api_and_the_cli():
    from navscope.nav.config import load_config

    for v in navscope.VARIANTS:
        # an IcpParams given to the API keeps what it sets and takes the variant's defaults for the rest
        p = navscope.icp.matching._params(v, {"params": IcpParams(max_iterations=7)})
        assert p == IcpParams.for_variant(v, max_iterations=7)
        # the run's parameters are the API's: no second table of defaults in between
        cfg = load_config(None, known=[f"vo-{v}"], vo_names=[f"vo-{v}"])
        assert IcpParams.for_variant(v, **cfg.icp_params(f"vo-{v}")) == navscope.icp.matching._params(v, {})
    assert VARIANT_DEFAULTS["interp-dist"]["dmax"] == 0.1


@pytest.mark.parametrize(
    "name,value",
    [
        ("guess_policy", "imu"),
        ("sweeps", 0),
        ("min_valid_ratio", 1.5),
        ("max_condition", 0.5),
        ("inlier_radius", 0.0),
        ("hypothesis_t", -1.0),
    ],
)
def test_new_parameters_are_checked(name, value):
    with pytest.raises(ConfigError, match=name):
        IcpParams.make(**{name: value})


# ------------------------------------------------------------------------------------------- matching
def test_degenerate_input_never_converges():
    same = np.tile([[1.0, 2.0]], (100, 1))
    line = np.column_stack([np.linspace(0.5, 4.0, 100), np.linspace(1.0, 2.0, 100)])
    for v in navscope.VARIANTS:
        for xy in (same, line):
            r = navscope.match(xy, xy, v, guess=(0.01, 0.0, 0.0))
            assert not r.converged and r.reason in ("degenerate", "too_few_correspondences"), (v, r.reason)
    assert "degenerate" in REASONS


def _room_scans(n: int = 8, turn: float = 0.06) -> tuple[list[np.ndarray], np.ndarray]:
    """Ray-cast 181-beam scans of a 9 x 6 m room with a box, along a turning path; (scans, true increments)."""
    segs = [
        ((0, 0), (9, 0)),
        ((9, 0), (9, 6)),
        ((9, 6), (0, 6)),
        ((0, 6), (0, 0)),
        ((5, 1), (6, 1)),
        ((6, 1), (6, 2)),
        ((6, 2), (5, 2)),
        ((5, 2), (5, 1)),
        ((1, 1), (2.5, 0.4)),
    ]
    a = np.radians(np.arange(-90, 91, 1.0))
    poses = [np.array([3.0, 3.0, 0.2])]
    for _ in range(n - 1):
        x, y, th = poses[-1]
        poses.append(np.array([x + 0.05 * np.cos(th), y + 0.05 * np.sin(th), th + turn]))
    scans = []
    for x, y, th in poses:
        d = np.column_stack([np.cos(a + th), np.sin(a + th)])
        best = np.full(a.shape, np.inf)
        for (x1, y1), (x2, y2) in segs:
            e = np.array([x2 - x1, y2 - y1])
            w = np.array([x1 - x, y1 - y])
            den = d[:, 0] * -e[1] + d[:, 1] * e[0]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (w[0] * -e[1] + w[1] * e[0]) / den
                u = (d[:, 0] * w[1] - d[:, 1] * w[0]) / den
            ok = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
            best = np.where(ok & (t < best), t, best)
        scans.append(np.column_stack([best * np.cos(a), best * np.sin(a)]))
    inc = []
    for p, q in zip(poses[:-1], poses[1:]):
        c, s = np.cos(p[2]), np.sin(p[2])
        dx, dy = q[0] - p[0], q[1] - p[1]
        inc.append([c * dx + s * dy, -s * dx + c * dy, q[2] - p[2]])
    return scans, np.asarray(inc)


def test_robust_policy_recovers_from_a_stall_and_records_its_choice():
    scans, truth = _room_scans(9, turn=0.07)
    g = truth.copy()
    g[2:5] = 0.0  # the odometry froze for three pairs ...
    g[5] = [truth[2:6, 0].sum(), truth[2:6, 1].sum(), truth[2:6, 2].sum()]  # ... then jumped (about 0.28 rad)
    rob = navscope.odometry(scans, "plicp-at", guesses=g)
    enc = navscope.odometry(scans, "plicp-at", guesses=g, guess_policy="encoder")
    d = rob.diagnostics
    assert set(DIAGNOSTIC_COLUMNS) <= set(d)
    assert set(d["hypothesis"]) <= set(HYPOTHESES)
    assert d["hypotheses"][5] >= 2 and d["spread_theta"][5] > 0.15
    err = np.abs(rob.relative[:, 2] - truth[:, 2])
    assert err.max() < 2e-3 and bool(np.all(d["converged"]))
    # where the hypotheses agree only one match is made, and the result is the encoder policy's
    agree = d["hypotheses"] == 1
    assert agree.sum() >= 5
    # one match: no other result to differ from; several: how far the kept one lies from the others (here
    # they converge together: a room fixes the pose whatever the first guess)
    assert np.all(d["hypothesis_diff_t"][agree] == 0) and np.all(d["hypothesis_diff_theta"][agree] == 0)
    assert np.all(d["hypothesis_diff_t"] < 0.01) and np.all(d["hypothesis_diff_theta"] < 0.01)
    np.testing.assert_array_equal(rob.relative[agree], enc.relative[agree])


def test_odometry_in_blocks_keeps_the_prediction():
    scans, truth = _room_scans(7)
    whole = navscope.odometry(scans, "plicp-at")  # no guesses: robust is constant-velocity
    first = navscope.odometry(scans[:4], "plicp-at")
    rest = navscope.odometry(scans[3:], "plicp-at", previous=first.relative[-1])
    np.testing.assert_array_equal(np.vstack([first.relative, rest.relative]), whole.relative)
    assert list(whole.diagnostics["hypothesis"][1:]) == ["constant-velocity"] * 5


# ------------------------------------------------------------------------------------------- testbed quirks
@pytest.fixture(scope="session")
def quirky():
    from navscope.sim import simulate

    return simulate("real-quirks", seed=2, duration=16.0)


def test_odometry_stalls_are_events_and_freeze_then_release(quirky):
    ds = quirky
    stalls = [e for e in ds.events if e.kind == "odom_stall"]
    w = ds.meta["models"]["odometry"]
    assert w["stalls"]["count"] == len(stalls) == 3  # every 5 s: at 5, 10 and 15 s
    for e in stalls:
        assert e.detail["samples"] == e.magnitude == 20
        assert e.t_end - e.t_start == pytest.approx(20 / 50.0)
        t, p = ds.odom.t, ds.odom.poses
        inside = (t >= e.t_start) & (t < e.t_end)
        assert inside.sum() == 20
        frozen = p[np.flatnonzero(inside)[0] - 1]
        np.testing.assert_array_equal(p[inside], np.tile(frozen, (20, 1)))
        # the release: the accumulated motion in one step (the robot drives at about 0.5 m/s)
        k = int(np.searchsorted(t, e.t_end))
        assert np.hypot(*(p[k, :2] - frozen[:2])) > 0.05
    assert w["latency"] == 0.02


def test_interlacing_is_in_the_laser_metadata_and_found(quirky):
    from navscope.icp.interlace import estimate_interlace

    meta = quirky.meta["models"]["laser"]["interlace"]
    assert meta["sweeps"] == 2 and meta["offset"] == pytest.approx(0.012)
    est = estimate_interlace(quirky)
    assert est["interlaced"] and est["sweeps"] == 2
    assert est["offset_s"] == pytest.approx(0.012, abs=0.002)
    # `navscope info` says it
    from navscope.io.info import summarize

    assert summarize(quirky)["scans"]["interlace"]["interlaced"]


def test_plain_worlds_keep_their_behaviour():
    from navscope.icp.interlace import estimate_interlace
    from navscope.sim import simulate

    ds = simulate("box-room", seed=2, duration=6.0)
    assert not [e for e in ds.events if e.kind == "odom_stall"]
    assert ds.meta["models"]["laser"]["interlace"]["sweeps"] == 1
    assert ds.meta["models"]["odometry"]["stalls"]["count"] == 0
    assert not estimate_interlace(ds)["interlaced"]


@pytest.mark.parametrize(
    "quirks,key",
    [
        ({"odometry": {"latency": -1.5}}, "latency"),  # a lead is a negative latency, down to -1 s
        ({"odometry": {"stall_every": 5.0}}, "stall_samples"),
        ({"laser": {"interlace": 0.5}}, "interlace"),
        ({"laser": {"sweeps": 2}}, "sweeps"),
    ],
)
def test_bad_quirks_are_refused(quirks, key):
    import yaml

    from navscope.sim.world import load_world, world_text

    w = yaml.safe_load(world_text("box-room"))
    w["quirks"] = quirks
    with pytest.raises(ConfigError, match=key):
        load_world(yaml.safe_dump(w))


def test_vo_run_on_the_quirky_world(quirky, tmp_path):
    from navscope.evaluate import evaluate_run
    from navscope.nav import run_solutions

    run = run_solutions(quirky, tmp_path / "r", solutions=["ground-truth", "encoder", "vo-plicp-at"])
    meta = json.loads((run / "run.json").read_text())
    vo = meta["solution_meta"]["vo-plicp-at"]
    assert vo["interlace"]["interlaced"] and vo["params"]["sweeps"] == 2
    assert vo["params"]["guess_policy"] == "robust"
    assert sum(vo["reasons"].values()) == len(quirky.scans) - 1
    assert vo["hypotheses"]["pairs_matched_more_than_once"] >= 1
    ev = evaluate_run(run)["solutions"]
    # the robust VO stays far ahead of the stalling odometry
    assert ev["vo-plicp-at"]["ate_m"]["rmse"] < 0.5 * ev["encoder"]["ate_m"]["rmse"]


def test_the_api_finds_an_interlaced_scanner_as_the_cli_does():
    """navscope.odometry on Scans with guesses: the interlace estimate of navscope run sets sweeps = 2; given
    sweeps win; without guesses it says why it did not estimate."""
    import navscope
    from navscope.calibrate.truth import relative_motions
    from navscope.trajectory import poses_at

    ds = navscope.simulate("real-quirks", seed=1, duration=12.0)
    g = relative_motions(poses_at(ds.odom.t, ds.odom.poses, ds.scans.t))
    r = navscope.odometry(ds.scans, "plicp-at", guesses=g)
    assert r.interlace["interlaced"] and r.params.sweeps == 2
    assert navscope.odometry(ds.scans, "plicp-at", guesses=g, sweeps=1).params.sweeps == 1
    bare = navscope.odometry(ds.scans, "plicp-at")
    assert bare.params.sweeps == 1 and "no guesses" in bare.interlace["note"]
