"""``navscope singularities RUN`` against ``navscope run LOG``, as a user runs them: wall time of the two commands
(each a fresh process, start-up and imports included, the figures drawn as by default), on the Intel log
(../shared/data; skipped when absent). Target: singularities <= 0.5 x run.

The two commands alternate ``--repeat`` times (default 3) so that the load of a shared machine falls on both
alike; prints each pair, the medians and their ratio, and, for the singularities command, where its time goes
in one process (imports, reading the run, the detectors, the document, the figures).

    .venv/bin/python benchmarks/bench_singularity_cli.py [--repeat N] [--log intel|fr079] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
LOGS = {"intel": DATA / "intel-lab" / "intel.clf", "fr079": DATA / "fr079" / "fr079.clf"}
NAVSCOPE = Path(sys.executable).with_name("navscope")

STAGES = r"""
import importlib, json, sys, time
t0 = time.perf_counter()
D = importlib.import_module("navscope.singularity.detect")
from navscope.base.jsonsafe import json_safe
from navscope.rundir import load_run
t1 = time.perf_counter()
rd = load_run(sys.argv[1])
t2 = time.perf_counter()
ev = D.detect(rd)
t3 = time.perf_counter()
doc = D.result_document(rd, ev)
s = json.dumps(json_safe(doc.to_dict()), indent=1)
t4 = time.perf_counter()
from navscope.viz.singularities import make_singularity_figures
make_singularity_figures(sys.argv[1], doc, rd=rd)
t5 = time.perf_counter()
print(json.dumps({"imports": t1 - t0, "read the run": t2 - t1, "detectors": t3 - t2, "document": t4 - t3,
                  "figures (matplotlib included)": t5 - t4}))
"""


def _timed(cmd: list[str]) -> float:
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "COLUMNS": "160"})
    dt = time.perf_counter() - t
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}")
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--log", choices=sorted(LOGS), default="intel")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    log = LOGS[a.log]
    if not log.is_file():
        print(f"{a.log}: real log not present in {DATA}, skipped")
        return 0
    runs, sings = [], []
    with tempfile.TemporaryDirectory(prefix="bench-sing-cli-") as tmpd:
        run = Path(tmpd) / "RUN"
        for i in range(a.repeat):
            tr = _timed([str(NAVSCOPE), "run", str(log), "--out", str(run)])
            ts = _timed([str(NAVSCOPE), "singularities", str(run)])
            runs.append(tr)
            sings.append(ts)
            print(f"try {i + 1}: run {tr:.2f} s, singularities {ts:.2f} s, ratio {ts / tr:.2f}", flush=True)
        stages = json.loads(
            subprocess.run(
                [sys.executable, "-c", STAGES, str(run)], capture_output=True, text=True, check=True
            ).stdout.strip()
        )
    med = lambda v: sorted(v)[len(v) // 2]  # noqa: E731
    ratio = med(sings) / med(runs)
    print(
        f"{a.log}: navscope run {med(runs):.2f} s, navscope singularities {med(sings):.2f} s (medians of "
        f"{a.repeat}); ratio {ratio:.2f} (target <= 0.5: {'met' if ratio <= 0.5 else 'NOT met'})"
    )
    print("singularities in one process: " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()))
    if a.json:
        a.json.write_text(json.dumps({"run_s": runs, "singularities_s": sings, "ratio": ratio, "stages_s": stages}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
