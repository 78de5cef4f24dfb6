"""Incremental robust window statistics: the median and the MAD of the last ``n`` values in O(log n) per query.

With ``tail_q`` (e.g. 0.95) the sigma also sees the tails: the larger of 1.4826 MAD and the ``tail_q``
order statistic of the absolute deviations over its Gaussian value (for Gaussian values both agree; for a
heavy-tailed quantity, a real robot's odometry against its scan matcher, the MAD alone understates the
spread). The window keeps its values in arrival order (to drop the oldest) and sorted (``bisect``). The median is read
off the sorted list; the MAD is the median of ``|x - median|``, whose k-th smallest value is the k-th smallest
of two sorted sequences (the deviations below the median, read from the median outward, and those above it),
found by a binary search over how many come from each. The results equal
:func:`navscope.singularity._common.robust_center_scale` over the same values (tested), at a few
microseconds per update instead of a sort of the whole window.
"""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections import deque

__all__ = ["Window", "RateWindow"]

MAD_TO_SIGMA = 1.4826
TAIL_MIN = 20  # the tail quantile is used from this many values on


def _tail_z(q: float) -> float:
    from statistics import NormalDist

    return NormalDist().inv_cdf(0.5 + q / 2.0)


def batch_stats(x, floor: float = 0.0, tail_q: float = 0.0) -> tuple[float, float]:
    """The same statistics of a whole array at once: the median and the larger of 1.4826 MAD and (with
    ``tail_q`` and at least 20 values) the ``tail_q`` order statistic of the absolute deviations over its
    Gaussian value (1.96 for 0.95), at least ``floor``."""
    import numpy as np

    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, float(floor)
    med = float(np.median(v))
    dev = np.sort(np.abs(v - med))
    n = dev.size
    sig = float(np.median(dev)) * MAD_TO_SIGMA
    if tail_q > 0.5 and n >= TAIL_MIN:
        k = min(n - 1, max(0, math.ceil(tail_q * n) - 1))
        sig = max(sig, float(dev[k]) / _tail_z(tail_q))
    return med, max(sig, float(floor))


class Window:
    """The last ``n`` finite values; :meth:`stats` gives (median, 1.4826 MAD at least ``floor``, count).

    ``refresh``: the MAD is computed afresh after every ``refresh`` values added (1: on every query; more:
    the spread of a 100-value window hardly moves with one value, and the median is always exact)."""

    __slots__ = ("n", "fifo", "s", "refresh", "tail_q", "_mad", "_age", "_tz")

    def __init__(self, n: int, refresh: int = 1, tail_q: float = 0.0) -> None:
        self.n = int(n)
        self.fifo: deque[float] = deque()
        self.s: list[float] = []
        self.refresh = max(1, int(refresh))
        self.tail_q = float(tail_q)
        self._mad = 0.0
        self._age = -1  # values added since the MAD was computed (-1: never)
        self._tz = _tail_z(self.tail_q) if self.tail_q > 0.5 else 1.0

    def __len__(self) -> int:
        return len(self.s)

    def add(self, x: float) -> None:
        if x - x != 0.0:  # not finite (an infinity or NaN)
            return
        fifo, s = self.fifo, self.s
        if len(fifo) >= self.n:
            del s[bisect_left(s, fifo.popleft())]
        fifo.append(x)
        insort(s, x)
        if self._age >= 0:
            self._age += 1

    def median(self) -> float:
        s = self.s
        n = len(s)
        if n == 0:
            return 0.0
        h = n // 2
        return s[h] if n % 2 else 0.5 * (s[h - 1] + s[h])

    def _kth_dev(self, m: float, j: int, k: int) -> float:
        """The k-th smallest (0-based) of |s_i - m| with s[:j] <= m <= s[j:]."""
        return self._kth_devs(m, j, k)[1]

    def _kth_devs(self, m: float, j: int, k: int) -> tuple[float, float]:
        """The (k-1)-th (-inf for k = 0) and the k-th smallest (0-based) of |s_i - m| with s[:j] <= m <= s[j:]:
        the k + 1 smallest are the a nearest below the median and the b nearest above it; the k-th is the larger
        of the last of each, the (k-1)-th the larger of the other one's last and the one before it."""
        s = self.s
        na, nb = j, len(s) - j
        lo, hi = max(0, k + 1 - nb), min(k + 1, na)
        while lo < hi:  # the fewest a taken from below such that A[a] >= B[b - 1]
            a = (lo + hi) // 2
            b = k + 1 - a
            if b > 0 and (m - s[j - 1 - a]) < (s[j + b - 1] - m):
                lo = a + 1
            else:
                hi = a
        a = lo
        b = k + 1 - a
        va = m - s[j - a] if a > 0 else -math.inf  # the a-th nearest below
        vb = s[j + b - 1] - m if b > 0 else -math.inf  # the b-th nearest above
        if va >= vb:
            return max(m - s[j - a + 1] if a > 1 else -math.inf, vb), va
        return max(va, s[j + b - 2] - m if b > 1 else -math.inf), vb

    def stats(self, floor: float = 0.0) -> tuple[float, float, int]:
        s = self.s
        n = len(s)
        if n == 0:
            return 0.0, float(floor), 0
        h = n // 2
        m = s[h] if n % 2 else 0.5 * (s[h - 1] + s[h])  # the median, as median() reads it
        if self._age < 0 or self._age >= self.refresh:
            j = bisect_left(s, m)
            if n % 2:
                mad = self._kth_devs(m, j, h)[1]
            else:
                below, at = self._kth_devs(m, j, h)
                mad = 0.5 * (below + at)
            sig = mad * MAD_TO_SIGMA
            if self.tail_q > 0.5 and n >= TAIL_MIN:
                k = min(n - 1, max(0, math.ceil(self.tail_q * n) - 1))
                sig = max(sig, self._kth_devs(m, j, k)[1] / self._tz)
            self._mad = sig
            self._age = 0
        sig = self._mad
        return m, (float(floor) if floor > sig else sig), n  # max(sig, floor)


class RateWindow:
    """The share of true flags among the last ``n``."""

    __slots__ = ("n", "fifo", "hits")

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self.fifo: deque[bool] = deque()
        self.hits = 0

    def add(self, flag: bool) -> None:
        if len(self.fifo) >= self.n:
            self.hits -= self.fifo.popleft()
        self.fifo.append(bool(flag))
        self.hits += bool(flag)

    def rate(self) -> float:
        return self.hits / len(self.fifo) if self.fifo else 0.0
