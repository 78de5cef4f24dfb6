"""The report's incidents: the typed incidents of singularities.json (grouped by the detector's rule) as the
page shows them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navscope.report.incidents import incidents_of, time_offset, why, worst_incident
from navscope.singularity.incidents import build_incidents
from navscope.singularity.records import Evidence, Incident, Pose, Singularities, Singularity
from navscope.trajectory import Trajectory

T0 = 1000.0


def _ev(sol: str, ts: float, te: float, sev: float, cause: str = "unexplained", **kw) -> Singularity:
    e = Singularity(
        id=f"{sol}-{ts}",
        solution=sol,
        t_start_s=T0 + ts,
        t_end_s=T0 + te,
        t_peak_s=T0 + 0.5 * (ts + te),
        pose=Pose(ts, 2.0 * ts, 0.0),
        severity=sev,
        cause=cause,
        indicators=("error_spike",),
        detectors=("ground-truth",),
        details=kw.pop("details", {}),
    )
    return replace(e, **kw)


def _doc(events: list[Singularity], t0: float = T0, reference: Trajectory | None = None) -> Singularities:
    return Singularities(tuple(build_incidents(events, t0, reference)), tuple(events), t0)


def test_the_detectors_incidents_as_the_page_shows_them():
    """Grouped as the detector groups them (one cause within its gap; an unexplained event joins the named
    incident it overlaps most), each with its times since the first scan, place, level and detail."""
    events = [
        _ev("vo-nn-at", 10.0, 12.0, 5.0, "unexplained"),
        _ev("encoder", 11.5, 14.0, 3.0, "wall-contact", details={"axis": None}),
        _ev("vo-plicp-at", 15.0, 15.5, 1.0, "wall-contact"),  # 1 s after the encoder's: within the 2 s gap
        _ev("vo-interp-at", 14.3, 15.0, 1.0, "wheel-slip"),  # another cause: an incident of its own
        _ev("vo-nn-at", 30.0, 31.0, 1.5, "degenerate-geometry", details={"axis": "x"}),
    ]
    inc = incidents_of(_doc(events), t0=T0, t_end=T0 + 60.0)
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
    assert why(c) == "the laser saw too little structure to fix the motion (weak along x)" and c["axis"] == "x"
    assert worst_incident(inc, "vo-nn-at")["id"] == "I1"
    assert worst_incident(inc, "vo-interp-at")["id"] == "I2"
    assert worst_incident(inc, "ins") is None
    # with the run's pose reference, placed where the reference was at the start
    ref = Trajectory(np.array([T0, T0 + 60.0]), np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 0.0]]))
    placed = incidents_of(_doc(events, reference=ref), t0=T0, t_end=T0 + 60.0)
    assert (placed[0]["x_m"], placed[0]["y_m"]) == (pytest.approx(10.0), pytest.approx(0.0))


def test_an_incident_is_formatted_as_it_is():
    detail = (_ev("vo-interp-at", 5.0, 6.0, 6.5, "sensor-dropout"), _ev("vo-nn-at", 5.5, 7.0, 2.0, "sensor-dropout"))
    inc = Incident(
        id="I1",
        t_start_s=T0 + 5.0,
        t_end_s=T0 + 7.0,
        t_start_rel_s=5.0,
        t_end_rel_s=7.0,
        x_m=1.5,
        y_m=-2.0,
        cause="sensor-dropout",
        severity=6.5,
        solutions=("vo-interp-at", "vo-nn-at"),
        detectors=("meta-data",),
        evidence={"low-valid-ratio": Evidence(0.02, 0.9, 0.05, "1")},
        stressors=("laser_fault",),
        detail=detail,
    )
    doc = Singularities((inc,), (_ev("vo-nn-at", 40.0, 41.0, 9.0),), T0)
    (i,) = incidents_of(doc, t0=T0, t_end=T0 + 60.0)  # the events are not read beside the incidents
    assert i["id"] == "I1" and (i["x_m"], i["y_m"]) == (1.5, -2.0) and i["level"] == "high"
    assert i["t_start_rel"] == 5.0 and i["t_end_rel"] == 7.0 and i["t_peak_rel"] == pytest.approx(5.5)
    assert i["evidence"] == {"low-valid-ratio": {"value": 0.02, "baseline": 0.9, "scale": 0.05, "unit": "1"}}
    assert i["stressors"] == ["laser_fault"]
    assert [d["t_start_rel"] for d in i["detail"]] == [pytest.approx(5.0), pytest.approx(5.5)]


def test_no_file_no_incidents_and_relative_stamps_are_recognised():
    assert incidents_of(None) == [] and incidents_of(Singularities((), (), T0)) == []
    ev = _ev("encoder", 3.0 - T0, 4.0 - T0, 2.0)  # stamps already relative to the first scan
    (i,) = incidents_of(_doc([ev], t0=0.0), t0=T0, t_end=T0 + 60.0)
    assert i["t_start_rel"] == 3.0 and i["level"] == "medium"  # severity 2: medium on the detectors' scale
    assert i["detail"][0]["t_peak_rel"] == pytest.approx(3.5)
    assert time_offset([3.0, 4.0], T0, T0 + 60.0) == 0.0 and time_offset([T0 + 3.0], T0, T0 + 60.0) == T0
    assert time_offset([3.0], T0, None) == T0  # without the span, the stamps are taken as they are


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
    events = [_ev(s, ts, ts + d, sev, cause, id=f"S{k:03d}") for k, (s, ts, d, sev, cause) in enumerate(raw)]
    inc = incidents_of(_doc(events), t0=T0, t_end=T0 + 200.0)
    assert sum(len(i["detail"]) for i in inc) == len(events)
    assert sorted(d["id"] for i in inc for d in i["detail"]) == sorted(e.id for e in events)
    for i in inc:
        assert i["severity"] == pytest.approx(max(d["severity"] for d in i["detail"]), abs=1e-4)  # rounded to 4 places
        assert all(
            i["t_start_rel"] - 1e-9 <= d["t_start_rel"] <= d["t_end_rel"] <= i["t_end_rel"] + 1e-9 for d in i["detail"]
        )
