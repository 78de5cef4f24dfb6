"""Is the laser scanner interlaced? An estimate per log, from the scans and the encoder's turn rate.

Some scanners (a SICK LMS at 0.5 deg is the common one) take a scan as two interleaved 1-degree sweeps, the
second a few milliseconds after the first: while the robot turns at rate ``w``, the odd beams see the world
rotated by ``w * offset`` against the even beams. Matching each scan's odd beams (data) against its even beams
(model) with PLICP gives that rotation; over the scans where the robot turns, a least-squares fit of the
rotation against the turn rate through the origin gives the sweep offset (seconds; positive: the odd beams
are later), refitted once without the pairs whose residual is above 3 robust deviations (odometry that stalls
or jumps gives wrong turn rates).

The scanner is called interlaced when the offset is at least ``MIN_OFFSET_S`` and at least ``MIN_SIGMAS`` times
its standard error. The VO solutions then take segment and normal neighbours from the same sweep
(``IcpParams.sweeps = 2``). A non-interlaced scanner's odd and even beams are one beam time apart (tens of
microseconds): nothing is detected, and nothing changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from navscope.dataset import Dataset, Scans
from navscope.trajectory import poses_at

__all__ = ["estimate_interlace", "MIN_OFFSET_S", "MIN_SIGMAS", "MIN_TURN_RATE"]

MIN_OFFSET_S = 2e-3
MIN_SIGMAS = 5.0
MIN_TURN_RATE = 0.15  # rad/s: scans turning slower say little about the offset
_MIN_SCANS = 12


def _turn_rates(dataset: Dataset, scans: Scans) -> np.ndarray | None:
    """Encoder turn rate at each scan (rad/s; NaN where unknown), by central differences of the heading."""
    odom = dataset.odom
    if odom is None or len(odom) < 3:
        return None
    th = np.unwrap(poses_at(odom.t, odom.poses, scans.t)[:, 2])
    t = np.asarray(scans.t, dtype=float)
    w = np.full(t.shape, np.nan)
    dt = t[2:] - t[:-2]
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = (dt > 1e-3) & (dt < 2.0)
        w[1:-1] = np.where(ok, (th[2:] - th[:-2]) / np.where(ok, dt, 1.0), np.nan)
    return w


def estimate_interlace(dataset: Dataset, max_scans: int = 300) -> dict[str, Any]:
    """The interlace estimate of a dataset's scans: ``interlaced``, ``sweeps`` (1 or 2), ``offset_s`` and its
    standard error ``offset_std_s``, ``n_scans`` used and ``note`` (why it could not be estimated)."""
    import navscope

    out: dict[str, Any] = {
        "interlaced": False,
        "sweeps": 1,
        "offset_s": None,
        "offset_std_s": None,
        "n_scans": 0,
        "note": None,
        "min_offset_s": MIN_OFFSET_S,
        "min_sigmas": MIN_SIGMAS,
    }
    scans = dataset.scans
    if scans is None or len(scans) < 3 or scans.n_beams < 40:
        out["note"] = "too few scans or beams"
        return out
    w = _turn_rates(dataset, scans)
    if w is None:
        out["note"] = "no encoder odometry for the turn rate"
        return out
    cand = np.flatnonzero(np.isfinite(w) & (np.abs(w) >= MIN_TURN_RATE))
    if cand.size < _MIN_SCANS:
        out["note"] = f"the robot turns (>= {MIN_TURN_RATE} rad/s) at fewer than {_MIN_SCANS} scans"
        return out
    # spread over the log: every k-th turning scan
    pick = cand[np.linspace(0, cand.size - 1, min(max_scans, cand.size)).round().astype(int)]
    pick = np.unique(pick)
    rot, rate = [], []
    for k in pick:
        p = scans.points(int(k))
        even, odd = p[0::2], p[1::2]
        if np.isfinite(even[:, 0]).sum() < 20 or np.isfinite(odd[:, 0]).sum() < 20:
            continue
        r = navscope.match(odd, even, variant="plicp-at")
        if r.converged:
            rot.append(r.pose[2])
            rate.append(w[k])
    x, y = np.asarray(rate), np.asarray(rot)
    if x.size < _MIN_SCANS:
        out["note"] = f"fewer than {_MIN_SCANS} turning scans matched their own sweeps"
        return out
    keep = np.ones(x.size, dtype=bool)
    tau = sd = 0.0
    for _ in range(2):
        xx, yy = x[keep], y[keep]
        sxx = float(np.dot(xx, xx))
        tau = float(np.dot(xx, yy) / sxx)
        res = y - tau * x
        rk = res[keep]
        sd = float(np.sqrt(np.dot(rk, rk) / max(rk.size - 1, 1) / sxx))
        mad = 1.4826 * float(np.median(np.abs(rk - np.median(rk))))
        keep = np.abs(res) <= 3.0 * max(mad, 1e-9)
        if keep.sum() < _MIN_SCANS:
            break
    interlaced = abs(tau) >= MIN_OFFSET_S and abs(tau) >= MIN_SIGMAS * sd
    out.update(
        interlaced=bool(interlaced),
        sweeps=2 if interlaced else 1,
        offset_s=tau,
        offset_std_s=sd,
        n_scans=int(keep.sum()),
    )
    return out
