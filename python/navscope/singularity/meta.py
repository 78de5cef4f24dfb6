"""The offline meta-data detector: :class:`SingularityMonitor` run over a recorded diagnostics table.

Inputs per scan pair: the row of ``RUN/diagnostics/<vo>.parquet``, the encoder's and the INS's body-frame
increments over ``[t_prev, t]`` (from their trajectories), the valid-beam fraction of the data scan (from
``RUN/scans.npz``), whether it repeats the previous scan exactly (a frozen sensor) and, when the dataset
(in memory), the run directory (``RUN/imu.npz``) or the run's dataset file has an IMU, the tilt of the scan plane from the gyro
(:func:`navscope.singularity.detect.tilt_series`). No ground truth is used.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from navscope.singularity._common import increments_at
from navscope.singularity._rundir import RunData
from navscope.singularity.monitor import SingularityMonitor, Step

__all__ = ["detect_meta", "monitor_inputs"]


def monitor_inputs(rd: RunData, solution: str, tilt_series: tuple[np.ndarray, np.ndarray] | None = None):
    """Yield, per recorded scan pair of ``solution``, the keyword arguments of ``SingularityMonitor.update``."""
    tab = rd.diagnostics[solution]
    if "t" not in tab:
        return
    t = np.asarray(tab["t"], dtype=float)
    order = np.argsort(t, kind="stable")
    t_prev = np.asarray(tab.get("t_prev", np.concatenate([[t[0]], t[:-1]]) if t.size else t), dtype=float)
    enc = increments_at(rd.trajectories.get("encoder"), t_prev, t)
    ins = increments_at(rd.trajectories.get("ins"), t_prev, t)
    own = rd.trajectories.get(solution)
    poses = own.interpolate(t) if own is not None and len(own) else None
    vf = rd.valid_fraction()
    grid = rd.grid()
    vfi = None
    if vf is not None and grid is not None and grid.size:
        idx = np.clip(np.searchsorted(grid, t), 0, grid.size - 1)
        idx0 = np.clip(idx - 1, 0, grid.size - 1)
        idx = np.where(np.abs(grid[idx0] - t) < np.abs(grid[idx] - t), idx0, idx)
        vfi = np.where(np.abs(grid[idx] - t) < 0.05, vf[idx], np.nan)
    frozen = None
    if vfi is not None:
        r = np.asarray(rd.scans["ranges"], dtype=float)
        same = np.zeros(r.shape[0], dtype=bool)
        if r.shape[0] > 1:
            with np.errstate(invalid="ignore"):
                same[1:] = np.all((r[1:] == r[:-1]) | (np.isnan(r[1:]) & np.isnan(r[:-1])), axis=1)
        frozen = np.where(np.abs(grid[idx] - t) < 0.05, same[idx], False)
    tilt = None
    if tilt_series is not None:
        tt, tv = tilt_series
        tilt = np.interp(t, tt, tv, left=np.nan, right=np.nan)
    cols = list(tab)
    for i in order:
        row = {c: _scalar(tab[c][i]) for c in cols}
        row["t_prev"] = float(t_prev[i])
        yield {
            "meta": row,
            "encoder_inc": None if enc is None else enc[i],
            "ins_inc": None if ins is None else ins[i],
            "valid_fraction": None if vfi is None else float(vfi[i]),
            "tilt": None if tilt is None else float(tilt[i]),
            "pose": None if poses is None else poses[i],
            "frozen": None if frozen is None else bool(frozen[i]),
        }


def detect_meta(rd: RunData, solution: str, params: Mapping[str, Any] | None = None,
                tilt_series=None) -> tuple[list[dict], list[Step]]:
    """Run the online monitor over ``solution``'s diagnostics; returns (events, per-step records)."""
    mon = SingularityMonitor(solution, params=params, mount=rd.laser_mount)
    events: list[dict] = []
    steps: list[Step] = []
    for kw in monitor_inputs(rd, solution, tilt_series):
        events.extend(mon.update(**kw))
        steps.append(mon.last)
    events.extend(mon.flush())
    return events, steps


def _scalar(v):
    if isinstance(v, (np.generic,)):
        return v.item()
    if isinstance(v, bytes):
        return v.decode()
    return v
