"""The report's first screen: one line per solution, best first, with its accuracy, a verdict that tells the
solutions apart and the incident that cost it most.

The accuracy figure of a solution is its ATE (rmse after the evaluation's alignment) with ground truth, else
the mean translational error of its local relations. The verdict compares it with the best solution of the
same run and, with ground truth, with the path length (:func:`verdict`):

* with ground truth: ``lost`` when the ATE exceeds :data:`LOST_SHARE` (5 %) of the path; ``degraded`` when it
  exceeds :data:`DEGRADED_SHARE` (1.5 %) of the path or :data:`DEGRADED_RATIO` (3) times the best solution's;
  else ``good``;
* with ground truth that barely moved (the evaluation's ``reference_motion.short``: its positions within 0.25 m
  RMS of their centroid, a robot standing still): no share of the path and no ratio to a best that may be
  exactly zero, the absolute ATE instead: ``lost`` above :data:`SHORT_LOST_M` (0.25 m, as far as a path must
  spread to be aligned: the estimate moved as much as a path that counts), ``degraded`` above
  :data:`SHORT_DEGRADED_M` (0.05 m), else ``good``;
* with relations only: ``lost`` above :data:`LOST_RATIO` (10) times the best solution's local error,
  ``degraded`` above :data:`DEGRADED_RATIO` times, else ``good``;
* with no reference at all: ``degraded`` with a high-level incident of its own, else ``good``;
* whatever the reference: ``failed`` for a VO whose scan matches all failed (the evaluation's ``status``): its
  trajectory is its first guess, so it gets no accuracy figure, its row names the failure (the matcher's
  termination reasons) instead of an incident, and it comes last.

An incident alone never degrades a solution that has a reference: what it cost is in the accuracy already,
and the row names the incident that cost most (:func:`navscope.report.incidents.worst_incident` over the
costs of :mod:`navscope.evaluate.cost`), with the solution's own cause and level in it.
"""

from __future__ import annotations

import math
from typing import Any

from navscope.base.numbers import centimetres, with_unit
from navscope.evaluate.cost import Cost, CostSource
from navscope.report.incidents import own_finding, own_why, worst_incident

__all__ = [
    "DEGRADED_SHARE",
    "LOST_SHARE",
    "DEGRADED_RATIO",
    "LOST_RATIO",
    "SHORT_LOST_M",
    "SHORT_DEGRADED_M",
    "accuracy",
    "verdict",
    "verdict_rule",
    "summary_rows",
    "best_by_relations",
]

DEGRADED_SHARE = 0.015
LOST_SHARE = 0.05
DEGRADED_RATIO = 3.0
LOST_RATIO = 10.0
SHORT_LOST_M = 0.25
SHORT_DEGRADED_M = 0.05


def _leaf(d: Any, path: str) -> float | None:
    v = d
    for part in path.split("."):
        v = v.get(part) if isinstance(v, dict) else None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        return None
    return float(v)


def accuracy(m: dict[str, Any]) -> dict[str, Any]:
    """A solution's accuracy figure: the ATE with ground truth, else the local relations' mean error."""
    ate = _leaf(m, "ate_m.rmse")
    rel_t = _leaf(m, "relations.local.trans_m.mean")
    pair_t = _leaf(m, "pairs.trans_m.median")
    if ate is None and pair_t is not None:  # the per-pair reference built from the scans (a real log)
        judge = (m.get("pairs") or {}).get("judged_by_matcher") if isinstance(m.get("pairs"), dict) else None
        return {
            "key": "pairs.trans_m.median",
            "value": pair_t,
            "text": f"{centimetres(pair_t)} / {with_unit(_leaf(m, 'pairs.heading_deg.median'), 'deg')} per pair",
            "detail": f"judged by the {judge} graph" if judge else "",
        }
    if ate is not None:
        al: dict[str, Any] = m["alignment"] if isinstance(m.get("alignment"), dict) else {}
        mode = al.get("mode") or "se2"
        detail = f"heading {with_unit(_leaf(m, 'ate_heading_deg.rmse'), 'deg')}"
        if al.get("exceeds_limit"):  # the se2 fit turned a lost path: its heading ATE measures the turn
            detail += f", the fit turned {with_unit(abs(al.get('rotation_deg') or 0.0), 'deg')}"
        return {
            "key": "ate_m.rmse",
            "value": ate,
            "text": f"ATE {with_unit(ate, 'm')}",
            "detail": detail,
            "alignment": mode,
        }
    if rel_t is not None:
        return {
            "key": "relations.local.trans_m.mean",
            "value": rel_t,
            "text": f"{with_unit(rel_t, 'm')} / {with_unit(_leaf(m, 'relations.local.rot_deg.mean'), 'deg')}",
            "detail": "",
        }
    return {"text": "–", "value": None, "key": None}


def verdict(
    value: float | None,
    kind: str | None,
    ratio: float | None,
    path_length: float | None,
    n_high: int,
    short: bool = False,
) -> tuple[str, str]:
    """The verdict of one solution and why, in a few words (see the module docstring). ``value``: its
    accuracy figure; ``kind``: that figure's key; ``ratio``: the figure against the best solution's (with
    relations, the larger of the translational and the rotational ratio); ``short``: the ground truth barely
    moved (absolute thresholds instead of shares of the path and ratios)."""
    rel = f"{ratio:.1f}× the best" if ratio is not None else None
    rel = "the best" if ratio is not None and ratio <= 1.0 else rel
    if kind == "ate_m.rmse" and value is not None and short:
        because = f"{centimetres(value)} while the robot barely moved (absolute)"
        if value > SHORT_LOST_M:
            return "lost", because
        if value > SHORT_DEGRADED_M:
            return "degraded", because
        return "good", because
    if kind == "ate_m.rmse" and value is not None:
        share = value / path_length if path_length else None
        pct = f"{with_unit(100.0 * share, '%')} of the path" if share is not None else None
        because = ", ".join(p for p in (pct, rel) if p)
        if share is not None and share > LOST_SHARE:
            return "lost", because
        if (share is not None and share > DEGRADED_SHARE) or (ratio is not None and ratio > DEGRADED_RATIO):
            return "degraded", because
        return "good", because
    if kind in ("relations.local.trans_m.mean", "pairs.trans_m.median") and value is not None:
        because = rel or "the only solution with relations"
        if ratio is not None and ratio > LOST_RATIO:
            return "lost", because
        if ratio is not None and ratio > DEGRADED_RATIO:
            return "degraded", because
        return "good", because
    if n_high:
        return "degraded", f"{n_high} high incident" + ("s" if n_high > 1 else "") + " of its own"
    return "good", "no high incident of its own"


def verdict_rule(kind: str) -> str:
    """The verdict's rule in a sentence, for the page."""
    if kind == "ground truth, short":
        return (
            "by the absolute ATE (the ground truth barely moved: no share of the path, no ratio to the best): "
            f"lost above {centimetres(SHORT_LOST_M)}, degraded above {centimetres(SHORT_DEGRADED_M)}; else good"
        )
    if kind == "ground truth":
        return (
            f"by the ATE, against the path length and the best solution: lost above {100 * LOST_SHARE:g} % of "
            f"the path; degraded above {100 * DEGRADED_SHARE:g} % of the path or {DEGRADED_RATIO:g}× the best "
            "solution's ATE; else good"
        )
    if kind == "scans":
        return (
            "by the median per-pair errors against the reference built from the scans, against the best "
            f"solution's (the larger of the translational and the rotational ratio): lost above {LOST_RATIO:g}×, "
            f"degraded above {DEGRADED_RATIO:g}×; else good"
        )
    if kind == "relations":
        return (
            "by the mean local relation errors against the best solution's (the larger of the translational "
            f"and the rotational ratio): lost above {LOST_RATIO:g}×, degraded above {DEGRADED_RATIO:g}×; else good"
        )
    return "no reference: degraded with a high-level incident of the solution's own, else good"


def _cost_text(c: Cost | None) -> str | None:
    if c is None:
        return None
    return f"{c.label} {with_unit(c.pos_m, 'm', signed=c.signed)}, {with_unit(c.heading_deg, 'deg', signed=c.signed)}"


def _worst_row(incidents: list[dict[str, Any]], name: str, costs: dict[str, Cost]) -> dict[str, Any] | None:
    worst = worst_incident(incidents, name, costs)
    if worst is None:
        return None
    own = own_finding(worst, name)
    c = costs.get(worst["id"])
    return {
        "id": worst["id"],
        "t_start": own["t_start_rel"],
        "t_end": own["t_end_rel"],
        "x": worst["x_m"],
        "y": worst["y_m"],
        "level": own["level"],
        "severity": own["severity"],
        "why": own_why(worst, name),
        "cause": own["cause"],
        "incident_cause": worst["cause"],
        "cost": c.to_dict() if c is not None else None,
        "cost_text": _cost_text(c),
    }


def incident_costs(incidents: list[dict[str, Any]], name: str, source: CostSource | None, t0: float) -> dict[str, Cost]:
    """Incident id -> what it cost ``name`` over its own window (``t0``: the first scan's stamp, which turns
    the windows' times since the first scan back into data stamps)."""
    if source is None:
        return {}
    out: dict[str, Cost] = {}
    for inc in incidents:
        if name not in inc["solutions"]:
            continue
        own = own_finding(inc, name)
        if own["t_start_rel"] is None:
            continue
        c = source.added(own["t_start_rel"] + t0, own["t_end_rel"] + t0)
        if c is not None:
            out[inc["id"]] = c
    return out


def _ratio(v: float | None, best: float | None) -> float | None:
    if v is None or best is None:
        return None
    return v / best if best > 0 else (1.0 if v == 0 else math.inf)


def _ratios(rows: list[dict[str, Any]], per: dict[str, Any], kind: str | None) -> dict[str, float]:
    """Each solution's accuracy against the best one's: the ATE ratio with ground truth; with relations the
    larger of the translational and rotational ratios of the local relations' mean errors."""
    if kind is None:
        return {}
    names = [r["solution"] for r in rows if r["accuracy"]["key"] == kind and r["accuracy"]["value"] is not None]
    paths = {
        "ate_m.rmse": ["ate_m.rmse"],
        "relations.local.trans_m.mean": [kind, "relations.local.rot_deg.mean"],
        "pairs.trans_m.median": [kind, "pairs.heading_deg.median"],
    }.get(kind, [kind])
    out: dict[str, float] = {}
    for path in paths:
        vals = {n: _leaf(per.get(n), path) for n in names}
        have = [v for v in vals.values() if v is not None]
        best = min(have) if have else None
        for n, v in vals.items():
            q = _ratio(v, best)
            if q is not None:
                out[n] = max(out.get(n, 0.0), q)
    return out


def best_by_relations(names: list[str], evaluation: dict | None) -> str | None:
    """Without ground truth, the solution the first screen ranks best: by the per-pair reference built from
    the scans where the evaluation has it, else by the local relations (the lowest of the larger of its
    translational and rotational ratios to the best); None with neither."""
    per = evaluation.get("solutions") if isinstance(evaluation, dict) else None
    if not isinstance(per, dict):
        return None
    for key in ("pairs.trans_m.median", "relations.local.trans_m.mean"):
        rows = [
            {"solution": n, "accuracy": {"key": key, "value": v}}
            for n in names
            if (v := _leaf(per.get(n), key)) is not None
        ]
        ratios = _ratios(rows, per, key)
        if ratios:
            return min(ratios, key=lambda n: (ratios[n], names.index(n)))
    return None


def summary_rows(
    solutions: list[str],
    evaluation: dict | None,
    incidents: list[dict[str, Any]],
    path_length: float | None,
    sources: dict[str, CostSource],
    t0: float,
) -> tuple[list[dict[str, Any]], str | None]:
    """One line per solution, best first (by the accuracy figure; solutions without one last, by their
    high incidents), and the best solution's name (None without an accuracy figure)."""
    raw = evaluation.get("solutions") if isinstance(evaluation, dict) else None
    per: dict[str, Any] = raw if isinstance(raw, dict) else {}
    rows: list[dict[str, Any]] = []
    for name in solutions:
        if name == "ground-truth":
            continue
        m: dict[str, Any] = per[name] if isinstance(per.get(name), dict) else {}
        if m.get("status") == "failed":  # its matches all failed: no accuracy, and the failure is its finding
            why = str(m.get("failure") or "all its scan matches failed")
            rows.append(
                {
                    "solution": name,
                    "accuracy": {"text": "none of its own", "value": None, "key": None, "detail": ""},
                    "n_incidents": 0,
                    "n_high": 0,
                    "n_medium": 0,
                    "n_low": 0,
                    "worst": None,
                    "failed": True,
                    "failure": why,
                    "verdict": "failed",
                    "because": "its trajectory is its first guess",
                }
            )
            continue
        mine = [i for i in incidents if name in i["solutions"]]
        levels = [own_finding(i, name)["level"] for i in mine]
        costs = incident_costs(incidents, name, sources.get(name), t0)
        rows.append(
            {
                "solution": name,
                "accuracy": accuracy(m),
                "n_incidents": len(mine),
                "n_high": levels.count("high"),
                "n_medium": levels.count("medium"),
                "n_low": levels.count("low"),
                "worst": _worst_row(incidents, name, costs),
            }
        )
    kinds = [r["accuracy"]["key"] for r in rows if r["accuracy"]["value"] is not None]
    kind = "ate_m.rmse" if "ate_m.rmse" in kinds else (kinds[0] if kinds else None)
    ratios = _ratios(rows, per, kind)
    motion = evaluation.get("reference_motion") if isinstance(evaluation, dict) else None
    short = kind == "ate_m.rmse" and isinstance(motion, dict) and motion.get("short") is True
    for r in rows:
        v = r["accuracy"]["value"] if r["accuracy"]["key"] == kind else None
        r["ratio_to_best"] = ratios.get(r["solution"])
        if r.get("failed"):
            continue
        r["verdict"], r["because"] = verdict(v, kind, r["ratio_to_best"], path_length, r["n_high"], short)
    # best first; a best of exactly zero makes every other ratio infinite, so the figure itself breaks ties
    rows.sort(
        key=lambda r: (
            bool(r.get("failed")),
            r["ratio_to_best"] is None,
            r["ratio_to_best"] or 0.0,
            r["accuracy"]["value"] if r["accuracy"]["key"] == kind and r["accuracy"]["value"] is not None else 0.0,
            r["n_high"],
        )
    )
    best = rows[0]["solution"] if rows and rows[0]["ratio_to_best"] is not None else None
    for r in rows:
        r["best"] = r["solution"] == best
    return rows, best
