"""Singularity identification on constructed run directories (the contract of docs/architecture.md 3.4), detector by detector."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from navscope.base.jsonsafe import json_safe
from navscope.dataset import Event
from navscope.nav.run import write_table
from navscope.rundir import RUN_FORMAT_VERSION
from navscope.singularity import CAUSES, SingularityMonitor, detect_run
from navscope.singularity._common import axis_name, mean_axis
from navscope.singularity._rundir import load_run
from navscope.singularity.detect import _kept
from navscope.singularity.fuse import fuse
from navscope.singularity.meta import monitor_inputs
from navscope.singularity.records import FORMAT_VERSION, Evidence, Pose, Singularities, Singularity
from navscope.singularity.score import score_events
from navscope.trajectory import Trajectory, compose, relative, write_tum


def make_run(out, T=30.0, contact=(12.0, 14.0), degen=None, dropout=None, seed=0, rate=10.0):
    rng = np.random.default_rng(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tf = np.arange(0, T + 1e-9, 0.02)
    v = np.full(tf.size, 0.5)
    w = 0.15 * np.sin(tf / 4)
    blocked = (tf >= contact[0]) & (tf < contact[1]) if contact else np.zeros(tf.size, bool)

    def integrate(v, w, noise=0.0):
        P = np.zeros((tf.size, 3))
        for i in range(1, tf.size):
            dt = tf[i] - tf[i - 1]
            inc = np.array([v[i] * dt * (1 + noise * rng.normal()), 0, w[i] * dt * (1 + noise * rng.normal())])
            P[i] = compose(P[i - 1], inc)
        return P

    G = integrate(np.where(blocked, 0, v), np.where(blocked, 0, w))
    E = integrate(v * 1.02, w * 1.03, 0.01)
    I = integrate(np.where(blocked, 0, v) * 0.99, np.where(blocked, 0, w), 0.03)
    ts = np.arange(0.004, T - 0.01, 1 / rate)
    gt = Trajectory(tf, G)
    Gs = gt.interpolate(ts)
    inc_true = relative(Gs[:-1], Gs[1:])
    vo_inc = inc_true + rng.normal(0, [0.002, 0.002, 0.001], inc_true.shape)
    n = ts.size - 1
    cond = rng.uniform(3, 8, n)
    eig0 = rng.uniform(20, 40, n)
    nval = rng.integers(150, 170, n).astype(float)
    npts = np.full(n, 175.0)
    rej = rng.uniform(0.02, 0.06, n)
    res = rng.uniform(0.008, 0.012, n)
    reason = np.array(["converged"] * n, dtype=object)
    wwx = np.ones(n)
    wwy = np.zeros(n)
    wth = np.zeros(n)
    if degen:
        m = (ts[1:] >= degen[0]) & (ts[1:] < degen[1])
        cond[m] = 5000
        eig0[m] = 0.01
        wwx[m] = np.cos(0.3)
        wwy[m] = np.sin(0.3)
        vo_inc[m, 0] += 0.02
    if dropout:
        m = (ts[1:] >= dropout[0]) & (ts[1:] < dropout[1])
        npts[m] = 3
        nval[m] = 0
        reason[m] = "too_few_correspondences"
    # encoder guess at scan pairs
    Et = Trajectory(tf, E).interpolate(ts)
    enc_inc = relative(Et[:-1], Et[1:])
    if dropout:
        vo_inc[m] = enc_inc[m]
    V = np.zeros((ts.size, 3))
    V[0] = Gs[0]
    for k in range(n):
        V[k + 1] = compose(V[k], vo_inc[k])
    diag = dict(
        pair=np.arange(1, n + 1),
        converged=reason == "converged",
        reason=reason.astype(str),
        iterations=np.full(n, 8),
        n_points=npts,
        n_candidates=npts,
        n_valid=nval,
        valid_ratio=nval / np.maximum(npts, 1),
        rejection_ratio=rej,
        residual=res,
        dmax=np.full(n, 0.1),
        eig0=eig0,
        eig1=eig0 * 2,
        eig2=eig0 * cond,
        condition=cond,
        weak_x=wwx,
        weak_y=wwy,
        weak_theta=wth,
        dx=vo_inc[:, 0],
        dy=vo_inc[:, 1],
        dtheta=vo_inc[:, 2],
        guess_dx=enc_inc[:, 0],
        guess_dy=enc_inc[:, 1],
        guess_dtheta=enc_inc[:, 2],
        t=ts[1:],
        t_prev=ts[:-1],
        weak_world_x=wwx,
        weak_world_y=wwy,
    )
    (out / "diagnostics").mkdir(exist_ok=True)
    write_table(diag, out / "diagnostics" / "vo-interp-at.parquet")
    for name, tr in (
        ("ground-truth", gt),
        ("encoder", Trajectory(tf, E)),
        ("ins", Trajectory(tf, I)),
        ("vo-interp-at", Trajectory(ts, V)),
    ):
        write_tum(tr, out / "trajectories" / f"{name}.tum")
    ranges = np.round(5.0 + rng.normal(0, 0.005, (ts.size, 181)), 2).astype(np.float32)
    if dropout:
        ranges[(ts >= dropout[0]) & (ts < dropout[1])] = 20.0
    np.savez_compressed(
        out / "scans.npz",
        t=ts,
        ranges=ranges,
        angle_min=-np.pi / 2,
        angle_increment=np.pi / 180,
        range_min=0.02,
        range_max=20.0,
    )
    events = []
    if contact:
        events.append(Event("contact", contact[0], contact[1], (0.0, 0.0, 0.0), 1.0, {"unit": "N"}).to_dict())
    if dropout:
        events.append(
            Event("laser_fault", dropout[0], dropout[1], (0.0, 0.0, 0.0), 1.0, {"fault": "dropout"}).to_dict()
        )
    run = dict(
        format_version=RUN_FORMAT_VERSION,
        dataset=None,
        dataset_format="memory",
        world_name="test",
        seed=seed,
        has_ground_truth=True,
        solutions=["ground-truth", "encoder", "ins", "vo-interp-at"],
        config={},
        versions={},
        timings_s={},
        laser_mount={"x_m": 0.1, "y_m": 0.0, "yaw_deg": 0.0},
        events=events,
        t0_s=float(ts[0]),
    )
    (out / "run.json").write_text(json.dumps(run))
    (out / "evaluation.json").write_text(json.dumps({"reference": "ground-truth", "align": "se2", "solutions": {}}))
    return out


VO = "vo-interp-at"


INCIDENT_KEYS = {
    "id",
    "t_start_s",
    "t_end_s",
    "t_start_rel_s",
    "t_end_rel_s",
    "x_m",
    "y_m",
    "cause",
    "severity",
    "level",
    "solutions",
    "detectors",
    "evidence",
    "stressors",
    "detail",
}


def _check_schema(res):
    """The file form of singularities.json: every field names its unit (docs/architecture.md 3.4.9)."""
    if isinstance(res, Singularities):
        res = json.loads(json.dumps(json_safe(res.to_dict())))
    assert set(res) == {"format_version", "incidents", "events", "t0_s", "score"}
    assert res["format_version"] == FORMAT_VERSION
    ids = [i["id"] for i in res["incidents"]]
    assert ids == [f"I{k}" for k in range(1, len(ids) + 1)]
    starts = [i["t_start_s"] for i in res["incidents"]]
    assert starts == sorted(starts)
    for inc in res["incidents"]:
        assert set(inc) == INCIDENT_KEYS
        assert inc["cause"] in CAUSES and inc["level"] in ("low", "medium", "high")
        assert 0 <= inc["severity"] <= 10
        assert inc["t_start_rel_s"] == pytest.approx(inc["t_start_s"] - res["t0_s"])
        assert set(inc["detectors"]) <= {"ground-truth", "meta-data", "relations"} and inc["detectors"]
        assert set(inc["stressors"]) <= {"fast-turn", "large-guess", "low-overlap", "mover-in-view"}
        assert inc["solutions"] == sorted({d["solution"] for d in inc["detail"]})
        for v in inc["evidence"].values():
            assert set(v) == {"value", "baseline", "scale", "unit"}
    assert sum(len(i["detail"]) for i in res["incidents"]) == len(res["events"])
    for e in res["events"]:
        for k in (
            "id",
            "solution",
            "t_start_s",
            "t_end_s",
            "t_peak_s",
            "t_start_rel_s",
            "t_end_rel_s",
            "pose",
            "severity",
            "level",
            "indicators",
            "cause",
            "detectors",
            "details",
        ):
            assert k in e, k
        assert not {"t_start", "t_end", "t_peak", "t_start_rel", "t_end_rel"} & set(e)
        assert e["t_start_s"] <= e["t_peak_s"] + 1e-9 and e["t_peak_s"] <= e["t_end_s"] + 1e-9
        assert e["severity"] >= 0 and e["level"] in ("low", "medium", "high")
        assert e["cause"] in CAUSES
        assert set(e["detectors"]) <= {"ground-truth", "meta-data", "relations"} and e["detectors"]
        assert set(e["pose"]) == {"x_m", "y_m", "theta_deg"}
        for det in ("ground-truth", "relations"):
            for d in _parts(e["details"].get(det)):
                assert set(d.get("peak_error_increment", {"x_m": 0, "y_m": 0, "theta_deg": 0})) == {
                    "x_m",
                    "y_m",
                    "theta_deg",
                }
        for d in _parts(e["details"].get("meta-data")):
            assert not {"tilt", "residual"} & set(d.get("values_at_peak") or {})


def _parts(d):
    return d if isinstance(d, list) else ([d] if isinstance(d, dict) else [])


def test_clean_run_has_no_singularity(tmp_path):
    res = detect_run(make_run(tmp_path / "r", contact=None), score=True)
    _check_schema(res)
    assert res.events == ()
    assert res.score["reference"] == "event log" and "event log" in res.score["reference_headline"]
    path = tmp_path / "r" / "singularities.json"
    assert Singularities.from_dict(json.loads(path.read_text()), path) == res  # in memory exactly as on disk


def test_wall_contact_found_by_both_detectors(tmp_path):
    res = detect_run(make_run(tmp_path / "r", contact=(12.0, 14.0)), score=True)
    _check_schema(res)
    enc = [e for e in res.events if e.solution == "encoder"]
    assert len(enc) == 1
    e = enc[0]
    assert e.cause == "wall-contact"
    assert set(e.detectors) == {"ground-truth", "meta-data"}
    assert 11.0 <= e.t_start_s <= 12.5 and 13.8 <= e.t_end_s <= 15.5
    assert "blocked" in e.indicators and "error-step" in e.indicators
    # the blocked robot does not disturb the scan matcher
    assert not [x for x in res.events if x.solution == VO]
    sc = res.score["detectors"]
    for det in ("ground-truth", "meta-data"):
        s = sc[det]["solutions"]["encoder"]
        assert s["recall"] == 1.0 and s["precision"] == 1.0 and s["cause_accuracy"] == 1.0


def test_wall_contact_from_meta_data_alone(tmp_path):
    run = make_run(tmp_path / "r", contact=(12.0, 14.0))
    (run / "trajectories" / "ground-truth.tum").unlink()
    res = detect_run(run)
    enc = [e for e in res.events if e.solution == "encoder"]
    assert len(enc) == 1 and enc[0].cause == "wall-contact" and enc[0].detectors == ("meta-data",)


def test_wheel_slip_when_vo_moves(tmp_path):
    # the encoder over-reports motion by 60 % for 2 s while VO and INS agree: slip, not contact
    run = make_run(tmp_path / "r", contact=None)
    from navscope.trajectory import read_tum

    enc = read_tum(run / "trajectories" / "encoder.tum")
    inc = enc.increments()
    m = (enc.t[1:] >= 8) & (enc.t[1:] < 10)
    inc[m, 0] *= 1.6
    write_tum(Trajectory.from_increments(enc.t, inc, start=enc.poses[0]), run / "trajectories" / "encoder.tum")
    res = detect_run(run)
    ev = [e for e in res.events if e.solution == "encoder"]
    assert len(ev) == 1 and ev[0].cause == "wheel-slip"
    assert 7.5 <= ev[0].t_start_s <= 8.5


def test_sensor_dropout_named(tmp_path):
    res = detect_run(make_run(tmp_path / "r", contact=None, dropout=(6.0, 7.0)), score=True)
    vo = [e for e in res.events if e.solution == VO]
    assert len(vo) == 1
    assert vo[0].cause == "sensor-dropout" and "sensor-dropout" in vo[0].indicators
    assert 5.8 <= vo[0].t_start_s <= 6.2 and vo[0].t_end_s <= 7.3
    assert res.score["detectors"]["meta-data"]["solutions"][VO]["recall"] == 1.0


def test_degenerate_geometry_axis_named(tmp_path):
    res = detect_run(make_run(tmp_path / "r", contact=None, degen=(20.0, 24.0)))
    vo = [e for e in res.events if e.solution == VO]
    assert len(vo) == 1
    e = vo[0]
    assert e.cause == "degenerate-geometry" and set(e.detectors) == {"ground-truth", "meta-data"}
    assert e.details["axis"] == "17deg"  # the constructed weak direction is 0.3 rad from the x axis
    assert abs(e.details["axis_angle_deg"] - 17.2) < 0.5


def test_monitor_online_equals_offline(tmp_path):
    run = make_run(tmp_path / "r", contact=(12.0, 14.0), dropout=(6.0, 7.0), degen=(20.0, 24.0))
    rd = load_run(run)
    mon = SingularityMonitor(VO, mount=rd.laser_mount)
    online = []
    emitted_at = []
    for kw in monitor_inputs(rd, VO):
        for ev in mon.update(**kw):
            online.append(ev)
            emitted_at.append(kw["meta"]["t"])
    online.extend(mon.flush())
    res = detect_run(run)
    offline = [e for e in res.events if "meta-data" in e.detectors]
    assert sorted((e["solution"], e["cause"]) for e in online) == sorted((e.solution, e.cause) for e in offline)
    for on in online:
        off = [e for e in offline if (e.solution, e.cause) == (on["solution"], on["cause"])][0]
        assert off.t_start_s <= on["t_start"] + 1e-9 and on["t_end"] <= off.t_end_s + 1e-9
    # a short window of delay: each event leaves the monitor at most `hold` scans after its last active one
    for ev, t in zip(online, emitted_at):
        assert t - ev["t_end"] <= mon.delay * 0.1 + 1e-6


def test_monitor_streaming_without_encoder_or_ins():
    mon = SingularityMonitor("vo")
    out = []
    for k in range(60):
        bad = 30 <= k < 33
        row = {
            "t": 0.1 * (k + 1),
            "t_prev": 0.1 * k,
            "n_points": 3 if bad else 170,
            "n_valid": 0 if bad else 150,
            "valid_ratio": 0.0 if bad else 0.88,
            "rejection_ratio": 0.04,
            "residual": 0.01,
            "condition": 4.0,
            "eig0": 30.0,
            "reason": "too_few_correspondences" if bad else "converged",
            "dx": 0.05,
            "dy": 0.0,
            "dtheta": 0.0,
        }
        out += mon.update(row, valid_fraction=0.02 if bad else 0.95)
        if bad:
            assert "sensor-dropout" in mon.last.fired("vo")
    out += mon.flush()
    assert len(out) == 1 and out[0]["cause"] == "sensor-dropout" and out[0]["pose"] is None


def test_axis_names():
    assert axis_name((1, 0), 0.0)[0] == "x"
    assert axis_name((-0.02, 1.0), 0.1)[0] == "y"
    assert axis_name((1, 1), 0.0)[0] == "45deg"
    assert axis_name((1, 0), 0.9)[0] == "rotation"
    d = mean_axis(np.array([[1.0, 0.01], [-1.0, 0.01]]))  # sign-free average
    assert abs(abs(d[0]) - 1) < 1e-3


def test_fuse_merges_overlapping_windows():
    a = Singularity(
        solution="encoder",
        t_start_s=1.0,
        t_end_s=3.0,
        t_peak_s=2.0,
        pose=Pose(0.0, 0.0, 0.0),
        severity=2.0,
        indicators=("error-step",),
        cause="wall-contact",
        detectors=("ground-truth",),
        evidence={"error-translation": Evidence(3.0, 0.1, 0.2)},
        details={"cause_votes": {"wall-contact": 2}},
    )
    b = replace(
        a,
        t_start_s=2.5,
        t_end_s=4.0,
        t_peak_s=3.5,
        severity=5.0,
        indicators=("blocked",),
        detectors=("meta-data",),
        evidence={},
        details={"cause_votes": {"wall-contact": 4}},
    )
    c = replace(a, t_start_s=10.0, t_end_s=11.0, t_peak_s=10.5)
    d = replace(a, solution="ins")
    out = fuse([a, b, c, d])
    enc = [e for e in out if e.solution == "encoder"]
    assert len(enc) == 2 and len(out) == 3
    m = enc[0]
    assert (m.t_start_s, m.t_end_s, m.t_peak_s, m.severity) == (1.0, 4.0, 3.5, 5.0)
    assert m.detectors == ("ground-truth", "meta-data") and m.indicators == ("blocked", "error-step")
    assert m.level == "high" and m.cause == "wall-contact"
    # each detector's own details, with their evidence; the union of the evidence on the fused record
    assert m.details["ground-truth"]["evidence"]["error-translation"]["unit"] == "1"
    assert m.evidence == {"error-translation": Evidence(3.0, 0.1, 0.2, "1")}
    assert set(m.details["fused_cause_votes"]) == {"wall-contact"}


def test_fuse_joins_a_failure_and_its_recovery_that_a_ground_truth_window_spans():
    """Two meta-data windows of one solution that only touch stay apart, unless a ground-truth window merged
    into one of them reaches over the other: then they overlap, and overlapping windows are one singularity."""
    fail = Singularity("vo-nn-dist", 40.6, 41.3, 40.8, None, 2.0, ("disagreement",), "unexplained", ("meta-data",))
    after = replace(fail, t_start_s=41.3, t_end_s=41.6, t_peak_s=41.4, severity=1.2)
    truth = replace(fail, t_start_s=40.6, t_end_s=41.6, severity=3.0, detectors=("ground-truth",))
    assert len(fuse([fail, after])) == 2  # touching windows of the monitor stay apart
    out = fuse([fail, after, truth])
    assert len(out) == 1
    m = out[0]
    assert (m.t_start_s, m.t_end_s) == (40.6, 41.6) and m.detectors == ("ground-truth", "meta-data")
    assert len(m.details["meta-data"]) == 2  # both monitor windows kept in the fused record's details


def test_a_weak_unexplained_finding_that_one_kind_of_detector_sees_alone_is_dropped():
    """Below min_severity_unexplained (2), a finding without a cause that only the meta-data detector or only a
    reference detector saw is everyday variability; one both kinds saw, one with a cause or one above the bar
    stays."""
    base = Singularity(
        "vo-nn-at", 10.0, 11.0, 10.5, None, 1.6, ("disagreement",), "unexplained", ("meta-data",),
        details={"meta-data": {"n_steps": 6}},
    )  # fmt: skip
    found = [
        base,
        replace(base, t_start_s=20.0, t_end_s=21.0, t_peak_s=20.5, detectors=("ground-truth",)),
        replace(base, t_start_s=30.0, t_end_s=31.0, t_peak_s=30.5, detectors=("ground-truth", "meta-data")),
        replace(base, t_start_s=40.0, t_end_s=41.0, t_peak_s=40.5, cause="degenerate-geometry"),
        replace(base, t_start_s=50.0, t_end_s=51.0, t_peak_s=50.5, severity=2.4),
    ]
    run = SimpleNamespace(ground_truth=None, trajectories={})
    kept = _kept(found, run, {})
    assert [e.t_start_s for e in kept] == [30.0, 40.0, 50.0]
    assert [e.id for e in kept] == ["S001", "S002", "S003"]
    assert len(_kept(found, run, {"min_severity_unexplained": 1.5})) == 5


def _det(solution, t_start, t_end, cause, detectors):
    """A detection for the scores: only its solution, window, cause and detectors count."""
    return Singularity(solution, t_start, t_end, t_start, None, 1.0, (), cause, tuple(detectors))


def test_score_counts_false_positives_and_misses():
    evs = [Event("contact", 10.0, 12.0), Event("contact", 30.0, 31.0), Event("laser_fault", 50.0, 51.0)]
    det = [
        _det("encoder", 10.3, 12.5, "wall-contact", ["ground-truth"]),
        _det("encoder", 70.0, 71.0, "wheel-slip", ["ground-truth"]),
        _det("vo-nn-at", 50.1, 50.9, "wheel-slip", ["meta-data"]),
        _det("vo-nn-at", 80.0, 90.0, "degenerate-geometry", ["meta-data"]),
    ]
    sc = score_events(det, evs, ["ground-truth", "encoder", "vo-nn-at"])
    g = sc["detectors"]["ground-truth"]["solutions"]["encoder"]
    assert g["precision"] == 0.5 and g["recall"] == 0.5 and g["latency_median_s"] == pytest.approx(0.3)
    assert g["cause_accuracy"] == 1.0
    m = sc["detectors"]["meta-data"]["solutions"]["vo-nn-at"]
    assert m["precision"] == 1.0 and m["unscored"] == 1 and m["recall"] == 1.0 and m["cause_accuracy"] == 0.0
    assert sc["detectors"]["fused"]["overall"]["detections"] == 3


def test_score_names_its_units_and_an_older_score_is_refused_with_the_command(tmp_path):
    from navscope.errors import InputError
    from navscope.singularity.records import read_singularities

    evs = [Event("contact", 10.0, 12.0)]
    det = [_det("encoder", 10.3, 12.5, "wall-contact", ["meta-data"])]
    sc = score_events(det, evs, ["encoder"])
    assert sc["tolerance"] == {"before_s": 0.5, "after_s": 2.0, "min_duration_s": 0.5}
    g = sc["detectors"]["meta-data"]["solutions"]["encoder"]
    assert g["latency_mean_s"] == g["latency_median_s"] == pytest.approx(0.3) and g["latencies_s"] == [0.3]
    assert not {"latency_mean", "latency_median", "latencies"} & set(g)
    run = tmp_path / "run"
    run.mkdir()
    doc = {"format_version": FORMAT_VERSION, "incidents": [], "events": [], "t0_s": 0.0, "score": sc}
    (run / "singularities.json").write_text(json.dumps(doc))
    assert read_singularities(run).score == sc
    sc["tolerance"] = {"before": 0.5, "after": 2.0, "min_duration": 0.5}  # as an older navscope wrote it
    del doc["format_version"]
    (run / "singularities.json").write_text(json.dumps(doc))
    with pytest.raises(
        InputError, match=r"singularities\.json: singularities of an older navscope.*`navscope singularities .*--score`"
    ):
        read_singularities(run)
    (run / "singularities.json").write_text(json.dumps({"incidents": [], "events": [], "t0": 0.0, "score": None}))
    with pytest.raises(InputError, match=r"older navscope.*'format_version'.*`navscope singularities \S+run`"):
        read_singularities(run)


def test_cli_singularities(tmp_path):
    run = make_run(tmp_path / "r", contact=(12.0, 14.0))
    out = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "singularities", str(run), "--score"], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert "wall-contact" in out.stdout
    assert json.loads((run / "singularities.json").read_text())["score"] is not None
    out = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "singularities", str(tmp_path / "nope")], capture_output=True, text=True
    )
    assert out.returncode == 2 and "run.json" in out.stderr


def test_figures_shade_windows_and_draw_weak_direction(tmp_path):
    import matplotlib.image as mpimg

    from navscope.viz.singularities import CAUSE_COLORS, make_singularity_figures

    run = make_run(tmp_path / "r", contact=(12.0, 14.0), degen=(20.0, 24.0))
    res = detect_run(run)
    paths = make_singularity_figures(run, res)
    names = sorted(p.name for p in paths)
    assert names == ["singularities_degeneracy.png", "singularities_errors.png", "singularities_trajectory.png"]

    def has_colour(path, hex_colour, alpha):
        img = mpimg.imread(path)[..., :3]
        rgb = np.array([int(hex_colour[i : i + 2], 16) / 255 for i in (1, 3, 5)])
        want = alpha * rgb + (1 - alpha) * np.ones(3)  # shaded over a white axes background
        return bool((np.abs(img - want).max(axis=-1) < 0.03).sum() > 200)

    err = run / "figures" / "singularities_errors.png"
    assert has_colour(err, CAUSE_COLORS["wall-contact"], 0.3)  # the contact window, shaded
    assert has_colour(err, CAUSE_COLORS["degenerate-geometry"], 0.3)
    assert not has_colour(err, CAUSE_COLORS["sensor-dropout"], 0.3)  # no such event
    assert has_colour(run / "figures" / "singularities_degeneracy.png", CAUSE_COLORS["degenerate-geometry"], 1.0)


def test_figures_drawn_while_the_detectors_run_are_the_same_figures(tmp_path):
    # the CLI starts the figures before the singularities are known: the weak-direction figure at once, in a
    # forked worker, the others when the result comes; the files are those drawn in one process, in order
    from navscope.viz.singularities import SingularityFigures

    run = make_run(tmp_path / "r", contact=(12.0, 14.0), degen=(20.0, 24.0))
    rd = load_run(run)
    with SingularityFigures(rd, tmp_path / "seq") as seq:
        res = detect_run(run)
        one = seq.finish(res)
    with SingularityFigures(rd, tmp_path / "par", workers=2) as par:
        if sys.platform == "linux":
            assert par.nproc == 2 and par._degeneracy is not None  # started before the result exists
        two = par.finish(res)
    assert (
        [p.name for p in one]
        == [p.name for p in two]
        == [
            "singularities_errors.png",
            "singularities_trajectory.png",
            "singularities_degeneracy.png",
        ]
    )
    for a, b in zip(one, two):
        assert a.read_bytes() == b.read_bytes()


def test_relations_stand_in_for_ground_truth(tmp_path):
    from navscope.io.relations import Relations
    from navscope.trajectory import read_tum, relative

    run = make_run(tmp_path / "r", contact=(12.0, 14.0))
    gt = read_tum(run / "trajectories" / "ground-truth.tum")
    (run / "trajectories" / "ground-truth.tum").unlink()
    info = json.loads((run / "run.json").read_text())
    info["solutions"].remove("ground-truth")
    info["has_ground_truth"] = False
    (run / "run.json").write_text(json.dumps(info))
    t = np.arange(0.5, 29.0, 0.1)
    p = gt.interpolate(t)
    rels = Relations(t[:-1], t[1:], relative(p[:-1], p[1:]))
    res = detect_run(run, relations=rels)
    enc = [e for e in res.events if e.solution == "encoder"]
    assert len(enc) == 1 and enc[0].cause == "wall-contact"
    assert set(enc[0].detectors) == {"relations", "meta-data"}
    assert enc[0].details["relations"]["reference"] == "relations"
    # without ground truth the ground-truth detector is never named, not even in an incident
    assert all("ground-truth" not in i.detectors for i in res.incidents)
    _check_schema(res)
    # --score on a real log scores the meta-data detector against the relations' singular spans
    info["world_name"] = None
    info["events"] = []
    (run / "run.json").write_text(json.dumps(info))
    res = detect_run(run, relations=rels, score=True)
    sc = res.score
    assert sc["reference"] == "relations" and list(sc["detectors"]) == ["meta-data"]
    enc_sc = sc["detectors"]["meta-data"]["solutions"]["encoder"]
    assert enc_sc["expected_events"] == 1 and enc_sc["found"] == 1 and enc_sc["precision"] == 1.0
    # the relations name no causes, and a precision is shown beside its chance level
    assert enc_sc["cause_accuracy"] is None and 0.0 <= enc_sc["chance_precision"] < enc_sc["precision"]
    assert "relations" in sc["reference_headline"] and "random" in sc["chance"]
    for r in sc["detectors"]["meta-data"]["solutions"].values():
        if not r["expected_events"]:  # no span to be right about: no precision
            assert r["precision"] is None and r["chance_precision"] is None
    from rich.console import Console

    con = Console(record=True, width=200)
    from navscope.cli.present import print_score

    print_score(sc, con)
    out = con.export_text()
    assert "abnormal:" in out and "chance" in out and "median latency (s)" in out
    head = next(ln for ln in out.splitlines() if "cause acc." in ln)
    row = next(ln for ln in out.splitlines() if "│ encoder" in ln)
    col = [c.strip() for c in head.split("┃")].index("cause acc.")
    assert [c.strip() for c in row.split("│")][col] == "-"  # printed "-", not 0.00


def test_a_mild_tilt_is_expected_of_the_meta_data_detector_only():
    from navscope.dataset import Event
    from navscope.singularity.score import expected_solutions

    sols = ["ground-truth", "encoder", "vo-interp-at", "vo-plicp-at"]
    mild = Event("tilt", 10.0, 10.4, (0.0, 0.0, 0.0), 0.06, {"floor_beams": 47})
    heavy = Event("tilt", 20.0, 20.4, (0.0, 0.0, 0.0), 0.09, {"floor_beams": 104})
    assert expected_solutions(mild, sols, detector="ground-truth") == []
    assert expected_solutions(mild, sols, detector="meta-data") == ["vo-interp-at", "vo-plicp-at"]
    assert expected_solutions(heavy, sols, detector="ground-truth") == ["vo-interp-at", "vo-plicp-at"]
    # a log that does not say how much floor was seen: expected as before
    unknown = Event("tilt", 30.0, 30.4, (0.0, 0.0, 0.0), 0.09, {})
    assert expected_solutions(unknown, sols, detector="ground-truth") == ["vo-interp-at", "vo-plicp-at"]


def _biased_matcher_pair(seed: int):
    """A straight 0.5 m/s drive and a matcher whose lateral bias takes a new, heavy-tailed (Laplace) level
    every 2-4 s (as a point-to-point matcher's sampling bias does with every wall that comes into view),
    plus a real 3 s drift of 0.6 of the motion at 80 s."""
    rng = np.random.default_rng(seed)
    n, dt, v = 1200, 0.1, 0.5
    t = np.arange(n) * dt
    inc_g = np.column_stack([np.full(n - 1, v * dt), np.zeros(n - 1), np.zeros(n - 1)])
    bias = np.zeros(n - 1)
    k = 0
    while k < n - 1:
        ln = int(rng.integers(20, 40))
        bias[k : k + ln] = rng.laplace(0.0, 0.06)
        k += ln
    ey = (bias + rng.normal(0.0, 0.05, n - 1)) * (0.02 + v * dt)
    ey[(t[1:] >= 80.0) & (t[1:] < 83.0)] += 0.6 * (0.02 + v * dt)
    inc_e = inc_g + np.column_stack([np.zeros(n - 1), ey, np.zeros(n - 1)])

    def integrate(inc):
        poses = [np.zeros(3)]
        for d in inc:
            poses.append(compose(poses[-1][None], d[None])[0])
        return np.array(poses)

    return Trajectory(t, integrate(inc_g), name="ground-truth"), Trajectory(t, integrate(inc_e), name="vo-x")


def test_tail_scale_agrees_with_mad_on_gaussian_and_sees_heavy_tails():
    from navscope.singularity._common import robust_center_scale
    from navscope.singularity.gt import tail_scale

    rng = np.random.default_rng(3)
    g = rng.normal(0.0, 1.0, 20000)
    assert tail_scale(g, 0.95)[1] == pytest.approx(robust_center_scale(g)[1], rel=0.05)
    lap = rng.laplace(0.0, 1.0, 20000)  # MAD sigma 1.03, q95 / 1.96 = 1.53
    assert tail_scale(lap, 0.95)[1] > 1.4 * robust_center_scale(lap)[1]
    assert tail_scale(lap, 0.0)[1] == robust_center_scale(lap)[1]  # q outside (0.5, 1): the MAD alone


def test_drift_rate_change_stands_out_of_the_solutions_own_wobble():
    from navscope.singularity.gt import GtParams, detect_gt

    wobble = {0.0: 0, 0.95: 0}
    for seed in range(6):
        gt, est = _biased_matcher_pair(seed)
        for q in wobble:
            ev, _ = detect_gt(est, gt, "vo-x", params=GtParams(tail_q=q))
            assert any(e.t_start_s <= 83.0 and e.t_end_s >= 80.0 for e in ev)  # the real drift, always found
            wobble[q] += sum(
                1 for e in ev if "drift-rate-change" in e.indicators and not (e.t_start_s <= 83.0 and e.t_end_s >= 80.0)
            )
    # with the MAD alone the matcher's everyday level changes read as drift-rate changes; against the tails
    # of its own drift rate they do not
    assert wobble[0.0] >= 4 and wobble[0.95] <= wobble[0.0] // 3


def test_the_file_form_reads_back_as_the_detectors_records(tmp_path):
    """singularities.json names every unit; its one reader gives back exactly the records the detectors built."""
    from navscope.singularity.detect import detect, first_scan_time, result_document
    from navscope.singularity.incidents import build_incidents, reference_trajectory

    rd = load_run(make_run(tmp_path / "r", contact=(12.0, 14.0)))
    events = detect(rd)
    assert any("peak_error_increment" in (e.details.get("ground-truth") or {}) for e in events)
    doc = result_document(rd, events)
    text = json.loads(json.dumps(json_safe(doc.to_dict())))
    _check_schema(text)
    back = Singularities.from_dict(text, "singularities.json")
    assert back == doc
    t0 = first_scan_time(rd)
    own = build_incidents(list(doc.events), t0, reference_trajectory(rd.trajectories), log_events=rd.events)
    assert tuple(own) == back.incidents
    e = next(e for e in back.events if "ground-truth" in e.details)
    assert -180.0 <= e.pose.theta_deg <= 180.0
    p = rd.ground_truth.interpolate(np.array([e.t_peak_s]))[0]
    assert e.pose.theta_deg == pytest.approx(np.degrees(p[2]))


def test_the_monitor_events_become_records_with_their_units():
    """The online monitor's own form (pose in rad, the tilt in rad) becomes a Singularity at one place: headings
    and tilts in degrees, each evidence with its unit; the record survives the file unchanged."""
    from navscope.singularity.meta import singularity_of_monitor

    ev = {
        "solution": "vo-x",
        "t_start": 100.25,
        "t_end": 101.5,
        "t_peak": 101.0,
        "pose": [1.5, -2.0, 0.3],
        "severity": 3.2,
        "level": "medium",
        "indicators": ["scan-plane-tilt", "residual-jump", "frozen-scan"],
        "cause": "scan-plane-tilt",
        "detectors": ["meta-data"],
        "stressors": [],
        "details": {
            "n_steps": 3,
            "values_at_peak": {"tilt": 0.12, "residual": 0.031, "valid_ratio": 0.9, "condition": None},
            "evidence": {
                "scan-plane-tilt": {"value": 0.12, "baseline": 0.01, "scale": 0.02},
                "residual-jump": {"value": 0.031, "baseline": 0.01, "scale": 0.004},
                "frozen-scan": {"value": 3.0, "baseline": None, "scale": None},
                "low-valid-ratio": {"value": 0.2, "baseline": 0.9, "scale": 0.05},
            },
            "direction_world": [1.0, 0.0],
        },
    }
    r = singularity_of_monitor(ev)
    assert (r.t_start_s, r.t_peak_s, r.t_end_s) == (100.25, 101.0, 101.5)
    assert r.pose == Pose(1.5, -2.0, pytest.approx(np.degrees(0.3)))
    assert r.details["values_at_peak"] == {
        "tilt_deg": pytest.approx(np.degrees(0.12)),
        "residual_m": 0.031,
        "valid_ratio": 0.9,
        "condition": None,
    }
    assert r.evidence["scan-plane-tilt"].unit == "deg"
    assert r.evidence["scan-plane-tilt"].value == pytest.approx(np.degrees(0.12))
    assert r.evidence["scan-plane-tilt"].scale == pytest.approx(np.degrees(0.02))
    assert (r.evidence["residual-jump"].unit, r.evidence["residual-jump"].value) == ("m", 0.031)
    assert r.evidence["frozen-scan"] == Evidence(3.0, None, None, "points")
    assert r.evidence["low-valid-ratio"].unit == "1"  # a fraction: the same number
    assert r.details["direction_world"] == [1.0, 0.0]  # a unit vector: no unit
    assert r.level == "medium" and "evidence" not in r.details
    f = json.loads(json.dumps(r.to_dict()))
    assert f["details"]["evidence"]["scan-plane-tilt"]["unit"] == "deg"
    assert Singularity.from_dict(f, "event 0") == r
    # a log whose stamps step backwards: the first pair's previous stamp after the last pair's stamp
    back = singularity_of_monitor({**ev, "t_start": 101.9, "t_end": 101.0})
    assert (back.t_start_s, back.t_end_s) == (101.0, 101.9)


def test_a_record_that_is_not_what_the_file_holds_is_refused_naming_it():
    from navscope.errors import InputError

    ok = Singularity("encoder", 1.0, 2.0, 1.5, Pose(0.0, 0.0, 5.0), 2.0, ("blocked",), "wall-contact", ("meta-data",))
    doc = {"format_version": FORMAT_VERSION, "incidents": [], "events": [ok.to_dict()], "t0_s": 0.0, "score": None}
    assert Singularities.from_dict(doc, "s.json").events == (ok,)
    doc["events"][0]["t_end_s"] = 0.5
    with pytest.raises(InputError, match=r"s\.json: event 0: 't_end_s' \(0\.5\) is before 't_start_s'"):
        Singularities.from_dict(doc, "s.json")
    doc["events"][0].update(t_end_s=2.0, pose={"x_m": 0.0, "y_m": 0.0})
    with pytest.raises(InputError, match=r"s\.json: event 0: 'pose': 'theta_deg' must be a finite number"):
        Singularities.from_dict(doc, "s.json")
    doc["events"] = []
    doc["incidents"] = [{"id": "I1", "t_start_s": 1.0, "t_end_s": float("nan")}]
    with pytest.raises(InputError, match=r"s\.json: incident 0: 't_end_s' must be a finite number"):
        Singularities.from_dict(doc, "s.json")


def test_an_older_file_of_events_is_refused_with_the_command(tmp_path):
    from navscope.errors import InputError
    from navscope.singularity.records import read_singularities

    run = tmp_path / "run"
    run.mkdir()
    old = {"t_start": 1.0, "t_end": 2.0, "t_peak": 1.5, "pose": [0.0, 0.0, 0.1], "solution": "encoder"}
    doc = {"incidents": [], "events": [old], "t0_s": 0.0, "score": None}
    (run / "singularities.json").write_text(json.dumps(doc))
    with pytest.raises(
        InputError, match=r"singularities\.json: singularities of an older navscope.*`navscope singularities \S+run`"
    ):
        read_singularities(run)
    doc["format_version"] = FORMAT_VERSION + 1
    (run / "singularities.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"of format 2; this navscope reads format 1"):
        read_singularities(run)
