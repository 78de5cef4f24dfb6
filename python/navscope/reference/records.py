"""The typed records of a reference built from the scans: its options, its quality and its relations check.

Each record is a frozen dataclass with one form: units in the field names in memory as on disk, ``to_dict`` /
``from_dict``, and ``reference.json`` carries ``format_version``; a file of another version is refused with the
command that writes it again.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from navscope.errors import InputError
from navscope.io.relations import check_tolerance

__all__ = ["FORMAT_VERSION", "ReferenceOptions", "Percentiles", "RelationsCheck", "HeldOut", "ReferenceSummary"]

#: the version of RUN/reference/reference.json and pairs.parquet's columns
FORMAT_VERSION = 2


def _num(v: Any) -> float:
    """A figure read back: JSON writes NaN (no figure) as null."""
    return math.nan if v is None else float(v)


#: why a pair is not scored, in the order the rules are applied (the first that applies is named)
WHY_NOT = ("gap", "no-returns", "frozen-scan", "no-edges", "degenerate", "twins-disagree")


@dataclass(frozen=True)
class ReferenceOptions:
    """How the reference is built and when a pair is scored (docs/algorithms.md 9).

    Graph: each scan matched against its next ``neighbours`` scans within ``window_s``, ``rounds`` times (each
    round from the previous round's solution); an edge dropped when its match did not converge, kept less than
    ``min_kept_ratio`` of the data points, or moved more than ``max_move_m`` / ``max_move_deg`` from its guess;
    edge covariance ``cov_scale`` x the match covariance plus ``cov_floor_m`` / ``cov_floor_deg``; a Cauchy
    weight of scale ``cauchy`` (Mahalanobis); the local relations (span at most ``relations_local_s``, at most
    ``relations_max_span`` scans apart, not contradicted by their own end scans) as soft constraints of
    ``relation_sigma_m`` / ``relation_sigma_deg``; consecutive scans tied by the starting chain with
    ``chain_sigma_m`` / ``chain_sigma_deg`` (so that a pair no scan edge spans stays in the graph, with a large
    uncertainty).

    Scoring: a pair is not scored when its stamps are further apart than ``gap_factor`` x the median step and
    than the window (forwards or backwards), a scan has fewer than ``min_points`` returns, either scan repeats the scan before it
    beam for beam (``frozen-scan``), no scan edge spans it, its spread from the graph's information exceeds
    ``max_sigma_m`` / ``max_sigma_deg`` (``degenerate``), or the twin disagrees by more than ``max_twin_m`` /
    ``max_twin_deg`` (``why_not``: the first of these). Each component is judged on its own as well: a pair's
    translation (``scored_t``) unless one of the first five rules holds, its translational spread exceeds
    ``max_sigma_m`` or the twins' translations differ by more than ``max_twin_m``; its heading (``scored_r``)
    likewise with ``max_sigma_deg`` and ``max_twin_deg``. So a corridor's pair, whose motion along the axis
    the scans cannot see, keeps its heading judged. ``scored`` is both.
    """

    neighbours: int = 10
    window_s: float = 3.0
    rounds: int = 2
    primary: str = "plicp-at"
    twin: str = "interp-at"
    min_kept_ratio: float = 0.3
    max_move_m: float = 0.3
    max_move_deg: float = math.degrees(0.15)
    cov_scale: float = 4.0
    cov_floor_m: float = 1e-3
    cov_floor_deg: float = 0.01
    cauchy: float = 2.0
    chain_sigma_m: float = 0.5
    chain_sigma_deg: float = 30.0
    relation_sigma_m: float = 0.008
    relation_sigma_deg: float = 0.2
    relations_local_s: float = 10.0
    relations_max_span: int = 10
    relations_tol_s: float = 1e-3
    contradiction_m: float = 0.05
    contradiction_deg: float = 1.0
    fit_radius_m: float = 0.01
    folds: int = 5
    gap_factor: float = 5.0
    min_points: int = 20
    max_sigma_m: float = 0.0025
    max_sigma_deg: float = 0.05
    max_twin_m: float = 0.002
    max_twin_deg: float = 0.1
    threads: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("primary", "twin"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"reference option {f.name}: {v!r} must be a finite number >= 0")
        if self.neighbours < 1 or self.rounds < 1:
            raise InputError("reference options: neighbours and rounds must be at least 1")
        if self.window_s <= 0:
            raise InputError(f"reference option window_s: {self.window_s} must be > 0 seconds")

        check_tolerance(self.relations_tol_s, "reference option relations_tol_s (--relations-tol)")
        if self.primary == self.twin:
            raise InputError(f"reference options: the twin must use another matcher than {self.primary!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ReferenceOptions:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"reference options: unknown {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        return cls(**d)


@dataclass(frozen=True)
class Percentiles:
    """p50 / p90 / p99 of a distribution, in the unit its holder's field names."""

    p50: float
    p90: float
    p99: float

    @classmethod
    def of(cls, values: Any, scale: float = 1.0) -> Percentiles:
        import numpy as np

        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if not v.size:
            return cls(math.nan, math.nan, math.nan)
        p = np.percentile(v, [50, 90, 99]) * scale
        return cls(float(p[0]), float(p[1]), float(p[2]))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Percentiles:
        return cls(_num(d["p50"]), _num(d["p90"]), _num(d["p99"]))


@dataclass(frozen=True)
class RelationsCheck:
    """The relations file against the scans: each local relation matched directly (its two end scans)."""

    path: str
    n_relations: int
    n_matched: int
    n_local: int
    n_checked: int
    n_contradicted: int
    #: |relation - direct match of its own end scans|, median over the checked local relations
    floor_median_mm: float
    floor_median_deg: float
    #: share of the later scan's points within fit_radius_m of the earlier scan, at the relation and at the match
    fit_at_relation_median: float
    fit_at_match_median: float
    contradicted: tuple[tuple[float, float], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["contradicted"] = [{"t1_s": a, "t2_s": b} for a, b in self.contradicted]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RelationsCheck:
        d = dict(d)
        d["contradicted"] = tuple((float(r["t1_s"]), float(r["t2_s"])) for r in d.get("contradicted", ()))
        for k in ("floor_median_mm", "floor_median_deg", "fit_at_relation_median", "fit_at_match_median"):
            d[k] = _num(d.get(k))
        return cls(**d)


@dataclass(frozen=True)
class HeldOut:
    """k-fold held-out relations: the graph solved without each fold's relations, judged on them."""

    folds: int
    n_relations: int
    median_mm: float
    median_deg: float
    #: the same relations against the direct match of their end scans (the relations' own noise)
    floor_median_mm: float
    floor_median_deg: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HeldOut:
        d = dict(d)
        for k in ("median_mm", "median_deg", "floor_median_mm", "floor_median_deg"):
            d[k] = _num(d.get(k))
        return cls(**d)


@dataclass(frozen=True)
class ReferenceSummary:
    """RUN/reference/reference.json."""

    options: ReferenceOptions
    n_scans: int
    n_pairs: int
    #: pairs wholly scored (translation and heading); its translation alone, its heading alone; neither
    n_scored: int
    n_scored_t: int
    n_scored_r: int
    n_judged_nothing: int
    why_not: dict[str, int]
    #: per-pair disagreement of the twin with the primary graph in each component, over the pairs whose graph
    #: information judges that component (none of the whole-pair rules holds)
    twin_mm: Percentiles
    twin_deg: Percentiles
    #: the graph's own per-pair spread (largest translational standard deviation, rotational one), all pairs
    sigma_mm: Percentiles
    sigma_deg: Percentiles
    #: the abnormality floor: max(1 cm / 0.5 deg, 3 x the twins' p99 disagreement)
    floor_m: float
    floor_deg: float
    edges: dict[str, dict[str, int]]
    relations: RelationsCheck | None
    held_out: HeldOut | None
    time_s: dict[str, float]
    laser_mount: dict[str, float]
    format_version: int = FORMAT_VERSION
    method: str = "multi-scan graph"
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def share_unscored(self) -> float:
        """Pairs not wholly scored (their translation, their heading or both not judged)."""
        return 1.0 - self.n_scored / self.n_pairs if self.n_pairs else 0.0

    @property
    def share_unscored_t(self) -> float:
        return 1.0 - self.n_scored_t / self.n_pairs if self.n_pairs else 0.0

    @property
    def share_unscored_r(self) -> float:
        return 1.0 - self.n_scored_r / self.n_pairs if self.n_pairs else 0.0

    @property
    def share_judged_nothing(self) -> float:
        """Pairs of which the reference judges neither the translation nor the heading."""
        return self.n_judged_nothing / self.n_pairs if self.n_pairs else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "format_version": self.format_version,
            "method": self.method,
            "options": self.options.to_dict(),
            "n_scans": self.n_scans,
            "n_pairs": self.n_pairs,
            "n_scored": self.n_scored,
            "n_scored_t": self.n_scored_t,
            "n_scored_r": self.n_scored_r,
            "n_judged_nothing": self.n_judged_nothing,
            "share_unscored": self.share_unscored,
            "share_unscored_t": self.share_unscored_t,
            "share_unscored_r": self.share_unscored_r,
            "share_judged_nothing": self.share_judged_nothing,
            "why_not": dict(self.why_not),
            "twin_mm": self.twin_mm.to_dict(),
            "twin_deg": self.twin_deg.to_dict(),
            "sigma_mm": self.sigma_mm.to_dict(),
            "sigma_deg": self.sigma_deg.to_dict(),
            "floor_m": self.floor_m,
            "floor_deg": self.floor_deg,
            "edges": self.edges,
            "relations": None if self.relations is None else self.relations.to_dict(),
            "held_out": None if self.held_out is None else self.held_out.to_dict(),
            "time_s": dict(self.time_s),
            "laser_mount": dict(self.laser_mount),
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "reference.json") -> ReferenceSummary:
        v = d.get("format_version")
        if v != FORMAT_VERSION:
            raise InputError(
                f"{source}: format_version {v!r} is not {FORMAT_VERSION}, the version this navscope reads; "
                "build the reference again with `navscope reference RUN`"
            )
        try:
            return cls(
                options=ReferenceOptions.from_dict(d["options"]),
                n_scans=int(d["n_scans"]),
                n_pairs=int(d["n_pairs"]),
                n_scored=int(d["n_scored"]),
                n_scored_t=int(d["n_scored_t"]),
                n_scored_r=int(d["n_scored_r"]),
                n_judged_nothing=int(d["n_judged_nothing"]),
                why_not={str(k): int(n) for k, n in d["why_not"].items()},
                twin_mm=Percentiles.from_dict(d["twin_mm"]),
                twin_deg=Percentiles.from_dict(d["twin_deg"]),
                sigma_mm=Percentiles.from_dict(d["sigma_mm"]),
                sigma_deg=Percentiles.from_dict(d["sigma_deg"]),
                floor_m=_num(d["floor_m"]),
                floor_deg=_num(d["floor_deg"]),
                edges={str(k): {str(a): int(b) for a, b in v.items()} for k, v in d["edges"].items()},
                relations=None if d.get("relations") is None else RelationsCheck.from_dict(d["relations"]),
                held_out=None if d.get("held_out") is None else HeldOut.from_dict(d["held_out"]),
                time_s={str(k): _num(x) for k, x in d["time_s"].items()},
                laser_mount={str(k): float(x) for k, x in d["laser_mount"].items()},
                method=str(d.get("method", "multi-scan graph")),
                notes=tuple(str(n) for n in d.get("notes", ())),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{source}: malformed reference summary ({type(exc).__name__}: {exc})") from None

    def headline(self) -> str:
        """The one line the first screen shows."""

        def mm(v: float) -> str:
            return f"{v:.1f}" if math.isfinite(v) else "-"

        s = (
            f"reference: built from the scans, {mm(self.twin_mm.p50)} / {mm(self.twin_mm.p90)} / "
            f"{mm(self.twin_mm.p99)} mm per pair (p50/p90/p99 twin agreement), "
            f"not scored: {100.0 * self.share_unscored_t:.1f} % of pairs in translation, "
            f"{100.0 * self.share_unscored_r:.1f} % in heading"
        )
        if self.relations is not None:
            s += f"; {self.relations.n_contradicted} relations contradicted by their scans"
        return s
