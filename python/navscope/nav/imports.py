"""External trajectories as solutions of a run: ``NAME=FILE`` (CSM, Cartographer, KISS-ICP, ... outputs).

Forms of ``FILE``:

- a TUM file (``t x y z qx qy qz qw`` per line);
- ``poses.txt:times.txt``: KITTI 3x4 poses with a timestamps file (one time per line);
- a ROS 1 bag, ROS 2 bag folder or .mcap, optionally ``bag:/topic``: the Odometry topic, read with
  ``navscope.io.load`` (without a topic: the dataset's odometry stream).

The trajectory is taken as the robot's body poses; the run anchors it like every other solution.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from navscope.dataset import Dataset
from navscope.errors import InputError
from navscope.io import load
from navscope.nav.solutions import SolutionOutput, StepProgress, check_name
from navscope.trajectory import Trajectory, TrajectoryFormatError, read_kitti, read_tum

__all__ = ["ImportedSolution", "parse_import", "read_trajectory_file"]

_BAG_SUFFIXES = {".bag", ".mcap", ".db3"}


def _count_columns(path: Path) -> int:
    try:
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                s = line.strip()
                if s and not s.startswith("#"):
                    return len(s.replace(",", " ").split())
    except UnicodeDecodeError:
        return -1
    return 0


class ImportedSolution:
    """A trajectory from a file, taking part in a run as a solution named ``name`` (it takes no configuration)."""

    config_keys: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self, name: str, kind: str, path: Path, times: Path | None = None, topic: str | None = None, spec: str = ""
    ):
        self.name = name
        self.kind = kind
        self.path = path
        self.times = times
        self.topic = topic
        self.spec = spec

    def applies(self, dataset: Dataset) -> bool:
        return True

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "path": str(self.path.resolve()),
            "times": str(self.times.resolve()) if self.times else None,
            "topic": self.topic,
        }

    def run(self, dataset: Dataset, config: Mapping[str, Any], progress: StepProgress | None = None) -> SolutionOutput:
        try:
            if self.kind == "tum":
                traj = read_tum(self.path, name=self.name)
            elif self.kind == "kitti":
                traj = read_kitti(self.path, self.times, name=self.name)
            else:
                traj = self._from_bag()
        except TrajectoryFormatError as exc:
            raise InputError(f"--import {self.spec}: {exc}") from None
        if not np.all(np.isfinite(traj.poses)) or not np.all(np.isfinite(traj.t)):
            raise InputError(f"--import {self.spec}: {self.path}: non-finite pose or time values")
        return SolutionOutput(Trajectory(traj.t, traj.poses, name=self.name), meta={"imported": self.describe()})

    def _from_bag(self) -> Trajectory:
        ds = load(self.path, topics={"odom": self.topic}) if self.topic else load(self.path)
        candidates = [s for s in (ds.odom, ds.ins, ds.ground_truth) if s is not None and len(s)]
        if not candidates:
            what = f"topic {self.topic}" if self.topic else "an Odometry topic"
            raise InputError(f"--import {self.spec}: {self.path}: no {what} with nav_msgs/Odometry messages")
        s = candidates[0]
        return Trajectory(s.t, s.poses, name=self.name)


def read_trajectory_file(spec: str | Path, what: str = "--reference") -> Trajectory:
    """A trajectory from ``spec`` in one of the forms of this module (a TUM file, ``poses.txt:times.txt`` KITTI,
    a bag's Odometry topic): the reference a run or another trajectory is evaluated against. InputError names
    ``what``, the file and what is wrong."""
    try:
        imp = parse_import(f"reference={spec}")
        return imp.run(Dataset(), {}).trajectory
    except InputError as exc:
        raise InputError(str(exc).replace(f"--import reference={spec}", f"{what} {spec}", 1)) from None


def parse_import(spec: str) -> ImportedSolution:
    """Parse ``NAME=FILE``, ``NAME=poses.txt:times.txt`` or ``NAME=bag[:/topic]``."""
    if not isinstance(spec, str) or "=" not in spec:
        raise InputError(
            f"--import {spec!r}: expected NAME=FILE (TUM), NAME=poses.txt:times.txt (KITTI) or NAME=BAG[:/topic]"
        )
    name, rest = spec.split("=", 1)
    name = check_name(name.strip(), f"--import {spec}:")
    rest = rest.strip()
    if not rest:
        raise InputError(f"--import {spec}: no file after '='")
    topic = None
    times = None
    head, sep, tail = rest.rpartition(":")
    if sep and head and Path(head).is_file() and Path(tail).is_file():
        rest, times = head, Path(tail)
    elif sep and head and tail.startswith("/") and Path(head).exists():
        rest, topic = head, tail
    path = Path(rest)
    if not path.exists():
        raise InputError(f"--import {spec}: {path}: no such file or folder")
    if topic is not None or path.is_dir() or path.suffix.lower() in _BAG_SUFFIXES:
        return ImportedSolution(name, "bag", path, topic=topic, spec=spec)
    ncol = _count_columns(path)
    if times is not None:
        if ncol != 12:
            raise InputError(f"--import {spec}: {path}: a KITTI pose file has 12 numbers per line, found {ncol}")
        return ImportedSolution(name, "kitti", path, times=times, spec=spec)
    if ncol == 8:
        return ImportedSolution(name, "tum", path, spec=spec)
    if ncol == 12:
        raise InputError(
            f"--import {spec}: {path} looks like KITTI poses, which carry no time: give the "
            f"timestamps file too, as {name}={path}:times.txt"
        )
    raise InputError(
        f"--import {spec}: {path}: not a TUM file (8 numbers per line) nor KITTI (12), nor a bag "
        f"(first data line has {ncol} fields)"
    )
