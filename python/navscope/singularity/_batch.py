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

from navscope.singularity import monitor as _m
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
        from numpy.lib.stride_tricks import sliding_window_view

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
                from numpy.lib.stride_tricks import sliding_window_view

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
    module docstring), so it ends within the table's length; in practice within a few rounds."""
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


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + math.pi, 2.0 * math.pi) - math.pi


def _innovation(a: np.ndarray, b: np.ndarray, p: MonitorParams) -> np.ndarray:
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    mt = np.maximum(np.hypot(a[:, 0], a[:, 1]), np.hypot(b[:, 0], b[:, 1]))
    mr = np.maximum(np.abs(a[:, 2]), np.abs(b[:, 2]))
    nt = p.disagree_floor_t + p.disagree_rel * mt
    nr = p.disagree_floor_r + p.disagree_rel * mr
    return np.column_stack([(c * dx + s * dy) / nt, (-s * dx + c * dy) / nt, _wrap(b[:, 2] - a[:, 2]) / nr])


def _away(u: np.ndarray, med: np.ndarray) -> np.ndarray:
    """:func:`navscope.singularity.monitor.away_from_agreement`, elementwise."""
    d = u - med
    return np.where(d * med >= 0.0, np.abs(d), np.where(u * med < 0.0, np.abs(u), 0.0))


def _laser_to_body(inc: np.ndarray, mount: tuple[float, float, float]) -> np.ndarray:
    mx, my, mth = mount
    c, s = math.cos(mth), math.sin(mth)
    ax = mx + c * inc[:, 0] - s * inc[:, 1]
    ay = my + s * inc[:, 0] + c * inc[:, 1]
    ath = mth + inc[:, 2]
    ix, iy = -(c * mx + s * my), -(-s * mx + c * my)
    ca, sa = np.cos(ath), np.sin(ath)
    return np.column_stack([ax + ca * ix - sa * iy, ay + sa * ix + ca * iy, _wrap(ath - mth)])


class _Table:
    """Every step's indicator strengths, evidence and stressors, as arrays (the monitor's ``_evaluate``)."""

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
        mh = p.min_history

        # ---- valid ratio
        vr = _col(cols, "valid_ratio", N)
        nv, npnt = _col(cols, "n_valid", N), _col(cols, "n_points", N)
        with np.errstate(invalid="ignore", divide="ignore"):
            alt = np.where(npnt > 0, nv / np.where(npnt > 0, npnt, 1.0), np.nan)
        vr = np.where(np.isfinite(vr), vr, alt)
        fin = np.isfinite(vr)

        def s_vr(st):
            med, _, n = st[0]
            thr = np.where(n < mh, p.valid_ratio_min, np.maximum(p.valid_ratio_min, p.valid_ratio_rel * med))
            with np.errstate(invalid="ignore"):
                return np.where(fin & (vr < thr), thr / np.maximum(np.where(fin, vr, 1.0), 1e-3), 0.0)

        b_vr = _Baseline(vr, p, sigma=False)  # judged by its median; the sigma is evidence only
        (st_vr,) = _fixed_point([b_vr], lambda st: s_vr(st) >= 1)
        med, _, n = st_vr
        s = s_vr([st_vr])
        sig = b_vr.sigma_where(s >= 1)
        self.ind["low-valid-ratio"] = s
        self.ev["low-valid-ratio"] = (vr, med, sig)
        self.stress["low-overlap"] = (n >= mh) & fin & (s < 1) & (vr < p.overlap_stress * med)
        self.values["valid_ratio"] = vr

        # ---- rejection
        rr = _col(cols, "rejection_ratio", N)
        fr = np.isfinite(rr)

        def s_rej(st):
            med, sig, n = st[0]
            thr = np.maximum(med + p.k * sig, med + p.rejection_excess)
            with np.errstate(invalid="ignore", divide="ignore"):
                return np.where((n >= mh) & fr & (rr > med), (rr - med) / (thr - med), 0.0)

        (st_rej,) = _fixed_point([_Baseline(rr, p, p.rejection_floor)], lambda st: s_rej(st) >= 1)
        s = s_rej([st_rej])
        self.ind["rejection-spike"] = s
        self.ev["rejection-spike"] = (rr, st_rej[0], st_rej[1])
        self.values["rejection_ratio"] = rr
        self.rej_run = _runs(s >= 1)

        # ---- termination reason
        cap = np.array([r == "max_iterations" for r in self.reason], dtype=bool)
        osc = np.array([r == "oscillation" for r in self.reason], dtype=bool)
        failed = np.array([r in FAIL_REASONS for r in self.reason], dtype=bool)
        self.failed = failed
        self.ind["iteration-cap"] = np.where(cap & (_rate_before(cap, p.history) <= 0.5), 1.0, 0.0)
        self.ind["oscillation"] = np.where(osc & (_rate_before(osc, p.history) <= 0.5), 1.0, 0.0)
        self.ind["match-failed"] = np.where(failed, 2.0, 0.0)

        # ---- residual
        res = _col(cols, "residual", N)
        fres = np.isfinite(res)

        def s_res(st):
            med, sig, n = st[0]
            thr = np.maximum(med + p.k * sig, p.residual_rel * med)
            with np.errstate(invalid="ignore", divide="ignore"):
                return np.where((n >= mh) & fres & (res > med) & (thr > med), (res - med) / (thr - med), 0.0)

        (st_res,) = _fixed_point([_Baseline(res, p, p.residual_floor)], lambda st: s_res(st) >= 1)
        self.ind["residual-jump"] = s_res([st_res])
        self.ev["residual-jump"] = (res, st_res[0], st_res[1])
        self.values["residual"] = res

        # ---- degenerate geometry (two baselines, one flag)
        cond, eig0 = _col(cols, "condition", N), _col(cols, "eig0", N)
        with np.errstate(invalid="ignore", divide="ignore"):
            e0n = np.where(np.isfinite(eig0) & (nv > 0), eig0 / np.where(nv > 0, nv, 1.0), np.nan)
        ok_geom = ~failed & np.isfinite(cond)
        cond_all = _col(cols, "condition_all", N)
        with np.errstate(invalid="ignore"):
            self_made = np.isfinite(cond_all) & (cond_all < p.condition_max / p.degen_rel)  # as _degenerate

        def s_deg(st):
            (cmed, _, cn), (emed, _, en) = st
            cthr = np.where(cn < mh, p.condition_max, np.maximum(p.condition_max, p.degen_rel * cmed))
            ethr = np.where(en < mh, p.eig_min, np.minimum(p.eig_min, emed / p.degen_rel))
            with np.errstate(invalid="ignore", divide="ignore"):
                s = np.where(np.isfinite(cond) & (cond > 0), cond / cthr, 0.0)
                s = np.maximum(s, np.where(np.isfinite(e0n) & (ethr > 0), ethr / np.maximum(e0n, 1e-12), 0.0))
            return np.where(ok_geom & ~self_made, np.maximum(s, 0.0), 0.0)

        b_c = _Baseline(cond, p, sigma=False)
        (st_c, st_e) = _fixed_point(
            [b_c, _Baseline(e0n, p, sigma=False)], lambda st: (s_deg(st) >= 1) | ~ok_geom | self_made
        )
        s = self.ind["degenerate-geometry"] = s_deg([st_c, st_e])
        self.ev["degenerate-geometry"] = (cond, st_c[0], b_c.sigma_where(s >= 1))
        self.values["condition"] = cond
        self.values["condition_all"] = cond_all
        self.present["condition_all"] = np.isfinite(cond_all)
        self.values["eig0_per_pair"] = e0n
        self.wx, self.wy = _col(cols, "weak_world_x", N), _col(cols, "weak_world_y", N)
        self.weak_theta = _col(cols, "weak_theta", N, 0.0)

        # ---- dropout
        vf = cols.get("valid_fraction")
        vf = np.full(N, np.nan) if vf is None else np.asarray(vf, dtype=float)
        self.present["valid_fraction"] = np.isfinite(vf)
        frozen = cols.get("frozen")
        frozen = np.zeros(N, dtype=bool) if frozen is None else np.asarray(frozen, dtype=bool)
        with np.errstate(invalid="ignore", divide="ignore"):
            s_abs = np.where(np.isfinite(vf) & (vf < p.dropout_abs), p.dropout_abs / np.maximum(vf, 1e-3), 0.0)
        fnp = np.isfinite(npnt)

        def s_drop(st):
            med, _, n = st[0]
            ok = (n >= mh) & fnp & (med > 0)
            with np.errstate(invalid="ignore", divide="ignore"):
                rel = np.where(ok, npnt / np.where(med > 0, med, 1.0), np.inf)
                s = np.maximum(s_abs, np.where(rel < p.dropout_rel, p.dropout_rel / np.maximum(rel, 1e-3), 0.0))
            return np.where(frozen, np.maximum(s, 2.0), s)

        (st_p,) = _fixed_point([_Baseline(npnt, p, sigma=False)], lambda st: s_drop(st) >= 1)
        self.ind["sensor-dropout"] = s_drop([st_p])
        self.ind["frozen-scan"] = np.where(frozen, 2.0, 0.0)
        self.ev["sensor-dropout"] = (npnt, st_p[0], np.zeros(N))
        self.values["valid_fraction"] = vf

        # ---- tilt (only where a tilt is given)
        tilt = cols.get("tilt")
        tilt = np.full(N, np.nan) if tilt is None else np.asarray(tilt, dtype=float)
        tk = np.flatnonzero(np.isfinite(tilt))
        self.present["tilt"] = np.isfinite(tilt)
        s_t = np.zeros(N)
        ev_t = (tilt.copy(), np.zeros(N), np.zeros(N))
        if tk.size:
            tv = tilt[tk]

            def s_tilt(st):
                med, _, n = st[0]
                med = np.where(n >= mh, med, 0.0)
                off = np.copysign(np.maximum(0.0, np.abs(med) - 0.5 * p.tilt_max), med)
                return np.abs(tv - off) / p.tilt_max

            b_t = _Baseline(tv, p, sigma=False)
            (st_t,) = _fixed_point([b_t], lambda st: s_tilt(st) >= 1)
            s_t[tk] = s_tilt([st_t])
            ev_t[1][tk] = np.where(st_t[2] >= mh, st_t[0], 0.0)
            ev_t[2][tk] = b_t.sigma_where(s_t[tk] >= 1)
        self.ind["scan-plane-tilt"] = s_t
        self.ev["scan-plane-tilt"] = ev_t
        self.values["tilt"] = tilt

        # ---- motion: increments and stressors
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
        with np.errstate(invalid="ignore"):
            large = np.maximum(np.hypot(guess[:, 0], guess[:, 1]) / p.large_t, np.abs(guess[:, 2]) / p.large_r)
            dt = self.t - self.t_prev
            self.stress["large-guess"] = hasg & (large >= 1)
            self.stress["fast-turn"] = (
                hasg & (dt > 0) & (np.abs(guess[:, 2]) / np.where(dt > 0, dt, 1.0) >= p.fast_turn)
            )
        self.values["large_motion"] = np.where(hasg, large, np.nan)
        self.present["large_motion"] = hasg

        # ---- disagreement of each pair of sources
        self.dis: dict[str, np.ndarray] = {}
        self.dis_ok: dict[str, np.ndarray] = {}
        ok = {k: np.all(np.isfinite(v), axis=1) for k, v in (("vo", vo), ("enc", self.enc), ("ins", self.ins))}
        for key, a, b in (("ve", "vo", "enc"), ("vi", "vo", "ins"), ("ei", "enc", "ins")):
            both = ok[a] & ok[b]
            self.dis_ok[key] = both
            best_all = np.zeros(N)
            ev_all = (np.zeros(N), np.zeros(N), np.zeros(N))
            inn = np.full(N, np.nan)
            kk = np.flatnonzero(both)
            if kk.size:
                src = {"vo": vo, "enc": self.enc, "ins": self.ins}
                u = _innovation(src[a][kk], src[b][kk], p)
                bases = [_Baseline(u[:, j], p, p.disagree_sigma_floor) for j in range(3)]

                def best_of(st, u=u):
                    best = np.zeros(u.shape[0])
                    arg = np.full(u.shape[0], -1)
                    for j in range(3):
                        med, sig, n = st[j]
                        sj = np.where(n >= mh, _away(u[:, j], med) / np.maximum(1.0, p.k * sig), 0.0)
                        up = sj > best
                        best = np.where(up, sj, best)
                        arg = np.where(up, j, arg)
                    return best, arg

                def fires(st, bo=best_of):
                    return bo(st)[0] >= 1

                sts = _fixed_point(bases, fires)
                best, arg = best_of(sts)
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

        # ---- the odometry stall's counters (before each step's attribution)
        self.stall_run, self.after_stall, self.stalled = _stall_state(vo, self.enc, ok["vo"] & ok["enc"], p)

    # which steps need the monitor's attribution: any indicator at its threshold, any disagreement, a stall
    def busy(self) -> np.ndarray:
        b = np.zeros(self.N, dtype=bool)
        for v in self.ind.values():
            b |= v >= 1
        for v in self.dis.values():
            b |= v >= 1
        return b | self.stalled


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
    step itself is stalled (the encoder exactly still while VO moves)."""
    N = vo.shape[0]
    with np.errstate(invalid="ignore"):
        et0 = np.hypot(enc[:, 0], enc[:, 1])
        vmove = (np.hypot(vo[:, 0], vo[:, 1]) > p.still) | (np.abs(vo[:, 2]) > p.still_r)
        stalled = both & (et0 < p.stall_eps) & (np.abs(enc[:, 2]) < p.stall_eps) & vmove
    run_b = np.zeros(N, dtype=np.int64)
    after_b = np.zeros(N, dtype=np.int64)
    run = after = 0
    if stalled.any():
        for i, (b, s) in enumerate(zip(both.tolist(), stalled.tolist())):
            run_b[i], after_b[i] = run, after
            if not b:
                continue
            if s:
                run += 1
            else:
                if run >= p.stall_min:
                    after = p.hold
                elif after > 0:
                    after -= 1
                run = 0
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
