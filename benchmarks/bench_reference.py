"""The per-pair reference built from the scans (``navscope reference``): how good it is, and how fast.

Simulated (the truth known): the six built-in worlds and generated worlds of every kind, eventful and benign
(seeds from 400 on: the scoring rules' thresholds were set on seeds 1-3 of each kind and the built-in worlds,
not on these). Per world and pooled: the reference's per-pair error against the truth (p50 / p90 / p99, mm), the
share of pairs whose translation, whose heading, and of which neither is judged (the reference judges each
component on its own: a corridor's axis leaves its heading judged), and of the pairs whose translation error
exceeds 5 mm the share not judged in translation (target: >= 80 % of those, while at most 5 % of all pairs are;
the heading alike beyond 0.1 deg, stated). The corridor and the round room are built to be
degenerate (a corridor's axis, a round room's rotation): most of their pairs are rightly not scored, and the
5 % share is stated without them as well.

Real logs (../shared/data, skipped when absent): Intel and FR079 with their relations: the twins' agreement, the
share not scored and why, the relations checked against their own end scans (FR079's stamps matched to scans
within 0.1 s: they are approximate, a median 34 ms from the nearest scan) (median relation-vs-match floor,
contradicted), the 5-fold held-out relations against that floor (target: within 0.5 mm), and the time of
``build_reference`` against ``run_solutions`` on the same log in this process (target: at most 3x).

    .venv/bin/python benchmarks/bench_reference.py              # built-in + 12 generated worlds, real logs
    .venv/bin/python benchmarks/bench_reference.py --quick      # 3 built-in + 4 generated worlds of 40 s, no real logs
        [--worlds N] [--max-duration S] [--no-real] [--no-sim] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navscope.io import load
from navscope.nav import run_solutions
from navscope.reference import ReferenceOptions, build_reference, read_reference
from navscope.rundir import load_run
from navscope.sim import simulate
from navscope.sim.generate import KINDS, generate_world
from navscope.trajectory import relative

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
BUILTIN = ("box-room", "corridor", "dm-mapping", "real-quirks", "round-room", "slippery")
DEGENERATE = ("corridor", "round-room")
SOLUTIONS = "ground-truth,encoder,vo-plicp-at,vo-interp-at"
BAD_M = 0.005
BAD_DEG = 0.1


def _simulated(name: str, world, tmp: Path, duration: float | None) -> dict:
    ds = simulate(world, seed=1, duration=duration)
    rd = run_solutions(ds, tmp / name, solutions=SOLUTIONS)
    build_reference(rd)
    ref = read_reference(rd)
    assert ref is not None
    gt = load_run(rd).poses_at_stamps("ground-truth", ref.trajectory.t)
    e = relative(relative(gt[:-1], gt[1:]), ref.relative("primary"))
    err = np.hypot(e[:, 0], e[:, 1])
    err_deg = np.degrees(np.abs(e[:, 2]))
    scored = np.asarray(ref.pairs["scored"], bool)
    st, sr = np.asarray(ref.pairs["scored_t"], bool), np.asarray(ref.pairs["scored_r"], bool)
    bad = err > BAD_M
    return {
        "world": name,
        "pairs": int(err.size),
        "err": err,
        "err_deg": err_deg,
        "scored": scored,
        "scored_t": st,
        "scored_r": sr,
        "unscored_t": float(1.0 - st.mean()),
        "unscored_r": float(1.0 - sr.mean()),
        "judged_nothing": float((~st & ~sr).mean()),
        "p50_mm": float(np.percentile(err, 50) * 1e3),
        "p90_mm": float(np.percentile(err, 90) * 1e3),
        "p99_mm": float(np.percentile(err, 99) * 1e3),
        "scored_p99_mm": float(np.percentile(err[scored], 99) * 1e3) if scored.any() else float("nan"),
        "unscored": float(1.0 - scored.mean()),
        "bad": int(bad.sum()),
        "bad_caught": float((~st[bad]).mean()) if bad.any() else float("nan"),
        "twin_p50_mm": ref.summary.twin_mm.p50,
    }


def _real(name: str, log: Path, relations: Path, tmp: Path, tol: float) -> dict | None:
    if not log.is_file():
        return None
    ds = load(log)
    t0 = time.perf_counter()
    rd = run_solutions(ds, tmp / f"RUN-{name}")
    t_run = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = build_reference(
        rd, relations=relations if relations.is_file() else None, options=ReferenceOptions(relations_tol_s=tol)
    )
    t_ref = time.perf_counter() - t0
    out = {
        "log": name,
        "pairs": s.n_pairs,
        "twin_mm": s.twin_mm.to_dict(),
        "twin_deg": s.twin_deg.to_dict(),
        "unscored": s.share_unscored,
        "unscored_t": s.share_unscored_t,
        "unscored_r": s.share_unscored_r,
        "judged_nothing": s.share_judged_nothing,
        "why_not": s.why_not,
        "run_s": t_run,
        "reference_s": t_ref,
        "ratio": t_ref / t_run,
        "stages_s": s.time_s,
    }
    if s.relations is not None:
        out["relations"] = s.relations.to_dict()
        out["relations"].pop("contradicted")
    if s.held_out is not None:
        out["held_out"] = s.held_out.to_dict()
    return out


def _mm(v: np.ndarray, q: float) -> str:
    return f"{1e3 * np.percentile(v, q):.2f}" if v.size else "-"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--worlds", type=int, default=None, help="generated worlds (default 12; quick 4)")
    ap.add_argument("--max-duration", type=float, default=None)
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--no-sim", action="store_true", help="only the real logs")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    n_gen = a.worlds if a.worlds is not None else (4 if a.quick else 12)
    dur = a.max_duration if a.max_duration is not None else (40.0 if a.quick else 90.0)
    builtin = BUILTIN[:3] if a.quick else BUILTIN
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        for w in () if a.no_sim else builtin:
            rows.append(_simulated(w, w, tmp, dur if a.quick else None))
            print(f"  simulated {w}", file=sys.stderr, flush=True)
        for k in range(0 if a.no_sim else n_gen):
            kind = KINDS[k % len(KINDS)]
            benign = (k // len(KINDS)) % 2 == 1
            seed = 400 + k
            g = generate_world(seed, kind, benign=benign, max_duration=dur)
            name = f"{kind}-{seed}{'-benign' if benign else ''}"
            rows.append(_simulated(name, g.text, tmp, None))
            print(f"  simulated {name}", file=sys.stderr, flush=True)
        real = []
        if not a.no_real and not a.quick:
            # FR079's relation stamps are approximate (its README): a median 34 ms from the nearest scan
            for name, log, rel, tol in (
                ("intel", DATA / "intel-lab" / "intel.clf", DATA / "intel-lab" / "intel.relations", 1e-3),
                ("fr079", DATA / "fr079" / "fr079.clf", DATA / "fr079" / "fr079.relations", 0.1),
            ):
                r = _real(name, log, rel, tmp, tol)
                if r is None:
                    print(f"  {name}: {log} absent, skipped", file=sys.stderr)
                else:
                    real.append(r)

    print("\nreference against the truth, per pair (simulated; not judged: in translation / in heading / neither)")
    print(
        f"{'world':28s} {'pairs':>6s} {'p50 mm':>7s} {'p90 mm':>7s} {'p99 mm':>7s} {'scored p99':>10s} "
        f"{'not judged t / r / neither':>27s} {'> 5 mm':>6s} {'caught':>6s}"
    )
    for r in rows:
        print(
            f"{r['world']:28s} {r['pairs']:6d} {r['p50_mm']:7.2f} {r['p90_mm']:7.2f} {r['p99_mm']:7.2f} "
            f"{r['scored_p99_mm']:10.2f} {100 * r['unscored_t']:9.1f}% {100 * r['unscored_r']:6.1f}% "
            f"{100 * r['judged_nothing']:6.1f}% {r['bad']:6d} {r['bad_caught']:6.2f}"
        )

    def pooled(key: str) -> np.ndarray:
        return np.concatenate([r[key] for r in rows] or [np.zeros(0)])

    err, err_deg = pooled("err"), pooled("err_deg")
    st, sr = pooled("scored_t").astype(bool), pooled("scored_r").astype(bool)
    nd = np.concatenate([np.full(r["pairs"], r["world"] not in DEGENERATE) for r in rows] or [np.zeros(0, bool)])
    bad, bad_r = err > BAD_M, err_deg > BAD_DEG
    caught = float((~st[bad]).mean()) if bad.any() else float("nan")
    caught_r = float((~sr[bad_r]).mean()) if bad_r.any() else float("nan")

    def share(m: np.ndarray) -> str:
        return f"{m.mean():.3f} of all, {m[nd].mean():.3f} without the corridor and the round room" if m.size else "-"

    print(
        f"pooled: {err.size} pairs, p50/p90/p99 {_mm(err, 50)} / {_mm(err, 90)} / {_mm(err, 99)} mm; pairs with a "
        f"translation error > 5 mm not judged in translation {caught:.3f} (target >= 0.80), heading error > "
        f"{BAD_DEG:g} deg not judged in heading {caught_r:.3f}"
    )
    print(f"  translation not judged: {share(~st)} (target <= 0.05)")
    print(f"  heading not judged:     {share(~sr)}")
    print(f"  neither judged:         {share(~st & ~sr)}")
    for r in real:
        print(f"\n{r['log']}: {r['pairs']} pairs")
        tm = r["twin_mm"]
        print(
            f"  twins agree per pair p50/p90/p99 {tm['p50']:.2f} / {tm['p90']:.2f} / {tm['p99']:.2f} mm; "
            f"not wholly scored {100 * r['unscored']:.1f} % ({', '.join(f'{k} {v}' for k, v in r['why_not'].items() if v)}); "
            f"not judged in translation {100 * r['unscored_t']:.1f} %, in heading {100 * r['unscored_r']:.1f} %, "
            f"neither {100 * r['judged_nothing']:.1f} %"
        )
        if "relations" in r:
            rl = r["relations"]
            print(
                f"  relations: {rl['n_checked']} of {rl['n_local']} local relations matched on their own end scans: "
                f"relation vs match median {rl['floor_median_mm']:.1f} mm / {rl['floor_median_deg']:.3f} deg; "
                f"within 1 cm {rl['fit_at_relation_median']:.2f} at the relation, {rl['fit_at_match_median']:.2f} at "
                f"the match; {rl['n_contradicted']} contradicted"
            )
        if "held_out" in r:
            h = r["held_out"]
            d = h["median_mm"] - h["floor_median_mm"]
            print(
                f"  held-out relations ({h['folds']}-fold, {h['n_relations']}): {h['median_mm']:.2f} mm against the "
                f"floor {h['floor_median_mm']:.2f} mm ({d:+.2f} mm; target within 0.5 mm: "
                f"{'met' if abs(d) <= 0.5 else 'NOT met'})"
            )
        print(
            f"  time: run_solutions {r['run_s']:.1f} s, build_reference {r['reference_s']:.1f} s: "
            f"{r['ratio']:.2f}x (target <= 3x: {'met' if r['ratio'] <= 3.0 else 'NOT met'}); stages {r['stages_s']}"
        )
    if a.json:
        doc = {
            "simulated": [
                {k: v for k, v in r.items() if k not in ("err", "err_deg", "scored", "scored_t", "scored_r")}
                for r in rows
            ],
            "pooled": {
                "caught_t": caught,
                "caught_r": caught_r,
                "unscored_t": float((~st).mean()),
                "unscored_t_non_degenerate": float((~st[nd]).mean()),
                "unscored_r": float((~sr).mean()),
                "judged_nothing": float((~st & ~sr).mean()),
                "judged_nothing_non_degenerate": float((~st & ~sr)[nd].mean()),
            },
            "real": real,
        }
        a.json.write_text(json.dumps(doc, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
