"""A synthetic dataset with every stream, metadata and events, for round-trip tests and I/O benchmarks.

It is not a simulation (``navscope.sim`` is): values are random but of realistic shape, so that every field of
every message is exercised, including invalid ranges (NaN, inf), pose extras and an event log.
"""

from __future__ import annotations

import numpy as np

from navscope.dataset import Dataset, Event, Imu, PoseStream, Scans, Wheels

__all__ = ["synthetic_dataset"]


def synthetic_dataset(
    n_scans: int = 200, n_beams: int = 360, seed: int = 0, imu_per_scan: int = 5, rate: float = 10.0, t0: float = 0.0
) -> Dataset:
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n_scans) / rate
    ranges = rng.uniform(0.1, 30.0, (n_scans, n_beams)).astype(np.float32).astype(float)
    ranges[rng.random((n_scans, n_beams)) < 0.05] = np.inf
    ranges[rng.random((n_scans, n_beams)) < 0.01] = np.nan
    ranges[rng.random((n_scans, n_beams)) < 0.01] = 30.0  # at range_max: no return
    scans = Scans(t, ranges, -0.75 * np.pi, 1.5 * np.pi / max(n_beams - 1, 1), 0.05, 30.0, frame_id="laser")
    step = np.column_stack(
        [rng.normal(0.05, 0.01, n_scans), rng.normal(0, 0.005, n_scans), rng.normal(0, 0.02, n_scans)]
    )
    th = np.cumsum(step[:, 2])
    xy = np.cumsum(np.column_stack([step[:, 0] * np.cos(th), step[:, 0] * np.sin(th)]), axis=0)
    poses = np.column_stack([xy, (th + np.pi) % (2 * np.pi) - np.pi])
    odom = PoseStream(t.copy(), poses, frame_id="odom", extra={"vx": step[:, 0] * rate, "wz": step[:, 2] * rate})
    gt = PoseStream(
        t.copy(),
        poses + rng.normal(0, 0.01, poses.shape),
        frame_id="world",
        extra={
            "z": rng.normal(0, 0.001, n_scans),
            "roll": rng.normal(0, 0.01, n_scans),
            "pitch": rng.normal(0, 0.01, n_scans),
            "slip": rng.random(n_scans),
        },
    )
    ins = PoseStream(t.copy(), poses + rng.normal(0, 0.02, poses.shape), frame_id="world")
    ti = t0 + np.arange(n_scans * imu_per_scan) / (rate * imu_per_scan)
    imu = Imu(ti, rng.normal(0, 0.1, (ti.shape[0], 3)), rng.normal([0, 0, 9.81], 0.2, (ti.shape[0], 3)))
    wheels = Wheels(
        t.copy(),
        np.cumsum(rng.uniform(0, 0.5, (n_scans, 2)), axis=0),
        ["left_wheel", "right_wheel"],
        velocity=rng.uniform(0, 5, (n_scans, 2)),
    )
    dur = n_scans / rate
    events = [
        Event("contact", 0.2 * dur + t0, 0.25 * dur + t0, (1.0, 2.0, 0.5), 3.5, {"body": "wall_3", "unit": "N"}),
        Event("laser_fault", 0.5 * dur + t0, 0.55 * dur + t0, (2.0, 1.0, -0.5), 1.0, {"fault": "dropout"}),
        Event("slip", 0.7 * dur + t0, 0.72 * dur + t0, (0.0, 0.0, 0.0), 0.3, {"unit": "m/s"}),
    ]
    meta = {
        "source": "synthetic",
        "world": "name: synthetic\n# a world file's source text\nwalls:\n  - [0, 0, 10, 0]\n",
        "world_name": "synthetic",
        "seed": seed,
        "version": "test",
        "models": {
            "robot": {"wheel_radius": 0.1},
            "laser": {"mount": [0.1, 0.0, 0.0], "noise": 0.01},
            "encoders": {"ticks": 1024},
            "imu": {"rate": rate * imu_per_scan},
            "ins": {},
        },
        "provenance": {"generator": "navscope.io.synthetic"},
    }
    return Dataset(scans, odom, wheels, imu, ins, gt, meta, events)
