"""Incidents: the per-solution singularities grouped once per time, place and cause.

The fused per-solution singularities (:func:`navscope.singularity.fuse.fuse`) of all solutions are grouped:
two of them belong to one incident when they name the same cause and their windows overlap or lie within
``gap`` (2 s) of each other (one robot: the same time is the same place). A singularity whose cause is
``unexplained`` joins the named incident it overlaps most, else the unexplained ones form incidents of their
own. Each incident is a dict (in memory; ``RUN/singularities.json["incidents"]`` holds the same with the
units in the field names, ``t_start_s``, ``x_m``, ...: :func:`navscope.rundir.incident_document`)::

    id            "I1", "I2", ... in time order
    t_start/t_end seconds, data stamps (the clock of the trajectories)
    t_start_rel/t_end_rel   the same relative to the first scan
    x, y          metres, world frame: the reference pose at t_start (the ground truth; without one, the
                  run's best reference trajectory: ins, then the VO variants plicp, interp, nn, then the encoder)
    cause         one of navscope.singularity.CAUSES
    severity      the peak strength of its singularities (multiples of the detection threshold; 1 = at the
                  threshold, capped at 10)
    level         low (< 2), medium (< 4), high
    solutions     the solutions affected
    detectors     the detectors that agree: ground-truth, meta-data, relations
    evidence      indicator -> {value, baseline, scale}: the value against the solution's own baseline
                  (median) and sigma, from the most severe singularity that has the indicator
    stressors     context conditions present: fast-turn, large-guess, low-overlap (from the detectors),
                  mover-in-view (from the testbed's event log: a simulated run)
    detail        the per-solution singularities under it (the records of ``events``)

A stressor is never a singularity: it only ever appears as the context of one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from navscope.singularity._common import level_of
from navscope.trajectory import Trajectory

__all__ = ["build_incidents", "reference_trajectory", "REFERENCE_ORDER"]

REFERENCE_ORDER = (
    "ground-truth",
    "ins",
    "vo-plicp-at",
    "vo-plicp-dist",
    "vo-interp-at",
    "vo-interp-dist",
    "vo-nn-at",
    "vo-nn-dist",
    "encoder",
)


def reference_trajectory(trajectories: dict[str, Trajectory]) -> Trajectory | None:
    """The pose reference of incidents: the ground truth, else the first of ``REFERENCE_ORDER`` the run has."""
    for name in REFERENCE_ORDER:
        tr = trajectories.get(name)
        if tr is not None and len(tr):
            return tr
    for tr in trajectories.values():
        if len(tr):
            return tr
    return None


def _overlap(a0: float, a1: float, b0: float, b1: float) -> float:
    return min(a1, b1) - max(a0, b0)


def build_incidents(
    events: list[dict],
    t0: float,
    reference: Trajectory | None = None,
    gap: float = 2.0,
    log_events: list[Any] | None = None,
) -> list[dict]:
    """Group per-solution singularities (with ``id``) into incidents (see the module docstring).
    ``log_events``: the testbed's event log (``navscope.dataset.Event``), whose ``mover_in_view`` events
    add the stressor ``mover-in-view``."""
    named = sorted((e for e in events if e["cause"] != "unexplained"), key=lambda e: (e["t_start"], e["t_end"]))
    groups: list[dict[str, Any]] = []
    open_by_cause: dict[str, dict[str, Any]] = {}
    for e in named:
        g = open_by_cause.get(e["cause"])
        if g is not None and e["t_start"] <= g["t_end"] + gap:
            g["items"].append(e)
            g["t_end"] = max(g["t_end"], e["t_end"])
        else:
            g = {"cause": e["cause"], "t_start": e["t_start"], "t_end": e["t_end"], "items": [e]}
            groups.append(g)
            open_by_cause[e["cause"]] = g
    lone: list[dict] = []
    for e in sorted((e for e in events if e["cause"] == "unexplained"), key=lambda e: (e["t_start"], e["t_end"])):
        best, ov = None, -gap
        for g in groups:
            o = _overlap(e["t_start"], e["t_end"], g["t_start"], g["t_end"])
            if o >= ov and o > -gap:
                best, ov = g, o
        if best is not None and best["cause"] != "unexplained":
            best["items"].append(e)
            best["t_start"] = min(best["t_start"], e["t_start"])
            best["t_end"] = max(best["t_end"], e["t_end"])
        else:
            lone.append(e)
    cur: dict[str, Any] | None = None
    for e in lone:
        if cur is not None and e["t_start"] <= cur["t_end"] + gap:
            cur["items"].append(e)
            cur["t_end"] = max(cur["t_end"], e["t_end"])
        else:
            cur = {"cause": "unexplained", "t_start": e["t_start"], "t_end": e["t_end"], "items": [e]}
            groups.append(cur)
    movers = [
        (float(x.t_start), float(x.t_end)) for x in (log_events or []) if getattr(x, "kind", "") == "mover_in_view"
    ]
    groups.sort(key=lambda g: (g["t_start"], g["t_end"], g["cause"]))
    out = []
    for i, g in enumerate(groups, start=1):
        items = sorted(g["items"], key=lambda e: (e["t_start"], e["solution"]))
        ts, te = float(g["t_start"]), float(g["t_end"])
        sev = max(float(e["severity"]) for e in items)
        evidence: dict[str, Any] = {}
        for e in sorted(items, key=lambda e: -float(e["severity"])):
            for k, v in ((e.get("details") or {}).get("evidence") or {}).items():
                evidence.setdefault(k, v)
        stress: set[str] = set()
        for e in items:
            stress.update(e.get("stressors") or [])
        if any(_overlap(ts, te, a, b) >= 0 for a, b in movers):
            stress.add("mover-in-view")
        x = y = float("nan")
        if reference is not None and len(reference):
            p = reference.interpolate(np.array([min(max(ts, reference.t[0]), reference.t[-1])]))[0]
            x, y = float(p[0]), float(p[1])
        else:
            pose = next((e.get("pose") for e in items if e.get("pose") is not None), None)
            if pose is not None:
                x, y = float(pose[0]), float(pose[1])
        out.append(
            {
                "id": f"I{i}",
                "t_start": ts,
                "t_end": te,
                "t_start_rel": ts - t0,
                "t_end_rel": te - t0,
                "x": x,
                "y": y,
                "cause": g["cause"],
                "severity": round(sev, 4),
                "level": level_of(sev),
                "solutions": sorted({e["solution"] for e in items}),
                "detectors": sorted({d for e in items for d in e["detectors"]}),
                "evidence": evidence,
                "stressors": sorted(stress),
                "detail": items,
            }
        )
    return out
