"""Which format a dataset file is, from its content (never its name): :func:`detect_format`.

Used by ``navscope.io.load`` and by the bag reader; it sits below both so that no reader imports the package
that imports it.
"""

from __future__ import annotations

import gzip
import os
import select
import shutil
import stat
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from navscope.errors import InputError
from navscope.io.carmen import looks_like_carmen

__all__ = ["detect_format", "is_stream", "spooled"]

_GZIP_MAGIC = b"\x1f\x8b"


def _head(path: Path, n: int = 4096) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


def is_stream(path: str | Path) -> bool:
    """Whether ``path`` is a named pipe, a terminal or another file that can be read only once, from the start
    (``/dev/stdin``, ``<(cat log)``): not a regular file and not a folder."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


#: how long a named pipe that no program has opened for writing is waited for
STREAM_WRITER_WAIT_S = 2.0
#: the most a stream is read into its temporary copy (a dataset larger than this is given as a file)
MAX_STREAM_BYTES = 16 * 1024**3


@contextmanager
def spooled(path: str | Path) -> Iterator[Path]:
    """A stream (:func:`is_stream`) read once, to its end, into a temporary file that the readers may sniff,
    seek and reopen; the file is removed afterwards. A regular file or a folder is yielded as it is.

    A named pipe is opened without blocking: one that no program writes to reads as empty (refused by
    :func:`detect_format`) instead of waiting forever."""
    path = Path(path)
    if not is_stream(path):
        yield path
        return
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a named pipe with no writer: no wait here
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    tmpdir = Path(tempfile.mkdtemp(prefix="navscope-stream-"))
    try:
        copy = tmpdir / (path.name or "stream")
        n = 0
        waited = 0.0
        with open(copy, "wb") as dst:
            try:
                while True:
                    try:
                        chunk = os.read(fd, 1 << 20)
                    except BlockingIOError:  # a writer is there, its data is not yet
                        select.select([fd], [], [], 1.0)
                        continue
                    if chunk:
                        n += len(chunk)
                        if n > MAX_STREAM_BYTES:
                            raise InputError(
                                f"{path}: a stream of more than {MAX_STREAM_BYTES >> 30} GiB; save it as a file "
                                "and give that"
                            )
                        dst.write(chunk)
                        continue
                    # end of data, or a pipe that no program has opened for writing yet: wait a little for one
                    if n or waited >= STREAM_WRITER_WAIT_S or not stat.S_ISFIFO(os.fstat(fd).st_mode):
                        break
                    time.sleep(0.05)
                    waited += 0.05
            finally:
                os.close(fd)
        if n == 0:
            raise InputError(
                f"{path}: a pipe or device that gave no data (no program wrote to it within {STREAM_WRITER_WAIT_S:g} s)"
            )
        yield copy
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def detect_format(path: str | Path) -> str:
    """``mcap``, ``ros1``, ``ros2``, ``carmen`` or ``carmen.gz`` from the content; InputError otherwise."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if is_stream(path):
        raise InputError(f"{path}: a pipe or device, read only once: give it to navscope.io.load (which copies it)")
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

        if looks_like_carmen(inner):
            return "carmen.gz"
        raise InputError(f"{path}: gzip file whose content is not a CARMEN log")

    if looks_like_carmen(head):
        return "carmen"
    if b"\x00" in head:
        raise InputError(f"{path}: binary file of unknown format (not MCAP, ROS bag, or a CARMEN log)")
    raise InputError(
        f"{path}: unknown dataset format: the first lines are not CARMEN records, and it is not MCAP or a ROS bag"
    )
