"""``detect_run``: both detectors over a run directory, fused, written to ``RUN/singularities.json``."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from navscope.base.atomic import write_text
from navscope.base.jsonsafe import json_safe
from navscope.errors import NavscopeError
from navscope.io.relations import read_relations
from navscope.rundir import RunData, RunDir, load_run
from navscope.singularity.fuse import fuse
from navscope.singularity.gt import GtParams, detect_gt, relation_increments
from navscope.singularity.incidents import build_incidents, reference_trajectory
from navscope.singularity.meta import detect_meta
from navscope.singularity.monitor import Step
from navscope.singularity.pairs import score_against_pairs
from navscope.singularity.records import Pose, Singularities, Singularity
from navscope.singularity.score import score_against_reference, score_events

__all__ = ["detect_run", "detect_run_data", "detect", "tilt_series", "result_document", "first_scan_time"]


def tilt_series(rd: RunData, tau: float = 2.0, dataset=None) -> tuple[np.ndarray, np.ndarray] | None:
    """Tilt of the scan plane (rad) from the IMU: the dataset's when given, else the run directory's
    ``imu.npz`` (``RunDir.imu``: ``run_solutions`` writes it whenever the dataset has an IMU, so the dataset file
    is never reopened); None without an IMU.

        Roll and pitch are the gyro's x and y rates integrated with a leak of time constant ``tau`` (2 s), and the
        tilt is the larger magnitude. The accelerometer is not used: on a skid-steer robot it swings by several
        m/s^2 in every turn, which an accelerometer-based tilt takes for degrees of pitch. Measured on
        dm-mapping: 0.05-0.1 rad on its bump field, below 0.05 rad everywhere else.
    """
    imu = getattr(dataset, "imu", None) if dataset is not None else rd.imu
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


def first_scan_time(rd: RunData) -> float:
    """The clock origin of relative times: the first scan's stamp (else run.json's t0, else the first pair)."""
    g = rd.grid()
    if g is not None and g.size:
        return float(np.min(g))
    if rd.run.get("t0_s") is not None:
        return float(rd.run["t0_s"])
    ts = [
        float(np.min(d["t_prev"] if "t_prev" in d else d["t"]))
        for d in rd.diagnostics.values()
        if "t" in d and len(d["t"])
    ]
    if ts:
        return min(ts)
    starts = [float(tr.t[0]) for tr in rd.trajectories.values() if len(tr)]
    return min(starts) if starts else 0.0


def _load_relations(relations):
    if relations is None or hasattr(relations, "rel"):
        return relations
    return read_relations(relations)


_FORK_STATE: tuple | None = None
PARALLEL_MIN_PAIRS = 5000  # below this many scan pairs in all, starting worker processes costs more than it saves


def _workers(workers: int | None, n_solutions: int, pairs: int) -> int:
    import os
    import sys

    if workers is None:  # measured on a shared 2-core machine: no gain on Intel (5-11 s either way), so serial
        return 1
    if int(workers) <= 0:  # 0: the cores, for a long enough log on Linux
        if pairs < PARALLEL_MIN_PAIRS or n_solutions < 2 or sys.platform != "linux":
            return 1
        return max(1, min(os.cpu_count() or 1, n_solutions))
    return max(1, min(int(workers), n_solutions))


def _meta_worker(sol: str) -> tuple[list[Singularity], list]:
    """The meta-data detector of one solution in a forked worker; the steps come back with their votes only
    (what the reference detector's causes read)."""
    assert _FORK_STATE is not None
    rd, mparams, tilt = _FORK_STATE
    ev, steps = detect_meta(rd, sol, params=mparams, tilt_series=tilt)
    # a step without votes adds nothing to a cause: only the voting ones travel back
    return ev, [Step(s.t, s.t_prev, votes={sol: v}) for s in steps if (v := s.votes.get(sol))]


def detect(
    rd: RunData,
    params: Mapping[str, Any] | None = None,
    use_dataset: bool = True,
    dataset=None,
    relations=None,
    progress: Callable[[str, int, int], None] | None = None,
    workers: int | None = None,
) -> list[Singularity]:
    """All fused per-solution singularities of a loaded run (no files written). ``dataset``: the run's dataset
        in memory, for the IMU tilt (otherwise the run's dataset file is opened when it exists). ``params``:
        ``monitor`` (MonitorParams fields), ``ground_truth`` (GtParams fields), ``min_severity_unexplained`` (2.0:
        a singularity without a cause that one kind of detector sees alone, the reference's or the meta-data's,
        is kept only from this severity on), ``min_severity_single``
    (1.5: a meta-data-only singularity of a single scan pair is kept only from this severity on). ``relations``: a
        relations file or object, the reference (detector ``relations``) when the run has no ground truth;
        ``relations_max_span`` (10 s): only relations spanning at most this long are used.
        ``progress(stage, done, total)``: called as the work advances (scan pairs of the meta-data detector,
        then one unit per solution of the reference detector). ``workers``: processes for the meta-data
        detector, one solution each (default 1: in this process; 0: the cores, on Linux, for logs of at least
        ``PARALLEL_MIN_PAIRS`` pairs in all); the results are the same either way (tested)."""
    params = dict(params or {})
    mparams = params.get("monitor")
    gparams = GtParams(**(params.get("ground_truth") or {}))
    tilt = tilt_series(rd, dataset=dataset) if use_dataset else None
    events: list[Singularity] = []
    meta_steps: dict[str, list] = {}
    # a VO whose scan matches all failed (run.json's status) has no singularity of its own: its trajectory is
    # its first guess, and its failure (said by run, evaluate and the report) is the finding
    failed = {
        n for n, m in (rd.run.get("solution_meta") or {}).items() if isinstance(m, dict) and m.get("status") == "failed"
    }
    sols = sorted(s for s in rd.diagnostics if s not in failed)
    total = sum(len(rd.diagnostics[s].get("t", ())) for s in sols)
    done = [0]

    def tick(n: int) -> None:
        done[0] += n
        if progress is not None:
            progress("meta-data", done[0], total)

    nproc = _workers(workers, len(sols), total)
    if nproc > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        global _FORK_STATE
        _FORK_STATE = (rd, mparams, tilt)  # inherited by the forked workers, never pickled
        try:
            with ProcessPoolExecutor(nproc, mp_context=multiprocessing.get_context("fork")) as pool:
                futs = {pool.submit(_meta_worker, sol): sol for sol in sols}
                got: dict[str, list[Singularity]] = {}
                for fut in as_completed(futs):
                    sol = futs[fut]
                    got[sol], meta_steps[sol] = fut.result()
                    tick(len(rd.diagnostics[sol].get("t", ())))
        finally:
            _FORK_STATE = None
        for sol in sols:  # in the serial order, so that the fusion sees the same sequence
            events.extend(got[sol])
    else:
        for sol in sols:
            ev, steps = detect_meta(rd, sol, params=mparams, tilt_series=tilt, progress=tick)
            events.extend(ev)
            meta_steps[sol] = steps
    gt = rd.ground_truth
    ref_sols = [s for s in rd.solutions if s != "ground-truth" and s in rd.trajectories and s not in failed]
    if gt is not None and len(gt) > 2:
        grid = rd.grid()
        for k, sol in enumerate(ref_sols, start=1):
            ev, _ = detect_gt(
                rd.trajectories[sol],
                gt,
                sol,
                grid=grid,
                params=gparams,
                meta_steps=meta_steps.get(sol),
                wheels=rd.trajectories.get("encoder"),
            )
            events.extend(ev)
            if progress is not None:
                progress("ground-truth", k, len(ref_sols))
    elif relations is not None:
        relations = _load_relations(relations)
        t1, t2, rel = _local_relations(relations, float(params.get("relations_max_span", 10.0)))
        for k, sol in enumerate(ref_sols, start=1):
            tr = rd.trajectories.get(sol)
            if tr is None or len(tr) < 3:
                continue
            ser = relation_increments(tr, t1, t2, rel, poses_at=lambda st, _s=sol: rd.poses_at_stamps(_s, st))
            ev, _ = detect_gt(
                tr, None, sol, params=gparams, meta_steps=meta_steps.get(sol), series=ser, detector="relations"
            )
            events.extend(replace(e, details={**e.details, "reference": "relations"}) for e in ev)
            if progress is not None:
                progress("relations", k, len(ref_sols))
    return _kept(fuse(events), rd, params)


def _kept(fused: list[Singularity], rd: RunData, params: Mapping[str, Any]) -> list[Singularity]:
    """The fused singularities worth reporting, numbered ``S001``... and placed: at the ground truth's pose at
    their peak, else (when the detector gave none) at their own solution's."""
    # an unexplained finding that barely crosses its threshold and that one kind of detector sees alone (the
    # reference's or the meta-data's) is the solution's everyday variability (point-to-point matchers wobble
    # all along; a VO that is chronically off along a corridor disagrees with the encoder by a varying amount),
    # not a singularity
    min_sev = float(params.get("min_severity_unexplained", 2.0))
    fused = [e for e in fused if not (e.cause == "unexplained" and _one_kind(e) and e.severity < min_sev)]
    # one scan pair just over the bar, seen by the meta-data detector alone, is the tail of the solution's own
    # distribution (with k = 5 over thousands of pairs a heavy tail puts a few there by chance)
    min_single = float(params.get("min_severity_single", 1.5))
    fused = [e for e in fused if not (e.detectors == ("meta-data",) and _n_steps(e) <= 1 and e.severity < min_single)]
    gt = rd.ground_truth
    out = []
    for i, e in enumerate(fused, start=1):
        pose = e.pose
        if gt is not None and len(gt):
            pose = _pose_at(gt, e.t_peak_s)
        elif pose is None:
            tr = rd.trajectories.get(e.solution)
            pose = _pose_at(tr, e.t_peak_s) if tr is not None else Pose(0.0, 0.0, 0.0)
        out.append(replace(e, id=f"S{i:03d}", pose=pose))
    return out


def _pose_at(tr, t: float) -> Pose:
    p = tr.interpolate(np.array([t]))[0]
    return Pose(float(p[0]), float(p[1]), float(np.degrees(float(p[2]))))


def _one_kind(e: Singularity) -> bool:
    """Seen by the meta-data detector alone or by the reference detectors alone (not by both kinds)."""
    meta = "meta-data" in e.detectors
    return not (meta and len(e.detectors) > 1)


def _n_steps(e: Singularity) -> int:
    d = e.details.get("meta-data")
    parts = d if isinstance(d, list) else [d or {}]
    return sum(int(p.get("n_steps", 1)) for p in parts)


def _local_relations(relations, max_span: float):
    t1 = np.asarray(relations.t1, float)
    t2 = np.asarray(relations.t2, float)
    rel = np.asarray(relations.rel, float).reshape(-1, 3)
    keep = (np.abs(t2 - t1) <= max_span) & (t2 > t1)
    return t1[keep], t2[keep], rel[keep]


def result_document(rd: RunData, events: list[Singularity], score: dict | None = None) -> Singularities:
    """The ``singularities.json`` document of a run: the incidents (see :mod:`navscope.singularity.incidents`),
    the per-solution singularities (``events``, given their times relative to the first scan), ``t0_s`` (the
    first scan's stamp) and ``score``."""
    t0 = first_scan_time(rd)
    events = [replace(e, t_start_rel_s=e.t_start_s - t0, t_end_rel_s=e.t_end_s - t0) for e in events]
    incidents = build_incidents(events, t0, reference_trajectory(rd.trajectories), log_events=rd.events)
    return Singularities(tuple(incidents), tuple(events), t0, json_safe(score))


def detect_run(
    run_dir: str | Path | RunDir,
    score: bool = False,
    params: Mapping[str, Any] | None = None,
    dataset=None,
    relations=None,
    progress: Callable[[str, int, int], None] | None = None,
    workers: int | None = None,
) -> Singularities:
    """Identify the performance singularities of a run; writes and returns ``RUN/singularities.json`` (see
    :func:`detect_run_data`)."""
    return detect_run_data(run_dir, score, params, dataset, relations, progress, workers)[0]


def detect_run_data(
    run_dir: str | Path | RunDir,
    score: bool = False,
    params: Mapping[str, Any] | None = None,
    dataset=None,
    relations=None,
    progress: Callable[[str, int, int], None] | None = None,
    workers: int | None = None,
) -> tuple[Singularities, RunDir]:
    """Identify the performance singularities of a run (a path or a :class:`navscope.rundir.RunDir`, read
    through it); writes ``RUN/singularities.json`` and returns it with the run (for the figures, so that the run
    is read once).

    Runs no earlier stage: the detectors read the run's trajectories, diagnostics, scans and IMU (the evaluation
    is the evaluate stage's, which the road runs before this one; ``navscope singularities`` runs it first on a
    run with a ground truth and no evaluation). Without a ground truth only the meta-data detector runs, and the
    relations detector when ``relations`` is given (the relations metric itself is ``navscope evaluate
    --relations``). ``score=True`` scores the singularities against the testbed's event log in
    ``run.json["events"]`` (simulated runs); without one, the meta-data detector against the abnormal spans of the
    per-pair reference built from the scans when the run has one (``RUN/reference/``,
    :mod:`navscope.singularity.pairs`), else, with ``relations``, against the singular spans of the relations
    (:func:`navscope.singularity.score.score_against_reference`).
    """
    rd = load_run(run_dir)
    relations = _load_relations(relations)
    events = detect(rd, params, dataset=dataset, relations=relations, progress=progress, workers=workers)
    sc = None
    if score:
        simulated = bool(rd.events) or rd.run.get("world_name") is not None
        g = rd.grid()
        t_range = (float(np.min(g)), float(np.max(g))) if g is not None and g.size else None
        if simulated:
            sc = score_events(events, rd.events, rd.solutions, truth=rd.ground_truth, t_range=t_range)
        elif (scan_ref := rd.reference) is not None:
            sc = score_against_pairs(events, rd, scan_ref)
        elif relations is not None:
            sc = score_against_reference(events, rd.solutions, reference="relations", t_range=t_range)
        else:
            raise NavscopeError(
                f"{rd.path}: --score needs a simulated run (run.json has no event log), a reference built from "
                f"the scans (`navscope reference {rd.path}`) or --relations"
            )
    result = result_document(rd, events, sc)
    write_text(rd.singularities_path, json.dumps(json_safe(result.to_dict()), indent=1))
    rd.forget("singularities")  # read back by its one reader when a later stage asks for it
    return result, rd
