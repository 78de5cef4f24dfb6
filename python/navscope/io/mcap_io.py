"""The reference container (docs/architecture.md 3.2.2): one MCAP file of ROS 2 messages (CDR) with standard schemas.

Topics: ``/scan`` sensor_msgs/msg/LaserScan, ``/odom`` nav_msgs/msg/Odometry, ``/wheels``
sensor_msgs/msg/JointState, ``/imu`` sensor_msgs/msg/Imu, ``/ins`` and ``/ground_truth`` nav_msgs/msg/Odometry.
The file also carries a metadata record ``navscope`` (format version, software version, world name, seed,
models and the whole ``Dataset.meta`` as JSON, how the streams map to topics), a metadata record
``navscope.events`` (the event count and the event log as JSON) and attachments ``world.yaml`` (the world's
source text), ``events.json`` (the event log) and, only where a pose stream has columns that the standard
messages cannot carry, ``extra.npz``.

Log times are the header stamps in ns, made strictly increasing within each stream (a stamp that steps back
or repeats gets the previous log time + 1 ns), so players, rosbags and Foxglove, which order messages by log
time, see the acquisition order; the header stamps keep the true times. Every message's sequence number is its
index in its stream + 1 (files of navscope 0.1 before the Foxglove SDK wrote them counted from 0; both read
the same).

Precision: the round trip Dataset -> MCAP -> Dataset is exact except where the message types are narrower than
the in-memory arrays: stamps are rounded to the nanosecond (ROS time), ranges and intensities to float32 (the
LaserScan type; 0.5 ulp is 4 micrometres at 80 m). The scan geometry (angle_min, angle_increment, range
limits) is kept in float64 in the ``navscope`` metadata. Writing what was read gives the same message bytes
(Odometry quaternions to the last bit).

Reading walks the file's records directly and decodes each stream's messages as numpy structured arrays
(see ``navscope.io._cdr``), which is much faster than decoding message by message.
"""

from __future__ import annotations

import errno
import io
import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from navscope import __version__
from navscope.base import jsonsafe
from navscope.base.atomic import atomic_path
from navscope.base.sdklog import sdk_write_errors
from navscope.dataset import Dataset, Event, Imu, PoseStream, Scans, Wheels
from navscope.errors import InputError
from navscope.io import _cdr
from navscope.io._common import (
    add_quirk_warnings,
    check_streams,
    join_ns,
    quat_to_rpy,
    receive_times_ns,
    rpy_to_quat,
    split_ns,
    stored_meta,
    to_json,
)

__all__ = [
    "write_mcap",
    "read_mcap",
    "contents_to_dataset",
    "encode_stream",
    "MCAP_MAGIC",
    "DEFAULT_TOPICS",
    "FORMAT_VERSION",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
FORMAT_VERSION = "1"
DEFAULT_TOPICS = {
    "scans": "/scan",
    "odom": "/odom",
    "wheels": "/wheels",
    "imu": "/imu",
    "ins": "/ins",
    "ground_truth": "/ground_truth",
}
STREAM_TYPES = {
    "scans": "sensor_msgs/msg/LaserScan",
    "odom": "nav_msgs/msg/Odometry",
    "wheels": "sensor_msgs/msg/JointState",
    "imu": "sensor_msgs/msg/Imu",
    "ins": "nav_msgs/msg/Odometry",
    "ground_truth": "nav_msgs/msg/Odometry",
}
# pose-stream extra columns that nav_msgs/Odometry carries
POSE_EXTRAS = ("z", "roll", "pitch", "vx", "vy", "vz", "wx", "wy", "wz")
_TWIST = {
    "vx": ("linear", 0),
    "vy": ("linear", 1),
    "vz": ("linear", 2),
    "wx": ("angular", 0),
    "wy": ("angular", 1),
    "wz": ("angular", 2),
}
_CHILD_FRAME = "base_link"


# ------------------------------------------------------------------------------------------------ encoding
def _stamp_fields(t: np.ndarray) -> dict[str, Any]:
    sec, ns = split_ns(t)
    return {"sec": sec, "nanosec": ns}


def _encode_scans(s: Scans) -> np.ndarray:
    n = len(s)
    frame = s.frame_id.encode()
    nb = s.n_beams
    ni = 0 if s.intensities is None else int(np.asarray(s.intensities).shape[1])
    lay = _cdr.layout_for_sizes("sensor_msgs/msg/LaserScan", frame_id=len(frame), ranges=nb, intensities=ni)
    dt = np.diff(s.t)
    pos = dt[np.isfinite(dt) & (dt > 0)]
    scan_time = float(np.median(pos)) if pos.size else 0.0
    vals: dict[str, Any] = {
        **_stamp_fields(s.t),
        "angle_min": s.angle_min,
        "angle_max": s.angle_min + s.angle_increment * (nb - 1),
        "angle_increment": s.angle_increment,
        "time_increment": float(s.time_increment),
        "scan_time": scan_time,
        "range_min": s.range_min,
        "range_max": s.range_max,
    }
    if frame:
        vals["frame_id"] = frame
    if nb:
        vals["ranges"] = s.ranges.astype(np.float32)
    if ni:
        vals["intensities"] = np.asarray(s.intensities, dtype=np.float32)
    return _cdr.encode(lay, n, vals)


def _encode_poses(p: PoseStream) -> np.ndarray:
    n = len(p)
    frame = p.frame_id.encode()
    child = _CHILD_FRAME.encode()
    lay = _cdr.layout_for_sizes("nav_msgs/msg/Odometry", frame_id=len(frame), child_frame_id=len(child))
    ex = p.extra
    zero = np.zeros(n)
    roll = np.asarray(ex.get("roll", zero), dtype=float)
    pitch = np.asarray(ex.get("pitch", zero), dtype=float)
    if "roll" in ex or "pitch" in ex:
        quat = rpy_to_quat(roll, pitch, p.poses[:, 2])
    else:
        h = 0.5 * p.poses[:, 2]
        quat = np.column_stack([zero, zero, np.sin(h), np.cos(h)])
    position = np.column_stack([p.poses[:, 0], p.poses[:, 1], np.asarray(ex.get("z", zero), dtype=float)])
    linear = np.column_stack([np.asarray(ex.get(k, zero), dtype=float) for k in ("vx", "vy", "vz")])
    angular = np.column_stack([np.asarray(ex.get(k, zero), dtype=float) for k in ("wx", "wy", "wz")])
    vals: dict[str, Any] = {
        **_stamp_fields(p.t),
        "position": position,
        "orientation": quat,
        "linear": linear,
        "angular": angular,
    }
    if frame:
        vals["frame_id"] = frame
    vals["child_frame_id"] = child
    return _cdr.encode(lay, n, vals)


def _encode_imu(m: Imu) -> np.ndarray:
    n = len(m)
    frame = b"imu"
    lay = _cdr.layout_for_sizes("sensor_msgs/msg/Imu", frame_id=len(frame))
    ocov = np.zeros((n, 9))
    ocov[:, 0] = -1.0  # REP 145 / sensor_msgs: no orientation estimate
    quat = np.zeros((n, 4))
    quat[:, 3] = 1.0
    return _cdr.encode(
        lay,
        n,
        {
            **_stamp_fields(m.t),
            "frame_id": frame,
            "orientation": quat,
            "orientation_covariance": ocov,
            "angular_velocity": m.gyro,
            "linear_acceleration": m.accel,
        },
    )


def _encode_wheels(w: Wheels) -> np.ndarray:
    n = len(w)
    names = [str(x).encode() for x in w.names]
    nj = w.position.shape[1]
    if len(names) != nj:
        raise InputError(f"wheels: {len(names)} joint names for {nj} position columns")
    vel = None if w.velocity is None else np.asarray(w.velocity, dtype=float).reshape(n, nj)
    frame = b"base_link"
    lay = _cdr.layout_for_sizes(
        "sensor_msgs/msg/JointState",
        frame_id=len(frame),
        name=[len(x) for x in names],
        position=nj,
        velocity=0 if vel is None else nj,
        effort=0,
    )
    vals: dict[str, Any] = {**_stamp_fields(w.t), "frame_id": frame}
    for i, nm in enumerate(names):
        if nm:
            vals[f"name__{i}"] = nm
    if nj:
        vals["position"] = w.position
        if vel is not None:
            vals["velocity"] = vel
    return _cdr.encode(lay, n, vals)


def encode_stream(name: str, stream: Any) -> np.ndarray:
    """One stream as a structured array of CDR messages (one row per sample)."""
    bad = ~np.isfinite(stream.t)
    if bad.any():
        raise InputError(
            f"{int(bad.sum())} non-finite stamps (the first at sample {int(np.argmax(bad))}) cannot be written"
        )
    if name == "scans":
        return _encode_scans(stream)
    if name == "imu":
        return _encode_imu(stream)
    if name == "wheels":
        return _encode_wheels(stream)
    return _encode_poses(stream)


def _first_stamp_ns(ds: Dataset) -> int:
    """The earliest stamp of any stream, in nanoseconds (0 for a dataset without samples)."""
    firsts = [float(np.min(st.t)) for st in ds.streams().values() if len(st.t)]
    return max(0, int(round(min(firsts) * 1e9))) if firsts else 0


def write_mcap(
    ds: Dataset,
    path: str | Path,
    topics: dict[str, str] | None = None,
    compression: str = "zstd",
    chunk_size: int = 4 * 1024 * 1024,
) -> Path:
    """Write ``ds`` as an MCAP file of ROS 2 messages (see the module documentation); ``chunk_size`` bytes of
    records per chunk (each chunk carries the CRC of its records); ``compression`` zstd, lz4 or none.

    The Foxglove SDK's MCAP writer (Rust) writes the file: about 2 us a message where the ``mcap`` package's
    writer took 11 (an hour-long simulated drive has 774 000 messages); its chunks are compressed on one
    thread of its own while the next chunk fills. Written under a temporary name, renamed when complete; a
    write that fails (a full disk) raises ``OSError`` naming ``path`` and leaves no file."""
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    path = Path(path)
    if compression not in _COMPRESSION:
        raise ValueError(f"compression must be one of {', '.join(_COMPRESSION)}, got {compression!r}")
    names = {**DEFAULT_TOPICS, **(topics or {})}
    encoded, stream_info, extra_arrays = _encode_streams(ds, path, names)
    options = MCAPWriteOptions(
        compression=_COMPRESSION[compression](),
        profile="ros2",
        chunk_size=int(chunk_size),
        compression_threads=_COMPRESSION_THREADS,
    )
    ctx = foxglove.Context()
    failed: list[str] = []
    with atomic_path(path) as tmp, open(tmp, "wb") as raw:
        fh = _KeptErrors(raw)
        try:
            with (
                sdk_write_errors(failed),
                foxglove.open_mcap(fh, context=ctx, writer_options=options) as w,
            ):
                _write_messages(ctx, encoded, names, failed)
                _write_records(w, ds, stream_info, extra_arrays)
        except RuntimeError as exc:  # the SDK's writer on closing: a write that failed
            failed.append(str(exc))
        if fh.error is not None:  # what the system said, e.g. a full disk (the SDK reports only that it failed)
            raise fh.error
        if failed:
            raise OSError(errno.EIO, f"cannot write the MCAP file: {failed[0]}")
    return path


def _zstd() -> Any:
    from foxglove.mcap import MCAPCompression

    return MCAPCompression.Zstd


def _lz4() -> Any:
    from foxglove.mcap import MCAPCompression

    return MCAPCompression.Lz4


#: compression name -> the SDK's setting (None: chunks stored as they are)
_COMPRESSION: dict[str, Callable[[], Any]] = {"zstd": _zstd, "lz4": _lz4, "none": lambda: None}
#: threads of the SDK's zstd compressor: 1, a worker of its own beside the thread that hands the messages over
#: (0 compresses on that thread; more would compete for the two cores with the simulation's own work)
_COMPRESSION_THREADS = 1


class _KeptErrors:
    """The file the SDK's writer writes to, keeping the first OSError of a write (a full disk: the SDK's own
    report of it, from its compression thread, is only that a write failed)."""

    def __init__(self, raw: Any) -> None:
        self.raw = raw
        self.error: OSError | None = None

    def write(self, data: Any) -> int:
        try:
            return self.raw.write(data)
        except OSError as exc:
            if self.error is None:
                self.error = exc
            raise

    def seek(self, offset: int, whence: int = 0) -> int:
        return self.raw.seek(offset, whence)

    def tell(self) -> int:
        return self.raw.tell()

    def flush(self) -> None:
        try:
            self.raw.flush()
        except OSError as exc:
            if self.error is None:
                self.error = exc
            raise


#: a stream's messages: their CDR bytes end to end, the size of one, their log times (ns)
_Encoded = dict[str, tuple[bytes, int, np.ndarray]]


def _encode_streams(
    ds: Dataset, path: Path, names: dict[str, str]
) -> tuple[_Encoded, dict[str, Any], dict[str, np.ndarray]]:
    """Every stream of ``ds`` encoded, with what the navscope metadata record says of it, and the pose
    streams' extra arrays that have no message field (an attachment)."""
    encoded: _Encoded = {}
    stream_info: dict[str, Any] = {}
    extra_arrays: dict[str, np.ndarray] = {}
    for sname, stream in ds.streams().items():
        try:
            arr = encode_stream(sname, stream)
        except ValueError as exc:  # InputError included: name the file being written
            raise InputError(f"{path}: cannot write stream {sname}: {exc}") from None
        encoded[sname] = (arr.tobytes(), arr.dtype.itemsize, receive_times_ns(stream.t))
        info: dict[str, Any] = {"topic": names[sname], "type": STREAM_TYPES[sname], "count": len(stream)}
        if sname == "scans":
            info.update(
                angle_min=float(stream.angle_min),
                angle_increment=float(stream.angle_increment),
                range_min=float(stream.range_min),
                range_max=float(stream.range_max),
                frame_id=stream.frame_id,
            )
        elif isinstance(stream, PoseStream):
            info["extra"] = sorted(stream.extra)
            for k, v in stream.extra.items():
                if k not in POSE_EXTRAS:
                    extra_arrays[f"{sname}/{k}"] = np.asarray(v)
        stream_info[sname] = info
    return encoded, stream_info, extra_arrays


def _write_messages(ctx: Any, encoded: _Encoded, names: dict[str, str], failed: list[str]) -> None:
    """The streams' schemas, channels and messages, interleaved by time for players, each stream keeping its
    own (acquisition) order; every message's sequence number is its index in its stream + 1 (the SDK's count
    of the channel's messages). Stops at the first write the writer reported failed."""
    from foxglove import Channel, Schema

    order_names = list(encoded)
    chans = []
    for sname in order_names:
        mt = STREAM_TYPES[sname]
        schema = Schema(name=mt, encoding="ros2msg", data=_cdr.MSGDEFS[mt].encode())
        chans.append(Channel(names[sname], message_encoding="cdr", schema=schema, context=ctx))
    if not order_names:
        return
    lts = [encoded[s][2] for s in order_names]
    key = np.concatenate(lts)
    sid = np.concatenate([np.full(lt.shape[0], i) for i, lt in enumerate(lts)])
    idx = np.concatenate([np.arange(lt.shape[0]) for lt in lts])
    order = np.lexsort((idx, sid, key))
    bufs = [encoded[s][0] for s in order_names]
    sizes = [encoded[s][1] for s in order_names]
    # the channels' own loggers (``Channel.log`` checks each message's type first: a third of the time here)
    logs = [c.base.log for c in chans]
    for i, k, t_ns in zip(sid[order].tolist(), idx[order].tolist(), key[order].tolist()):
        size = sizes[i]
        logs[i](bufs[i][k * size : (k + 1) * size], t_ns, None)
        if failed:
            return
    for c in chans:
        c.close()


def _write_records(w: Any, ds: Dataset, stream_info: dict[str, Any], extra_arrays: dict[str, np.ndarray]) -> None:
    """The navscope metadata records (format, models, streams, meta; the events) and the attachments (the
    world's YAML, the events, the extra arrays)."""
    meta = stored_meta(ds.meta)
    world = meta.pop("world", None)
    if world is not None and not isinstance(world, str):
        meta["world"] = world  # a structured world goes to JSON with the rest
        world = None
    events_json = to_json([e.to_dict() for e in ds.events])
    # attachments are stamped with the data's own first time, not the wall clock, so that the same dataset
    # content always gives the same bytes (a simulated world and seed reproduce the file exactly)
    now = _first_stamp_ns(ds)
    models = meta.get("models")
    record = {
        "format": "navscope-dataset",
        "format_version": FORMAT_VERSION,
        "navscope_version": str(__version__),
        "world_name": str(meta.get("world_name", "")),
        "seed": str(meta.get("seed", "")),
        "models": to_json(models if models is not None else {}),
        "streams": to_json(stream_info),
        "meta": to_json(meta),
    }
    w.write_metadata("navscope", record)
    w.write_metadata("navscope.events", {"count": str(len(ds.events)), "events": events_json})
    if world is not None:
        w.attach(log_time=now, create_time=0, name="world.yaml", media_type="application/yaml", data=world.encode())
    w.attach(log_time=now, create_time=0, name="events.json", media_type="application/json", data=events_json.encode())
    if extra_arrays:
        bio = io.BytesIO()
        # mypy matches ** against savez's allow_pickle: bool; the keys are 'stream/field', never a savez option
        np.savez(bio, **extra_arrays)  # type: ignore[arg-type]
        w.attach(log_time=now, create_time=0, name="extra.npz", media_type="application/x-npz", data=bio.getvalue())


# ------------------------------------------------------------------------------------------------ reading
class _Buf:
    """Bounds-checked reads from one buffer; errors name the file and the byte offset."""

    def __init__(self, data: bytes | memoryview, path: Path, what: str):
        self.d = data
        self.path = path
        self.what = what

    def fail(self, pos: int, msg: str) -> InputError:
        return InputError(f"{self.path}: {self.what} at byte {pos}: {msg}")

    def string(self, pos: int) -> tuple[str, int]:
        if pos + 4 > len(self.d):
            raise self.fail(pos, "truncated string length")
        (n,) = struct.unpack_from("<I", self.d, pos)
        if pos + 4 + n > len(self.d):
            raise self.fail(pos, f"string of {n} bytes runs past the end of the record")
        return bytes(self.d[pos + 4 : pos + 4 + n]).decode("utf-8", "replace"), pos + 4 + n

    def strmap(self, pos: int) -> tuple[dict[str, str], int]:
        if pos + 4 > len(self.d):
            raise self.fail(pos, "truncated map length")
        (n,) = struct.unpack_from("<I", self.d, pos)
        end = pos + 4 + n
        if end > len(self.d):
            raise self.fail(pos, "map runs past the end of the record")
        out = {}
        p = pos + 4
        while p < end:
            k, p = self.string(p)
            v, p = self.string(p)
            out[k] = v
        return out, end


def _decompress(comp: str, data: memoryview, size: int, path: Path, pos: int) -> bytes | memoryview:
    if comp == "":
        return data
    try:
        if comp == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
        if comp == "lz4":
            import lz4.frame

            return lz4.frame.decompress(bytes(data))
    except Exception as exc:  # corrupt chunk
        raise InputError(f"{path}: chunk at byte {pos}: cannot decompress ({comp}): {exc}") from None
    raise InputError(f"{path}: chunk at byte {pos}: unsupported compression {comp!r}")


class _McapContents:
    """What a file or bag holds: schemas, channels, message locations (in file order), metadata, attachments.

    Message locations are (buffer index, start, length, sequence, log time) rows, kept per channel as a list of
    int64 blocks; single rows from record walks are buffered and turned into a block when a chunk ends.
    """

    def __init__(self) -> None:
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, tuple[int, str, str]] = {}
        self.buffers: list[np.ndarray] = []
        self.msgs: dict[int, list[np.ndarray]] = {}
        self._pending: dict[int, list[tuple[int, int, int, int, int]]] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, tuple[str, bytes]] = {}
        self.warnings: list[str] = []
        self.header = False  # an MCAP Header record was read
        self.complete = False  # the data section ended as it should (DataEnd or Footer)
        self.data_crc: tuple[int, int] | None = None  # DataEnd's data section CRC, and the record's offset
        self.damaged_chunks = 0  # chunks whose CRC failed (skipped when lenient)

    def add(self, cid: int, row: tuple[int, int, int, int, int]) -> None:
        lst = self._pending.get(cid)
        if lst is None:
            lst = self._pending[cid] = []
        lst.append(row)

    def flush(self) -> None:
        for cid, rows in self._pending.items():
            if rows:
                self.msgs.setdefault(cid, []).append(np.asarray(rows, dtype=np.int64).reshape(-1, 5))
        self._pending = {}

    def add_block(self, cid: int, block: np.ndarray) -> None:
        self.flush()
        self.msgs.setdefault(cid, []).append(block)

    def rows(self, cid: int) -> np.ndarray:
        self.flush()
        parts = self.msgs.get(cid)
        if not parts:
            return np.zeros((0, 5), dtype=np.int64)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def count(self, cid: int) -> int:
        self.flush()
        return int(sum(p.shape[0] for p in self.msgs.get(cid, ())))

    def clear_messages(self) -> None:
        self.msgs.clear()
        self._pending = {}
        self.buffers.clear()


def _u(buf: np.ndarray, offs: np.ndarray, width: int, dtype: str) -> np.ndarray:
    """Little-endian integers of ``width`` bytes at byte offsets ``offs`` of ``buf`` (vectorised)."""
    return np.ascontiguousarray(buf[offs[:, None] + np.arange(width)]).view(dtype).reshape(-1).astype(np.int64)


def _chunk_by_index(
    raw: bytes | memoryview,
    buf_index: int,
    index: list[tuple[int, np.ndarray]],
    out: _McapContents,
    path: Path,
    lenient: bool,
    base: int,
) -> bool:
    """Locate a chunk's messages from its MessageIndex records, without a Python loop over messages.

    The records between messages (schemas, channels) are walked as usual. Returns False (nothing added) when the
    index does not describe the chunk exactly, so that the caller walks the chunk instead.
    """
    buf = out.buffers[buf_index]
    n = buf.shape[0]
    chans = np.concatenate([np.full(len(o), ch, dtype=np.int64) for ch, o in index])
    offs = np.concatenate([o for _, o in index]).astype(np.int64)
    if offs.size == 0 or offs.min() < 0 or offs.max() + 31 > n:
        return False
    order = np.argsort(offs, kind="stable")
    offs, chans = offs[order], chans[order]
    if not (buf[offs] == 0x05).all():
        return False
    lens = _u(buf, offs + 1, 8, "<u8")
    ends = offs + 9 + lens
    if (lens < 22).any() or ends.max() > n or (offs[1:] < ends[:-1]).any():
        return False
    if not (_u(buf, offs + 9, 2, "<u2") == chans).all():
        return False
    seq = _u(buf, offs + 11, 4, "<u4")
    lt = _u(buf, offs + 15, 8, "<u8")
    # the other records (schemas, channels) sit in the gaps between messages
    gap_starts = np.concatenate([[0], ends])
    gap_ends = np.concatenate([offs, [n]])
    for a, b in zip(gap_starts[gap_ends > gap_starts].tolist(), gap_ends[gap_ends > gap_starts].tolist()):
        _walk(memoryview(raw)[a:b], base + a, out, path, buf_index, lenient, top=False)
        if any(out._pending.values()):  # a message the index did not list: the index is not exact
            out._pending = {}
            return False
    rows = np.column_stack([np.full(offs.shape[0], buf_index, dtype=np.int64), offs + 31, lens - 22, seq, lt])
    for ch in np.unique(chans).tolist():
        out.add_block(int(ch), rows[chans == ch])
    return True


def _walk(
    data: bytes | memoryview, base: int, out: _McapContents, path: Path, buf_index: int | None, lenient: bool, top: bool
) -> None:
    """Walk the records of ``data`` (the file after its magic, or a chunk's records)."""
    b = _Buf(data, path, "record" if top else "chunk record")
    pos = 0
    end = len(data)
    unpack = struct.unpack_from
    add = out.add
    pending_chunk: tuple[bytes | memoryview, int, int] | None = None  # (records, buffer index, byte offset)
    index: list[tuple[int, np.ndarray]] = []

    def finish_chunk() -> None:
        nonlocal pending_chunk, index
        if pending_chunk is None:
            return
        raw, bi, at = pending_chunk
        pending_chunk = None
        idx, index = index, []
        if idx and _chunk_by_index(raw, bi, idx, out, path, lenient, at):
            return
        _walk(raw, at, out, path, bi, lenient, top=False)
        out.flush()

    while pos < end:
        if pos + 9 > end:
            finish_chunk()
            msg = f"{path}: truncated record header at byte {base + pos}"
            if lenient:
                out.warnings.append(msg + " (rest of the file skipped)")
                return
            raise InputError(msg)
        op, length = unpack("<BQ", data, pos)
        body = pos + 9
        nxt = body + length
        if nxt > end:
            finish_chunk()
            msg = f"{path}: record (opcode 0x{op:02x}) at byte {base + pos} claims {length} bytes but the {'file' if top else 'chunk'} ends first (truncated file?)"
            if lenient:
                out.warnings.append(msg + "; rest skipped")
                return
            raise InputError(msg)
        if op == 0x07 and top:  # MessageIndex of the chunk just read
            if pending_chunk is not None and length >= 6:
                ch, rl = unpack("<HI", data, body)
                if 6 + rl <= length and rl % 16 == 0:
                    ent = np.frombuffer(data, dtype="<u8", count=rl // 8, offset=body + 6).reshape(-1, 2)
                    index.append((ch, ent[:, 1]))
            pos = nxt
            continue
        if top:
            finish_chunk()
        if op == 0x05:  # Message
            if length < 22:
                raise InputError(
                    f"{path}: message record at byte {base + pos} is {length} bytes, shorter than its fields"
                )
            ch, seq, lt = unpack("<HIQ", data, body)
            if buf_index is None:
                # an unchunked message: keep its bytes in a buffer of its own
                out.buffers.append(np.frombuffer(bytes(data[body + 22 : nxt]), dtype=np.uint8))
                add(ch, (len(out.buffers) - 1, 0, length - 22, seq, lt))
            else:
                add(ch, (buf_index, body + 22, length - 22, seq, lt))
        elif op == 0x06 and top:  # Chunk: read now, its messages located once its MessageIndex records are seen
            raw = _chunk_records(data, body, nxt, base + pos, b, out, path, lenient)
            if raw is not None:
                out.buffers.append(np.frombuffer(raw, dtype=np.uint8))
                pending_chunk = (raw, len(out.buffers) - 1, 0)
        elif op in (0x03, 0x04) or (op == 0x0C and top):  # Schema, Channel, Metadata
            _definition(op, data, body, b, out)
        elif op == 0x09 and top:  # Attachment
            _attachment(data, body, nxt, base + pos, b, out, path, lenient)
        elif op in (0x0F, 0x02) and top:  # DataEnd (the summary section repeats what we have) or Footer
            if op == 0x0F and length >= 4:
                (dcrc,) = unpack("<I", data, body)
                out.data_crc = (dcrc, base + pos)
            out.complete = True
            return
        elif op == 0x01 and top:  # Header
            out.header = True
        pos = nxt
    if top:
        finish_chunk()
    out.flush() if top else None


def _chunk_records(
    data: bytes | memoryview,
    body: int,
    nxt: int,
    at: int,
    b: _Buf,
    out: _McapContents,
    path: Path,
    lenient: bool,
) -> bytes | memoryview | None:
    """A Chunk record's decompressed records, checked against its CRC; None when it is damaged and
    ``lenient`` skips it (a warning says so)."""
    length = nxt - body
    if length < 32:
        raise InputError(f"{path}: chunk at byte {at} is too short")
    _, _, usize, ucrc = struct.unpack_from("<QQQI", data, body)
    comp, p = b.string(body + 28)
    (rlen,) = struct.unpack_from("<Q", data, p)
    p += 8
    if p + rlen > nxt:
        raise InputError(f"{path}: chunk at byte {at}: records run past the chunk")
    raw = _decompress(comp, memoryview(data)[p : p + rlen], usize, path, at)
    if ucrc and zlib.crc32(raw) != ucrc:  # 0: the writer computed none
        msg = (
            f"{path}: chunk at byte {at} is damaged (its records' CRC is 0x{zlib.crc32(raw):08x}, "
            f"the chunk says 0x{ucrc:08x})"
        )
        if not lenient:
            raise InputError(msg + "; --lenient skips the damaged chunk and reads the rest")
        out.warnings.append(msg + "; its messages were skipped")
        out.damaged_chunks += 1
        return None
    return raw


def _definition(op: int, data: bytes | memoryview, body: int, b: _Buf, out: _McapContents) -> None:
    """A Schema (0x03), Channel (0x04) or Metadata (0x0C) record into ``out``."""
    if op == 0x03:
        (sid,) = struct.unpack_from("<H", data, body)
        name, p = b.string(body + 2)
        enc, p = b.string(p)
        (n,) = struct.unpack_from("<I", data, p)
        out.schemas[sid] = (name, enc, bytes(data[p + 4 : p + 4 + n]))
    elif op == 0x04:
        cid, sid = struct.unpack_from("<HH", data, body)
        topic, p = b.string(body + 4)
        enc, p = b.string(p)
        out.channels[cid] = (sid, topic, enc)
    else:
        name, p = b.string(body)
        m, _ = b.strmap(p)
        out.metadata[name] = m


def _attachment(
    data: bytes | memoryview,
    body: int,
    nxt: int,
    at: int,
    b: _Buf,
    out: _McapContents,
    path: Path,
    lenient: bool,
) -> None:
    """An Attachment record into ``out``, checked against its CRC (a damaged one skipped when ``lenient``)."""
    p = body + 16
    name, p = b.string(p)
    media, p = b.string(p)
    (n,) = struct.unpack_from("<Q", data, p)
    if p + 8 + n + 4 <= nxt:
        (acrc,) = struct.unpack_from("<I", data, p + 8 + n)
        if acrc and zlib.crc32(data[body : p + 8 + n]) != acrc:
            msg = f"{path}: attachment {name!r} at byte {at} is damaged (CRC mismatch)"
            if not lenient:
                raise InputError(msg + "; --lenient skips it and reads the rest")
            out.warnings.append(msg + "; skipped")
            return
    out.attachments[name] = (media, bytes(data[p + 8 : p + 8 + n]))


def _norm_type(name: str) -> str:
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def _choose_channels(c: _McapContents, topics: Any, nav: dict[str, Any] | None, path: Path) -> dict[str, int]:
    by_topic = {}
    for cid, (sid, topic, enc) in c.channels.items():
        sname = _norm_type(c.schemas.get(sid, ("", "", b""))[0])
        by_topic[topic] = (cid, sname, enc)
    chosen: dict[str, int] = {}
    want = dict(topics) if isinstance(topics, dict) else {}
    if topics is not None and not isinstance(topics, dict):
        # a list of topic names: each goes to the stream of its type (Odometry by name)
        for tp in topics:
            if tp not in by_topic:
                raise InputError(f"{path}: no topic {tp!r} (topics: {', '.join(sorted(by_topic)) or 'none'})")
            mt = by_topic[tp][1]
            for s, st in STREAM_TYPES.items():
                if st == mt and s not in want and (st != "nav_msgs/msg/Odometry" or s == _odom_role(tp)):
                    want[s] = tp
                    break
    for s, tp in want.items():
        if s not in STREAM_TYPES:
            raise InputError(f"{path}: unknown stream {s!r} in topics (streams: {', '.join(STREAM_TYPES)})")
        if tp not in by_topic:
            raise InputError(
                f"{path}: no topic {tp!r} for stream {s} (topics: {', '.join(sorted(by_topic)) or 'none'})"
            )
        if by_topic[tp][1] != STREAM_TYPES[s]:
            raise InputError(f"{path}: topic {tp!r} is {by_topic[tp][1]}, not {STREAM_TYPES[s]} as stream {s} needs")
        chosen[s] = by_topic[tp][0]
    if topics is not None:
        return chosen
    if nav:
        for s, info in nav.items():
            tp = info.get("topic")
            if s in STREAM_TYPES and tp in by_topic and by_topic[tp][1] == STREAM_TYPES[s]:
                chosen[s] = by_topic[tp][0]
        return chosen
    counts = {cid: c.count(cid) for cid in c.channels}
    for s, tp in DEFAULT_TOPICS.items():
        if tp in by_topic and by_topic[tp][1] == STREAM_TYPES[s]:
            chosen[s] = by_topic[tp][0]
    used = set(chosen.values())
    for tp, (cid, mt, _) in sorted(by_topic.items(), key=lambda kv: -counts.get(kv[1][0], 0)):
        if cid in used:
            continue
        for s, st in STREAM_TYPES.items():
            if st != mt or s in chosen:
                continue
            if st == "nav_msgs/msg/Odometry" and s != _odom_role(tp):
                continue
            chosen[s] = cid
            used.add(cid)
            break
    return chosen


def _odom_role(topic: str) -> str:
    t = topic.lower()
    if "truth" in t or t.endswith("/gt") or "groundtruth" in t:
        return "ground_truth"
    if t.endswith("/ins") or "/ins/" in t:
        return "ins"
    return "odom"


def _decode_channel(
    c: _McapContents,
    cid: int,
    msgtype: str,
    path: Path,
    topic: str,
    lenient: bool,
    warnings: list[str],
    by_sequence: bool,
    ros1: bool = False,
):
    a = c.rows(cid)
    n = a.shape[0]
    if n == 0:
        return None, np.zeros(0, dtype=int)
    which, starts, lengths, seq = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    groups = []
    try:
        for idx, arr in _cdr.group_rows(msgtype, c.buffers, starts, lengths, which, ros1=ros1):
            groups.append((idx, arr))
    except _cdr.CdrError as exc:
        if not lenient:
            raise InputError(f"{path}: topic {topic}: {exc}") from None
        # decode message by message, skipping the bad ones
        groups = []
        bad = 0
        for i in range(n):
            buf = c.buffers[int(which[i])][int(starts[i]) : int(starts[i] + lengths[i])]
            try:
                lay = _cdr.layout_from_message(msgtype, buf.data, ros1=ros1)
                groups.append((np.array([i]), np.frombuffer(buf[: lay.itemsize].tobytes(), dtype=lay.dtype)))
            except _cdr.CdrError:
                bad += 1
        warnings.append(f"{path}: topic {topic}: {bad} undecodable messages skipped")
    order = np.arange(n)
    # a navscope file numbers each stream's messages 1..n (0..n-1 before the Foxglove SDK wrote them)
    if by_sequence and n and np.array_equal(np.sort(seq) - np.min(seq), np.arange(n)) and np.min(seq) in (0, 1):
        order = np.argsort(seq, kind="stable")
    return groups, order


def _pose_stream(groups, order, n, frame_default: str, info: dict[str, Any] | None) -> PoseStream:
    t = np.full(n, np.nan)
    pos = np.zeros((n, 3))
    quat = np.zeros((n, 4))
    lin = np.zeros((n, 3))
    ang = np.zeros((n, 3))
    frame = frame_default
    present = np.zeros(n, dtype=bool)
    for idx, arr in groups:
        t[idx] = join_ns(arr["sec"], arr["nanosec"])
        pos[idx] = arr["position"]
        quat[idx] = arr["orientation"]
        lin[idx] = arr["linear"]
        ang[idx] = arr["angular"]
        present[idx] = True
        if "frame_id" in arr.dtype.names:
            frame = arr["frame_id"][0].decode("utf-8", "replace")
        else:
            frame = ""
    keep = order[present[order]]
    roll, pitch, yaw = quat_to_rpy(quat[keep])
    extras_avail = {"z": pos[keep, 2], "roll": roll, "pitch": pitch}
    for k, (field, j) in _TWIST.items():
        extras_avail[k] = (lin if field == "linear" else ang)[keep, j]
    if info is not None and "extra" in info:
        names = [k for k in info["extra"] if k in extras_avail]
    else:
        names = [k for k, v in extras_avail.items() if np.any(v != 0)]
    extra = {k: extras_avail[k].copy() for k in names}
    return PoseStream(t[keep], np.column_stack([pos[keep, 0], pos[keep, 1], yaw]), frame_id=frame, extra=extra)


def read_mcap(
    path: str | Path,
    lenient: bool = False,
    topics: Any = None,
    more_records: Callable[[Path, _McapContents], None] | None = None,
) -> Dataset:
    """Read an MCAP file of ROS 2 messages (ours or any tool's) into a Dataset.

    ``more_records(folder, contents)`` adds records kept outside the file when it lacks navscope's own
    metadata (the storage file of a ROS 2 bag: navscope keeps its metadata in the bag's metadata.yaml, which
    the bag reader knows)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    if not data.startswith(MCAP_MAGIC):
        raise InputError(f"{path}: not an MCAP file (no MCAP magic)")
    c = _McapContents()
    try:
        _walk(memoryview(data)[8:], 8, c, path, None, lenient, top=True)
    except (struct.error, IndexError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        msg = f"{path}: damaged MCAP record ({type(exc).__name__}: {exc})"
        if not lenient:
            raise InputError(msg) from None
        c.warnings.append(msg + "; the rest of the file was not read")
    if c.data_crc is not None and c.data_crc[0] and not c.damaged_chunks:
        crc, at = c.data_crc
        if zlib.crc32(memoryview(data)[:at]) != crc:
            msg = (
                f"{path}: the data section is damaged (its CRC differs from the one in the DataEnd record at "
                f"byte {at}: a record outside the chunks, such as a schema, a channel or a chunk's header, changed)"
            )
            if not lenient:
                raise InputError(msg + "; --lenient reads it as it is")
            c.warnings.append(msg + "; read as it is")
    if not c.header:
        raise InputError(
            f"{path}: corrupt MCAP file: no Header record after the magic "
            f"({len(data)} bytes in all); the file is damaged or cut short, nothing can be read"
        )
    if not c.complete:
        msg = (
            f"{path}: the MCAP file ends without its DataEnd and Footer records (cut short?); "
            f"{sum(c.count(cid) for cid in c.channels)} complete messages before the cut"
        )
        if not lenient:
            raise InputError(msg + "; --lenient reads them")
        c.warnings.append(msg + " were read")
    if "navscope" not in c.metadata and more_records is not None:
        more_records(path.parent, c)
    return contents_to_dataset(c, path, lenient=lenient, topics=topics, fmt="mcap")


def contents_to_dataset(c: _McapContents, path: Path, lenient: bool, topics: Any, fmt: str) -> Dataset:
    """Streams, metadata and events from the schemas, channels, CDR messages and records of a file or bag."""
    with np.errstate(all="ignore"):  # damaged values decode to inf/NaN quietly; they are data, not errors
        return _contents_to_dataset(c, path, lenient, topics, fmt)


def _contents_to_dataset(c: _McapContents, path: Path, lenient: bool, topics: Any, fmt: str) -> Dataset:
    warnings: list[str] = list(c.warnings)
    nav = c.metadata.get("navscope")
    stream_info, meta = _navscope_record(nav, path, lenient, warnings)
    if "world.yaml" in c.attachments:
        meta["world"] = c.attachments["world.yaml"][1].decode("utf-8", "replace")
    events = _event_log(c, path, lenient, warnings)
    extra_npz = _extra_arrays(c, path, lenient, warnings)
    chosen = _choose_channels(c, topics, stream_info if nav is not None else None, path)
    ds = Dataset(meta=meta, events=events)
    for sname, cid in chosen.items():
        _read_stream(ds, c, sname, cid, stream_info.get(sname), extra_npz, path, lenient, warnings, nav is not None)
    if ds.scans is None and not ds.streams():
        raise InputError(
            f"{path}: no LaserScan, Odometry, Imu or JointState topic to read "
            f"(topics: {', '.join(sorted(t for _, t, _ in c.channels.values())) or 'none'})"
        )
    if ds.scans is None and topics is None and nav is None and fmt == "mcap":
        tops = (
            ", ".join(
                f"{t} ({_norm_type(c.schemas.get(sid, ('?', '', b''))[0])})"
                for sid, t, _ in sorted(c.channels.values(), key=lambda v: v[1])
            )
            or "none"
        )
        if not lenient:
            raise InputError(
                f"{path}: no sensor_msgs/msg/LaserScan topic (topics: {tops}); --lenient reads the other streams"
            )
        warnings.append(f"{path}: no LaserScan topic: the dataset has no scans (topics: {tops})")
    ds.meta.setdefault("source", str(path))
    ds.meta["format"] = fmt
    ds.meta["path"] = str(path)
    ds.meta["topics"] = {s: c.channels[cid][1] for s, cid in chosen.items()}
    unused = sorted(t for cid, (_, t, _) in c.channels.items() if cid not in chosen.values())
    if unused:
        ds.meta["unused_topics"] = unused
    ds.meta["warnings"] = list(ds.meta.get("warnings", [])) + warnings
    check_streams(ds, str(path), where={s: f"topic {t}" for s, t in ds.meta["topics"].items()}, lenient=lenient)
    add_quirk_warnings(ds, str(path))
    return ds


def _navscope_record(
    nav: dict[str, str] | None, path: Path, lenient: bool, warnings: list[str]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The streams and meta of a navscope file's metadata record ({} and {} for another writer's file)."""
    if nav is None:
        return {}, {}
    try:
        stream_info = jsonsafe.loads(nav.get("streams", "{}"))
        meta = jsonsafe.loads(nav.get("meta", "{}"))
        if not isinstance(stream_info, dict) or not isinstance(meta, dict):
            raise ValueError("not a JSON object")
    except ValueError as exc:
        msg = f"{path}: metadata record 'navscope' holds invalid JSON: {exc}"
        if not lenient:
            raise InputError(msg) from None
        warnings.append(msg + " (ignored)")
        return {}, {}
    return stream_info, meta


def _event_log(c: _McapContents, path: Path, lenient: bool, warnings: list[str]) -> list[Event]:
    """The testbed's event log: the events.json attachment, else the navscope.events metadata record."""
    ev_text = None
    if "events.json" in c.attachments:
        ev_text = c.attachments["events.json"][1].decode("utf-8", "replace")
    elif "navscope.events" in c.metadata:
        ev_text = c.metadata["navscope.events"].get("events")
    if not ev_text:
        return []
    try:
        return [Event.from_dict(d) for d in jsonsafe.loads(ev_text)]
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        msg = f"{path}: the event log (events.json) is invalid: {type(exc).__name__}: {exc}"
        if not lenient:
            raise InputError(msg) from None
        warnings.append(msg + " (no events read)")
        return []


def _extra_arrays(c: _McapContents, path: Path, lenient: bool, warnings: list[str]) -> dict[str, np.ndarray]:
    """The pose streams' extra columns of the extra.npz attachment ('stream/column' -> array)."""
    if "extra.npz" not in c.attachments:
        return {}
    try:
        with np.load(io.BytesIO(c.attachments["extra.npz"][1]), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # a damaged attachment (zip or npy errors)
        msg = f"{path}: attachment extra.npz is damaged ({type(exc).__name__}: {exc})"
        if not lenient:
            raise InputError(msg) from None
        warnings.append(msg + "; extra pose columns not read")
        return {}


def _read_stream(
    ds: Dataset,
    c: _McapContents,
    sname: str,
    cid: int,
    info: Any,
    extra_npz: dict[str, np.ndarray],
    path: Path,
    lenient: bool,
    warnings: list[str],
    navscope_file: bool,
) -> None:
    """One chosen channel decoded into its stream of ``ds`` (skipped, with a warning, when lenient and its
    encoding is not read)."""
    sid, topic, enc = c.channels[cid]
    if enc not in ("cdr", "ros1"):
        msg = f"{path}: topic {topic} has message encoding {enc!r}; only ROS 2 CDR and ROS 1 messages are read"
        if lenient:
            warnings.append(msg + " (skipped)")
            return
        raise InputError(msg)
    mt = STREAM_TYPES[sname]
    groups, order = _decode_channel(
        c, cid, mt, path, topic, lenient, warnings, by_sequence=navscope_file, ros1=enc == "ros1"
    )
    if not groups:
        return
    n = c.count(cid)
    if all(not arr["sec"].any() and not arr["nanosec"].any() for _, arr in groups) and n > 1:
        # drivers that leave header stamps at zero: the log (receive) times are the only clock
        lt = c.rows(cid)[:, 4]
        for j, (idx, arr) in enumerate(groups):
            if not arr.flags.writeable:  # a message decoded on its own is a view of the file's bytes
                arr = arr.copy()
                groups[j] = (idx, arr)
            arr["sec"] = lt[idx] // 1_000_000_000
            arr["nanosec"] = lt[idx] % 1_000_000_000
        warnings.append(f"{path}: topic {topic}: every header stamp is zero; the log (receive) times are used")
    if sname == "scans":
        ds.scans = _scans_from_groups(groups, order, n, info, path, topic, lenient, warnings)
    elif sname == "imu":
        ds.imu = _imu_from_groups(groups, order, n)
    elif sname == "wheels":
        ds.wheels = _wheels_from_groups(groups, order, n, path, topic, lenient, warnings)
    else:
        ps = _pose_stream(groups, order, n, "odom", info)
        for key, arr in extra_npz.items():
            s, _, col = key.partition("/")
            if s == sname and arr.shape[0] == len(ps):
                ps.extra[col] = arr
        setattr(ds, sname, ps)


def _imu_from_groups(groups: list, order: np.ndarray, n: int) -> Imu:
    t = np.full(n, np.nan)
    g = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    present = np.zeros(n, dtype=bool)
    for idx, arr in groups:
        t[idx] = join_ns(arr["sec"], arr["nanosec"])
        g[idx] = arr["angular_velocity"]
        acc[idx] = arr["linear_acceleration"]
        present[idx] = True
    keep = order[present[order]]
    return Imu(t[keep], g[keep], acc[keep])


def _scans_from_groups(groups, order, n, info, path, topic, lenient, warnings) -> Scans:
    # the beam geometry of the first message (in stream order) defines the stream; when lenient, the beam
    # count that most messages have (scanners with a varying count keep their usual scans)
    use = groups
    if lenient and len(groups) > 1:
        tally: dict[int, int] = {}
        for idx, arr in groups:
            k = int(arr["ranges__n"][0])
            tally[k] = tally.get(k, 0) + len(idx)
        common = max(tally, key=lambda k: (tally[k], -k))
        use = [(idx, arr) for idx, arr in groups if int(arr["ranges__n"][0]) == common]
    ref, ref_names = _first_decoded(use, order)
    nb = int(ref["ranges__n"])
    ni = int(ref["intensities__n"])
    amin, ainc, rmin, rmax = (float(ref[k]) for k in ("angle_min", "angle_increment", "range_min", "range_max"))
    t = np.full(n, np.nan)
    ranges = np.full((n, nb), np.nan)
    inten = np.zeros((n, nb)) if ni == nb and ni else None
    present = np.zeros(n, dtype=bool)
    skipped = 0
    for idx, arr in groups:
        same = (
            (arr["ranges__n"] == nb)
            & np.isclose(arr["angle_min"], amin, atol=1e-6)
            & np.isclose(arr["angle_increment"], ainc, rtol=1e-5, atol=1e-9)
        )
        if not same.all():
            k = int(idx[np.argmax(~same)])
            msg = (
                f"{path}: topic {topic}: message {k} has {int(arr['ranges__n'][np.argmax(~same)])} beams from "
                f"{float(arr['angle_min'][np.argmax(~same)]):.6g} rad, the first has {nb} from {amin:.6g} rad"
            )
            if not lenient:
                raise InputError(msg + " (a scan stream needs one beam geometry; --lenient skips the others)")
            skipped += int((~same).sum())
            idx, arr = idx[same], arr[same]
        if not len(idx):
            continue
        t[idx] = join_ns(arr["sec"], arr["nanosec"])
        if nb:
            ranges[idx] = arr["ranges"]
        if inten is not None and int(arr["intensities__n"][0]) == nb:
            inten[idx] = arr["intensities"]
        present[idx] = True
    if skipped:
        warnings.append(f"{path}: topic {topic}: {skipped} scans with another beam geometry skipped")
    keep = order[present[order]]
    frame = ref["frame_id"].decode("utf-8", "replace") if "frame_id" in ref_names else ""
    if info is not None:
        # float64 geometry kept by the writer, used where it agrees with the float32 message fields
        def pick(key: str, v32: float) -> float:
            v = info.get(key)
            if v is None:
                return v32
            v = float(v)
            return v if np.float32(v) == np.float32(v32) or (np.isnan(v) and np.isnan(v32)) else v32

        amin, ainc, rmin, rmax = (
            pick("angle_min", amin),
            pick("angle_increment", ainc),
            pick("range_min", rmin),
            pick("range_max", rmax),
        )
    tinc = float(ref["time_increment"]) if "time_increment" in ref_names else 0.0
    return Scans(
        t[keep],
        ranges[keep],
        amin,
        ainc,
        rmin,
        rmax,
        intensities=None if inten is None else inten[keep],
        frame_id=frame,
        time_increment=tinc if np.isfinite(tinc) and 0.0 <= tinc < 1.0 else 0.0,
    )


def _first_decoded(groups, order):
    """The first message in stream order that was decoded (it defines a stream's layout), and its field names."""
    pos = np.full(int(max(order.max() + 1, 1)), -1)
    for idx, _ in groups:
        pos[idx] = 1
    for i in order.tolist():
        if pos[i] == 1:
            for idx, arr in groups:
                hit = np.flatnonzero(idx == i)
                if hit.size:
                    return arr[hit[0]], arr.dtype.names
    raise InputError("no decodable message")  # pragma: no cover - callers check that groups is not empty


def _wheels_from_groups(groups, order, n, path, topic, lenient, warnings) -> Wheels:
    ref, ref_names = _first_decoded(groups, order)
    nj = int(ref["position__n"])
    k = int(ref["name__n"])
    names = [ref[f"name__{i}"].decode("utf-8", "replace") if f"name__{i}" in ref_names else "" for i in range(k)]
    has_vel = int(ref["velocity__n"]) == nj and nj > 0
    t = np.full(n, np.nan)
    p = np.zeros((n, nj))
    v = np.zeros((n, nj)) if has_vel else None
    present = np.zeros(n, dtype=bool)
    skipped = 0
    for idx, arr in groups:
        if int(arr["position__n"][0]) != nj:
            if not lenient:
                raise InputError(
                    f"{path}: topic {topic}: message {int(idx[0])} has {int(arr['position__n'][0])} joints, the first has {nj}"
                )
            skipped += len(idx)
            continue
        t[idx] = join_ns(arr["sec"], arr["nanosec"])
        if nj:
            p[idx] = arr["position"]
            if v is not None and int(arr["velocity__n"][0]) == nj:
                v[idx] = arr["velocity"]
        present[idx] = True
    if skipped:
        warnings.append(f"{path}: topic {topic}: {skipped} joint states with another joint count skipped")
    keep = order[present[order]]
    if len(names) != nj:
        names = [f"joint{i}" for i in range(nj)]
    return Wheels(t[keep], p[keep], names, velocity=None if v is None else v[keep])
