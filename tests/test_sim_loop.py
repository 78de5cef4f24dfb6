"""The simulation loop's parts that run beside the physics or ahead of it give the numbers the plain loop gave:
the laser's casts on their own thread, the movers' poses by blocks, the scan geometry derived by blocks while
the robot drives."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navscope.sim import engine as E
from navscope.sim import events as ev
from navscope.sim import rays, simulate
from navscope.sim.world import load_world

MOVERS = """\
name: movers
walls:
  - [[0, 0], [10, 0], [10, 8], [0, 8], [0, 0]]
movers:
  - {box: {size: [0.4, 0.4]}, path: [[2, 2], [7, 2.5], [6, 6]], speed: 0.7, loop: true}
  - {cylinder: {radius: 0.2, height: 1.0}, path: [[8, 1], [8, 7], [3.3, 7.1]], speed: 0.45, delay: 1.5}
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[5.0, 4.0]]
"""


@pytest.fixture(scope="module")
def movers() -> E._Movers:
    return E._Movers(load_world(MOVERS))


@settings(max_examples=60, deadline=None)
@given(t=st.lists(st.floats(0.0, 500.0, allow_nan=False), min_size=1, max_size=40), i=st.integers(0, 1))
def test_mover_poses_by_block_are_those_of_one_at_a_time(movers, t, i):
    x, y, qw, qz = movers.poses(i, np.asarray(t))
    for j, tj in enumerate(t):
        mx, my, yaw = movers.at(i, tj)
        assert (x[j], y[j], qw[j], qz[j]) == (mx, my, math.cos(yaw / 2), math.sin(yaw / 2))


def _settled(world: str, ticks: int) -> E._Physics:
    ph = E._Physics(E._trial(world, 2, 30.0, None, None))
    for _ in range(1, ticks):
        ph.d.ctrl[:] = (2.0, 3.0, 2.0, 3.0)
        mujoco.mj_step(ph.m, ph.d, 5)
    return ph


def _spec(ph: E._Physics, n_scans: int) -> rays._Spec:
    return rays._Spec(ph.m, ph.sm.laser_site, ph.local, ph.geomgroup, ph.trial.laser, n_scans, False)


@pytest.mark.parametrize("kind", [rays.RayCaster, rays.InlineCaster])
def test_a_cast_from_a_copy_of_the_state_is_the_cast_in_the_loop(kind):
    ph = _settled("dm-mapping", 200)
    m, d, site, nb = ph.m, ph.d, ph.sm.laser_site, ph.trial.laser.beams
    caster = kind(_spec(ph, 2))
    caster.cast(d, 0)
    caster.cast(d, 1, slice(1, None, 2))
    caster.close()
    out = caster.out
    # the cast as the loop once made it, on the simulation's own data
    mujoco.mj_kinematics(m, d)
    gid, dist, nrm = np.zeros(nb, dtype=np.int32), np.zeros(nb), np.zeros(3 * nb)
    vec = (ph.local @ d.site_xmat[site].reshape(3, 3).T).ravel()
    mujoco.mj_multiRay(m, d, d.site_xpos[site], vec, ph.geomgroup, 1, -1, gid, dist, nrm, nb, ph.trial.laser.cast_limit)
    assert np.array_equal(out.dist[0], dist) and np.array_equal(out.geom[0], gid)
    assert np.array_equal(out.normal[0], nrm.reshape(nb, 3).astype(np.float32))
    assert np.array_equal(out.laser[0], np.concatenate([d.site_xpos[site], d.site_xmat[site]]))
    assert np.array_equal(out.dist[1, 1::2], dist[1::2]) and not out.dist[1, 0::2].any()


def test_an_error_in_the_cast_process_is_raised_by_close_and_nothing_blocks():
    ph = _settled("box-room", 2)
    caster = rays.RayCaster(_spec(ph, 1))
    for _ in range(3000):  # more than a pipe holds: the caster drains what follows its error
        caster.cast(ph.d, 5)
    with pytest.raises(RuntimeError, match="the laser's ray casts failed: IndexError"):
        caster.close()


def test_a_cast_process_that_dies_is_an_error_not_a_hang():
    ph = _settled("box-room", 2)
    caster = rays.RayCaster(_spec(ph, 4))
    caster.cast(ph.d, 0)
    caster._proc.kill()
    caster._proc.wait()
    with pytest.raises(RuntimeError, match="the laser's ray casts failed|stopped taking work"):
        for i in range(4000):
            caster.cast(ph.d, i % 4)
        caster.close()


def test_where_no_process_may_start_the_casts_are_made_inline(monkeypatch):
    ph = _settled("box-room", 2)
    args = (ph.m, ph.sm.laser_site, ph.local, ph.geomgroup, ph.trial.laser, rays.PROCESS_MIN_SCANS, False)
    short = (*args[:5], rays.PROCESS_MIN_SCANS - 1, False)
    assert isinstance(rays.make_caster(*short), rays.InlineCaster)  # a short run does not wait for a process
    long = rays.make_caster(*args)
    assert isinstance(long, rays.RayCaster)
    long.close()
    monkeypatch.setattr(rays.multiprocessing.current_process(), "daemon", True, raising=False)
    assert isinstance(rays.make_caster(*args), rays.InlineCaster)
    monkeypatch.undo()

    def no_process(*a, **k):
        raise OSError(12, "Cannot allocate memory")

    monkeypatch.setattr(rays.subprocess, "Popen", no_process)
    assert isinstance(rays.make_caster(*args), rays.InlineCaster)


def test_view_geometry_takes_full_blocks_done_before_and_computes_the_rest():
    rng = np.random.default_rng(3)
    n, nb = ev.VIEW_BLOCK + 37, 9
    laser = E.LaserModel(beams=nb)
    dist = rng.uniform(0.1, 12.0, (n, nb))
    normals = rng.normal(size=(n, nb, 3)).astype(np.float32)
    yaw = rng.uniform(-3, 3, n)
    pose = np.zeros((n, 12))
    pose[:, 3], pose[:, 4], pose[:, 6], pose[:, 7], pose[:, 11] = np.cos(yaw), -np.sin(yaw), np.sin(yaw), np.cos(yaw), 1
    whole = ev.view_geometry(dist, normals, pose, laser)
    b = ev.VIEW_BLOCK
    done = {0: ev.view_block(dist[:b], normals[:b], pose[:b], laser)}
    # a block of the last, partial, rows is never taken from ``done``
    done[b] = {k: v[:0] for k, v in done[0].items()}
    with_done = ev.view_geometry(dist, normals, pose, laser, done)
    assert set(with_done) == set(whole)
    for k in whole:
        assert np.array_equal(with_done[k], whole[k]), k


@pytest.mark.parametrize("world, profile", [("real-quirks", "intel"), ("dm-mapping", None)])
def test_scan_blocks_derived_while_driving_give_the_dataset_derived_at_the_end(monkeypatch, world, profile):
    """Small blocks, so that a short drive has many: an interlaced laser (casts that come after the next scan
    at 50 Hz), a profile's laser errors (the hit geometry), movers; the same dataset with the caster in its own
    process, inline, and without blocks derived while driving."""
    casters = []
    make = rays.make_caster

    def run(how: str):
        monkeypatch.setattr(rays, "PROCESS_MIN_SCANS", 0)
        monkeypatch.setattr(ev, "VIEW_BLOCK", 16)
        monkeypatch.setattr(E, "_SCAN_BLOCK", 16)
        if how == "inline":
            monkeypatch.setattr(
                E, "make_caster", lambda *a: casters.append(rays.InlineCaster(rays._Spec(*a))) or casters[-1]
            )
        else:
            monkeypatch.setattr(E, "make_caster", lambda *a: casters.append(make(*a)) or casters[-1])
        if how == "no blocks":
            monkeypatch.setattr(E._Physics, "_queue_blocks", lambda self: None)
        ds = simulate(world, seed=3, duration=4.0, rate_laser=50.0, profile=profile)
        monkeypatch.undo()
        return ds

    a = run("process")
    assert isinstance(casters[0], rays.RayCaster)
    # every full block of the drive, in order
    assert casters[0].blocks == [(i, i + 16) for i in range(0, len(a.scans) - 15, 16)]
    for how in ("inline", "no blocks"):
        b = run(how)
        assert np.array_equal(a.scans.ranges, b.scans.ranges), how
        assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events], how


def test_the_cast_process_ends_by_itself_when_the_simulation_is_gone():
    """A simulation killed without a word closes the caster's stdin: the caster ends quietly."""
    ph = _settled("box-room", 2)
    caster = rays.RayCaster(_spec(ph, 2))
    caster.cast(ph.d, 0)
    caster._in.close()
    assert caster._proc.wait(timeout=60) == 0
    caster.abort()  # releases the shared memory's descriptor
