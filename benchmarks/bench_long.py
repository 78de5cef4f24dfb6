"""An hour-long simulated drive through every stage: simulate, run, evaluate, singularities, report, export.

    .venv/bin/python benchmarks/bench_long.py [--minutes 60] [--world dm-mapping] [--keep DIR]

Each stage is the command a user types (``navscope simulate ...``), in its own process: its wall time and its
peak resident memory (the child's own ``ru_maxrss``, from ``os.wait4``) are printed with the time against
``run``'s, measured in the same session. Targets (issue 26, item 6): every stage at most the time of ``run``,
peak memory at most 1 GB per stage, the report page at most 10 MB (series thinned for display, the full data
stays in the run folder), the export linear in the log (``benchmarks/bench_export.py`` measures that). A
shorter ``--minutes`` gives a quick run of the same stages (dm-mapping loops its route: a drive of any length).
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAVSCOPE = [sys.executable, "-m", "navscope.cli"]
MEMORY_TARGET_GB = 1.0
PAGE_TARGET_MB = 10.0


def stage(args: list[str], log: Path) -> tuple[float, float]:
    """Run ``navscope ARGS`` to the end; (wall seconds, peak RSS in GB) of that process alone."""
    t0 = time.perf_counter()
    with open(log, "ab") as out:
        out.write(f"\n$ navscope {shlex.join(args)}\n".encode())
        out.flush()
        p = subprocess.Popen([*NAVSCOPE, *args], stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        sys.exit(f"navscope {shlex.join(args)} failed with exit code {p.returncode}; see {log}")
    return wall, usage.ru_maxrss / 1e6  # ru_maxrss is in kB on Linux


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="simulated drive length (default: an hour)")
    ap.add_argument("--world", default="dm-mapping")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", type=Path, default=None, help="keep the dataset and run folder here")
    a = ap.parse_args()

    work = a.keep or Path(tempfile.mkdtemp(prefix="bench-long-"))
    work.mkdir(parents=True, exist_ok=True)
    ds, run, log = work / "drive.mcap", work / "run", work / "bench_long.log"
    seconds = 60.0 * a.minutes
    stages = [
        ("simulate", ["simulate", "--world", a.world, "--seed", str(a.seed), "--duration", f"{seconds:g}",
                      "--out", str(ds)]),
        ("run", ["run", str(ds), "--out", str(run)]),
        ("evaluate", ["evaluate", str(run)]),
        ("singularities", ["singularities", str(run)]),
        ("report", ["report", str(run)]),
        ("export", ["export", str(run), "--foxglove", str(work / "foxglove.mcap")]),
    ]  # fmt: skip
    if (run / "run.json").exists():
        import shutil

        shutil.rmtree(run)
    print(f"{a.world}, {a.minutes:g} min simulated ({seconds:g} s), seed {a.seed}; work in {work}")
    res: dict[str, tuple[float, float]] = {}
    for name, args in stages:
        res[name] = stage(args, log)
        print(f"  {name:<14} {res[name][0]:8.1f} s  {res[name][1]:6.2f} GB", flush=True)

    from navscope.io import load

    d = load(ds)
    page = run / "report.html"
    page_mb = page.stat().st_size / 1e6
    t_run = res["run"][0]
    print(
        f"\n{len(d.scans.t)} scans over {d.scans.t[-1] - d.scans.t[0]:.0f} s; the dataset {ds.stat().st_size / 1e6:.0f} MB"
    )
    print(f"{'stage':<14} {'time s':>8} {'x run':>7} {'peak GB':>8}   targets: <= 1x run, <= {MEMORY_TARGET_GB:g} GB")
    for name, (wall, gb) in res.items():
        ok = ("ok" if wall <= t_run * 1.0001 or name == "run" else "SLOW") + (
            "" if gb <= MEMORY_TARGET_GB else " MEMORY"
        )
        print(f"{name:<14} {wall:8.1f} {wall / t_run:7.2f} {gb:8.2f}   {ok}")
    print(
        f"report page {page_mb:.1f} MB (target <= {PAGE_TARGET_MB:g} MB): "
        + ("ok" if page_mb <= PAGE_TARGET_MB else "TOO LARGE")
    )
    print(f"the Foxglove export {(work / 'foxglove.mcap').stat().st_size / 1e6:.0f} MB; commands and output in {log}")


if __name__ == "__main__":
    main()
