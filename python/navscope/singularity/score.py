"""Scoring detections against the testbed's event log (``run.json["events"]``).

Event kinds map to the causes a correct detection may name (``ACCEPT``) and to the solutions that can be
expected to show them (``EXPECTED``):

====================  ==========================================  =====================================
event kind            accepted causes                             expected in
====================  ==========================================  =====================================
``contact``           wall-contact, wheel-slip                    encoder (the wheels spin, the body is
                                                                  blocked); VO only where it goes wrong
``blocked``           wall-contact                                encoder
``slip``              wheel-slip, wall-contact                    encoder
``bump``              scan-plane-tilt, wheel-slip                 none (a bump may leave no trace)
``tilt``              scan-plane-tilt                             every VO solution
``laser_fault``       sensor-dropout, low-overlap, outliers       every VO solution
                      (``noise`` faults show as outliers)
``mover_in_view``     dynamic-obstacle, outliers                  none (robust rejection hides a mover)
``degenerate_view``   degenerate-geometry                         every VO solution
``odom_stall``        odometry-stall                              encoder (fields t_start, t_end, samples)
====================  ==========================================  =====================================

``laser_fault`` and ``degenerate_view`` are expected of the meta-data detector (and the fused result) only:
a clean dropout or a degenerate view leaves no error when the matcher falls back on the encoder's guess,
so the ground truth may rightly see nothing. Likewise a ``tilt`` whose scan plane saw the floor on fewer than
``MIN_TILT_FLOOR_BEAMS`` (90) beams (``detail["floor_beams"]``): the matcher rejects so few floor returns and
the tilt may leave no error; it is still expected of the meta-data detector, and ground-truth detections
there still count as true positives. An event of an expected kind counts towards a solution's recall only when it is *significant*: contacts
that last at least ``min_duration`` (0.5) s (a graze of a wall for one physics tick leaves no error),
slips over which the wheels slid at least 0.1 m (``detail["distance"]``), faults and tilts always. Matching tolerance: a detection matches an event when its window overlaps
``[t_start - before, t_end + after]`` (before = 0.5 s, after = 2 s: effects show up after their cause).
Precision counts the detections that match any logged event, and those of the ground-truth detector that
match none but carry a motion stressor (``fast-turn``, ``large-guess``) the truth's own motion confirms: the
solution's error departed from its baseline in a fast turn or a large step, which the log has no event for
(``stressor_explained`` counts them, so that a strict precision can be given too); detections whose cause is
``degenerate-geometry`` are not scored when the log has no ``degenerate_view`` events (the testbed then does
not say where the geometry is degenerate) and are reported as ``unscored``. Latency is the onset latency
``max(0, detection.t_start - event.t_start)`` of the first matching detection (``latency_mean_s``,
``latency_median_s``, ``latencies_s``; the tolerances are ``tolerance.before_s``, ``after_s``,
``min_duration_s``: every field of the score names its unit). Cause accuracy is the share of
the expected events found whose matching detections include one naming an accepted cause (accepted for
the event or for a logged event overlapping it: a scan plane tilted onto the floor also makes the view
degenerate, and naming the tilt is right)
(``cause_accuracy_detections``: the share of all detections matching a logged event that name a cause
accepted for it; long ``mover_in_view`` events make that one pessimistic).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from navscope.dataset import Event
from navscope.singularity.records import Singularity
from navscope.trajectory import relative

__all__ = [
    "ACCEPT",
    "expected_solutions",
    "score_events",
    "score_against_reference",
    "chance_true",
    "BEFORE",
    "AFTER",
    "CHANCE_DRAWS",
    "CHANCE_SEED",
    "CHANCE_TEXT",
]

BEFORE = 0.5
AFTER = 2.0
CHANCE_DRAWS = 200
CHANCE_SEED = 21
CHANCE_TEXT = (
    "chance: the precision of the same detections (same durations) placed at random over the log "
    f"({CHANCE_DRAWS} draws, fixed seed); a precision means something only against it"
)


def _overlap_any(a0: np.ndarray, a1: np.ndarray, s0: np.ndarray, s1: np.ndarray, before: float, after: float):
    """For windows [a0, a1]: whether each overlaps some span [s0, s1] within the tolerances."""
    if not len(s0) or not len(a0):
        return np.zeros(len(a0), bool)
    return np.any((a0[:, None] <= s1[None, :] + after) & (a1[:, None] >= s0[None, :] - before), axis=1)


def chance_true(
    durations: np.ndarray,
    s0: np.ndarray,
    s1: np.ndarray,
    t_range: tuple[float, float],
    before: float = BEFORE,
    after: float = AFTER,
    rng: np.random.Generator | None = None,
    draws: int = CHANCE_DRAWS,
) -> float:
    """The expected number of true detections when windows of the given ``durations`` are placed uniformly at
    random over ``t_range`` and matched to the spans ``[s0, s1]`` like the real ones (``draws`` draws)."""
    dur = np.maximum(np.asarray(durations, dtype=float), 0.0)
    if not dur.size or not len(s0):
        return 0.0
    rng = rng if rng is not None else np.random.default_rng(CHANCE_SEED)
    lo, hi = float(t_range[0]), float(t_range[1])
    s0 = np.asarray(s0, dtype=float)
    s1 = np.asarray(s1, dtype=float)
    tps = 0.0
    for _ in range(draws):
        a0 = rng.uniform(lo, np.maximum(hi - dur, lo))
        tps += float(_overlap_any(a0, a0 + dur, s0, s1, before, after).sum())
    return tps / draws


MIN_DURATION = 0.5
MIN_SLIP_DISTANCE = 0.1

ACCEPT = {
    "contact": {"wall-contact", "wheel-slip"},
    "blocked": {"wall-contact"},
    "slip": {"wheel-slip", "wall-contact"},
    "bump": {"scan-plane-tilt", "wheel-slip"},
    "tilt": {"scan-plane-tilt"},
    "laser_fault": {"sensor-dropout", "low-overlap", "outliers"},
    "mover_in_view": {"dynamic-obstacle", "outliers"},
    "degenerate_view": {"degenerate-geometry"},
    "odom_stall": {"odometry-stall"},
}


# event kinds that only the meta-data detector is expected to find: a clean dropout or a degenerate view
# leaves no error when the matcher falls back on the encoder's guess, so the ground truth may see nothing
META_ONLY = {"laser_fault", "degenerate_view"}
# a tilt is expected of the ground-truth detector only when the tilted scan plane saw the floor on at least
# this many beams (half of a 181-beam scan): with fewer, the matcher rejects the floor returns as outliers and
# the tilt may leave no error (a 1.5-2 cm sill under a laser 0.38 m above the floor, in an aisle)
MIN_TILT_FLOOR_BEAMS = 90


def expected_solutions(
    ev: Event, solutions: Iterable[str], min_duration: float = MIN_DURATION, detector: str = "fused"
) -> list[str]:
    sols = list(solutions)
    if detector == "ground-truth" and ev.kind in META_ONLY:
        return []
    if detector == "ground-truth" and ev.kind == "tilt":
        fb = ev.detail.get("floor_beams")
        if fb is not None and int(fb) < MIN_TILT_FLOOR_BEAMS:
            return []
    vo = [s for s in sols if s.startswith("vo-")]
    dur = ev.t_end - ev.t_start
    if ev.kind in ("contact", "blocked"):
        return ["encoder"] if "encoder" in sols and dur >= min_duration else []
    if ev.kind == "odom_stall":
        return ["encoder"] if "encoder" in sols else []
    if ev.kind == "slip":
        dist = ev.detail.get("distance")
        big = (float(dist) >= MIN_SLIP_DISTANCE) if dist is not None else dur >= min_duration
        return ["encoder"] if "encoder" in sols and big else []
    if ev.kind in ("tilt", "laser_fault", "degenerate_view"):
        return vo
    return []


def _matches(d: Singularity, e: Event, before: float, after: float) -> bool:
    return d.t_start_s <= e.t_end + after and d.t_end_s >= e.t_start - before


def _event_log_header(events: list[Event], before: float, after: float, min_duration: float) -> dict[str, Any]:
    kinds = sorted({e.kind for e in events})
    return {
        "reference": "event log",
        "reference_headline": (
            f"reference: the testbed's event log ({len(events)} event{'' if len(events) == 1 else 's'}"
            + (f": {', '.join(kinds)}" if kinds else "")
            + ")"
        ),
        "abnormal": (
            "an event of a kind the solution is expected to show (contacts >= "
            f"{min_duration:g} s, slips >= {MIN_SLIP_DISTANCE:g} m, tilts, laser faults and degenerate views for VO) "
            "counts towards its recall; a detection is true when it overlaps any logged event (ground-truth "
            "detections also when the truth's own motion has a fast turn or a large step)"
        ),
        "chance": CHANCE_TEXT,
        "tolerance": {"before_s": before, "after_s": after, "min_duration_s": min_duration},
        "n_events": len(events),
        "detectors": {},
    }


def _true_detections(
    scored: list[Singularity], events: list[Event], before: float, after: float, truth
) -> tuple[int, int, int, int]:
    """(true detections, those naming an accepted cause, those matching a logged event, those the truth's own
    motion explains): a detection is true when it overlaps a logged event, or, for the ground-truth
    detector, when the truth's own motion has a fast turn or a large step there."""
    tp = cause_ok = n_matched = stressed = 0
    for d in scored:
        m = [e for e in events if _matches(d, e, before, after)]
        if m:
            tp += 1
            n_matched += 1
            if any(d.cause in ACCEPT.get(e.kind, set()) for e in m):
                cause_ok += 1
        elif (
            "ground-truth" in d.detectors
            and truth is not None
            and set(d.stressors) & MOTION_STRESSORS
            and _motion_stress(truth, d)
        ):
            tp += 1  # the error departed in a fast turn or a large step: the truth's own motion is the event
            stressed += 1
    return tp, cause_ok, n_matched, stressed


def _found_events(
    dets: list[Singularity], expected: list[Event], events: list[Event], before: float, after: float
) -> tuple[int, list[float], int]:
    """(expected events found, their latencies, those found with an accepted cause)."""
    hit = named = 0
    lat: list[float] = []
    for e in expected:
        found = [d for d in dets if _matches(d, e, before, after)]
        if found:
            hit += 1
            lat.append(max(0.0, min(d.t_start_s for d in found) - e.t_start))
            ok = set(ACCEPT.get(e.kind, set()))
            for o in events:  # a compound situation: the view degenerates because the plane tilts
                if o is not e and o.t_start <= e.t_end and o.t_end >= e.t_start:
                    ok |= ACCEPT.get(o.kind, set())
            if any(d.cause in ok for d in found):
                named += 1
    return hit, lat, named


def score_events(
    detections: list[Singularity],
    events: list[Event],
    solutions: Iterable[str],
    before: float = BEFORE,
    after: float = AFTER,
    min_duration: float = MIN_DURATION,
    truth=None,
    t_range: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """Precision (beside its chance level over ``t_range``, the log's time span: by default that of the events
    and detections), recall, latency and cause accuracy per detector and solution, and pooled per detector.
    Precision is None (no meaning) when the log has no event at all."""
    sols = [s for s in solutions if s != "ground-truth"]
    has_degen = any(e.kind == "degenerate_view" for e in events)
    ev0 = np.array([e.t_start for e in events], dtype=float)
    ev1 = np.array([e.t_end for e in events], dtype=float)
    if t_range is None:
        ts = [float(x) for x in ev0] + [float(x) for x in ev1]
        ts += [float(d.t_start_s) for d in detections] + [float(d.t_end_s) for d in detections]
        t_range = (min(ts), max(ts)) if ts else (0.0, 0.0)
    rng = np.random.default_rng(CHANCE_SEED)
    out = _event_log_header(events, before, after, min_duration)
    for det in ("ground-truth", "meta-data", "fused"):
        per: dict[str, Any] = {}
        pool: dict[str, Any] = {
            "tp_det": 0,
            "n_det": 0,
            "unscored": 0,
            "hit": 0,
            "n_exp": 0,
            "lat": [],
            "cause_ok": 0,
            "n_matched": 0,
            "named": 0,
            "chance_tp": 0.0,
        }
        for sol in sols:
            D = [d for d in detections if d.solution == sol and (det == "fused" or det in d.detectors)]
            scored = [d for d in D if has_degen or d.cause != "degenerate-geometry"]
            unscored = len(D) - len(scored)
            dur = np.array([float(d.t_end_s) - float(d.t_start_s) for d in scored])
            chance_tp = chance_true(dur, ev0, ev1, t_range, before, after, rng) if events else 0.0
            tp, cause_ok, n_matched, stressed = _true_detections(scored, events, before, after, truth)
            exp = [e for e in events if sol in expected_solutions(e, sols, min_duration, det)]
            hit, lat, named = _found_events(D, exp, events, before, after)
            per[sol] = _summary(tp, len(scored), unscored, hit, len(exp), lat, cause_ok, n_matched, named)
            per[sol]["stressor_explained"] = stressed
            per[sol]["chance_precision"] = (chance_tp / len(scored)) if scored and events else None
            if not events:
                per[sol]["precision"] = None  # nothing logged: no detection can be judged
            pool["chance_tp"] += chance_tp
            for k, v in (
                ("tp_det", tp),
                ("n_det", len(scored)),
                ("unscored", unscored),
                ("hit", hit),
                ("n_exp", len(exp)),
                ("cause_ok", cause_ok),
                ("n_matched", n_matched),
                ("named", named),
                ("stressed", stressed),
            ):
                pool[k] = pool.get(k, 0) + v
            pool["lat"].extend(lat)
        overall = _summary(
            pool["tp_det"],
            pool["n_det"],
            pool["unscored"],
            pool["hit"],
            pool["n_exp"],
            pool["lat"],
            pool["cause_ok"],
            pool["n_matched"],
            pool["named"],
        )
        overall["stressor_explained"] = pool.get("stressed", 0)
        overall["chance_precision"] = (pool["chance_tp"] / pool["n_det"]) if pool["n_det"] and events else None
        if not events:
            overall["precision"] = None
        out["detectors"][det] = {"solutions": per, "overall": overall}
    return out


MOTION_STRESSORS = {"fast-turn", "large-guess"}


def _motion_stress(
    truth, d: Singularity, large_t: float = 0.15, large_r: float = 0.1, fast_turn: float = 0.5, step: float = 0.1
) -> bool:
    """Whether the true motion over the detection's window has a step above ``large_t`` / ``large_r`` or turns
    faster than ``fast_turn`` rad/s (the motion stressors, confirmed by the truth itself)."""
    t = np.arange(d.t_start_s, d.t_end_s + 1e-9, step)
    if t.size < 2:
        t = np.array([d.t_start_s, d.t_start_s + step])
    p = truth.interpolate(t)
    inc = relative(p[:-1], p[1:])
    return bool(
        np.any(np.hypot(inc[:, 0], inc[:, 1]) >= large_t)
        or np.any(np.abs(inc[:, 2]) >= large_r)
        or np.any(np.abs(inc[:, 2]) / step >= fast_turn)
    )


def _summary(tp, n_det, unscored, hit, n_exp, lat, cause_ok, n_matched, named=0) -> dict[str, Any]:
    return {
        "detections": int(n_det),
        "true_positives": int(tp),
        "unscored": int(unscored),
        "precision": (tp / n_det) if n_det else None,
        "expected_events": int(n_exp),
        "found": int(hit),
        "recall": (hit / n_exp) if n_exp else None,
        "latency_mean_s": float(np.mean(lat)) if lat else None,
        "latency_median_s": float(np.median(lat)) if lat else None,
        # of the expected events found: the share whose detection names an accepted cause
        "cause_accuracy": (named / hit) if hit else None,
        "named": int(named),
        # of the detections that match some logged event: the share naming an accepted cause for it
        "cause_accuracy_detections": (cause_ok / n_matched) if n_matched else None,
        # raw counts for pooling across runs
        "cause_correct": int(cause_ok),
        "matched": int(n_matched),
        "latencies_s": [round(float(x), 4) for x in lat],
    }


def score_against_reference(
    detections: list[Singularity],
    solutions: Iterable[str],
    reference: str = "relations",
    detector: str = "meta-data",
    before: float = BEFORE,
    after: float = AFTER,
    t_range: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """Precision (beside its chance level over ``t_range``, by default the span of the detections) and recall
    of ``detector`` against the singular spans of a reference detector (``relations``: each local relation's
    error judged against the solution's own distribution, see :mod:`navscope.singularity.gt`), per solution
    and pooled, in the form of :func:`score_events`.

    The spans are the windows of the (fused) singularities the reference detector is part of; a detection
    is true when its window overlaps a span of the same solution (``before``/``after`` tolerance as for the
    event log); a span is found when a detection overlaps it. A singularity both detectors agree on counts
    on both sides. Figures without meaning are None: precision and chance of a solution without spans, recall
    without spans, cause accuracy always (the relations name no causes)."""
    sols = [s for s in solutions if s != "ground-truth"]
    if t_range is None:
        ts = [float(d.t_start_s) for d in detections] + [float(d.t_end_s) for d in detections]
        t_range = (min(ts), max(ts)) if ts else (0.0, 0.0)
    rng = np.random.default_rng(CHANCE_SEED)
    per: dict[str, Any] = {}
    pool = dict(tp=0, n=0, hit=0, exp=0, chance_tp=0.0)
    lat_all: list[float] = []
    for sol in sols:
        spans = [d for d in detections if d.solution == sol and reference in d.detectors]
        dets = [d for d in detections if d.solution == sol and detector in d.detectors]

        def ov(d: Singularity, r: Singularity) -> bool:
            return d.t_start_s <= r.t_end_s + after and d.t_end_s >= r.t_start_s - before

        tp = sum(1 for d in dets if any(ov(d, r) for r in spans))
        lat = []
        hit = 0
        for r in spans:
            m = [d for d in dets if ov(d, r)]
            if m:
                hit += 1
                lat.append(max(0.0, min(d.t_start_s for d in m) - r.t_start_s))
        s0 = np.array([float(r.t_start_s) for r in spans])
        s1 = np.array([float(r.t_end_s) for r in spans])
        dur = np.array([float(d.t_end_s) - float(d.t_start_s) for d in dets])
        ctp = chance_true(dur, s0, s1, t_range, before, after, rng)
        per[sol] = _summary(tp, len(dets), 0, hit, len(spans), lat, 0, 0)
        per[sol]["precision"] = (tp / len(dets)) if dets and spans else None
        per[sol]["chance_precision"] = (ctp / len(dets)) if dets and spans else None
        per[sol]["cause_accuracy"] = per[sol]["cause_accuracy_detections"] = None
        pool["tp"] += tp
        pool["n"] += len(dets)
        pool["hit"] += hit
        pool["exp"] += len(spans)
        pool["chance_tp"] += ctp
        lat_all.extend(lat)
    overall = _summary(pool["tp"], pool["n"], 0, pool["hit"], pool["exp"], lat_all, 0, 0)
    overall["precision"] = (pool["tp"] / pool["n"]) if pool["n"] and pool["exp"] else None
    overall["chance_precision"] = (pool["chance_tp"] / pool["n"]) if pool["n"] and pool["exp"] else None
    overall["cause_accuracy"] = overall["cause_accuracy_detections"] = None
    return {
        "reference": reference,
        "reference_headline": (
            f"reference: the {reference}' singular spans (local relations of <= 10 s, each relation's error judged "
            "against the solution's own distribution; their own noise is 1-2 cm, `navscope reference RUN` builds "
            "a finer one from the scans)"
        ),
        "abnormal": f"a window where the {reference} detector finds the solution singular",
        "chance": CHANCE_TEXT,
        "tolerance": {"before_s": before, "after_s": after},
        "detectors": {detector: {"solutions": per, "overall": overall}},
    }
