"""The simulation loop: MuJoCo physics, the route follower, the laser's ray casting and the recording.

Controller and recording run at 50 Hz with several physics steps in between (``mj_step`` with ``nstep``);
the laser fires on its own schedule at exact physics steps (after ``mj_kinematics`` so that the ray origin and
the recorded ground truth are the same state) with one batched ``mj_multiRay``. Sensor models and the event
log are computed afterwards from the recorded arrays (``sensors``, ``events``).
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import navscope
from navscope.dataset import Dataset, Event, Imu, PoseStream, Scans, Wheels
from navscope.errors import ConfigError
from navscope.progress import Progress, checked_progress
from navscope.sim import events as ev
from navscope.sim import sensors as sn
from navscope.sim.controller import RouteFollower
from navscope.sim.model import ROBOT_GROUP, WHEELS, LaserModel, RobotModel, compile_model
from navscope.sim.world import World, load_world

__all__ = ["simulate", "simulate_to_file", "OVERRIDE_KEYS", "check_overrides"]

OVERRIDE_KEYS = {
    "laser.noise": "laser range noise sigma, m",
    "laser.rate": "laser rate, Hz",
    "drive.speed": "route cruise speed, m/s",
    "floor.friction": "friction of the floor outside the world's patches",
    "ins.sigma": "INS noise factor (USARSim Sigma)",
    "encoders.scale_error": "bound of the per-run encoder scale error",
    "encoders.track_error": "odometry's track-width error E_b - 1 (configured / physics-effective - 1), exact for every seed",
    "encoders.diameter_ratio": "odometry's unknown right/left wheel-diameter ratio E_d, exact for every seed",
    "operator.variability": "scale of the per-seed start-pose (1 cm, 0.5 deg) and speed (3 %) variations; 0 = none",
}

TIMESTEP = 0.004  # physics step, s
CONTROL_RATE = 50.0  # controller, ground truth, encoders, IMU, Hz
SETTLE = 0.5  # s of settling on the wheels before t = 0


def _quat_to_rpy(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.column_stack([roll, pitch, yaw])


def _apply_overrides(overrides: dict | None, laser: LaserModel, enc: sn.EncoderModel, insm: sn.InsModel):
    speed = None
    friction = None
    operator = 1.0
    for key, value in (overrides or {}).items():
        if key not in OVERRIDE_KEYS:
            raise ConfigError(f"overrides: unknown key '{key}' (known: {', '.join(OVERRIDE_KEYS)})")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"overrides: {key} must be a number, got {value!r}") from None
        if not math.isfinite(v):
            raise ConfigError(f"overrides: {key} must be finite, got {value!r}")
        if key == "laser.noise":
            if v < 0:
                raise ConfigError(f"overrides: laser.noise must be >= 0, got {v}")
            laser.noise = v
        elif key == "laser.rate":
            if not (0 < v <= CONTROL_RATE):
                raise ConfigError(f"overrides: laser.rate must be in (0, {CONTROL_RATE:g}] Hz, got {v}")
            laser.rate = v
        elif key == "drive.speed":
            if not (0 < v <= 0.7):
                raise ConfigError(f"overrides: drive.speed must be in (0, 0.7] m/s (the P2AT's range), got {v}")
            speed = v
        elif key == "floor.friction":
            if not (0 < v <= 5):
                raise ConfigError(f"overrides: floor.friction must be in (0, 5], got {v}")
            friction = v
        elif key == "ins.sigma":
            if v < 0:
                raise ConfigError(f"overrides: ins.sigma must be >= 0, got {v}")
            insm.sigma = v
        elif key == "encoders.scale_error":
            if not (0 <= v < 0.5):
                raise ConfigError(f"overrides: encoders.scale_error must be in [0, 0.5), got {v}")
            enc.scale_error = v
        elif key == "encoders.track_error":
            if not (-0.5 < v < 0.5):
                raise ConfigError(f"overrides: encoders.track_error must be in (-0.5, 0.5), got {v}")
            enc.track_error = v
            enc.track_error_spread = 0.0
        elif key == "encoders.diameter_ratio":
            if not (0.8 <= v <= 1.25):
                raise ConfigError(f"overrides: encoders.diameter_ratio must be in [0.8, 1.25], got {v}")
            enc.diameter_ratio = v
            enc.diameter_ratio_spread = 0.0
        elif key == "operator.variability":
            if not (0 <= v <= 10):
                raise ConfigError(f"overrides: operator.variability must be in [0, 10], got {v}")
            operator = v
    return speed, friction, operator


def check_overrides(overrides: dict | None) -> None:
    """Refuse what ``simulate(..., overrides=...)`` would refuse (an unknown key, a value outside its bounds),
    without simulating: the same checks, on throw-away models. Campaigns call it for every swept value before
    any trial runs."""
    _apply_overrides(overrides, LaserModel(), sn.EncoderModel(rate=CONTROL_RATE), sn.InsModel())


def _route_length(world: World) -> float:
    pts = [world.route.start[:2]] + [tuple(p) for p in world.route.waypoints]
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts[:-1], pts[1:]))


class _Movers:
    """Positions of the movers along their paths (back and forth, or around when ``loop``)."""

    def __init__(self, world: World):
        self.paths = []
        for mv in world.movers:
            pts = [tuple(map(float, p)) for p in mv.path]
            if mv.loop:
                pts.append(pts[0])
            cum = [0.0]
            for a, b in zip(pts[:-1], pts[1:]):
                cum.append(cum[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
            self.paths.append((pts, cum, cum[-1], float(mv.speed), bool(mv.loop), float(mv.delay)))

    def at(self, i: int, t: float) -> tuple[float, float, float]:
        pts, cum, total, speed, loop, delay = self.paths[i]
        s = max(0.0, t - delay) * speed
        sign = 1.0
        if loop:
            s = s % total
        else:
            s = s % (2 * total)
            if s > total:
                s = 2 * total - s
                sign = -1.0
        k = min(max(bisect.bisect_right(cum, s) - 1, 0), len(cum) - 2)
        (x1, y1), (x2, y2) = pts[k], pts[k + 1]
        u = (s - cum[k]) / max(cum[k + 1] - cum[k], 1e-12)
        return x1 + u * (x2 - x1), y1 + u * (y2 - y1), math.atan2(sign * (y2 - y1), sign * (x2 - x1))


def simulate(
    world: Any,
    seed: int = 0,
    duration: float | None = None,
    rate_laser: float = 10.0,
    overrides: dict | None = None,
    progress: Progress | None = None,
) -> Dataset:
    """Simulate ``world`` (a built-in name, a YAML path, YAML text or a World) and return the reference dataset.

    The same world, seed and parameters give the same arrays, bit for bit. ``progress("simulate", done,
    total)`` (:mod:`navscope.progress`) is called every simulated second, in whole simulated seconds; its
    last call, when the run ends (at the time cap or 2 s after the route's end), has ``done == total``.
    """
    report = checked_progress(progress, "simulate")
    w = load_world(world)
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"duration must be a positive number of seconds, got {duration}")
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise ConfigError(f"seed must be an integer, got {seed!r}") from None
    if seed < 0:
        raise ConfigError(f"seed must be >= 0, got {seed}")
    if not (0 < rate_laser <= CONTROL_RATE):
        raise ConfigError(
            f"rate_laser must be in (0, {CONTROL_RATE:g}] Hz (ground truth runs at {CONTROL_RATE:g} Hz), got {rate_laser}"
        )
    robot = RobotModel()
    laser = LaserModel(rate=float(rate_laser))
    enc_model = sn.EncoderModel(rate=CONTROL_RATE)
    imu_model = sn.ImuModel(rate=CONTROL_RATE)
    ins_model = sn.InsModel()
    speed_o, friction_o, operator_var = _apply_overrides(overrides, laser, enc_model, ins_model)
    speed = speed_o if speed_o is not None else w.route.speed
    # the operator's variability between trials: where the robot is put down and how fast it is driven
    rng_op = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed).spawn(6)[5]))
    jit = rng_op.normal(0.0, 1.0, size=4) * operator_var
    speed = float(min(0.7, speed * (1.0 + 0.03 * jit[3])))
    start_pose = (
        float(w.route.start[0] + 0.01 * jit[0]),
        float(w.route.start[1] + 0.01 * jit[1]),
        float(w.route.start[2] + math.radians(0.5) * jit[2]),
    )
    floor_friction = friction_o if friction_o is not None else w.friction

    sm = compile_model(w, robot, laser, floor_friction, TIMESTEP)
    m = sm.model
    d = mujoco.MjData(m)

    # ---------------------------------------------------------------- initial state, settling
    x0, y0, th0 = start_pose
    qadr = m.jnt_qposadr[0]
    d.qpos[qadr : qadr + 3] = (x0, y0, robot.wheel_radius + 0.002)
    d.qpos[qadr + 3 : qadr + 7] = (math.cos(th0 / 2), 0.0, 0.0, math.sin(th0 / 2))
    movers = _Movers(w)
    for i, mid in enumerate(sm.mover_mocap):
        mx, my, myaw = movers.at(i, 0.0)
        d.mocap_pos[mid, :2] = (mx, my)
        d.mocap_quat[mid] = (math.cos(myaw / 2), 0.0, 0.0, math.sin(myaw / 2))
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, nstep=int(round(SETTLE / TIMESTEP)))
    d.time = 0.0

    # ---------------------------------------------------------------- schedule and buffers
    ctrl_dt = 1.0 / CONTROL_RATE
    sub = int(round(ctrl_dt / TIMESTEP))
    if duration is None:
        duration_cap = (
            w.duration
            if w.duration is not None
            else _route_length(w) / speed * 2.5 + 20.0 * len(w.route.waypoints) + 30.0
        )
        stop_when_done = w.duration is None
    else:
        duration_cap = float(duration)
        stop_when_done = False
    n_ticks = int(math.floor(duration_cap * CONTROL_RATE + 1e-9)) + 1
    total_steps = (n_ticks - 1) * sub
    scan_period_steps = 1.0 / (laser.rate * TIMESTEP)
    # an interlaced scanner: the odd beams of each scan are cast this many physics steps after the even ones
    odd_steps = int(round(w.quirks.laser.interlace / TIMESTEP))
    pending_odd: list[tuple[int, int]] = []  # (physics step, scan index) of odd sweeps still to cast
    n_scans_max = int(math.floor(total_steps / scan_period_steps + 1e-9)) + 1

    T = np.zeros(n_ticks)
    QP = np.zeros((n_ticks, 7))
    QV = np.zeros((n_ticks, 6))
    WQ = np.zeros((n_ticks, 4))
    WV = np.zeros((n_ticks, 4))
    SD = np.zeros((n_ticks, 6))
    CF = np.zeros(n_ticks)  # robot vs wall/obstacle/mover: total normal force, N
    CG = np.full(n_ticks, -1, dtype=np.int32)  # the geom touched (first)
    CP = np.zeros(n_ticks, dtype=np.int8)  # which robot part: 1 body, 2 wheel, 3 both
    BU = np.full(n_ticks, -1, dtype=np.int32)  # bump under a wheel
    ST = np.zeros(n_scans_max)
    SDIST = np.zeros((n_scans_max, laser.beams))
    SGEOM = np.zeros((n_scans_max, laser.beams), dtype=np.int32)
    SLASER = np.zeros((n_scans_max, 12))  # laser position and orientation (world) at each scan
    SNORM = np.zeros((n_scans_max, laser.beams, 3), dtype=np.float32)  # surface normals of the hits (world)

    nray = laser.beams
    ang = laser.angle_min + laser.angle_increment * np.arange(nray)
    local = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(nray)])
    geomgroup = np.ones(6, dtype=np.uint8)
    geomgroup[ROBOT_GROUP] = 0
    ray_gid = np.zeros(nray, dtype=np.int32)
    ray_dist = np.zeros(nray)
    ray_normal = np.zeros(nray * 3)
    vec = np.zeros(nray * 3)

    robot_geom = np.zeros(m.ngeom, dtype=np.int8)
    robot_geom[sm.chassis_geoms] = 1
    robot_geom[sm.wheel_geoms] = 2
    obstacle_mask = sm.obstacle_geom_mask
    bump_index = sm.bump_geom_index
    # what a contact between two geoms means: 1 robot vs wall/obstacle/mover, 2 wheel on a bump
    is_robot = robot_geom > 0
    is_wheel = robot_geom == 2
    is_bump = bump_index >= 0
    pair_code = np.zeros((m.ngeom, m.ngeom), dtype=np.int8)
    pair_code[np.ix_(is_robot, obstacle_mask)] = 1
    pair_code[np.ix_(obstacle_mask, is_robot)] = 1
    pair_code[np.ix_(is_wheel, is_bump)] = 2
    pair_code[np.ix_(is_bump, is_wheel)] = 2
    wheel_qpos = sm.wheel_qpos
    wheel_dof = sm.wheel_dof
    site = sm.laser_site
    r = robot.wheel_radius
    half_b = robot.effective_track / 2
    wmax = robot.top_speed / r
    f6 = np.zeros(6)
    mover_ids = sm.mover_mocap
    n_movers = len(mover_ids)

    follower = RouteFollower(
        start=start_pose,
        waypoints=list(w.route.waypoints),
        speed=speed,
        tolerance=w.route.tolerance,
        push_time=w.route.push_time,
    )

    cap_s = int(round(duration_cap))
    if report is not None:
        report("simulate", 0, cap_s)

    step = 0
    next_scan = 0
    n_scans = 0
    done_at = None
    k_end = n_ticks
    qv0 = m.jnt_dofadr[0]

    def scan() -> None:
        nonlocal n_scans
        mujoco.mj_kinematics(m, d)
        pnt = d.site_xpos[site]
        R = d.site_xmat[site].reshape(3, 3)
        vec[:] = (local @ R.T).ravel()
        mujoco.mj_multiRay(m, d, pnt, vec, geomgroup, 1, -1, ray_gid, ray_dist, ray_normal, nray, laser.range_max)
        ST[n_scans] = step * TIMESTEP
        SDIST[n_scans] = ray_dist
        SGEOM[n_scans] = ray_gid
        SNORM[n_scans] = ray_normal.reshape(nray, 3)
        SLASER[n_scans, :3] = pnt
        SLASER[n_scans, 3:] = d.site_xmat[site]
        if odd_steps:
            pending_odd.append((step + odd_steps, n_scans))
        n_scans += 1

    def odd_sweep(i: int) -> None:
        # the second sweep of scan i, from where the laser is now: its odd beams replace the first cast's
        mujoco.mj_kinematics(m, d)
        pnt = d.site_xpos[site]
        R = d.site_xmat[site].reshape(3, 3)
        vec[:] = (local @ R.T).ravel()
        mujoco.mj_multiRay(m, d, pnt, vec, geomgroup, 1, -1, ray_gid, ray_dist, ray_normal, nray, laser.range_max)
        SDIST[i, 1::2] = ray_dist[1::2]
        SGEOM[i, 1::2] = ray_gid[1::2]
        SNORM[i, 1::2] = ray_normal.reshape(nray, 3)[1::2]

    def record(k: int) -> None:
        T[k] = step * TIMESTEP
        QP[k] = d.qpos[qadr : qadr + 7]
        QV[k] = d.qvel[qv0 : qv0 + 6]
        WQ[k] = d.qpos[wheel_qpos]
        WV[k] = d.qvel[wheel_dof]
        SD[k] = d.sensordata[:6]
        ncon = d.ncon
        if ncon:
            geom = d.contact.geom[:ncon]
            code = pair_code[geom[:, 0], geom[:, 1]]
            if code.any():
                hit = np.flatnonzero(code == 1)
                if hit.size:
                    tot = 0.0
                    part = 0
                    for i in hit:
                        mujoco.mj_contactForce(m, d, int(i), f6)
                        tot += abs(f6[0])
                        g1, g2 = int(geom[i, 0]), int(geom[i, 1])
                        part |= int(robot_geom[g1] | robot_geom[g2])
                    CF[k] = tot
                    g1, g2 = int(geom[hit[0], 0]), int(geom[hit[0], 1])
                    CG[k] = g2 if robot_geom[g1] else g1
                    CP[k] = part
                on = np.flatnonzero(code == 2)
                if on.size:
                    g1, g2 = int(geom[on[0], 0]), int(geom[on[0], 1])
                    BU[k] = max(bump_index[g1], bump_index[g2])

    # the scan at t = 0 and the first record
    mujoco.mj_kinematics(m, d)
    scan()
    next_scan = 1
    record(0)
    for k in range(1, n_ticks):
        t = (k - 1) * ctrl_dt
        q = d.qpos
        qw, qx, qy, qz = q[qadr + 3], q[qadr + 4], q[qadr + 5], q[qadr + 6]
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        v, om = follower.command(t, q[qadr], q[qadr + 1], yaw, ctrl_dt)
        wl = (v - om * half_b) / r
        wr = (v + om * half_b) / r
        big = max(abs(wl), abs(wr))
        if big > wmax:
            wl *= wmax / big
            wr *= wmax / big
        d.ctrl[0] = wl
        d.ctrl[1] = wr
        d.ctrl[2] = wl
        d.ctrl[3] = wr
        for i in range(n_movers):
            mx, my, myaw = movers.at(i, t + ctrl_dt)
            mid = mover_ids[i]
            d.mocap_pos[mid, 0] = mx
            d.mocap_pos[mid, 1] = my
            d.mocap_quat[mid] = (math.cos(myaw / 2), 0.0, 0.0, math.sin(myaw / 2))
        target = step + sub
        while True:
            s_step = int(round(next_scan * scan_period_steps))
            scan_due = s_step <= target and n_scans < n_scans_max
            odd_due = bool(pending_odd) and pending_odd[0][0] <= target
            if not (scan_due or odd_due):
                break
            if odd_due and (not scan_due or pending_odd[0][0] <= s_step):
                o_step, i = pending_odd.pop(0)
                if o_step > step:
                    mujoco.mj_step(m, d, nstep=o_step - step)
                    step = o_step
                odd_sweep(i)
                continue
            if s_step > step:
                mujoco.mj_step(m, d, nstep=s_step - step)
                step = s_step
            scan()
            next_scan += 1
        if target > step:
            mujoco.mj_step(m, d, nstep=target - step)
            step = target
        record(k)
        if report is not None and k % int(CONTROL_RATE) == 0:
            report("simulate", min(int(round(k * ctrl_dt)), cap_s), cap_s)
        if stop_when_done and follower.done:
            if done_at is None:
                done_at = k
            elif k - done_at >= int(2.0 * CONTROL_RATE):
                k_end = k + 1
                break
    if report is not None:
        # the route may end before the time cap: the run is complete, so its progress ends full at its end
        end_s = int(round((k_end - 1) * ctrl_dt))
        report("simulate", end_s, end_s)

    # ---------------------------------------------------------------- trim
    T, QP, QV, WQ, WV, SD = T[:k_end], QP[:k_end], QV[:k_end], WQ[:k_end], WV[:k_end], SD[:k_end]
    CF, CG, CP, BU = CF[:k_end], CG[:k_end], CP[:k_end], BU[:k_end]
    t_end = T[-1]
    keep = ST[:n_scans] <= t_end + 1e-9
    ns = int(keep.sum())
    ST, SDIST, SGEOM, SNORM, SLASER = ST[:ns], SDIST[:ns], SGEOM[:ns], SNORM[:ns], SLASER[:ns]
    # the cutoff of mj_multiRay culls by bounding volumes: hits beyond the range are no return
    far = laser.range_max < SDIST
    SDIST[far] = -1.0
    SGEOM[far] = -1

    return _assemble(
        w,
        seed,
        sm,
        robot,
        laser,
        enc_model,
        imu_model,
        ins_model,
        floor_friction,
        speed,
        overrides,
        T,
        QP,
        QV,
        WQ,
        WV,
        SD,
        CF,
        CG,
        CP,
        BU,
        ST,
        SDIST,
        SGEOM,
        SNORM,
        SLASER,
        follower,
    )


def _assemble(
    w,
    seed,
    sm,
    robot,
    laser,
    enc_model,
    imu_model,
    ins_model,
    floor_friction,
    speed,
    overrides,
    T,
    QP,
    QV,
    WQ,
    WV,
    SD,
    CF,
    CG,
    CP,
    BU,
    ST,
    SDIST,
    SGEOM,
    SNORM,
    SLASER,
    follower,
) -> Dataset:
    ss = np.random.SeedSequence(seed)
    rng_laser, rng_enc, rng_imu, rng_ins, rng_fault = (np.random.Generator(np.random.PCG64(s)) for s in ss.spawn(5))

    # ground truth (body origin), with z, roll, pitch and body-frame velocities
    rpy = _quat_to_rpy(QP[:, 3:7])
    # free-joint linear velocity is in the world frame, angular velocity in the body frame
    R = np.empty((len(T), 3, 3))
    qw, qx, qy, qz = QP[:, 3], QP[:, 4], QP[:, 5], QP[:, 6]
    R[:, 0, 0] = 1 - 2 * (qy * qy + qz * qz)
    R[:, 0, 1] = 2 * (qx * qy - qz * qw)
    R[:, 0, 2] = 2 * (qx * qz + qy * qw)
    R[:, 1, 0] = 2 * (qx * qy + qz * qw)
    R[:, 1, 1] = 1 - 2 * (qx * qx + qz * qz)
    R[:, 1, 2] = 2 * (qy * qz - qx * qw)
    R[:, 2, 0] = 2 * (qx * qz - qy * qw)
    R[:, 2, 1] = 2 * (qy * qz + qx * qw)
    R[:, 2, 2] = 1 - 2 * (qx * qx + qy * qy)
    v_body = np.einsum("nji,nj->ni", R, QV[:, 0:3])
    w_body = QV[:, 3:6]
    gt = PoseStream(
        T.copy(),
        np.column_stack([QP[:, 0], QP[:, 1], rpy[:, 2]]),
        frame_id="world",
        extra={
            "z": QP[:, 2].copy(),
            "roll": rpy[:, 0].copy(),
            "pitch": rpy[:, 1].copy(),
            "vx": v_body[:, 0].copy(),
            "vy": v_body[:, 1].copy(),
            "wz": w_body[:, 2].copy(),
        },
    )

    # laser
    ranges = sn.laser_ranges(SDIST, laser.noise, laser.quantization, laser.range_max, rng_laser)
    fault_spans = sn.apply_laser_faults(ST, ranges, w.faults, laser.range_max, rng_fault)
    scans = Scans(
        ST.copy(), ranges, laser.angle_min, laser.angle_increment, laser.range_min, laser.range_max, frame_id="laser"
    )

    # encoders and the robot's own odometry
    pos, scale = sn.encoders(WQ, enc_model, rng_enc)
    wvel = np.zeros_like(pos)
    if len(T) > 1:
        wvel[1:] = np.diff(pos, axis=0) / np.diff(T)[:, None]
    wheels = Wheels(T.copy(), pos, list(WHEELS), velocity=wvel)
    # the robot's own odometry, with this robot's systematic errors (drawn after the tick scales, so those
    # stay as they were)
    e_b, e_d = enc_model.draw_systematic(rng_enc)
    track_cfg = robot.effective_track * (1.0 + e_b)
    odo = sn.encoder_odometry(pos, robot.wheel_radius, track_cfg, e_d)
    r_l, r_r = sn.side_radii(robot.wheel_radius, e_d)
    left_v = 0.5 * (wvel[:, 0] + wvel[:, 2]) * r_l
    right_v = 0.5 * (wvel[:, 1] + wvel[:, 3]) * r_r
    odo_v = 0.5 * (left_v + right_v)
    odo_w = (right_v - left_v) / track_cfg
    oq = w.quirks.odometry
    odo, odo_v, odo_w, stalls = sn.odometry_quirks(T, odo, odo_v, odo_w, oq)
    odom = PoseStream(T.copy(), odo, frame_id="odom", extra={"vx": odo_v, "wz": odo_w})

    # IMU
    gyro, accel, imu_bias = sn.imu(SD[:, 0:3], SD[:, 3:6], imu_model, rng_imu)
    imu_stream = Imu(T.copy(), gyro, accel)

    # INS at its own ticks, from the true pose
    every = max(1, int(round(CONTROL_RATE / ins_model.rate)))
    idx = np.arange(0, len(T), every)
    ins_p, ins_a, ins_bias = sn.ins(QP[idx, 0:3], rpy[idx], ins_model, rng_ins)
    ins_stream = PoseStream(
        T[idx].copy(),
        np.column_stack([ins_p[:, 0], ins_p[:, 1], ins_a[:, 2]]),
        frame_id="world",
        extra={"z": ins_p[:, 2], "roll": ins_a[:, 0], "pitch": ins_a[:, 1]},
    )

    # events from the recorded physics
    events = ev.detect_events(
        w,
        sm,
        robot,
        laser,
        T,
        gt.poses,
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
        SNORM,
        SLASER,
    )
    # odometry stalls: a logging artefact, an event of its own (not wheel slip)
    for a, b, jump in stalls:
        at = (float(gt.poses[a, 0]), float(gt.poses[a, 1]), float(gt.poses[a, 2]))
        events.append(
            Event(
                "odom_stall",
                float(T[a]),
                float(T[b]),
                at,
                float(b - a),
                {"samples": int(b - a), "released": jump, "latency": oq.latency, "unit": "samples"},
            )
        )
    events.sort(key=lambda e: (e.t_start, e.kind))
    laser_meta = laser.to_dict()
    odd_steps = int(round(w.quirks.laser.interlace / TIMESTEP))
    laser_meta["interlace"] = {
        "sweeps": 2 if odd_steps else 1,
        "offset": odd_steps * TIMESTEP,
        "later": "odd beams" if odd_steps else None,
        "model": "each scan is two interleaved sweeps: the even beams at the scan's stamp, "
        "the odd beams cast 'offset' s later from where the laser is then",
    }

    models = {
        "robot": robot.to_dict(),
        "laser": laser_meta,
        "encoders": {
            **enc_model.to_dict(),
            "scale": scale.tolist(),
            "names": list(WHEELS),
            "E_b": 1.0 + e_b,
            "E_d": e_d,
            "track_error_drawn": e_b,
            "diameter_ratio_drawn": e_d,
            "configured_track": track_cfg,
            "effective_track": robot.effective_track,
        },
        "odometry": {
            "model": "skid-steer: v = (r_L wL + r_R wR) / 2, w = (r_R wR - r_L wL) / configured_track; wL, wR side "
            "means; r_L = 2 r / (E_d + 1), r_R = 2 r E_d / (E_d + 1); configured_track = E_b * "
            "effective_track (Borenstein systematic errors, models.encoders)",
            "wheel_radius": robot.wheel_radius,
            "wheel_radius_left": r_l,
            "wheel_radius_right": r_r,
            "effective_track": robot.effective_track,
            "configured_track": track_cfg,
            "E_b": 1.0 + e_b,
            "E_d": e_d,
            "rate": CONTROL_RATE,
            "frame": "odom (starts at the origin)",
            "latency": oq.latency,
            "stalls": {
                "at": list(oq.stall_at),
                "every": oq.stall_every,
                "samples": oq.stall_samples,
                "count": len(stalls),
            },
        },
        "imu": {**imu_model.to_dict(), **imu_bias},
        "ins": {**ins_model.to_dict(), **ins_bias, "frame": "world (starts at the true pose)"},
        "ground_truth": {
            "rate": CONTROL_RATE,
            "frame": "world",
            "point": "body origin, between the axles, at axle height",
        },
    }
    meta = {
        "source": "sim",
        "format": "sim",
        "world": w.source,
        "world_name": w.name,
        "seed": int(seed),
        "version": navscope.__version__,
        "models": models,
        "physics": {
            "engine": "mujoco",
            "mujoco_version": mujoco.__version__,
            "timestep": TIMESTEP,
            "control_rate": CONTROL_RATE,
            "floor_friction": floor_friction,
        },
        "route": {"speed": speed, "start": [float(v) for v in follower.start], "waypoints": follower.summary()},
        "overrides": dict(overrides or {}),
        "mjcf": sm.xml,
    }
    return Dataset(
        scans=scans, odom=odom, wheels=wheels, imu=imu_stream, ins=ins_stream, ground_truth=gt, meta=meta, events=events
    )


def simulate_to_file(
    world: Any,
    seed: int = 0,
    out: str | Path | None = None,
    duration: float | None = None,
    rate_laser: float = 10.0,
    progress: Progress | None = None,
    overrides: dict | None = None,
) -> Path:
    """Simulate and write the dataset with ``navscope.io.save`` (the format follows the extension of ``out``)."""
    if out is None:
        raise ConfigError("simulate_to_file: 'out' (the dataset file to write, e.g. run.mcap) is required")
    ds = simulate(world, seed=seed, duration=duration, rate_laser=rate_laser, overrides=overrides, progress=progress)
    from navscope.io import save

    return Path(save(ds, out))
