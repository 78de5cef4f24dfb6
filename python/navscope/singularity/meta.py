"""The offline meta-data detector: :class:`SingularityMonitor` run over a recorded diagnostics table.

Inputs per scan pair: the row of ``RUN/diagnostics/<vo>.parquet``, the encoder's and the INS's body-frame
increments over ``[t_prev, t]`` (from their trajectories), the valid-beam fraction of the data scan (from
``RUN/scans.npz``), whether it repeats the previous scan exactly (a frozen sensor) and, when the dataset
(in memory), the run directory (``RUN/imu.npz``) or the run's dataset file has an IMU, the tilt of the scan plane from the gyro
(:func:`navscope.singularity.detect.tilt_series`). No ground truth is used. The increments are computed for
the whole table at once (numpy); the monitor's window statistics are incremental, so a log costs time in
proportion to its length.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from navscope.singularity._common import body_increment_from_laser, increments_at
from navscope.singularity._rundir import RunData
from navscope.singularity.monitor import SingularityMonitor, Step
from navscope.trajectory import relative

__all__ = ["detect_meta", "monitor_inputs", "META_COLUMNS"]

# the diagnostics columns the monitor reads
META_COLUMNS = (
    "t",
    "t_prev",
    "n_points",
    "n_valid",
    "valid_ratio",
    "rejection_ratio",
    "residual",
    "reason",
    "condition",
    "eig0",
    "weak_world_x",
    "weak_world_y",
    "weak_theta",
    "dx",
    "dy",
    "dtheta",
    "guess_dx",
    "guess_dy",
    "guess_dtheta",
)


def _increments(rd: RunData, name: str, t0: np.ndarray, t1: np.ndarray) -> np.ndarray | None:
    """Body-frame increments of trajectory ``name`` over [t0, t1]: between its file-order poses at those stamps
    when it has them (a log whose stamps step backwards), else interpolated in time order."""
    if name in rd.file_order:
        a, b = rd.poses_at_stamps(name, t0), rd.poses_at_stamps(name, t1)
        if a is not None and b is not None:
            return relative(a, b)
    return increments_at(rd.trajectories.get(name), t0, t1)


def monitor_inputs(rd: RunData, solution: str, tilt_series: tuple[np.ndarray, np.ndarray] | None = None):
    """Yield, per recorded scan pair of ``solution``, the keyword arguments of ``SingularityMonitor.update``."""
    tab = rd.diagnostics[solution]
    if "t" not in tab:
        return
    t = np.asarray(tab["t"], dtype=float)
    order = np.argsort(t, kind="stable")
    t_prev = np.asarray(tab.get("t_prev", np.concatenate([[t[0]], t[:-1]]) if t.size else t), dtype=float)
    enc = _increments(rd, "encoder", t_prev, t)
    ins = _increments(rd, "ins", t_prev, t)
    poses = rd.poses_at_stamps(solution, t)
    vf = rd.valid_fraction()
    grid = rd.grid()
    vfi = None
    if vf is not None and grid is not None and grid.size:
        idx = np.clip(np.searchsorted(grid, t), 0, grid.size - 1)
        idx0 = np.clip(idx - 1, 0, grid.size - 1)
        idx = np.where(np.abs(grid[idx0] - t) < np.abs(grid[idx] - t), idx0, idx)
        vfi = np.where(np.abs(grid[idx] - t) < 0.05, vf[idx], np.nan)
    frozen = None
    if vfi is not None and grid is not None and rd.scans is not None:  # vfi is set only when both are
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
    vo = None
    if all(c in tab for c in ("dx", "dy", "dtheta")):  # the VO's body-frame increments, for the whole table
        lin = np.column_stack([np.asarray(tab[c], dtype=float) for c in ("dx", "dy", "dtheta")])
        vo = body_increment_from_laser(lin, rd.laser_mount)
    cols = [c for c in tab if c in META_COLUMNS and c != "t_prev"]
    lists = []
    for c in cols:
        col = np.asarray(tab[c])
        if col.dtype.kind in "SO" and c == "reason":
            lists.append([v.decode() if isinstance(v, bytes) else str(v) for v in col.tolist()])
        elif col.dtype.kind in "fiub":
            lists.append(col.astype(float).tolist())
        else:
            lists.append([_scalar(v) for v in col.tolist()])
    cols.append("t_prev")
    lists.append(t_prev.tolist())
    none = [None] * t.size
    enc_l = enc.tolist() if enc is not None else none
    ins_l = ins.tolist() if ins is not None else none
    vo_l = vo.tolist() if vo is not None else none
    vf_l = vfi.tolist() if vfi is not None else none
    tilt_l = tilt.tolist() if tilt is not None else none
    fr_l = frozen.tolist() if frozen is not None else none
    pose_l = poses.tolist() if poses is not None else none
    rows = list(zip(*lists))
    for i in order.tolist():
        yield {
            "meta": dict(zip(cols, rows[i])),
            "encoder_inc": enc_l[i],
            "ins_inc": ins_l[i],
            "vo_inc": vo_l[i],
            "valid_fraction": vf_l[i],
            "tilt": tilt_l[i],
            "pose": pose_l[i],
            "frozen": fr_l[i],
        }


def detect_meta(
    rd: RunData,
    solution: str,
    params: Mapping[str, Any] | None = None,
    tilt_series=None,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[dict], list[Step]]:
    """Run the online monitor over ``solution``'s diagnostics; returns (events, per-step records).
    ``progress(n)``: called with the number of pairs done since the last call (every 500 pairs and at the end)."""
    mon = SingularityMonitor(solution, params=params, mount=rd.laser_mount)
    events: list[dict] = []
    steps: list[Step] = []
    k = 0
    for kw in monitor_inputs(rd, solution, tilt_series):
        events.extend(mon.update(**kw))
        steps.append(mon.last)  # type: ignore[arg-type]
        k += 1
        if progress is not None and k % 500 == 0:
            progress(500)
    events.extend(mon.flush())
    if progress is not None and k % 500:
        progress(k % 500)
    return events, steps


def _scalar(v):
    if isinstance(v, (np.generic,)):
        return v.item()
    if isinstance(v, bytes):
        return v.decode()
    return v
