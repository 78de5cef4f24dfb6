"""Drill-down of one scan pair: every VO variant re-run on the pair, with its per-iteration trace, its
correspondences and its convergence towards the ground-truth relative pose.

The pair is (k-1, k): scan k is the data scan, scan k-1 the model; a pose maps data points into the model's
(laser) frame, as ``navscope.match`` returns it. When a variant's match fails, the run's own per-iteration table
(RUN/iterations/vo-<variant>.parquet) for that pair is shown instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from navscope import matching
from navscope.config import IcpParams
from navscope.trajectory import transform_points, wrap_angle

# trace columns read (the pose columns give the convergence profile) and those kept on the page
TRACE_COLUMNS = ("n_candidates", "n_valid", "dmax", "mean_dist", "median_dist", "x", "y", "theta")
PAGE_TRACE_COLUMNS = ("n_candidates", "n_valid", "dmax", "mean_dist")


def scan_points(ranges: np.ndarray, angles: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """(B, 2) points in the laser frame; invalid beams are NaN rows (scan order is kept)."""
    r = np.asarray(ranges, dtype=float).copy()
    with np.errstate(invalid="ignore"):
        bad = ~(np.isfinite(r) & (r > range_min) & (r < range_max))
    r[bad] = np.nan
    return np.column_stack([r * np.cos(angles), r * np.sin(angles)])


def available_variants() -> tuple[list[str], Any]:
    """The core's variant names and its ``match`` function."""
    return list(matching.VARIANTS), matching.match


def associate(data_xy: np.ndarray, model_xy: np.ndarray, pose, dmax: float, interp: bool) -> np.ndarray:
    """Correspondences of the data points (moved by ``pose``) with the model, kept when within ``dmax``.

    Nearest model point for point-to-point variants; for the interpolating ones the projection onto the
    segment from the nearest point to its neighbour along the scan (the better of the two neighbours).
    Returns an (K, 3) int array of rows ``[i, qx_cm, qy_cm]``: ``i`` the data beam index, q in the model frame
    (centimetres).
    """
    from scipy.spatial import cKDTree

    dv = np.flatnonzero(np.all(np.isfinite(data_xy), axis=1))
    mv = np.flatnonzero(np.all(np.isfinite(model_xy), axis=1))
    if dv.size == 0 or mv.size < 2:
        return np.zeros((0, 3), dtype=np.int64)
    p = transform_points(np.asarray(pose, dtype=float), data_xy[dv])
    m = model_xy[mv]
    tree = cKDTree(m)
    dist, j = tree.query(p)
    q = m[j].copy()
    if interp:
        best = dist.copy()
        for step in (-1, 1):
            jn = j + step
            ok = (jn >= 0) & (jn < m.shape[0])
            jn = np.clip(jn, 0, m.shape[0] - 1)
            # neighbours along the scan must be adjacent beams (no gap of invalid beams)
            adjacent = ok & (np.abs(mv[jn] - mv[j]) == 1)
            a = m[j]
            b = m[jn]
            ab = b - a
            den = np.einsum("ij,ij->i", ab, ab)
            with np.errstate(invalid="ignore", divide="ignore"):
                u = np.einsum("ij,ij->i", p - a, ab) / den
            # reject segments that jump between surfaces (longer than 0.5 m)
            use = adjacent & (den > 0) & (den < 0.25) & (u > 0) & (u < 1)
            c = a + np.where(use, u, 0.0)[:, None] * ab
            d = np.linalg.norm(p - c, axis=1)
            better = use & (d < best)
            q[better] = c[better]
            best[better] = d[better]
        dist = best
    keep = dist <= dmax
    return np.column_stack([dv[keep], np.round(q[keep] * 100.0)]).astype(np.int64)


def pack_pairs(pairs: np.ndarray) -> dict[str, Any]:
    """Correspondences as base64 int16 triplets (beam index, qx cm, qy cm): a few kB per scan pair."""
    import base64

    a = np.clip(np.asarray(pairs, dtype=np.int64).reshape(-1, 3), -32768, 32767).astype("<i2")
    return {"dtype": "i16", "shape": list(a.shape), "b64": base64.b64encode(a.tobytes()).decode("ascii")}


def _trace_columns(trace: Any) -> dict[str, np.ndarray]:
    cols: dict[str, np.ndarray] = {}
    if trace is None:
        return cols
    for c in TRACE_COLUMNS:
        try:
            v = trace[c]
        except (KeyError, IndexError, TypeError):
            v = getattr(trace, c, None)
        if v is not None:
            cols[c] = np.asarray(v, dtype=float).reshape(-1)
    return cols


def _errors_to(reference, guess, cols: dict[str, np.ndarray]) -> tuple[list[float], list[float]] | None:
    """Translation and rotation error to the reference for the guess (iteration 0) and each iteration."""
    if reference is None or not all(k in cols for k in ("x", "y", "theta")):
        return None
    ref = np.asarray(reference, dtype=float)
    xs = np.concatenate([[guess[0]], cols["x"]])
    ys = np.concatenate([[guess[1]], cols["y"]])
    ts = np.concatenate([[guess[2]], cols["theta"]])
    et = np.hypot(xs - ref[0], ys - ref[1])
    er = np.abs(wrap_angle(ts - ref[2]))
    return [float(v) for v in et], [float(v) for v in er]


def _rounded(a: np.ndarray, digits: int = 5) -> list[float | None]:
    return [None if not np.isfinite(v) else float(f"{v:.{digits}g}") for v in np.asarray(a, dtype=float)]


def drill_pair(
    k: int,
    ranges: np.ndarray,
    t: np.ndarray,
    angles: np.ndarray,
    range_min: float,
    range_max: float,
    guess,
    reference,
    variants: list[str],
    match_fn,
    run_iterations: dict[str, dict[str, np.ndarray]],
    run_diagnostics: dict[str, dict[str, np.ndarray]],
    params: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Everything the page draws for the pair (k-1, k)."""
    model = scan_points(ranges[k - 1], angles, range_min, range_max)
    data = scan_points(ranges[k], angles, range_min, range_max)
    guess = [float(v) for v in guess]
    out: dict[str, Any] = {
        "k": int(k),
        "t": float(t[k]),
        "t_prev": float(t[k - 1]),
        "guess": guess,
        "reference": None if reference is None else [float(v) for v in reference],
        "variants": {},
    }
    for variant in variants:
        interp = not variant.startswith("nn")
        entry: dict[str, Any] | None = None
        if match_fn is not None:
            try:
                kw = dict((params or {}).get(f"vo-{variant}") or {})
                try:
                    r = match_fn(data, model, variant=variant, guess=tuple(guess), **kw)
                except (TypeError, ValueError):
                    if not kw:
                        raise
                    r = match_fn(data, model, variant=variant, guess=tuple(guess))  # parameters of another version
                cols = _trace_columns(getattr(r, "trace", None))
                pose = [float(v) for v in r.pose]
                entry = {
                    "source": "match",
                    "pose": pose,
                    "converged": bool(r.converged),
                    "reason": str(r.reason),
                    "iterations": int(r.iterations),
                    "n_valid": int(r.n_valid),
                    "n_points": int(getattr(r, "n_points", 0)),
                    "residual": float(r.residual) if np.isfinite(r.residual) else None,
                    "condition": float(r.condition) if np.isfinite(getattr(r, "condition", np.nan)) else None,
                }
                dm = getattr(r, "dmax", None)
                if dm is not None and np.isfinite(dm):
                    entry["dmax"] = float(dm)
            except Exception as exc:  # a failed match is shown, not fatal
                entry = {"source": "match", "error": f"{type(exc).__name__}: {exc}"}
                cols = {}
        if entry is None or "error" in entry:
            # the run's own record of this pair for the solution vo-<variant>
            it = run_iterations.get(f"vo-{variant}")
            dg = run_diagnostics.get(f"vo-{variant}")
            sel = None
            if it is not None and "t" in it:
                sel = np.abs(np.asarray(it["t"], dtype=float) - t[k]) < 1e-6
            elif it is not None and "pair" in it:
                sel = np.asarray(it["pair"]) == k - 1
            if it is not None and sel is not None and sel.any():
                order = np.argsort(it["iteration"][sel]) if "iteration" in it else slice(None)
                cols = {c: it[c][sel][order] for c in TRACE_COLUMNS if c in it}
                pose = [float(cols["x"][-1]), float(cols["y"][-1]), float(cols["theta"][-1])] if "x" in cols else guess
                entry = {"source": "run", "pose": pose, "iterations": int(np.count_nonzero(sel))}
                if dg is not None and ("t" in dg or "pair" in dg):
                    row = (
                        np.flatnonzero(np.abs(np.asarray(dg["t"], dtype=float) - t[k]) < 1e-6)
                        if "t" in dg
                        else np.flatnonzero(np.asarray(dg["pair"]) == k - 1)
                    )
                    if row.size:
                        r0 = int(row[0])
                        for c in ("converged", "reason", "n_valid", "n_points", "residual", "condition"):
                            if c in dg:
                                v = dg[c][r0]
                                entry[c] = v.item() if hasattr(v, "item") else v
                        if all(c in dg for c in ("dx", "dy", "dtheta")):
                            entry["pose"] = [float(dg["dx"][r0]), float(dg["dy"][r0]), float(dg["dtheta"][r0])]
        if entry is None or "pose" not in entry:
            out["variants"][variant] = entry or {"source": "none", "error": "no core and no run record for this pair"}
            continue
        if entry.get("residual") is not None and not np.isfinite(float(entry["residual"])):
            entry["residual"] = None
        entry["trace"] = {c: _rounded(v, 4) for c, v in cols.items() if c in PAGE_TRACE_COLUMNS}
        errs = _errors_to(reference, guess, cols)
        if errs is not None:
            entry["err_t"] = [float(f"{v:.4g}") for v in errs[0]]
            entry["err_r"] = [float(f"{v:.4g}") for v in errs[1]]
        if reference is not None:
            d = np.asarray(reference, dtype=float)
            entry["final_err_t"] = float(np.hypot(entry["pose"][0] - d[0], entry["pose"][1] - d[1]))
            entry["final_err_r"] = float(abs(wrap_angle(entry["pose"][2] - d[2])))
        if entry.get("dmax") is not None:
            dmax_final = float(entry["dmax"])
        elif "dmax" in cols and cols["dmax"].size and np.isfinite(cols["dmax"][-1]):
            dmax_final = float(cols["dmax"][-1])
        else:  # no threshold recorded: the core's default static threshold
            dmax_final = float(IcpParams.model_fields["dmax"].default)
        dmax_first = (
            float(cols["dmax"][0])
            if "dmax" in cols and cols["dmax"].size and np.isfinite(cols["dmax"][0])
            else dmax_final
        )
        entry["corr_final"] = pack_pairs(associate(data, model, entry["pose"], dmax_final, interp))
        entry["corr_first"] = pack_pairs(associate(data, model, guess, dmax_first, interp))
        out["variants"][variant] = entry
    return out
