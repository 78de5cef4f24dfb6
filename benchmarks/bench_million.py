"""A million scans through the singularity detectors: ``navscope singularities RUN`` on a run of 10^6 scans of
30 beams, as a user runs it (its own process, peak resident memory from ``os.wait4``). Target (issue 26, item 6):
at most 2 GB.

The log is made here, not simulated (an hour of physics is 36 000 scans; a million would take the simulator
most of a day): a robot driving a figure eight at 0.5 m/s through a 12 x 8 m room with three inner walls, its
laser (30 beams over 180 degrees, 10 Hz, 1 cm range noise) cast analytically against the walls, wheel odometry
drifting by a small scale and heading error, the true path as the ground truth. The run (``run_solutions``, in
this process) has the ground truth, the encoder and the VO variants given by ``--solutions``; its time is
printed beside the detector's.

    .venv/bin/python benchmarks/bench_million.py [--scans 200000] [--solutions ...] [--keep DIR] [--no-figures]

The target is a million scans (``--scans 1000000``); the default is a fifth of that, because the meta-data
detector's batch baselines are not linear in the log yet: their fixed point takes more rounds the longer the
log, each over the whole table (the detectors in one process: 49 s on 100 000 scans, of which 48 s in the fixed
point's 65 rounds a baseline; on a million, the command had not finished after 27 CPU minutes, at 2.8 GB).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navscope.dataset import Dataset, PoseStream, Scans
from navscope.nav import run_solutions

TARGET_GB = 2.0
WALLS = np.array(
    [
        [0.0, 0.0, 12.0, 0.0],
        [12.0, 0.0, 12.0, 8.0],
        [12.0, 8.0, 0.0, 8.0],
        [0.0, 8.0, 0.0, 0.0],
        [3.0, 1.2, 6.0, 1.2],  # inner walls off the path: corners and occlusions, so that no view is degenerate
        [7.0, 6.8, 10.0, 6.8],
        [11.0, 2.0, 11.0, 4.0],
    ]
)
BEAMS = 30
RATE_HZ = 10.0


def _path(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Stamps and true poses of a figure eight around the room's centre at about 0.5 m/s."""
    t = np.arange(n) / RATE_HZ
    w = 2 * np.pi / 60.0  # one figure eight a minute
    x = 6.0 + 3.5 * np.sin(w * t)
    y = 4.0 + 1.5 * np.sin(2 * w * t)
    th = np.unwrap(np.arctan2(3.0 * w * np.cos(2 * w * t), 3.5 * w * np.cos(w * t)))
    return t, np.column_stack([x, y, th])


def _cast(poses: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
    """(N, B) ranges from each pose's laser to the nearest wall along each beam (inf: none within range)."""
    a = poses[:, 2:3] + angles[None, :]
    dx, dy = np.cos(a), np.sin(a)
    ox, oy = poses[:, 0:1], poses[:, 1:2]
    best = np.full(a.shape, np.inf)
    for x1, y1, x2, y2 in WALLS:
        ex, ey = x2 - x1, y2 - y1
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            r = ((x1 - ox) * ey - (y1 - oy) * ex) / den
            s = ((x1 - ox) * dy - (y1 - oy) * dx) / den
        hit = (np.abs(den) > 1e-12) & (r > 0) & (s >= 0) & (s <= 1)
        best = np.where(hit & (r < best), r, best)
    best[best >= max_range] = np.inf
    return best


def make_dataset(n: int, seed: int = 1) -> Dataset:
    rng = np.random.default_rng(seed)
    t, truth = _path(n)
    angles = np.linspace(-np.pi / 2, np.pi / 2, BEAMS)
    ranges = np.empty((n, BEAMS))
    for a in range(0, n, 100_000):
        b = min(n, a + 100_000)
        ranges[a:b] = _cast(truth[a:b], angles, 30.0)
    ranges = np.abs(ranges + rng.normal(0.0, 0.01, ranges.shape))
    # wheel odometry: the true increments with a 1 % scale error and a heading drift, integrated
    inc = np.diff(truth, axis=0)
    c, s = np.cos(truth[:-1, 2]), np.sin(truth[:-1, 2])
    fwd = (c * inc[:, 0] + s * inc[:, 1]) * 1.01
    dth = inc[:, 2] * 1.02 + rng.normal(0.0, 2e-4, n - 1)
    th = np.concatenate([[truth[0, 2]], truth[0, 2] + np.cumsum(dth)])
    odo = np.zeros((n, 3))
    odo[0] = truth[0]
    odo[1:, 0] = truth[0, 0] + np.cumsum(fwd * np.cos(th[:-1]))
    odo[1:, 1] = truth[0, 1] + np.cumsum(fwd * np.sin(th[:-1]))
    odo[:, 2] = th
    scans = Scans(t, ranges, float(angles[0]), float(angles[1] - angles[0]), 0.05, 30.0)
    meta = {"source": "bench_million", "format": "synthetic", "models": {"laser": {"mount": [0.0, 0.0, 0.0]}}}
    return Dataset(scans=scans, odom=PoseStream(t, odo), ground_truth=PoseStream(t, truth, frame_id="world"), meta=meta)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scans", type=int, default=200_000, help="scans of the log (the target's: 1000000)")
    ap.add_argument("--solutions", default="ground-truth,encoder,vo-plicp-at,vo-nn-at")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run folder here")
    ap.add_argument("--no-figures", dest="figures", action="store_false", help="singularities --no-figures")
    a = ap.parse_args()
    work = a.keep or Path(tempfile.mkdtemp(prefix="bench-million-"))
    run = work / "run"
    t0 = time.perf_counter()
    ds = make_dataset(a.scans)
    t_make = time.perf_counter() - t0
    if not (run / "run.json").is_file():
        t0 = time.perf_counter()
        run_solutions(ds, run, solutions=a.solutions)
        t_run = time.perf_counter() - t0
    else:
        t_run = float("nan")
    del ds
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "navscope.cli", "singularities", str(run)] + ([] if a.figures else ["--no-figures"])
    with open(work / "singularities.log", "wb") as out:
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"{' '.join(cmd)} failed; see {work / 'singularities.log'}")
    gb = usage.ru_maxrss / 1e6
    print(
        f"{a.scans} scans x {BEAMS} beams ({a.solutions}): log made in {t_make:.1f} s, run {t_run:.1f} s; "
        f"singularities{'' if a.figures else ' (no figures)'} {wall:.1f} s, peak {gb:.2f} GB (target <= {TARGET_GB:g} GB: "
        f"{'met' if gb <= TARGET_GB else 'NOT met'}); run folder {run}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
