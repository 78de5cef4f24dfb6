"""One visual language for every figure and page: a colour per solution, per incident level, per event kind.

The run figures (:mod:`navscope.viz.figures`), the run report (:mod:`navscope.report`) and the campaign report
(:mod:`navscope.campaign.report`) all take their colours from here, so a solution has the same colour
everywhere. Built-in solutions have fixed colours; any other name (a plug-in, an imported trajectory) gets one
from :data:`EXTRA` chosen by a stable hash of the name, so that it too keeps its colour from one run, figure or
campaign to the next whatever other solutions take part.

Units follow the same rule everywhere: metres for lengths, degrees for headings and angles, seconds relative
to the first scan for times (:data:`UNITS`).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable

__all__ = [
    "CAUSE_COLOURS",
    "EVENT_COLOURS",
    "EXTRA",
    "LEVEL_COLOURS",
    "SOLUTION_COLOURS",
    "UNITS",
    "colour_of",
    "colours_for",
    "rgb",
]

#: fixed colours of the built-in solutions (hex, as matplotlib and CSS both read them)
SOLUTION_COLOURS: dict[str, str] = {
    "ground-truth": "#111111",
    "encoder": "#e69f00",
    "ins": "#8c564b",
    "vo-nn-at": "#d62728",
    "vo-nn-dist": "#cc79a7",
    "vo-interp-at": "#0072b2",
    "vo-interp-dist": "#56b4e9",
    "vo-plicp-at": "#009e73",
    "vo-plicp-dist": "#7fc97f",
}
#: colours for every other name, picked by a stable hash of the name
EXTRA: tuple[str, ...] = (
    "#9467bd",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
    "#393b79",
    "#ad494a",
    "#8c6d31",
    "#e377c2",
    "#637939",
    "#843c39",
)
#: incident levels
LEVEL_COLOURS: dict[str, str] = {"high": "#b00020", "medium": "#c77700", "low": "#5b7083"}
#: testbed event kinds (the shading of figures, the report's event marks, the Foxglove export)
EVENT_COLOURS: dict[str, str] = {
    "contact": "#d62728",
    "slip": "#ff7f0e",
    "bump": "#8c564b",
    "tilt": "#9467bd",
    "laser_fault": "#7f7f7f",
    "mover_in_view": "#17becf",
    "degenerate_view": "#bcbd22",
    "odom_stall": "#2ca02c",
}
#: singularity causes (navscope.singularity.CAUSES; a test keeps the two lists equal): the singularity
#: figures, the Foxglove export's incident marks
CAUSE_COLOURS: dict[str, str] = {
    "wall-contact": "#d62728",
    "wheel-slip": "#ff7f0e",
    "degenerate-geometry": "#9467bd",
    "low-overlap": "#8c564b",
    "outliers": "#e377c2",
    "dynamic-obstacle": "#17becf",
    "sensor-dropout": "#1f77b4",
    "scan-plane-tilt": "#bcbd22",
    "odometry-stall": "#2ca02c",
    "unexplained": "#7f7f7f",
}
#: the one unit of each quantity in tables, figures, JSON field names and CLI prints
UNITS: dict[str, str] = {"length": "m", "heading": "deg", "angle": "deg", "time": "s since the first scan"}


def colour_of(name: str) -> str:
    """The colour of a solution, the same in every figure and page."""
    fixed = SOLUTION_COLOURS.get(name)
    if fixed is not None:
        return fixed
    return EXTRA[zlib.crc32(name.encode("utf-8")) % len(EXTRA)]


def rgb(colour: str) -> tuple[float, float, float]:
    """A ``#rrggbb`` colour as (r, g, b) in [0, 1] (for tools that take floats, such as Foxglove)."""
    h = colour.lstrip("#")
    return (int(h[0:2], 16) / 255.0, int(h[2:4], 16) / 255.0, int(h[4:6], 16) / 255.0)


def colours_for(names: Iterable[str]) -> dict[str, str]:
    """``{name: colour}`` for several solutions."""
    return {n: colour_of(n) for n in names}
