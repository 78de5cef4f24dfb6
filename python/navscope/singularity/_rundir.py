"""The run directory as the detectors read it: :mod:`navscope.rundir` is its one reader."""

from __future__ import annotations

from navscope.rundir import RunData, load_run, read_table

__all__ = ["RunData", "load_run", "read_table"]
