"""The testbed's event log names its units when written (Event.to_dict) and reads back exactly (Event.from_dict);
dataset files of the older form (no units in the names, angles in radians) are still read."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from navscope.dataset import Event
from navscope.io import load, save
from navscope.io.synthetic import synthetic_dataset

# one event of every kind the simulator writes, with the detail it writes (navscope.sim.events, sim.engine)
EVENTS = [
    Event(
        "contact",
        1.25,
        1.75,
        (1.0, 2.0, 0.5),
        35.5,
        {"with": ["wall_3"], "part": "body", "mean_force": 12.25, "unit": "N"},
    ),
    Event(
        "slip",
        2.0,
        2.5,
        (0.5, -1.0, -2.9),
        0.31,
        {"sides": ["left"], "mean_slip": 0.2, "unit": "m/s", "distance": 0.07},
    ),
    Event(
        "bump", 3.0, 3.4, (0.1, 0.2, 3.1), 0.02, {"bumps": [0], "peak_pitch": 0.061, "peak_roll": 0.013, "unit": "m"}
    ),
    Event(
        "tilt",
        4.0,
        4.2,
        (0.3, 0.4, 1.2),
        0.087,
        {"axis": "pitch", "roll": -0.01, "pitch": 0.087, "threshold": 0.05, "unit": "rad", "floor_beams": 7},
    ),
    Event("laser_fault", 5.0, 6.0, (1.0, 1.0, 0.0), 0.05, {"fault": "noise", "sensor": "laser", "scans": [50, 60]}),
    Event("laser_fault", 7.0, 8.0, (1.0, 1.0, 0.0), 1.0, {"fault": "dropout", "sensor": "laser", "scans": [70, 80]}),
    Event(
        "mover_in_view",
        9.0,
        9.5,
        (2.0, 0.0, -0.7),
        12.0,
        {"mover": 0, "min_range": 2.438439512617176, "scans": [90, 95], "unit": "beams"},
    ),
    Event(
        "degenerate_view",
        10.0,
        11.0,
        (3.0, 0.0, 0.0),
        0.93,
        {
            "axis": 0.6109,
            "direction_world": [0.819, 0.574],
            "condition": 0.07,
            "valid_ratio": 0.9,
            "few_returns": False,
            "scans": [100, 110],
            "threshold": 0.1,
        },
    ),
    Event("degenerate_view", 12.0, 12.5, (3.0, 0.0, 0.0), 0.9, {"axis": "x", "condition": 0.1, "threshold": 0.1}),
    Event(
        "odom_stall",
        13.0,
        13.1,
        (0.0, 0.0, 0.2),
        5.0,
        {"samples": 5, "released": [0.05, -0.01, 0.02], "latency": 0.04, "unit": "samples"},
    ),
]


def _same(a: Event, b: Event) -> None:
    """Equal, angles to 1e-12 (a trip through degrees), everything else exactly."""
    assert (a.kind, a.t_start, a.t_end) == (b.kind, b.t_start, b.t_end)
    assert a.pose[:2] == b.pose[:2] and a.pose[2] == pytest.approx(b.pose[2], abs=1e-12)
    assert a.magnitude == pytest.approx(b.magnitude, abs=1e-12, rel=0)
    assert set(a.detail) == set(b.detail)
    for k, v in a.detail.items():
        w = b.detail[k]
        if isinstance(v, float) or (isinstance(v, list) and v and isinstance(v[0], float)):
            assert w == pytest.approx(v, abs=1e-12, rel=0), k
        else:
            assert w == v, k


@pytest.mark.parametrize("e", EVENTS, ids=lambda e: f"{e.kind}-{e.t_start}")
def test_round_trip_through_the_serialised_form(e: Event) -> None:
    d = json.loads(json.dumps(e.to_dict()))  # what a file holds
    back = Event.from_dict(d)
    _same(e, back)
    assert back.to_dict() == d  # one form: writing it again gives the same record


def _written(kind: str, t: float) -> dict[str, Any]:
    return next(e.to_dict() for e in EVENTS if e.kind == kind and e.t_start == t)


def test_the_serialised_form_names_its_units() -> None:
    c = _written("contact", 1.25)
    assert set(c) == {"kind", "t_start_s", "t_end_s", "pose", "magnitude", "magnitude_unit", "detail"}
    assert c["pose"] == {"x_m": 1.0, "y_m": 2.0, "theta_deg": pytest.approx(math.degrees(0.5))}
    assert (c["magnitude_unit"], c["detail"]["mean_force_N"]) == ("N", 12.25) and "unit" not in c["detail"]
    t = _written("tilt", 4.0)
    assert t["magnitude_unit"] == "deg" and t["magnitude"] == pytest.approx(math.degrees(0.087))
    assert t["detail"]["pitch_deg"] == pytest.approx(math.degrees(0.087))
    assert t["detail"]["threshold_deg"] == pytest.approx(math.degrees(0.05)) and t["detail"]["floor_beams"] == 7
    b = _written("bump", 3.0)
    assert b["magnitude_unit"] == "m" and set(b["detail"]) == {"bumps", "peak_pitch_deg", "peak_roll_deg"}
    s = _written("slip", 2.0)
    assert set(s["detail"]) == {"sides", "mean_slip_m_per_s", "distance_m"} and s["magnitude_unit"] == "m/s"
    assert _written("laser_fault", 5.0)["magnitude_unit"] == "m"  # a noise fault's range sigma
    assert _written("laser_fault", 7.0)["magnitude_unit"] == "1"
    m = _written("mover_in_view", 9.0)
    assert m["detail"]["min_range_m"] == 2.438439512617176 and m["magnitude_unit"] == "beams"
    v = _written("degenerate_view", 10.0)
    assert v["detail"]["axis_deg"] == pytest.approx(math.degrees(0.6109)) and v["magnitude_unit"] == "1"
    assert _written("degenerate_view", 12.0)["detail"]["axis"] == "x"
    o = _written("odom_stall", 13.0)
    assert o["detail"]["latency_s"] == 0.04
    assert o["detail"]["released"] == pytest.approx({"x_m": 0.05, "y_m": -0.01, "theta_deg": math.degrees(0.02)})


def _old_form(e: Event) -> dict[str, Any]:
    """What navscope wrote before the names carried units: the dataclass's fields, radians, seconds."""
    return {
        "kind": e.kind,
        "t_start": e.t_start,
        "t_end": e.t_end,
        "pose": [float(v) for v in e.pose],
        "magnitude": e.magnitude,
        "detail": dict(e.detail),
    }


def test_an_old_form_record_is_read_as_it_was_meant() -> None:
    for e in EVENTS:
        back = Event.from_dict(json.loads(json.dumps(_old_form(e))))
        assert back == e


@pytest.mark.parametrize("name", ["old.mcap", "old.log"])
def test_a_dataset_file_written_before_still_reads_its_events(tmp_path, monkeypatch, name: str) -> None:
    ds = synthetic_dataset(n_scans=40, n_beams=90)
    ds.events = list(EVENTS)
    with monkeypatch.context() as m:
        m.setattr(Event, "to_dict", _old_form)  # the writer of an older navscope
        path = save(ds, tmp_path / name)
    raw = path.read_bytes()
    assert b'"t_start"' in raw and b"t_start_s" not in raw  # the file holds the old form
    back = load(path)
    assert len(back.events) == len(EVENTS)
    for a, b in zip(sorted(EVENTS, key=lambda e: e.t_start), sorted(back.events, key=lambda e: e.t_start)):
        _same(a, b)


def test_the_report_sentence_takes_its_units_from_the_field_names() -> None:
    from navscope.report.build import event_sentence

    tilt = event_sentence(_written("tilt", 4.0))
    assert tilt.startswith("Magnitude 4.98°;") and "pitch 4.98°" in tilt and "threshold 2.86°" in tilt
    assert "min range 2.438 m" in event_sentence(_written("mover_in_view", 9.0))
    assert "released x 0.050 m, y -0.010 m, theta 1.15°; latency 40 ms" in event_sentence(_written("odom_stall", 13.0))
