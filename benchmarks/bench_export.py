"""The Foxglove export grows linearly with the log: the same run cut to half its length is the baseline.

A synthetic drive of ``--scans`` scans (encoder, ground truth) is exported whole and cut to its first half;
the ratios of the two exports' times and sizes must be about 2 (a quadratic export gives 4: each path message
used to hold the whole path so far). The whole drive's scans and odometry are then made both ways: in the wire
form the export writes (:mod:`navscope.foxglove.wire`, a block at a time) and as the SDK's message objects
encoded by the SDK, the baseline; the bytes must be the same, the time ratio is printed. With the shared Intel
log present, its run (every default solution) is exported too: targets at most 2x the dataset's size and under
10 s.

    .venv/bin/python benchmarks/bench_export.py [--scans 20000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"


def export(run: Path, out: Path) -> tuple[float, float, int]:
    """Wall and CPU seconds of the export (the CPU time holds on a machine shared with other work), its size."""
    from navscope.foxglove import export_foxglove

    t0, c0 = time.perf_counter(), time.process_time()
    export_foxglove(run, out)
    return time.perf_counter() - t0, time.process_time() - c0, out.stat().st_size


def wire_against_sdk(run: Path) -> None:
    """Every scan and odometry message of the run made by the export's streams and by the SDK's objects."""
    import math

    import numpy as np
    from foxglove.messages import LaserScan, Odometry, Pose, Quaternion, Timestamp, Vector3

    from navscope.foxglove.export import frame_of, laser_frame_of, load_scene, streams

    def pose(x: float, y: float, th: float) -> Pose:
        q = Quaternion(x=0.0, y=0.0, z=math.sin(th / 2.0), w=math.cos(th / 2.0))
        return Pose(position=Vector3(x=x, y=y, z=0.0), orientation=q)

    def stamp(t: float) -> Timestamp:
        t_ns = round(t * 1e9)
        return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)

    scene = load_scene(run)
    by_topic = {s.topic: s for s in streams(scene)}
    sc = scene.scans
    assert sc is not None
    r = np.asarray(sc["ranges"], float)
    ok = (r > float(sc["range_min"])) & (r < float(sc["range_max"]))
    r = np.where(ok, r, np.nan)
    a0 = float(sc["angle_min"])
    a1 = a0 + float(sc["angle_increment"]) * (r.shape[1] - 1)
    frame = by_topic["/scan"]
    tr = scene.trajectories["encoder"]

    def sdk() -> list[bytes]:
        out = [
            LaserScan(
                timestamp=stamp(float(t)), frame_id=laser_frame_of(scene.reference), pose=pose(0.0, 0.0, 0.0), start_angle=a0,
                end_angle=a1, ranges=rk,
            ).encode()
            for t, rk in zip(sc["t"].tolist(), r.tolist())
        ]  # fmt: skip
        out += [
            Odometry(timestamp=stamp(t), frame_id="world", body_frame_id=frame_of("encoder"), pose=pose(*p)).encode()
            for t, p in zip(tr.t.tolist(), tr.poses.tolist())
        ]
        return out

    def wire() -> list[bytes]:
        odo = by_topic["/encoder/odometry"]
        return [frame.build(k) for k in range(len(frame.times))] + [odo.build(k) for k in range(len(odo.times))]

    t0 = time.perf_counter()
    want = sdk()
    t1 = time.perf_counter()
    got = wire()
    t2 = time.perf_counter()
    print(
        f"{len(want)} scan and odometry messages: the SDK's objects {t1 - t0:.2f} s, the wire form {t2 - t1:.2f} s "
        f"(x{(t1 - t0) / max(t2 - t1, 1e-9):.1f} faster), " + ("the same bytes" if got == want else "DIFFERENT BYTES")
    )
    if got != want:
        raise SystemExit("the wire form differs from the SDK's encoding")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scans", type=int, default=20000)
    args = ap.parse_args()

    from navscope.io.synthetic import synthetic_dataset
    from navscope.nav import run_solutions

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        res = {}
        for label, n in (("half", args.scans // 2), ("whole", args.scans)):
            ds = synthetic_dataset(n_scans=n, n_beams=91, seed=1)
            run = run_solutions(ds, tmp / f"run-{label}", solutions="encoder,ground-truth")
            res[label] = export(run, tmp / f"{label}.mcap")
            wall, cpu, size = res[label]
            print(f"{label:5s} {n:6d} scans: {wall:6.2f} s ({cpu:.2f} s CPU), {size / 1e6:7.2f} MB")
        tr = res["whole"][0] / res["half"][0]
        cr = res["whole"][1] / res["half"][1]
        sr = res["whole"][2] / res["half"][2]
        print(f"twice the log: time x{tr:.2f} (CPU x{cr:.2f}), size x{sr:.2f} (linear: about 2; quadratic: 4)")
        wire_against_sdk(tmp / "run-whole")
        if INTEL.is_file():
            run = run_solutions(INTEL, tmp / "intel")
            from navscope.singularity import detect_run

            detect_run(run, relations=INTEL.with_suffix(".relations"))
            t, _, size = export(run, tmp / "intel.mcap")
            ratio = size / INTEL.stat().st_size
            print(
                f"Intel, every default solution: {t:.1f} s (target < 10 s), {size / 1e6:.1f} MB = {ratio:.2f}x the "
                f"dataset (target <= 2x)"
            )
        else:
            print(f"{INTEL} absent: the Intel export is not measured")


if __name__ == "__main__":
    main()
