"""Singularity identification scored against the testbed's event log on generated worlds, on real logs against
their relations, and timed.

Worlds: ``navscope.sim.generate`` worlds of every kind (office, warehouse, maze, corridor-rich). The detector
thresholds (their numeric values: k, the bars, the windows) were set on the five built-in worlds
(dm-mapping, corridor, round-room, box-room, slippery) in earlier rounds and left as they were; the generated
worlds of seeds 0-5 of each kind served to develop the generator. This benchmark uses seeds from 100 on
(eventful) and from 200 on (benign). No threshold value was tuned on them; a few of them (corridor-rich 101
and 104, warehouse 200, maze 200) were looked at while the rules were written (a baseline must exist before
the disagreement is judged; a single pair just over the bar is no singularity), so they are not blind. The
rule that a disagreement moving towards agreement is no departure was found and checked on development worlds
(``--eventful-seed 300 --benign-seed 300 --worlds 8 --benign 8``: seeds 300-301 of each kind), never on these.

Prints, pooled over the eventful worlds: precision, recall, onset latency and cause accuracy per detector
(ground-truth, meta-data, fused; see navscope.singularity.score for how events map to causes, which
events each solution is expected to show, and the ground-truth detections a motion stressor explains). Precision
is shown both ways, side by side: "lenient" counts a detection in a fast turn or under a large guess that the
true motion confirms as explained, "strict" counts it as a false positive; on the benign worlds (no contact, no faults), the meta-data
false alarms (meta-data singularities the ground-truth detector does not confirm) per 100 s per solution; with the
real logs (../shared/data, skipped when absent), the meta-data
detector (run without any reference) scored per solution against the per-pair reference built from the scans
(``navscope reference``: precision beside its chance level, recall, recall on gross spans; with the tail model of
a heavy-tailed solution's errors and without it), each indicator's ROC over the scored pairs (area, and the true
and false positive rates at its threshold and at half of it) and, for each abnormal span no detection found, the
indicator strongest over it, and how many scans after a found span's first abnormal pair the first alarm over it
came (median, per cause named); the incident count with each
incident's cause, and the time of ``detect_run`` against ``run_solutions`` on the same log; and the online
monitor's update time per scan (wall and CPU time: on a shared machine the wall time also counts the waits
for a core) against the same monitor with batch window statistics (a median and MAD of the whole window each
step, as before), measured in this run. Then the targets, met or not.

    .venv/bin/python benchmarks/bench_singularity.py            # 32 eventful + 40 benign worlds, real logs
    .venv/bin/python benchmarks/bench_singularity.py --quick    # 8 + 2 worlds of 45 s, no real logs
        [--worlds N] [--benign N] [--max-duration S] [--no-real] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navscope.nav import run_solutions
from navscope.sim import simulate
from navscope.sim.generate import KINDS, generate_world
from navscope.singularity import SingularityMonitor, detect_run
from navscope.singularity._rundir import load_run
from navscope.singularity.meta import monitor_inputs

KEYS = (
    "true_positives",
    "detections",
    "unscored",
    "found",
    "expected_events",
    "named",
    "cause_correct",
    "matched",
    "stressor_explained",
)
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _add(acc: dict, s: dict) -> None:
    for k in KEYS:
        acc[k] = acc.get(k, 0) + int(s.get(k) or 0)
    acc.setdefault("latencies_s", []).extend(s.get("latencies_s") or [])


def _fmt(acc: dict) -> dict:
    d, tp = acc.get("detections", 0), acc.get("true_positives", 0)
    f, e = acc.get("found", 0), acc.get("expected_events", 0)
    lat = acc.get("latencies_s") or []
    return {
        "precision": tp / d if d else None,
        # strict: without the ground-truth detections explained only by a motion stressor the truth confirms
        "precision_strict": (tp - acc.get("stressor_explained", 0)) / d if d else None,
        "recall": f / e if e else None,
        "latency_median_s": float(np.median(lat)) if lat else None,
        "cause_accuracy": acc.get("named", 0) / f if f else None,
        "detections": d,
        "expected": e,
        "found": f,
    }


def _worlds(n: int, base: int, benign: bool, max_duration: float) -> list:
    out = []
    for k in range(n):
        kind = KINDS[k % len(KINDS)]
        seed = base + k // len(KINDS)
        out.append((kind, seed, generate_world(seed, kind, benign=benign, max_duration=max_duration)))
    return out


def _monitor_timing(run: Path, sol: str) -> dict:
    """us per online update, incremental windows vs batch numpy statistics over the same rows."""
    from navscope.singularity import _window
    from navscope.singularity._common import robust_center_scale

    rd = load_run(run)
    rows = []
    for kw in monitor_inputs(rd, sol):
        kw = dict(kw)
        kw.pop("vo_inc")  # a live system hands the row; the monitor computes the VO increment
        rows.append(kw)

    def timed() -> tuple[float, float]:
        best, best_cpu = float("inf"), float("inf")
        for _ in range(3):
            mon = SingularityMonitor(sol, mount=rd.laser_mount)
            t, c = time.perf_counter(), time.process_time()
            for kw in rows:
                mon.update(**kw)
            best = min(best, (time.perf_counter() - t) / len(rows) * 1e6)
            best_cpu = min(best_cpu, (time.process_time() - c) / len(rows) * 1e6)
        return best, best_cpu

    inc, inc_cpu = timed()
    orig = _window.Window.stats

    def batch(self, floor: float = 0.0):
        if not self.s:
            return 0.0, float(floor), 0
        m, s = robust_center_scale(np.fromiter(self.fifo, float), floor)
        return m, s, len(self.s)

    _window.Window.stats = batch  # type: ignore[method-assign]
    try:
        bat, bat_cpu = timed()
    finally:
        _window.Window.stats = orig  # type: ignore[method-assign]
    return {
        "rows": len(rows),
        "incremental_us": inc,
        "batch_us": bat,
        "incremental_cpu_us": inc_cpu,
        "batch_cpu_us": bat_cpu,
    }


def _cpu() -> float:
    """CPU seconds of this process and its finished children (worker processes), all threads."""
    import resource

    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _auc(score: np.ndarray, label: np.ndarray) -> float | None:
    """Area under the ROC curve of ``score`` for ``label`` (the Mann-Whitney statistic, ties counted half)."""
    pos, neg = score[label], score[~label]
    if not pos.size or not neg.size:
        return None
    from scipy.stats import rankdata

    r = rankdata(np.concatenate([pos, neg]))
    return float((r[: pos.size].sum() - pos.size * (pos.size + 1) / 2) / (pos.size * neg.size))


def _indicator_roc(rd, ref, sc_sol: dict, sol: str, tilt, events: list) -> dict:
    """Per indicator of the meta-data detector, over the solution's scored pairs: ROC area of its strength for
    the pair being abnormal (against the per-pair reference, by the score's own bars), the share of abnormal
    and of normal pairs where it reaches the detector's threshold (strength 1) and half of it, and, for each
    abnormal span no detection found, the indicator strongest over the span (with the tolerances)."""
    from navscope.evaluate import pairs_against_reference
    from navscope.singularity._batch import _Table
    from navscope.singularity.meta import monitor_arrays
    from navscope.singularity.monitor import MonitorParams
    from navscope.singularity.pairs import abnormal_spans, pair_ratio

    table_sol = sol if sol in rd.diagnostics else ("vo-plicp-at" if "vo-plicp-at" in rd.diagnostics else None)
    tr = rd.file_order.get(sol) or rd.trajectories.get(sol)
    if table_sol is None or tr is None:
        return {}
    cols = monitor_arrays(rd, table_sol, tilt)
    if cols is None:
        return {}
    tb = _Table(cols, MonitorParams(), tuple(rd.laser_mount))
    meta = (rd.run.get("solution_meta") or {}).get(sol) or {}
    jp = pairs_against_reference(tr, ref, sol, meta.get("variant"))
    ratio = pair_ratio(jp.err, jp.scored_t, jp.scored_r, sc_sol["bar_t_m"], sc_sol["bar_r_deg"])
    scored = jp.scored_t | jp.scored_r
    t_ref = np.asarray(ref.pairs["t_s"], dtype=float)
    t_prev = np.asarray(ref.pairs["t_prev_s"], dtype=float)
    # the table's rows are the same consecutive pairs (by the later scan's stamp)
    k = np.searchsorted(t_ref, tb.t) if np.all(np.diff(t_ref) >= 0) else None
    if k is None:
        order = np.argsort(t_ref, kind="stable")
        k = order[np.clip(np.searchsorted(t_ref[order], tb.t), 0, len(order) - 1)]
    k = np.clip(k, 0, len(t_ref) - 1)
    same = np.abs(t_ref[k] - tb.t) < 1e-6
    lab = (ratio[k] > 1.0) & scored[k] & same
    use = scored[k] & same
    strengths = {name: np.nan_to_num(np.asarray(v, dtype=float)) for name, v in tb.ind.items()}
    strengths.update({f"disagreement-{n}": np.nan_to_num(np.asarray(v, dtype=float)) for n, v in tb.dis.items()})
    out: dict = {"indicators": {}, "missed_by": {}}
    for name, st in strengths.items():
        s, y = st[use], lab[use]
        out["indicators"][name] = {
            "auc": _auc(s, y),
            "tpr_at_1": float(np.mean(s[y] >= 1.0)) if y.any() else None,
            "fpr_at_1": float(np.mean(s[~y] >= 1.0)) if (~y).any() else None,
            "tpr_at_half": float(np.mean(s[y] >= 0.5)) if y.any() else None,
            "fpr_at_half": float(np.mean(s[~y] >= 0.5)) if (~y).any() else None,
        }
    spans = abnormal_spans(t_ref, t_prev, ratio, scored)
    mine = [e for e in events if e.solution == sol and "meta-data" in e.detectors]
    dets = [(float(e.t_start_s), float(e.t_end_s)) for e in mine]
    # lead time: scans from a found span's first abnormal pair to the first alarm over it, per cause named
    dt = float(np.median(np.diff(np.sort(t_ref)))) if t_ref.size > 1 else 0.1
    lags: dict[str, list[float]] = {}
    for sp in spans:
        over = [e for e in mine if e.t_start_s <= sp["t_end"] + 2.0 and e.t_end_s >= sp["t_start"] - 0.5]
        if over:
            first = min(over, key=lambda e: e.t_start_s)
            lags.setdefault(first.cause, []).append((float(first.t_start_s) - sp["t_start"]) / max(dt, 1e-6))
    out["lead_scans"] = {c: {"median": float(np.median(v)), "n": len(v), "scans": v} for c, v in lags.items()}
    for sp in spans:
        if any(a <= sp["t_end"] + 2.0 and b >= sp["t_start"] - 0.5 for a, b in dets):
            continue
        m = (tb.t >= sp["t_start"] - 0.5) & (tb.t <= sp["t_end"] + 2.0)
        if not m.any():
            continue
        best = max(strengths, key=lambda n: float(np.max(strengths[n][m])))
        peak = float(np.max(strengths[best][m]))
        key = best if peak >= 0.5 else "(none >= 0.5)"
        out["missed_by"][key] = out["missed_by"].get(key, 0) + 1
    return out


def _real(name: str, tmp: Path) -> dict | None:
    """A real log: the run, the per-pair reference built from its scans, the meta-data detector (no reference
    given to it) scored against the reference per solution with the chance precision, with and without the
    tail model for heavy-tailed solutions; the indicators' ROC against the same abnormal pairs; the time of
    the detector against the run's in this process."""
    from navscope.reference import build_reference, read_reference
    from navscope.singularity.detect import tilt_series
    from navscope.singularity.pairs import score_against_pairs

    clf = {"intel": DATA / "intel-lab" / "intel.clf", "fr079": DATA / "fr079" / "fr079.clf"}[name]
    rel = clf.with_suffix(".relations")
    if not clf.is_file() or not rel.is_file():
        print(f"{name}: real log not present in {DATA}, skipped")
        return None
    t, c = time.perf_counter(), _cpu()
    run = run_solutions(clf, tmp / name)
    t_run, c_run = time.perf_counter() - t, _cpu() - c
    t, c = time.perf_counter(), _cpu()
    res = detect_run(run)
    t_det, c_det = time.perf_counter() - t, _cpu() - c
    t = time.perf_counter()
    build_reference(run, relations=rel)
    t_ref = time.perf_counter() - t
    ref = read_reference(run)
    rd = load_run(run)
    events = list(res.events)
    scores = {
        "tail-aware sigma (the default)": score_against_pairs(events, rd, ref, tail=False),
        "tail model": score_against_pairs(events, rd, ref, tail=True),
    }
    causes: dict[str, int] = {}
    for i in res.incidents:
        causes[i.cause] = causes.get(i.cause, 0) + 1
    row: dict = {
        "run_seconds": t_run,
        "detect_seconds": t_det,
        "reference_seconds": t_ref,
        "ratio": t_det / t_run,
        "run_cpu": c_run,
        "detect_cpu": c_det,
        "cpu_ratio": c_det / c_run,
        "incidents": len(res.incidents),
        "singularities": len(res.events),
        "incident_causes": causes,
        "reference": ref.summary.headline(),
        "scores": {k: v["detectors"]["meta-data"] for k, v in scores.items()},
    }
    f = lambda v: "  -  " if v is None else f"{v:5.2f}"  # noqa: E731
    print(
        f"{name}: run {t_run:.1f} s ({c_run:.1f} CPU s), singularities {t_det:.1f} s ({c_det:.1f} CPU s; ratio "
        f"{t_det / t_run:.2f}, CPU {c_det / c_run:.2f}); reference {t_ref:.1f} s; "
        f"{len(res.incidents)} incidents from {len(res.events)} singularities {causes}\n    {row['reference']}"
    )
    for how, d in row["scores"].items():
        print(f"  meta-data detector against the per-pair reference ({how}):")
        print(f"    {'solution':15s} {'judged by':10s} {'P':>5s} {'chance':>6s} {'R':>5s} {'R gross':>7s} "
              f"{'det':>4s} {'spans':>5s} {'gross':>5s} {'bar mm':>7s} {'bar deg':>7s} heavy")  # fmt: skip
        for sol, v in list(d["solutions"].items()) + [("(all)", d["overall"])]:
            heavy = v.get("heavy_tailed") or {}
            print(
                f"    {sol:15s} {v.get('judged_by_matcher', '-'):10s} {f(v['precision'])} {f(v['chance_precision']):>6s} "
                f"{f(v['recall'])} {f(v['gross_recall']):>7s} {v['detections']:4d} {v['spans']:5d} "
                f"{v['gross_spans']:5d} {1000 * v.get('bar_t_m', float('nan')):7.1f} "
                f"{v.get('bar_r_deg', float('nan')):7.2f} {'t' if heavy.get('t') else ''}{'r' if heavy.get('r') else ''}"
            )
    tilt = tilt_series(rd)
    roc: dict = {}
    per = row["scores"]["tail-aware sigma (the default)"]["solutions"]
    for sol, v in per.items():
        roc[sol] = _indicator_roc(rd, ref, v, sol, tilt, events)
    row["roc"] = roc
    print("  per indicator over scored pairs (abnormal by the default bars): AUC, TPR / FPR at strength 1 and 0.5")
    for sol, r in roc.items():
        inds = r.get("indicators") or {}
        txt = ", ".join(
            f"{n} {f(x['auc'])} ({f(x['tpr_at_1'])}/{f(x['fpr_at_1'])}; {f(x['tpr_at_half'])}/{f(x['fpr_at_half'])})"
            for n, x in sorted(inds.items(), key=lambda kv: -(kv[1]["auc"] or 0))[:4]
        )
        print(f"    {sol:15s} {txt}")
        if r.get("missed_by"):
            print(f"    {'':15s} spans not found, by the strongest indicator over them: {r['missed_by']}")
        if r.get("lead_scans"):
            lead = ", ".join(f"{c} {v['median']:+.1f} ({v['n']})" for c, v in sorted(r["lead_scans"].items()))
            print(f"    {'':15s} first alarm after a found span's first abnormal pair, median scans per cause: {lead}")
    mt = row["monitor_timing"] = _monitor_timing(run, "vo-plicp-at")
    print(
        f"    online monitor update on {name}: {mt['incremental_us']:.1f} us per scan, "
        f"{mt['incremental_cpu_us']:.1f} CPU us (batch window statistics {mt['batch_us']:.1f} us, "
        f"{mt['batch_cpu_us']:.1f} CPU us)"
    )
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 eventful + 2 benign worlds of 45 s, no real logs")
    ap.add_argument("--worlds", type=int, default=None, help="eventful generated worlds (default 32; quick 8)")
    ap.add_argument(
        "--benign",
        type=int,
        default=None,
        help="benign generated worlds (default 40: 10 seeds of each kind, as issue 21 asks; quick 2)",
    )
    ap.add_argument(
        "--max-duration", type=float, default=None, help="simulated seconds per world (default 75; quick 45)"
    )
    ap.add_argument("--no-real", action="store_true", help="skip the Intel and FR079 logs")
    ap.add_argument(
        "--eventful-seed",
        type=int,
        default=100,
        help="first seed of the eventful worlds (default 100: the scoring worlds; 300 on: development worlds)",
    )
    ap.add_argument(
        "--benign-seed",
        type=int,
        default=200,
        help="first seed of the benign worlds (default 200: the scoring worlds; 300 on: development worlds)",
    )
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    nw = a.worlds if a.worlds is not None else (8 if a.quick else 32)
    nb = a.benign if a.benign is not None else (2 if a.quick else 40)
    dur = a.max_duration if a.max_duration is not None else (45.0 if a.quick else 75.0)
    real = not (a.quick or a.no_real)
    pooled: dict = {}
    per_sol: dict = {}
    trials = []
    t0 = time.perf_counter()
    benign_rows = []
    timing = None
    longest: tuple[int, Path] | None = None
    f = lambda v: "  -  " if v is None else f"{v:5.2f}"  # noqa: E731
    with tempfile.TemporaryDirectory(prefix="bench-sing-") as tmpd:
        tmp = Path(tmpd)
        for kind, seed, g in _worlds(nw, a.eventful_seed, False, dur):
            ts = time.perf_counter()
            ds = simulate(g.text, seed=0)
            run = run_solutions(ds, tmp / f"{kind}-{seed}")
            td = time.perf_counter()
            res = detect_run(run, score=True, dataset=ds)
            t_detect = time.perf_counter() - td
            n_rows = len(load_run(run).diagnostics.get("vo-plicp-at", {}).get("t", ()))
            if longest is None or n_rows > longest[0]:
                longest = (n_rows, run)
            kinds: dict[str, int] = {}
            for e in ds.events:
                kinds[e.kind] = kinds.get(e.kind, 0) + 1
            row = {
                "world": g.world.name,
                "events": kinds,
                "incidents": len(res.incidents),
                "singularities": len(res.events),
                "seconds": round(time.perf_counter() - ts, 2),
                "detect_seconds": round(t_detect, 3),
            }
            for det, d in res.score["detectors"].items():
                _add(pooled.setdefault(det, {}), d["overall"])
                row[det] = _fmt({**d["overall"]})
                for sol, s in d["solutions"].items():
                    _add(per_sol.setdefault(det, {}).setdefault(sol, {}), s)
            trials.append(row)
            gg, m = row["ground-truth"], row["meta-data"]
            print(
                f"{g.world.name:22s} {len(ds.events):3d} events, {row['incidents']:3d} incidents "
                f"({row['singularities']:3d} singularities) | gt P {f(gg['precision'])} (strict "
                f"{f(gg['precision_strict'])}) R {f(gg['recall'])} | "
                f"meta P {f(m['precision'])} R {f(m['recall'])} | {row['seconds']:.1f} s (detect {t_detect:.2f} s)",
                flush=True,
            )
        for kind, seed, g in _worlds(nb, a.benign_seed, True, dur):
            ds = simulate(g.text, seed=0)
            run = run_solutions(ds, tmp / f"benign-{kind}-{seed}")
            res = detect_run(run, score=True, dataset=ds)
            span = float(ds.ground_truth.t[-1] - ds.ground_truth.t[0])
            alarms: dict[str, int] = {}
            confirmed: dict[str, int] = {}
            trailing: dict[str, int] = {}
            meta = [e for e in res.events if "meta-data" in e.detectors]
            for e in meta:
                # an alarm the ground truth confirms (the solution's error departed from its own baseline)
                # is a real failure of that solution, not a false alarm
                d = confirmed if "ground-truth" in e.detectors else alarms
                d[e.solution] = d.get(e.solution, 0) + 1
                # of the others, those within the scoring's tolerances (-0.5 / +2 s) of a confirmed failure of
                # the same solution: the same failure split in two windows (its recovery), said beside
                if "ground-truth" not in e.detectors and any(
                    c.solution == e.solution
                    and "ground-truth" in c.detectors
                    and c.t_start_s - 0.5 <= e.t_end_s
                    and e.t_start_s <= c.t_end_s + 2.0
                    for c in meta
                ):
                    trailing[e.solution] = trailing.get(e.solution, 0) + 1
            contact = sum(1 for e in ds.events if e.kind == "contact")
            benign_rows.append(
                {
                    "world": g.world.name,
                    "seconds": span,
                    "alarms": alarms,
                    "confirmed": confirmed,
                    "trailing": trailing,
                    "contacts": contact,
                    "incidents": [(i.cause, round(i.t_start_rel_s, 1), list(i.solutions)) for i in res.incidents],
                }
            )
            print(
                f"{g.world.name:22s} benign {span:.0f} s, {contact} contacts: "
                f"meta-data false alarms {alarms or 'none'}, "
                f"confirmed by the ground truth {confirmed or 'none'}",
                flush=True,
            )
        if longest is not None:
            timing = _monitor_timing(longest[1], "vo-plicp-at")
        real_rows = {}
        if real:
            for name in ("intel", "fr079"):
                r = _real(name, tmp)
                if r is not None:
                    real_rows[name] = r
    print()
    ff = lambda v: "   -  " if v is None else f"{v:6.3f}"  # noqa: E731
    print(
        f"{'detector':13s} {'solution':15s} {'P lenient':>9s} {'strict':>7s} {'recall':>7s} {'lat.med':>7s} "
        f"{'cause':>6s} {'det':>5s} {'found/expected':>15s}"
    )
    summary: dict = {}
    for det in ("ground-truth", "meta-data", "fused"):
        rows = [("(all)", pooled.get(det, {}))] + sorted(per_sol.get(det, {}).items())
        summary[det] = {}
        for sol, acc in rows:
            r = _fmt(acc)
            summary[det][sol] = r
            if sol != "(all)" and not r["detections"] and not r["expected"]:
                continue
            print(
                f"{det:13s} {sol:15s} {ff(r['precision']):>9s} {ff(r['precision_strict']):>7s} {ff(r['recall']):>7s} "
                f"{ff(r['latency_median_s']):>7s} "
                f"{ff(r['cause_accuracy']):>6s} {r['detections']:5d} {r['found']:7d}/{r['expected']:<7d}"
            )
    worst = 0.0
    per100: dict[str, float] = {}
    tot_s = sum(b["seconds"] for b in benign_rows) or 1.0
    for b in benign_rows:
        for sol, n in b["alarms"].items():
            per100[sol] = per100.get(sol, 0.0) + n
    per100 = {s: 100.0 * n / tot_s for s, n in per100.items()}
    worst = max(per100.values()) if per100 else 0.0
    apart: dict[str, float] = dict(per100)
    for b in benign_rows:
        for sol, n in b.get("trailing", {}).items():
            apart[sol] -= 100.0 * n / tot_s
    print(
        f"\nbenign worlds ({len(benign_rows)}, {tot_s:.0f} s): meta-data false alarms (not confirmed by the ground "
        f"truth) per 100 s per solution "
        f"{ {s: round(v, 2) for s, v in sorted(per100.items())} or 'none' }; without those within -0.5 / +2 s of a "
        f"confirmed failure of the same solution (the scoring's tolerances: the same failure in two windows) "
        f"{ {s: round(v, 2) for s, v in sorted(apart.items())} or 'none' }"
    )
    if timing:
        print(
            f"online monitor update: {timing['incremental_us']:.1f} us per scan, {timing['incremental_cpu_us']:.1f} "
            f"CPU us (batch window statistics {timing['batch_us']:.1f} us, "
            f"{timing['batch_us'] / timing['incremental_us']:.1f}x) over {timing['rows']} rows"
        )
    g, m, fu = summary["ground-truth"]["(all)"], summary["meta-data"]["(all)"], summary["fused"]["(all)"]
    checks = [
        ("ground truth: precision (lenient) >= 0.9", g["precision"], 0.9, True),
        ("ground truth: precision (strict) >= 0.9", g["precision_strict"], 0.9, True),
        ("ground truth: recall >= 0.95", g["recall"], 0.95, True),
        ("meta-data alone: precision >= 0.85", m["precision"], 0.85, True),
        ("meta-data alone: recall >= 0.8", m["recall"], 0.8, True),
        ("cause accuracy (fused) >= 0.9", fu["cause_accuracy"], 0.9, True),
        ("benign: <= 1 meta alarm / 100 s / solution", worst, 1.0, False),
    ]
    if timing:
        checks.append(("online monitor update <= 100 us (wall)", timing["incremental_us"], 100.0, False))
        checks.append(("online monitor update <= 100 us (CPU)", timing["incremental_cpu_us"], 100.0, False))
    for name, r in real_rows.items():
        per = r["scores"]["tail-aware sigma (the default)"]["solutions"]
        for sol, v in per.items():
            if sol.startswith("vo-"):
                checks.append((f"{name} {sol}: precision >= 0.8", v["precision"], 0.8, True))
                checks.append((f"{name} {sol}: recall >= 0.6", v["recall"], 0.6, True))
                checks.append((f"{name} {sol}: recall on gross spans >= 0.95", v["gross_recall"], 0.95, True))
            elif sol in ("encoder", "ins"):
                checks.append((f"{name} {sol}: precision >= 0.7", v["precision"], 0.7, True))
        lags = [x for ro in r["roc"].values() for v in (ro.get("lead_scans") or {}).values() for x in v["scans"]]
        if lags:
            checks.append((f"{name}: alarm <= 1 scan after a span starts (median)", float(np.median(lags)), 1.0, False))
        checks.append((f"{name}: detect_run <= 0.5 x run_solutions (wall, in-process)", r["ratio"], 0.5, False))
    print()
    for name, v, thr, higher in checks:
        ok = v is not None and (v >= thr if higher else v <= thr)
        verdict = "not measured" if v is None else ("met" if ok else "NOT met")
        print(f"target {name:48s} measured {ff(v)}  {verdict}")
    print(f"\n{len(trials)} eventful + {len(benign_rows)} benign worlds in {time.perf_counter() - t0:.1f} s")
    if a.json:
        a.json.write_text(
            json.dumps(
                {
                    "trials": trials,
                    "benign": benign_rows,
                    "summary": summary,
                    "real": real_rows,
                    "monitor_timing": timing,
                },
                indent=1,
                default=float,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
