"""Is the testbed as hard as the robot it stands for? A profile fitted from each real log (``navscope
calibrate``, the per-pair reference as the truth), generated worlds with that profile's scene
(``world generate --profile``), simulated with the profile (``simulate --profile``), compared with the real log
(``compare-model``): every statistic against the real-vs-real spread (the real log's two halves), and every VO
variant's per-pair error (simulated against the truth, real against the reference; and both against a
reference built from their own scans, judged alike): p50 and p90 within x1.3 of the real log's, the variants
ranked alike, the share of abnormal pairs within x1.5.

The same worlds simulated without the profile (the testbed's defaults) are compared too: the before and the
after of the calibration, in the same run.

    .venv/bin/python benchmarks/bench_calibrate.py                 # Intel and FR079, 3 seeds of 150 s
    .venv/bin/python benchmarks/bench_calibrate.py --quick         # Intel only, 1 seed of 90 s
        [--logs intel,fr079] [--seeds N] [--duration S] [--kind office] [--keep DIR] [--json out.json]

Real logs come from ../shared/data (skipped with a message when absent); their runs and references are built
here (about 3 minutes per log on two cores).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from navscope.base.jsonsafe import json_safe
from navscope.calibrate import calibrate
from navscope.calibrate.compare import ModelComparison, compare_model
from navscope.calibrate.scene import scene_options
from navscope.nav import run_solutions
from navscope.reference import ReferenceOptions, build_reference
from navscope.sim import simulate
from navscope.sim.generate import generate_world

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
LOGS = {
    "intel": (DATA / "intel-lab" / "intel.clf", DATA / "intel-lab" / "intel.relations", 0.001),
    "fr079": (DATA / "fr079" / "fr079.clf", DATA / "fr079" / "fr079.relations", 0.1),
}
VO = "vo-plicp-at,vo-interp-at,vo-nn-at,vo-interp-dist,vo-nn-dist"


def _real_run(name: str, tmp: Path) -> Path:
    log, relations, tol = LOGS[name]
    rd = run_solutions(log, tmp / f"RUN-{name}", solutions="encoder," + VO)
    build_reference(rd, relations=relations, options=ReferenceOptions(relations_tol_s=tol))
    return Path(rd)


def _sim_runs(profile, seeds: list[int], duration: float, kind: str, tmp: Path, tag: str) -> list[Path]:
    runs = []
    for seed in seeds:
        if profile is not None:
            fit = scene_options(profile, seed, kind, benign=True, max_duration=duration)
            g = generate_world(
                seed, kind, benign=True, max_duration=duration, clutter=fit.clutter, off_axis=fit.off_axis
            )
        else:
            g = generate_world(seed, kind, benign=True, max_duration=duration)
        ds = simulate(g.world, seed=seed, duration=duration, profile=profile)
        from navscope.io import save

        path = save(ds, tmp / f"{tag}-{seed}.mcap")
        rd = Path(run_solutions(path, tmp / f"RUN-{tag}-{seed}", solutions="ground-truth,encoder," + VO))
        runs.append(rd)
    return runs


def _with_references(runs: list[Path]) -> None:
    for rd in runs:
        build_reference(rd)


def _print(title: str, c: ModelComparison) -> None:
    counts = c.counts()
    print(f"\n== {title}: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    print(f"{'statistic':52s} {'real':>10s} {'sim':>10s} {'distance':>16s} {'real-real':>9s}  verdict")
    for r in c.rows:
        real = "-" if r.real is None else f"{r.real:.4g}"
        sim = "-" if r.simulated is None else f"{r.simulated:.4g}"
        dist = "-" if r.distance is None else f"{r.distance_kind} {r.distance:.3g}"
        spread = "-" if r.spread is None else f"{r.spread:.3g}"
        v = r.verdict + (f" x{r.factor:.1f}" if r.verdict == "off" and r.factor is not None else "")
        label = f"{r.label} ({r.unit})" if r.unit else r.label
        print(f"{label[:52]:52s} {real:>10s} {sim:>10s} {dist:>16s} {spread:>9s}  {v}")
    if c.vo_rows:
        print(
            f"VO per-pair ({c.vo_judge}), real / sim (ratio sim/real); abnormal beyond {1000 * c.vo_floor[0]:.1f} mm or {c.vo_floor[1]:.2f} deg"
        )
        for r in c.vo_rows:
            q = r.ratios()
            print(
                f"  {r.name:16s} p50 {r.real_p50_mm:6.2f}/{r.sim_p50_mm:6.2f} mm (x{q['p50_mm']:.2f})  p90 {r.real_p90_mm:6.2f}/"
                f"{r.sim_p90_mm:6.2f} mm (x{q['p90_mm']:.2f})  p50 {r.real_p50_deg:.3f}/{r.sim_p50_deg:.3f} deg "
                f"(x{q['p50_deg']:.2f})  p90 {r.real_p90_deg:.3f}/{r.sim_p90_deg:.3f} deg (x{q['p90_deg']:.2f})  "
                f"abnormal {100 * r.real_abnormal:.1f}/{100 * r.sim_abnormal:.1f} % (x{q['abnormal']:.2f})  {r.verdict}"
            )
        same = c.ranking_real == c.ranking_sim
        print(
            f"  ranking real: {', '.join(c.ranking_real)}\n  ranking sim:  {', '.join(c.ranking_sim)}  ({'same' if same else 'differs'})"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--logs", default=None)
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--kind", default="office")
    ap.add_argument("--keep", type=Path, default=None, help="keep the runs and datasets in this folder")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    logs = (a.logs or ("intel" if a.quick else "intel,fr079")).split(",")
    seeds = list(range(1, 1 + (a.seeds or (1 if a.quick else 3))))
    duration = a.duration or (90.0 if a.quick else 150.0)
    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent (the real logs)")
        return 0
    out: dict = {}
    with tempfile.TemporaryDirectory() as td:
        tmp = a.keep or Path(td)
        tmp.mkdir(parents=True, exist_ok=True)
        for name in logs:
            if not LOGS[name][0].is_file():
                print(f"{name}: skipped, {LOGS[name][0]} is absent")
                continue
            t0 = time.perf_counter()
            real = _real_run(name, tmp)
            t_real = time.perf_counter() - t0
            cal = calibrate(LOGS[name][0], reference=real, name=name)
            t1 = time.perf_counter()
            prof_runs = _sim_runs(cal.profile, seeds, duration, a.kind, tmp, f"{name}-profile")
            plain_runs = _sim_runs(None, seeds, duration, a.kind, tmp, f"{name}-plain")
            t_sim = time.perf_counter() - t1
            before = compare_model(real, [str(r) for r in plain_runs])
            after = compare_model(real, [str(r) for r in prof_runs])
            # the VO errors judged alike: a reference built from the simulated scans too
            _with_references(prof_runs)
            alike = compare_model(real, [str(r) for r in prof_runs])
            print(f"\n#### {name}: real run + reference {t_real:.0f} s; {2 * len(seeds)} simulated runs {t_sim:.0f} s")
            _print(f"{name} against the testbed's defaults (before)", before)
            _print(f"{name} against its own profile (after)", after)
            _print(f"{name} against its own profile, the simulated VO judged by its own per-pair reference", alike)
            out[name] = {
                "before": before.to_dict(),
                "after": after.to_dict(),
                "after_alike": alike.to_dict(),
                "profile": cal.profile.model_dump(mode="json"),
            }
    if a.json:
        a.json.write_text(json.dumps(json_safe(out), indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
