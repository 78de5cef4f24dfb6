"""ROS 1 bags and ROS 2 bags through ``rosbags``; a ROS 2 bag writer.

Streams are chosen by message type (sensor_msgs/LaserScan -> scans, nav_msgs/Odometry -> odom, ins or
ground_truth by topic name, sensor_msgs/Imu -> imu, sensor_msgs/JointState -> wheels); ``topics`` overrides
the choice. Messages are converted to ROS 2 CDR (``rosbags``' ``ros1_to_cdr`` for ROS 1) and decoded by the
same vectorised decoder as MCAP files, with the header stamps as times.

ROS 1 bags with broken index records (e.g. wrong ``data_len`` fields, on which ``rosbags`` fails) are read by
a fallback that walks the bag's records from the start, trusting only the chunk records and the message count
of index records; what it could not read is listed in ``meta['warnings']``.
"""

from __future__ import annotations

import base64
import binascii
import bz2
import io
import struct
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from navscope.base import yamlsafe
from navscope.base.atomic import atomic_dir
from navscope.dataset import Dataset
from navscope.errors import InputError
from navscope.io._common import receive_times_ns, stored_meta, to_json
from navscope.io.formats import detect_format
from navscope.io.mcap_io import (
    DEFAULT_TOPICS,
    POSE_EXTRAS,
    STREAM_TYPES,
    _McapContents,
    _norm_type,
    contents_to_dataset,
    encode_stream,
)

if TYPE_CHECKING:
    from rosbags.interfaces import Connection

__all__ = ["read_bag", "write_ros2_bag", "walk_ros1_bag"]

_WANTED = set(STREAM_TYPES.values())


def _typestore(ros1: bool):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def _add_message(c: _McapContents, cid: int, raw: bytes | memoryview, log_time: int) -> None:
    c.buffers.append(np.frombuffer(bytes(raw), dtype=np.uint8))
    c.add(cid, (len(c.buffers) - 1, 0, len(raw), 0, int(log_time)))


def _schema_id(c: _McapContents, msgtype: str) -> int:
    for sid, (name, _, _) in c.schemas.items():
        if name == msgtype:
            return sid
    sid = len(c.schemas) + 1
    c.schemas[sid] = (msgtype, "ros2msg", b"")
    return sid


# ------------------------------------------------------------------------------------------------ ROS 1
def _parse_header(buf: bytes | memoryview, where: str) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    n = len(buf)
    while pos < n:
        if pos + 4 > n:
            raise ValueError(f"{where}: truncated header field")
        (flen,) = struct.unpack_from("<I", buf, pos)
        pos += 4
        if pos + flen > n:
            raise ValueError(f"{where}: header field of {flen} bytes runs past the header")
        field = bytes(buf[pos : pos + flen])
        pos += flen
        k, eq, v = field.partition(b"=")
        if not eq:
            raise ValueError(f"{where}: header field without '='")
        out[k.decode("latin-1")] = v
    return out


def walk_ros1_bag(path: Path) -> tuple[dict[int, tuple[str, str]], list[tuple[int, int, int, bytes]], list[str]]:
    """Walk a ROS 1 bag (v2.0) record by record: connections {id: (topic, type)}, messages (conn, sec, nsec,
    raw) in file order, and a list of the problems met (records that could not be read)."""
    data = path.read_bytes()
    magic = b"#ROSBAG V2.0\n"
    if not data.startswith(magic):
        raise InputError(f"{path}: not a ROS 1 bag v2.0")
    conns: dict[int, tuple[str, str]] = {}
    msgs: list[tuple[int, int, int, bytes]] = []
    problems: list[str] = []
    bad_index = 0

    def records(buf: bytes | memoryview, base: int, top: bool):
        nonlocal bad_index
        pos = 0
        n = len(buf)
        while pos < n:
            where = f"{path}: {'record' if top else 'chunk record'} at byte {base + pos}"
            if pos + 4 > n:
                problems.append(f"{where}: truncated record")
                return
            (hlen,) = struct.unpack_from("<I", buf, pos)
            if pos + 8 + hlen > n:
                problems.append(
                    f"{where}: header of {hlen} bytes runs past the {'file' if top else 'chunk'}; rest not read"
                )
                return
            try:
                hdr = _parse_header(buf[pos + 4 : pos + 4 + hlen], where)
            except ValueError as exc:
                problems.append(f"{exc}; rest of the {'file' if top else 'chunk'} not read")
                return
            (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
            dstart = pos + 8 + hlen
            op = hdr.get("op", b"\xff")[:1]
            if op == b"\x04":  # index data: its length follows from the header's count, whatever data_len says
                ver = struct.unpack("<I", hdr["ver"])[0] if len(hdr.get("ver", b"")) == 4 else 1
                count = struct.unpack("<I", hdr["count"])[0] if len(hdr.get("count", b"")) == 4 else None
                if ver == 1 and count is not None and dlen != 12 * count:
                    bad_index += 1
                    dlen = 12 * count
            if dstart + dlen > n:
                problems.append(
                    f"{where}: data of {dlen} bytes runs past the {'file' if top else 'chunk'} "
                    f"({n - dstart} bytes left); rest not read"
                )
                if top and op == b"\x05" and hdr.get("compression", b"none") == b"none":
                    # a cut uncompressed chunk: its complete messages are still readable
                    records(buf[dstart:n], dstart, top=False)
                return
            body = buf[dstart : dstart + dlen]
            if op == b"\x05" and top:
                comp = hdr.get("compression", b"none").decode("latin-1")
                try:
                    if comp == "none":
                        inner = body
                    elif comp == "bz2":
                        inner = bz2.decompress(bytes(body))
                    elif comp == "lz4":
                        import lz4.frame

                        inner = lz4.frame.decompress(bytes(body))
                    else:
                        raise ValueError(f"unknown compression {comp!r}")
                except Exception as exc:  # corrupt chunk: skip it, keep walking
                    problems.append(f"{where}: chunk could not be decompressed ({exc}); its messages are lost")
                else:
                    records(inner, dstart, top=False)
            elif op == b"\x07":
                cid = struct.unpack("<I", hdr["conn"])[0]
                try:
                    ch = _parse_header(body, where + " (connection header)")
                    conns[cid] = (
                        hdr.get("topic", b"").decode("utf-8", "replace"),
                        ch.get("type", b"").decode("latin-1"),
                    )
                except ValueError as exc:
                    problems.append(str(exc))
            elif op == b"\x02":
                cid = struct.unpack("<I", hdr["conn"])[0]
                sec, nsec = struct.unpack("<II", hdr["time"])
                msgs.append((cid, sec, nsec, bytes(body)))
            pos = dstart + dlen

    records(memoryview(data)[len(magic) :], len(magic), top=True)
    if bad_index:
        problems.insert(
            0, f"{path}: {bad_index} index records have a wrong data_len (ignored: the message count was used)"
        )
    return conns, msgs, problems


def _read_ros1(path: Path, lenient: bool, c: _McapContents) -> dict[str, Any]:
    info: dict[str, Any] = {}
    try:
        from rosbags.rosbag1 import Reader

        with Reader(path) as reader:
            wanted = [cn for cn in reader.connections if _norm_type(cn.msgtype) in _WANTED]
            ids = {}
            for cn in wanted:
                ids[cn.id] = len(c.channels) + 1
                c.channels[ids[cn.id]] = (_schema_id(c, _norm_type(cn.msgtype)), cn.topic, "ros1")
            for cn, t, raw in reader.messages(connections=wanted):
                _add_message(c, ids[cn.id], raw, t)
            info["reader"] = "rosbags"
            info["all_topics"] = {cn.topic: _norm_type(cn.msgtype) for cn in reader.connections}
        return info
    except Exception as exc:  # rosbags raises assertion and index errors on malformed bags
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    c.channels.clear()
    c.clear_messages()
    conns, msgs, problems = walk_ros1_bag(path)
    info["reader"] = f"record walk (rosbags failed: {reason})"
    info["all_topics"] = {topic: _norm_type(typ) for topic, typ in conns.values()}
    ids = {}
    for cid, (topic, typ) in conns.items():
        if _norm_type(typ) in _WANTED:
            ids[cid] = len(c.channels) + 1
            c.channels[ids[cid]] = (_schema_id(c, _norm_type(typ)), topic, "ros1")
    unknown_conn = 0
    for cid, sec, nsec, raw in msgs:
        if cid not in conns:
            unknown_conn += 1
            continue
        if cid not in ids:
            continue
        _add_message(c, ids[cid], raw, sec * 1_000_000_000 + nsec)
    problems = list(problems)
    if unknown_conn:
        problems.append(f"{path}: {unknown_conn} messages of connections without a connection record were skipped")
    c.warnings.append(
        f"{path}: rosbags could not read this bag ({reason}); read by walking its records: "
        f"{sum(c.count(cid) for cid in c.channels)} messages"
    )
    c.warnings.extend(problems)
    info["problems"] = problems
    return info


# ------------------------------------------------------------------------------------------------ ROS 2
def _read_ros2(path: Path, c: _McapContents) -> dict[str, Any]:
    from rosbags.rosbag2 import Reader

    target = path
    if path.is_file() and path.suffix == ".db3" and (path.parent / "metadata.yaml").exists():
        target = path.parent
    with Reader(target) as reader:
        conns = [cn for cn in reader.connections if _norm_type(cn.msgtype) in _WANTED]
        ids = {}
        for cn in conns:
            ids[cn.id] = len(c.channels) + 1
            enc = (
                "cdr"
                if getattr(cn, "ext", None) is None or getattr(cn.ext, "serialization_format", "cdr") == "cdr"
                else "other"
            )
            c.channels[ids[cn.id]] = (_schema_id(c, _norm_type(cn.msgtype)), cn.topic, enc)
        for cn, t, raw in reader.messages(connections=conns):
            _add_message(c, ids[cn.id], raw, t)
        all_topics = {cn.topic: _norm_type(cn.msgtype) for cn in reader.connections}
    custom_data_records(target if target.is_dir() else target.parent, c)
    return {"reader": "rosbags", "all_topics": all_topics}


_B64 = "base64:"


def _encode_custom(text: str) -> str:
    """A custom_data value as ``base64:<UTF-8 bytes in base64>``: rosbags writes metadata.yaml with a YAML
    emitter that folds long double-quoted strings and can break a line inside an escape (a JSON ``\\n`` read
    back as ``\\ n``), so text with backslashes, quotes or line breaks does not survive it as it is."""

    return _B64 + base64.b64encode(text.encode("utf-8")).decode("ascii")


def _decode_custom(value: str, folder: Path, key: str) -> str:
    """The text of a custom_data value (base64-encoded by navscope's writer; older bags hold the text itself)."""
    if not value.startswith(_B64):
        return value

    try:
        return base64.b64decode(value[len(_B64) :], validate=True).decode("utf-8")
    except (binascii.Error, UnicodeDecodeError) as exc:
        raise InputError(f"{folder}/metadata.yaml: custom_data {key}: damaged base64 text ({exc})") from None


def custom_data_records(folder: Path, c: _McapContents) -> None:
    """navscope's metadata, world and events from a ROS 2 bag's custom_data, as MCAP-style records in ``c``."""
    custom = _custom_data(folder)
    custom = {
        k: (
            _decode_custom(v, folder, k)
            if k in ("navscope.streams", "navscope.meta", "navscope.events", "navscope.world")
            else v
        )
        for k, v in custom.items()
    }
    if "navscope.streams" in custom:
        c.metadata["navscope"] = {
            "streams": custom.get("navscope.streams", "{}"),
            "meta": custom.get("navscope.meta", "{}"),
        }
    if "navscope.world" in custom:
        c.attachments["world.yaml"] = ("application/yaml", custom["navscope.world"].encode())
    if "navscope.events" in custom:
        c.attachments["events.json"] = ("application/json", custom["navscope.events"].encode())
    if "navscope.extra" in custom:
        try:
            c.attachments["extra.npz"] = ("application/x-npz", base64.b64decode(custom["navscope.extra"]))
        except ValueError:
            c.warnings.append(f"{folder}: custom_data navscope.extra is not base64; extra pose columns not read")


def _custom_data(folder: Path) -> dict[str, str]:
    """``custom_data`` of a ROS 2 bag's metadata.yaml (where navscope keeps metadata, world and events)."""
    import yaml

    meta = folder / "metadata.yaml"
    if not meta.exists():
        return {}
    try:
        doc = yamlsafe.safe_load(meta.read_text(encoding="utf-8")) or {}
    except (yaml.YAMLError, UnicodeDecodeError):
        return {}
    custom = (doc.get("rosbag2_bagfile_information") or {}).get("custom_data") or {}
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


def read_bag(path: str | Path, lenient: bool = False, topics: Any = None, fmt: str | None = None) -> Dataset:
    """Read a ROS 1 bag (``fmt='ros1'``) or a ROS 2 bag folder / .db3 (``fmt='ros2'``)."""

    path = Path(path)
    fmt = fmt or detect_format(path)
    c = _McapContents()
    try:
        info = _read_ros1(path, lenient, c) if fmt == "ros1" else _read_ros2(path, c)
    except InputError:
        raise
    except Exception as exc:  # rosbags' reader errors on broken ROS 2 bags
        raise InputError(
            f"{path}: cannot read this ROS {'1' if fmt == 'ros1' else '2'} bag: {type(exc).__name__}: {exc}"
        ) from None
    if info.get("problems") and not any(c.count(cid) for cid in c.channels):
        raise InputError(
            f"{path}: corrupt ROS 1 bag: no message could be read ({info['reader']}); the first "
            f"problem: {info['problems'][0]}"
        )
    if not c.channels:
        tops = ", ".join(f"{t} ({m})" for t, m in sorted(info.get("all_topics", {}).items())) or "none"
        raise InputError(f"{path}: no LaserScan, Odometry, Imu or JointState topic in this bag (topics: {tops})")
    ds = contents_to_dataset(c, path, lenient=lenient, topics=topics, fmt=fmt)
    ds.meta["bag"] = {"reader": info["reader"], "topics": info.get("all_topics", {})}
    unused = sorted(set(info.get("all_topics", {})) - set(ds.meta.get("topics", {}).values()))
    if unused:
        ds.meta["unused_topics"] = unused
    else:
        ds.meta.pop("unused_topics", None)
    if info.get("problems"):
        ds.meta["bag"]["problems"] = info["problems"]
    if ds.scans is None and topics is None:
        tops = ", ".join(f"{t} ({m})" for t, m in sorted(info.get("all_topics", {}).items())) or "none"
        if not lenient:
            raise InputError(
                f"{path}: no sensor_msgs/LaserScan topic in this bag (topics: {tops}); "
                "--lenient reads the other streams"
            )
        ds.meta["warnings"].append(f"{path}: no LaserScan topic: the dataset has no scans (topics: {tops})")
    return ds


def write_ros2_bag(ds: Dataset, path: str | Path, storage: str = "sqlite3") -> Path:
    """Write ``ds`` as a ROS 2 bag folder (rosbag2 v8, SQLite3 storage by default), the topics of the MCAP
    container; metadata, world and events go into ``custom_data`` of ``metadata.yaml``."""

    path = Path(path)
    if path.exists() and not (path.is_dir() and not any(path.iterdir())):
        raise InputError(f"{path}: exists already; a ROS 2 bag is written into a new (or empty) folder")
    with atomic_dir(path, create=False, keep_name=True) as tmp:
        _write_ros2_bag(ds, tmp, storage)
    return path


def _write_ros2_bag(ds: Dataset, path: Path, storage: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _typestore(ros1=False)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    streams = ds.streams()
    info: dict[str, Any] = {}
    with Writer(path, version=8, storage_plugin=plugin) as w:
        # (time key, stream, index, connection, log time, the stream's messages, message size)
        merged: list[tuple[int, int, int, Connection, int, bytes, int]] = []
        for i, (name, st) in enumerate(streams.items()):
            arr = encode_stream(name, st)
            conn = w.add_connection(DEFAULT_TOPICS[name], STREAM_TYPES[name], typestore=ts)
            lt = receive_times_ns(st.t)
            key = lt
            raw = arr.tobytes()
            size = arr.dtype.itemsize
            merged.extend((int(key[k]), i, k, conn, int(lt[k]), raw, size) for k in range(len(lt)))
            entry: dict[str, Any] = {"topic": DEFAULT_TOPICS[name], "type": STREAM_TYPES[name], "count": len(st)}
            if name == "scans":
                entry.update(
                    angle_min=float(st.angle_min),
                    angle_increment=float(st.angle_increment),
                    range_min=float(st.range_min),
                    range_max=float(st.range_max),
                )
            elif hasattr(st, "extra"):
                entry["extra"] = sorted(k for k in st.extra if k in POSE_EXTRAS)
            info[name] = entry
        merged.sort(key=lambda m: (m[0], m[1], m[2]))
        for _, _, k, conn, t_ns, raw, size in merged:
            w.write(conn, t_ns, raw[k * size : (k + 1) * size])
        meta = {k: v for k, v in stored_meta(ds.meta).items() if k != "world"}
        w.set_custom_data("navscope.streams", _encode_custom(to_json(info)))
        w.set_custom_data("navscope.meta", _encode_custom(to_json(meta)))
        w.set_custom_data("navscope.events", _encode_custom(to_json([e.to_dict() for e in ds.events])))
        if isinstance(ds.meta.get("world"), str):
            w.set_custom_data("navscope.world", _encode_custom(ds.meta["world"]))
        extra = {
            f"{name}/{k}": np.asarray(v)
            for name, st in streams.items()
            if hasattr(st, "extra")
            for k, v in st.extra.items()
            if k not in POSE_EXTRAS
        }
        if extra:
            bio = io.BytesIO()
            # mypy matches ** against savez's allow_pickle: bool; the keys are 'stream/field', never a savez option
            np.savez(bio, **extra)  # type: ignore[arg-type]
            w.set_custom_data("navscope.extra", base64.b64encode(bio.getvalue()).decode())
