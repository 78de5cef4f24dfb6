"""Dataset I/O speed: the CARMEN reader on the Intel log, the MCAP reader and writer on 10,000 scans.

Targets: CARMEN >= 20 MB/s, MCAP >= 20,000 scans/s. Baselines measured in the same run on the same files:
a plain per-line Python CARMEN parser (split + float), and the generic decoders of mcap-ros2-support and
rosbags on the MCAP file's /scan topic.

    .venv/bin/python benchmarks/bench_io.py [--scans 10000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def naive_carmen(path: Path) -> int:
    scans = []
    with open(path) as fh:
        for line in fh:
            p = line.split()
            if p and p[0] == "FLASER":
                n = int(p[1])
                scans.append([float(v) for v in p[2 : 2 + n]])
    return len(scans)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scans", type=int, default=10000)
    ap.add_argument("--beams", type=int, default=360)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()

    from navscope.io import load, save
    from navscope.io.synthetic import synthetic_dataset

    print("navscope dataset I/O benchmark")
    ok = True
    if INTEL.exists():
        size = INTEL.stat().st_size / 1e6
        load(INTEL)  # warm the imports and the file cache
        # interleaved, best of each: the machine's load affects both alike
        t, tb = float("inf"), float("inf")
        for _ in range(a.repeat):
            t = min(t, best(lambda: load(INTEL), 1))
            tb = min(tb, best(lambda: naive_carmen(INTEL), 1))
        n = len(load(INTEL).scans)
        mbs = size / t
        ok &= mbs >= 20
        print(
            f"CARMEN Intel ({size:.1f} MB, {n} scans): {t * 1e3:.0f} ms = {mbs:.1f} MB/s, {n / t:,.0f} scans/s "
            f"(target >= 20 MB/s: {'met' if mbs >= 20 else 'NOT met'}); "
            f"plain Python parser (split + float, ranges only, no checks) {size / tb:.1f} MB/s -> ours {tb / t:.1f}x"
        )
    else:
        print(f"CARMEN: skipped ({INTEL} is absent)")

    ds = synthetic_dataset(a.scans, a.beams, seed=0, imu_per_scan=5)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        tw = best(lambda: save(ds, path), 1)
        size = path.stat().st_size / 1e6
        nmsg = sum(len(s) for s in ds.streams().values())
        print(
            f"MCAP write ({a.scans} scans x {a.beams} beams, {nmsg} messages in all streams, {size:.1f} MB): "
            f"{tw * 1e3:.0f} ms = {a.scans / tw:,.0f} scans/s, {nmsg / tw:,.0f} messages/s"
        )
        load(path)
        tr = best(lambda: load(path), a.repeat)
        sps = a.scans / tr
        ok &= sps >= 20000
        print(
            f"MCAP read (every stream): {tr * 1e3:.0f} ms = {sps:,.0f} scans/s, {nmsg / tr:,.0f} messages/s, "
            f"{size / tr:.0f} MB/s (target >= 20,000 scans/s: {'met' if sps >= 20000 else 'NOT met'})"
        )
        tr_scan = best(lambda: load(path, topics={"scans": "/scan"}), a.repeat)
        print(f"MCAP read (/scan only): {tr_scan * 1e3:.0f} ms = {a.scans / tr_scan:,.0f} scans/s")

        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        k = min(a.scans, 2000)

        def mcap_ros2() -> None:
            with open(path, "rb") as fh:
                r = make_reader(fh, decoder_factories=[DecoderFactory()])
                out = []
                for i, (_, _, _, m) in enumerate(r.iter_decoded_messages(topics=["/scan"])):
                    out.append(np.asarray(m.ranges, dtype=float))
                    if i + 1 >= k:
                        break

        tb1 = best(mcap_ros2, 1)
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_HUMBLE)

        def rosbags_read() -> None:
            with AnyReader([path], default_typestore=store) as r:
                conns = [c for c in r.connections if c.topic == "/scan"]
                for i, (c, _, raw) in enumerate(r.messages(connections=conns)):
                    r.deserialize(raw, c.msgtype)
                    if i + 1 >= k:
                        break

        tb2 = best(rosbags_read, 1)
        ours = a.scans / tr_scan
        print(
            f"baselines on /scan ({k} messages): mcap-ros2-support {k / tb1:,.0f} scans/s ({ours / (k / tb1):.0f}x slower than ours), "
            f"rosbags {k / tb2:,.0f} scans/s ({ours / (k / tb2):.0f}x)"
        )
    print("all targets met" if ok else "some targets NOT met")


if __name__ == "__main__":
    main()
