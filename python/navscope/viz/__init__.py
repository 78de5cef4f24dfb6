"""Figures of a run directory: maps, errors over time, trajectories coloured by error (matplotlib, PNG)."""

from __future__ import annotations

__all__ = ["make_figures"]


def make_figures(run_dir):
    """See :func:`navscope.viz.figures.make_figures`."""
    from navscope.viz.figures import make_figures as _make

    return _make(run_dir)
