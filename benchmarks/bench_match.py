"""Speed of the scan-matching core, per variant, against a plain numpy + scipy cKDTree point-to-point ICP.

Prints, per variant, the median microseconds per scan pair and pairs per second on the real logs in
../shared/data (Intel Research Lab: 180 beams; FR079: 360 beams) and on synthetic 1081-beam scans, all
single-threaded, and the ratio against the baseline run in this process on the same pairs. Also compares the
nearest-neighbour search methods of the core (angular order, kd-tree, grid, brute force).

Also, per real log: the robust guess policy's cost against the encoder policy on the same pairs (all pairs, and
the pairs where its hypotheses agree and one match is made), and ``navscope.match`` on one pair from Python
against the same pair inside ``navscope.odometry`` (medians of the per-call wall time and of the core's per-pair
time, which includes preparing the model scan). Speed ratios are measured in this process, alternating.

With ``--csm DIR`` (a checkout of github:AndreaCensi/csm you fetched; Debian's libgsl-dev), Censi's CSM is
built there with -O3 and run beside navscope on the same scans and first guesses in alternating rounds, its
time and accuracy against the same relations (benchmarks/_csm.py says how); without it, nothing is said about
CSM.

Usage: .venv/bin/python benchmarks/bench_match.py [--pairs N] [--quick] [--csm DIR] [--csm-rounds N]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import navscope
from navscope.dataset import Scans

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

# Targets from the issue
TARGET_RATIO = 20.0
TARGET_ROBUST_COST = 1.3  # robust policy per pair vs encoder policy, where the hypotheses agree
TARGET_MATCH_COST = 1.3  # navscope.match per pair vs the same pair inside odometry
TARGET_NN_DIST_360_US = 100.0
TARGET_CSM_RATIO = 3.0  # plicp-at and interp-at against CSM PLICP (-O3), measured in the same run (--csm)


# ------------------------------------------------------------------------------------------------ data
def read_flaser(path: Path, max_scans: int) -> tuple[Scans, np.ndarray]:
    """Minimal CARMEN FLASER reader: ranges and raw odometry (beams evenly over 180 degrees from -90)."""
    ranges, odom, t = [], [], []
    with open(path, errors="replace") as f:
        for line in f:
            if not line.startswith("FLASER"):
                continue
            tok = line.split()
            n = int(tok[1])
            r = np.array(tok[2 : 2 + n], dtype=float)
            rest = tok[2 + n :]
            odom.append([float(rest[3]), float(rest[4]), float(rest[5])])
            t.append(float(rest[6]))
            ranges.append(r)
            if len(ranges) >= max_scans:
                break
    nb = len(ranges[0])
    ranges = [r for r in ranges if len(r) == nb]
    sc = Scans(
        t=np.arange(len(ranges), dtype=float),
        ranges=np.vstack(ranges),
        angle_min=-math.pi / 2,
        angle_increment=math.pi / nb,
        range_min=0.01,
        range_max=40.0,
    )
    return sc, np.array(odom[: len(ranges)])


def odom_increments(odom: np.ndarray) -> np.ndarray:
    """Relative pose of odometry sample k in the frame of sample k-1."""
    a, b = odom[:-1], odom[1:]
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    dth = np.arctan2(np.sin(b[:, 2] - a[:, 2]), np.cos(b[:, 2] - a[:, 2]))
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, dth])


def synthetic_1081(n_scans: int, seed: int = 0) -> tuple[Scans, np.ndarray]:
    """1081 beams over 270 degrees (a UTM-30LX-like scanner) ray-cast in a room with obstacles, along an
    elliptic loop (8 cm and about 0.9 degrees per scan), with 1 cm range noise. Returns the scans and the
    true increments."""
    rng = np.random.default_rng(seed)
    walls = [((0, 0), (20, 0)), ((20, 0), (20, 12)), ((20, 12), (0, 12)), ((0, 12), (0, 0)),
             ((6, 3.5), (8, 3.5)), ((8, 3.5), (8, 5)), ((8, 5), (6, 5)), ((6, 5), (6, 3.5)),
             ((12, 6.5), (13.5, 7)), ((13.5, 7), (12.5, 8)), ((12.5, 8), (12, 6.5)), ((3, 9), (5, 9))]  # fmt: skip
    seg = np.array([[*a, *b] for a, b in walls], dtype=float)
    nb, fov = 1081, math.radians(270)
    ang = -fov / 2 + np.arange(nb) * fov / (nb - 1)
    poses = []
    s = 0.0
    for _ in range(n_scans):
        x, y = 10 + 7 * math.cos(s), 6 + 4 * math.sin(s)
        th = math.atan2(4 * math.cos(s), -7 * math.sin(s))
        poses.append((x, y, th))
        s += 0.08 / math.hypot(7 * math.sin(s), 4 * math.cos(s))
    ranges = np.empty((n_scans, nb))
    for k, (px, py, pth) in enumerate(poses):
        d = np.stack([np.cos(ang + pth), np.sin(ang + pth)], axis=1)  # (B, 2)
        p, e = seg[:, :2], seg[:, 2:] - seg[:, :2]  # (S, 2)
        den = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])
        w = p[None, :, :] - np.array([px, py])[None, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = (w[..., 0] * (-e[None, :, 1]) - w[..., 1] * (-e[None, :, 0])) / den
            uu = (d[:, None, 0] * w[..., 1] - d[:, None, 1] * w[..., 0]) / den
        ok = (tt > 0) & (uu >= 0) & (uu <= 1) & np.isfinite(tt)
        r = np.where(ok, tt, np.inf).min(axis=1)
        ranges[k] = r + rng.normal(0, 0.01, nb)
    sc = Scans(t=np.arange(n_scans) * 0.025, ranges=ranges, angle_min=-fov / 2, angle_increment=fov / (nb - 1),
               range_min=0.05, range_max=30.0)  # fmt: skip
    P = np.array(poses)
    return sc, odom_increments(P)


# -------------------------------------------------------------------------------------------- baseline
def numpy_icp(data: np.ndarray, model: np.ndarray, guess: np.ndarray, dmax: float = 0.5, eps: float = 1e-4,
              max_iter: int = 100) -> tuple[np.ndarray, int]:  # fmt: skip
    """Plain point-to-point ICP: cKDTree nearest neighbour, static gate, closed-form 2D fit.
    Returns the pose and the number of iterations."""
    tree = cKDTree(model)
    x, y, th = guess
    it = 0  # iterations run, the last one included (returned)
    for _ in range(max_iter):
        it += 1
        c, s = math.cos(th), math.sin(th)
        tp = data @ np.array([[c, s], [-s, c]]) + (x, y)
        d, j = tree.query(tp)
        keep = d <= dmax
        if keep.sum() < 3:
            break
        p, m = data[keep], model[j[keep]]
        pm, mm = p.mean(0), m.mean(0)
        pc, mc = p - pm, m - mm
        sxx, sxy = (pc[:, 0] * mc[:, 0]).sum(), (pc[:, 0] * mc[:, 1]).sum()
        syx, syy = (pc[:, 1] * mc[:, 0]).sum(), (pc[:, 1] * mc[:, 1]).sum()
        nth = math.atan2(sxy - syx, sxx + syy)
        c, s = math.cos(nth), math.sin(nth)
        nx, ny = mm[0] - (c * pm[0] - s * pm[1]), mm[1] - (s * pm[0] + c * pm[1])
        step = math.hypot(nx - x, ny - y)
        dth = abs(math.atan2(math.sin(nth - th), math.cos(nth - th)))
        x, y, th = nx, ny, nth
        if step < eps and dth < eps:
            break
    return np.array([x, y, th]), it


def baseline_us(scans: Scans, guesses: np.ndarray, n_pairs: int) -> tuple[float, np.ndarray, float]:
    """(median us per pair, poses, median iterations) of the numpy baseline."""
    pts = [scans.points(k) for k in range(n_pairs + 1)]
    pts = [p[np.isfinite(p[:, 0])] for p in pts]
    times, out, iters = [], [], []
    for k in range(1, n_pairs + 1):
        t0 = time.perf_counter()
        pose, it = numpy_icp(pts[k], pts[k - 1], guesses[k - 1])
        times.append(time.perf_counter() - t0)
        out.append(pose)
        iters.append(it)
    return float(np.median(times) * 1e6), np.array(out), float(np.median(iters))


# ------------------------------------------------------------------------------------------------ core
def core_run(scans: Scans, guesses: np.ndarray, variant: str, **params) -> tuple[float, float, dict]:
    """(median us per pair as the core measures it, wall-clock us per pair incl. Python, diagnostics); one
    sweep unless given, so that the wall time is the matcher's (navscope.odometry would otherwise estimate the
    scanner's interlace from the guesses first)."""
    params.setdefault("sweeps", 1)
    t0 = time.perf_counter()
    o = navscope.odometry(scans, variant, guesses, **params)
    wall = (time.perf_counter() - t0) * 1e6 / max(len(scans) - 1, 1)
    return float(np.median(o.diagnostics["time_us"])), wall, o.diagnostics


def subset(scans: Scans, n: int) -> Scans:
    return Scans(t=scans.t[:n], ranges=scans.ranges[:n], angle_min=scans.angle_min,
                 angle_increment=scans.angle_increment, range_min=scans.range_min, range_max=scans.range_max)  # fmt: skip


def run_dataset(name: str, scans: Scans, guesses: np.ndarray, n_pairs: int) -> dict:
    n_pairs = min(n_pairs, len(scans) - 1)
    sc = subset(scans, n_pairs + 1)
    g = guesses[:n_pairs]
    base, base_poses, base_it = baseline_us(sc, g, n_pairs)
    print(f"\n== {name}: {n_pairs} pairs, {sc.n_beams} beams; numpy+cKDTree point-to-point baseline "
          f"(dmax 0.5 m, eps 1e-4 as nn-dist): {base:8.1f} us/pair ({1e6 / base:7.0f} pairs/s, {base_it:.0f} iterations)")  # fmt: skip
    print(f"  {'variant':12s} {'us/pair':>9s} {'pairs/s':>9s} {'wall us':>9s} {'x faster':>9s} "
          f"{'iters':>6s} {'conv %':>7s} {'resid mm':>9s}")  # fmt: skip
    res = {}
    for v in navscope.VARIANTS:
        med, wall, d = core_run(sc, g, v)
        res[v] = med
        print(f"  {v:12s} {med:9.1f} {1e6 / med:9.0f} {wall:9.1f} {base / med:9.1f} "
              f"{np.median(d['iterations']):6.0f} {100 * np.mean(d['converged']):7.1f} "
              f"{1000 * np.nanmedian(d['residual']):9.2f}")  # fmt: skip
    # agreement of nn-dist with the baseline (same algorithm family): median pose difference
    o = navscope.odometry(sc, "nn-dist", g, sweeps=1)
    rel = o.relative
    dpos = np.hypot(*(rel[:, :2] - base_poses[:, :2]).T)
    print(f"  nn-dist vs baseline: median |dt| {1000 * np.median(dpos):.3f} mm, "
          f"median |dtheta| {np.degrees(np.median(np.abs(rel[:, 2] - base_poses[:, 2]))):.4f} deg")  # fmt: skip
    print("  nearest-neighbour search inside nn-dist (us/pair):", end="")
    for m in ("angular", "kdtree", "grid", "brute"):
        med, _, _ = core_run(sc, g, "nn-dist", nn_search=m)
        res[f"nn-dist/{m}"] = med
        print(f"  {m} {med:.1f}", end="")
    print()
    res["baseline"] = base
    return res


def policy_and_api(name: str, scans: Scans, guesses: np.ndarray, n_pairs: int, rounds: int = 3) -> dict:
    """Robust vs encoder policy per pair, and navscope.match vs the same pair inside odometry."""
    n_pairs = min(n_pairs, len(scans) - 1)
    sc = subset(scans, n_pairs + 1)
    g = guesses[:n_pairs]
    pts = [np.ascontiguousarray(sc.points(k)) for k in range(n_pairs + 1)]
    out: dict = {}
    print(f"  guess policy and API cost ({n_pairs} pairs, median of per-pair core times, min over {rounds} rounds):")
    for v in ("plicp-at", "nn-dist"):
        enc_t, rob_t, agree_t, enc_agree_t, match_t = [], [], [], [], []
        for _ in range(rounds):
            e = navscope.odometry(sc, v, g, guess_policy="encoder", sweeps=1).diagnostics
            r = navscope.odometry(sc, v, g, guess_policy="robust", sweeps=1).diagnostics
            one = np.asarray(r["hypotheses"]) == 1
            enc_t.append(np.median(e["time_us"]))
            rob_t.append(np.median(r["time_us"]))
            agree_t.append(np.median(np.asarray(r["time_us"])[one]))
            enc_agree_t.append(np.median(np.asarray(e["time_us"])[one]))
            walls = []
            for k in range(1, n_pairs + 1):
                t0 = time.perf_counter()
                navscope.match(pts[k], pts[k - 1], v, guess=g[k - 1])
                walls.append(time.perf_counter() - t0)
            match_t.append(np.median(walls) * 1e6)
        multi = float(np.mean(~one))
        rob_all = min(rob_t) / min(enc_t)
        rob_agree = min(agree_t) / min(enc_agree_t)
        api = min(match_t) / min(enc_t)
        out[v] = {"robust_all": rob_all, "robust_agree": rob_agree, "match_vs_odometry": api, "multi": multi}
        print(f"    {v:9s} robust / encoder: {rob_all:.2f}x over all pairs ({100 * multi:.1f} % matched more than "
              f"once), {rob_agree:.2f}x where they agree (target <= {TARGET_ROBUST_COST}); navscope.match "
              f"{min(match_t):.1f} us vs {min(enc_t):.1f} us inside odometry: {api:.2f}x (target <= "
              f"{TARGET_MATCH_COST})")  # fmt: skip
    return out


def nn_micro(scans: Scans) -> None:
    """Nearest-neighbour search alone: ns per query (index build included), one scan against the next."""
    a = scans.points(0)
    b = scans.points(1)
    b = b[np.isfinite(b[:, 0])]
    print(f"  nearest() alone, {len(b)} queries on {np.isfinite(a[:, 0]).sum()} points (ns/query, build incl.):",
          end="")  # fmt: skip
    ref = None
    for m in ("angular", "kdtree", "grid", "brute"):
        idx, dist, ns = navscope.icp.matching.nearest(a, b, m, repeats=20)
        if ref is None:
            ref = dist
        assert np.allclose(dist, ref), m
        print(f"  {m} {ns:.0f}", end="")
    tree_t = []
    for _ in range(5):
        t0 = time.perf_counter()
        cKDTree(a[np.isfinite(a[:, 0])]).query(b)
        tree_t.append(time.perf_counter() - t0)
    print(f"  | scipy cKDTree {1e9 * min(tree_t) / len(b):.0f}")


def csm_comparison(src: Path, rounds: int) -> bool:
    """CSM PLICP and ICP beside plicp-at, interp-at and plicp-map on the real logs (benchmarks/_csm.py); the targets."""
    import _csm

    print(f"\n== CSM, built from {src} with {' '.join(_csm.BUILD_FLAGS)}")
    bins = _csm.build(src)
    ok = True
    logs = (
        ("intel", DATA / "intel-lab" / "intel.clf", DATA / "intel-lab" / "intel.relations", 0.001),
        ("fr079", DATA / "fr079" / "fr079.clf", DATA / "fr079" / "fr079.relations", 0.1),
    )
    for name, log, rel, tol in logs:
        if not log.exists():
            print(f"  {name}: {log} not found, skipped")
            continue
        r = _csm.compare(name, log, rel, bins, rounds=rounds, tol=tol)
        ref = r["methods"]["csm-plicp"]
        print(
            f"  {name}: {r['pairs']} pairs; CSM's JSON reading and writing {r['json_pipe_s']:.2f} s taken off its time"
        )
        print(
            f"    {'method':10s} {'us/pair':>9s} {'CSM PLICP /':>12s} {'local cm':>9s} {'local deg':>10s} {'all m':>7s}"
        )
        for m, v in r["methods"].items():
            ratio = ref["us_per_pair"] / v["us_per_pair"]
            print(
                f"    {m:10s} {v['us_per_pair']:9.1f} {ratio:11.2f}x {v['local_cm']:9.2f} {v['local_deg']:10.3f} "
                f"{v['all_m']:7.3f}"
            )
        csm_rounds = np.asarray(ref["rounds_s"]) - r["json_pipe_s"]
        for v in ("plicp-at", "interp-at"):
            per_round = csm_rounds / np.asarray(r["methods"][v]["rounds_s"])
            med = float(np.median(per_round))
            good = med >= TARGET_CSM_RATIO
            ok &= good
            print(
                f"    {v} against CSM PLICP per round: {', '.join(f'{x:.2f}x' for x in per_round)}; median {med:.2f}x "
                f"(target >= {TARGET_CSM_RATIO:.0f}x): {'ok' if good else 'MISSED'}"
            )
        beats = [
            v
            for v in _csm.NAVSCOPE_METHODS
            if all(r["methods"][v][k] < ref[k] for k in ("local_cm", "local_deg", "all_m"))
        ]
        print(f"    a variant ahead of CSM PLICP on all three figures: {', '.join(beats) or 'none'}")
    return ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5000, help="scan pairs per dataset (default 5000: all of Intel)")
    ap.add_argument("--quick", action="store_true", help="500 pairs per dataset")
    ap.add_argument("--csm", type=Path, default=None, help="a checkout of github:AndreaCensi/csm to build and compare")
    ap.add_argument("--csm-rounds", type=int, default=3, help="alternating rounds of the CSM comparison")
    args = ap.parse_args(argv)
    n = 500 if args.quick else args.pairs
    results = {}
    for name, path in (("intel", DATA / "intel-lab" / "intel.clf"), ("fr079", DATA / "fr079" / "fr079.clf")):
        if not path.exists():
            print(f"\n== {name}: {path} not found, skipped")
            continue
        sc, odom = read_flaser(path, n + 1)
        results[name] = run_dataset(name, sc, odom_increments(odom), n)
        nn_micro(sc)
        results[name]["policy"] = policy_and_api(name, sc, odom_increments(odom), min(n, 500))
    sc, inc = synthetic_1081(min(n, 300) + 1)
    results["synthetic-1081"] = run_dataset("synthetic-1081 (270 deg, 1 cm noise)", sc, inc, min(n, 300))
    nn_micro(sc)

    print("\n== targets")
    ok = True
    for name, r in results.items():
        slowest = max(navscope.VARIANTS, key=lambda k: r[k])
        for label, v in (("nn-dist (same algorithm)", "nn-dist"), ("slowest variant", slowest)):
            ratio = r["baseline"] / r[v]
            good = ratio >= TARGET_RATIO
            ok &= good
            print(f"  {name:16s} {label:25s} {v:12s} {r[v]:8.1f} us -> {ratio:6.1f}x the baseline "
                  f"(target >= {TARGET_RATIO:.0f}x): {'ok' if good else 'MISSED'}")  # fmt: skip
    for name, r in results.items():
        for v, c in r.get("policy", {}).items():
            good = c["robust_agree"] <= TARGET_ROBUST_COST and c["match_vs_odometry"] <= TARGET_MATCH_COST
            ok &= good
            print(
                f"  {name:16s} {v:9s} robust policy {c['robust_agree']:.2f}x where hypotheses agree, navscope.match "
                f"{c['match_vs_odometry']:.2f}x odometry's per pair (targets <= 1.3x): {'ok' if good else 'MISSED'}"
            )
    if "fr079" in results:
        v = results["fr079"]["nn-dist"]
        good = v <= TARGET_NN_DIST_360_US
        ok &= good
        print(f"  nn-dist on 360 beams: {v:.1f} us/pair (target <= {TARGET_NN_DIST_360_US:.0f}): "
              f"{'ok' if good else 'MISSED'}")  # fmt: skip
    if args.csm is None:
        print("  CSM: not compared (give --csm DIR, a checkout of github:AndreaCensi/csm, to measure it here)")
    else:
        ok &= csm_comparison(args.csm, args.csm_rounds)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
