"""The incidents of ``RUN/singularities.json`` as the report and the command line show them.

An incident is one thing that happened to the robot, seen by one or more solutions: the wall hit that stalls the
encoder and throws every VO variant off is one incident, not seven singularities. They come typed from the run
directory's reader (:func:`navscope.singularity.records.read_singularities`: :class:`navscope.singularity.records.Incident`);
:func:`incidents_of` formats them for a page, times since the first scan. The views returned have these keys:

``id`` ("I1", ...), ``t_start``, ``t_end`` (data stamps, s), ``t_start_rel``, ``t_end_rel``, ``t_peak_rel`` (s
since the first scan), ``x_m``, ``y_m`` (world frame), ``cause``, ``severity``, ``level`` (low / medium / high),
``solutions``, ``detectors``, ``evidence`` (indicator -> {value, baseline, scale, unit}), ``stressors``, ``axis`` (the
weak direction of a degenerate geometry, or None) and ``detail`` (the per-solution records, each with
``solution``, ``t_start``, ``t_end``, ``t_start_rel``, ``t_end_rel``, ``t_peak_rel``, ``severity``, ``level``,
``cause``, ``indicators``, ``detectors``, ``stressors``, ``axis`` and ``reference``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from navscope.evaluate.cost import cost_key
from navscope.singularity.records import Incident, Singularities, Singularity

__all__ = [
    "incidents_of",
    "worst_incident",
    "own_finding",
    "own_records",
    "own_why",
    "CAUSE_SENTENCES",
    "why",
    "time_offset",
]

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
    if cause == "degenerate-geometry" and incident.get("axis"):
        text += f" (weak along {incident['axis']})"
    return text


def time_offset(values: Iterable[float | None], t0: float, t_end: float | None) -> float:
    """What to subtract from stamps to get time since the first scan: ``t0``, unless the stamps are clearly
    relative already (every one inside [0, span] and none inside [t0, t_end]: a log whose stamps start at 0
    beside a run whose clock does not)."""
    ts = [v for v in values if v is not None and math.isfinite(v)]
    if not ts or t0 == 0.0 or t_end is None:
        return t0
    span = t_end - t0
    absolute = sum(t0 - 1.0 <= v <= t_end + 1.0 for v in ts)
    relative = sum(-1.0 <= v <= span + 1.0 for v in ts)
    return 0.0 if (absolute == 0 and relative > 0) else t0


def _detail_view(e: Singularity, off: float) -> dict[str, Any]:
    return {
        "id": e.id,
        "solution": e.solution,
        "t_start": e.t_start_s,
        "t_end": e.t_end_s,
        "t_peak": e.t_peak_s,
        "t_start_rel": e.t_start_s - off,
        "t_end_rel": e.t_end_s - off,
        "t_peak_rel": e.t_peak_s - off,
        "severity": e.severity,
        "level": e.level,
        "cause": e.cause,
        "indicators": list(e.indicators),
        "detectors": list(e.detectors),
        "stressors": list(e.stressors),
        "axis": e.axis,
        "reference": e.details.get("reference"),
    }


def _view(r: Incident, off: float) -> dict[str, Any]:
    detail = [_detail_view(d, off) for d in r.detail]
    peak = max(detail, key=lambda d: d["severity"])["t_peak_rel"] if detail else None
    return {
        "id": r.id,
        "t_start": r.t_start_s,
        "t_end": r.t_end_s,
        "t_start_rel": r.t_start_rel_s,
        "t_end_rel": r.t_end_rel_s,
        "t_peak_rel": peak if peak is not None else 0.5 * (r.t_start_rel_s + r.t_end_rel_s),
        "x_m": r.x_m,
        "y_m": r.y_m,
        "cause": r.cause,
        "severity": r.severity,
        "level": r.level,
        "solutions": list(r.solutions),
        "detectors": list(r.detectors),
        "evidence": {k: e.to_dict() for k, e in r.evidence.items()},
        "stressors": list(r.stressors),
        "axis": r.axis,
        "detail": detail,
    }


def incidents_of(doc: Singularities | None, t0: float = 0.0, t_end: float | None = None) -> list[dict[str, Any]]:
    """The incidents of a ``singularities.json`` document as a page shows them (``None``: no incidents).

    ``t0``: the first scan's stamp (times are returned relative to it as ``*_rel``); ``t_end``: the last
    scan's, to recognise a document whose stamps are already relative (:func:`time_offset`)."""
    if doc is None:
        return []
    off = time_offset([r.t_start_s for r in doc.incidents], t0, t_end)
    return [_view(r, off) for r in doc.incidents]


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
    abs_s = [d["t_start"] for d in own]
    abs_e = [d["t_end"] for d in own]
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
    :class:`navscope.evaluate.cost.Cost` for this solution (see :func:`navscope.evaluate.cost.cost_key`): the
    largest error added wins, ties (and incidents without a cost) go to the higher own severity; without
    any cost, the most severe of its own findings."""
    mine = [i for i in incidents if solution in i["solutions"]]
    if not mine:
        return None
    costs = costs or {}
    return max(mine, key=lambda i: cost_key(costs.get(i["id"]), own_finding(i, solution)["severity"]))
