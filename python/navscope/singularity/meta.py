"""The offline meta-data detector: the :class:`SingularityMonitor`'s events over a recorded diagnostics table.

Inputs per scan pair: the row of ``RUN/diagnostics/<vo>.parquet``, the encoder's and the INS's body-frame
increments over ``[t_prev, t]`` (from their trajectories), the valid-beam fraction of the data scan (from
``RUN/scans.npz``), whether it repeats the previous scan exactly (a frozen sensor) and, when the dataset
(in memory), the run directory (``RUN/imu.npz``) or the run's dataset file has an IMU, the tilt of the scan
plane from the gyro (:func:`navscope.singularity.detect.tilt_series`). No ground truth is used.
:func:`monitor_arrays` gathers them for the whole table at once; :func:`detect_meta` runs the vectorised
detector over them (:mod:`navscope.singularity._batch`: every baseline of the whole log in a few numpy passes,
the monitor's own attribution and event logic only on the pairs where something fired), whose events are
those of the online monitor fed :func:`monitor_inputs` row by row (tested).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from navscope.singularity._batch import detect_meta_arrays
from navscope.singularity._common import body_increment_from_laser, increments_at
from navscope.singularity._rundir import RunData
from navscope.singularity.monitor import Step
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
    "condition_all",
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


def monitor_arrays(rd: RunData, solution: str, tilt_series: tuple[np.ndarray, np.ndarray] | None = None) -> dict | None:
    """The monitor's inputs for every recorded scan pair of ``solution``, as arrays in processing (time) order:
    the diagnostics columns the monitor reads (``reason`` as a list of strings), ``t_prev`` and, (K, 3) or
    (K,) or None, ``encoder_inc``, ``ins_inc``, ``vo_inc``, ``valid_fraction``, ``tilt``, ``pose``, ``frozen``.
    None when the table has no ``t``."""
    tab = rd.diagnostics[solution]
    if "t" not in tab:
        return None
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
    out: dict[str, Any] = {}
    for c in tab:
        if c not in META_COLUMNS or c == "t_prev":
            continue
        col = np.asarray(tab[c])
        if c == "reason":
            out[c] = [str(_scalar(v)) for v in col[order].tolist()]
        elif col.dtype.kind in "fiub":
            out[c] = col.astype(float)[order]
        else:
            out[c] = np.array([_scalar(v) for v in col.tolist()], dtype=object)[order]
    out["t_prev"] = t_prev[order]
    for k, v in (
        ("encoder_inc", enc),
        ("ins_inc", ins),
        ("vo_inc", vo),
        ("valid_fraction", vfi),
        ("tilt", tilt),
        ("pose", poses),
        ("frozen", frozen),
    ):
        out[k] = v[order] if v is not None else None
    return out


INPUTS = ("encoder_inc", "ins_inc", "vo_inc", "valid_fraction", "tilt", "pose", "frozen")


def monitor_inputs(rd: RunData, solution: str, tilt_series: tuple[np.ndarray, np.ndarray] | None = None):
    """Yield, per recorded scan pair of ``solution`` in time order, the keyword arguments of
    ``SingularityMonitor.update`` (what a live system would hand the monitor, with the VO increment)."""
    cols = monitor_arrays(rd, solution, tilt_series)
    if cols is None:
        return
    n = len(cols["t"])
    meta_keys = [k for k in cols if k not in INPUTS]
    lists = [cols[k].tolist() if isinstance(cols[k], np.ndarray) else list(cols[k]) for k in meta_keys]
    rows = list(zip(*lists))
    extra = {k: (cols[k].tolist() if cols[k] is not None else [None] * n) for k in INPUTS}
    for i in range(n):
        kw: dict[str, Any] = {"meta": dict(zip(meta_keys, rows[i]))}
        for k in INPUTS:
            kw[k] = extra[k][i]
        yield kw


def detect_meta(
    rd: RunData,
    solution: str,
    params: Mapping[str, Any] | None = None,
    tilt_series=None,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[dict], list[Step]]:
    """The meta-data detector over ``solution``'s whole table at once (:mod:`navscope.singularity._batch`): the
    events the online monitor emits over the same rows, in the same order (tested), and the Steps of the pairs
    where an indicator reached its threshold or a cause was voted (the others carry neither).
    ``progress(n)``: called once with the number of pairs done."""
    cols = monitor_arrays(rd, solution, tilt_series)
    if cols is None:
        return [], []
    events, steps = detect_meta_arrays(cols, solution, params=params, mount=rd.laser_mount)
    if progress is not None:
        progress(len(cols["t"]))
    return events, steps


def _scalar(v):
    if isinstance(v, (np.generic,)):
        return v.item()
    if isinstance(v, bytes):
        return v.decode()
    return v
