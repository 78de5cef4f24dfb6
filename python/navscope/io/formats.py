"""Which format a dataset file is, from its content (never its name): :func:`detect_format`.

Used by ``navscope.io.load`` and by the bag reader; it sits below both so that no reader imports the package
that imports it.
"""

from __future__ import annotations

import gzip
from pathlib import Path

from navscope.errors import InputError

__all__ = ["detect_format"]

_GZIP_MAGIC = b"\x1f\x8b"


def _head(path: Path, n: int = 4096) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


def detect_format(path: str | Path) -> str:
    """``mcap``, ``ros1``, ``ros2``, ``carmen`` or ``carmen.gz`` from the content; InputError otherwise."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if path.is_dir():
        if (path / "metadata.yaml").exists() or any(path.glob("*.db3")) or any(path.glob("*.mcap")):
            return "ros2"
        raise InputError(f"{path}: a folder that is not a ROS 2 bag (no metadata.yaml, .db3 or .mcap inside)")
    try:
        head = _head(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    if not head:
        raise InputError(f"{path}: empty file")
    if head.startswith(b"\x89MCAP"):
        return "mcap"
    if head.startswith(b"#ROSBAG V2"):
        return "ros1"
    if head.startswith(b"#ROSBAG"):
        raise InputError(f"{path}: ROS bag version {head[:12]!r} is not supported (only V2.0)")
    if head.startswith(b"SQLite format 3\x00"):
        return "ros2"
    if head.startswith(_GZIP_MAGIC):
        try:
            with gzip.open(path, "rb") as fh:
                inner = fh.read(4096)
        except (OSError, EOFError) as exc:
            raise InputError(f"{path}: corrupt gzip file: {exc}") from None
        from navscope.io.carmen import looks_like_carmen

        if looks_like_carmen(inner):
            return "carmen.gz"
        raise InputError(f"{path}: gzip file whose content is not a CARMEN log")
    from navscope.io.carmen import looks_like_carmen

    if looks_like_carmen(head):
        return "carmen"
    if b"\x00" in head:
        raise InputError(f"{path}: binary file of unknown format (not MCAP, ROS bag, or a CARMEN log)")
    raise InputError(
        f"{path}: unknown dataset format: the first lines are not CARMEN records, and it is not MCAP or a ROS bag"
    )
