"""Scoring detections against the per-pair reference built from the scans (``RUN/reference/``).

For each solution, its per-pair error against the graph that is not built from its own matcher
(:func:`navscope.reference.judge_of`: the twin judges the primary's variant, the primary every other solution),
over the pairs the reference scores, each component where the reference judges it (``scored_t``, ``scored_r``: a
corridor's pair has its heading judged, not its motion along the axis). A pair is **abnormal** for a solution when
its translational error exceeds ``max(5 x sigma_t, floor_m)`` or its heading error ``max(5 x sigma_r, floor_deg)``, where the sigmas are the
solution's own tail-aware robust spread (the larger of the median's and the 90th percentile's estimate under a
Gaussian: a heavy-tailed solution gets the bar its tail sets) and the floor is the reference's
(``max(1 cm / 0.5 deg, 3 x the twins' p99 disagreement)``). With ``tail=True``, a solution heavier-tailed than
that Gaussian law (:func:`heavy_tailed`) has its bar raised to at least the level a generalised Pareto model of its
own tail gives a chance of ``TAIL_P`` (:func:`tail_level`); not the default: measured on Intel and FR079
(benchmarks/bench_singularity.py) it calls the encoder's slips normal for it (FR079: its bar from 79 to 423 mm
per pair, its precision from 0.50 to 0.03, chance 0.12 and 0.02). Abnormal pairs less than ``merge_s`` (0.5 s) apart
make one span; a span's ``peak`` is its largest error in multiples of the bar (a span is *gross* from 3).

A detection is true when its window overlaps a span of the same solution within the tolerances (``before_s``
0.5, ``after_s`` 2: effects show after their cause); one whose window holds no scored pair is unscored; a span is
found when a detection overlaps it. The chance precision places the same detections (same durations) at random
over the log (fixed seed, ``CHANCE_DRAWS`` draws) and scores them the same way: a precision means something only
against it. Figures without meaning are None (printed "-"): precision (and its chance) without detections or for a
solution without spans, recall without spans, cause accuracy always (the reference names no causes).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from navscope.evaluate import pairs_against_reference
from navscope.reference.read import Reference
from navscope.rundir import RunData
from navscope.singularity.records import Singularity
from navscope.singularity.score import AFTER, BEFORE, CHANCE_DRAWS, CHANCE_SEED, CHANCE_TEXT, chance_true

__all__ = [
    "score_against_pairs",
    "abnormal_spans",
    "pair_ratio",
    "tail_sigma",
    "heavy_tailed",
    "tail_level",
    "K_SIGMA",
    "MERGE_S",
    "GROSS",
    "CHANCE_DRAWS",
    "TAIL_P",
]

K_SIGMA = 5.0
# a heavy-tailed solution (p99 / p90 above 1.5 x the Gaussian law's) is judged against its own tail's model: a
# pair abnormal only beyond the level its fitted tail gives a chance of TAIL_P (one pair in 500)
HEAVY_FACTOR = 1.5
TAIL_P = 0.002
MERGE_S = 0.5
GROSS = 3.0


def tail_sigma(values: np.ndarray, signed: bool) -> float:
    """A robust spread that follows the tail: the larger of the median's and the 90th percentile's estimate of
    a Gaussian sigma (of |x| for a signed quantity; of a 2-D norm, Rayleigh, otherwise)."""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if not v.size:
        return float("nan")
    med, p90 = np.percentile(v, [50, 90])
    if signed:  # |N(0, s)|: median 0.6745 s, p90 1.6449 s
        return float(max(med / 0.6745, p90 / 1.6449))
    return float(max(med / 1.1774, p90 / 2.1460))  # Rayleigh(s): median 1.1774 s, p90 2.1460 s


def heavy_tailed(values: np.ndarray, signed: bool, factor: float = HEAVY_FACTOR) -> bool:
    """Whether ``values`` have a heavier tail than the Gaussian law :func:`tail_sigma` assumes: their p99 / p90
    ratio above ``factor`` times the law's (half-normal 1.566, Rayleigh 1.414)."""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if v.size < 100:
        return False
    p90, p99 = np.percentile(v, [90, 99])
    law = 2.5758 / 1.6449 if signed else 3.0349 / 2.1460
    return bool(p90 > 0 and p99 / p90 > factor * law)


def tail_level(values: np.ndarray, p: float = TAIL_P) -> float:
    """The level a value exceeds with probability ``p`` under a generalised Pareto model of the values' tail
    (fitted by maximum likelihood to the excesses over their 90th percentile; Pickands-Balkema-de Haan): the
    bar of what is abnormal for a solution whose errors are heavy-tailed. NaN with fewer than 50 excesses."""
    from scipy.stats import genpareto

    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if v.size < 500:
        return float("nan")
    u = float(np.percentile(v, 90))
    exc = v[v > u] - u
    if exc.size < 50 or not np.any(exc > 0):
        return float("nan")
    c, _, scale = genpareto.fit(exc, floc=0.0)
    return float(u + genpareto.ppf(1.0 - p / 0.1, c, loc=0.0, scale=scale))


def abnormal_spans(
    t: np.ndarray, t_prev: np.ndarray, ratio: np.ndarray, scored: np.ndarray, merge_s: float = MERGE_S
) -> list[dict[str, float]]:
    """Spans of abnormal pairs (``ratio`` > 1 on scored pairs), pairs less than ``merge_s`` apart merged."""
    idx = np.flatnonzero(scored & (ratio > 1.0))
    spans: list[dict[str, float]] = []
    for k in idx:
        lo, hi = float(min(t_prev[k], t[k])), float(max(t_prev[k], t[k]))
        if spans and lo - spans[-1]["t_end"] < merge_s and hi >= spans[-1]["t_start"] - merge_s:
            s = spans[-1]
            s["t_start"], s["t_end"] = min(s["t_start"], lo), max(s["t_end"], hi)
            s["peak"] = max(s["peak"], float(ratio[k]))
            s["n_pairs"] += 1
        else:
            spans.append({"t_start": lo, "t_end": hi, "peak": float(ratio[k]), "n_pairs": 1})
    return spans


def _overlaps(a0: np.ndarray, a1: np.ndarray, spans: list[dict[str, float]], before: float, after: float) -> np.ndarray:
    """For windows [a0, a1] (arrays): whether each overlaps some span within the tolerances."""
    if not spans or not len(a0):
        return np.zeros(len(a0), bool)
    s0 = np.array([s["t_start"] for s in spans])
    s1 = np.array([s["t_end"] for s in spans])
    return np.any((a0[:, None] <= s1[None, :] + after) & (a1[:, None] >= s0[None, :] - before), axis=1)


def _ratio(d: float | None, n: float) -> float | None:
    return None if not n else d / n  # type: ignore[operator]


def _bar(values: np.ndarray, signed: bool, floor: float, tail: bool) -> tuple[float, float, bool]:
    """(the tail-aware sigma, the bar of an abnormal pair, whether the values are heavy-tailed): the bar
    max(K_SIGMA sigma, ``floor``), and with ``tail`` at least the level of a heavy tail's model."""
    sig = tail_sigma(values, signed=signed)
    bar = max(K_SIGMA * sig, floor)
    heavy = tail and heavy_tailed(values, signed=signed)
    if heavy and np.isfinite(lv := tail_level(values)):
        bar = max(bar, lv)
    return sig, bar, heavy


def _found_spans(
    spans: list[dict[str, float]], d0: np.ndarray, d1: np.ndarray, before: float, after: float
) -> tuple[int, int, int, list[float]]:
    """(spans found by a detection window [d0, d1], gross spans, gross spans found, the latencies)."""
    hit = gross = gross_hit = 0
    lat: list[float] = []
    for s in spans:
        m = (d0 <= s["t_end"] + after) & (d1 >= s["t_start"] - before) if len(d0) else np.zeros(0, bool)
        found = bool(np.any(m))
        hit += found
        if s["peak"] >= GROSS:
            gross += 1
            gross_hit += found
        if found:
            lat.append(max(0.0, float(np.min(d0[m])) - s["t_start"]))
    return hit, gross, gross_hit, lat


def _overall(pool: dict[str, Any], lat_all: list[float]) -> dict[str, Any]:
    return {
        "detections": pool["n"],
        "unscored": pool["unscored"],
        "true_positives": pool["tp"],
        "precision": _ratio(pool["tp"], pool["n"]),
        "chance_precision": _ratio(pool["chance_tp"], pool["n"]),
        "spans": pool["exp"],
        "found": pool["hit"],
        "recall": _ratio(pool["hit"], pool["exp"]),
        "gross_spans": pool["gross"],
        "gross_recall": _ratio(pool["gross_hit"], pool["gross"]),
        "latency_median_s": float(np.median(lat_all)) if lat_all else None,
        "cause_accuracy": None,
    }


def _pairs_document(sm, tail: bool, before: float, after: float, detector: str, per: dict, overall: dict) -> dict:
    """The score of a detector against the scan reference, as singularities.json's ``score`` holds it."""
    return {
        "reference": "scans",
        "reference_headline": sm.headline()
        + " (a multi-scan graph: each scan matched to its next neighbours, solved robustly; a solution is judged "
        "by the graph not built from its own matcher)",
        "abnormal": (
            f"a pair's error above max({K_SIGMA:g} x the solution's tail-aware robust sigma, "
            f"{100 * sm.floor_m:.1f} cm / {sm.floor_deg:.2f} deg)"
            + (
                f" (for a heavy-tailed solution at least the level its fitted tail gives a chance of {TAIL_P:g})"
                if tail
                else ""
            )
            + f", scored pairs only; pairs < {MERGE_S:g} s apart make one span"
        ),
        "chance": CHANCE_TEXT,
        "tolerance": {"before_s": before, "after_s": after},
        "chance_draws": CHANCE_DRAWS,
        "detectors": {detector: {"solutions": per, "overall": overall}},
    }


def pair_ratio(
    err: dict[str, np.ndarray], scored_t: np.ndarray, scored_r: np.ndarray, bar_t: float, bar_r: float
) -> np.ndarray:
    """Per pair, its error in multiples of the bar: the larger of the translation's (where the reference judges
    it) and the heading's (likewise); 0 where it judges neither."""
    t = np.where(scored_t, np.nan_to_num(err["err_pos_m"]) / bar_t, 0.0)
    r = np.where(scored_r, np.abs(np.nan_to_num(err["err_heading_deg"])) / bar_r, 0.0)
    return np.maximum(t, r)


def score_against_pairs(
    detections: list[Singularity],
    rd: RunData,
    ref: Reference,
    solutions: Iterable[str] | None = None,
    detector: str = "meta-data",
    before: float = BEFORE,
    after: float = AFTER,
    tail: bool = False,
) -> dict[str, Any]:
    """Precision (with its chance level) and recall of ``detector`` against each solution's abnormal spans;
    ``tail``: a heavy-tailed solution's bar is at least its tail model's level (:func:`tail_level`)."""
    sm = ref.summary
    t = ref.trajectory.t
    t_prev = np.asarray(ref.pairs["t_prev_s"], dtype=float)
    t_now = np.asarray(ref.pairs["t_s"], dtype=float)
    lo_t, hi_t = float(np.min(t)), float(np.max(t))
    rng = np.random.default_rng(CHANCE_SEED)
    sols = [s for s in (solutions if solutions is not None else rd.solutions) if s != "ground-truth"]
    meta = rd.run.get("solution_meta") or {}
    per: dict[str, Any] = {}
    pool = {"tp": 0, "n": 0, "hit": 0, "exp": 0, "gross": 0, "gross_hit": 0, "chance_tp": 0.0, "unscored": 0}
    lat_all: list[float] = []
    for sol in sols:
        tr = rd.file_order.get(sol) or rd.trajectories.get(sol)
        if tr is None or len(tr) < 2:
            continue
        jp = pairs_against_reference(tr, ref, sol, (meta.get(sol) or {}).get("variant"))
        which, err = jp.which, jp.err
        (sig_t, bar_t, heavy_t), (sig_r, bar_r, heavy_r) = (
            _bar(err["err_pos_m"][jp.scored_t], False, sm.floor_m, tail),
            _bar(err["err_heading_deg"][jp.scored_r], True, sm.floor_deg, tail),
        )
        ratio = pair_ratio(err, jp.scored_t, jp.scored_r, bar_t, bar_r)
        # a pair counts where the reference judges either component (a corridor's heading)
        scored = jp.scored_t | jp.scored_r
        spans = abnormal_spans(t_now, t_prev, ratio, scored)
        dets = [d for d in detections if d.solution == sol and detector in d.detectors]
        d0 = np.array([float(d.t_start_s) for d in dets])
        d1 = np.array([float(d.t_end_s) for d in dets])
        # a detection whose window (with the tolerances) holds no scored pair cannot be judged
        sc_t = t_now[scored]
        judged = (
            np.array([np.any((sc_t >= a - before) & (sc_t <= b + after)) for a, b in zip(d0, d1)], dtype=bool)
            if len(dets)
            else np.zeros(0, bool)
        )
        tp_mask = _overlaps(d0, d1, spans, before, after) & judged
        n_det = int(judged.sum())
        tp = int(tp_mask.sum())
        hit, gross, gross_hit, lat = _found_spans(spans, d0, d1, before, after)
        # chance: the same windows at random places over the log
        chance = None
        if n_det:
            s0 = np.array([s["t_start"] for s in spans])
            s1 = np.array([s["t_end"] for s in spans])
            ctp = chance_true((d1 - d0)[judged], s0, s1, (lo_t, hi_t), before, after, rng)
            chance = ctp / n_det if spans else None
            pool["chance_tp"] += ctp
        per[sol] = {
            "judged_by": which,
            "judged_by_matcher": ref.matcher(which),
            "sigma_t_m": sig_t,
            "sigma_r_deg": sig_r,
            "bar_t_m": bar_t,
            "bar_r_deg": bar_r,
            "heavy_tailed": {"t": heavy_t, "r": heavy_r},
            "abnormal_pairs": int((scored & (ratio > 1.0)).sum()),
            "spans": len(spans),
            "gross_spans": gross,
            "detections": n_det,
            "unscored": len(dets) - n_det,
            "true_positives": tp,
            # no span at all: the detections cannot be told right (chance is 0 too), the figure has no meaning
            "precision": _ratio(tp, n_det) if spans else None,
            "chance_precision": chance,
            "found": hit,
            "recall": _ratio(hit, len(spans)),
            "gross_found": gross_hit,
            "gross_recall": _ratio(gross_hit, gross),
            "latency_median_s": float(np.median(lat)) if lat else None,
            "cause_accuracy": None,
        }
        pool["tp"] += tp
        pool["n"] += n_det
        pool["hit"] += hit
        pool["exp"] += len(spans)
        pool["gross"] += gross
        pool["gross_hit"] += gross_hit
        pool["unscored"] += len(dets) - n_det
        lat_all.extend(lat)
    overall = _overall(pool, lat_all)
    return _pairs_document(sm, tail, before, after, detector, per, overall)
