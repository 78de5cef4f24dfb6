"""The meta-data monitor's rules, each written once: numpy code valid for one scan pair (scalars) and for a whole
recorded table (arrays) alike.

The online monitor (:mod:`navscope.singularity.monitor`) calls these with one pair's values and its running
baselines; the offline batch (:mod:`navscope.singularity._batch`) with every pair's values and the baselines at
every pair. A baseline is a quantity's ``(median, sigma, count)`` before the pair is judged (see the monitor's
docstring for how it is kept). Each indicator has its strength rule (1 = at the threshold), beside it the
evidence it reports when it fires (the value, the baseline and the scale it was judged against) and the
stressors it names; the baselines' keep-out rules (which values stay out of a baseline) are beside them too,
and the parameters they read (:class:`MonitorParams`, re-exported by the monitor).

The strengths are the value's excess over its baseline in units of the threshold's excess. Where a formula
divides, the divisor of the branch not taken is replaced by 1, so no rule warns on a value it does not judge.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from navscope.errors import ConfigError

__all__ = [
    "MonitorParams",
    "away_from_agreement",
    "degenerate_geometry",
    "degenerate_keep_out",
    "disagreement",
    "eig_per_pair",
    "fast_turn",
    "frozen_scan",
    "innovation",
    "large_motion",
    "laser_to_body",
    "low_overlap",
    "low_valid_ratio",
    "match_failed",
    "odometry_stalled",
    "rate_limited",
    "rejection_spike",
    "residual_jump",
    "scan_plane_tilt",
    "self_made_degeneracy",
    "sensor_dropout",
    "stall_counters",
    "valid_ratio",
]

Array = Any  # a float (one scan pair) or an ndarray (every pair of a table)


# The few array operations the rules use, each exact for one pair's scalars (plain Python, no numpy scalar
# overhead: the online monitor calls every rule on every scan pair) and for a table's arrays (numpy): the same
# selections and the same IEEE arithmetic, so a rule gives the same bits either way (tested). Transcendental
# functions (cos, sin, hypot) are numpy's in both; on scalars their results are plain floats (the same value):
# a cosine and sine remembered for the few latest angles (one step asks for those of the same heading up to
# three times), a finite hypot as Python's complex abs computes it (C's hypot, which numpy's hypot is too).
_ND = np.ndarray
_TWO_PI = 2.0 * math.pi
_COS_SIN: dict[float, tuple[float, float]] = {}


def where(c: Array, a: Array, b: Array) -> Array:
    if type(c) is _ND or type(a) is _ND or type(b) is _ND:
        return np.where(c, a, b)
    return a if c else b


def maximum(a: Array, b: Array) -> Array:
    """numpy's maximum: NaN when either is NaN."""
    if type(a) is _ND or type(b) is _ND:
        return np.maximum(a, b)
    return a if (a >= b or a != a) else b


def minimum(a: Array, b: Array) -> Array:
    """numpy's minimum: NaN when either is NaN."""
    if type(a) is _ND or type(b) is _ND:
        return np.minimum(a, b)
    return a if (a <= b or a != a) else b


def isfinite(x: Array) -> Array:
    return np.isfinite(x) if type(x) is _ND else math.isfinite(x)


def logical_not(x: Array) -> Array:
    return np.logical_not(x) if type(x) is _ND else not x


def copysign(a: Array, b: Array) -> Array:
    if type(a) is _ND or type(b) is _ND:
        return np.copysign(a, b)
    return math.copysign(a, b)


def divide(a: Array, b: Array) -> Array:
    """IEEE division (a zero divisor gives an infinity or NaN, as numpy's), for a divisor a rule cannot rule
    out as zero under every choice of parameters."""
    if type(a) is _ND or type(b) is _ND:
        return np.divide(a, b)
    if b != 0:  # also a NaN divisor
        return a / b
    if a != a or a == 0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def cos_sin(x: Array) -> tuple[Array, Array]:
    if type(x) is _ND:
        return np.cos(x), np.sin(x)
    cs = _COS_SIN.get(x)
    if cs is None or x == 0:  # not the sign of a zero sine from the other zero's entry
        if len(_COS_SIN) >= 16:
            _COS_SIN.clear()
        cs = _COS_SIN[x] = (float(np.cos(x)), float(np.sin(x)))
    return cs


def hypot(a: Array, b: Array) -> Array:
    if type(a) is _ND or type(b) is _ND:
        return np.hypot(a, b)
    if a - a == 0.0 and b - b == 0.0:  # finite
        try:
            return abs(complex(a, b))  # C's hypot(a, b), as numpy's, without a ufunc call on two scalars
        except OverflowError:  # the result is not finite
            pass
    return float(np.hypot(a, b))


@dataclass
class MonitorParams:
    history: int = 100
    min_history: int = 10
    adapt: int = 150
    k: float = 5.0
    hold: int = 3
    valid_ratio_min: float = 0.2
    valid_ratio_rel: float = 0.5
    rejection_floor: float = 0.03
    rejection_excess: float = 0.15
    residual_floor: float = 0.002
    residual_rel: float = 2.0
    condition_max: float = 100.0
    eig_min: float = 0.01
    degen_rel: float = 3.0
    dropout_abs: float = 0.1
    dropout_rel: float = 0.5
    tilt_max: float = 0.05
    large_t: float = 0.15
    large_r: float = 0.1
    fast_turn: float = 0.5
    overlap_stress: float = 0.75
    disagree_floor_t: float = 0.01
    disagree_floor_r: float = 0.01
    disagree_rel: float = 0.2
    disagree_sigma_floor: float = 0.05
    still: float = 0.01
    still_r: float = 0.01
    blocked_ratio: float = 0.3
    persistent: int = 3
    stall_eps: float = 1e-6
    stall_min: int = 3
    sigma_refresh: int = 10
    tail_q: float = 0.95

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any] | None) -> MonitorParams:
        p = cls()
        for k, v in (m or {}).items():
            if not hasattr(p, k):
                raise ConfigError(f"singularity monitor: unknown parameter {k!r}")
            setattr(p, k, type(getattr(p, k))(v))
        return p


def _wrap(a: Array) -> Array:
    if type(a) is _ND:
        return np.mod(a + math.pi, _TWO_PI) - math.pi
    # Python's float remainder is numpy's: fmod (exact), then the divisor's sign; NaN for NaN or an infinity
    return (a + math.pi) % _TWO_PI - math.pi


# ------------------------------------------------------------------------------------------ low valid ratio
def valid_ratio(recorded: Array, n_valid: Array, n_points: Array) -> Array:
    """The valid ratio: as recorded, else ``n_valid / n_points`` (NaN without points)."""
    alt = where(n_points > 0, n_valid / where(n_points > 0, n_points, 1.0), np.nan)
    return where(isfinite(recorded), recorded, alt)


def low_valid_ratio(vr: Array, med: Array, n: Array, p: MonitorParams) -> Array:
    """Below ``max(valid_ratio_min, valid_ratio_rel * baseline)`` (the absolute bar alone before ``min_history``
    values). Judged by its median; evidence ``(vr, median, sigma)``; stressor :func:`low_overlap`."""
    thr = where(n < p.min_history, p.valid_ratio_min, maximum(p.valid_ratio_min, p.valid_ratio_rel * med))
    fin = isfinite(vr)
    return where(fin & (vr < thr), thr / maximum(where(fin, vr, 1.0), 1e-3), 0.0)


def low_overlap(vr: Array, med: Array, n: Array, strength: Array, p: MonitorParams) -> Array:
    """The ``low-overlap`` stressor: the valid ratio under ``overlap_stress`` times its baseline, not fired."""
    return (n >= p.min_history) & isfinite(vr) & (strength < 1) & (vr < p.overlap_stress * med)


# ------------------------------------------------------------------------------------------ rejection spike
def rejection_spike(rr: Array, med: Array, sig: Array, n: Array, p: MonitorParams) -> Array:
    """Above ``baseline + max(k * sigma, rejection_excess)``; evidence ``(rr, median, sigma)``."""
    thr = maximum(med + p.k * sig, med + p.rejection_excess)
    ok = (n >= p.min_history) & isfinite(rr) & (rr > med)
    return where(ok, divide(rr - med, where(ok, thr - med, 1.0)), 0.0)


# ------------------------------------------------------------------------------------------ termination reason
def rate_limited(flag: Array, rate_before: Array) -> Array:
    """``iteration-cap`` / ``oscillation``: 1 on a pair with that reason unless this solution reports it on more
    than half of the recent pairs (then it is its normal behaviour)."""
    return where(flag & (rate_before <= 0.5), 1.0, 0.0)


def match_failed(failed: Array) -> Array:
    """``match-failed``: 2 on a pair the matcher gave up on."""
    return where(failed, 2.0, 0.0)


# ------------------------------------------------------------------------------------------ residual jump
def residual_jump(res: Array, med: Array, sig: Array, n: Array, p: MonitorParams) -> Array:
    """Above ``max(baseline + k * sigma, residual_rel * baseline)``; evidence ``(res, median, sigma)``."""
    thr = maximum(med + p.k * sig, p.residual_rel * med)
    ok = (n >= p.min_history) & isfinite(res) & (res > med) & (thr > med)
    return where(ok, (res - med) / where(ok, thr - med, 1.0), 0.0)


# ------------------------------------------------------------------------------------------ degenerate geometry
def eig_per_pair(eig0: Array, n_valid: Array) -> Array:
    """The smallest eigenvalue per valid pair (NaN without one)."""
    ok = isfinite(eig0) & (n_valid > 0)
    return where(ok, eig0 / where(ok, n_valid, 1.0), np.nan)


def self_made_degeneracy(cond_all: Array, p: MonitorParams) -> Array:
    """The pre-rejection set conditioned ``degen_rel`` times below the bar: a degenerate kept set is then the
    variant's own rejection's doing (an adaptive threshold that kept one wall), not the scene's."""
    return isfinite(cond_all) & (cond_all < p.condition_max / p.degen_rel)


def degenerate_geometry(
    cond: Array,
    e0n: Array,
    cmed: Array,
    cn: Array,
    emed: Array,
    en: Array,
    ok_geom: Array,
    self_made: Array,
    p: MonitorParams,
) -> Array:
    """Condition number above ``max(condition_max, degen_rel * baseline)`` or smallest eigenvalue per valid pair
    below ``min(eig_min, baseline / degen_rel)``; never on a failed match, an unknown condition or a self-made
    degeneracy. Evidence ``(cond, condition median, condition sigma)``."""
    mh = p.min_history
    cthr = where(cn < mh, p.condition_max, maximum(p.condition_max, p.degen_rel * cmed))
    ethr = where(en < mh, p.eig_min, minimum(p.eig_min, emed / p.degen_rel))
    s = where(isfinite(cond) & (cond > 0), cond / cthr, 0.0)
    s = maximum(s, where(isfinite(e0n) & (ethr > 0), ethr / maximum(e0n, 1e-12), 0.0))
    return where(ok_geom & logical_not(self_made), maximum(s, 0.0), 0.0)


def degenerate_keep_out(strength: Array, ok_geom: Array, self_made: Array) -> Array:
    """The pairs whose condition and eigenvalue stay out of the baselines: fired, not judged, or self-made."""
    return (strength >= 1) | logical_not(ok_geom) | self_made


# ------------------------------------------------------------------------------------------ sensor dropout
def sensor_dropout(vf: Array, npnt: Array, med: Array, n: Array, frozen: Array, p: MonitorParams) -> Array:
    """The valid-beam fraction below ``dropout_abs``, the number of points below ``dropout_rel`` times its
    baseline, or (at 2) a frozen scan. Evidence ``(n_points, median, 0)``."""
    s_abs = where(isfinite(vf) & (vf < p.dropout_abs), p.dropout_abs / maximum(vf, 1e-3), 0.0)
    ok = (n >= p.min_history) & isfinite(npnt) & (med > 0)
    rel = where(ok, npnt / where(med > 0, med, 1.0), np.inf)
    s = maximum(s_abs, where(rel < p.dropout_rel, p.dropout_rel / maximum(rel, 1e-3), 0.0))
    return where(frozen, maximum(s, 2.0), s)


def frozen_scan(frozen: Array) -> Array:
    """``frozen-scan``: 2 where the data scan repeats the model scan bit for bit."""
    return where(frozen, 2.0, 0.0)


# ------------------------------------------------------------------------------------------ scan-plane tilt
def scan_plane_tilt(tilt: Array, med: Array, n: Array, p: MonitorParams) -> tuple[Array, Array]:
    """The tilt away from its baseline by more than ``tilt_max``: the part of the baseline median beyond half
    the bar is the mount's (or the floor's), less is the gyro's noise. Returns the strength and the baseline
    the evidence reports (``(tilt, baseline, sigma)``: 0 before ``min_history`` values)."""
    base = where(n >= p.min_history, med, 0.0)
    off = copysign(maximum(0.0, abs(base) - 0.5 * p.tilt_max), base)
    return abs(tilt - off) / p.tilt_max, base


# ------------------------------------------------------------------------------------------ motion stressors
def laser_to_body(dx: Array, dy: Array, dth: Array, mount) -> tuple[Array, Array, Array]:
    """A laser-frame relative motion as the body-frame motion ``M * inc * M^-1``."""
    mx, my, mth = float(mount[0]), float(mount[1]), float(mount[2])
    c, s = math.cos(mth), math.sin(mth)
    ax = mx + c * dx - s * dy  # M * inc
    ay = my + s * dx + c * dy
    ath = mth + dth
    ix, iy = -(c * mx + s * my), -(-s * mx + c * my)  # M^-1 = (-R^T m, -mth)
    ca, sa = cos_sin(ath)
    return ax + ca * ix - sa * iy, ay + sa * ix + ca * iy, _wrap(ath - mth)


def large_motion(gx: Array, gy: Array, gth: Array, p: MonitorParams) -> Array:
    """The guess's motion in units of the ``large-guess`` bars (``large_t`` m, ``large_r`` rad): the stressor
    from 1 on."""
    return maximum(divide(hypot(gx, gy), p.large_t), abs(gth) / p.large_r)


def fast_turn(gth: Array, dt: Array, p: MonitorParams) -> Array:
    """The ``fast-turn`` stressor: the guess turning at ``fast_turn`` rad/s or faster."""
    return (dt > 0) & (abs(gth) / where(dt > 0, dt, 1.0) >= p.fast_turn)


# ------------------------------------------------------------------------------------------ disagreement
def innovation(a, b, p: MonitorParams) -> tuple[Array, Array, Array]:
    """The signed error ``a^-1 b`` between two sources' increments (``(x, y, theta)`` each, scalars or arrays),
    per component normalised by the motion: ``(ex, ey) / (floor_t + rel * |motion_t|)``, ``etheta / (floor_r +
    rel * |motion_r|)``."""
    ax, ay, ath = a
    bx, by, bth = b
    c, s = cos_sin(ath)
    dx, dy = bx - ax, by - ay
    mt = maximum(hypot(ax, ay), hypot(bx, by))
    mr = maximum(abs(ath), abs(bth))
    nt = p.disagree_floor_t + p.disagree_rel * mt
    nr = p.disagree_floor_r + p.disagree_rel * mr
    return divide(c * dx + s * dy, nt), divide(-s * dx + c * dy, nt), divide(_wrap(bth - ath), nr)


def away_from_agreement(u: Array, med: Array) -> Array:
    """How far a normalised disagreement ``u`` departs from its baseline ``med`` away from agreement (0): the
    whole departure when it moves away from 0 (or the baseline is 0), none when it lies between the baseline and
    0 (the two sources agree better than usual: no evidence that either failed), and only the part beyond 0 when
    it crosses to the other side."""
    d = u - med
    return where(d * med >= 0.0, abs(d), where(u * med < 0.0, abs(u), 0.0))


def disagreement(u: Array, med: Array, sig: Array, n: Array, p: MonitorParams) -> Array:
    """One component's strength: its departure from its baseline away from agreement over ``max(1, k * sigma)``,
    judged from ``min_history`` values on (before, a biased solution would be flagged for its bias). The pair of
    sources fires on its strongest component, whose ``(u, median, sigma)`` is the evidence."""
    return where(n >= p.min_history, away_from_agreement(u, med) / maximum(1.0, p.k * sig), 0.0)


# ------------------------------------------------------------------------------------------ odometry stall
def odometry_stalled(vo, enc, p: MonitorParams) -> Array:
    """The encoder exactly still (below ``stall_eps``) while VO moves (more than ``still`` m or ``still_r``
    rad)."""
    vmove = (hypot(vo[0], vo[1]) > p.still) | (abs(vo[2]) > p.still_r)
    return (hypot(enc[0], enc[1]) < p.stall_eps) & (abs(enc[2]) < p.stall_eps) & vmove


def stall_counters(run: int, after: int, stalled: bool, p: MonitorParams) -> tuple[int, int]:
    """The stall's counters after a pair with both increments: the stalled pairs in a row, and the pairs still
    to watch after a stall of ``stall_min`` or more (``hold``: the jump that catches up)."""
    if stalled:
        return run + 1, after
    if run >= p.stall_min:
        return 0, p.hold
    return 0, after - 1 if after > 0 else after
