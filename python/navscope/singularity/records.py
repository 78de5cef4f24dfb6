"""The records of ``RUN/singularities.json`` (docs/architecture.md 3.4.9), in memory exactly as on disk.

* :class:`Evidence`: an indicator's ``value`` against the solution's own ``baseline`` (median) and ``scale``
  (sigma), all three in ``unit`` (``deg`` for the scan-plane tilt, ``m`` for the residual, ``points`` for a
  dropout, ``1`` for the pure numbers: ratios, condition numbers, errors normalised by their own motion);
* :class:`Pose`: ``x_m``, ``y_m``, ``theta_deg``;
* :class:`Singularity`: one solution's finding (the document's ``events``);
* :class:`Incident`: the singularities of all solutions grouped once per time, place and cause;
* :class:`Singularities`: the document, with its ``format_version``.

Every quantity names its unit in its field name (``t_start_s``, ``x_m``, ``theta_deg``), in memory as in the
file: the detectors build these records, the readers format them, nothing renames a key on the way.
``from_dict`` is the one reader of the file form; a document of an older navscope (without
``format_version``) is refused with the command that writes it again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navscope.errors import InputError
from navscope.rundir import RunDir, read_json_file, register_reader

__all__ = [
    "FORMAT_VERSION",
    "Evidence",
    "Pose",
    "Singularity",
    "Incident",
    "Singularities",
    "level_of",
]

#: the version of the singularities.json layout; a document without it (or of another version) is refused
FORMAT_VERSION = 1


def level_of(severity: float) -> str:
    """Severity is the peak indicator strength over its threshold (1 = just at the threshold, capped at 10):
    low below 2, medium from 2, high from 4."""
    if severity >= 4.0:
        return "high"
    if severity >= 2.0:
        return "medium"
    return "low"


def _finite(v: Any) -> float | None:
    """A finite number as a float, else None (the file writes a number it does not have as null)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _number(r: Mapping[str, Any], key: str, where: str) -> float:
    v = r.get(key)
    x = _finite(v)
    if x is None:
        raise InputError(f"{where}: {key!r} must be a finite number (got {v!r})")
    return x


def _optional(r: Mapping[str, Any], key: str, where: str) -> float | None:
    v = r.get(key)
    if v is None:
        return None
    x = _finite(v)
    if x is None:
        raise InputError(f"{where}: {key!r} must be a finite number or null (got {v!r})")
    return x


def _names(r: Mapping[str, Any], key: str, where: str) -> tuple[str, ...]:
    v = r.get(key)
    if v is None:
        return ()
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise InputError(f"{where}: {key!r} must be a list of names (got {v!r})")
    return tuple(v)


def _text(r: Mapping[str, Any], key: str, where: str, default: str | None = None) -> str:
    v = r.get(key, default)
    if not isinstance(v, str):
        raise InputError(f"{where}: {key!r} must be a string (got {v!r})")
    return v


def _object(v: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise InputError(f"{where}: expected an object (got {type(v).__name__})")
    return v


def _window(r: Mapping[str, Any], where: str) -> tuple[float, float]:
    """A record's time window ``t_start_s``, ``t_end_s``: finite, and not ending before it starts."""
    ts, te = _number(r, "t_start_s", where), _number(r, "t_end_s", where)
    if te < ts:
        raise InputError(f"{where}: 't_end_s' ({te}) is before 't_start_s' ({ts}): it ends before it starts")
    return ts, te


@dataclass(frozen=True)
class Evidence:
    """An indicator at the pair where it was strongest: its value against the solution's own baseline
    (median) and scale (sigma), in ``unit``; None where the detector had no finite number."""

    value: float | None
    baseline: float | None
    scale: float | None
    unit: str = "1"

    def __post_init__(self) -> None:  # a number the detector did not have is None, as in the file
        for k in ("value", "baseline", "scale"):
            object.__setattr__(self, k, _finite(getattr(self, k)))

    def to_dict(self) -> dict[str, Any]:
        return {"value": self.value, "baseline": self.baseline, "scale": self.scale, "unit": self.unit}

    @classmethod
    def from_dict(cls, r: Any, where: str) -> Evidence:
        r = _object(r, where)
        return cls(
            _optional(r, "value", where),
            _optional(r, "baseline", where),
            _optional(r, "scale", where),
            _text(r, "unit", where),
        )


def _evidence_map(v: Any, where: str) -> dict[str, Evidence]:
    if v is None:
        return {}
    v = _object(v, f"{where}: 'evidence'")
    return {str(k): Evidence.from_dict(e, f"{where}: evidence {k!r}") for k, e in v.items()}


@dataclass(frozen=True)
class Pose:
    """A planar pose, world frame."""

    x_m: float
    y_m: float
    theta_deg: float

    def to_dict(self) -> dict[str, float]:
        return {"x_m": self.x_m, "y_m": self.y_m, "theta_deg": self.theta_deg}

    @classmethod
    def from_dict(cls, r: Any, where: str) -> Pose:
        r = _object(r, where)
        return cls(_number(r, "x_m", where), _number(r, "y_m", where), _number(r, "theta_deg", where))


@dataclass(frozen=True)
class Singularity:
    """One solution's performance singularity (an entry of the document's ``events``).

    Times are data stamps (the trajectories' clock), ``*_rel_s`` relative to the first scan (set when the
    document is made); ``pose`` the reference pose at the peak; ``severity`` the peak indicator strength in
    multiples of its threshold (capped at 10); ``evidence`` per indicator; ``details`` each detector's own
    details (after fusion one entry per detector, a list when several windows merged, the fused cause votes,
    and the weak ``axis`` of a degenerate geometry). In the file the evidence is ``details.evidence``."""

    solution: str
    t_start_s: float
    t_end_s: float
    t_peak_s: float
    pose: Pose | None
    severity: float
    indicators: tuple[str, ...]
    cause: str
    detectors: tuple[str, ...]
    stressors: tuple[str, ...] = ()
    evidence: Mapping[str, Evidence] = field(default_factory=dict)
    details: Mapping[str, Any] = field(default_factory=dict)
    id: str = ""
    t_start_rel_s: float | None = None
    t_end_rel_s: float | None = None

    @property
    def level(self) -> str:
        return level_of(self.severity)

    @property
    def axis(self) -> str | None:
        """The weak direction of a degenerate geometry (``x``, ``y``, ``rotation``, ``<deg>deg``), or None."""
        a = self.details.get("axis")
        return str(a) if a else None

    def details_document(self) -> dict[str, Any]:
        """The details as the file holds them: the detector's own, with the ``evidence``."""
        return {**self.details, "evidence": {k: e.to_dict() for k, e in self.evidence.items()}}

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "solution": self.solution,
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "t_peak_s": self.t_peak_s,
            "pose": self.pose.to_dict() if self.pose is not None else None,
            "severity": self.severity,
            "level": self.level,
            "indicators": list(self.indicators),
            "cause": self.cause,
            "detectors": list(self.detectors),
            "stressors": list(self.stressors),
            "details": self.details_document(),
            "t_start_rel_s": self.t_start_rel_s,
            "t_end_rel_s": self.t_end_rel_s,
        }

    @classmethod
    def from_dict(cls, r: Any, where: str) -> Singularity:
        r = _object(r, where)
        ts, te = _window(r, where)
        details = dict(_object(r.get("details") or {}, f"{where}: 'details'"))
        evidence = _evidence_map(details.pop("evidence", None), where)
        pose = r.get("pose")
        return cls(
            solution=_text(r, "solution", where),
            t_start_s=ts,
            t_end_s=te,
            t_peak_s=_number(r, "t_peak_s", where),
            pose=Pose.from_dict(pose, f"{where}: 'pose'") if pose is not None else None,
            severity=_number(r, "severity", where),
            indicators=_names(r, "indicators", where),
            cause=_text(r, "cause", where),
            detectors=_names(r, "detectors", where),
            stressors=_names(r, "stressors", where),
            evidence=evidence,
            details=details,
            id=_text(r, "id", where, ""),
            t_start_rel_s=_optional(r, "t_start_rel_s", where),
            t_end_rel_s=_optional(r, "t_end_rel_s", where),
        )


@dataclass(frozen=True)
class Incident:
    """One singularity at one time and place with one cause (:mod:`navscope.singularity.incidents`): the
    solutions affected, the detectors that agree, the evidence of its most severe singularities, the
    stressors present and its per-solution singularities (``detail``). ``x_m``, ``y_m``: the reference pose
    at its start (None when the run has none)."""

    id: str
    t_start_s: float
    t_end_s: float
    t_start_rel_s: float
    t_end_rel_s: float
    x_m: float | None
    y_m: float | None
    cause: str
    severity: float
    solutions: tuple[str, ...]
    detectors: tuple[str, ...]
    evidence: Mapping[str, Evidence] = field(default_factory=dict)
    stressors: tuple[str, ...] = ()
    detail: tuple[Singularity, ...] = ()

    def __post_init__(self) -> None:  # a place the run does not know is None, as in the file
        object.__setattr__(self, "x_m", _finite(self.x_m))
        object.__setattr__(self, "y_m", _finite(self.y_m))

    @property
    def level(self) -> str:
        return level_of(self.severity)

    @property
    def axis(self) -> str | None:
        """The weak direction of a degenerate geometry, from the first of its singularities that has one."""
        return next((d.axis for d in self.detail if d.axis), None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "t_start_rel_s": self.t_start_rel_s,
            "t_end_rel_s": self.t_end_rel_s,
            "x_m": self.x_m,
            "y_m": self.y_m,
            "cause": self.cause,
            "severity": self.severity,
            "level": self.level,
            "solutions": list(self.solutions),
            "detectors": list(self.detectors),
            "evidence": {k: e.to_dict() for k, e in self.evidence.items()},
            "stressors": list(self.stressors),
            "detail": [d.to_dict() for d in self.detail],
        }

    @classmethod
    def from_dict(cls, r: Any, where: str) -> Incident:
        r = _object(r, where)
        ts, te = _window(r, where)
        detail = r.get("detail") or []
        if not isinstance(detail, list):
            raise InputError(f"{where}: 'detail' must be a list (got {type(detail).__name__})")
        return cls(
            id=_text(r, "id", where),
            t_start_s=ts,
            t_end_s=te,
            t_start_rel_s=_number(r, "t_start_rel_s", where),
            t_end_rel_s=_number(r, "t_end_rel_s", where),
            x_m=_optional(r, "x_m", where),
            y_m=_optional(r, "y_m", where),
            cause=_text(r, "cause", where),
            severity=_number(r, "severity", where),
            solutions=_names(r, "solutions", where),
            detectors=_names(r, "detectors", where),
            evidence=_evidence_map(r.get("evidence"), where),
            stressors=_names(r, "stressors", where),
            detail=tuple(Singularity.from_dict(d, f"{where}: detail {j}") for j, d in enumerate(detail)),
        )


def _records(doc: Mapping[str, Any], key: str, kind: Any, source: str | Path) -> tuple[Any, ...]:
    v = doc.get(key)
    if v is None:
        return ()
    if not isinstance(v, list):
        raise InputError(f"{source}: {key!r} must be a list (got {type(v).__name__})")
    name = "event" if key == "events" else "incident"
    return tuple(kind.from_dict(r, f"{source}: {name} {i}") for i, r in enumerate(v))


@dataclass(frozen=True)
class Singularities:
    """The ``singularities.json`` document: the incidents, the per-solution singularities (``events``), the
    clock origin of every ``*_rel_s`` time (``t0_s``, the first scan's stamp) and the ``score`` (None, or the
    score against the event log, the relations or the scan reference: :mod:`navscope.singularity.score`)."""

    incidents: tuple[Incident, ...]
    events: tuple[Singularity, ...]
    t0_s: float
    score: Mapping[str, Any] | None = None
    format_version: int = FORMAT_VERSION

    def to_dict(self) -> dict[str, Any]:
        return {
            "format_version": self.format_version,
            "incidents": [i.to_dict() for i in self.incidents],
            "events": [e.to_dict() for e in self.events],
            "t0_s": self.t0_s,
            "score": self.score,
        }

    @classmethod
    def from_dict(cls, doc: Any, source: str | Path, run_dir: str | Path | None = None) -> Singularities:
        """The document of ``source``; one of an older navscope (no ``format_version``) or of another version
        is an InputError with the command that writes it again (``run_dir``: the run it belongs to)."""
        doc = _object(doc, str(source))
        version = doc.get("format_version")
        if version != FORMAT_VERSION:
            score = doc.get("score")
            again = ""
            if isinstance(score, dict):
                again = " --score" if "n_events" in score else " --score --relations RELATIONS"
            run = Path(run_dir) if run_dir is not None else Path(source).parent
            what = "of an older navscope (no 'format_version')" if version is None else f"of format {version!r}"
            raise InputError(
                f"{source}: singularities {what}; this navscope reads format {FORMAT_VERSION}: identify them "
                f"again (`navscope singularities {run}{again}`)"
            )
        score = doc.get("score")
        if score is not None and not isinstance(score, dict):
            raise InputError(f"{source}: 'score' must be an object or null (got {type(score).__name__})")
        return cls(
            incidents=_records(doc, "incidents", Incident, source),
            events=_records(doc, "events", Singularity, source),
            t0_s=_number(doc, "t0_s", str(source)),
            score=score,
        )


def read_singularities(run_dir: str | Path | RunDir) -> Singularities | None:
    """``RUN/singularities.json`` (docs/architecture.md 3.4.9) as its typed document, or None when the run has
    none (``RunDir.singularities``' reader). A document of an older navscope (without ``format_version``) or a
    malformed record is an InputError naming the file and the record; an older one's names the command that
    writes it again."""
    rd = RunDir.of(run_dir)
    path = rd.singularities_path
    doc = read_json_file(path, "singularities (`navscope singularities`)")
    if doc is None:
        return None
    return Singularities.from_dict(doc, path, rd.path)


register_reader("singularities", read_singularities)
