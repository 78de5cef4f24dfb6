"""Collect a run directory into the report's data and write RUN/report.html.

``collect_report_data`` reads the run only through :class:`navscope.rundir.RunDir` (its run.json, scans,
trajectories, diagnostics, iterations, evaluation, error series, singularities and figures) and builds the page's data
section by section: the basis (scans, trajectories on the scans' clock), the meta-data lanes, the error
series, the incidents and their windows, the testbed's events, the drill-downs, the incidents' places on the
map, the dataset, the first screen's summary.

Page weight is kept down where a person cannot see the difference: laser ranges are stored as centimetre
integers (the sensor's own quantisation), poses and series as float32, error series longer than a few thousand
samples are decimated keeping each bin's extreme value (spikes survive), and all of it is base64-packed typed
arrays inside one JSON block. The cumulative maps are drawn in the browser from the embedded scans, so they
cost no extra bytes.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math
import shlex
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from navscope.base.atomic import write_text
from navscope.base.jsonsafe import json_safe
from navscope.base.numbers import DECIMALS, SYMBOLS, segment_lengths_text, with_unit
from navscope.base.progress import Progress, checked_progress
from navscope.errors import InputError
from navscope.evaluate.cost import cost_sources
from navscope.icp.matching import REASONS as REASONS_OF_CORE
from navscope.report.drill import available_variants, drill_pair
from navscope.report.incidents import incidents_of, time_offset, why
from navscope.report.summary import DEGRADED_SHARE, LOST_SHARE, best_by_relations, summary_rows, verdict_rule
from navscope.rundir import (
    RunData,
    RunDir,
    load_run,
)
from navscope.trajectory import Trajectory, compose, relative
from navscope.viz.figures import make_figures
from navscope.viz.output import FigureOutput
from navscope.viz.palette import EVENT_COLOURS, LEVEL_COLOURS, colour_of
from navscope.viz.singularities import make_singularity_figures

# --------------------------------------------------------------------------------------------- constants
MAX_ERROR_SAMPLES = 2000  # per error series on the page (a plot is ~1000 px wide)
MAX_DRILLS = 200  # scan pairs with a drill-down (the most severe singularities first)
#: scans on the page: a longer run shows every s-th scan (and both scans of every drill-down's pair and each
#: incident's), its poses and meta-data lanes with them (a lane keeps each stride's extreme); the full data
#: stays in the run folder (an hour at 10 Hz, 36001 scans, was a 35 MB page opening in 9 s)
MAX_PAGE_SCANS = 6000
MAX_FIGURE_BYTES = 8_000_000  # total PNG bytes embedded; further figures are listed, not embedded
SERIES_COLUMNS = (  # meta-data lanes of the timeline: (column, label, log scale)
    ("n_valid", "valid correspondences", False),
    ("valid_ratio", "valid ratio", False),
    ("residual", "residual (m)", False),
    ("condition", "condition number", True),
    ("iterations", "iterations", False),
)
ERROR_COLUMNS = (  # columns of errors/<solution>.parquet shown: (column, label)
    ("err_pos_m", "position error (m)"),
    ("err_heading_deg", "heading error (°)"),
    ("err_lat_m", "lateral error (m)"),
    ("err_long_m", "longitudinal error (m)"),
)
# the codes of the packed per-pair termination reasons: 0 no match for that scan, then the core's reasons in
# their order, the last any name the core does not give (an older run); report.js reads this list from the data
REASONS = ["", *REASONS_OF_CORE, "other"]


# --------------------------------------------------------------------------------------------- helpers
def _pack(a, dtype: str = "f32") -> dict[str, Any]:
    """A numeric array as base64 of its little-endian bytes (decoded into a typed array by the page)."""
    np_dtype = {"f32": "<f4", "f64": "<f8", "u16": "<u2", "i16": "<i2", "i32": "<i4", "u8": "u1"}[dtype]
    arr = np.ascontiguousarray(np.asarray(a).astype(np_dtype))
    return {"dtype": dtype, "shape": list(arr.shape), "b64": base64.b64encode(arr.tobytes()).decode("ascii")}


def _decimate_extreme(t: np.ndarray, ys: dict[str, np.ndarray], n_max: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """At most ``n_max`` samples on a common time base: each bin of consecutive samples is stamped at its
    middle and keeps, per series, its value of largest magnitude, so spikes stay visible."""
    if t.size <= n_max:
        return t, ys
    edges = np.linspace(0, t.size, n_max + 1).astype(int)
    starts, ends = edges[:-1], edges[1:]
    tt = 0.5 * (t[starts] + t[ends - 1])
    out = {}
    for name, y in ys.items():
        mag = np.abs(np.nan_to_num(y, nan=-1.0))
        # index of the largest magnitude in each bin
        best = np.array([s + int(np.argmax(mag[s:e])) for s, e in zip(starts, ends)])
        out[name] = y[best]
    return tt, out


def _fmt_rate(t: np.ndarray) -> float | None:
    if t.size < 2:
        return None
    dt = np.median(np.diff(np.sort(t)))
    return float(1.0 / dt) if dt > 0 else None


def _world_walls(world_text: str | None, world_name: str | None) -> list[list[float]] | None:
    """Wall segments [x1, y1, x2, y2] from the world file the run recorded (or the testbed's built-in world of
    that name); None when neither is known or readable."""
    world: Any = None
    if isinstance(world_text, str) and world_text.strip():
        try:
            import yaml

            world = yaml.safe_load(world_text)
        except Exception:
            world = None
    if not isinstance(world, dict) and world_name:
        try:
            from navscope.sim import load_world

            world = load_world(world_name)
        except Exception:
            return None
    if world is None:
        return None
    walls = world.get("walls") if isinstance(world, dict) else getattr(world, "walls", None)
    segs: list[list[float]] = []
    try:
        for wall in walls or []:
            pts = getattr(wall, "points", wall)
            if isinstance(pts, dict):
                pts = pts.get("points") or pts.get("polyline") or []
            pts = np.asarray(pts, dtype=float).reshape(-1, 2)
            for a, b in zip(pts[:-1], pts[1:]):
                segs.append(
                    [round(float(a[0]), 3), round(float(a[1]), 3), round(float(b[0]), 3), round(float(b[1]), 3)]
                )
    except (TypeError, ValueError):
        return None
    return segs or None


# --------------------------------------------------------------------------------------------- sections
# the headline metrics, where evaluation.json has them: (path, label); lower is better except completeness
HEADLINE_METRICS = (
    ("ate_m.rmse", "ATE rmse (m)"),
    ("ate_heading_deg.rmse", "heading ATE rmse (°)"),
    ("final_error.pos_m", "final error (m)"),
    ("max_error.pos_m", "max error (m)"),
    ("rpe.seconds.trans_m.rmse", "RPE per s (m)"),
    ("rpe.seconds.rot_deg.rmse", "RPE per s (°)"),
    ("kitti.t_err_pct", "KITTI (%)"),
    ("kitti.r_err_deg_per_m", "KITTI (°/m)"),
    ("relations.local.trans_m.mean", "local relations (m)"),
    ("relations.local.rot_deg.mean", "local relations (°)"),
    ("relations.all.trans_m.mean", "all relations (m)"),
    ("relations.all.rot_deg.mean", "all relations (°)"),
    ("completeness", "completeness (%)"),
)
# counts and settings, not results: left out of the tables
_NOT_RESULTS = {
    "delta_frames",
    "delta_s",
    "delta_m",
    "n",
    "n_samples",
    "n_associated",
    "n_segments",
    "n_relations",
    "step",
    "step_s",
    "all_pairs",
    "unit",
    "length_m",
    "lengths_m",
    "path_length_m",
    "errors",
    "translation_m",
    "mode",
    "matched",
    "tolerance_s",
    "local_span_s",
    "match",
    "matched_fraction",
    "rotation_deg",
    "rotation_limit_deg",
}
_NOT_RESULT_GROUPS = {"alignment", "per_length"}


def _leaf(d: Any, path: str) -> float | None:
    v = d
    for part in path.split("."):
        v = v.get(part) if isinstance(v, dict) else None
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v)) else None


def _headline_label(path: str, label: str, evaluation: dict, per: list[dict]) -> str:
    """A headline column's label with the alignment its metric was computed after (one per named metric)
    and, for KITTI, the segment lengths actually used."""
    group = path.split(".")[0]
    if group in ("ate_m", "ate_heading_deg"):
        return label.replace(")", f", {evaluation.get('align') or 'se2'} aligned)")
    if group in ("final_error", "max_error"):
        return label.replace(")", ", first pose aligned)")
    if group == "kitti":
        k = next((m["kitti"] for m in per if isinstance(m.get("kitti"), dict) and m["kitti"].get("lengths_m")), None)
        if k is not None:
            return label.replace(")", f", {segment_lengths_text(k.get('lengths_m'), k.get('path_length_m'))})")
    return label


def _metrics_table(evaluation: dict | None, solutions: list[str]) -> dict[str, Any] | None:
    """The headline metrics table, and every numeric result of evaluation.json flattened (group.key)."""
    if not evaluation or not isinstance(evaluation.get("solutions"), dict):
        return None
    per = {k: (v if isinstance(v, dict) else {}) for k, v in evaluation["solutions"].items()}
    order = [s for s in solutions if s in per] + [s for s in per if s not in solutions]
    paths: list[str] = []
    seen: set[str] = set()

    def walk(prefix: str, d: Any) -> None:
        if isinstance(d, dict):
            for k, v in d.items():
                k = str(k)
                if k in _NOT_RESULT_GROUPS or (not isinstance(v, dict) and k in _NOT_RESULTS):
                    continue
                walk(f"{prefix}.{k}" if prefix else k, v)
        elif isinstance(d, (int, float)) and not isinstance(d, bool) and prefix not in seen:
            seen.add(prefix)
            paths.append(prefix)

    for s in order:
        walk("", per[s])
    group_order = ["ate_m", "ate_heading_deg", "final_error", "max_error", "rpe", "kitti", "relations"]
    first = {p: i for i, p in enumerate(paths)}
    paths = sorted(
        paths,
        key=lambda p: (
            group_order.index(p.split(".")[0]) if p.split(".")[0] in group_order else len(group_order),
            first[p],
        ),
    )
    headline = [
        (p, _headline_label(p, lab, evaluation, [per[s] for s in order]))
        for p, lab in HEADLINE_METRICS
        if any(_leaf(per[s], p) is not None for s in order)
    ]
    if len(headline) < 3:  # an evaluation of another layout: its first columns
        headline = [(p, p) for p in paths[:10]]

    def table(cols):
        return {
            "columns": [{"key": p, "label": lab, "higher_better": p.endswith("completeness")} for p, lab in cols],
            "rows": [{"solution": s, "values": [_leaf(per[s], p) for p, _ in cols]} for s in order],
        }

    notes = []
    for s in order:
        al: dict[str, Any] = per[s]["alignment"] if isinstance(per[s].get("alignment"), dict) else {}
        if al.get("note") and al["note"] not in notes:  # an alignment other than the one asked for, and why
            notes.append(al["note"])  # the reference's, the same for every solution: said once
        if al.get("exceeds_limit"):
            notes.append(
                f"{s}: the {al.get('mode', '')} alignment rotates the path by "
                f"{with_unit(abs(al.get('rotation_deg') or 0.0), 'deg')} (more than "
                f"{with_unit(al.get('rotation_limit_deg'), 'deg')}): the "
                "path's shape is lost, so its ATE and heading ATE measure a best fit of a wrong shape"
            )
    return {
        "reference": evaluation.get("reference"),
        "align": evaluation.get("align"),
        "notes": notes,
        "headline": table(headline),
        "all": table([(p, p) for p in paths]),
    }


def _figures(rd: RunDir) -> list[dict[str, Any]]:
    figs = []
    total = 0
    for p in sorted(rd.figures, key=lambda q: q.name):
        data = p.read_bytes()
        if p.suffix == ".png" and not data.startswith(b"\x89PNG"):
            raise InputError(f"{p}: not a PNG file")
        if p.suffix == ".svg" and b"<svg" not in data[:4096]:
            raise InputError(f"{p}: not an SVG file")
        entry: dict[str, Any] = {"name": p.stem, "file": f"figures/{p.name}", "bytes": len(data)}
        if total + len(data) <= MAX_FIGURE_BYTES:
            mime = "image/png" if p.suffix == ".png" else "image/svg+xml"
            entry["src"] = f"data:{mime};base64," + base64.b64encode(data).decode("ascii")
            total += len(data)
        figs.append(entry)
    return figs


def _poses_at(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """The trajectory at times t (float32, NaN outside its span or across long gaps)."""
    out = np.full((t.size, 3), np.nan)
    if len(traj) == 0:
        return out
    order = np.argsort(traj.t, kind="stable")
    tr = Trajectory(traj.t[order], traj.poses[order])
    p = tr.interpolate(t)
    dt = np.median(np.diff(tr.t)) if len(tr) > 1 else 0.0
    tol = max(1e-6, 1.5 * dt) if dt > 0 else 1e-6
    inside = (t >= tr.t[0] - tol) & (t <= tr.t[-1] + tol)
    # gaps (failed matches leave holes in a TUM file): no pose where the nearest stamp is far
    j = np.clip(np.searchsorted(tr.t, t), 1, len(tr) - 1) if len(tr) > 1 else np.zeros(t.size, dtype=int)
    if len(tr) > 1:
        near = np.minimum(np.abs(tr.t[j] - t), np.abs(tr.t[j - 1] - t))
        gap_tol = max(tol, 5.0 * dt)
        inside &= near <= gap_tol
    out[inside] = p[inside]
    return out


# --------------------------------------------------------------------------------------------- first screen
#: verdict bars on the ATE as a share of the path length (with ground truth): navscope.report.summary's
VERDICT_DEGRADED_SHARE = DEGRADED_SHARE
VERDICT_LOST_SHARE = LOST_SHARE


def _relations_coverage(evaluation: dict | None) -> dict[str, Any] | None:
    """How many relations matched a pose, per solution, and the lowest share."""
    if not isinstance(evaluation, dict) or not isinstance(evaluation.get("solutions"), dict):
        return None
    per = {}
    for name, m in evaluation["solutions"].items():
        r = (m or {}).get("relations") if isinstance(m, dict) else None
        if isinstance(r, dict) and r.get("n_relations"):
            per[name] = (int(r.get("matched") or 0), int(r["n_relations"]))
    if not per:
        return None
    lowest = min(per, key=lambda n: per[n][0] / per[n][1])
    matched, n = per[lowest]
    return {
        "matched": matched,
        "n": n,
        "share": matched / n,
        "solution": lowest,
        "tolerance_s": evaluation.get("relations_tolerance_s"),
        "match": evaluation.get("relations_match"),
    }


def relations_hint(coverage: dict[str, Any] | None) -> str | None:
    """A hint when fewer than 90 % of the relations matched a pose (the evaluation's clock or matching)."""
    if not coverage or coverage["share"] >= 0.9:
        return None
    tol = coverage.get("tolerance_s")
    within = f" within {tol:g} s" if isinstance(tol, (int, float)) else ""
    if coverage.get("match") == "interpolate":
        what = "try a larger --relations-tol (e.g. 0.05)"
    else:
        what = "try --relations-match interpolate (or a larger --relations-tol)"
    return (
        f"only {coverage['matched']} of {coverage['n']} relations ({100.0 * coverage['share']:.0f} %) matched a "
        f"pose{within}: the relations' stamps may not fall on scans; {what}"
    )


def _reference_of(evaluation: dict | None, has_gt: bool, incidents_reference: str | None) -> dict[str, Any]:
    """What the page judges the solutions against, in a sentence."""
    cov = _relations_coverage(evaluation)
    rel_file = evaluation.get("relations_file") if isinstance(evaluation, dict) else None
    scan_ref = evaluation.get("scan_reference") if isinstance(evaluation, dict) else None
    if isinstance(evaluation, dict) and evaluation.get("reference") == "file":
        kind = "file"
        text = (
            f"the trajectory file {Path(str(evaluation.get('reference_file'))).name} (evo's conventions: nearest "
            f"stamps within {evaluation.get('t_max_diff_s')} s, offset {evaluation.get('t_offset_s')} s)"
        )
    elif has_gt:
        kind, text = "ground truth", "ground truth (the simulator's true poses)"
    elif isinstance(scan_ref, dict) and scan_ref.get("headline"):
        # the per-pair reference built from the scans; the relations, when evaluated, stay a coarse check
        kind = "scans"
        text = str(scan_ref["headline"]).removeprefix("reference: ")
        if cov is not None:
            text += f"; relations {cov['matched']} of {cov['n']} matched, a coarse check"
    elif cov is not None or incidents_reference == "relations":
        kind = "relations"
        text = "relations (Kuemmerle et al.)" + (f" from {Path(str(rel_file)).name}" if rel_file else "")
        if cov is not None:
            text += f", {cov['matched']} of {cov['n']} matched ({100.0 * cov['share']:.0f} %)"
    else:
        kind, text = "none", "none: no ground truth and no relations; incidents come from the meta-data alone"
    rule_kind = "ground truth" if kind == "file" else kind
    motion = evaluation.get("reference_motion") if isinstance(evaluation, dict) else None
    if rule_kind == "ground truth" and isinstance(motion, dict) and motion.get("short") is True:
        rule_kind = "ground truth, short"
        text += f"; it barely moved ({motion.get('extent_m', 0.0):.2f} m spread): absolute errors"
    return {
        "kind": kind,
        "text": text,
        "coverage": cov,
        "hint": relations_hint(cov),
        "verdict_rule": verdict_rule(rule_kind),
    }


def _map_solution(names: list[str], evaluation: dict | None) -> str | None:
    """The solution whose poses frame the maps when there is no ground truth: the best by the local relations
    (:func:`navscope.report.summary.best_by_relations`, the first screen's best), else the first of the line-based VO variants, else the first solution."""
    best = best_by_relations(names, evaluation)
    if best is not None:
        return best
    for pref in ("vo-plicp-at", "vo-interp-at", "vo-interp-dist"):
        if pref in names:
            return pref
    return names[0] if names else None


def _path_length(p: np.ndarray | None) -> float | None:
    if p is None:
        return None
    xy = p[np.all(np.isfinite(p[:, :2]), axis=1), :2]
    if xy.shape[0] < 2:
        return None
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


# the unit a serialised event's detail key names (navscope.dataset.Event.to_dict), longest suffix first
_KEY_UNITS = (("_m_per_s", "m/s"), ("_deg", "deg"), ("_m", "m"), ("_s", "s"), ("_N", "N"))
_MAGNITUDE_UNITS = {"deg": "deg", "1": "", "unspecified": ""}


def _split_unit(key: str) -> tuple[str, str]:
    """A serialised field name as (label, unit): ``min_range_m`` -> ("min range", "m")."""
    for suffix, unit in _KEY_UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            return key[: -len(suffix)].replace("_", " "), unit
    return key.replace("_", " "), ""


def _with_unit(x: float, unit: str) -> str:
    """A value by the one rule of :mod:`navscope.base.numbers` (a whole count without a unit stays whole)."""
    if not unit and float(x).is_integer():
        return str(int(x))
    if unit == "s" and abs(x) < 1.0:  # a latency, a stall: 0.04 s would show as 0.0 s
        return with_unit(1000.0 * x, "ms")
    return with_unit(x, unit)


def event_sentence(e: dict[str, Any]) -> str:
    """A testbed event's detail as a readable sentence, from its serialised form
    (:meth:`navscope.dataset.Event.to_dict`, whose field names carry the units): units (angles in degrees),
    the fixed decimals of :mod:`navscope.base.numbers`, lists of names and scan ranges written out."""
    raw = e.get("detail")
    d: dict[str, Any] = dict(raw) if isinstance(raw, dict) else {}
    unit_raw = str(e.get("magnitude_unit", "") or "")
    unit = _MAGNITUDE_UNITS.get(unit_raw, unit_raw)
    parts = []
    mag = e.get("magnitude")
    if isinstance(mag, (int, float)) and not isinstance(mag, bool):
        parts.append("magnitude " + _with_unit(float(mag), unit))
    for k, v in d.items():
        key = str(k)
        label, u = _split_unit(key)
        if isinstance(v, bool):
            parts.append(f"{label}: {'yes' if v else 'no'}")
        elif isinstance(v, (int, float)):
            parts.append(f"{label} " + _with_unit(float(v), u))
        elif isinstance(v, dict) and v and all(isinstance(x, (int, float)) for x in v.values()):
            inner = ", ".join(
                f"{_split_unit(str(kk))[0]} " + _with_unit(float(x), _split_unit(str(kk))[1])
                for kk, x in list(v.items())[:4]
            )
            parts.append(f"{label} {inner}")
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v):
            parts.append(f"{label} {', '.join(v)}")
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) for x in v):
            if "direction" in key and len(v) >= 2:
                deg = round(math.degrees(math.atan2(float(v[1]), float(v[0])))) + 0  # + 0: never "-0"
                parts.append(f"{label} {deg}° in the world frame")
            elif key == "scans" and len(v) == 2:
                parts.append(f"scans {int(v[0])}–{int(v[1])}")
            else:
                parts.append(f"{label} " + ", ".join(_with_unit(float(x), "") for x in v[:4]))
        elif v is not None and not isinstance(v, (dict, list, tuple)):
            parts.append(f"{label} {v}")
    text = "; ".join(parts)
    return (text[:1].upper() + text[1:] + ".") if text else ""


# --------------------------------------------------------------------------------------------- main
@dataclass
class _Basis:
    """What every section of the page is built on: the run (through :mod:`navscope.rundir`), its clock (the
    scans; without scans, the densest trajectory) and each trajectory sampled on it."""

    rd: RunData
    solutions: list[str]
    trajs: dict[str, Trajectory]
    t_scan: np.ndarray
    t0: float
    t_end: float
    poses: dict[str, np.ndarray]
    ranges: np.ndarray
    angles: np.ndarray
    rmin: float
    rmax: float
    scans: dict[str, Any] | None  # the page's scans section (ranges packed as centimetres)

    @property
    def t_rel(self) -> np.ndarray:
        return self.t_scan - self.t0

    @property
    def has_gt(self) -> bool:
        return "ground-truth" in self.poses

    @property
    def mount(self) -> np.ndarray:
        return np.asarray(self.rd.laser_mount, dtype=float)


def _check_columns(
    path: Path, cols: dict[str, np.ndarray], required: tuple[str, ...], numeric: tuple[str, ...]
) -> None:
    """The columns a page section needs, in a table :func:`navscope.rundir.load_run` read (its wording)."""
    missing = [c for c in required if c not in cols]
    if missing:
        raise InputError(
            f"{path}: column(s) {', '.join(missing)} missing (columns: {', '.join(cols) or 'none'}); not a table "
            "navscope wrote, write it again"
        )
    for c in numeric:
        if c in cols and np.asarray(cols[c]).dtype.kind not in "biuf":
            raise InputError(f"{path}: column {c!r} holds {np.asarray(cols[c]).dtype}, not numbers; write it again")


def _scans_section(rd: RunData) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, dict[str, Any] | None]:
    """The scans (stamps, ranges, beam angles, range limits) and the page's packed copy of them."""
    path = rd.scans_path
    if rd.scans is None:
        if rd.run.get("t0_s") is not None:
            raise InputError(
                f"{path}: missing, but run.json says the run has scans (t0_s {rd.run.get('t0_s')}); "
                "write the run again with `navscope run`"
            )
        return np.zeros(0), np.zeros((0, 0)), np.zeros(0), 0.0, 0.0, None
    z = rd.scans
    try:
        t_scan = np.asarray(z["t"], dtype=float).reshape(-1)
        ranges = np.asarray(z["ranges"], dtype=float)
        amin, ainc = float(z["angle_min"]), float(z["angle_increment"])
        rmin, rmax = float(z["range_min"]), float(z["range_max"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{path}: not a scans archive with t, ranges, angle_min, angle_increment, range_min, range_max ({exc})"
        ) from None
    if ranges.ndim != 2 or ranges.shape[0] != t_scan.size:
        raise InputError(f"{path}: ranges of shape {ranges.shape} do not match {t_scan.size} stamps")
    angles = amin + ainc * np.arange(ranges.shape[1])
    cm = _ranges_cm(ranges, rmin, rmax)
    page = {
        "n": int(t_scan.size),
        "beams": int(ranges.shape[1]),
        "angle_min": amin,
        "angle_increment": ainc,
        "range_min": rmin,
        "range_max": rmax,
        "ranges_cm": _pack(cm, "u16"),
    }
    return t_scan, ranges, angles, rmin, rmax, page


def _ranges_cm(ranges: np.ndarray, rmin: float, rmax: float) -> np.ndarray:
    """The page's copy of the ranges: whole centimetres, 0 for a return outside the limits."""
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(ranges) & (ranges > rmin) & (ranges < rmax)
    return np.clip(
        np.where(valid, np.round(np.nan_to_num(ranges, posinf=0.0, neginf=0.0) * 100.0), 0), 0, 65535
    ).astype(np.uint16)


def _basis(run: RunDir) -> _Basis:
    """The run read through :class:`navscope.rundir.RunDir`, with the page's own checks: every listed
    solution has its trajectory, every VO solution its diagnostics, the scans are whole."""
    run_dir = run.path
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a directory (expected a run directory written by `navscope run`)")
    rd = load_run(run)
    t_scan, ranges, angles, rmin, rmax, scans = _scans_section(rd)
    listed = [str(s) for s in (rd.run.get("solutions") or [])]
    for name in listed:
        if name not in rd.trajectories:
            raise InputError(
                f"{rd.trajectory_path(name)}: missing, but run.json lists the solution {name!r}; "
                "write the run again with `navscope run`"
            )
    solutions = listed + sorted(n for n in rd.trajectories if n not in listed)
    trajs = {n: rd.file_order.get(n) or rd.trajectories[n] for n in solutions}
    t0_run = rd.run.get("t0_s")
    t0 = float(t0_run) if t0_run is not None else (float(t_scan[0]) if t_scan.size else 0.0)
    if not t_scan.size:
        if not trajs:
            raise InputError(f"{run_dir}: neither scans.npz nor any trajectories/*.tum to report on")
        t_scan = max(trajs.values(), key=len).t.copy()
    t_end = float(t_scan[-1]) if t_scan.size else t0
    poses = {name: _poses_at(tr, t_scan) for name, tr in trajs.items()}
    return _Basis(rd, solutions, trajs, t_scan, t0, t_end, poses, ranges, angles, rmin, rmax, scans)


def _vo_solutions(b: _Basis) -> set[str]:
    meta = b.rd.run.get("solution_meta")
    return {n for n, m in (meta if isinstance(meta, dict) else {}).items() if isinstance(m, dict) and "variant" in m}


def _meta_series(b: _Basis) -> tuple[dict[str, Any], dict[str, dict], dict[str, dict]]:
    """The timeline's meta-data lanes aligned with the scans (pair (k-1, k) at index k), and the diagnostics
    and per-iteration tables they come from."""
    vo = _vo_solutions(b)
    for name in sorted(vo & set(b.solutions)):
        if name not in b.rd.diagnostics:
            raise InputError(
                f"{b.rd.diagnostics_path(name)}: missing, but run.json lists the VO solution {name!r}; "
                "write the run again with `navscope run`"
            )
    lane_cols = tuple(c for c, _l, _g in SERIES_COLUMNS)
    names = [n for n in b.solutions if n in b.rd.diagnostics] + sorted(
        n for n in b.rd.diagnostics if n not in b.solutions
    )
    diagnostics: dict[str, dict] = {}
    iterations: dict[str, dict] = {}
    series: dict[str, Any] = {}
    for name in names:
        d = b.rd.diagnostics[name]
        is_vo = name in vo
        _check_columns(
            b.rd.diagnostics_path(name), d, ("t", *lane_cols, "reason") if is_vo else ("t",), ("t", *lane_cols)
        )
        diagnostics[name] = d
        ip = b.rd.iterations_path(name)
        if is_vo and name not in b.rd.iterations:
            raise InputError(
                f"{ip}: missing, but run.json (VO solution {name!r}) lists it; write the run again "
                "(`navscope run`, then `navscope evaluate`)"
            )
        if name in b.rd.iterations:
            iterations[name] = b.rd.iterations[name]
            _check_columns(ip, iterations[name], ("t",) if is_vo else (), ("t",))
        if b.t_scan.size:
            series[name] = _lanes(b.t_scan, d)
    return series, diagnostics, iterations


def _lanes(t_scan: np.ndarray, d: dict[str, np.ndarray]) -> dict[str, Any]:
    td = np.asarray(d["t"], dtype=float)
    k = np.clip(np.searchsorted(t_scan, td), 0, t_scan.size - 1)
    k = np.where((k > 0) & (np.abs(t_scan[k - 1] - td) < np.abs(t_scan[k] - td)), k - 1, k)
    lanes = {}
    for col, _label, _log in SERIES_COLUMNS:
        if col not in d:
            continue
        arr = np.full(t_scan.size, np.nan, dtype=float)
        try:
            arr[k] = np.asarray(d[col], dtype=float)
        except (TypeError, ValueError):
            continue
        lanes[col] = arr
    if "reason" in d:
        # the termination reason of each pair, as codes into REASONS (0 = no match for that scan)
        code = np.zeros(t_scan.size, dtype=np.uint8)
        code[k] = [REASONS.index(str(r)) if str(r) in REASONS else len(REASONS) - 1 for r in d["reason"]]
        lanes["reason"] = code
    return lanes


def page_index(n: int, must: list[int], n_max: int | None = None) -> np.ndarray:
    """The scans the page shows: all of ``n`` up to ``n_max`` (:data:`MAX_PAGE_SCANS`), else every s-th
    (s = ceil(n / n_max)), the last, and the indices ``must`` (the drill-downs' pairs, the incidents' peaks)."""
    n_max = MAX_PAGE_SCANS if n_max is None else n_max
    if n <= n_max:
        return np.arange(n)
    stride = -(-n // n_max)
    keep = np.concatenate([np.arange(0, n, stride), [n - 1], np.asarray(must, dtype=int)])
    return np.unique(keep[(keep >= 0) & (keep < n)])


def _bin_extreme(y: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Per kept index, the value of largest magnitude from it to the next kept one (a spike stays visible);
    NaN where the whole stretch is NaN. Reason codes (integers) keep the largest code: any failure shows."""
    if keep.size == y.size:
        return y
    if np.issubdtype(y.dtype, np.integer):
        return np.maximum.reduceat(y, keep)
    mag = np.where(np.isfinite(y), np.abs(y), -1.0)
    ends = np.append(keep[1:], y.size)
    best = np.array([s + int(np.argmax(mag[s:e])) for s, e in zip(keep, ends)])
    return y[best]


def _errors_section(b: _Basis) -> dict[str, Any]:
    """The error series (``RunDir.errors``) against time since the first scan, decimated."""
    errors: dict[str, Any] = {}
    for name, e in b.rd.errors.items():
        te = np.asarray(e["t"], dtype=float) - b.t0
        ys = {col: np.asarray(e[col], dtype=float) for col, _label in ERROR_COLUMNS}
        if te.size:
            order = np.argsort(te, kind="stable")
            tt, ys = _decimate_extreme(te[order], {c: y[order] for c, y in ys.items()}, MAX_ERROR_SAMPLES)
            errors[name] = {"t": _pack(tt, "f32"), "y": {c: _pack(y, "f32") for c, y in ys.items()}}
    return errors


def _singularity_windows(incidents: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The per-solution windows of every incident: the bands and marks of the error plots and the timeline."""
    sings = []
    for inc in incidents:
        for j, d in enumerate(inc["detail"]):
            if d.get("t_peak_rel") is None:
                continue
            sings.append(
                {
                    "id": f"{inc['id']}.{j + 1}",
                    "incident": inc["id"],
                    "solution": d["solution"],
                    "t_start": d["t_start_rel"],
                    "t_end": d["t_end_rel"],
                    "t_peak": d["t_peak_rel"],
                    "severity": d.get("severity"),
                    "level": d.get("level"),
                    "cause": d.get("cause"),
                }
            )
    return sings


def _page_incident(inc: dict[str, Any]) -> dict[str, Any]:
    """An incident as the page lists it (times since the first scan)."""
    worst = max(inc["detail"], key=lambda d: d.get("severity") or 0.0) if inc["detail"] else None
    return {
        "id": inc["id"],
        "t_start": inc["t_start_rel"],
        "t_end": inc["t_end_rel"],
        "t_peak": inc["t_peak_rel"],
        "x": inc["x_m"],
        "y": inc["y_m"],
        "cause": inc["cause"],
        "why": why(inc),
        "severity": inc["severity"],
        "level": inc["level"],
        "solutions": inc["solutions"],
        "detectors": inc["detectors"],
        "evidence": inc["evidence"],
        "stressors": inc["stressors"],
        "worst_solution": worst["solution"] if worst else None,
        "axis": inc["axis"],
        "per_solution": [
            {
                "solution": d["solution"],
                "t_start": d["t_start_rel"],
                "t_end": d["t_end_rel"],
                "severity": d.get("severity"),
                "level": d.get("level"),
                "cause": d.get("cause"),
                "indicators": d.get("indicators") or [],
                "detectors": d.get("detectors") or [],
            }
            for d in inc["detail"]
        ],
    }


def _testbed_events(b: _Basis) -> list[dict[str, Any]]:
    """The testbed's event log (read once by :func:`navscope.rundir.load_run`), times since the first scan, each
    detail as a sentence; pose and magnitude as in memory (metres, radians), the page converts them."""
    events = b.rd.events
    off = time_offset([e.t_start for e in events], b.t0, b.t_end)
    return [
        {
            "kind": e.kind,
            "t_start": float(e.t_start) - off,
            "t_end": float(e.t_end) - off,
            "pose": [float(v) for v in e.pose],
            "magnitude": float(e.magnitude),
            "sentence": event_sentence(e.to_dict()),
        }
        for e in events
    ]


def _drills(
    b: _Basis,
    page_incidents: list[dict[str, Any]],
    diagnostics: dict[str, dict],
    iterations: dict[str, dict],
    progress: Progress | None = None,
) -> tuple[dict[str, Any], str | None]:
    """Every variant re-run on the scan pair at the peak of each incident (the most severe first, at most
    ``MAX_DRILLS`` pairs); each incident gets its pair (``k``) and drill key. ``progress("drill-downs", done,
    total)`` counts the pairs re-run."""
    drills: dict[str, Any] = {}
    if b.scans is None or b.t_scan.size < 2 or not page_incidents:
        if progress:
            progress("drill-downs", 0, 0)
        return drills, None
    variants, match_fn = available_variants()
    cfg: dict[str, Any] = b.rd.run["config"] if isinstance(b.rd.run.get("config"), dict) else {}
    vo_params = cfg.get("vo_params") if isinstance(cfg.get("vo_params"), dict) else {}
    note = (
        None
        if match_fn is not None
        else "the scan-matching core is not available here: the drill-downs show the run's own per-iteration records"
    )
    t_rel = b.t_rel
    laser = {n: compose(p, b.mount) for n, p in b.poses.items()}
    shifted_it = {n: _shift_t(v, b.t0) for n, v in iterations.items()}
    shifted_d = {n: _shift_t(v, b.t0) for n, v in diagnostics.items()}
    ordered = sorted(page_incidents, key=lambda s: -(s["severity"] or 0.0))
    pair_of = [max(1, int(np.argmin(np.abs(t_rel - s["t_peak"])))) for s in ordered]
    total = min(MAX_DRILLS, len(set(pair_of)))
    if progress:
        progress("drill-downs", 0, total)
    for s, kk in zip(ordered, pair_of, strict=True):
        key = f"k{kk}"
        s["drill"], s["k"] = key, kk
        if key in drills:
            continue
        if len(drills) >= MAX_DRILLS:
            s["drill"] = None
            continue
        ref = None
        if b.has_gt and np.all(np.isfinite(laser["ground-truth"][[kk - 1, kk]])):
            ref = relative(laser["ground-truth"][kk - 1], laser["ground-truth"][kk])
        guess = _guess_for_pair(kk, b.t_scan, diagnostics, laser)
        drills[key] = drill_pair(
            kk,
            b.ranges,
            t_rel,
            b.angles,
            b.rmin,
            b.rmax,
            guess,
            ref,
            variants,
            match_fn,
            shifted_it,
            shifted_d,
            vo_params,
        )
        drills[key]["guess_source"] = guess_source_of(kk, b.t_scan, diagnostics, laser)
        if progress:
            progress("drill-downs", len(drills), total)
    return drills, note


def _place_incidents(b: _Basis, page_incidents: list[dict], sings: list[dict], evaluation: dict | None) -> str | None:
    """Give every incident and window its scan index, and place the incidents on the map's frame: ground
    truth, else the most accurate solution by the relations (else a VO one); without ground truth every
    incident is placed where that solution was at its peak, so that the markers sit on the map drawn (each
    solution's own pose may be metres away from it). Returns the map's solution."""
    for s in page_incidents + sings:
        if "k" not in s and b.t_scan.size:
            s["k"] = int(np.argmin(np.abs(b.t_rel - s["t_peak"])))
    ref_name = "ground-truth" if b.has_gt else _map_solution([n for n in b.solutions if n in b.poses], evaluation)
    for s in page_incidents:
        if (not b.has_gt or s["x"] is None or s["y"] is None) and ref_name in b.poses and "k" in s:
            p = b.poses[ref_name][s["k"]]
            if np.all(np.isfinite(p[:2])):
                s["x"], s["y"] = float(p[0]), float(p[1])
    return ref_name


def _dataset_section(b: _Basis) -> dict[str, Any]:
    """Where the data came from: source, format, world, streams with their rates, duration, timings."""
    run = b.rd.run
    streams = []
    if b.scans is not None:
        fov = math.degrees(b.angles[-1] - b.angles[0]) if b.angles.size else 0
        streams.append(
            {
                "name": "scans",
                "count": int(b.t_scan.size),
                "rate_hz": _fmt_rate(b.t_scan),
                "detail": f"{b.ranges.shape[1]} beams over {fov:.0f}°, range {b.rmin:g}–{b.rmax:g} m",
            }
        )
    stream_of = {"ground-truth": "ground truth", "encoder": "wheel encoders (odometry)", "ins": "INS"}
    for name, label in stream_of.items():
        if name in b.trajs:
            tr = b.trajs[name]
            detail = str(b.rd.trajectory_path(name).relative_to(b.rd.path))
            streams.append({"name": label, "count": len(tr), "rate_hz": _fmt_rate(tr.t), "detail": detail})
    for extra in run.get("streams") or []:  # richer stream list where the run records one
        if isinstance(extra, dict) and extra.get("name") not in {s["name"] for s in streams}:
            streams.append({k: extra.get(k) for k in ("name", "count", "rate_hz", "detail")})
    all_t = [a for a in [b.t_scan] + [tr.t for tr in b.trajs.values()] if a.size]
    return {
        "source": run.get("dataset"),
        "format": run.get("dataset_format"),
        "world_name": run.get("world_name"),
        "seed": run.get("seed"),
        "has_ground_truth": bool(run.get("has_ground_truth", b.has_gt)),
        "t0": b.t0,
        "duration": float(max(a.max() for a in all_t) - min(a.min() for a in all_t)),
        "streams": streams,
        "timings": run.get("timings_s") or {},
    }


def _summary_section(
    b: _Basis, evaluation: dict | None, incidents: list[dict], page_incidents: list[dict], map_solution: str | None
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The first screen: one line per solution, and what the page judges the solutions against."""
    sing_reference = None
    for inc in incidents:
        for d in inc["detail"]:
            sing_reference = sing_reference or d["reference"]
    reference = _reference_of(evaluation, b.has_gt, sing_reference)
    path_length = _path_length(b.poses.get("ground-truth"))
    sources = cost_sources(b.rd, evaluation, b.trajs, b.solutions)
    summary, best = summary_rows(b.solutions, evaluation, incidents, path_length, sources, b.t0)
    reference["path_length_m"] = path_length
    reference["map_solution"] = map_solution
    reference["best_solution"] = best
    reference["cost_kinds"] = sorted({s.kind for s in sources.values()})
    where = {i["id"]: (i["x"], i["y"]) for i in page_incidents}
    for row in summary:  # the worst incident where the map shows it
        if row["worst"] is not None and row["worst"]["id"] in where:
            row["worst"]["x"], row["worst"]["y"] = where[row["worst"]["id"]]
    return summary, reference


def _meta_section(b: _Basis) -> dict[str, Any]:
    run, run_dir = b.rd.run, b.rd.path
    return {
        "title": f"navscope report: {run.get('world_name') or Path(str(run.get('dataset') or run_dir)).name}",
        "run_dir": str(run_dir.resolve()),
        "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": run.get("versions") or {},
        "foxglove_export": "navscope export {0} --foxglove {0}.mcap".format(shlex.quote(str(run_dir.resolve()))),
    }


def collect_report_data(run_dir: str | Path | RunDir, progress: Progress | None = None) -> dict[str, Any]:
    """Everything the page shows, as one JSON-ready dict (large arrays base64-packed), built section by
    section from the run directory (a path or a :class:`navscope.rundir.RunDir`) as it reads it. ``progress(stage, done, total)`` is
    called for the stage ``drill-downs`` (one step per incident's scan pair re-run, ``done == total`` at the
    end, 0 of 0 when there is none)."""
    progress = checked_progress(progress, "collect_report_data")
    b = _basis(RunDir.of(run_dir))
    evaluation = b.rd.evaluation
    series, diagnostics, iterations = _meta_series(b)
    errors = _errors_section(b)
    sing_doc = b.rd.singularities
    incidents = incidents_of(sing_doc, t0=b.t0, t_end=b.t_end)
    sings = _singularity_windows(incidents)
    page_incidents = [_page_incident(inc) for inc in incidents]
    drills, drill_note = _drills(b, page_incidents, diagnostics, iterations, progress)
    map_solution = _place_incidents(b, page_incidents, sings, evaluation)
    summary, reference = _summary_section(b, evaluation, incidents, page_incidents, map_solution)
    names_all = set(b.solutions) | {x["solution"] for x in sings} | set(errors) | set(series)
    # a long run's page shows a stride of its scans: both scans of every drill-down, each incident's own
    must = [k for d in drills.values() for k in (int(d["k"]) - 1, int(d["k"]))]
    must += [int(s["k"]) for s in page_incidents + sings if s.get("k") is not None]
    keep = page_index(b.t_scan.size, must)
    stride = -(-b.t_scan.size // MAX_PAGE_SCANS)
    at = {int(k): i for i, k in enumerate(keep)}
    if keep.size < b.t_scan.size:
        for rec in [*drills.values(), *page_incidents, *sings]:
            if rec.get("k") is not None:
                rec["k"] = at[int(rec["k"])]
    scans_page = b.scans
    if scans_page is not None and keep.size < b.t_scan.size:
        scans_page = {
            **scans_page,
            "n": int(keep.size),
            "ranges_cm": _pack(_ranges_cm(b.ranges[keep], b.rmin, b.rmax), "u16"),
        }
    thinned = (
        {
            "n_scans": int(b.t_scan.size),
            "n_shown": int(keep.size),
            "stride": int(stride),
            "note": f"the page shows {keep.size} of the run's {b.t_scan.size} scans (every "
            f"{stride}th, and both scans of every drill-down); the timeline lanes "
            "keep each stride's extreme; the full data is in the run folder",
        }
        if keep.size < b.t_scan.size
        else None
    )
    data = {
        "meta": _meta_section(b),
        "dataset": _dataset_section(b),
        "laser_mount": [float(v) for v in b.mount],
        "solutions": b.solutions,
        "colours": {n: colour_of(n) for n in sorted(names_all)},
        "t": _pack(b.t_rel[keep], "f32"),
        "scans": scans_page,
        "thinned": thinned,
        "poses": {n: _pack(p[keep] if p.shape[0] == b.t_scan.size else p, "f32") for n, p in b.poses.items()},
        "series": {
            n: {c: _pack(_bin_extreme(y, keep), "u8" if c == "reason" else "f32") for c, y in lanes.items()}
            for n, lanes in series.items()
        },
        "reasons": REASONS,
        "series_columns": [{"key": c, "label": lab, "log": lg} for c, lab, lg in SERIES_COLUMNS],
        "error_columns": [{"key": c, "label": lab} for c, lab in ERROR_COLUMNS],
        "errors": errors,
        # accumulated against ground truth, or per scan pair against the reference built from the scans
        "errors_kind": evaluation.get("errors_kind") if isinstance(evaluation, dict) else None,
        "metrics": _metrics_table(evaluation, b.solutions),
        "singularities": sings,
        "incidents": page_incidents,
        "summary": summary,
        "reference": reference,
        "decimals": DECIMALS,
        "unit_symbols": SYMBOLS,
        "level_colours": LEVEL_COLOURS,
        "event_colours": EVENT_COLOURS,
        "singularity_score": dict(sing_doc.score) if sing_doc is not None and sing_doc.score is not None else None,
        "has_singularities_file": sing_doc is not None,
        "events": _testbed_events(b),
        "drills": drills,
        "drill_note": drill_note,
        "figures": _figures(b.rd),
        "walls": _world_walls(b.rd.run.get("world"), b.rd.run.get("world_name")),
        "model": _model_section(b.rd.path),
    }
    return json_safe(data)


def _model_section(run_dir: Path) -> dict[str, Any] | None:
    """RUN/model/comparison.json (``navscope compare-model ... --out RUN/model``) as the page shows it, or None."""
    p = RunDir.of(run_dir).model_dir / "comparison.json"
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(
            f"{p}: not a readable comparison ({exc}); write it again with `navscope compare-model`"
        ) from None
    if not isinstance(doc, dict) or doc.get("format_version") != 1 or not isinstance(doc.get("rows"), list):
        raise InputError(f"{p}: not a comparison of format_version 1; write it again with `navscope compare-model`")
    return {k: doc.get(k) for k in ("real", "simulated", "truth", "verdicts", "rows", "vo")}


def _shift_t(cols: dict[str, np.ndarray], t0: float) -> dict[str, np.ndarray]:
    out = dict(cols)
    for c in ("t", "t_prev"):
        if c in out:
            out[c] = np.asarray(out[c], dtype=float) - t0
    return out


def _guess_for_pair(k, t_scan, diagnostics, laser):
    """The run's initial guess for the pair (k-1, k): a VO solution's recorded guess, else the encoder's
    relative laser motion, else no motion."""
    for _name, d in diagnostics.items():
        if "t" in d and all(c in d for c in ("guess_dx", "guess_dy", "guess_dtheta")):
            row = np.flatnonzero(np.abs(np.asarray(d["t"], dtype=float) - t_scan[k]) < 1e-6)
            if row.size:
                g = np.array([d["guess_dx"][row[0]], d["guess_dy"][row[0]], d["guess_dtheta"][row[0]]], dtype=float)
                if np.all(np.isfinite(g)):
                    return g
    enc = laser.get("encoder")
    if enc is not None and np.all(np.isfinite(enc[[k - 1, k]])):
        return relative(enc[k - 1], enc[k])
    return np.zeros(3)


def guess_source_of(k, t_scan, diagnostics, laser) -> str:
    for d in diagnostics.values():
        has_guess = "t" in d and all(c in d for c in ("guess_dx", "guess_dy", "guess_dtheta"))
        if has_guess and np.any(np.abs(np.asarray(d["t"], dtype=float) - t_scan[k]) < 1e-6):
            return "the run's guess"
    enc = laser.get("encoder")
    if enc is not None and np.all(np.isfinite(enc[[k - 1, k]])):
        return "encoder increment"
    return "none (identity)"


def _asset(name: str) -> str:
    return resources.files("navscope.report").joinpath("assets").joinpath(name).read_text(encoding="utf-8")


def render_html(data: dict[str, Any]) -> str:
    """The page: template + CSS + JS + the data as an embedded JSON block."""
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    # <, > and & as JSON escapes: no text of the data ("</script>", "<!--<script>") can end the script
    # element early or open an HTML comment inside it; JSON.parse reads the same strings back
    payload = payload.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    page = _asset("report.html")
    parts = {
        "{{TITLE}}": html.escape(str(data["meta"]["title"])),
        "{{CSS}}": _asset("report.css"),
        "{{JS}}": _asset("report.js").replace("</script", "<\\/script"),
        "{{DATA}}": payload,
    }
    for k, v in parts.items():
        head, sep, tail = page.partition(k)
        if not sep:
            raise RuntimeError(f"report template lacks {k}")
        page = head + v + tail
    return page


def draw_figures(run_dir: str | Path | RunDir, output: FigureOutput | None = None) -> list[Path]:
    """Every figure of a run directory (a path or a :class:`navscope.rundir.RunDir`), as the demo draws them:
    RUN/figures/maps.png, errors.png, trajectories.png and, when the run has singularities.json, the singularity
    figures; ``output``: the formats and dpi (:mod:`navscope.viz.output`; PNG at 110 dpi by default)."""
    rd = RunDir.of(run_dir)
    paths = list(make_figures(rd, output))
    sing = rd.singularities
    if sing is not None:
        paths += list(make_singularity_figures(rd, result=sing, output=output))
    return paths


#: The stages ``build_report`` reports to its ``progress(stage, done, total)`` callback, in order.
REPORT_STAGES = ("figures", "drill-downs", "page")


def build_report(
    run_dir: str | Path | RunDir,
    figures: bool = True,
    progress: Progress | None = None,
    output: FigureOutput | None = None,
) -> Path:
    """Write RUN/report.html for a run directory (a path or a :class:`navscope.rundir.RunDir`, read through it)
    and return its path.

    ``figures=True`` (the default) first draws every figure of the run (:func:`draw_figures`), so that the page
    shows the same figures whether it comes from ``navscope demo`` or ``navscope report RUN``.
    ``progress(stage, done, total)`` (:mod:`navscope.base.progress`) is called for each of :data:`REPORT_STAGES`
    it goes through: ``figures`` (0 of 1, then 1 of 1), ``drill-downs`` (the incidents' scan pairs re-run, one
    step per pair) and ``page`` (0 of 1, then 1 of 1 once report.html is written). ``output``: the figures'
    formats and dpi (:class:`navscope.viz.output.FigureOutput`); the page embeds the PNGs, and an SVG where a
    figure has no PNG."""
    progress = checked_progress(progress, "build_report")
    rd = RunDir.of(run_dir)
    if figures:
        if not rd.path.is_dir():
            raise InputError(f"{rd.path}: not a directory (expected a run directory written by `navscope run`)")
        if progress:
            progress("figures", 0, 1)
        draw_figures(rd, output)
        if progress:
            progress("figures", 1, 1)
    data = collect_report_data(rd, progress=progress)
    if progress:
        progress("page", 0, 1)
    path = write_text(rd.report_path, render_html(data))
    if progress:
        progress("page", 1, 1)
    return path
