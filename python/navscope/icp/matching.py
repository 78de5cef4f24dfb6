"""Scan matching from Python: one pair (:func:`match`), a whole log (:func:`odometry`), or online
(:class:`ScanMatcher`). The work is done in the Rust core (``navscope._core``) with the GIL released.

Variants (docs/architecture.md 3.1): ``nn-at``, ``nn-dist`` (nearest model point), ``interp-at``, ``interp-dist``
(pseudo-point on the line through the nearest model point and its neighbour along the scan), each with
Zhang's adaptive threshold (``at``) or a static one (``dist``), and ``plicp-at`` (Censi's point-to-line metric,
solved exactly at every iteration).

A match returns the pose ``(x, y, theta)`` that maps data points into the model frame, why it stopped
(``converged``, ``max_iterations``, ``too_few_correspondences``, ``oscillation``, ``diverged``,
``degenerate``), the
per-iteration trace, and diagnostics built from the model normals: the 3x3 normal matrix H (rows
``[n^T, n^T (R p)^perp]``), its eigenvalues (ascending) and eigenvectors after scaling rotation by the RMS range
``char_len`` of the data points, the condition number, the weak direction (unit vector in ``(x, y,
char_len * theta)``, model frame) and the covariance ``sigma^2 H^-1`` (Bengtsson & Baerveldt 2003, with
point-to-line residuals; for the ``nn`` variants it is an optimistic indication, see docs/algorithms.md 4.4).

Counts: ``n_points`` valid data points; ``n_valid`` the pairs the threshold keeps; ``n_candidates`` the
associated points: per match (final pose), every point with a nearest model point (for ``interp``/``plicp``:
one with a neighbour on the same surface), so ``rejection_ratio`` is the share the final threshold rejects;
per iteration (trace), only those within the search radius of that iteration (the threshold, plus for the
segment associations the longest model segment), since farther pairs cannot be kept.
``n_valid <= n_candidates <= n_points`` always. ``inliers``: data points within ``inlier_radius`` of the model
at the final pose (the robust guess policy's criterion).

Never a convergence it has not reached: a match that settles is reported ``converged`` only when it keeps at
least ``min_valid_ratio`` of its data points (else ``too_few_correspondences``) and its normal matrix's condition
number is at most ``max_condition`` (else ``degenerate``: identical or collinear points) and its rotation's
condition number (``rotation_condition``: the rotation against the best-fixed direction once the translation is
free) at most ``max_rotation_condition`` (100; else ``degenerate``: a round room, whose rotation no scan fixes). Zhang's initial
threshold is floored at ``dmax0_min``, so that dense point sets (10^5-10^6 points, a resolution of micrometres)
are matched from a physical distance; the cost grows about linearly with the points (the README's "Dense
point sets" gives time and memory at 10^6 points).

Nearest-neighbour search (``nn_search``): all four methods are exact and give identical matches; chosen by
measurement inside the full ICP loop (benchmarks/bench_match.py), the scan's angular order is the fastest
(on FR079, 360 beams, nn-dist: angular 81 us per pair, grid 115, kd-tree 140, brute force 235), helped by
a per-point cache that proves by the triangle inequality when the previous answer still holds.

Correspondences: ``match(..., correspondences="final")`` records the pairs the core kept at the returned pose
(the pairs the diagnostics describe), ``"iterations"`` also those each iteration's solve used;
``MatchResult.correspondences`` holds them as columns (``CORRESPONDENCE_COLUMNS``: ``iteration`` (0 = final),
``data_row`` and ``model_row`` (the rows of the inputs), ``target_x``, ``target_y`` (the point the data point is
pulled towards, model frame: the nearest model point for ``nn``, the closest point of the model polyline for
``interp``, the foot on the model line for ``plicp``) and ``dist`` (the distance the threshold judged)).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from navscope import _core
from navscope.dataset import Dataset, PoseStream, Scans
from navscope.errors import ConfigError, InputError
from navscope.icp.params import IcpParams
from navscope.trajectory import Trajectory

__all__ = [
    "VARIANTS",
    "EXTRA_VARIANTS",
    "REASONS",
    "HYPOTHESES",
    "DIAGNOSTIC_COLUMNS",
    "ITERATION_COLUMNS",
    "CORRESPONDENCE_COLUMNS",
    "CORRESPONDENCE_MODES",
    "MatchResult",
    "OdometryResult",
    "ScanMatcher",
    "Trace",
    "ZhangUpdate",
    "match",
    "odometry",
    "zhang_threshold",
    "nearest",
]

# the names of the core, the one source for the package (crates/core/src: params.rs VARIANTS and
# EXTRA_VARIANTS; icp/ REASONS in the termination enum's order, HYPOTHESES, DIAGNOSTIC_COLUMNS, ITERATION_COLUMNS)
VARIANTS: tuple[str, ...] = tuple(_core.VARIANTS)
# further variants the core runs when asked for by name (with the field defaults of IcpParams)
EXTRA_VARIANTS: tuple[str, ...] = tuple(_core.EXTRA_VARIANTS)
REASONS: tuple[str, ...] = tuple(_core.REASONS)
HYPOTHESES: tuple[str, ...] = tuple(_core.HYPOTHESES)
DIAGNOSTIC_COLUMNS: tuple[str, ...] = tuple(_core.DIAGNOSTIC_COLUMNS)
ITERATION_COLUMNS: tuple[str, ...] = tuple(_core.ITERATION_COLUMNS)
CORRESPONDENCE_COLUMNS: tuple[str, ...] = tuple(_core.CORRESPONDENCE_COLUMNS)
# what a match records of its correspondences: nothing, the final association's, each iteration's too
CORRESPONDENCE_MODES: tuple[str, ...] = ("none", "final", "iterations")


class Trace(Mapping[str, np.ndarray]):
    """Per-iteration columns of one match, as numpy arrays (``trace["n_valid"]``, ...)."""

    def __init__(self, columns: Mapping[str, np.ndarray]):
        c = dict(columns)
        c.pop("pair", None)
        self._c = c

    def __getitem__(self, key: str) -> np.ndarray:
        return self._c[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._c)

    def __len__(self) -> int:
        return len(self._c)

    @property
    def n_iterations(self) -> int:
        return int(self._c["iteration"].shape[0])

    def __repr__(self) -> str:
        return f"Trace({self.n_iterations} iterations: {', '.join(self._c)})"


class MatchResult:
    """The outcome of one match (see the module doc for the meaning of the diagnostics). The core holds
    it (its fields are read-only properties), and each array (``hessian``, ``eigenvalues``, ``eigenvectors``, ``weak_direction``,
    ``covariance``) and the ``trace`` is built the first time it is read, then kept."""

    __slots__ = ("_c", "_memo", "variant")

    def __init__(self, core: _core.Match, variant: str) -> None:
        self._c = core
        self.variant = variant
        self._memo: dict[str, Any] = {}

    def _array(self, name: str) -> np.ndarray:
        a = self._memo.get(name)
        if a is None:
            a = self._memo[name] = getattr(self._c, name)()
        return a

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, theta) that maps data points into the model frame."""
        return self._c.pose

    @property
    def guess(self) -> tuple[float, float, float]:
        """The first guess the match started from."""
        return self._c.guess

    @property
    def converged(self) -> bool:
        return self._c.converged

    @property
    def reason(self) -> str:
        """Why it stopped (one of ``REASONS``)."""
        return self._c.reason

    @property
    def iterations(self) -> int:
        return self._c.iterations

    @property
    def n_points(self) -> int:
        return self._c.n_points

    @property
    def n_candidates(self) -> int:
        return self._c.n_candidates

    @property
    def n_valid(self) -> int:
        return self._c.n_valid

    @property
    def residual(self) -> float:
        return self._c.residual

    @property
    def inliers(self) -> int:
        return self._c.inliers

    @property
    def hypothesis(self) -> str:
        return self._c.hypothesis

    @property
    def hypotheses(self) -> int:
        return self._c.hypotheses

    @property
    def spread(self) -> tuple[float, float]:
        """(m, rad) between the given guess and the constant-velocity prediction."""
        return self._c.spread

    @property
    def dmax(self) -> float:
        return self._c.dmax

    @property
    def char_len(self) -> float:
        return self._c.char_len

    @property
    def condition(self) -> float:
        return self._c.condition

    @property
    def n_all(self) -> int:
        """Pairs of the pre-rejection set: the candidates within the variant's static gate
        ``max(params.dmax, dmax)`` at the final pose (for a ``*-dist`` variant, the kept pairs)."""
        return self._c.n_all

    @property
    def residual_all(self) -> float:
        """Mean distance (m) of the pre-rejection set's pairs at the final pose."""
        return self._c.residual_all

    @property
    def condition_all(self) -> float:
        """Condition number of the pre-rejection set's normal matrix: far below :attr:`condition` when the
        variant's own rejection, not the scene, left the kept pairs degenerate."""
        return self._c.condition_all

    @property
    def time_us(self) -> float:
        return self._c.time_us

    @property
    def hessian(self) -> np.ndarray:
        return self._array("hessian")

    @property
    def eigenvalues(self) -> np.ndarray:
        return self._array("eigenvalues")

    @property
    def eigenvectors(self) -> np.ndarray:
        return self._array("eigenvectors")

    @property
    def weak_direction(self) -> np.ndarray:
        return self._array("weak_direction")

    @property
    def covariance(self) -> np.ndarray:
        return self._array("covariance")

    @property
    def trace(self) -> Trace:
        t = self._memo.get("trace")
        if t is None:
            t = self._memo["trace"] = Trace(self._c.trace())
        return t

    @property
    def correspondences(self) -> dict[str, np.ndarray]:
        """The correspondences the match recorded (``CORRESPONDENCE_COLUMNS``; empty columns unless the match
        was asked for them): one row per kept pair, ``iteration`` 0 for the final association."""
        c = self._memo.get("correspondences")
        if c is None:
            c = self._memo["correspondences"] = dict(self._c.correspondences())
        return c

    def correspondences_at(self, iteration: int) -> dict[str, np.ndarray]:
        """The recorded pairs of one iteration (1-based; 0 = the final association at the returned pose)."""
        c = self.correspondences
        sel = c["iteration"] == iteration
        return {k: v[sel] for k, v in c.items()}

    @property
    def valid_ratio(self) -> float:
        return self.n_valid / self.n_points if self.n_points else 0.0

    @property
    def inlier_ratio(self) -> float:
        return self.inliers / self.n_points if self.n_points else 0.0

    def __repr__(self) -> str:
        x, y, t = self.pose
        return (
            f"MatchResult(variant={self.variant!r}, pose=({x:.6g}, {y:.6g}, {t:.6g}), reason={self.reason!r}, "
            f"iterations={self.iterations}, n_points={self.n_points}, n_valid={self.n_valid}, "
            f"residual={self.residual:.4g}, condition={self.condition:.4g})"
        )


@dataclass
class OdometryResult:
    """Odometry over a log: ``poses`` (N, 3) laser poses (the first at the identity), ``diagnostics`` (one
    (N-1,) column per name of ``DIAGNOSTIC_COLUMNS``; row k-1 is the pair (k-1, k), scan k matched against
    scan k-1) and ``iterations`` (flat columns of ``ITERATION_COLUMNS``, joined to the pairs by ``pair``)."""

    poses: np.ndarray
    diagnostics: dict[str, np.ndarray]
    iterations: dict[str, np.ndarray]
    variant: str
    params: IcpParams
    #: the interlace estimate that set ``params.sweeps`` (:func:`navscope.icp.interlace.estimate_interlace`,
    #: from the scans and the guesses' turn rate), or why there is none (``sweeps`` given, no guesses, points)
    interlace: dict[str, Any] | None = None

    @property
    def relative(self) -> np.ndarray:
        """(N-1, 3) relative poses: scan k in the frame of scan k-1."""
        d = self.diagnostics
        return np.column_stack([d["dx"], d["dy"], d["dtheta"]]) if len(d["dx"]) else np.zeros((0, 3))

    def __len__(self) -> int:
        return int(self.poses.shape[0])


class ZhangUpdate(NamedTuple):
    """One update of Zhang's rule: the new threshold, the mean and standard deviation of the distances the
    previous threshold kept, the branch (1: mu < D, 2: mu < 3D, 3: mu < 6D, 4: xi) and how many it kept."""

    dmax: float
    mu: float
    sigma: float
    branch: int
    n_kept: int


def _params(variant: str, params: dict[str, Any]) -> IcpParams:
    """The parameters of a call: the variant's defaults, then the fields an ``IcpParams`` given as
    ``params=`` sets explicitly, then keyword overrides (one set of defaults for the API and the CLI). The
    keywords are validated here, where they enter; an ``IcpParams`` given alone is not validated again."""
    if variant not in VARIANTS and variant not in EXTRA_VARIANTS:
        raise ConfigError(f"variant: unknown {variant!r} (expected one of {', '.join(VARIANTS)})")
    given = params.pop("params", None)
    if given is not None and not isinstance(given, IcpParams):
        raise ConfigError(f"params: expected an IcpParams, got {type(given).__name__}")
    own = given.model_dump(include=set(given.model_fields_set)) if given is not None else {}
    key = (variant, tuple(sorted({**own, **params}.items(), key=lambda kv: kv[0])))
    try:
        hit = _PARAMS_CACHE.get(key)
    except TypeError:  # an unhashable value: validation will say what is wrong with it
        hit = None
    if hit is not None:
        return hit
    if given is not None and not params:  # validated when it was made: the variant's defaults under its fields
        p = _params(variant, {}).model_copy(update=own)
    else:
        p = IcpParams.for_variant(variant, **{**own, **params})
    if len(_PARAMS_CACHE) < 256:
        with contextlib.suppress(TypeError):
            _PARAMS_CACHE[key] = p
    return p


# validated parameters by (variant, overrides): IcpParams is frozen, and validating costs more than a small match
_PARAMS_CACHE: dict[tuple[Any, ...], IcpParams] = {}
_PREPARED: dict[int, tuple[IcpParams, _core.Params]] = {}


def _prepared(p: IcpParams) -> _core.Params:
    """``p`` parsed and checked by the core once, remembered for the parameters of recent calls."""
    hit = _PREPARED.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    c = _call(_core.Params, p.to_core())
    if len(_PREPARED) >= 256:
        _PREPARED.clear()
    _PREPARED[id(p)] = (p, c)
    return c


def _xy(a: Any, what: str) -> np.ndarray:
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == 2:
        return a
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: not a numeric array ({exc})") from None
    if arr.ndim == 2 and arr.shape[0] == 0:
        arr = arr.reshape(0, 2) if arr.shape[1] in (0, 2) else arr
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{what}: expected an (N, 2) array of points, got shape {arr.shape}")
    return arr


def _guess(g: Any, what: str = "guess") -> tuple[float, float, float]:
    if (isinstance(g, (tuple, list)) or (isinstance(g, np.ndarray) and g.ndim == 1)) and len(g) == 3:
        try:  # the common case, without building arrays
            x, y, t = float(g[0]), float(g[1]), float(g[2])
            if math.isfinite(x) and math.isfinite(y) and math.isfinite(t):
                return (x, y, t)
        except (TypeError, ValueError):
            pass
    try:
        v = np.asarray(g, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: expected (x, y, theta) ({exc})") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{what}: expected three finite numbers (x, y, theta), got {g!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _call(fn: Any, *args: Any, **kw: Any) -> Any:
    try:
        return fn(*args, **kw)
    except ValueError as exc:  # the core's bad-input errors
        raise InputError(str(exc)) from None


def match(
    data_xy: Any,
    model_xy: Any,
    variant: str = "interp-at",
    guess: Sequence[float] = (0.0, 0.0, 0.0),
    correspondences: str = "none",
    **params: Any,
) -> MatchResult:
    """Match ``data_xy`` (N, 2) against ``model_xy`` (M, 2), both in scan order (NaN rows are ignored),
    starting from ``guess``. ``params`` are :class:`IcpParams` fields (or ``params=IcpParams(...)``).
    ``correspondences`` (one of ``CORRESPONDENCE_MODES``): which of the pairs the core made the result
    records (:attr:`MatchResult.correspondences`)."""
    if correspondences not in CORRESPONDENCE_MODES:
        raise ConfigError(
            f"correspondences: expected one of {', '.join(CORRESPONDENCE_MODES)}, got {correspondences!r}"
        )
    hit = None if params else _PARAMS_CACHE.get((variant, ()))  # the variant's defaults, validated before
    p = hit if hit is not None else _params(variant, dict(params))
    d = _xy(data_xy, "data_xy")
    m = _xy(model_xy, "model_xy")
    out = _call(_core.match_xy, d, m, variant, _guess(guess), _prepared(p), correspondences)
    return MatchResult(out, variant)


def _guesses(guesses: Any, n: int) -> np.ndarray | None:
    if guesses is None:
        return None
    try:
        g = np.asarray(guesses, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"guesses: not a numeric array ({exc})") from None
    if g.size == 0 and n <= 1:
        return np.zeros((0, 3))
    if g.ndim != 2 or g.shape != (max(n - 1, 0), 3):
        raise InputError(f"guesses: expected shape ({max(n - 1, 0)}, 3) for {n} scans, got {g.shape}")
    if not np.all(np.isfinite(g)):
        bad = int(np.argwhere(~np.isfinite(g))[0][0])
        raise InputError(f"guesses: row {bad} is not finite")
    return g


def odometry(
    scans: Any, variant: str = "nn-at", guesses: Any = None, previous: Sequence[float] | None = None, **params: Any
) -> OdometryResult:
    """Scan-matching odometry over a whole log.

    ``scans``: a :class:`navscope.Scans` (polar ranges; conversion and validity in the core) or a list of
    (Ni, 2) point arrays. ``guesses`` (N-1, 3): the given relative pose of scan k in the frame of scan k-1
    (e.g. encoder increments); zero motion when None. What each pair is matched from follows
    ``guess_policy`` (default ``robust``, see :class:`navscope.icp.params.IcpParams`); the diagnostics say per
    pair which hypothesis won (``hypothesis``), how many were matched (``hypotheses``) and how far apart the
    given guess and the constant-velocity prediction were (``spread_t`` m, ``spread_theta`` rad).
    ``previous``: the estimate of the pair before the first (a log matched in blocks keeps its
    constant-velocity prediction across blocks).

    An interlaced scanner (two sweeps per scan, a SICK LMS at 0.5 deg) is found as ``navscope run`` finds it,
    from the scans and the turn rate of the guesses at the scans' stamps, and ``sweeps`` set to 2 unless it is
    given; ``OdometryResult.interlace`` holds the estimate, or why there is none (no guesses, or point arrays
    without stamps: give ``sweeps``). With the same guesses, the defaults are those of ``navscope run``.
    """
    params = dict(params)
    given = params.get("params")
    ranges = g = None
    if isinstance(scans, Scans):
        ranges = np.ascontiguousarray(scans.ranges, dtype=float)
        g = _guesses(guesses, ranges.shape[0])
    if "sweeps" in params or (isinstance(given, IcpParams) and "sweeps" in given.model_fields_set):
        interlace: dict[str, Any] = {"note": "sweeps given"}
    elif ranges is None:
        interlace = {"note": _NO_STAMPS}
    elif g is None:
        interlace = {"note": _NO_TURN_RATE}
    else:
        interlace = _interlace_from_guesses(scans, g)
        params["sweeps"] = int(interlace["sweeps"])
    p = _params(variant, params)
    if "sweeps" not in interlace:
        interlace = {"sweeps": p.sweeps, **interlace}
    prev = None if previous is None else _guess(previous, "previous")
    if isinstance(scans, Scans):
        poses, diag, it = _call(
            _core.odometry_polar,
            ranges,
            float(scans.angle_min),
            float(scans.angle_increment),
            float(scans.range_min),
            float(scans.range_max),
            variant,
            g,
            _prepared(p),
            prev,
        )
    elif isinstance(scans, (list, tuple)):
        arrays = [_xy(s, f"scans[{k}]") for k, s in enumerate(scans)]
        g = _guesses(guesses, len(arrays))
        poses, diag, it = _call(_core.odometry_xy, arrays, variant, g, _prepared(p), prev)
    else:
        raise InputError(f"scans: expected a navscope.Scans or a list of (N, 2) arrays, got {type(scans).__name__}")
    diag["reason"] = np.asarray(diag["reason"], dtype=object)
    diag["hypothesis"] = np.asarray(diag["hypothesis"], dtype=object)
    return OdometryResult(poses=poses, diagnostics=diag, iterations=it, variant=variant, params=p, interlace=interlace)


_NO_STAMPS = (
    "not estimated: points without stamps (give a navscope.Scans with its stamps and guesses, or sweeps=2 for an "
    "interlaced scanner)"
)
_NO_TURN_RATE = "not estimated: no guesses for the turn rate (give sweeps=2 for an interlaced scanner)"


def _interlace_from_guesses(scans: Scans, g: np.ndarray) -> dict[str, Any]:
    """The interlace estimate of ``navscope run`` with the chained guesses standing for the encoder."""
    from navscope.icp.interlace import estimate_interlace  # it matches with navscope.match: an import cycle

    poses = Trajectory.from_increments(scans.t, g).poses
    return estimate_interlace(Dataset(scans=scans, odom=PoseStream(scans.t.copy(), poses)))


class ScanMatcher:
    """Online odometry: push one scan at a time, get the pose of that scan and the meta-data of its match.

    ``geometry`` (``angle_min, angle_increment, range_min, range_max``) lets :meth:`push` take 1-D ranges;
    (N, 2) point arrays are always accepted. :meth:`from_scans` takes the geometry of a :class:`Scans`.
    """

    def __init__(
        self,
        variant: str = "nn-at",
        geometry: tuple[float, float, float, float] | None = None,
        **params: Any,
    ) -> None:
        self.params = _params(variant, dict(params))
        self.variant = variant
        self.geometry = None if geometry is None else tuple(float(v) for v in geometry)
        if self.geometry is not None and len(self.geometry) != 4:
            raise InputError("geometry: expected (angle_min, angle_increment, range_min, range_max)")
        self._m = _call(_core.StreamMatcher, variant, _prepared(self.params))

    @classmethod
    def from_scans(cls, scans: Scans, variant: str = "nn-at", **params: Any) -> ScanMatcher:
        return cls(variant, (scans.angle_min, scans.angle_increment, scans.range_min, scans.range_max), **params)

    def push(self, scan: Any, guess: Sequence[float] | None = None) -> MatchResult | None:
        """Add a scan (1-D ranges with ``geometry``, or (N, 2) points); its match against the previous one,
        or None for the first scan. ``guess``: its relative pose in the previous scan's frame."""
        g = None if guess is None else _guess(guess)
        arr = np.asarray(scan, dtype=float)
        if arr.ndim == 1:
            if self.geometry is None:
                raise InputError("scan: 1-D ranges need the ScanMatcher's geometry (or pass (N, 2) points)")
            out = _call(self._m.push_polar, arr, *self.geometry, g)
        else:
            out = _call(self._m.push_xy, _xy(arr, "scan"), g)
        return None if out is None else MatchResult(out, self.variant)

    @property
    def pose(self) -> tuple[float, float, float]:
        """Pose of the latest scan in the frame of the first."""
        x, y, theta = self._m.pose
        return (float(x), float(y), float(theta))

    @property
    def count(self) -> int:
        return int(self._m.count)

    def reset(self) -> None:
        self._m.reset()


_DEFAULTS = IcpParams()


def zhang_threshold(
    distances: Any,
    dmax_prev: float,
    resolution: float,
    xi_bins: int = _DEFAULTS.xi_bins,
    xi_valley_ratio: float = _DEFAULTS.xi_valley_ratio,
) -> ZhangUpdate | None:
    """One update of Zhang's adaptive threshold (the rule the ``at`` variants run); None when no distance
    passes ``dmax_prev``."""
    d = np.ascontiguousarray(distances, dtype=float).reshape(-1)
    out = _call(_core.zhang_threshold, d, float(dmax_prev), float(resolution), int(xi_bins), float(xi_valley_ratio))
    return None if out is None else ZhangUpdate(*out)


def nearest(
    model_xy: Any, queries_xy: Any, method: str = "angular", repeats: int = 1
) -> tuple[np.ndarray, np.ndarray, float]:
    """Nearest model row for each query with one search method: (row index, distance, ns per query)."""
    return _call(_core.nearest, _xy(model_xy, "model_xy"), _xy(queries_xy, "queries_xy"), method, int(repeats))
