"""Accuracy of every navigation solution on real logs (relations metric) and on simulated worlds.

    .venv/bin/python benchmarks/bench_accuracy.py [--only intel,fr079,dm-mapping,real-quirks] [--guess robust]

Intel and FR079 come from ../shared/data beside the repository (skipped with a note when absent): every
solution runs on the log in file order and is scored with the relations metric of Kuemmerle et al. (2009),
relations matched to scans within 1 ms (FR079: 50 ms), over local relations (spans <= 10 s) and over all relations. The
simulated worlds (dm-mapping; real-quirks: odometry that stalls and lags, an interlaced laser) are scored against
their ground truth: RPE per second (translation, rotation) and ATE after SE(2) alignment.

Targets (issue 12): the best VO variant on Intel <= 1.5 cm / 0.27 deg locally and <= 0.80 m over all relations;
on FR079 <= 2.6 cm / 0.37 deg and <= 0.60 m; every variant no worse than before. Figures quoted by the issue for
CSM on a 361-beam log: PLICP 2.99 cm / 0.51 deg, 0.49 m; point-to-segment ICP 2.81 cm / 0.36 deg, 0.20 m.

Targets (issue 5): on Intel the best VO variant at least as accurate as Censi's CSM with PLICP locally
(1.55 cm / 0.28 deg), and every VO variant's local rotational error at most 0.3x that of raw odometry.

Targets (issue 25), vo-plicp-map (plicp-at against a local map of keyframes) beside the chained variants: all
relations on Intel <= 0.20 m and on FR079 <= 0.25 m (the incremental scan matcher of Kuemmerle et al. 2009: 0.220
and 0.258 m), local relations no worse than the best chained variant; its time per pair against plicp-at's in the
same run (benchmarks/bench_localmap.py measures it in CPU time over alternating rounds).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
# log, relations, matching tolerance (s): FR079's relation stamps are partly approximate, and within 1 ms only
# 74 of its local relations land on scans; within 50 ms 759 do, and raw odometry then gives the figures that
# ../shared/data/README.md quotes (6.3 cm / 2.4 deg).
REAL = {
    "intel": (DATA / "intel-lab" / "intel.clf", DATA / "intel-lab" / "intel.relations", 1e-3),
    "fr079": (DATA / "fr079" / "fr079.clf", DATA / "fr079" / "fr079.relations", 5e-2),
}
CSM_PLICP_INTEL = (1.55, 0.28)  # cm, deg, local relations (data/README.md)
# issue 12: the best VO variant, each figure on its own: local cm, local deg, all relations m
TARGETS_12 = {"intel": (1.5, 0.27, 0.80), "fr079": (2.6, 0.37, 0.60)}
# issue 25: vo-plicp-map over all relations (m)
TARGETS_25 = {"intel": 0.20, "fr079": 0.25}


def _row(name, cells):
    return f"  {name:<16}" + "".join(f"{c:>14}" for c in cells)


def bench_real(key: str, work: Path, guess: str) -> dict | None:
    from navscope.evaluate import metrics
    from navscope.io import load, read_relations
    from navscope.nav import run_solutions
    from navscope.nav.solutions import DEFAULT_VO, MAP_VO
    from navscope.trajectory import read_tum

    log, relp, tol = REAL[key]
    if not log.is_file() or not relp.is_file():
        print(f"\n{key}: skipped ({log} or {relp} not found; ../shared/data sits beside the repository)")
        return None
    t = time.perf_counter()
    ds = load(log)
    t_load = time.perf_counter() - t
    rels = read_relations(relp)
    run = run_solutions(ds, work / key, solutions=["encoder", *DEFAULT_VO, *MAP_VO], guess_policy=guess)
    meta = json.loads((run / "run.json").read_text())
    n_pairs = max(len(ds.scans) - 1, 1)
    print(
        f"\n{key}: {log.name}, {len(ds.scans)} scans x {ds.scans.n_beams} beams, loaded in {t_load:.1f} s; "
        f"{len(rels.t1)} relations matched to scans within {1000 * tol:g} ms; VO guess: {guess}"
    )
    print(_row("solution", ["local trans", "local rot", "all trans", "all rot", "matched", "ms/pair"]))
    print(_row("", ["[cm]", "[deg]", "[m]", "[deg]", "local/all", ""]))
    out = {}
    for name in meta["solutions"]:
        tr = read_tum(run / "trajectories" / f"{name}.tum")
        m = metrics.relations_metric(tr, rels.t1, rels.t2, rels.rel, tol=tol, match="stamp")
        loc, al = m["local"], m["all"]
        ms = 1000.0 * meta["timings_s"][name] / n_pairs if name.startswith("vo-") else float("nan")
        out[name] = {
            "local_cm": 100 * loc["trans_m"]["mean"],
            "local_deg": loc["rot_deg"]["mean"],
            "all_m": al["trans_m"]["mean"],
            "all_deg": al["rot_deg"]["mean"],
            "n_local": loc["n"],
            "n_all": al["n"],
            "ms_per_pair": ms,
            "local_cm_std": 100 * loc["trans_m"]["std"],
            "local_deg_std": loc["rot_deg"]["std"],
        }
        r = out[name]
        print(
            _row(
                name,
                [
                    f"{r['local_cm']:.2f}",
                    f"{r['local_deg']:.3f}",
                    f"{r['all_m']:.3f}",
                    f"{r['all_deg']:.2f}",
                    f"{loc['n']}/{al['n']}",
                    "" if np.isnan(ms) else f"{ms:.2f}",
                ],
            )
        )
    chained = {k: v for k, v in out.items() if k.startswith("vo-") and k not in MAP_VO}
    for name in MAP_VO:
        if name not in out or not chained:
            continue
        r = out[name]
        best_cm = min(chained, key=lambda k: chained[k]["local_cm"])
        best_deg = min(chained, key=lambda k: chained[k]["local_deg"])
        lim = TARGETS_25.get(key)
        parts = [
            f"all relations {r['all_m']:.3f} m"
            + ("" if lim is None else f" (target <= {lim}: {'met' if r['all_m'] <= lim else 'NOT met'})"),
            f"local {r['local_cm']:.2f} cm vs best chained {chained[best_cm]['local_cm']:.2f} ({best_cm}): "
            + ("met" if r["local_cm"] <= chained[best_cm]["local_cm"] else "NOT met"),
            f"{r['local_deg']:.3f} deg vs {chained[best_deg]['local_deg']:.3f} ({best_deg}): "
            + ("met" if r["local_deg"] <= chained[best_deg]["local_deg"] else "NOT met"),
        ]
        if "vo-plicp-at" in out:
            parts.append(
                f"time per pair {r['ms_per_pair'] / out['vo-plicp-at']['ms_per_pair']:.2f}x vo-plicp-at (wall)"
            )
        print(f"  issue 25, {name}: " + "; ".join(parts))
    vo = chained
    if vo and "encoder" in out:
        best_t = min(vo, key=lambda k: vo[k]["local_cm"])
        best_r = min(vo, key=lambda k: vo[k]["local_deg"])
        odo_rot = out["encoder"]["local_deg"]
        worst_ratio = max(v["local_deg"] / odo_rot for v in vo.values())
        print(
            f"  best VO locally: {best_t} {vo[best_t]['local_cm']:.2f} cm, {best_r} {vo[best_r]['local_deg']:.3f} deg;"
            f" worst VO rotation / raw odometry = {worst_ratio:.2f} (target <= 0.30)"
        )
        if key in TARGETS_12:
            parts = []
            for (label, col, unit), lim in zip(
                (("local", "local_cm", "cm"), ("local", "local_deg", "deg"), ("all", "all_m", "m")), TARGETS_12[key]
            ):
                best = min(vo, key=lambda k: vo[k][col])
                met = "met" if vo[best][col] <= lim else "NOT met"
                parts.append(f"{label} {vo[best][col]:.3g} {unit} ({best}) <= {lim}: {met}")
            print("  issue 12 targets, best VO: " + "; ".join(parts))
        if key == "intel":
            ok_t = vo[best_t]["local_cm"] <= CSM_PLICP_INTEL[0]
            ok_r = vo[best_r]["local_deg"] <= CSM_PLICP_INTEL[1]
            print(
                f"  vs CSM PLICP {CSM_PLICP_INTEL[0]} cm / {CSM_PLICP_INTEL[1]} deg: translation "
                f"{'met' if ok_t else 'NOT met'}, rotation {'met' if ok_r else 'NOT met'}; "
                f"rotation ratio {'met' if worst_ratio <= 0.3 else 'NOT met'}"
            )
    return out


SIM_WORLDS = ("dm-mapping", "real-quirks")


def _default_vo() -> tuple[str, ...]:
    from navscope.nav.solutions import DEFAULT_VO

    return DEFAULT_VO


def bench_sim(work: Path, guess: str, duration: float | None, seed: int, world: str = "dm-mapping") -> dict | None:
    try:
        from navscope.sim import simulate
    except ImportError as exc:
        print(f"\n{world}: skipped (the testbed navscope.sim is not available: {exc})")
        return None
    from navscope.evaluate import evaluate_run
    from navscope.nav import available_solutions, run_solutions
    from navscope.nav.solutions import MAP_VO

    t = time.perf_counter()
    ds = simulate(world, seed=seed, duration=duration)
    t_sim = time.perf_counter() - t
    # every solution that applies by default, and the local-map ones beside them
    names = [n for n, sol in available_solutions().items() if sol.applies(ds)]
    default = [n for n in names if not n.startswith("vo-") or n in _default_vo()]
    run = run_solutions(ds, work / world, solutions=[*default, *MAP_VO], guess_policy=guess)
    ev = evaluate_run(run)
    meta = json.loads((run / "run.json").read_text())
    n_pairs = max(len(ds.scans) - 1, 1)
    print(
        f"\n{world} (seed {seed}): {len(ds.scans)} scans, {ds.duration():.0f} s simulated in {t_sim:.1f} s; "
        f"{len(ds.events)} events; VO guess: {guess}"
    )
    print(_row("solution", ["RPE/s trans", "(median)", "RPE/s rot", "(median)", "ATE rmse", "ATE max", "ms/pair"]))
    print(_row("", ["rmse [cm]", "[cm]", "rmse [deg]", "[deg]", "[m]", "[m]", ""]))
    out = {}
    for name, e in ev["solutions"].items():
        if e.get("ate_m") is None:
            continue
        rpe = e["rpe"]["seconds"]
        tr_, rd_ = rpe.get("trans_m") or {}, rpe.get("rot_deg") or {}
        ms = 1000.0 * meta["timings_s"][name] / n_pairs if name.startswith("vo-") else float("nan")
        out[name] = {
            "rpe_cm": 100 * tr_.get("rmse", np.nan),
            "rpe_cm_median": 100 * tr_.get("median", np.nan),
            "rpe_deg": rd_.get("rmse", np.nan),
            "rpe_deg_median": rd_.get("median", np.nan),
            "ate_m": e["ate_m"]["rmse"],
            "ate_max_m": e["ate_m"]["max"],
            "ms_per_pair": ms,
        }
        r = out[name]
        print(
            _row(
                name,
                [
                    f"{r['rpe_cm']:.2f}",
                    f"{r['rpe_cm_median']:.2f}",
                    f"{r['rpe_deg']:.3f}",
                    f"{r['rpe_deg_median']:.3f}",
                    f"{r['ate_m']:.3f}",
                    f"{r['ate_max_m']:.3f}",
                    "" if np.isnan(ms) else f"{ms:.2f}",
                ],
            )
        )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--only",
        default="intel,fr079,dm-mapping,real-quirks",
        help="comma-separated: intel, fr079, dm-mapping, real-quirks",
    )
    ap.add_argument("--guess", default="robust", choices=["robust", "encoder", "constant-velocity", "none"])
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds of dm-mapping (default: all)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures as JSON here")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run directories here")
    args = ap.parse_args(argv)
    which = [w.strip() for w in args.only.split(",") if w.strip()]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for w in which:
            if w in REAL:
                results[w] = bench_real(w, work, args.guess)
            elif w in SIM_WORLDS:
                results[w] = bench_sim(work, args.guess, args.duration, args.seed, w)
            else:
                print(f"unknown benchmark {w!r}", file=sys.stderr)
                return 2
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
