"""The protobuf wire form of the Foxglove messages the export writes by the million, made as bytes.

The Foxglove SDK's typed messages (``foxglove.messages.LaserScan`` ...) are Python objects converted to Rust
and encoded there: for an hour's million messages, building the objects costs more than everything else the
export does. The export logs these messages as bytes on channels that carry the SDK's own schemas
(``LaserScan.get_schema()``), and the bytes are exactly those the SDK's ``encode()`` gives (tests/test_foxglove.py
compares them field by field, zeros, negative zeros and NaNs included): fields in field-number order, a
scalar left out when it is zero (a ``-0.0`` too), a sub-message written whenever it is set (an empty one as
its tag and a zero length), packed repeated doubles as raw little-endian float64.

Messages are assembled from parts: a stream makes its constant parts once (a frame name, the identity pose,
the laser mount as a transform) and joins them with the parts of each message. One message at a time
(``message_field``, ``planar_pose`` ...) or a block of many at once (``messages`` of ``timestamps``,
``turned_fields`` ...): each field of the block a column of bytes with the bytes each message holds, so that
a block of thousands of messages is a few numpy operations.
"""

from __future__ import annotations

import math
import struct

import numpy as np

__all__ = [
    "varint",
    "message_field",
    "string_field",
    "double_field",
    "timestamp",
    "vector3",
    "quaternion",
    "pose",
    "turned",
    "planar_pose",
    "transform_fields",
    "packed_doubles",
    "MAX_SECONDS",
    "Part",
    "const",
    "uvarints",
    "varint_fields",
    "double_fields",
    "timestamps",
    "message_fields",
    "turned_fields",
    "joined",
    "messages",
]

_DOUBLE = struct.Struct("<d").pack
_SMALL = [bytes([i]) for i in range(128)]
#: the largest stamp (s) a Foxglove timestamp holds: the SDK's ``Timestamp.sec`` is an unsigned 32-bit number
MAX_SECONDS = 2**32 - 1


def varint(n: int) -> bytes:
    """A non-negative integer as a protobuf varint (seven bits a byte, low bits first)."""
    if n < 128:
        if n < 0:
            raise ValueError(f"varint of a negative number ({n})")
        return _SMALL[n]
    out = bytearray()
    while n >= 128:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def message_field(number: int, body: bytes) -> bytes:
    """A length-delimited field (a sub-message, a string's bytes, a packed array): written even when empty,
    as a set sub-message is."""
    return varint(number << 3 | 2) + varint(len(body)) + body


def string_field(number: int, text: str) -> bytes:
    """A string field; the empty string is left out (proto3's default)."""
    return message_field(number, text.encode()) if text else b""


def double_field(number: int, x: float) -> bytes:
    """A double field (wire type 1); zero (and ``-0.0``) is left out, NaN is written."""
    return varint(number << 3 | 1) + _DOUBLE(x) if x else b""


def timestamp(t_ns: int) -> bytes:
    """The body of a ``google.protobuf.Timestamp`` of ``t_ns`` nanoseconds (0 <= t_ns, seconds < 2**32)."""
    sec, nsec = divmod(t_ns, 1_000_000_000)
    if sec > MAX_SECONDS:
        raise ValueError(f"timestamp {t_ns} ns: a Foxglove timestamp holds at most {MAX_SECONDS} s")
    return (b"\x08" + varint(sec) if sec else b"") + (b"\x10" + varint(nsec) if nsec else b"")


def vector3(x: float, y: float, z: float) -> bytes:
    """The body of a ``foxglove.Vector3``."""
    return double_field(1, x) + double_field(2, y) + double_field(3, z)


def quaternion(x: float, y: float, z: float, w: float) -> bytes:
    """The body of a ``foxglove.Quaternion``."""
    return double_field(1, x) + double_field(2, y) + double_field(3, z) + double_field(4, w)


def pose(position: bytes, orientation: bytes) -> bytes:
    """The body of a ``foxglove.Pose`` from the bodies of its position and orientation (both set)."""
    return message_field(1, position) + message_field(2, orientation)


_TURNED = struct.Struct("<BBBdBdBBBdBd").pack  # x, y, qz and qw all non-zero: one fixed layout of 40 bytes


def turned(position: int, rotation: int, x: float, y: float, theta: float) -> bytes:
    """Two fields of a planar pose: ``position`` the ``foxglove.Vector3`` (x, y, 0) and ``rotation`` the
    ``foxglove.Quaternion`` (0, 0, sin(theta/2), cos(theta/2)) of the turn by ``theta`` about z, computed as
    ``math.sin`` and ``math.cos`` compute them (both fields numbers below 16)."""
    qz, qw = math.sin(theta / 2.0), math.cos(theta / 2.0)
    if x and y and qz and qw:
        return _TURNED(position << 3 | 2, 18, 0x09, x, 0x11, y, rotation << 3 | 2, 18, 0x19, qz, 0x21, qw)
    return message_field(position, vector3(x, y, 0.0)) + message_field(rotation, quaternion(0.0, 0.0, qz, qw))


def planar_pose(x: float, y: float, theta: float, z: float = 0.0) -> bytes:
    """The body of the ``foxglove.Pose`` at (x, y, z) turned by ``theta`` about z (see :func:`turned`)."""
    if not z:
        return turned(1, 2, x, y, theta)
    return pose(vector3(x, y, z), quaternion(0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0)))


def transform_fields(parent: str, child: str, x: float, y: float, theta: float) -> bytes:
    """The fields of a ``foxglove.FrameTransform`` after its timestamp: from ``parent`` to ``child``, the
    translation (x, y, 0) and the rotation by ``theta`` about z."""
    return string_field(2, parent) + string_field(3, child) + turned(4, 5, x, y, theta)


def packed_doubles(number: int, raw: bytes) -> bytes:
    """A packed ``repeated double`` field from its values as little-endian float64 bytes; none is left out."""
    return message_field(number, raw) if raw else b""


# ------------------------------------------------------------------------------------------ many at once
#: A field of N messages: its bytes (N, w) and which of them each message holds (None: all of them). A
#: message's bytes are its parts' held bytes, row by row: a varint is as many bytes as the block's largest
#: needs, of which each message holds its own number, a scalar that is zero holds none, a sub-message absent
#: from a message holds none.
Part = tuple[np.ndarray, np.ndarray | None]


def const(n: int, data: bytes) -> Part:
    """The same bytes in each of ``n`` messages."""
    return np.broadcast_to(np.frombuffer(data, dtype=np.uint8), (n, len(data))), None


def _held(part: Part) -> np.ndarray:
    """How many bytes of the part each message holds."""
    data, mask = part
    return np.full(data.shape[0], data.shape[1], dtype=np.int64) if mask is None else mask.sum(axis=1)


def uvarints(v: np.ndarray) -> Part:
    """Non-negative integers (int64) as varints, one a message (as many columns as the largest needs)."""
    v = np.asarray(v, dtype=np.int64)
    if v.size and int(v.min()) < 0:
        raise ValueError("varint of a negative number")
    top = int(v.max()) if v.size else 0
    if top < 128:
        return v.astype(np.uint8).reshape(-1, 1), None
    u = v.astype(np.uint64)
    shifts = np.arange(0, 7 * ((top.bit_length() + 6) // 7), 7, dtype=np.uint64)
    groups = (u[:, None] >> shifts) & np.uint64(0x7F)
    more = (u[:, None] >> (shifts + np.uint64(7))) != 0
    data = (groups | (more.astype(np.uint64) << np.uint64(7))).astype(np.uint8)
    held = np.ones_like(more)
    held[:, 1:] = more[:, :-1]
    return data, _or_none(held)


def _or_none(mask: np.ndarray) -> np.ndarray | None:
    """None for a mask that holds every byte (the common case: the parts join without a mask)."""
    return None if mask.all() else mask


def varint_fields(number: int, v: np.ndarray) -> Part:
    """An integer field (a varint) of each message; zero is left out."""
    data, held = joined([const(len(v), varint(number << 3)), uvarints(v)])
    keep = (np.asarray(v) != 0)[:, None]
    return data, _or_none(np.broadcast_to(keep, data.shape) if held is None else held & keep)


def double_fields(number: int, x: np.ndarray) -> Part:
    """A double field of each message; zero (and ``-0.0``) is left out, NaN is written."""
    x = np.ascontiguousarray(x, dtype="<f8")
    data = np.empty((x.size, 9), dtype=np.uint8)
    data[:, 0] = number << 3 | 1
    data[:, 1:] = x.reshape(-1, 1).view(np.uint8)
    return data, _or_none(np.broadcast_to((x != 0)[:, None], data.shape))


def timestamps(number: int, t_ns: np.ndarray) -> Part:
    """A ``google.protobuf.Timestamp`` field of each message (``t_ns`` nanoseconds, seconds < 2**32)."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    sec, nsec = np.divmod(t_ns, 1_000_000_000)
    if sec.size and int(sec.max()) > MAX_SECONDS:
        raise ValueError(f"a Foxglove timestamp holds at most {MAX_SECONDS} s")
    return message_fields(number, [varint_fields(1, sec), varint_fields(2, nsec)])


def message_fields(number: int, parts: list[Part], present: np.ndarray | None = None) -> Part:
    """A sub-message field of each message, made of ``parts`` (written when set, an empty one too); with
    ``present`` (a mask over the messages), only in those messages (a repeated field's element)."""
    n = parts[0][0].shape[0]
    length = np.zeros(n, dtype=np.int64)
    for p in parts:
        length += _held(p)
    head = [const(n, varint(number << 3 | 2)), uvarints(length), *parts]
    data, mask = joined(head)
    if present is not None and not np.all(present):
        keep = np.asarray(present, dtype=bool)[:, None]
        mask = np.broadcast_to(keep, data.shape) if mask is None else mask & keep
    return data, mask


def turned_fields(position: int, rotation: int, x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> Part:
    """:func:`turned` for each message: the sines and cosines computed by ``math.sin`` and ``math.cos``."""
    half = (np.asarray(theta, dtype=float) / 2.0).tolist()
    qz = np.fromiter(map(math.sin, half), dtype=float, count=len(half))
    qw = np.fromiter(map(math.cos, half), dtype=float, count=len(half))
    return joined(
        [
            message_fields(position, [double_fields(1, x), double_fields(2, y)]),
            message_fields(rotation, [double_fields(3, qz), double_fields(4, qw)]),
        ]
    )


def joined(parts: list[Part]) -> Part:
    """The parts one after the other in each message."""
    data = np.concatenate([p[0] for p in parts], axis=1)
    if all(p[1] is None for p in parts):
        return data, None
    mask = np.concatenate([np.ones(p[0].shape, dtype=bool) if p[1] is None else p[1] for p in parts], axis=1)
    return data, mask


def messages(parts: list[Part]) -> list[bytes]:
    """Each message's bytes: its held bytes of the parts, in order."""
    n = parts[0][0].shape[0]
    # the parts after the last one with a mask, held whole (a scan's ranges): joined to each message's head
    # rather than taken byte by byte through the mask
    cut = max((i + 1 for i, p in enumerate(parts) if p[1] is not None), default=0)
    tail = sum(p[0].shape[1] for p in parts[cut:])
    if cut and tail >= _WHOLE_TAIL:
        return [a + b for a, b in zip(messages(parts[:cut]), messages(parts[cut:]))]
    data, mask = joined(parts)
    if mask is None:
        blob, width = np.ascontiguousarray(data).tobytes(), data.shape[1]
        return [blob[i : i + width] for i in range(0, len(blob), width)] if width else [b""] * n
    blob = data[mask].tobytes()
    ends = np.cumsum(mask.sum(axis=1)).tolist()
    return [blob[a:b] for a, b in zip([0, *ends[:-1]], ends)]


#: bytes of whole parts at the end of each message above which they are joined to the head (see messages)
_WHOLE_TAIL = 256
