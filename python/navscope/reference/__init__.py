"""A per-pair reference built from a run's own scans (``navscope reference RUN``), for logs without ground truth.

A multi-scan graph (docs/algorithms.md 9): each scan matched against its next scans within a time window (a
sliding local map written as pairwise edges), solved as a robust SE(2) least squares in the core, twice; a twin
built the same way with a second matcher; the relations file, when given, checked against the scans (each local
relation against a direct match of its own end scans) and its uncontradicted local relations used as soft
constraints. Each consecutive pair gets its relative motion, its spread from the graph's own information, the
twin's disagreement, and whether it is scored (and why not).

``RUN/reference/``: ``trajectory.tum`` (one body pose per scan at the scan's stamp, in the log's order),
``twin.tum``, ``pairs.parquet`` (per consecutive pair: ``t_s``, ``dx_m``, ``dy_m``, ``dtheta_deg``,
``sigma_t_m``, ``sigma_r_deg``, ``twin_diff_m``, ``twin_diff_deg``, ``scored``, ``why_not`` ...),
``relations.parquet`` (with relations) and ``reference.json`` (:class:`ReferenceSummary`).

A solution is never judged against a graph built from its own matcher: :func:`judge_of` names the twin for the
primary's variant and the primary for every other solution.
"""

from typing import TYPE_CHECKING, Any

from navscope.reference.read import Reference, judge_of, read_reference
from navscope.reference.records import (
    FORMAT_VERSION,
    WHY_NOT,
    HeldOut,
    Percentiles,
    ReferenceOptions,
    ReferenceSummary,
    RelationsCheck,
)

__all__ = [
    "FORMAT_VERSION",
    "REFERENCE_DIR",
    "WHY_NOT",
    "HeldOut",
    "Percentiles",
    "Reference",
    "ReferenceOptions",
    "ReferenceSummary",
    "RelationsCheck",
    "build_reference",
    "judge_of",
    "read_reference",
]

if TYPE_CHECKING:
    from navscope.reference.build import REFERENCE_DIR, build_reference


def __getattr__(name: str) -> Any:
    """``build_reference`` and ``REFERENCE_DIR`` on first use: reading a reference (evaluate, singularities)
    does not import the builder and its configuration (pydantic), a fifth of a second at start-up."""
    if name in ("REFERENCE_DIR", "build_reference"):
        from navscope.reference import build

        return getattr(build, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
