"""A small ray-cast dataset without the physics testbed: a polygon room, a known path, drifting odometry.

It exists so that the navigation solutions, their plug-ins and the figures can be tried (and tested) in a
second, with a ground truth that is exact by construction. The laser is ray-cast in numpy against the room's
walls; the encoder odometry integrates the true motion with a scale error on distance and on rotation (the
systematic errors of dead reckoning); the INS does the same with other biases.
"""

from __future__ import annotations

import numpy as np
import yaml

from navscope.dataset import Dataset, PoseStream, Scans
from navscope.trajectory import Trajectory, compose, inverse, relative, wrap_angle

__all__ = ["ROOM_WALLS", "raycast", "room_dataset"]

# An L-shaped room with a pillar and a notch, so that every scan sees walls in two directions (no degenerate
# geometry) and the room has no symmetry that would let a matcher lock onto the wrong pose.
ROOM_WALLS: list[list[list[float]]] = [
    [
        [0.0, 0.0],
        [9.0, 0.0],
        [9.0, 4.8],
        [7.8, 4.8],
        [7.8, 5.4],
        [9.0, 5.4],
        [9.0, 7.0],
        [3.5, 7.0],
        [3.5, 5.5],
        [0.0, 5.5],
        [0.0, 0.0],
    ],
    [[4.2, 2.6], [5.0, 2.6], [5.0, 3.3], [4.2, 3.3], [4.2, 2.6]],  # a pillar
    [[0.5, 4.4], [1.1, 5.0]],  # a board at an angle
]


def _segments(walls) -> np.ndarray:
    segs = []
    for line in walls:
        p = np.asarray(line, dtype=float)
        for a, b in zip(p[:-1], p[1:]):
            segs.append([a[0], a[1], b[0], b[1]])
    return np.asarray(segs, dtype=float)


def raycast(origins: np.ndarray, headings: np.ndarray, angles: np.ndarray, walls, range_max: float) -> np.ndarray:
    """Ranges (N, B) from laser poses ``origins`` (N, 2), ``headings`` (N,) along beam ``angles`` (B,).

    A beam that hits no wall within ``range_max`` returns ``range_max`` (no return), as a real laser does.
    """
    seg = _segments(walls)
    a = seg[:, :2]  # (S, 2)
    e = seg[:, 2:] - a  # (S, 2)
    phi = headings[:, None] + angles[None, :]  # (N, B)
    d = np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # (N, B, 2)
    o = origins[:, None, None, :]  # (N, 1, 1, 2)
    dd = d[:, :, None, :]  # (N, B, 1, 2)
    # o + t d = a + u e  ->  t d - u e = a - o
    denom = dd[..., 0] * (-e[None, None, :, 1]) - dd[..., 1] * (-e[None, None, :, 0])
    w = a[None, None] - o  # (N, 1, S, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * (-e[None, None, :, 1]) - w[..., 1] * (-e[None, None, :, 0])) / denom
        u = (dd[..., 0] * w[..., 1] - dd[..., 1] * w[..., 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 1e-6) & (u >= 0.0) & (u <= 1.0)
    t = np.where(hit, t, np.inf)
    r = t.min(axis=-1)
    return np.where(np.isfinite(r) & (r < range_max), r, range_max)


def _true_path(t: np.ndarray, speed: float) -> np.ndarray:
    """A smooth loop through the room (an ellipse around the pillar, travelled at about ``speed``)."""
    cx, cy, ax, ay = 4.6, 2.95, 3.2, 1.75
    circumference = np.pi * (3 * (ax + ay) - np.sqrt((3 * ax + ay) * (ax + 3 * ay)))
    w = 2 * np.pi * speed / circumference
    s = w * t
    x = cx + ax * np.cos(s - np.pi / 2)
    y = cy + ay * np.sin(s - np.pi / 2)
    dx = -ax * np.sin(s - np.pi / 2)
    dy = ay * np.cos(s - np.pi / 2)
    return np.column_stack([x, y, np.arctan2(dy, dx)])


def _drifting(truth: np.ndarray, scale_pos: float, scale_rot: float, noise: float, rng) -> np.ndarray:
    inc = relative(truth[:-1], truth[1:])
    inc[:, :2] *= scale_pos
    inc[:, 2] = inc[:, 2] * scale_rot + rng.normal(0.0, noise, inc.shape[0])
    return Trajectory.from_increments(np.zeros(truth.shape[0]), inc, start=truth[0]).poses


def room_dataset(
    duration: float = 30.0,
    rate_laser: float = 10.0,
    speed: float = 0.4,
    seed: int = 0,
    laser_mount=(0.12, -0.03, 0.05),
    odom_scale=(1.03, 1.06),
    ins_scale=(0.98, 0.97),
    range_noise: float = 0.003,
    beams: int = 181,
    t0: float = 100.0,
) -> Dataset:
    """A dataset of the robot driving a loop through :data:`ROOM_WALLS`.

    Ground truth, encoder odometry and INS run at 50 Hz; scans at ``rate_laser`` with 181 beams over 180
    degrees, 20 m range, 1 cm quantisation and ``range_noise`` of Gaussian noise. ``odom_scale`` and
    ``ins_scale`` are (distance, rotation) scale factors of the dead-reckoning increments: the systematic
    errors that a scan matcher must not share. The laser sits at ``laser_mount`` in the body frame.
    """
    rng = np.random.default_rng(seed)
    t_fast = t0 + np.arange(0.0, duration + 1e-9, 0.02)
    truth = _true_path(t_fast - t0, speed)
    t_scan = t0 + 0.004 + np.arange(0.0, duration - 0.01, 1.0 / rate_laser)
    truth_scan = _true_path(t_scan - t0, speed)
    mount = np.asarray(laser_mount, dtype=float)
    laser = compose(truth_scan, mount)
    angles = np.linspace(-np.pi / 2, np.pi / 2, beams)
    rmax = 20.0
    ranges = raycast(laser[:, :2], laser[:, 2], angles, ROOM_WALLS, rmax)
    ok = ranges < rmax
    ranges[ok] = np.round(ranges[ok] + rng.normal(0.0, range_noise, int(ok.sum())), 2)
    scans = Scans(
        t_scan,
        ranges,
        angle_min=float(angles[0]),
        angle_increment=float(angles[1] - angles[0]),
        range_min=0.02,
        range_max=rmax,
    )
    odom = _drifting(truth, odom_scale[0], odom_scale[1], 2e-4, rng)
    odom = compose(inverse(odom[0]), odom)  # the robot reports odometry from its own origin
    ins = _drifting(truth, ins_scale[0], ins_scale[1], 1e-4, rng)
    world = {
        "name": "synthetic-room",
        "walls": ROOM_WALLS,
        "route": {"start": [float(v) for v in truth[0]], "speed": speed},
    }
    meta = {
        "source": "synthetic",
        "format": "synthetic",
        "world": yaml.safe_dump(world, sort_keys=False),
        "world_name": "synthetic-room",
        "seed": int(seed),
        "models": {"laser": {"mount": [float(v) for v in mount], "beams": beams, "range_max": rmax}},
    }
    return Dataset(
        scans=scans,
        odom=PoseStream(t_fast, odom, frame_id="odom"),
        ins=PoseStream(t_fast, ins, frame_id="map"),
        ground_truth=PoseStream(t_fast, np.column_stack([truth[:, :2], wrap_angle(truth[:, 2])]), frame_id="world"),
        meta=meta,
    )
