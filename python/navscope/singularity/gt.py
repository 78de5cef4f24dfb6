"""The ground-truth detector: spikes, steps and drift-rate changes in the per-step error increments.

Without a ground truth, relations (pairs t1, t2 with the true relative pose, Kuemmerle et al.) give the same
series at the relations' stamps (:func:`relation_increments`): the pose ``pose`` of an event is then the
solution's own.

For a solution with trajectory P and the ground truth G, both sampled on the scan stamps t_k (on the
solution's own stamps when it is slower than the laser, thinned to 10 Hz when the run has no scans), the
per-step error is the relative-motion error

    e_k = (G_{k-1}^-1 G_k)^-1 (P_{k-1}^-1 P_k)        (ex, ey, etheta), in the robot frame

i.e. what the solution got wrong on this step alone, not the accumulated error. Two magnitudes are watched,
e_t = |(ex, ey)| (m per step) and e_r = |etheta| (rad per step), and the signed components ex, ey, etheta.

The magnitudes are normalised by the true motion of the step, ``r_t = e_t / (min_t + |dp| + lever
|dtheta|)`` and ``r_r = e_r / (min_r + |dtheta|)`` (min_t = 0.02 m, min_r = 0.02 rad, lever = 0.3 m: a
rotation moves the laser and couples into the translation estimate): dead reckoning errs in proportion
to the motion (the INS model's heading error is 5 % of each rotation), so a fast turn is not a singularity
while the encoder reporting 5 cm on a step where the robot did not move (r_t = 5) is.

Self-calibration per run: each series gets a centred sliding baseline, the median over +-``window`` s
(15 s), and a sigma = max(1.4826 MAD over the same window, 0.5 * the whole run's MAD sigma, ``floor_rel``).
Indicators:

* ``error-spike``: r above baseline + ``k_spike`` sigma (k_spike = 6) and above ``min_rel`` (0.25: a
  quarter of the step's motion plus the floor);
* ``error-step``: the 5-step running median of r above baseline + ``k_step`` sigma (k_step = 3) and above
  ``min_rel``: a sustained level change (a wall contact makes the encoder's error rise for as long as the
  wheels spin);
* ``drift-rate-change``: the 2 s running mean of a signed component (ex, ey, etheta, normalised like r_t
  and r_r) away from its baseline by more than ``k_drift`` (4) times both its standard error and the
  sigma of the running mean over the whole run (a biased matcher drifts at a varying rate all along: that
  is its normal), and by ``min_drift_rel`` (0.1 of the normalising motion), on the steps that themselves
  lean that way, for at least ``drift_min_duration`` (1 s) when no spike or step comes with it: the
  solution starts drifting at another rate (a slippery patch, a biased VO in a corridor).
  That run-wide sigma is tail-aware (:func:`tail_scale`): the larger of 1.4826 MAD and the ``tail_q``
  (0.95) quantile of the absolute deviations over 1.96; for a Gaussian drift rate both agree. A
  point-to-point matcher's drift rate is heavy-tailed everywhere: its sampling bias takes a new level with
  every wall that comes into view (beams on a wall parallel to the motion pair with themselves and pull
  towards zero motion along it), and the MAD, which sees only the central half, put its everyday level
  changes of 2-3 s over the bar (a lateral 0.03 m per step at the same spot of dm-mapping's hall in every
  seed; the start along box-room's south wall). ``tail_q = 0`` gives the MAD alone.

Flagged steps closer than ``gap`` s form one window; severity is the peak strength (excess over the
threshold's excess; 1 = at the threshold). The cause comes from ground-truth kinematics first (the robot
still, neither translating more than ``still`` nor turning more than ``still_r`` per step, while the
solution moved: ``wall-contact``; the solution reporting exactly no motion while the robot moved and then
jumping: ``odometry-stall``; the encoder wrong while the robot moved: ``wheel-slip``),
then from the meta-data indicators of the same steps (VO), else ``unexplained``. A true step of the window
above ``large_t`` (0.15 m) or ``large_r`` (0.1 rad) is the stressor ``large-guess``, a true turn faster than
``fast_turn`` (0.5 rad/s) the stressor ``fast-turn``: context, not a cause. Each event's
``evidence`` holds ``error-translation`` and ``error-rotation``: the normalised error at the peak
(``value``) against its sliding baseline (``baseline``, the median) and sigma (``scale``). (After fusion,
:func:`navscope.singularity.detect` drops ``unexplained`` events below severity 2 that one kind of detector
sees alone, this one or the meta-data detector: a threshold barely crossed without any cause is the
solution's everyday variability.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from navscope.singularity._common import SEVERITY_CAP, robust_center_scale, sliding_center_scale
from navscope.singularity.records import Evidence, Pose, Singularity
from navscope.trajectory import Trajectory, relative

__all__ = ["GtParams", "error_increments", "relation_increments", "detect_gt"]


@dataclass
class GtParams:
    window: float = 15.0
    k_spike: float = 6.0
    k_step: float = 3.0
    k_drift: float = 4.0
    step_len: int = 5
    drift_len: float = 2.0
    min_t: float = 0.02
    min_r: float = 0.02
    min_rel: float = 0.25
    lever: float = 0.3
    floor_rel: float = 0.01
    min_drift_rel: float = 0.1
    drift_min_duration: float = 1.0
    floor_t: float = 0.001
    floor_r: float = 0.001
    gap: float = 0.5
    still: float = 0.005
    still_r: float = 0.01
    blocked_ratio: float = 0.3
    large_t: float = 0.15
    large_r: float = 0.1
    fast_turn: float = 0.5
    tail_q: float = 0.95


def tail_scale(x: np.ndarray, q: float = 0.95, floor: float = 0.0) -> tuple[float, float]:
    """Median and a run-wide sigma that also sees the tails: the larger of 1.4826 MAD and the ``q``
    quantile of the absolute deviations from the median divided by its Gaussian value (1.96 for q = 0.95).
    For Gaussian values both agree; for a heavy-tailed one the MAD alone understates the spread."""
    from statistics import NormalDist

    med, sig = robust_center_scale(x, floor)
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 20 or not 0.5 < q < 1.0:
        return med, sig
    z = NormalDist().inv_cdf(0.5 + q / 2.0)
    return med, max(sig, float(np.quantile(np.abs(x - med), q)) / z)


def _grid_for(traj: Trajectory, gt: Trajectory, grid: np.ndarray | None) -> np.ndarray:
    lo = max(traj.t[0], gt.t[0])
    hi = min(traj.t[-1], gt.t[-1])
    if grid is None:
        g = [traj.t[0]]
        for t in traj.t[1:]:
            if t - g[-1] >= 0.099:
                g.append(t)
        grid = np.asarray(g)
    grid = np.asarray(grid, dtype=float)
    grid = grid[(grid >= lo - 1e-9) & (grid <= hi + 1e-9)]
    # never finer than the solution itself (a 5 Hz INS on a 10 Hz scan grid would show interpolation, not error)
    own = traj.t[(traj.t >= lo - 1e-9) & (traj.t <= hi + 1e-9)]
    if grid.size > 2 and own.size > 2 and np.median(np.diff(own)) > 1.5 * np.median(np.diff(grid)):
        grid = own
    return grid


def error_increments(traj: Trajectory, gt: Trajectory, grid: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per-step relative-motion error of ``traj`` against ``gt`` on ``grid`` (see the module docstring)."""
    g = _grid_for(traj, gt, grid)
    if g.size < 3:
        return {
            "t0": g[:-1],
            "t1": g[1:],
            "err": np.zeros((max(g.size - 1, 0), 3)),
            "inc_est": np.zeros((max(g.size - 1, 0), 3)),
            "inc_gt": np.zeros((max(g.size - 1, 0), 3)),
        }
    P = traj.interpolate(g)
    G = gt.interpolate(g)
    inc_e = relative(P[:-1], P[1:])
    inc_g = relative(G[:-1], G[1:])
    err = relative(inc_g, inc_e)
    return {"t0": g[:-1], "t1": g[1:], "err": err, "inc_est": inc_e, "inc_gt": inc_g, "gt_pose": G[1:]}


def _running(x: np.ndarray, n: int, fn) -> np.ndarray:
    """Centred running median or mean over n samples (the ends padded with the nearest value)."""
    from scipy.ndimage import median_filter, uniform_filter1d

    n = max(1, int(n))
    x = np.asarray(x, dtype=float)
    if fn is np.median:
        return median_filter(x, size=n, mode="nearest")
    return uniform_filter1d(x, size=n, mode="nearest")


def relation_increments(traj: Trajectory, t1, t2, rel, poses_at=None) -> dict[str, np.ndarray]:
    """The per-step error series against relations (Kuemmerle et al.): for each relation (t1, t2, rel),
    sorted by t2 and within the trajectory's span, the error of the solution's motion from t1 to t2.
    ``poses_at(stamps)``: the solution's poses at given stamps (default: interpolated in time order)."""
    t1, t2 = np.asarray(t1, float), np.asarray(t2, float)
    rel = np.asarray(rel, float).reshape(-1, 3)
    order = np.argsort(t2, kind="stable")
    t1, t2, rel = t1[order], t2[order], rel[order]
    ok = (t1 >= traj.t[0]) & (t2 <= traj.t[-1]) & (t2 > t1)
    t1, t2, rel = t1[ok], t2[ok], rel[ok]
    at = poses_at or traj.interpolate
    a, b = at(t1), at(t2)
    inc_e = relative(a, b)
    err = relative(rel, inc_e)
    return {"t0": t1, "t1": t2, "err": err, "inc_est": inc_e, "inc_gt": rel, "gt_pose": b}


def detect_gt(
    traj: Trajectory,
    gt: Trajectory | None,
    solution: str,
    grid: np.ndarray | None = None,
    params: GtParams | None = None,
    meta_steps: Sequence[Any] | None = None,
    series: dict[str, np.ndarray] | None = None,
    detector: str = "ground-truth",
    wheels: Trajectory | None = None,
) -> tuple[list[Singularity], dict]:
    """Ground-truth singularities of one solution; returns (events, the series used). ``series``: a
    precomputed error series (:func:`relation_increments`) instead of the ground truth; ``detector``: the
    name the events carry (``relations`` for that series); ``wheels``: the run's encoder trajectory, when it
    has one: a still robot is ``wall-contact`` only where the wheels turned (a solution drifting while the
    robot stands still and its wheels do too is its own error, not a wall's)."""
    p = params or GtParams()
    if series is not None:
        s = series
    elif gt is not None:
        s = error_increments(traj, gt, grid)
    else:
        raise ValueError(f"detect_gt({solution!r}): needs the ground truth 'gt' or a precomputed 'series'")
    err = s["err"]
    n = err.shape[0]
    if n < 5:
        return [], s
    dt = float(np.median(np.diff(s["t1"]))) if n > 1 else 0.1
    dt = dt if dt > 0 else 0.1
    half = max(3, int(round(p.window / dt)))
    strength, kinds, base = _strengths(s, p, half, dt)
    idx = np.flatnonzero(kinds.any(axis=1))
    if idx.size == 0:
        return [], s
    groups: list[list[int]] = [[int(idx[0])]]
    for i in idx[1:]:
        if s["t0"][i] - s["t1"][groups[-1][-1]] <= p.gap:
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
    events = []
    for gi in groups:
        sl = np.arange(gi[0], gi[-1] + 1)
        if not kinds[sl, :2].any() and (s["t1"][gi[-1]] - s["t0"][gi[0]]) < p.drift_min_duration:
            continue  # a drift-rate change must last: a short wobble of a biased solution is its normal
        events.append(_event(s, sl, strength, kinds, base, solution, detector, p, meta_steps, wheels))
    return events, s


def _strengths(s: dict, p: GtParams, half: int, dt: float):
    """Per step: the strongest indicator (in multiples of its threshold), which of spike, step and drift fired,
    and the normalised errors (r_t, r_r) with their sliding baselines and sigmas (the evidence)."""
    err = s["err"]
    n = err.shape[0]
    strength = np.zeros(n)
    kinds = np.zeros((n, 3), dtype=bool)  # spike, step, drift
    inc_g0 = s["inc_gt"]
    r_t = np.hypot(err[:, 0], err[:, 1]) / (
        p.min_t + np.hypot(inc_g0[:, 0], inc_g0[:, 1]) + p.lever * np.abs(inc_g0[:, 2])
    )
    r_r = np.abs(err[:, 2]) / (p.min_r + np.abs(inc_g0[:, 2]))
    s["normalised"] = np.column_stack([r_t, r_r])
    base: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for vals, floor, amin in ((r_t, p.floor_rel, p.min_rel), (r_r, p.floor_rel, p.min_rel)):
        _, gsig = robust_center_scale(vals, floor)
        med, sig = sliding_center_scale(vals, half, floor)
        sig = np.maximum(sig, 0.5 * gsig)
        base.append((vals, med, sig))
        exc = vals - med
        # spike
        thr = np.maximum(p.k_spike * sig, amin)
        st = exc / thr
        kinds[:, 0] |= st >= 1
        strength = np.maximum(strength, np.where(st >= 1, st, 0))
        # step: sustained level change
        lvl = _running(vals, p.step_len, np.median) - med
        thr = np.maximum(p.k_step * sig, amin)
        st = lvl / thr
        hit = st >= 1
        # mark the whole run of steps under the running median
        kinds[:, 1] |= hit
        strength = np.maximum(strength, np.where(hit, st, 0))
    m = max(3, int(round(p.drift_len / dt)))
    norm_t = p.min_t + np.hypot(inc_g0[:, 0], inc_g0[:, 1]) + p.lever * np.abs(inc_g0[:, 2])
    norm_r = p.min_r + np.abs(inc_g0[:, 2])
    for j, amin in ((0, p.min_drift_rel), (1, p.min_drift_rel), (2, p.min_drift_rel)):
        v = err[:, j] / (norm_t if j < 2 else norm_r)
        med, sig = sliding_center_scale(v, half, p.floor_rel)
        run = _running(v - med, m, np.mean)
        # the drift rate's own variability over the run (a biased matcher drifts at a varying rate all along)
        rmed, rsig = tail_scale(run, p.tail_q, 0.0)
        run = run - rmed
        thr = np.maximum(np.maximum(p.k_drift * sig / math.sqrt(m), p.k_drift * rsig), amin)
        st = np.abs(run) / thr
        # a centred mean spreads over half its window: keep the steps that themselves lean the same way
        own = (np.sign(v - med) == np.sign(run)) & (np.abs(v - med) >= np.maximum(sig, 0.5 * amin))
        hit = (st >= 1) & own
        kinds[:, 2] |= hit
        strength = np.maximum(strength, np.where(hit, st, 0))
    return strength, kinds, base


def _event(s, sl, strength, kinds, base, solution, detector, p: GtParams, meta_steps, wheels) -> Singularity:
    """The singularity of the flagged steps ``sl``: peak, indicators, cause, evidence and stressors."""
    err, inc_e, inc_g = s["err"], s["inc_est"], s["inc_gt"]
    a, b = int(sl[0]), int(sl[-1])
    ipk = int(sl[np.argmax(strength[sl])])
    sev = min(float(strength[ipk]), SEVERITY_CAP)
    inds = [name for j, name in enumerate(("error-spike", "error-step", "drift-rate-change")) if kinds[sl, j].any()]
    cause, votes, extra = _cause(solution, sl, inc_e, inc_g, s, meta_steps, p, _wheel_steps(wheels, s, sl))
    pk = err[ipk]
    evidence = {
        name: Evidence(
            round(float(vals[ipk]), 6), round(float(med[ipk]), 6), round(float(sig[ipk]), 6), "1"
        )  # errors normalised by the step's own motion: pure numbers
        for name, (vals, med, sig) in zip(("error-translation", "error-rotation"), base)
    }
    dts = np.maximum(s["t1"][sl] - s["t0"][sl], 1e-6)
    stress = []
    if np.any(np.abs(inc_g[sl, 2]) / dts >= p.fast_turn):
        stress.append("fast-turn")
    if np.any((np.hypot(inc_g[sl, 0], inc_g[sl, 1]) >= p.large_t) | (np.abs(inc_g[sl, 2]) >= p.large_r)):
        stress.append("large-guess")
    gp = s["gt_pose"][ipk]
    return Singularity(
        solution=solution,
        t_start_s=float(s["t0"][a]),
        t_end_s=float(s["t1"][b]),
        t_peak_s=float(s["t1"][ipk]),
        pose=Pose(float(gp[0]), float(gp[1]), float(np.degrees(float(gp[2])))),
        severity=round(sev, 4),
        indicators=tuple(inds + extra),
        cause=cause,
        detectors=(detector,),
        stressors=tuple(stress),
        evidence=evidence,
        details={
            "n_steps": int(b - a + 1),
            "cause_votes": votes,
            "peak_error_increment": {
                "x_m": float(pk[0]),
                "y_m": float(pk[1]),
                "theta_deg": float(np.degrees(float(pk[2]))),
            },
        },
    )


def _wheel_steps(wheels: Trajectory | None, s: dict, sl: np.ndarray) -> np.ndarray | None:
    """The wheels' (the encoder's) translation over the steps ``sl`` of the series ``s``, or None."""
    if wheels is None or len(wheels) < 2:
        return None
    a, b = wheels.interpolate(s["t0"][sl]), wheels.interpolate(s["t1"][sl])
    inc = relative(a, b)
    return np.hypot(inc[:, 0], inc[:, 1])


def _cause(solution, sl, inc_e, inc_g, s, meta_steps, p: GtParams, wheel_t: np.ndarray | None = None):
    gt_t = np.hypot(inc_g[sl, 0], inc_g[sl, 1])
    est_t = np.hypot(inc_e[sl, 0], inc_e[sl, 1])
    moving_est = est_t > p.still
    turning = np.abs(inc_g[sl, 2]) > p.still_r
    blocked = moving_est & ~turning & ((gt_t < p.still) | (gt_t < p.blocked_ratio * est_t))
    if wheel_t is not None:  # a wall stops a robot whose wheels drive on: where they stood still, no wall
        blocked &= np.nan_to_num(wheel_t, nan=0.0) > p.still
    votes: dict[str, float] = {}
    extra: list[str] = []
    # the solution reported no motion at all while the robot moved, then jumped to catch up: a stalled logger
    stalled = (est_t < 1e-6) & (np.abs(inc_e[sl, 2]) < 1e-6) & ((gt_t > p.still) | turning)
    jumped = est_t > 2.0 * gt_t + p.still
    if stalled.any() and jumped.any():
        votes["odometry-stall"] = 2.0
        extra.append("stalled")
    elif moving_est.any() and blocked.sum() >= max(1, 0.5 * moving_est.sum()):
        votes["wall-contact"] = 2.0
        extra.append("robot-blocked")
    elif solution == "encoder":
        votes["wheel-slip"] = 2.0
    if meta_steps:
        t0, t1 = float(s["t0"][sl[0]]), float(s["t1"][sl[-1]])
        mv: dict[str, float] = {}
        for st in meta_steps:
            if st is None or st.t < t0 - 1e-6 or st.t_prev > t1 + 1e-6:
                continue
            for c, w in st.votes.get(solution, {}).items():
                mv[c] = mv.get(c, 0.0) + w
        tot = sum(mv.values())
        if tot > 0:
            for c, w in mv.items():
                if c != "unexplained":
                    votes[c] = votes.get(c, 0.0) + 1.5 * w / tot
    if not votes:
        return "unexplained", {}, extra
    cause = max(votes, key=lambda k: votes[k])
    return cause, {k: round(v, 3) for k, v in votes.items()}, extra
