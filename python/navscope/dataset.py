"""The in-memory reference dataset every stage reads: streams, metadata and the testbed's event log.

Streams that a source lacks are ``None`` (absent), never zero-filled. Times are seconds (float64) on the
source's own clock; arrays keep acquisition (file) order, which is not always time order in real logs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from navscope.trajectory import Trajectory

__all__ = ["Scans", "PoseStream", "Wheels", "Imu", "Event", "Dataset"]


@dataclass
class Scans:
    """Planar laser scans with a fixed beam geometry.

    ``ranges`` (N, B) in metres as the sensor reported them; a value that is NaN, inf, ``<= range_min`` or
    ``>= range_max`` is invalid (no return) and never used. Beam ``j`` points at
    ``angle_min + j * angle_increment`` in the laser frame. ``intensities`` is optional (N, B).
    """

    t: np.ndarray
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    intensities: np.ndarray | None = None
    frame_id: str = "laser"

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.ranges = np.asarray(self.ranges, dtype=float)
        if self.ranges.ndim != 2 or self.ranges.shape[0] != self.t.shape[0]:
            raise ValueError(f"scans: ranges of shape {self.ranges.shape} do not match {self.t.shape[0]} stamps")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_beams(self) -> int:
        return int(self.ranges.shape[1])

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.n_beams)

    @property
    def fov(self) -> float:
        return float(self.angle_increment * (self.n_beams - 1))

    def valid_mask(self) -> np.ndarray:
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r > self.range_min) & (r < self.range_max)

    def points(self, k: int) -> np.ndarray:
        """Scan ``k`` as (B, 2) points in the laser frame, in scan order; invalid beams are NaN rows."""
        r = self.ranges[k].copy()
        with np.errstate(invalid="ignore"):
            bad = ~(np.isfinite(r) & (r > self.range_min) & (r < self.range_max))
        r[bad] = np.nan
        a = self.angles
        return np.column_stack([r * np.cos(a), r * np.sin(a)])


@dataclass
class PoseStream:
    """Timed planar poses (encoder odometry, INS, ground truth), with optional extras.

    ``extra`` holds further per-sample columns where a source has them, e.g. ``z``, ``roll``, ``pitch``,
    ``vx``, ``vy``, ``wz`` (each an (N,) array).
    """

    t: np.ndarray
    poses: np.ndarray
    frame_id: str = "odom"
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.poses = np.asarray(self.poses, dtype=float).reshape(-1, 3)
        if self.poses.shape[0] != self.t.shape[0]:
            raise ValueError(f"pose stream: {self.t.shape[0]} stamps but {self.poses.shape[0]} poses")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def trajectory(self, name: str = "") -> Trajectory:
        return Trajectory(self.t, self.poses, name=name)


@dataclass
class Wheels:
    """Wheel encoder positions in radians (N, W), one column per joint in ``names``."""

    t: np.ndarray
    position: np.ndarray
    names: list[str]
    velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.position = np.asarray(self.position, dtype=float).reshape(self.t.shape[0], -1)

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class Imu:
    """Gyro (rad/s) and accelerometer (m/s^2) in the body frame, (N, 3) each."""

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.gyro = np.asarray(self.gyro, dtype=float).reshape(-1, 3)
        self.accel = np.asarray(self.accel, dtype=float).reshape(-1, 3)

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class Event:
    """Something that happened in a trial, from the testbed's physics or fault schedule.

    ``kind`` is one of: ``contact`` (robot body against a wall or obstacle), ``slip``, ``bump``, ``tilt``
    (pitch or roll above a threshold), ``laser_fault`` (with ``detail['fault']``, e.g. ``dropout``),
    ``mover_in_view``, ``blocked`` ... ``pose`` is the ground-truth (x, y, theta) at ``t_start``.
    """

    kind: str
    t_start: float
    t_end: float
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    magnitude: float = 0.0
    detail: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["pose"] = [float(v) for v in self.pose]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Event:
        return cls(
            kind=str(d["kind"]),
            t_start=float(d["t_start"]),
            t_end=float(d["t_end"]),
            pose=tuple(float(v) for v in d.get("pose", (0.0, 0.0, 0.0))),  # type: ignore[arg-type]
            magnitude=float(d.get("magnitude", 0.0)),
            detail=dict(d.get("detail", {})),
        )


@dataclass
class Dataset:
    """A reference dataset: the streams a source has, and what is known about how it was made.

    ``meta`` keys used across navscope (all optional):
      ``source`` (path or ``"sim"``), ``format``, ``world`` (world file text), ``world_name``, ``seed``,
      ``version``, ``models`` (dict: ``robot``, ``laser`` with ``mount`` = [x, y, yaw] of the laser in the
      body frame, ``encoders``, ``imu``, ``ins``), ``provenance``, ``warnings`` (list of str), ``quirks``
      (dict of counts, e.g. ``backward_stamps``).
    """

    scans: Scans | None = None
    odom: PoseStream | None = None
    wheels: Wheels | None = None
    imu: Imu | None = None
    ins: PoseStream | None = None
    ground_truth: PoseStream | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)

    STREAMS = ("scans", "odom", "wheels", "imu", "ins", "ground_truth")

    def streams(self) -> dict[str, Any]:
        """The streams present, by name."""
        return {n: getattr(self, n) for n in self.STREAMS if getattr(self, n) is not None}

    @property
    def laser_mount(self) -> tuple[float, float, float]:
        """Pose of the laser in the robot body frame (identity when unknown)."""
        m = self.meta.get("models", {}).get("laser", {}).get("mount")
        if m is None:
            return (0.0, 0.0, 0.0)
        return (float(m[0]), float(m[1]), float(m[2]))

    def duration(self) -> float:
        ts = [s.t for s in self.streams().values() if len(s.t)]
        if not ts:
            return 0.0
        return float(max(t.max() for t in ts) - min(t.min() for t in ts))
