"""Vectorised CDR (ROS 2, little endian) encoding and decoding of the standard messages navscope uses.

A ROS 2 message whose strings and sequences have the same lengths in every sample has the same byte layout
in every sample. Such a layout is a numpy structured dtype (fields at the CDR offsets, with CDR alignment
relative to the end of the 4-byte encapsulation header), so a whole stream of messages encodes or decodes as
one array operation instead of a Python loop over messages and fields. Messages whose lengths vary are
grouped by layout; each group is again one array operation.

Field specifications follow the ROS 2 ``.msg`` definitions of ``sensor_msgs/msg/LaserScan``,
``nav_msgs/msg/Odometry``, ``sensor_msgs/msg/Imu`` and ``sensor_msgs/msg/JointState``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

__all__ = ["SPECS", "MSGDEFS", "Layout", "layout_for_sizes", "layout_from_message", "encode", "decode_many", "CdrError"]

ENCAPSULATION_LE = b"\x00\x01\x00\x00"


class CdrError(ValueError):
    """A message does not match its type's CDR layout (truncated or of another type)."""


_HEADER = [("sec", "int32"), ("nanosec", "uint32"), ("frame_id", "string")]

# (field name, kind); kinds: int32 uint32 float32 float64 string float32[] float64[] string[] float64[K]
SPECS: dict[str, list[tuple[str, str]]] = {
    "sensor_msgs/msg/LaserScan": _HEADER
    + [
        ("angle_min", "float32"),
        ("angle_max", "float32"),
        ("angle_increment", "float32"),
        ("time_increment", "float32"),
        ("scan_time", "float32"),
        ("range_min", "float32"),
        ("range_max", "float32"),
        ("ranges", "float32[]"),
        ("intensities", "float32[]"),
    ],
    "nav_msgs/msg/Odometry": _HEADER
    + [
        ("child_frame_id", "string"),
        ("position", "float64[3]"),
        ("orientation", "float64[4]"),
        ("pose_covariance", "float64[36]"),
        ("linear", "float64[3]"),
        ("angular", "float64[3]"),
        ("twist_covariance", "float64[36]"),
    ],
    "sensor_msgs/msg/Imu": _HEADER
    + [
        ("orientation", "float64[4]"),
        ("orientation_covariance", "float64[9]"),
        ("angular_velocity", "float64[3]"),
        ("angular_velocity_covariance", "float64[9]"),
        ("linear_acceleration", "float64[3]"),
        ("linear_acceleration_covariance", "float64[9]"),
    ],
    "sensor_msgs/msg/JointState": _HEADER
    + [("name", "string[]"), ("position", "float64[]"), ("velocity", "float64[]"), ("effort", "float64[]")],
}

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER_DEF = "builtin_interfaces/Time stamp\nstring frame_id\n"
_SEP = "=" * 80 + "\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_VEC3 = "float64 x\nfloat64 y\nfloat64 z\n"


def _deps(*blocks: tuple[str, str]) -> str:
    return "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in blocks)


# ROS 2 concatenated message definitions (the schema text that rosbag2, Foxglove and mcap-ros2-support read)
MSGDEFS: dict[str, str] = {
    "sensor_msgs/msg/LaserScan": "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\n"
    "float32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n"
    "float32[] ranges\nfloat32[] intensities\n"
    + _deps(("std_msgs/Header", _HEADER_DEF), ("builtin_interfaces/Time", _TIME)),
    "nav_msgs/msg/Odometry": "std_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    + _deps(
        ("std_msgs/Header", _HEADER_DEF),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/PoseWithCovariance", "Pose pose\nfloat64[36] covariance\n"),
        ("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"),
        ("geometry_msgs/Point", _POINT),
        ("geometry_msgs/Quaternion", _QUAT),
        ("geometry_msgs/TwistWithCovariance", "Twist twist\nfloat64[36] covariance\n"),
        ("geometry_msgs/Twist", "Vector3 linear\nVector3 angular\n"),
        ("geometry_msgs/Vector3", _VEC3),
    ),
    "sensor_msgs/msg/Imu": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n"
    + _deps(
        ("std_msgs/Header", _HEADER_DEF),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Quaternion", _QUAT),
        ("geometry_msgs/Vector3", _VEC3),
    ),
    "sensor_msgs/msg/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\n"
    "float64[] velocity\nfloat64[] effort\n"
    + _deps(("std_msgs/Header", _HEADER_DEF), ("builtin_interfaces/Time", _TIME)),
}

_PRIM = {"int32": ("<i4", 4), "uint32": ("<u4", 4), "float32": ("<f4", 4), "float64": ("<f8", 8)}

# what defines a layout: per string its length, per sequence its count, per string sequence the lengths
Sizes = dict[str, int | Sequence[int]]


def _count(sizes: Sizes, field: str) -> int:
    """The length or count ``sizes`` gives for ``field`` (a number)."""
    v = sizes[field]
    if isinstance(v, Sequence):
        raise TypeError(f"{field}: a length or count is a number, not {v!r}")
    return int(v)


def _lengths(sizes: Sizes, field: str) -> list[int]:
    """The string lengths ``sizes`` gives for the string sequence ``field``."""
    v = sizes[field]
    if isinstance(v, int):
        raise TypeError(f"{field}: the lengths of a string sequence are a list, not {v!r}")
    return list(v)


class Layout:
    """The byte layout of one message shape: a structured dtype plus the length fields that define it."""

    def __init__(self, msgtype: str, sizes: Sizes, ros1: bool = False):
        self.msgtype = msgtype
        self.sizes = sizes
        self.ros1 = ros1
        # ROS 1 serialisation: no encapsulation header, no alignment, strings without NUL, a seq in the header
        origin = 0 if ros1 else 4
        nul = 0 if ros1 else 1
        names: list[str] = [] if ros1 else ["encap"]
        formats: list[object] = [] if ros1 else [("u1", 4)]
        offsets: list[int] = [] if ros1 else [0]
        checks: list[tuple[str, int]] = []  # (length field, expected value)
        pos = 0  # offset in the payload (after the encapsulation header)

        def add(name: str, fmt: object, size: int, align: int) -> None:
            nonlocal pos
            if not ros1:
                pos = (pos + align - 1) // align * align
            if size == 0:
                return
            names.append(name)
            formats.append(fmt)
            offsets.append(origin + pos)
            pos += size

        for field, kind in _spec(msgtype, ros1):
            if kind in _PRIM:
                f, s = _PRIM[kind]
                add(field, f, s, s)
            elif kind == "string":
                n = _count(sizes, field)  # characters, without the terminating NUL
                add(field + "__len", "<u4", 4, 4)
                checks.append((field + "__len", n + nul))
                if n:
                    add(field, f"S{n}", n, 1)
                    pos += nul
                elif nul:
                    add(field + "__nul", "u1", 1, 1)
            elif kind.endswith("[]"):
                base = kind[:-2]
                if base == "string":
                    lens = _lengths(sizes, field)
                    add(field + "__n", "<u4", 4, 4)
                    checks.append((field + "__n", len(lens)))
                    for i, n in enumerate(lens):
                        add(f"{field}__{i}__len", "<u4", 4, 4)
                        checks.append((f"{field}__{i}__len", n + nul))
                        if n:
                            add(f"{field}__{i}", f"S{n}", n, 1)
                            pos += nul
                        elif nul:
                            add(f"{field}__{i}__nul", "u1", 1, 1)
                else:
                    f, s = _PRIM[base]
                    n = _count(sizes, field)
                    add(field + "__n", "<u4", 4, 4)
                    checks.append((field + "__n", n))
                    if n:
                        add(field, (f, (n,)), s * n, s)
            elif kind.startswith("float64["):
                k = int(kind[8:-1])
                add(field, ("<f8", (k,)), 8 * k, 8)
            else:  # pragma: no cover - the specs above are fixed
                raise AssertionError(kind)
        self.itemsize = origin + pos
        self.checks = checks
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": self.itemsize})

    def key(self) -> tuple:
        return (self.msgtype, tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in sorted(self.sizes.items())))


def _spec(msgtype: str, ros1: bool) -> list[tuple[str, str]]:
    spec = SPECS[msgtype]
    return [("seq", "uint32")] + spec if ros1 else spec


def layout_for_sizes(msgtype: str, **sizes: int | Sequence[int]) -> Layout:
    return Layout(msgtype, sizes)


def layout_from_message(msgtype: str, data: bytes | memoryview, ros1: bool = False) -> Layout:
    """Read the string lengths and sequence counts of one message and return its layout."""
    buf = memoryview(data)
    if ros1:
        body = buf
    else:
        if len(buf) < 4:
            raise CdrError(f"{msgtype}: message of {len(buf)} bytes is shorter than the CDR header")
        if bytes(buf[:2]) != b"\x00\x01":
            kind = {b"\x00\x00": "big-endian CDR", b"\x00\x03": "parameter-list CDR", b"\x00\x07": "XCDR2"}.get(
                bytes(buf[:2]), "an unknown encoding"
            )
            raise CdrError(
                f"{msgtype}: the message is {kind} (encapsulation {bytes(buf[:4]).hex()}); only little-endian CDR is read"
            )
        body = buf[4:]
    nul = 0 if ros1 else 1
    pos = 0
    sizes: Sizes = {}
    total = len(body)

    def need(n: int) -> None:
        if pos + n > total:
            raise CdrError(f"{msgtype}: message truncated at byte {4 + pos} (needs {n} more of {4 + total})")

    def align(a: int) -> None:
        nonlocal pos
        if not ros1:
            pos = (pos + a - 1) // a * a

    def u32() -> int:
        nonlocal pos
        align(4)
        need(4)
        v = struct.unpack_from("<I", body, pos)[0]
        pos += 4
        return v

    for field, kind in _spec(msgtype, ros1):
        if kind in _PRIM:
            _, s = _PRIM[kind]
            align(s)
            need(s)
            pos += s
        elif kind == "string":
            n = u32()
            if n < nul:
                raise CdrError(f"{msgtype}: string {field} has length 0 (no terminating NUL)")
            need(n)
            pos += n
            sizes[field] = n - nul
        elif kind.endswith("[]"):
            base = kind[:-2]
            cnt = u32()
            if base == "string":
                lens = []
                if cnt > total:
                    raise CdrError(f"{msgtype}: {field} claims {cnt} strings in {total} bytes")
                for _ in range(cnt):
                    n = u32()
                    if n < nul:
                        raise CdrError(f"{msgtype}: a string of {field} has length 0")
                    need(n)
                    pos += n
                    lens.append(n - nul)
                sizes[field] = lens
            else:
                _, s = _PRIM[base]
                if cnt:
                    align(s)
                need(cnt * s)
                pos += cnt * s
                sizes[field] = cnt
        else:
            k = int(kind[8:-1])
            align(8)
            need(8 * k)
            pos += 8 * k
    # CDR allows trailing padding only up to the next 4/8-byte boundary
    if pos != total and total - pos >= 8:
        raise CdrError(f"{msgtype}: {total - pos} unexpected trailing bytes (another message type?)")
    return Layout(msgtype, sizes, ros1=ros1)


def encode(layout: Layout, n: int, values: dict[str, object]) -> np.ndarray:
    """``n`` messages of one layout as a structured array; ``values`` maps fields to scalars or (n, ...) arrays.

    Strings are given as ``bytes``; length fields are filled in from the layout. Fields not given are zero.
    """
    arr = np.zeros(n, dtype=layout.dtype)
    arr["encap"] = np.frombuffer(ENCAPSULATION_LE, dtype="u1")
    for name, expected in layout.checks:
        arr[name] = expected
    fields = layout.dtype.names or ()  # a structured dtype: never None
    for name, v in values.items():
        if name in fields:
            arr[name] = v
    return arr


def decode_many(layout: Layout, rows: np.ndarray) -> np.ndarray:
    """View (n, itemsize) uint8 rows as structured messages; raise CdrError if any length field differs."""
    arr = np.ascontiguousarray(rows).view(layout.dtype).reshape(-1)
    for name, expected in layout.checks:
        bad = arr[name] != expected
        if bad.any():
            raise CdrError(f"{layout.msgtype}: message {int(np.argmax(bad))} of the group has another layout")
    return arr


def group_rows(
    msgtype: str,
    buffers: Sequence[np.ndarray],
    starts: np.ndarray,
    lengths: np.ndarray,
    which: np.ndarray,
    ros1: bool = False,
):
    """Decode messages given by (buffer index, start, length); yields (indices, structured array) per layout."""
    order = np.arange(len(starts))
    done = np.zeros(len(starts), dtype=bool)
    while not done.all():
        i0 = int(order[~done][0])
        buf = buffers[int(which[i0])]
        s0, l0 = int(starts[i0]), int(lengths[i0])
        try:
            lay = layout_from_message(msgtype, buf[s0 : s0 + l0].data, ros1=ros1)
        except CdrError as exc:
            raise CdrError(f"message {i0} (of {len(starts)}): {exc}") from None
        cand = (~done) & (lengths == lay.itemsize)
        # messages may carry up to 7 bytes of trailing alignment padding: accept them too
        if l0 != lay.itemsize:
            cand = (~done) & (lengths == l0)
        idx = np.flatnonzero(cand)
        rows = _gather(buffers, which[idx], starts[idx], lay.itemsize)
        arr = np.ascontiguousarray(rows).view(lay.dtype).reshape(-1)
        ok = np.ones(len(idx), dtype=bool)
        for name, expected in lay.checks:
            ok &= arr[name] == expected
        if not ok[0]:  # pragma: no cover - the prototype itself always matches
            raise CdrError(f"{msgtype}: inconsistent layout")
        done[idx[ok]] = True
        yield idx[ok], arr[ok]


def _gather(buffers: Sequence[np.ndarray], which: np.ndarray, starts: np.ndarray, size: int) -> np.ndarray:
    """Copy ``size`` bytes at each (buffer, start) into an (n, size) array.

    Streams written with a repeating pattern (every message of a stream the same size, the streams interleaved
    the same way) put a stream's messages at a constant stride, or at p interleaved constant strides, in a
    chunk: those are copied as strided views in one operation each; anything else message by message.
    """
    out = np.empty((len(starts), size), dtype=np.uint8)
    for b in np.unique(which).tolist():
        sel = np.flatnonzero(which == b)
        st = starts[sel]
        buf = buffers[b]
        if not _gather_strided(buf, st, size, out, sel):
            for i, s in zip(sel.tolist(), st.tolist()):
                out[i] = buf[s : s + size]
    return out


def _gather_strided(buf: np.ndarray, st: np.ndarray, size: int, out: np.ndarray, sel: np.ndarray) -> bool:
    m = st.shape[0]
    if m < 16 or size == 0:
        return False
    for p in range(1, 9):
        if m < 4 * p:
            break
        d = st[p:] - st[:-p]
        if d[0] < size or not (d == d[0]).all():
            continue
        stride = int(d[0])
        for j in range(p):
            ss = st[j::p]
            first = int(ss[0])
            if first + stride * (len(ss) - 1) + size > buf.shape[0]:
                return False
            view = np.lib.stride_tricks.as_strided(
                buf[first:], shape=(len(ss), size), strides=(stride, 1), writeable=False
            )
            out[sel[j::p]] = view
        return True
    return False
