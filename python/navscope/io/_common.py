"""Helpers shared by the readers and writers: stamp quirks, JSON of metadata, quaternions, time in ns."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any

import numpy as np

from navscope.dataset import Dataset, PoseStream
from navscope.errors import InputError

__all__ = [
    "stamp_quirks",
    "dataset_quirks",
    "to_json",
    "yaw_to_quat",
    "quat_to_rpy",
    "rpy_to_quat",
    "split_ns",
    "join_ns",
]


def stamp_quirks(t: np.ndarray) -> dict[str, Any]:
    """Counts of stamps that step backwards, repeat, or leave a gap, in file order (never sorted).

    A gap is a forward step longer than 5 times the median forward step (and longer than 0.2 s).
    """
    t = np.asarray(t, dtype=float)
    out: dict[str, Any] = {
        "count": int(t.shape[0]),
        "backward_stamps": 0,
        "duplicate_stamps": 0,
        "gaps": 0,
        "max_gap": 0.0,
        "median_dt": None,
        "nonfinite_stamps": int((~np.isfinite(t)).sum()),
    }
    if t.shape[0] < 2:
        return out
    dt = np.diff(t)
    fin = np.isfinite(dt)
    out["backward_stamps"] = int((dt[fin] < 0).sum())
    out["duplicate_stamps"] = int((dt[fin] == 0).sum())
    fwd = dt[fin & (dt > 0)]
    if fwd.size:
        med = float(np.median(fwd))
        thr = max(5.0 * med, 0.2)
        out["median_dt"] = med
        out["gaps"] = int((fwd > thr).sum())
        out["max_gap"] = float(fwd.max())
        out["gap_threshold"] = thr
    return out


def dataset_quirks(ds: Dataset) -> dict[str, dict[str, Any]]:
    return {name: stamp_quirks(s.t) for name, s in ds.streams().items()}


def add_quirk_warnings(ds: Dataset, source: str) -> None:
    """Record per-stream stamp quirks in ``meta['quirks']`` and a warning line for each that is not clean."""
    q = dataset_quirks(ds)
    quirks = ds.meta.setdefault("quirks", {})
    quirks["streams"] = q
    if ds.scans is not None:
        sq = q["scans"]
        quirks["backward_stamps"] = sq["backward_stamps"]
        quirks["duplicate_stamps"] = sq["duplicate_stamps"]
        quirks["gaps"] = sq["gaps"]
    warnings = ds.meta.setdefault("warnings", [])
    for name, sq in q.items():
        st = getattr(ds, name)
        if (
            name != "scans"
            and ds.scans is not None
            and st.t.shape == ds.scans.t.shape
            and np.array_equal(st.t, ds.scans.t)
        ):
            continue  # a stream at the scan stamps (e.g. odometry from laser lines) has the scans' quirks
        parts = []
        if sq["backward_stamps"]:
            parts.append(f"{sq['backward_stamps']} backward stamps (file order kept, not sorted)")
        if sq["duplicate_stamps"]:
            parts.append(f"{sq['duplicate_stamps']} duplicate stamps")
        if sq["nonfinite_stamps"]:
            parts.append(f"{sq['nonfinite_stamps']} non-finite stamps")
        if sq["gaps"]:
            parts.append(f"{sq['gaps']} gaps longer than {sq['gap_threshold']:.3g} s (longest {sq['max_gap']:.3g} s)")
        if parts:
            warnings.append(f"{source}: {name}: " + ", ".join(parts))


def _default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    if isinstance(o, (set, frozenset, tuple)):
        return list(o)
    if hasattr(o, "to_dict"):
        return o.to_dict()
    if hasattr(o, "model_dump"):
        return o.model_dump()
    return str(o)


def to_json(obj: Any) -> str:
    """JSON text of metadata; numpy values become plain numbers and lists, non-finite floats stay readable."""
    return json.dumps(obj, default=_default, allow_nan=True, separators=(",", ":"))


def yaw_to_quat(yaw: np.ndarray) -> np.ndarray:
    h = 0.5 * np.asarray(yaw, dtype=float)
    q = np.zeros(h.shape + (4,))
    q[..., 2] = np.sin(h)
    q[..., 3] = np.cos(h)
    return q


def rpy_to_quat(roll, pitch, yaw) -> np.ndarray:
    """Quaternions (x, y, z, w) of intrinsic Z-Y-X (yaw, pitch, roll) rotations."""
    cr, sr = np.cos(0.5 * np.asarray(roll)), np.sin(0.5 * np.asarray(roll))
    cp, sp = np.cos(0.5 * np.asarray(pitch)), np.sin(0.5 * np.asarray(pitch))
    cy, sy = np.cos(0.5 * np.asarray(yaw)), np.sin(0.5 * np.asarray(yaw))
    return np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        axis=-1,
    )


def quat_to_rpy(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def split_ns(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Seconds (float64) as ROS time (sec int32, nanosec uint32 in [0, 1e9)), rounded to the nanosecond."""
    t = np.asarray(t, dtype=float)
    sec = np.floor(t)
    ns = np.rint((t - sec) * 1e9)
    carry = ns >= 1e9
    sec = sec + carry
    ns = np.where(carry, ns - 1e9, ns)
    if t.size and (sec.min() < -(2**31) or sec.max() >= 2**31):
        raise ValueError("stamps outside the range of ROS time (int32 seconds)")
    return sec.astype(np.int64), ns.astype(np.int64)


def join_ns(sec: np.ndarray, ns: np.ndarray) -> np.ndarray:
    """ROS time as float64 seconds: the double nearest to the exact decimal where the total fits 2**53 ns."""
    sec = np.asarray(sec, dtype=np.int64)
    ns = np.asarray(ns, dtype=np.int64)
    total = sec * 1_000_000_000 + ns
    small = np.abs(total) < 2**53
    return np.where(small, total.astype(np.float64) / 1e9, sec.astype(np.float64) + ns.astype(np.float64) / 1e9)


def log_time_ns(t: np.ndarray) -> np.ndarray:
    """MCAP / bag log times (uint64 ns): the stamp, clamped at 0 for stamps before the epoch."""
    sec, ns = split_ns(t)
    return np.maximum(sec * 1_000_000_000 + ns, 0).astype(np.int64)


def receive_times_ns(t: np.ndarray) -> np.ndarray:
    """Log (receive) times for a stream in acquisition order: the stamps in ns, made strictly increasing.

    A stamp that steps back or repeats gets the previous log time + 1 ns, so that tools which order messages by
    log time (players, rosbags, Foxglove) keep the acquisition order; the true stamps stay in the headers.
    """
    lt = log_time_ns(t)
    if lt.size < 2:
        return lt
    k = np.arange(lt.size, dtype=np.int64)
    return np.maximum.accumulate(lt - k) + k


def finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def stored_meta(meta: dict[str, Any]) -> dict[str, Any]:
    """The metadata a writer stores: what describes the data, not what the last reader found.

    ``quirks`` and ``path`` are recomputed by every reader; the warnings of the read that produced the dataset
    are kept as ``source_warnings`` (they say what the source file lacked or had wrong) and its format as
    ``source_format``.
    """
    out = {k: v for k, v in meta.items() if k not in ("quirks", "path", "warnings", "topics", "unused_topics")}
    if meta.get("warnings"):
        out["source_warnings"] = list(meta.get("source_warnings", [])) + list(meta["warnings"])
    if "format" in meta:
        out.setdefault("source_format", meta["format"])
    return out


def check_meta(meta: dict[str, Any], source: str) -> None:
    """The dataset metadata later stages rely on, refused here (naming ``source`` and the field) rather than
    failing far from the reader: ``seed`` a whole number >= 0, ``models`` a mapping of sensor -> a mapping of
    its model's fields, ``world`` (YAML text) and ``world_name`` text."""

    seed = meta.get("seed")
    whole = isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0
    if seed is not None and not whole and not (isinstance(seed, str) and seed.isdigit()):
        raise InputError(f"{source}: metadata 'seed' must be a whole number >= 0 (got {seed!r})")
    models = meta.get("models")
    if "models" in meta and not (
        isinstance(models, dict) and all(isinstance(k, str) and isinstance(v, dict) for k, v in models.items())
    ):
        raise InputError(
            f"{source}: metadata 'models' must map each sensor to its model's fields (got {type(models).__name__} "
            f"{str(models)[:60]})"
        )
    for key in ("world", "world_name"):
        if meta.get(key) is not None and not isinstance(meta[key], str):
            raise InputError(f"{source}: metadata {key!r} must be text (got {type(meta[key]).__name__})")


def check_streams(ds: Dataset, source: str, where: dict[str, str] | None = None, lenient: bool = False) -> Dataset:
    """Refuse (or, ``lenient``, drop and count) the samples no later stage can use: a pose, velocity, IMU or
    wheel value that is not finite, a scan range that is finite and negative (ranges are metres >= 0; NaN, +inf
    and -inf are a LaserScan's no-measurement, no-return and too-close readings), and a scan geometry that is
    not finite. Every reader calls this on what it read, and
    ``run_solutions`` on a dataset given in memory, so that nothing downstream meets a NaN pose unannounced.

    ``where`` maps a stream name to how its records are named in messages (e.g. ``topic /odom``); the sample
    index is the record's index in its stream. Errors are InputErrors naming ``source``, the record, the field
    and the value. Returns ``ds`` (changed in place when ``lenient`` drops samples; a warning says how many).
    The metadata every later stage reads (``seed``, ``models``, ``world``, ``world_name``) is checked too.
    """

    check_meta(ds.meta, source)

    where = where or {}
    warnings = ds.meta.setdefault("warnings", [])
    dropped: dict[str, int] = {}
    sc = ds.scans
    if sc is not None:
        for name in ("angle_min", "angle_increment", "range_min"):
            v = float(getattr(sc, name))
            if not math.isfinite(v):
                raise InputError(
                    f"{source}: {where.get('scans', 'scans')}: {name} is {v}, not a finite number "
                    "(a damaged or wrong scan header)"
                )
        if float(sc.range_min) < 0 or not float(sc.range_max) > float(sc.range_min):
            raise InputError(
                f"{source}: {where.get('scans', 'scans')}: range limits {sc.range_min:g} .. "
                f"{sc.range_max:g} m are not 0 <= range_min < range_max"
            )
    for name, st in ds.streams().items():
        cols: list[tuple[str, np.ndarray]] = []
        if name == "scans":
            # REP 117: NaN = no measurement, +inf = no return, -inf = closer than range_min; a finite negative
            # range is none of these
            with np.errstate(invalid="ignore"):
                neg = (st.ranges < 0) & np.isfinite(st.ranges)
            bad = neg.any(axis=1)
            if bad.any():
                k = int(np.argmax(bad))
                j = int(np.argmax(neg[k]))
                msg = (
                    f"{source}: {where.get(name, name)} message {k}: range of beam {j} is {st.ranges[k, j]:g}; "
                    "ranges are metres >= 0 (a damaged or wrong scan)"
                )
        else:
            if isinstance(st, PoseStream):
                cols = [("x", st.poses[:, 0]), ("y", st.poses[:, 1]), ("heading", st.poses[:, 2])]
                cols += [
                    (k, np.asarray(v, dtype=float))
                    for k, v in st.extra.items()
                    if np.asarray(v).dtype.kind in "fiu" and np.asarray(v).shape == (len(st),)
                ]
            elif name == "imu":
                cols = [(f"gyro[{i}]", st.gyro[:, i]) for i in range(3)]
                cols += [(f"accel[{i}]", st.accel[:, i]) for i in range(3)]
            elif name == "wheels":
                cols = [(f"position[{i}]", st.position[:, i]) for i in range(st.position.shape[1])]
                if st.velocity is not None:
                    vel = np.asarray(st.velocity, dtype=float).reshape(len(st), -1)
                    cols += [(f"velocity[{i}]", vel[:, i]) for i in range(vel.shape[1])]
            bad = np.zeros(len(st), dtype=bool)
            for _, c in cols:
                bad |= ~np.isfinite(c)
            if bad.any():
                k = int(np.argmax(bad))
                field, v = next((f, float(c[k])) for f, c in cols if not np.isfinite(c[k]))
                msg = f"{source}: {where.get(name, name)} message {k}: {field} is {v}, not a finite number"
        if not bad.any():
            continue
        if not lenient:
            more = f" ({int(bad.sum())} such messages)" if int(bad.sum()) > 1 else ""
            raise InputError(msg + more + "; --lenient skips them")
        _drop(ds, name, ~bad)
        dropped[name] = int(bad.sum())
        warnings.append(msg + f"; {int(bad.sum())} such {name} samples skipped (--lenient)")
    if dropped:
        q = ds.meta.setdefault("quirks", {})
        q["bad_records"] = int(q.get("bad_records", 0)) + sum(dropped.values())
    return ds


def _drop(ds: Dataset, name: str, keep: np.ndarray) -> None:
    """Keep only the samples ``keep`` of stream ``name``."""

    st = getattr(ds, name)
    changes: dict[str, Any] = {"t": st.t[keep]}
    if isinstance(st, PoseStream):
        changes["poses"] = st.poses[keep]
        changes["extra"] = {
            k: (np.asarray(v)[keep] if np.asarray(v).shape[:1] == (len(st),) else v) for k, v in st.extra.items()
        }
    elif name == "scans":
        changes["ranges"] = st.ranges[keep]
        if st.intensities is not None:
            changes["intensities"] = np.asarray(st.intensities)[keep]
    elif name == "imu":
        changes["gyro"], changes["accel"] = st.gyro[keep], st.accel[keep]
    elif name == "wheels":
        changes["position"] = st.position[keep]
        if st.velocity is not None:
            changes["velocity"] = np.asarray(st.velocity).reshape(len(st), -1)[keep]
    setattr(ds, name, replace(st, **changes))
