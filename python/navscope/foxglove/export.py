"""A run directory as Foxglove messages, and the MCAP file that holds them (see :mod:`navscope.foxglove`).

``load_scene(run_dir)`` reads the run (run.json, trajectories, scans.npz, errors, singularities.json);
``streams(scene)`` gives, per topic, its Foxglove message type and its messages in time order, encoded (the
protobuf bytes the SDK's ``encode()`` gives, or JSON), each made only when it is needed (a block at a time for
the topics with a message per scan or pose, :mod:`navscope.foxglove.wire`); ``merged(scene)`` interleaves them
by log time. ``export_foxglove`` writes them through the SDK's MCAP writer on channels carrying the SDK's
schemas, and the live server (:mod:`navscope.foxglove.live`) plays the same streams.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from foxglove.messages import (
    Color,
    CylinderPrimitive,
    Duration,
    KeyValuePair,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    PointCloud,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from navscope.base.atomic import atomic_path
from navscope.base.progress import Progress, checked_progress
from navscope.base.sdklog import sdk_write_errors
from navscope.dataset import Event
from navscope.errors import InputError
from navscope.foxglove import wire
from navscope.foxglove.incidents import read_incidents
from navscope.foxglove.layout import GT, frame_of, laser_frame_of, layout_path, map_topic, write_layout
from navscope.nav.solutions import poses_at
from navscope.rundir import RunDir, mount_of
from navscope.singularity.records import Incident, level_of
from navscope.trajectory import Trajectory, compose
from navscope.viz import palette
from navscope.viz.figures import run_errors
from navscope.viz.palette import rgb

__all__ = [
    "Scene",
    "Stream",
    "ExportResult",
    "load_scene",
    "streams",
    "merged",
    "export_foxglove",
    "ERROR_SCHEMA",
    "CAUSE_COLOURS",
    "EVENT_COLOURS",
    "frame_of",
    "laser_frame_of",
    "map_topic",
]

WORLD = "world"
#: seconds between two messages of a solution's path
PATH_PERIOD = 1.0
#: the most poses one path message holds: the last PATH_RECENT kept poses as they are, the older ones thinned
#: to every 2^j-th (j the smallest that fits), so that each message is bounded and the export grows linearly
#: with the log (a path of every kept pose, republished each second, grew with the square of its length)
PATH_MAX_POSES = 160
PATH_RECENT = 80
#: a path keeps a pose once the solution has moved this far (m) or turned this much (rad) since the last kept
PATH_STEP = (0.10, math.radians(5.0))
#: cell size (m) of the cumulative sensor maps: one point per cell with at least one return
MAP_CELL = 0.05
#: an incident or event shorter than this (s) stays visible this long in the 3D panel
MIN_VISIBLE = 1.0

#: colour (r, g, b) of each singularity cause and testbed event kind: the one palette (navscope.viz.palette)
CAUSE_COLOURS: dict[str, tuple[float, float, float]] = {k: rgb(v) for k, v in palette.CAUSE_COLOURS.items()}
EVENT_COLOURS: dict[str, tuple[float, float, float]] = {k: rgb(v) for k, v in palette.EVENT_COLOURS.items()}

#: JSON schema of ``/<solution>/error``: the error series against ground truth, first pose aligned
ERROR_SCHEMA: dict[str, Any] = {
    "title": "navscope.PoseError",
    "type": "object",
    "description": "Error of a solution's pose against ground truth (first-pose aligned), at the solution's stamp",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "along_track_m": {"type": "number", "description": "error along the robot's heading (robot frame x)"},
        "cross_track_m": {"type": "number", "description": "error across the robot's heading (robot frame y)"},
        "heading_deg": {"type": "number", "description": "heading error"},
        "position_m": {"type": "number", "description": "position error (Euclidean)"},
        "x_m": {"type": "number", "description": "error in world x"},
        "y_m": {"type": "number", "description": "error in world y"},
    },
}


# ------------------------------------------------------------------------------------------ the run
@dataclass
class Scene:
    """What the Foxglove views show of one run directory."""

    run_dir: Path
    meta: dict[str, Any]
    solutions: list[str]  #: the run's solutions that have poses, in run.json's order
    trajectories: dict[str, Trajectory]  #: finite poses only
    scans: dict[str, np.ndarray] | None
    errors: dict[str, dict[str, np.ndarray]]
    incidents: list[Incident]
    events: list[Event]  #: the testbed's event log, as navscope.rundir.load_run read it
    mount: np.ndarray
    reference: str  #: the solution whose laser frame ``/scan`` is drawn in
    ticks: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: stamps of /tf (the scans')
    evaluation: dict[str, Any] | None = None  #: evaluation.json, when the run has one

    @property
    def t_range(self) -> tuple[float, float]:
        """First and last stamp of everything shown (s)."""
        ts = [self.ticks] + [tr.t for tr in self.trajectories.values()] + [e["t"] for e in self.errors.values()]
        ts += [np.array([i.t_start_s, i.t_end_s]) for i in self.incidents]
        ts += [np.array([float(e.t_start), float(e.t_end)]) for e in self.events]
        ts = [a for a in ts if a.size]
        return float(min(a.min() for a in ts)), float(max(a.max() for a in ts))


_TOO_LATE = f"stamps after {wire.MAX_SECONDS} s, the latest a Foxglove timestamp holds (seconds in 32 bits)"


def load_scene(run_dir: str | Path | RunDir) -> Scene:
    """Read a run directory (a path or a :class:`navscope.rundir.RunDir`); an InputError names the file and
    what is wrong (negative, non-finite or too late stamps, no trajectory at all, a laser mount that is not
    three numbers)."""
    # what the views show, read now (before anything is written); the run's diagnostics and IMU are not shown
    rd = RunDir.of(run_dir)
    run_dir = rd.path
    meta = rd.run
    trajs: dict[str, Trajectory] = {}
    for name in meta.get("solutions", []):
        tr = rd.file_order.get(name) or rd.trajectories.get(name)
        if tr is None or len(tr) == 0:
            continue
        ok = np.isfinite(tr.t) & np.all(np.isfinite(tr.poses), axis=1) & np.asarray(tr.valid, bool)
        if not ok.any():
            continue
        if np.any(tr.t[ok] < 0):
            raise InputError(
                f"{rd.trajectory_path(name)}: negative timestamps (MCAP log times are nanoseconds since 0)"
            )
        if tr.t[ok].max() > wire.MAX_SECONDS:
            raise InputError(f"{rd.trajectory_path(name)}: {_TOO_LATE} ({float(tr.t[ok].max()):.6g} s)")
        trajs[name] = Trajectory(tr.t[ok], tr.poses[ok], name=name)
    if not trajs:
        raise InputError(f"{run_dir}: no trajectory with poses in trajectories/ (run `navscope run` first)")
    scans = rd.scans
    if scans is not None:
        for key in ("t", "ranges", "angle_min", "angle_increment", "range_min", "range_max"):
            if key not in scans:
                raise InputError(f"{rd.scans_path}: missing array '{key}'")
        t = np.asarray(scans["t"], float)
        if t.size and (not np.all(np.isfinite(t)) or np.any(t < 0)):
            raise InputError(f"{rd.scans_path}: scan stamps must be finite and not negative")
        if t.size and t.max() > wire.MAX_SECONDS:
            raise InputError(f"{rd.scans_path}: scan {_TOO_LATE} ({float(t.max()):.6g} s)")
        if scans["ranges"].ndim != 2 or scans["ranges"].shape[0] != t.size:
            raise InputError(f"{rd.scans_path}: 'ranges' must be (scans, beams), one row per stamp")
        if t.size == 0:
            scans = None
    mount = np.asarray(mount_of(meta, rd.run_json_path), dtype=float)
    names = [n for n in meta.get("solutions", []) if n in trajs]
    reference = next((n for n in (GT, "encoder") if n in trajs), names[0])
    ticks = np.asarray(scans["t"], float) if scans is not None else trajs[reference].t.copy()
    errors = {n: e for n, e in run_errors(rd).items() if n in trajs and len(e.get("t", [])) > 0}
    events = list(rd.events)
    scene = Scene(
        run_dir=run_dir,
        meta=meta,
        solutions=names,
        trajectories=trajs,
        scans=scans,
        errors=errors,
        incidents=read_incidents(run_dir, trajs),
        events=events,
        mount=mount,
        reference=reference,
        ticks=ticks,
        evaluation=rd.evaluation,
    )
    if scene.t_range[1] > wire.MAX_SECONDS:  # an error series, an incident or an event
        raise InputError(f"{run_dir}: {_TOO_LATE} ({scene.t_range[1]:.6g} s)")
    return scene


# ------------------------------------------------------------------------------------------ small builders
def ns(t: float) -> int:
    """Seconds as integer nanoseconds."""
    return int(round(float(t) * 1e9))


def log_times(t: np.ndarray) -> np.ndarray:
    """Log times (int64 ns) of a stream's stamps in file order: the stamps, made strictly increasing where the
    clock stood still or stepped back (each by the least amount, as the dataset MCAP does), so that players
    keep the acquisition order. Message headers keep the true stamps."""
    x = np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    if x.size == 0:
        return x
    k = np.arange(x.size, dtype=np.int64)
    return np.maximum.accumulate(x - k) + k


def _stamp(t_ns: int) -> Any:

    return Timestamp(int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000))


def _pose(x: float, y: float, theta: float, z: float = 0.0) -> Any:

    return Pose(
        position=Vector3(x=float(x), y=float(y), z=float(z)),
        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0)),
    )


def _colour(rgb: tuple[float, float, float], a: float) -> Any:

    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _within(tr: Trajectory, t: np.ndarray) -> np.ndarray:
    return (t >= tr.t.min() - 1e-9) & (t <= tr.t.max() + 1e-9)


def thinned_path(m: int, max_poses: int = PATH_MAX_POSES, recent: int = PATH_RECENT) -> list[int]:
    """Which of the first ``m`` kept poses one path message shows: all when they fit in ``max_poses``; else
    the last ``recent`` as they are and, before them, every ``2**j``-th pose (j the smallest power that fits,
    the first pose always), so that the shown vertices change only when the stride doubles."""
    if m <= max_poses:
        return list(range(m))
    head = m - recent
    stride = 1
    while head / stride > max_poses - recent:
        stride *= 2
    return list(range(0, head, stride)) + list(range(head, m))


def path_indices(poses: np.ndarray, step: tuple[float, float] = PATH_STEP) -> np.ndarray:
    """Indices of the poses a path keeps: the first, then each pose that moved ``step[0]`` m or turned
    ``step[1]`` rad from the last kept one."""
    rows = np.asarray(poses, dtype=float)[:, :3].tolist()  # Python floats: the loop is over every pose
    keep = [0] if rows else []
    if not rows:
        return np.asarray(keep, dtype=np.int64)
    dist, turn = step
    hypot, remainder, tau = math.hypot, math.remainder, math.tau
    jx, jy, jth = rows[0]
    for i in range(1, len(rows)):
        x, y, th = rows[i]
        if hypot(x - jx, y - jy) >= dist or abs(remainder(th - jth, tau)) >= turn:
            keep.append(i)
            jx, jy, jth = x, y, th
    return np.asarray(keep, dtype=np.int64)


class ScanReturns:
    """Every scan's beams in its laser frame as dense (scans, beams) arrays, x and y, with which of them are
    returns (a valid range), made once to be placed at one solution's poses after another. The same numbers
    as :meth:`navscope.viz.figures.ScanPoints.world` (the same operations in the same order), by broadcasting
    a scan's pose over its beams rather than gathering it for each return (a few times faster)."""

    def __init__(self, scans: dict[str, np.ndarray]) -> None:
        r = np.asarray(scans["ranges"], dtype=float)
        a = float(scans["angle_min"]) + float(scans["angle_increment"]) * np.arange(r.shape[1])
        with np.errstate(invalid="ignore"):
            self.ok = np.isfinite(r) & (r > float(scans["range_min"])) & (r < float(scans["range_max"]))
        with np.errstate(invalid="ignore", over="ignore"):
            self.px, self.py = r * np.cos(a), r * np.sin(a)
        self._buffers: tuple[np.ndarray, np.ndarray] | None = None

    def world(
        self, body_poses: np.ndarray, mount: np.ndarray, scans: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """x and y (M each, scan by scan, beam by beam) of the returns with each scan at its body pose (N, 3)
        composed with the laser mount; with ``scans`` (a mask over the scans), those scans only, one pose
        each."""
        laser = compose(np.asarray(body_poses, dtype=float), np.asarray(mount, dtype=float))
        px, py, ok = self.px, self.py, self.ok
        if scans is not None:
            px, py, ok = px[scans], py[scans], ok[scans]
        c, s = np.cos(laser[:, 2:3]), np.sin(laser[:, 2:3])
        # x = (c px + lx) - s py and y = (s px + ly) + c py: ScanPoints' (lx + c px) - s py and (ly + s px) + c py
        # (an addition's terms commute exactly), in two buffers kept from one solution to the next
        if self._buffers is None or self._buffers[0].shape != px.shape:
            self._buffers = (np.empty(px.shape), np.empty(px.shape))
        a, b = self._buffers
        with np.errstate(invalid="ignore", over="ignore"):  # beams that are not returns: any value, left out
            np.multiply(c, px, out=a)
            a += laser[:, 0:1]
            a -= np.multiply(s, py, out=b)
            x = a[ok]
            np.multiply(s, px, out=a)
            a += laser[:, 1:2]
            a += np.multiply(c, py, out=b)
            y = a[ok]
        return x, y


def map_points(scene: Scene, solution: str, cell: float = MAP_CELL, returns: ScanReturns | None = None) -> np.ndarray:
    """The cumulative sensor map of a solution: every return of every scan placed at the solution's pose at
    the scan (:class:`ScanReturns`; ``returns``: the scene's, made once for every solution), one point per
    ``cell`` with its hit count, as (K, 3) rows x, y, hits in (i, j) cell order."""
    if scene.scans is None:
        return np.zeros((0, 3))
    tr = scene.trajectories[solution]
    t = np.asarray(scene.scans["t"], float)
    inside = _within(tr, t)
    if not inside.any():
        return np.zeros((0, 3))
    if returns is None:
        returns = ScanReturns(scene.scans)
    x, y = returns.world(poses_at(tr.t, tr.poses, t[inside]), scene.mount, scans=None if inside.all() else inside)
    if x.size == 0:
        return np.zeros((0, 3))
    # the cell (i, j) = floor(p / cell) of each return, from the lowest cell on, as one flat key i * ny + j;
    # the lowest and highest cells from the extreme coordinates (division and floor keep the order)
    lo = np.array([math.floor(c.min() / cell) for c in (x, y)], dtype=np.int64)
    nx, ny = (np.array([math.floor(c.max() / cell) for c in (x, y)], dtype=np.int64) - lo + 1).tolist()
    fi, fj = x, y  # in place: an hour's returns are tens of MB each
    for f in (fi, fj):
        np.divide(f, cell, out=f)
        np.floor(f, out=f)
    if nx * ny < 2**53:  # the keys exact in float64: one conversion to integers
        fi -= float(lo[0])
        fj -= float(lo[1])
        fi *= ny
        fi += fj
        flat = fi.astype(np.int64)
    else:
        flat = (fi.astype(np.int64) - lo[0]) * ny + (fj.astype(np.int64) - lo[1])
    del fi, fj
    span = int(flat.max()) + 1
    if span <= max(4 * flat.size, 1 << 20):  # a dense count where the map's cells are few (no sort)
        count = np.bincount(flat, minlength=span)
        keys = np.flatnonzero(count)
        hits = count[keys]
    else:
        keys, hits = np.unique(flat, return_counts=True)  # one key per cell, in (i, j) order
    cells = np.column_stack([keys // ny, keys % ny]) + lo
    return np.column_stack([(cells + 0.5) * cell, hits.astype(float)])


# ------------------------------------------------------------------------------------------ the streams
Item = tuple[int, int, str, Callable[[], Any]]  # (log time ns, stream order, topic, builder of the message)


@dataclass
class Stream:
    """One topic: its Foxglove message type (or ``"json"`` with a schema), and its messages."""

    topic: str
    kind: str  #: the message type, e.g. "LaserScan" (``foxglove.LaserScan``, protobuf), or "json"
    times: np.ndarray  #: log times (ns), non-decreasing
    build: Callable[[int], bytes]  #: the message at index k, encoded (protobuf as the SDK encodes it, or JSON)
    schema: dict[str, Any] | None = None


class _Blocks:
    """A stream's messages made a block at a time (``make(a, b)``: the encoded messages a to b - 1, with
    :mod:`navscope.foxglove.wire`'s columns), kept until a message of another block is asked for: the export
    asks in order, the live player's seeks start a block anew."""

    def __init__(self, n: int, make: Callable[[int, int], list[bytes]], block: int = 2048) -> None:
        self.n, self.make, self.block = n, make, block
        self.first, self.messages = -1, list[bytes]()

    def __call__(self, k: int) -> bytes:
        b = k - k % self.block
        if b != self.first:
            self.first, self.messages = b, self.make(b, min(b + self.block, self.n))
        return self.messages[k - b]


def _ns(t: np.ndarray) -> np.ndarray:
    """:func:`ns` of each stamp (round half to even, as ``round``)."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def _tf_stream(scene: Scene) -> Stream:
    ticks = scene.ticks
    times = log_times(ticks)
    mx, my, mth = (float(v) for v in scene.mount)
    cols = []
    for name in scene.solutions:
        tr = scene.trajectories[name]
        frames = wire.string_field(2, WORLD) + wire.string_field(3, frame_of(name))
        # the laser mount: the same transform at every tick but for its stamp
        laser = wire.transform_fields(frame_of(name), laser_frame_of(name), mx, my, mth)
        cols.append((poses_at(tr.t, tr.poses, ticks), _within(tr, ticks), frames, laser))

    def make(a: int, b: int) -> list[bytes]:
        # FrameTransforms: transforms 1 (repeated), each FrameTransform: timestamp 1, parent and child frames
        # 2 and 3, translation 4, rotation 5; per solution within its time span, its pose and its laser mount
        n = b - a
        stamp = wire.timestamps(1, _ns(ticks[a:b]))
        parts = []
        for poses, inside, frames, laser in cols:
            p, there = poses[a:b], inside[a:b]
            moved = wire.turned_fields(4, 5, p[:, 0], p[:, 1], p[:, 2])
            parts.append(wire.message_fields(1, [stamp, wire.const(n, frames), moved], present=there))
            parts.append(wire.message_fields(1, [stamp, wire.const(n, laser)], present=there))
        return wire.messages(parts)

    return Stream("/tf", "FrameTransforms", times, _Blocks(len(ticks), make, block=1024))


def _scan_streams(scene: Scene) -> list[Stream]:

    sc = scene.scans
    if sc is None:
        return []
    t = np.asarray(sc["t"], float)
    times = log_times(t)
    r = np.asarray(sc["ranges"], dtype=np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r > float(sc["range_min"])) & (r < float(sc["range_max"]))
    r = np.where(ok, r, np.nan)
    a0 = float(sc["angle_min"])
    a1 = a0 + float(sc["angle_increment"]) * (r.shape[1] - 1)

    raw = r.astype("<f8", copy=False).view(np.uint8)  # each scan's ranges as float64 bytes (NaN: no return)
    ranges_tag = wire.varint(6 << 3 | 2) + wire.varint(raw.shape[1]) if raw.shape[1] else b""

    def maker(frame: str) -> Callable[[int], bytes]:
        # LaserScan: timestamp 1, frame_id 2, pose 3 (the laser frame's origin), start and end angles 4 and 5,
        # ranges 6 (packed)
        middle = (
            wire.string_field(2, frame)
            + wire.message_field(3, wire.planar_pose(0.0, 0.0, 0.0))
            + wire.double_field(4, a0)
            + wire.double_field(5, a1)
            + ranges_tag
        )

        def make(a: int, b: int) -> list[bytes]:
            return wire.messages([wire.timestamps(1, _ns(t[a:b])), wire.const(b - a, middle), (raw[a:b], None)])

        return _Blocks(len(t), make, block=512)

    out = [Stream("/scan", "LaserScan", times, maker(laser_frame_of(scene.reference)))]
    for name in scene.solutions:
        if name != scene.reference:
            out.append(Stream(f"/{name}/scan", "LaserScan", times, maker(laser_frame_of(name))))
    return out


def _solution_streams(scene: Scene, name: str) -> list[Stream]:

    tr = scene.trajectories[name]
    t, poses = tr.t, tr.poses
    odo_times = log_times(t)
    frames = wire.string_field(2, WORLD) + wire.string_field(3, frame_of(name))

    def odometry(a: int, b: int) -> list[bytes]:
        # Odometry: timestamp 1, frame_id 2, body_frame_id 3, pose 4
        p = poses[a:b]
        pose = wire.message_fields(4, [wire.turned_fields(1, 2, p[:, 0], p[:, 1], p[:, 2])])
        return wire.messages([wire.timestamps(1, _ns(t[a:b])), wire.const(b - a, frames), pose])

    # the path at the ticks where the clock passes a multiple of PATH_PERIOD (and at the last tick), holding
    # the kept poses whose stamps (running maximum, file order) are not after the tick
    ticks = scene.ticks[_within(tr, scene.ticks)]
    tick_log = log_times(scene.ticks)[_within(tr, scene.ticks)]
    if ticks.size:
        bucket = np.floor((ticks - ticks[0]) / PATH_PERIOD)
        sel = np.flatnonzero(np.concatenate([[True], np.diff(bucket) > 0]))
        if sel[-1] != ticks.size - 1:
            sel = np.append(sel, ticks.size - 1)
    else:
        sel = np.zeros(0, dtype=np.int64)
    keep = path_indices(poses)
    run_max = np.maximum.accumulate(t)
    # PosesInFrame: timestamp 1, frame_id 2, poses 3 (repeated); each kept pose encoded once, every path
    # message shares them
    kept = [wire.message_field(3, wire.planar_pose(*p)) for p in poses[keep].tolist()]
    world = wire.string_field(2, WORLD)

    shown: list[Any] = [-1, b""]  # the thinned kept poses of the last message: the next often has the same

    def path(k: int) -> bytes:
        tk = float(ticks[sel[k]])
        n = int(np.searchsorted(run_max, tk + 1e-9, side="right"))  # poses [0, n) are not after the tick
        m = int(np.searchsorted(keep, n))  # the kept poses among them: a prefix of the kept ones
        if shown[0] != m:
            shown[0], shown[1] = m, b"".join([kept[i] for i in thinned_path(m)])
        parts = [wire.message_field(1, wire.timestamp(ns(tk))), world, shown[1]]
        if n and (m == 0 or keep[m - 1] != n - 1):
            parts.append(wire.message_field(3, wire.planar_pose(*poses[n - 1].tolist())))
        return b"".join(parts)

    out = [
        Stream(f"/{name}/odometry", "Odometry", odo_times, _Blocks(len(t), odometry)),
        Stream(f"/{name}/path", "PosesInFrame", tick_log[sel], path),
    ]
    err = scene.errors.get(name)
    if err is not None:
        et = np.asarray(err["t"], float)

        def col(key: str) -> np.ndarray:
            return np.asarray(err[key], float) if key in err else np.full(et.shape, np.nan)

        cols = {
            "along_track_m": col("err_long_m"),
            "cross_track_m": col("err_lat_m"),
            "heading_deg": col("err_heading_deg"),
            "position_m": col("err_pos_m"),
            "x_m": col("err_x_m"),
            "y_m": col("err_y_m"),
        }

        keys = [f', "{key}": ' for key in cols]
        values = np.column_stack(list(cols.values()))
        # a message with every value: one format; %r writes a float as json.dumps does (its repr)
        whole = '{"timestamp": {"sec": %d, "nsec": %d}' + "".join(key + "%r" for key in keys) + "}"

        def errors(a: int, b: int) -> list[bytes]:
            # each value as json.dumps writes it (its separator, the float's repr); JSON has no NaN: a missing
            # value is left out
            v = values[a:b]
            sec, nsec = np.divmod(_ns(et[a:b]), 1_000_000_000)
            ok = np.isfinite(v)
            rows = zip(sec.tolist(), nsec.tolist(), v.tolist())
            if ok.all():
                lines = [whole % (s, n, *xs) for s, n, xs in rows]
            else:
                lines = [
                    f'{{"timestamp": {{"sec": {s}, "nsec": {n}}}'
                    + "".join(key + repr(x) for key, x, good in zip(keys, xs, oks) if good)
                    + "}"
                    for (s, n, xs), oks in zip(rows, ok.tolist())
                ]
            return "\n".join(lines).encode().split(b"\n")  # one encoding for the block (no newline in a line)

        out.append(Stream(f"/{name}/error", "json", log_times(et), _Blocks(len(et), errors), schema=ERROR_SCHEMA))
    return out


def _map_streams(scene: Scene) -> list[Stream]:

    if scene.scans is None:
        return []
    t0 = int(log_times(scene.ticks)[0])
    f32 = PackedElementFieldNumericType.Float32
    fields = [PackedElementField(name=n, offset=4 * i, type=f32) for i, n in enumerate(("x", "y", "z", "hits"))]
    out = []
    returns = ScanReturns(scene.scans)
    for name in scene.solutions:
        pts = map_points(scene, name, returns=returns)
        if pts.shape[0] == 0:
            continue

        def build(k: int, pts: np.ndarray = pts) -> bytes:
            data = np.column_stack([pts[:, 0], pts[:, 1], np.zeros(len(pts)), pts[:, 2]]).astype("<f4").tobytes()
            return PointCloud(
                timestamp=_stamp(t0),
                frame_id=WORLD,
                pose=_pose(0.0, 0.0, 0.0),
                point_stride=16,
                fields=fields,
                data=data,
            ).encode()

        out.append(Stream(map_topic(name), "PointCloud", np.array([t0], dtype=np.int64), build))
    return out


def _marks(
    items: list[dict[str, Any]],
    topic: str,
    label: Callable[[dict], str],
    colour: Callable[[dict], tuple[float, float, float]],
    level: Callable[[dict], Any],
    line: Callable[[dict], str],
    name: str,
) -> list[Stream]:
    """A SceneUpdate stream (an entity at each item's place, alive for its window) and a Log stream."""

    if not items:
        return []
    starts = np.array([float(i["t_start"]) for i in items])
    times = log_times(starts)
    placed = [k for k, i in enumerate(items) if i.get("x") is not None and i.get("y") is not None]

    def entity(k: int) -> bytes:
        it = items[placed[k]]
        t_ns = ns(it["t_start"])
        life = max(float(it["t_end"]) - float(it["t_start"]), MIN_VISIBLE)
        x, y = float(it["x"]), float(it["y"])
        rgb = colour(it)
        meta = [KeyValuePair(key=key, value=str(it[key])) for key in ("id", "t_start", "t_end") if key in it]
        return SceneUpdate(
            entities=[
                SceneEntity(
                    timestamp=_stamp(t_ns),
                    frame_id=WORLD,
                    id=str(it.get("id", placed[k])),
                    lifetime=Duration.from_secs(life),
                    frame_locked=False,
                    metadata=meta,
                    cylinders=[
                        CylinderPrimitive(
                            pose=_pose(x, y, 0.0, 0.05),
                            size=Vector3(x=0.8, y=0.8, z=0.1),
                            bottom_scale=1.0,
                            top_scale=1.0,
                            color=_colour(rgb, 0.55),
                        )
                    ],
                    texts=[
                        TextPrimitive(
                            pose=_pose(x, y, 0.0, 0.6),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=_colour(rgb, 1.0),
                            text=label(it),
                        )
                    ],
                )
            ]
        ).encode()

    def log(k: int) -> bytes:
        it = items[k]
        return Log(timestamp=_stamp(ns(it["t_start"])), level=level(it), message=line(it), name=name).encode()

    out = [Stream(f"{topic}/log", "Log", times, log)]
    if placed:
        out.insert(0, Stream(topic, "SceneUpdate", times[placed], entity))
    return out


def severity_level(severity: float) -> Any:
    """Log level of an incident, by its level (:func:`navscope.singularity.records.level_of`): Info for low,
    Warning for medium, Error for high."""
    return {"low": LogLevel.Info, "medium": LogLevel.Warning, "high": LogLevel.Error}[level_of(severity)]


def _incident_streams(scene: Scene) -> list[Stream]:
    def label(i: dict) -> str:
        return f"{i['id']} {i['cause']} (severity {i['severity']:.1f})\n{', '.join(i['solutions']) or '-'}"

    def line(i: dict) -> str:
        at = f" at ({i['x']:.2f}, {i['y']:.2f}) m" if i.get("x") is not None and i.get("y") is not None else ""
        return (
            f"{i['id']} {i['cause']}, severity {i['severity']:.2f}, {', '.join(i['solutions']) or '-'}: "
            f"{i['t_start']:.3f}-{i['t_end']:.3f} s{at}"
        )

    marks = [  # each incident as a mark: its window, place and what the label and the log line say
        {
            "id": i.id,
            "t_start": i.t_start_s,
            "t_end": i.t_end_s,
            "x": i.x_m,
            "y": i.y_m,
            "cause": i.cause,
            "severity": i.severity,
            "solutions": i.solutions,
        }
        for i in scene.incidents
    ]
    return _marks(
        marks,
        "/incidents",
        label,
        lambda i: CAUSE_COLOURS.get(i["cause"], CAUSE_COLOURS["unexplained"]),
        lambda i: severity_level(i["severity"]),
        line,
        "navscope.incident",
    )


def _event_streams(scene: Scene) -> list[Stream]:

    items: list[dict[str, Any]] = []
    for k, e in enumerate(scene.events, start=1):
        ser = e.to_dict()  # the log line shows the serialised form: its field names carry the units
        unit = ser["magnitude_unit"]
        d: dict[str, Any] = {
            "id": f"E{k:03d}",
            "kind": e.kind,
            "t_start": float(e.t_start),
            "t_end": float(e.t_end),
            "magnitude": float(ser["magnitude"]),
            "unit": "" if unit in ("1", "unspecified") else f" {unit}",
            "detail": ser["detail"],
            "x": float(e.pose[0]),
            "y": float(e.pose[1]),
        }
        items.append(d)
    items.sort(key=lambda d: d["t_start"])

    def line(d: dict) -> str:
        extra = ", ".join(f"{k}={v}" for k, v in d["detail"].items()) if isinstance(d["detail"], dict) else ""
        return (
            f"{d['id']} {d['kind']}: {d['t_start']:.3f}-{d['t_end']:.3f} s, magnitude {d['magnitude']:.3g}{d['unit']}"
            + (f" ({extra})" if extra else "")
        )

    return _marks(
        items,
        "/events",
        lambda d: f"{d['id']} {d['kind']}",
        lambda d: EVENT_COLOURS.get(d["kind"], (0.5, 0.5, 0.5)),
        lambda d: LogLevel.Info,
        line,
        "navscope.testbed",
    )


def streams(scene: Scene) -> list[Stream]:
    """Every topic of the run, in a fixed order (see the package's docstring); topics without a message are
    left out."""
    out = [_tf_stream(scene)]
    out += _scan_streams(scene)
    for name in scene.solutions:
        out += _solution_streams(scene, name)
    out += _map_streams(scene)
    out += _incident_streams(scene)
    out += _event_streams(scene)
    return [s for s in out if len(s.times)]


def merged_order(stream_list: list[Stream], start_ns: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The order in which the messages of all streams are written: by log time, ties in stream order, each
    stream's messages in their own order; from ``start_ns`` on. Returns the log times, stream indices and
    message indices, in that order (one sort of every message's key, not a merge message by message)."""
    times, order, ks = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for i, s in enumerate(stream_list):
        k0 = 0 if start_ns is None else int(np.searchsorted(s.times, start_ns, side="left"))
        n = len(s.times) - k0
        times.append(np.asarray(s.times[k0:], dtype=np.int64))
        order.append(np.full(n, i, dtype=np.int64))
        ks.append(np.arange(k0, k0 + n, dtype=np.int64))
    t, o, k = np.concatenate(times), np.concatenate(order), np.concatenate(ks)
    idx = np.lexsort((o, t))  # stable: equal keys keep the concatenation's order (k ascending)
    return t[idx], o[idx], k[idx]


#: messages of the write order turned into Python ints at a time
_ORDER_BLOCK = 65536


def in_order(stream_list: list[Stream], start_ns: int | None = None) -> Iterator[tuple[int, int, int]]:
    """(log time ns, stream index, message index) of every message in :func:`merged_order`, as Python ints a
    block at a time (an hour's million messages as one list each would take hundreds of MB)."""
    order = merged_order(stream_list, start_ns)
    for a in range(0, len(order[0]), _ORDER_BLOCK):
        yield from zip(*(x[a : a + _ORDER_BLOCK].tolist() for x in order))


def merged(stream_list: Iterable[Stream], start_ns: int | None = None) -> Iterator[Item]:
    """The messages of all streams by log time (ties in stream order), from ``start_ns`` on."""
    sl = list(stream_list)
    for t_ns, i, j in in_order(sl, start_ns):
        yield t_ns, i, sl[i].topic, partial(sl[i].build, j)


# ------------------------------------------------------------------------------------------ channels
def make_channels(stream_list: Iterable[Stream], context: Any = None) -> dict[str, Any]:
    """A Foxglove channel per stream, on ``context`` (the SDK's global context when None)."""
    import foxglove
    import foxglove.messages

    out: dict[str, Any] = {}
    for s in stream_list:
        if s.kind == "json":
            out[s.topic] = foxglove.Channel(s.topic, schema=s.schema, context=context)
        else:  # the SDK's own schema of the type, the messages encoded as the SDK encodes them
            schema = getattr(foxglove.messages, s.kind).get_schema()
            out[s.topic] = foxglove.Channel(s.topic, schema=schema, message_encoding="protobuf", context=context)
    return out


@dataclass
class ExportResult:
    """What ``export_foxglove`` wrote."""

    mcap: Path
    layout: Path
    counts: dict[str, int]  #: messages per topic
    schemas: dict[str, str]  #: message type (or JSON schema title) per topic
    t_range: tuple[float, float]  #: first and last stamp shown (s)


def export_foxglove(
    run_dir: str | Path, out: str | Path, progress: Progress | None = None, overwrite: bool = True
) -> ExportResult:
    """Write the run as one MCAP file of Foxglove messages (``out``) and its layout (``out`` with
    ``.layout.json`` in place of ``.mcap``). ``progress(stage, done, total)`` (:mod:`navscope.base.progress`) is
    called for the stage ``messages`` as they are written (0 of all at the start, ``done == total`` at the
    end)."""
    progress = checked_progress(progress, "export_foxglove")
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    scene = load_scene(run_dir)
    out = Path(out)
    if out.suffix.lower() != ".mcap":
        raise InputError(f"{out}: the Foxglove export is an .mcap file")
    if out.exists() and not overwrite:
        raise InputError(f"{out}: exists")
    if not out.parent.is_dir():
        raise InputError(f"{out}: no such folder {out.parent}")
    sts = streams(scene)
    total = int(sum(len(s.times) for s in sts))
    ctx = foxglove.Context()
    chans = make_channels(sts, context=ctx)
    if progress is not None:
        progress("messages", 0, total)
    # written under a temporary name next to ``out`` and renamed when complete: a kill, a full disk or an
    # error half way leaves an earlier export as it was (and no temporary)
    failed: list[str] = []
    try:
        with (
            atomic_path(out) as tmp,
            sdk_write_errors(failed),
            foxglove.open_mcap(
                tmp, allow_overwrite=True, context=ctx, writer_options=MCAPWriteOptions(compression_threads=0)
            ) as writer,
        ):
            writer.write_metadata("navscope", _metadata(scene))
            builds = [s.build for s in sts]
            # the SDK channel's own log of bytes (``Channel.log`` checks the type and encoding of every message)
            logs = [chans[s.topic].base.log for s in sts]
            order = merged_order(sts)
            for a in range(0, total, _PROGRESS_STEP):
                b = min(a + _PROGRESS_STEP, total)
                for t_ns, i, k in zip(*(x[a:b].tolist() for x in order)):
                    logs[i](builds[i](k), t_ns, None)
                if failed:  # the SDK's writer logs a failed write (a full disk) and goes on: stop here
                    raise _WriteFailed(failed[0])
                if progress is not None:
                    progress("messages", b, total)
    except OSError as exc:
        raise InputError(
            f"{out}: cannot write the export: {exc.strerror or exc}; check the folder and its free space"
        ) from None
    except (_WriteFailed, RuntimeError) as exc:  # the SDK's writer: a write that failed (a full disk)
        why = failed[0] if failed else str(exc)
        raise InputError(f"{out}: cannot write the export: {why}; check the folder and its free space") from None
    lp = write_layout(layout_path(out), scene, sts)
    return ExportResult(
        mcap=out,
        layout=lp,
        counts={s.topic: len(s.times) for s in sts},
        schemas={s.topic: (s.schema or {}).get("title", s.kind) if s.kind == "json" else s.kind for s in sts},
        t_range=scene.t_range,
    )


#: messages written between two progress reports (and two checks of the SDK's write errors)
_PROGRESS_STEP = 2000


class _WriteFailed(Exception):
    """A write of the SDK's MCAP writer failed (it logs the error rather than raising it)."""


def _metadata(scene: Scene) -> dict[str, str]:
    m = scene.meta
    out = {
        "run_dir": str(scene.run_dir.resolve()),
        "solutions": ",".join(scene.solutions),
        "reference": scene.reference,
        "incidents": str(len(scene.incidents)),
        "events": str(len(scene.events)),
    }
    for key in ("dataset", "dataset_format", "world_name", "seed", "created"):
        if m.get(key) is not None:
            out[key] = str(m[key])
    return out
