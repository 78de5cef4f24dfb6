"""Navigation solutions on any dataset: encoder and INS dead reckoning, laser VO through the Rust core,
imported trajectories and plug-ins (entry-point group ``navscope.solutions``), written as a run directory."""

from __future__ import annotations

from navscope.nav.config import RunConfig, load_config
from navscope.nav.imports import ImportedSolution, parse_import
from navscope.nav.run import anchor_pose, run_solutions
from navscope.nav.solutions import (
    DEFAULT_VO,
    ENTRY_POINT_GROUP,
    VO_VARIANTS,
    Solution,
    SolutionOutput,
    available_solutions,
    register_solution,
    unregister_solution,
)

__all__ = [
    "run_solutions",
    "anchor_pose",
    "register_solution",
    "unregister_solution",
    "available_solutions",
    "Solution",
    "SolutionOutput",
    "RunConfig",
    "load_config",
    "parse_import",
    "ImportedSolution",
    "ENTRY_POINT_GROUP",
    "VO_VARIANTS",
    "DEFAULT_VO",
]
