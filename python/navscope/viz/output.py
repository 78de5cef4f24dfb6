"""How the figures are written: the formats (PNG, SVG, PDF) and the resolution of the raster ones.

Every figure of a run (:mod:`navscope.viz.figures`, :mod:`navscope.viz.singularities`) is saved through
:meth:`FigureOutput.save`: one file per format beside each other (``errors.png``, ``errors.svg``), each written
atomically. ``navscope report --format png,svg --dpi 200`` builds one from the command line
(:func:`figure_output`); the default is PNG at :data:`DEFAULT_DPI`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navscope.base.atomic import savefig
from navscope.errors import ConfigError

__all__ = ["FORMATS", "DEFAULT_DPI", "FigureOutput", "figure_output"]

FORMATS = ("png", "svg", "pdf")
DEFAULT_DPI = 110
_DPI_RANGE = (30, 1200)


@dataclass(frozen=True)
class FigureOutput:
    formats: tuple[str, ...] = ("png",)
    dpi: int = DEFAULT_DPI

    def save(self, fig: Any, path: str | Path) -> Path:
        """Save ``fig`` as ``path`` in each format (the suffix replaced); returns the first format's path."""

        path = Path(path)
        written = [savefig(fig, path.with_suffix("." + f), dpi=self.dpi) for f in self.formats]
        return written[0]


def figure_output(formats: str | list[str] | tuple[str, ...] | None = None, dpi: int | None = None) -> FigureOutput:
    """A checked :class:`FigureOutput`: ``formats`` a comma-separated list or a sequence of png, svg, pdf
    (default png); ``dpi`` the raster resolution (30-1200, default 110). Anything else is a ConfigError."""
    if formats is None:
        names: list[str] = ["png"]
    elif isinstance(formats, str):
        names = [f.strip().lower().lstrip(".") for f in formats.split(",") if f.strip()]
    else:
        names = [str(f).strip().lower().lstrip(".") for f in formats]
    bad = [f for f in names if f not in FORMATS]
    if bad or not names:
        raise ConfigError(
            f"--format {','.join(names) or formats!r}: expected one or more of {', '.join(FORMATS)}, comma-separated"
        )
    d = DEFAULT_DPI if dpi is None else dpi
    if isinstance(d, bool) or not isinstance(d, int) or not _DPI_RANGE[0] <= d <= _DPI_RANGE[1]:
        raise ConfigError(f"--dpi {dpi!r}: expected a whole number of dots per inch in {_DPI_RANGE[0]}-{_DPI_RANGE[1]}")
    return FigureOutput(tuple(dict.fromkeys(names)), d)
