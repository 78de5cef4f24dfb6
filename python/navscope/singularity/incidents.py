"""Incidents: the per-solution singularities grouped once per time, place and cause.

The fused per-solution singularities (:func:`navscope.singularity.fuse.fuse`) of all solutions are grouped:
two of them belong to one incident when they name the same cause and their windows overlap or lie within
``gap`` (2 s) of each other (one robot: the same time is the same place). A singularity whose cause is
``unexplained`` joins the named incident it overlaps most, else the unexplained ones form incidents of their
own. Each incident is an :class:`navscope.singularity.records.Incident`, in memory as in
``RUN/singularities.json["incidents"]``::

    id            "I1", "I2", ... in time order
    t_start_s/t_end_s   data stamps (the clock of the trajectories)
    t_start_rel_s/t_end_rel_s   the same relative to the first scan
    x_m, y_m      world frame (None when the run has no pose): the reference pose at t_start (the ground truth; without one, the
                  run's best reference trajectory: ins, then the VO variants plicp, interp, nn, then the encoder)
    cause         one of navscope.singularity.CAUSES
    severity      the peak strength of its singularities (multiples of the detection threshold; 1 = at the
                  threshold, capped at 10)
    level         low (< 2), medium (< 4), high
    solutions     the solutions affected
    detectors     the detectors that agree: ground-truth, meta-data, relations
    evidence      indicator -> Evidence {value, baseline, scale, unit}: the value against the solution's own baseline
                  (median) and sigma, from the most severe singularity that has the indicator
    stressors     context conditions present: fast-turn, large-guess, low-overlap (from the detectors),
                  mover-in-view (from the testbed's event log: a simulated run)
    detail        the per-solution singularities under it (the records of ``events``, Singularity)

A stressor is never a singularity: it only ever appears as the context of one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navscope.singularity.records import Evidence, Incident, Singularity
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


@dataclass
class _Group:
    cause: str
    t_start_s: float
    t_end_s: float
    items: list[Singularity] = field(default_factory=list)

    def add(self, e: Singularity) -> None:
        self.items.append(e)
        self.t_start_s = min(self.t_start_s, e.t_start_s)
        self.t_end_s = max(self.t_end_s, e.t_end_s)


def _window(e: Singularity) -> tuple[float, float]:
    return (e.t_start_s, e.t_end_s)


def _groups(events: list[Singularity], gap: float) -> list[_Group]:
    """Named singularities of one cause within ``gap`` of each other; each unexplained one joins the named group
    it overlaps most, else the unexplained within ``gap`` of each other make their own."""
    groups: list[_Group] = []
    open_by_cause: dict[str, _Group] = {}
    for e in sorted((e for e in events if e.cause != "unexplained"), key=_window):
        g = open_by_cause.get(e.cause)
        if g is not None and e.t_start_s <= g.t_end_s + gap:
            g.add(e)
        else:
            g = open_by_cause[e.cause] = _Group(e.cause, e.t_start_s, e.t_end_s, [e])
            groups.append(g)
    lone: list[Singularity] = []
    for e in sorted((e for e in events if e.cause == "unexplained"), key=_window):
        best, ov = None, -gap
        for g in groups:
            o = _overlap(e.t_start_s, e.t_end_s, g.t_start_s, g.t_end_s)
            if o >= ov and o > -gap:
                best, ov = g, o
        if best is not None and best.cause != "unexplained":
            best.add(e)
        else:
            lone.append(e)
    cur: _Group | None = None
    for e in lone:
        if cur is not None and e.t_start_s <= cur.t_end_s + gap:
            cur.add(e)
        else:
            cur = _Group("unexplained", e.t_start_s, e.t_end_s, [e])
            groups.append(cur)
    groups.sort(key=lambda g: (g.t_start_s, g.t_end_s, g.cause))
    return groups


def _place(items: list[Singularity], t: float, reference: Trajectory | None) -> tuple[float | None, float | None]:
    """Where an incident starting at ``t`` is: the reference pose then, else its singularities' first pose."""
    if reference is not None and len(reference):
        p = reference.interpolate(np.array([min(max(t, reference.t[0]), reference.t[-1])]))[0]
        return float(p[0]), float(p[1])
    pose = next((e.pose for e in items if e.pose is not None), None)
    return (pose.x_m, pose.y_m) if pose is not None else (None, None)


def build_incidents(
    events: list[Singularity],
    t0: float,
    reference: Trajectory | None = None,
    gap: float = 2.0,
    log_events: list[Any] | None = None,
) -> list[Incident]:
    """Group per-solution singularities (with ``id``) into incidents (see the module docstring).
    ``log_events``: the testbed's event log (``navscope.dataset.Event``), whose ``mover_in_view`` events
    add the stressor ``mover-in-view``."""
    movers = [
        (float(x.t_start), float(x.t_end)) for x in (log_events or []) if getattr(x, "kind", "") == "mover_in_view"
    ]
    out = []
    for i, g in enumerate(_groups(events, gap), start=1):
        items = sorted(g.items, key=lambda e: (e.t_start_s, e.solution))
        ts, te = float(g.t_start_s), float(g.t_end_s)
        evidence: dict[str, Evidence] = {}
        for e in sorted(items, key=lambda e: -float(e.severity)):
            for k, v in e.evidence.items():
                evidence.setdefault(k, v)
        stress = {s for e in items for s in e.stressors}
        if any(_overlap(ts, te, a, b) >= 0 for a, b in movers):
            stress.add("mover-in-view")
        x, y = _place(items, ts, reference)
        out.append(
            Incident(
                id=f"I{i}",
                t_start_s=ts,
                t_end_s=te,
                t_start_rel_s=ts - t0,
                t_end_rel_s=te - t0,
                x_m=x,
                y_m=y,
                cause=g.cause,
                severity=round(max(float(e.severity) for e in items), 4),
                solutions=tuple(sorted({e.solution for e in items})),
                detectors=tuple(sorted({d for e in items for d in e.detectors})),
                evidence=evidence,
                stressors=tuple(sorted(stress)),
                detail=tuple(items),
            )
        )
    return out
