"""The first screen: the worst incident of a solution is the one that cost it most (the error it added against
the reference), with its own cause and level; the verdict tells solutions apart; rows best first."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navscope.evaluate.cost import Cost, ErrorSeries, RelationErrors, cost_key, cost_sources
from navscope.report.incidents import incidents_of, own_finding, own_why, worst_incident
from navscope.report.summary import best_by_relations, summary_rows, verdict
from navscope.singularity.incidents import build_incidents
from navscope.singularity.records import Pose, Singularities, Singularity, read_singularities

T0 = 1000.0


def _ev(sol: str, ts: float, te: float, sev: float, cause: str = "unexplained") -> Singularity:
    return Singularity(
        id=f"{sol}-{ts}",
        solution=sol,
        t_start_s=T0 + ts,
        t_end_s=T0 + te,
        t_peak_s=T0 + 0.5 * (ts + te),
        pose=Pose(ts, 0.0, 0.0),
        severity=sev,
        cause=cause,
        indicators=("error_spike",),
        detectors=("ground-truth",),
    )


def _incidents(events: list[Singularity]) -> list[dict]:
    doc = Singularities(tuple(build_incidents(events, T0)), tuple(events), T0)
    return incidents_of(doc, t0=T0, t_end=T0 + 300.0)


# ------------------------------------------------------------------------------------------ sources of errors
def test_error_series_cost_is_the_change_of_the_error_over_the_padded_window():
    t = T0 + np.arange(0.0, 100.0, 0.1)
    pos = np.where(t > T0 + 50.0, 1.0, 0.01)  # a jump of 0.99 m at 50 s
    head = np.where(t > T0 + 50.0, 179.0, -179.0)  # 2 deg across the wrap
    src = ErrorSeries(t, pos, head)
    c = src.added(T0 + 50.0, T0 + 50.2)  # the jump on the window's first step: the padding sees it whole
    assert c is not None and c.pos_m == pytest.approx(0.99) and c.heading_deg == pytest.approx(-2.0)
    assert c.kind == "ground truth"
    quiet = src.added(T0 + 10.0, T0 + 12.0)
    assert quiet is not None and quiet.pos_m == pytest.approx(0.0) and quiet.heading_deg == pytest.approx(0.0)
    assert src.added(T0 + 200.0, T0 + 210.0) is None  # outside the series


def test_relation_cost_is_the_largest_error_of_the_local_relations_across_the_window():
    src = RelationErrors(
        t1=[T0 + 0.0, T0 + 9.0, T0 + 10.5, T0 + 30.0],
        t2=[T0 + 5.0, T0 + 11.0, T0 + 12.0, T0 + 31.0],
        trans_m=[0.5, 0.02, 0.2, 0.9],
        rot_deg=[1.0, 0.1, 3.0, 2.0],
    )
    c = src.added(T0 + 10.0, T0 + 11.0)
    assert c is not None and (c.pos_m, c.heading_deg, c.kind) == (0.2, 3.0, "relations")
    assert src.added(T0 + 20.0, T0 + 21.0) is None


def test_cost_key_ranks_cost_first_then_severity():
    big, small = Cost(1.08, -4.3, "ground truth", ""), Cost(0.009, 0.0, "ground truth", "")
    assert cost_key(big, 10.0) > cost_key(small, 10.0)
    assert cost_key(Cost(-1.2, 0.0, "ground truth", ""), 1.0) > cost_key(big, 10.0)  # magnitude, either sign
    assert cost_key(small, 1.0) > cost_key(None, 10.0)  # a known cost above an unknown one
    assert cost_key(None, 10.0) > cost_key(None, 2.0)


# ------------------------------------------------------------------------------------------ worst incident
def test_a_tie_at_the_severity_cap_goes_to_the_incident_that_cost_more():
    """The demo's case: a 1 s dropout and a scan-plane tilt both at severity 10; the tilt added 1 m."""
    inc = _incidents(
        [
            _ev("vo-plicp-at", 63.4, 64.5, 10.0, "sensor-dropout"),
            _ev("vo-plicp-at", 177.0, 186.0, 10.0, "scan-plane-tilt"),
        ]
    )
    assert [i["cause"] for i in inc] == ["sensor-dropout", "scan-plane-tilt"]
    assert worst_incident(inc, "vo-plicp-at")["id"] == "I1"  # without costs: the earlier of the tie
    t = T0 + np.arange(0.0, 200.0, 0.1)
    pos = 0.05 + 0.009 * (t > T0 + 64.0) + 1.08 * (t > T0 + 180.0)
    head = -4.3 * (t > T0 + 180.0)
    src = ErrorSeries(t, pos, head)
    costs = {i["id"]: src.added(T0 + i["t_start_rel"], T0 + i["t_end_rel"]) for i in inc}
    worst = worst_incident(inc, "vo-plicp-at", costs)
    assert worst["cause"] == "scan-plane-tilt"
    rows, best = summary_rows(["ground-truth", "vo-plicp-at"], None, inc, None, {"vo-plicp-at": src}, T0)
    w = rows[0]["worst"]
    assert w["id"] == worst["id"] and w["cost"]["pos_m"] == pytest.approx(1.08)
    assert w["cost_text"] == "added +1.080 m, -4.30°"
    assert best is None  # no evaluation: no accuracy figure, no best


def test_a_row_shows_its_own_cause_and_level_and_counts_agree():
    """Intel's case: the encoder slipped (its finding names the incident) while each VO solution's own finding
    is unexplained and weaker: the VO row says so, and counts its own levels."""
    inc = _incidents(
        [
            _ev("encoder", 10.0, 12.0, 6.0, "wheel-slip"),
            _ev("vo-plicp-at", 10.5, 11.5, 2.5, "unexplained"),
            _ev("encoder", 40.0, 41.0, 5.0, "wheel-slip"),
        ]
    )
    assert inc[0]["cause"] == "wheel-slip" and inc[0]["level"] == "high"
    own = own_finding(inc[0], "vo-plicp-at")
    assert (own["cause"], own["level"], own["severity"]) == ("unexplained", "medium", 2.5)
    text = own_why(inc[0], "vo-plicp-at")
    assert text.startswith("unexplained: the error grew with no cause")
    assert "while encoder found wheel-slip (the wheels slipped on the floor)" in text
    assert own_why(inc[0], "encoder") == "the wheels slipped on the floor"
    rows, _ = summary_rows(["encoder", "vo-plicp-at"], None, inc, None, {}, T0)
    by = {r["solution"]: r for r in rows}
    assert (by["vo-plicp-at"]["n_high"], by["vo-plicp-at"]["n_medium"]) == (0, 1)
    assert by["vo-plicp-at"]["worst"]["level"] == "medium" and by["vo-plicp-at"]["worst"]["cause"] == "unexplained"
    assert by["encoder"]["n_high"] == 2 and by["encoder"]["worst"]["level"] == "high"
    # the merged incident keeps the cause that names it; the row keeps its own
    assert by["vo-plicp-at"]["worst"]["incident_cause"] == "wheel-slip"


# ------------------------------------------------------------------------------------------ verdict
def _evaluation(ates: dict[str, float]) -> dict:
    return {"reference": "ground-truth", "solutions": {n: {"ate_m": {"rmse": v}} for n, v in ates.items()}}


def test_the_verdict_tells_solutions_apart_and_rows_are_best_first():
    """The maze's case: plicp-at 5.5 cm next to nn-at 1.5 m on a 100 m path, high incidents for all."""
    ates = {"vo-nn-at": 1.5, "vo-plicp-at": 0.055, "vo-interp-at": 0.12, "encoder": 6.0, "vo-nn-dist": 0.4}
    inc = _incidents([_ev(n, 63.4, 64.5, 10.0, "sensor-dropout") for n in ates])
    rows, best = summary_rows(["ground-truth", *ates], _evaluation(ates), inc, 100.0, {}, T0)
    assert best == "vo-plicp-at"
    assert [r["solution"] for r in rows] == sorted(ates, key=ates.get)
    verdicts = {r["solution"]: r["verdict"] for r in rows}
    assert verdicts == {
        "vo-plicp-at": "good",
        "vo-interp-at": "good",  # 2.2x the best, 0.1 % of the path
        "vo-nn-dist": "degraded",  # 7x the best
        "vo-nn-at": "degraded",  # 1.5 % of the path, 27x the best
        "encoder": "lost",  # 6 % of the path
    }
    assert rows[0]["because"] == "0.1 % of the path, the best"
    assert all(r["n_high"] == 1 for r in rows)  # a high incident alone degrades nobody


def test_the_relations_verdict_weighs_the_rotation_too():
    per = {
        "encoder": {"relations": {"local": {"trans_m": {"mean": 0.016}, "rot_deg": {"mean": 1.28}}}},
        "vo-plicp-at": {"relations": {"local": {"trans_m": {"mean": 0.017}, "rot_deg": {"mean": 0.17}}}},
        "vo-interp-at": {"relations": {"local": {"trans_m": {"mean": 0.016}, "rot_deg": {"mean": 0.19}}}},
    }
    ev = {"reference": "relations", "solutions": per}
    rows, best = summary_rows(list(per), ev, [], None, {}, T0)
    assert best == "vo-plicp-at" == best_by_relations(list(per), ev)
    assert [r["solution"] for r in rows] == ["vo-plicp-at", "vo-interp-at", "encoder"]
    assert {r["solution"]: r["verdict"] for r in rows}["encoder"] == "degraded"  # 7.5x the best's rotation
    assert rows[0]["accuracy"]["text"] == "0.017 m / 0.17°"


def test_without_a_reference_only_the_own_high_incidents_speak():
    assert verdict(None, None, None, None, 2) == ("degraded", "2 high incidents of its own")
    assert verdict(None, None, None, None, 0)[0] == "good"


# ------------------------------------------------------------------------------------------ on a real run
def test_on_a_simulated_run_each_worst_is_the_incident_that_cost_most(simulated_run):
    from navscope.report.build import collect_report_data
    from navscope.rundir import load_run

    data = collect_report_data(simulated_run)
    ev = json.loads((simulated_run / "evaluation.json").read_text())
    rd = load_run(simulated_run)
    t0 = float(rd.run["t0_s"])
    incidents = incidents_of(read_singularities(simulated_run), t0=t0)
    sources = cost_sources(simulated_run, ev, rd.trajectories, list(rd.trajectories))
    assert data["reference"]["cost_kinds"] == ["ground truth"]
    for row in data["summary"]:
        name = row["solution"]
        mine = [i for i in incidents if name in i["solutions"]]
        if not mine:
            assert row["worst"] is None
            continue
        costs = []
        for i in mine:
            own = own_finding(i, name)
            c = sources[name].added(own["t_start_rel"] + t0, own["t_end_rel"] + t0)
            costs.append(abs(c.pos_m) if c else -1.0)
        assert abs(row["worst"]["cost"]["pos_m"]) == pytest.approx(max(costs))
        levels = [own_finding(i, name)["level"] for i in mine]
        assert row["n_high"] == levels.count("high") and row["worst"]["level"] in levels


def test_per_pair_errors_plug_in_as_another_source():
    """A per-pair reference's error table (one row per scan pair, a ``scored`` column) is read as increments:
    what a window cost is the sum of its scored pairs' errors."""
    from navscope.evaluate.cost import PairErrors, series_source

    t = T0 + np.arange(0.0, 20.0, 0.1)
    pos = np.full(t.size, 0.001)
    pos[100:105] = 0.2  # five bad pairs at 10.0-10.4 s
    head = np.zeros(t.size)
    head[100:105] = -0.5
    scored = np.ones(t.size, dtype=bool)
    scored[102] = False  # a pair the reference does not score
    src = series_source({"t": t, "err_pos_m": pos, "err_heading_deg": head, "scored": scored}, None, "ground truth")
    assert isinstance(src, PairErrors) and src.kind == "reference built from the scans"
    c = src.added(T0 + 10.0, T0 + 10.4)
    n_quiet = int(np.sum((t >= T0 + 9.5) & (t <= T0 + 10.9))) - 5
    assert c is not None and c.pos_m == pytest.approx(4 * 0.2 + n_quiet * 0.001)
    assert c.heading_deg == pytest.approx(-2.0) and not c.signed and c.label == "pair errors"
    assert src.added(T0 + 50.0, T0 + 51.0) is None
    acc = series_source({"t": t, "err_pos_m": pos, "err_heading_deg": head}, {"ate_m": {"rmse": 1.0}}, "ground truth")
    assert isinstance(acc, ErrorSeries)


def test_a_per_pair_reference_ranks_a_real_log_before_the_relations():
    def entry(t, r, lt, lr):
        return {
            "pairs": {"trans_m": {"median": t}, "heading_deg": {"median": r}, "judged_by_matcher": "plicp-at"},
            "relations": {"local": {"trans_m": {"mean": lt}, "rot_deg": {"mean": lr}}},
        }

    per = {
        "encoder": entry(0.004, 0.30, 0.016, 1.28),
        "vo-plicp-at": entry(0.0011, 0.02, 0.017, 0.17),
        "vo-nn-at": entry(0.006, 0.05, 0.038, 0.81),
    }
    ev = {"reference": "relations", "solutions": per}
    rows, best = summary_rows(list(per), ev, [], None, {}, T0)
    assert best == "vo-plicp-at" == best_by_relations(list(per), ev)
    assert rows[0]["accuracy"]["text"] == "0.1 cm / 0.02° per pair"
    assert {r["solution"]: r["verdict"] for r in rows} == {
        "vo-plicp-at": "good",
        "vo-nn-at": "degraded",
        "encoder": "lost",
    }


@pytest.mark.skipif(
    __import__("os").environ.get("NAVSCOPE_SLOW_TESTS") != "1",
    reason="minutes long: NAVSCOPE_SLOW_TESTS=1 runs the whole demo",
)
def test_the_demo_names_the_tilt_not_the_dropout(tmp_path):
    """The demo (dm-mapping, seed 1, the whole route): the 1 s laser dropout at 63 s and the scan-plane tilt
    on the bump field (177-186 s) both reach the severity cap for vo-plicp-at; the tilt added about a metre
    and four degrees, the dropout centimetres: the first screen names the tilt."""
    from navscope.report.build import collect_report_data
    from navscope.run.demo import run_demo

    res = run_demo(tmp_path / "demo")
    data = collect_report_data(res["run"])
    by = {r["solution"]: r for r in data["summary"]}
    for name in ("vo-plicp-at", "vo-interp-at"):
        w = by[name]["worst"]
        assert w["cause"] == "scan-plane-tilt" and 170.0 <= w["t_start"] <= 186.0, (name, w)
        assert abs(w["cost"]["pos_m"]) > 0.5
    assert data["summary"][0]["best"] and len({r["verdict"] for r in data["summary"]}) >= 2
