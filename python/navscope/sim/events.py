"""The event log, read off the recorded physics: contacts, wheel slip, bumps, tilt, laser faults, movers in view.

Each event is a :class:`navscope.Event` with its kind, interval, the ground-truth pose at its start and a
magnitude (contact: peak normal force in N; slip: peak slip speed in m/s; bump: the bump's height in m; tilt:
peak |roll| or |pitch| in rad; laser_fault: the fault's magnitude or 1; mover_in_view: the most beams on it;
degenerate_view: 1 - the smallest condition number lambda_min / lambda_max of the scene's information matrix).
The events are built here in memory units (s, m, rad); their written form, whose field names carry the units
(``t_start_s``, ``pose`` ``{x_m, y_m, theta_deg}``, ``magnitude_unit``, ``pitch_deg``, ``min_range_m`` ...),
is made in one place, :meth:`navscope.dataset.Event.to_dict`: a new detail key with a unit is added there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from navscope.dataset import Event

__all__ = ["detect_events", "view_geometry", "runs", "SLIP_THRESHOLD", "TILT_THRESHOLD", "DEGENERATE_CONDITION"]

SLIP_THRESHOLD = 0.1  # m/s between a side's wheel surface speed and its ground speed
SLIP_MIN_DURATION = 0.3  # s
TILT_THRESHOLD = 0.05  # rad (about 3 degrees)
DEGENERATE_CONDITION = 0.01  # lambda_min / lambda_max of the scene's point-to-line information matrix
FEW_RETURNS = 0.2  # fraction of beams with a return


def runs(mask: np.ndarray, max_gap: int = 0, min_len: int = 1) -> list[tuple[int, int]]:
    """Index intervals [a, b) where ``mask`` holds, joining runs separated by at most ``max_gap`` samples."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return []
    padded = np.concatenate([[False], mask, [False]])
    diff = np.diff(padded.astype(np.int8))
    starts = np.flatnonzero(diff == 1)
    ends = np.flatnonzero(diff == -1)
    out: list[list[int]] = []
    for a, b in zip(starts, ends):
        if out and a - out[-1][1] <= max_gap:
            out[-1][1] = int(b)
        else:
            out.append([int(a), int(b)])
    return [(a, b) for a, b in out if b - a >= min_len]


def _pose(poses: np.ndarray, k: int) -> tuple[float, float, float]:
    p = poses[min(k, len(poses) - 1)]
    return (float(p[0]), float(p[1]), float(p[2]))


def view_geometry(
    dist: np.ndarray,
    normals: np.ndarray,
    laser_pose: np.ndarray,
    laser,
    done: Mapping[int, dict[str, np.ndarray]] | None = None,
) -> dict[str, np.ndarray]:
    """What the true scene lets a scan matcher observe, per scan (from the exact hits and surface normals).

    The point-to-line information matrix H = sum a a^T with a = [n_x, n_y, (p x n) / L] in the laser frame
    (L = mean range, so that rotation and translation compare), over the beams that hit something within range.
    Returns ``condition`` (lambda_min / lambda_max), ``weak`` (unit eigenvector of lambda_min, laser frame),
    ``weak_world`` (its translation part in the world, unit or zero), ``valid_ratio`` and ``eig`` (N, 3).
    Computed in blocks of scans: the (scans, beams, 3) temporaries of an hour-long drive would take most of a
    GB. ``done``: blocks already computed (:func:`view_block` of the same rows), by their first scan; a full
    block found there is taken as it is (the simulator computes them while it drives).
    """
    n = dist.shape[0]
    done = done or {}
    parts = [
        done[a]
        if a in done and a + VIEW_BLOCK <= n
        else view_block(dist[a : a + VIEW_BLOCK], normals[a : a + VIEW_BLOCK], laser_pose[a : a + VIEW_BLOCK], laser)
        for a in range(0, max(n, 1), VIEW_BLOCK)
    ]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


#: scans per block of view_geometry (a few MB of temporaries per block)
VIEW_BLOCK = 2048


def view_block(dist: np.ndarray, normals: np.ndarray, laser_pose: np.ndarray, laser) -> dict[str, np.ndarray]:
    """:func:`view_geometry` of one block of scans (``VIEW_BLOCK`` scans, the last block fewer)."""
    n_scans, nb = dist.shape
    ang = laser.angle_min + laser.angle_increment * np.arange(nb)
    valid = (dist > laser.range_min) & (dist <= laser.range_max)
    R = laser_pose[:, 3:].reshape(n_scans, 3, 3)
    # normals into the laser frame: n_l = R^T n_w
    nl = np.einsum("nji,nbj->nbi", R, normals.astype(float))
    nx, ny = nl[..., 0], nl[..., 1]
    norm = np.hypot(nx, ny)
    ok = valid & (norm > 0.3)  # a mostly vertical surface (not the floor seen by a tilted laser)
    norm = np.where(ok, norm, 1.0)
    nx, ny = np.where(ok, nx / norm, 0.0), np.where(ok, ny / norm, 0.0)
    px, py = dist * np.cos(ang), dist * np.sin(ang)
    cnt = ok.sum(axis=1)
    L = np.where(cnt > 0, (np.where(ok, dist, 0.0)).sum(axis=1) / np.maximum(cnt, 1), 1.0)
    rot = np.where(ok, (px * ny - py * nx) / L[:, None], 0.0)
    A = np.stack([nx, ny, rot], axis=-1)
    H = np.einsum("nbi,nbj->nij", A, A)
    eig, vec = np.linalg.eigh(H)
    cond = np.where(eig[:, 2] > 0, np.clip(eig[:, 0], 0.0, None) / np.where(eig[:, 2] > 0, eig[:, 2], 1.0), 0.0)
    weak = vec[:, :, 0]
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    wx = c * weak[:, 0] - s * weak[:, 1]
    wy = s * weak[:, 0] + c * weak[:, 1]
    return {
        "condition": cond,
        "weak": weak,
        "weak_world": np.column_stack([wx, wy]),
        "valid_ratio": cnt / nb,
        "eig": eig,
    }


class Recording(Protocol):
    """What the event log reads of the recorded physics (the testbed's recording, ``sim.engine``): per control
    tick ``t``, ``wheel_vel`` (n, 4) rad/s, ``contact_force`` (n,) N, ``contact_geom`` and ``contact_part``
    (n,), ``bump`` (n,); per scan ``scan_t``, ``scan_dist`` and ``scan_geom`` (s, beams), ``scan_normal`` (s,
    beams, 3) and ``scan_laser`` (s, 12)."""

    t: np.ndarray
    wheel_vel: np.ndarray
    contact_force: np.ndarray
    contact_geom: np.ndarray
    contact_part: np.ndarray
    bump: np.ndarray
    scan_t: np.ndarray
    scan_dist: np.ndarray
    scan_geom: np.ndarray
    scan_normal: np.ndarray
    scan_laser: np.ndarray


@dataclass(frozen=True)
class _Ticks:
    """The control ticks an event log is read over: stamps, the true poses and the tick period."""

    t: np.ndarray
    poses: np.ndarray
    dt: float

    def end(self, b: int) -> float:
        """The end stamp of a run of ticks [a, b)."""
        return float(self.t[min(b, len(self.t) - 1)])

    def pose(self, k: int) -> tuple[float, float, float]:
        return _pose(self.poses, k)


def detect_events(
    world: Any,
    sm: Any,
    robot: Any,
    laser: Any,
    rec: Recording,
    poses: np.ndarray,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    fault_spans: Any,
) -> list[Event]:
    """The events of one recording, in time order: ``motion`` = (rpy, body-frame linear velocity, body-frame
    angular velocity) per tick, ``poses`` the true (x, y, theta) per tick, ``fault_spans`` the scans each of
    the world's laser faults covers."""
    n = len(rec.t)
    if n == 0:
        return []
    rpy, v_body, w_body = motion
    ticks = _Ticks(rec.t, poses, float(rec.t[1] - rec.t[0]) if n > 1 else 0.02)
    events = (
        _contacts(ticks, rec, sm)
        + _slips(ticks, rec, robot, v_body, w_body)
        + _bumps(ticks, rec, world, rpy)
        + _tilts(ticks, rec, sm, rpy)
        + _laser_faults(ticks, rec, world, fault_spans)
        + _movers_in_view(ticks, rec, world, sm)
        + _degenerate_views(ticks, rec, laser)
    )
    events.sort(key=lambda e: (e.t_start, e.kind))
    return events


def _contacts(ticks: _Ticks, rec: Recording, sm: Any) -> list[Event]:
    """The robot (body or wheels) against a wall, obstacle or mover."""
    out = []
    cf = rec.contact_force
    for a, b in runs(cf > 0, max_gap=int(0.5 / ticks.dt)):
        seg = cf[a:b]
        touched = sorted({sm.geom_label[g] for g in rec.contact_geom[a:b] if g >= 0})
        parts = int(np.bitwise_or.reduce(rec.contact_part[a:b].astype(np.int64)))
        details = {
            "with": touched,
            "part": {1: "body", 2: "wheel", 3: "body+wheel"}.get(parts, "body"),
            "mean_force": float(seg[seg > 0].mean()),
            "unit": "N",
        }
        out.append(Event("contact", float(ticks.t[a]), ticks.end(b), ticks.pose(a), float(seg.max()), details))
    return out


def _slips(ticks: _Ticks, rec: Recording, robot: Any, v_body: np.ndarray, w_body: np.ndarray) -> list[Event]:
    """Per side, wheel surface speed against the side's ground speed (skid-steer kinematics with the effective
    track width: the ground speed of a side's contact line is vx -/+ wz * B_eff / 2)."""
    r = robot.wheel_radius
    half_b = robot.effective_track / 2
    wv = rec.wheel_vel
    left_u = 0.5 * (wv[:, 0] + wv[:, 2]) * r
    right_u = 0.5 * (wv[:, 1] + wv[:, 3]) * r
    vx = v_body[:, 0]
    wz = w_body[:, 2]
    slip_l = left_u - (vx - wz * half_b)
    slip_r = right_u - (vx + wz * half_b)
    slip = np.maximum(np.abs(slip_l), np.abs(slip_r))
    out = []
    dt = ticks.dt
    for a, b in runs(slip > SLIP_THRESHOLD, max_gap=int(0.3 / dt), min_len=int(SLIP_MIN_DURATION / dt)):
        seg = slip[a:b]
        sides = [n for n, s in (("left", slip_l), ("right", slip_r)) if np.abs(s[a:b]).max() > SLIP_THRESHOLD]
        details = {"sides": sides, "mean_slip": float(seg.mean()), "unit": "m/s", "distance": float(np.sum(seg) * dt)}
        out.append(Event("slip", float(ticks.t[a]), ticks.end(b), ticks.pose(a), float(seg.max()), details))
    return out


def _bumps(ticks: _Ticks, rec: Recording, world: Any, rpy: np.ndarray) -> list[Event]:
    """A wheel on a bump."""
    bumps = [f.bump for f in world.floor]
    out = []
    for a, b in runs(rec.bump >= 0, max_gap=int(0.3 / ticks.dt)):
        ids = sorted({int(i) for i in rec.bump[a:b] if i >= 0})
        h = max(bumps[i].height for i in ids if bumps[i] is not None)
        details = {
            "bumps": ids,
            "peak_pitch": float(np.abs(rpy[a:b, 1]).max()),
            "peak_roll": float(np.abs(rpy[a:b, 0]).max()),
            "unit": "m",
        }
        out.append(Event("bump", float(ticks.t[a]), ticks.end(b), ticks.pose(a), float(h), details))
    return out


def _tilts(ticks: _Ticks, rec: Recording, sm: Any, rpy: np.ndarray) -> list[Event]:
    """Pitch or roll above the threshold (the scan plane tilts with the body), with the most floor beams of a
    scan inside it."""
    st, sgeom = rec.scan_t, rec.scan_geom
    tilt = np.maximum(np.abs(rpy[:, 0]), np.abs(rpy[:, 1]))
    floor_geom = np.array([lbl == "floor" or lbl.startswith(("patch", "bump")) for lbl in sm.geom_label])
    floor_beams = (
        (np.where(sgeom >= 0, floor_geom[np.clip(sgeom, 0, None)], False)).sum(axis=1) if len(st) else np.zeros(0)
    )
    out = []
    for a, b in runs(tilt > TILT_THRESHOLD, max_gap=int(0.1 / ticks.dt)):
        k = a + int(np.argmax(tilt[a:b]))
        sa, sb = np.searchsorted(st, [ticks.t[a], ticks.end(b) + 1e-9])
        details = {
            "axis": "pitch" if abs(rpy[k, 1]) >= abs(rpy[k, 0]) else "roll",
            "roll": float(rpy[k, 0]),
            "pitch": float(rpy[k, 1]),
            "threshold": TILT_THRESHOLD,
            "unit": "rad",
            "floor_beams": int(floor_beams[sa:sb].max()) if sb > sa else 0,
        }
        out.append(Event("tilt", float(ticks.t[a]), ticks.end(b), ticks.pose(a), float(tilt[a:b].max()), details))
    return out


def _laser_faults(ticks: _Ticks, rec: Recording, world: Any, fault_spans: Any) -> list[Event]:
    """The laser faults of the world's schedule, over the scans they covered."""
    out = []
    for f, (a, b) in zip(world.faults, fault_spans):
        if b <= a:
            continue
        k = int(np.searchsorted(ticks.t, rec.scan_t[a]))
        mag = f.magnitude if f.magnitude is not None else 1.0
        t_end = float(min(f.at + f.duration, ticks.t[-1]))
        details = {"fault": f.kind, "sensor": f.sensor, "scans": [int(a), int(b)]}
        out.append(Event("laser_fault", float(rec.scan_t[a]), t_end, ticks.pose(k), float(mag), details))
    return out


def _movers_in_view(ticks: _Ticks, rec: Recording, world: Any, sm: Any) -> list[Event]:
    """A mover in the field of view: a beam's first hit is a mover."""
    st = rec.scan_t
    if not (len(world.movers) and len(st)):
        return []
    g = rec.scan_geom
    hit_mover = np.where(g >= 0, sm.mover_geom_index[np.clip(g, 0, None)], -1)
    out = []
    for i in range(len(world.movers)):
        on = hit_mover == i
        count = on.sum(axis=1)
        for a, b in runs(count > 0, max_gap=10):
            k = int(np.searchsorted(ticks.t, st[a]))
            dists = rec.scan_dist[a:b][on[a:b]]
            details = {"mover": i, "min_range": float(dists.min()), "scans": [int(a), int(b)], "unit": "beams"}
            out.append(
                Event("mover_in_view", float(st[a]), float(st[b - 1]), ticks.pose(k), float(count[a:b].max()), details)
            )
    return out


def _view_axis(weak: np.ndarray, weak_world: np.ndarray) -> str | float:
    """The motion a degenerate view leaves free: "rotation", "x" or "y" (world axes within 15 degrees), else
    the direction's angle modulo 180 degrees (rad)."""
    if abs(weak[2]) > 0.7:
        return "rotation"
    d = weak_world / max(np.hypot(*weak_world), 1e-12)
    a_mod = (float(np.arctan2(d[1], d[0])) + np.pi / 2) % np.pi - np.pi / 2  # direction modulo 180 degrees
    if abs(a_mod) < np.radians(15):
        return "x"
    if abs(abs(a_mod) - np.pi / 2) < np.radians(15):
        return "y"
    return round(float(a_mod), 4)


def _degenerate_views(ticks: _Ticks, rec: Recording, laser: Any) -> list[Event]:
    """The true scene does not constrain one motion of the laser (a corridor's axis, a round room's rotation)
    or returns too few points."""
    st = rec.scan_t
    if not len(st):
        return []
    # the blocks the simulator computed while it drove, if any (sim.engine: ``view_done``)
    geo = view_geometry(rec.scan_dist, rec.scan_normal, rec.scan_laser, laser, getattr(rec, "view_done", None))
    cond, weak, ww, vr = geo["condition"], geo["weak"], geo["weak_world"], geo["valid_ratio"]
    bad = (cond < DEGENERATE_CONDITION) | (vr < FEW_RETURNS)
    out = []
    for a, b in runs(bad, max_gap=2, min_len=3):
        k = a + int(np.argmin(cond[a:b]))
        details = {
            "axis": _view_axis(weak[k], ww[k]),
            "direction_world": [float(ww[k, 0]), float(ww[k, 1])],
            "condition": float(cond[k]),
            "valid_ratio": float(vr[a:b].min()),
            "few_returns": bool(vr[a:b].min() < FEW_RETURNS),
            "scans": [int(a), int(b)],
            "threshold": DEGENERATE_CONDITION,
        }
        kk = int(np.searchsorted(ticks.t, st[a]))
        mag = float(1.0 - cond[a:b].min())
        out.append(Event("degenerate_view", float(st[a]), float(st[b - 1]), ticks.pose(kk), mag, details))
    return out
