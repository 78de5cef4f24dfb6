"""The per-pair errors of a run's VO solutions, for comparing a simulated robot with a real one: against the
ground truth where the run's dataset has it, else against the per-pair reference built from the scans
(:func:`navscope.evaluate.pairs_against_reference`, its scored pairs only)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navscope.errors import InputError
from navscope.evaluate import metrics, pairs_against_reference
from navscope.reference.read import read_reference
from navscope.trajectory import poses_at_stamps, read_tum, relative

__all__ = ["VoErrors", "vo_pair_errors", "is_run", "run_dataset"]


@dataclass(frozen=True)
class VoErrors:
    """One solution's per-pair errors (translation m, rotation deg) and what judged them."""

    name: str
    trans_m: np.ndarray
    rot_deg: np.ndarray
    judge: str


def is_run(path: str | Path) -> bool:
    return Path(path).is_dir() and (Path(path) / "run.json").is_file()


def run_dataset(run_dir: str | Path) -> Path:
    """The dataset a run was made from (run.json's ``dataset``)."""
    p = Path(run_dir) / "run.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: not a readable run.json ({exc})") from None
    ds = doc.get("dataset") if isinstance(doc, dict) else None
    if not isinstance(ds, str) or not Path(ds).exists():
        raise InputError(f"{p}: dataset: {ds!r} is not a file that exists (the run's dataset moved?)")
    return Path(ds)


def vo_pair_errors(run_dir: str | Path, judge: str = "truth") -> dict[str, VoErrors]:
    """Per-pair errors of every ``vo-*`` solution of the run (see the module's docstring). ``judge``:
    ``truth`` (the ground truth where the run has it, else the reference) or ``reference`` (the per-pair
    reference built from the scans even where there is a ground truth: a simulated run judged exactly as a
    real one is, the reference's own noise included)."""
    root = Path(run_dir)
    tdir = root / "trajectories"
    if not tdir.is_dir():
        raise InputError(f"{root}: no trajectories/ folder (not a run?)")
    if judge not in ("truth", "reference"):
        raise ValueError(f"judge: {judge!r} is neither 'truth' nor 'reference'")
    gt_path = tdir / "ground-truth.tum"
    use_gt = gt_path.is_file() and judge == "truth"
    ref = None if use_gt else read_reference(root)
    if not use_gt and ref is None:
        raise InputError(
            f"{root}: neither a ground truth nor a reference/ (build one with `navscope reference {root}`)"
        )
    gt = read_tum(gt_path) if use_gt else None
    out: dict[str, VoErrors] = {}
    for p in sorted(tdir.glob("vo-*.tum")):
        name = p.stem
        est = read_tum(p)
        if gt is not None:
            q = poses_at_stamps(gt, est.t) if len(est) > 1 else np.zeros((0, 3))
            e = np.asarray(est.poses, dtype=float)
            err = metrics.pair_errors(relative(e[:-1], e[1:]), relative(q[:-1], q[1:]))
            ok = np.all(np.isfinite(q[:-1]), axis=1) & np.all(np.isfinite(q[1:]), axis=1)
            judge = "ground truth"
        else:
            assert ref is not None
            which, _, err, ok = pairs_against_reference(est, ref, name, None)
            judge = f"per-pair reference ({which})"
        out[name] = VoErrors(name, err["err_pos_m"][ok], np.abs(err["err_heading_deg"][ok]), judge)
    return out
