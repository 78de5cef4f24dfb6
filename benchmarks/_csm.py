"""Censi's CSM, measured beside navscope in the same run (``bench_match.py --csm DIR``).

``DIR`` is a checkout of github:AndreaCensi/csm (fetched by the user; never part of this repository). It is
built here with CMake into ``DIR/build-navscope``: ``-DCMAKE_BUILD_TYPE=Release -DCMAKE_C_FLAGS="-O3
-D_GNU_SOURCE"`` (the feature macro declares ``strdup`` to the bundled json-c, whose pointers are truncated
to 32 bits without it, a crash on the first scan); it needs Debian's ``libgsl-dev``.

Both matchers get the same scans and the same first guesses (the raw odometry's increments; navscope with
``guess_policy = encoder``), one log at a time, in alternating rounds. CSM's ``sm2`` reads and writes JSON
laser data; its matching time is its wall time less that of ``json_pipe`` over the same file (reading and
writing the same JSON, the part of ``sm2`` that is not matching), both the median of the rounds. navscope's
time is ``navscope.odometry``'s on the same scans, single-threaded, with the sweeps ``navscope run`` gives the
log (2 for FR079's interlaced scanner). Accuracy: each method's chained
trajectory imported into a navscope run of the log and evaluated against the relations file (local
relations and all), so that both are judged by one metric.
"""

from __future__ import annotations

import json
import math
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import navscope
from navscope.trajectory import Trajectory, poses_at, relative, write_tum

BUILD_FLAGS = ["-DCMAKE_BUILD_TYPE=Release", "-DCMAKE_C_FLAGS=-O3 -D_GNU_SOURCE"]
CSM_METHODS = {
    "csm-plicp": ["-restart", "0"],
    "csm-icp": ["-restart", "0", "-use_point_to_line_distance", "0"],
}
NAVSCOPE_METHODS = ("plicp-at", "interp-at", "plicp-map")
# method -> (variant, extra IcpParams): plicp-map is vo-plicp-map (plicp-at against a local map of keyframes)
NAVSCOPE_PARAMS: dict[str, tuple[str, dict]] = {
    "plicp-at": ("plicp-at", {}),
    "interp-at": ("interp-at", {}),
    "plicp-map": ("plicp-at", {"map": "local"}),
}


def build(src: Path) -> Path:
    """Build sm2 and json_pipe from the checkout ``src``; returns the folder of the binaries."""
    out = src / "build-navscope"
    out.mkdir(exist_ok=True)
    subprocess.run(["cmake", str(src), *BUILD_FLAGS], cwd=out, check=True, capture_output=True)
    subprocess.run(["make", "-j2", "sm2", "json_pipe"], cwd=out, check=True, capture_output=True)
    return out / "sm"


def write_json(ds, guesses_from: np.ndarray, path: Path) -> None:
    """The log's scans as CSM laser data, each with the odometry pose at its stamp (CSM's first guess is the
    odometry's increment between two scans, navscope's encoder guess)."""
    sc = ds.scans
    th = [float(x) for x in sc.angles]
    valid = sc.valid_mask()
    with path.open("w", encoding="utf-8") as f:
        for k in range(len(sc)):
            d = {
                "nrays": sc.n_beams,
                "min_theta": th[0],
                "max_theta": th[-1],
                "theta": th,
                "readings": [float(r) if ok else None for r, ok in zip(sc.ranges[k], valid[k])],
                "valid": [int(ok) for ok in valid[k]],
                "odometry": [float(v) for v in guesses_from[k]],
                "estimate": [float(v) for v in guesses_from[k]],
                "timestamp": [int(math.floor(sc.t[k])), int(round((sc.t[k] % 1) * 1e6)) % 1_000_000],
            }
            f.write(json.dumps(d) + "\n")


def _timed(cmd: list[str], stdin: Path | None = None, stdout: Path | None = None) -> float:
    t0 = time.perf_counter()
    if stdin is not None and stdout is not None:
        with stdin.open("rb") as i, stdout.open("wb") as o:
            subprocess.run(cmd, check=True, stdin=i, stdout=o, stderr=subprocess.DEVNULL)
    else:
        subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def _chain(stats: Path, t: np.ndarray) -> Trajectory:
    """CSM's per-pair results (``x``: the second scan in the first's frame) chained from the identity."""
    rel = [json.loads(line)["x"] for line in stats.read_text(encoding="utf-8").splitlines() if line.strip()]
    return Trajectory.from_increments(t[: len(rel) + 1], np.asarray(rel, dtype=float))


def compare(name: str, log: Path, relations: Path, bins: Path, rounds: int = 3, tol: float = 0.001) -> dict:
    """Time and accuracy of CSM PLICP, CSM ICP and navscope's plicp-at, interp-at and plicp-map on one log."""
    from navscope.evaluate import evaluate_run
    from navscope.nav import run_solutions

    ds = navscope.load(log)
    sc = ds.scans
    odo = poses_at(ds.odom.t, ds.odom.poses, sc.t)
    guesses = relative(odo[:-1], odo[1:])
    # the sweeps `navscope run` gives an interlaced scanner (FR079's), from the same estimate
    from navscope.icp.interlace import estimate_interlace

    sweeps = int(estimate_interlace(ds)["sweeps"])
    times: dict[str, list[float]] = {m: [] for m in (*CSM_METHODS, *NAVSCOPE_METHODS, "json_pipe")}
    trajs: dict[str, Trajectory] = {}
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        js = tmp / f"{name}.json"
        write_json(ds, odo, js)
        for _ in range(rounds):  # alternating: one of each per round
            times["json_pipe"].append(_timed([str(bins / "json_pipe")], js, tmp / "pipe.json"))
            for m, opts in CSM_METHODS.items():
                st = tmp / f"{m}.stats"
                cmd = [str(bins / "sm2"), "-in", str(js), "-out", str(tmp / f"{m}.json"), "-out_stats", str(st), *opts]
                times[m].append(_timed(cmd))
                trajs[m] = _chain(st, sc.t)
            for v in NAVSCOPE_METHODS:
                t0 = time.perf_counter()
                variant, extra = NAVSCOPE_PARAMS[v]
                res = navscope.odometry(
                    sc, variant=variant, guesses=guesses, guess_policy="encoder", sweeps=sweeps, **extra
                )
                times[v].append(time.perf_counter() - t0)
                trajs[v] = Trajectory(sc.t.copy(), np.asarray(res.poses, dtype=float))
        imports = []
        for m, tr in trajs.items():
            p = tmp / f"{m}.tum"
            write_tum(tr, p)
            imports.append(f"{m.replace('-', '_')}={p}")
        rd = run_solutions(log, tmp / "RUN", solutions="encoder", imports=imports)
        ev = evaluate_run(rd, relations=relations, relations_tol=tol)
    pipe = float(np.median(times["json_pipe"]))
    n = len(sc) - 1
    out: dict = {"pairs": n, "json_pipe_s": pipe, "methods": {}}
    for m in (*CSM_METHODS, *NAVSCOPE_METHODS):
        wall = float(np.median(times[m]))
        match_s = max(wall - pipe, 1e-9) if m in CSM_METHODS else wall
        sol = ev["solutions"].get(m.replace("-", "_"), {})
        rel = sol.get("relations") or {}
        out["methods"][m] = {
            "us_per_pair": 1e6 * match_s / n,
            "rounds_s": times[m],
            "local_cm": _get(rel, "local", "trans_m", "mean", scale=100.0),
            "local_deg": _get(rel, "local", "rot_deg", "mean"),
            "all_m": _get(rel, "all", "trans_m", "mean"),
        }
    return out


def _get(d: dict, *keys: str, scale: float = 1.0) -> float:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return float("nan")
        d = d[k]
    return float(d) * scale if isinstance(d, (int, float)) else float("nan")
