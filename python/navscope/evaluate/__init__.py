"""Performance evaluation of a run directory against ground truth and/or a relations file.

``evaluate_run(run_dir, relations=None, align="se2")`` reads ``RUN/run.json`` and ``RUN/trajectories/*.tum``,
evaluates every solution and writes ``RUN/evaluation.json`` and ``RUN/errors/<solution>.parquet``:

- against ``ground-truth`` (when the run has it): the error series in the robot frame (longitudinal, lateral),
  the world frame (x, y) and heading, after first-pose alignment, with the reference interpolated at the
  estimate's stamps; ATE after the chosen alignment (none, first, se2); RPE per frame, per second and per metre;
  KITTI-style segment errors; completeness over the ground truth's span;
- against a relations file (Kuemmerle et al. 2009): the relations metric over local relations (span <= 10 s)
  and all relations, relations matched to trajectory stamps within ``relations_tol`` (1 ms by default).

The metric definitions are in :mod:`navscope.evaluate.metrics`.

Every field with a physical unit names it: ``_m`` (metres), ``_deg`` (degrees), ``_s`` (seconds), ``_m2`` and
``_deg2`` (their squares), ``_pct`` (percent), ``_deg_per_m``; counts and fractions (``n_*``, ``matched``,
``completeness``, ``matched_fraction``) carry none. So ``ate_m`` holds the ATE statistics in metres,
``ate_heading_deg`` in degrees, ``rpe.<key>.trans_m`` and ``relations.{local,all}.trans_m`` the translational
errors, ``span_s`` the evaluated span (data stamps). ``alignment`` gives the ATE alignment as
``translation_m`` [x, y] and ``rotation_deg`` (signed); when an se2 alignment rotates by more than
``ALIGN_ROTATION_LIMIT_DEG`` (30) ``alignment.exceeds_limit`` is true: the estimate's shape is lost and its ATE
(and heading ATE, the heading error after the same alignment) measure the best fit of a wrong shape. A
ground truth that barely moved (its positions within ``metrics.SHORT_EXTENT_M``, 0.25 m RMS, of their centroid:
a robot standing still, or turning in place) fixes no rotation: se2 is replaced by first-pose alignment
(``alignment.mode`` "first", ``alignment.requested`` "se2" and a ``note``), the errors are absolute, and
``reference_motion`` (top level: the ground truth over the span; per solution: over its associated samples)
gives ``path_length_m``, ``extent_m`` and ``short`` so that no summary divides by the path. A VO whose scan
matches all failed (run.json's ``solution_meta.<name>.status`` "failed": its trajectory is its first guess) is
evaluated as ``status`` "failed" with its ``failure`` (the termination reasons) and no accuracy figure at all
(``ate_m``, ``rpe``, ``pairs``, ``relations`` null): the guess's accuracy is not the VO's. With
relations, ``relations.matched_fraction`` is the share of relations matched to the trajectory's stamps (the
summary suggests another matching below 90 %). The error series (``errors/<solution>.parquet``) have the
columns ``ERROR_COLUMNS``: ``t`` (the data stamp, s, as in every table of the run directory), ``err_long_m``,
``err_lat_m``, ``err_x_m``, ``err_y_m``, ``err_pos_m`` and ``err_heading_deg``.

A metric path written before the units were in the names (``ate.rmse``) is refused by the campaign and test
spec readers with its new name: :func:`renamed_metric` is the one table of those renames.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from navscope.base.atomic import atomic_path, write_text
from navscope.base.jsonsafe import json_safe
from navscope.errors import InputError
from navscope.evaluate import metrics
from navscope.evaluate.schema import ERROR_COLUMNS, read_errors, read_evaluation
from navscope.io.relations import check_tolerance, read_relations
from navscope.nav.imports import read_trajectory_file
from navscope.reference.read import Reference, judge_of
from navscope.rundir import REFERENCE, RunDir
from navscope.trajectory import Trajectory, poses_at_stamps, relative

__all__ = [
    "evaluate_run",
    "evaluate_files",
    "pairs_against_reference",
    "JudgedPairs",
    "read_relations_file",
    "metrics",
    "renamed_metric",
    "ERROR_COLUMNS",
    "read_evaluation",
    "read_errors",
    "ALIGN_MODES",
    "short_path_note",
]

GT = "ground-truth"
ALIGN_MODES = ("none", "first", "se2")
ATE_KEYS = ("rmse", "mean", "median", "std", "min", "max")
#: RPE deltas computed for every solution: (name, delta, unit)
RPE_DELTAS = (("frames", 1, "frames"), ("seconds", 1.0, "seconds"), ("metres", 1.0, "metres"))
#: KITTI segments start every this many seconds (the devkit's 10 frames at 10 Hz), whatever a solution's rate
KITTI_STEP_SECONDS = 1.0
#: an ATE alignment that rotates the estimate by more than this (deg) is reported as such: the estimate's
#: shape no longer matches the reference's, and the positions-only fit turns it to wherever fits best
ALIGN_ROTATION_LIMIT_DEG = 30.0
#: below this share of matched relations the summary says so and suggests another matching
RELATIONS_COVERAGE_HINT = 0.9

#: the renames of evaluation.json's fields when the units went into their names: (old path, new path), each
#: matched on whole dotted parts at the start of a metric path ("*" = any one part)
_RENAMES = (
    ("ate", "ate_m"),
    ("rpe.*.trans", "rpe.*.trans_m"),
    ("rpe.*.delta", None),
    ("relations.*.trans", "relations.*.trans_m"),
    ("relations.*.trans_sq_mean", "relations.*.trans_sq_mean_m2"),
    ("relations.*.rot_deg_sq_mean", "relations.*.rot_sq_mean_deg2"),
    ("relations.tolerance", "relations.tolerance_s"),
    ("relations.local_span", "relations.local_span_s"),
    ("kitti.lengths", "kitti.lengths_m"),
    ("kitti.path_length", "kitti.path_length_m"),
    ("kitti.step_seconds", "kitti.step_s"),
    ("kitti.per_length.*.length", "kitti.per_length.*.length_m"),
    ("alignment.transform", "alignment.translation_m"),
)


def renamed_metric(path: str) -> str | None:
    """The new name of a metric path written before evaluation.json's fields carried their units
    (``ate.rmse`` -> ``ate_m.rmse``, ``rpe.seconds.trans.rmse`` -> ``rpe.seconds.trans_m.rmse``), or None when
    ``path`` is not an old name. ``rpe.<key>.delta`` became ``delta_frames``, ``delta_s`` or ``delta_m``."""
    parts = path.split(".")
    for old, new in _RENAMES:
        q = old.split(".")
        if len(parts) < len(q) or not all(a == "*" or a == b for a, b in zip(q, parts)):
            continue
        if new is None:  # the spacing of RPE pairs: its key follows the unit
            key = {"frames": "delta_frames", "seconds": "delta_s", "metres": "delta_m"}.get(parts[1], "delta_frames")
            return ".".join([*parts[:2], key, *parts[3:]])
        n = new.split(".")
        return ".".join([b if a == "*" else a for a, b in zip(n, parts)] + parts[len(q) :])
    return None


def read_relations_file(path):
    """The relations of ``path`` through ``navscope.io.read_relations`` (the one reader of the convention:
    ``t1 t2 x y z roll pitch yaw``, pose at t2 in the frame at t1). An object that already has ``t1``, ``t2``
    and ``rel`` is returned as it is."""
    if all(hasattr(path, a) for a in ("t1", "t2", "rel")):
        return path
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: relations file not found")
    return read_relations(path)


def _evaluated_trajectories(rd: RunDir) -> dict[str, Trajectory]:
    """The run's trajectories as the evaluation takes them: run.json's solutions, then any other file, each as
    written (:meth:`navscope.rundir.RunDir.listed_trajectories`), with a non-finite pose not valid; an
    InputError for non-finite stamps."""
    out = {}
    for name, tr in rd.listed_trajectories().items():
        if not np.all(np.isfinite(tr.t)):
            raise InputError(f"{rd.trajectory_path(name)}: non-finite timestamps")
        out[name] = Trajectory(tr.t, tr.poses, valid=tr.valid & np.all(np.isfinite(tr.poses), axis=1), name=name)
    return out


def _scan_stamps(rd: RunDir) -> np.ndarray | None:
    """Sorted scan times from RUN/scans.npz, or None when the run has none."""
    z = rd.scans
    if z is not None and "t" in z and z["t"].size:
        return np.sort(np.asarray(z["t"], dtype=float).reshape(-1))
    return None


def _reference_stamps(gt: Trajectory | None, scans_t: np.ndarray | None, trajs: dict[str, Trajectory]) -> np.ndarray:
    """The instants at which a complete solution has an estimate: the ground truth's stamps, else the scans'
    (RUN/scans.npz), else every stamp of every solution."""
    if gt is not None:
        return np.sort(gt.t[gt.valid])
    if scans_t is not None:
        return scans_t
    allt = [tr.t[tr.valid] for tr in trajs.values()]
    return np.unique(np.concatenate(allt)) if allt else np.zeros(0)


def _write_errors(path: Path, t: np.ndarray, err: dict[str, np.ndarray]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols: dict[str, np.ndarray] = {"t": np.asarray(t, dtype=np.float64)}
    for c in ERROR_COLUMNS[1:]:
        cols[c] = np.asarray(err[c], dtype=np.float64)
    for c in ("scored", "scored_t", "scored_r"):  # per pair against the reference built from the scans
        if c in err:  # whether the pair counts: wholly, in translation, in heading
            cols[c] = np.asarray(err[c], dtype=bool)
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(cols), tmp)


def _evaluate_against_gt(
    est: Trajectory,
    gt: Trajectory,
    align: str,
    t_span: tuple[float, float],
    ref_t: np.ndarray,
    method: str = "interpolate",
    max_diff: float = 0.01,
) -> tuple[dict, dict]:
    assoc = metrics.associate(est, gt, method=method, max_diff=max_diff)
    res: dict[str, Any] = {"n_associated": len(assoc), "n_samples": int(est.valid.sum())}
    res["completeness"] = metrics.completeness(est, *t_span, ref_t=ref_t)
    if len(assoc) == 0:
        nan = metrics.stats([])
        res.update(
            {
                "ate_m": nan,
                "ate_heading_deg": nan,
                "alignment": None,
                "rpe": {},
                "kitti": metrics.kitti_segments(np.zeros((0, 3)), np.zeros((0, 3)), lengths=[]),
                "note": "no estimate sample within the ground truth's span",
            }
        )
        return res, {"t": np.zeros(0), **{c: np.zeros(0) for c in ERROR_COLUMNS[1:]}}
    motion = metrics.reference_motion(assoc.ref)
    res["reference_motion"] = motion
    # a reference that barely moved fixes no rotation: the se2 fit of a point turns the estimate anywhere, so
    # the estimate is aligned at its first pose instead and its errors are absolute
    used = "first" if align == "se2" and motion["short"] else align
    a = metrics.ate(assoc, used)
    res["ate_m"] = {k: a["trans_m"][k] for k in ATE_KEYS}
    res["ate_heading_deg"] = a["rot_deg"]
    rot_deg = math.degrees(float(a["transform"][2]))
    res["alignment"] = {
        "mode": used,
        "translation_m": [float(a["transform"][0]), float(a["transform"][1])],
        "rotation_deg": rot_deg,
        "rotation_limit_deg": ALIGN_ROTATION_LIMIT_DEG,
        "exceeds_limit": bool(used == "se2" and abs(rot_deg) > ALIGN_ROTATION_LIMIT_DEG),
    }
    if used != align:
        res["alignment"]["requested"] = align
        res["alignment"]["note"] = short_path_note(motion)
    first, _ = metrics.align(assoc, "first")
    err = metrics.error_series(first.est, first.ref)
    res["final_error"] = {"pos_m": float(err["err_pos_m"][-1]), "heading_deg": float(err["err_heading_deg"][-1])}
    res["max_error"] = {
        "pos_m": float(err["err_pos_m"].max()),
        "heading_deg": float(np.abs(err["err_heading_deg"]).max()),
    }
    rpe = {}
    for key, delta, unit in RPE_DELTAS:
        try:
            rpe[key] = metrics.rpe(assoc.est, assoc.ref, assoc.t, delta=delta, unit=unit)
        except ValueError as exc:  # pragma: no cover - defensive
            rpe[key] = {"error": str(exc)}
    res["rpe"] = rpe
    res["kitti"] = metrics.kitti_segments(assoc.est, assoc.ref, t=assoc.t, step_seconds=KITTI_STEP_SECONDS)
    return res, {"t": assoc.t, **err}


def short_path_note(motion: dict) -> str:
    """Why a path too short to align or normalise is evaluated as it is (one sentence, for the summaries)."""
    return (
        f"the ground truth's positions spread {motion['extent_m']:.3f} m (RMS about their centroid, under "
        f"{metrics.SHORT_EXTENT_M:g} m; path {motion['path_length_m']:.3f} m): too short for an se2 alignment "
        "or a share of the path, so the errors are absolute, after first-pose alignment"
    )


class JudgedPairs(NamedTuple):
    """A solution's per-pair errors against the reference built from the scans (:func:`pairs_against_reference`):
    the judging graph (``primary`` or ``twin``), the solution's poses at the reference's stamps, its per-pair
    errors (:func:`metrics.pair_errors`) and which pairs count: wholly (``scored``), in translation
    (``scored_t``: the position, along- and across-track errors) and in heading (``scored_r``)."""

    which: str
    poses: np.ndarray
    err: dict[str, np.ndarray]
    scored: np.ndarray
    scored_t: np.ndarray
    scored_r: np.ndarray


def pairs_against_reference(est: Trajectory, ref: Reference, name: str, variant: str | None) -> JudgedPairs:
    """The one rule of a solution's per-pair errors against the reference built from the scans: the judging
    graph (never one of its own matcher, :func:`navscope.reference.judge_of`), the solution's poses at the
    reference's stamps (file order), its per-pair errors and which pairs count (scored by the reference, each
    component on its own, and the solution has both poses)."""
    which = judge_of(name, variant, ref.summary)
    t = ref.trajectory.t
    p = poses_at_stamps(est, t) if len(est) else np.full((len(t), 3), np.nan)
    est_rel = relative(p[:-1], p[1:])
    err = metrics.pair_errors(est_rel, ref.relative(which))
    has = np.all(np.isfinite(est_rel), axis=1)
    st = np.asarray(ref.pairs["scored_t"], dtype=bool) & has
    sr = np.asarray(ref.pairs["scored_r"], dtype=bool) & has
    return JudgedPairs(which, p, err, st & sr, st, sr)


def _evaluate_against_reference(
    est: Trajectory, ref: Reference, variant: str | None, name: str
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Per-pair errors of ``est`` against the reference built from the scans, over the scored pairs; RPE over
    windows of scored pairs only."""
    which, p, err, scored, st, sr = pairs_against_reference(est, ref, name, variant)
    t = ref.trajectory.t
    res: dict[str, Any] = {
        "judged_by": which,
        "judged_by_matcher": ref.matcher(which),
        "n_pairs": int(len(scored)),
        "n_scored": int(scored.sum()),
        "n_scored_t": int(st.sum()),
        "n_scored_r": int(sr.sum()),
        # each component over the pairs the reference judges it on
        "trans_m": metrics.percentile_stats(err["err_pos_m"][st]),
        "along_m": metrics.percentile_stats(np.abs(err["err_long_m"][st])),
        "across_m": metrics.percentile_stats(np.abs(err["err_lat_m"][st])),
        "heading_deg": metrics.percentile_stats(np.abs(err["err_heading_deg"][sr])),
    }
    # RPE over windows whose every pair is scored; elapsed time in the log's order (its stamps may step back)
    ref_poses = ref.trajectory.poses if which == "primary" else ref.twin.poses
    elapsed = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(t)))])
    bad = np.concatenate([[0], np.cumsum(~scored)])
    rpe: dict[str, Any] = {}
    for key, delta, unit in RPE_DELTAS:
        pairs = metrics.rpe_pairs(ref_poses, elapsed, delta, unit)
        ok = bad[pairs[:, 1]] - bad[pairs[:, 0]] == 0 if len(pairs) else np.zeros(0, bool)
        trans, rot = metrics.rpe_errors(p, ref_poses, pairs[ok])
        rpe[key] = {
            metrics._DELTA_KEYS[unit]: delta,
            "unit": unit,
            "n": int(ok.sum()),
            "trans_m": metrics.stats(trans),
            "rot_deg": metrics.stats(np.degrees(rot)),
        }
    res["rpe"] = rpe
    # the series: one row per pair, at the later scan's stamp; x/y of the error in the world frame
    c, s_ = np.cos(p[:-1, 2]), np.sin(p[:-1, 2])
    series = {
        "t": t[1:],
        "err_long_m": err["err_long_m"],
        "err_lat_m": err["err_lat_m"],
        "err_x_m": c * err["err_long_m"] - s_ * err["err_lat_m"],
        "err_y_m": s_ * err["err_long_m"] + c * err["err_lat_m"],
        "err_pos_m": err["err_pos_m"],
        "err_heading_deg": err["err_heading_deg"],
        "scored": scored,
        "scored_t": st,
        "scored_r": sr,
    }
    return res, series


def _check_file_reference(t_offset: float, t_max_diff: float) -> None:
    for name, v, lo in (("--t-offset", t_offset, -math.inf), ("--t-max-diff", t_max_diff, 0.0)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < lo:
            raise InputError(f"{name} {v!r}: expected a finite number of seconds" + (" >= 0" if lo == 0 else ""))


def _shifted(tr: Trajectory, t_offset: float) -> Trajectory:
    if not t_offset:
        return tr
    return Trajectory(tr.t + float(t_offset), tr.poses, tr.valid, tr.name, dict(tr.meta))


def evaluate_files(
    reference: str | Path,
    estimate: str | Path,
    align: str = "se2",
    t_offset: float = 0.0,
    t_max_diff: float = 0.01,
) -> dict:
    """One trajectory against another, with evo's conventions (``evo_ape tum REF EST``): the estimate's stamps
    shifted by ``t_offset`` s, each paired with the reference's nearest stamp within ``t_max_diff`` s, ATE after
    ``align``, RPE, KITTI segments. Either file may be TUM, KITTI ``poses.txt:times.txt`` or a bag's Odometry
    topic (:func:`navscope.nav.imports.read_trajectory_file`). Writes nothing; returns the evaluation's form with
    the estimate as its one solution."""
    if align not in ALIGN_MODES:
        raise InputError(f"--align {align!r}: expected one of {', '.join(ALIGN_MODES)}")
    _check_file_reference(t_offset, t_max_diff)
    gt = read_trajectory_file(reference, "--reference")
    est = read_trajectory_file(estimate, "estimate")
    name = Path(str(estimate).split(":")[0]).stem or "estimate"
    span = (float(np.min(gt.t)), float(np.max(gt.t)))
    res, _ = _evaluate_against_gt(_shifted(est, t_offset), gt, align, span, np.sort(gt.t), "nearest", t_max_diff)
    if not res.get("n_associated"):
        raise InputError(
            f"{estimate}: none of its stamps lies within {t_max_diff:g} s of a stamp of {reference} (after a "
            f"{t_offset:g} s offset): another clock? give --t-offset, or a larger --t-max-diff"
        )
    return json_safe(
        {
            "reference": "file",
            "reference_file": str(reference),
            "estimate_file": str(estimate),
            "align": align,
            "association": "nearest",
            "t_offset_s": float(t_offset),
            "t_max_diff_s": float(t_max_diff),
            "reference_motion": res.get("reference_motion"),
            "solutions": {name: res},
        }
    )


def evaluate_run(
    run_dir: str | Path | RunDir,
    relations: str | Path | None = None,
    align: str = "se2",
    relations_tol: float = 1e-3,
    relations_match: str = "stamp",
    reference: str | Path | None = None,
    t_offset: float = 0.0,
    t_max_diff: float = 0.01,
) -> dict:
    """Evaluate every solution of a run directory (a path or a :class:`navscope.rundir.RunDir`, whose content is
    read through it); write evaluation.json and errors/*.parquet; return the dict (also handed to the RunDir).

    The reference is ``ground-truth`` when the run has its trajectory, and/or the relations file. ``reference``:
    a trajectory file (TUM, KITTI ``poses.txt:times.txt``, a bag's Odometry topic; a mocap or SLAM result) that
    takes the ground truth's place, with evo's conventions: every solution's stamps shifted by ``t_offset`` s and
    paired with the file's nearest stamp within ``t_max_diff`` s. Raises :class:`navscope.errors.InputError` for
    a missing or malformed run directory, an unknown alignment, or when there is no reference at all.
    """
    rd = RunDir.of(run_dir)
    if align not in ALIGN_MODES:
        raise InputError(f"--align {align!r}: expected one of {', '.join(ALIGN_MODES)}")
    if relations_match not in ("stamp", "interpolate"):
        raise InputError(f"relations matching {relations_match!r}: expected stamp or interpolate")
    check_tolerance(relations_tol)
    meta = rd.run
    trajs = _evaluated_trajectories(rd)
    gt = trajs.get(GT)
    method = "interpolate"
    if reference is not None:
        _check_file_reference(t_offset, t_max_diff)
        gt = read_trajectory_file(reference, "--reference")
        gt.name = "reference-file"
        method = "nearest"
    rels = read_relations_file(relations) if relations is not None else None
    scan_ref = rd.reference
    _check_references(rd, trajs, gt, rels, scan_ref)
    scans_t = _scan_stamps(rd)
    span = _evaluated_span(gt, trajs, meta.get("t0_s"), scans_t)
    ref_t = _reference_stamps(gt, scans_t, trajs)
    file_ref = None
    if reference is not None:
        file_ref = {
            "reference_file": str(reference),
            "association": "nearest",
            "t_offset_s": float(t_offset),
            "t_max_diff_s": float(t_max_diff),
        }
    result = _result_header(gt, rels, scan_ref, relations, file_ref, align, span)
    if rels is not None:
        result["relations_tolerance_s"] = float(relations_tol)
        result["relations_match"] = relations_match
        result["n_relations"] = int(np.asarray(rels.t1).shape[0])
    if gt is not None:
        inside = gt.valid & (gt.t >= span[0]) & (gt.t <= span[1])
        result["reference_motion"] = metrics.reference_motion(gt.poses[inside])
    pending: list[tuple[Path, dict]] = []  # the error series, written once nothing can fail any more
    for name, tr in trajs.items():
        if name == GT and rels is None and reference is None:
            continue
        sol_meta = (meta.get("solution_meta") or {}).get(name)
        if isinstance(sol_meta, dict) and sol_meta.get("status") == "failed":
            result["solutions"][name] = _failed_entry(tr, sol_meta, span, ref_t)
            continue
        against = _Against(gt, method, t_offset, t_max_diff, align, span, ref_t, scan_ref, rels)
        result["solutions"][name] = _solution_entry(
            rd, name, tr, sol_meta, against, reference, relations_tol, relations_match, pending
        )
    _check_relations_matched(result, rels, relations, relations_tol, relations_match)
    result = json_safe(result)
    for path, series in pending:
        _write_errors(path, series["t"], series)
    write_text(rd.evaluation_path, json.dumps(result, indent=2))
    rd.put("evaluation", result)
    rd.forget("errors")
    return result


def _check_references(
    rd: RunDir, trajs: dict[str, Trajectory], gt: Trajectory | None, rels: Any, scan_ref: Reference | None
) -> None:
    """Refuse a run with nothing to evaluate against, without trajectories, or whose ground truth is empty."""
    if gt is None and rels is None and scan_ref is None:
        raise InputError(
            f"{rd.path}: nothing to evaluate against: no trajectories/{GT}.tum in the run, no reference built from "
            f"its scans (`navscope reference {rd.path}`) and no relations file (pass --relations FILE)"
        )
    if not trajs:
        raise InputError(f"{rd.trajectories_dir}: no trajectories to evaluate")
    if gt is not None and not gt.valid.any():
        raise InputError(f"{rd.trajectory_path(GT)}: the ground truth has no pose")


def _evaluated_span(
    gt: Trajectory | None, trajs: dict[str, Trajectory], t0_raw: Any, scans_t: np.ndarray | None
) -> tuple[float, float]:
    """The span evaluated: where the ground truth and the scans both exist; without ground truth, from the first
    scan (run.json's ``t0_s``) to the solutions' last stamp."""
    t0 = (
        float(t0_raw)
        if isinstance(t0_raw, (int, float)) and not isinstance(t0_raw, bool) and math.isfinite(t0_raw)
        else None
    )
    if gt is not None:
        start = float(gt.t[gt.valid].min())
        end = float(gt.t[gt.valid].max())
        if t0 is not None:
            start = max(start, t0)
        if scans_t is not None:
            start, end = max(start, float(scans_t[0])), min(end, float(scans_t[-1]))
        return (start, end)
    others = [tr.t[tr.valid] for tr in trajs.values() if tr.valid.any()]
    if others:
        end = max(float(t.max()) for t in others)
        start = t0 if t0 is not None else min(float(t.min()) for t in others)
    else:
        start = end = t0 if t0 is not None else 0.0
    return (start, end)


def _result_header(
    gt: Trajectory | None,
    rels: Any,
    scan_ref: Reference | None,
    relations: Any,
    file_ref: dict[str, Any] | None,
    align: str,
    span: tuple[float, float],
) -> dict[str, Any]:
    """The evaluation's keys before the solutions: what it judged against and how (``file_ref``: the keys of a
    reference trajectory file, None without one)."""
    kind = "file" if file_ref is not None else GT
    result: dict[str, Any] = {
        "reference": kind if gt is not None else ("scans" if scan_ref is not None else "relations"),
        "align": align,
        # the error series: against the ground truth after first-pose alignment, else per scan pair against the
        # reference built from the scans
        "errors_align": "first" if gt is not None else "per-pair",
        "errors_kind": "accumulated" if gt is not None else ("per-pair" if scan_ref is not None else None),
        "relations_file": (
            str(Path(relations).resolve())
            if isinstance(relations, (str, Path))
            else getattr(relations, "path", None) or None
        ),
        "span_s": [span[0], span[1]],
        "solutions": {},
        **(file_ref or {}),
    }
    if scan_ref is not None:
        sm = scan_ref.summary
        result["scan_reference"] = {
            "path": REFERENCE,
            "headline": sm.headline(),
            "primary": sm.options.primary,
            "twin": sm.options.twin,
            "n_pairs": sm.n_pairs,
            "n_scored": sm.n_scored,
            "n_scored_t": sm.n_scored_t,
            "n_scored_r": sm.n_scored_r,
            "floor_m": sm.floor_m,
            "floor_deg": sm.floor_deg,
        }
    return result


def _failed_entry(tr: Trajectory, sol_meta: dict, span: tuple[float, float], ref_t: np.ndarray) -> dict[str, Any]:
    """A VO whose every scan match failed: its trajectory is the first guess's, whose accuracy is not the VO's."""
    why = sol_meta.get("failure")
    return {
        "n_samples": int(tr.valid.sum()),
        "status": "failed",
        "failure": why if isinstance(why, str) else "all its scan matches failed",
        "ate_m": None,
        "rpe": None,
        "kitti": None,
        "errors": None,
        "pairs": None,
        "relations": None,
        "completeness": metrics.completeness(tr, *span, ref_t=ref_t),
    }


@dataclass(frozen=True)
class _Against:
    """What a run's solutions are evaluated against, and how."""

    gt: Trajectory | None
    method: str
    t_offset: float
    t_max_diff: float
    align: str
    span: tuple[float, float]
    ref_t: np.ndarray
    scan_ref: Reference | None
    rels: Any


def _solution_entry(
    rd: RunDir,
    name: str,
    tr: Trajectory,
    sol_meta: Any,
    a: _Against,
    reference: Any,
    relations_tol: float,
    relations_match: str,
    pending: list[tuple[Path, dict]],
) -> dict[str, Any]:
    """One solution's evaluation: against the ground truth (or the reference file), the per-pair reference
    built from the scans and the relations; the error series it writes are appended to ``pending``."""
    entry: dict[str, Any] = {"n_samples": int(tr.valid.sum())}
    if a.gt is not None and (name != GT or reference is not None):
        res, series = _evaluate_against_gt(
            _shifted(tr, a.t_offset), a.gt, a.align, a.span, a.ref_t, a.method, a.t_max_diff
        )
        entry.update(res)
        pending.append((rd.errors_path(name), series))
        entry["errors"] = rd.errors_entry(name)
    else:
        entry.update(
            {
                "ate_m": None,
                "rpe": None,
                "kitti": None,
                "errors": None,
                "completeness": metrics.completeness(tr, *a.span, ref_t=a.ref_t),
            }
        )
    entry["pairs"] = None
    if a.scan_ref is not None and name != GT:
        variant = sol_meta.get("variant") if isinstance(sol_meta, dict) else None
        pres, pseries = _evaluate_against_reference(tr, a.scan_ref, variant, name)
        entry["pairs"] = pres
        if a.gt is None:
            entry["rpe"] = pres["rpe"]
            pending.append((rd.errors_path(name), pseries))
            entry["errors"] = rd.errors_entry(name)
    entry["relations"] = None
    if a.rels is not None:
        entry["relations"] = metrics.relations_metric(
            tr, a.rels.t1, a.rels.t2, a.rels.rel, tol=relations_tol, match=relations_match
        )
    return entry


def _check_relations_matched(
    result: dict, rels: Any, relations: Any, relations_tol: float, relations_match: str
) -> None:
    """Refuse a relations file none of whose relations matched a pose of any solution (another log's file)."""
    if rels is not None and len(rels):
        matched = {n: int((e.get("relations") or {}).get("matched") or 0) for n, e in result["solutions"].items()}
        if matched and not any(matched.values()):
            raise InputError(
                f"{result['relations_file'] or relations}: none of its {len(rels)} relations matched a pose of any "
                f"solution within {relations_tol:g} s ({relations_match} matching): a relations file of another "
                "log, or another clock; the run's earlier evaluation.json is kept (try --relations-match "
                "interpolate or a larger --relations-tol if it is this log's file)"
            )
