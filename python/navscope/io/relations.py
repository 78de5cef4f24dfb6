"""Relations files (Kuemmerle et al., "On measuring the accuracy of SLAM algorithms", 2009).

Each line is ``t1 t2 x y z roll pitch yaw`` (z, roll and pitch zero for planar logs): ``(x, y, yaw)`` is the
pose at ``t2`` expressed in the robot frame at ``t1``, i.e. ``inverse(P(t1)) * P(t2)``. ``t1`` and ``t2`` are
on the log's ``ipc_timestamp`` clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navscope.errors import InputError

__all__ = ["Relations", "read_relations", "write_relations", "MAX_TOLERANCE_S", "check_tolerance"]

#: the widest window a relation's stamps are matched to a trajectory's or the scans' stamps within (s): FR079's
#: approximate stamps need 0.1 s; a wider one matches a relation to a neighbouring scan (1e9 matched all 2984
#: of Intel's relations to a 77 s excerpt)
MAX_TOLERANCE_S = 0.1


def check_tolerance(tol: object, name: str = "--relations-tol") -> float:
    """``tol`` as seconds in [0, MAX_TOLERANCE_S], or an InputError naming ``name``."""

    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol < 0:
        raise InputError(f"{name} {tol!r}: a relations tolerance is a non-negative number of seconds")
    if tol > MAX_TOLERANCE_S:
        raise InputError(
            f"{name} {tol:g} s: at most {MAX_TOLERANCE_S:g} s (a wider window matches a relation to a "
            "neighbouring scan, or to any pose at all)"
        )
    return float(tol)


@dataclass
class Relations:
    """``t1``, ``t2`` (K,) and ``rel`` (K, 3): the pose at t2 in the frame at t1, in file order."""

    t1: np.ndarray
    t2: np.ndarray
    rel: np.ndarray
    path: str = ""

    def __len__(self) -> int:
        return int(self.t1.shape[0])

    def match(self, t: np.ndarray, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices into ``t`` (scan stamps, any order) of the stamps nearest to t1 and t2, and a mask of the
        relations whose both ends lie within ``tol`` seconds of a stamp."""
        t = np.asarray(t, dtype=float)
        order = np.argsort(t, kind="stable")
        ts = t[order]

        def nearest(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            j = np.clip(np.searchsorted(ts, q), 1, len(ts) - 1) if len(ts) > 1 else np.zeros(len(q), dtype=int)
            if len(ts) > 1:
                left = np.abs(q - ts[j - 1]) <= np.abs(ts[j] - q)
                j = np.where(left, j - 1, j)
            return order[j], np.abs(ts[j] - q)

        if len(t) == 0:
            z = np.zeros(len(self), dtype=int)
            return z, z, np.zeros(len(self), dtype=bool)
        i1, d1 = nearest(self.t1)
        i2, d2 = nearest(self.t2)
        return i1, i2, (d1 <= tol) & (d2 <= tol)


def read_relations(path: str | Path) -> Relations:
    """Read a relations file; bad lines raise InputError naming the file, the line and what is wrong."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read relations: {exc}") from None
    if b"\x00" in raw[:4096]:
        raise InputError(f"{path}: binary file, not a relations file")
    rows = []
    for lineno, line in enumerate(raw.decode("latin-1").splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != 8:
            raise InputError(
                f"{path}:{lineno}: a relation needs 8 fields 't1 t2 x y z roll pitch yaw', found {len(parts)}"
            )
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            bad = next(p for p in parts if not _isfloat(p))
            raise InputError(f"{path}:{lineno}: relation field {bad[:40]!r} is not a number") from None
        if not all(np.isfinite(vals)):
            raise InputError(f"{path}:{lineno}: relation with a non-finite value")
        rows.append(vals)
    if not rows:
        raise InputError(f"{path}: no relations in the file")
    a = np.asarray(rows)
    return Relations(a[:, 0].copy(), a[:, 1].copy(), a[:, [2, 3, 7]].copy(), str(path))


def write_relations(rel: Relations, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    z = np.zeros(len(rel))
    data = np.column_stack([rel.t1, rel.t2, rel.rel[:, 0], rel.rel[:, 1], z, z, z, rel.rel[:, 2]])
    np.savetxt(path, data, fmt="%.6f")
    return path


def _isfloat(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
