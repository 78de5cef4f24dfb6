"""The meta-data detector, online: one scan pair's matcher meta-data at a time.

``SingularityMonitor.update`` takes one row of the matcher's diagnostics (the columns of
``RUN/diagnostics/<vo>.parquet``: ``t, t_prev, n_points, n_valid, valid_ratio, rejection_ratio, residual,
reason, eig0..eig2, condition, weak_*, weak_world_*, dx, dy, dtheta, guess_*`` ...), optionally the body-frame
increments of the encoder and the INS over the same interval, the fraction of valid beams of the data scan
and the tilt of the scan plane (from an IMU). It returns at once the indicators of this step
(``monitor.last``) and, with a delay of at most ``hold`` scans, the events that have closed. The offline
meta-data detector (:func:`navscope.singularity.meta.detect_meta`) computes the same baselines and strengths for
the whole recorded table at once (:mod:`navscope.singularity._batch`) and runs this monitor's attribution and
event logic on the pairs where something fired; its events equal this monitor's over the same rows (tested).

Self-calibration: every indicator is judged against the solution's own running baseline, the median and
a sigma of the last ``history`` values of that quantity that did not fire (after ``adapt``
consecutive firing steps the values enter anyway, so a lasting change of regime becomes the new normal),
kept incrementally (:mod:`navscope.singularity._window`: O(log n) per update; the sigma of a full window is
computed afresh every ``sigma_refresh`` (10) values, the median on every one), and used after
``min_history`` values; before that only the absolute bars apply (the disagreement has none: it is judged
from ``min_history`` pairs on). ``k`` = 5. The sigma is tail-aware: the
larger of 1.4826 MAD and the ``tail_q`` (0.95) order statistic of the absolute deviations over 1.96 (equal
for Gaussian values; a real robot's wheel odometry against its scan matcher is heavy-tailed, and the MAD
alone put its everyday slips over the bar). A solution that always
disagrees with the encoder by a bias has that bias as its baseline and is not flagged for being itself.

The indicators are a table, ``INDICATORS``: each :class:`Indicator` has its name, what it reads, the
``MonitorParams`` fields it uses, the indicator names it sets, the cause votes it casts and its rules;
``_evaluate`` runs them in order over one shared step state (``_Ctx``) and ``_attribute`` then names the odd
one out of the disagreeing sources (with the odometry stall) and casts the step's votes. The rules themselves
(strength, evidence, stressors, what stays out of a baseline) are written once, in
:mod:`navscope.singularity.rules`, as numpy code valid for one pair's scalars and a whole table's arrays: the
offline batch applies the same functions.

Indicators (``fired`` when the strength reaches 1; the strength is the value's excess over its baseline in
units of the threshold's excess, so 1 = at the threshold):

* ``low-valid-ratio``: valid ratio below ``max(valid_ratio_min, valid_ratio_rel * baseline)``.
* ``rejection-spike``: rejection ratio above ``baseline + max(k * sigma, rejection_excess)``.
* ``iteration-cap`` / ``oscillation`` / ``match-failed``: the termination reason (``max_iterations``,
  ``oscillation``, ``too_few_correspondences`` or ``diverged``); a reason that this solution reports on
  more than half of the recent pairs is its normal behaviour and does not fire; a cap or an oscillation
  alone opens no event unless it repeats on ``persistent`` (3) consecutive pairs.
* ``residual-jump``: residual above ``max(baseline + k * sigma, residual_rel * baseline)``.
* ``degenerate-geometry``: condition number above ``max(condition_max, degen_rel * baseline)`` or smallest
  eigenvalue per valid pair below ``min(eig_min, baseline / degen_rel)`` (100, 0.01 and 3: the testbed's
  own bar for a degenerate view, raised for a solution whose every view is poorer). Measured: a
  feature-rich room 4-10 and 0.08-0.19, a 2 m corridor 70-500 and 0.003-0.017, a round room 260-770 and
  0.001-0.003. Never when the pre-rejection set (``condition_all``: the pairs within the variant's static
  gate, before an adaptive threshold rejects any) is conditioned below ``condition_max / degen_rel`` (33): the
  kept pairs are then degenerate by the variant's own rejection (measured on benign generated worlds: nn-at's
  kept set at 400-1200 where its pre-rejection set is at 9-14), not by the scene (on Intel's corridors the
  pre-rejection set is at 58-99: the scene's); such pairs stay out of the baselines. The weak direction is named in the world frame (``x``, ``y``, ``rotation`` or ``"<deg>deg"``).
  Alone, it opens an event only after ``persistent`` (3) consecutive pairs.
* ``sensor-dropout``: valid-beam fraction below ``dropout_abs`` or the number of points below
  ``dropout_rel`` times its baseline, or (``frozen-scan``) the data scan equal to the previous one in every
  beam (a frozen sensor).
* ``scan-plane-tilt``: the tilt (rad, when a tilt is given) away from its baseline by more than ``tilt_max``
  (0.05 rad): a sensor mounted askew or a sloped floor is the baseline (the part of the baseline median beyond
  half the bar is subtracted; less is the gyro's noise), a bump is the departure from it (the bar stays
  absolute: a gyro-integrated tilt is far from Gaussian and its sigma says little).
* ``disagreement-<a>-<b>``: between the increments of two sources, the signed error ``e = a^-1 b`` per
  component, normalised by the motion, ``u = (ex, ey) / (floor_t + rel * |motion_t|)`` and
  ``etheta / (floor_r + rel * |motion_r|)``; fired when a component leaves its baseline by more than
  ``max(1, k * sigma)`` away from agreement (:func:`away_from_agreement`: a value between the baseline and 0,
  the sources agreeing better than usual, is no departure; a solution whose baseline drifted with a slow
  failure would otherwise be flagged for recovering). The odd one out of VO, encoder and INS is the solution the step is attributed to;
  the encoder being the odd one out is a ``wall-contact`` when VO says the robot is still (``< still`` m and
  under ``blocked_ratio`` of the encoder's motion) and ``wheel-slip`` otherwise.
* ``odometry-stall``: the encoder's increment is exactly zero (below ``stall_eps``) while VO moves (more
  than ``still`` m or ``still_r`` rad) and the two disagree, or so for ``stall_min`` (3) or more consecutive
  pairs whatever the disagreement; and the pairs after such a stall (the jump that catches up, up to
  ``hold`` pairs) that disagree with VO: attributed to the encoder, cause ``odometry-stall`` (a blocked
  robot is the reverse: the encoder counts, VO is still).

Stressors (context, never a singularity on their own; ``Step.stressors``): ``large-guess`` (the guess, the
encoder's increment, above ``large_t`` = 0.15 m or ``large_r`` = 0.1 rad per pair), ``fast-turn`` (the
guess turning faster than ``fast_turn`` = 0.5 rad/s) and ``low-overlap`` (the valid ratio under
``overlap_stress`` = 0.75 times its baseline). ``mover-in-view`` is not told from the meta-data (a raised
rejection ratio is as often the floor seen in a tilt or a wall at arm's length): the incidents take it from
the testbed's event log (:mod:`navscope.singularity.incidents`).

Events: the pairs where any indicator of a solution fires make one event until ``hold`` (3) quiet pairs
follow; when another cause dominates ``hold`` consecutive pairs (a dropout inside a long degenerate
corridor), the event closes and a new one starts, so each event has one cause. Each event carries the
``evidence`` of its peak pair: for each indicator that fired, ``{value, baseline, scale}`` (the value, the
solution's running median and sigma it was judged against).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from navscope.singularity import rules as R
from navscope.singularity._common import SEVERITY_CAP, axis_name, level_of, mean_axis
from navscope.singularity._window import RateWindow, Window
from navscope.singularity.rules import MonitorParams, away_from_agreement

__all__ = [
    "INDICATORS",
    "Indicator",
    "MonitorParams",
    "SingularityMonitor",
    "Step",
    "STRESSORS",
    "away_from_agreement",
]

# never open an event alone: an iteration cap or an oscillation on its own is benign unless it repeats on
# `persistent` consecutive pairs
CONTEXT = {"iteration-cap", "oscillation"}
WEAK = {"iteration-cap", "oscillation"}
FAIL_REASONS = {"too_few_correspondences": "match-failed", "diverged": "match-failed"}
STRESSORS = ("fast-turn", "large-guess", "low-overlap", "mover-in-view")


class Step:
    """What the monitor saw on one scan pair: indicator strengths (>= 1 = fired) per solution, the evidence
    (indicator -> (value, baseline, scale)), the cause votes and the stressors present."""

    __slots__ = (
        "t",
        "t_prev",
        "indicators",
        "votes",
        "values",
        "evidence",
        "stressors",
        "direction_world",
        "weak_theta",
    )

    def __init__(
        self,
        t: float,
        t_prev: float,
        indicators: dict[str, dict[str, float]] | None = None,
        votes: dict[str, dict[str, float]] | None = None,
    ) -> None:
        self.t = t
        self.t_prev = t_prev
        self.indicators: dict[str, dict[str, float]] = indicators if indicators is not None else {}
        self.votes: dict[str, dict[str, float]] = votes if votes is not None else {}
        self.values: dict[str, float] = {}
        self.evidence: dict[str, tuple[float, float, float]] = {}
        self.stressors: tuple[str, ...] = ()
        self.direction_world: tuple[float, float] | None = None
        self.weak_theta = 0.0

    def fired(self, solution: str) -> list[str]:
        return sorted(k for k, v in self.indicators.get(solution, {}).items() if v >= 1.0)


class _History(Window):
    """A quantity's baseline: a robust window of the values that did not fire (see the module docstring); its
    ``stats(floor)`` is the window's (median, sigma, count)."""

    __slots__ = ("run",)

    def __init__(self, n: int, refresh: int = 1, tail_q: float = 0.0):
        super().__init__(n, refresh, tail_q)
        self.run = 0

    def median_count(self) -> tuple[float, int]:
        return self.median(), len(self.s)

    def push(self, x: float, fired: bool, adapt: int) -> None:
        if x - x != 0.0:  # not finite
            return
        if fired:
            self.run += 1
            if self.run < adapt:
                return
        else:
            self.run = 0
        self.add(x)


def _f(meta: Mapping[str, Any], key: str, default: float = float("nan")) -> float:
    v = meta.get(key, default)
    if type(v) is float:  # the common case, offline and online
        return v
    if v is None:
        return default
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


def laser_to_body(inc, mount) -> tuple[float, float, float]:
    """A laser-frame relative motion as the body-frame motion ``M * inc * M^-1`` (:func:`rules.laser_to_body`)."""
    x, y, th = R.laser_to_body(inc[0], inc[1], inc[2], mount)
    return (float(x), float(y), float(th))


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
        return max(named, key=named.__getitem__) if named else None


def _dominant(st: Step, sol: str) -> str | None:
    v = st.votes.get(sol, {})
    return max(v, key=v.__getitem__) if v else None


def _inc(x) -> tuple[float, float, float] | None:
    if x is None:
        return None
    try:
        a, b, c = x
        a, b, c = float(a), float(b), float(c)
    except (TypeError, ValueError):
        a, b, c = (float(v) for v in np.asarray(x, dtype=float).reshape(3))
    if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
        return (a, b, c)
    return None


class SingularityMonitor:
    """Online meta-data singularity detector for one VO solution (see the module docstring).

    ``update(meta, encoder_inc=None, ins_inc=None, vo_inc=None, valid_fraction=None, tilt=None, pose=None)``
    -> list of closed events (dicts in the singularities.json event form, without ``id``); ``flush()`` closes
    what is open at the end of a log. Events are attributed to ``solution`` (the VO), to ``encoder`` or to
    ``ins`` when that source is the odd one out. ``vo_inc``: the VO's body-frame increment, when the caller
    has it (otherwise it is computed from the row's ``dx, dy, dtheta`` and the laser mount).
    """

    def __init__(
        self,
        solution: str = "vo",
        params: MonitorParams | Mapping[str, Any] | None = None,
        mount=(0.0, 0.0, 0.0),
        encoder: str = "encoder",
        ins: str = "ins",
    ):
        self.solution = solution
        self.encoder_name = encoder
        self.ins_name = ins
        self.p = params if isinstance(params, MonitorParams) else MonitorParams.from_mapping(params)
        self.mount = tuple(float(v) for v in np.asarray(mount, dtype=float).reshape(3))
        n = self.p.history
        keys = ["valid_ratio", "rejection", "residual", "points", "cond", "eig", "tilt"]
        keys += [f"{pair}{j}" for pair in ("ve", "vi", "ei") for j in range(3)]
        self._h = {k: _History(n, self.p.sigma_refresh, self.p.tail_q) for k in keys}
        self._dh = {pair: tuple(self._h[f"{pair}{j}"] for j in range(3)) for pair in ("ve", "vi", "ei")}
        self._cap = RateWindow(n)
        self._osc = RateWindow(n)
        self._open: dict[str, _Open] = {}
        self._rej_run = 0
        self._stall_run = 0
        self._after_stall = 0
        self._weak_run: dict[str, int] = {}
        self._deg_run: dict[str, int] = {}
        self.last: Step | None = None
        self.steps = 0

    # ------------------------------------------------------------------------------------------ public
    def update(
        self,
        meta: Mapping[str, Any],
        encoder_inc=None,
        ins_inc=None,
        vo_inc=None,
        valid_fraction: float | None = None,
        tilt: float | None = None,
        pose=None,
        frozen: bool | None = None,
    ) -> list[dict]:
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
        t = _f(meta, "t", 0.0)
        st = Step(t=t, t_prev=_f(meta, "t_prev", t))
        c = _Ctx(self, meta, st, enc, ins, vo, valid_fraction, tilt, frozen)
        for evaluate in _EVALUATE:
            evaluate(c)
        _attribute(c)
        return st

    # ------------------------------------------------------------------------------------------ events
    def _accumulate(self, st: Step, pose) -> list[dict]:
        out = []
        sols = st.indicators.keys() | self._open.keys() if self._open else st.indicators
        for sol in sorted(sols):
            ind = st.indicators.get(sol, {})
            active, weak = [], []
            for k, v in ind.items():
                if v >= 1:
                    if k not in CONTEXT:
                        active.append(k)
                    if k in WEAK:
                        weak.append(k)
            # a degenerate geometry alone must last `persistent` pairs before it opens an event (no flicker at
            # the edge of a corridor); with any other indicator it opens at once
            self._deg_run[sol] = self._deg_run.get(sol, 0) + 1 if "degenerate-geometry" in active else 0
            if active == ["degenerate-geometry"] and sol not in self._open and self._deg_run[sol] < self.p.persistent:
                active = []
            self._weak_run[sol] = self._weak_run.get(sol, 0) + 1 if weak else 0
            if weak and (active or self._weak_run[sol] >= self.p.persistent):
                active += weak
            ev = self._open.get(sol)
            if active:
                strength = max(ind[k] for k in active)
                votes = st.votes.get(sol, {})
                cause = max(votes, key=votes.__getitem__) if votes else None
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
        stress: set[str] = set()
        dirs, wth = [], []
        for s in ev.steps:
            for c, w in s.votes.get(sol, {}).items():
                votes[c] = votes.get(c, 0.0) + w
            fired = s.fired(sol)
            inds.update(fired)
            stress.update(s.stressors)
            if "degenerate-geometry" in fired and s.direction_world is not None:
                dirs.append(s.direction_world)
                wth.append(abs(s.weak_theta))
        cause = max(votes, key=lambda c: (votes[c], c != "unexplained")) if votes else "unexplained"
        ipk = int(np.argmax(ev.strength))
        sev = min(float(ev.strength[ipk]), SEVERITY_CAP)
        details: dict[str, Any] = {
            "n_steps": len(ev.steps),
            "cause_votes": {k: round(v, 3) for k, v in votes.items()},
            "monitor": self.solution,
        }
        if dirs:
            d = mean_axis(np.asarray(dirs))
            axis, ang = axis_name(d, float(np.median(wth)))
            details["axis"] = axis
            details["direction_world"] = [round(d[0], 4), round(d[1], 4)]
            if ang is not None:
                details["axis_angle_deg"] = round(ang, 1)
        pk = ev.steps[ipk]
        details["values_at_peak"] = {k: (round(v, 6) if math.isfinite(v) else None) for k, v in pk.values.items()}
        details["evidence"] = _evidence(pk, sol, ev.steps)
        pose = ev.poses[ipk]
        return {
            "solution": sol,
            # a log's stamps may step back (Intel: 420 of 8131 pairs), so the window spans every stamp it holds
            "t_start": float(min(min(s.t_prev, s.t) for s in ev.steps)),
            "t_end": float(max(max(s.t_prev, s.t) for s in ev.steps)),
            "t_peak": float(pk.t),
            "pose": [float(v) for v in pose] if pose is not None else None,
            "severity": round(sev, 4),
            "level": level_of(sev),
            "indicators": sorted(inds),
            "cause": cause,
            "detectors": ["meta-data"],
            "stressors": sorted(stress),
            "details": details,
        }


# ---------------------------------------------------------------------------------------------- the indicators
class _Ctx:
    """One step's working state, shared by the indicators in table order: the inputs, the VO's indicator
    strengths and evidence so far, the stressors, the body-frame increments and the disagreements."""

    __slots__ = (
        "m",
        "p",
        "h",
        "meta",
        "st",
        "ind",
        "ev",
        "stress",
        "enc",
        "ins",
        "vo",
        "valid_fraction",
        "tilt",
        "frozen",
        "reason",
        "dis",
    )

    def __init__(self, m: SingularityMonitor, meta, st: Step, enc, ins, vo, valid_fraction, tilt, frozen) -> None:
        self.m = m
        self.p = m.p
        self.h = m._h
        self.meta = meta
        self.st = st
        self.ind: dict[str, float] = {}
        self.ev = st.evidence
        self.stress: list[str] = []
        self.enc = enc
        self.ins = ins
        self.vo = vo
        self.valid_fraction = valid_fraction
        self.tilt = tilt
        self.frozen = frozen
        self.reason = "converged"
        self.dis: dict[str, float] = {}


@dataclass(frozen=True)
class Indicator:
    """One named entry of the monitor's table: what it reads, the ``MonitorParams`` fields it uses, the
    indicator names it sets on a step (``emits``) and the cause votes a firing casts (``votes``, cause and
    weight; the odd-one-out attribution casts the disagreement's votes, see ``_attribute``); ``evaluate`` is None
    for the odometry stall, which ``_attribute`` judges from the disagreement); ``rules``: the functions of
    :mod:`navscope.singularity.rules` it applies (strength, evidence, stressors, keep-out), written once for
    the online monitor and the offline batch."""

    name: str
    reads: tuple[str, ...]
    params: tuple[str, ...]
    emits: tuple[str, ...]
    votes: tuple[tuple[str, float], ...]
    evaluate: Callable[[_Ctx], None] | None
    # its rules (navscope.singularity.rules), the online evaluation's and the offline batch's alike
    rules: tuple[Callable[..., Any], ...] = ()


def _valid_ratio(c: _Ctx) -> None:
    p, meta = c.p, c.meta
    vr = float(R.valid_ratio(_f(meta, "valid_ratio"), _f(meta, "n_valid"), _f(meta, "n_points")))
    med, sig, n = c.h["valid_ratio"].stats(0.0)
    s = float(R.low_valid_ratio(vr, med, n, p))
    c.ind["low-valid-ratio"] = s
    c.ev["low-valid-ratio"] = (vr, med, sig)
    if R.low_overlap(vr, med, n, s, p):
        c.stress.append("low-overlap")
    c.h["valid_ratio"].push(vr, s >= 1, p.adapt)
    c.st.values["valid_ratio"] = vr


def _rejection(c: _Ctx) -> None:
    p, m = c.p, c.m
    rr = _f(c.meta, "rejection_ratio")
    med, sig, n = c.h["rejection"].stats(p.rejection_floor)
    s = float(R.rejection_spike(rr, med, sig, n, p))
    c.ind["rejection-spike"] = s
    c.ev["rejection-spike"] = (rr, med, sig)
    c.h["rejection"].push(rr, s >= 1, p.adapt)
    m._rej_run = m._rej_run + 1 if s >= 1 else 0
    c.st.values["rejection_ratio"] = rr


def _termination(c: _Ctx) -> None:
    m = c.m
    reason = c.reason = str(c.meta.get("reason", "converged") or "converged")
    cap, osc = reason == "max_iterations", reason == "oscillation"
    c.ind["iteration-cap"] = float(R.rate_limited(cap, m._cap.rate()))
    c.ind["oscillation"] = float(R.rate_limited(osc, m._osc.rate()))
    c.ind["match-failed"] = float(R.match_failed(reason in FAIL_REASONS))
    m._cap.add(cap)
    m._osc.add(osc)


def _residual(c: _Ctx) -> None:
    p = c.p
    res = _f(c.meta, "residual")
    med, sig, n = c.h["residual"].stats(p.residual_floor)
    s = float(R.residual_jump(res, med, sig, n, p))
    c.ind["residual-jump"] = s
    c.ev["residual-jump"] = (res, med, sig)
    c.h["residual"].push(res, s >= 1, p.adapt)
    c.st.values["residual"] = res


def _degenerate(c: _Ctx) -> None:
    p, meta, h, st = c.p, c.meta, c.h, c.st
    cond = _f(meta, "condition")
    cond_all = _f(meta, "condition_all")
    self_made = bool(R.self_made_degeneracy(cond_all, p))
    e0n = float(R.eig_per_pair(_f(meta, "eig0"), _f(meta, "n_valid")))
    cmed, csig, cn = h["cond"].stats(0.0)
    emed, _, en = h["eig"].stats(0.0)
    ok_geom = c.reason not in FAIL_REASONS and math.isfinite(cond)
    s = float(R.degenerate_geometry(cond, e0n, cmed, cn, emed, en, ok_geom, self_made, p))
    c.ind["degenerate-geometry"] = s
    c.ev["degenerate-geometry"] = (cond, cmed, csig)
    keep_out = bool(R.degenerate_keep_out(s, ok_geom, self_made))
    h["cond"].push(cond, keep_out, p.adapt)
    h["eig"].push(e0n, keep_out, p.adapt)
    st.values["condition"] = cond
    if math.isfinite(cond_all):
        st.values["condition_all"] = cond_all
    st.values["eig0_per_pair"] = e0n
    wx, wy = _f(meta, "weak_world_x"), _f(meta, "weak_world_y")
    if math.isfinite(wx) and math.isfinite(wy):
        st.direction_world = (wx, wy)
    st.weak_theta = _f(meta, "weak_theta", 0.0)


def _dropout(c: _Ctx) -> None:
    p = c.p
    vf = float(c.valid_fraction) if c.valid_fraction is not None else math.nan
    npnt = _f(c.meta, "n_points")
    med, n = c.h["points"].median_count()
    s = float(R.sensor_dropout(vf, npnt, med, n, bool(c.frozen), p))
    if math.isfinite(vf):
        c.st.values["valid_fraction"] = vf
    if c.frozen:  # the data scan repeats the model scan bit for bit: a frozen sensor, no noise at all
        c.ind["frozen-scan"] = float(R.frozen_scan(True))
    c.ind["sensor-dropout"] = s
    c.ev["sensor-dropout"] = (npnt, med, 0.0)
    c.h["points"].push(npnt, s >= 1, p.adapt)


def _tilt(c: _Ctx) -> None:
    p, tilt = c.p, c.tilt
    if tilt is None or not math.isfinite(tilt):
        return
    tilt = float(tilt)
    med, sig, n = c.h["tilt"].stats(0.0)
    s, base = R.scan_plane_tilt(tilt, med, n, p)
    c.ind["scan-plane-tilt"] = float(s)
    c.ev["scan-plane-tilt"] = (tilt, float(base), sig)
    c.h["tilt"].push(tilt, s >= 1, p.adapt)
    c.st.values["tilt"] = tilt


def _motion(c: _Ctx) -> None:
    """The body-frame increments (VO from the row when not given) and the motion stressors of the guess."""
    p, meta, mount = c.p, c.meta, c.m.mount
    vo = _inc(c.vo)
    if vo is None:
        dx, dy, dth = _f(meta, "dx"), _f(meta, "dy"), _f(meta, "dtheta")
        if math.isfinite(dx) and math.isfinite(dy) and math.isfinite(dth):
            vo = laser_to_body((dx, dy, dth), mount)
    c.vo = vo
    c.enc = guess = _inc(c.enc)
    c.ins = _inc(c.ins)
    if guess is None:
        gx, gy, gt = _f(meta, "guess_dx"), _f(meta, "guess_dy"), _f(meta, "guess_dtheta")
        if math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gt):
            guess = laser_to_body((gx, gy, gt), mount)
    if guess is not None:
        large = float(R.large_motion(guess[0], guess[1], guess[2], p))
        c.st.values["large_motion"] = large
        if large >= 1:
            c.stress.append("large-guess")
        if R.fast_turn(guess[2], c.st.t - c.st.t_prev, p):
            c.stress.append("fast-turn")


_SOURCE_PAIRS = tuple((key, f"innovation_{key}", f"disagreement-{key}") for key in ("ve", "vi", "ei"))


def _disagreement(c: _Ctx) -> None:
    """Each pair of sources, its three components at once against their own baselines."""
    p, dh, values, ev, dis = c.p, c.m._dh, c.st.values, c.ev, c.dis
    floor, adapt = p.disagree_sigma_floor, p.adapt
    vo, enc, ins = c.vo, c.enc, c.ins
    disagreement = R.disagreement
    for (key, value_name, ev_name), a, b in zip(_SOURCE_PAIRS, (vo, vo, enc), (enc, ins, ins)):
        if a is None or b is None:
            continue
        u0, u1, u2 = R.innovation(a, b, p)  # plain floats: the increments are
        h0, h1, h2 = dh[key]
        m0, s0, n0 = h0.stats(floor)
        m1, s1, n1 = h1.stats(floor)
        m2, s2, n2 = h2.stats(floor)
        d0 = disagreement(u0, m0, s0, n0, p)
        d1 = disagreement(u1, m1, s1, n1, p)
        d2 = disagreement(u2, m2, s2, n2, p)
        # the pair's strength is its strongest component's; the first of the strongest, as the batch picks it
        best, sv = 0.0, (0.0, 0.0, 0.0)
        if d0 > best:
            best, sv = float(d0), (u0, m0, s0)
        if d1 > best:
            best, sv = float(d1), (u1, m1, s1)
        if d2 > best:
            best, sv = float(d2), (u2, m2, s2)
        fired_ = best >= 1
        h0.push(u0, fired_, adapt)
        h1.push(u1, fired_, adapt)
        h2.push(u2, fired_, adapt)
        dis[key] = best
        values[value_name] = max(abs(u0), abs(u1), abs(u2))
        ev[ev_name] = sv


# The monitor's indicators, evaluated in this order on every scan pair (the order matters: the degenerate
# geometry reads the termination reason, the disagreement the increments of "motion"). "motion" and
# "disagreement" set no VO indicator of their own: `_attribute` turns the disagreements into the odd one
# out's indicators and votes (``disagreement``, ``disagreement-vo-encoder``, ``blocked``, ``encoder-slip``,
# ``disagreement-vo-ins``, ``odometry-stall``).
INDICATORS: tuple[Indicator, ...] = (
    Indicator(
        "low-valid-ratio",
        ("valid_ratio", "n_valid", "n_points"),
        ("valid_ratio_min", "valid_ratio_rel", "overlap_stress"),
        ("low-valid-ratio",),
        (("low-overlap", 1.5),),
        _valid_ratio,
        (R.valid_ratio, R.low_valid_ratio, R.low_overlap),
    ),
    Indicator(
        "rejection-spike",
        ("rejection_ratio",),
        ("rejection_floor", "rejection_excess", "k", "persistent"),
        ("rejection-spike",),
        (("outliers", 1.0), ("dynamic-obstacle", 1.2)),
        _rejection,
        (R.rejection_spike,),
    ),
    Indicator(
        "termination-reason",
        ("reason",),
        ("persistent",),
        ("iteration-cap", "oscillation", "match-failed"),
        (),
        _termination,
        (R.rate_limited, R.match_failed),
    ),
    Indicator(
        "residual-jump",
        ("residual",),
        ("residual_floor", "residual_rel", "k"),
        ("residual-jump",),
        (("outliers", 0.5),),
        _residual,
        (R.residual_jump,),
    ),
    Indicator(
        "degenerate-geometry",
        ("condition", "eig0", "n_valid", "reason", "weak_world_x", "weak_world_y", "weak_theta"),
        ("condition_max", "eig_min", "degen_rel", "persistent"),
        ("degenerate-geometry",),
        (("degenerate-geometry", 2.0),),
        _degenerate,
        (R.eig_per_pair, R.self_made_degeneracy, R.degenerate_geometry, R.degenerate_keep_out),
    ),
    Indicator(
        "sensor-dropout",
        ("n_points", "valid_fraction", "frozen"),
        ("dropout_abs", "dropout_rel"),
        ("sensor-dropout", "frozen-scan"),
        (("sensor-dropout", 3.0),),
        _dropout,
        (R.sensor_dropout, R.frozen_scan),
    ),
    Indicator(
        "scan-plane-tilt",
        ("tilt",),
        ("tilt_max",),
        ("scan-plane-tilt",),
        (("scan-plane-tilt", 3.0),),
        _tilt,
        (R.scan_plane_tilt,),
    ),
    Indicator(
        "motion",
        ("dx", "dy", "dtheta", "guess_dx", "guess_dy", "guess_dtheta", "vo_inc", "encoder_inc", "ins_inc"),
        ("large_t", "large_r", "fast_turn"),
        (),
        (),
        _motion,
        (R.laser_to_body, R.large_motion, R.fast_turn),
    ),
    Indicator(
        "disagreement",
        ("vo_inc", "encoder_inc", "ins_inc"),
        ("disagree_floor_t", "disagree_floor_r", "disagree_rel", "disagree_sigma_floor", "k"),
        ("disagreement", "disagreement-vo-encoder", "blocked", "encoder-slip", "disagreement-vo-ins"),
        (("wall-contact", 2.0), ("wheel-slip", 2.0), ("unexplained", 1.0)),
        _disagreement,
        (R.innovation, R.away_from_agreement, R.disagreement),
    ),
    Indicator(
        "odometry-stall",
        ("vo_inc", "encoder_inc"),
        ("still", "still_r", "stall_eps", "stall_min", "hold"),
        ("odometry-stall",),
        (("odometry-stall", 4.0),),
        None,  # judged in `_attribute`: it reads the disagreement and overrides the odd one out
        (R.odometry_stalled, R.stall_counters),
    ),
)
_EVALUATE = tuple(i.evaluate for i in INDICATORS if i.evaluate is not None)

# cause votes per VO indicator (the event's cause is the cause with the largest total), taken from the table;
# this order is the order the votes are cast in, and so breaks a tie between two causes
VOTE_ORDER = (
    "sensor-dropout",
    "scan-plane-tilt",
    "degenerate-geometry",
    "low-valid-ratio",
    "rejection-spike",
    "residual-jump",
)
VOTES = {i.name: i.votes[0] for n in VOTE_ORDER for i in INDICATORS if i.name == n}


def _any_fired(ind: dict[str, float]) -> bool:
    # a loop, not any() over a generator: twice as fast on a step's dozen strengths
    for v in ind.values():  # noqa: SIM110
        if v >= 1:
            return True
    return False


def _attribute(c: _Ctx) -> None:
    """The odd one out of VO, encoder and INS (with the odometry stall), and the cause votes of the step."""
    p, m, st, dis, ev, ind, vo, enc = c.p, c.m, c.st, c.dis, c.ev, c.ind, c.vo, c.enc
    vo_ind = dict(ind)
    votes_vo: dict[str, float] = {}
    enc_ind: dict[str, float] = {}
    ins_ind: dict[str, float] = {}
    votes_enc: dict[str, float] = {}
    votes_ins: dict[str, float] = {}
    vo_quality_bad = _any_fired(ind)
    fve, fvi, fei = dis.get("ve", 0.0) >= 1, dis.get("vi", 0.0) >= 1, dis.get("ei", 0.0) >= 1
    odd = None
    if fve and fei and not fvi:
        odd = "enc"
    elif fve and fvi and not fei:
        odd = "vo"
    elif fvi and fei and not fve:
        odd = "ins"
    elif fve and fvi and fei:
        best_pair = min(dis, key=dis.__getitem__)
        odd = {"ve": "ins", "vi": "enc", "ei": "vo"}[best_pair]
    elif fve and "vi" not in dis:
        odd = "vo" if vo_quality_bad else "enc"
    elif fvi and "ve" not in dis:
        odd = "vo" if vo_quality_bad else "ins"

    # odometry stall: the encoder reports no motion while VO moves, then jumps to catch up
    stalled = False
    if enc is not None and vo is not None:
        stalled = bool(R.odometry_stalled(vo, enc, p))
        m._stall_run, m._after_stall = R.stall_counters(m._stall_run, m._after_stall, stalled, p)
    stall_ind = 0.0
    if stalled and (m._stall_run >= p.stall_min or dis.get("ve", 0.0) >= 1):
        stall_ind = max(1.0, dis.get("ve", 0.0))
    elif m._after_stall > 0 and dis.get("ve", 0.0) >= 1:
        stall_ind = dis["ve"]
        odd = "enc"
    if stall_ind >= 1:
        enc_ind["odometry-stall"] = stall_ind
        ev["odometry-stall"] = ev.get("disagreement-ve", (0.0, 0.0, 0.0))
        votes_enc["odometry-stall"] = 4.0
        if odd == "vo":
            odd = "enc"

    if odd == "vo":
        vo_ind["disagreement"] = max(dis.get("ve", 0.0), dis.get("vi", 0.0))
        ev["disagreement"] = ev.get("disagreement-ve") or ev.get("disagreement-vi") or (0.0, 0.0, 0.0)
    elif odd == "enc" and vo is not None and enc is not None:
        s = max(dis.get("ve", 0.0), dis.get("ei", 0.0), stall_ind)
        enc_ind["disagreement-vo-encoder"] = s
        ev["disagreement-vo-encoder"] = ev.get("disagreement-ve", (0.0, 0.0, 0.0))
        if stall_ind < 1:
            vt, et = math.hypot(vo[0], vo[1]), math.hypot(enc[0], enc[1])
            blocked = et > p.still and (vt < p.still or vt < p.blocked_ratio * et)
            enc_ind["blocked" if blocked else "encoder-slip"] = s
            votes_enc["wall-contact" if blocked else "wheel-slip"] = 2.0
    elif odd == "ins":
        s = max(dis.get("vi", 0.0), dis.get("ei", 0.0))
        ins_ind["disagreement-vo-ins"] = s
        ev["disagreement-vo-ins"] = ev.get("disagreement-vi", (0.0, 0.0, 0.0))
        votes_ins["unexplained"] = 1.0

    # VO causes
    if vo_quality_bad or vo_ind.get("disagreement", 0.0) >= 1:  # any VO indicator fired
        for name, (cause, w) in VOTES.items():
            if vo_ind.get(name, 0.0) >= 1:
                votes_vo[cause] = votes_vo.get(cause, 0.0) + w
        if vo_ind.get("sensor-dropout", 0) >= 1 or vo_ind.get("frozen-scan", 0) >= 1:
            votes_vo.pop("low-overlap", None)
            votes_vo.pop("outliers", None)
        if m._rej_run >= p.persistent:
            votes_vo["dynamic-obstacle"] = votes_vo.get("dynamic-obstacle", 0.0) + 1.2
        if not votes_vo:
            votes_vo["unexplained"] = 0.1
    st.indicators[m.solution] = vo_ind
    st.votes[m.solution] = votes_vo
    if enc_ind:
        st.indicators[m.encoder_name] = enc_ind
        st.votes[m.encoder_name] = votes_enc
    if ins_ind:
        st.indicators[m.ins_name] = ins_ind
        st.votes[m.ins_name] = votes_ins
    st.stressors = tuple(c.stress)


def _r(v: float) -> float | None:
    v = float(v)
    return round(v, 6) if math.isfinite(v) else None


def _evidence(pk: Step, sol: str, steps: list[Step]) -> dict[str, dict[str, float | None]]:
    """For each indicator that fired in the event: value, baseline and scale at the pair where it was strongest."""
    best: dict[str, tuple[float, Step]] = {}
    for s in steps:
        for k, v in s.indicators.get(sol, {}).items():
            if v >= 1 and (k not in best or v > best[k][0]):
                best[k] = (v, s)
    out: dict[str, dict[str, float | None]] = {}
    for k, (_, s) in sorted(best.items()):
        e = s.evidence.get(k)
        if e is None and k in ("frozen-scan",):
            e = s.evidence.get("sensor-dropout")
        if e is None and k in ("blocked", "encoder-slip"):
            e = s.evidence.get("disagreement-vo-encoder")
        if e is None:
            continue
        out[k] = {"value": _r(e[0]), "baseline": _r(e[1]), "scale": _r(e[2])}
    return out
