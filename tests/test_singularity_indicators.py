"""The monitor's table of named indicators (navscope.singularity.monitor.INDICATORS): its names are the names
the events carry, each entry's parameters exist, and the table-driven monitor gives, scan for scan, what the
monitor gave before its indicators became a table (tests/data/monitor_expected.json, saved from the monitor
with every indicator written inline in ``_evaluate``, over the deterministic sequence of
tests/_monitor_sequence.py). Saved again after one deliberate change: a disagreement moving towards agreement
is no departure (``monitor.away_from_agreement``); over this sequence it changed one event's severity (3.0727 ->
3.0705) and the per-step disagreement strengths, no event's times, indicators or cause."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from _monitor_sequence import monitor_sequence, run_monitor
from navscope.singularity.monitor import INDICATORS, VOTES, MonitorParams, SingularityMonitor

EXPECTED = Path(__file__).parent / "data" / "monitor_expected.json"


def _run() -> dict:
    return run_monitor(SingularityMonitor, monitor_sequence())


def test_table_names_are_the_indicator_names_events_carry() -> None:
    res = _run()
    emitted = {name for i in INDICATORS for name in i.emits}
    carried = {name for e in res["events"] for name in e["indicators"]}
    # the sequence provokes every indicator of the table, and the events carry no name outside it
    assert carried == emitted
    on_steps = {k for s in res["steps"] for d in s["indicators"].values() for k in d}
    assert on_steps == emitted
    names = [i.name for i in INDICATORS]
    assert len(names) == len(set(names))


def test_table_parameters_and_votes_are_the_monitors() -> None:
    fields = {f.name for f in dataclasses.fields(MonitorParams)}
    for i in INDICATORS:
        assert set(i.params) <= fields, i.name
        assert i.reads, i.name
    # the VO's cause votes are the table's first vote of each indicator that casts one
    assert VOTES == {
        "sensor-dropout": ("sensor-dropout", 3.0),
        "scan-plane-tilt": ("scan-plane-tilt", 3.0),
        "degenerate-geometry": ("degenerate-geometry", 2.0),
        "low-valid-ratio": ("low-overlap", 1.5),
        "rejection-spike": ("outliers", 1.0),
        "residual-jump": ("outliers", 0.5),
    }


def test_same_steps_and_events_as_before_the_table() -> None:
    exp = json.loads(EXPECTED.read_text())
    res = _run()
    assert len(res["steps"]) == exp["n_steps"]
    assert json.loads(json.dumps(res["events"])) == exp["events"]
    steps = json.dumps(res["steps"], sort_keys=True, separators=(",", ":"))
    assert hashlib.sha256(steps.encode()).hexdigest() == exp["steps_sha256"]
