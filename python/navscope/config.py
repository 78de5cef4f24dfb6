"""Parameters of the scan matcher (pydantic): every parameter has a doc, a default and bounds.

There is one set of defaults per variant, the same for the Python API (``navscope.match``, ``navscope.odometry``,
``ScanMatcher``) and the CLI (``navscope run``): ``IcpParams.for_variant(variant, **overrides)``, i.e. the field
defaults below with the few per-variant differences of ``VARIANT_DEFAULTS``. An ``IcpParams(...)`` passed to the
API as ``params=`` keeps the fields it sets and takes the variant's defaults for the others. A bad value is
refused with a :class:`navscope.errors.ConfigError` that names the parameter.

How the defaults were chosen (benchmarks/bench_accuracy.py on Intel, FR079 and the simulated worlds): see the
README's "Scan matching defaults" section.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from navscope.errors import ConfigError

__all__ = ["IcpParams", "VARIANT_DEFAULTS", "NN_METHODS", "GUESS_POLICIES"]

NN_METHODS = ("angular", "kdtree", "grid", "brute")
GUESS_POLICIES = ("robust", "encoder", "constant-velocity", "none")


class IcpParams(BaseModel):
    """Parameters of one ICP match (all variants). Distances in metres, angles in radians."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_iterations: int = Field(
        100, ge=1, le=100_000, description="Iteration cap; stopping there gives reason 'max_iterations'."
    )
    eps_t: float = Field(
        1e-4, gt=0.0, le=1.0, description="Convergence: stop when the translation step is below this (m)."
    )
    eps_theta: float = Field(
        1e-4, gt=0.0, le=1.0, description="Convergence: and the rotation step is below this (rad)."
    )
    dmax: float = Field(
        0.5,
        gt=0.0,
        le=1000.0,
        description="Static threshold of the 'dist' variants: pairs farther than this (m) get weight 0.",
    )
    dmax0_factor: float = Field(
        20.0,
        gt=0.0,
        le=10_000.0,
        description="'at' variants: Dmax(0) = dmax0_factor * D, D the data resolution (median spacing of "
        "consecutive points of the data scan), as in Zhang (1994).",
    )
    xi_bins: int = Field(
        16, ge=2, le=4096, description="'at' variants: bins of the distance histogram whose valley gives xi."
    )
    xi_valley_ratio: float = Field(
        0.6,
        gt=0.0,
        le=1.0,
        description="'at' variants: the valley is the first bin after the peak whose count is at most this "
        "fraction of the peak count.",
    )
    gap_min: float = Field(
        0.15,
        ge=0.0,
        le=100.0,
        description="Surface jump (interp, plicp, normals): consecutive model points farther apart than "
        "max(gap_min, gap_ratio * range * angle_step) are on different surfaces (m).",
    )
    gap_ratio: float = Field(
        6.0,
        ge=0.0,
        le=1000.0,
        description="Surface jump: multiple of the head-on beam spacing (range * angle_step) allowed "
        "between consecutive points of one surface (6 allows incidence up to about 80 degrees).",
    )
    normal_window: int = Field(
        2,
        ge=1,
        le=50,
        description="Model normals (for H and the covariance): principal axis of up to this many linked "
        "neighbours on each side.",
    )
    min_pairs: int = Field(
        10,
        ge=3,
        le=1_000_000,
        description="Fewer kept pairs than this is a failed match with reason 'too_few_correspondences'.",
    )
    max_correction_t: float = Field(
        2.0,
        gt=0.0,
        le=1e6,
        description="Divergence: the estimate moving farther than this from the guess (m) stops the match "
        "with reason 'diverged' (the pose returned is then the guess).",
    )
    max_correction_theta: float = Field(
        1.0, gt=0.0, le=10.0, description="Divergence: the same for rotation (rad)."
    )
    nn_search: Literal["angular", "kdtree", "grid", "brute"] = Field(
        "angular",
        description="Nearest-neighbour search: the scan's angular order (fastest, measured), a kd-tree, a "
        "uniform grid or brute force; all exact.",
    )
    sweeps: int = Field(
        1,
        ge=1,
        le=8,
        description="Interleaved sweeps of the scanner (1: not interlaced; 2: e.g. a SICK LMS at 0.5 deg, two "
        "1-degree sweeps taken one after the other). With 2 or more, the segment and normal neighbours of a "
        "model point come from its own sweep (beam index modulo sweeps). The VO solutions set it from the "
        "log's interlace estimate (navscope.nav.interlace).",
    )
    min_valid_ratio: float = Field(
        0.1,
        ge=0.0,
        le=1.0,
        description="A match that settles keeping fewer than this fraction of its valid data points is not "
        "converged: reason 'too_few_correspondences'.",
    )
    max_condition: float = Field(
        1e6,
        ge=1.0,
        le=1e300,
        description="A match that settles with a normal-matrix condition number above this (the geometry does "
        "not fix the pose: identical or collinear points) is not converged: reason 'degenerate'.",
    )
    dmax0_min: float = Field(
        0.05,
        ge=0.0,
        le=1000.0,
        description="'at' variants: floor of Zhang's Dmax(0) (m), so that dense point sets (a resolution of "
        "micrometres) start from a physical distance.",
    )
    guess_policy: Literal["robust", "encoder", "constant-velocity", "none"] = Field(
        "robust",
        description="First guess of each pair in odometry and ScanMatcher: 'encoder' the guess given, "
        "'constant-velocity' the previous pair's estimate, 'none' zero motion, 'robust' the guess given, and "
        "when it and the constant-velocity prediction differ by more than hypothesis_t or hypothesis_theta "
        "also the prediction and zero motion, keeping a converged result with the most data points within "
        "inlier_radius of the model (by hypothesis_margin over the given guess's; then the smaller residual). Without given guesses 'robust' is "
        "'constant-velocity'. A single match (navscope.match) uses its guess.",
    )
    hypothesis_t: float = Field(
        0.15,
        ge=0.0,
        le=1e6,
        description="'robust': when the given guess and the constant-velocity prediction are farther apart than "
        "this (m), or than hypothesis_theta in rotation, all hypotheses are matched (about 5 % of the pairs of "
        "Intel, 2 % of FR079); otherwise only the given guess.",
    )
    hypothesis_theta: float = Field(
        0.15, ge=0.0, le=10.0, description="'robust': the same in rotation (rad)."
    )
    hypothesis_margin: float = Field(
        0.02,
        ge=0.0,
        le=1.0,
        description="'robust': the given guess's result is kept unless another converged one has more inliers "
        "by more than this fraction of the data points.",
    )
    inlier_radius: float = Field(
        0.05,
        gt=0.0,
        le=1000.0,
        description="'robust': a data point is an inlier when it lies within this (m) of the model at the "
        "final pose (point-to-point for nn, to the segment for interp, to the line for plicp).",
    )

    @classmethod
    def for_variant(cls, variant: str, **overrides: Any) -> "IcpParams":
        """The defaults of ``variant`` with ``overrides``; ConfigError naming a bad parameter."""
        if variant not in VARIANT_DEFAULTS:
            raise ConfigError(
                f"variant: unknown {variant!r} (expected one of {', '.join(VARIANT_DEFAULTS)})"
            )
        return cls.make(**{**VARIANT_DEFAULTS[variant], **overrides})

    @classmethod
    def make(cls, **values: Any) -> "IcpParams":
        """Validate ``values``; a bad one raises ConfigError with the parameter's name and bounds."""
        try:
            return cls(**values)
        except ValidationError as exc:
            parts = []
            for err in exc.errors():
                name = ".".join(str(x) for x in err.get("loc", ())) or "?"
                if err.get("type") == "extra_forbidden":
                    parts.append(f"{name}: unknown parameter (known: {', '.join(cls.model_fields)})")
                else:
                    parts.append(f"{name}: {err.get('msg')} (got {err.get('input')!r})")
            raise ConfigError("ICP parameters: " + "; ".join(parts)) from None

    def to_core(self) -> dict[str, Any]:
        """The plain dict the Rust core reads."""
        return self.model_dump()


# Per-variant defaults: only the differences from the field defaults above, which every variant shares
# (iteration cap and epsilon included, chosen by measurement: see the README's "Scan matching defaults").
# interp-dist: a 0.1 m static threshold instead of 0.5 m, since the encoder guess is good to a few cm per step
# (local rotational error on Intel 0.48 -> 0.33 deg, on FR079 1.66 -> 0.66 deg); nn-dist gets worse with a
# tighter threshold on both logs and keeps 0.5 m.
VARIANT_DEFAULTS: dict[str, dict[str, Any]] = {
    "nn-at": {},
    "nn-dist": {},
    "interp-at": {},
    "interp-dist": {"dmax": 0.1},
    "plicp-at": {},
}
