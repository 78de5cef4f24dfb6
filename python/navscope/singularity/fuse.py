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

from navscope.singularity._common import level_of

__all__ = ["fuse"]


REFERENCE = ("ground-truth", "relations")


def _is_ref(ev: dict) -> bool:
    return any(d in REFERENCE for d in ev.get("detectors", []))


def _votes(ev: dict) -> dict[str, float]:
    v = dict(ev.get("details", {}).get("cause_votes") or {})
    if not v:
        v = {ev.get("cause", "unexplained"): 1.0}
    tot = sum(v.values()) or 1.0
    w = 1.2 if _is_ref(ev) and "meta-data" not in ev.get("detectors", []) else 1.0
    return {k: w * x / tot for k, x in v.items()}


def _merge(a: dict, b: dict) -> dict:
    hi, lo = (a, b) if a["severity"] >= b["severity"] else (b, a)
    va, vb = a.get("_votes") or _votes(a), b.get("_votes") or _votes(b)
    votes = dict(va)
    for k, x in vb.items():
        votes[k] = votes.get(k, 0.0) + x
    named = {k: x for k, x in votes.items() if k != "unexplained"}
    cause = max(named, key=lambda k: named[k]) if named else "unexplained"
    det = sorted(set(a["detectors"]) | set(b["detectors"]))
    details: dict = {}
    for e in (a, b):
        if "_parts" in e:
            for k, d in e["_parts"].items():
                details.setdefault(k, []).extend(d)
        else:
            details.setdefault(e["detectors"][0], []).append(e.get("details", {}))
    out = {
        "solution": a["solution"],
        "t_start": min(a["t_start"], b["t_start"]),
        "t_end": max(a["t_end"], b["t_end"]),
        "t_peak": hi["t_peak"],
        "pose": hi.get("pose") if hi.get("pose") is not None else lo.get("pose"),
        "severity": hi["severity"],
        "level": level_of(hi["severity"]),
        "indicators": sorted(set(a["indicators"]) | set(b["indicators"])),
        "cause": cause,
        "detectors": det,
        "stressors": sorted(set(a.get("stressors") or []) | set(b.get("stressors") or [])),
        "_votes": votes,
        "_parts": details,
    }
    return out


def _overlap(a: dict, b: dict) -> float:
    return min(a["t_end"], b["t_end"]) - max(a["t_start"], b["t_start"])


def _merge_overlapping(evs: list[dict]) -> list[dict]:
    """Merge events whose windows truly overlap (windows that only touch stay apart)."""
    evs = sorted(evs, key=lambda e: (e["t_start"], e["t_end"]))
    out: list[dict] = []
    for e in evs:
        if out and _overlap(out[-1], e) > 1e-6:
            out[-1] = _merge(out[-1], e)
        else:
            out.append(e)
    return out


def fuse(events: Iterable[dict], gap: float = 0.5) -> list[dict]:
    """Fuse per solution; returns events sorted by (t_start, solution).

    Meta-data events that overlap (the same encoder contact seen by several VO monitors) merge first; each
    ground-truth event then merges into the meta-data event it overlaps most (windows within ``gap`` s
    count), or stays on its own. Meta-data events that only touch keep apart: the monitor split them
    because their causes differ (a dropout inside a long degenerate corridor).
    """
    by: dict[str, list[dict]] = {}
    for e in events:
        by.setdefault(e["solution"], []).append(e)
    out = []
    for evs in by.values():
        metas = _merge_overlapping([e for e in evs if not _is_ref(e)])
        gts = _merge_overlapping([e for e in evs if _is_ref(e)])
        alone = []
        for g in gts:
            cand = [
                (i, _overlap(m, g))
                for i, m in enumerate(metas)
                if g["t_start"] <= m["t_end"] + gap and g["t_end"] >= m["t_start"] - gap
            ]
            if cand:
                i = max(cand, key=lambda x: x[1])[0]
                metas[i] = _merge(metas[i], g)
            else:
                alone.append(g)
        out.extend(metas)
        out.extend(alone)
    final = []
    for e in out:
        if "_parts" in e:
            parts = e.pop("_parts")
            votes = e.pop("_votes")
        else:
            parts = {e["detectors"][0]: [e.get("details", {})]}
            votes = _votes(e)
        details: dict = {}
        evidence: dict = {}
        for k, lst in parts.items():
            details[k] = lst if len(lst) > 1 else lst[0]
            for d in lst:  # surface the weak direction of a degenerate geometry and the reference
                for key in ("axis", "direction_world", "axis_angle_deg", "reference"):
                    if key in d and key not in details:
                        details[key] = d[key]
                for ind, v in (d.get("evidence") or {}).items():
                    evidence.setdefault(ind, v)
        details["evidence"] = evidence
        e.setdefault("stressors", [])
        details["fused_cause_votes"] = {k: round(v, 3) for k, v in votes.items()}
        e["details"] = details
        final.append(e)
    final.sort(key=lambda e: (e["t_start"], e["solution"]))
    return final
