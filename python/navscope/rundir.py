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
RUN/evaluation.json, RUN/errors/    navscope evaluate;  RUN/singularities.json  navscope singularities
RUN/figures/, RUN/report.html       navscope report
```

Writing: :class:`RunWriter` writes the parts of a new run into a staging folder (``navscope.nav.run_solutions``
drives it) and :func:`install_run` puts the complete run in place of an earlier one; :func:`write_table` is the
one Parquet writer. Reading: ``read_run_json`` for RUN/run.json and ``load_run`` for everything a later stage
reads (trajectories, diagnostics, scans, IMU, the event log).

Everything is optional except run.json: a run without ground truth has no ``ground-truth`` trajectory, a run
without VO has no diagnostics, a run of a dataset without IMU has no ``imu.npz``. Missing pieces come back as
``None`` or empty; malformed ones raise ``InputError`` naming the file and what is wrong.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import re
import shutil
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navscope import jsonsafe
from navscope.atomic import atomic_path, temp_sibling, write_text
from navscope.dataset import Event, Imu, Scans
from navscope.errors import InputError, NavscopeError
from navscope.jsonsafe import json_safe
from navscope.safepath import check_name, inside
from navscope.trajectory import Trajectory, TrajectoryFormatError, poses_at_stamps, read_tum, write_tum

__all__ = [
    "DIAGNOSTICS",
    "ERROR_COLUMNS",
    "IMU",
    "ITERATIONS",
    "RUN_DIRS",
    "MODEL",
    "RUN_FILES",
    "RUN_JSON",
    "SCANS",
    "TRAJECTORIES",
    "RunData",
    "RunWriter",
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
RUN_JSON = "run.json"
TRAJECTORIES = "trajectories"  #: <solution>.tum
DIAGNOSTICS = "diagnostics"  #: <solution>.parquet
ITERATIONS = "iterations"  #: <solution>.parquet
SCANS = "scans.npz"
IMU = "imu.npz"
# What a run directory holds, from the run and the later stages: rewriting a run replaces all of it, so that
# no trajectory of an earlier run (which evaluate_run would pick up) or stale result outlives it.
RUN_FILES = (RUN_JSON, SCANS, IMU, "evaluation.json", "singularities.json", "report.html")
#: compare-model's comparison of the run's log with a real one (``navscope compare-model ... --out RUN/model``)
MODEL = "model"
RUN_DIRS = (TRAJECTORIES, DIAGNOSTICS, ITERATIONS, "errors", "figures", "reference", MODEL)
#: columns of errors/<solution>.parquet (written by the evaluation, docs/architecture.md 3.4.8): ``t`` in data
#: stamps, lengths in metres, the heading in degrees
ERROR_COLUMNS = ("t", "err_long_m", "err_lat_m", "err_x_m", "err_y_m", "err_pos_m", "err_heading_deg")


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
        """RUN/run.json (written last: a run directory with run.json is complete)."""
        write_text(self.root / RUN_JSON, json.dumps(json_safe(dict(run)), indent=2))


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
    invalid JSON with its line, not an object, ``solutions`` not a list of names). A run.json of an older
    navscope, whose fields do not name their units (``t0``, ``timings``, ``laser_mount`` as a list with the
    yaw in radians, ``events`` with ``t_start``/``t_end`` and the pose in radians; now ``t0_s``, ``timings_s``,
    ``laser_mount`` ``{x_m, y_m, yaw_deg}``, events as :meth:`navscope.dataset.Event.to_dict` writes them), is
    refused with the command that writes the run again: every later stage would otherwise misread its clock,
    mount or events. (A dataset file's events of the older form are still read: datasets outlive a version.)"""
    run_dir = Path(run_dir)
    rj = run_dir / "run.json"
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
    old = [k for k, new in RUN_JSON_RENAMED.items() if k in meta and new not in meta]
    if isinstance(meta.get("laser_mount"), list):
        old.append("laser_mount")
    evs = meta.get("events")
    if isinstance(evs, list) and any(isinstance(e, dict) and "t_start" in e and "t_start_s" not in e for e in evs):
        old.append("events")
    if old:
        ds = meta.get("dataset") if isinstance(meta.get("dataset"), str) else "DATASET"
        raise InputError(
            f"{rj}: a run of an older navscope (fields {', '.join(repr(k) for k in old)} without their units; now "
            f"'t0_s', 'timings_s', 'laser_mount' {{x_m, y_m, yaw_deg}}, events with 't_start_s', 't_end_s', 'pose' "
            f"{{x_m, y_m, theta_deg}}, 'magnitude_unit'); write the run again "
            f"(`navscope run {ds} --out {run_dir}`)"
        )
    return meta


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
            tab = pf.read()
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise InputError(f"{path}: not a readable parquet file ({exc})") from None
    missing = [c for c in required if c not in tab.column_names]
    if missing:
        raise InputError(
            f"{path}: column(s) {', '.join(missing)} missing (columns: "
            f"{', '.join(tab.column_names) or 'none'}); not a table navscope wrote, write it again"
        )
    for c in tab.column_names if numeric == "all" else numeric:
        if c in tab.column_names:
            typ = tab.schema.field(c).type
            if not (pat.is_floating(typ) or pat.is_integer(typ) or pat.is_boolean(typ) or pat.is_null(typ)):
                raise InputError(f"{path}: column {c!r} holds {typ}, not numbers; write the table again")
    out: dict[str, np.ndarray] = {}
    for name in tab.column_names:
        out[name] = _column_array(tab.column(name))
    return out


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
        return np.array(arr.to_pylist(), dtype=object)
    return np.asarray(arr.to_numpy(zero_copy_only=False))


def read_npz(path: Path, what: str = "npz archive") -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file of the run directory (scans.npz, imu.npz); an InputError names the file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # numpy raises several types for a bad archive
        raise InputError(f"{path}: not a {what} ({exc})") from None


@dataclass
class RunData:
    """The parts of a run directory, loaded."""

    path: Path
    run: dict[str, Any]
    trajectories: dict[str, Trajectory]
    diagnostics: dict[str, dict[str, np.ndarray]]
    scans: dict[str, np.ndarray] | None
    events: list[Event] = field(default_factory=list)
    imu: Imu | None = None  # RUN/imu.npz (optional): gyro and accelerometer, for the scan-plane tilt
    # the trajectories in file order (acquisition order), when that is not time order: a real log's stamps may
    # step backwards (Intel: 420 times), and sorted by time its poses would interleave
    file_order: dict[str, Trajectory] = field(default_factory=dict)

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
        return mount_of(self.run, self.path / RUN_JSON)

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


def load_run(run_dir: str | Path) -> RunData:
    run_dir = Path(run_dir)
    run = read_run_json(run_dir)
    trajs: dict[str, Trajectory] = {}
    file_order: dict[str, Trajectory] = {}
    tdir = run_dir / "trajectories"
    if tdir.is_dir():
        for p in sorted(tdir.glob("*.tum")):
            try:
                tr = read_tum(p, name=p.stem)
            except TrajectoryFormatError as exc:
                raise InputError(str(exc)) from None
            order = np.argsort(tr.t, kind="stable")
            keep = np.concatenate([[True], np.diff(tr.t[order]) > 0]) if len(tr) else np.zeros(0, bool)
            idx = order[keep]
            trajs[p.stem] = Trajectory(tr.t[idx], tr.poses[idx], name=p.stem)
            if len(tr) > 1 and np.any(np.diff(tr.t) < 0):
                file_order[p.stem] = tr
    diags: dict[str, dict[str, np.ndarray]] = {}
    ddir = run_dir / "diagnostics"
    if ddir.is_dir():
        for p in sorted(ddir.glob("*.parquet")):
            diags[p.stem] = read_table(p)
    scans = None
    sp = run_dir / "scans.npz"
    if sp.is_file():
        scans = read_npz(sp, "scans archive")
    imu = None
    ip = run_dir / "imu.npz"
    if ip.is_file():
        try:
            with np.load(ip, allow_pickle=False) as z:
                imu = Imu(z["t"], z["gyro"], z["accel"] if "accel" in z.files else np.full((len(z["t"]), 3), np.nan))
        except Exception as exc:
            raise InputError(f"{ip}: not a readable IMU archive (t, gyro (N, 3), accel (N, 3)): {exc}") from None
        if imu.gyro.shape[0] != imu.t.shape[0]:
            raise InputError(f"{ip}: {imu.t.shape[0]} stamps but {imu.gyro.shape[0]} gyro rows")
    events = []
    for i, d in enumerate(run.get("events") or []):
        try:
            events.append(Event.from_dict(d))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{run_dir / 'run.json'}: events[{i}] is malformed ({exc})") from None
    return RunData(run_dir, run, trajs, diags, scans, events, imu, file_order)


# --------------------------------------------------------------------------------------------- later stages
# The files the later stages write (evaluation.json, errors/*.parquet, singularities.json), read once for every
# stage that shows them (figures, report, Foxglove export). Each is optional: None or empty when absent.
__all__ += ["read_json_file", "read_evaluation", "read_errors", "read_singularities", "incidents_of_document"]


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


def read_evaluation(run_dir: str | Path) -> dict | None:
    """``RUN/evaluation.json`` (docs/architecture.md 3.4.7), or None when the run has not been evaluated. An
    evaluation of an older navscope, whose field names do not carry their units (``span``, ``ate``), is refused
    with the command that writes it again: its numbers would otherwise be silently missing from every table."""
    path = Path(run_dir) / "evaluation.json"
    doc = read_json_file(path, "evaluation (`navscope evaluate`)")
    if doc is not None and "span" in doc and "span_s" not in doc:
        raise InputError(
            f"{path}: an evaluation of an older navscope (fields such as 'span' and 'ate', now 'span_s' and "
            f"'ate_m'); evaluate the run again (`navscope evaluate {Path(run_dir)}`)"
        )
    return doc


def read_errors(run_dir: str | Path, evaluation: dict | None = None) -> dict[str, dict[str, np.ndarray]]:
    """The error series ``RUN/errors/<solution>.parquet`` (docs/architecture.md 3.4.8), per solution: every
    file evaluation.json lists (an InputError when one is missing), then any other file of the folder.

    Each table must have the columns :data:`ERROR_COLUMNS` as numbers (``t`` in data stamps,
    lengths ``_m``, the heading ``_deg``); a table written before the units were in the column names
    (``err_pos``, ``err_heading`` in radians) is refused with the command that writes it again."""
    run_dir = Path(run_dir)
    files: list[tuple[str, Path, bool]] = []
    sols = evaluation.get("solutions") if isinstance(evaluation, dict) else None
    for name, m in (sols or {}).items():
        if isinstance(m, dict) and isinstance(m.get("errors"), str):
            check_name(name, "'solutions': solution", run_dir / "evaluation.json")
            where = f"{run_dir / 'evaluation.json'}: solution {name!r}"
            if Path(m["errors"]).parent != Path("errors"):
                raise InputError(f"{where}: 'errors' {m['errors']!r} must be errors/<solution>.parquet of the run")
            files.append((str(name), inside(run_dir, m["errors"], where, "'errors'"), True))
    edir = run_dir / "errors"
    if edir.is_dir():
        known = {p for _, p, _ in files}
        files += [(p.stem, p, False) for p in sorted(edir.glob("*.parquet")) if p not in known]
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, p, listed in files:
        if not p.is_file():
            if listed:
                raise InputError(
                    f"{p}: missing, but evaluation.json lists it; evaluate the run again "
                    f"(`navscope evaluate {run_dir}`)"
                )
            continue
        import pyarrow.parquet as pq

        try:
            cols = pq.read_schema(p).names
        except Exception:  # read_table gives the file's own error below
            cols = []
        if "err_pos" in cols and "err_pos_m" not in cols:
            raise InputError(
                f"{p}: an error table of an older navscope (columns {', '.join(cols)}; now "
                f"{', '.join(ERROR_COLUMNS)}, heading in degrees); evaluate the run again "
                f"(`navscope evaluate {run_dir}`)"
            )
        out[name] = read_table(p, required=ERROR_COLUMNS, numeric="all")
    return out


def read_singularities(run_dir: str | Path) -> dict | None:
    """``RUN/singularities.json`` (docs/architecture.md 3.4.9), or None when the run has none. A document of an
    older navscope whose fields do not name their units (``t0``; the score's ``tolerance.before``,
    ``latency_median``; the events' and incidents' ``t_start``, ``pose``, ``x``; now ``t0_s``,
    ``tolerance.before_s``, ``latency_median_s``, ``t_start_s``, ``pose`` {x_m, y_m, theta_deg}, ``x_m``) is
    refused with the command that writes it again: its clock, latencies and places would otherwise be silently
    missing (or a heading in rad read as degrees)."""
    path = Path(run_dir) / "singularities.json"
    doc = read_json_file(path, "singularities (`navscope singularities`)")
    if doc is None:
        return None
    score = doc.get("score")
    tol = score.get("tolerance") if isinstance(score, dict) else None
    old_t0 = "t0" in doc and "t0_s" not in doc
    records = [r for k in ("events", "incidents") if isinstance(doc.get(k), list) for r in doc[k]]
    old_records = any(isinstance(r, dict) and "t_start" in r and "t_start_s" not in r for r in records)
    if old_t0 or old_records or (isinstance(tol, dict) and "before" in tol and "before_s" not in tol):
        again = ""
        if isinstance(score, dict):
            again = " --score" if "n_events" in score else " --score --relations RELATIONS"
        raise InputError(
            f"{path}: singularities of an older navscope (fields such as 't0', the events' 't_start' and 'pose' "
            f"and the score's 'tolerance.before', now 't0_s', 't_start_s', 'pose' {{x_m, y_m, theta_deg}} and "
            f"'tolerance.before_s'); identify them "
            f"again (`navscope singularities {Path(run_dir)}{again}`)"
        )
    return doc


def incidents_of_document(
    doc: dict | None,
    t0: float,
    reference: Trajectory | None = None,
    log_events: list[Any] | None = None,
    source: str | Path = "singularities.json",
) -> list[dict[str, Any]]:
    """The incidents of a ``singularities.json`` document: its ``"incidents"`` list as written; for a file
    that holds only the per-solution ``"events"`` (written before incidents existed), those events grouped by
    the detector's own rule and gap (:func:`navscope.singularity.incidents.build_incidents`), placed at
    ``reference`` (the run's pose reference, :func:`navscope.singularity.incidents.reference_trajectory`),
    with ``*_rel`` times relative to ``t0``.

    The one reader of incidents: the report and the Foxglove export both take them from here. Records are
    returned in the in-memory form (``t_start``/``t_end`` data stamps in s, ``x``/``y`` metres or None, the
    ``detail`` records as :func:`events_of_document` gives them; the file's ``t_start_s``, ``x_m``, ... are
    the same numbers); a malformed list or event is an InputError naming ``source`` and the record."""
    if doc is None:
        return []
    if "incidents" in doc:
        if not isinstance(doc["incidents"], list):
            raise InputError(f"{source}: 'incidents' must be a list (got {type(doc['incidents']).__name__})")
        for i, r in enumerate(doc["incidents"]):
            if (
                isinstance(r, dict)
                and isinstance(r.get("t_start_s"), (int, float))
                and isinstance(r.get("t_end_s"), (int, float))
            ):
                _check_window(float(r["t_start_s"]), float(r["t_end_s"]), f"{source}: incident {i}")
        return [_incident_of_record(r) for r in doc["incidents"]]  # the callers check each
    from navscope.singularity.incidents import build_incidents

    recs = []
    for i, e in enumerate(events_of_document(doc, source)):
        ts = float(e["t_start"])
        te = float(e["t_end"])
        sev = e.get("severity")
        recs.append(
            {
                **e,
                "id": str(e.get("id") or f"S{i + 1:03d}"),
                "t_start": ts,
                "t_end": max(te, ts),
                "solution": str(e.get("solution", "")),
                "cause": str(e.get("cause") or "unexplained"),
                "severity": float(sev) if isinstance(sev, (int, float)) and not isinstance(sev, bool) else 0.0,
                "detectors": [str(d) for d in (e.get("detectors") or [])],
            }
        )
    out = build_incidents(recs, float(t0), reference=reference, log_events=log_events)
    for inc in out:  # a place unknown is None, as in the file (NaN is written as null)
        for k in ("x", "y"):
            if not (isinstance(inc.get(k), float) and np.isfinite(inc[k])):
                inc[k] = None
    return out


# singularities.json's per-solution singularities (``events``) and incidents, as the file holds them and as the
# detectors and readers hold them in memory. The file names the unit of every quantity (docs/architecture.md
# 3.4.9); in memory the detectors keep their own form (times t_start, t_end, t_peak ... in s, a pose
# [x, y, theta] with theta in rad, x/y in m, values in the indicators' own units). ``event_document`` and
# ``incident_document`` are the one way to the file form (``singularity.detect.result_document`` writes with
# them); ``events_of_document`` and ``incidents_of_document`` the one way back.
__all__ += ["event_document", "incident_document", "events_of_document", "EVIDENCE_UNITS"]

#: the times of an event or an incident (seconds: data stamps, ``*_rel`` relative to the first scan)
_TIMES = ("t_start", "t_end", "t_peak", "t_start_rel", "t_end_rel", "t_peak_rel")
#: ``values_at_peak`` entries that carry a unit: in-memory name -> (file name, converted rad -> deg)
_PEAK_VALUES = {"tilt": ("tilt_deg", True), "residual": ("residual_m", False)}
#: the unit of an indicator's evidence (value, baseline, scale) in the file. The indicator set is open (each
#: detector adds its own), so each evidence entry says its unit in a ``unit`` field rather than in three
#: renamed keys: a reader sees at once what the numbers are. Angles are in degrees (the tilt is converted);
#: every indicator not listed is a pure number, "1": a fraction (low-valid-ratio, rejection-spike), a
#: condition number (degenerate-geometry) or an error normalised by its own motion (error-translation,
#: error-rotation: the per-step error over the step's true motion, gt.py; the disagreement-* of two sources).
EVIDENCE_UNITS = {
    "scan-plane-tilt": "deg",
    "residual-jump": "m",
    "sensor-dropout": "points",
    "frozen-scan": "points",  # the monitor gives a frozen scan the dropout's evidence: the scan's valid points
}


def _deg(v: Any) -> Any:
    return float(np.degrees(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def _rad(v: Any) -> Any:
    return float(np.radians(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def _evidence_doc(ev: Any) -> Any:
    if not isinstance(ev, dict):
        return ev
    out = {}
    for k, v in ev.items():
        unit = EVIDENCE_UNITS.get(k, "1")
        if isinstance(v, dict):
            v = {f: (_deg(x) if unit == "deg" and f in ("value", "baseline", "scale") else x) for f, x in v.items()}
            v["unit"] = unit
        out[k] = v
    return out


def _evidence_mem(ev: Any) -> Any:
    if not isinstance(ev, dict):
        return ev
    out = {}
    for k, v in ev.items():
        if isinstance(v, dict):
            v = dict(v)
            deg = v.pop("unit", None) == "deg"
            v = {f: (_rad(x) if deg and f in ("value", "baseline", "scale") else x) for f, x in v.items()}
        out[k] = v
    return out


def _details_doc(d: Any) -> Any:
    """A detector's details in the file form: ``peak_error_increment`` {x_m, y_m, theta_deg}, the
    ``values_at_peak`` with units (tilt_deg, residual_m), each ``evidence`` entry with its unit; nested
    detectors' details (a list of them when several singularities were fused) alike."""
    if isinstance(d, list):
        return [_details_doc(x) for x in d]
    if not isinstance(d, dict):
        return d
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k == "peak_error_increment" and isinstance(v, dict):
            v = {"x_m": v.get("x"), "y_m": v.get("y"), "theta_deg": _deg(v.get("theta"))}
        elif k == "values_at_peak" and isinstance(v, dict):
            v = {
                _PEAK_VALUES.get(n, (n, False))[0]: (_deg(x) if _PEAK_VALUES.get(n, (n, False))[1] else x)
                for n, x in v.items()
            }
        elif k == "evidence":
            v = _evidence_doc(v)
        elif isinstance(v, (dict, list)):
            v = _details_doc(v)
        out[k] = v
    return out


_PEAK_BACK = {new: (old, deg) for old, (new, deg) in _PEAK_VALUES.items()}


def _details_mem(d: Any) -> Any:
    if isinstance(d, list):
        return [_details_mem(x) for x in d]
    if not isinstance(d, dict):
        return d
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k == "peak_error_increment" and isinstance(v, dict):
            v = {"x": v.get("x_m"), "y": v.get("y_m"), "theta": _rad(v.get("theta_deg"))}
        elif k == "values_at_peak" and isinstance(v, dict):
            v = {
                _PEAK_BACK.get(n, (n, False))[0]: (_rad(x) if _PEAK_BACK.get(n, (n, False))[1] else x)
                for n, x in v.items()
            }
        elif k == "evidence":
            v = _evidence_mem(v)
        elif isinstance(v, (dict, list)):
            v = _details_mem(v)
        out[k] = v
    return out


def event_document(e: Mapping[str, Any]) -> dict[str, Any]:
    """A per-solution singularity in the file form: ``t_start_s``, ``t_end_s``, ``t_peak_s`` (data stamps),
    ``t_start_rel_s``, ``t_end_rel_s``; ``pose`` {x_m, y_m, theta_deg} (or null); the details as
    :func:`_details_doc` says. Every other field as it is."""
    out: dict[str, Any] = {}
    for k, v in e.items():
        if k in _TIMES:
            k = f"{k}_s"
        elif k == "pose" and isinstance(v, (list, tuple)) and len(v) == 3:
            v = {"x_m": v[0], "y_m": v[1], "theta_deg": _deg(v[2])}
        elif k == "details":
            v = _details_doc(v)
        out[k] = v
    return out


def _event_of_record(r: Any) -> Any:
    if not isinstance(r, dict):
        return r
    out: dict[str, Any] = {}
    for k, v in r.items():
        if k.endswith("_s") and k[:-2] in _TIMES:
            k = k[:-2]
        elif k == "pose" and isinstance(v, dict):
            v = [v.get("x_m"), v.get("y_m"), _rad(v.get("theta_deg"))]
        elif k == "details":
            v = _details_mem(v)
        out[k] = v
    return out


def incident_document(inc: Mapping[str, Any]) -> dict[str, Any]:
    """An incident in the file form: its times with ``_s`` as an event's, ``x_m``, ``y_m``, each ``evidence``
    entry with its unit and its ``detail`` records as :func:`event_document` writes them."""
    out: dict[str, Any] = {}
    for k, v in inc.items():
        if k in _TIMES:
            k = f"{k}_s"
        elif k in ("x", "y"):
            k = f"{k}_m"
        elif k == "evidence":
            v = _evidence_doc(v)
        elif k == "detail" and isinstance(v, list):
            v = [event_document(d) if isinstance(d, Mapping) else d for d in v]
        out[k] = v
    return out


def _incident_of_record(r: Any) -> Any:
    if not isinstance(r, dict):
        return r
    out: dict[str, Any] = {}
    for k, v in r.items():
        if k.endswith("_s") and k[:-2] in _TIMES or k in ("x_m", "y_m"):
            k = k[:-2]
        elif k == "evidence":
            v = _evidence_mem(v)
        elif k == "detail" and isinstance(v, list):
            v = [_event_of_record(d) for d in v]
        out[k] = v
    return out


def _check_window(t_start: float, t_end: float, where: str) -> None:
    """A record's time window: finite, and not ending before it starts (an InputError naming ``where``)."""
    if not (math.isfinite(t_start) and math.isfinite(t_end)):
        raise InputError(f"{where}: times must be finite (t_start_s {t_start}, t_end_s {t_end})")
    if t_end < t_start:
        raise InputError(f"{where}: 't_end_s' ({t_end}) is before 't_start_s' ({t_start}): it ends before it starts")


def events_of_document(doc: Mapping[str, Any] | None, source: str | Path = "singularities.json") -> list[dict]:
    """The per-solution singularities of a ``singularities.json`` document in the detectors' in-memory form
    (``t_start``, ``t_end``, ``t_peak`` s; ``pose`` [x, y, theta] in m and rad; values in the indicators' own
    units): the inverse of :func:`event_document`. A list or a record that is not what the file holds is an
    InputError naming ``source`` and the record."""
    if doc is None:
        return []
    events = doc.get("events") or []
    if not isinstance(events, list):
        raise InputError(f"{source}: 'events' must be a list (got {type(events).__name__})")
    out = []
    for i, e in enumerate(events):
        if not isinstance(e, dict):
            raise InputError(f"{source}: event {i}: expected an object")
        try:
            ts, te = float(e["t_start_s"]), float(e["t_end_s"])
        except (KeyError, TypeError, ValueError):
            raise InputError(
                f"{source}: event {i}: expected an object with numbers 't_start_s' and 't_end_s'"
            ) from None
        _check_window(ts, te, f"{source}: event {i}")
        out.append(_event_of_record(e))
    return out
