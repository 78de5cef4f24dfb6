"""The run report (navscope.report): its content, its size, and its behaviour on incomplete runs.

The fixture writes a run directory exactly per the contract (docs/architecture.md 3.4) from a synthetic drive through a
corridor and a room: ray-cast laser scans, trajectories of ground truth, encoder and VO solutions, the core's
diagnostics and iteration tables, errors, evaluation.json, singularities.json and a figure.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from navscope.dataset import Event
from navscope.errors import InputError
from navscope.icp.matching import DIAGNOSTIC_COLUMNS, ITERATION_COLUMNS, REASONS, VARIANTS
from navscope.rundir import RUN_FORMAT_VERSION
from navscope.trajectory import Trajectory, compose, relative, wrap_angle, write_tum

WALLS = [  # a corridor (x 0..20, y 0..2) opening into a room (x 20..30, y -4..8)
    [[0, 0], [20, 0], [20, -4], [30, -4], [30, 8], [20, 8], [20, 2], [0, 2], [0, 0]],
    [[24, 2], [25, 2], [25, 3], [24, 3], [24, 2]],  # a pillar
]
MOUNT = (0.2, 0.0, 0.0)
DIAG_COLUMNS = list(DIAGNOSTIC_COLUMNS)  # a fixture run's tables carry the core's columns
VO = [f"vo-{v}" for v in VARIANTS]


def _segments() -> np.ndarray:
    segs = []
    for poly in WALLS:
        for a, b in zip(poly[:-1], poly[1:]):
            segs.append([a[0], a[1], b[0], b[1]])
    return np.asarray(segs, dtype=float)


def ray_cast(laser_poses: np.ndarray, angles: np.ndarray, rmax: float, rng) -> np.ndarray:
    """Ranges (N, B) from each laser pose against the wall segments; no return = rmax; 1 cm quantisation."""
    segs = _segments()
    out = np.empty((laser_poses.shape[0], angles.size))
    for i0 in range(0, laser_poses.shape[0], 200):
        lp = laser_poses[i0 : i0 + 200]
        a = lp[:, 2:3] + angles[None, :]
        dx, dy = np.cos(a)[..., None], np.sin(a)[..., None]  # (n, B, 1)
        ox, oy = lp[:, 0][:, None, None], lp[:, 1][:, None, None]
        sx, sy = segs[:, 0], segs[:, 1]
        ex, ey = segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((sx - ox) * ey - (sy - oy) * ex) / den
            u = ((sx - ox) * dy - (sy - oy) * dx) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        t = np.where(hit, t, np.inf).min(axis=2)
        out[i0 : i0 + 200] = t
    out = out + rng.normal(0.0, 0.003, out.shape)
    out[~np.isfinite(out) | (out >= rmax)] = rmax
    return np.round(out, 2)


def ground_truth_path(n: int, dt: float) -> np.ndarray:
    """A drive along the corridor, then up into the room."""
    s = np.arange(n) * dt * 0.5
    poses = np.zeros((n, 3))
    leg1 = 23.0
    for i, d in enumerate(s):
        if d <= leg1:
            poses[i] = [1.0 + d, 1.0 + 0.05 * np.sin(d), 0.05 * np.cos(d)]
        else:
            e = d - leg1
            turn = min(1.0, e / 1.5)
            poses[i] = [1.0 + leg1 + 0.3 * turn, 1.0 + e, turn * np.pi / 2]
    poses[:, 2] = wrap_angle(poses[:, 2])
    return poses


def make_run(
    root: Path,
    n_scans: int = 300,
    beams: int = 181,
    figures: bool = True,
    evaluated: bool = True,
    singularities: bool = True,
    solutions: list[str] | None = None,
    seed: int = 0,
) -> Path:
    """Write a complete run directory (docs/architecture.md 3.4) from a synthetic drive."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(seed)
    run = Path(root)
    for sub in ("trajectories", "diagnostics", "iterations", "errors", "figures"):
        (run / sub).mkdir(parents=True, exist_ok=True)
    dt = 0.1
    t0 = 1000.0
    t = t0 + np.arange(n_scans) * dt
    gt = ground_truth_path(n_scans, dt)
    laser_gt = compose(gt, np.asarray(MOUNT))
    angles = np.linspace(-np.pi / 2, np.pi / 2, beams)
    ranges = ray_cast(laser_gt, angles, 20.0, rng)
    # a dropout window of no returns
    ranges[n_scans // 3 : n_scans // 3 + 3] = 20.0
    np.savez(
        run / "scans.npz",
        t=t,
        ranges=ranges.astype(np.float32),
        angle_min=angles[0],
        angle_increment=angles[1] - angles[0],
        range_min=0.05,
        range_max=20.0,
    )

    solutions = solutions or ["ground-truth", "encoder", *VO]
    k_hit = int(0.75 * n_scans)  # the wall contact: VO and encoder jump there
    inc_gt = relative(gt[:-1], gt[1:])
    trajs = {}
    for j, name in enumerate(solutions):
        if name == "ground-truth":
            poses = gt.copy()
        else:
            inc = inc_gt.copy()
            if name == "encoder":
                inc[:, 2] += 0.0015  # heading drift
                inc[k_hit : k_hit + 10, 0] += 0.03  # wheels turn against the wall
            else:
                inc += rng.normal(0, [0.002, 0.002, 0.0008], inc.shape)
                inc[k_hit, 1] += 0.15 + 0.05 * j
            poses = Trajectory.from_increments(t, inc, start=gt[0]).poses
        trajs[name] = Trajectory(t, poses, name=name)
        write_tum(trajs[name], run / "trajectories" / f"{name}.tum")

    enc_laser = compose(trajs["encoder"].poses, np.asarray(MOUNT)) if "encoder" in trajs else laser_gt
    guess = relative(enc_laser[:-1], enc_laser[1:])
    for name in [s for s in solutions if s.startswith("vo-")]:
        lp = compose(trajs[name].poses, np.asarray(MOUNT))
        est = relative(lp[:-1], lp[1:])
        m = n_scans - 1
        cols = {c: np.zeros(m) for c in DIAG_COLUMNS}
        cols["pair"] = np.arange(m)
        cols["converged"] = np.ones(m, dtype=bool)
        cols["reason"] = ["converged"] * m
        cols["iterations"] = rng.integers(4, 9, m)
        cols["n_points"] = np.full(m, beams)
        cols["n_candidates"] = np.full(m, beams - 5)
        cols["n_valid"] = rng.integers(140, 175, m)
        cols["n_valid"][k_hit - 1] = 40
        cols["reason"][k_hit - 1] = "max_iterations"
        cols["converged"][k_hit - 1] = False
        cols["reason"][5] = "degenerate"  # a reason the report once showed as "other"
        cols["converged"][5] = False
        cols["valid_ratio"] = cols["n_valid"] / beams
        cols["rejection_ratio"] = 1 - cols["valid_ratio"]
        cols["residual"] = np.abs(rng.normal(0.01, 0.002, m))
        cols["residual"][k_hit - 1] = 0.08
        corridor = gt[1:, 0] < 20
        cols["condition"] = np.where(corridor, 800.0, 20.0) * rng.uniform(0.8, 1.2, m)
        cols["eig0"], cols["eig1"], cols["eig2"] = np.full(m, 1.0), np.full(m, 10.0), np.full(m, 100.0)
        cols["weak_x"] = np.ones(m)
        cols["dmax"] = np.full(m, 0.3)
        cols["dx"], cols["dy"], cols["dtheta"] = est[:, 0], est[:, 1], est[:, 2]
        cols["guess_dx"], cols["guess_dy"], cols["guess_dtheta"] = guess[:, 0], guess[:, 1], guess[:, 2]
        cols["time_us"] = rng.uniform(50, 150, m)
        cols["t"] = t[1:]
        cols["t_prev"] = t[:-1]
        cols["weak_world_x"] = np.cos(gt[1:, 2])
        cols["weak_world_y"] = np.sin(gt[1:, 2])
        pq.write_table(pa.table(cols), run / "diagnostics" / f"{name}.parquet")
        its: dict[str, list] = {c: [] for c in (*ITERATION_COLUMNS, "t")}
        for p in range(m):
            n_it = int(cols["iterations"][p])
            for i in range(n_it):
                f = (i + 1) / n_it
                pose = guess[p] + f * (est[p] - guess[p])
                its["pair"].append(p)
                its["iteration"].append(i)
                its["n_candidates"].append(beams - 5)
                its["n_valid"].append(int(cols["n_valid"][p]) - (n_it - i))
                its["dmax"].append(0.5 - 0.2 * f)
                its["mean_dist"].append(0.05 * (1 - f) + 0.01)
                its["median_dist"].append(0.04 * (1 - f) + 0.01)
                its["step_dx"].append((est[p, 0] - guess[p, 0]) / n_it)
                its["step_dy"].append((est[p, 1] - guess[p, 1]) / n_it)
                its["step_dtheta"].append((est[p, 2] - guess[p, 2]) / n_it)
                its["x"].append(pose[0])
                its["y"].append(pose[1])
                its["theta"].append(pose[2])
                its["t"].append(t[p + 1])
        pq.write_table(pa.table(its), run / "iterations" / f"{name}.parquet")

    events = [
        Event("contact", float(t[k_hit]), float(t[k_hit + 10]), tuple(gt[k_hit]), 35.0, {"with": "wall", "unit": "N"}),
        Event(
            "laser_fault",
            float(t[n_scans // 3]),
            float(t[n_scans // 3 + 3]),
            tuple(gt[n_scans // 3]),
            1.0,
            {"fault": "dropout"},
        ),
    ]
    (run / "run.json").write_text(
        json.dumps(
            {
                "format_version": RUN_FORMAT_VERSION,
                "dataset": str((run / "dataset.mcap").resolve()),
                "dataset_format": "mcap",
                "world_name": "fixture-corridor",
                "seed": seed,
                "has_ground_truth": "ground-truth" in solutions,
                "solutions": solutions,
                "config": {"guess": "encoder"},
                "versions": {"navscope": "0.1.0", "python": "3"},
                "timings_s": dict.fromkeys(solutions, 0.1),
                "laser_mount": {"x_m": MOUNT[0], "y_m": MOUNT[1], "yaw_deg": float(np.degrees(MOUNT[2]))},
                "events": [e.to_dict() for e in events],
                "t0_s": float(t[0]),
                "world": yaml.safe_dump({"name": "fixture-corridor", "walls": WALLS}),
            },
            indent=1,
        )
    )

    if evaluated:
        ev = {"reference": "ground-truth", "align": "se2", "solutions": {}}
        for j, name in enumerate(solutions):
            if name == "ground-truth":
                continue
            rel_pose = relative(gt, trajs[name].poses)
            c, s = np.cos(gt[:, 2]), np.sin(gt[:, 2])
            ex, ey = trajs[name].poses[:, 0] - gt[:, 0], trajs[name].poses[:, 1] - gt[:, 1]
            err = {
                "t": t,
                "err_long_m": c * ex + s * ey,
                "err_lat_m": -s * ex + c * ey,
                "err_x_m": ex,
                "err_y_m": ey,
                "err_pos_m": np.hypot(ex, ey),
                "err_heading_deg": np.degrees(wrap_angle(rel_pose[:, 2])),
            }
            pq.write_table(pa.table(err), run / "errors" / f"{name}.parquet")
            e = err["err_pos_m"]
            stats = {
                "rmse": float(np.sqrt(np.mean(e**2))),
                "mean": float(e.mean()),
                "median": float(np.median(e)),
                "std": float(e.std()),
                "min": float(e.min()),
                "max": float(e.max()),
            }
            rpe = {
                "delta_frames": 1,
                "unit": "frames",
                "n": n_scans - 1,
                "trans_m": {"rmse": stats["rmse"] / 10, "mean": stats["mean"] / 10},
                "rot_deg": {"rmse": 0.01 * (1 + len(name)), "mean": 0.005 * (1 + len(name))},
            }
            ev["solutions"][name] = {
                "ate_m": stats,
                "rpe": {"frames": rpe},
                "kitti": {
                    "t_err_pct": 1.5 + j,
                    "r_err_deg_per_m": 0.02,
                    "n_segments": 10,
                    "lengths_m": [2.0, 4.0, 6.0, 8.0, 10.0],
                    "path_length_m": 20.0,
                },
                "relations": {},
                "completeness": 1.0,
                "errors": f"errors/{name}.parquet",
            }
        (run / "evaluation.json").write_text(json.dumps(ev, indent=1))

    if singularities:
        sing = []
        vo_names = [s for s in solutions if s.startswith("vo-")]
        for j, name in enumerate(vo_names[:3]):
            sing.append(
                {
                    "id": f"{name}-1",
                    "solution": name,
                    "t_start": float(t[k_hit - 1]),
                    "t_end": float(t[k_hit + 2]),
                    "t_peak": float(t[k_hit]),
                    "pose": [float(v) for v in gt[k_hit]],
                    "severity": 3.0 + j,
                    "level": "high",
                    "indicators": ["error_spike", "low_valid_ratio"],
                    "cause": "wall-contact",
                    "detectors": ["ground-truth", "meta-data"],
                    "details": {},
                }
            )
        if vo_names:
            k_c = n_scans // 5
            sing.append(
                {
                    "id": "corr-1",
                    "solution": vo_names[-1],
                    "t_start": float(t[k_c]),
                    "t_end": float(t[k_c + 20]),
                    "t_peak": float(t[k_c + 8]),
                    "pose": [float(v) for v in gt[k_c]],
                    "severity": 2.4,  # medium on the detectors' scale (2 to 4)
                    "level": "medium",
                    "indicators": ["condition"],
                    "cause": "degenerate-geometry",
                    "detectors": ["meta-data"],
                    "details": {"axis": "x", "direction_world": [1.0, 0.0]},
                }
            )
        if "encoder" in solutions:
            sing.append(
                {
                    "id": "enc-1",
                    "solution": "encoder",
                    "t_start": float(t[k_hit]),
                    "t_end": float(t[k_hit + 10]),
                    "t_peak": float(t[k_hit + 5]),
                    "pose": [float(v) for v in gt[k_hit]],
                    "severity": 0.7,
                    "level": "low",
                    "indicators": ["error_step"],
                    "cause": "wall-contact",
                    "detectors": ["ground-truth"],
                    "details": {},
                }
            )
        from navscope.base.jsonsafe import json_safe
        from navscope.singularity.incidents import build_incidents
        from navscope.singularity.records import Pose, Singularities, Singularity

        t0 = float(t[0])
        recs = [
            Singularity(
                id=e["id"],
                solution=e["solution"],
                t_start_s=e["t_start"],
                t_end_s=e["t_end"],
                t_peak_s=e["t_peak"],
                pose=Pose(e["pose"][0], e["pose"][1], float(np.degrees(e["pose"][2]))),
                severity=e["severity"],
                indicators=tuple(e["indicators"]),
                cause=e["cause"],
                detectors=tuple(e["detectors"]),
                details=e["details"],
                t_start_rel_s=e["t_start"] - t0,
                t_end_rel_s=e["t_end"] - t0,
            )
            for e in sing
        ]
        incidents = build_incidents(recs, t0, Trajectory(t, gt))
        doc = Singularities(tuple(incidents), tuple(recs), t0)
        (run / "singularities.json").write_text(json.dumps(json_safe(doc.to_dict()), indent=1))

    if figures:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3), dpi=80)
        for name, tr in trajs.items():
            ax.plot(tr.poses[:, 0], tr.poses[:, 1], label=name)
        ax.set_aspect("equal")
        ax.legend(fontsize=6)
        fig.savefig(run / "figures" / "trajectories.png")
        plt.close(fig)
    return run


# --------------------------------------------------------------------------------------------- tests
def _embedded_data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="navscope-data">(.*?)</script>', html, re.S)
    assert m, "the page embeds its data"
    return json.loads(m.group(1))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("run"), n_scans=300)


def test_report_is_self_contained_and_complete(small_run):
    from navscope.report import build_report

    calls: list[tuple[str, int, int]] = []
    path = build_report(small_run, figures=False, progress=lambda *a: calls.append(a))
    assert path == small_run / "report.html"
    # the package's one progress signature: stages named, each ends with done == total
    stages = [c[0] for c in calls]
    assert sorted(set(stages), key=stages.index) == ["drill-downs", "page"]
    for stage in ("drill-downs", "page"):
        last = [c for c in calls if c[0] == stage][-1]
        assert last[1] == last[2]
    assert calls[-1] == ("page", 1, 1) and max(c[2] for c in calls if c[0] == "drill-downs") > 0
    html = path.read_text(encoding="utf-8")
    # no network: no external scripts, styles, images or fetches
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "fetch(" not in html and "XMLHttpRequest" not in html
    sections = re.findall(r'<section id="section-([a-z]+)"', html)
    # the answer first; then metrics, maps, errors, timeline, testbed events
    assert sections == [
        "summary",
        "incidents",
        "metrics",
        "maps",
        "errors",
        "timeline",
        "events",
        "dataset",
        "figures",
        "model",
    ]
    for elem in (
        "summary-table",
        "summary-map",
        "timeline-slider",
        "timeline-play",
        "timeline-map",
        "timeline-series",
        "incident-table",
        "drilldown",
    ):
        assert f'id="{elem}"' in html
    data = _embedded_data(html)
    assert data["solutions"] == ["ground-truth", "encoder", *VO]
    assert data["dataset"]["world_name"] == "fixture-corridor"
    assert {s["name"] for s in data["dataset"]["streams"]} >= {"scans", "ground truth", "wheel encoders (odometry)"}
    assert [e["kind"] for e in data["events"]] == ["contact", "laser_fault"]
    assert len(data["walls"]) == len(_segments())  # from the world file recorded in run.json
    assert data["events"][0]["t_start"] == pytest.approx(0.1 * int(0.75 * 300), abs=1e-6)  # relative to the first scan
    # metrics table from evaluation.json
    m = data["metrics"]["headline"]
    keys = [c["key"] for c in m["columns"]]
    assert keys == ["ate_m.rmse", "kitti.t_err_pct", "kitti.r_err_deg_per_m", "completeness"]
    labels = {c["key"]: c["label"] for c in m["columns"]}
    assert labels["ate_m.rmse"] == "ATE rmse (m, se2 aligned)"  # the alignment said where the metric is shown
    assert labels["completeness"] == "completeness (%)"
    # KITTI over the lengths actually used: a short path's segments, labelled as such
    assert labels["kitti.t_err_pct"] == "KITTI (%, 2-10 m segments: the path is 20.000 m, KITTI's are 100-800 m)"
    assert [r["solution"] for r in m["rows"]] == ["encoder", *VO]
    ev = json.loads((small_run / "evaluation.json").read_text())
    assert m["rows"][0]["values"][0] == pytest.approx(ev["solutions"]["encoder"]["ate_m"]["rmse"])
    full = [c["key"] for c in data["metrics"]["all"]["columns"]]
    assert "ate_m.std" in full and "rpe.frames.rot_deg.rmse" in full and "rpe.frames.n" not in full
    # the reference and the first screen: one line per solution
    assert data["reference"]["kind"] == "ground truth"
    # best first: sorted by the ATE, the best one named and marked
    ates = {n: ev["solutions"][n]["ate_m"]["rmse"] for n in ["encoder", *VO]}
    assert [r["solution"] for r in data["summary"]] == sorted(ates, key=ates.get)
    assert data["reference"]["best_solution"] == min(ates, key=ates.get) == data["summary"][0]["solution"]
    assert [r["best"] for r in data["summary"]] == [True] + [False] * len(VO)
    worst = {r["solution"]: r["worst"] for r in data["summary"]}
    assert worst["vo-nn-at"]["id"] == worst["encoder"]["id"]  # the wall hit: one incident for every solution
    assert worst["vo-plicp-at"]["why"].startswith("the laser saw too little structure")  # its corridor is worse
    assert worst["vo-nn-at"]["t_start"] == pytest.approx(0.1 * (int(0.75 * 300) - 1), abs=1e-6)
    # heading errors in degrees, as the error table has them
    he = np.frombuffer(base64.b64decode(data["errors"]["encoder"]["y"]["err_heading_deg"]["b64"]), dtype="<f4")
    import pyarrow.parquet as pq

    raw = pq.read_table(small_run / "errors" / "encoder.parquet").column("err_heading_deg").to_numpy()
    assert np.nanmax(np.abs(he)) == pytest.approx(np.nanmax(np.abs(raw)), rel=1e-4)
    assert data["events"][0]["sentence"] == "Magnitude 35.0 N; with wall."
    # figure embedded as a data URI
    assert data["figures"][0]["name"] == "trajectories"
    assert data["figures"][0]["src"].startswith("data:image/png;base64,")
    png = (small_run / "figures" / "trajectories.png").read_bytes()
    assert base64.b64decode(data["figures"][0]["src"].split(",", 1)[1]) == png


def test_scans_are_stored_as_centimetres_and_decode_back(small_run):
    from navscope.report import collect_report_data

    data = collect_report_data(small_run)
    z = np.load(small_run / "scans.npz")
    sc = data["scans"]
    raw = np.frombuffer(base64.b64decode(sc["ranges_cm"]["b64"]), dtype="<u2").reshape(sc["ranges_cm"]["shape"])
    r = z["ranges"]
    valid = (r > z["range_min"]) & (r < z["range_max"])
    assert np.all(raw[~valid] == 0)
    np.testing.assert_allclose(raw[valid] / 100.0, r[valid], atol=0.0051)
    t = np.frombuffer(base64.b64decode(data["t"]["b64"]), dtype="<f4")
    np.testing.assert_allclose(t, z["t"] - z["t"][0], atol=1e-4)
    # poses at scan times agree with the TUM files
    gt = np.frombuffer(base64.b64decode(data["poses"]["ground-truth"]["b64"]), dtype="<f4").reshape(-1, 3)
    from navscope.trajectory import read_tum

    tr = read_tum(small_run / "trajectories" / "ground-truth.tum")
    np.testing.assert_allclose(gt, tr.poses, atol=1e-4)
    # meta-data lanes aligned with the scans: pair (k-1, k) at index k
    nv = np.frombuffer(base64.b64decode(data["series"]["vo-nn-at"]["n_valid"]["b64"]), dtype="<f4")
    import pyarrow.parquet as pq

    d = pq.read_table(small_run / "diagnostics" / "vo-nn-at.parquet").to_pydict()
    assert np.isnan(nv[0])
    np.testing.assert_array_equal(nv[1:], np.asarray(d["n_valid"], dtype=np.float32))
    # the reasons, packed as codes into data["reasons"], decode to the run's: every reason of the core
    # (degenerate included) has its own code, 0 is "no pair"
    code = np.frombuffer(base64.b64decode(data["series"]["vo-nn-at"]["reason"]["b64"]), dtype="<u1")
    assert code[0] == 0 and [data["reasons"][c] for c in code[1:]] == d["reason"]
    assert "degenerate" in d["reason"] and data["reasons"][1:-1] == list(REASONS)


def test_incidents_have_drilldowns_for_every_variant(small_run):
    from navscope.report import collect_report_data

    data = collect_report_data(small_run)
    marks = data["singularities"]  # every solution's window of every incident
    assert len(marks) == 5
    incidents = data["incidents"]
    assert [i["id"] for i in incidents] == ["I1", "I2"]
    assert incidents[0]["cause"] == "degenerate-geometry" and incidents[0]["axis"] == "x"
    wall = incidents[1]
    k_hit = int(0.75 * 300)
    assert wall["cause"] == "wall-contact" and wall["level"] == "high"
    assert wall["solutions"] == ["encoder", "vo-interp-at", "vo-nn-at", "vo-nn-dist"]
    assert wall["k"] == k_hit and wall["drill"] == f"k{k_hit}" and wall["worst_solution"] == "vo-interp-at"
    d = data["drills"][f"k{k_hit}"]
    assert d["k"] == k_hit
    assert set(d["variants"]) >= {"nn-at", "nn-dist", "interp-at", "interp-dist", "plicp-at"}
    # the convergence reference is the ground-truth relative pose of the laser between the two scans
    gt = np.loadtxt(small_run / "trajectories" / "ground-truth.tum")
    from navscope.trajectory import read_tum

    g = read_tum(small_run / "trajectories" / "ground-truth.tum").poses
    lp = compose(g, np.asarray(MOUNT))
    np.testing.assert_allclose(d["reference"], relative(lp[k_hit - 1], lp[k_hit]), atol=1e-6)
    assert gt.shape[0] == 300
    for name, v in d["variants"].items():
        assert "error" not in v, (name, v)
        assert len(v["trace"]["n_valid"]) == v["iterations"] >= 1
        assert len(v["err_t"]) == len(v["trace"]["n_valid"]) + 1  # iteration 0 = the guess
        pairs = np.frombuffer(base64.b64decode(v["corr_final"]["b64"]), dtype="<i2").reshape(-1, 3)
        assert pairs.shape[0] >= 0.5 * v["n_valid"], name  # correspondences at the final pose
        assert np.all((pairs[:, 0] >= 0) & (pairs[:, 0] < 181))
        assert np.all(np.abs(pairs[:, 1:]) < 2500)  # cm, inside the 20 m range and the room
    # the guess is the run's (encoder) guess for that pair
    import pyarrow.parquet as pq

    dg = pq.read_table(small_run / "diagnostics" / "vo-nn-at.parquet").to_pydict()
    np.testing.assert_allclose(
        d["guess"], [dg["guess_dx"][k_hit - 1], dg["guess_dy"][k_hit - 1], dg["guess_dtheta"][k_hit - 1]]
    )


def test_correspondences_are_the_cores_at_the_pose():
    """A scan matched with itself moved by a known pose: the drill-down's pairs are the core's own (every beam
    with itself at the final pose), packed as the page reads them."""
    from navscope.analysis import scan_xy, study_pair
    from navscope.report.drill import core_pairs, pack_pairs

    rng = np.random.default_rng(3)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 181)
    r = ray_cast(np.array([[5.0, 1.0, 0.1]]), angles, 20.0, rng)[0]
    model = scan_xy(r, angles, 0.05, 20.0)
    pose = np.array([0.1, -0.05, 0.03])
    from navscope.trajectory import inverse, transform_points

    data = transform_points(inverse(pose), model)
    study = study_pair(data, model, ["nn-dist", "interp-at"], pose * 0.8, truth=pose)
    for v, vs in study.variants.items():
        res = vs.result
        assert res is not None and res.converged, v
        fin = core_pairs(vs.correspondences(0))
        assert len(fin) == res.n_valid, v
        if v == "nn-dist":  # a static threshold keeps every beam, each paired with itself
            assert len(fin) == np.isfinite(model[:, 0]).sum()
        tol = 6e-3 if v == "nn-dist" else 2e-2  # interp: the closest point of the polyline, near the beam's own
        for i, qx, qy in fin:
            assert abs(qx / 100 - model[i, 0]) < tol and abs(qy / 100 - model[i, 1]) < tol, v
        # each iteration's pairs are those its trace counts
        for it, nv in zip(res.trace["iteration"], res.trace["n_valid"]):
            assert len(core_pairs(vs.correspondences(int(it)))) == nv
        packed = pack_pairs(fin)
        back = np.frombuffer(base64.b64decode(packed["b64"]), dtype="<i2").reshape(packed["shape"])
        np.testing.assert_array_equal(back, fin)


def test_drill_down_matches_with_the_runs_parameters_and_shows_a_refusal(small_run):
    """Every variant re-run with its solution's parameters from run.json; parameters the core refuses are
    shown as the error they are, never silently replaced by the defaults."""
    from navscope.report.drill import available_variants, drill_pair

    sc = np.load(small_run / "scans.npz")
    ranges, t = sc["ranges"], sc["t"]
    angles = float(sc["angle_min"]) + float(sc["angle_increment"]) * np.arange(ranges.shape[1])
    variants, match_fn = available_variants()
    args = (ranges, t, angles, float(sc["range_min"]), float(sc["range_max"]), (0.0, 0.0, 0.0), None)
    tight = {"vo-nn-dist": {"dmax": 0.001}}
    d = drill_pair(50, *args, ["nn-dist", "interp-at"], match_fn, {}, {}, tight)
    assert d["variants"]["nn-dist"]["dmax"] == 0.001 and d["variants"]["interp-at"]["source"] == "match"
    bad = drill_pair(50, *args, ["nn-dist"], match_fn, {}, {}, {"vo-nn-dist": {"no_such_parameter": 1}})
    e = bad["variants"]["nn-dist"]
    assert "no_such_parameter" in e["error"] and "corr_final" not in e


def test_demo_scale_page_stays_under_15_mb(tmp_path):
    """~2500 scans of 181 beams and 7 solutions, as the demo's run: the page must stay well under 15 MB."""
    from navscope.report import build_report

    sols = ["ground-truth", "encoder", "vo-nn-at", "vo-nn-dist", "vo-interp-at", "vo-interp-dist", "vo-plicp-at"]
    run = make_run(tmp_path / "big", n_scans=2500, solutions=sols)
    path = build_report(run, figures=False)
    size = path.stat().st_size
    print(f"\nreport.html for 2500 scans x 181 beams, {len(sols)} solutions: {size / 1e6:.2f} MB")
    assert size < 15e6
    raw_scans = (run / "scans.npz").stat().st_size
    assert size < 3 * raw_scans  # the scans dominate and are stored compactly


def test_incomplete_runs_still_make_a_page(tmp_path):
    from navscope.report import build_report, collect_report_data

    run = make_run(tmp_path / "bare", n_scans=60, figures=False, evaluated=False, singularities=False)
    html = build_report(run, figures=False).read_text(encoding="utf-8")
    data = _embedded_data(html)
    assert data["metrics"] is None and data["incidents"] == [] and data["figures"] == []
    assert data["has_singularities_file"] is False
    # scans.npz lost from a run that had scans: refused, naming the file
    (run / "scans.npz").unlink()
    with pytest.raises(InputError, match=r"scans\.npz: missing"):
        collect_report_data(run)
    # a run of a dataset without scans (run.json t0_s null): trajectories alone
    meta = json.loads((run / "run.json").read_text())
    meta["t0_s"] = None
    (run / "run.json").write_text(json.dumps(meta))
    data = collect_report_data(run)
    assert data["scans"] is None and len(data["poses"]["ground-truth"]["b64"]) > 0


def test_bad_input_names_the_file(tmp_path):
    from navscope.report import build_report

    with pytest.raises(InputError, match="run.json"):
        build_report(tmp_path)
    (tmp_path / "run.json").write_text("{not json")
    with pytest.raises(InputError, match="run.json.*not valid JSON"):
        build_report(tmp_path)
    run = make_run(tmp_path / "r", n_scans=60, figures=False)
    (run / "scans.npz").write_bytes(b"garbage")
    with pytest.raises(InputError, match="scans.npz"):
        build_report(run, figures=False)
    with pytest.raises(InputError, match="not a directory"):
        build_report(tmp_path / "missing")


def test_cli_report_writes_the_page(small_run):
    from typer.testing import CliRunner

    from navscope.cli import app

    res = CliRunner().invoke(app, ["report", str(small_run), "--no-figures"])
    assert res.exit_code == 0, res.output
    assert res.output.strip().endswith("report.html")
    assert (small_run / "report.html").stat().st_size > 100_000
    res = CliRunner().invoke(app, ["report", str(small_run / "nope")])
    assert res.exit_code == 2


def test_report_of_a_simulated_run(simulated_run):
    """The report of a real (short) demo run: figures, metrics, incidents with drill-downs re-run by the core."""
    path = simulated_run / "report.html"
    html = path.read_text(encoding="utf-8")
    data = _embedded_data(html)
    run = json.loads((simulated_run / "run.json").read_text())
    assert data["solutions"] == run["solutions"]
    assert data["scans"]["n"] == np.load(simulated_run / "scans.npz")["t"].size
    pngs = sorted(p.stem for p in (simulated_run / "figures").glob("*.png"))
    assert pngs and sorted(f["name"] for f in data["figures"] if f.get("src")) == pngs
    ev = json.loads((simulated_run / "evaluation.json").read_text())
    assert {r["solution"] for r in data["metrics"]["headline"]["rows"]} == set(ev["solutions"])
    # every figure the demo draws is on the page
    assert {"maps", "errors", "trajectories"} <= set(pngs)
    from navscope.report.incidents import incidents_of
    from navscope.singularity.records import read_singularities

    incidents = incidents_of(read_singularities(simulated_run), t0=run["t0_s"])
    assert [i["id"] for i in data["incidents"]] == [i["id"] for i in incidents]
    rows = data["summary"]
    assert {r["solution"] for r in rows} == {s for s in run["solutions"] if s != "ground-truth"}
    values = [r["accuracy"]["value"] for r in rows]
    assert values == sorted(values)  # best first
    if incidents:
        assert data["drills"], "a drill-down for the singularities"
        d = next(iter(data["drills"].values()))
        assert set(d["variants"]) == {"nn-at", "nn-dist", "interp-at", "interp-dist", "plicp-at"}
        assert all(v["source"] == "match" for v in d["variants"].values())
        assert d["reference"] is not None
    assert path.stat().st_size < 15e6


def test_figures_over_the_budget_are_linked_not_embedded(small_run, monkeypatch):
    from navscope.report import build as report_build

    monkeypatch.setattr(report_build, "MAX_FIGURE_BYTES", 10)
    figs = report_build.collect_report_data(small_run)["figures"]
    assert figs == [
        {
            "name": "trajectories",
            "file": "figures/trajectories.png",
            "bytes": (small_run / "figures" / "trajectories.png").stat().st_size,
        }
    ]
    (small_run / "figures" / "broken.png").write_bytes(b"not a png")
    try:
        with pytest.raises(InputError, match="broken.png: not a PNG"):
            report_build.collect_report_data(small_run)
    finally:
        (small_run / "figures" / "broken.png").unlink()
