"""CARMEN logs (.clf, .log, optionally gzipped): reader and writer.

Lines the reader understands (``ipc_timestamp`` is the stamp used, the clock that relations files use):

- ``FLASER n r_1..r_n x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp``
  (``RLASER`` the same, the rear laser): beams over 180 degrees from -90 to +90 degrees unless ``PARAM
  laser_front_laser_fov`` says otherwise; ``odom_*`` is the raw odometry, ``x y theta`` the laser's pose;
- ``ROBOTLASER1`` (``ROBOTLASER2`` the rear laser) ``type start_angle fov resolution max_range accuracy remission_mode n r_1..r_n m rem_1..rem_m
  laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis
  ipc_timestamp ipc_hostname logger_timestamp``;
- ``RAWLASER1..4 type start_angle fov resolution max_range accuracy remission_mode n r.. m rem..
  ipc_timestamp ipc_hostname logger_timestamp`` (no odometry: ODOM lines are interpolated to the scan times);
- ``ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp``;
- ``TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp``
  (the ground truth, at its own stamps);
- ``PARAM name value ...``; lines starting with ``#`` are comments; other message types are skipped and
  counted (``meta['carmen']['skipped_types']``).

The scan stream is the first laser type present among FLASER, ROBOTLASER1, RAWLASER1, RLASER, ROBOTLASER2,
RAWLASER2-4
(``topics={'scans': 'RLASER'}`` chooses another). File order is kept: stamps that step backwards, repeat or
leave gaps are counted and warned about (``meta['quirks']``), never sorted. A range at or above the
sensor's maximum means no return: ``range_max`` is the line's maximum range (ROBOTLASER1, RAWLASER), the
``robot_front_laser_max`` parameter, or the saturation value found in the data (e.g. 81.83 m in the Intel
log), so the Scans validity rule (``r < range_max``) treats no-return readings as invalid. Zero means no
reading (``range_min`` = 0).
"""

from __future__ import annotations

import gzip
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from navscope import __version__
from navscope.base import jsonsafe
from navscope.base.atomic import atomic_path
from navscope.dataset import Dataset, Event, PoseStream, Scans
from navscope.errors import InputError
from navscope.io._common import add_quirk_warnings, check_streams, to_json
from navscope.trajectory import compose, relative, wrap_angle

__all__ = ["read_carmen", "write_carmen", "looks_like_carmen", "parse_carmen_text", "LASER_TYPES"]

LASER_TYPES = ("FLASER", "ROBOTLASER1", "RAWLASER1", "RLASER", "ROBOTLASER2", "RAWLASER2", "RAWLASER3", "RAWLASER4")
_KNOWN = set(LASER_TYPES) | {"ODOM", "TRUEPOS", "PARAM", "SYNC"}
_WORD = re.compile(
    rb"^(FLASER|RLASER|ROBOTLASER\d|RAWLASER\d|ODOM|TRUEPOS|PARAM|SYNC|NMEA\w*|GPS\w*|SONAR|BUMPER|"
    rb"SCANMARK|POSITIONLASER|ROBOTVELOCITY|VELOCITY|IMU|LASER\d*|ROBOTLASER)\b"
)


def looks_like_carmen(head: bytes) -> bool:
    """True when the first non-comment lines of ``head`` are CARMEN records."""
    if b"\x00" in head:
        return False
    seen = 0
    for line in head.split(b"\n")[:50]:
        s = line.strip()
        if not s:
            continue
        if s.startswith(b"#"):
            continue
        if _WORD.match(s):
            seen += 1
            if seen >= 1:
                return True
        else:
            return False
    # only comments in the head: a CARMEN header is often a long block of comments
    return head.lstrip().startswith(b"#") and (b"CARMEN" in head.upper() or b"FLASER" in head or b"ODOM" in head)


class _Bad(Exception):
    pass


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    if raw.startswith(b"\x1f\x8b"):
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            raise InputError(f"{path}: corrupt gzip data: {exc}") from None
    if not raw.strip():
        raise InputError(f"{path}: empty file (no CARMEN records)")
    if b"\x00" in raw[:65536]:
        raise InputError(f"{path}: binary file, not a CARMEN text log")
    return raw.decode("latin-1")


def _num(tok: str, path: Path, lineno: int, kind: str, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise _Bad(f"{path}:{lineno}: {kind}: {what} {tok[:40]!r} is not a number") from None
    return v


def _int(tok: str, path: Path, lineno: int, kind: str, what: str) -> int:
    try:
        v = int(tok)
    except ValueError:
        raise _Bad(f"{path}:{lineno}: {kind}: {what} {tok[:40]!r} is not an integer") from None
    if v < 0:
        raise _Bad(f"{path}:{lineno}: {kind}: negative {what} {v}")
    if v > 100000:
        raise _Bad(f"{path}:{lineno}: {kind}: implausible {what} {v}")
    return v


def _floats(tokens: list[str], path: Path, lineno: int, kind: str, first_field: int) -> np.ndarray:
    try:
        return np.array(tokens, dtype=float)
    except ValueError:
        for i, tok in enumerate(tokens):
            try:
                float(tok)
            except ValueError:
                raise _Bad(f"{path}:{lineno}: {kind}: field {first_field + i} ({tok[:40]!r}) is not a number") from None
        raise  # pragma: no cover


class _Laser:
    """The rows of one laser message type, as token lists, until they are converted in bulk."""

    def __init__(self, kind: str):
        self.kind = kind
        self.lines: list[int] = []
        # per line: its numeric text (fast path, converted in bulk) or its numeric tokens in a fixed order (see _split_laser)
        self.tokens: list[str | list[str]] = []
        self.hosts: dict[str, int] = {}
        self.n: int | None = None
        self.geometry: tuple | None = None


def _split_laser(kind: str, parts: list[str], path: Path, lineno: int) -> tuple[int, list[str], str, tuple | None]:
    """Check a laser line's structure; return (beams, numeric tokens, hostname, per-line geometry)."""
    if kind in ("FLASER", "RLASER"):
        if len(parts) < 2:
            raise _Bad(f"{path}:{lineno}: {kind}: truncated line (no beam count)")
        n = _int(parts[1], path, lineno, kind, "beam count")
        need = n + 11
        if len(parts) != need:
            raise _Bad(
                f"{path}:{lineno}: {kind}: {n} beams need {need} fields, found {len(parts)} "
                f"({'truncated line or ' if len(parts) < need else ''}wrong beam count)"
            )
        # ranges, x y theta odom_x odom_y odom_theta, ipc, logger
        return n, parts[2 : n + 8] + [parts[n + 8], parts[n + 10]], parts[n + 9], None
    if kind in ("ROBOTLASER1", "ROBOTLASER2") or kind.startswith("RAWLASER"):
        if len(parts) < 10:
            raise _Bad(f"{path}:{lineno}: {kind}: truncated line ({len(parts)} fields)")
        n = _int(parts[8], path, lineno, kind, "beam count")
        if len(parts) < 10 + n:
            raise _Bad(
                f"{path}:{lineno}: {kind}: {n} beams need at least {10 + n} fields, found {len(parts)} (truncated line or wrong beam count)"
            )
        m = _int(parts[9 + n], path, lineno, kind, "remission count")
        tail = 14 if kind.startswith("ROBOTLASER") else 3
        need = 10 + n + m + tail
        if len(parts) != need:
            raise _Bad(
                f"{path}:{lineno}: {kind}: {n} beams and {m} remissions need {need} fields, found {len(parts)} "
                f"({'truncated line or ' if len(parts) < need else ''}wrong beam count)"
            )
        geo = tuple(
            _num(parts[i], path, lineno, kind, f)
            for i, f in zip(range(2, 6), ("start angle", "field of view", "angular resolution", "maximum range"))
        )
        rest = parts[10 + n + m :]
        if kind.startswith("ROBOTLASER"):
            # ranges, laser pose(3), robot pose(3), tv, rv, ipc, logger
            numeric = parts[9 : 9 + n] + rest[0:8] + [rest[11], rest[13]]
            host = rest[12]
        else:
            numeric = parts[9 : 9 + n] + [rest[0], rest[2]]
            host = rest[1]
        return n, numeric, host, geo
    raise AssertionError(kind)  # pragma: no cover


def parse_carmen_text(text: str, path: Path, lenient: bool = False, topics: Any = None) -> Dataset:
    """Parse the text of a CARMEN log (see the module documentation)."""
    with np.errstate(all="ignore"):  # inf / huge values in a log are data (no-return or corrupt), not warnings
        return _parse(text, path, lenient, topics)


def _parse(text: str, path: Path, lenient: bool, topics: Any) -> Dataset:
    """The line pass (:class:`_Records`), then each stream converted in bulk."""
    all_lines = text.split("\n")
    rec = _Records(path, lenient)
    rec.read(all_lines)
    kind = _scan_kind(rec, topics)
    meta: dict[str, Any] = {"source": str(path), "format": "carmen", "path": str(path)}
    carmen: dict[str, Any] = {
        "laser_message": kind,
        "comments": rec.comments,
        "params": rec.params,
        "skipped_types": rec.skipped,
        "laser_counts": {k: len(v.lines) for k, v in rec.lasers.items()},
        "odom_lines": len(rec.odom_rows),
        "truepos_lines": len(rec.true_rows),
    }
    meta["carmen"] = carmen
    ds = Dataset(meta=meta, events=rec.events)
    warnings: list[str] = []
    scan_t = _laser_stream(rec, kind, all_lines, ds, warnings) if kind is not None else None
    if rec.odom_rows:
        _odom_stream(rec, ds, scan_t, warnings)
    if rec.true_rows:
        _truepos_stream(rec, ds)
    _finish(rec, ds, kind, warnings)
    return ds


class _Records:
    """The line pass over a CARMEN log: each line goes to the parser of its record type, which checks its
    structure and keeps its fields as text (converted to numbers in bulk, per stream, afterwards). A bad
    record raises InputError naming the file and line, or with ``lenient`` is counted and skipped."""

    def __init__(self, path: Path, lenient: bool) -> None:
        self.path = path
        self.lenient = lenient
        self.lasers: dict[str, _Laser] = {}
        self.odom_rows: list[list[str]] = []
        self.odom_lines: list[int] = []
        self.true_rows: list[list[str]] = []
        self.true_lines: list[int] = []
        self.params: dict[str, str] = {}
        self.skipped: dict[str, int] = {}
        self.bad: list[str] = []
        self.bad_by_type: dict[str, int] = {}
        self.comments = 0
        self.events: list[Event] = []
        self.nav_meta: dict[str, Any] = {}

    def fail(self, kind: str, msg: str) -> None:
        if not self.lenient:
            raise InputError(msg)
        self.bad.append(msg)
        self.bad_by_type[kind] = self.bad_by_type.get(kind, 0) + 1

    def read(self, all_lines: list[str]) -> None:
        parsers = _RECORD_PARSERS
        for lineno, line in enumerate(all_lines, start=1):
            if not line:
                continue
            c0 = line[0]
            if c0 == "#":
                self.comment(line, lineno)
                continue
            if (c0 == "F" or c0 == "R") and self.laser_fast(line, lineno):
                continue
            parts = line.split()
            if not parts:
                continue
            kind = parts[0]
            try:
                parsers.get(kind, _Records.other)(self, kind, parts, lineno)
            except _Bad as exc:
                self.fail(kind if kind in _KNOWN else "other", str(exc))

    # ------------------------------------------------------------------ one parser per record type
    def comment(self, line: str, lineno: int = 0) -> None:
        """``# ...``: counted; navscope's own comment lines carry the events and the dataset's meta-data (a
        malformed event, e.g. one that ends before it starts, is a bad record of its line)."""
        self.comments += 1
        if line.startswith("# navscope-"):
            bad = _navscope_comment(line, self.events, self.nav_meta)
            if bad is not None:
                self.fail("navscope-event", f"{self.path}:{lineno}: navscope-event: {bad}")

    def laser_fast(self, line: str, lineno: int) -> bool:
        """A single-space separated FLASER / RLASER line, validated by counting separators and converted later
        in one call for the whole stream; False when in any doubt (the line then takes the full parse)."""
        ln = line.rstrip("\r")
        kind = ln[:6]
        if not ((kind == "FLASER" or kind == "RLASER") and ln[6:7] == " "):
            return False
        sp = ln.find(" ", 7)
        nb = ln[7:sp]
        if not (sp > 0 and nb.isdigit()):
            return False
        n = int(nb)
        if ln.count(" ") != n + 10 or "\t" in ln:
            return False
        body, host, logger = ln.rsplit(" ", 2)
        las = self.lasers.get(kind)
        if las is None:
            las = self.lasers[kind] = _Laser(kind)
        if las.n is None:
            las.n = n
        if n != las.n:
            return False
        las.lines.append(lineno)
        las.tokens.append(body[7:] + " " + logger)
        las.hosts[host] = las.hosts.get(host, 0) + 1
        return True

    def laser(self, kind: str, parts: list[str], lineno: int) -> None:
        """FLASER, RLASER, ROBOTLASER1/2, RAWLASER1-4 (see :func:`_split_laser`)."""
        n, numeric, host, geo = _split_laser(kind, parts, self.path, lineno)
        las = self.lasers.get(kind)
        if las is None:
            las = self.lasers[kind] = _Laser(kind)
        if las.n is None:
            las.n = n
            las.geometry = geo
        elif n != las.n:
            raise _Bad(f"{self.path}:{lineno}: {kind}: {n} beams, but the earlier {kind} lines have {las.n}")
        las.lines.append(lineno)
        las.tokens.append(numeric)
        las.hosts[host] = las.hosts.get(host, 0) + 1

    def odom(self, kind: str, parts: list[str], lineno: int) -> None:
        """``ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp``."""
        self.odom_rows.append(self._pose_fields(kind, parts, lineno))
        self.odom_lines.append(lineno)

    def truepos(self, kind: str, parts: list[str], lineno: int) -> None:
        """``TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta ipc_timestamp ...``."""
        self.true_rows.append(self._pose_fields(kind, parts, lineno))
        self.true_lines.append(lineno)

    def _pose_fields(self, kind: str, parts: list[str], lineno: int) -> list[str]:
        if len(parts) != 10:
            raise _Bad(
                f"{self.path}:{lineno}: {kind} needs 10 fields, found {len(parts)}"
                f"{' (truncated line)' if len(parts) < 10 else ''}"
            )
        return parts[1:7] + [parts[7]]

    def param(self, kind: str, parts: list[str], lineno: int) -> None:
        """``PARAM name value``: the last value of a name wins."""
        if len(parts) < 3:
            raise _Bad(f"{self.path}:{lineno}: PARAM without a value")
        self.params[parts[1]] = parts[2]

    def other(self, kind: str, parts: list[str], lineno: int) -> None:
        """Any other message type: counted as skipped (unless it is not text at all)."""
        if not kind.isprintable() or "\ufffd" in kind:
            raise _Bad(f"{self.path}:{lineno}: not a CARMEN record (unprintable characters)")
        self.skipped[kind[:40]] = self.skipped.get(kind[:40], 0) + 1


_RECORD_PARSERS: dict[str, Callable[[_Records, str, list[str], int], None]] = {
    **dict.fromkeys(LASER_TYPES, _Records.laser),
    "ODOM": _Records.odom,
    "TRUEPOS": _Records.truepos,
    "PARAM": _Records.param,
}


def _scan_kind(rec: _Records, topics: Any) -> str | None:
    """The laser message that is the scan stream: the one ``topics`` names, else the first present."""
    want = None
    if isinstance(topics, dict):
        want = topics.get("scans")
    elif topics:
        cand = [t for t in topics if t in LASER_TYPES]
        want = cand[0] if cand else None
    if want is not None:
        if want not in LASER_TYPES:
            raise InputError(f"{rec.path}: unknown CARMEN laser message {want!r} (one of {', '.join(LASER_TYPES)})")
        if want not in rec.lasers:
            raise InputError(f"{rec.path}: no {want} lines (laser lines: {', '.join(rec.lasers) or 'none'})")
        return want
    present = [k for k in LASER_TYPES if k in rec.lasers]
    return present[0] if present else None


def _laser_stream(rec: _Records, kind: str, all_lines: list[str], ds: Dataset, warnings: list[str]) -> np.ndarray:
    """The scans (and, where the laser lines carry it, the odometry and the laser mount) from the ``kind``
    lines; returns the scan stamps."""
    path, params, carmen, meta = rec.path, rec.params, ds.meta["carmen"], ds.meta
    las = rec.lasers[kind]
    arr, keep = _convert_laser(las, all_lines, path, rec.lenient, rec.fail)
    lines_kept = np.asarray(las.lines)[keep]
    n = las.n or 0
    ranges = arr[:, :n]
    t = arr[:, -2]
    carmen["hostnames"] = las.hosts
    carmen["first_line"] = int(lines_kept[0]) if len(lines_kept) else None
    laser_pose: np.ndarray | None  # where a line type records them
    odom: np.ndarray | None
    if kind in ("FLASER", "RLASER"):
        side = "front" if kind == "FLASER" else "rear"
        fov = _param_float(params, f"laser_{side}_laser_fov")
        fov = math.radians(fov) if fov is not None else math.pi
        amin = -0.5 * fov
        ainc = fov / (n - 1) if n > 1 else 0.0
        carmen["angles"] = f"{n} beams over {math.degrees(fov):g} deg from {math.degrees(amin):g} deg" + (
            "" if f"laser_{side}_laser_fov" in params else " (CARMEN FLASER convention)"
        )
        laser_pose = arr[:, n : n + 3]
        odom = arr[:, n + 3 : n + 6]
        odom_extra: dict[str, np.ndarray] = {}
        pmax = _param_float(params, f"robot_{side}_laser_max")
        rmax, rmax_src = (pmax, f"PARAM robot_{side}_laser_max") if pmax is not None else _saturation(ranges)
        mount = _mount_from_params(params, side)
    else:
        start, fov, res, maxr = las.geometry  # type: ignore[misc]
        amin, ainc = float(start), float(res)
        carmen["angles"] = (
            f"{n} beams from {math.degrees(amin):g} deg every {math.degrees(ainc):g} deg (from the {kind} line)"
        )
        rmax, rmax_src = float(maxr), f"{kind} maximum_range field"
        if kind.startswith("ROBOTLASER"):
            laser_pose = arr[:, n : n + 3]
            odom = arr[:, n + 3 : n + 6]
            odom_extra = {"vx": arr[:, n + 6].copy(), "wz": arr[:, n + 7].copy()}
        else:
            laser_pose = odom = None
            odom_extra = {}
        mount = None
    if not np.isfinite(rmax) or rmax <= 0:
        rmax, rmax_src = _saturation(ranges)
    carmen["range_max_source"] = rmax_src
    ds.scans = Scans(t, ranges, amin, ainc, 0.0, float(rmax), frame_id="laser")
    if odom is not None:
        ds.odom = PoseStream(
            t.copy(), np.column_stack([odom[:, :2], wrap_angle(odom[:, 2])]), frame_id="odom", extra=odom_extra
        )
        carmen["odometry"] = f"{kind} odometry fields"
        if mount is None and laser_pose is not None and len(t):
            mount = _mount_from_poses(odom, laser_pose)
    if mount is not None:
        meta.setdefault("models", {}).setdefault("laser", {})["mount"] = [float(v) for v in mount]
    other = {k: len(v.lines) for k, v in rec.lasers.items() if k != kind}
    if other:
        warnings.append(
            f"{path}: laser messages not used as the scan stream: "
            + ", ".join(f"{c} {k}" for k, c in other.items())
            + f" (the scans are {kind}; topics={{'scans': ...}} picks another)"
        )
    return t


def _odom_stream(rec: _Records, ds: Dataset, scan_t: np.ndarray | None, warnings: list[str]) -> None:
    """The ODOM lines: the odometry when the laser lines carry none, interpolated to the scan times."""
    path, carmen = rec.path, ds.meta["carmen"]
    oarr, _ = _convert_rows(rec.odom_rows, rec.odom_lines, path, "ODOM", rec.lenient, rec.fail)
    carmen["odom_lines"] = int(len(oarr))
    if ds.odom is not None or not len(oarr):
        return
    ot = oarr[:, 6]
    th = np.unwrap(oarr[:, 2])
    if scan_t is None:
        ds.odom = PoseStream(
            ot,
            np.column_stack([oarr[:, 0], oarr[:, 1], wrap_angle(oarr[:, 2])]),
            frame_id="odom",
            extra={"vx": oarr[:, 3].copy(), "wz": oarr[:, 4].copy()},
        )
        carmen["odometry"] = "ODOM lines"
        return
    order = np.argsort(ot, kind="stable")
    if np.any(np.diff(ot) < 0):
        warnings.append(
            f"{path}: ODOM stamps step backwards {int((np.diff(ot) < 0).sum())} times; "
            "they are sorted for the interpolation to scan times"
        )
    x = np.interp(scan_t, ot[order], oarr[order, 0])
    y = np.interp(scan_t, ot[order], oarr[order, 1])
    a = np.interp(scan_t, ot[order], th[order])
    tv = np.interp(scan_t, ot[order], oarr[order, 3])
    rv = np.interp(scan_t, ot[order], oarr[order, 4])
    outside = int(((scan_t < ot.min()) | (scan_t > ot.max())).sum())
    if outside:
        warnings.append(f"{path}: {outside} scans lie outside the ODOM time span (odometry held at the ends)")
    ds.odom = PoseStream(
        scan_t.copy(), np.column_stack([x, y, wrap_angle(a)]), frame_id="odom", extra={"vx": tv, "wz": rv}
    )
    carmen["odometry"] = "ODOM lines interpolated to the scan times"


def _truepos_stream(rec: _Records, ds: Dataset) -> None:
    """The TRUEPOS lines: the ground truth, at its own stamps."""
    tarr, _ = _convert_rows(rec.true_rows, rec.true_lines, rec.path, "TRUEPOS", rec.lenient, rec.fail)
    if len(tarr):
        ds.ground_truth = PoseStream(
            tarr[:, 6], np.column_stack([tarr[:, 0], tarr[:, 1], wrap_angle(tarr[:, 2])]), frame_id="world"
        )


def _finish(rec: _Records, ds: Dataset, kind: str | None, warnings: list[str]) -> None:
    """Refuse a log without the streams asked for; merge navscope's own meta-data; the warnings and quirks;
    the one input check of every reader."""
    path, meta, bad = rec.path, ds.meta, rec.bad
    if ds.scans is None and (ds.odom is not None or ds.ground_truth is not None):
        if not rec.lenient:
            raise InputError(
                f"{path}: no laser lines ({', '.join(LASER_TYPES)}) in this CARMEN log, only "
                + ", ".join(f"{c} {k}" for k, c in (("ODOM", len(rec.odom_rows)), ("TRUEPOS", len(rec.true_rows))) if c)
                + "; --lenient reads the other streams"
            )
        warnings.append(f"{path}: no laser lines: the dataset has no scans")
    if ds.scans is None and ds.odom is None and ds.ground_truth is None:
        what = f"; {len(bad)} bad records skipped, the first: {bad[0]}" if bad else ""
        raise InputError(f"{path}: no laser, ODOM or TRUEPOS records in this CARMEN log{what}")

    nav_meta = rec.nav_meta
    if isinstance(nav_meta.get("models"), dict) and "models" in meta:
        # the models the comment line kept, with what the PARAM lines say (the laser mount) on top
        models = {k: dict(v) if isinstance(v, dict) else v for k, v in nav_meta["models"].items()}
        for k, v in meta["models"].items():
            models[k] = {**models[k], **v} if isinstance(models.get(k), dict) and isinstance(v, dict) else v
        meta["models"] = models
    meta.update({k: v for k, v in nav_meta.items() if k not in meta or k in ("world_name", "seed", "version")})
    if bad:
        warnings.insert(
            0,
            f"{path}: {len(bad)} bad records skipped ("
            + ", ".join(f"{c} {k}" for k, c in rec.bad_by_type.items())
            + f"); the first: {bad[0]}",
        )
    if rec.skipped:
        warnings.append(
            f"{path}: message types not read, skipped: " + ", ".join(f"{c} {k}" for k, c in sorted(rec.skipped.items()))
        )
    quirks = meta.setdefault("quirks", {})
    quirks["bad_records"] = len(bad)
    quirks["bad_records_by_type"] = rec.bad_by_type
    quirks["skipped_records"] = int(sum(rec.skipped.values()))
    if bad:
        meta["bad_records"] = bad[:100]
    meta["warnings"] = warnings
    check_streams(ds, str(path), where={"scans": f"{kind} lines"}, lenient=rec.lenient)
    add_quirk_warnings(ds, str(path))


def _convert_laser(las: _Laser, all_lines: list[str], path: Path, lenient: bool, fail) -> tuple[np.ndarray, np.ndarray]:
    """Rows of a laser stream to floats: fast-path rows (text) in one parse, the others token by token."""
    n = las.n or 0
    width = n + {"FLASER": 8, "RLASER": 8, "ROBOTLASER1": 10, "ROBOTLASER2": 10}.get(las.kind, 2)
    fast = [i for i, r in enumerate(las.tokens) if isinstance(r, str)]
    fast_text = [r for r in las.tokens if isinstance(r, str)]  # the text of those rows, in the same order
    rows: list[Any] = list(las.tokens)
    if fast:
        flat = None
        import warnings as _w

        with _w.catch_warnings():
            _w.simplefilter("error")
            try:
                flat = np.fromstring(" ".join(fast_text), sep=" ")
            except (ValueError, DeprecationWarning):
                flat = None
        ok = flat is not None and flat.size == len(fast) * (width + 1)
        if ok and flat is not None:
            block = flat.reshape(len(fast), width + 1)
            ok = bool(np.all(block[:, 0] == n))
        if ok:
            for j, i in enumerate(fast):
                rows[i] = block[j, 1:]
        else:
            # some line is not what its separators promised: parse those lines fully for a precise message
            for i in fast:
                parts = all_lines[las.lines[i] - 1].split()
                try:
                    _, numeric, _, _ = _split_laser(las.kind, parts, path, las.lines[i])
                    rows[i] = numeric
                except _Bad as exc:
                    rows[i] = exc
    keep = np.ones(len(rows), dtype=bool)
    out = np.empty((len(rows), width))
    slow = [i for i, r in enumerate(rows) if not isinstance(r, np.ndarray)]
    if len(slow) == len(rows) and not any(isinstance(r, _Bad) for r in rows):
        try:
            out = np.array(rows, dtype=float).reshape(len(rows), width)
            slow = []
        except ValueError:
            pass
    else:
        for i, r in enumerate(rows):
            if isinstance(r, np.ndarray):
                out[i] = r
    for i in slow:
        r = rows[i]
        try:
            if isinstance(r, _Bad):
                raise r
            out[i] = _floats(r, path, las.lines[i], las.kind, 2)
        except _Bad as exc:
            fail(las.kind, str(exc))
            keep[i] = False
    out = out[keep]
    badt = ~np.isfinite(out[:, -2]) if len(out) else np.zeros(0, dtype=bool)
    if badt.any():
        idx = np.flatnonzero(keep)[badt]
        for i in idx:
            fail(las.kind, f"{path}:{las.lines[i]}: {las.kind}: the ipc timestamp is not finite")
        keep[idx] = False
        out = out[~badt]
    pose_names = _POSE_FIELDS.get(las.kind, ())
    checks = [(0, n, "range", "range")] + [(n + j, n + j + 1, name, "pose") for j, name in enumerate(pose_names)]
    return _check_values(out, keep, las.lines, path, las.kind, checks, fail)


# the pose fields after the ranges of each laser line type, in the order of _split_laser's numeric tokens
_POSE_FIELDS = {
    "FLASER": ("x", "y", "theta", "odom_x", "odom_y", "odom_theta"),
    "RLASER": ("x", "y", "theta", "odom_x", "odom_y", "odom_theta"),
    "ROBOTLASER1": ("laser_x", "laser_y", "laser_theta", "robot_x", "robot_y", "robot_theta", "tv", "rv"),
    "ROBOTLASER2": ("laser_x", "laser_y", "laser_theta", "robot_x", "robot_y", "robot_theta", "tv", "rv"),
}
_ROW_FIELDS = {
    "ODOM": ("x", "y", "theta", "tv", "rv", "accel"),
    "TRUEPOS": ("true_x", "true_y", "true_theta", "odom_x", "odom_y", "odom_theta"),
}


#: the largest pose, odometry or velocity value a CARMEN line may hold (a float64 at 1e7 still resolves 2 nm)
MAX_POSE_VALUE = 1e7


def _check_values(
    out: np.ndarray,
    keep: np.ndarray,
    lines: list[int],
    path: Path,
    kind: str,
    checks: list[tuple[int, int, str, str]],
    fail: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Refuse rows whose values cannot be right: a range that is NaN or negative (ranges are metres >= 0,
    0 = no reading, +inf or the maximum = no return), a pose or velocity that is not finite. Each bad row is one
    ``fail`` naming the file, the line, the field and the value; with ``lenient`` the rows are dropped."""
    if not len(out):
        return out, keep
    bad = np.zeros(len(out), dtype=bool)
    for a, b, _, rule in checks:
        block = out[:, a:b]
        with np.errstate(invalid="ignore"):
            if rule == "range":
                bad |= (np.isnan(block) | (block < 0)).any(axis=1)
            else:
                bad |= (~np.isfinite(block) | (np.abs(block) > MAX_POSE_VALUE)).any(axis=1)
    if not bad.any():
        return out, keep
    kept = np.flatnonzero(keep)
    for r in np.flatnonzero(bad).tolist():
        line = lines[int(kept[r])]
        for a, b, name, rule in checks:
            block = out[r, a:b]
            with np.errstate(invalid="ignore"):
                if rule == "range":
                    wrong = np.isnan(block) | (block < 0)
                else:
                    wrong = ~np.isfinite(block) | (np.abs(block) > MAX_POSE_VALUE)
            if wrong.any():
                j = int(np.argmax(wrong))
                v = float(block[j])
                if rule == "range":
                    what = (
                        f"range of beam {j} is {v:g}; ranges are metres >= 0 (0 = no reading, the maximum "
                        "range = no return)"
                    )
                elif math.isfinite(v):
                    what = (
                        f"{name} is {v:g}, beyond +-{MAX_POSE_VALUE:g} (metres, radians, m/s: at such a value a "
                        "float64 cannot represent centimetre motion)"
                    )
                else:
                    what = f"{name} is {v:g}, not a finite number"
                fail(kind, f"{path}:{line}: {kind}: {what} (fix or delete the line; --lenient skips such lines)")
                break
    keep[kept[bad]] = False
    return out[~bad], keep


def _convert_rows(
    rows: list[list[str]], lines: list[int], path: Path, kind: str, lenient: bool, fail
) -> tuple[np.ndarray, np.ndarray]:
    """Token rows (equal lengths) to a float array in one conversion; a bad row is found only when needed."""
    width = len(rows[0]) if rows else 0
    try:
        arr = np.array(rows, dtype=float).reshape(len(rows), width)
        keep = np.ones(len(rows), dtype=bool)
    except ValueError:
        keep = np.ones(len(rows), dtype=bool)
        out = np.empty((len(rows), width))
        for i, (toks, ln) in enumerate(zip(rows, lines)):
            try:
                out[i] = _floats(toks, path, ln, kind, 2)
            except _Bad as exc:
                fail(kind, str(exc))
                keep[i] = False
        arr = out[keep]
    # stamps must be finite (the ipc timestamp is the second to last numeric column)
    if len(arr):
        badt = ~np.isfinite(arr[:, -2]) if kind not in ("ODOM", "TRUEPOS") else ~np.isfinite(arr[:, -1])
        if badt.any():
            idx = np.flatnonzero(keep)[badt]
            for i in idx[:1]:
                fail(kind, f"{path}:{lines[i]}: {kind}: the ipc timestamp is not finite")
            for i in idx[1:]:
                fail(kind, f"{path}:{lines[i]}: {kind}: the ipc timestamp is not finite")
            k2 = np.flatnonzero(keep)
            keep[k2[badt]] = False
            arr = arr[~badt]
    names = _ROW_FIELDS.get(kind, ())
    return _check_values(arr, keep, lines, path, kind, [(j, j + 1, nm, "pose") for j, nm in enumerate(names)], fail)


def _param_float(params: dict[str, str], name: str) -> float | None:
    v = params.get(name)
    if v is None:
        return None
    try:
        f = float(v)
    except ValueError:
        return None
    return f if math.isfinite(f) else None


def _saturation(ranges: np.ndarray) -> tuple[float, str]:
    """The no-return value of a log: a maximum that many readings share, far above the next value."""
    finite = ranges[np.isfinite(ranges)]
    if finite.size == 0:
        return math.inf, "no finite ranges"
    mx = float(finite.max())
    at_max = int((finite >= mx - 1e-9).sum())
    below = finite[finite < mx - 1e-9]
    nxt = float(below.max()) if below.size else 0.0
    if at_max >= 2 and (at_max >= 1e-4 * finite.size or mx - nxt > 1.0):
        return mx, f"data: {at_max} readings at the saturation value {mx:g} m (no return)"
    return float(np.nextafter(mx, math.inf)), "data: no saturation value (every reading is valid)"


def _mount_from_params(params: dict[str, str], side: str) -> tuple[float, float, float] | None:
    x = _param_float(params, f"robot_{side}laser_offset")
    y = _param_float(params, f"robot_{side}laser_side_offset")
    a = _param_float(params, f"robot_{side}laser_angular_offset")
    if x is None and y is None and a is None:
        return None
    return (x or 0.0, y or 0.0, a or 0.0)


def _mount_from_poses(odom: np.ndarray, laser_pose: np.ndarray) -> tuple[float, float, float] | None:
    rel = relative(odom, laser_pose)
    med = np.median(rel, axis=0)
    if np.all(np.abs(rel - med).max(axis=0) < 1e-3):
        return (float(med[0]), float(med[1]), float(wrap_angle(med[2])))
    return None  # the laser pose is not the odometry plus a fixed offset (e.g. corrected poses)


def _navscope_comment(line: str, events: list[Event], meta: dict[str, Any]) -> str | None:
    """Reads one of navscope's comment lines into ``events`` or ``meta``; returns what is wrong with an event
    that cannot be read (None otherwise: a comment of another shape is only a comment)."""
    tag, _, payload = line[2:].partition(" ")
    try:
        obj = jsonsafe.loads(payload)
    except ValueError:
        return "not a JSON object" if tag == "navscope-event" else None
    if tag == "navscope-event" and isinstance(obj, dict):
        try:
            events.append(Event.from_dict(obj))
        except KeyError as exc:
            return f"missing field {exc}"
        except (TypeError, ValueError) as exc:
            return str(exc)
    elif tag == "navscope-meta" and isinstance(obj, dict):
        meta.update(obj)
    return None


def read_carmen(path: str | Path, lenient: bool = False, topics: Any = None) -> Dataset:
    """Read a CARMEN log (plain or gzipped)."""
    path = Path(path)
    return parse_carmen_text(_read_text(path), path, lenient=lenient, topics=topics)


# ------------------------------------------------------------------------------------------------ writer
def write_carmen(ds: Dataset, path: str | Path) -> Path:
    """Write FLASER (+ ODOM, TRUEPOS) lines that CSM-style tools and this reader read.

    FLASER ``x y theta`` is the laser pose (odometry composed with the laser mount), ``odom_*`` the odometry,
    both interpolated to the scan times; ranges in millimetres, stamps in microseconds; invalid ranges are
    written as ``range_max`` (no return). The beam geometry and range limit go into PARAM lines
    (``laser_front_laser_fov``, ``laser_front_laser_resolution``, ``robot_front_laser_max``); tools that
    assume the FLASER convention (180 degrees from -90) misread other geometries. Events and the metadata
    that describe the data (world, world_name, seed, version, models, source, provenance) are kept in
    ``# navscope-...`` comment lines. A ``.gz`` name writes a gzipped log.
    """
    path = Path(path)
    if ds.scans is None or len(ds.scans) == 0:
        raise InputError(f"{path}: a CARMEN log needs laser scans; the dataset has none")
    for name, st in ds.streams().items():
        bad = ~np.isfinite(st.t)
        if bad.any() and name in ("scans", "odom", "ground_truth"):
            raise InputError(
                f"{path}: cannot write stream {name}: {int(bad.sum())} non-finite stamps (the first at "
                f"sample {int(np.argmax(bad))})"
            )
    s = ds.scans
    t0 = float(s.t[0])
    stamp = lambda t: f"{t:.6f} navscope {t - t0:.6f}"  # noqa: E731
    lines = _carmen_header(ds, s, stamp)
    records = _flaser_records(ds, s, stamp) + _odom_records(ds, stamp) + _truepos_records(ds, stamp)
    lines.extend(_interleaved(records))
    text = "\n".join(lines) + "\n"
    with atomic_path(path) as tmp:
        if path.name.lower().endswith(".gz"):
            with gzip.open(tmp, "wt", encoding="latin-1") as fh:
                fh.write(text)
        else:
            tmp.write_text(text, encoding="latin-1")
    return path


def _carmen_header(ds: Dataset, s: Scans, stamp: Callable[[float], str]) -> list[str]:
    """The comment lines (format, navscope metadata and events) and the PARAM lines of the beam geometry."""
    lines: list[str] = []
    lines.append(f"# CARMEN log written by navscope {__version__}")
    lines.append(
        "# FLASER num_readings [range_readings] x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp"
    )
    lines.append("# ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp")
    lines.append(
        "# TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp"
    )
    keep_meta = {
        k: ds.meta[k]
        for k in ("world_name", "seed", "version", "models", "source", "world", "provenance")
        if k in ds.meta
    }
    lines.append("# navscope-meta " + to_json(keep_meta))
    for e in ds.events:
        lines.append("# navscope-event " + to_json(e.to_dict()))
    mount = ds.laser_mount
    fov = s.angle_increment * (s.n_beams - 1)
    t0 = float(s.t[0])
    lines.append(f"PARAM laser_front_laser_fov {math.degrees(fov):.9g} {stamp(t0)}")
    lines.append(f"PARAM laser_front_laser_resolution {math.degrees(s.angle_increment):.9g} {stamp(t0)}")
    lines.append(f"PARAM robot_front_laser_max {_fill(s):.9g} {stamp(t0)}")
    lines.append(f"PARAM robot_frontlaser_offset {mount[0]:.9g} {stamp(t0)}")
    lines.append(f"PARAM robot_frontlaser_side_offset {mount[1]:.9g} {stamp(t0)}")
    lines.append(f"PARAM robot_frontlaser_angular_offset {mount[2]:.9g} {stamp(t0)}")
    if abs(s.angle_min + 0.5 * fov) > 1e-6:
        lines.append(f"# warning: the scan is not symmetric (angle_min {s.angle_min:.9g} rad); FLASER assumes -fov/2")
    return lines


def _fill(s: Scans) -> float:
    """What an invalid range is written as: the range limit (no return)."""
    return s.range_max if math.isfinite(s.range_max) else 0.0


#: (time, kind order, line): ODOM 0, TRUEPOS 1, FLASER 2 (kept stable per kind)
_Record = tuple[float, int, str]


def _flaser_records(ds: Dataset, s: Scans, stamp: Callable[[float], str]) -> list[_Record]:
    n = s.n_beams
    if ds.odom is not None and len(ds.odom) >= 1:
        odom = _interp_poses(ds.odom.t, ds.odom.poses, s.t)
    else:
        odom = np.zeros((len(s), 3))
    laser = compose(odom, np.asarray(ds.laser_mount))
    r = np.array(s.ranges, dtype=float)
    r[~s.valid_mask()] = _fill(s)
    rows = np.column_stack([r, laser, odom])
    fmt = f"FLASER {n:d} " + " ".join(["%.3f"] * n) + " %.6f %.6f %.6f %.6f %.6f %.6f"
    return [(float(s.t[k]), 2, (fmt % tuple(rows[k])) + " " + stamp(float(s.t[k]))) for k in range(len(s))]


def _odom_records(ds: Dataset, stamp: Callable[[float], str]) -> list[_Record]:
    if ds.odom is None:
        return []
    o = ds.odom
    tv = o.extra.get("vx", np.zeros(len(o)))
    rv = o.extra.get("wz", np.zeros(len(o)))
    out = []
    for k in range(len(o)):
        x, y, th = o.poses[k]
        line = f"ODOM {x:.6f} {y:.6f} {th:.6f} {tv[k]:.6f} {rv[k]:.6f} 0.000000 {stamp(float(o.t[k]))}"
        out.append((float(o.t[k]), 0, line))
    return out


def _truepos_records(ds: Dataset, stamp: Callable[[float], str]) -> list[_Record]:
    if ds.ground_truth is None:
        return []
    g = ds.ground_truth
    go = _interp_poses(ds.odom.t, ds.odom.poses, g.t) if ds.odom is not None and len(ds.odom) else np.zeros((len(g), 3))
    out = []
    for k in range(len(g)):
        x, y, th = g.poses[k]
        ox, oy, oth = go[k]
        line = f"TRUEPOS {x:.6f} {y:.6f} {th:.6f} {ox:.6f} {oy:.6f} {oth:.6f} {stamp(float(g.t[k]))}"
        out.append((float(g.t[k]), 1, line))
    return out


def _interleaved(records: list[_Record]) -> list[str]:
    """The lines interleaved by time, each stream keeping its own order (a running maximum is monotone within
    a stream)."""
    merged: list[tuple[float, int, int, str]] = []
    for kind in (0, 1, 2):
        sub = [rec for rec in records if rec[1] == kind]
        ts = np.array([rec[0] for rec in sub])
        key = np.maximum.accumulate(ts) if ts.size else ts
        merged.extend((key[i], kind, i, sub[i][2]) for i in range(len(sub)))
    merged.sort(key=lambda m: (m[0], m[1], m[2]))
    return [m[3] for m in merged]


def _interp_poses(t: np.ndarray, poses: np.ndarray, at: np.ndarray) -> np.ndarray:
    order = np.argsort(t, kind="stable")
    th = np.unwrap(poses[:, 2])
    if len(t) == 1:
        return np.repeat(poses[:1], len(at), axis=0)
    x = np.interp(at, t[order], poses[order, 0])
    y = np.interp(at, t[order], poses[order, 1])
    a = np.interp(at, t[order], th[order])
    return np.column_stack([x, y, wrap_angle(a)])
