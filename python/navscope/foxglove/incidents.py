"""The incidents of a run, read from ``RUN/singularities.json``, for the Foxglove views.

An incident is a dict with ``id``, ``t_start``, ``t_end`` (seconds, the data's own stamps), ``x``, ``y``
(metres, world frame), ``cause``, ``severity`` (float), ``solutions`` (names), ``detectors``, ``stressors``,
``evidence`` and ``detail``.

``read_incidents`` takes them from the run directory's one reader of incidents
(:func:`navscope.rundir.incidents_of_document`: the file's ``"incidents"`` list, or the per-solution
``"events"`` of an older file grouped by the detector's own rule) and checks each record. An incident without
``x``/``y`` is placed at the run's pose reference at its start
(:func:`navscope.singularity.incidents.reference_trajectory`: ground truth, else the best of the others).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navscope.errors import InputError
from navscope.rundir import RunDir
from navscope.trajectory import Trajectory

__all__ = ["read_incidents", "reference_pose_at"]


def reference_pose_at(trajectories: Mapping[str, Trajectory], t: float) -> tuple[float, float, float] | None:
    """The pose (x, y, theta) of the run's pose reference (the incidents' own,
    :func:`navscope.singularity.incidents.reference_trajectory`) at time ``t`` (clamped to its span), or None
    without a trajectory."""
    from navscope.nav.solutions import poses_at
    from navscope.singularity.incidents import reference_trajectory

    tr = reference_trajectory(dict(trajectories))
    if tr is None:
        return None
    p = poses_at(tr.t, tr.poses, np.array([float(t)]))[0]
    return (float(p[0]), float(p[1]), float(p[2])) if np.all(np.isfinite(p)) else None


def _num(v: Any, path: Path, i: int, key: str, required: bool = True) -> float | None:
    if (v is None or (isinstance(v, float) and math.isnan(v))) and not required:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputError(f"{path}: incident {i}: '{key}' must be a finite number (got {v!r})")
    return float(v)


def _names(v: Any, path: Path, i: int, key: str) -> list[str]:
    if v is None:
        return []
    if isinstance(v, str):
        return [v]
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise InputError(f"{path}: incident {i}: '{key}' must be a list of names")
    return list(v)


def _check(inc: Any, path: Path, i: int) -> dict[str, Any]:
    if not isinstance(inc, dict):
        raise InputError(f"{path}: incident {i}: expected an object")
    # the records are in memory (rundir.incidents_of_document); a message names the field as the file has it
    for key in ("t_start", "t_end"):
        if key not in inc:
            raise InputError(f"{path}: incident {i}: missing '{key}_s'")
    out = dict(inc)
    out["id"] = str(inc.get("id") or f"I{i + 1:03d}")
    out["t_start"] = _num(inc["t_start"], path, i, "t_start_s")
    out["t_end"] = _num(inc["t_end"], path, i, "t_end_s")
    if out["t_end"] < out["t_start"]:
        raise InputError(f"{path}: incident {i}: 't_end_s' ({out['t_end']}) is before 't_start_s' ({out['t_start']})")
    out["x"] = _num(inc.get("x"), path, i, "x_m", required=False)
    out["y"] = _num(inc.get("y"), path, i, "y_m", required=False)
    out["severity"] = _num(inc.get("severity", 0.0), path, i, "severity")
    out["cause"] = str(inc.get("cause") or "unexplained")
    for key in ("solutions", "detectors", "stressors"):
        out[key] = _names(inc.get(key), path, i, key)
    out.setdefault("evidence", None)
    out.setdefault("detail", None)
    return out


def read_incidents(run_dir: str | Path, trajectories: Mapping[str, Trajectory]) -> list[dict[str, Any]]:
    """The incidents of a run directory sorted by start (an empty list without ``singularities.json``), each
    with ``x``/``y`` (from the file, else the reference pose at its start; None when the run has neither)."""
    from navscope.rundir import incidents_of_document, read_run_json, read_singularities
    from navscope.singularity.incidents import reference_trajectory

    run_dir = Path(run_dir)
    path = RunDir(run_dir).singularities_path
    doc = read_singularities(run_dir)
    if doc is None:
        return []
    t0 = read_run_json(run_dir).get("t0_s") if RunDir(run_dir).run_json_path.is_file() else None
    t0 = float(t0) if isinstance(t0, (int, float)) and not isinstance(t0, bool) else 0.0
    raw = incidents_of_document(doc, t0, reference=reference_trajectory(dict(trajectories)), source=path)
    out = [_check(inc, path, i) for i, inc in enumerate(raw)]
    for inc in out:
        if inc["x"] is None or inc["y"] is None:
            p = reference_pose_at(trajectories, inc["t_start"])
            if p is not None:
                inc["x"], inc["y"] = p[0], p[1]
    out.sort(key=lambda inc: (inc["t_start"], inc["id"]))
    return out
