"""The report's incidents: from the incidents list, or an older file's events grouped by the detector's rule
(through the run directory's one reader of incidents)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navscope.report.incidents import incidents_of, why, worst_incident
from navscope.rundir import event_document

T0 = 1000.0


def _ev(sol: str, ts: float, te: float, sev: float, cause: str = "unexplained", **kw) -> dict:
    e = {
        "id": f"{sol}-{ts}",
        "solution": sol,
        "t_start": T0 + ts,
        "t_end": T0 + te,
        "t_peak": T0 + 0.5 * (ts + te),
        "pose": [ts, 2.0 * ts, 0.0],
        "severity": sev,
        "level": "high" if sev >= 4 else "low",
        "cause": cause,
        "indicators": ["error_spike"],
        "detectors": ["ground-truth"],
        "details": {},
    }
    e.update(kw)
    return e


def _fev(*args, **kw) -> dict:
    """An event as singularities.json holds it (the units in the field names)."""
    return event_document(_ev(*args, **kw))


def test_events_of_an_older_file_are_grouped_by_the_detectors_rule():
    """A file with per-solution events only: grouped as the detector groups them (one cause within its gap;
    an unexplained event joins the named incident it overlaps most)."""
    doc = {
        "events": [
            _fev("vo-nn-at", 10.0, 12.0, 5.0, "unexplained"),
            _fev("encoder", 11.5, 14.0, 3.0, "wall-contact", details={"axis": None}),
            _fev("vo-plicp-at", 15.0, 15.5, 1.0, "wall-contact"),  # 1 s after the encoder's: within the 2 s gap
            _fev("vo-interp-at", 14.3, 15.0, 1.0, "wheel-slip"),  # another cause: an incident of its own
            _fev("vo-nn-at", 30.0, 31.0, 1.5, "degenerate-geometry", details={"axis": "x"}),
        ],
        "score": None,
    }
    inc = incidents_of(doc, t0=T0, t_end=T0 + 60.0)
    assert [(i["id"], i["cause"]) for i in inc] == [
        ("I1", "wall-contact"),
        ("I2", "wheel-slip"),
        ("I3", "degenerate-geometry"),
    ]
    a, _, c = inc
    assert a["solutions"] == ["encoder", "vo-nn-at", "vo-plicp-at"]
    assert a["t_start_rel"] == pytest.approx(10.0) and a["t_end_rel"] == pytest.approx(15.5)
    assert a["t_start"] == pytest.approx(T0 + 10.0)  # data stamps kept beside the relative times
    # the severity of the most severe event, its peak; without a reference the pose of its first event
    assert a["severity"] == 5.0 and a["level"] == "high" and a["t_peak_rel"] == pytest.approx(11.0)
    assert (a["x_m"], a["y_m"]) == (10.0, 20.0)
    assert len(a["detail"]) == 3 and {d["solution"] for d in a["detail"]} == set(a["solutions"])
    assert why(c) == "the laser saw too little structure to fix the motion (weak along x)"
    assert worst_incident(inc, "vo-nn-at")["id"] == "I1"
    assert worst_incident(inc, "vo-interp-at")["id"] == "I2"
    assert worst_incident(inc, "ins") is None
    # with the run's pose reference, placed where the reference was at the start
    from navscope.trajectory import Trajectory

    ref = Trajectory(np.array([T0, T0 + 60.0]), np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 0.0]]))
    placed = incidents_of(doc, t0=T0, t_end=T0 + 60.0, reference=ref)
    assert (placed[0]["x_m"], placed[0]["y_m"]) == (pytest.approx(10.0), pytest.approx(0.0))


def test_the_incidents_list_is_used_when_present():
    doc = {
        "incidents": [
            {
                "id": "I1",
                "t_start_s": T0 + 5.0,
                "t_end_s": T0 + 7.0,
                "t_start_rel_s": 5.0,
                "t_end_rel_s": 7.0,
                "x_m": 1.5,
                "y_m": -2.0,
                "cause": "sensor-dropout",
                "severity": 6.5,
                "level": "high",
                "solutions": ["vo-interp-at", "vo-nn-at"],
                "detectors": ["meta-data"],
                "evidence": {"valid_ratio": {"value": 0.02, "baseline": 0.9, "scale": 0.05}},
                "stressors": ["laser_fault"],
                "detail": [
                    _fev("vo-interp-at", 5.0, 6.0, 6.5, "sensor-dropout"),
                    _fev("vo-nn-at", 5.5, 7.0, 2.0, "sensor-dropout"),
                ],
            }
        ],
        "events": [_fev("vo-nn-at", 40.0, 41.0, 9.0)],
    }
    (i,) = incidents_of(doc, t0=T0, t_end=T0 + 60.0)  # the events list is not read beside incidents
    assert i["id"] == "I1" and (i["x_m"], i["y_m"]) == (1.5, -2.0)
    assert i["t_start_rel"] == 5.0 and i["t_end_rel"] == 7.0 and i["t_peak_rel"] == pytest.approx(5.5)
    assert i["evidence"]["valid_ratio"]["baseline"] == 0.9 and i["stressors"] == ["laser_fault"]
    assert [d["t_start_rel"] for d in i["detail"]] == [pytest.approx(5.0), pytest.approx(5.5)]
    # an incidents file without the relative times: computed from the stamps
    doc["incidents"][0].pop("t_start_rel_s")
    doc["incidents"][0].pop("t_end_rel_s")
    assert incidents_of(doc, t0=T0, t_end=T0 + 60.0)[0]["t_end_rel"] == pytest.approx(7.0)


def test_no_file_no_incidents_and_relative_stamps_are_recognised():
    assert incidents_of(None) == [] and incidents_of({"events": []}) == [] and incidents_of({}) == []
    ev = _fev("encoder", 3.0, 4.0, 2.0)
    ev.update(t_start_s=3.0, t_end_s=4.0, t_peak_s=3.5)  # a file already relative to the first scan
    (i,) = incidents_of({"events": [ev]}, t0=T0, t_end=T0 + 60.0)
    assert i["t_start_rel"] == 3.0 and i["level"] == "medium"  # severity 2: medium on the detectors' scale


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["a", "b", "c"]),
            st.floats(0, 100),
            st.floats(0, 5),
            st.floats(0.1, 20),
            st.sampled_from(["unexplained", "wall-contact", "wheel-slip"]),
        ),
        min_size=1,
        max_size=25,
    )
)
def test_every_event_is_in_exactly_one_incident_as_the_detector_groups_them(raw):
    from navscope.singularity.incidents import build_incidents

    events = [_ev(s, ts, ts + d, sev, cause, id=f"S{k:03d}") for k, (s, ts, d, sev, cause) in enumerate(raw)]
    inc = incidents_of({"events": [event_document(e) for e in events]}, t0=T0, t_end=T0 + 200.0)
    assert sum(len(i["detail"]) for i in inc) == len(events)
    own = build_incidents([dict(e) for e in events], T0)  # the detector's own grouping, with its own gap
    assert [sorted(d["id"] for d in i["detail"]) for i in inc] == [sorted(d["id"] for d in i["detail"]) for i in own]
    for i in inc:
        assert i["severity"] == pytest.approx(max(d["severity"] for d in i["detail"]), abs=1e-4)  # rounded to 4 places
        assert all(
            i["t_start_rel"] - 1e-9 <= d["t_start_rel"] <= d["t_end_rel"] <= i["t_end_rel"] + 1e-9 for d in i["detail"]
        )
