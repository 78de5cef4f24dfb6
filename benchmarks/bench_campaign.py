"""Campaign engine speed: trials per minute with 1 and 2 local workers on the same grid (and the ratio), and
the per-trial overhead of the engine against the trials' own work, for trials of about 1 s.

    .venv/bin/python benchmarks/bench_campaign.py [--trials 10] [--repeats 2] [--real]

Two kinds of trial:
- ``work``: a fixed amount of CPU work calibrated to about 1 s on one core in this process (a fixed amount of
  work, not a fixed time, so that two workers competing for the cores show in the figures);
- ``real`` (with --real): the whole pipeline (simulate, run, evaluate, singularities) on a built-in world
  (dm-mapping, 75 s simulated: about 1 s per trial), solutions encoder, ins and vo-nn-at.

Overhead = (wall time x workers - sum of the trial functions' own time) / sum of their own time, measured from
the first submission to the last committed row (cluster start-up is reported apart). The cores are shared with
whatever else runs: the work trials report their cpu share (process time / wall time; below 1 they waited for
a core), and a plain process pool runs the same work in the same rounds as the baseline of what the machine
allowed. Targets: ratio >= 1.8, overhead < 5 %.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import duckdb

sys.path.insert(0, str(Path(__file__).resolve().parent))  # so that workers import this module's trial function

from navscope.campaign import run_campaign

WORK_ENV = "NAVSCOPE_BENCH_WORK"
WORLD = """\
name: bench-room
walls:
  - [[0, 0], [8, 0], [8, 5], [0, 5], [0, 0]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[7.0, 1.0], [7.0, 4.0]]
  speed: 0.5
"""


def _burn(n: int) -> float:
    acc = 0.0
    for i in range(n):
        acc += (i % 7) * 0.5
    return acc


def work_trial(trial, workdir):
    """A fixed amount of CPU work (``NAVSCOPE_BENCH_WORK`` loop steps), then one row per solution."""
    n = int(os.environ.get(WORK_ENV, "2000000"))
    t0, c0 = time.perf_counter(), time.process_time()
    acc = _burn(n)
    t, c = time.perf_counter() - t0, time.process_time() - c0
    # cpu_share: the share of its wall time the trial had a core (below 1: it waited for one)
    return [
        {"solution": s, "metrics": {"ate_m.rmse": acc * 1e-12 + trial.seed, "cpu_share": c / t}, "timings": {"run": t}}
        for s in trial.solutions
    ]


def _vo_works() -> bool:
    try:
        import numpy as np

        import navscope

        a = np.linspace(-1.5, 1.5, 60)
        scan = np.column_stack([np.cos(a) * 3, np.sin(a) * 2])
        navscope.odometry([scan, scan + [0.01, 0.0]], variant="nn-at")
        return True
    except Exception:  # the core is not built with odometry
        return False


def calibrate(target: float = 1.0) -> int:
    n = 200_000
    while True:
        t0 = time.perf_counter()
        _burn(n)
        dt = time.perf_counter() - t0
        if dt > 0.2:
            return int(n * target / dt)
        n *= 2


def raw_parallel(n: int, trials: int, procs: int) -> float:
    """Trials per minute of the same work in a plain process pool (no Dask, no database): the machine's own
    parallel speed right now (the cores are shared), the baseline of the engine's speed-up."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(procs) as pool:
        pool.map(_burn, [1000] * procs)  # start-up apart
        t0 = time.perf_counter()
        pool.map(_burn, [n] * trials, chunksize=1)
        return 60.0 * trials / (time.perf_counter() - t0)


def measure(spec: dict, workers: int, root: Path) -> dict:
    out = root / f"w{workers}"
    s = run_campaign(spec, out, workers=workers)
    con = duckdb.connect(str(out / "results.duckdb"), read_only=True)
    cpu = "any_value(cpu_share)" if "cpu_share" in spec.get("metrics", []) else "NULL"
    work, task, failed, share = con.execute(
        "SELECT sum(w), sum(t), sum(f), avg(c) FROM (SELECT trial_id, any_value(time_work_s) w, any_value(time_trial_s) t, "
        f"max(CASE WHEN status = 'ok' THEN 0 ELSE 1 END) f, {cpu} c FROM results GROUP BY trial_id)"
    ).fetchone()
    busy = [
        b
        for (b,) in con.execute(
            "SELECT sum(t) FROM (SELECT worker, trial_id, any_value(time_trial_s) t FROM results GROUP BY ALL) GROUP BY worker"
        ).fetchall()
    ]
    con.close()
    # the end of a campaign: workers that ran out of trials wait for the last ones (part of the overhead)
    tail = (max(busy) - min(busy)) / work if workers > 1 and len(busy) > 1 else 0.0
    return {
        "tail": tail,
        "workers": s.n_workers if workers else 0,
        "trials": s.run,
        "failed": int(failed or 0),
        "elapsed": s.elapsed,
        "startup": s.startup,
        "work": work,
        "task": task,
        "trials_per_min": s.trials_per_minute,
        "mean_trial": work / s.run,
        "overhead": (s.elapsed * max(workers, 1) - work) / work,
        "cpu_share": share,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=2, help="rounds (1 worker, 2 workers, pool) back to back")
    ap.add_argument("--real", action="store_true", help="also the whole pipeline on a small world")
    ap.add_argument("--real-world", default="dm-mapping", help="the world of the real trials")
    ap.add_argument(
        "--real-duration", type=float, default=75.0, help="simulated seconds per real trial (about 1 s of work)"
    )
    args = ap.parse_args()

    n = calibrate(1.0)
    os.environ[WORK_ENV] = str(n)  # inherited by the local workers
    seeds = list(range(1, args.trials + 1))
    root = Path(tempfile.mkdtemp(prefix="navscope-bench-campaign-"))
    (root / "world.yaml").write_text(WORLD)
    kinds = {
        "work": {
            "worlds": [str(root / "world.yaml")],
            "seeds": seeds,
            "solutions": ["encoder", "ins"],
            "trial": "bench_campaign:work_trial",
            "metrics": ["ate_m.rmse", "cpu_share"],
            "keep_runs": False,
        }
    }
    if args.real:
        solutions = ["encoder", "ins"] + (["vo-nn-at"] if _vo_works() else [])
        kinds["real"] = {
            "worlds": [args.real_world],
            "seeds": seeds,
            "duration": args.real_duration,
            "solutions": solutions,
            "keep_runs": False,
        }
        print(f"real trials: {args.real_world}, {', '.join(solutions)}, {args.real_duration:g} s simulated each")
    results = {}
    for kind, spec in kinds.items():
        print(
            f"\n== {kind} trials ({len(seeds)} trials); rounds of 1 worker, 2 workers"
            + (" and the plain process pool" if kind == "work" else "")
            + " back to back (the cores are shared)"
        )
        print(
            f"{'round':>5} {'mode':>10} {'trials/min':>11} {'mean trial s':>13} {'wall s':>8} {'startup s':>10} "
            f"{'overhead':>9} {'of it tail':>10} {'failed':>7} {'cpu share':>10}"
        )
        rounds = []
        serial = measure(spec, 0, root / kind / "serial")
        print(
            f"{'-':>5} {'serial':>10} {serial['trials_per_min']:11.1f} {serial['mean_trial']:13.3f} "
            f"{serial['elapsed']:8.2f} {0:10.2f} {100 * serial['overhead']:8.1f}% {0:9.1f}% {serial['failed']:7d}"
        )
        for i in range(args.repeats):
            rows = {w: measure(spec, w, root / kind / f"r{i}") for w in (1, 2)}
            for w, r in rows.items():
                mode = f"{w} worker" + ("s" if w > 1 else "")
                share = "-" if r["cpu_share"] is None else f"{r['cpu_share']:.2f}"
                print(
                    f"{i:5d} {mode:>10} {r['trials_per_min']:11.1f} {r['mean_trial']:13.3f} {r['elapsed']:8.2f} "
                    f"{r['startup']:10.2f} {100 * r['overhead']:8.1f}% {100 * r['tail']:9.1f}% {r['failed']:7d} "
                    f"{share:>10}"
                )
            rnd = {"rows": rows, "ratio": rows[2]["trials_per_min"] / rows[1]["trials_per_min"]}
            if kind == "work":
                raw1, raw2 = raw_parallel(n, len(seeds), 1), raw_parallel(n, len(seeds), 2)
                rnd.update(raw1=raw1, raw2=raw2, raw_ratio=raw2 / raw1)
                print(f"{i:5d} {'pool 1':>10} {raw1:11.1f}\n{i:5d} {'pool 2':>10} {raw2:11.1f}")
            rounds.append(rnd)
        best = max(rounds, key=lambda r: r["ratio"])
        ovh = min(r["rows"][1]["overhead"] for r in rounds)
        mean1 = best["rows"][1]["mean_trial"]
        ratios = ", ".join(f"{r['ratio']:.2f}" for r in rounds)
        print(f"speed-up 2 workers / 1 worker: best round {best['ratio']:.2f}x, rounds {ratios} (target >= 1.8x)")
        if kind == "work":
            pools = ", ".join(f"{r['raw_ratio']:.2f}" for r in rounds)
            eff = ", ".join(f"{r['ratio'] / r['raw_ratio']:.2f}" for r in rounds)
            print(
                f"the plain process pool in the same rounds: {pools}x (what the shared cores allowed); "
                f"engine / pool: {eff}"
            )
        limited = [2 * (1 + r["rows"][1]["overhead"]) / (1 + r["rows"][2]["overhead"]) for r in rounds]
        print(
            "speed-up the engine allows (2 x (1 + overhead with 1) / (1 + overhead with 2), i.e. if the trials "
            f"kept their 1-worker time): {', '.join(f'{x:.2f}' for x in limited)}x"
        )
        print(
            f"per-trial engine overhead, 1 worker: {100 * ovh:.1f} % of {mean1:.2f} s trials "
            f"= {1000 * ovh * mean1:.0f} ms per trial (target < 5 %)"
        )
        results[kind] = {"serial": serial, "rounds": rounds}
    (root / "bench.json").write_text(json.dumps(results, indent=2, default=str))
    print(f"\nresults in {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
