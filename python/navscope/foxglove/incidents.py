"""The incidents of a run, read from ``RUN/singularities.json``, for the Foxglove views.

An incident is a dict with ``id``, ``t_start``, ``t_end`` (seconds, the data's own stamps), ``x``, ``y``
(metres, world frame), ``cause``, ``severity`` (float), ``solutions`` (names), ``detectors``, ``stressors``,
``evidence`` and ``detail``.

``read_incidents`` takes the file's top-level ``"incidents"`` list when it has one. A file that only has the
per-solution ``"events"`` of ``navscope singularities`` is read through :func:`incidents_from_events`, the one
adapter from that older form (drop it, and its call, once every run directory has ``incidents``): events of the
same cause whose windows overlap become one incident over the solutions involved. Either way an incident
without ``x``/``y`` is placed at the reference pose at its start: ground truth, else the encoder.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navscope.errors import InputError
from navscope.trajectory import Trajectory

__all__ = ["read_incidents", "incidents_from_events", "reference_pose_at", "REFERENCES"]

#: reference trajectories for placing an incident, in order of preference
REFERENCES = ("ground-truth", "encoder")


def reference_pose_at(trajectories: Mapping[str, Trajectory], t: float) -> tuple[float, float, float] | None:
    """The pose (x, y, theta) of the first reference trajectory that has poses, at time ``t`` (clamped to its
    span), or None without one."""
    for name in REFERENCES:
        tr = trajectories.get(name)
        if tr is None or len(tr) == 0:
            continue
        from navscope.nav.solutions import poses_at

        p = poses_at(tr.t, tr.poses, np.array([float(t)]))[0]
        if np.all(np.isfinite(p)):
            return float(p[0]), float(p[1]), float(p[2])
    return None


def _num(v: Any, path: Path, i: int, key: str, required: bool = True) -> float | None:
    if v is None and not required:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputError(f"{path}: incident {i}: '{key}' must be a finite number (got {v!r})")
    return float(v)


def _names(v: Any, path: Path, i: int, key: str) -> list[str]:
    if v is None:
        return []
    if isinstance(v, str):
        return [v]
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise InputError(f"{path}: incident {i}: '{key}' must be a list of names")
    return list(v)


def _check(inc: Any, path: Path, i: int) -> dict[str, Any]:
    if not isinstance(inc, dict):
        raise InputError(f"{path}: incident {i}: expected an object")
    for key in ("t_start", "t_end"):
        if key not in inc:
            raise InputError(f"{path}: incident {i}: missing '{key}'")
    out = dict(inc)
    out["id"] = str(inc.get("id") or f"I{i + 1:03d}")
    out["t_start"] = _num(inc["t_start"], path, i, "t_start")
    out["t_end"] = _num(inc["t_end"], path, i, "t_end")
    if out["t_end"] < out["t_start"]:
        raise InputError(f"{path}: incident {i}: 't_end' ({out['t_end']}) is before 't_start' ({out['t_start']})")
    out["x"] = _num(inc.get("x"), path, i, "x", required=False)
    out["y"] = _num(inc.get("y"), path, i, "y", required=False)
    out["severity"] = _num(inc.get("severity", 0.0), path, i, "severity")
    out["cause"] = str(inc.get("cause") or "unexplained")
    for key in ("solutions", "detectors", "stressors"):
        out[key] = _names(inc.get(key), path, i, key)
    out.setdefault("evidence", None)
    out.setdefault("detail", None)
    return out


def incidents_from_events(events: list[dict], gap: float = 0.0) -> list[dict[str, Any]]:
    """Incident-like records from today's per-solution ``events`` (adapter, see the module's docstring).

    Events of one cause whose windows overlap (or lie within ``gap`` s) form one incident: the union of the
    windows, the highest severity, the solutions, detectors and indicators of all of them (``evidence`` lists
    the events' ids and indicators), the details of the most severe event. ``x``/``y`` are left out: the
    events' poses are at their peak, not at the start.
    """
    by_cause: dict[str, list[dict]] = {}
    for e in events:
        by_cause.setdefault(str(e.get("cause") or "unexplained"), []).append(e)
    groups: list[tuple[str, list[dict]]] = []
    for cause, evs in by_cause.items():
        evs = sorted(evs, key=lambda e: (float(e["t_start"]), float(e["t_end"])))
        cur: list[dict] = []
        end = -math.inf
        for e in evs:
            if cur and float(e["t_start"]) <= end + gap:
                cur.append(e)
                end = max(end, float(e["t_end"]))
            else:
                if cur:
                    groups.append((cause, cur))
                cur, end = [e], float(e["t_end"])
        if cur:
            groups.append((cause, cur))
    groups.sort(key=lambda g: (min(float(e["t_start"]) for e in g[1]), g[0]))
    out = []
    for k, (cause, evs) in enumerate(groups, start=1):
        top = max(evs, key=lambda e: float(e.get("severity", 0.0)))
        out.append(
            {
                "id": f"I{k:03d}",
                "t_start": min(float(e["t_start"]) for e in evs),
                "t_end": max(float(e["t_end"]) for e in evs),
                "cause": cause,
                "severity": float(top.get("severity", 0.0)),
                "solutions": sorted({str(e["solution"]) for e in evs if e.get("solution") is not None}),
                "detectors": sorted({d for e in evs for d in (e.get("detectors") or [])}),
                "stressors": [],
                "evidence": {
                    "events": [e.get("id") for e in evs],
                    "indicators": sorted({i for e in evs for i in (e.get("indicators") or [])}),
                },
                "detail": top.get("details"),
            }
        )
    return out


def read_incidents(run_dir: str | Path, trajectories: Mapping[str, Trajectory]) -> list[dict[str, Any]]:
    """The incidents of a run directory sorted by start (an empty list without ``singularities.json``), each
    with ``x``/``y`` (from the file, else the reference pose at its start; None when the run has neither)."""
    path = Path(run_dir) / "singularities.json"
    if not path.is_file():
        return []
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object")
    if "incidents" in doc:
        raw = doc["incidents"]
        if not isinstance(raw, list):
            raise InputError(f"{path}: 'incidents' must be a list")
    else:
        events = doc.get("events") or []
        if not isinstance(events, list):
            raise InputError(f"{path}: 'events' must be a list")
        for i, e in enumerate(events):
            if not isinstance(e, dict) or "t_start" not in e or "t_end" not in e:
                raise InputError(f"{path}: event {i}: expected an object with 't_start' and 't_end'")
        raw = incidents_from_events(events)
    out = [_check(inc, path, i) for i, inc in enumerate(raw)]
    for inc in out:
        if inc["x"] is None or inc["y"] is None:
            p = reference_pose_at(trajectories, inc["t_start"])
            if p is not None:
                inc["x"], inc["y"] = p[0], p[1]
    out.sort(key=lambda inc: (inc["t_start"], inc["id"]))
    return out
