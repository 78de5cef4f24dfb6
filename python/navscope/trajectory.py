"""SE(2) poses and timed trajectories, with TUM and KITTI text formats.

A pose is ``(x, y, theta)``: the robot's frame expressed in the world frame. ``compose(a, b)`` is ``a * b`` (``b``
expressed in ``a``'s frame, mapped to the world); ``relative(a, b) = inverse(a) * b`` is ``b`` seen from ``a``.
All functions broadcast over leading dimensions: arrays of shape ``(..., 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navscope.base.atomic import atomic_path

__all__ = [
    "Trajectory",
    "poses_at",
    "compose",
    "inverse",
    "relative",
    "wrap_angle",
    "read_tum",
    "write_tum",
    "read_kitti",
    "write_kitti",
    "TrajectoryFormatError",
]


class TrajectoryFormatError(ValueError):
    """A trajectory file could not be read; the message names the file, the line and what is wrong."""


def wrap_angle(a):
    """Wrap angles to [-pi, pi)."""
    a = np.asarray(a, dtype=float)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def compose(a, b):
    """``a * b`` for SE(2) poses (broadcasting over leading dimensions)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    th = wrap_angle(a[..., 2] + b[..., 2])
    return np.stack([x, y, th], axis=-1)


def inverse(a):
    """SE(2) inverse."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def relative(a, b):
    """``inverse(a) * b``: pose ``b`` expressed in the frame of pose ``a``."""
    return compose(inverse(a), b)


def transform_points(pose, xy):
    """Map points ``xy`` (N, 2) from the frame of ``pose`` into the world."""
    pose = np.asarray(pose, dtype=float)
    xy = np.asarray(xy, dtype=float)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    out = np.empty_like(xy)
    out[:, 0] = pose[0] + c * xy[:, 0] - s * xy[:, 1]
    out[:, 1] = pose[1] + s * xy[:, 0] + c * xy[:, 1]
    return out


@dataclass
class Trajectory:
    """Timed SE(2) poses: ``t`` (N,) seconds and ``poses`` (N, 3) as (x, y, theta) in the world frame.

    ``valid`` (N,) marks samples where the estimate exists (a failed match may leave a gap); by default all.
    """

    t: np.ndarray
    poses: np.ndarray
    valid: np.ndarray = None  # type: ignore[assignment]  # None at construction: every sample valid
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        self.poses = np.asarray(self.poses, dtype=float).reshape(-1, 3)
        if self.t.shape[0] != self.poses.shape[0]:
            raise ValueError(f"trajectory {self.name!r}: {self.t.shape[0]} stamps but {self.poses.shape[0]} poses")
        if self.valid is None:
            self.valid = np.ones(self.t.shape[0], dtype=bool)
        else:
            self.valid = np.asarray(self.valid, dtype=bool).reshape(-1)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def xy(self) -> np.ndarray:
        return self.poses[:, :2]

    @property
    def theta(self) -> np.ndarray:
        return self.poses[:, 2]

    def path_length(self) -> np.ndarray:
        """Cumulative distance travelled (N,), starting at 0."""
        d = np.linalg.norm(np.diff(self.xy, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(d)])

    def increments(self) -> np.ndarray:
        """Relative motion between consecutive poses, in the earlier pose's frame (N-1, 3)."""
        return relative(self.poses[:-1], self.poses[1:])

    def interpolate(self, t) -> np.ndarray:
        """Poses at times ``t`` by linear interpolation of position and of the unwrapped heading.

        Times outside the trajectory's span are clamped to its ends. Requires increasing stamps.
        """
        t = np.asarray(t, dtype=float)
        th = np.unwrap(self.poses[:, 2])
        x = np.interp(t, self.t, self.poses[:, 0])
        y = np.interp(t, self.t, self.poses[:, 1])
        a = np.interp(t, self.t, th)
        return np.stack([x, y, wrap_angle(a)], axis=-1)

    def transformed(self, pose) -> Trajectory:
        """The trajectory with every pose left-multiplied by ``pose`` (a change of world frame)."""
        return Trajectory(
            self.t.copy(),
            compose(np.asarray(pose, dtype=float), self.poses),
            self.valid.copy(),
            self.name,
            dict(self.meta),
        )

    @classmethod
    def from_increments(cls, t, increments, start=(0.0, 0.0, 0.0), name: str = "") -> Trajectory:
        """Chain relative motions (N-1, 3) from ``start`` into a trajectory of N poses (vectorised: the headings
        by a cumulative sum, each increment turned into the world by the heading before it)."""
        inc = np.asarray(increments, dtype=float).reshape(-1, 3)
        x0, y0, th0 = (float(v) for v in start)
        th = th0 + np.concatenate([[0.0], np.cumsum(inc[:, 2])])
        c, s = np.cos(th[:-1]), np.sin(th[:-1])
        poses = np.empty((inc.shape[0] + 1, 3))
        poses[:, 0] = x0 + np.concatenate([[0.0], np.cumsum(c * inc[:, 0] - s * inc[:, 1])])
        poses[:, 1] = y0 + np.concatenate([[0.0], np.cumsum(s * inc[:, 0] + c * inc[:, 1])])
        poses[:, 2] = wrap_angle(th)
        return cls(t, poses, name=name)


def poses_at_stamps(tr: Trajectory, stamps, tol: float = 1e-3) -> np.ndarray:
    """The poses of ``tr`` (in file order: a real log's stamps may step back) at ``stamps``: the first pose in
    file order at the nearest stamp within ``tol`` s, else interpolated over the time-sorted distinct stamps."""
    stamps = np.asarray(stamps, dtype=float).reshape(-1)
    order = np.argsort(tr.t, kind="stable")
    st = tr.t[order]
    keep = np.concatenate([[True], np.diff(st) > 0]) if st.size else np.zeros(0, bool)
    out = Trajectory(st[keep], tr.poses[order[keep]]).interpolate(stamps)
    if st.size > 1:
        j = np.clip(np.searchsorted(st, stamps), 1, st.size - 1)
        j = np.where(np.abs(st[j - 1] - stamps) <= np.abs(st[j] - stamps), j - 1, j)
        # the first of equal stamps in file order
        j = np.searchsorted(st, st[j], side="left")
        ok = np.abs(st[j] - stamps) <= tol
        out[ok] = tr.poses[order[j[ok]]]
    return out


def _yaw_to_quat(theta: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(theta, dtype=float)
    q = np.zeros(half.shape + (4,))
    q[..., 2] = np.sin(half)
    q[..., 3] = np.cos(half)
    return q  # qx qy qz qw


def _quat_to_yaw(qx, qy, qz, qw) -> np.ndarray:
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def write_tum(traj: Trajectory, path: str | Path, only_valid: bool = True) -> None:
    """Write ``t x y z qx qy qz qw`` lines (z = 0), the format evo and the TUM tools read."""

    mask = traj.valid if only_valid else np.ones(len(traj), dtype=bool)
    q = _yaw_to_quat(traj.poses[mask, 2])
    data = np.column_stack([traj.t[mask], traj.poses[mask, 0], traj.poses[mask, 1], np.zeros(int(mask.sum())), q])
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        fh.write("# timestamp x y z qx qy qz qw\n")
        np.savetxt(fh, data, fmt="%.9f %.9f %.9f %.9f %.12f %.12f %.12f %.12f")


def _read_numeric_table(path: Path, ncols: int, what: str, lines: list[int] | None = None) -> np.ndarray:
    """The numbers of a whitespace (or comma) separated table; ``lines`` receives each row's line number."""
    rows = []
    if lines is None and path.is_file():
        # numpy's parser first, on the file itself (a few times faster, and in blocks: the text of a million
        # rows read whole peaked at 20 times the table's size); the rows below name what is wrong
        import warnings

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "empty input": the rows below say it
                a = np.loadtxt(path, comments="#", ndmin=2, dtype=float, encoding="utf-8")
        except (ValueError, UnicodeDecodeError):
            a = None
        if a is not None and a.size and a.shape[1] == ncols:
            return a
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise TrajectoryFormatError(f"{path}: not a text file ({exc})") from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.replace(",", " ").split()
        if len(parts) != ncols:
            raise TrajectoryFormatError(f"{path}:{lineno}: expected {ncols} numbers for {what}, found {len(parts)}")
        try:
            rows.append([float(p) for p in parts])
            if lines is not None:
                lines.append(lineno)
        except ValueError:
            raise TrajectoryFormatError(f"{path}:{lineno}: non-numeric field in {what} line: {s[:80]!r}") from None
    if not rows:
        raise TrajectoryFormatError(f"{path}: no {what} lines")
    return np.asarray(rows, dtype=float)


def read_tum(path: str | Path, name: str | None = None) -> Trajectory:
    """Read a TUM trajectory (``t x y z qx qy qz qw``); the heading is the yaw of the quaternion."""
    path = Path(path)
    a = _read_numeric_table(path, 8, "TUM")
    norm = np.sqrt((a[:, 4:8] ** 2).sum(axis=1))
    bad = np.flatnonzero(np.isfinite(norm) & (norm < 1e-6))
    if bad.size:  # a zero quaternion has no heading (atan2(0, 0) would read it as 0)
        lines: list[int] = []
        _read_numeric_table(path, 8, "TUM", lines)  # again, for the line numbers
        raise TrajectoryFormatError(
            f"{path}:{lines[int(bad[0])]}: qx qy qz qw are all zero (no orientation; {bad.size} such lines); "
            "write the pose's quaternion, or NaN for a pose that is unknown"
        )
    yaw = _quat_to_yaw(a[:, 4], a[:, 5], a[:, 6], a[:, 7])
    return Trajectory(a[:, 0], np.column_stack([a[:, 1], a[:, 2], yaw]), name=name or path.stem)


def write_kitti(traj: Trajectory, path: str | Path, times_path: str | Path | None = None) -> None:
    """Write KITTI 3x4 row-major pose matrices (planar: z = 0), and optionally a timestamps file."""

    c, s = np.cos(traj.theta), np.sin(traj.theta)
    z = np.zeros(len(traj))
    o = np.ones(len(traj))
    m = np.column_stack([c, -s, z, traj.poses[:, 0], s, c, z, traj.poses[:, 1], z, z, o, z])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, m, fmt="%.9e")
    if times_path is not None:
        with atomic_path(times_path) as tmp:
            np.savetxt(tmp, traj.t, fmt="%.9f")


def read_kitti(path: str | Path, times_path: str | Path | None = None, name: str | None = None) -> Trajectory:
    """Read KITTI 3x4 poses; the plane is x-y (z up). Without a timestamps file, t = frame index."""
    path = Path(path)
    m = _read_numeric_table(path, 12, "KITTI pose")
    yaw = np.arctan2(m[:, 4], m[:, 0])
    if times_path is not None:
        t = _read_numeric_table(Path(times_path), 1, "timestamp")[:, 0]
        if t.shape[0] != m.shape[0]:
            raise TrajectoryFormatError(f"{times_path}: {t.shape[0]} timestamps for {m.shape[0]} poses in {path}")
    else:
        t = np.arange(m.shape[0], dtype=float)
    return Trajectory(t, np.column_stack([m[:, 3], m[:, 7], yaw]), name=name or path.stem)


def poses_at(t_stream: np.ndarray, poses: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Poses of a stream at times ``t_query``.

    When the stream has one sample per query at the same stamps (a CARMEN log's odometry, which comes with
    each scan), its poses are used as they are, in file order; this keeps logs whose clock steps backwards
    usable. Otherwise by linear interpolation of position and unwrapped heading over the stream sorted by time
    (clamped at the ends).
    """
    t_stream = np.asarray(t_stream, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    if t_stream.shape == t_query.shape and np.allclose(t_stream, t_query, rtol=0.0, atol=1e-6):
        return np.asarray(poses, dtype=float).copy()
    order = np.argsort(t_stream, kind="stable")
    ts = t_stream[order]
    ps = np.asarray(poses, dtype=float)[order]
    keep = np.concatenate([[True], np.diff(ts) > 0])
    ts, ps = ts[keep], ps[keep]
    if ts.shape[0] == 1:
        return np.repeat(ps, t_query.shape[0], axis=0)
    return Trajectory(ts, ps).interpolate(t_query)
