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


def view_geometry(dist: np.ndarray, normals: np.ndarray, laser_pose: np.ndarray, laser) -> dict[str, np.ndarray]:
    """What the true scene lets a scan matcher observe, per scan (from the exact hits and surface normals).

    The point-to-line information matrix H = sum a a^T with a = [n_x, n_y, (p x n) / L] in the laser frame
    (L = mean range, so that rotation and translation compare), over the beams that hit something within range.
    Returns ``condition`` (lambda_min / lambda_max), ``weak`` (unit eigenvector of lambda_min, laser frame),
    ``weak_world`` (its translation part in the world, unit or zero), ``valid_ratio`` and ``eig`` (N, 3).
    """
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


def detect_events(
    world,
    sm,
    robot,
    laser,
    T,
    poses,
    rpy,
    v_body,
    w_body,
    WV,
    CF,
    CG,
    CP,
    BU,
    ST,
    SGEOM,
    SDIST,
    fault_spans,
    SNORM=None,
    SLASER=None,
):
    events: list[Event] = []
    n = len(T)
    if n == 0:
        return events
    dt = float(T[1] - T[0]) if n > 1 else 0.02
    end_t = lambda b: float(T[min(b, n - 1)]) if b < n else float(T[-1])  # noqa: E731

    # contact: the robot (body or wheels) against a wall, obstacle or mover
    for a, b in runs(CF > 0, max_gap=int(0.5 / dt)):
        seg = CF[a:b]
        touched = sorted({sm.geom_label[g] for g in CG[a:b] if g >= 0})
        parts = int(np.bitwise_or.reduce(CP[a:b].astype(np.int64)))
        events.append(
            Event(
                "contact",
                float(T[a]),
                end_t(b),
                _pose(poses, a),
                float(seg.max()),
                {
                    "with": touched,
                    "part": {1: "body", 2: "wheel", 3: "body+wheel"}.get(parts, "body"),
                    "mean_force": float(seg[seg > 0].mean()),
                    "unit": "N",
                },
            )
        )

    # slip: per side, wheel surface speed against the side's ground speed (skid-steer kinematics with the
    # effective track width: the ground speed of a side's contact line is vx -/+ wz * B_eff / 2)
    r = robot.wheel_radius
    half_b = robot.effective_track / 2
    left_u = 0.5 * (WV[:, 0] + WV[:, 2]) * r
    right_u = 0.5 * (WV[:, 1] + WV[:, 3]) * r
    vx = v_body[:, 0]
    wz = w_body[:, 2]
    slip_l = left_u - (vx - wz * half_b)
    slip_r = right_u - (vx + wz * half_b)
    slip = np.maximum(np.abs(slip_l), np.abs(slip_r))
    for a, b in runs(slip > SLIP_THRESHOLD, max_gap=int(0.3 / dt), min_len=int(SLIP_MIN_DURATION / dt)):
        seg = slip[a:b]
        sides = []
        if np.abs(slip_l[a:b]).max() > SLIP_THRESHOLD:
            sides.append("left")
        if np.abs(slip_r[a:b]).max() > SLIP_THRESHOLD:
            sides.append("right")
        events.append(
            Event(
                "slip",
                float(T[a]),
                end_t(b),
                _pose(poses, a),
                float(seg.max()),
                {"sides": sides, "mean_slip": float(seg.mean()), "unit": "m/s", "distance": float(np.sum(seg) * dt)},
            )
        )

    # bump traversal: a wheel on a bump
    bumps = [f.bump for f in world.floor]
    for a, b in runs(BU >= 0, max_gap=int(0.3 / dt)):
        ids = sorted({int(i) for i in BU[a:b] if i >= 0})
        h = max(bumps[i].height for i in ids if bumps[i] is not None)
        events.append(
            Event(
                "bump",
                float(T[a]),
                end_t(b),
                _pose(poses, a),
                float(h),
                {
                    "bumps": ids,
                    "peak_pitch": float(np.abs(rpy[a:b, 1]).max()),
                    "peak_roll": float(np.abs(rpy[a:b, 0]).max()),
                    "unit": "m",
                },
            )
        )

    # tilt: pitch or roll above the threshold (the scan plane tilts with the body)
    tilt = np.maximum(np.abs(rpy[:, 0]), np.abs(rpy[:, 1]))
    floor_geom = np.array([lbl == "floor" or lbl.startswith(("patch", "bump")) for lbl in sm.geom_label])
    floor_beams = (
        (np.where(SGEOM >= 0, floor_geom[np.clip(SGEOM, 0, None)], False)).sum(axis=1) if len(ST) else np.zeros(0)
    )
    for a, b in runs(tilt > TILT_THRESHOLD, max_gap=int(0.1 / dt)):
        k = a + int(np.argmax(tilt[a:b]))
        axis = "pitch" if abs(rpy[k, 1]) >= abs(rpy[k, 0]) else "roll"
        sa, sb = np.searchsorted(ST, [T[a], end_t(b) + 1e-9])
        events.append(
            Event(
                "tilt",
                float(T[a]),
                end_t(b),
                _pose(poses, a),
                float(tilt[a:b].max()),
                {
                    "axis": axis,
                    "roll": float(rpy[k, 0]),
                    "pitch": float(rpy[k, 1]),
                    "threshold": TILT_THRESHOLD,
                    "unit": "rad",
                    "floor_beams": int(floor_beams[sa:sb].max()) if sb > sa else 0,
                },
            )
        )

    # laser faults from the world's schedule
    for f, (a, b) in zip(world.faults, fault_spans):
        if b <= a:
            continue
        k = int(np.searchsorted(T, ST[a]))
        mag = f.magnitude if f.magnitude is not None else 1.0
        events.append(
            Event(
                "laser_fault",
                float(ST[a]),
                float(min(f.at + f.duration, T[-1])),
                _pose(poses, k),
                float(mag),
                {"fault": f.kind, "sensor": f.sensor, "scans": [int(a), int(b)]},
            )
        )

    # movers in the field of view: a beam's first hit is a mover
    if len(world.movers) and len(ST):
        mover_of = sm.mover_geom_index
        g = SGEOM
        hit_mover = np.where(g >= 0, mover_of[np.clip(g, 0, None)], -1)
        for i in range(len(world.movers)):
            on = hit_mover == i
            count = on.sum(axis=1)
            for a, b in runs(count > 0, max_gap=10):
                k = int(np.searchsorted(T, ST[a]))
                dists = SDIST[a:b][on[a:b]]
                events.append(
                    Event(
                        "mover_in_view",
                        float(ST[a]),
                        float(ST[b - 1]),
                        _pose(poses, k),
                        float(count[a:b].max()),
                        {"mover": i, "min_range": float(dists.min()), "scans": [int(a), int(b)], "unit": "beams"},
                    )
                )
    # degenerate view: the true scene does not constrain one motion of the laser (a corridor's axis, a round
    # room's rotation) or returns too few points
    if SNORM is not None and len(ST):
        geo = view_geometry(SDIST, SNORM, SLASER, laser)
        cond, weak, ww, vr = geo["condition"], geo["weak"], geo["weak_world"], geo["valid_ratio"]
        bad = (cond < DEGENERATE_CONDITION) | (vr < FEW_RETURNS)
        for a, b in runs(bad, max_gap=2, min_len=3):
            k = a + int(np.argmin(cond[a:b]))
            few = bool(vr[a:b].min() < FEW_RETURNS)
            wv = weak[k]
            if abs(wv[2]) > 0.7:
                view_axis: str | float = "rotation"
            else:
                d = ww[k] / max(np.hypot(*ww[k]), 1e-12)
                ang = float(np.arctan2(d[1], d[0]))
                a_mod = (ang + np.pi / 2) % np.pi - np.pi / 2  # direction modulo 180 degrees
                if abs(a_mod) < np.radians(15):
                    view_axis = "x"
                elif abs(abs(a_mod) - np.pi / 2) < np.radians(15):
                    view_axis = "y"
                else:
                    view_axis = round(float(a_mod), 4)
            kk = int(np.searchsorted(T, ST[a]))
            events.append(
                Event(
                    "degenerate_view",
                    float(ST[a]),
                    float(ST[b - 1]),
                    _pose(poses, kk),
                    float(1.0 - cond[a:b].min()),
                    {
                        "axis": view_axis,
                        "direction_world": [float(ww[k, 0]), float(ww[k, 1])],
                        "condition": float(cond[k]),
                        "valid_ratio": float(vr[a:b].min()),
                        "few_returns": few,
                        "scans": [int(a), int(b)],
                        "threshold": DEGENERATE_CONDITION,
                    },
                )
            )
    events.sort(key=lambda e: (e.t_start, e.kind))
    return events
