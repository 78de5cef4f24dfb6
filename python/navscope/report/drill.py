"""Drill-down of one scan pair: the pair study (:mod:`navscope.analysis.pair`) as the page draws it: every VO
variant re-run by the core on the pair with the run's own parameters (``run.json``), its per-iteration trace,
the correspondences the matcher made (those of its first iteration, from the guess, and those of the final
association) and its convergence towards the ground-truth relative pose.

The pair is (k-1, k): scan k is the data scan, scan k-1 the model; a pose maps data points into the model's
(laser) frame, as ``navscope.match`` returns it. When the core refuses a variant's match (its error is shown),
the run's own per-iteration record of the pair (RUN/iterations/vo-<variant>.parquet) is shown instead, without
correspondences (a run does not record them).
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np

from navscope.analysis.pair import PairStudy, VariantStudy, errors_to, scan_xy, study_pair
from navscope.icp import matching

# trace columns read (the pose columns give the convergence profile) and those kept on the page
TRACE_COLUMNS = ("n_candidates", "n_valid", "dmax", "mean_dist", "median_dist", "x", "y", "theta")
PAGE_TRACE_COLUMNS = ("n_candidates", "n_valid", "dmax", "mean_dist")


def available_variants() -> tuple[list[str], Any]:
    """The core's variant names and its ``match`` function."""
    return list(matching.VARIANTS), matching.match


def core_pairs(corr: dict[str, np.ndarray]) -> np.ndarray:
    """The core's correspondences as (K, 3) int rows ``[data beam, qx_cm, qy_cm]`` (q: the point the data
    point is pulled towards, model frame, centimetres)."""
    if not corr or corr["data_row"].size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    q = np.column_stack([corr["target_x"], corr["target_y"]])
    return np.column_stack([corr["data_row"], np.round(q * 100.0)]).astype(np.int64)


def pack_pairs(pairs: np.ndarray) -> dict[str, Any]:
    """Correspondences as base64 int16 triplets (beam index, qx cm, qy cm): a few kB per scan pair."""
    a = np.clip(np.asarray(pairs, dtype=np.int64).reshape(-1, 3), -32768, 32767).astype("<i2")
    return {"dtype": "i16", "shape": list(a.shape), "b64": base64.b64encode(a.tobytes()).decode("ascii")}


def _rounded(a: np.ndarray, digits: int = 5) -> list[float | None]:
    return [None if not np.isfinite(v) else float(f"{v:.{digits}g}") for v in np.asarray(a, dtype=float)]


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _matched(vs: VariantStudy) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A variant the core matched: its outcome, its trace and the correspondences it made."""
    r = vs.result
    assert r is not None
    entry: dict[str, Any] = {
        "source": "match",
        "pose": [float(v) for v in r.pose],
        "converged": bool(r.converged),
        "reason": str(r.reason),
        "iterations": int(r.iterations),
        "n_valid": int(r.n_valid),
        "n_points": int(r.n_points),
        "residual": _finite(r.residual),
        "condition": _finite(r.condition),
    }
    if np.isfinite(r.dmax):
        entry["dmax"] = float(r.dmax)
    return entry, vs.trace


def _run_record(
    variant: str, k: int, t: np.ndarray, guess: list[float], run_iterations: dict, run_diagnostics: dict
) -> tuple[dict[str, Any] | None, dict[str, np.ndarray]]:
    """The run's own record of the pair for the solution vo-<variant>: its iterations and its diagnostics."""
    it = run_iterations.get(f"vo-{variant}")
    dg = run_diagnostics.get(f"vo-{variant}")
    sel = None
    if it is not None and "t" in it:
        sel = np.abs(np.asarray(it["t"], dtype=float) - t[k]) < 1e-6
    elif it is not None and "pair" in it:
        sel = np.asarray(it["pair"]) == k - 1
    if it is None or sel is None or not sel.any():
        return None, {}
    order = np.argsort(it["iteration"][sel]) if "iteration" in it else slice(None)
    cols = {c: it[c][sel][order] for c in TRACE_COLUMNS if c in it}
    pose = [float(cols["x"][-1]), float(cols["y"][-1]), float(cols["theta"][-1])] if "x" in cols else guess
    entry: dict[str, Any] = {"source": "run", "pose": pose, "iterations": int(np.count_nonzero(sel))}
    if dg is None or ("t" not in dg and "pair" not in dg):
        return entry, cols
    if "t" in dg:
        row = np.flatnonzero(np.abs(np.asarray(dg["t"], dtype=float) - t[k]) < 1e-6)
    else:
        row = np.flatnonzero(np.asarray(dg["pair"]) == k - 1)
    if row.size:
        r0 = int(row[0])
        for c in ("converged", "reason", "n_valid", "n_points", "residual", "condition"):
            if c in dg:
                v = dg[c][r0]
                entry[c] = v.item() if hasattr(v, "item") else v
        if all(c in dg for c in ("dx", "dy", "dtheta")):
            entry["pose"] = [float(dg["dx"][r0]), float(dg["dy"][r0]), float(dg["dtheta"][r0])]
    if entry.get("residual") is not None and not np.isfinite(float(entry["residual"])):
        entry["residual"] = None
    return entry, cols


def _convergence(entry: dict[str, Any], cols: dict[str, np.ndarray], guess: list[float], reference) -> None:
    """The trace on the page and, with a reference, the error of the guess and of each iteration's estimate."""
    entry["trace"] = {c: _rounded(v, 4) for c, v in cols.items() if c in PAGE_TRACE_COLUMNS}
    if reference is None:
        return
    if all(c in cols for c in ("x", "y", "theta")):
        est = np.vstack(
            [np.asarray(guess, dtype=float)[None, :], np.column_stack([cols["x"], cols["y"], cols["theta"]])]
        )
        et, er = errors_to(reference, est)
        entry["err_t"] = [float(f"{v:.4g}") for v in et]
        entry["err_r"] = [float(f"{v:.4g}") for v in er]
    ft, fr = errors_to(reference, np.asarray(entry["pose"], dtype=float))
    entry["final_err_t"] = float(ft[0])
    entry["final_err_r"] = float(fr[0])


def _variant_entry(
    variant: str,
    study: PairStudy | None,
    k: int,
    t: np.ndarray,
    guess: list[float],
    reference,
    run_iterations: dict,
    run_diagnostics: dict,
) -> dict[str, Any]:
    vs = study.variants.get(variant) if study is not None else None
    if vs is not None and vs.result is not None:
        entry, cols = _matched(vs)
    else:
        rec, cols = _run_record(variant, k, t, guess, run_iterations, run_diagnostics)
        if rec is None:
            why = vs.error if vs is not None else "no core and no run record for this pair"
            return {"source": "match" if vs is not None else "none", "error": why}
        entry = rec
        if vs is not None:
            entry["error"] = vs.error  # why the core did not re-run it
    _convergence(entry, cols, guess, reference)
    if vs is not None and vs.result is not None:
        entry["corr_final"] = pack_pairs(core_pairs(vs.correspondences(0)))
        entry["corr_first"] = pack_pairs(core_pairs(vs.correspondences(1)))
    return entry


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
    """Everything the page draws for the pair (k-1, k): the pair study of ``variants`` from ``guess``, each
    variant with the run's parameters of its solution (``params["vo-<variant>"]``); ``match_fn`` None: the
    core is not there, the run's own records alone."""
    model = scan_xy(ranges[k - 1], angles, range_min, range_max)
    data = scan_xy(ranges[k], angles, range_min, range_max)
    guess = [float(v) for v in guess]
    out: dict[str, Any] = {
        "k": int(k),
        "t": float(t[k]),
        "t_prev": float(t[k - 1]),
        "guess": guess,
        "reference": None if reference is None else [float(v) for v in reference],
        "variants": {},
    }
    study = None
    if match_fn is not None:
        run_params = {v: (params or {}).get(f"vo-{v}") or {} for v in variants}
        study = study_pair(data, model, variants, guess, reference, run_params)
    for variant in variants:
        out["variants"][variant] = _variant_entry(
            variant, study, k, t, guess, reference, run_iterations, run_diagnostics
        )
    return out
