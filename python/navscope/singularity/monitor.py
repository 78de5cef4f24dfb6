"""The meta-data detector, online: one scan pair's matcher meta-data at a time.

``SingularityMonitor.update`` takes one row of the matcher's diagnostics (the columns of
``RUN/diagnostics/<vo>.parquet``: ``t, t_prev, n_points, n_valid, valid_ratio, rejection_ratio, residual,
reason, eig0..eig2, condition, weak_*, weak_world_*, dx, dy, dtheta, guess_*`` ...), optionally the body-frame
increments of the encoder and the INS over the same interval, the fraction of valid beams of the data scan
and the tilt of the scan plane (from an IMU). It returns at once the indicators of this step
(``monitor.last``) and, with a delay of at most ``hold`` scans, the events that have closed. The offline
meta-data detector (:func:`detect_meta`) is this monitor run over the recorded table, so the two agree by
construction.

Indicators (``fired`` when the strength, value over threshold, reaches 1):

* ``low-valid-ratio``: valid ratio below ``max(valid_ratio_min, valid_ratio_rel * median)`` (CSM fails
  below 20 %).
* ``rejection-spike``: rejection ratio above ``median + k * sigma`` and ``median + rejection_excess``.
* ``iteration-cap`` / ``oscillation`` / ``match-failed``: the termination reason (``max_iterations``,
  ``oscillation``, ``too_few_correspondences`` or ``diverged``); a reason that this solution reports on
  more than half of the recent pairs is its normal behaviour and does not fire; a cap or an oscillation
  alone opens no event unless it repeats on ``persistent`` (3) consecutive pairs or comes with large
  motion or another indicator.
* ``residual-jump``: residual above ``median + k * sigma`` and ``residual_rel * median``.
* ``degenerate-geometry``: condition number above ``condition_max`` or smallest eigenvalue per valid pair
  below ``eig_min`` (100 and 0.01, the testbed's own bar for a degenerate view). Absolute, not
  self-calibrated: a whole corridor is degenerate. Measured: a feature-rich room 4-10 and 0.08-0.19, a 2 m
  corridor 70-500 and 0.003-0.017, a round room 260-770 and 0.001-0.003. The weak direction is named in the
  world frame (``x``, ``y``, ``rotation`` or ``"<deg>deg"``). Alone, it opens an event only after
  ``persistent`` (3) consecutive pairs.
* ``sensor-dropout``: valid-beam fraction below ``dropout_abs`` or below ``dropout_rel`` times its median,
  or (``frozen-scan``) the data scan equal to the previous one in every beam (a frozen sensor).
* ``scan-plane-tilt``: tilt above ``tilt_max`` (rad), when a tilt is given.
* ``large-motion``: the encoder (or guess) increment above ``large_t`` (0.15 m) or ``large_r`` (0.1 rad)
  per pair; context only,
  it names the cause of other indicators but never opens an event by itself.
* ``disagreement-<a>-<b>``: normalised innovation between the increments of two sources,
  ``n = max(|dt| / (floor_t + rel * |motion_t|), |dtheta| / (floor_r + rel * |motion_r|))`` fired when
  ``n > max(1, median + k * sigma)`` (self-calibrated: a noisy INS raises its own bar). The odd one out of
  VO, encoder and INS is the solution the step is attributed to; the encoder being the odd one out is a
  ``wall-contact`` when VO says the robot is still (``< still`` m and under ``blocked_ratio`` of the
  encoder's motion) and ``wheel-slip`` otherwise.

Events: the pairs where any indicator of a solution fires make one event until ``hold`` (3) quiet pairs
follow; when another cause dominates ``hold`` consecutive pairs (a dropout inside a long degenerate
corridor), the event closes and a new one starts, so each event has one cause.

Self-calibration: every relative test uses the median and sigma = 1.4826 MAD of the last ``history``
values of that quantity that did not fire (after ``adapt`` consecutive firing steps the values enter anyway,
so a lasting change of regime becomes the new normal), and only after ``min_history`` values; absolute tests
apply from the first pair. ``k`` = 5.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from navscope.trajectory import relative
from navscope.singularity._common import axis_name, level_of, mean_axis, robust_center_scale

__all__ = ["MonitorParams", "SingularityMonitor", "Step"]

# never open an event alone: large motion names a cause; an iteration cap or an oscillation on its own is
# benign unless it repeats on `persistent` consecutive pairs or comes with large motion
CONTEXT = {"large-motion", "iteration-cap", "oscillation"}
WEAK = {"iteration-cap", "oscillation"}
FAIL_REASONS = {"too_few_correspondences": "match-failed", "diverged": "match-failed"}

# cause votes per indicator (the event's cause is the cause with the largest total)
VOTES = {
    "sensor-dropout": ("sensor-dropout", 3.0),
    "scan-plane-tilt": ("scan-plane-tilt", 3.0),
    "degenerate-geometry": ("degenerate-geometry", 2.0),
    "low-valid-ratio": ("low-overlap", 1.5),
    "rejection-spike": ("outliers", 1.0),
    "residual-jump": ("outliers", 0.5),
}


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
    dropout_abs: float = 0.1
    dropout_rel: float = 0.5
    tilt_max: float = 0.05
    large_t: float = 0.15
    large_r: float = 0.1
    disagree_floor_t: float = 0.01
    disagree_floor_r: float = 0.01
    disagree_rel: float = 0.2
    still: float = 0.01
    blocked_ratio: float = 0.3
    persistent: int = 3

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any] | None) -> "MonitorParams":
        p = cls()
        for k, v in (m or {}).items():
            if not hasattr(p, k):
                from navscope.errors import ConfigError

                raise ConfigError(f"singularity monitor: unknown parameter {k!r}")
            setattr(p, k, type(getattr(p, k))(v))
        return p


@dataclass
class Step:
    """What the monitor saw on one scan pair: indicator strengths (>= 1 = fired) per solution."""

    t: float
    t_prev: float
    indicators: dict[str, dict[str, float]] = field(default_factory=dict)
    votes: dict[str, dict[str, float]] = field(default_factory=dict)
    values: dict[str, float] = field(default_factory=dict)
    direction_world: tuple[float, float] | None = None
    weak_theta: float = 0.0

    def fired(self, solution: str) -> list[str]:
        return sorted(k for k, v in self.indicators.get(solution, {}).items() if v >= 1.0)


class _History:
    def __init__(self, n: int):
        self.buf: deque = deque(maxlen=n)
        self.run = 0

    def stats(self, floor: float) -> tuple[float, float, int]:
        if not self.buf:
            return 0.0, floor, 0
        med, sig = robust_center_scale(np.fromiter(self.buf, float), floor)
        return med, sig, len(self.buf)

    def push(self, x: float, fired: bool, adapt: int) -> None:
        if not math.isfinite(x):
            return
        if fired:
            self.run += 1
            if self.run < adapt:
                return
        else:
            self.run = 0
        self.buf.append(x)


def _f(meta: Mapping[str, Any], key: str, default=float("nan")) -> float:
    v = meta.get(key, default)
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


class _Open:
    def __init__(self) -> None:
        self.steps: list[Step] = []
        self.quiet = 0
        self.strength: list[float] = []
        self.poses: list[Any] = []
        self.votes: dict[str, float] = {}
        self.pending: list[tuple] = []
        self.sol = ""

    def add(self, st: Step, strength: float, pose, sol: str) -> None:
        self.sol = sol
        self.steps.append(st)
        self.strength.append(strength)
        self.poses.append(pose)
        for c, w in st.votes.get(sol, {}).items():
            self.votes[c] = self.votes.get(c, 0.0) + w

    def absorb_pending(self) -> None:
        for x in self.pending:
            self.add(x[0], x[1], x[2], self.sol)
        self.pending = []

    def cause(self) -> str | None:
        named = {c: w for c, w in self.votes.items() if c != "unexplained"}
        return max(named, key=named.get) if named else None


def _dominant(st: Step, sol: str) -> str | None:
    v = st.votes.get(sol, {})
    return max(v, key=v.get) if v else None


class SingularityMonitor:
    """Online meta-data singularity detector for one VO solution (see the module docstring).

    ``update(meta, encoder_inc=None, ins_inc=None, vo_inc=None, valid_fraction=None, tilt=None, pose=None)``
    -> list of closed events (dicts in the singularities.json event form, without ``id``); ``flush()`` closes
    what is open at the end of a log. Events are attributed to ``solution`` (the VO), to ``encoder`` or to
    ``ins`` when that source is the odd one out.
    """

    def __init__(self, solution: str = "vo", params: MonitorParams | Mapping[str, Any] | None = None,
                 mount=(0.0, 0.0, 0.0), encoder: str = "encoder", ins: str = "ins"):
        self.solution = solution
        self.encoder_name = encoder
        self.ins_name = ins
        self.p = params if isinstance(params, MonitorParams) else MonitorParams.from_mapping(params)
        self.mount = np.asarray(mount, dtype=float)
        n = self.p.history
        self._h = {k: _History(n) for k in ("valid_ratio", "rejection", "residual", "points", "ve", "vi", "ei", "cap", "osc")}
        self._open: dict[str, _Open] = {}
        self._rej_run = 0
        self._weak_run: dict[str, int] = {}
        self._deg_run: dict[str, int] = {}
        self.last: Step | None = None
        self.steps = 0

    # ------------------------------------------------------------------------------------------ public
    def update(self, meta: Mapping[str, Any], encoder_inc=None, ins_inc=None, vo_inc=None,
               valid_fraction: float | None = None, tilt: float | None = None, pose=None,
               frozen: bool | None = None) -> list[dict]:
        st = self._evaluate(meta, encoder_inc, ins_inc, vo_inc, valid_fraction, tilt, frozen)
        self.last = st
        self.steps += 1
        return self._accumulate(st, pose)

    def flush(self) -> list[dict]:
        out = [self._close(sol) for sol in list(self._open)]
        self._open.clear()
        return [e for e in out if e is not None]

    @property
    def delay(self) -> int:
        """The most scans after the last active one before an event is emitted."""
        return self.p.hold

    # ------------------------------------------------------------------------------------------ one step
    def _evaluate(self, meta, enc, ins, vo, valid_fraction, tilt, frozen=None) -> Step:
        p = self.p
        t = _f(meta, "t", 0.0)
        t_prev = _f(meta, "t_prev", t)
        st = Step(t=t, t_prev=t_prev)
        ind: dict[str, float] = {}
        h = self._h

        # valid-correspondence ratio
        vr = _f(meta, "valid_ratio")
        if not math.isfinite(vr):
            nv, npnt = _f(meta, "n_valid"), _f(meta, "n_points")
            vr = nv / npnt if npnt and npnt > 0 else float("nan")
        med, _, n = h["valid_ratio"].stats(0.0)
        thr = p.valid_ratio_min if n < p.min_history else max(p.valid_ratio_min, p.valid_ratio_rel * med)
        s = thr / max(vr, 1e-3) if math.isfinite(vr) and vr < thr else 0.0
        ind["low-valid-ratio"] = s
        h["valid_ratio"].push(vr, s >= 1, p.adapt)
        st.values["valid_ratio"] = vr

        # rejection-rate spike
        rr = _f(meta, "rejection_ratio")
        med, sig, n = h["rejection"].stats(p.rejection_floor)
        s = 0.0
        if n >= p.min_history and math.isfinite(rr):
            thr = max(med + p.k * sig, med + p.rejection_excess)
            s = (rr - med) / (thr - med) if rr > med else 0.0
        ind["rejection-spike"] = s
        h["rejection"].push(rr, s >= 1, p.adapt)
        self._rej_run = self._rej_run + 1 if s >= 1 else 0
        st.values["rejection_ratio"] = rr

        # termination reason
        reason = str(meta.get("reason", "converged") or "converged")
        osc_rate = float(np.mean(h["osc"].buf)) if h["osc"].buf else 0.0
        cap_rate = float(np.mean(h["cap"].buf)) if h["cap"].buf else 0.0
        ind["iteration-cap"] = 1.0 if reason == "max_iterations" and cap_rate <= 0.5 else 0.0
        ind["oscillation"] = 1.0 if reason == "oscillation" and osc_rate <= 0.5 else 0.0
        ind["match-failed"] = 2.0 if reason in FAIL_REASONS else 0.0
        h["cap"].buf.append(1.0 if reason == "max_iterations" else 0.0)
        h["osc"].buf.append(1.0 if reason == "oscillation" else 0.0)

        # residual jump
        res = _f(meta, "residual")
        med, sig, n = h["residual"].stats(p.residual_floor)
        s = 0.0
        if n >= p.min_history and math.isfinite(res):
            thr = max(med + p.k * sig, p.residual_rel * med)
            s = (res - med) / (thr - med) if res > med and thr > med else 0.0
        ind["residual-jump"] = s
        h["residual"].push(res, s >= 1, p.adapt)
        st.values["residual"] = res

        # degenerate geometry
        cond = _f(meta, "condition")
        eig0 = _f(meta, "eig0")
        nval = _f(meta, "n_valid")
        e0n = eig0 / nval if math.isfinite(eig0) and nval and nval > 0 else float("nan")
        s = 0.0
        if math.isfinite(cond) and cond > 0:
            s = max(s, cond / p.condition_max)
        if math.isfinite(e0n):
            s = max(s, p.eig_min / max(e0n, 1e-12))
        ok_geom = reason not in FAIL_REASONS and math.isfinite(cond)
        ind["degenerate-geometry"] = s if ok_geom else 0.0
        st.values["condition"] = cond
        st.values["eig0_per_pair"] = e0n
        wx, wy = _f(meta, "weak_world_x"), _f(meta, "weak_world_y")
        if math.isfinite(wx) and math.isfinite(wy):
            st.direction_world = (wx, wy)
        st.weak_theta = _f(meta, "weak_theta", 0.0)

        # sensor dropout (few valid beams)
        npnt = _f(meta, "n_points")
        med, _, n = h["points"].stats(0.0)
        s = 0.0
        if valid_fraction is not None and math.isfinite(valid_fraction):
            s = p.dropout_abs / max(valid_fraction, 1e-3) if valid_fraction < p.dropout_abs else 0.0
            st.values["valid_fraction"] = float(valid_fraction)
        if n >= p.min_history and math.isfinite(npnt) and med > 0:
            rel = npnt / med
            if rel < p.dropout_rel:
                s = max(s, p.dropout_rel / max(rel, 1e-3))
        if frozen:  # the data scan repeats the model scan bit for bit: a frozen sensor, no noise at all
            s = max(s, 2.0)
            ind["frozen-scan"] = 2.0
        ind["sensor-dropout"] = s
        h["points"].push(npnt, s >= 1, p.adapt)

        # scan-plane tilt
        if tilt is not None and math.isfinite(tilt):
            ind["scan-plane-tilt"] = abs(tilt) / p.tilt_max
            st.values["tilt"] = float(tilt)

        # increments (body frame)
        if vo is None:
            dx, dy, dth = _f(meta, "dx"), _f(meta, "dy"), _f(meta, "dtheta")
            if all(math.isfinite(v) for v in (dx, dy, dth)):
                m = self.mount
                vo = _laser_to_body((dx, dy, dth), m)
        enc = _inc(enc)
        ins = _inc(ins)
        vo = _inc(vo)
        guess = enc
        if guess is None:
            gx, gy, gt = _f(meta, "guess_dx"), _f(meta, "guess_dy"), _f(meta, "guess_dtheta")
            if all(math.isfinite(v) for v in (gx, gy, gt)):
                guess = _laser_to_body((gx, gy, gt), self.mount)
        large = 0.0
        if guess is not None:
            large = max(math.hypot(guess[0], guess[1]) / p.large_t, abs(guess[2]) / p.large_r)
        st.values["large_motion"] = large

        # disagreement between sources
        dis = {}
        for key, a, b in (("ve", vo, enc), ("vi", vo, ins), ("ei", enc, ins)):
            if a is None or b is None:
                continue
            nval_ = self._innovation(a, b)
            med, sig, n = h[key].stats(0.05)
            thr = 1.0 if n < p.min_history else max(1.0, med + p.k * sig)
            s = nval_ / thr
            dis[key] = s
            h[key].push(nval_, s >= 1, p.adapt)
            st.values[f"innovation_{key}"] = nval_

        vo_ind = {k: v for k, v in ind.items()}
        votes_vo: dict[str, float] = {}
        enc_ind: dict[str, float] = {}
        ins_ind: dict[str, float] = {}
        votes_enc: dict[str, float] = {}
        votes_ins: dict[str, float] = {}
        vo_quality_bad = any(v >= 1 for k, v in ind.items())
        f = {k: v >= 1 for k, v in dis.items()}
        odd = None
        if f.get("ve") and f.get("ei") and not f.get("vi"):
            odd = "enc"
        elif f.get("ve") and f.get("vi") and not f.get("ei"):
            odd = "vo"
        elif f.get("vi") and f.get("ei") and not f.get("ve"):
            odd = "ins"
        elif f.get("ve") and f.get("vi") and f.get("ei"):
            best = min(dis, key=dis.get)
            odd = {"ve": "ins", "vi": "enc", "ei": "vo"}[best]
        elif f.get("ve") and "vi" not in dis:
            odd = "vo" if vo_quality_bad else "enc"
        elif f.get("vi") and "ve" not in dis:
            odd = "vo" if vo_quality_bad else "ins"
        if odd == "vo":
            vo_ind["disagreement"] = max(dis.get("ve", 0.0), dis.get("vi", 0.0))
        elif odd == "enc" and vo is not None and enc is not None:
            s = max(dis.get("ve", 0.0), dis.get("ei", 0.0))
            enc_ind["disagreement-vo-encoder"] = s
            vt, et = math.hypot(vo[0], vo[1]), math.hypot(enc[0], enc[1])
            blocked = et > p.still and (vt < p.still or vt < p.blocked_ratio * et)
            enc_ind["blocked" if blocked else "encoder-slip"] = s
            votes_enc["wall-contact" if blocked else "wheel-slip"] = 2.0
        elif odd == "ins":
            s = max(dis.get("vi", 0.0), dis.get("ei", 0.0))
            ins_ind["disagreement-vo-ins"] = s
            votes_ins["large-motion" if large >= 1 else "unexplained"] = 1.0

        # VO causes
        if any(v >= 1 for v in vo_ind.values()):
            for name, (cause, w) in VOTES.items():
                if vo_ind.get(name, 0.0) >= 1:
                    votes_vo[cause] = votes_vo.get(cause, 0.0) + w
            if vo_ind.get("sensor-dropout", 0) >= 1 or vo_ind.get("frozen-scan", 0) >= 1:
                votes_vo.pop("low-overlap", None)
                votes_vo.pop("outliers", None)
            if self._rej_run >= p.persistent:
                votes_vo["dynamic-obstacle"] = votes_vo.get("dynamic-obstacle", 0.0) + 1.2
            if large >= 1:
                vo_ind["large-motion"] = large
                votes_vo["large-motion"] = votes_vo.get("large-motion", 0.0) + 1.5
            if not votes_vo:
                votes_vo["unexplained"] = 0.1
        st.indicators[self.solution] = vo_ind
        st.votes[self.solution] = votes_vo
        if enc_ind:
            st.indicators[self.encoder_name] = enc_ind
            st.votes[self.encoder_name] = votes_enc
        if ins_ind:
            st.indicators[self.ins_name] = ins_ind
            st.votes[self.ins_name] = votes_ins
        return st

    def _innovation(self, a, b) -> float:
        p = self.p
        e = relative(np.asarray(a, float), np.asarray(b, float))
        mt = max(math.hypot(a[0], a[1]), math.hypot(b[0], b[1]))
        mr = max(abs(a[2]), abs(b[2]))
        nt = math.hypot(e[0], e[1]) / (p.disagree_floor_t + p.disagree_rel * mt)
        nr = abs(float(e[2])) / (p.disagree_floor_r + p.disagree_rel * mr)
        return max(nt, nr)

    # ------------------------------------------------------------------------------------------ events
    def _accumulate(self, st: Step, pose) -> list[dict]:
        out = []
        sols = set(st.indicators) | set(self._open)
        for sol in sorted(sols):
            ind = st.indicators.get(sol, {})
            active = [k for k, v in ind.items() if v >= 1 and k not in CONTEXT]
            # a degenerate geometry alone must last `persistent` pairs before it opens an event (no flicker at
            # the edge of a corridor); with any other indicator it opens at once
            self._deg_run[sol] = self._deg_run.get(sol, 0) + 1 if "degenerate-geometry" in active else 0
            if (active == ["degenerate-geometry"] and sol not in self._open
                    and self._deg_run[sol] < self.p.persistent):
                active = []
            weak = [k for k, v in ind.items() if v >= 1 and k in WEAK]
            self._weak_run[sol] = self._weak_run.get(sol, 0) + 1 if weak else 0
            if weak and (active or self._weak_run[sol] >= self.p.persistent or ind.get("large-motion", 0) >= 1):
                active += weak
            ev = self._open.get(sol)
            if active:
                strength = max(ind[k] for k in active)
                votes = st.votes.get(sol, {})
                cause = max(votes, key=votes.get) if votes else None
                if ev is None:
                    ev = self._open[sol] = _Open()
                ev.quiet = 0
                if cause is None or cause == "unexplained" or not ev.steps or cause == ev.cause():
                    ev.absorb_pending()
                    ev.add(st, strength, pose, sol)
                else:
                    # another cause takes over: it becomes a new event once it has lasted `hold` pairs
                    ev.pending.append((st, strength, pose))
                    while ev.pending and _dominant(ev.pending[0][0], sol) != cause:
                        x = ev.pending.pop(0)  # a mixed run: the older pairs stay with the event
                        ev.add(x[0], x[1], x[2], sol)
                    if len(ev.pending) >= self.p.hold and all(_dominant(x[0], sol) == cause for x in ev.pending):
                        pend = ev.pending
                        ev.pending = []
                        e = self._close(sol)
                        if e is not None:
                            out.append(e)
                        ev = self._open[sol] = _Open()
                        for x in pend:
                            ev.add(x[0], x[1], x[2], sol)
            elif ev is not None:
                ev.absorb_pending()
                ev.quiet += 1
                if ev.quiet >= self.p.hold:
                    e = self._close(sol)
                    del self._open[sol]
                    if e is not None:
                        out.append(e)
        return out

    def _close(self, sol: str) -> dict | None:
        ev = self._open.get(sol)
        if ev is None:
            return None
        ev.absorb_pending()
        if not ev.steps:
            return None
        votes: dict[str, float] = {}
        inds: set[str] = set()
        dirs, wth = [], []
        for s in ev.steps:
            for c, w in s.votes.get(sol, {}).items():
                votes[c] = votes.get(c, 0.0) + w
            fired = s.fired(sol)
            inds.update(fired)
            if "degenerate-geometry" in fired and s.direction_world is not None:
                dirs.append(s.direction_world)
                wth.append(abs(s.weak_theta))
        cause = max(votes, key=lambda c: (votes[c], c != "unexplained")) if votes else "unexplained"
        ipk = int(np.argmax(ev.strength))
        sev = float(ev.strength[ipk])
        details: dict[str, Any] = {"n_steps": len(ev.steps), "cause_votes": {k: round(v, 3) for k, v in votes.items()},
                                   "monitor": self.solution}
        if dirs:
            d = mean_axis(np.asarray(dirs))
            axis, ang = axis_name(d, float(np.median(wth)))
            details["axis"] = axis
            details["direction_world"] = [round(d[0], 4), round(d[1], 4)]
            if ang is not None:
                details["axis_angle_deg"] = round(ang, 1)
        pk = ev.steps[ipk]
        details["values_at_peak"] = {k: (round(v, 6) if math.isfinite(v) else None) for k, v in pk.values.items()}
        pose = ev.poses[ipk]
        return {
            "solution": sol,
            "t_start": float(ev.steps[0].t_prev),
            "t_end": float(ev.steps[-1].t),
            "t_peak": float(pk.t),
            "pose": [float(v) for v in pose] if pose is not None else None,
            "severity": round(sev, 4),
            "level": level_of(sev),
            "indicators": sorted(inds),
            "cause": cause,
            "detectors": ["meta-data"],
            "details": details,
        }


def _inc(x):
    if x is None:
        return None
    a = np.asarray(x, dtype=float).reshape(3)
    return a if np.all(np.isfinite(a)) else None


def _laser_to_body(inc, mount) -> np.ndarray:
    from navscope.singularity._common import body_increment_from_laser

    return body_increment_from_laser(np.asarray(inc, float), mount)
