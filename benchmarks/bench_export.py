"""The Foxglove export grows linearly with the log: the same run cut to half its length is the baseline.

A synthetic drive of ``--scans`` scans (encoder, ground truth) is exported whole and cut to its first half;
the ratios of the two exports' times and sizes must be about 2 (a quadratic export gives 4: each path message
used to hold the whole path so far). With the shared Intel log present, its run (every default solution) is
exported too: targets at most 2x the dataset's size and under 10 s.

    .venv/bin/python benchmarks/bench_export.py [--scans 20000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"


def export(run: Path, out: Path) -> tuple[float, int]:
    from navscope.foxglove import export_foxglove

    t0 = time.perf_counter()
    export_foxglove(run, out)
    return time.perf_counter() - t0, out.stat().st_size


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
            print(f"{label:5s} {n:6d} scans: {res[label][0]:6.2f} s, {res[label][1] / 1e6:7.2f} MB")
        tr = res["whole"][0] / res["half"][0]
        sr = res["whole"][1] / res["half"][1]
        print(f"twice the log: time x{tr:.2f}, size x{sr:.2f} (linear: about 2; quadratic: 4)")
        if INTEL.is_file():
            run = run_solutions(INTEL, tmp / "intel")
            from navscope.singularity import detect_run

            detect_run(run, relations=INTEL.with_suffix(".relations"))
            t, size = export(run, tmp / "intel.mcap")
            ratio = size / INTEL.stat().st_size
            print(
                f"Intel, every default solution: {t:.1f} s (target < 10 s), {size / 1e6:.1f} MB = {ratio:.2f}x the "
                f"dataset (target <= 2x)"
            )
        else:
            print(f"{INTEL} absent: the Intel export is not measured")


if __name__ == "__main__":
    main()
