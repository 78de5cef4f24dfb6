"""The offline meta-data detector over a whole table at once: the :class:`SingularityMonitor`'s results, vectorised.

The monitor's costly part is its baselines: for every quantity, the median and sigma of the last ``history``
values that did not fire. Which values fired depends on the baseline, so the baselines are a recurrence. Here
each quantity's firing flags are found as the fixed point of ``fired = judge(baseline(accepted(fired)))``,
computed over the whole table with numpy: start with every value accepted, compute every step's baseline
(a rolling median over the accepted values by ``scipy.ndimage.rank_filter``, the sigma with one partition of
the windows where the monitor refreshes it), judge every step, and repeat until the flags no longer change. The
flags of step ``i`` depend only on steps before ``i``, so the fixed-point equations have one solution, the
monitor's, and the iteration reaches it (a prefix on which two rounds agree is final; a round that changes
nothing is the solution, and each round makes at least one more step final). Each round re-computes only the
windows after the first accepted value that changed; tables converge in a few rounds.

With the indicator strengths of every step in arrays, the steps where nothing fired (nearly all of them) need
no more work; the others go through the monitor's own attribution (``_attribute``: the odd one out, the
odometry stall, the cause votes) and event accumulation (``_accumulate``), with the monitor's counters set to
what they are at that step, so events are the online monitor's (tested against it, update by update).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from navscope.singularity import monitor as _m
from navscope.singularity import rules as R
from navscope.singularity._window import MAD_TO_SIGMA, TAIL_MIN, _tail_z
from navscope.singularity.monitor import FAIL_REASONS, MonitorParams, SingularityMonitor, Step

__all__ = ["detect_meta_arrays"]


# ------------------------------------------------------------------------------------------ rolling baselines
def _prefix_medians(y: np.ndarray, n: int, lo: int) -> np.ndarray:
    """``M[a]`` for a in [lo, len(y)]: the median of y[max(0, a - n):a] (M[0] = 0); entries below lo are 0."""
    A = y.size
    out = np.zeros(A + 1)
    lo = max(1, lo)
    if A == 0 or lo > A:
        return out
    hi = min(n - 1, A)
    if lo <= hi:  # the first windows are shorter than n: the sorted prefixes, padded with +inf
        P = np.where(np.tri(hi, dtype=bool), y[:hi][None, :], np.inf)
        P.sort(axis=1)
        a = np.arange(lo, hi + 1)
        k = a // 2
        r = a - 1
        out[lo : hi + 1] = np.where(a % 2 == 1, P[r, k], 0.5 * (P[r, np.maximum(k - 1, 0)] + P[r, k]))
    a0 = max(lo, n)
    if a0 <= A:
        out[a0:] = _window_medians(y, n, a0, A)
    return out


def _window_medians(y: np.ndarray, n: int, a0: int, a1: int) -> np.ndarray:
    """The medians of the full windows ``y[a - n:a]`` for a in [a0, a1] (n <= a0 <= a1 <= len(y)), by a rolling
    rank filter over the values they cover."""
    from scipy.ndimage import rank_filter

    h = n // 2
    # the window y[a - n:a] is the filter's centred window at i = a - n + n // 2
    start = a0 - n
    seg = y[start:a1]
    if n % 2:
        med = rank_filter(seg, h, size=n, mode="nearest")
    else:
        med = 0.5 * (rank_filter(seg, h - 1, size=n, mode="nearest") + rank_filter(seg, h, size=n, mode="nearest"))
    a = np.arange(a0, a1 + 1)
    return med[a - n + h - start]


def _sigmas(y: np.ndarray, n: int, aa: np.ndarray, med: np.ndarray, tail_q: float) -> np.ndarray:
    """The tail-aware sigma (unfloored, as the window computes it) of y[max(0, a - n):a] for each a in aa."""
    out = np.zeros(aa.size)
    if aa.size == 0:
        return out
    tz = _tail_z(tail_q) if tail_q > 0.5 else 1.0
    full = aa >= n
    if full.any():
        af = aa[full]
        W = sliding_window_view(y, n)[af - n]
        D = np.abs(W - med[af][:, None])
        h = n // 2
        kk = [h - 1, h] if n % 2 == 0 else [h]
        kt = min(n - 1, max(0, math.ceil(tail_q * n) - 1)) if tail_q > 0.5 and n >= TAIL_MIN else None
        if kt is not None:
            kk = sorted(set(kk + [kt]))
        P = np.partition(D, kk, axis=1)
        mad = P[:, h] if n % 2 else 0.5 * (P[:, h - 1] + P[:, h])
        sig = mad * MAD_TO_SIGMA
        if kt is not None:
            sig = np.maximum(sig, P[:, kt] / tz)
        out[full] = sig
    for j in np.flatnonzero(~full):
        a = int(aa[j])
        d = np.sort(np.abs(y[:a] - med[a]))
        k = a // 2
        mad = d[k] if a % 2 else 0.5 * (d[k - 1] + d[k])
        sg: float = float(mad) * MAD_TO_SIGMA
        if tail_q > 0.5 and a >= TAIL_MIN:
            kt = min(a - 1, max(0, math.ceil(tail_q * a) - 1))
            sg = max(sg, float(d[kt]) / tz)
        out[j] = sg
    return out


# runs of at least this many windows to compute again go through the rolling filter (cheaper per window, with
# a fixed cost per call), shorter ones through one partition of their windows
_LONG_RUN = 400


class _Baseline:
    """One quantity's running baseline over the steps where the monitor judges it (``x``: its values there,
    NaN = not pushed). :meth:`stats` gives, for given firing flags, each step's (median, sigma, count) as the
    monitor's ``_History`` would have them."""

    def __init__(self, x: np.ndarray, p: MonitorParams, floor: float = 0.0, sigma: bool = True) -> None:
        self.x = np.asarray(x, dtype=float)
        self.fin = np.isfinite(self.x)
        self.p = p
        self.floor = float(floor)
        self.sigma = sigma
        self._idx: np.ndarray | None = None
        self._M = np.zeros(1)
        self._S = np.zeros(1)
        self._a = np.zeros(0, dtype=np.int64)
        self._y = np.zeros(0)

    def accepted(self, fired: np.ndarray) -> np.ndarray:
        """The values that enter the window: finite, and not fired (or fired for ``adapt`` steps in a row)."""
        f = fired[self.fin]
        acc_f = ~f
        if f.any():
            i = np.arange(f.size)
            last_quiet = np.maximum.accumulate(np.where(~f, i, -1))
            run = i - last_quiet  # consecutive fired values ending here (the finite ones only)
            acc_f = acc_f | (run >= self.p.adapt)
        acc = np.zeros(self.x.size, dtype=bool)
        acc[self.fin] = acc_f
        return acc

    def stats(self, fired: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        acc = self.accepted(fired)
        idx = np.flatnonzero(acc)
        y = self.x[idx]
        if self._idx is None:
            M = _prefix_medians(y, self.p.history, 1)
            S = np.full(idx.size + 1, np.nan)
        else:
            M, S = self._carry(idx, y)
        self._idx, self._M, self._S = idx, M, S
        a = np.cumsum(acc) - acc  # values in the window before each step's judgement
        self._a, self._y = a, y
        cnt = np.minimum(a, self.p.history)
        med = np.where(a > 0, M[a], 0.0)
        if not self.sigma:
            return med, np.full(a.size, self.floor), cnt
        return med, self.sigma_at(a), cnt

    def _carry(self, idx: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The medians (and the sigmas computed so far) of the windows over the accepted steps ``idx``, taken
        from the last round where a window holds the same values, computed where it does not.

        A window (the last ``n`` accepted values up to one step) holds the same values as the last round's
        window ending at the same step when no step whose acceptance changed lies between its first and last
        step and both are as long: a change before it only shifts which window it is, not what it holds. Each
        round changes a few steps, so only the windows over them are computed again."""
        n = self.p.history
        old, oM, oS = self._idx, self._M, self._S
        assert old is not None
        A = idx.size
        M = np.zeros(A + 1)
        S = np.full(A + 1, np.nan)
        if A == 0:
            return M, S
        changed = np.setxor1d(idx, old, assume_unique=True)
        a = np.arange(1, A + 1)
        lo = np.maximum(a - n, 0)
        first_step, last_step = idx[lo], idx[a - 1]
        inside = np.searchsorted(changed, last_step, "right") - np.searchsorted(changed, first_step, "left")
        b = np.searchsorted(old, last_step) + 1  # the last round's window ending at the same step
        b_ok = np.minimum(b, old.size)
        same = (inside == 0) & (b <= old.size) & (old[b_ok - 1] == last_step) & (np.minimum(a, n) == np.minimum(b, n))
        M[a[same]] = oM[b[same]]
        S[a[same]] = oS[b[same]]
        dirty = a[~same]
        if dirty.size > A // 2:  # most windows changed: one rolling filter over the table is cheaper
            return _prefix_medians(y, n, 1), np.full(A + 1, np.nan)
        full = dirty[dirty >= n]
        if full.size:  # long runs of consecutive windows by a rolling filter, the others by one partition
            cut = np.flatnonzero(np.diff(full) > 1)
            short = np.ones(full.size, dtype=bool)
            for r0, r1 in zip(np.concatenate([[0], cut + 1]), np.concatenate([cut, [full.size - 1]])):
                if r1 - r0 >= _LONG_RUN:
                    M[full[r0] : full[r1] + 1] = _window_medians(y, n, int(full[r0]), int(full[r1]))
                    short[r0 : r1 + 1] = False
            rest = full[short]
            if rest.size:
                W = sliding_window_view(y, n)[rest - n]
                h = n // 2
                if n % 2:
                    M[rest] = np.partition(W, h, axis=1)[:, h]
                else:
                    P = np.partition(W, [h - 1, h], axis=1)
                    M[rest] = 0.5 * (P[:, h - 1] + P[:, h])
        for k in dirty[dirty < n]:  # the first, shorter windows
            d = np.sort(y[:k])
            M[k] = d[k // 2] if k % 2 else 0.5 * (d[k // 2 - 1] + d[k // 2])
        return M, S

    def sigma_at(self, a: np.ndarray) -> np.ndarray:
        """The sigma at steps whose windows held ``a`` accepted values before them (of the last round)."""
        S, M, y = self._S, self._M, self._y
        r = self.p.sigma_refresh
        ra = np.where(a > 0, 1 + r * ((a - 1) // r), 0)  # where the window last refreshed its sigma
        need = ra[ra > 0]  # non-decreasing (a counts the accepted values so far): its distinct values
        need = need[np.concatenate([[True], need[1:] != need[:-1]])] if need.size else need
        miss = need[np.isnan(S[need])]
        if miss.size:
            S[miss] = _sigmas(y, self.p.history, miss, M, self.p.tail_q)
        return np.where(a > 0, np.maximum(S[ra], self.floor), self.floor)

    def sigma_where(self, mask: np.ndarray) -> np.ndarray:
        """The sigma at the steps of ``mask`` (0 elsewhere), for a quantity judged by its median alone: the
        evidence of the steps where it fired."""
        out = np.zeros(self.x.size)
        if mask.any():
            out[mask] = self.sigma_at(self._a[mask])
        return out


def _fixed_point(
    bases: list[_Baseline], judge: Callable[[list[tuple[np.ndarray, np.ndarray, np.ndarray]]], np.ndarray]
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The baselines of ``bases`` (one quantity each, judged on the same steps, sharing one firing flag) at the
    fixed point of ``fired = judge(stats(fired))``. Each round makes at least one more step final (see the
    module docstring), so it ends within the table's length: a few rounds on a run of minutes, but more the
    longer the log (about 65 on 100 000 scans), each over the whole table (docs/algorithms.md 8.2)."""
    N = bases[0].x.size
    fired = np.zeros(N, dtype=bool)
    for _ in range(N + 2):
        st = [b.stats(fired) for b in bases]
        new = np.asarray(judge(st), dtype=bool)
        if np.array_equal(new, fired):
            return st
        fired = new
    raise RuntimeError("meta-data baselines: the fixed point was not reached")  # pragma: no cover


# ------------------------------------------------------------------------------------------ the table
def _col(tab: Mapping[str, np.ndarray], key: str, n: int, default: float = np.nan) -> np.ndarray:
    v = tab.get(key)
    if v is None:
        return np.full(n, default)
    return np.asarray(v, dtype=float)


def _innovation(a: np.ndarray, b: np.ndarray, p: MonitorParams) -> np.ndarray:
    return np.column_stack(R.innovation(a.T, b.T, p))


def _laser_to_body(inc: np.ndarray, mount: tuple[float, float, float]) -> np.ndarray:
    return np.column_stack(R.laser_to_body(inc[:, 0], inc[:, 1], inc[:, 2], mount))


class _Table:
    """Every step's indicator strengths, evidence and stressors, as arrays (the monitor's ``_evaluate``), by
    the rules of :mod:`navscope.singularity.rules` over the baselines at their fixed point."""

    def __init__(self, cols: Mapping[str, Any], p: MonitorParams, mount: tuple[float, float, float]) -> None:
        N = int(np.asarray(cols["t"]).size)
        self.N, self.p = N, p
        t = _col(cols, "t", N, 0.0)
        tp = np.asarray(cols["t_prev"], dtype=float) if cols.get("t_prev") is not None else t
        self.t, self.t_prev = t, tp
        reason = cols.get("reason")
        self.reason = [str(r or "converged") for r in reason] if reason is not None else ["converged"] * N
        self.ind: dict[str, np.ndarray] = {}
        self.ev: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.values: dict[str, np.ndarray] = {}
        self.present: dict[str, np.ndarray] = {}  # where a value or an indicator exists at all
        self.stress: dict[str, np.ndarray] = {}
        with np.errstate(invalid="ignore", divide="ignore"):
            self._valid_ratio(cols)
            self._rejection(cols)
            self._termination()
            self._residual(cols)
            self._degenerate(cols)
            self._dropout(cols)
            self._tilt(cols)
            self._motion(cols, mount)
            self._disagreement()
        # the odometry stall's counters (before each step's attribution)
        self.stall_run, self.after_stall, self.stalled = _stall_state(self.vo, self.enc, self.ok_vo_enc, p)

    def _valid_ratio(self, cols: Mapping[str, Any]) -> None:
        p, N = self.p, self.N
        nv, npnt = _col(cols, "n_valid", N), _col(cols, "n_points", N)
        self.n_valid, self.n_points = nv, npnt
        vr = R.valid_ratio(_col(cols, "valid_ratio", N), nv, npnt)
        b_vr = _Baseline(vr, p, sigma=False)  # judged by its median; the sigma is evidence only
        (st,) = _fixed_point([b_vr], lambda st: R.low_valid_ratio(vr, st[0][0], st[0][2], p) >= 1)
        med, _, n = st
        s = self.ind["low-valid-ratio"] = R.low_valid_ratio(vr, med, n, p)
        self.ev["low-valid-ratio"] = (vr, med, b_vr.sigma_where(s >= 1))
        self.stress["low-overlap"] = R.low_overlap(vr, med, n, s, p)
        self.values["valid_ratio"] = vr

    def _rejection(self, cols: Mapping[str, Any]) -> None:
        p = self.p
        rr = _col(cols, "rejection_ratio", self.N)

        def s_rej(st):
            med, sig, n = st[0]
            return R.rejection_spike(rr, med, sig, n, p)

        (st,) = _fixed_point([_Baseline(rr, p, p.rejection_floor)], lambda st: s_rej(st) >= 1)
        s = self.ind["rejection-spike"] = s_rej([st])
        self.ev["rejection-spike"] = (rr, st[0], st[1])
        self.values["rejection_ratio"] = rr
        self.rej_run = _runs(s >= 1)

    def _termination(self) -> None:
        p = self.p
        cap = np.array([r == "max_iterations" for r in self.reason], dtype=bool)
        osc = np.array([r == "oscillation" for r in self.reason], dtype=bool)
        self.failed = np.array([r in FAIL_REASONS for r in self.reason], dtype=bool)
        self.ind["iteration-cap"] = R.rate_limited(cap, _rate_before(cap, p.history))
        self.ind["oscillation"] = R.rate_limited(osc, _rate_before(osc, p.history))
        self.ind["match-failed"] = R.match_failed(self.failed)

    def _residual(self, cols: Mapping[str, Any]) -> None:
        p = self.p
        res = _col(cols, "residual", self.N)

        def s_res(st):
            med, sig, n = st[0]
            return R.residual_jump(res, med, sig, n, p)

        (st,) = _fixed_point([_Baseline(res, p, p.residual_floor)], lambda st: s_res(st) >= 1)
        self.ind["residual-jump"] = s_res([st])
        self.ev["residual-jump"] = (res, st[0], st[1])
        self.values["residual"] = res

    def _degenerate(self, cols: Mapping[str, Any]) -> None:
        """Two baselines (the condition and the eigenvalue per pair), one flag."""
        p, N = self.p, self.N
        cond = _col(cols, "condition", N)
        e0n = R.eig_per_pair(_col(cols, "eig0", N), self.n_valid)
        ok_geom = ~self.failed & np.isfinite(cond)
        cond_all = _col(cols, "condition_all", N)
        self_made = R.self_made_degeneracy(cond_all, p)

        def s_deg(st):
            (cmed, _, cn), (emed, _, en) = st
            return R.degenerate_geometry(cond, e0n, cmed, cn, emed, en, ok_geom, self_made, p)

        b_c = _Baseline(cond, p, sigma=False)
        sts = _fixed_point(
            [b_c, _Baseline(e0n, p, sigma=False)], lambda st: R.degenerate_keep_out(s_deg(st), ok_geom, self_made)
        )
        s = self.ind["degenerate-geometry"] = s_deg(sts)
        self.ev["degenerate-geometry"] = (cond, sts[0][0], b_c.sigma_where(s >= 1))
        self.values["condition"] = cond
        self.values["condition_all"] = cond_all
        self.present["condition_all"] = np.isfinite(cond_all)
        self.values["eig0_per_pair"] = e0n
        self.wx, self.wy = _col(cols, "weak_world_x", N), _col(cols, "weak_world_y", N)
        self.weak_theta = _col(cols, "weak_theta", N, 0.0)

    def _dropout(self, cols: Mapping[str, Any]) -> None:
        p, N, npnt = self.p, self.N, self.n_points
        vf = cols.get("valid_fraction")
        vf = np.full(N, np.nan) if vf is None else np.asarray(vf, dtype=float)
        self.present["valid_fraction"] = np.isfinite(vf)
        frozen = cols.get("frozen")
        frozen = np.zeros(N, dtype=bool) if frozen is None else np.asarray(frozen, dtype=bool)

        def s_drop(st):
            med, _, n = st[0]
            return R.sensor_dropout(vf, npnt, med, n, frozen, p)

        (st,) = _fixed_point([_Baseline(npnt, p, sigma=False)], lambda st: s_drop(st) >= 1)
        self.ind["sensor-dropout"] = s_drop([st])
        self.ind["frozen-scan"] = R.frozen_scan(frozen)
        self.ev["sensor-dropout"] = (npnt, st[0], np.zeros(N))
        self.values["valid_fraction"] = vf

    def _tilt(self, cols: Mapping[str, Any]) -> None:
        """Judged only where a tilt is given."""
        p, N = self.p, self.N
        tilt = cols.get("tilt")
        tilt = np.full(N, np.nan) if tilt is None else np.asarray(tilt, dtype=float)
        tk = np.flatnonzero(np.isfinite(tilt))
        self.present["tilt"] = np.isfinite(tilt)
        s_t = np.zeros(N)
        ev_t = (tilt.copy(), np.zeros(N), np.zeros(N))
        if tk.size:
            tv = tilt[tk]
            b_t = _Baseline(tv, p, sigma=False)
            (st,) = _fixed_point([b_t], lambda st: R.scan_plane_tilt(tv, st[0][0], st[0][2], p)[0] >= 1)
            s_t[tk], ev_t[1][tk] = R.scan_plane_tilt(tv, st[0], st[2], p)
            ev_t[2][tk] = b_t.sigma_where(s_t[tk] >= 1)
        self.ind["scan-plane-tilt"] = s_t
        self.ev["scan-plane-tilt"] = ev_t
        self.values["tilt"] = tilt

    def _motion(self, cols: Mapping[str, Any], mount: tuple[float, float, float]) -> None:
        """The increments of the three sources and the motion stressors of the guess."""
        p, N = self.p, self.N
        vo = cols.get("vo_inc")
        vo = np.asarray(vo, dtype=float) if vo is not None else np.full((N, 3), np.nan)
        if vo.ndim != 2:
            vo = np.full((N, 3), np.nan)
        row = np.column_stack([_col(cols, k, N) for k in ("dx", "dy", "dtheta")])
        need = ~np.all(np.isfinite(vo), axis=1) & np.all(np.isfinite(row), axis=1)
        if need.any():
            vo = vo.copy()
            vo[need] = _laser_to_body(row[need], mount)
        self.vo = vo
        self.enc = _incs(cols.get("encoder_inc"), N)
        self.ins = _incs(cols.get("ins_inc"), N)
        guess = self.enc.copy()
        g_row = np.column_stack([_col(cols, k, N) for k in ("guess_dx", "guess_dy", "guess_dtheta")])
        gneed = ~np.all(np.isfinite(guess), axis=1) & np.all(np.isfinite(g_row), axis=1)
        if gneed.any():
            guess[gneed] = _laser_to_body(g_row[gneed], mount)
        hasg = np.all(np.isfinite(guess), axis=1)
        large = R.large_motion(guess[:, 0], guess[:, 1], guess[:, 2], p)
        self.stress["large-guess"] = hasg & (large >= 1)
        self.stress["fast-turn"] = hasg & R.fast_turn(guess[:, 2], self.t - self.t_prev, p)
        self.values["large_motion"] = np.where(hasg, large, np.nan)
        self.present["large_motion"] = hasg

    def _disagreement(self) -> None:
        """Each pair of sources: three baselines (one per component), one flag."""
        p, N = self.p, self.N
        self.dis: dict[str, np.ndarray] = {}
        self.dis_ok: dict[str, np.ndarray] = {}
        src = {"vo": self.vo, "enc": self.enc, "ins": self.ins}
        ok = {k: np.all(np.isfinite(v), axis=1) for k, v in src.items()}
        self.ok_vo_enc = ok["vo"] & ok["enc"]
        for key, a, b in (("ve", "vo", "enc"), ("vi", "vo", "ins"), ("ei", "enc", "ins")):
            both = ok[a] & ok[b]
            self.dis_ok[key] = both
            best_all = np.zeros(N)
            ev_all = (np.zeros(N), np.zeros(N), np.zeros(N))
            inn = np.full(N, np.nan)
            kk = np.flatnonzero(both)
            if kk.size:
                u = _innovation(src[a][kk], src[b][kk], p)
                bases = [_Baseline(u[:, j], p, p.disagree_sigma_floor) for j in range(3)]

                def fires(st, u: np.ndarray = u) -> np.ndarray:
                    return _best_component(u, st, p)[0] >= 1

                sts = _fixed_point(bases, fires)
                best, arg = _best_component(u, sts, p)
                best_all[kk] = best
                for j in range(3):
                    sel = arg == j
                    ev_all[0][kk[sel]] = u[sel, j]
                    ev_all[1][kk[sel]] = sts[j][0][sel]
                    ev_all[2][kk[sel]] = sts[j][1][sel]
                inn[kk] = np.max(np.abs(u), axis=1)
            self.dis[key] = best_all
            self.ev[f"disagreement-{key}"] = ev_all
            self.values[f"innovation_{key}"] = inn

    # which steps need the monitor's attribution: any indicator at its threshold, any disagreement, a stall
    def busy(self) -> np.ndarray:
        b = np.zeros(self.N, dtype=bool)
        for v in self.ind.values():
            b |= v >= 1
        for v in self.dis.values():
            b |= v >= 1
        return b | self.stalled


def _best_component(u: np.ndarray, st, p: MonitorParams) -> tuple[np.ndarray, np.ndarray]:
    """The strongest component's strength per step (:func:`rules.disagreement`) and which it is (-1: none)."""
    best = np.zeros(u.shape[0])
    arg = np.full(u.shape[0], -1)
    for j in range(3):
        med, sig, n = st[j]
        sj = R.disagreement(u[:, j], med, sig, n, p)
        up = sj > best
        best = np.where(up, sj, best)
        arg = np.where(up, j, arg)
    return best, arg


def _incs(x, N: int) -> np.ndarray:
    if x is None:
        return np.full((N, 3), np.nan)
    a = np.asarray(x, dtype=float)
    return a.reshape(N, 3) if a.size == 3 * N else np.full((N, 3), np.nan)


def _runs(flags: np.ndarray) -> np.ndarray:
    """Consecutive true flags ending at each step."""
    i = np.arange(flags.size)
    last = np.maximum.accumulate(np.where(~flags, i, -1))
    return np.where(flags, i - last, 0)


def _rate_before(flags: np.ndarray, n: int) -> np.ndarray:
    """The share of true flags among the (at most n) steps before each step (0 before the first)."""
    cs = np.concatenate([[0], np.cumsum(flags.astype(np.int64))])
    i = np.arange(flags.size)
    lo = np.maximum(0, i - n)
    cnt = i - lo
    return np.where(cnt > 0, (cs[i] - cs[lo]) / np.maximum(cnt, 1), 0.0)


def _stall_state(vo: np.ndarray, enc: np.ndarray, both: np.ndarray, p: MonitorParams):
    """The monitor's ``_stall_run`` and ``_after_stall`` as each step's attribution finds them, and whether the
    step itself is stalled (:func:`rules.odometry_stalled`)."""
    N = vo.shape[0]
    with np.errstate(invalid="ignore"):
        stalled = both & R.odometry_stalled(vo.T, enc.T, p)
    run_b = np.zeros(N, dtype=np.int64)
    after_b = np.zeros(N, dtype=np.int64)
    run = after = 0
    if stalled.any():
        for i, (b, s) in enumerate(zip(both.tolist(), stalled.tolist())):
            run_b[i], after_b[i] = run, after
            if b:
                run, after = R.stall_counters(run, after, s, p)
    return run_b, after_b, stalled


# ------------------------------------------------------------------------------------------ events
def detect_meta_arrays(
    cols: Mapping[str, Any],
    solution: str,
    params: MonitorParams | Mapping[str, Any] | None = None,
    mount=(0.0, 0.0, 0.0),
    table: _Table | None = None,
) -> tuple[list[dict], list[Step]]:
    """The meta-data events of one solution's table (``cols``: the diagnostics columns in processing order, with
    ``encoder_inc``, ``ins_inc``, ``vo_inc`` (K, 3), ``valid_fraction``, ``tilt``, ``frozen``, ``pose``); returns
    the events (as :class:`SingularityMonitor` emits them, in the same order) and the Steps of the pairs where
    something fired (the others carry no indicator at its threshold and no cause vote)."""
    mon = SingularityMonitor(solution, params=params, mount=mount)
    p = mon.p
    tb = table if table is not None else _Table(cols, p, (mon.mount[0], mon.mount[1], mon.mount[2]))
    busy = tb.busy()
    poses = cols.get("pose")
    poses = np.asarray(poses, dtype=float) if poses is not None else None
    events: list[dict] = []
    steps: list[Step] = []
    ind_keys = list(tb.ind)
    ev_keys = list(tb.ev)
    t_l, tp_l = tb.t.tolist(), tb.t_prev.tolist()
    busy_i = np.flatnonzero(busy)
    nxt = 0  # steps after this one are quiet up to the next busy step
    quiet_sol: dict[str, dict[str, float]] = {solution: {}}
    for i in busy_i.tolist():
        # the quiet steps before this one: an open event counts them, the run counters reset
        if nxt < i:
            if mon._open:
                for q in range(nxt, min(i, nxt + p.hold + 1)):
                    if not mon._open:
                        break
                    events.extend(mon._accumulate(Step(t_l[q], tp_l[q], dict(quiet_sol)), None))
            mon._deg_run[solution] = 0
            mon._weak_run[solution] = 0
        st = Step(t_l[i], tp_l[i])
        c = _m._Ctx(mon, None, st, None, None, None, None, None, None)
        c.ind = {k: float(tb.ind[k][i]) for k in ind_keys}
        if not tb.ind["frozen-scan"][i] >= 1:
            del c.ind["frozen-scan"]
        for k in ev_keys:
            e = tb.ev[k]
            if k.startswith("disagreement-") and not tb.dis_ok[k[-2:]][i]:
                continue
            if k == "scan-plane-tilt" and not tb.present["tilt"][i]:
                continue
            c.ev[k] = (float(e[0][i]), float(e[1][i]), float(e[2][i]))
        c.dis = {k: float(v[i]) for k, v in tb.dis.items() if tb.dis_ok[k][i]}
        c.vo = _tup(tb.vo[i])
        c.enc = _tup(tb.enc[i])
        c.ins = _tup(tb.ins[i])
        c.stress = [k for k in ("low-overlap", "large-guess", "fast-turn") if tb.stress[k][i]]
        for k, v in tb.values.items():
            if k in tb.present and not tb.present[k][i]:
                continue
            if k.startswith("innovation_") and not tb.dis_ok[k[-2:]][i]:
                continue
            st.values[k] = float(v[i])
        if math.isfinite(tb.wx[i]) and math.isfinite(tb.wy[i]):
            st.direction_world = (float(tb.wx[i]), float(tb.wy[i]))
        st.weak_theta = float(tb.weak_theta[i])
        mon._rej_run = int(tb.rej_run[i])
        mon._stall_run, mon._after_stall = int(tb.stall_run[i]), int(tb.after_stall[i])
        _m._attribute(c)
        pose = poses[i].tolist() if poses is not None else None
        events.extend(mon._accumulate(st, pose))
        steps.append(st)
        nxt = i + 1
    if mon._open:
        for q in range(nxt, min(tb.N, nxt + p.hold + 1)):
            if not mon._open:
                break
            events.extend(mon._accumulate(Step(t_l[q], tp_l[q], dict(quiet_sol)), None))
    events.extend(mon.flush())
    return events, steps


def _tup(v: np.ndarray) -> tuple[float, float, float] | None:
    a, b, c = (float(x) for x in v)
    return (a, b, c) if math.isfinite(a) and math.isfinite(b) and math.isfinite(c) else None
