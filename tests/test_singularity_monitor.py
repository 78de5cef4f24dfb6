"""The meta-data monitor's incremental baselines, its self-calibration, the odometry stall, and online == offline."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navscope.dataset import Event
from navscope.nav.run import write_table
from navscope.rundir import RUN_FORMAT_VERSION
from navscope.singularity import SingularityMonitor, detect_run
from navscope.singularity._common import robust_center_scale
from navscope.singularity._rundir import load_run
from navscope.singularity._window import RateWindow, Window, batch_stats
from navscope.singularity.meta import detect_meta, monitor_inputs, singularity_of_monitor
from navscope.trajectory import Trajectory, compose, write_tum
from test_singularity import make_run

VO = "vo-interp-at"


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False, width=32), min_size=1, max_size=80),
    st.integers(1, 40),
    st.floats(0.0, 2.0),
    st.sampled_from([0.0, 0.9, 0.95]),
)
def test_window_median_and_sigma_equal_the_batch_statistics(xs, n, floor, q):
    w = Window(n, tail_q=q)
    for k, x in enumerate(xs):
        w.add(float(x))
        last = np.asarray(xs[max(0, k + 1 - n) : k + 1], dtype=float)
        med, sig, cnt = w.stats(floor)
        m2, s2 = batch_stats(last, floor, q)
        assert cnt == last.size
        assert med == pytest.approx(m2, abs=1e-9)
        assert sig == pytest.approx(s2, abs=1e-9)
        if q == 0.0:
            assert (m2, s2) == pytest.approx(robust_center_scale(last, floor), abs=1e-9)


def test_a_refreshed_sigma_is_exact_every_refresh_values():
    rng = np.random.default_rng(1)
    w = Window(30, refresh=5)
    xs = rng.standard_t(3, 200)
    last = None
    for k, x in enumerate(xs):
        w.add(float(x))
        m, s, _ = w.stats()
        m2, s2 = batch_stats(xs[max(0, k - 29) : k + 1])
        assert m == pytest.approx(m2)  # the median is exact on every value
        if k % 5 == 0:  # `refresh` values after the last computation: afresh
            assert s == pytest.approx(s2)
            last = s2
        else:  # in between, the sigma last computed
            assert s == pytest.approx(last)


def test_window_ignores_non_finite_values_and_rates_count_flags():
    w = Window(3)
    for x in (1.0, float("nan"), 2.0, float("inf"), 3.0, 10.0):
        w.add(x)
    assert list(w.s) == [2.0, 3.0, 10.0] and w.median() == 3.0
    r = RateWindow(4)
    for f in (True, False, True, True, False):
        r.add(f)
    assert r.rate() == pytest.approx(0.5)


def _rows_online(rd, sol):
    """What a live system hands the monitor: the table's rows one by one, the VO increment left for the
    monitor to compute from dx, dy, dtheta and the laser mount."""
    for kw in monitor_inputs(rd, sol):
        kw = dict(kw)
        kw.pop("vo_inc")
        yield kw


def _online(rd, sol, tilt=None, with_vo=True):
    """The online monitor over the table's rows, one update at a time: its events and every step."""
    mon = SingularityMonitor(sol, mount=rd.laser_mount)
    events, steps = [], []
    for kw in monitor_inputs(rd, sol, tilt):
        if not with_vo:
            kw = dict(kw)
            kw.pop("vo_inc")
        events += mon.update(**kw)
        steps.append(mon.last)
    return events + mon.flush(), steps


def _assert_same_as_online(rd, sol, tilt=None):
    online, on_steps = _online(rd, sol, tilt)
    offline, off_steps = detect_meta(rd, sol, tilt_series=tilt)
    # the whole event, evidence and values included, in the same order (the online monitor's own form made
    # a record as detect_meta makes it)
    mine = [singularity_of_monitor(e).to_dict() for e in online]
    assert json.dumps([e.to_dict() for e in offline], sort_keys=True) == json.dumps(mine, sort_keys=True)
    # the steps the vectorised detector returns are the online steps where something fired or was voted
    by_t = {s.t: s for s in on_steps}
    busy = [s for s in on_steps if any(s.fired(x) for x in s.indicators) or any(s.votes.values())]
    assert {s.t for s in busy} <= {s.t for s in off_steps}
    for off in off_steps:
        on = by_t[off.t]
        assert off.votes == on.votes and off.stressors == on.stressors
        for x in set(on.indicators) | set(off.indicators):
            assert off.fired(x) == on.fired(x)
            for k, v in on.indicators.get(x, {}).items():
                assert off.indicators[x].get(k, 0.0) == pytest.approx(v, rel=1e-12, abs=1e-15)
            # the evidence of every indicator that fired: value, baseline and scale it was judged against
            for k in off.fired(x):
                want = on.evidence.get(k)
                if want is not None:
                    assert off.evidence[k] == pytest.approx(want, rel=1e-12, abs=1e-15, nan_ok=True), (off.t, k)
        # the step's values (what an event reports at its peak) and the geometry's weak direction
        assert off.values.keys() == on.values.keys(), off.t
        for k, v in on.values.items():
            assert off.values[k] == pytest.approx(v, rel=1e-12, abs=1e-15, nan_ok=True), (off.t, k)
        assert off.direction_world == on.direction_world and off.weak_theta == on.weak_theta
    assert sum(bool(s.fired(x)) for s in off_steps for x in s.indicators) > 0  # not a comparison of nothing
    return online


def test_vectorised_detector_gives_the_online_monitors_events_on_a_saved_run(tmp_path):
    run = make_run(tmp_path / "r", contact=(12.0, 14.0), dropout=(6.0, 7.0), degen=(20.0, 24.0))
    rd = load_run(run)
    online = _assert_same_as_online(rd, VO)
    assert {"sensor-dropout", "degenerate-geometry", "wall-contact"} <= {e["cause"] for e in online}
    # a live system hands the rows without the VO increment: the monitor computes it (equal to rounding)
    live, _ = _online(rd, VO, with_vo=False)
    assert [(e["t_start"], e["t_end"], e["cause"], e["indicators"]) for e in live] == [
        (e["t_start"], e["t_end"], e["cause"], e["indicators"]) for e in online
    ]


@pytest.fixture(scope="module")
def generated_run(tmp_path_factory):
    from navscope.nav import run_solutions
    from navscope.sim import simulate
    from navscope.sim.generate import generate_world

    g = generate_world(7, "corridor-rich", max_duration=30.0)
    ds = simulate(g.text, seed=0)
    return run_solutions(ds, tmp_path_factory.mktemp("gen") / "run"), ds


def test_vectorised_detector_gives_the_online_monitors_events_on_a_generated_world(generated_run):
    from navscope.singularity.detect import tilt_series

    run, ds = generated_run
    rd = load_run(run)
    tilt = tilt_series(rd, dataset=ds)
    assert tilt is not None
    n = 0
    for sol in sorted(rd.diagnostics):
        n += len(_assert_same_as_online(rd, sol, tilt))
    assert n >= 3  # the world has a wall hit and more: the comparison is not of empty lists


def test_vectorised_baselines_equal_the_window_on_heavy_tailed_values():
    from navscope.singularity._batch import _Baseline, _fixed_point
    from navscope.singularity.monitor import MonitorParams, _History

    rng = np.random.default_rng(3)
    x = rng.standard_t(2, 3000)
    x[rng.random(3000) < 0.02] = np.nan
    x[1000:1200] += 40.0  # a lasting change of regime: enters after `adapt` fired values
    p = MonitorParams(adapt=150)
    ((med, sig, cnt),) = _fixed_point([_Baseline(x, p, 0.05)], lambda st: np.abs(x - st[0][0]) > 5 * st[0][1])
    h = _History(p.history, p.sigma_refresh, p.tail_q)
    for i, v in enumerate(x.tolist()):
        m, s, n = h.stats(0.05)
        assert (m, s, n) == (med[i], sig[i], cnt[i])
        h.push(v, abs(v - m) > 5 * s, p.adapt)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 30), st.integers(1, 6))
def test_baselines_carried_from_the_last_round_equal_ones_computed_afresh(seed, history, rounds):
    # each fixed-point round computes only the windows whose values changed: the same as all windows again
    from navscope.singularity._batch import _Baseline
    from navscope.singularity.monitor import MonitorParams

    rng = np.random.default_rng(seed)
    x = rng.standard_t(3, 300)
    x[rng.random(300) < 0.05] = np.nan
    p = MonitorParams(history=history, sigma_refresh=max(1, history // 3), adapt=4)
    carried = _Baseline(x, p, 0.01)
    fired = rng.random(300) < 0.1
    for _ in range(rounds):
        flip = rng.random(300) < rng.choice([0.003, 0.02, 0.3])
        fired = fired ^ flip
        got = carried.stats(fired)
        want = _Baseline(x, p, 0.01).stats(fired)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)


def _feed(mon, n, vo, enc, ins=None, t0=0.0):
    out = []
    for k in range(n):
        t = t0 + 0.1 * (k + 1)
        row = {
            "t": t,
            "t_prev": t - 0.1,
            "n_points": 170,
            "n_valid": 150,
            "valid_ratio": 0.88,
            "rejection_ratio": 0.04,
            "residual": 0.01,
            "condition": 4.0,
            "eig0": 30.0,
            "reason": "converged",
        }
        v, e = vo(k), enc(k)
        out += mon.update(row, encoder_inc=e, ins_inc=None if ins is None else ins(k), vo_inc=v)
    return out


def test_a_degeneracy_of_the_variants_own_rejection_is_not_the_scenes():
    # nn-at's adaptive threshold keeps one wall (kept set at 800) where the pre-rejection set is at 9: no
    # degenerate-geometry alarm; the same kept set with a degenerate pre-rejection set (a corridor) is one,
    # online and over the recorded table alike
    from navscope.singularity._batch import detect_meta_arrays

    def rows(cond_all):
        out = []
        for k in range(200):
            deg = 100 <= k < 110
            out.append({"t": 0.1 * (k + 1), "t_prev": 0.1 * k, "n_points": 170, "n_valid": 150,
                        "valid_ratio": 0.88, "rejection_ratio": 0.04, "residual": 0.01,
                        "condition": 800.0 if deg else 5.0, "condition_all": cond_all if deg else 5.0,
                        "eig0": 0.3 if deg else 30.0, "reason": "converged"})  # fmt: skip
        return out

    enc = (0.05, 0.0, 0.0)
    for cond_all, want in ((9.0, []), (800.0, ["degenerate-geometry"])):
        mon = SingularityMonitor("vo-nn-at")
        rs = rows(cond_all)
        out = [e for r in rs for e in mon.update(r, encoder_inc=enc, vo_inc=enc)] + mon.flush()
        assert [e["cause"] for e in out] == want, cond_all
        cols = {k: np.array([r[k] for r in rs]) for k in rs[0]}
        cols.update(encoder_inc=np.tile(enc, (len(rs), 1)), vo_inc=np.tile(enc, (len(rs), 1)))
        batch, _ = detect_meta_arrays(cols, "vo-nn-at")
        assert [e["cause"] for e in batch] == want, cond_all


def test_a_solution_biased_against_the_encoder_is_not_flagged_for_being_itself():
    rng = np.random.default_rng(3)
    # a point-to-point matcher that under-estimates every 5 cm step by 14 mm (its sampling bias), with noise
    vo = lambda k: (0.036 + 0.002 * rng.normal(), 0.001 * rng.normal(), 0.001 * rng.normal())  # noqa: E731
    enc = lambda k: (0.05, 0.0, 0.0)  # noqa: E731
    mon = SingularityMonitor("vo-nn-at")
    out = _feed(mon, 600, vo, enc) + mon.flush()
    assert out == []
    # the same bias is a disagreement for the first pairs, before the baseline exists: the absolute bar
    # of the raw innovation (1) is what it is judged against then
    first = SingularityMonitor("vo-nn-at")
    _feed(first, 1, lambda k: (0.02, 0.0, 0.0), enc)
    assert first.last.values["innovation_ve"] > 1.0


def test_a_biased_solution_still_flags_a_real_departure():
    rng = np.random.default_rng(4)
    enc = lambda k: (0.05, 0.0, 0.0) if not 300 <= k < 320 else (0.05, 0.0, 0.0)  # noqa: E731
    # the VO, biased all along, sees the robot stop for 2 s (a wall) while the encoder goes on counting
    vo = lambda k: ((0.036 if not 300 <= k < 320 else 0.0) + 0.002 * rng.normal(), 0.0, 0.0)  # noqa: E731
    mon = SingularityMonitor("vo-nn-at")
    out = _feed(mon, 400, vo, enc) + mon.flush()
    assert len(out) == 1 and out[0]["solution"] == "encoder" and out[0]["cause"] == "wall-contact"
    assert 30.0 <= out[0]["t_start"] <= 30.2 and 31.8 <= out[0]["t_end"] <= 32.4
    ev = out[0]["details"]["evidence"]["disagreement-vo-encoder"]
    assert ev["baseline"] > 0.3 and ev["scale"] > 0  # the bias (the encoder counts more) is the baseline


def test_agreeing_better_than_the_baseline_is_no_departure():
    from navscope.singularity.monitor import away_from_agreement

    assert away_from_agreement(1.5, 0.5) == 1.0  # away from agreement: the whole departure
    assert away_from_agreement(0.2, 0.5) == 0.0  # between the baseline and agreement: none
    assert away_from_agreement(-0.5, 0.5) == 0.5  # across agreement: the part beyond it
    assert away_from_agreement(-0.3, 0.0) == 0.3
    rng = np.random.default_rng(5)

    # the VO's estimate fading to zero over 6 s while the robot drives on (a slow failure that the baseline
    # absorbs), then the robot stops at 25 s: VO and encoder agree again, which is no singularity of either
    def vo(k: int) -> tuple[float, float, float]:
        x = 0.042 * max(0.0, 1.0 - max(0, k - 100) / 60.0) if k < 250 else 0.0
        return (x + 0.002 * rng.normal(), 0.001 * rng.normal(), 0.0005 * rng.normal())

    def enc(k: int) -> tuple[float, float, float]:
        return (0.042, 0.0, 0.0) if k < 250 else (0.0, 0.0, 0.0)

    mon = SingularityMonitor("vo-nn-at")
    out = _feed(mon, 400, vo, enc) + mon.flush()
    assert all(e["t_end"] <= 25.5 for e in out), [(e["t_start"], e["t_end"], e["solution"]) for e in out]


def _stall_run(out, stall=(10.0, 11.0), T=20.0):
    """A run table where the encoder freezes for ``stall`` (no increment at all), then jumps to catch up."""
    rng = np.random.default_rng(0)
    out.mkdir(parents=True, exist_ok=True)
    ts = np.round(np.arange(0.0, T, 0.1), 6)
    n = ts.size - 1
    inc = np.tile([0.05, 0.0, 0.01], (n, 1))
    P = np.zeros((ts.size, 3))
    for k in range(n):
        P[k + 1] = compose(P[k], inc[k])
    gt = Trajectory(ts, P)
    # the encoder logger: frozen inside the stall, then the whole motion at once on the first pair after it
    E = P.copy()
    frozen = (ts > stall[0]) & (ts <= stall[1])
    last = None
    for k in range(ts.size):
        if frozen[k]:
            if last is None:
                last = E[k - 1].copy()
            E[k] = last
    enc = Trajectory(ts, E)
    vo = inc + rng.normal(0, [0.001, 0.001, 0.0005], inc.shape)
    V = np.zeros((ts.size, 3))
    for k in range(n):
        V[k + 1] = compose(V[k], vo[k])
    diag = dict(
        t=ts[1:],
        t_prev=ts[:-1],
        n_points=np.full(n, 175.0),
        n_valid=np.full(n, 160.0),
        valid_ratio=np.full(n, 0.9),
        rejection_ratio=rng.uniform(0.02, 0.06, n),
        residual=rng.uniform(0.008, 0.012, n),
        reason=np.array(["converged"] * n),
        eig0=np.full(n, 30.0),
        condition=rng.uniform(3, 8, n),
        weak_world_x=np.ones(n),
        weak_world_y=np.zeros(n),
        weak_theta=np.zeros(n),
        dx=vo[:, 0],
        dy=vo[:, 1],
        dtheta=vo[:, 2],
    )
    (out / "diagnostics").mkdir(exist_ok=True)
    write_table(diag, out / "diagnostics" / f"{VO}.parquet")
    for name, tr in (("ground-truth", gt), ("encoder", enc), (VO, Trajectory(ts, V))):
        write_tum(tr, out / "trajectories" / f"{name}.tum")
    stall_event = Event("odom_stall", stall[0], stall[1], (0.0, 0.0, 0.0), 0.0, {"samples": int(frozen.sum())})
    events = [stall_event.to_dict()]
    run = dict(
        format_version=RUN_FORMAT_VERSION,
        dataset=None,
        dataset_format="memory",
        world_name="test",
        seed=0,
        has_ground_truth=True,
        solutions=["ground-truth", "encoder", VO],
        config={},
        versions={},
        timings_s={},
        laser_mount={"x_m": 0.0, "y_m": 0.0, "yaw_deg": 0.0},
        events=events,
        t0_s=0.0,
    )
    (out / "run.json").write_text(json.dumps(run))
    (out / "evaluation.json").write_text(json.dumps({"reference": "ground-truth", "align": "se2", "solutions": {}}))
    return out


def test_odometry_stall_then_jump_is_found_named_and_scored(tmp_path):
    run = _stall_run(tmp_path / "r")
    rd = load_run(run)
    meta, _ = detect_meta(rd, VO)
    enc = [e for e in meta if e.solution == "encoder"]
    assert [e.cause for e in enc] == ["odometry-stall"], meta
    assert "odometry-stall" in enc[0].indicators
    assert enc[0].t_start_s <= 10.4 and enc[0].t_end_s >= 11.1  # through the jump that catches up
    res = detect_run(run, score=True)
    inc = [i for i in res.incidents if i.cause == "odometry-stall"]
    assert len(inc) == 1 and inc[0].solutions == ("encoder",)
    assert set(inc[0].detectors) >= {"meta-data"}
    assert not [i for i in res.incidents if i.cause in ("wall-contact", "wheel-slip")]
    s = res.score["detectors"]["meta-data"]["solutions"]["encoder"]
    assert s["expected_events"] == 1 and s["found"] == 1 and s["named"] == 1 and s["precision"] == 1.0


def test_a_robot_standing_still_is_no_stall():
    mon = SingularityMonitor("vo")
    out = _feed(mon, 80, lambda k: (0.0, 0.0, 0.0), lambda k: (0.0, 0.0, 0.0)) + mon.flush()
    assert out == []


def test_stressors_are_context_never_a_singularity():
    # a fast turn in place on every pair, every source agreeing: stressors, and no event
    mon = SingularityMonitor("vo")
    turn = lambda k: (0.0, 0.0, 0.08)  # noqa: E731
    out = _feed(mon, 60, turn, turn, turn) + mon.flush()
    assert out == []
    assert "fast-turn" in mon.last.stressors
    big = SingularityMonitor("vo")
    step = lambda k: (0.2, 0.0, 0.0)  # noqa: E731
    assert _feed(big, 30, step, step, step) + big.flush() == []
    assert "large-guess" in big.last.stressors


def test_incidents_group_solutions_and_keep_the_detail(tmp_path):
    run = make_run(tmp_path / "r", contact=(12.0, 14.0), dropout=(6.0, 7.0))
    res = detect_run(run)
    causes = [i.cause for i in res.incidents]
    assert "wall-contact" in causes and "sensor-dropout" in causes
    wc = [i for i in res.incidents if i.cause == "wall-contact"][0]
    assert wc.solutions == ("encoder",) and set(wc.detectors) == {"ground-truth", "meta-data"}
    assert wc.x_m is not None and math.isfinite(wc.x_m) and wc.y_m is not None and math.isfinite(wc.y_m)
    assert wc.t_start_rel_s == pytest.approx(wc.t_start_s - 0.004)
    assert any(k.startswith("disagreement") or k.startswith("error-") for k in wc.evidence)
    for inc in res.incidents:
        for d in inc.detail:
            assert d.cause in (inc.cause, "unexplained")


def test_worker_processes_give_the_serial_result(tmp_path):
    import shutil

    from navscope.singularity.detect import detect

    run = make_run(tmp_path / "r", contact=(12.0, 14.0), dropout=(6.0, 7.0), degen=(20.0, 24.0))
    shutil.copy(run / "diagnostics" / f"{VO}.parquet", run / "diagnostics" / "vo-plicp-at.parquet")
    shutil.copy(run / "trajectories" / f"{VO}.tum", run / "trajectories" / "vo-plicp-at.tum")
    rd = load_run(run)
    seen = []
    serial = detect(rd, workers=1)
    forked = detect(rd, workers=2, progress=lambda stage, done, total: seen.append((stage, done, total)))
    assert json.dumps(serial, sort_keys=True, default=str) == json.dumps(forked, sort_keys=True, default=str)
    assert {e.solution for e in serial} >= {VO, "vo-plicp-at", "encoder"}
    meta = [x for x in seen if x[0] == "meta-data"]
    assert meta[-1][1] == meta[-1][2] == 2 * len(rd.diagnostics[VO]["t"])


def test_a_log_whose_stamps_step_backwards_keeps_its_file_order(tmp_path):
    # a real log (Intel) may step back in time where the robot stood; sorted by time its poses would interleave
    run = make_run(tmp_path / "r", contact=None)
    t = np.array([0.0, 0.1, 0.2, 0.15, 0.4, 0.5])
    P = np.column_stack([np.arange(6) * 0.1, np.zeros(6), np.zeros(6)])  # 10 cm per scan, in file order
    write_tum(Trajectory(t, P), run / "trajectories" / "encoder.tum")
    rd = load_run(run)
    assert list(rd.file_order) == ["encoder"]  # the others are in time order already
    got = rd.poses_at_stamps("encoder", np.array([0.15, 0.2, 0.4, 0.45]))
    assert got[0, 0] == pytest.approx(0.3) and got[1, 0] == pytest.approx(0.2) and got[2, 0] == pytest.approx(0.4)
    assert got[3, 0] == pytest.approx(rd.trajectories["encoder"].interpolate(np.array([0.45]))[0, 0])  # no stamp
    from navscope.singularity.meta import _increments

    inc = _increments(rd, "encoder", np.array([0.2, 0.15]), np.array([0.15, 0.4]))
    assert inc[:, 0] == pytest.approx([0.1, 0.1])  # the file's own steps, not a step back in time


def test_a_window_over_stamps_that_step_back_never_ends_before_it_starts():
    # Intel's stamps step back in 420 of 8131 pairs: a singularity whose first pair is such a step (its earlier
    # scan stamped after its later one) still spans every stamp it holds, so that singularities.json reads back
    from navscope.singularity.monitor import SingularityMonitor

    mon = SingularityMonitor("vo-nn-at")

    def enc(k: int) -> tuple[float, float, float]:
        return (0.04, 0.0, 0.0)

    def vo(k: int) -> tuple[float, float, float]:
        return (0.04 + (0.5 if k in (150, 151) else 0.0), 0.0, 0.0)  # VO departs from the encoder on two pairs

    out = []
    for k in range(300):
        t = 0.1 * (k + 1)
        t_prev = t - 0.1
        if k == 150:
            t_prev = t + 0.9  # the log stamped the earlier scan 0.9 s late
        row = {
            "t": t,
            "t_prev": t_prev,
            "n_points": 170,
            "n_valid": 150,
            "valid_ratio": 0.88,
            "rejection_ratio": 0.04,
            "residual": 0.01,
            "condition": 4.0,
            "eig0": 30.0,
            "reason": "converged",
        }
        out += mon.update(row, encoder_inc=enc(k), ins_inc=None, vo_inc=vo(k))
    out += mon.flush()
    hit = [e for e in out if e["t_start"] <= 15.2 and e["t_end"] >= 15.0]
    assert hit, [(e["t_start"], e["t_end"]) for e in out]
    assert all(e["t_end"] >= e["t_start"] and e["t_start"] <= e["t_peak"] <= e["t_end"] for e in out)
    assert any(e["t_end"] >= 15.1 + 0.9 for e in hit)  # the late stamp is inside the window
