"""Reading RUN/reference/ back: :func:`read_reference` and the rule of who judges whom (:func:`judge_of`)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navscope.errors import InputError
from navscope.reference.records import ReferenceSummary
from navscope.rundir import RunDir, read_table, register_reader
from navscope.trajectory import Trajectory, TrajectoryFormatError, read_tum

__all__ = ["Reference", "read_reference", "judge_of"]

#: pairs.parquet columns every reader relies on
PAIR_COLUMNS = (
    "t_s",
    "t_prev_s",
    "dx_m",
    "dy_m",
    "dtheta_deg",
    "sigma_t_m",
    "sigma_r_deg",
    "twin_dx_m",
    "twin_dy_m",
    "twin_dtheta_deg",
    "twin_diff_m",
    "twin_diff_deg",
    "scored",
    "scored_t",
    "scored_r",
    "why_not",
)


@dataclass(frozen=True)
class Reference:
    """A loaded RUN/reference/: the primary and twin trajectories (file order), the pair table, the summary."""

    path: Path
    summary: ReferenceSummary
    trajectory: Trajectory
    twin: Trajectory
    pairs: dict[str, np.ndarray]

    def relative(self, which: str) -> np.ndarray:
        """(N-1, 3) relative body motions (x m, y m, theta rad) of the ``primary`` or the ``twin`` graph."""
        p = self.pairs
        if which == "primary":
            return np.column_stack([p["dx_m"], p["dy_m"], np.radians(p["dtheta_deg"])])
        if which == "twin":
            return np.column_stack([p["twin_dx_m"], p["twin_dy_m"], np.radians(p["twin_dtheta_deg"])])
        raise ValueError(f"which: {which!r} is neither 'primary' nor 'twin'")

    def matcher(self, which: str) -> str:
        o = self.summary.options
        return o.primary if which == "primary" else o.twin


def judge_of(solution: str, variant: str | None, summary: ReferenceSummary) -> str:
    """Which graph judges ``solution`` (``primary`` or ``twin``): never one built from its own matcher. The
    twin judges the primary's variant; the primary judges every other solution (the twin's variant too)."""
    v = variant or (solution[3:] if solution.startswith("vo-") else None)
    return "twin" if v == summary.options.primary else "primary"


def read_reference(run_dir: str | Path | RunDir) -> Reference | None:
    """RUN/reference/ when it exists (None otherwise); a malformed part raises InputError naming it. The reader
    of ``RunDir.reference``."""
    root = RunDir.of(run_dir).reference_dir
    if not root.is_dir():
        return None
    jp = root / "reference.json"
    if not jp.is_file():
        raise InputError(f"{root}: no reference.json (an interrupted build?); build it again with `navscope reference`")
    try:
        doc: Any = json.loads(jp.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{jp}: not a readable JSON file ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{jp}: expected a JSON object")
    summary = ReferenceSummary.from_dict(doc, str(jp))
    try:
        traj = read_tum(root / "trajectory.tum", name="reference")
        twin = read_tum(root / "twin.tum", name="reference-twin")
    except (TrajectoryFormatError, OSError) as exc:
        raise InputError(str(exc)) from None
    pairs = read_table(root / "pairs.parquet")
    missing = [c for c in PAIR_COLUMNS if c not in pairs]
    if missing:
        raise InputError(f"{root / 'pairs.parquet'}: missing columns {', '.join(missing)}")
    if len(pairs["t_s"]) != len(traj) - 1:
        raise InputError(
            f"{root}: pairs.parquet has {len(pairs['t_s'])} rows for {len(traj)} poses of trajectory.tum "
            "(expected one fewer)"
        )
    for c in ("scored", "scored_t", "scored_r"):
        pairs[c] = np.asarray(pairs[c], dtype=bool)
    return Reference(root, summary, traj, twin, pairs)


register_reader("reference", read_reference)
