"""The run directory (docs/architecture.md 3.4): the names of its files, its one writer and its one reader.

```
RUN/run.json                        what ran: dataset, config, versions, timings_s, laser_mount, events, t0_s
RUN/trajectories/<solution>.tum     body poses, anchored at the ground-truth pose at each solution's first stamp
RUN/diagnostics/<solution>.parquet  VO: one row per scan pair (the core's columns + t, t_prev, weak_world_x/y)
RUN/iterations/<solution>.parquet   VO: one row per scan pair and ICP iteration (+ t)
RUN/scans.npz                       the raw scans, so that later stages need not reopen the dataset
RUN/imu.npz                         optional, when the dataset has an IMU: t (N,), gyro (N, 3) rad/s, accel (N, 3)
                                    m/s^2 in the body frame, so that the singularity detector's scan-plane tilt
                                    needs no dataset either (run.json "imu": "imu.npz", else null)
RUN/evaluation.json, RUN/errors/    navscope evaluate;  RUN/reference/  navscope reference
RUN/singularities.json              navscope singularities;  RUN/analysis/  navscope analyze
RUN/figures/, RUN/report.html       the figures stage, navscope report
```

Writing: :class:`RunWriter` writes the parts of a new run into a staging folder (``navscope.nav.run_solutions``
drives it; run.json carries the layout's ``format_version``, :data:`RUN_FORMAT_VERSION`) and :func:`install_run`
puts the complete run in place of an earlier one; :func:`write_table` is the one Parquet writer.

Reading: :class:`RunDir`, the one run object, knows the layout (every path) and has one accessor per artifact,
read when first asked for and then kept, so that the stages of one process (``navscope.run.pipeline``) read the
run once: ``run`` (run.json through :func:`read_run_json`, which refuses another layout version),
``trajectories``, ``diagnostics``, ``iterations``, ``scans``, ``imu``, ``events``, and the later stages'
``evaluation``, ``errors``, ``reference`` (parsed by the reader their stage registers, :func:`register_reader`),
``singularities``, ``analysis``, ``figures``, ``report``. :func:`load_run` is a RunDir with the run stage's
artifacts read.

Everything is optional except run.json: a run without ground truth has no ``ground-truth`` trajectory, a run
without VO has no diagnostics, a run of a dataset without IMU has no ``imu.npz``. Missing pieces come back as
``None`` or empty; malformed ones raise ``InputError`` naming the file and what is wrong.
"""

from __future__ import annotations

import fcntl
import importlib
import json
import os
import re
import shutil
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import numpy as np

from navscope.base import jsonsafe
from navscope.base.atomic import atomic_path, temp_sibling, write_text
from navscope.base.jsonsafe import json_safe
from navscope.base.safepath import check_name
from navscope.dataset import Event, Imu, Scans
from navscope.errors import InputError, NavscopeError
from navscope.trajectory import Trajectory, TrajectoryFormatError, poses_at_stamps, read_tum, write_tum

__all__ = [
    "DIAGNOSTICS",
    "IMU",
    "ITERATIONS",
    "RUN_DIRS",
    "MODEL",
    "RUN_FILES",
    "RUN_JSON",
    "SCANS",
    "TRAJECTORIES",
    "RUN_FORMAT_VERSION",
    "ARTIFACT_OWNERS",
    "EVALUATION",
    "ERRORS",
    "REFERENCE",
    "SINGULARITIES",
    "FIGURES",
    "REPORT",
    "ANALYSIS",
    "RunData",
    "RunDir",
    "RunWriter",
    "register_reader",
    "check_run_target",
    "install_run",
    "is_run_entry",
    "recover_install",
    "run_lock",
    "load_run",
    "read_npz",
    "mount_document",
    "mount_of",
    "read_run_json",
    "failed_solutions",
    "read_table",
    "remove_tree",
    "savez",
    "write_table",
]

# ------------------------------------------------------------------------------------------ names
#: the layout's version, written in run.json (``format_version``); a run of another version is refused with the
#: command that writes it again (:func:`read_run_json`). 1: the first versioned layout (docs/architecture.md 3.4)
RUN_FORMAT_VERSION = 1
RUN_JSON = "run.json"
TRAJECTORIES = "trajectories"  #: <solution>.tum
DIAGNOSTICS = "diagnostics"  #: <solution>.parquet
ITERATIONS = "iterations"  #: <solution>.parquet
SCANS = "scans.npz"
IMU = "imu.npz"
EVALUATION = "evaluation.json"  #: navscope evaluate
ERRORS = "errors"  #: <solution>.parquet, navscope evaluate
REFERENCE = "reference"  #: navscope reference (navscope.reference)
SINGULARITIES = "singularities.json"  #: navscope singularities
FIGURES = "figures"  #: the figures stage
REPORT = "report.html"  #: navscope report
ANALYSIS = "analysis"  #: navscope analyze on a run
ANALYSIS_SUMMARY = "summary.json"  #: analysis/summary.json
#: compare-model's comparison of the run's log with a real one (``navscope compare-model ... --out RUN/model``)
MODEL = "model"
# What a run directory holds, from the run and the later stages: rewriting a run replaces all of it, so that
# no trajectory of an earlier run (which evaluate_run would pick up) or stale result outlives it.
RUN_FILES = (RUN_JSON, SCANS, IMU, EVALUATION, SINGULARITIES, REPORT)
RUN_DIRS = (TRAJECTORIES, DIAGNOSTICS, ITERATIONS, ERRORS, FIGURES, REFERENCE, MODEL)


# ------------------------------------------------------------------------------------------ writer
def savez(path: Path, **arrays: Any) -> None:
    """``numpy.savez_compressed`` written atomically."""
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)


def write_table(columns: Mapping[str, Any], path: Path) -> None:
    """Write equal-length columns as a parquet file (object columns as strings): the one Parquet writer."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    n = None
    for k, v in columns.items():
        a = np.asarray(v)
        if a.ndim != 1:
            raise NavscopeError(f"{path.name}: column {k!r} is not one-dimensional (shape {a.shape})")
        if n is None:
            n = a.shape[0]
        elif a.shape[0] != n:
            raise NavscopeError(f"{path.name}: column {k!r} has {a.shape[0]} rows, others {n}")
        if a.dtype.kind in "OUS":
            a = a.astype(str)
        arrays[str(k)] = pa.array(a)
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(arrays), tmp)


class RunWriter:
    """Writes the parts of a run into ``root``, a new folder (the staging folder of :func:`install_run`)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        for sub in (TRAJECTORIES, DIAGNOSTICS, ITERATIONS):
            (self.root / sub).mkdir(parents=True, exist_ok=True)

    def scans(self, sc: Scans) -> None:
        """RUN/scans.npz: stamps, ranges (float32) and the scan geometry."""
        savez(
            self.root / SCANS,
            t=sc.t,
            ranges=sc.ranges.astype(np.float32),
            angle_min=np.float64(sc.angle_min),
            angle_increment=np.float64(sc.angle_increment),
            range_min=np.float64(sc.range_min),
            range_max=np.float64(sc.range_max),
        )

    def imu(self, im: Imu) -> str:
        """RUN/imu.npz; returns its name, for run.json's ``imu``."""
        savez(
            self.root / IMU,
            t=np.asarray(im.t, dtype=np.float64),
            gyro=np.asarray(im.gyro, dtype=np.float64),
            accel=np.asarray(im.accel, dtype=np.float64),
        )
        return IMU

    def trajectory(self, traj: Trajectory, name: str) -> None:
        """RUN/trajectories/<name>.tum."""
        write_tum(traj, self.root / TRAJECTORIES / f"{name}.tum")

    def diagnostics(self, name: str, columns: Mapping[str, Any]) -> None:
        """RUN/diagnostics/<name>.parquet: one row per step."""
        write_table(columns, self.root / DIAGNOSTICS / f"{name}.parquet")

    def iterations(self, name: str, columns: Mapping[str, Any]) -> None:
        """RUN/iterations/<name>.parquet: one row per step and iteration."""
        write_table(columns, self.root / ITERATIONS / f"{name}.parquet")

    def run_json(self, run: Mapping[str, Any]) -> None:
        """RUN/run.json (written last: a run directory with run.json is complete), with the layout's
        ``format_version`` (:data:`RUN_FORMAT_VERSION`) first."""
        doc = {"format_version": RUN_FORMAT_VERSION, **{k: v for k, v in run.items() if k != "format_version"}}
        write_text(self.root / RUN_JSON, json.dumps(json_safe(doc), indent=2))


def is_run_entry(name: str) -> bool:
    """Whether ``name`` (an entry of a run directory) is the run's own (:data:`RUN_FILES`, :data:`RUN_DIRS`):
    replaced as a whole when the run is written again; every other entry is the folder's own and is kept."""
    return name in RUN_FILES or name in RUN_DIRS


def check_run_target(out: Path) -> None:
    """Refuse ``out`` when it is a file, lies below a file, or is a non-empty folder that is not a run (no
    run.json): writing a run there would replace the user's own ``figures/``, ``report.html``, ... ."""
    if os.path.lexists(out) and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder; give a new or existing run directory for --out")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{out}: {parent} is a file, not a folder; give another --out")
            break
    if out.is_dir() and not (out / RUN_JSON).is_file():
        try:
            entries = sorted(p.name for p in out.iterdir())
        except OSError as exc:
            raise InputError(f"{out}: cannot list the folder ({exc.strerror or exc})") from None
        if entries:
            shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
            raise InputError(
                f"{out}: a folder that is not a navscope run (no {RUN_JSON}; it holds {shown}); a run would "
                "replace such files: give a new or empty folder, or an earlier run, for --out"
            )


def _leftovers(out: Path, tag: str) -> list[Path]:
    """The staging (``new``) or set-aside (``old``) folders an interrupted install of ``out`` left next to it."""
    suffix = out.suffix
    pat = re.compile(rf"^\.{re.escape(out.name)}\.{tag}-[0-9a-f]{{8}}{re.escape(suffix)}$")
    try:
        return sorted(p for p in out.parent.iterdir() if pat.match(p.name) and p.is_dir() and not p.is_symlink())
    except OSError:
        return []


def recover_install(out: Path) -> list[str]:
    """Finish or undo an install of ``out`` that was interrupted (a kill, a power cut), under the run's lock;
    returns what was done, one sentence each (the run's warnings).

    - an earlier run set aside (``.OUT.old-*``) while ``out`` is missing: the interruption fell between the two
      renames of :func:`install_run`; the earlier run is put back;
    - an earlier run set aside while ``out`` holds the new one: its entries that are the folder's own (not
      the run's) are moved into ``out`` (where the new run has no entry of that name), the rest is deleted;
    - a staging folder (``.OUT.new-*``): the run that was writing it is gone; the folder's own entries an
      install had moved into it go back into ``out``, the rest is deleted."""
    done: list[str] = []
    for old in _leftovers(out, "old"):
        if not os.path.lexists(out):
            os.rename(old, out)
            done.append(f"{out}: restored the earlier run from {old.name}, left by an interrupted `navscope run`")
            continue
        kept = []
        for p in sorted(old.iterdir()):
            if not is_run_entry(p.name) and not os.path.lexists(out / p.name):
                os.rename(p, out / p.name)
                kept.append(p.name)
        remove_tree(old)
        done.append(
            f"{out}: finished an interrupted install (removed {old.name}"
            + (f"; moved back the folder's own {', '.join(kept)}" if kept else "")
            + ")"
        )
    for new in _leftovers(out, "new"):
        kept = []
        if out.is_dir():  # the folder's own files an install had moved into its stage go back first
            for p in sorted(new.iterdir()):
                if not is_run_entry(p.name) and not os.path.lexists(out / p.name):
                    os.rename(p, out / p.name)
                    kept.append(p.name)
        remove_tree(new)
        done.append(
            f"{out}: removed {new.name}, the unfinished run of an interrupted `navscope run`"
            + (f" (moved back the folder's own {', '.join(kept)})" if kept else "")
        )
    return done


@contextmanager
def run_lock(out: Path) -> Iterator[Path]:
    """Hold the lock of run directory ``out`` (``.OUT.lock`` next to it, an exclusive ``flock``) for the whole
    of a run: a second ``navscope run`` into the same ``out`` is refused at once (InputError) instead of
    interleaving its install with this one's. The lock file is removed on release (a waiter that opened the
    removed file notices it and opens the new one)."""
    lock = out.parent / f".{out.name}.lock"
    out.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(
                f"{out}: another `navscope run` is writing this run directory (lock {lock.name}); wait for it to "
                "finish or give another --out"
            ) from None
        except OSError:
            os.close(fd)
            raise
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file as we opened it: take the lock of the new one
    try:
        yield lock
    finally:
        with suppress(OSError):
            os.unlink(lock)
        os.close(fd)


def install_run(stage: Path, out: Path) -> None:
    """Put the complete run in ``stage`` at ``out``, with a constant number of renames; call it under
    :func:`run_lock` after :func:`recover_install`.

    A new (or empty) ``out`` is the renamed stage (one rename). Over an earlier run: (1) the entries of
    ``out`` that are the folder's own (:func:`is_run_entry` false: notes of the user, ``analysis/``) are moved
    into the stage, (2) the whole of ``out`` is renamed aside (``.OUT.old-*``), (3) the stage renamed to
    ``out``, (4) what was set aside deleted. Steps 2 and 3 are the two renames that swap the runs; an
    interruption anywhere leaves a state :func:`recover_install` finishes or undoes on the next run (the
    earlier run whole, or the new one whole with the folder's own files); a failure in step 1 or 2 moves the
    folder's own files back and leaves the earlier run as it was.

    Which entries are the run's is :data:`RUN_FILES` and :data:`RUN_DIRS`; a new kind of run content (a
    folder ``reference/``, say) is added there, and nothing here changes.
    """
    out = Path(out)
    if not out.exists() or (out.is_dir() and not any(out.iterdir())):
        out.parent.mkdir(parents=True, exist_ok=True)
        os.rename(stage, out)  # over an empty folder too
        return
    own = [p.name for p in sorted(out.iterdir()) if not is_run_entry(p.name) and not (stage / p.name).exists()]
    moved: list[str] = []
    old = temp_sibling(out, "old")
    try:
        for name in own:
            os.rename(out / name, stage / name)
            moved.append(name)
        os.rename(out, old)
    except BaseException:
        for name in reversed(moved):
            with suppress(OSError):
                os.rename(stage / name, out / name)
        raise
    try:
        os.rename(stage, out)
    except BaseException:
        os.rename(old, out)  # the earlier run back (the folder's own files are in the stage: move them too)
        for name in reversed(moved):
            with suppress(OSError):
                os.rename(stage / name, out / name)
        raise
    remove_tree(old)


def remove_tree(p: Path) -> None:
    """Remove a folder or a file, quietly (a staging folder, an earlier run moved aside)."""
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    elif os.path.lexists(p):
        with suppress(OSError):
            p.unlink()


# ------------------------------------------------------------------------------------------ reader


def mount_document(mount: Any) -> dict[str, float]:
    """A laser mount (x m, y m, yaw rad) as run.json writes it: ``{x_m, y_m, yaw_deg}``."""
    x, y, yaw = (float(v) for v in np.asarray(mount, dtype=float).reshape(3))
    return {"x_m": x, "y_m": y, "yaw_deg": float(np.degrees(yaw))}


def mount_of(run: Mapping[str, Any], source: str | Path = RUN_JSON) -> tuple[float, float, float]:
    """run.json's ``laser_mount`` ``{x_m, y_m, yaw_deg}`` as (x m, y m, yaw rad), (0, 0, 0) when absent; an
    InputError names ``source`` when it is not three finite numbers."""
    m = run.get("laser_mount")
    if m is None:
        return (0.0, 0.0, 0.0)
    try:
        if not isinstance(m, Mapping):
            raise TypeError
        x, y, yaw_deg = (float(m[k]) for k in ("x_m", "y_m", "yaw_deg"))
    except (KeyError, TypeError, ValueError):
        raise InputError(
            f"{source}: 'laser_mount' must be {{x_m, y_m, yaw_deg}} of finite numbers (got {m!r})"
        ) from None
    if not all(np.isfinite((x, y, yaw_deg))):
        raise InputError(f"{source}: 'laser_mount' must be {{x_m, y_m, yaw_deg}} of finite numbers (got {m!r})")
    return (x, y, float(np.radians(yaw_deg)))


#: run.json fields an older navscope wrote without their units, and their names now
RUN_JSON_RENAMED = {"t0": "t0_s", "timings": "timings_s"}


def read_run_json(run_dir: str | Path) -> dict:
    """``RUN/run.json`` as a dict; an InputError names the file and what is wrong (no such folder, no run.json,
    invalid JSON with its line, not an object, ``solutions`` not a list of names). A run of another layout
    version than :data:`RUN_FORMAT_VERSION` (``format_version``; a run written before the layout had a version
    has none) is refused with the command that writes the run again, as is a run.json whose fields do not name
    their units (``t0``, ``timings``, ``laser_mount`` as a list with the yaw in radians, ``events`` with
    ``t_start``/``t_end`` and the pose in radians; now ``t0_s``, ``timings_s``, ``laser_mount``
    ``{x_m, y_m, yaw_deg}``, events as :meth:`navscope.dataset.Event.to_dict` writes them): every later stage
    would otherwise misread its layout, clock, mount or events. (A dataset file's events of the older form are
    still read: datasets outlive a version.)"""
    run_dir = Path(run_dir)
    rj = run_dir / RUN_JSON
    if not rj.is_file():
        why = "write one with `navscope run`" if run_dir.is_dir() else "no such folder"
        raise InputError(f"{rj}: missing; {run_dir} is not a run directory ({why})")
    try:
        meta = jsonsafe.loads(rj.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{rj}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{rj}: not valid JSON (not UTF-8 text: {exc.reason})") from None
    except ValueError as exc:
        raise InputError(f"{rj}: not a run.json navscope wrote ({exc})") from None
    if not isinstance(meta, dict):
        raise InputError(f"{rj}: expected a JSON object")
    sols = meta.get("solutions", [])
    if not isinstance(sols, list) or not all(isinstance(s, str) for s in sols):
        raise InputError(f"{rj}: 'solutions' must be a list of names")
    for s in sols:  # each names files of the run (trajectories/<name>.tum, ...): never a path
        check_name(s, "'solutions': solution", rj)
    _check_run_format(meta, rj, run_dir)
    return meta


def _check_run_format(meta: dict, rj: Path, run_dir: Path) -> None:
    """Refuse a run.json of another layout version, or with fields of an older navscope (:func:`read_run_json`),
    naming the command that writes the run again."""
    ds = meta.get("dataset") if isinstance(meta.get("dataset"), str) else "DATASET"
    again = f"write the run again (`navscope run {ds} --out {run_dir}`)"
    version = meta.get("format_version")
    if version != RUN_FORMAT_VERSION:
        if isinstance(version, int) and not isinstance(version, bool) and version > RUN_FORMAT_VERSION:
            raise InputError(
                f"{rj}: a run of a newer navscope (run format {version}; this navscope reads format "
                f"{RUN_FORMAT_VERSION}); use that navscope, or {again}"
            )
        got = "no 'format_version'" if version is None else f"'format_version' {version!r}"
        raise InputError(f"{rj}: a run of an older navscope ({got}; now run format {RUN_FORMAT_VERSION}); {again}")
    old = [k for k, new in RUN_JSON_RENAMED.items() if k in meta and new not in meta]
    if isinstance(meta.get("laser_mount"), list):
        old.append("laser_mount")
    evs = meta.get("events")
    if isinstance(evs, list) and any(isinstance(e, dict) and "t_start" in e and "t_start_s" not in e for e in evs):
        old.append("events")
    if old:
        raise InputError(
            f"{rj}: a run of an older navscope (fields {', '.join(repr(k) for k in old)} without their units; now "
            f"'t0_s', 'timings_s', 'laser_mount' {{x_m, y_m, yaw_deg}}, events with 't_start_s', 't_end_s', 'pose' "
            f"{{x_m, y_m, theta_deg}}, 'magnitude_unit'); {again}"
        )


def failed_solutions(run_dir: str | Path) -> dict[str, str]:
    """The solutions of a run that failed (run.json ``solution_status``): name -> error message."""
    status = read_run_json(run_dir).get("solution_status") or {}
    return {str(n): str(s.get("error") or "") for n, s in status.items() if s.get("status") == "failed"}


def read_table(
    path: Path, required: tuple[str, ...] = (), numeric: tuple[str, ...] | str = ()
) -> dict[str, np.ndarray]:
    """A Parquet table of the run directory as a dict of numpy column arrays: the one Parquet reader.

    ``required`` columns must be present; ``numeric`` ones (when present; ``"all"`` for every column) must hold
    numbers. An InputError names the file and what is wrong (missing, unreadable, a column missing or of the
    wrong type)."""
    if not Path(path).is_file():
        raise InputError(f"{path}: missing; write the run again (`navscope run`, then `navscope evaluate`)")
    import pyarrow.parquet as pq
    import pyarrow.types as pat

    try:
        # ParquetFile, not read_table: read_table goes through pyarrow.dataset, whose import (pandas with it)
        # costs more than reading a run's tables
        with pq.ParquetFile(path) as pf:
            schema = pf.schema_arrow
            names = list(schema.names)
            missing = [c for c in required if c not in names]
            if missing:
                raise InputError(
                    f"{path}: column(s) {', '.join(missing)} missing (columns: "
                    f"{', '.join(names) or 'none'}); not a table navscope wrote, write it again"
                )
            for c in names if numeric == "all" else numeric:
                if c in names:
                    typ = schema.field(c).type
                    if not (pat.is_floating(typ) or pat.is_integer(typ) or pat.is_boolean(typ) or pat.is_null(typ)):
                        raise InputError(f"{path}: column {c!r} holds {typ}, not numbers; write the table again")
            # a large table a few columns at a time: Arrow's buffers of those columns at most beside the arrays
            # made (a million-row diagnostics table read whole held twice its arrays in Arrow's pool, which
            # keeps freed pages); a small one at once (each read has its own cost)
            rows = pf.metadata.num_rows
            step = len(names) if rows * len(names) <= _WHOLE_TABLE_VALUES else max(1, _WHOLE_TABLE_VALUES // rows)
            out: dict[str, np.ndarray] = {}
            for k in range(0, len(names), step):
                part = pf.read(columns=names[k : k + step])
                for name in part.column_names:
                    out[name] = _column_array(part.column(name))
                del part
            if step < len(names):
                _release_arrow_memory()
    except InputError:
        raise
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise InputError(f"{path}: not a readable parquet file ({exc})") from None
    return out


#: a table of at most this many values is read at once, a larger one that many values at a time
_WHOLE_TABLE_VALUES = 4_000_000


def _release_arrow_memory() -> None:
    """Hand the pages Arrow's allocator keeps after a read back to the system."""
    import pyarrow as pa

    pa.default_memory_pool().release_unused()


def _column_array(col: Any) -> np.ndarray:
    """A Parquet column as a numpy array: numbers and booleans without nulls straight from the Arrow buffers,
    strings as an object array, anything else through pyarrow's own conversion (which imports pandas, a cost
    larger than reading a run's tables)."""
    import pyarrow.types as pat

    arr = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
    typ, n, off = arr.type, len(arr), arr.offset
    if arr.null_count == 0 and (pat.is_floating(typ) or pat.is_integer(typ)):
        kind = "f" if pat.is_floating(typ) else ("i" if pat.is_signed_integer(typ) else "u")
        dt = np.dtype(f"{kind}{typ.bit_width // 8}")
        return np.frombuffer(arr.buffers()[1], dtype=dt, count=n, offset=off * dt.itemsize).copy()
    if arr.null_count == 0 and pat.is_boolean(typ):
        bits = np.unpackbits(np.frombuffer(arr.buffers()[1], dtype=np.uint8), bitorder="little")
        return bits[off : off + n].astype(bool)
    if pat.is_string(typ) or pat.is_large_string(typ):
        # one Python string per distinct value (a termination reason repeats over a million rows; pyarrow's
        # dictionary_encode would import pyarrow.compute, which costs more than reading a run's tables)
        seen: dict[Any, Any] = {}
        out = np.empty(len(arr), dtype=object)
        out[:] = [seen.setdefault(v, v) for v in arr.to_pylist()]
        return out
    return np.asarray(arr.to_numpy(zero_copy_only=False))


def read_npz(path: Path, what: str = "npz archive") -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file of the run directory (scans.npz, imu.npz); an InputError names the file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # numpy raises several types for a bad archive
        raise InputError(f"{path}: not a {what} ({exc})") from None


# ------------------------------------------------------------------------------------------ the run object
#: artifact -> the module that writes it and owns its schema (the reader it registers with
#: :func:`register_reader`); :class:`RunDir` imports the owner when the artifact is first asked for
ARTIFACT_OWNERS = {
    "evaluation": "navscope.evaluate.schema",
    "errors": "navscope.evaluate.schema",
    "reference": "navscope.reference.read",
    "singularities": "navscope.singularity.records",
}
_READERS: dict[str, Callable[[RunDir], Any]] = {}


def register_reader(artifact: str, read: Callable[[RunDir], Any]) -> None:
    """Register ``read(run_dir) -> content``, the reader of ``artifact`` (a key of :data:`ARTIFACT_OWNERS`),
    from the stage that writes it: the stage owns the schema, the run directory only the name."""
    if artifact not in ARTIFACT_OWNERS:
        raise ValueError(f"unknown run artifact {artifact!r}; known: {', '.join(ARTIFACT_OWNERS)}")
    _READERS[artifact] = read


def _reader(artifact: str) -> Callable[[RunDir], Any]:
    if artifact not in _READERS:
        importlib.import_module(ARTIFACT_OWNERS[artifact])  # the owner registers its reader on import
    return _READERS[artifact]


class RunDir:
    """One run directory (docs/architecture.md 3.4): its layout, and every artifact read once, when first asked
    for, then kept (``rd.run``, ``rd.trajectories``, ``rd.evaluation``, ...).

    The run stage's artifacts (run.json, trajectories/, diagnostics/, iterations/, scans.npz, imu.npz) are
    parsed here, beside :class:`RunWriter` that writes them; a later stage's artifact is parsed by the reader
    that stage registers (:data:`ARTIFACT_OWNERS`); singularities.json by :func:`read_singularities`. A stage
    that writes an artifact hands the new content to the object (:meth:`put`), so that the stages after it in
    the same process do not read it back. Missing pieces are ``None`` or empty; malformed ones raise
    ``InputError`` naming the file and what is wrong."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._cache: dict[str, Any] = {}

    @classmethod
    def of(cls, run: str | Path | RunDir) -> RunDir:
        """``run`` as a :class:`RunDir`: the object itself, or a new one for a path."""
        return run if isinstance(run, RunDir) else cls(run)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __fspath__(self) -> str:
        return str(self.path)

    # -------------------------------------------------------------------- layout
    @property
    def run_json_path(self) -> Path:
        return self.path / RUN_JSON

    def trajectory_path(self, name: str) -> Path:
        return self.path / TRAJECTORIES / f"{name}.tum"

    def diagnostics_path(self, name: str) -> Path:
        return self.path / DIAGNOSTICS / f"{name}.parquet"

    def iterations_path(self, name: str) -> Path:
        return self.path / ITERATIONS / f"{name}.parquet"

    def errors_path(self, name: str) -> Path:
        return self.path / ERRORS / f"{name}.parquet"

    @staticmethod
    def errors_entry(name: str) -> str:
        """How evaluation.json names the error series of solution ``name`` (relative to the run)."""
        return f"{ERRORS}/{name}.parquet"

    @property
    def trajectories_dir(self) -> Path:
        return self.path / TRAJECTORIES

    @property
    def scans_path(self) -> Path:
        return self.path / SCANS

    @property
    def imu_path(self) -> Path:
        return self.path / IMU

    @property
    def evaluation_path(self) -> Path:
        return self.path / EVALUATION

    @property
    def errors_dir(self) -> Path:
        return self.path / ERRORS

    @property
    def reference_dir(self) -> Path:
        return self.path / REFERENCE

    @property
    def singularities_path(self) -> Path:
        return self.path / SINGULARITIES

    @property
    def figures_dir(self) -> Path:
        return self.path / FIGURES

    @property
    def report_path(self) -> Path:
        return self.path / REPORT

    @property
    def analysis_dir(self) -> Path:
        return self.path / ANALYSIS

    @property
    def model_dir(self) -> Path:
        return self.path / MODEL

    def is_run(self) -> bool:
        """Whether the folder holds a run (its run.json)."""
        return self.path.is_dir() and self.run_json_path.is_file()

    # -------------------------------------------------------------------- the cache
    def _get(self, key: str, load: Callable[[], Any]) -> Any:
        if key not in self._cache:
            self._cache[key] = load()
        return self._cache[key]

    def put(self, artifact: str, content: Any) -> None:
        """Keep ``content`` as ``artifact``'s, written by a stage of this process (``evaluation``,
        ``singularities``, ...): the later stages take it from here instead of reading the file back."""
        self._cache[artifact] = content

    def forget(self, *artifacts: str) -> None:
        """Drop what was read of ``artifacts`` (all when none is named): read again when next asked for."""
        for k in artifacts or tuple(self._cache):
            self._cache.pop(k, None)

    def load(self) -> RunDir:
        """Read the run stage's artifacts now (run.json, trajectories, diagnostics, scans, IMU, event log), so
        that a malformed one is refused before a stage writes anything; returns the object."""
        _ = self.run, self.trajectories, self.diagnostics, self.scans, self.imu, self.events
        return self

    # -------------------------------------------------------------------- the run stage's artifacts
    @property
    def run(self) -> dict[str, Any]:
        """run.json (3.4.1), checked by :func:`read_run_json`."""
        return self._get("run", lambda: read_run_json(self.path))

    @property
    def trajectory_files(self) -> dict[str, Trajectory]:
        """Every trajectories/<name>.tum as written (file order, stamps as they are; a file without a pose is
        an empty trajectory), by name, sorted by name."""
        return self._get("trajectory_files", self._read_trajectories)

    def _read_trajectories(self) -> dict[str, Trajectory]:
        out: dict[str, Trajectory] = {}
        if self.trajectories_dir.is_dir():
            for p in sorted(self.trajectories_dir.glob("*.tum")):
                out[p.stem] = _read_trajectory(p)
        return out

    def listed_trajectories(self) -> dict[str, Trajectory]:
        """The trajectories of run.json's ``solutions`` in run order, then any other file of trajectories/ (file
        order, as written); an InputError names a listed solution whose file is missing."""
        files = self.trajectory_files
        for name in self.run.get("solutions", []):
            if name not in files:
                raise InputError(
                    f"{self.trajectory_path(name)}: missing trajectory of solution {name!r} listed in "
                    f"{self.run_json_path}"
                )
        names = list(self.run.get("solutions", [])) + [n for n in files if n not in self.run.get("solutions", [])]
        return {n: files[n] for n in names}

    @property
    def trajectories(self) -> dict[str, Trajectory]:
        """The trajectories in time order (duplicate stamps dropped), by name."""
        return self._get("trajectories", self._time_ordered)

    def _time_ordered(self) -> dict[str, Trajectory]:
        out: dict[str, Trajectory] = {}
        for name, tr in self.trajectory_files.items():
            order = np.argsort(tr.t, kind="stable")
            keep = np.concatenate([[True], np.diff(tr.t[order]) > 0]) if len(tr) else np.zeros(0, bool)
            idx = order[keep]
            out[name] = Trajectory(tr.t[idx], tr.poses[idx], name=name)
        return out

    @property
    def file_order(self) -> dict[str, Trajectory]:
        """The trajectories in file order (acquisition order) whose stamps step backwards: a real log's stamps
        may (Intel: 420 times), and sorted by time its poses would interleave."""
        return {n: tr for n, tr in self.trajectory_files.items() if len(tr) > 1 and np.any(np.diff(tr.t) < 0)}

    @property
    def diagnostics(self) -> dict[str, dict[str, np.ndarray]]:
        """diagnostics/<solution>.parquet (3.4.3) as columns, by solution."""
        return self._get("diagnostics", lambda: self._tables(DIAGNOSTICS))

    @property
    def iterations(self) -> dict[str, dict[str, np.ndarray]]:
        """iterations/<solution>.parquet (3.4.4) as columns, by solution."""
        return self._get("iterations", lambda: self._tables(ITERATIONS))

    def _tables(self, sub: str) -> dict[str, dict[str, np.ndarray]]:
        d = self.path / sub
        return {p.stem: read_table(p) for p in sorted(d.glob("*.parquet"))} if d.is_dir() else {}

    @property
    def scans(self) -> dict[str, np.ndarray] | None:
        """scans.npz (3.4.5) as arrays, None when the run has no scans."""
        return self._get(
            "scans", lambda: read_npz(self.scans_path, "scans archive") if self.scans_path.is_file() else None
        )

    @property
    def imu(self) -> Imu | None:
        """imu.npz (3.4.6), None when the run has no IMU."""
        return self._get("imu", self._read_imu)

    def _read_imu(self) -> Imu | None:
        ip = self.imu_path
        if not ip.is_file():
            return None
        try:
            with np.load(ip, allow_pickle=False) as z:
                imu = Imu(z["t"], z["gyro"], z["accel"] if "accel" in z.files else np.full((len(z["t"]), 3), np.nan))
        except Exception as exc:
            raise InputError(f"{ip}: not a readable IMU archive (t, gyro (N, 3), accel (N, 3)): {exc}") from None
        if imu.gyro.shape[0] != imu.t.shape[0]:
            raise InputError(f"{ip}: {imu.t.shape[0]} stamps but {imu.gyro.shape[0]} gyro rows")
        return imu

    @property
    def events(self) -> list[Event]:
        """The testbed's event log, run.json's ``events`` as :class:`navscope.dataset.Event` records."""
        return self._get("events", self._read_events)

    def _read_events(self) -> list[Event]:
        events = []
        for i, d in enumerate(self.run.get("events") or []):
            try:
                events.append(Event.from_dict(d))
            except (KeyError, TypeError, ValueError) as exc:
                raise InputError(f"{self.run_json_path}: events[{i}] is malformed ({exc})") from None
        return events

    # -------------------------------------------------------------------- the later stages' artifacts
    @property
    def evaluation(self) -> dict[str, Any] | None:
        """evaluation.json (3.4.7), None when the run has not been evaluated (reader: the evaluate stage)."""
        return self._get("evaluation", lambda: _reader("evaluation")(self))

    @property
    def errors(self) -> dict[str, dict[str, np.ndarray]]:
        """errors/<solution>.parquet (3.4.8) as columns, by solution (reader: the evaluate stage)."""
        return self._get("errors", lambda: _reader("errors")(self))

    @property
    def reference(self) -> Any:
        """reference/ (3.4.14) as ``navscope.reference.Reference``, None when the run has none (reader: the
        reference stage)."""
        return self._get("reference", lambda: _reader("reference")(self))

    @property
    def singularities(self) -> Any:
        """singularities.json (3.4.9) as its typed document (``navscope.singularity.records.Singularities``,
        read by its reader there), None when the run has none."""
        return self._get("singularities", lambda: _reader("singularities")(self))

    @property
    def analysis(self) -> dict[str, Any] | None:
        """analysis/summary.json (3.4.12), None when ``navscope analyze`` has not run on the run."""
        return self._get(
            "analysis",
            lambda: read_json_file(self.analysis_dir / ANALYSIS_SUMMARY, "analysis (`navscope analyze`)"),
        )

    @property
    def figures(self) -> list[Path]:
        """The figures in figures/ (3.4.10): every PNG, then every SVG that has no PNG (not cached: the figures
        stage adds them)."""
        d = self.figures_dir
        pngs = sorted(d.glob("*.png"))
        return pngs + [p for p in sorted(d.glob("*.svg")) if p.with_suffix(".png") not in pngs]

    @property
    def report(self) -> Path | None:
        """report.html (3.4.11), None when the run has no page yet."""
        return self.report_path if self.report_path.is_file() else None

    # -------------------------------------------------------------------- views
    def poses_at_stamps(self, name: str, stamps: np.ndarray, tol: float = 1e-3) -> np.ndarray | None:
        """The poses of trajectory ``name`` at ``stamps`` (:func:`navscope.trajectory.poses_at_stamps` on the
        file-order trajectory); None when there is no such trajectory."""
        tr = self.file_order.get(name) or self.trajectories.get(name)
        if tr is None or not len(tr):
            return None
        return poses_at_stamps(tr, stamps, tol)

    @property
    def ground_truth(self) -> Trajectory | None:
        return self.trajectories.get("ground-truth")

    @property
    def solutions(self) -> list[str]:
        names = list(self.run.get("solutions") or [])
        for n in self.trajectories:
            if n not in names:
                names.append(n)
        return [n for n in names if n in self.trajectories or n in self.diagnostics]

    @property
    def laser_mount(self) -> tuple[float, float, float]:
        """The laser's pose in the body frame, (x m, y m, yaw rad), from run.json's ``laser_mount``."""
        return mount_of(self.run, self.run_json_path)

    def grid(self) -> np.ndarray | None:
        """The scan stamps (the common time grid of the detectors), when the run has them."""
        if self.scans is not None and "t" in self.scans:
            return np.asarray(self.scans["t"], dtype=float)
        return None

    def valid_fraction(self) -> np.ndarray | None:
        """Per scan, the fraction of beams with a valid return."""
        if self.scans is None or "ranges" not in self.scans:
            return None
        r = np.asarray(self.scans["ranges"], dtype=float)
        rmin = float(self.scans.get("range_min", 0.0))
        rmax = float(self.scans.get("range_max", np.inf))
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(r) & (r > rmin) & (r < rmax)
        return ok.mean(axis=1) if r.ndim == 2 and r.shape[1] else None


#: the name the stages used for the run as loaded; the same object
RunData = RunDir


def _read_trajectory(p: Path) -> Trajectory:
    """One trajectories/<name>.tum; a file with no pose line is an empty trajectory."""
    try:
        if _no_data_lines(p):  # a solution that produced no pose at all
            return Trajectory(np.zeros(0), np.zeros((0, 3)), name=p.stem)
        return read_tum(p, name=p.stem)
    except TrajectoryFormatError as exc:
        raise InputError(str(exc)) from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc})") from None


def _no_data_lines(path: Path) -> bool:
    with open(path, "rb") as fh:
        for line in fh:
            s = line.strip()
            if s and not s.startswith(b"#"):
                return False
    return True


def load_run(run_dir: str | Path | RunDir) -> RunDir:
    """The run directory as a :class:`RunDir` with the run stage's artifacts read (:meth:`RunDir.load`); a
    :class:`RunDir` given is loaded in place (what it had read is not read again)."""
    return RunDir.of(run_dir).load()


# --------------------------------------------------------------------------------------------- later stages
# The JSON reader of the later stages' files; each stage owns its files' schema and registers their reader
# (evaluation.json and errors/: navscope.evaluate.schema, reference/: navscope.reference.read,
# singularities.json: navscope.singularity.records).
__all__ += ["read_json_file"]


def read_json_file(path: Path, what: str) -> Any:
    """A JSON file of the run directory (None when it is absent); an InputError names the file, the line and
    what is wrong (invalid JSON, not UTF-8, not an object)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        doc = jsonsafe.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg}); write the {what} again") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (not UTF-8 text: {exc.reason})") from None
    except ValueError as exc:
        raise InputError(f"{path}: not the {what} navscope wrote ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object (the {what})")
    return doc
