"""One scan pair studied by the core: every VO variant matched from the same first guess with its own
parameters; per variant the core's result, its per-iteration trace, the correspondences the matcher made (each
iteration's and the final association's, as :func:`navscope.match` records them with
``correspondences="iterations"``) and, given the true relative pose, the error of every estimate.

The pair is (k-1, k): scan k is the data scan, scan k-1 the model; a pose maps data points into the model's
(laser) frame. Points are given in scan order with invalid beams as NaN rows (:func:`scan_xy`), so that a
correspondence's ``data_row`` / ``model_row`` is its beam index. ``navscope analyze``
(:mod:`navscope.singularity.analyze`) writes this study; the report's drill-down (:mod:`navscope.report.drill`)
embeds it, each variant matched with the run's own parameters (``run.json``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navscope.errors import NavscopeError
from navscope.icp.matching import MatchResult, match
from navscope.trajectory import wrap_angle

__all__ = ["PairStudy", "TRACE_COLUMNS", "VariantStudy", "errors_to", "scan_xy", "study_pair"]

# the per-iteration columns of the core's trace a study keeps (the pose columns give the convergence profile)
TRACE_COLUMNS = ("iteration", "n_candidates", "n_valid", "dmax", "mean_dist", "median_dist", "x", "y", "theta")


def scan_xy(ranges: np.ndarray, angles: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """(B, 2) points in the laser frame, in scan order; invalid beams are NaN rows."""
    r = np.asarray(ranges, dtype=float).copy()
    with np.errstate(invalid="ignore"):
        bad = ~(np.isfinite(r) & (r > range_min) & (r < range_max))
    r[bad] = np.nan
    return np.column_stack([r * np.cos(angles), r * np.sin(angles)])


def _pose3(p: Any) -> tuple[float, float, float]:
    x, y, th = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return (x, y, th)


def errors_to(truth: Any, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (rad, absolute) error of each pose (K, 3) to the true relative pose."""
    ref = np.asarray(truth, dtype=float)
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    return np.hypot(p[:, 0] - ref[0], p[:, 1] - ref[1]), np.abs(wrap_angle(p[:, 2] - ref[2]))


@dataclass(frozen=True)
class VariantStudy:
    """One variant on the pair: the core's result (None when the match could not be made: ``error`` says
    why) and the parameters it was matched with."""

    variant: str
    params: Mapping[str, Any]
    result: MatchResult | None
    error: str | None = None

    @property
    def trace(self) -> dict[str, np.ndarray]:
        """The core's per-iteration columns (``TRACE_COLUMNS``)."""
        if self.result is None:
            return {}
        tr = self.result.trace
        return {c: np.asarray(tr[c]) for c in TRACE_COLUMNS if c in tr}

    def estimates(self) -> np.ndarray:
        """(1 + iterations, 3): the first guess, then the pose after each iteration."""
        if self.result is None:
            return np.zeros((0, 3))
        tr = self.trace
        it = np.column_stack([tr["x"], tr["y"], tr["theta"]]) if "x" in tr else np.zeros((0, 3))
        return np.vstack([np.asarray(self.result.guess, dtype=float)[None, :], it])

    def correspondences(self, iteration: int) -> dict[str, np.ndarray]:
        """The pairs the matcher kept in ``iteration`` (1-based; 0 = the final association at the returned
        pose): ``navscope.icp.matching.CORRESPONDENCE_COLUMNS``."""
        if self.result is None:
            return {}
        return self.result.correspondences_at(iteration)


@dataclass(frozen=True)
class PairStudy:
    """Every variant on the pair (k-1, k) from one first guess; ``truth`` the true relative pose, if known."""

    guess: tuple[float, float, float]
    truth: tuple[float, float, float] | None
    n_data: int
    n_model: int
    variants: dict[str, VariantStudy] = field(default_factory=dict)


def study_pair(
    data_xy: np.ndarray,
    model_xy: np.ndarray,
    variants: Sequence[str],
    guess: Any,
    truth: Any = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
) -> PairStudy:
    """Match ``data_xy`` against ``model_xy`` with each variant from ``guess``, recording each iteration's
    correspondences; ``params[variant]``: that variant's IcpParams fields (the run's own, or overrides; its
    defaults without). A match the core refuses (bad input or parameters) is recorded with its error, the
    other variants are studied all the same."""
    g = _pose3(guess)
    out = PairStudy(
        guess=g,
        truth=None if truth is None else _pose3(truth),
        n_data=int(np.all(np.isfinite(data_xy), axis=1).sum()),
        n_model=int(np.all(np.isfinite(model_xy), axis=1).sum()),
    )
    for v in variants:
        kw = dict((params or {}).get(v) or {})
        try:
            res = match(data_xy, model_xy, variant=v, guess=g, correspondences="iterations", **kw)
        except NavscopeError as exc:
            out.variants[v] = VariantStudy(v, kw, None, f"{type(exc).__name__}: {exc}")
            continue
        out.variants[v] = VariantStudy(v, kw, res)
    return out
