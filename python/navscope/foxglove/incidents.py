"""The incidents of a run, read from ``RUN/singularities.json``, for the Foxglove views.

The incidents are the run directory's typed records (:func:`navscope.singularity.records.read_singularities`:
:class:`navscope.singularity.records.Incident`, checked as they are read). An incident without ``x_m``/``y_m``
is placed at the run's pose reference at its start (:func:`navscope.singularity.incidents.reference_trajectory`:
ground truth, else the best of the others).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from navscope.singularity.incidents import reference_trajectory
from navscope.singularity.records import Incident, read_singularities
from navscope.trajectory import Trajectory, poses_at

__all__ = ["read_incidents", "reference_pose_at"]


def reference_pose_at(trajectories: Mapping[str, Trajectory], t: float) -> tuple[float, float, float] | None:
    """The pose (x, y, theta) of the run's pose reference (the incidents' own,
    :func:`navscope.singularity.incidents.reference_trajectory`) at time ``t`` (clamped to its span), or None
    without a trajectory."""
    tr = reference_trajectory(dict(trajectories))
    if tr is None:
        return None
    p = poses_at(tr.t, tr.poses, np.array([float(t)]))[0]
    return (float(p[0]), float(p[1]), float(p[2])) if np.all(np.isfinite(p)) else None


def read_incidents(run_dir: str | Path, trajectories: Mapping[str, Trajectory]) -> list[Incident]:
    """The incidents of a run directory sorted by start (an empty list without ``singularities.json``), each
    with ``x_m``/``y_m`` (from the file, else the reference pose at its start; None when the run has neither)."""
    doc = read_singularities(Path(run_dir))
    if doc is None:
        return []
    out = []
    for inc in doc.incidents:
        if inc.x_m is None or inc.y_m is None:
            p = reference_pose_at(trajectories, inc.t_start_s)
            if p is not None:
                inc = replace(inc, x_m=p[0], y_m=p[1])
        out.append(inc)
    out.sort(key=lambda inc: (inc.t_start_s, inc.id))
    return out
