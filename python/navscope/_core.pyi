# Type stubs of the Rust extension navscope._core (kept true by tests/test_core_stubs.py).
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

# the core's lists of names (crates/core/src/params.rs and icp/)
VARIANTS: tuple[str, ...]
EXTRA_VARIANTS: tuple[str, ...]
REASONS: tuple[str, ...]
HYPOTHESES: tuple[str, ...]
DIAGNOSTIC_COLUMNS: tuple[str, ...]
ITERATION_COLUMNS: tuple[str, ...]
CORRESPONDENCE_COLUMNS: tuple[str, ...]
# the parameter table: one dict per parameter with name, kind ("int", "float", "enum"), default, min, max
# (None for an enum), min_exclusive, choices (a tuple of names for an enum, else None) and doc
PARAMETERS: tuple[dict[str, Any], ...]
# the per-variant defaults: one dict per departure from PARAMETERS with variant, name, value and reason
VARIANT_DEFAULTS: tuple[dict[str, Any], ...]

_F64 = npt.NDArray[np.float64]

def match_xy(
    data: _F64,
    model: _F64,
    variant: str,
    guess: tuple[float, float, float],
    params: dict[str, Any] | Params | None = None,
    correspondences: str = "none",
) -> Match: ...
def odometry_polar(
    ranges: _F64,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    variant: str,
    guesses: _F64 | None = None,
    params: dict[str, Any] | Params | None = None,
    previous: tuple[float, float, float] | None = None,
) -> tuple[_F64, dict[str, Any], dict[str, np.ndarray]]: ...
def odometry_xy(
    scans: list[_F64],
    variant: str,
    guesses: _F64 | None = None,
    params: dict[str, Any] | Params | None = None,
    previous: tuple[float, float, float] | None = None,
) -> tuple[_F64, dict[str, Any], dict[str, np.ndarray]]: ...
def zhang_threshold(
    distances: _F64,
    dmax_prev: float,
    resolution: float,
    xi_bins: int = 16,
    xi_valley_ratio: float = 0.6,
) -> tuple[float, float, float, int, int] | None: ...
def nearest(model: _F64, queries: _F64, method: str, repeats: int = 1) -> tuple[npt.NDArray[np.int64], _F64, float]: ...

# the multi-scan reference (crates/core/src/reference.rs): edge statuses in the enum's order
EDGE_STATUSES: tuple[str, ...]

def reference_pairs(stamps: _F64, neighbours: int, window: float) -> npt.NDArray[np.int64]: ...
def reference_edges(
    ranges: _F64,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    poses: _F64,
    pairs: npt.NDArray[np.int64],
    variant: str,
    params: dict[str, Any] | Params | None = None,
    options: dict[str, Any] | None = None,
) -> dict[str, Any]: ...
def reference_fit(
    ranges: _F64,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    pairs: npt.NDArray[np.int64],
    rel: _F64,
    variant: str,
    radius: float,
    params: dict[str, Any] | Params | None = None,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
def solve_pose_graph(
    init: _F64,
    ij: npt.NDArray[np.int64],
    z: _F64,
    info: _F64,
    robust: npt.NDArray[np.bool_],
    cauchy: float = 2.0,
    max_iterations: int = 20,
    tol: float = 1e-5,
) -> dict[str, Any]: ...

class Params:
    """Matcher parameters parsed and checked once (from a dict of PARAMETERS names), reused by many calls."""

    def __init__(self, params: dict[str, Any] | None = None) -> None: ...

class Match:
    """One match's result, held by the core; arrays and the trace are built on each call."""

    @property
    def pose(self) -> tuple[float, float, float]: ...
    @property
    def guess(self) -> tuple[float, float, float]: ...
    @property
    def converged(self) -> bool: ...
    @property
    def reason(self) -> str: ...
    @property
    def iterations(self) -> int: ...
    @property
    def n_points(self) -> int: ...
    @property
    def n_candidates(self) -> int: ...
    @property
    def n_valid(self) -> int: ...
    @property
    def residual(self) -> float: ...
    @property
    def inliers(self) -> int: ...
    @property
    def hypothesis(self) -> str: ...
    @property
    def hypotheses(self) -> int: ...
    @property
    def spread(self) -> tuple[float, float]: ...
    @property
    def dmax(self) -> float: ...
    @property
    def char_len(self) -> float: ...
    @property
    def condition(self) -> float: ...
    @property
    def rotation_condition(self) -> float: ...
    @property
    def n_all(self) -> int: ...
    @property
    def residual_all(self) -> float: ...
    @property
    def condition_all(self) -> float: ...
    @property
    def time_us(self) -> float: ...
    def hessian(self) -> _F64: ...
    def eigenvalues(self) -> _F64: ...
    def eigenvectors(self) -> _F64: ...
    def weak_direction(self) -> _F64: ...
    def covariance(self) -> _F64: ...
    def trace(self) -> dict[str, np.ndarray]: ...
    def correspondences(self) -> dict[str, np.ndarray]: ...

class StreamMatcher:
    def __init__(self, variant: str, params: dict[str, Any] | Params | None = None) -> None: ...
    def push_xy(self, xy: _F64, guess: tuple[float, float, float] | None = None) -> Match | None: ...
    def push_polar(
        self,
        ranges: _F64,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        guess: tuple[float, float, float] | None = None,
    ) -> Match | None: ...
    @property
    def pose(self) -> tuple[float, float, float]: ...
    @property
    def count(self) -> int: ...
    @property
    def variant(self) -> str: ...
    def reset(self) -> None: ...

class MapOdometry:
    """Odometry against a local map (map='local'), block by block: map, pose and prediction carry over."""

    def __init__(
        self,
        variant: str,
        params: dict[str, Any] | Params | None = None,
        previous: tuple[float, float, float] | None = None,
    ) -> None: ...
    def extend_polar(
        self,
        ranges: _F64,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        guesses: _F64 | None = None,
    ) -> tuple[_F64, dict[str, Any], dict[str, Any]]: ...
    @property
    def pose(self) -> tuple[float, float, float]: ...
    @property
    def count(self) -> int: ...
    @property
    def keyframes(self) -> tuple[list[int], list[int]]: ...
