"""Fusing the findings of the two detectors: overlapping windows of the same solution merge.

Two events of one solution merge when their windows overlap (see :func:`fuse` for the order). The merged
event spans both windows, keeps the peak (time, pose) of the more severe one, the union of indicators and
detectors, and the cause with the largest fused vote: each event's cause votes are normalised to sum 1,
ground-truth votes weigh ``gt_weight`` (1.2: the kinematics of the truth are stronger evidence), meta-data
votes 1. Every event's details hold each detector's own details under ``details["ground-truth"]`` /
``details["meta-data"]`` / ``details["relations"]`` (a list when several windows merged), the fused cause
votes, the union of the ``stressors`` and of the indicators' ``evidence``, and, surfaced to the top, ``axis``, ``direction_world`` and ``axis_angle_deg`` of a degenerate geometry and the ``reference``
(``relations``) of a ground-truth finding without ground truth.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

from navscope.singularity.records import Evidence, Singularity

__all__ = ["fuse"]


REFERENCE = ("ground-truth", "relations")
#: details of a detector surfaced to the fused record: the weak direction of a degenerate geometry, the reference
SURFACED = ("axis", "direction_world", "axis_angle_deg", "reference")


def _is_ref(ev: Singularity) -> bool:
    return any(d in REFERENCE for d in ev.detectors)


def _votes(ev: Singularity) -> dict[str, float]:
    v = dict(ev.details.get("cause_votes") or {})
    if not v:
        v = {ev.cause: 1.0}
    tot = sum(v.values()) or 1.0
    w = 1.2 if _is_ref(ev) and "meta-data" not in ev.detectors else 1.0
    return {k: w * x / tot for k, x in v.items()}


@dataclass
class _Group:
    """Singularities of one solution being merged: the record as it stands (its window, peak, union of
    indicators and detectors), the summed cause votes and the detectors' own records (None: not merged)."""

    s: Singularity
    votes: dict[str, float] | None = None
    parts: dict[str, list[Singularity]] | None = None

    def own_votes(self) -> dict[str, float]:
        return self.votes or _votes(self.s)

    def own_parts(self) -> dict[str, list[Singularity]]:
        return self.parts if self.parts is not None else {self.s.detectors[0]: [self.s]}


def _merge(a: _Group, b: _Group) -> _Group:
    sa, sb = a.s, b.s
    hi, lo = (sa, sb) if sa.severity >= sb.severity else (sb, sa)
    votes = dict(a.own_votes())
    for k, x in b.own_votes().items():
        votes[k] = votes.get(k, 0.0) + x
    named = {k: x for k, x in votes.items() if k != "unexplained"}
    parts: dict[str, list[Singularity]] = {}
    for g in (a, b):
        for k, lst in g.own_parts().items():
            parts.setdefault(k, []).extend(lst)
    merged = Singularity(
        solution=sa.solution,
        t_start_s=min(sa.t_start_s, sb.t_start_s),
        t_end_s=max(sa.t_end_s, sb.t_end_s),
        t_peak_s=hi.t_peak_s,
        pose=hi.pose if hi.pose is not None else lo.pose,
        severity=hi.severity,
        indicators=tuple(sorted(set(sa.indicators) | set(sb.indicators))),
        cause=max(named, key=lambda k: named[k]) if named else "unexplained",
        detectors=tuple(sorted(set(sa.detectors) | set(sb.detectors))),
        stressors=tuple(sorted(set(sa.stressors) | set(sb.stressors))),
    )
    return _Group(merged, votes, parts)


def _overlap(a: _Group, b: _Group) -> float:
    return min(a.s.t_end_s, b.s.t_end_s) - max(a.s.t_start_s, b.s.t_start_s)


def _merge_overlapping(evs: list[_Group]) -> list[_Group]:
    """Merge events whose windows truly overlap (windows that only touch stay apart)."""
    evs = sorted(evs, key=lambda g: (g.s.t_start_s, g.s.t_end_s))
    out: list[_Group] = []
    for e in evs:
        if out and _overlap(out[-1], e) > 1e-6:
            out[-1] = _merge(out[-1], e)
        else:
            out.append(e)
    return out


def _fused(g: _Group) -> Singularity:
    """The fused record of a group: each detector's own details (a list when several windows merged) with
    their evidence, the surfaced details, the union of the evidence and the fused cause votes."""
    details: dict[str, Any] = {}
    evidence: dict[str, Evidence] = {}
    for k, lst in g.own_parts().items():
        docs = [p.details_document() for p in lst]
        details[k] = docs if len(docs) > 1 else docs[0]
        for p in lst:
            for key in SURFACED:
                if key in p.details and key not in details:
                    details[key] = p.details[key]
            for ind, v in p.evidence.items():
                evidence.setdefault(ind, v)
    details["fused_cause_votes"] = {k: round(v, 3) for k, v in g.own_votes().items()}
    return replace(g.s, evidence=evidence, details=details)


def fuse(events: Iterable[Singularity], gap: float = 0.5) -> list[Singularity]:
    """Fuse per solution; returns events sorted by (t_start_s, solution).

    Meta-data events that overlap (the same encoder contact seen by several VO monitors) merge first; each
    ground-truth event then merges into the meta-data event it overlaps most (windows within ``gap`` s
    count), or stays on its own; the records that overlap after that merge too (a ground-truth window that
    reaches over the next meta-data event: one failure, not two). Meta-data events that only touch keep
    apart: the monitor split them because their causes differ (a dropout inside a long degenerate corridor).
    """
    by: dict[str, list[_Group]] = {}
    for e in events:
        by.setdefault(e.solution, []).append(_Group(e))
    out: list[_Group] = []
    for evs in by.values():
        metas = _merge_overlapping([e for e in evs if not _is_ref(e.s)])
        gts = _merge_overlapping([e for e in evs if _is_ref(e.s)])
        alone = []
        for g in gts:
            cand = [
                (i, _overlap(m, g))
                for i, m in enumerate(metas)
                if g.s.t_start_s <= m.s.t_end_s + gap and g.s.t_end_s >= m.s.t_start_s - gap
            ]
            if cand:
                i = max(cand, key=lambda x: x[1])[0]
                metas[i] = _merge(metas[i], g)
            else:
                alone.append(g)
        # a ground-truth window merged into one meta-data event can reach over the next one (a failure and its
        # recovery, split by the monitor): windows of one solution that now overlap are one singularity
        out.extend(_merge_overlapping(metas + alone))
    final = [_fused(g) for g in out]
    final.sort(key=lambda e: (e.t_start_s, e.solution))
    return final
