"""The in-memory reference dataset every stage reads: streams, metadata and the testbed's event log.

Streams that a source lacks are ``None`` (absent), never zero-filled. Times are seconds (float64) on the
source's own clock; arrays keep acquisition (file) order, which is not always time order in real logs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navscope.trajectory import Trajectory

__all__ = ["Scans", "PoseStream", "Wheels", "Imu", "Event", "Dataset", "neighbour_incidence"]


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
    #: seconds from one beam to the next within a scan (a sweeping scanner; 0: not known, or all at once)
    time_increment: float = 0.0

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


def neighbour_incidence(angles: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """(N, B) incidence (rad; 0 head-on) of each beam on the line through its two neighbours' points, NaN where
    undefined (the first and last beam, a neighbour without a range). The one rule of "the surface a beam
    meets" that the calibration's dropout statistic and the simulator's dropout model share."""
    ang = np.asarray(angles, dtype=float)
    r = np.asarray(ranges, dtype=float)
    c, s = np.cos(ang), np.sin(ang)
    x, y = r * c, r * s
    tx = x[:, 2:] - x[:, :-2]
    ty = y[:, 2:] - y[:, :-2]
    with np.errstate(invalid="ignore", divide="ignore"):
        # beam direction . surface tangent = sin(incidence)
        sin_inc = np.abs(c[None, 1:-1] * tx + s[None, 1:-1] * ty) / np.hypot(tx, ty)
    inc = np.full(r.shape, np.nan)
    inc[:, 1:-1] = np.arcsin(np.clip(sin_inc, 0.0, 1.0))
    return inc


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


def _ident(v: Any) -> Any:
    return v


def _to_deg(v: Any) -> Any:
    return math.degrees(float(v))


def _to_rad(v: Any) -> Any:
    return math.radians(float(v))


def _pose_out(v: Any) -> dict[str, float]:
    return {"x_m": float(v[0]), "y_m": float(v[1]), "theta_deg": math.degrees(float(v[2]))}


def _pose_in(v: Any) -> Any:
    if isinstance(v, dict):
        return [float(v["x_m"]), float(v["y_m"]), math.radians(float(v["theta_deg"]))]
    raise TypeError(f"a pose must be {{x_m, y_m, theta_deg}}, not {type(v).__name__}")


def _axis_out(v: Any) -> Any:
    return v if isinstance(v, str) else math.degrees(float(v))


# The serialised form of each kind's magnitude: (unit as written, in-memory -> written, written -> in-memory,
# the in-memory ``detail["unit"]`` the simulator sets for the kind, or None when it sets none).
_MAGNITUDE: dict[str, tuple[str, Any, Any, str | None]] = {
    "contact": ("N", _ident, _ident, "N"),
    "slip": ("m/s", _ident, _ident, "m/s"),
    "bump": ("m", _ident, _ident, "m"),
    "tilt": ("deg", _to_deg, _to_rad, "rad"),
    "mover_in_view": ("beams", _ident, _ident, "beams"),
    "odom_stall": ("samples", _ident, _ident, "samples"),
    "degenerate_view": ("1", _ident, _ident, None),
}
# a laser fault's magnitude is its schedule's: a range sigma for ``noise``, the fraction of beams lost for
# ``partial``, a plain 1 for ``dropout`` and ``freeze``
_FAULT_MAGNITUDE_UNIT = {"noise": "m", "partial": "fraction of beams"}

# Detail keys that carry a unit, per kind: in-memory key -> (written key, in-memory -> written, back).
_DETAIL: dict[str, dict[str, tuple[str, Any, Any]]] = {
    "contact": {"mean_force": ("mean_force_N", _ident, _ident)},
    "slip": {"mean_slip": ("mean_slip_m_per_s", _ident, _ident), "distance": ("distance_m", _ident, _ident)},
    "bump": {"peak_pitch": ("peak_pitch_deg", _to_deg, _to_rad), "peak_roll": ("peak_roll_deg", _to_deg, _to_rad)},
    "tilt": {
        "roll": ("roll_deg", _to_deg, _to_rad),
        "pitch": ("pitch_deg", _to_deg, _to_rad),
        "threshold": ("threshold_deg", _to_deg, _to_rad),
    },
    "mover_in_view": {"min_range": ("min_range_m", _ident, _ident)},
    "odom_stall": {"latency": ("latency_s", _ident, _ident), "released": ("released", _pose_out, _pose_in)},
}


def _magnitude_unit(kind: str, detail: dict[str, Any]) -> str:
    if kind == "laser_fault":
        return _FAULT_MAGNITUDE_UNIT.get(str(detail.get("fault", "")), "1")
    if kind in _MAGNITUDE:
        return _MAGNITUDE[kind][0]
    return str(detail.get("unit", "unspecified"))


@dataclass
class Event:
    """Something that happened in a trial, from the testbed's physics or fault schedule.

    ``kind`` is one of: ``contact`` (robot body against a wall or obstacle), ``slip``, ``bump``, ``tilt``
    (pitch or roll above a threshold), ``laser_fault`` (with ``detail['fault']``, e.g. ``dropout``),
    ``mover_in_view``, ``degenerate_view``, ``odom_stall`` ... ``pose`` is the ground-truth (x, y, theta) at
    ``t_start``. In memory, times are seconds, lengths metres and angles radians (``pose[2]``, a tilt's
    ``magnitude``, its ``detail`` ``roll``/``pitch``/``threshold``, a bump's ``peak_pitch``/``peak_roll``, a
    degenerate view's numeric ``axis``); ``detail['unit']`` names the unit of ``magnitude`` where the
    simulator sets one.

    The serialised form (:meth:`to_dict`, in ``run.json["events"]`` and the dataset containers) names its
    units: ``t_start_s``, ``t_end_s``, ``pose`` ``{x_m, y_m, theta_deg}``, ``magnitude`` with
    ``magnitude_unit`` (``N`` contact force, ``m/s`` slip speed, ``m`` bump height, ``deg`` tilt, ``beams``
    mover, ``samples`` odometry stall, ``1`` degenerate view (1 - condition); a laser fault's is ``m`` for
    ``noise``, ``fraction of beams`` for ``partial``, ``1`` otherwise), and the detail keys with a unit carry
    it (``mean_force_N``, ``mean_slip_m_per_s``, ``distance_m``, ``peak_pitch_deg``, ``peak_roll_deg``,
    ``roll_deg``, ``pitch_deg``, ``threshold_deg``, ``min_range_m``, ``latency_s``, ``released``
    ``{x_m, y_m, theta_deg}``, a degenerate view's numeric axis as ``axis_deg``); the in-memory
    ``detail['unit']`` is not written (``magnitude_unit`` says it). :meth:`from_dict` reads that form and
    the older one (``t_start``, ``pose`` ``[x, y, theta]`` in rad, detail angles in rad) that dataset files
    written before still hold.
    """

    kind: str
    t_start: float
    t_end: float
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    magnitude: float = 0.0
    detail: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The serialised form, every field naming its unit (see the class docstring)."""
        kind = str(self.kind)
        mag_spec = _MAGNITUDE.get(kind)
        keys = _DETAIL.get(kind, {})
        detail: dict[str, Any] = {}
        for k, v in self.detail.items():
            if k == "unit" and mag_spec is not None and mag_spec[3] is not None and v == mag_spec[3]:
                continue  # said by magnitude_unit
            if k in keys:
                name, out, _ = keys[k]
                detail[name] = out(v)
            elif kind == "degenerate_view" and k == "axis" and not isinstance(v, str):
                detail["axis_deg"] = _axis_out(v)
            else:
                detail[k] = v
        return {
            "kind": kind,
            "t_start_s": float(self.t_start),
            "t_end_s": float(self.t_end),
            "pose": _pose_out(self.pose),
            "magnitude": float(mag_spec[1](self.magnitude) if mag_spec else self.magnitude),
            "magnitude_unit": _magnitude_unit(kind, self.detail),
            "detail": detail,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Event:
        """An event from its serialised form, or from the older form without units in the names (the dataset
        files written before keep it); raises KeyError/TypeError/ValueError on a malformed record (times that
        are not finite, an end before the start)."""
        return cls._from_dict(d)._checked()

    def _checked(self) -> Event:
        if not (math.isfinite(self.t_start) and math.isfinite(self.t_end)):
            raise ValueError(f"event {self.kind!r}: times must be finite (t_start {self.t_start}, t_end {self.t_end})")
        if self.t_end < self.t_start:
            raise ValueError(f"event {self.kind!r}: ends at {self.t_end:g} s, before it starts ({self.t_start:g} s)")
        return self

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> Event:
        if "t_start_s" not in d and "t_start" in d:
            return cls(
                kind=str(d["kind"]),
                t_start=float(d["t_start"]),
                t_end=float(d["t_end"]),
                pose=tuple(float(v) for v in d.get("pose", (0.0, 0.0, 0.0))),  # type: ignore[arg-type]
                magnitude=float(d.get("magnitude", 0.0)),
                detail=dict(d.get("detail", {})),
            )
        kind = str(d["kind"])
        mag_spec = _MAGNITUDE.get(kind)
        back = {name: (k, inv) for k, (name, _, inv) in _DETAIL.get(kind, {}).items()}
        detail: dict[str, Any] = {}
        for k, v in dict(d.get("detail", {})).items():
            if k in back:
                name, inv = back[k]
                detail[name] = inv(v)
            elif kind == "degenerate_view" and k == "axis_deg":
                detail["axis"] = _to_rad(v)
            else:
                detail[k] = v
        if mag_spec is not None and mag_spec[3] is not None:
            detail["unit"] = mag_spec[3]
        pose = d.get("pose")
        return cls(
            kind=kind,
            t_start=float(d["t_start_s"]),
            t_end=float(d["t_end_s"]),
            pose=tuple(_pose_in(pose)) if pose is not None else (0.0, 0.0, 0.0),
            magnitude=float(mag_spec[2](d.get("magnitude", 0.0)) if mag_spec else d.get("magnitude", 0.0)),
            detail=detail,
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
