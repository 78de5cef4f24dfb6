"""Collect a run directory into the report's data and write RUN/report.html.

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
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from navscope.errors import InputError
from navscope.jsonsafe import json_safe
from navscope.matching import REASONS as REASONS_OF_CORE
from navscope.report.incidents import incidents_of, why, worst_incident
from navscope.rundir import read_table
from navscope.trajectory import Trajectory, TrajectoryFormatError, compose, read_tum, relative
from navscope.viz.palette import EVENT_COLOURS, LEVEL_COLOURS, colour_of

# --------------------------------------------------------------------------------------------- constants
MAX_ERROR_SAMPLES = 2000  # per error series on the page (a plot is ~1000 px wide)
MAX_DRILLS = 200  # scan pairs with a drill-down (the most severe singularities first)
MAX_FIGURE_BYTES = 8_000_000  # total PNG bytes embedded; further figures are listed, not embedded
SERIES_COLUMNS = (  # meta-data lanes of the timeline: (column, label, log scale)
    ("n_valid", "valid correspondences", False),
    ("valid_ratio", "valid ratio", False),
    ("residual", "residual (m)", False),
    ("condition", "condition number", True),
    ("iterations", "iterations", False),
)
ERROR_COLUMNS = (
    ("err_pos", "position error (m)"),
    ("err_heading", "heading error (°)"),
    ("err_lat", "lateral error (m)"),
    ("err_long", "longitudinal error (m)"),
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


def _read_json(path: Path, required: bool = False) -> Any:
    if not path.exists():
        if required:
            raise InputError(f"{path}: missing (is this a run directory written by `navscope run`?)")
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None


def _read_parquet(
    path: Path, required: tuple[str, ...] = (), needed_by: str | None = None, numeric: tuple[str, ...] = ()
) -> dict[str, np.ndarray] | None:
    """A parquet file's columns (:func:`navscope.rundir.read_table`); None when it is absent, unless
    ``needed_by`` says who lists it (then an InputError)."""
    if not path.exists():
        if needed_by is not None:
            raise InputError(
                f"{path}: missing, but {needed_by} lists it; write the run again "
                "(`navscope run`, then `navscope evaluate`)"
            )
        return None
    return read_table(path, required=required, numeric=numeric)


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
    ("ate.rmse", "ATE rmse (m)"),
    ("ate_heading_deg.rmse", "heading ATE rmse (°)"),
    ("final_error.pos_m", "final error (m)"),
    ("max_error.pos_m", "max error (m)"),
    ("rpe.seconds.trans.rmse", "RPE per s (m)"),
    ("rpe.seconds.rot_deg.rmse", "RPE per s (°)"),
    ("kitti.t_err_pct", "KITTI (%)"),
    ("kitti.r_err_deg_per_m", "KITTI (°/m)"),
    ("relations.local.trans.mean", "local relations (m)"),
    ("relations.local.rot_deg.mean", "local relations (°)"),
    ("relations.all.trans.mean", "all relations (m)"),
    ("relations.all.rot_deg.mean", "all relations (°)"),
    ("completeness", "completeness"),
)
# counts and settings, not results: left out of the tables
_NOT_RESULTS = {
    "delta",
    "n",
    "n_samples",
    "n_associated",
    "n_segments",
    "n_relations",
    "step",
    "step_seconds",
    "all_pairs",
    "unit",
    "length",
    "lengths",
    "path_length",
    "errors",
    "transform",
    "mode",
    "matched",
    "tolerance",
    "local_span",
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
    group_order = ["ate", "ate_heading_deg", "final_error", "max_error", "rpe", "kitti", "relations"]
    first = {p: i for i, p in enumerate(paths)}
    paths = sorted(
        paths,
        key=lambda p: (
            group_order.index(p.split(".")[0]) if p.split(".")[0] in group_order else len(group_order),
            first[p],
        ),
    )
    headline = [(p, lab) for p, lab in HEADLINE_METRICS if any(_leaf(per[s], p) is not None for s in order)]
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
        if al.get("exceeds_limit"):
            notes.append(
                f"{s}: the {al.get('mode', '')} alignment rotates the path by "
                f"{_sig(al.get('rotation_deg'))}° (more than {_sig(al.get('rotation_limit_deg'))}°): the "
                "path's shape is lost, so its ATE and heading ATE measure a best fit of a wrong shape"
            )
    return {
        "reference": evaluation.get("reference"),
        "align": evaluation.get("align"),
        "notes": notes,
        "headline": table(headline),
        "all": table([(p, p) for p in paths]),
    }


def _figures(run_dir: Path) -> list[dict[str, Any]]:
    figs = []
    total = 0
    for p in sorted((run_dir / "figures").glob("*.png")):
        data = p.read_bytes()
        if not data.startswith(b"\x89PNG"):
            raise InputError(f"{p}: not a PNG file")
        entry: dict[str, Any] = {"name": p.stem, "file": f"figures/{p.name}", "bytes": len(data)}
        if total + len(data) <= MAX_FIGURE_BYTES:
            entry["src"] = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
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


def _relative_time_fix(times: list[float | None], t0: float, t_end: float) -> float:
    """Offset to subtract from event/singularity times: t0, unless they are clearly already relative."""
    ts = [v for v in times if v is not None and math.isfinite(v)]
    if not ts or t0 == 0.0:
        return t0
    span = t_end - t0
    absolute = sum(t0 - 1.0 <= v <= t_end + 1.0 for v in ts)
    rel = sum(-1.0 <= v <= span + 1.0 for v in ts)
    return 0.0 if (absolute == 0 and rel > 0) else t0


# --------------------------------------------------------------------------------------------- first screen
#: verdict bars on the ATE as a share of the path length (with ground truth)
VERDICT_DEGRADED_SHARE = 0.015
VERDICT_LOST_SHARE = 0.05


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
        "tolerance_s": evaluation.get("relations_tolerance"),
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
    if has_gt:
        kind, text = "ground truth", "ground truth (the simulator's true poses)"
    elif cov is not None or incidents_reference == "relations":
        kind = "relations"
        text = "relations (Kuemmerle et al.)" + (f" from {Path(str(rel_file)).name}" if rel_file else "")
        if cov is not None:
            text += f", {cov['matched']} of {cov['n']} matched ({100.0 * cov['share']:.0f} %)"
    else:
        kind, text = "none", "none: no ground truth and no relations; incidents come from the meta-data alone"
    return {
        "kind": kind,
        "text": text,
        "coverage": cov,
        "hint": relations_hint(cov),
        "verdict_rule": (
            f"ATE as a share of the path, lost above {100 * VERDICT_LOST_SHARE:g} %, degraded above "
            f"{100 * VERDICT_DEGRADED_SHARE:g} % or with a high-level incident"
        )
        if has_gt
        else "degraded with a high-level incident, else good",
    }


def _map_solution(names: list[str], evaluation: dict | None) -> str | None:
    """The solution whose poses frame the maps when there is no ground truth: the lowest mean error over the
    local relations, else the first of the line-based VO variants, else the first solution."""
    per = evaluation.get("solutions") if isinstance(evaluation, dict) else None
    scored = []
    for n in names:
        v = _leaf(per.get(n), "relations.local.trans.mean") if isinstance(per, dict) else None
        if v is not None:
            scored.append((v, n))
    if scored:
        return min(scored)[1]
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


def _summary_rows(
    solutions: list[str],
    evaluation: dict | None,
    incidents: list[dict[str, Any]],
    reference: dict[str, Any],
    path_length: float | None,
) -> list[dict[str, Any]]:
    """One line per solution: its accuracy figure, a verdict and its worst incident (when, where, why).

    Verdict: ``lost`` when the ATE exceeds 5 % of the path length; ``degraded`` when it exceeds 1.5 % or the
    solution has a high-level incident; else ``good``. Without ground truth only the incidents speak.
    """
    raw = evaluation.get("solutions") if isinstance(evaluation, dict) else None
    per: dict[str, Any] = raw if isinstance(raw, dict) else {}
    rows = []
    for name in solutions:
        if name == "ground-truth":
            continue
        m: dict[str, Any] = per[name] if isinstance(per.get(name), dict) else {}
        acc: dict[str, Any] = {"text": "–", "value": None, "key": None}
        ate = _leaf(m, "ate.rmse")
        rel_t = _leaf(m, "relations.local.trans.mean")
        rel_r = _leaf(m, "relations.local.rot_deg.mean")
        if ate is not None:
            al: dict[str, Any] = m["alignment"] if isinstance(m.get("alignment"), dict) else {}
            detail = f"heading {_sig(_leaf(m, 'ate_heading_deg.rmse'))}°"
            if al.get("exceeds_limit"):  # the se2 fit turned a lost path: its heading ATE measures the turn
                detail += f" (fit turned {_sig(al.get('rotation_deg'), 3)}°)"
            acc = {"key": "ate.rmse", "value": ate, "text": f"ATE {_sig(ate)} m", "detail": detail}
        elif rel_t is not None:
            acc = {
                "key": "relations.local.trans.mean",
                "value": rel_t,
                "text": f"{_sig(100.0 * rel_t)} cm / {_sig(rel_r)}°",
                "detail": "mean error of the local relations",
            }
        mine = [i for i in incidents if name in i["solutions"]]
        worst = worst_incident(incidents, name)
        high = [i for i in mine if i["level"] == "high"]
        share = ate / path_length if (ate is not None and path_length) else None
        if share is not None and share > VERDICT_LOST_SHARE:
            verdict, because = "lost", f"ATE {100.0 * share:.1f} % of path"
        elif (share is not None and share > VERDICT_DEGRADED_SHARE) or high:
            verdict = "degraded"
            because = (
                f"ATE {100.0 * share:.1f} % of path"
                if share is not None and share > VERDICT_DEGRADED_SHARE
                else f"{len(high)} high incident" + ("s" if len(high) > 1 else "")
            )
        else:
            verdict = "good"
            because = f"ATE {100.0 * share:.1f} % of path" if share is not None else "no high incident"
        w = None
        if worst is not None:
            own = [d for d in worst["detail"] if d.get("solution") == name]
            d = max(own, key=lambda r: r.get("severity") or 0.0) if own else None
            w = {
                "id": worst["id"],
                "t_start": (d or worst)["t_start_rel"],
                "t_end": (d or worst)["t_end_rel"],
                "x": worst["x_m"],
                "y": worst["y_m"],
                "level": (d or worst)["level"],
                "why": why(worst),
                "cause": worst["cause"],
            }
        rows.append(
            {
                "solution": name,
                "accuracy": acc,
                "verdict": verdict,
                "because": because,
                "n_incidents": len(mine),
                "n_high": len(high),
                "worst": w,
            }
        )
    return rows


def _sig(v: float | None, digits: int = 4) -> str:
    """At most ``digits`` significant digits, no exponent for everyday magnitudes."""
    if v is None or not math.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 10**digits or a < 1e-3:
        return f"{v:.{digits - 1}e}"
    d = max(0, digits - 1 - int(math.floor(math.log10(a))))
    return f"{v:.{d}f}".rstrip("0").rstrip(".") if d > 0 else f"{v:.0f}"


_ANGLE_KEYS = ("pitch", "roll", "yaw", "tilt", "angle", "heading")


def event_sentence(e: dict[str, Any]) -> str:
    """A testbed event's detail as a readable sentence: units (angles in degrees), at most 4 significant
    digits, lists of names and scan ranges written out."""
    raw = e.get("detail")
    d: dict[str, Any] = dict(raw) if isinstance(raw, dict) else {}
    unit = str(d.pop("unit", "") or "")
    angles = unit == "rad"
    parts = []
    mag = e.get("magnitude")
    if isinstance(mag, (int, float)) and not isinstance(mag, bool):
        if angles:
            parts.append(f"magnitude {_sig(math.degrees(float(mag)))}°")
        else:
            parts.append(f"magnitude {_sig(float(mag))}" + (f" {unit}" if unit else ""))
    for k, v in d.items():
        key = str(k)
        label = key.replace("_", " ")
        is_angle = angles or any(a in key for a in _ANGLE_KEYS)
        if isinstance(v, bool):
            parts.append(f"{label}: {'yes' if v else 'no'}")
        elif isinstance(v, (int, float)):
            x = float(v)
            if is_angle and not isinstance(v, int):
                parts.append(f"{label} {_sig(math.degrees(x))}°")
            else:
                u = _unit_of(key)
                parts.append(f"{label} {_sig(x)}" + (f" {u}" if u else ""))
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v):
            parts.append(f"{label} {', '.join(v)}")
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) for x in v):
            if "direction" in key and len(v) >= 2:
                deg = round(math.degrees(math.atan2(float(v[1]), float(v[0])))) + 0  # + 0: never "-0"
                parts.append(f"{label} {deg}° in the world frame")
            elif key == "scans" and len(v) == 2:
                parts.append(f"scans {int(v[0])}–{int(v[1])}")
            else:
                parts.append(f"{label} " + ", ".join(_sig(float(x)) for x in v[:4]))
        elif v is not None and not isinstance(v, (dict, list, tuple)):
            parts.append(f"{label} {v}")
    text = "; ".join(parts)
    return (text[:1].upper() + text[1:] + ".") if text else ""


def _unit_of(key: str) -> str:
    k = key.lower()
    if k.endswith(("_m", "range", "distance", "dist")) or k in ("min_range", "max_range", "depth", "height"):
        return "m"
    if k.endswith(("_rad", "_deg")) or k in ("tilt", "angle", "heading", "yaw", "pitch", "roll"):
        return "°"
    if k.endswith(("_s", "duration")):
        return "s"
    if k.endswith(("_n", "force")):
        return "N"
    if k.endswith(("_hz", "rate")):
        return "Hz"
    return ""


# --------------------------------------------------------------------------------------------- main
def collect_report_data(run_dir: str | Path) -> dict[str, Any]:
    """Everything the page shows, as one JSON-ready dict (large arrays base64-packed)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a directory (expected a run directory written by `navscope run`)")
    run = _read_json(run_dir / "run.json", required=True)
    if not isinstance(run, dict):
        raise InputError(f"{run_dir / 'run.json'}: expected a JSON object")
    mount = np.asarray(run.get("laser_mount") or [0.0, 0.0, 0.0], dtype=float).reshape(3)

    # ---- scans
    scans_path = run_dir / "scans.npz"
    scans: dict[str, Any] | None = None
    t_scan: np.ndarray = np.zeros(0)
    ranges = np.zeros((0, 0))
    angles: np.ndarray = np.zeros(0)
    rmin, rmax = 0.0, 0.0
    if not scans_path.exists() and run.get("t0") is not None:
        raise InputError(
            f"{scans_path}: missing, but run.json says the run has scans (t0 {run.get('t0')}); "
            "write the run again with `navscope run`"
        )
    if scans_path.exists():
        try:
            with np.load(scans_path, allow_pickle=False) as z:
                t_scan = np.asarray(z["t"], dtype=float).reshape(-1)
                ranges = np.asarray(z["ranges"], dtype=float)
                amin, ainc = float(z["angle_min"]), float(z["angle_increment"])
                rmin, rmax = float(z["range_min"]), float(z["range_max"])
        except Exception as exc:
            raise InputError(
                f"{scans_path}: not a scans archive with t, ranges, angle_min, angle_increment, "
                f"range_min, range_max ({exc})"
            ) from None
        if ranges.ndim != 2 or ranges.shape[0] != t_scan.size:
            raise InputError(f"{scans_path}: ranges of shape {ranges.shape} do not match {t_scan.size} stamps")
        angles = amin + ainc * np.arange(ranges.shape[1])
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(ranges) & (ranges > rmin) & (ranges < rmax)
        cm = np.where(valid, np.round(np.nan_to_num(ranges) * 100.0), 0)
        cm = np.clip(cm, 0, 65535).astype(np.uint16)
        scans = {
            "n": int(t_scan.size),
            "beams": int(ranges.shape[1]),
            "angle_min": amin,
            "angle_increment": ainc,
            "range_min": rmin,
            "range_max": rmax,
            "ranges_cm": _pack(cm, "u16"),
        }

    t0_run = run.get("t0")
    t0 = float(t0_run) if t0_run is not None else (float(t_scan[0]) if t_scan.size else 0.0)

    # ---- trajectories (the timeline's clock is the scans; without scans, the densest trajectory)
    solutions = [str(s) for s in (run.get("solutions") or [])]
    trajs: dict[str, Trajectory] = {}
    tdir = run_dir / "trajectories"
    names = (
        list(solutions) + sorted(p.stem for p in tdir.glob("*.tum") if p.stem not in solutions)
        if tdir.is_dir()
        else list(solutions)
    )
    for name in names:
        p = tdir / f"{name}.tum"
        if name in solutions and not p.exists():
            raise InputError(
                f"{p}: missing, but run.json lists the solution {name!r}; write the run again with `navscope run`"
            )
        if p.exists():
            try:
                trajs[name] = read_tum(p, name=name)
            except TrajectoryFormatError as exc:
                raise InputError(str(exc)) from None
    solutions = [n for n in names if n in trajs]
    if not t_scan.size:
        if not trajs:
            raise InputError(f"{run_dir}: neither scans.npz nor any trajectories/*.tum to report on")
        t_scan = max(trajs.values(), key=len).t.copy()
    t_end = float(t_scan[-1]) if t_scan.size else t0
    t_rel = t_scan - t0

    poses = {name: _poses_at(tr, t_scan) for name, tr in trajs.items()}
    has_gt = "ground-truth" in poses

    # ---- meta-data series aligned with the scans (row of pair (k-1, k) at index k)
    diagnostics: dict[str, dict[str, np.ndarray]] = {}
    iterations: dict[str, dict[str, np.ndarray]] = {}
    series: dict[str, Any] = {}
    ddir = run_dir / "diagnostics"
    sol_meta: dict[str, Any] = run["solution_meta"] if isinstance(run.get("solution_meta"), dict) else {}
    vo = {n for n, m in sol_meta.items() if isinstance(m, dict) and "variant" in m}
    for name in sorted(vo & set(solutions)):
        if not (ddir / f"{name}.parquet").exists():
            raise InputError(
                f"{ddir / (name + '.parquet')}: missing, but run.json lists the VO solution {name!r}; "
                "write the run again with `navscope run`"
            )
    names_d = (
        solutions + sorted(p.stem for p in ddir.glob("*.parquet") if p.stem not in solutions) if ddir.is_dir() else []
    )
    for name in names_d:
        is_vo = name in vo
        d = _read_parquet(
            ddir / f"{name}.parquet",
            required=("t",) + (tuple(c for c, _l, _g in SERIES_COLUMNS) + ("reason",) if is_vo else ()),
            numeric=("t",) + tuple(c for c, _l, _g in SERIES_COLUMNS),
        )
        if d is None:
            continue
        diagnostics[name] = d
        it = _read_parquet(
            run_dir / "iterations" / f"{name}.parquet",
            required=("t",) if is_vo else (),
            needed_by=f"run.json (VO solution {name!r})" if is_vo else None,
            numeric=("t",),
        )
        if it is not None:
            iterations[name] = it
        if "t" not in d or not t_scan.size:
            continue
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
            lanes[col] = _pack(arr, "f32")
        if "reason" in d:
            # the termination reason of each pair, as codes into REASONS (0 = no match for that scan)
            code = np.zeros(t_scan.size, dtype=np.uint8)
            code[k] = [REASONS.index(str(r)) if str(r) in REASONS else len(REASONS) - 1 for r in d["reason"]]
            lanes["reason"] = _pack(code, "u8")
        series[name] = lanes

    # ---- errors over time
    evaluation = _read_json(run_dir / "evaluation.json")
    errors: dict[str, Any] = {}
    err_names = []
    if isinstance(evaluation, dict) and isinstance(evaluation.get("solutions"), dict):
        for name, m in evaluation["solutions"].items():
            listed = isinstance(m, dict) and isinstance(m.get("errors"), str)
            rel = m["errors"] if listed else f"errors/{name}.parquet"
            err_names.append((name, run_dir / rel, listed))
    edir = run_dir / "errors"
    if edir.is_dir():
        known = {n for n, _, _ in err_names}
        err_names += [(p.stem, p, False) for p in sorted(edir.glob("*.parquet")) if p.stem not in known]
    for name, p, listed in err_names:
        e = _read_parquet(
            p,
            required=("t",) + tuple(c for c, _l in ERROR_COLUMNS) if (listed or p.exists()) else (),
            needed_by="evaluation.json" if listed else None,
            numeric=("t",) + tuple(c for c, _l in ERROR_COLUMNS),
        )
        if e is None or "t" not in e:
            continue
        te = np.asarray(e["t"], dtype=float) - t0
        ys = {col: np.asarray(e[col], dtype=float) for col, _label in ERROR_COLUMNS if col in e}
        if "err_heading" in ys:  # headings are shown in degrees everywhere
            ys["err_heading"] = np.degrees(ys["err_heading"])
        if ys and te.size:
            order = np.argsort(te, kind="stable")
            tt, ys = _decimate_extreme(te[order], {c: y[order] for c, y in ys.items()}, MAX_ERROR_SAMPLES)
            errors[name] = {"t": _pack(tt, "f32"), "y": {c: _pack(y, "f32") for c, y in ys.items()}}

    # ---- incidents (through the one adapter) and testbed events
    sing_doc = _read_json(run_dir / "singularities.json")
    incidents = incidents_of(sing_doc, t0=t0, t_end=t_end)
    events = list(run.get("events") or [])
    off_e = _relative_time_fix([e.get("t_start") for e in events if isinstance(e, dict)], t0, t_end)

    def rel_t(v, off):
        return None if v is None else float(v) - off

    # the per-solution windows of every incident: the bands and marks of the error plots and the timeline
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
    page_incidents = []
    for inc in incidents:
        worst = max(inc["detail"], key=lambda d: d.get("severity") or 0.0) if inc["detail"] else None
        page_incidents.append(
            {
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
                "axis": next(
                    (
                        (d.get("details") or {}).get("axis")
                        for d in inc["detail"]
                        if isinstance(d.get("details"), dict) and (d.get("details") or {}).get("axis")
                    ),
                    None,
                ),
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
        )
    testbed_events = []
    for e in events:
        if not isinstance(e, dict) or e.get("t_start") is None:
            continue
        testbed_events.append(
            {
                "kind": e.get("kind"),
                "t_start": rel_t(e.get("t_start"), off_e),
                "t_end": rel_t(e.get("t_end", e.get("t_start")), off_e),
                "pose": e.get("pose"),
                "magnitude": e.get("magnitude"),
                "sentence": event_sentence(e),
            }
        )

    # ---- drill-downs: every variant on the scan pair at the peak of each incident (the most severe first)
    drills: dict[str, Any] = {}
    drill_note = None
    if scans is not None and t_scan.size >= 2 and page_incidents:
        from navscope.report.drill import available_variants, drill_pair

        variants, match_fn = available_variants()
        cfg: dict[str, Any] = run["config"] if isinstance(run.get("config"), dict) else {}
        vo_params = cfg.get("vo_params") if isinstance(cfg.get("vo_params"), dict) else {}
        drill_note = (
            None
            if match_fn is not None
            else (
                "the scan-matching core is not available here: the drill-downs show the run's own per-iteration records"
            )
        )
        by_sev = sorted(range(len(page_incidents)), key=lambda i: -(page_incidents[i]["severity"] or 0.0))
        laser = {n: compose(p, mount) for n, p in poses.items()}
        for i in by_sev:
            s = page_incidents[i]
            kk = max(1, int(np.argmin(np.abs(t_rel - s["t_peak"]))))
            key = f"k{kk}"
            s["drill"] = key
            s["k"] = kk
            if key in drills:
                continue
            if len(drills) >= MAX_DRILLS:
                s["drill"] = None
                continue
            ref = None
            if has_gt and np.all(np.isfinite(laser["ground-truth"][[kk - 1, kk]])):
                ref = relative(laser["ground-truth"][kk - 1], laser["ground-truth"][kk])
            guess = _guess_for_pair(kk, t_scan, diagnostics, laser)
            drills[key] = drill_pair(
                kk,
                ranges,
                t_rel,
                angles,
                rmin,
                rmax,
                guess,
                ref,
                variants,
                match_fn,
                {n: _shift_t(v, t0) for n, v in iterations.items()},
                {n: _shift_t(v, t0) for n, v in diagnostics.items()},
                vo_params,
            )
            drills[key]["guess_source"] = guess_source_of(kk, t_scan, diagnostics, laser)
    for s in page_incidents + sings:
        if "k" not in s and t_scan.size:
            s["k"] = int(np.argmin(np.abs(t_rel - s["t_peak"])))
    # the frame of the maps: ground truth, else the most accurate solution by the relations (else a VO one);
    # without ground truth every incident is placed where that solution was at its peak, so that the markers
    # sit on the map drawn (each solution's own pose may be metres away from it)
    ref_name = (
        "ground-truth"
        if has_gt
        else _map_solution([n for n in solutions if n in poses], evaluation if isinstance(evaluation, dict) else None)
    )
    for s in page_incidents:
        if (not has_gt or s["x"] is None or s["y"] is None) and ref_name in poses and "k" in s:
            p = poses[ref_name][s["k"]]
            if np.all(np.isfinite(p[:2])):
                s["x"], s["y"] = float(p[0]), float(p[1])

    # ---- dataset section
    streams = []
    if scans is not None:
        streams.append(
            {
                "name": "scans",
                "count": int(t_scan.size),
                "rate_hz": _fmt_rate(t_scan),
                "detail": f"{ranges.shape[1]} beams over {math.degrees(angles[-1] - angles[0]) if angles.size else 0:.0f}°, "
                f"range {rmin:g}–{rmax:g} m",
            }
        )
    stream_of = {"ground-truth": "ground truth", "encoder": "wheel encoders (odometry)", "ins": "INS"}
    for name, label in stream_of.items():
        if name in trajs:
            tr = trajs[name]
            streams.append(
                {"name": label, "count": len(tr), "rate_hz": _fmt_rate(tr.t), "detail": f"trajectories/{name}.tum"}
            )
    for extra in run.get("streams") or []:  # richer stream list where the run records one
        if isinstance(extra, dict) and extra.get("name") not in {s["name"] for s in streams}:
            streams.append({k: extra.get(k) for k in ("name", "count", "rate_hz", "detail")})
    all_t = [t_scan] + [tr.t for tr in trajs.values()]
    duration = float(max(a.max() for a in all_t if a.size) - min(a.min() for a in all_t if a.size))

    names_all = set(solutions) | {x["solution"] for x in sings} | set(errors) | set(series)
    colours = {n: colour_of(n) for n in sorted(names_all)}
    sing_reference = None
    for inc in incidents:
        for d in inc["detail"]:
            ref_d = (d.get("details") or {}).get("reference") if isinstance(d.get("details"), dict) else None
            sing_reference = sing_reference or ref_d
    reference = _reference_of(evaluation if isinstance(evaluation, dict) else None, has_gt, sing_reference)
    path_length = _path_length(poses.get("ground-truth"))
    summary = _summary_rows(
        solutions, evaluation if isinstance(evaluation, dict) else None, incidents, reference, path_length
    )
    reference["path_length_m"] = path_length
    reference["map_solution"] = ref_name
    where = {i["id"]: (i["x"], i["y"]) for i in page_incidents}
    for row in summary:  # the worst incident where the map shows it
        if row["worst"] is not None and row["worst"]["id"] in where:
            row["worst"]["x"], row["worst"]["y"] = where[row["worst"]["id"]]

    data = {
        "meta": {
            "title": f"navscope report: {run.get('world_name') or Path(str(run.get('dataset') or run_dir)).name}",
            "run_dir": str(run_dir.resolve()),
            "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "versions": run.get("versions") or {},
            "foxglove_export": "navscope export {0} --foxglove {0}.mcap".format(shlex.quote(str(run_dir.resolve()))),
        },
        "dataset": {
            "source": run.get("dataset"),
            "format": run.get("dataset_format"),
            "world_name": run.get("world_name"),
            "seed": run.get("seed"),
            "has_ground_truth": bool(run.get("has_ground_truth", has_gt)),
            "t0": t0,
            "duration": duration,
            "streams": streams,
            "timings": run.get("timings") or {},
        },
        "laser_mount": [float(v) for v in mount],
        "solutions": solutions,
        "colours": colours,
        "t": _pack(t_rel, "f32"),
        "scans": scans,
        "poses": {n: _pack(p, "f32") for n, p in poses.items()},
        "series": series,
        "reasons": REASONS,
        "series_columns": [{"key": c, "label": lab, "log": lg} for c, lab, lg in SERIES_COLUMNS],
        "error_columns": [{"key": c, "label": lab} for c, lab in ERROR_COLUMNS],
        "errors": errors,
        "metrics": _metrics_table(evaluation, solutions),
        "singularities": sings,
        "incidents": page_incidents,
        "summary": summary,
        "reference": reference,
        "level_colours": LEVEL_COLOURS,
        "event_colours": EVENT_COLOURS,
        "singularity_score": sing_doc.get("score") if isinstance(sing_doc, dict) else None,
        "has_singularities_file": sing_doc is not None,
        "events": testbed_events,
        "drills": drills,
        "drill_note": drill_note,
        "figures": _figures(run_dir),
        "walls": _world_walls(run.get("world"), run.get("world_name")),
    }
    return json_safe(data)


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
    payload = payload.replace("</", "<\\/")  # never close the script element early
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


def draw_figures(run_dir: str | Path) -> list[Path]:
    """Every figure of a run directory, as the demo draws them: RUN/figures/maps.png, errors.png,
    trajectories.png and, when the run has singularities.json, the singularity figures."""
    from navscope.viz.figures import make_figures

    run_dir = Path(run_dir)
    paths = list(make_figures(run_dir))
    sing = _read_json(run_dir / "singularities.json")
    if isinstance(sing, dict):
        from navscope.singularity.figures import make_singularity_figures

        paths += list(make_singularity_figures(run_dir, result=sing))
    return paths


def build_report(run_dir: str | Path, figures: bool = True, progress: Callable[[str], None] | None = None) -> Path:
    """Write RUN/report.html for a run directory and return its path.

    ``figures=True`` (the default) first draws every figure of the run (:func:`draw_figures`), so that the page
    shows the same figures whether it comes from ``navscope demo`` or ``navscope report RUN``. ``progress`` is
    called with a short description before each step."""
    run_dir = Path(run_dir)
    if figures:
        if not run_dir.is_dir():
            raise InputError(f"{run_dir}: not a directory (expected a run directory written by `navscope run`)")
        if progress:
            progress("drawing the figures")
        draw_figures(run_dir)
    if progress:
        progress("collecting the report's data (drill-downs re-run every variant on each incident's scan pair)")
    data = collect_report_data(run_dir)
    from navscope.atomic import write_text

    if progress:
        progress("writing the page")
    return write_text(run_dir / "report.html", render_html(data))
