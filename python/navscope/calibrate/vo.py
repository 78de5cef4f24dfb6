"""The per-pair errors of a run's VO solutions, for comparing a simulated robot with a real one: against the
ground truth where the run's dataset has it, else against the per-pair reference built from the scans
(:func:`navscope.evaluate.pairs_against_reference`, its scored pairs only)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navscope.errors import InputError
from navscope.evaluate import metrics, pairs_against_reference
from navscope.rundir import RunDir
from navscope.trajectory import poses_at_stamps, relative

__all__ = ["VoErrors", "vo_pair_errors", "is_run", "run_dataset"]

GT = "ground-truth"


@dataclass(frozen=True)
class VoErrors:
    """One solution's per-pair errors (translation m, rotation deg) and what judged them."""

    name: str
    trans_m: np.ndarray
    rot_deg: np.ndarray
    judge: str


def is_run(path: str | Path | RunDir) -> bool:
    return RunDir.of(path).is_run()


def run_dataset(run_dir: str | Path | RunDir) -> Path:
    """The dataset a run was made from (run.json's ``dataset``)."""
    rd = RunDir.of(run_dir)
    ds = rd.run.get("dataset")
    if not isinstance(ds, str) or not Path(ds).exists():
        raise InputError(f"{rd.run_json_path}: dataset: {ds!r} is not a file that exists (the run's dataset moved?)")
    return Path(ds)


def vo_pair_errors(run_dir: str | Path | RunDir, judge: str = "truth") -> dict[str, VoErrors]:
    """Per-pair errors of every ``vo-*`` solution of the run (see the module's docstring). ``judge``:
    ``truth`` (the ground truth where the run has it, else the reference) or ``reference`` (the per-pair
    reference built from the scans even where there is a ground truth: a simulated run judged exactly as a
    real one is, the reference's own noise included)."""
    rd = RunDir.of(run_dir)
    root = rd.path
    if not rd.trajectories_dir.is_dir():
        raise InputError(f"{root}: no trajectories/ folder (not a run?)")
    if judge not in ("truth", "reference"):
        raise ValueError(f"judge: {judge!r} is neither 'truth' nor 'reference'")
    files = rd.trajectory_files
    use_gt = GT in files and judge == "truth"
    ref = None if use_gt else rd.reference
    if not use_gt and ref is None:
        raise InputError(
            f"{root}: neither a ground truth nor a reference/ (build one with `navscope reference {root}`)"
        )
    gt = files[GT] if use_gt else None
    out: dict[str, VoErrors] = {}
    for name, est in files.items():
        if not name.startswith("vo-"):
            continue
        if gt is not None:
            q = poses_at_stamps(gt, est.t) if len(est) > 1 else np.zeros((0, 3))
            e = np.asarray(est.poses, dtype=float)
            err = metrics.pair_errors(relative(e[:-1], e[1:]), relative(q[:-1], q[1:]))
            ok_t = ok_r = np.all(np.isfinite(q[:-1]), axis=1) & np.all(np.isfinite(q[1:]), axis=1)
            judge = "ground truth"
        else:
            assert ref is not None
            jp = pairs_against_reference(est, ref, name, None)  # each component where the reference judges it
            err, ok_t, ok_r = jp.err, jp.scored_t, jp.scored_r
            judge = f"per-pair reference ({jp.which})"
        out[name] = VoErrors(name, err["err_pos_m"][ok_t], np.abs(err["err_heading_deg"][ok_r]), judge)
    return out
