"""What the calibration takes as the truth of a log's motion: the body's relative motion between consecutive
scans, and which of those pairs it may be trusted on.

Three sources, best first: the dataset's own ground truth (a simulated log), a per-pair reference built from
the scans (``navscope reference``, RUN/reference/; its unscored pairs are not trusted), or, for a real log
without one, the best VO solution (vo-plicp-at) standing in, which :attr:`Truth.kind` says.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navscope.dataset import Dataset
from navscope.errors import InputError
from navscope.nav.solutions import VoSolution
from navscope.reference.read import read_reference
from navscope.rundir import REFERENCE as REFERENCE_DIR
from navscope.rundir import RunDir
from navscope.trajectory import poses_at, relative

__all__ = ["Truth", "truth_of", "relative_motions"]

#: the kinds of truth, as the profile and the comparison name them
GROUND_TRUTH = "ground truth"
REFERENCE = "per-pair reference from the scans"
STAND_IN = "vo-plicp-at stands in (no reference given: build one with `navscope reference RUN`)"


@dataclass(frozen=True)
class Truth:
    """Per scan pair k -> k+1: the body's motion ``rel[k]`` (dx m, dy m in the frame at k, dtheta rad) and
    whether it is trusted (``ok[k]``); ``kind`` names the source."""

    rel: np.ndarray
    ok: np.ndarray
    kind: str
    source: str

    def __post_init__(self) -> None:
        if self.rel.ndim != 2 or self.rel.shape[1] != 3 or self.ok.shape != (self.rel.shape[0],):
            raise ValueError("Truth: rel must be (N-1, 3) and ok (N-1,)")

    @property
    def is_measured(self) -> bool:
        """True when the truth is not a solution under test standing in."""
        return self.kind != STAND_IN


def relative_motions(poses: np.ndarray) -> np.ndarray:
    """(N-1, 3) motions between consecutive poses, in the frame of the first of each pair."""
    p = np.asarray(poses, dtype=float)
    return relative(p[:-1], p[1:])


def truth_of(dataset: Dataset, reference: str | Path | None = None, stand_in: bool = True) -> Truth:
    """The truth of ``dataset``'s motion at its scans (see the module's docstring). ``reference``: a run folder
    or its ``reference/`` folder, built on this same log. Without ground truth or a reference, ``stand_in``
    runs vo-plicp-at on the log; otherwise an InputError says what to give."""
    scans = dataset.scans
    if scans is None or len(scans) < 3:
        raise InputError("calibrate: the dataset has no laser scans (at least 3 are needed)")
    if reference is not None:
        return _from_reference(dataset, Path(reference))
    gt = dataset.ground_truth
    if gt is not None and len(gt) >= 2:
        poses = poses_at(gt.t, gt.poses, scans.t)
        rel = relative_motions(poses)
        return Truth(rel, np.isfinite(rel).all(axis=1), GROUND_TRUTH, "the dataset's ground truth")
    if not stand_in:
        raise InputError(
            "calibrate: the log has no ground truth and no reference was given (`--reference RUN`, a run with "
            "`navscope reference RUN` built)"
        )

    out = VoSolution("plicp-at").run(dataset, {})  # the policy `navscope run` uses (guess, interlace)
    rel = relative_motions(np.asarray(out.trajectory.poses, dtype=float))
    return Truth(rel, np.isfinite(rel).all(axis=1), STAND_IN, "vo-plicp-at on this log")


def _from_reference(dataset: Dataset, path: Path) -> Truth:

    run = path.parent if path.name == REFERENCE_DIR else path
    ref = read_reference(run)
    if ref is None:
        raise InputError(f"{run}: no reference/ folder; build it with `navscope reference {run}`")
    scans = dataset.scans
    assert scans is not None
    t_ref = np.asarray(ref.trajectory.t, dtype=float)
    if t_ref.shape != scans.t.shape or not np.allclose(t_ref, scans.t, rtol=0.0, atol=1e-4):
        raise InputError(
            f"{RunDir(run).reference_dir}: its {t_ref.shape[0]} poses are not at this log's {len(scans)} scan stamps "
            "(a reference built on another log?)"
        )
    rel = ref.relative("primary")
    ok = np.asarray(ref.pairs["scored"], dtype=bool) & np.isfinite(rel).all(axis=1)
    return Truth(rel, ok, REFERENCE, str(RunDir(run).reference_dir))
