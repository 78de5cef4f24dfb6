"""Cost of odometry against a local map (``map = "local"``, the solution vo-plicp-map) per scan, against chained
plicp-at on the same scans and guesses, measured in this process in alternating rounds.

Each round runs ``navscope.odometry`` over the whole log (or its first ``--scans``) once chained and once against
the local map, in turn; the cost per scan is the CPU time of the call divided by the scans (keyframe insertion and
model building included, since a map pays them along the log). Prints the per-round ratios, their median, and
for the local map also the keyframes stored and the model's size, and the same map with ``map_gain`` 1 (its map
track given out as it is: no chained match per scan). Target (issue 25): at most 2x plicp-at.

Usage: .venv/bin/python benchmarks/bench_localmap.py [--rounds 3] [--scans N] [--only intel,fr079]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
LOGS = {"intel": DATA / "intel-lab" / "intel.clf", "fr079": DATA / "fr079" / "fr079.clf"}
TARGET = 2.0


def _cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def bench(name: str, path: Path, rounds: int, n_scans: int | None) -> float | None:
    from navscope import _core
    from navscope.dataset import Scans
    from navscope.icp.matching import odometry
    from navscope.icp.params import IcpParams
    from navscope.io import load
    from navscope.nav.solutions import VoSolution, interlace_of

    if not path.is_file():
        print(f"\n{name}: skipped ({path} not found; ../shared/data sits beside the repository)")
        return None
    ds = load(path)
    s = ds.scans
    n = len(s) if n_scans is None else min(n_scans, len(s))
    ds.scans = Scans(s.t[:n], s.ranges[:n], s.angle_min, s.angle_increment, s.range_min, s.range_max)
    guesses = VoSolution("plicp-at").encoder_guesses(ds)
    sweeps = int(interlace_of(ds)["sweeps"])
    chained = IcpParams.for_variant("plicp-at", sweeps=sweeps).to_core()
    local = IcpParams.for_variant("plicp-at", sweeps=sweeps, map="local").to_core()
    # the map track given out as it is (no chained match per scan): what the estimate's chained match costs
    track = IcpParams.for_variant("plicp-at", sweeps=sweeps, map="local", map_gain=1.0).to_core()
    print(f"\n{name}: {n} scans x {s.n_beams} beams, sweeps {sweeps}, {rounds} alternating rounds (CPU time)")
    ratios, track_ratios = [], []
    for r in range(rounds):
        tc = _cpu(lambda: odometry(ds.scans, "plicp-at", guesses, **chained))
        tm = _cpu(lambda: odometry(ds.scans, "plicp-at", guesses, **local))
        tt = _cpu(lambda: odometry(ds.scans, "plicp-at", guesses, **track))
        ratios.append(tm / tc)
        track_ratios.append(tt / tc)
        print(
            f"  round {r + 1}: plicp-at {1000 * tc / n:.3f} ms/scan, local map {1000 * tm / n:.3f} ms/scan "
            f"(ratio {tm / tc:.2f}), map_gain 1 {1000 * tt / n:.3f} ms/scan (ratio {tt / tc:.2f})"
        )
    m = _core.MapOdometry("plicp-at", local)
    m.extend_polar(np.ascontiguousarray(ds.scans.ranges), s.angle_min, s.angle_increment, s.range_min, s.range_max)
    stored, active = m.keyframes
    med = float(np.median(ratios))
    ok = "met" if med <= TARGET else "NOT met"
    print(f"  keyframes stored {len(stored)}, in the model at the end {len(active)}")
    print(
        f"  median ratio local map / plicp-at: {med:.2f} (target <= {TARGET:g}: {ok}); with map_gain 1 (the map "
        f"track given out, no chained match): {float(np.median(track_ratios)):.2f}"
    )
    return med


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scans", type=int, default=None, help="the first N scans of each log (default: all)")
    ap.add_argument("--only", default="intel,fr079")
    args = ap.parse_args(argv)
    for name in [w.strip() for w in args.only.split(",") if w.strip()]:
        if name not in LOGS:
            print(f"unknown log {name!r}", file=sys.stderr)
            return 2
        bench(name, LOGS[name], args.rounds, args.scans)
    return 0


if __name__ == "__main__":
    sys.exit(main())
