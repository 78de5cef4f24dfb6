"""A profile: the robot, its sensors, its operator and its scenes as one real log showed them, each parameter
with its estimate and spread; what ``navscope calibrate`` writes and ``navscope simulate --profile`` reads.

The spread is half the difference between the estimates on the log's two halves (a split-half standard
error): a parameter that moves that much between the halves of one log is not known better than that.
A parameter the log cannot show (no stationary pairs, no odometry, stamps that step backwards) is ``null``
with a note, and the simulator keeps its own default for it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from navscope.base import yamlsafe
from navscope.errors import ConfigError, InputError

__all__ = [
    "PROFILE_FORMAT_VERSION",
    "Estimate",
    "LaserProfile",
    "OdometryProfile",
    "OperatorProfile",
    "SceneProfile",
    "SimulatorSettings",
    "Profile",
    "load_profile",
    "builtin_profiles",
]

PROFILE_FORMAT_VERSION = 1


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Estimate(_Strict):
    """An estimated parameter: ``value`` (None: not measurable on the log, ``note`` says why) and ``spread``."""

    value: float | None = None
    spread: float | None = None
    note: str = ""

    @field_validator("value", "spread")
    @classmethod
    def _finite(cls, v: float | None) -> float | None:
        if v is not None and not math.isfinite(v):
            raise ValueError("must be a finite number or null")
        return v

    def get(self, default: float) -> float:
        return default if self.value is None else float(self.value)


def _e() -> Any:
    return Field(default_factory=Estimate)


class LaserProfile(_Strict):
    beams: Estimate = _e()
    fov_deg: Estimate = _e()
    range_min_m: Estimate = _e()
    range_max_m: Estimate = _e()  #: the value a no-return reads as
    range_limit_m: Estimate = _e()  #: the farthest return seen
    rate_hz: Estimate = _e()
    stamp_jitter_s: Estimate = _e()
    interlace_s: Estimate = _e()  #: the odd beams' sweep this much after the even ones (0: one sweep)
    sweep_time_s: Estimate = _e()  #: from the first beam to the last within a scan (0: all at once, or unknown)
    quantization_m: Estimate = _e()
    noise_core_m: Estimate = _e()
    noise_tail_m: Estimate = _e()
    noise_tail_share: Estimate = _e()
    outlier_share: Estimate = _e()  #: a reading far off (beyond 5 cm), per beam
    mixed_pixel_share: Estimate = _e()  #: of the beams next to a depth edge
    no_return_share: Estimate = _e()  #: of all beams
    dropout_share_overall: Estimate = _e()  #: of the beams between two returns on one surface
    #: P(no return | a surface there) by incidence band (rows) and range band (columns)
    dropout_incidence_bands_deg: list[float] = Field(default_factory=list)
    dropout_range_bands_m: list[float | None] = Field(default_factory=list)
    dropout_share: list[list[float | None]] = Field(default_factory=list)


class OdometryProfile(_Strict):
    rate_hz: Estimate = _e()
    distance_scale: Estimate = _e()  #: odometry distance / true distance - 1
    drift_rad_per_m: Estimate = _e()  #: heading error per metre on straights
    turn_error: Estimate = _e()  #: heading error per radian turned
    heading_noise_rad: Estimate = _e()  #: per span of ``span_s``, after the systematic errors
    distance_noise_m: Estimate = _e()  #: per span of ``span_s``
    span_s: float = 0.2
    stalls_per_km: Estimate = _e()
    stall_length_s: Estimate = _e()
    time_offset_s: Estimate = _e()  #: positive: the odometry lags the scans


class OperatorProfile(_Strict):
    speed_p50_mps: Estimate = _e()
    speed_p90_mps: Estimate = _e()
    turn_rate_p95_rad_s: Estimate = _e()
    in_place_turn_rate_rad_s: Estimate = _e()
    accel_p95_mps2: Estimate = _e()
    stop_share: Estimate = _e()


class SceneProfile(_Strict):
    straight_share: Estimate = _e()
    off_axis_share: Estimate = _e()


class SimulatorSettings(_Strict):
    """What the simulator must be given to reproduce the measured figures where its own physics adds to them
    (the skid-steer's effective track in turns, the follower's slowing in turns): found by simulating a drive
    with the profile and correcting by the difference, a fixed-point iteration (``navscope calibrate``
    without ``--no-refine``). None: the measured figure is given as it is."""

    turn_error: float | None = None
    drift_rad_per_m: float | None = None
    distance_scale: float | None = None
    speed_scale: float = 1.0
    #: the drive it was refined on, and what the last iteration measured against the profile
    refined_on: str = ""
    residual: dict[str, float] = Field(default_factory=dict)


class Profile(_Strict):
    format_version: int = PROFILE_FORMAT_VERSION
    name: str
    source: str = ""  #: the log it was fitted on
    truth: str = ""  #: what stood for the truth of the motion (ground truth, the per-pair reference, a VO)
    laser: LaserProfile = Field(default_factory=LaserProfile)
    odometry: OdometryProfile = Field(default_factory=OdometryProfile)
    operator: OperatorProfile = Field(default_factory=OperatorProfile)
    scene: SceneProfile = Field(default_factory=SceneProfile)
    simulator: SimulatorSettings = Field(default_factory=SimulatorSettings)

    @field_validator("format_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != PROFILE_FORMAT_VERSION:
            raise ValueError(
                f"format_version {v} is not {PROFILE_FORMAT_VERSION}; fit the profile again with `navscope calibrate`"
            )
        return v

    def to_yaml(self) -> str:
        import yaml

        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False, allow_unicode=True)


def load_profile(spec: str | Path | Profile) -> Profile:
    """A profile from a YAML file, or by the name of one that ships with navscope (``intel``, ``fr079``)."""
    if isinstance(spec, Profile):
        return spec
    shipped = builtin_profiles()
    path = Path(spec)
    if not path.exists() and str(spec) in shipped:
        path = shipped[str(spec)]
    if not path.is_file():
        names = ", ".join(sorted(shipped)) or "none"
        raise InputError(f"{spec}: no such profile file (the profiles that ship with navscope: {names})")
    import yaml

    try:
        doc = yamlsafe.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the profile ({exc})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a profile is a mapping (laser, odometry, operator, scene)")
    try:
        return Profile.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"{path}: {where}: {err['msg']}") from None


def builtin_profiles() -> dict[str, Path]:
    """The profiles that ship with navscope, by name."""
    root = Path(__file__).parent / "profiles"
    return {p.stem: p for p in sorted(root.glob("*.yaml"))}
