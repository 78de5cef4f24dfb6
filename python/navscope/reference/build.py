"""Build RUN/reference/ from a run's own scans: the multi-scan graph, its twin and the relations check.

The matching and the robust solve run in the Rust core (``navscope._core.reference_edges``,
``solve_pose_graph``), batch over all edges and in parallel; this module chooses the edges, converts between
the laser frame (where the scans are matched) and the body frame (where solutions and relations live), checks
the relations file against the scans, and decides which pairs are scored (docs/algorithms.md 9).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navscope import _core
from navscope.base.atomic import temp_sibling, write_text
from navscope.base.jsonsafe import json_safe
from navscope.base.progress import Progress, checked_progress
from navscope.errors import InputError
from navscope.icp.params import IcpParams
from navscope.io.relations import read_relations
from navscope.reference.records import (
    WHY_NOT,
    HeldOut,
    Percentiles,
    ReferenceOptions,
    ReferenceSummary,
    RelationsCheck,
)
from navscope.rundir import REFERENCE, RunData, load_run, mount_document, remove_tree, write_table
from navscope.trajectory import Trajectory, compose, inverse, relative, wrap_angle, write_tum

__all__ = ["build_reference", "REFERENCE_DIR"]

REFERENCE_DIR = REFERENCE  #: the folder, as navscope.rundir names it
_SEED = 20  # the k-fold split of the relations


# ----------------------------------------------------------------------------------------------- frames
def _to_body_rel(rel_laser: np.ndarray, mount: np.ndarray) -> np.ndarray:
    """Relative laser motions (..., 3) as relative body motions: M r M^-1."""
    return compose(compose(mount, rel_laser), inverse(mount))


def _to_laser_rel(rel_body: np.ndarray, mount: np.ndarray) -> np.ndarray:
    return compose(compose(inverse(mount), rel_body), mount)


def _body_covariance(rel_laser: np.ndarray, cov: np.ndarray, mount: np.ndarray) -> np.ndarray:
    """Covariances (K, 3, 3) of relative laser motions carried to the body frame (numerical Jacobian)."""
    eps = 1e-6
    base = _to_body_rel(rel_laser, mount)
    jac = np.empty(rel_laser.shape[:-1] + (3, 3))
    for c in range(3):
        d = rel_laser.copy()
        d[..., c] += eps
        diff = _to_body_rel(d, mount) - base
        diff[..., 2] = wrap_angle(diff[..., 2])
        jac[..., :, c] = diff / eps
    return jac @ cov @ np.swapaxes(jac, -1, -2)


# ----------------------------------------------------------------------------------------------- inputs
def _params(run: RunData, variant: str) -> IcpParams:
    """The parameters the run used for ``variant`` (its vo-<variant> solution), else the variant's defaults
    with the sweeps the run detected."""
    meta = (run.run.get("solution_meta") or {}).get(f"vo-{variant}") or {}
    if isinstance(meta.get("params"), dict):
        return IcpParams.make(**meta["params"])
    sweeps = 1
    for m in (run.run.get("solution_meta") or {}).values():
        if isinstance(m, dict) and isinstance(m.get("interlace"), dict):
            sweeps = int(m["interlace"].get("sweeps", 1) or 1)
            break
    return IcpParams.for_variant(variant, sweeps=sweeps)


def _file_order(run: RunData, name: str) -> Trajectory | None:
    return run.file_order.get(name) or run.trajectories.get(name)


def _chain(
    run: RunData, variant: str, scans: dict[str, np.ndarray], mount: np.ndarray, params: IcpParams
) -> np.ndarray:
    """Laser poses (N, 3) to start the graph from: the run's own chained VO of ``variant`` when it has one pose
    per scan, else a chained odometry of that variant computed here (from the encoder's increments if any)."""
    t = scans["t"]
    tr = _file_order(run, f"vo-{variant}")
    if tr is not None and len(tr) == len(t) and np.allclose(tr.t, t, atol=1e-6):
        return compose(tr.poses, mount)
    guesses = None
    enc = run.poses_at_stamps("encoder", t)
    if enc is not None:
        guesses = _to_laser_rel(relative(enc[:-1], enc[1:]), mount)
    ranges = np.ascontiguousarray(scans["ranges"], dtype=float)
    poses, _, _ = _core.odometry_polar(
        ranges,
        float(scans["angle_min"]),
        float(scans["angle_increment"]),
        float(scans["range_min"]),
        float(scans["range_max"]),
        variant,
        guesses,
        _core.Params(params.to_core()),
        None,
    )
    return np.asarray(poses, dtype=float)


class _Graph:
    """One multi-scan graph (the primary or the twin): its matcher, its edges and its solution."""

    def __init__(
        self,
        variant: str,
        params: IcpParams,
        geometry: tuple[float, float, float, float],
        ranges: np.ndarray,
        opts: ReferenceOptions,
    ):
        self.variant = variant
        self.params = _core.Params(params.to_core())
        self.geometry = geometry
        self.ranges = ranges
        self.opts = opts
        self.edges: dict[str, Any] = {}
        self.solution: dict[str, Any] = {}

    def match(self, poses: np.ndarray, pairs: np.ndarray) -> dict[str, Any]:
        o = self.opts
        options = {
            "min_kept_ratio": o.min_kept_ratio,
            "max_move_t": o.max_move_m,
            "max_move_theta": math.radians(o.max_move_deg),
            "cov_scale": o.cov_scale,
            "cov_floor_t": o.cov_floor_m,
            "cov_floor_theta": math.radians(o.cov_floor_deg),
            "threads": int(o.threads),
        }
        self.edges = _core.reference_edges(
            self.ranges, *self.geometry, poses, pairs, self.variant, self.params, options
        )
        return self.edges

    def solve(self, init: np.ndarray, chain: np.ndarray, constraints: dict[str, np.ndarray] | None) -> np.ndarray:
        """Solve from ``init`` with the kept scan edges, the chain's weak ties and the relation constraints."""
        o = self.opts
        e = self.edges
        kept = np.asarray(e["status"]) == "kept"
        n = init.shape[0]
        ij = [np.column_stack([e["i"][kept], e["j"][kept]])]
        z = [e["pose"][kept]]
        info = [e["info"][kept]]
        robust = [np.ones(int(kept.sum()), bool)]
        # the chain's weak ties: every consecutive pair stays in the graph, with a large uncertainty where no
        # scan edge spans it
        k = np.arange(n - 1)
        ij.append(np.column_stack([k, k + 1]))
        z.append(relative(chain[:-1], chain[1:]))
        w = np.diag([o.chain_sigma_m**-2, o.chain_sigma_m**-2, math.radians(o.chain_sigma_deg) ** -2])
        info.append(np.broadcast_to(w, (n - 1, 3, 3)))
        robust.append(np.zeros(n - 1, bool))
        if constraints is not None and len(constraints["ij"]):
            m = len(constraints["ij"])
            ij.append(constraints["ij"])
            z.append(constraints["z"])
            wr = np.diag([o.relation_sigma_m**-2, o.relation_sigma_m**-2, math.radians(o.relation_sigma_deg) ** -2])
            info.append(np.broadcast_to(wr, (m, 3, 3)))
            robust.append(np.ones(m, bool))
        self.solution = _core.solve_pose_graph(
            np.ascontiguousarray(init, dtype=float),
            np.ascontiguousarray(np.concatenate(ij), dtype=np.int64),
            np.ascontiguousarray(np.concatenate(z), dtype=float),
            np.ascontiguousarray(np.concatenate(info), dtype=float),
            np.ascontiguousarray(np.concatenate(robust)),
            cauchy=float(o.cauchy),
        )
        return np.asarray(self.solution["poses"], dtype=float)

    def status_counts(self) -> dict[str, int]:
        st = np.asarray(self.edges.get("status", []))
        return {s: int((st == s).sum()) for s in _core.EDGE_STATUSES}

    def spanned(self, n: int) -> dict[str, np.ndarray]:
        """Per consecutive pair (n-1,), over the kept scan edges that span it: how many (``edges``), their mean
        squared Mahalanobis residual per degree of freedom at the solution (``edge_chi2``) and the share the
        robust weight took below one half (``edge_outliers``): scans that contradict each other."""
        e = self.edges
        kept = np.asarray(e["status"]) == "kept"
        i, j = np.asarray(e["i"])[kept], np.asarray(e["j"])[kept]
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        m = int(kept.sum())
        chi2 = np.asarray(self.solution["chi2"], dtype=float)[:m] / 3.0
        out = np.asarray(self.solution["weights"], dtype=float)[:m] < 0.5

        def over(v: np.ndarray) -> np.ndarray:
            d = np.zeros(n + 1)
            np.add.at(d, lo, v)
            np.add.at(d, hi, -v)
            return np.cumsum(d)[: n - 1]

        count = np.rint(over(np.ones(m))).astype(np.int64)
        with np.errstate(invalid="ignore", divide="ignore"):
            return {
                "edges": count,
                "edge_chi2": np.where(count > 0, over(np.minimum(chi2, 1e6)) / np.maximum(count, 1), np.nan),
                "edge_outliers": np.where(count > 0, over(out.astype(float)) / np.maximum(count, 1), np.nan),
            }


# ----------------------------------------------------------------------------------------------- relations
def _relations_check(
    path: Path,
    t: np.ndarray,
    poses: np.ndarray,
    mount: np.ndarray,
    graph: _Graph,
    opts: ReferenceOptions,
) -> tuple[RelationsCheck, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Each local relation against a direct match of its own two end scans (started from the graph).

    Returns the check, the per-relation table and the constraints (laser frame) of the relations kept."""
    rel = read_relations(path)
    i, j, ends = rel.match(t, tol=opts.relations_tol_s)
    matched = ends & (i != j)
    local = matched & (np.abs(rel.t2 - rel.t1) <= opts.relations_local_s)
    idx = np.flatnonzero(local)
    n_rel = len(rel.t1)
    table: dict[str, np.ndarray] = {
        "t1_s": rel.t1,
        "t2_s": rel.t2,
        "matched": matched,
        "local": local,
        "direct_converged": np.zeros(n_rel, bool),
        "residual_m": np.full(n_rel, np.nan),
        "residual_deg": np.full(n_rel, np.nan),
        "fit_at_relation": np.full(n_rel, np.nan),
        "fit_at_match": np.full(n_rel, np.nan),
        "contradicted": np.zeros(n_rel, bool),
        "constraint": np.zeros(n_rel, bool),
    }
    empty = {"ij": np.zeros((0, 2), np.int64), "z": np.zeros((0, 3))}
    if not idx.size:
        check = RelationsCheck(str(path), n_rel, int(matched.sum()), 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
        return check, table, empty
    a, b = i[idx], j[idx]
    # the earlier scan of the file is the model: pairs sorted by it
    flip = a > b
    lo, hi = np.where(flip, b, a), np.where(flip, a, b)
    z_body = np.asarray(rel.rel[idx], dtype=float)
    z_body = np.where(flip[:, None], inverse(z_body), z_body)  # hi in the frame of lo
    z_laser = _to_laser_rel(z_body, mount)
    order = np.lexsort((hi, lo))
    pairs = np.column_stack([lo, hi])[order].astype(np.int64)
    direct = graph.match(poses, pairs)
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    m_pose = np.asarray(direct["pose"])[back]
    conv = (np.asarray(direct["status"]) == "kept")[back]
    d_body = _to_body_rel(m_pose, mount)
    err = relative(z_body, d_body)
    res_m = np.hypot(err[:, 0], err[:, 1])
    res_deg = np.degrees(np.abs(wrap_angle(err[:, 2])))
    geom = graph.geometry
    fit_pairs = np.column_stack([lo, hi]).astype(np.int64)
    inl_r, n_r = _core.reference_fit(
        graph.ranges, *geom, fit_pairs, z_laser, graph.variant, opts.fit_radius_m, graph.params
    )
    inl_m, n_m = _core.reference_fit(
        graph.ranges, *geom, fit_pairs, m_pose, graph.variant, opts.fit_radius_m, graph.params
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        fit_r = np.where(n_r > 0, inl_r / np.maximum(n_r, 1), np.nan)
        fit_m = np.where(n_m > 0, inl_m / np.maximum(n_m, 1), np.nan)
    contradicted = conv & ((res_m > opts.contradiction_m) | (res_deg > opts.contradiction_deg)) & (fit_r < fit_m)
    span = hi - lo
    constraint = ~contradicted & (span <= opts.relations_max_span)
    table["direct_converged"][idx] = conv
    table["residual_m"][idx] = np.where(conv, res_m, np.nan)
    table["residual_deg"][idx] = np.where(conv, res_deg, np.nan)
    table["fit_at_relation"][idx] = fit_r
    table["fit_at_match"][idx] = fit_m
    table["contradicted"][idx] = contradicted
    table["constraint"][idx] = constraint
    ok = conv
    check = RelationsCheck(
        path=str(path),
        n_relations=n_rel,
        n_matched=int(matched.sum()),
        n_local=int(idx.size),
        n_checked=int(ok.sum()),
        n_contradicted=int(contradicted.sum()),
        floor_median_mm=float(np.median(res_m[ok]) * 1000.0) if ok.any() else math.nan,
        floor_median_deg=float(np.median(res_deg[ok])) if ok.any() else math.nan,
        fit_at_relation_median=float(np.nanmedian(fit_r)) if np.isfinite(fit_r).any() else math.nan,
        fit_at_match_median=float(np.nanmedian(fit_m)) if np.isfinite(fit_m).any() else math.nan,
        contradicted=tuple((float(rel.t1[k]), float(rel.t2[k])) for k in idx[contradicted]),
    )
    cons = {
        "ij": np.column_stack([lo, hi])[constraint].astype(np.int64),
        "z": z_laser[constraint],
        "z_body": z_body[constraint],
        "floor_m": res_m[constraint],
        "floor_deg": res_deg[constraint],
        "floor_ok": conv[constraint],
    }
    return check, table, cons


def _held_out(
    graph: _Graph, poses: np.ndarray, chain: np.ndarray, cons: dict[str, np.ndarray], mount: np.ndarray, folds: int
) -> HeldOut | None:
    """k-fold: solve without each fold's relations, judge the graph on them (body frame)."""
    m = len(cons["ij"])
    if folds < 2 or m < folds:
        return None
    fold = np.random.default_rng(_SEED).permutation(m) % folds
    err_m = np.full(m, np.nan)
    err_deg = np.full(m, np.nan)
    for f in range(folds):
        out = fold == f
        keep = {"ij": cons["ij"][~out], "z": cons["z"][~out]}
        p = graph.solve(poses, chain, keep)
        i, j = cons["ij"][out, 0], cons["ij"][out, 1]
        est = _to_body_rel(relative(p[i], p[j]), mount)
        e = relative(cons["z_body"][out], est)
        err_m[out] = np.hypot(e[:, 0], e[:, 1])
        err_deg[out] = np.degrees(np.abs(wrap_angle(e[:, 2])))
    ok = cons["floor_ok"]
    return HeldOut(
        folds=folds,
        n_relations=m,
        median_mm=float(np.median(err_m) * 1000.0),
        median_deg=float(np.median(err_deg)),
        floor_median_mm=float(np.median(cons["floor_m"][ok]) * 1000.0) if ok.any() else math.nan,
        floor_median_deg=float(np.median(cons["floor_deg"][ok])) if ok.any() else math.nan,
    )


# ----------------------------------------------------------------------------------------------- pairs
def _frozen(ranges: np.ndarray) -> np.ndarray:
    """Per pair (N-1,): either scan repeats the scan before it beam for beam. A sensor that sent the same scan
    again carries no motion, and the first new scan after a repeated one spans all the motion since the scan
    that was repeated, not the pair's."""
    a, b = ranges[:-1], ranges[1:]
    repeat = ((a == b) | (np.isnan(a) & np.isnan(b))).all(axis=1)  # scan k+1 repeats scan k
    out = repeat.copy()
    out[1:] |= repeat[:-1]
    return out


#: the rules that rule a pair out whole (both its components), whatever its spreads and its twin say
WHOLE_PAIR = ("gap", "no-returns", "frozen-scan", "no-edges")


def _whole(rules: dict[str, np.ndarray], sig_t: np.ndarray, sig_r: np.ndarray) -> np.ndarray:
    """Per pair: ruled out whole (a whole-pair rule, or a spread that is not finite)."""
    out = ~np.isfinite(sig_t + sig_r)
    for name in WHOLE_PAIR:
        out |= rules[name]
    return out


def _pair_table(
    t: np.ndarray,
    scans: dict[str, np.ndarray],
    primary: np.ndarray,
    twin: np.ndarray,
    cov: np.ndarray,
    spanned: dict[str, np.ndarray],
    mount: np.ndarray,
    opts: ReferenceOptions,
    valid_fraction: np.ndarray,
) -> dict[str, np.ndarray]:
    rel_l = relative(primary[:-1], primary[1:])
    rel = _to_body_rel(rel_l, mount)
    rel_t = _to_body_rel(relative(twin[:-1], twin[1:]), mount)
    cb = _body_covariance(rel_l, cov, mount)
    sig_t = np.sqrt(np.maximum(np.linalg.eigvalsh(cb[:, :2, :2])[:, -1], 0.0))
    sig_r = np.degrees(np.sqrt(np.maximum(cb[:, 2, 2], 0.0)))
    d = relative(rel, rel_t)
    twin_m = np.hypot(d[:, 0], d[:, 1])
    twin_deg = np.degrees(np.abs(wrap_angle(d[:, 2])))
    dt = np.diff(t)
    step = float(np.median(np.abs(dt))) if dt.size else 0.0
    valid = np.rint(valid_fraction * np.asarray(scans["ranges"]).shape[1])
    rules = {
        "gap": np.abs(dt) > max(opts.gap_factor * step, opts.window_s),
        "no-returns": (valid[:-1] < opts.min_points) | (valid[1:] < opts.min_points),
        "frozen-scan": _frozen(np.asarray(scans["ranges"], dtype=float)),
        "no-edges": spanned["edges"] == 0,
        "degenerate": (sig_t > opts.max_sigma_m) | (sig_r > opts.max_sigma_deg) | ~np.isfinite(sig_t + sig_r),
        "twins-disagree": (twin_m > opts.max_twin_m) | (twin_deg > opts.max_twin_deg),
    }
    # what rules the whole pair out, and what rules out its translation or its heading alone: a corridor's axis
    # leaves the heading and the motion across it judged, a turn on the spot with few surfaces the translation
    whole = _whole(rules, sig_t, sig_r)
    scored_t = ~whole & (sig_t <= opts.max_sigma_m) & (twin_m <= opts.max_twin_m)
    scored_r = ~whole & (sig_r <= opts.max_sigma_deg) & (twin_deg <= opts.max_twin_deg)
    why = np.full(dt.shape, "", dtype=object)
    for name in WHY_NOT:
        hit = rules[name] & (why == "")
        why[hit] = name
    return {
        "t_s": t[1:],
        "t_prev_s": t[:-1],
        "dx_m": rel[:, 0],
        "dy_m": rel[:, 1],
        "dtheta_deg": np.degrees(rel[:, 2]),
        "sigma_t_m": sig_t,
        "sigma_r_deg": sig_r,
        "twin_dx_m": rel_t[:, 0],
        "twin_dy_m": rel_t[:, 1],
        "twin_dtheta_deg": np.degrees(rel_t[:, 2]),
        "twin_diff_m": twin_m,
        "twin_diff_deg": twin_deg,
        **spanned,
        "scored": why == "",
        "scored_t": scored_t,
        "scored_r": scored_r,
        "why_not": why.astype(str),
    }


def _anchor(run: RunData, t0: float) -> np.ndarray:
    """Where the reference starts (as every solution of the run): ground truth at t0, else the encoder's."""
    for name in ("ground-truth", "encoder"):
        p = run.poses_at_stamps(name, np.array([t0]))
        if p is not None:
            return p[0]
    return np.zeros(3)


# ----------------------------------------------------------------------------------------------- build
def build_reference(
    run_dir: str | Path | RunData,
    relations: str | Path | None = None,
    options: ReferenceOptions | None = None,
    progress: Progress | None = None,
) -> ReferenceSummary:
    """Build ``RUN/reference/`` from the run's own scans (see the module doc); returns its summary.

    ``relations``: a relations file (Kuemmerle et al.) checked against the scans; its local relations not
    contradicted by their own end scans become soft constraints, and k-fold held-out figures are computed.
    The folder is written whole into a staging folder and put in place only when complete.
    """
    report = checked_progress(progress, "build_reference")
    opts = options or ReferenceOptions()
    run = load_run(run_dir)
    run_dir = run.path
    scans = run.scans
    if scans is None or "ranges" not in scans or len(scans["t"]) < 3:
        raise InputError(
            f"{run_dir}: the run has no scans (scans.npz) or fewer than 3: a reference built from the scans "
            "needs a run of a dataset with laser scans"
        )
    rel_path = None if relations is None else Path(relations)
    if rel_path is not None and not rel_path.is_file():
        raise InputError(f"{rel_path}: no such relations file")
    t = np.asarray(scans["t"], dtype=float)
    n = t.shape[0]
    mount = np.asarray(run.laser_mount, dtype=float)
    stages = ["start", *[f"{v} round {r + 1}" for v in (opts.primary, opts.twin) for r in range(opts.rounds)]]
    if rel_path is not None:
        stages += ["relations", "held-out"]
    stages.append("pairs")
    done = 0

    def step(name: str) -> None:
        nonlocal done
        done += 1
        if report is not None:
            report(f"reference: {name}", done, len(stages))

    t_start = time.perf_counter()
    step("start")
    b = _build_graphs(run, scans, mount, rel_path, opts, step)
    primary, twin = b.graphs[opts.primary], b.graphs[opts.twin]
    cov = np.asarray(primary.solution["pair_covariance"], dtype=float)
    held = None
    if b.constraints is not None:
        th = time.perf_counter()
        full = primary.solution
        held = _held_out(primary, b.finals[opts.primary], b.chains[opts.primary], b.constraints, mount, int(opts.folds))
        primary.solution = full  # the folds' solutions are not the reference
        b.timings["held_out"] = round(time.perf_counter() - th, 3)
        step("held-out")
    valid = run.valid_fraction()
    assert valid is not None  # the run has scans (checked above)
    finals = b.finals
    table = _pair_table(t, scans, finals[opts.primary], finals[opts.twin], cov, primary.spanned(n), mount, opts, valid)
    step("pairs")
    b.timings["total"] = round(time.perf_counter() - t_start, 3)
    notes = []
    if not run.trajectories.get(f"vo-{opts.primary}"):
        notes.append(f"the run has no vo-{opts.primary}: its chain was computed here to start the graph")
    summary = _summary(opts, n, table, primary, twin, b, held, mount, tuple(notes))
    anchor = _anchor(run, float(t[0]))
    _write(run_dir, t, finals, mount, anchor, table, b.relations_table, summary)
    run.forget("reference")  # a RunDir handed in reads the new folder when next asked
    return summary


@dataclass
class _Built:
    """The two graphs (primary and twin) after their rounds: each one's final poses and the chain it started
    from, the relations check with its table and the sound relations kept as constraints, stage times."""

    graphs: dict[str, _Graph] = field(default_factory=dict)
    finals: dict[str, np.ndarray] = field(default_factory=dict)
    chains: dict[str, np.ndarray] = field(default_factory=dict)
    constraints: dict[str, np.ndarray] | None = None
    check: RelationsCheck | None = None
    relations_table: dict[str, np.ndarray] | None = None
    timings: dict[str, float] = field(default_factory=dict)


def _build_graphs(
    run: Any,
    scans: dict[str, np.ndarray],
    mount: np.ndarray,
    rel_path: Path | None,
    opts: ReferenceOptions,
    step: Callable[[str], None],
) -> _Built:
    """Each matcher's graph: its edges matched and solved ``opts.rounds`` times, each round from the last
    one's poses. The relations are checked against the primary's first round, and the sound ones join the
    graphs from the next solve on."""
    t = np.asarray(scans["t"], dtype=float)
    ranges = np.ascontiguousarray(scans["ranges"], dtype=float)
    geometry = (
        float(scans["angle_min"]),
        float(scans["angle_increment"]),
        float(scans["range_min"]),
        float(scans["range_max"]),
    )
    pairs = np.asarray(_core.reference_pairs(t, int(opts.neighbours), float(opts.window_s)), dtype=np.int64)
    out = _Built()
    for variant in (opts.primary, opts.twin):
        t0 = time.perf_counter()
        params = _params(run, variant)
        g = out.graphs[variant] = _Graph(variant, params, geometry, ranges, opts)
        chain = out.chains[variant] = _chain(run, variant, scans, mount, params)
        poses = chain
        for r in range(opts.rounds):
            g.match(poses, pairs)
            poses = g.solve(poses, chain, out.constraints)
            if variant == opts.primary and r == 0 and rel_path is not None:
                # checked from the first round's solution; the sound relations join the graph from the next solve
                tr = time.perf_counter()
                edges_round = g.edges
                out.check, out.relations_table, out.constraints = _relations_check(rel_path, t, poses, mount, g, opts)
                g.edges = edges_round
                if opts.rounds == 1:
                    poses = g.solve(poses, chain, out.constraints)
                out.timings["relations"] = round(time.perf_counter() - tr, 3)
                step("relations")
            step(f"{variant} round {r + 1}")
        out.finals[variant] = poses
        out.timings[variant] = round(time.perf_counter() - t0, 3)
    return out


def _summary(
    opts: ReferenceOptions,
    n: int,
    table: dict[str, np.ndarray],
    primary: _Graph,
    twin: _Graph,
    built: _Built,
    held: Any,
    mount: np.ndarray,
    notes: tuple[str, ...],
) -> ReferenceSummary:
    """The reference's quality: pairs scored and why not, the twins' agreement where nothing else rules a pair
    out, the floors it gives the singularity scoring (max(1 cm / 0.5 deg, 3 x the twins' p99)), the sigmas."""
    why = np.asarray(table["why_not"])
    counts = {w: int((why == w).sum()) for w in WHY_NOT}
    # the twins' agreement in each component over the pairs whose graph information judges it (whatever the
    # twins say, and the other component): a corridor's headings count
    sig_t, sig_r = np.asarray(table["sigma_t_m"]), np.asarray(table["sigma_r_deg"])
    whole = _whole({w: why == w for w in WHOLE_PAIR}, sig_t, sig_r)
    twin_mm = Percentiles.of(table["twin_diff_m"][~whole & (sig_t <= opts.max_sigma_m)], 1000.0)
    twin_deg = Percentiles.of(table["twin_diff_deg"][~whole & (sig_r <= opts.max_sigma_deg)])
    floor_m = max(0.01, 3.0 * twin_mm.p99 / 1000.0) if math.isfinite(twin_mm.p99) else 0.01
    floor_deg = max(0.5, 3.0 * twin_deg.p99) if math.isfinite(twin_deg.p99) else 0.5
    return ReferenceSummary(
        options=opts,
        n_scans=n,
        n_pairs=n - 1,
        n_scored=int((why == "").sum()),
        n_scored_t=int(np.count_nonzero(table["scored_t"])),
        n_scored_r=int(np.count_nonzero(table["scored_r"])),
        n_judged_nothing=int(np.count_nonzero(~table["scored_t"] & ~table["scored_r"])),
        why_not=counts,
        twin_mm=twin_mm,
        twin_deg=twin_deg,
        sigma_mm=Percentiles.of(table["sigma_t_m"], 1000.0),
        sigma_deg=Percentiles.of(table["sigma_r_deg"]),
        floor_m=floor_m,
        floor_deg=floor_deg,
        edges={opts.primary: primary.status_counts(), opts.twin: twin.status_counts()},
        relations=built.check,
        held_out=held,
        time_s=built.timings,
        laser_mount=mount_document(mount),
        notes=notes,
    )


def _write(
    run_dir: Path,
    t: np.ndarray,
    finals: dict[str, np.ndarray],
    mount: np.ndarray,
    anchor: np.ndarray,
    table: dict[str, np.ndarray],
    rel_table: dict[str, np.ndarray] | None,
    summary: ReferenceSummary,
) -> None:
    """Write the folder into a staging folder, then put it in place of an earlier one."""
    out = run_dir / REFERENCE_DIR
    stage = temp_sibling(out, "new")
    try:
        stage.mkdir()
        o = summary.options
        for name, variant in (("trajectory", o.primary), ("twin", o.twin)):
            body = compose(finals[variant], inverse(mount))
            body = compose(compose(anchor, inverse(body[0])), body)
            write_tum(Trajectory(t, body, name=f"reference-{name}"), stage / f"{name}.tum")
        write_table(table, stage / "pairs.parquet")
        if rel_table is not None:
            write_table(rel_table, stage / "relations.parquet")
        write_text(stage / "reference.json", json.dumps(json_safe(summary.to_dict()), indent=2))
        old = temp_sibling(out, "old")
        if out.exists():
            os.rename(out, old)
        os.rename(stage, out)
        remove_tree(old)
    except BaseException:
        remove_tree(stage)
        raise
