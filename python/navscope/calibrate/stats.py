"""The statistics that say how hard a log is, one estimator each, applied identically to real and simulated logs.

Each estimator reads only what every log has (the scans, the robot's odometry and the truth of its motion,
:mod:`navscope.calibrate.truth`) and never the simulator's own knowledge (ray normals, true ranges), so that a
statistic of a simulated log is measured exactly as the same statistic of a real one. Every statistic is a
:class:`Statistic`: a summary figure with its unit and, where it summarises a distribution, the samples that
:mod:`navscope.calibrate.compare` compares (KS distance, Wasserstein). The fitted model parameters that
:mod:`navscope.calibrate.fit` turns into a profile come out of the same passes (:class:`LogStatistics.fit`).

The definitions (docs/algorithms.md 10):

* **stationary pairs**: consecutive scans between which the truth and the odometry both moved < 2 mm and
  < 0.05 deg (a per-pair reference itself wanders by about a millimetre where the robot stands); their range differences at the same beam, where both beams return and neither is on a
  depth edge (its neighbours within 0.3 m), measure the range noise. The noise is fitted as a two-Gaussian
  mixture (core and tail sigma, tail share) of the *quantised* readings by maximum likelihood on the
  differences within +-5 cm; the share beyond 5 cm is the outlier share.
* **no return**: a beam whose range is invalid. **Dropouts by incidence**: a beam between two valid
  neighbours on one surface (their ranges within 0.3 m), the incidence being the angle between the beam and
  the normal of the line through its neighbours; the dropout share per incidence band and per range band.
* **mixed pixel**: in a stationary pair, a depth edge (the ranges either side of a beam differ by > 0.3 m, both
  sides within 3 cm in the second scan) whose middle beam moved by more than 5 cm: a real surface between
  holds still, a reading mixed from both sides does not. The share of such edge beams.
* **odometry**: the odometry's motion over spans of about 0.2 s against the truth's, after the time offset
  that fits best (searched over +-0.3 s; positive: the odometry lags); distance scale, heading drift per metre
  on straight spans (< 1 deg of true turn), heading error per radian of turn (the slope), the residual noise.
  A **stall**: consecutive scan pairs without odometry motion while the truth moved > 1 cm or 0.5 deg.
* **operator**: speed, turn rate, acceleration and rotation per scan pair of the truth; stop share.
* **scene**: a scan point is on a straight segment when the 7 points centred on it are contiguous and a line
  fits them within 1.5 cm RMS; the straight share per scan, and the share of straight points whose line is
  more than 10 deg off the scan's dominant pair of perpendicular axes.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view as win

from navscope.calibrate.truth import Truth, relative_motions
from navscope.dataset import Dataset, Scans, neighbour_incidence
from navscope.errors import InputError
from navscope.trajectory import Trajectory, poses_at, relative, wrap_angle

__all__ = ["Statistic", "LogStatistics", "measure", "INCIDENCE_BANDS_DEG", "RANGE_BANDS_M", "noise_pmf"]

#: incidence bands (deg) of the dropout table: [0, 50), [50, 70), [70, 90]
INCIDENCE_BANDS_DEG = (0.0, 50.0, 70.0, 90.0)
#: range bands (m) of the dropout table
RANGE_BANDS_M = (0.0, 2.0, 5.0, 10.0, math.inf)
EDGE_M = 0.3  # a depth edge: neighbouring ranges that differ by more
MIXED_MARGIN_M = 0.05  # a mixed pixel lies this far from both sides of an edge at least
HELD_M = 0.03  # an edge's sides held still between two stationary scans
NOISE_WINDOW_M = 0.05  # the noise mixture is fitted on differences within this; beyond: outliers
STILL_T_M, STILL_R_RAD = 2e-3, math.radians(0.05)
SPAN_S = 0.2  # odometry errors over spans of about this long
STRAIGHT_RAD = math.radians(1.0)
LAG_SEARCH_S = 0.3
LINE_HALF = 3  # a line window: 2 * LINE_HALF + 1 points
LINE_RMS_M = 0.015
OFF_AXIS_RAD = math.radians(10.0)
MAX_SCENE_SCANS = 400


@dataclass(frozen=True)
class Statistic:
    """One measured statistic of a log. ``samples`` (when not None) is the distribution ``value`` summarises;
    ``n`` how many measurements it rests on (0: not measurable on this log, ``value`` NaN, ``note`` why)."""

    name: str
    label: str
    unit: str
    value: float
    n: int
    samples: np.ndarray | None = None
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "label": self.label,
            "unit": self.unit,
            "value": None if not math.isfinite(self.value) else float(self.value),
            "n": int(self.n),
            "note": self.note,
        }


@dataclass
class LogStatistics:
    """Every statistic of one log, by name, and the model parameters fitted on the way (``fit``)."""

    source: str
    truth_kind: str
    stats: dict[str, Statistic] = field(default_factory=dict)
    fit: dict[str, Any] = field(default_factory=dict)

    def add(self, s: Statistic) -> None:
        self.stats[s.name] = s

    def value(self, name: str) -> float:
        s = self.stats.get(name)
        return float("nan") if s is None else s.value


def _nan(name: str, label: str, unit: str, note: str) -> Statistic:
    return Statistic(name, label, unit, float("nan"), 0, None, note)


def _dist(name: str, label: str, unit: str, samples: np.ndarray, summary: str = "median", note: str = "") -> Statistic:
    x = np.asarray(samples, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return _nan(name, label, unit, note or "nothing to measure")
    if summary == "median":
        v = float(np.median(x))
    elif summary == "p95":
        v = float(np.percentile(x, 95))
    elif summary == "mean":
        v = float(np.mean(x))
    else:
        raise ValueError(summary)
    return Statistic(name, label, unit, v, int(x.size), x, note)


# --------------------------------------------------------------------------------------------------- laser


def _scan_dt(scans: Scans) -> tuple[np.ndarray, float]:
    dt = np.diff(np.asarray(scans.t, dtype=float))
    pos = dt[dt > 0]
    if not pos.size:
        raise InputError("calibrate: the scans' stamps never increase; the scan rate cannot be measured")
    return dt, float(np.median(pos))


def _laser_geometry(out: LogStatistics, scans: Scans) -> None:
    dt, med = _scan_dt(scans)
    near = dt[(dt > 0.5 * med) & (dt < 1.5 * med)]
    jitter = 1.4826 * float(np.median(np.abs(near - np.median(near)))) if near.size else float("nan")
    out.add(Statistic("laser.beams", "beams per scan", "", float(scans.n_beams), len(scans)))
    out.add(Statistic("laser.fov_deg", "field of view", "deg", math.degrees(scans.fov), len(scans)))
    out.add(Statistic("laser.rate_hz", "scan rate", "Hz", 1.0 / med, int(near.size)))
    sweep = float(scans.time_increment) * max(scans.n_beams - 1, 0)
    out.add(
        Statistic(
            "laser.sweep_time_ms",
            "in-scan sweep time (first beam to last)",
            "ms",
            1e3 * sweep,
            len(scans),
            None,
            "" if sweep > 0 else "the log gives no time between beams (all at once, or not known)",
        )
    )
    out.add(Statistic("laser.stamp_jitter_ms", "scan stamp jitter (robust sigma)", "ms", 1e3 * jitter, int(near.size)))
    valid = scans.valid_mask()
    r = scans.ranges[valid]
    q = 0.0
    if r.size > 100:
        u = np.unique(r[: min(r.size, 400_000)])
        d = np.diff(u)
        d = d[d > 1e-6]
        if d.size:
            q1 = float(np.percentile(d, 1))
            q = round(q1, 4) if q1 > 5e-4 else 0.0
    out.add(Statistic("laser.quantization_m", "range quantum", "m", q, int(r.size)))
    out.fit["laser"] = {
        "beams": scans.n_beams,
        "fov_deg": math.degrees(scans.fov),
        "range_min_m": float(scans.range_min),
        "range_max_m": float(scans.range_max),
        "rate_hz": 1.0 / med,
        "stamp_jitter_s": jitter,
        "sweep_time_s": sweep,
        "quantization_m": q,
        "max_range_seen_m": float(np.max(r)) if r.size else float("nan"),
    }


def _edges(r: np.ndarray) -> np.ndarray:
    """(N, B) True where a beam's neighbours differ by more than EDGE_M (or one of them is invalid)."""
    e = np.ones(r.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        e[:, 1:-1] = ~(np.abs(r[:, 2:] - r[:, :-2]) <= EDGE_M)
    return e


def _still_pairs(dataset: Dataset, truth: Truth) -> np.ndarray:
    """Indices k of the stationary pairs (k, k+1)."""
    scans = dataset.scans
    assert scans is not None
    rel = truth.rel
    still = truth.ok & (np.hypot(rel[:, 0], rel[:, 1]) < STILL_T_M) & (np.abs(rel[:, 2]) < STILL_R_RAD)
    if dataset.odom is not None and len(dataset.odom) > 1:
        o = relative_motions(poses_at(dataset.odom.t, dataset.odom.poses, scans.t))
        still &= (np.hypot(o[:, 0], o[:, 1]) < STILL_T_M) & (np.abs(o[:, 2]) < STILL_R_RAD)
    return np.flatnonzero(still)


def noise_pmf(k: np.ndarray, q: float, sigmas: tuple[float, float], share: float) -> np.ndarray:
    """P(difference of two readings = k quanta) for one true range read twice with mixture noise
    (1 - share) N(0, s1^2) + share N(0, s2^2), each reading quantised to ``q`` (0: not quantised; then ``k`` are
    differences in units of 1 mm and the density times 1 mm is returned). The true range's offset from the
    quantisation grid is uniform (32 offsets)."""
    from scipy.special import ndtr

    k = np.asarray(k, dtype=int)
    s1, s2 = max(sigmas[0], 1e-9), max(sigmas[1], 1e-9)
    if q <= 0:
        x = k * 1e-3
        pdf = np.zeros(x.shape, dtype=float)
        for wa, sa in ((1.0 - share, s1), (share, s2)):
            for wb, sb in ((1.0 - share, s1), (share, s2)):
                sd = math.hypot(sa, sb)
                pdf += wa * wb * np.exp(-0.5 * (x / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
        return pdf * 1e-3
    u = (np.arange(32) + 0.5) / 32 * q  # offset of the true range above a grid value
    kmax = int(np.max(np.abs(k))) if k.size else 0
    a_max = int(math.ceil(6 * max(s1, s2) / q)) + kmax + 2
    a = np.arange(-a_max, a_max + 1)
    edges = (a[None, :] - 0.5) * q - u[:, None]  # (n_u, n_a): the lower edge of reading a's bin
    # P(reading = a q | u): the mixture of both components, (n_u, n_a)
    p = (1.0 - share) * (ndtr((edges + q) / s1) - ndtr(edges / s1)) + share * (
        ndtr((edges + q) / s2) - ndtr(edges / s2)
    )
    # reading 1 = a, reading 2 = a - k: shift the second copy by k (zero outside)
    n_a = a.size
    src = np.arange(n_a)[None, :] - k[:, None]  # (K, n_a)
    valid = (src >= 0) & (src < n_a)
    shifted = np.where(valid[None, :, :], p[:, np.clip(src, 0, n_a - 1)], 0.0)  # (n_u, K, n_a)
    return np.mean(np.sum(p[:, None, :] * shifted, axis=2), axis=0)


def _fit_noise(d: np.ndarray, q: float) -> tuple[float, float, float, float]:
    """(core sigma, tail sigma, tail share, log-likelihood gain over one Gaussian) of the differences ``d``
    (metres, |d| <= NOISE_WINDOW_M) by maximum likelihood; truncation to the window accounted for."""
    from scipy.optimize import minimize

    unit = q if q > 0 else 1e-3
    k_all = np.round(d / unit).astype(int)
    kmax = int(round(NOISE_WINDOW_M / unit))
    ks, counts = np.unique(k_all, return_counts=True)
    support = np.arange(-kmax, kmax + 1)

    def nll(theta: np.ndarray) -> float:
        s1, s2 = math.exp(theta[0]), math.exp(theta[1])
        share = 1.0 / (1.0 + math.exp(-theta[2]))
        p = noise_pmf(support, q, (s1, s2), share)
        z = float(np.sum(p))
        if not z > 0:
            return 1e12
        pk = np.interp(ks, support, p) / z
        return -float(np.sum(counts * np.log(np.maximum(pk, 1e-300))))

    s0 = max(float(np.std(d)) / math.sqrt(2), 1e-4)
    one = minimize(lambda th: nll(np.array([th[0], th[0], -8.0])), x0=[math.log(s0)], method="Nelder-Mead")
    best = None
    for share0, ratio in ((0.1, 4.0), (0.3, 2.5)):
        x0 = [math.log(s0 * 0.7), math.log(s0 * ratio), math.log(share0 / (1 - share0))]
        res = minimize(nll, x0=x0, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-3, "maxiter": 400})
        if best is None or res.fun < best.fun:
            best = res
    assert best is not None
    s1, s2 = math.exp(best.x[0]), math.exp(best.x[1])
    share = 1.0 / (1.0 + math.exp(-best.x[2]))
    if s2 < s1:  # name the wider component the tail
        s1, s2, share = s2, s1, 1.0 - share
    gain = float(one.fun - best.fun)
    if gain < 3.0:  # the mixture does not explain the differences better than one Gaussian
        s = math.exp(one.x[0])
        return s, s, 0.0, gain
    return s1, s2, share, gain


def _range_noise(out: LogStatistics, dataset: Dataset, truth: Truth) -> None:
    scans = dataset.scans
    assert scans is not None
    still = _still_pairs(dataset, truth)
    out.fit.setdefault("laser", {})
    name = "laser.noise"
    if still.size < 3:
        note = f"only {still.size} stationary scan pairs (the robot never stands still with the truth trusted)"
        for s, label in (
            ("sigma_mm", "range noise sigma (stationary pairs)"),
            ("tail_share", "range noise: share of the wide component"),
            ("outlier_share", "range differences beyond 5 cm (stationary pairs)"),
        ):
            out.add(_nan(f"{name}.{s}", label, "mm" if s == "sigma_mm" else "", note))
        return
    r = scans.ranges
    valid = scans.valid_mask()
    edge = _edges(np.where(valid, r, np.nan))
    a, b = still, still + 1
    use = valid[a] & valid[b] & ~edge[a] & ~edge[b]
    d = (r[b] - r[a])[use]
    inside = np.abs(d) <= NOISE_WINDOW_M
    q = float(out.fit["laser"].get("quantization_m", 0.0))
    sample = d[inside]
    if sample.size > 60_000:
        sample = np.random.default_rng(0).choice(sample, 60_000, replace=False)
    s1, s2, share, gain = _fit_noise(sample, q)
    sigma = float(np.std(d[inside])) / math.sqrt(2)
    outliers = float(np.mean(~inside))
    note = f"{still.size} stationary pairs, {d.size} range differences"
    out.add(
        Statistic(
            f"{name}.sigma_mm",
            "range noise sigma (stationary pairs)",
            "mm",
            1e3 * sigma,
            int(d.size),
            # to the micrometre: quantised readings differ by whole quanta, and float noise (1.23 - 1.2200000000000002)
            # would otherwise split every tie of the distribution that the KS distance compares
            np.round(np.abs(d[inside]) * 1e3 / math.sqrt(2), 3),
            note,
        )
    )
    out.add(
        Statistic(
            f"{name}.tail_share",
            "range noise: share of the wide component",
            "",
            share,
            int(d.size),
            None,
            f"core {1e3 * s1:.1f} mm, tail {1e3 * s2:.1f} mm",
        )
    )
    out.add(
        Statistic(
            f"{name}.outlier_share", "range differences beyond 5 cm (stationary pairs)", "", outliers, int(d.size)
        )
    )
    out.fit["laser"].update(
        {
            "noise_core_m": s1,
            "noise_tail_m": s2,
            "noise_tail_share": share,
            "noise_fit_gain": gain,
            # a reading is an outlier with probability p: a pair differs beyond the window with about 2 p
            "outlier_share": outliers / 2.0,
            "stationary_pairs": int(still.size),
        }
    )


def _dropouts(out: LogStatistics, scans: Scans) -> None:
    r = scans.ranges
    valid = scans.valid_mask()
    out.add(Statistic("laser.no_return_share", "no-return share", "", float(1.0 - valid.mean()), int(valid.size)))
    rn = np.where(valid, r, np.nan)
    # candidates: both neighbours valid and on one surface
    cand = np.zeros(r.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        cand[:, 1:-1] = valid[:, :-2] & valid[:, 2:] & (np.abs(rn[:, 2:] - rn[:, :-2]) <= EDGE_M)
    # the incidence and range from the neighbours (the beam's own range may be missing)
    mid = np.full(r.shape, np.nan)
    mid[:, 1:-1] = 0.5 * (rn[:, 2:] + rn[:, :-2])
    filled = np.where(valid, rn, mid)
    inc = np.degrees(neighbour_incidence(scans.angles, filled))
    drop = cand & ~valid
    inc_b = np.digitize(inc, INCIDENCE_BANDS_DEG[1:-1])
    rng_b = np.digitize(mid, RANGE_BANDS_M[1:-1])
    n_inc, n_rng = len(INCIDENCE_BANDS_DEG) - 1, len(RANGE_BANDS_M) - 1
    table = np.full((n_inc, n_rng), np.nan)
    counts = np.zeros((n_inc, n_rng), dtype=int)
    ok = cand & np.isfinite(inc) & np.isfinite(mid)
    for i in range(n_inc):
        for j in range(n_rng):
            sel = ok & (inc_b == i) & (rng_b == j)
            counts[i, j] = int(sel.sum())
            if counts[i, j]:
                table[i, j] = float(drop[sel].mean())
    by_inc = [
        float(drop[ok & (inc_b == i)].mean()) if np.any(ok & (inc_b == i)) else float("nan") for i in range(n_inc)
    ]
    # the rise at matched range: near and far surfaces drop out differently, and a scene's ranges are its own,
    # so the grazing band's share is set against the head-on band's range band by range band, weighted by the
    # grazing band's counts
    both = np.isfinite(table[0]) & np.isfinite(table[-1]) & (counts[-1] > 0)
    w = counts[-1] * both
    den = float(np.sum(w[both] * table[0][both]))
    rise = float(np.sum(w[both] * table[-1][both])) / den if den > 0 else float("nan")
    out.add(
        Statistic(
            "laser.dropout_share",
            "dropouts between two returns on one surface",
            "",
            float(drop[ok].mean()) if ok.any() else float("nan"),
            int(ok.sum()),
        )
    )
    out.add(
        Statistic(
            "laser.dropout_rise",
            "dropout share at >= 70 deg incidence over < 50 deg, at matched range",
            "x",
            rise,
            int(ok.sum()),
            None,
            "by incidence band: " + ", ".join(f"{v:.4f}" for v in by_inc),
        )
    )
    out.fit.setdefault("laser", {})["no_return_share"] = float(1.0 - valid.mean())
    out.fit["laser"]["dropout_share_overall"] = float(drop[ok].mean()) if ok.any() else float("nan")
    out.fit["laser"]["dropout_table"] = {
        "incidence_bands_deg": list(INCIDENCE_BANDS_DEG),
        "range_bands_m": [b if math.isfinite(b) else None for b in RANGE_BANDS_M],
        "share": [[None if not math.isfinite(v) else float(v) for v in row] for row in table],
        "count": counts.tolist(),
        "by_incidence": by_inc,
    }


def _mixed(out: LogStatistics, dataset: Dataset, truth: Truth) -> None:
    scans = dataset.scans
    assert scans is not None
    still = _still_pairs(dataset, truth)
    name, label = "laser.mixed_pixel_share", "mixed pixels per depth edge (stationary pairs)"
    if still.size < 3:
        out.add(_nan(name, label, "", f"only {still.size} stationary scan pairs"))
        out.fit.setdefault("laser", {})["mixed_pixel_share"] = float("nan")
        return
    rn = np.where(scans.valid_mask(), scans.ranges, np.nan)
    ra, rb = rn[still], rn[still + 1]
    with np.errstate(invalid="ignore"):
        # a depth edge across beam j in the first scan, its two sides where they were in the second
        gap = np.abs(ra[:, 2:] - ra[:, :-2]) > EDGE_M
        held = (np.abs(rb[:, 2:] - ra[:, 2:]) < HELD_M) & (np.abs(rb[:, :-2] - ra[:, :-2]) < HELD_M)
        edge = gap & held & np.isfinite(ra[:, 1:-1]) & np.isfinite(rb[:, 1:-1])
        # a mixed pixel: the middle beam's range is not where it was (a real surface between holds still)
        mixed = edge & (np.abs(rb[:, 1:-1] - ra[:, 1:-1]) > MIXED_MARGIN_M)
    n_e, n_m = int(edge.sum()), int(mixed.sum())
    share = n_m / n_e if n_e else float("nan")
    out.add(Statistic(name, label, "", share, n_e, None, f"{n_m} of {n_e} edge beams moved"))
    out.fit.setdefault("laser", {})["mixed_pixel_share"] = share


# ------------------------------------------------------------------------------------------------ odometry


def _spans(t: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, int]:
    """Start indices k of spans k -> k + s (s scans of about SPAN_S) whose pairs are all trusted, and s."""
    dt = np.diff(t)
    med = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 1.0
    s = max(1, int(round(SPAN_S / med)))
    n = ok.shape[0]
    if n < s:
        return np.zeros(0, dtype=int), s
    c = np.concatenate([[0], np.cumsum(~ok)])
    good = (c[s:] - c[:-s]) == 0  # by scan count: some real logs' stamps are not to be trusted pair by pair
    return np.flatnonzero(good), s


def _span_motion(poses: np.ndarray, k: np.ndarray, s: int) -> np.ndarray:
    return relative(poses[k], poses[k + s])


ODOMETRY_STATS = (
    ("odometry.heading_error_deg", "encoder guess error per 0.2 s pair, median heading", "deg"),
    ("odometry.distance_scale", "distance scale error", "%"),
    ("odometry.drift_deg_per_m", "heading drift on straights", "deg/m"),
    ("odometry.turn_error", "heading error per radian of turn", "%"),
    ("odometry.time_offset_s", "odometry vs scan stamps (positive: odometry lags)", "s"),
    ("odometry.stalls_per_km", "odometry stalls", "per km"),
)


def _time_offset(t: np.ndarray, odo_at: Any, k: np.ndarray, s: int, true_m: np.ndarray) -> tuple[float | None, str]:
    """The odometry's time offset that fits best (None and why where it cannot be measured)."""
    backward = int(np.sum(np.diff(t) < 0))
    if backward:  # shifting the odometry in time needs a clock that runs forwards
        return None, f"not measured: the scan stamps step backwards {backward} times"
    turning = np.abs(true_m[:, 2]) > math.radians(1.0)
    if turning.sum() < 30:  # the offset shows only where the robot turns
        return None, f"not measured: {int(turning.sum())} spans turn by more than 1 deg (30 needed)"

    def heading_err(lag: float) -> float:
        om = _span_motion(odo_at(lag), k, s)
        return float(np.median(np.abs(wrap_angle(om[:, 2] - true_m[:, 2]))[turning]))

    lags = np.arange(-LAG_SEARCH_S, LAG_SEARCH_S + 1e-9, 0.01)
    errs = np.array([heading_err(float(x)) for x in lags])
    i = int(np.argmin(errs))
    lag = float(lags[i])
    if 0 < i < lags.size - 1:  # parabolic refinement
        y0, y1, y2 = errs[i - 1], errs[i], errs[i + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            lag += 0.01 * 0.5 * (y0 - y2) / den
    return lag, ""


def _systematic(om: np.ndarray, true_m: np.ndarray) -> dict[str, Any]:
    """Distance scale, drift per metre on straights, heading error per radian turned, and the residual noise,
    of the odometry's span motions ``om`` against the truth's ``true_m``."""
    dist_t = np.hypot(true_m[:, 0], true_m[:, 1])
    dist_o = np.hypot(om[:, 0], om[:, 1])
    eh = wrap_angle(om[:, 2] - true_m[:, 2])
    moving = dist_t > 0.02
    scale = float(np.sum(dist_o[moving]) / np.sum(dist_t[moving]) - 1.0) if moving.sum() > 10 else float("nan")
    straight = moving & (np.abs(true_m[:, 2]) < STRAIGHT_RAD)
    drift = float(np.sum(eh[straight]) / np.sum(dist_t[straight])) if straight.sum() > 10 else float("nan")
    turning = np.abs(true_m[:, 2]) > math.radians(2.0)
    x, y = true_m[turning, 2], eh[turning]
    slope = float(np.sum(x * y) / np.sum(x * x)) if turning.sum() > 10 else float("nan")
    # what is left after the systematic model: heading noise per span, distance noise per span
    model = (slope if math.isfinite(slope) else 0.0) * true_m[:, 2] + (drift if math.isfinite(drift) else 0.0) * dist_t
    res_h = eh - model
    res_d = dist_o - (1.0 + (scale if math.isfinite(scale) else 0.0)) * dist_t
    return {
        "heading_error": eh,
        "scale": scale,
        "drift": drift,
        "slope": slope,
        "n": (int(moving.sum()), int(straight.sum()), int(turning.sum())),
        "sig_h": 1.4826 * float(np.median(np.abs(res_h - np.median(res_h)))),
        "sig_d": 1.4826 * float(np.median(np.abs(res_d - np.median(res_d)))),
    }


def _stalls(
    t: np.ndarray, odo: np.ndarray, odom_t: np.ndarray, lag: float, truth: Truth
) -> tuple[int, np.ndarray, float]:
    """(stalls, their lengths in s, the truth's path in km): runs of consecutive scan pairs without odometry
    motion while the truth moved, inside the odometry's time span."""
    o_rel = relative_motions(odo)
    inside = (t[1:] + lag <= float(np.max(odom_t))) & (t[:-1] + lag >= float(np.min(odom_t)))
    still_o = inside & (np.hypot(o_rel[:, 0], o_rel[:, 1]) < 1e-6) & (np.abs(o_rel[:, 2]) < 1e-6)
    moved = truth.ok & (
        (np.hypot(truth.rel[:, 0], truth.rel[:, 1]) > 0.01) | (np.abs(truth.rel[:, 2]) > math.radians(0.5))
    )
    st = still_o & moved
    starts = np.flatnonzero(st & ~np.concatenate([[False], st[:-1]]))
    ends = np.flatnonzero(st & ~np.concatenate([st[1:], [False]]))
    path_km = float(np.sum(np.hypot(truth.rel[truth.ok, 0], truth.rel[truth.ok, 1]))) / 1000.0
    return int(starts.size), t[ends + 1] - t[starts], path_km


def _odometry(out: LogStatistics, dataset: Dataset, truth: Truth) -> None:
    scans, odom = dataset.scans, dataset.odom
    assert scans is not None
    names = ODOMETRY_STATS
    if odom is None or len(odom) < 3:
        for n, label, unit in names:
            out.add(_nan(n, label, unit, "the log has no odometry"))
        return
    t = np.asarray(scans.t, dtype=float)
    k, s = _spans(t, truth.ok)
    if k.size < 20:
        for n, label, unit in names:
            out.add(_nan(n, label, unit, f"{k.size} trusted 0.2 s spans (20 needed)"))
        return
    true_m = _span_motion(
        Trajectory.from_increments(
            np.arange(truth.rel.shape[0] + 1.0), np.where(truth.ok[:, None], truth.rel, 0.0)
        ).poses,
        k,
        s,
    )

    def odo_at(lag: float) -> np.ndarray:
        return poses_at(odom.t, odom.poses, t + lag if lag else t)

    lag_or_none, lag_note = _time_offset(t, odo_at, k, s, true_m)
    lag = 0.0 if lag_or_none is None else lag_or_none
    odo = odo_at(lag)
    sy = _systematic(_span_motion(odo, k, s), true_m)
    n_moving, n_straight, n_turning = sy["n"]
    out.add(
        _dist(
            names[0][0],
            names[0][1],
            "deg",
            np.degrees(np.abs(sy["heading_error"])),
            note=f"{k.size} spans of {s} scan pairs",
        )
    )
    out.add(Statistic(names[1][0], names[1][1], "%", 100 * sy["scale"], n_moving))
    out.add(Statistic(names[2][0], names[2][1], "deg/m", math.degrees(sy["drift"]), n_straight))
    out.add(Statistic(names[3][0], names[3][1], "%", 100 * sy["slope"], n_turning))
    out.add(
        Statistic(
            names[4][0],
            names[4][1],
            "s",
            float("nan") if lag_or_none is None else lag,
            0 if lag_or_none is None else int(k.size),
            None,
            lag_note,
        )
    )
    n_stalls, lengths, path_km = _stalls(t, odo, np.asarray(odom.t, dtype=float), lag, truth)
    per_km = n_stalls / path_km if path_km > 0.005 else float("nan")
    note = f"{n_stalls} stalls over {1000 * path_km:.0f} m" + (
        f", median {np.median(lengths):.2f} s" if n_stalls else ""
    )
    out.add(Statistic(names[5][0], names[5][1], "per km", per_km, int(truth.ok.sum()), None, note))
    dto = np.diff(np.asarray(odom.t, dtype=float))
    dts = np.diff(t)
    out.fit["odometry"] = {
        "rate_hz": 1.0 / float(np.median(dto[dto > 0])) if np.any(dto > 0) else float("nan"),
        "time_offset_s": float("nan") if lag_or_none is None else lag,
        "distance_scale": sy["scale"],
        "drift_rad_per_m": sy["drift"],
        "turn_error": sy["slope"],
        "heading_noise_rad": sy["sig_h"],
        "distance_noise_m": sy["sig_d"],
        "span_s": s * float(np.median(dts[dts > 0])),
        "stalls_per_km": per_km,
        "stall_length_s": float(np.median(lengths)) if n_stalls else float("nan"),
        "path_m": 1000.0 * path_km,
    }


# ------------------------------------------------------------------------------------------------ operator


def _operator(out: LogStatistics, dataset: Dataset, truth: Truth) -> None:
    scans = dataset.scans
    assert scans is not None
    t = np.asarray(scans.t, dtype=float)
    dt = np.diff(t)
    med = float(np.median(dt[dt > 0]))
    ok = truth.ok & (dt > 0.5 * med) & (dt < 2.0 * med)
    rel = truth.rel
    speed = np.hypot(rel[:, 0], rel[:, 1]) / np.where(ok, dt, 1.0)
    turn = np.abs(rel[:, 2]) / np.where(ok, dt, 1.0)
    speed, turn = speed[ok], turn[ok]
    rot = np.degrees(np.abs(rel[ok, 2]))
    # acceleration over ~1 s: speed smoothed by a 1 s running mean, differenced
    w = max(1, int(round(1.0 / med)))
    if speed.size > 3 * w:
        sm = np.convolve(speed, np.ones(w) / w, mode="valid")
        acc = np.abs(np.diff(sm)) / med
    else:
        acc = np.zeros(0)
    stop = (speed < 0.02) & (turn < math.radians(2.0))
    in_place = (speed < 0.05) & (turn > math.radians(10.0))
    moving = ~stop
    out.add(_dist("operator.speed_mps", "speed while moving, median", "m/s", speed[moving]))
    out.add(_dist("operator.turn_rate_p95_dps", "turn rate, p95", "deg/s", np.degrees(turn[moving]), "p95"))
    out.add(_dist("operator.rotation_p95_deg", "rotation per scan pair, p95", "deg", rot, "p95"))
    out.add(_dist("operator.accel_p95_mps2", "acceleration (1 s), p95", "m/s^2", acc, "p95"))
    out.add(
        Statistic(
            "operator.stop_share",
            "share of time standing still",
            "",
            float(stop.mean()) if stop.size else float("nan"),
            int(stop.size),
        )
    )
    out.fit["operator"] = {
        "speed_p50_mps": float(np.median(speed[moving])) if moving.any() else float("nan"),
        "speed_p90_mps": float(np.percentile(speed[moving], 90)) if moving.any() else float("nan"),
        "turn_rate_p95_rad_s": float(np.percentile(turn[moving], 95)) if moving.any() else float("nan"),
        "in_place_turn_rate_rad_s": float(np.median(turn[in_place])) if in_place.sum() > 5 else float("nan"),
        "accel_p95_mps2": float(np.percentile(acc, 95)) if acc.size else float("nan"),
        "stop_share": float(stop.mean()) if stop.size else float("nan"),
        "in_place_share": float(in_place.mean()) if in_place.size else float("nan"),
    }


# --------------------------------------------------------------------------------------------------- scene


def _scene(out: LogStatistics, scans: Scans) -> None:
    n = len(scans)
    pick = np.unique(np.linspace(0, n - 1, min(n, MAX_SCENE_SCANS)).astype(int))
    r = scans.ranges[pick]
    valid = scans.valid_mask()[pick]
    ang = scans.angles
    x = np.where(valid, r * np.cos(ang), np.nan)
    y = np.where(valid, r * np.sin(ang), np.nan)
    w = 2 * LINE_HALF + 1
    b = r.shape[1]
    if b < w + 2:
        out.add(_nan("scene.straight_share", "straight-segment share of a scan", "", "too few beams"))
        out.add(_nan("scene.off_axis_share", "straight points off the scan's axes", "", "too few beams"))
        return

    X, Y = win(x, w, axis=1), win(y, w, axis=1)  # (M, B - w + 1, w)
    step = np.hypot(np.diff(X, axis=2), np.diff(Y, axis=2))
    rr = win(np.where(valid, r, np.nan), w, axis=1)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # windows without a return: no line there
        limit = 0.1 + 3.0 * np.nanmax(rr, axis=2) * scans.angle_increment
    with np.errstate(invalid="ignore"):
        contiguous = np.all(step < limit[..., None], axis=2)
    mx, my = X.mean(axis=2), Y.mean(axis=2)
    cxx = ((X - mx[..., None]) ** 2).mean(axis=2)
    cyy = ((Y - my[..., None]) ** 2).mean(axis=2)
    cxy = ((X - mx[..., None]) * (Y - my[..., None])).mean(axis=2)
    tr, det = cxx + cyy, cxx * cyy - cxy * cxy
    lam_min = 0.5 * tr - np.sqrt(np.maximum(0.25 * tr * tr - det, 0.0))
    with np.errstate(invalid="ignore"):
        straight_c = contiguous & (np.sqrt(np.maximum(lam_min, 0.0)) < LINE_RMS_M)
    theta = 0.5 * np.arctan2(2 * cxy, cxx - cyy)  # line direction
    straight = np.zeros(r.shape, dtype=bool)
    straight[:, LINE_HALF : b - LINE_HALF] = straight_c
    th = np.full(r.shape, np.nan)
    th[:, LINE_HALF : b - LINE_HALF] = np.where(straight_c, theta, np.nan)
    n_valid = valid.sum(axis=1)
    share = np.where(n_valid > w, straight.sum(axis=1) / np.maximum(n_valid, 1), np.nan)
    off = np.full(r.shape[0], np.nan)
    for i in range(r.shape[0]):
        a = th[i][np.isfinite(th[i])]
        if a.size < 10:
            continue
        z = np.exp(4j * a).mean()
        dom = np.angle(z) / 4.0
        dev = np.abs(np.angle(np.exp(4j * (a - dom)))) / 4.0
        off[i] = float(np.mean(dev > OFF_AXIS_RAD))
    out.add(_dist("scene.straight_share", "straight-segment share of a scan", "", share))
    out.add(_dist("scene.off_axis_share", "straight points off the scan's axes", "", off))
    out.fit["scene"] = {
        "straight_share": float(np.nanmedian(share)) if np.isfinite(share).any() else float("nan"),
        "off_axis_share": float(np.nanmedian(off)) if np.isfinite(off).any() else float("nan"),
    }


def measure(dataset: Dataset, truth: Truth, source: str = "") -> LogStatistics:
    """Every statistic of ``dataset`` (see the module's docstring), the truth's pairs where it is trusted."""
    scans = dataset.scans
    if scans is None or len(scans) < 3:
        raise InputError(f"{source or 'calibrate'}: the dataset has no laser scans (at least 3 are needed)")
    if truth.rel.shape[0] != len(scans) - 1:
        raise InputError(
            f"{source or 'calibrate'}: the truth has {truth.rel.shape[0] + 1} poses for {len(scans)} scans"
        )
    out = LogStatistics(source=source or str(dataset.meta.get("source", "")), truth_kind=truth.kind)
    _laser_geometry(out, scans)
    _range_noise(out, dataset, truth)
    _dropouts(out, scans)
    _mixed(out, dataset, truth)
    _odometry(out, dataset, truth)
    _operator(out, dataset, truth)
    _scene(out, scans)
    return out
