"""Shared pieces of the detectors: robust statistics, SE(2) increments, causes, axis names."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from navscope.singularity.records import level_of
from navscope.trajectory import Trajectory, compose, inverse, relative

__all__ = [
    "CAUSES",
    "SEVERITY_CAP",
    "robust_center_scale",
    "sliding_center_scale",
    "body_increment_from_laser",
    "increments_at",
    "axis_name",
    "mean_axis",
    "level_of",  # the one level rule, navscope.singularity.records'
]

CAUSES = (
    "wall-contact",
    "wheel-slip",
    "degenerate-geometry",
    "low-overlap",
    "outliers",
    "dynamic-obstacle",
    "sensor-dropout",
    "scan-plane-tilt",
    "odometry-stall",
    "unexplained",
)

SEVERITY_CAP = 10.0

MAD_TO_SIGMA = 1.4826


def robust_center_scale(x: np.ndarray, floor: float = 0.0) -> tuple[float, float]:
    """Median and MAD-based sigma (1.4826 MAD) of the finite values, the sigma at least ``floor``."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return 0.0, float(floor)
    med = float(np.median(x))
    mad = float(np.median(np.abs(x - med))) * MAD_TO_SIGMA
    return med, max(mad, float(floor))


def sliding_center_scale(x: np.ndarray, half: int, floor: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Centred sliding median (window 2*half+1, the ends padded with the nearest value) and the sliding
    median of the absolute deviations from it, times 1.4826, at least ``floor``. NaNs count as the median."""
    from scipy.ndimage import median_filter

    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return x.copy(), x.copy()
    fin = np.isfinite(x)
    fill = float(np.median(x[fin])) if fin.any() else 0.0
    xf = np.where(fin, x, fill)
    size = int(2 * half + 1)
    med = median_filter(xf, size=size, mode="nearest")
    sig = median_filter(np.abs(xf - med), size=size, mode="nearest") * MAD_TO_SIGMA
    return med, np.maximum(sig, float(floor))


def body_increment_from_laser(inc_laser: np.ndarray, mount) -> np.ndarray:
    """Laser-frame relative motions (K, 3) as body-frame motions: M * inc * M^-1."""
    m = np.asarray(mount, dtype=float)
    return compose(compose(m, np.asarray(inc_laser, dtype=float)), inverse(m))


def increments_at(traj: Trajectory | None, t0: np.ndarray, t1: np.ndarray) -> np.ndarray | None:
    """Body-frame relative motion of ``traj`` between stamps t0 and t1 (K, 3); NaN outside its span."""
    if traj is None or len(traj) < 2:
        return None
    a = traj.interpolate(t0)
    b = traj.interpolate(t1)
    inc = relative(a, b)
    lo, hi = traj.t[0] - 1e-6, traj.t[-1] + 1e-6
    out = (np.asarray(t0) < lo) | (np.asarray(t1) > hi)
    inc[out] = np.nan
    return inc


def axis_name(direction_world: Iterable[float], weak_theta: float, rot_share: float = 0.7, tol_deg: float = 15.0):
    """Name the weak direction: ``rotation`` when the rotational component dominates, else ``x``/``y`` when
    within ``tol_deg`` of a world axis, else the angle as ``"<deg>deg"`` (in [0, 180))."""
    dx, dy = (float(v) for v in direction_world)
    if abs(weak_theta) >= rot_share or (dx == 0.0 and dy == 0.0):
        return "rotation", None
    ang = math.degrees(math.atan2(dy, dx)) % 180.0
    if min(ang, 180.0 - ang) <= tol_deg:
        return "x", ang
    if abs(ang - 90.0) <= tol_deg:
        return "y", ang
    return f"{ang:.0f}deg", ang


def mean_axis(dirs: np.ndarray) -> tuple[float, float]:
    """Mean of sign-free directions (doubled-angle average), as a unit vector."""
    d = np.asarray(dirs, dtype=float).reshape(-1, 2)
    d = d[np.all(np.isfinite(d), axis=1)]
    if d.size == 0:
        return (float("nan"), float("nan"))
    a = np.arctan2(d[:, 1], d[:, 0])
    c, s = np.cos(2 * a).mean(), np.sin(2 * a).mean()
    m = 0.5 * math.atan2(s, c)
    return (math.cos(m), math.sin(m))
