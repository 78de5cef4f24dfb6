"""navscope: a testbed that finds where robot navigation solutions break.

The scan-matching core is written in Rust (``navscope._core``); this package drives it, simulates reference
datasets, reads real logs, evaluates solutions against ground truth and identifies performance singularities.
Heavy submodules are imported lazily so that ``import navscope`` stays fast.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _pkg_version

try:
    __version__ = _pkg_version("navscope")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

from navscope.dataset import Dataset, Event, Imu, PoseStream, Scans, Wheels
from navscope.trajectory import Trajectory

# name -> module that defines it; resolved on first access
_LAZY = {
    "match": "navscope.icp.matching",
    "odometry": "navscope.icp.matching",
    "MatchResult": "navscope.icp.matching",
    "OdometryResult": "navscope.icp.matching",
    "ScanMatcher": "navscope.icp.matching",
    "IcpParams": "navscope.icp.params",
    "VARIANTS": "navscope.icp.matching",
    "load": "navscope.io",
    "save": "navscope.io",
    "simulate": "navscope.sim",
    "SingularityMonitor": "navscope.singularity",
}

__all__ = [
    "Dataset",
    "Event",
    "Imu",
    "PoseStream",
    "Scans",
    "Trajectory",
    "Wheels",
    "__version__",
    *_LAZY,
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'navscope' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
