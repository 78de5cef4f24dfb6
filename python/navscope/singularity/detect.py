"""``detect_run``: both detectors over a run directory, fused, written to ``RUN/singularities.json``."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from navscope.atomic import write_text
from navscope.errors import NavscopeError
from navscope.singularity._rundir import RunData, load_run
from navscope.singularity.fuse import fuse
from navscope.singularity.gt import GtParams, detect_gt
from navscope.singularity.meta import detect_meta
from navscope.singularity.score import score_events
from navscope.jsonsafe import json_safe

__all__ = ["detect_run", "detect", "print_table", "tilt_series"]


def tilt_series(rd: RunData, tau: float = 2.0, dataset=None) -> tuple[np.ndarray, np.ndarray] | None:
    """Tilt of the scan plane (rad) from the IMU: the dataset's when given, else the run directory's
    ``imu.npz`` (written by ``run_solutions``), else the run's dataset file when it has one.

    Roll and pitch are the gyro's x and y rates integrated with a leak of time constant ``tau`` (2 s), and the
    tilt is the larger magnitude. The accelerometer is not used: on a skid-steer robot it swings by several
    m/s^2 in every turn, which an accelerometer-based tilt takes for degrees of pitch. Measured on
    dm-mapping: 0.05-0.1 rad on its bump field, below 0.05 rad everywhere else.
    """
    ds = dataset
    imu = getattr(ds, "imu", None) if ds is not None else getattr(rd, "imu", None)
    if imu is None and ds is None:
        src = rd.run.get("dataset")
        if not src or not Path(src).exists():
            return None
        try:
            from navscope.io import load

            ds = load(src)
        except Exception:  # the reader is optional here: no IMU, no tilt indicator
            return None
        imu = getattr(ds, "imu", None)
    if imu is None or len(imu) < 3:
        return None
    t = np.asarray(imu.t, float)
    order = np.argsort(t, kind="stable")
    t = t[order]
    g = np.asarray(imu.gyro, float)[order]
    dts = np.diff(t, prepend=t[0])
    r = p = 0.0
    tilt = np.empty(t.size)
    for i in range(t.size):
        dt = dts[i] if 0 < dts[i] < 1.0 else 0.0
        a = math.exp(-dt / tau)
        gx, gy = g[i, 0], g[i, 1]
        r = a * r + (gx * dt if math.isfinite(gx) else 0.0)
        p = a * p + (gy * dt if math.isfinite(gy) else 0.0)
        tilt[i] = max(abs(r), abs(p))
    return t, tilt


def detect(rd: RunData, params: Mapping[str, Any] | None = None, use_dataset: bool = True, dataset=None,
           relations=None) -> list[dict]:
    """All fused events of a loaded run (no files written). ``dataset``: the run's dataset in memory, for
    the IMU tilt (otherwise the run's dataset file is opened when it exists). ``params``: ``monitor``
    (MonitorParams fields), ``ground_truth`` (GtParams fields), ``min_severity_unexplained`` (2.0: a
    ground-truth-only event without a cause is kept only from this severity on). ``relations``: a relations
    file or object, the reference of the ground-truth detector when the run has no ground truth."""
    params = dict(params or {})
    mparams = params.get("monitor")
    gparams = GtParams(**(params.get("ground_truth") or {}))
    tilt = tilt_series(rd, dataset=dataset) if use_dataset else None
    events: list[dict] = []
    meta_steps: dict[str, list] = {}
    for sol in sorted(rd.diagnostics):
        ev, steps = detect_meta(rd, sol, params=mparams, tilt_series=tilt)
        events.extend(ev)
        meta_steps[sol] = steps
    gt = rd.ground_truth
    if gt is not None and len(gt) > 2:
        grid = rd.grid()
        for sol in rd.solutions:
            if sol == "ground-truth" or sol not in rd.trajectories:
                continue
            ev, _ = detect_gt(rd.trajectories[sol], gt, sol, grid=grid, params=gparams, meta_steps=meta_steps.get(sol))
            events.extend(ev)
    elif relations is not None:
        from navscope.singularity.gt import relation_increments

        if not hasattr(relations, "rel"):
            from navscope.io import read_relations

            relations = read_relations(relations)
        for sol in rd.solutions:
            tr = rd.trajectories.get(sol)
            if tr is None or len(tr) < 3:
                continue
            ser = relation_increments(tr, relations.t1, relations.t2, relations.rel)
            ev, _ = detect_gt(tr, None, sol, params=gparams, meta_steps=meta_steps.get(sol), series=ser)
            for e in ev:
                e["details"]["reference"] = "relations"
            events.extend(ev)
    fused = fuse(events)
    # an unexplained ground-truth finding that barely crosses its threshold is the solution's everyday
    # variability (point-to-point matchers wobble all along), not a singularity
    min_sev = float(params.get("min_severity_unexplained", 2.0))
    fused = [e for e in fused if not (e["cause"] == "unexplained" and e["detectors"] == ["ground-truth"]
                                      and e["severity"] < min_sev)]
    for i, e in enumerate(fused, start=1):
        if gt is not None and len(gt):
            e["pose"] = [float(v) for v in gt.interpolate(np.array([e["t_peak"]]))[0]]
        elif e.get("pose") is None:
            tr = rd.trajectories.get(e["solution"])
            e["pose"] = [float(v) for v in tr.interpolate(np.array([e["t_peak"]]))[0]] if tr is not None else [0.0, 0.0, 0.0]
        ordered = {"id": f"S{i:03d}"}
        ordered.update(e)
        fused[i - 1] = ordered
    return fused


def detect_run(run_dir: str | Path, score: bool = False, params: Mapping[str, Any] | None = None, dataset=None,
               relations=None) -> dict:
    """Identify the performance singularities of a run; writes and returns ``RUN/singularities.json``.

    Evaluates the run first (``navscope.evaluate.evaluate_run``) when ``evaluation.json`` is missing and the
    run has a ground truth (without one, only the meta-data detector runs).
    ``score=True`` scores the events against the testbed's event log in ``run.json["events"]``.
    """
    run_dir = Path(run_dir)
    has_gt = (run_dir / "trajectories" / "ground-truth.tum").is_file()
    if has_gt and (run_dir / "run.json").is_file() and not (run_dir / "evaluation.json").is_file():
        try:
            from navscope.evaluate import evaluate_run
        except ImportError:
            warnings.warn(f"{run_dir}: not evaluated and navscope.evaluate is unavailable; detecting without it")
        else:
            evaluate_run(run_dir)
    elif relations is not None and not (run_dir / "evaluation.json").is_file():
        from navscope.evaluate import evaluate_run

        evaluate_run(run_dir, relations=relations)
    rd = load_run(run_dir)
    events = detect(rd, params, dataset=dataset, relations=relations)
    sc = None
    if score:
        if not rd.events and rd.run.get("world_name") is None:
            raise NavscopeError(f"{run_dir}: --score needs a simulated run (run.json has no event log)")
        sc = score_events(events, rd.events, rd.solutions, truth=rd.ground_truth)
    result = {"events": json_safe(events), "score": json_safe(sc)}
    write_text(run_dir / "singularities.json", json.dumps(result, indent=1))
    return result


def print_table(result: dict, console=None) -> None:
    """The events (and the score, when present) as rich tables."""
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    if console is None and not con.is_terminal:
        con = Console(width=170)  # a log file or a pipe: do not squeeze the columns to 80
    evs = result.get("events") or []
    tab = Table(title=f"performance singularities ({len(evs)})")
    for c in ("id", "solution", "t_start", "t_end", "pose", "level", "sev", "cause", "detectors", "indicators"):
        tab.add_column(c, justify="right" if c in ("t_start", "t_end", "sev") else "left")
    for e in evs:
        cause = e["cause"]
        ax = (e.get("details") or {}).get("axis")
        if cause == "degenerate-geometry" and ax:
            cause += f" ({ax})"
        x, y, th = e.get("pose") or (0, 0, 0)
        tab.add_row(e["id"], e["solution"], f"{e['t_start']:.1f}", f"{e['t_end']:.1f}", f"{x:.2f},{y:.2f},{th:.2f}",
                    e["level"], f"{e['severity']:.1f}", cause, "+".join(e["detectors"]), ", ".join(e["indicators"]))
    con.print(tab)
    sc = result.get("score")
    if sc:
        st = Table(title="score against the event log")
        for c in ("detector", "solution", "precision", "recall", "latency [s]", "cause acc.", "det", "events"):
            st.add_column(c)
        f = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        for det, d in sc["detectors"].items():
            rows = list(d["solutions"].items()) + [("(all)", d["overall"])]
            for sol, s in rows:
                if not s["detections"] and not s["expected_events"] and sol != "(all)":
                    continue
                st.add_row(det, sol, f(s["precision"]), f(s["recall"]), f(s["latency_median"]), f(s["cause_accuracy"]),
                           str(s["detections"]), str(s["expected_events"]))
        con.print(st)
