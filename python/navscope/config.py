"""Parameters of the scan matcher (pydantic): every parameter has a doc, a default and bounds, all taken from
the Rust core's parameter table (``navscope._core.PARAMETERS``, crates/core/src/params.rs), the one source.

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

from navscope import _core
from navscope.errors import ConfigError

__all__ = ["IcpParams", "VARIANT_DEFAULTS", "NN_METHODS", "GUESS_POLICIES", "INTERP_ENDS", "MAP_POLICIES"]


def _spec(name: str) -> dict[str, Any]:
    for spec in _core.PARAMETERS:
        if spec["name"] == name:
            return spec
    raise KeyError(f"{name}: not a parameter of the core (navscope._core.PARAMETERS)")


def _choices(name: str) -> tuple[str, ...]:
    return tuple(_spec(name)["choices"])


NN_METHODS: tuple[str, ...] = _choices("nn_search")
GUESS_POLICIES: tuple[str, ...] = _choices("guess_policy")
INTERP_ENDS: tuple[str, ...] = _choices("interp_ends")
MAP_POLICIES: tuple[str, ...] = _choices("map")


def _field(name: str) -> Any:
    """The pydantic field of the core's parameter ``name``: its default, bounds and doc."""
    spec = _spec(name)
    bounds: dict[str, Any] = {}
    if spec["kind"] in ("int", "float"):
        bounds["gt" if spec["min_exclusive"] else "ge"] = spec["min"]
        bounds["le"] = spec["max"]
    return Field(spec["default"], description=spec["doc"], **bounds)


class IcpParams(BaseModel):
    """Parameters of one ICP match (all variants). Distances in metres, angles in radians."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # the fields are the core's parameter table (navscope._core.PARAMETERS): each default, bound and doc comes
    # from there; only the names and types are declared here (tests/test_core_config.py checks they are the
    # table's, in its order)

    max_iterations: int = _field("max_iterations")
    eps_t: float = _field("eps_t")
    eps_theta: float = _field("eps_theta")
    dmax: float = _field("dmax")
    dmax0_factor: float = _field("dmax0_factor")
    xi_bins: int = _field("xi_bins")
    xi_valley_ratio: float = _field("xi_valley_ratio")
    gap_min: float = _field("gap_min")
    gap_ratio: float = _field("gap_ratio")
    gap_holes: int = _field("gap_holes")
    normal_window: int = _field("normal_window")
    min_pairs: int = _field("min_pairs")
    max_correction_t: float = _field("max_correction_t")
    max_correction_theta: float = _field("max_correction_theta")
    nn_search: Literal["angular", "kdtree", "grid", "brute"] = _field("nn_search")
    sweeps: int = _field("sweeps")
    min_valid_ratio: float = _field("min_valid_ratio")
    max_condition: float = _field("max_condition")
    max_rotation_condition: float = _field("max_rotation_condition")
    dmax0_min: float = _field("dmax0_min")
    guess_policy: Literal["robust", "encoder", "constant-velocity", "none"] = _field("guess_policy")
    hypothesis_t: float = _field("hypothesis_t")
    hypothesis_theta: float = _field("hypothesis_theta")
    hypothesis_margin: float = _field("hypothesis_margin")
    inlier_radius: float = _field("inlier_radius")
    interp_ends: Literal["clamp", "reject"] = _field("interp_ends")
    map: Literal["none", "local"] = _field("map")
    keyframe_distance: float = _field("keyframe_distance")
    keyframe_angle: float = _field("keyframe_angle")
    map_radius: float = _field("map_radius")
    map_keyframes: int = _field("map_keyframes")
    map_capacity: int = _field("map_capacity")
    map_spacing: float = _field("map_spacing")
    map_gate_t: float = _field("map_gate_t")
    map_gate_theta: float = _field("map_gate_theta")

    @classmethod
    def for_variant(cls, variant: str, **overrides: Any) -> IcpParams:
        """The defaults of ``variant`` with ``overrides``; ConfigError naming a bad parameter."""
        if variant not in VARIANT_DEFAULTS:
            raise ConfigError(f"variant: unknown {variant!r} (expected one of {', '.join(VARIANT_DEFAULTS)})")
        return cls.make(**{**VARIANT_DEFAULTS[variant], **overrides})

    @classmethod
    def make(cls, **values: Any) -> IcpParams:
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
# tighter threshold on both logs and keeps 0.5 m. interp-dist also rejects the data points past a model
# surface's free end (interp_ends): within the static threshold they are pulled onto the end point, which holds
# the estimate back along walls that grow into view (dm-mapping ATE 6.2 -> 1.8 m; Intel all relations 1.77 ->
# 1.25 m, FR079 1.66 -> 0.60 m); interp-at keeps the clamp (rejecting made it worse on FR079 and dm-mapping).
# plicp-at and interp-at: surfaces cut at a larger jump (gap_ratio 8, gap_min 0.1 m instead of 6 and 0.15 m),
# so that segments on walls seen at a slant are kept. plicp-at: Intel 0.276 -> 0.272 deg, all relations
# 1.22 -> 1.18 m; FR079 0.632 -> 0.548 m at 0.373 -> 0.374 deg; dm-mapping ATE 0.613 -> 0.616 m; real-quirks
# unchanged. interp-at: Intel 0.296 -> 0.292 deg, 0.94 -> 0.83 m; FR079 1.14 -> 1.03 m at 0.399 -> 0.402 deg;
# dm-mapping ATE 0.82 -> 0.76 m; real-quirks unchanged. interp-dist keeps 6 / 0.15 m (dm-mapping ATE 1.8 -> 2.0 m).
# interp-at: gap_ratio 9 alone linked the two walls of a 2.2 m corridor at 20 m range across the beams down the
# corridor that return nothing (tests/test_match.py, condition number 203 instead of 1e15: the weak direction
# hidden). A beam without a return passed where a surface joining its neighbours would be, so interp-at keeps the
# incidence allowance across at most one such beam (gap_holes 1; a single dropout on a wall) and links across
# longer holes within gap_min only; with that, gap_ratio 9: Intel 0.828 -> 0.794 m at 0.292 -> 0.291 deg; FR079
# 1.033 -> 1.029 m at 0.402 -> 0.401 deg; dm-mapping ATE 0.757 -> 0.753 m; real-quirks ATE unchanged (RPE rot
# 0.250 -> 0.251 deg). Measured and not kept: plicp-at with gap_holes 1 (dm-mapping ATE 0.616 -> 0.631 m, FR079
# 0.548 -> 0.551 m) or gap_ratio 9 (FR079 0.548 -> 0.606 m, 0.374 -> 0.383 deg).
# interp-dist: gap_ratio 8.5, gap_min 0.1 m, gap_holes 1 (instead of 6, 0.15 m and any hole): Intel 1.465 -> 1.459
# cm, 0.3314 -> 0.3314 deg, all relations 1.252 -> 1.061 m; FR079 2.83 -> 2.74 cm, 0.411 -> 0.408 deg, 0.598 ->
# 0.554 m; dm-mapping ATE 1.81 -> 0.41 m (the longest holes: beams past the corridor's range); real-quirks ATE
# 0.1455 -> 0.1457 m. Neighbours of it measured: gap_holes 1 at 6 / 0.15 m (Intel 0.332 deg); 8 / 0.1 m with gap_holes
# 0, 1 or 2 (Intel 0.332-0.334 deg); 9 / 0.1 m (FR079 2.84 cm, 0.413 deg).
_WIDE_GAPS: dict[str, Any] = {"gap_ratio": 8.0, "gap_min": 0.1}
_VARIANT_OVERRIDES: dict[str, dict[str, Any]] = {
    "interp-at": {**_WIDE_GAPS, "gap_ratio": 9.0, "gap_holes": 1},
    "interp-dist": {"dmax": 0.1, "interp_ends": "reject", "gap_ratio": 8.5, "gap_min": 0.1, "gap_holes": 1},
    "plicp-at": dict(_WIDE_GAPS),
}
VARIANT_DEFAULTS: dict[str, dict[str, Any]] = {v: dict(_VARIANT_OVERRIDES.get(v, {})) for v in _core.VARIANTS}
