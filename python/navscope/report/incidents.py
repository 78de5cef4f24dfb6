"""The incidents of ``RUN/singularities.json`` as the report and the command line show them.

An incident is one thing that happened to the robot, seen by one or more solutions: the wall hit that stalls the
encoder and throws every VO variant off is one incident, not seven singularities. They come from the run
directory's one reader of incidents (:func:`navscope.rundir.incidents_of_document`: the file's ``"incidents"``
list, or, for a file from before incidents that holds per-solution ``"events"`` only, those events grouped by
the detector's own rule and gap); :func:`incidents_of` adds what a page shows. The records returned have these
keys:

``id`` ("I1", ...), ``t_start``, ``t_end`` (data stamps, s), ``t_start_rel``, ``t_end_rel``, ``t_peak_rel`` (s
since the first scan), ``x_m``, ``y_m`` (world frame), ``cause``, ``severity``, ``level`` (low / medium / high),
``solutions``, ``detectors``, ``evidence`` (indicator -> {value, baseline, scale}), ``stressors`` and ``detail``
(the per-solution records, each with ``solution``, ``t_start_rel``, ``t_end_rel``, ``t_peak_rel``, ``severity``,
``level``, ``cause``, ``indicators``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from navscope.rundir import events_of_document, incidents_of_document
from navscope.trajectory import Trajectory

__all__ = ["incidents_of", "worst_incident", "own_finding", "own_records", "own_why", "CAUSE_SENTENCES", "why"]

#: a plain sentence per cause, for a person who has not read the detector's documentation
CAUSE_SENTENCES: dict[str, str] = {
    "wall-contact": "the robot pushed against a wall or an obstacle",
    "wheel-slip": "the wheels slipped on the floor",
    "degenerate-geometry": "the laser saw too little structure to fix the motion",
    "low-overlap": "consecutive scans overlapped too little",
    "outliers": "many laser returns did not match the previous scan",
    "dynamic-obstacle": "something moving was in the laser's view",
    "sensor-dropout": "the laser returned few or no valid ranges",
    "scan-plane-tilt": "the robot tilted and the laser plane hit the floor",
    "odometry-stall": "the wheel odometry froze for a few samples, then jumped",
    "unexplained": "the error grew with no cause in the meta-data",
}


def why(incident: dict[str, Any]) -> str:
    """The cause of an incident as a short sentence (with the weak axis of a degenerate geometry)."""
    cause = str(incident.get("cause") or "unexplained")
    text = CAUSE_SENTENCES.get(cause, cause.replace("-", " "))
    axis = None
    for d in incident.get("detail") or []:
        axis = axis or ((d.get("details") or {}).get("axis") if isinstance(d, dict) else None)
    if cause == "degenerate-geometry" and axis:
        text += f" (weak along {axis})"
    return text


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _level(severity: float | None, given: Any) -> str:
    if isinstance(given, str) and given in ("low", "medium", "high"):
        return given
    if severity is None:
        return "low"
    return "high" if severity >= 4.0 else "medium" if severity >= 2.0 else "low"  # the detectors' scale


def _rel(v: Any, t0: float) -> float | None:
    x = _num(v)
    return None if x is None else x - t0


def _time_offset(values: Iterable[Any], t0: float, t_end: float | None) -> float:
    """What to subtract from the file's stamps to get time since the first scan: ``t0``, unless the stamps
    are clearly relative already (every one inside [0, span] and none inside [t0, t_end])."""
    ts = [x for x in (_num(v) for v in values) if x is not None]
    if not ts or t0 == 0.0 or t_end is None:
        return t0
    span = t_end - t0
    absolute = sum(t0 - 1.0 <= v <= t_end + 1.0 for v in ts)
    relative = sum(-1.0 <= v <= span + 1.0 for v in ts)
    return 0.0 if (absolute == 0 and relative > 0) else t0


def _detail_record(e: dict[str, Any], off: float) -> dict[str, Any]:
    ts = _num(e.get("t_start"))
    te = _num(e.get("t_end"))
    tp = _num(e.get("t_peak"))
    ts = ts if ts is not None else tp
    te = te if te is not None else (tp if tp is not None else ts)
    tp = tp if tp is not None else (0.5 * (ts + te) if ts is not None and te is not None else ts)
    sev = _num(e.get("severity"))
    out = dict(e)
    out.update(
        {
            "solution": str(e.get("solution", "")),
            "t_start_rel": None if ts is None else ts - off,
            "t_end_rel": None if te is None else te - off,
            "t_peak_rel": None if tp is None else tp - off,
            "severity": sev,
            "level": _level(sev, e.get("level")),
            "cause": str(e.get("cause") or "unexplained"),
            "indicators": [str(i) for i in (e.get("indicators") or [])],
            "detectors": [str(d) for d in (e.get("detectors") or [])],
        }
    )
    return out


def _from_incidents(incidents: list[Any], t0: float, t_end: float | None) -> list[dict[str, Any]]:
    off = _time_offset([r.get("t_start") for r in incidents if isinstance(r, dict)], t0, t_end)
    out: list[dict[str, Any]] = []
    for i, r in enumerate(incidents, start=1):
        if not isinstance(r, dict):
            continue
        detail = [_detail_record(d, off) for d in (r.get("detail") or []) if isinstance(d, dict)]
        ts_rel = _num(r.get("t_start_rel"))
        te_rel = _num(r.get("t_end_rel"))
        ts_rel = ts_rel if ts_rel is not None else _rel(r.get("t_start"), off)
        te_rel = te_rel if te_rel is not None else _rel(r.get("t_end"), off)
        if ts_rel is None:
            continue
        te_rel = te_rel if te_rel is not None else ts_rel
        sev = _num(r.get("severity"))
        peaks = [d for d in detail if d["t_peak_rel"] is not None]
        t_peak = max(peaks, key=lambda d: d["severity"] or 0.0)["t_peak_rel"] if peaks else 0.5 * (ts_rel + te_rel)
        sols = [str(s) for s in (r.get("solutions") or sorted({d["solution"] for d in detail}))]
        for d in detail:  # a record without its own window spans the incident's
            if d["t_start_rel"] is None:
                d.update(t_start_rel=ts_rel, t_end_rel=te_rel, t_peak_rel=t_peak)
        out.append(
            {
                "id": str(r.get("id") or f"I{i}"),
                "t_start": _num(r.get("t_start")),
                "t_end": _num(r.get("t_end")),
                "t_start_rel": ts_rel,
                "t_end_rel": te_rel,
                "t_peak_rel": t_peak,
                "x_m": _num(r.get("x_m", r.get("x"))),
                "y_m": _num(r.get("y_m", r.get("y"))),
                "cause": str(r.get("cause") or "unexplained"),
                "severity": sev,
                "level": _level(sev, r.get("level")),
                "solutions": sols,
                "detectors": [str(d) for d in (r.get("detectors") or [])],
                "evidence": r.get("evidence") if isinstance(r.get("evidence"), dict) else {},
                "stressors": list(r.get("stressors") or []),
                "detail": detail,
            }
        )
    return out


def incidents_of(
    doc: Any, t0: float = 0.0, t_end: float | None = None, reference: Trajectory | None = None
) -> list[dict[str, Any]]:
    """The incidents of a ``singularities.json`` document (``None`` or an empty file: no incidents).

    ``t0``: the first scan's stamp (times are returned relative to it as ``*_rel``); ``t_end``: the last
    scan's, to recognise a file whose stamps are already relative. ``reference``: the run's pose reference,
    which places the incidents grouped from an older file's events (:func:`navscope.rundir.incidents_of_document`).
    """
    if not isinstance(doc, dict):
        return []
    if "incidents" not in doc:
        raw = events_of_document(doc)
        off = _time_offset([e.get("t_peak", e.get("t_start")) for e in raw], t0, t_end)
        return _from_incidents(incidents_of_document(doc, off, reference=reference), off, None)
    return _from_incidents(incidents_of_document(doc, t0), t0, t_end)


def own_records(incident: dict[str, Any], solution: str) -> list[dict[str, Any]]:
    """The per-solution records of ``solution`` under an incident (its own findings)."""
    return [d for d in incident.get("detail") or [] if d.get("solution") == solution]


def own_finding(incident: dict[str, Any], solution: str) -> dict[str, Any]:
    """What ``solution`` itself found in an incident: its window (``t_start_rel``, ``t_end_rel``,
    ``t_start``, ``t_end``), ``severity``, ``level`` and ``cause`` from its own records (the most severe of
    them; its cause the most severe named one, ``unexplained`` only when all of its records are), the
    incident's where it has none."""
    own = own_records(incident, solution)
    if not own:
        return {
            "t_start_rel": incident["t_start_rel"],
            "t_end_rel": incident["t_end_rel"],
            "t_start": incident.get("t_start"),
            "t_end": incident.get("t_end"),
            "severity": incident.get("severity"),
            "level": incident.get("level") or "low",
            "cause": incident.get("cause") or "unexplained",
        }
    top = max(own, key=lambda d: d.get("severity") or 0.0)
    named = [d for d in own if d.get("cause") and d["cause"] != "unexplained"]
    cause = max(named, key=lambda d: d.get("severity") or 0.0)["cause"] if named else "unexplained"
    starts = [d["t_start_rel"] for d in own if d.get("t_start_rel") is not None]
    ends = [d["t_end_rel"] for d in own if d.get("t_end_rel") is not None]
    abs_s = [_num(d.get("t_start")) for d in own]
    abs_e = [_num(d.get("t_end")) for d in own]
    return {
        "t_start_rel": min(starts) if starts else incident["t_start_rel"],
        "t_end_rel": max(ends) if ends else incident["t_end_rel"],
        "t_start": min((v for v in abs_s if v is not None), default=incident.get("t_start")),
        "t_end": max((v for v in abs_e if v is not None), default=incident.get("t_end")),
        "severity": top.get("severity"),
        "level": top.get("level") or "low",
        "cause": cause,
    }


def own_why(incident: dict[str, Any], solution: str) -> str:
    """The cause of an incident as ``solution`` found it, in a sentence; when the incident's cause (another
    solution's finding) differs, it follows: "unexplained: the error grew ..., while encoder found wheel-slip
    (the wheels slipped on the floor)"."""
    mine = own_finding(incident, solution)["cause"]
    inc_cause = str(incident.get("cause") or "unexplained")
    if mine == inc_cause:
        return why(incident)
    text = f"{mine}: " + CAUSE_SENTENCES.get(mine, mine.replace("-", " "))
    others = sorted({str(d.get("solution")) for d in incident.get("detail") or [] if d.get("cause") == inc_cause})
    who = ", ".join(others) if others else "another solution"
    return text + f", while {who} found {inc_cause} ({why(incident)})"


def worst_incident(
    incidents: list[dict[str, Any]], solution: str, costs: dict[str, Any] | None = None
) -> dict[str, Any] | None:
    """The incident that cost ``solution`` most (None when it has none). ``costs``: incident id ->
    :class:`navscope.report.cost.Cost` for this solution (see :func:`navscope.report.cost.cost_key`): the
    largest error added wins, ties (and incidents without a cost) go to the higher own severity; without
    any cost, the most severe of its own findings."""
    from navscope.report.cost import cost_key

    mine = [i for i in incidents if solution in i["solutions"]]
    if not mine:
        return None
    costs = costs or {}
    return max(mine, key=lambda i: cost_key(costs.get(i["id"]), own_finding(i, solution)["severity"]))
