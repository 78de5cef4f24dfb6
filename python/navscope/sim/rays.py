"""The laser's ray casts, made on a thread of their own beside the physics.

A cast needs only where everything is at its physics step: the joint positions (``qpos``) and the movers'
poses (``mocap_pos``, ``mocap_quat``). The physics loop hands a copy of those over (a few hundred bytes) and
steps on; the caster poses its own ``MjData`` from them (``mj_kinematics``) and casts the beams with one
batched ``mj_multiRay``: the very arithmetic of a cast made in the loop, so the same hits, bit for bit. MuJoCo
releases the GIL in ``mj_step``, ``mj_kinematics`` and ``mj_multiRay``, so the casts of an hour-long drive
(36 000 scans, some 40 us each) overlap the physics on a second core instead of adding to it.

Casts are made in the order they are handed over: a scan's later parts (an interlaced scanner's odd sweep, the
parts of a sweeping one) come after its first cast and replace its beams.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

__all__ = ["RayCaster", "ScanBuffers"]


@dataclass
class ScanBuffers:
    """Where the casts go, one row per scan."""

    dist: np.ndarray  #: (s, beams) ray distances, -1 no return
    geom: np.ndarray  #: (s, beams) the geom each ray hit, -1 none
    normal: np.ndarray  #: (s, beams, 3) surface normals of the hits (world)
    laser: np.ndarray  #: (s, 12) laser position and orientation (world) at each scan's first cast


class RayCaster:
    """Casts the laser's beams from posed copies of the model's state, on a worker thread.

    ``local``: (beams, 3) the rays in the laser's frame; ``geomgroup``: the geom groups the rays see;
    ``cutoff``: the cast's distance limit. :meth:`cast` queues one cast, :meth:`then` a function to call once
    the casts queued before it are made; :meth:`close` waits for all of them and raises what the worker raised,
    if anything.
    """

    def __init__(
        self, model: Any, site: int, local: np.ndarray, geomgroup: np.ndarray, cutoff: float, out: ScanBuffers
    ) -> None:
        self.m = model
        self.d = mujoco.MjData(model)
        self.site = site
        self.local = local
        self.geomgroup = geomgroup
        self.cutoff = float(cutoff)
        self.out = out
        self.nray = local.shape[0]
        self.nmocap = int(model.nmocap)
        self.ray_gid = np.zeros(self.nray, dtype=np.int32)
        self.ray_dist = np.zeros(self.nray)
        self.ray_normal = np.zeros(self.nray * 3)
        self.vec = np.zeros(self.nray * 3)
        self.error: BaseException | None = None
        self._jobs: queue.SimpleQueue[tuple | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._work, name="navscope-laser-casts", daemon=True)
        self._thread.start()

    def cast(self, data: Any, scan: int, beams: slice | None = None) -> None:
        """Queue a cast of scan ``scan`` from ``data``'s state now: every beam (its first cast, which also
        records the laser's pose) or ``beams`` only (a later part, replacing those beams)."""
        if self.nmocap:
            self._jobs.put((scan, beams, data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy()))
        else:
            self._jobs.put((scan, beams, data.qpos.copy(), None, None))

    def then(self, fn: Callable[..., None], *args: Any) -> None:
        """Queue ``fn(*args)``, called on the worker once every cast queued before it is made."""
        self._jobs.put((fn, args))

    def close(self) -> None:
        """Wait for every queued cast; raise the worker's error, if it had one."""
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        if self.error is not None:
            raise self.error

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self.error is not None:
                continue  # drain: the error is raised by close()
            try:
                if len(job) == 2:
                    job[0](*job[1])
                else:
                    self._cast(*job)
            except BaseException as exc:  # raised in the simulating thread by close()
                self.error = exc

    def _cast(self, i: int, beams: slice | None, qpos: np.ndarray, mpos: Any, mquat: Any) -> None:
        m, d, site, out = self.m, self.d, self.site, self.out
        d.qpos[:] = qpos
        if mpos is not None:
            d.mocap_pos[:] = mpos
            d.mocap_quat[:] = mquat
        mujoco.mj_kinematics(m, d)
        pnt = d.site_xpos[site]
        R = d.site_xmat[site].reshape(3, 3)
        self.vec[:] = (self.local @ R.T).ravel()
        mujoco.mj_multiRay(
            m,
            d,
            pnt,
            self.vec,
            self.geomgroup,
            1,
            -1,
            self.ray_gid,
            self.ray_dist,
            self.ray_normal,
            self.nray,
            self.cutoff,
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
