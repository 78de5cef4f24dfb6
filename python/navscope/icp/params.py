"""Parameters of the scan matcher (pydantic): every parameter has a doc, a default and bounds, all taken from
the Rust core's parameter table (``navscope._core.PARAMETERS``, crates/core/src/params.rs), the one source.

There is one set of defaults per variant, the same for the Python API (``navscope.match``, ``navscope.odometry``,
``ScanMatcher``) and the CLI (``navscope run``): ``IcpParams.for_variant(variant, **overrides)``, i.e. the field
defaults below with the few per-variant differences of ``VARIANT_DEFAULTS`` (the core's table of them,
``navscope._core.VARIANT_DEFAULTS``, each with its reason in ``VARIANT_REASONS``). An ``IcpParams(...)`` passed to the
API as ``params=`` keeps the fields it sets and takes the variant's defaults for the others. A bad value is
refused with a :class:`navscope.errors.ConfigError` that names the parameter.

Values are validated here, once, where they enter (the API's keywords, a run's configuration file, the CLI's
options): besides the table's bounds, a boolean for a number, a non-finite number and a fraction for an integer
are refused. How the defaults were chosen (benchmarks/bench_accuracy.py on Intel, FR079 and the simulated
worlds): see the README's "Scan matching defaults" section and the reasons in the core's table.
"""

from __future__ import annotations

import math
from typing import Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from navscope import _core
from navscope.errors import ConfigError

__all__ = [
    "IcpParams",
    "VARIANT_DEFAULTS",
    "VARIANT_REASONS",
    "NN_METHODS",
    "GUESS_POLICIES",
    "INTERP_ENDS",
    "MAP_POLICIES",
]


_SPECS: dict[str, dict[str, Any]] = {spec["name"]: spec for spec in _core.PARAMETERS}


def _spec(name: str) -> dict[str, Any]:
    spec = _SPECS.get(name)
    if spec is not None:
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
    # from there; only the names and types are declared here (for the type checker), checked against the table
    # when this module is imported (_check_against_core)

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
    map_gain: float = _field("map_gain")

    @field_validator("*", mode="before")
    @classmethod
    def _plain_value(cls, value: Any, info: Any) -> Any:
        """What pydantic's lax mode would take but a caller most likely did not mean: ``True`` for a number (it
        would be 1), a non-finite number (NaN would only fail a bound check, with a misleading message), a
        fraction for an integer."""
        kind = _spec(info.field_name)["kind"]
        if kind in ("int", "float") and isinstance(value, bool):
            raise ValueError(f"{str(value).lower()} is a boolean; expected a number")
        if kind in ("int", "float") and isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{value} is not a finite number")
        if kind == "int" and isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{value} is not an integer")
        return value

    @classmethod
    def for_variant(cls, variant: str, **overrides: Any) -> IcpParams:
        """The defaults of ``variant`` with ``overrides``; ConfigError naming a bad parameter."""
        if variant not in VARIANT_DEFAULTS:
            raise ConfigError(f"variant: unknown {variant!r} (expected one of {', '.join(VARIANT_DEFAULTS)})")
        return cls.make(**{**VARIANT_DEFAULTS[variant], **overrides})

    @classmethod
    def make(cls, **values: Any) -> IcpParams:
        """Validate ``values``; a bad one raises ConfigError with the parameter's name and bounds."""
        return cls.make_in("ICP parameters: ", **values)

    @classmethod
    def make_in(cls, where: str, **values: Any) -> IcpParams:
        """:meth:`make`, each problem named ``<where><parameter>: <what is wrong>`` (e.g. a file and its
        section: ``"run.yaml: vo."``)."""
        try:
            return cls(**values)
        except ValidationError as exc:
            parts = []
            for err in exc.errors():
                name = ".".join(str(x) for x in err.get("loc", ())) or "?"
                if err.get("type") == "extra_forbidden":
                    parts.append(f"{where}{name}: unknown parameter (known: {', '.join(cls.model_fields)})")
                elif err.get("type") == "value_error":  # ours (_plain_value): the message says the value
                    parts.append(f"{where}{name}: {str(err.get('msg')).removeprefix('Value error, ')}")
                else:
                    parts.append(f"{where}{name}: {err.get('msg')} (got {err.get('input')!r})")
            raise ConfigError("; ".join(parts)) from None

    def to_core(self) -> dict[str, Any]:
        """The plain dict the Rust core reads."""
        return self.model_dump()


# Per-variant defaults: only the differences from the field defaults above, declared in the core beside the
# parameter table with the measurement that chose each (crates/core/src/params.rs VARIANT_DEFAULTS; a Rust user
# of the core gets them from IcpParams::for_variant).
VARIANT_DEFAULTS: dict[str, dict[str, Any]] = {v: {} for v in (*_core.VARIANTS, *_core.EXTRA_VARIANTS)}
VARIANT_REASONS: dict[str, dict[str, str]] = {v: {} for v in VARIANT_DEFAULTS}
for _d in _core.VARIANT_DEFAULTS:
    VARIANT_DEFAULTS[_d["variant"]][_d["name"]] = _d["value"]
    VARIANT_REASONS[_d["variant"]][_d["name"]] = _d["reason"]
del _d


def _check_against_core() -> None:
    """The fields are the core's table: its names in its order, ``int`` / ``float`` as it declares, and the
    ``Literal`` of each enum field its choices in its order (a drift fails the import, naming the field)."""
    names = list(IcpParams.model_fields)
    if names != list(_SPECS):
        raise ImportError(f"navscope.icp.params.IcpParams: fields {names} are not the core's PARAMETERS {list(_SPECS)}")
    for name, info in IcpParams.model_fields.items():
        spec = _spec(name)
        if spec["kind"] != "enum":
            if info.annotation is not {"int": int, "float": float}[spec["kind"]]:
                raise ImportError(
                    f"navscope.icp.params.IcpParams.{name}: {info.annotation} is not the core's {spec['kind']}"
                )
            continue
        given = get_args(info.annotation)
        if given != tuple(spec["choices"]):
            raise ImportError(
                f"navscope.icp.params.IcpParams.{name}: Literal{list(given)} is not the core's {spec['choices']}"
            )


_check_against_core()
