"""What an incident cost each solution: the error it added against the run's reference.

The first screen names, for each solution, the incident that cost it most. The cost of an incident to a
solution is read from a *source of per-stamp errors* over the solution's own window of that incident (padded
by :data:`PAD_S` on each side, so that an error that jumps on the window's first or last step is seen whole):

* :class:`ErrorSeries`: the solution's error series against the reference (``errors/<solution>.parquet``,
  read through ``RunDir.errors``: against the ground truth in a simulated run, and against
  any other reference whose error series the evaluation writes there). The cost is the change of the
  position error over the window (signed, metres) and of the heading error (signed, wrapped, degrees).
* :class:`PairErrors`: per-pair errors against a per-pair reference (a table with a ``scored`` column): the
  sum of the scored pairs' errors across the window;
* :class:`RelationErrors`: on a real log, the relations file the run was evaluated with
  (``evaluation.json["relations_file"]``), matched as the evaluation matched it: the local relations
  (spanning at most ``local_span_s``, 10 s) that overlap the window, and the cost is the largest
  translational error among them (metres, unsigned) with that relation's rotational error (degrees).

A further reference plugs in as another :class:`CostSource` (anything with ``kind``, ``how`` and
``added(t_start, t_end)``), handed to :func:`cost_sources` in ``extra`` ahead of the built-in ones.

Incidents are ranked by :func:`cost_key`: the magnitude of the position error added, then of the heading
error added; an incident without a cost (outside every source's span) ranks below every incident with one,
and among themselves by severity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from navscope.errors import InputError
from navscope.evaluate import metrics
from navscope.io.relations import read_relations
from navscope.rundir import RunDir
from navscope.trajectory import Trajectory

__all__ = [
    "PAD_S",
    "Cost",
    "CostSource",
    "ErrorSeries",
    "RelationErrors",
    "PairErrors",
    "series_source",
    "cost_sources",
    "cost_key",
]

#: seconds added on each side of a window before the error is read at its ends
PAD_S = 0.5


@dataclass(frozen=True)
class Cost:
    """The error an incident added to one solution: ``pos_m`` (metres) and ``heading_deg`` (degrees), signed
    for an error series (the change of the error over the window), unsigned for relations (the error of the
    relation) and per-pair errors (their sum); ``kind`` names the reference ("ground truth", "relations",
    ...), ``how`` says how it was read, ``label`` is the words the page puts before the numbers."""

    pos_m: float
    heading_deg: float
    kind: str
    how: str
    label: str = "added"
    signed: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {
            "pos_m": self.pos_m,
            "heading_deg": self.heading_deg,
            "kind": self.kind,
            "how": self.how,
            "label": self.label,
            "signed": self.signed,
        }


class CostSource(Protocol):
    kind: str
    how: str

    def added(self, t_start: float, t_end: float) -> Cost | None:
        """The error added over [t_start, t_end] (data stamps, s), or None outside the source's span."""
        ...


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


class ErrorSeries:
    """Per-stamp errors of one solution (``t`` data stamps, ``err_pos_m``, ``err_heading_deg``)."""

    how = "change of the error over the window"

    def __init__(self, t: Any, err_pos_m: Any, err_heading_deg: Any, kind: str = "ground truth") -> None:
        t = np.asarray(t, dtype=float).reshape(-1)
        pos = np.asarray(err_pos_m, dtype=float).reshape(-1)
        head = np.asarray(err_heading_deg, dtype=float).reshape(-1)
        ok = np.isfinite(t) & np.isfinite(pos) & np.isfinite(head)
        order = np.argsort(t[ok], kind="stable")
        self.t, self.pos, self.head = t[ok][order], pos[ok][order], head[ok][order]
        self.kind = kind

    def added(self, t_start: float, t_end: float) -> Cost | None:
        if self.t.size < 2 or t_end < self.t[0] or t_start > self.t[-1]:
            return None
        a = max(t_start - PAD_S, float(self.t[0]))
        b = min(t_end + PAD_S, float(self.t[-1]))
        pos = float(np.interp(b, self.t, self.pos) - np.interp(a, self.t, self.pos))
        # the heading error is wrapped: unwrap it before reading it at the two ends
        head = np.degrees(np.unwrap(np.radians(self.head)))
        dh = _wrap_deg(float(np.interp(b, self.t, head) - np.interp(a, self.t, head)))
        return Cost(pos, dh, self.kind, self.how)


class RelationErrors:
    """The errors of the local relations of one solution (``t1``, ``t2`` data stamps, ``trans_m``,
    ``rot_deg``; unmatched relations left out)."""

    how = "largest error of the local relations across the window"
    kind = "relations"

    def __init__(self, t1: Any, t2: Any, trans_m: Any, rot_deg: Any) -> None:
        t1 = np.asarray(t1, dtype=float).reshape(-1)
        t2 = np.asarray(t2, dtype=float).reshape(-1)
        tr = np.asarray(trans_m, dtype=float).reshape(-1)
        rot = np.asarray(rot_deg, dtype=float).reshape(-1)
        ok = np.isfinite(t1) & np.isfinite(t2) & np.isfinite(tr) & np.isfinite(rot)
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        self.t1, self.t2, self.trans, self.rot = lo[ok], hi[ok], tr[ok], rot[ok]

    def added(self, t_start: float, t_end: float) -> Cost | None:
        hit = np.flatnonzero((self.t1 <= t_end + PAD_S) & (self.t2 >= t_start - PAD_S))
        if not hit.size:
            return None
        j = hit[int(np.argmax(self.trans[hit]))]
        return Cost(float(self.trans[j]), float(self.rot[j]), self.kind, self.how, "relation error up to", False)


class PairErrors:
    """Per-pair errors of one solution: one row per scan pair at the later scan's stamp, the error of the
    pair's relative motion against a per-pair reference (``t``, ``err_pos_m``, ``err_heading_deg``, and
    ``scored``: whether the pair counts). What a window cost is the sum of its scored pairs' errors: the
    translational magnitudes (an upper bound of the drift the window added) and the signed heading errors."""

    how = "sum of the per-pair errors across the window"

    def __init__(
        self, t: Any, err_pos_m: Any, err_heading_deg: Any, scored: Any = None, kind: str = "reference"
    ) -> None:
        t = np.asarray(t, dtype=float).reshape(-1)
        pos = np.asarray(err_pos_m, dtype=float).reshape(-1)
        head = np.asarray(err_heading_deg, dtype=float).reshape(-1)
        ok = np.isfinite(t) & np.isfinite(pos) & np.isfinite(head)
        if scored is not None:
            ok &= np.asarray(scored, dtype=bool).reshape(-1)
        self.t, self.pos, self.head = t[ok], pos[ok], head[ok]
        self.kind = kind

    def added(self, t_start: float, t_end: float) -> Cost | None:
        m = (self.t >= t_start - PAD_S) & (self.t <= t_end + PAD_S)
        if not m.any():
            return None
        return Cost(
            float(np.sum(np.abs(self.pos[m]))), float(np.sum(self.head[m])), self.kind, self.how, "pair errors", False
        )


def _relation_sources(
    trajectories: dict[str, Trajectory], evaluation: dict[str, Any], names: list[str]
) -> dict[str, RelationErrors]:
    """One :class:`RelationErrors` per solution from the relations file the run was evaluated with (none when
    the file is gone or unreadable: the page then ranks by severity)."""
    path = evaluation.get("relations_file")
    if not isinstance(path, str) or not Path(path).is_file():
        return {}
    try:
        rels = read_relations(Path(path))
    except (InputError, OSError, ValueError):
        return {}
    tol = evaluation.get("relations_tolerance_s")
    tol = float(tol) if isinstance(tol, (int, float)) and math.isfinite(tol) else 1e-3
    match = (
        evaluation.get("relations_match") if evaluation.get("relations_match") in ("stamp", "interpolate") else "stamp"
    )
    raw = evaluation.get("solutions")
    per: dict[str, Any] = raw if isinstance(raw, dict) else {}
    out: dict[str, RelationErrors] = {}
    for name in names:
        tr = trajectories.get(name)
        if tr is None or not len(tr):
            continue
        m = per.get(name)
        r = m.get("relations") if isinstance(m, dict) else None
        span = r.get("local_span_s") if isinstance(r, dict) else None
        span = float(span) if isinstance(span, (int, float)) and math.isfinite(span) else 10.0
        e = metrics.relations_errors(tr, rels.t1, rels.t2, rels.rel, tol=tol, match=str(match))
        local = e["matched"] & (np.abs(e["span"]) <= span)
        t1, t2 = np.asarray(rels.t1, dtype=float), np.asarray(rels.t2, dtype=float)
        out[name] = RelationErrors(t1[local], t2[local], e["trans"][local], np.degrees(e["rot"][local]))
    return out


def cost_sources(
    run_dir: str | Path | RunDir,
    evaluation: dict[str, Any] | None,
    trajectories: dict[str, Trajectory],
    names: list[str],
    extra: dict[str, CostSource] | None = None,
) -> dict[str, CostSource]:
    """The source of per-stamp errors of each solution of ``names``: ``extra[name]`` first, then its error
    series (``errors/<name>.parquet``), then the relations the run was evaluated with; a solution with none
    is left out (``run_dir``: a path or a :class:`navscope.rundir.RunDir`, whose error series are read once)."""
    out: dict[str, CostSource] = dict(extra or {})
    ref = str(evaluation.get("reference") or "ground-truth") if isinstance(evaluation, dict) else "ground-truth"
    kind = "ground truth" if ref == "ground-truth" else ref
    if isinstance(evaluation, dict):
        raw = evaluation.get("solutions")
        per: dict[str, Any] = raw if isinstance(raw, dict) else {}
        for name, e in RunDir.of(run_dir).errors.items():
            if name in names and name not in out and "err_pos_m" in e and "err_heading_deg" in e:
                out[name] = series_source(e, per.get(name), kind)
        missing = [n for n in names if n not in out]
        if missing and evaluation.get("relations_file"):
            out.update(_relation_sources(trajectories, evaluation, missing))
    return out


def series_source(table: dict[str, Any], entry: Any, kind: str) -> CostSource:
    """The source of one error table: per-pair errors (a table with a ``scored`` column, or an evaluation
    entry with ``pairs`` and no ATE: a per-pair reference built from the scans) or an accumulated error
    series (against the ground truth)."""
    per_pair = "scored" in table or (
        isinstance(entry, dict) and isinstance(entry.get("pairs"), dict) and not entry.get("ate_m")
    )
    if per_pair:
        kind = "reference built from the scans" if kind in ("ground truth", "ground-truth") else kind
        return PairErrors(table["t"], table["err_pos_m"], table["err_heading_deg"], table.get("scored"), kind=kind)
    return ErrorSeries(table["t"], table["err_pos_m"], table["err_heading_deg"], kind=kind)


def cost_key(cost: Cost | None, severity: float | None) -> tuple[float, float, float, float]:
    """The rank of an incident for one solution (larger = worse): whether it has a cost, the magnitude of the
    position error it added, of the heading error, then its severity."""
    sev = float(severity) if severity is not None and math.isfinite(severity) else 0.0
    if cost is None:
        return (0.0, 0.0, 0.0, sev)
    return (1.0, round(abs(cost.pos_m), 6), round(abs(cost.heading_deg), 4), sev)
