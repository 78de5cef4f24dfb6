"""Datasets on disk: the MCAP reference container, CARMEN logs, ROS 1 / ROS 2 bags, relations files, trajectories.

``load`` chooses the reader by the file's content, never by its name:

- MCAP (magic ``\\x89MCAP0``): ``navscope.io.mcap_io`` (our reference container, or any ROS 2 MCAP);
- ROS 1 bag (``#ROSBAG V2.0``): ``navscope.io.rosbag`` (rosbags, with a fallback that walks the records);
- a ROS 2 bag folder (``metadata.yaml``) or an SQLite ``.db3`` file: ``navscope.io.rosbag``;
- gzip: decompressed, then by content again;
- text whose records are CARMEN message lines (FLASER, ROBOTLASER1, ODOM, PARAM ...): ``navscope.io.carmen``.

``save`` writes by the destination's name: ``.mcap``; ``.clf`` / ``.log`` (CARMEN, ``.gz`` compressed);
``.tum`` / ``.kitti`` (the trajectory of the best pose stream: ground truth, else INS, else odometry); a folder
name without a suffix (or an existing empty folder) becomes a ROS 2 bag folder. ``.bag`` (a ROS 1 bag, which
navscope does not write) and any other suffix are refused with the formats it writes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from navscope.dataset import Dataset
from navscope.errors import InputError
from navscope.io._common import check_meta
from navscope.io.carmen import read_carmen, write_carmen
from navscope.io.formats import detect_format, is_stream, spooled
from navscope.io.mcap_io import read_mcap, write_mcap
from navscope.io.relations import Relations
from navscope.io.relations import read_relations as _rr
from navscope.io.rosbag import custom_data_records, read_bag, write_ros2_bag
from navscope.trajectory import write_kitti, write_tum

__all__ = [
    "load",
    "save",
    "detect_format",
    "check_not_input",
    "read_relations",
    "Relations",
    "convert",
    "convert_report",
    "parse_topic_options",
]


def load(path: str | Path, lenient: bool = False, topics: Any = None) -> Dataset:
    """Read a dataset; the format is chosen by content (see the module documentation).

    ``lenient`` skips bad records and reports how many in ``meta['warnings']`` and ``meta['quirks']``;
    ``topics`` overrides the choice of topics in bags and MCAP files: a dict of stream -> topic
    (streams ``scans``, ``odom``, ``wheels``, ``imu``, ``ins``, ``ground_truth``) or a list of topics.
    """
    path = Path(path)
    if is_stream(path):  # a pipe (``<(cat log)``, /dev/stdin): read once into a file, then as one
        with spooled(path) as copy:
            try:
                ds = _load_file(copy, lenient, topics)
            except InputError as exc:
                raise InputError(str(exc).replace(str(copy), str(path))) from None
        for key in ("path", "source"):
            if ds.meta.get(key) == str(copy):
                ds.meta[key] = str(path)
        return ds
    return _load_file(path, lenient, topics)


def _load_file(path: Path, lenient: bool, topics: Any) -> Dataset:
    fmt = detect_format(path)
    if fmt == "mcap":
        if (path.parent / "metadata.yaml").exists():
            # the storage file of a ROS 2 bag folder: navscope's metadata is in the bag's metadata.yaml

            return read_mcap(path, lenient=lenient, topics=topics, more_records=custom_data_records)
        return read_mcap(path, lenient=lenient, topics=topics)
    if fmt.startswith("carmen"):
        return read_carmen(path, lenient=lenient, topics=topics)

    return read_bag(path, lenient=lenient, topics=topics, fmt=fmt)


def _best_trajectory(ds: Dataset):
    for name in ("ground_truth", "ins", "odom"):
        s = getattr(ds, name)
        if s is not None and len(s):
            return s.trajectory(name)
    raise InputError("the dataset has no pose stream (ground truth, INS or odometry) to write as a trajectory")


def save(dataset: Dataset, path: str | Path) -> Path:
    """Write ``dataset``; the format follows the destination's name (see the module documentation)."""
    path = Path(path)

    check_meta(dataset.meta, f"{path}: the dataset to write")
    for i, e in enumerate(dataset.events):  # a file another reader would refuse is never written
        try:
            e._checked()
        except ValueError as exc:
            raise InputError(f"{path}: the dataset to write: events[{i}]: {exc}") from None
    name = path.name.lower()
    if name.endswith(".mcap"):
        return write_mcap(dataset, path)
    if name.endswith((".clf", ".log", ".clf.gz", ".log.gz")):
        return write_carmen(dataset, path)
    if name.endswith(".tum"):
        write_tum(_best_trajectory(dataset), path)
        return path
    if name.endswith(".kitti"):
        write_kitti(_best_trajectory(dataset), path, times_path=path.with_suffix(".times.txt"))
        return path
    check_output_format(path)

    return write_ros2_bag(dataset, path)


def check_output_format(path: str | Path) -> None:
    """Refuse, before any work, a destination whose name asks for a format :func:`save` does not write."""
    path = Path(path)
    name = path.name.lower()
    if name.endswith((".mcap", ".clf", ".log", ".clf.gz", ".log.gz", ".tum", ".kitti")):
        return
    if name.endswith(".db3"):
        raise InputError(f"{path}: give the ROS 2 bag's folder, not a .db3 file name")
    if name.endswith(".bag"):
        raise InputError(
            f"{path}: a .bag name asks for a ROS 1 bag, which navscope does not write; write .mcap (the reference "
            "container, read by ROS 2 and Foxglove), .clf (CARMEN) or a folder name without a suffix (a ROS 2 bag)"
        )
    if path.suffix and not path.is_dir():
        raise InputError(
            f"{path}: unknown output format {path.suffix!r}; write .mcap, .clf/.log(.gz) (CARMEN), .tum or .kitti "
            "(a trajectory), or a folder name without a suffix (a ROS 2 bag)"
        )


def read_relations(path: str | Path):

    return _rr(path)


def __getattr__(name: str):
    if name == "Relations":
        return Relations
    raise AttributeError(f"module 'navscope.io' has no attribute {name!r}")


def check_not_input(src: str | Path, dst: str | Path) -> None:
    """Refuse a destination that is the source, holds it, or lies inside it (a ROS 2 bag folder): writing it
    would destroy the input (CARMEN comments, host fields, logger stamps that the dataset does not keep)."""
    s, d = Path(src).resolve(), Path(dst).resolve()
    same = s == d or (d.exists() and s.exists() and os.path.samefile(s, d))
    if same or s in d.parents or d in s.parents:
        why = "is the input" if same else ("lies inside the input" if s in d.parents else "holds the input")
        raise InputError(f"{dst}: the output {why} {src}; convert writes a new file, give another destination")


def convert(src: str | Path, dst: str | Path, lenient: bool = False, topics: Any = None) -> Path:
    """Read ``src`` (any format ``load`` reads) and write ``dst`` (any format ``save`` writes); ``dst`` must not
    be ``src`` (nor inside it, nor hold it)."""
    check_not_input(src, dst)
    ds = load(src, lenient=lenient, topics=topics)
    return save(ds, dst)


def parse_topic_options(items) -> Any:
    """CLI ``--topic`` values to the ``topics`` argument: ``STREAM=TOPIC`` pairs give a dict, bare topics a list."""
    items = [str(x) for x in (items or [])]
    if not items:
        return None
    pairs = [x for x in items if "=" in x]
    bare = [x for x in items if "=" not in x]
    if pairs and bare:
        raise InputError(f"--topic: give either STREAM=TOPIC pairs or bare topics, not both ({', '.join(items)})")
    if bare:
        return bare
    out = {}
    for x in pairs:
        k, _, v = x.partition("=")
        if not k or not v:
            raise InputError(f"--topic {x!r}: expected STREAM=TOPIC")
        out[k.strip()] = v.strip()
    return out


def convert_report(
    src: str | Path, dst: str | Path, lenient: bool = False, topics: Any = None
) -> tuple[Path, list[str]]:
    """``convert`` plus one-line notes for the user: what was written, how many records were skipped, warnings."""
    check_not_input(src, dst)
    ds = load(src, lenient=lenient, topics=topics)
    out = save(ds, dst)
    counts = ", ".join(f"{len(s)} {n}" for n, s in ds.streams().items())
    lines = [f"{src} -> {out}: {counts}; {len(ds.events)} events"]
    bad = int(ds.meta.get("quirks", {}).get("bad_records", 0))
    if bad:
        lines.append(f"{bad} bad records skipped (--lenient)")
    lines.extend(f"warning: {w}" for w in ds.meta.get("warnings", []))
    return out, lines
