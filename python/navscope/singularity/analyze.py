"""Performance analysis at the algorithm level: every VO variant on chosen scan pairs, iteration by iteration.

``analyze(dataset_or_run, at=None, variants=None, out=None)`` takes a dataset (object or file) or a run
directory. For each time T in ``at`` (or, for a run without ``at``, the peak of each VO singularity in its
singularities.json) it takes the scan pair (k-1, k) whose data scan k is nearest T, and matches it with each
variant from the same initial guess (the encoder's relative motion of the laser, ``guess="encoder"``; or
``"zero"``; or ``"truth"``), each with its parameters: a run's own for that solution (``run.json``), then the
IcpParams overrides ``params`` (``dmax`` going to the ``-dist`` variants only). The pair study is
:func:`navscope.analysis.study_pair`, the one the report's drill-down embeds. It records, per iteration, the
number of valid correspondences (the *correspondence analysis*), the correspondences the core made, and the
error of the current estimate to the ground-truth relative pose of the laser (the *convergence profile*).
Output under ``out`` (default ``RUN/analysis`` or ``<dataset>-analysis``):

* ``pair-<T>/iterations.csv``: variant, iteration, n_candidates, n_valid, dmax_m, mean_dist_m, median_dist_m,
  x_m, y_m, theta_deg, err_t_m, err_r_deg (every field names its unit: metres, degrees);
* ``pair-<T>/correspondences.csv``: variant, iteration (0: the final association at the returned pose),
  data_row, model_row (beam indices), target_x_m, target_y_m (the point the data point is pulled towards, model
  frame), dist_m: every pair the core kept;
* ``pair-<T>/correspondences.png`` and ``pair-<T>/convergence.png``;
* ``summary.json``: per pair (``t_s``, ``t_prev_s``: the data stamps of its scans; ``at_s``: the time asked;
  ``guess`` and ``truth`` as ``{x_m, y_m, theta_deg}``) and variant the final ``pose`` (``{x_m, y_m,
  theta_deg}``), the ``error_initial``/``error_final`` (``{t_m, r_deg}``), reason, iterations and the trend of the
  valid-correspondence count (``n_valid`` of the last iteration minus the first, and the sign of its
  least-squares slope), plus ``observation``: over all pairs, how often the count falls with the adaptive
  threshold (``*-at``) and rises with the static threshold (``*-dist``), the study's observation.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navscope.analysis.pair import VariantStudy, errors_to, scan_xy, study_pair
from navscope.base.atomic import atomic_path, savefig, write_text
from navscope.base.names import canonical_variant
from navscope.dataset import Dataset
from navscope.errors import InputError
from navscope.icp.matching import EXTRA_VARIANTS, VARIANTS
from navscope.icp.params import IcpParams
from navscope.io import load
from navscope.rundir import RunDir, load_run
from navscope.trajectory import Trajectory, compose, relative

__all__ = ["analyze", "analyze_pair", "DEFAULT_VARIANTS"]

# the variants analysed when none are named: the core's (navscope.icp.matching.VARIANTS)
DEFAULT_VARIANTS = VARIANTS


def _variants(variants) -> list[str]:
    if variants is None:
        return list(DEFAULT_VARIANTS)
    if isinstance(variants, str):
        variants = [v.strip() for v in variants.split(",") if v.strip()]
    return [canonical_variant(v, [*VARIANTS, *EXTRA_VARIANTS]) for v in variants]


class _Source:
    """Scans, ground truth, encoder and laser mount from a dataset or a run directory."""

    def __init__(self, x, topics=None):
        self.run_dir: Path | None = None
        self.path: Path | None = None
        self.vo_params: dict[str, dict[str, Any]] = {}  # a run's parameters per VO solution (run.json)
        self.label = "dataset"
        if isinstance(x, Dataset):
            self._from_dataset(x)
            return
        if isinstance(x, RunDir) or RunDir(x).is_run():
            self._from_run(RunDir.of(x))
            return
        p = Path(x)
        if not p.exists():
            raise InputError(f"{p}: no such dataset or run directory")
        self._from_dataset(load(p, topics=topics))
        self.label = str(p)
        self.path = p

    def _from_dataset(self, ds):
        if ds.scans is None or len(ds.scans) < 2:
            raise InputError("analyze: the dataset has fewer than two scans")
        s = ds.scans
        self.t = s.t
        self.ranges = s.ranges
        self.angles = s.angles
        self.rmin, self.rmax = s.range_min, s.range_max
        self.gt = ds.ground_truth.trajectory("ground-truth") if ds.ground_truth is not None else None
        self.enc = ds.odom.trajectory("encoder") if ds.odom is not None else None
        self.mount = np.asarray(ds.laser_mount, float)
        self.path = None

    def _from_run(self, run: RunDir):
        rd = load_run(run)
        p = rd.path
        if rd.scans is None:
            raise InputError(f"{p}: the run has no scans.npz; analyse its dataset instead")
        self.run_dir = p
        self.rd = rd
        cfg = rd.run.get("config") if isinstance(rd.run.get("config"), dict) else {}
        vp = cfg.get("vo_params") if isinstance(cfg, dict) else None
        self.vo_params = vp if isinstance(vp, dict) else {}
        self.t = np.asarray(rd.scans["t"], float)
        self.ranges = np.asarray(rd.scans["ranges"], float)
        am, ai = float(rd.scans["angle_min"]), float(rd.scans["angle_increment"])
        self.angles = am + ai * np.arange(self.ranges.shape[1])
        self.rmin, self.rmax = float(rd.scans["range_min"]), float(rd.scans["range_max"])
        self.gt = rd.ground_truth
        self.enc = rd.trajectories.get("encoder")
        self.mount = np.asarray(rd.laser_mount, float)
        self.label = str(p)
        self.path = p

    def points(self, k: int) -> np.ndarray:
        """Scan k's points in scan order, invalid beams as NaN rows (a correspondence's row is its beam)."""
        return scan_xy(self.ranges[k], self.angles, self.rmin, self.rmax)

    def laser_rel(self, traj: Trajectory | None, k: int) -> np.ndarray | None:
        if traj is None or len(traj) < 2:
            return None
        a, b = traj.interpolate(np.array([self.t[k - 1], self.t[k]]))
        return relative(compose(a, self.mount), compose(b, self.mount))


def _failed(error: str) -> dict[str, Any]:
    """A variant the core could not match on the pair (e.g. a scan without returns): why, and no numbers."""
    return {
        "table": {},
        "error": error,
        "pose": None,
        "converged": False,
        "reason": "error",
        "iterations": 0,
        "n_valid_first": None,
        "n_valid_last": None,
        "n_valid_change": None,
        "n_valid_slope": 0.0,
        "trend": "none",
        "error_initial": None,
        "error_final": None,
        "correspondences": {},
    }


def _summarised(vs: VariantStudy, g: np.ndarray, truth: np.ndarray | None) -> dict[str, Any]:
    """One variant of the pair study as the summary and the tables write it."""
    res = vs.result
    assert res is not None
    tab: dict[str, np.ndarray] = vs.trace
    if truth is not None and "x" in tab:
        et, er = errors_to(truth, vs.estimates()[1:])
        tab["err_t_m"] = et
        tab["err_r_deg"] = np.degrees(er)
    nv = np.asarray(tab.get("n_valid", []), float)
    slope = float(np.polyfit(np.arange(nv.size), nv, 1)[0]) if nv.size >= 2 else 0.0
    pose = np.asarray(res.pose, float)
    trend = "flat"
    if nv.size >= 2 and nv[-1] != nv[0]:
        trend = "falls" if nv[-1] < nv[0] else "rises"
    return {
        "table": tab,
        "pose": _pose_doc(pose),
        "converged": bool(res.converged),
        "reason": str(res.reason),
        "iterations": int(nv.size),
        "n_valid_first": float(nv[0]) if nv.size else None,
        "n_valid_last": float(nv[-1]) if nv.size else None,
        "n_valid_change": float(nv[-1] - nv[0]) if nv.size else None,
        "n_valid_slope": slope,
        "trend": trend,
        "error_initial": None if truth is None else _error_doc(relative(truth, g)),
        "error_final": None if truth is None else _error_doc(relative(truth, pose)),
        "correspondences": res.correspondences,
    }


def _guess_of(src: _Source, k: int, guess: str, truth: np.ndarray | None) -> np.ndarray:
    if guess == "encoder":
        g = src.laser_rel(src.enc, k)
        return np.zeros(3) if g is None else g
    if guess == "truth":
        if truth is None:
            raise InputError("analyze: guess='truth' needs a ground truth")
        return truth
    if guess == "zero":
        return np.zeros(3)
    raise InputError(f"analyze: unknown guess {guess!r} (encoder, zero, truth)")


def _params_of(src: _Source, variants: Sequence[str], params: dict | None) -> dict[str, dict[str, Any]]:
    """Each variant's parameters: the run's own for its solution (``run.json``), then the overrides given
    (``dmax`` to the ``-dist`` variants only: the static threshold is theirs)."""
    out: dict[str, dict[str, Any]] = {}
    for v in variants:
        pv = dict(src.vo_params.get(f"vo-{v}") or {})
        over = dict(params or {})
        if not v.endswith("-dist"):
            over.pop("dmax", None)
        pv.update(over)
        out[v] = pv
    return out


def analyze_pair(
    src: _Source, k: int, variants: Sequence[str], guess: str = "encoder", params: dict | None = None
) -> dict[str, Any]:
    """The pair study (:func:`navscope.analysis.study_pair`) of scan pair (k-1, k) with every variant:
    per-iteration tables, the correspondences the core made and the final outcome."""
    data, model = src.points(k), src.points(k - 1)
    truth = src.laser_rel(src.gt, k)
    g = _guess_of(src, k, guess, truth)
    study = study_pair(data, model, variants, g, truth, _params_of(src, variants, params))
    out: dict[str, Any] = {
        "k": int(k),
        "t_s": float(src.t[k]),
        "t_prev_s": float(src.t[k - 1]),
        "guess": _pose_doc(g),
        "truth": None if truth is None else _pose_doc(truth),
        "n_data": study.n_data,
        "n_model": study.n_model,
        "variants": {},
    }
    for v, vs in study.variants.items():
        out["variants"][v] = _failed(vs.error or "") if vs.result is None else _summarised(vs, g, truth)
    return out


def _figures(pair: dict, d: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for v, r in pair["variants"].items():
        tab = r["table"]
        if "n_valid" in tab:
            ax.plot(tab["iteration"], tab["n_valid"], marker="o", ms=3, label=f"{v} ({r['trend']})")
    ax.set_xlabel("iteration")
    ax.set_ylabel("valid correspondences")
    ax.set_title(f"correspondence analysis, pair at t = {pair['t_s']:.2f} s")
    ax.legend(fontsize=7)
    fig.tight_layout()
    p = d / "correspondences.png"
    savefig(fig, p, dpi=110)
    plt.close(fig)
    paths.append(p)
    if pair["truth"] is not None:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        for v, r in pair["variants"].items():
            tab = r["table"]
            if "err_t_m" in tab:
                it = np.concatenate([[0], tab["iteration"]])
                e0 = r["error_initial"]
                if e0 is None:
                    continue
                a1.semilogy(
                    it, np.maximum(np.concatenate([[e0["t_m"]], tab["err_t_m"]]), 1e-6), marker="o", ms=3, label=v
                )
                a2.semilogy(
                    it,
                    np.maximum(np.concatenate([[e0["r_deg"]], tab["err_r_deg"]]), 1e-5),
                    marker="o",
                    ms=3,
                    label=v,
                )
        a1.set_xlabel("iteration")
        a1.set_ylabel("translation error to truth [m]")
        a2.set_xlabel("iteration")
        a2.set_ylabel("rotation error to truth [deg]")
        a1.legend(fontsize=7)
        fig.suptitle(f"convergence profile, pair at t = {pair['t_s']:.2f} s (iteration 0 = the initial guess)")
        fig.tight_layout()
        p = d / "convergence.png"
        savefig(fig, p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


#: The columns of ``iterations.csv`` after ``variant``: (column, the trace table's column, factor to the unit)
CSV_COLUMNS: tuple[tuple[str, str, float], ...] = (
    ("iteration", "iteration", 1.0),
    ("n_candidates", "n_candidates", 1.0),
    ("n_valid", "n_valid", 1.0),
    ("dmax_m", "dmax", 1.0),
    ("mean_dist_m", "mean_dist", 1.0),
    ("median_dist_m", "median_dist", 1.0),
    ("x_m", "x", 1.0),
    ("y_m", "y", 1.0),
    ("theta_deg", "theta", 180.0 / math.pi),
    ("err_t_m", "err_t_m", 1.0),
    ("err_r_deg", "err_r_deg", 1.0),
)


def _pose_doc(p: Any) -> dict[str, float]:
    """A planar pose (x, y in metres, theta in radians) as summary.json writes it: units in the names."""
    x, y, th = (float(v) for v in np.asarray(p, float).reshape(3))
    return {"x_m": x, "y_m": y, "theta_deg": math.degrees(th)}


def _error_doc(e: Any) -> dict[str, float]:
    """The error of a relative pose ``e`` to the truth: translation (m) and rotation (degrees, absolute)."""
    return {"t_m": float(math.hypot(e[0], e[1])), "r_deg": math.degrees(abs(float(e[2])))}


def _write_csv(pair: dict, p: Path) -> None:
    with atomic_path(p) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["variant"] + [c for c, _, _ in CSV_COLUMNS])
        for v, r in pair["variants"].items():
            tab = r["table"]
            n = len(tab.get("iteration", []))
            for i in range(n):
                w.writerow(
                    [v]
                    + [
                        (_num(tab[src][i] * f if f != 1.0 else tab[src][i]) if src in tab else "")
                        for _, src, f in CSV_COLUMNS
                    ]
                )


#: The columns of ``correspondences.csv`` after ``variant``: (column, the core's column)
CORRESPONDENCE_CSV: tuple[tuple[str, str], ...] = (
    ("iteration", "iteration"),
    ("data_row", "data_row"),
    ("model_row", "model_row"),
    ("target_x_m", "target_x"),
    ("target_y_m", "target_y"),
    ("dist_m", "dist"),
)


def _write_correspondences(pair: dict, p: Path) -> None:
    """The pairs the core kept, per variant and iteration (0: the final association at the returned pose)."""
    with atomic_path(p) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["variant"] + [c for c, _ in CORRESPONDENCE_CSV])
        for v, r in pair["variants"].items():
            c = r.get("correspondences") or {}
            cols = [c[src].tolist() for _, src in CORRESPONDENCE_CSV] if c else []
            for row in zip(*cols):
                w.writerow([v] + [_num(x) for x in row])


def _num(x):
    x = x.item() if isinstance(x, np.generic) else x
    return round(x, 9) if isinstance(x, float) else x


def _times_from_run(src: _Source) -> list[float]:
    assert src.run_dir is not None  # only asked of a run directory
    rd = src.rd
    res = rd.singularities
    if res is None:
        raise InputError(
            f"{rd.singularities_path}: missing; identify the singularities first (`navscope singularities "
            f"{rd.path}`), or give --at T"
        )
    evs = res.events
    ts = [e.t_peak_s for e in evs if e.solution.startswith("vo-")] or [e.t_peak_s for e in evs]
    out: list[float] = []
    for t in sorted(ts):
        if not out or abs(t - out[-1]) > 0.05:
            out.append(float(t))
    return out


def analyze(
    dataset_or_run,
    at: float | Iterable[float] | None = None,
    variants=None,
    out=None,
    guess: str = "encoder",
    params: dict | None = None,
    topics=None,
) -> Path:
    """Run every variant on the scan pair(s) at ``at`` (or at each singularity of a run); returns ``out``.
    ``topics``: a dataset file's topics, as :func:`navscope.io.load` takes them (``analyze --topic``)."""
    if params:
        IcpParams.make(**params)  # validated once, here: a bad value is refused, not an error of every variant
    src = _Source(dataset_or_run, topics=topics)
    vs = _variants(variants)
    if at is None:
        if src.run_dir is None:
            raise InputError(
                "analyze: give --at T for a dataset (or pass a run directory to analyse its singularities)"
            )
        times = _times_from_run(src)
        if not times:
            raise InputError(f"{src.run_dir}: no singularities to analyse; give --at T")
    else:
        times = [float(at)] if isinstance(at, (int, float)) else [float(x) for x in at]
    if out is None:
        out = (
            src.rd.analysis_dir
            if src.run_dir is not None
            else (Path(str(src.path) + "-analysis") if src.path is not None else Path("navscope-analysis"))
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"source": src.label, "variants": vs, "guess": guess, "pairs": []}
    for T in times:
        if src.t[0] - 1.0 > T or src.t[-1] + 1.0 < T:
            raise InputError(f"analyze: t = {T} s is outside the scans ({src.t[0]:.2f} to {src.t[-1]:.2f} s)")
        k = int(np.clip(np.argmin(np.abs(src.t - T)), 1, len(src.t) - 1))
        pair = analyze_pair(src, k, vs, guess=guess, params=params)
        d = out / f"pair-{src.t[k]:.2f}"
        d.mkdir(exist_ok=True)
        _write_csv(pair, d / "iterations.csv")
        _write_correspondences(pair, d / "correspondences.csv")
        figs = _figures(pair, d)
        entry = {k2: v for k2, v in pair.items() if k2 != "variants"}
        entry["at_s"] = T
        entry["variants"] = {
            v: {k2: x for k2, x in r.items() if k2 not in ("table", "correspondences")}
            for v, r in pair["variants"].items()
        }
        tables = [d / "iterations.csv", d / "correspondences.csv"]
        entry["files"] = [str(p.relative_to(out)) for p in [*tables, *figs]]
        summary["pairs"].append(entry)
    summary["observation"] = _observation(summary["pairs"])
    write_text(out / "summary.json", json.dumps(summary, indent=1, default=float))
    return out


def _observation(pairs: list[dict]) -> dict[str, Any]:
    res: dict[str, Any] = {}
    for kind in ("at", "dist"):
        trends = [r["trend"] for p in pairs for v, r in p["variants"].items() if v.endswith("-" + kind)]
        n = len(trends)
        res[kind] = {
            "pairs": n,
            "falls": trends.count("falls"),
            "rises": trends.count("rises"),
            "flat": trends.count("flat"),
        }
    a, s = res["at"], res["dist"]
    res["adaptive_falls_share"] = a["falls"] / a["pairs"] if a["pairs"] else None
    res["static_rises_share"] = s["rises"] / s["pairs"] if s["pairs"] else None
    res["holds"] = bool(a["pairs"] and s["pairs"] and a["falls"] > a["rises"] and s["rises"] > s["falls"])
    return res
