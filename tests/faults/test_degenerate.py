"""Catalogue of the second campaign, "degenerate but valid" (issue 26, item 5): a robot standing still gets no
SE(2) alignment and no share-of-the-path verdict (S3), a solution whose matches all failed is reported as failed
(S8), an unobservable rotation is degenerate (S17)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navscope.trajectory import Trajectory

STILL = """\
name: still
walls:
  - [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]
obstacles:
  - box: {center: [4.5, 2.5], size: [0.6, 0.6]}
route:
  start: [2.0, 2.0, 0.0]
  waypoints: [[2.0, 2.0]]
  speed: 0.5
"""


# ------------------------------------------------------------------ S3: a robot standing still
@pytest.fixture(scope="module")
def still_run(tmp_path_factory):
    """6 s of a robot that never leaves its start (its one waypoint is where it stands)."""
    from navscope.evaluate import evaluate_run
    from navscope.nav import run_solutions
    from navscope.sim import simulate

    ds = simulate(STILL, seed=3, duration=6.0)
    run = run_solutions(
        ds, tmp_path_factory.mktemp("still") / "R", solutions="ground-truth,encoder,vo-nn-at,vo-plicp-at"
    )
    return run, evaluate_run(run)


def test_a_standstill_is_not_aligned_by_se2_and_its_errors_are_absolute(still_run, cli):
    run, ev = still_run
    motion = ev["reference_motion"]
    assert motion["short"] is True and motion["extent_m"] < 0.01 and motion["short_below_m"] == 0.25
    for name in ("encoder", "vo-nn-at", "vo-plicp-at"):
        s = ev["solutions"][name]
        al = s["alignment"]
        # first-pose alignment instead of a rotation fitted to a point (which turned the estimate anywhere)
        assert (al["mode"], al["requested"], al["exceeds_limit"]) == ("first", "se2", False), al
        assert "too short for an se2 alignment" in al["note"]
        assert s["ate_heading_deg"]["rmse"] < 2.0, (name, s["ate_heading_deg"])  # an arbitrary 89 deg before
        assert s["ate_m"]["rmse"] < 0.05
    code, out = cli.run("evaluate", run)
    assert code == 0 and "too short for an se2 alignment" in " ".join(out.split())
    assert "shape is lost" not in out


def test_a_standstill_gets_an_absolute_verdict_not_a_share_of_the_path(still_run):
    from navscope.report.summary import SHORT_DEGRADED_M, summary_rows, verdict, verdict_rule

    run, ev = still_run
    rows, best = summary_rows(["ground-truth", *ev["solutions"]], ev, [], 1e-9, {}, 0.0)
    assert best is not None
    for r in rows:
        assert r["verdict"] == "good", r  # near-perfect solutions: 'lost' at 483446 % of path before
        assert "of the path" not in r["because"] and "barely moved" in r["because"]
    values = [r["accuracy"]["value"] for r in rows]
    assert values == sorted(values)  # best first, though the best's ATE may be exactly zero
    assert verdict(0.3, "ate_m.rmse", None, 1e-9, 0, short=True)[0] == "lost"
    assert verdict(2 * SHORT_DEGRADED_M, "ate_m.rmse", 1e6, 1e-9, 0, short=True)[0] == "degraded"
    assert "absolute ATE" in verdict_rule("ground truth, short")
    # a path that moves is judged as before
    assert verdict(0.06, "ate_m.rmse", 1.0, 1.0, 0)[0] == "lost"


def test_the_report_names_the_absolute_rule_on_a_standstill(still_run):
    from navscope.report.build import _reference_of

    _, ev = still_run
    ref = _reference_of(ev, True, None)
    assert ref["verdict_rule"].startswith("by the absolute ATE") and "absolute errors" in ref["text"]


def test_a_drifting_solution_of_a_still_robot_is_not_blamed_on_a_wall():
    """A still robot whose wheels stand still too: a VO that drifts there made its own error (the detector
    named it wall-contact 1 m from any wall); with the wheels driving on it is a wall."""
    from navscope.singularity.gt import detect_gt

    t = np.arange(0.0, 60.0, 0.1)
    still = np.tile([1.0, 1.0, 0.0], (t.size, 1))
    gt = Trajectory(t, still.copy(), name="ground-truth")
    vo = still.copy()
    rng = np.random.default_rng(0)
    vo[:, 0] += np.cumsum(rng.normal(0.0, 2e-4, t.size))
    drift = (t >= 30.0) & (t < 33.0)
    vo[:, 0] += np.cumsum(np.where(drift, 0.008, 0.0))  # 8 mm per step for 3 s
    vo = Trajectory(t, vo, name="vo")
    wheels_still = Trajectory(t, still.copy(), name="encoder")
    driving = still.copy()
    driving[:, 0] += np.cumsum(np.where(drift, 0.01, 0.0))
    wheels_driving = Trajectory(t, driving, name="encoder")

    ev_still, _ = detect_gt(vo, gt, "vo", wheels=wheels_still)
    ev_push, _ = detect_gt(vo, gt, "vo", wheels=wheels_driving)
    at = [e for e in ev_still if e.t_start_s < 33.0 and e.t_end_s > 30.0]
    assert at and all(e.cause != "wall-contact" and "robot-blocked" not in e.indicators for e in at)
    assert any(e.cause == "wall-contact" for e in ev_push if e.t_start_s < 33.0 and e.t_end_s > 30.0)


def test_evaluation_json_of_a_standstill_names_its_units(still_run):
    run, _ = still_run
    doc = json.loads((run / "evaluation.json").read_text())
    assert set(doc["reference_motion"]) == {"path_length_m", "extent_m", "short", "short_below_m"}


# ------------------------------------------------------------------ S8: a VO whose matches all failed
@pytest.fixture(scope="module")
def failed_vo_run(tmp_path_factory):
    """8 s of box-room with scans of random ranges and a VO of one iteration: every match fails."""
    from navscope.evaluate import evaluate_run
    from navscope.nav import run_solutions
    from navscope.sim import simulate

    ds = simulate("box-room", seed=1, duration=8.0)
    ds.scans.ranges[:] = np.random.default_rng(0).uniform(0.5, 8.0, ds.scans.ranges.shape)
    out = tmp_path_factory.mktemp("failed") / "R"
    run = run_solutions(ds, out, solutions="ground-truth,encoder,vo-nn-at", config={"vo-nn-at": {"max_iterations": 1}})
    return run, evaluate_run(run)


def test_a_failed_vo_gets_no_accuracy_and_the_real_cause(failed_vo_run, cli):
    from navscope.rundir import read_run_json

    run, ev = failed_vo_run
    meta = read_run_json(run)["solution_meta"]["vo-nn-at"]
    want = "all 80 scan matches failed: 80 stopped at the iteration cap (max_iterations 1)"
    assert meta["status"] == "failed" and meta["failure"] == want
    s = ev["solutions"]["vo-nn-at"]
    assert (s["status"], s["failure"]) == ("failed", want)
    assert s["ate_m"] is None and s["rpe"] is None and s["errors"] is None  # not the guess's accuracy
    assert ev["solutions"]["encoder"]["ate_m"]["rmse"] is not None and "status" not in ev["solutions"]["encoder"]
    assert not (run / "errors" / "vo-nn-at.parquet").exists()
    code, out = cli.run("evaluate", run)
    assert code == 0 and f"vo-nn-at: failed ({want})" in " ".join(out.split())


def test_a_failed_vo_is_failed_on_the_first_screen_and_has_no_incident_of_its_own(failed_vo_run):
    from navscope.report.summary import summary_rows
    from navscope.singularity import detect_run

    run, ev = failed_vo_run
    rows, best = summary_rows(["ground-truth", "encoder", "vo-nn-at"], ev, [], 3.0, {}, 0.0)
    assert best == "encoder" and [r["solution"] for r in rows] == ["encoder", "vo-nn-at"]
    row = rows[-1]
    assert row["verdict"] == "failed" and row["accuracy"]["value"] is None and row["worst"] is None
    assert "stopped at the iteration cap" in row["failure"]
    # its trajectory is its guess: no finding of it (a 'scans overlapped too little' incident before)
    res = detect_run(run)
    assert not [e for e in res.events if e.solution == "vo-nn-at"]


# ------------------------------------------------------------------ S17: a round room's rotation
def test_a_round_room_is_degenerate_and_a_room_with_corners_is_not(tmp_path):
    """In the round room every match settles with the rotation unobservable (rotation_condition in the
    hundreds; 'converged' under the 1e6 limit of the whole before); a room with corners stays converged."""
    import pyarrow.parquet as pq

    from navscope.nav import run_solutions
    from navscope.rundir import read_run_json
    from navscope.sim import simulate

    for world, rot_weak in (("round-room", True), ("box-room", False)):
        run = run_solutions(simulate(world, seed=0, duration=3.0), tmp_path / world, solutions="vo-plicp-at")
        d = pq.read_table(run / "diagnostics" / "vo-plicp-at.parquet").to_pandas()
        meta = read_run_json(run)["solution_meta"]["vo-plicp-at"]
        if rot_weak:
            assert (d["reason"] == "degenerate").all() and (d["rotation_condition"] > 100).all()
            assert (d["condition"] < 1e6).all()  # the old rule alone took them as converged
            assert meta["status"] == "degenerate" and meta["reasons"] == {"degenerate": len(d)}
            assert any("settled on a geometry that does not fix the pose" in w for w in read_run_json(run)["warnings"])
        else:
            assert d["converged"].all() and (d["rotation_condition"] < 20).all()
            assert "status" not in meta
