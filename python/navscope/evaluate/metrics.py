"""Trajectory metrics: association, alignment, error series, ATE, RPE, KITTI segments, relations, completeness.

Pure functions on :class:`navscope.trajectory.Trajectory` and on (N, 3) arrays of SE(2) poses ``(x, y, theta)``.
The definitions follow the reference tools (see docs/algorithms.md 7):

- APE / ATE (evo, TUM): after alignment, ``e_i = ||p_est,i - p_ref,i||``; statistics rmse, mean, median,
  population std (ddof 0), min, max.
- RPE (evo): ``E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` with Q the reference and P the estimate; translational error
  ``||t(E_ij)||``, rotational ``|angle(E_ij)|``. Pairs by frames, metres (path length, chosen on the estimate
  as evo does by default) or seconds (the same rules on elapsed time).
- KITTI segments (devkit ``calcSequenceErrors``): ``E = (P_f^-1 P_l)^-1 (Q_f^-1 Q_l)``, ``t_err = ||t(E)|| / L``,
  ``r_err = |angle(E)| / L``, segments start every ``step`` frames, ``l`` = first index with
  ``d[l] > d[f] + L`` on the reference's path length.
- Relations (Kuemmerle et al. 2009): a relation ``(t1, t2, rel)`` is the pose at t2 in the frame at t1; its error is
  ``inverse(rel) * (inverse(P(t1)) * P(t2))``, reported as mean, std (population) and max of ``|t|`` (m) and
  ``|angle|`` (deg), over local relations (span <= 10 s) and over all.
- Field names carry their unit (``_m``, ``_deg``, ``_s``, ``_m2``, ``_deg2``, ``_pct``, ``_deg_per_m``);
  counts and fractions carry none.
- KITTI lengths: 100..800 m for reference paths of at least 200 m; shorter runs use 10..50 % of the path
  (see :func:`kitti_lengths`).
- Completeness: the share of the reference's instants (or of time) at which a valid estimate exists (see
  :func:`completeness`).

Heading errors are wrapped to [-pi, pi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navscope.trajectory import Trajectory, compose, inverse, relative, wrap_angle

__all__ = [
    "Association",
    "associate",
    "umeyama_se2",
    "alignment_transform",
    "align",
    "error_series",
    "stats",
    "ate",
    "rpe_pairs",
    "rpe",
    "kitti_lengths",
    "reference_motion",
    "SHORT_EXTENT_M",
    "kitti_segments",
    "match_stamps",
    "relations_errors",
    "relations_metric",
    "rpe_errors",
    "interpolate_poses",
    "default_max_gap",
    "completeness",
    "LOCAL_SPAN",
    "KITTI_LENGTHS",
]

#: relations spanning at most this many seconds are "local" (Kuemmerle et al. 2009 neighbouring relations)
LOCAL_SPAN = 10.0
#: the KITTI devkit's segment lengths (m)
KITTI_LENGTHS = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
#: below this reference path length (m) the KITTI lengths are replaced by 10..50 % of the path (see kitti_lengths)
KITTI_MIN_PATH = 200.0


# --------------------------------------------------------------------------------------------- association
@dataclass
class Association:
    """Estimate and reference poses paired at common times.

    ``t`` (M,), ``est`` and ``ref`` (M, 3), ``est_index`` (M,) = index into the estimate trajectory,
    ``n_candidates`` = number of valid estimate samples that were considered.
    """

    t: np.ndarray
    est: np.ndarray
    ref: np.ndarray
    est_index: np.ndarray
    method: str
    n_candidates: int

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def with_est(self, est: np.ndarray) -> Association:
        return Association(
            self.t, np.asarray(est, dtype=float), self.ref, self.est_index, self.method, self.n_candidates
        )


def _sorted_unique(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Valid samples of ``traj`` in increasing time, duplicate stamps dropped (first in file order kept)."""
    t = traj.t[traj.valid]
    p = traj.poses[traj.valid]
    order = np.argsort(t, kind="stable")
    t, p = t[order], p[order]
    if t.size > 1:
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, p = t[keep], p[keep]
    return t, p


def default_max_gap(t: np.ndarray) -> float:
    """Largest reference gap across which we interpolate by default: 5 x the median period (at least 0.1 s)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return 0.1
    d = np.diff(np.sort(t))
    d = d[d > 0]
    med = float(np.median(d)) if d.size else 0.0
    return max(5.0 * med, 0.1)


def interpolate_poses(t_ref: np.ndarray, p_ref: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of position and unwrapped heading at ``t`` (``t_ref`` increasing)."""
    th = np.unwrap(p_ref[:, 2])
    x = np.interp(t, t_ref, p_ref[:, 0])
    y = np.interp(t, t_ref, p_ref[:, 1])
    a = np.interp(t, t_ref, th)
    return np.stack([x, y, wrap_angle(a)], axis=-1)


def associate(
    est: Trajectory,
    ref: Trajectory,
    method: str = "interpolate",
    max_gap: float | None = None,
    max_diff: float = 0.01,
) -> Association:
    """Pair the estimate's valid samples with the reference.

    ``method="interpolate"``: the reference is interpolated at each estimate stamp that lies within the
    reference's span and whose bracketing reference samples are at most ``max_gap`` s apart (default
    :func:`default_max_gap` of the reference). ``method="nearest"``: evo's nearest-stamp association
    (``evo.core.sync.matching_time_indices``): each estimate stamp takes the nearest reference stamp within
    ``max_diff`` s (ties go to the earlier stamp), without interpolation.
    """
    vi = np.flatnonzero(est.valid)
    te = est.t[vi]
    tr, pr = _sorted_unique(ref)
    empty = Association(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=int), method, int(vi.size))
    if tr.size == 0 or te.size == 0:
        return empty
    if method == "interpolate":
        gap = default_max_gap(tr) if max_gap is None else float(max_gap)
        inside = (te >= tr[0]) & (te <= tr[-1])
        k = np.clip(np.searchsorted(tr, te, side="right"), 1, max(tr.size - 1, 1))
        if tr.size == 1:
            ok = inside
        else:
            exact = (te == tr[k - 1]) | (te == tr[k])
            ok = inside & ((tr[k] - tr[k - 1] <= gap) | exact)
        sel = vi[ok]
        t = est.t[sel]
        rp = interpolate_poses(tr, pr, t) if tr.size > 1 else np.repeat(pr, t.size, axis=0)
        return Association(t, est.poses[sel].copy(), rp, sel, method, int(vi.size))
    if method == "nearest":
        idx = np.searchsorted(tr, te, side="right")
        idx = np.clip(idx, 0, tr.size - 1)
        diff_ub = tr[idx] - te
        lb = np.clip(idx - 1, 0, tr.size - 1)
        diff_lb = np.where(idx > 0, te - tr[lb], np.inf)
        in_range = (te >= tr[0] - max_diff) & (te <= tr[-1] + max_diff)
        take_ub = (np.abs(diff_ub) <= max_diff) & (diff_ub < diff_lb)
        take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= np.abs(diff_ub))
        ok = in_range & (take_ub | take_lb)
        ridx = np.where(take_ub, idx, lb)[ok]
        sel = vi[ok]
        return Association(est.t[sel], est.poses[sel].copy(), pr[ridx].copy(), sel, method, int(vi.size))
    raise ValueError(f"unknown association method {method!r} (interpolate or nearest)")


# --------------------------------------------------------------------------------------------- alignment
def umeyama_se2(src_xy: np.ndarray, dst_xy: np.ndarray) -> np.ndarray:
    """The rigid planar transform ``T = (x, y, phi)`` minimising ``sum ||dst_i - (R src_i + t)||^2``.

    Umeyama (1991) / Horn without scale, on positions only, as evo's SE(3) alignment restricted to the plane
    (closed form: ``phi = atan2(S_xy - S_yx, S_xx + S_yy)`` on the centred cross-covariance).
    Raises ValueError when the points do not fix a rotation (fewer than 2 distinct points).
    """
    src = np.asarray(src_xy, dtype=float).reshape(-1, 2)
    dst = np.asarray(dst_xy, dtype=float).reshape(-1, 2)
    if src.shape != dst.shape or src.shape[0] == 0:
        raise ValueError("alignment needs two equally long, non-empty point sets")
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    sxx = float(np.dot(a[:, 0], b[:, 0]))
    sxy = float(np.dot(a[:, 0], b[:, 1]))
    syx = float(np.dot(a[:, 1], b[:, 0]))
    syy = float(np.dot(a[:, 1], b[:, 1]))
    if max(abs(sxy - syx), abs(sxx + syy)) <= 1e-300 or not np.any(np.abs(a) > 0):
        raise ValueError("degenerate point set: alignment is not determined")
    phi = float(np.arctan2(sxy - syx, sxx + syy))
    c, s = np.cos(phi), np.sin(phi)
    t = md - np.array([c * ms[0] - s * ms[1], s * ms[0] + c * ms[1]])
    return np.array([t[0], t[1], phi])


#: a reference whose positions spread less than this (m, the RMS distance from their centroid) is too short to
#: align or to normalise: an se2 fit's rotation is fixed by the positions' spread (a fit to a point turns the
#: estimate anywhere) and a share of the path divides by about nothing. A straight drive of 0.87 m spreads 0.25 m.
SHORT_EXTENT_M = 0.25


def reference_motion(ref: np.ndarray) -> dict:
    """How far the reference poses (M, 3) moved: ``path_length_m`` (the sum of their steps), ``extent_m`` (the
    RMS distance of their positions from their centroid) and ``short`` (``extent_m`` < :data:`SHORT_EXTENT_M`:
    no se2 alignment and no error as a share of the path; the errors are absolute)."""
    xy = np.asarray(ref, dtype=float).reshape(-1, 3)[:, :2]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if xy.shape[0] == 0:
        return {"path_length_m": 0.0, "extent_m": 0.0, "short": True, "short_below_m": SHORT_EXTENT_M}
    extent = float(np.sqrt(np.mean(np.sum((xy - xy.mean(axis=0)) ** 2, axis=1))))
    path = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if xy.shape[0] > 1 else 0.0
    return {
        "path_length_m": path,
        "extent_m": extent,
        "short": extent < SHORT_EXTENT_M,
        "short_below_m": SHORT_EXTENT_M,
    }


def alignment_transform(assoc: Association, mode: str = "se2") -> np.ndarray:
    """The world-frame correction applied to the estimate: ``none`` = identity, ``first`` = ``Q_0 P_0^-1``
    (evo's ``--align_origin``), ``se2`` = :func:`umeyama_se2` of estimate onto reference positions (falls back
    to ``first`` when the positions are degenerate, e.g. a robot that never moved)."""
    if mode == "none" or len(assoc) == 0:
        return np.zeros(3)
    if mode == "first":
        return compose(assoc.ref[0], inverse(assoc.est[0]))
    if mode == "se2":
        try:
            return umeyama_se2(assoc.est[:, :2], assoc.ref[:, :2])
        except ValueError:
            return compose(assoc.ref[0], inverse(assoc.est[0]))
    raise ValueError(f"unknown alignment {mode!r} (none, first or se2)")


def align(assoc: Association, mode: str = "se2") -> tuple[Association, np.ndarray]:
    """The association with the estimate left-multiplied by :func:`alignment_transform`, and that transform."""
    T = alignment_transform(assoc, mode)
    if len(assoc) == 0:
        return assoc, T
    return assoc.with_est(compose(T, assoc.est)), T


# --------------------------------------------------------------------------------------------- errors
def error_series(est: np.ndarray, ref: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample errors of ``est`` against ``ref`` (both (M, 3)).

    ``err_long_m``, ``err_lat_m``: translation of ``inverse(ref) * est`` (along and across the reference robot's
    heading); ``err_x_m``, ``err_y_m``: ``est - ref`` in the world; ``err_pos_m``: their norm; ``err_heading_deg``:
    ``wrap(theta_est - theta_ref)`` in degrees (the columns of ``errors/<solution>.parquet``).
    """
    est = np.asarray(est, dtype=float).reshape(-1, 3)
    ref = np.asarray(ref, dtype=float).reshape(-1, 3)
    rel = relative(ref, est)
    dx = est[:, 0] - ref[:, 0]
    dy = est[:, 1] - ref[:, 1]
    return {
        "err_long_m": rel[:, 0],
        "err_lat_m": rel[:, 1],
        "err_x_m": dx,
        "err_y_m": dy,
        "err_pos_m": np.hypot(dx, dy),
        "err_heading_deg": np.degrees(wrap_angle(est[:, 2] - ref[:, 2])),
    }


def stats(values) -> dict[str, float]:
    """rmse, mean, median, std (population, ddof 0, as evo), min, max; NaN for an empty series."""
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size == 0:
        return {k: float("nan") for k in ("rmse", "mean", "median", "std", "min", "max")}
    return {
        "rmse": float(np.sqrt(np.mean(v * v))),
        "mean": float(np.mean(v)),
        "median": float(np.median(v)),
        "std": float(np.std(v)),
        "min": float(np.min(v)),
        "max": float(np.max(v)),
    }


def pair_errors(est_rel: np.ndarray, ref_rel: np.ndarray) -> dict[str, np.ndarray]:
    """Per-pair errors of relative motions (K, 3) against reference ones, in the earlier pose's frame:
    ``E = ref^-1 est``; ``err_long_m`` (along track, E's x), ``err_lat_m`` (across track, E's y), ``err_pos_m``
    (their norm) and ``err_heading_deg``."""
    e = relative(np.asarray(ref_rel, dtype=float).reshape(-1, 3), np.asarray(est_rel, dtype=float).reshape(-1, 3))
    return {
        "err_long_m": e[:, 0],
        "err_lat_m": e[:, 1],
        "err_pos_m": np.hypot(e[:, 0], e[:, 1]),
        "err_heading_deg": np.degrees(e[:, 2]),
    }


def percentile_stats(values) -> dict[str, float]:
    """:func:`stats` plus p90 and p99 (NaN for an empty series)."""
    v = np.asarray(values, dtype=float).reshape(-1)
    out = stats(v)
    out["p90"], out["p99"] = (float(x) for x in np.percentile(v, [90, 99])) if v.size else (float("nan"),) * 2
    return out


def ate(assoc: Association, align_mode: str = "se2") -> dict:
    """Absolute trajectory error after alignment: stats of the position error (``trans_m``), of |heading error|
    (``rot_deg``), the alignment used, its ``transform`` (x m, y m, phi rad: an SE(2) pose, for
    :func:`navscope.trajectory.compose`) and the number of associated samples."""
    aligned, T = align(assoc, align_mode)
    e = error_series(aligned.est, aligned.ref)
    return {
        "trans_m": stats(e["err_pos_m"]),
        "rot_deg": stats(np.abs(e["err_heading_deg"])),
        "align": align_mode,
        "transform": [float(v) for v in T],
        "n": len(assoc),
    }


# --------------------------------------------------------------------------------------------- RPE
_UNITS = {
    "f": "frames",
    "frames": "frames",
    "m": "metres",
    "metres": "metres",
    "meters": "metres",
    "s": "seconds",
    "seconds": "seconds",
}


#: the key of an RPE result's pair spacing, by unit (the key names the unit)
_DELTA_KEYS = {"frames": "delta_frames", "seconds": "delta_s", "metres": "delta_m"}


def rpe_pairs(
    poses: np.ndarray, t: np.ndarray, delta: float, unit: str = "frames", all_pairs: bool = False, rel_tol: float = 0.1
) -> np.ndarray:
    """Index pairs (K, 2) as evo's ``id_pairs_from_delta``.

    frames: consecutive ``(0, d), (d, 2d), ...``; all pairs ``(i, i + d)``. metres / seconds: consecutive mode
    accumulates the path length (elapsed time) from the last cut and cuts when it reaches ``delta``; all-pairs
    mode takes, for every i, the j > i whose distance (time) from i is closest to ``delta`` and keeps it when
    within ``rel_tol * delta``.
    """
    unit = _UNITS.get(unit, unit)
    n = int(np.asarray(poses).shape[0])
    if n < 2:
        return np.zeros((0, 2), dtype=int)
    if unit == "frames":
        d = int(delta)
        if d < 1:
            raise ValueError("frames delta must be >= 1")
        if all_pairs:
            first = np.arange(0, n - d)
            return np.column_stack([first, first + d]).astype(int)
        every = np.arange(0, n, d)
        return np.column_stack([every[:-1], every[1:]]).astype(int)
    if unit == "metres":
        steps = np.linalg.norm(np.diff(np.asarray(poses, dtype=float)[:, :2], axis=0), axis=1)
    elif unit == "seconds":
        steps = np.diff(np.asarray(t, dtype=float))
    else:
        raise ValueError(f"unknown RPE unit {unit!r} (frames, metres or seconds)")
    delta = float(delta)
    if all_pairs:
        acc = np.concatenate([[0.0], np.cumsum(steps)])
        tol = delta * rel_tol
        out = []
        for i in range(n - 1):
            rest = acc[i + 1 :] - acc[i]
            k = int(np.argmin(np.abs(rest - delta)))
            if abs(rest[k] - delta) <= tol:
                out.append((i, i + 1 + k))
        return np.asarray(out, dtype=int).reshape(-1, 2)
    ids = [0]
    cur = 0.0
    for i in range(1, n):
        cur += float(steps[i - 1])
        if cur >= delta:
            ids.append(i)
            cur = 0.0
    idx = np.asarray(ids, dtype=int)
    return np.column_stack([idx[:-1], idx[1:]]).astype(int)


def rpe(
    est: np.ndarray,
    ref: np.ndarray,
    t: np.ndarray,
    delta: float = 1,
    unit: str = "frames",
    all_pairs: bool = False,
    rel_tol: float = 0.1,
    pairs_from: str = "estimate",
) -> dict:
    """Relative pose error (evo): stats of ``||t(E_ij)||`` (``trans_m``) and ``|angle(E_ij)|`` (``rot_deg``) with
    ``E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` over the pairs of :func:`rpe_pairs` (chosen on the estimate by
    default, as evo does; ``pairs_from="reference"`` chooses them on the reference). The pair spacing is
    ``delta_frames``, ``delta_s`` or ``delta_m`` by ``unit``."""
    est = np.asarray(est, dtype=float).reshape(-1, 3)
    ref = np.asarray(ref, dtype=float).reshape(-1, 3)
    base = est if pairs_from == "estimate" else ref
    pairs = rpe_pairs(base, t, delta, unit, all_pairs, rel_tol)
    trans, rot = rpe_errors(est, ref, pairs)
    unit = _UNITS.get(unit, unit)
    return {
        _DELTA_KEYS.get(unit, "delta"): int(delta) if unit == "frames" else float(delta),
        "unit": unit,
        "all_pairs": bool(all_pairs),
        "n": int(pairs.shape[0]),
        "trans_m": stats(trans),
        "rot_deg": stats(np.degrees(rot)),
    }


def rpe_errors(est: np.ndarray, ref: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translational (m) and absolute rotational (rad) error of each pair ``(i, j)``."""
    if pairs.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    i, j = pairs[:, 0], pairs[:, 1]
    dq = relative(ref[i], ref[j])
    dp = relative(est[i], est[j])
    e = relative(dq, dp)
    return np.hypot(e[:, 0], e[:, 1]), np.abs(e[:, 2])


# --------------------------------------------------------------------------------------------- KITTI
def kitti_lengths(path_length: float) -> list[float]:
    """Segment lengths for a reference path of ``path_length`` m.

    At least 200 m: the KITTI devkit's 100, 200, ..., 800 m (those that fit in the path). Shorter runs use
    10, 20, 30, 40 and 50 % of the path length (rpg_trajectory_evaluation's default), rounded to 0.1 m;
    none below 0.5 m of path.
    """
    L = float(path_length)
    if L >= KITTI_MIN_PATH:
        return [x for x in KITTI_LENGTHS if x < L]
    if L < 0.5:
        return []
    return sorted({max(round(p * L, 1), 0.1) for p in (0.1, 0.2, 0.3, 0.4, 0.5)})


def kitti_segments(
    est: np.ndarray, ref: np.ndarray, lengths=None, step: int = 10, t=None, step_seconds: float | None = None
) -> dict:
    """KITTI-style segment errors (devkit ``calcSequenceErrors``, no alignment).

    Segments start every ``step`` samples (the devkit's 10 frames = 1 s at 10 Hz) or, with ``t`` and
    ``step_seconds``, at the first sample of every ``step_seconds`` interval (so that solutions at different
    rates get the same segments). Returns mean ``t_err`` in % and ``r_err`` in deg/m over all segments,
    per-length means, the lengths used and the number of segments; NaN where no segment fits.
    """
    est = np.asarray(est, dtype=float).reshape(-1, 3)
    ref = np.asarray(ref, dtype=float).reshape(-1, 3)
    if ref.shape[0] >= 2:
        d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ref[:, :2], axis=0), axis=1))])
    else:
        d = np.zeros(ref.shape[0])
    total = float(d[-1]) if d.size else 0.0
    lens = kitti_lengths(total) if lengths is None else [float(x) for x in lengths]
    t_all, r_all, per = [], [], {}
    if t is not None and step_seconds is not None and ref.shape[0] > 0:
        tt = np.asarray(t, dtype=float).reshape(-1)
        slot = np.floor((tt - tt[0]) / float(step_seconds))
        firsts = np.flatnonzero(np.concatenate([[True], slot[1:] > np.maximum.accumulate(slot)[:-1]]))
    else:
        firsts = np.arange(0, ref.shape[0], max(int(step), 1))
    for L in lens:
        last = np.searchsorted(d, d[firsts] + L, side="right")  # first index with d[last] > d[first] + L
        ok = last < d.size
        f, l = firsts[ok], last[ok]
        if f.size == 0:
            per[_len_key(L)] = {"length_m": L, "n": 0, "t_err_pct": float("nan"), "r_err_deg_per_m": float("nan")}
            continue
        dq = relative(ref[f], ref[l])
        dp = relative(est[f], est[l])
        e = relative(dp, dq)  # (P_f^-1 P_l)^-1 (Q_f^-1 Q_l)
        te = np.hypot(e[:, 0], e[:, 1]) / L
        re = np.abs(e[:, 2]) / L
        t_all.append(te)
        r_all.append(re)
        per[_len_key(L)] = {
            "length_m": L,
            "n": int(f.size),
            "t_err_pct": float(100.0 * te.mean()),
            "r_err_deg_per_m": float(np.degrees(re.mean())),
        }
    te = np.concatenate(t_all) if t_all else np.zeros(0)
    re = np.concatenate(r_all) if r_all else np.zeros(0)
    return {
        "t_err_pct": float(100.0 * te.mean()) if te.size else float("nan"),
        "r_err_deg_per_m": float(np.degrees(re.mean())) if re.size else float("nan"),
        "n_segments": int(te.size),
        "lengths_m": lens,
        "path_length_m": total,
        "step": int(step) if step_seconds is None or t is None else None,
        "step_s": float(step_seconds) if step_seconds is not None and t is not None else None,
        "per_length": per,
    }


def _len_key(L: float) -> str:
    return f"{L:g}"


# --------------------------------------------------------------------------------------------- relations
def match_stamps(t: np.ndarray, query: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """For each ``query`` time, the index into ``t`` of the nearest stamp within ``tol`` s, else -1.

    ``t`` may be in any order (real logs are processed in file order and their stamps may step back);
    among equal stamps the first in file order wins.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(query, dtype=float).reshape(-1)
    out = np.full(q.shape[0], -1, dtype=int)
    if t.size == 0 or q.size == 0:
        return out
    order = np.argsort(t, kind="stable")
    ts = t[order]
    k = np.searchsorted(ts, q, side="left")
    hi = np.clip(k, 0, ts.size - 1)
    lo = np.clip(k - 1, 0, ts.size - 1)
    dhi = np.abs(ts[hi] - q)
    dlo = np.abs(ts[lo] - q)
    # searchsorted(left) puts hi at the first of equal stamps; prefer lo only when strictly nearer
    best = np.where(dlo < dhi, lo, hi)
    dbest = np.minimum(dlo, dhi)
    ok = dbest <= tol
    if np.any(ok):
        # among equal stamps, take the first in file order (stable sort keeps file order within ties)
        bs = best[ok]
        first = np.searchsorted(ts, ts[bs], side="left")
        out[ok] = order[first]
    return out


def relations_errors(
    traj: Trajectory, t1, t2, rel, tol: float = 1e-3, match: str = "stamp", max_gap: float | None = None
) -> dict[str, np.ndarray]:
    """Per-relation errors of a trajectory: ``inverse(rel) * (inverse(P(t1)) * P(t2))``.

    ``match="stamp"``: ``P(t)`` is the valid pose whose stamp is within ``tol`` s of ``t`` (nearest; any stamp
    order). ``match="interpolate"``: ``P(t)`` interpolated between valid samples (sorted by time) at most
    ``max_gap`` s apart (default :func:`default_max_gap`), the way Cartographer's metric looks poses up.
    Returns ``matched`` (K,) bool, ``trans`` (m) and ``rot`` (rad, absolute) with NaN where unmatched, and
    ``span`` = ``t2 - t1``.
    """
    t1 = np.asarray(t1, dtype=float).reshape(-1)
    t2 = np.asarray(t2, dtype=float).reshape(-1)
    rel = np.asarray(rel, dtype=float).reshape(-1, 3)
    K = t1.shape[0]
    if match == "stamp":
        vi = np.flatnonzero(traj.valid)
        tv, pv = traj.t[vi], traj.poses[vi]
        i1 = match_stamps(tv, t1, tol)
        i2 = match_stamps(tv, t2, tol)
        ok = (i1 >= 0) & (i2 >= 0)
        p1 = np.where(ok[:, None], pv[np.maximum(i1, 0)], np.nan) if tv.size else np.full((K, 3), np.nan)
        p2 = np.where(ok[:, None], pv[np.maximum(i2, 0)], np.nan) if tv.size else np.full((K, 3), np.nan)
    elif match == "interpolate":
        ts, ps = _sorted_unique(traj)
        gap = default_max_gap(ts) if max_gap is None else float(max_gap)

        def lookup(q):
            if ts.size < 2:
                return np.zeros(q.shape[0], dtype=bool), np.full((q.shape[0], 3), np.nan)
            k = np.clip(np.searchsorted(ts, q, side="right"), 1, ts.size - 1)
            good = (q >= ts[0] - tol) & (q <= ts[-1] + tol)
            good &= (ts[k] - ts[k - 1] <= gap) | (np.abs(q - ts[k - 1]) <= tol) | (np.abs(q - ts[k]) <= tol)
            return good, interpolate_poses(ts, ps, np.clip(q, ts[0], ts[-1]))

        ok1, p1 = lookup(t1)
        ok2, p2 = lookup(t2)
        ok = ok1 & ok2
    else:
        raise ValueError(f"unknown relations matching {match!r} (stamp or interpolate)")
    trans = np.full(K, np.nan)
    rot = np.full(K, np.nan)
    if np.any(ok):
        e = compose(inverse(rel[ok]), relative(p1[ok], p2[ok]))
        trans[ok] = np.hypot(e[:, 0], e[:, 1])
        rot[ok] = np.abs(wrap_angle(e[:, 2]))
    return {"matched": ok, "trans": trans, "rot": rot, "span": t2 - t1}


def _mean_std_max(v: np.ndarray) -> dict[str, float]:
    if v.size == 0:
        return {"mean": float("nan"), "std": float("nan"), "max": float("nan")}
    return {"mean": float(v.mean()), "std": float(v.std()), "max": float(v.max())}


def relations_metric(
    traj: Trajectory,
    t1,
    t2,
    rel,
    tol: float = 1e-3,
    match: str = "stamp",
    local_span: float = LOCAL_SPAN,
    max_gap: float | None = None,
) -> dict:
    """The relations metric of Kuemmerle et al. (2009) over local relations (``|t2 - t1| <= local_span``) and
    all relations: counts, mean / std (population) / max of the translational (``trans_m``) and rotational
    (``rot_deg``) error, and the mean squared errors (``trans_sq_mean_m2``, ``rot_sq_mean_deg2``); the matching
    tolerance ``tolerance_s`` and the ``local_span_s``."""
    r = relations_errors(traj, t1, t2, rel, tol=tol, match=match, max_gap=max_gap)
    ok = r["matched"]
    out = {
        "n_relations": int(ok.size),
        "matched": int(ok.sum()),
        "matched_fraction": float(ok.sum() / ok.size) if ok.size else float("nan"),
        "tolerance_s": float(tol),
        "match": match,
        "local_span_s": float(local_span),
    }
    for name, sel in (("local", ok & (np.abs(r["span"]) <= local_span)), ("all", ok)):
        tr = r["trans"][sel]
        rd = np.degrees(r["rot"][sel])
        out[name] = {
            "n": int(sel.sum()),
            "trans_m": _mean_std_max(tr),
            "rot_deg": _mean_std_max(rd),
            "trans_sq_mean_m2": float(np.mean(tr * tr)) if tr.size else float("nan"),
            "rot_sq_mean_deg2": float(np.mean(rd * rd)) if rd.size else float("nan"),
        }
    return out


# --------------------------------------------------------------------------------------------- completeness
def completeness(est: Trajectory, t_start: float, t_end: float, max_gap: float | None = None, ref_t=None) -> float:
    """Share of ``[t_start, t_end]`` covered by a valid estimate.

    A valid sample holds until the next one when they are at most ``max_gap`` s apart (default 1.5 x the
    estimate's median period p), else for one period p; the last sample holds for p. So a single missing
    sample leaves a hole of one period, and a solution at any rate that delivers every sample covers the whole
    span; time before the first valid sample is not covered.

    With ``ref_t`` (the reference's stamps: ground truth, or the scans of a real log whose stamps have gaps of
    their own), the share is counted over those instants in the span instead of over continuous time, so that
    gaps of the data are not held against the solution: an instant is covered when a valid sample lies within
    p / 2 of it or it falls between two valid samples at most ``max_gap`` apart.
    """
    span = float(t_end) - float(t_start)
    tv = np.sort(est.t[est.valid])
    if tv.size == 0:
        return 0.0
    d = np.diff(tv)
    pos = d[d > 0]
    period = float(np.median(pos)) if pos.size else 0.0
    if max_gap is None:
        max_gap = 1.5 * period
    hold = np.append(np.where(d <= max_gap, d, min(period, max_gap)), period)
    if ref_t is not None:
        q = np.asarray(ref_t, dtype=float).reshape(-1)
        q = q[(q >= t_start) & (q <= t_end)]
        if q.size == 0:
            return float("nan")
        eps = 1e-6  # stamps of about 1e9 s (Unix time) carry about 1e-7 s of rounding
        # an instant is covered by a valid sample within half a period, or between two samples close enough
        k = np.searchsorted(tv, q, side="right")  # tv[k-1] <= q < tv[k]
        lo = np.clip(k - 1, 0, tv.size - 1)
        hi = np.clip(k, 0, tv.size - 1)
        near = np.minimum(np.abs(q - tv[lo]), np.abs(tv[hi] - q)) <= 0.5 * period + eps
        between = (k >= 1) & (k < tv.size) & (tv[hi] - tv[lo] <= max_gap + eps)
        return float(np.mean(near | between))
    if span <= 0:
        return 1.0
    a = np.clip(tv, t_start, t_end)
    b = np.clip(tv + hold, t_start, t_end)
    return float(min(np.sum(b - a) / span, 1.0))
