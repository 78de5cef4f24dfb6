"""The laser's ray casts, made beside the physics in a process of their own.

A cast needs only where everything is at its physics step: the joint positions (``qpos``) and the movers'
poses (``mocap_pos``, ``mocap_quat``). The physics loop hands a copy of those over (a few hundred bytes through
a pipe) and steps on; the caster poses its own ``MjData`` of the same model (``mj_kinematics``) and casts the
beams with one batched ``mj_multiRay``: the very arithmetic of a cast made in the loop, so the same hits, bit
for bit. When a block of scans is cast it also derives what the dataset later reads of them block by block
(the view geometry of the event log, a profile's hit geometry), so that the end of the run has less to do.
An hour-long drive's 36 000 casts and 18 blocks thus take some 4 s of a second core (0.5 s of it the
process's start) instead of the simulation's own time.

The casts and the derived blocks go to memory both processes map (a ``memfd``); casts are made in the order
they are handed over, so a scan's later parts (an interlaced scanner's odd sweep, the parts of a sweeping one)
replace its first cast's beams. A separate process rather than a thread: the GIL would make the physics wait
for the caster's Python whenever the caster is descheduled on a busy machine.

A short run (fewer than ``PROCESS_MIN_SCANS`` scans), a run where a process cannot be started (inside a
daemonic process such as a campaign's worker, or without ``memfd``), or on one core, has
:class:`InlineCaster` do the same work in the calling thread.
"""

from __future__ import annotations

import contextlib
import mmap
import multiprocessing
import os
import pickle
import signal
import struct
import subprocess
import sys
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from navscope.dataset import neighbour_incidence
from navscope.sim import events as ev

__all__ = ["ScanArrays", "RayCaster", "InlineCaster", "make_caster", "hit_block", "trim_far"]

_LEN = struct.Struct("<I")  #: the length of the message that follows
_HDR = struct.Struct("<Biiii")  #: kind, scan (or block start), beams start, stop, step (or block end)
_CAST, _PART, _BLOCK, _END = range(4)
_VIEW_FIELDS = {"condition": (), "weak": (3,), "weak_world": (2,), "valid_ratio": (), "eig": (3,)}


def _layout(n: int, beams: int, hit: bool) -> list[tuple[str, Any, tuple[int, ...]]]:
    """(name, dtype, shape) of every array the casts and the derived blocks fill."""
    out: list[tuple[str, Any, tuple[int, ...]]] = [
        ("dist", np.float64, (n, beams)),
        ("geom", np.int32, (n, beams)),
        ("normal", np.float32, (n, beams, 3)),
        ("laser", np.float64, (n, 12)),
    ]
    out += [(f"view.{k}", np.float64, (n, *s)) for k, s in _VIEW_FIELDS.items()]
    if hit:
        out += [("hit.incidence", np.float64, (n, beams)), ("hit.xy", np.float64, (n, beams, 2))]
    return out


def _views(buf: Any, layout: list[tuple[str, Any, tuple[int, ...]]]) -> dict[str, np.ndarray]:
    arrays, off = {}, 0
    for name, dtype, shape in layout:
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        arrays[name] = np.frombuffer(buf, dtype=dtype, count=int(np.prod(shape)), offset=off).reshape(shape)
        off += -(-size // 64) * 64
    return arrays


def _nbytes(layout: list[tuple[str, Any, tuple[int, ...]]]) -> int:
    return sum(-(-int(np.prod(s)) * np.dtype(d).itemsize // 64) * 64 for _, d, s in layout) or 64


@dataclass
class ScanArrays:
    """Where the casts go, one row per scan, and what is derived from them block by block."""

    dist: np.ndarray  #: (s, beams) ray distances, -1 no return
    geom: np.ndarray  #: (s, beams) the geom each ray hit, -1 none
    normal: np.ndarray  #: (s, beams, 3) surface normals of the hits (world), float32
    laser: np.ndarray  #: (s, 12) laser position and orientation (world) at each scan's first cast
    view: dict[str, np.ndarray]  #: events.view_block's fields, (s, ...) each
    hit: tuple[np.ndarray, np.ndarray] | None  #: hit_block's (incidence, points), when asked for


def trim_far(dist: np.ndarray, geom: np.ndarray, range_max: float) -> None:
    """Hits beyond ``range_max`` become no return (in place; done twice, the same)."""
    far = range_max < dist
    dist[far] = -1.0
    geom[far] = -1


def hit_block(laser: Any, dist: np.ndarray, normal: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One block of scans' incidence of each ray (deg; 0 head-on) on the line through its neighbours' hits
    (:func:`navscope.dataset.neighbour_incidence`; a ray whose neighbour hit nothing takes the hit's normal), and
    the hit points in the world ((scans, beams, 2), NaN: no hit)."""
    ang = laser.angle_min + laser.angle_increment * np.arange(laser.beams)
    local = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(laser.beams)])
    R = pose[:, 3:].reshape(-1, 3, 3)
    dirs = np.einsum("bj,nij->nbi", local, R)
    cos_inc = np.abs(np.sum(dirs * normal, axis=2))
    d = np.where(dist >= 0, dist, np.nan)
    xy = pose[:, None, :2] + dirs[:, :, :2] * d[:, :, None]
    by_normal = np.degrees(np.arccos(np.clip(cos_inc, 0.0, 1.0)))
    by_neighbours = np.degrees(neighbour_incidence(ang, d))
    return np.where(np.isfinite(by_neighbours), by_neighbours, by_normal), xy


@dataclass
class _Spec:
    """What a caster needs (picklable: the model travels as MuJoCo's own binary)."""

    model: Any
    site: int
    local: np.ndarray
    geomgroup: np.ndarray
    laser: Any  #: the LaserModel: cast limit, and the geometry of the derived blocks
    n_scans: int
    hit: bool


class _Worker:
    """The casts and the derived blocks, on one MjData of the model, into ``out``."""

    def __init__(self, spec: _Spec, out: ScanArrays) -> None:
        self.spec, self.out = spec, out
        self.m = spec.model
        self.d = mujoco.MjData(self.m)
        self.nray = spec.local.shape[0]
        self.ray_gid = np.zeros(self.nray, dtype=np.int32)
        self.ray_dist = np.zeros(self.nray)
        self.ray_normal = np.zeros(self.nray * 3)
        self.vec = np.zeros(self.nray * 3)

    def cast(self, i: int, beams: slice | None, qpos: np.ndarray, mpos: Any, mquat: Any) -> None:
        m, d, site, out = self.m, self.d, self.spec.site, self.out
        d.qpos[:] = qpos
        if mpos is not None and len(mpos):
            d.mocap_pos[:] = mpos
            d.mocap_quat[:] = mquat
        mujoco.mj_kinematics(m, d)
        pnt = d.site_xpos[site]
        R = d.site_xmat[site].reshape(3, 3)
        self.vec[:] = (self.spec.local @ R.T).ravel()
        mujoco.mj_multiRay(
            m,
            d,
            pnt,
            self.vec,
            self.spec.geomgroup,
            1,
            -1,
            self.ray_gid,
            self.ray_dist,
            self.ray_normal,
            self.nray,
            self.spec.laser.cast_limit,
        )
        if beams is None:
            out.dist[i] = self.ray_dist
            out.geom[i] = self.ray_gid
            out.normal[i] = self.ray_normal.reshape(self.nray, 3)
            out.laser[i, :3] = d.site_xpos[site]
            out.laser[i, 3:] = d.site_xmat[site]
        else:
            out.dist[i, beams] = self.ray_dist[beams]
            out.geom[i, beams] = self.ray_gid[beams]
            out.normal[i, beams] = self.ray_normal.reshape(self.nray, 3)[beams]

    def block(self, a: int, b: int) -> None:
        """Scans [a, b) cast: far hits trimmed (as the end of the run does), then the derived geometry."""
        out, laser = self.out, self.spec.laser
        trim_far(out.dist[a:b], out.geom[a:b], laser.cast_limit)
        view = ev.view_block(out.dist[a:b], out.normal[a:b], out.laser[a:b], laser)
        for k, v in view.items():
            out.view[k][a:b] = v
        if out.hit is not None:
            out.hit[0][a:b], out.hit[1][a:b] = hit_block(laser, out.dist[a:b], out.normal[a:b], out.laser[a:b])


def _arrays(buf: Any, spec: _Spec) -> ScanArrays:
    v = _views(buf, _layout(spec.n_scans, spec.local.shape[0], spec.hit))
    hit = (v["hit.incidence"], v["hit.xy"]) if spec.hit else None
    return ScanArrays(v["dist"], v["geom"], v["normal"], v["laser"], {k: v[f"view.{k}"] for k in _VIEW_FIELDS}, hit)


class InlineCaster:
    """The casts and blocks made at once, in the calling thread (:class:`RayCaster`'s interface)."""

    def __init__(self, spec: _Spec) -> None:
        layout = _layout(spec.n_scans, spec.local.shape[0], spec.hit)
        self.out = _arrays(bytearray(_nbytes(layout)), spec)
        self.blocks: list[tuple[int, int]] = []
        self._w = _Worker(spec, self.out)

    def cast(self, data: Any, scan: int, beams: slice | None = None) -> None:
        """Cast scan ``scan`` from ``data``'s state now: every beam (its first cast, which also records the
        laser's pose) or ``beams`` only (a later part, replacing those beams)."""
        self._w.cast(scan, beams, data.qpos, data.mocap_pos, data.mocap_quat)

    def block(self, a: int, b: int) -> None:
        """Scans [a, b) are cast (every part): derive their geometry."""
        self._w.block(a, b)
        self.blocks.append((a, b))

    def close(self) -> None:
        """Every cast and block made (nothing to wait for here)."""

    def abort(self) -> None:
        """Stop (nothing to stop here)."""


class RayCaster:
    """The casts and blocks made in a process of its own (the same Python, running :func:`_serve`), in the
    order they are handed over.

    :meth:`cast` and :meth:`block` queue work (written to the caster's stdin, a few kB at a time);
    :meth:`close` waits for all of it and raises what the caster raised, :meth:`abort` stops the caster
    without waiting. ``out`` is filled once :meth:`close` returns.
    """

    def __init__(self, spec: _Spec) -> None:
        layout = _layout(spec.n_scans, spec.local.shape[0], spec.hit)
        size = _nbytes(layout)
        self._fd = fd = os.memfd_create("navscope-scans")
        try:
            os.posix_fallocate(fd, 0, size)  # the memory is there, or this fails now (not a SIGBUS later)
            self._mm = mmap.mmap(fd, size)
            self.out = _arrays(self._mm, spec)
            self._proc = subprocess.Popen(
                [sys.executable, "-c", _CHILD, str(fd), str(size)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                pass_fds=(fd,),
            )
        except BaseException:
            os.close(fd)
            raise
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._in, self._status = self._proc.stdin, self._proc.stdout
        self.blocks: list[tuple[int, int]] = []
        self.nmocap = int(spec.model.nmocap)
        self._closed = False
        self._send(pickle.dumps(spec, protocol=pickle.HIGHEST_PROTOCOL))

    def cast(self, data: Any, scan: int, beams: slice | None = None) -> None:
        """Queue a cast of scan ``scan`` from ``data``'s state now: every beam (its first cast, which also
        records the laser's pose) or ``beams`` only (a later part, replacing those beams)."""
        if beams is None:
            head = _HDR.pack(_CAST, scan, 0, 0, 0)
        else:
            stop = -1 if beams.stop is None else beams.stop
            head = _HDR.pack(_PART, scan, beams.start or 0, stop, beams.step or 1)
        body = data.qpos.tobytes()
        if self.nmocap:
            body += data.mocap_pos.tobytes() + data.mocap_quat.tobytes()
        self._send(head + body)

    def block(self, a: int, b: int) -> None:
        """Scans [a, b) are queued (every part): derive their geometry once they are cast."""
        self._send(_HDR.pack(_BLOCK, a, 0, 0, b))
        self.blocks.append((a, b))

    def _send(self, msg: bytes) -> None:
        try:
            self._in.write(_LEN.pack(len(msg)) + msg)
        except OSError:  # the caster ended: close() says why
            self.close()
            raise RuntimeError("the laser's cast process stopped taking work") from None

    def close(self) -> None:
        """Wait for every queued cast and block; raise the caster's error, if it had one."""
        if self._closed:
            return
        self._closed = True
        try:
            self._in.write(_LEN.pack(_HDR.size) + _HDR.pack(_END, 0, 0, 0, 0))
            self._in.close()
            status = self._status.read().decode("utf-8", "replace").strip()
        except OSError as exc:
            status = f"error: {exc}"
        finally:
            code = self._proc.wait()
            os.close(self._fd)
        if status != "ok":
            why = status.removeprefix("error: ") or f"it ended with exit code {code}"
            raise RuntimeError(f"the laser's ray casts failed: {why}")

    def abort(self) -> None:
        """Stop the caster at once (the run failed or was interrupted)."""
        if self._closed:
            return
        self._closed = True
        self._proc.kill()
        self._proc.wait()
        for f in (self._in, self._status):
            with contextlib.suppress(OSError):
                f.close()
        os.close(self._fd)


def _read(src: Any, n: int) -> bytes:
    data = src.read(n)
    if len(data) != n:
        raise EOFError("the simulation's pipe closed before its end")
    return data


def _serve(fd: int, size: int) -> None:
    """The caster process: the spec, then casts and blocks as they come on stdin, into the shared memory
    ``fd``, until the end; then ``ok`` or ``error: what went wrong`` on stdout. After an error it still reads
    (and drops) what comes, so that the simulation never blocks on a full pipe."""
    # Ctrl-C reaches the whole process group: the simulation stops this process itself (RayCaster.abort)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    src = sys.stdin.buffer
    mm = mmap.mmap(fd, size)
    os.close(fd)
    (n,) = _LEN.unpack(_read(src, _LEN.size))
    spec: _Spec = pickle.loads(_read(src, n))
    w = _Worker(spec, _arrays(mm, spec))
    nq, nm = spec.model.nq, spec.model.nmocap
    failed: str | None = None
    while True:
        try:
            (n,) = _LEN.unpack(_read(src, _LEN.size))
            msg = _read(src, n)
        except EOFError:  # the simulation ended without a word (killed): nothing to report to
            return
        kind, i, a, b, c = _HDR.unpack_from(msg)
        if kind == _END:
            break
        if failed is not None:
            continue
        try:
            if kind == _BLOCK:
                w.block(i, c)
                continue
            state = np.frombuffer(msg, dtype=np.float64, offset=_HDR.size)
            mpos = state[nq : nq + 3 * nm].reshape(nm, 3)
            mquat = state[nq + 3 * nm : nq + 7 * nm].reshape(nm, 4)
            w.cast(i, None if kind == _CAST else slice(a, None if b < 0 else b, c), state[:nq], mpos, mquat)
        except Exception as exc:
            failed = f"{type(exc).__name__}: {exc}"
    sys.stdout.write("ok\n" if failed is None else f"error: {failed}\n")
    sys.stdout.flush()


def make_caster(
    model: Any, site: int, local: np.ndarray, geomgroup: np.ndarray, laser: Any, n_scans: int, hit: bool
) -> RayCaster | InlineCaster:
    """A caster for a run of at most ``n_scans`` scans: in a process of its own for a long run (at least
    ``PROCESS_MIN_SCANS``) where one can be started and there is a second core, else in the calling thread."""
    spec = _Spec(model, site, local, geomgroup, laser, n_scans, hit)
    if (
        n_scans < PROCESS_MIN_SCANS
        or (os.cpu_count() or 1) < 2
        or multiprocessing.current_process().daemon  # a campaign's worker: its siblings have the other cores
        or not hasattr(os, "memfd_create")
    ):
        return InlineCaster(spec)
    try:
        return RayCaster(spec)
    except OSError:  # no memory for the shared arrays, no process: the same work, inline
        return InlineCaster(spec)


#: the fewest scans a run casts in a process of its own: the process takes about a second to start (its
#: imports), and casts and blocks take some 75 us a scan inline, so shorter runs would wait for it at the end
PROCESS_MIN_SCANS = 3000

#: the caster process's program (``-c`` rather than ``-m navscope.sim.rays``: the package imports this module)
_CHILD = "import sys; from navscope.sim.rays import _serve; _serve(int(sys.argv[1]), int(sys.argv[2]))"
