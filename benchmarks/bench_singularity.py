"""Singularity identification scored against the testbed's event log, over the built-in worlds and seeds.

Prints precision, recall, onset latency and cause accuracy per detector (ground-truth, meta-data, fused),
pooled over every (world, seed) and per solution, and checks the targets: with ground truth recall >= 0.95
and precision >= 0.9; from meta-data alone recall >= 0.8. See navscope.singularity.score for how events map
to causes, which events each solution is expected to show and the matching tolerance. The row
"(all but nn-*)" pools every solution except the point-to-point matchers, whose own erratic failures (real,
but caused by no logged event) count as false positives against the log.

    .venv/bin/python benchmarks/bench_singularity.py [--seeds 0 1 2] [--worlds dm-mapping corridor ...]
        [--duration S] [--solutions ground-truth,encoder,ins,vo-interp-at] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from navscope.nav import run_solutions
from navscope.sim import BUILTIN_WORLDS, simulate
from navscope.singularity import detect_run

KEYS = ("true_positives", "detections", "unscored", "found", "expected_events", "named", "cause_correct", "matched")


def _add(acc: dict, s: dict) -> None:
    for k in KEYS:
        acc[k] = acc.get(k, 0) + int(s.get(k) or 0)
    acc.setdefault("latencies", []).extend(s.get("latencies") or [])


def _fmt(acc: dict) -> dict:
    d, tp, f, e = acc.get("detections", 0), acc.get("true_positives", 0), acc.get("found", 0), acc.get("expected_events", 0)
    lat = acc.get("latencies") or []
    return {
        "precision": tp / d if d else None,
        "recall": f / e if e else None,
        "latency_median": float(np.median(lat)) if lat else None,
        "latency_p90": float(np.percentile(lat, 90)) if lat else None,
        "cause_accuracy": acc.get("named", 0) / f if f else None,
        "detections": d,
        "unscored": acc.get("unscored", 0),
        "expected": e,
        "found": f,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--worlds", nargs="+", default=list(BUILTIN_WORLDS))
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds per trial (default: whole route)")
    ap.add_argument("--solutions", default=None, help="comma-separated (default: all)")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    pooled: dict = {}
    per_sol: dict = {}
    trials = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-sing-") as tmp:
        for w in a.worlds:
            for seed in a.seeds:
                ts = time.perf_counter()
                ds = simulate(w, seed=seed, duration=a.duration)
                run = run_solutions(ds, Path(tmp) / f"{w}-{seed}", solutions=a.solutions)
                td = time.perf_counter()
                res = detect_run(run, score=True, dataset=ds)
                t_detect = time.perf_counter() - td
                kinds = {}
                for e in ds.events:
                    kinds[e.kind] = kinds.get(e.kind, 0) + 1
                row = {"world": w, "seed": seed, "events": kinds, "singularities": len(res["events"]),
                       "seconds": round(time.perf_counter() - ts, 2), "detect_seconds": round(t_detect, 3)}
                for det, d in res["score"]["detectors"].items():
                    _add(pooled.setdefault(det, {}), d["overall"])
                    row[det] = _fmt({**d["overall"]})
                    for sol, s in d["solutions"].items():
                        _add(per_sol.setdefault(det, {}).setdefault(sol, {}), s)
                trials.append(row)
                g, m = row["ground-truth"], row["meta-data"]
                f = lambda v: "  -  " if v is None else f"{v:5.2f}"  # noqa: E731
                print(f"{w:11s} seed {seed}: {len(ds.events):3d} events, {row['singularities']:3d} singularities | "
                      f"gt P {f(g['precision'])} R {f(g['recall'])} | meta P {f(m['precision'])} R {f(m['recall'])} | "
                      f"{row['seconds']:.1f} s (detect {t_detect:.2f} s)", flush=True)
    print()
    f = lambda v: "   -  " if v is None else f"{v:6.3f}"  # noqa: E731
    print(f"{'detector':13s} {'solution':15s} {'precision':>9s} {'recall':>7s} {'lat.med':>7s} {'lat.p90':>7s} {'cause':>6s} "
          f"{'det':>5s} {'unsc.':>5s} {'found/expected':>15s}")
    summary = {}
    for det in ("ground-truth", "meta-data", "fused"):
        no_nn: dict = {}
        for sol, acc in per_sol.get(det, {}).items():
            if not sol.startswith("vo-nn-"):
                _add(no_nn, acc)
        rows = [("(all)", pooled.get(det, {})), ("(all but nn-*)", no_nn)] + sorted(per_sol.get(det, {}).items())
        summary[det] = {}
        for sol, acc in rows:
            r = _fmt(acc)
            summary[det][sol] = r
            if not sol.startswith("(all") and not r["detections"] and not r["expected"]:
                continue
            print(f"{det:13s} {sol:15s} {f(r['precision']):>9s} {f(r['recall']):>7s} {f(r['latency_median']):>7s} "
                  f"{f(r['latency_p90']):>7s} {f(r['cause_accuracy']):>6s} {r['detections']:5d} {r['unscored']:5d} "
                  f"{r['found']:7d}/{r['expected']:<7d}")
    g, m = summary["ground-truth"]["(all)"], summary["meta-data"]["(all)"]
    checks = [
        ("ground truth: recall >= 0.95", g["recall"], 0.95),
        ("ground truth: precision >= 0.9", g["precision"], 0.9),
        ("meta-data alone: recall >= 0.8", m["recall"], 0.8),
    ]
    print()
    for name, v, thr in checks:
        ok = v is not None and v >= thr
        print(f"target {name:34s} measured {f(v)}  {'met' if ok else 'NOT met'}")
    print(f"\n{len(trials)} trials in {time.perf_counter() - t0:.1f} s")
    if a.json:
        a.json.write_text(json.dumps({"trials": trials, "summary": summary}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
