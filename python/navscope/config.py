"""Parameters of the scan matcher (pydantic): every parameter has a doc, a default and bounds.

``IcpParams()`` gives the general defaults; ``IcpParams.for_variant(variant, **overrides)`` the defaults tuned
for one variant (see ``VARIANT_DEFAULTS``) with overrides applied. A bad value is refused with a
:class:`navscope.errors.ConfigError` that names the parameter.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from navscope.errors import ConfigError

__all__ = ["IcpParams", "VARIANT_DEFAULTS", "NN_METHODS"]

NN_METHODS = ("angular", "kdtree", "grid", "brute")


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


# Per-variant defaults (only the differences from IcpParams' own defaults). Point-to-point converges
# linearly, so it gets more iterations; PLICP converges in a few steps and can afford a tighter epsilon.
VARIANT_DEFAULTS: dict[str, dict[str, Any]] = {
    "nn-at": {"max_iterations": 100},
    "nn-dist": {"max_iterations": 100, "dmax": 0.5},
    "interp-at": {"max_iterations": 100},
    "interp-dist": {"max_iterations": 100, "dmax": 0.5},
    "plicp-at": {"max_iterations": 50, "eps_t": 1e-5, "eps_theta": 1e-5},
}
