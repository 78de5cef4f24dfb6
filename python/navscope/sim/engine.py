"""The simulation loop: MuJoCo physics, the route follower, the laser's ray casting and the recording.

Controller and recording run at 50 Hz with several physics steps in between (``mj_step`` with ``nstep``);
the laser fires on its own schedule at exact physics steps: the state of that step is handed to the laser
caster (``rays``: ``mj_kinematics``, then one batched ``mj_multiRay``, beside the physics on a long run), so
that the ray origin and the recorded ground truth are the same state. Sensor models and the event log are
computed afterwards from the recorded arrays (``sensors``, ``events``); the scans' view and hit geometry by
blocks, as each block is cast.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import navscope
from navscope.base.progress import Progress, checked_progress
from navscope.dataset import Dataset, Event, Imu, PoseStream, Scans, Wheels
from navscope.errors import ConfigError
from navscope.sim import events as ev
from navscope.sim import sensors as sn
from navscope.sim.controller import RouteFollower
from navscope.sim.model import ROBOT_GROUP, WHEELS, LaserModel, RobotModel, compile_model
from navscope.sim.rays import InlineCaster, RayCaster, hit_block, make_caster, trim_far
from navscope.sim.world import World, load_world

__all__ = ["simulate", "simulate_to_file", "OVERRIDE_KEYS", "check_overrides", "MAX_DURATION_S"]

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


#: the longest drive one simulation may record (s): 4 hours, some 4 GB of recorded streams; longer ones ran
#: for hours or failed on allocating tens of GiB
MAX_DURATION_S = 4 * 3600.0
#: the largest laser range noise sigma an override may set (m)
MAX_LASER_NOISE = 1.0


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
            if not (0 <= v <= MAX_LASER_NOISE):
                raise ConfigError(
                    f"overrides: laser.noise must be in [0, {MAX_LASER_NOISE:g}] m (a range noise sigma; more leaves "
                    f"no valid range), got {v:g}"
                )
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

    def poses(self, i: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Mover i at the times ``t``: x, y and the quaternion's w and z (about the vertical), the numbers
        :meth:`at` and ``(cos(yaw / 2), 0, 0, sin(yaw / 2))`` give, bit for bit: the same IEEE operations
        elementwise, and the heading's trigonometry (one value per segment and direction) by ``math``."""
        pts, cum, total, speed, loop, delay = self.paths[i]
        s = np.maximum(0.0, t - delay) * speed
        back = np.zeros(t.shape, dtype=bool)
        if loop:
            s = s % total
        else:
            s = s % (2 * total)
            back = s > total
            s = np.where(back, 2 * total - s, s)
        cum_a = np.asarray(cum)
        k = np.clip(np.searchsorted(cum_a, s, side="right") - 1, 0, len(cum) - 2)
        x1, y1 = np.array([p[0] for p in pts[:-1]]), np.array([p[1] for p in pts[:-1]])
        dx = np.array([b[0] - a[0] for a, b in zip(pts[:-1], pts[1:])])
        dy = np.array([b[1] - a[1] for a, b in zip(pts[:-1], pts[1:])])
        seg = np.array([max(cum[j + 1] - cum[j], 1e-12) for j in range(len(cum) - 1)])
        u = (s - cum_a[k]) / seg[k]
        # the heading of each segment, forth and back, and its half-angle's cosine and sine
        half = [
            [
                (math.cos(y / 2), math.sin(y / 2))
                for y in (math.atan2(sg * (b[1] - a[1]), sg * (b[0] - a[0])) for a, b in zip(pts[:-1], pts[1:]))
            ]
            for sg in (1.0, -1.0)
        ]
        cs = np.array(half)  # (direction, segment, cos/sin)
        d = back.astype(int)
        return x1[k] + u * dx[k], y1[k] + u * dy[k], cs[d, k, 0], cs[d, k, 1]


@dataclass
class _Trial:
    """One simulation's settings: the world, the seed, the models (with the overrides applied) and the
    operator's draws (start pose, speed), and how long to run."""

    world: World
    seed: int
    overrides: dict | None
    robot: RobotModel
    laser: LaserModel
    encoders: sn.EncoderModel
    imu: sn.ImuModel
    ins: sn.InsModel
    speed: float
    start_pose: tuple[float, float, float]
    floor_friction: float
    duration_cap: float  #: simulated seconds at most
    stop_when_done: bool  #: end 2 s after the route's end (no duration given and none in the world)
    laser_errors: sn.LaserErrors | None = None  #: a profile's laser errors (None: Gaussian noise alone)
    follower: dict | None = None  #: a profile's operator (RouteFollower fields)
    profile: dict | None = None  #: what the profile set, for the dataset's meta-data


def _trial(
    world: Any, seed: Any, duration: float | None, rate_laser: float | None, overrides: dict | None, profile: Any = None
) -> _Trial:
    """Check the arguments and draw what varies between trials of the same world."""
    w = load_world(world)
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ConfigError(f"duration must be a positive number of seconds, got {duration}")
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise ConfigError(f"seed must be an integer, got {seed!r}") from None
    if seed < 0:
        raise ConfigError(f"seed must be >= 0, got {seed}")
    if rate_laser is not None and not (0 < rate_laser <= CONTROL_RATE):
        raise ConfigError(
            f"rate_laser must be in (0, {CONTROL_RATE:g}] Hz (ground truth runs at {CONTROL_RATE:g} Hz), got {rate_laser}"
        )
    robot = RobotModel()
    laser = LaserModel(rate=float(rate_laser) if rate_laser is not None else 10.0)
    enc_model = sn.EncoderModel(rate=CONTROL_RATE)
    imu_model = sn.ImuModel(rate=CONTROL_RATE)
    ins_model = sn.InsModel()
    effects = None
    if profile is not None:
        from navscope.sim.profile import load_profile
        from navscope.sim.profiled import apply_profile

        effects = apply_profile(load_profile(profile), w, laser, enc_model, robot, _route_length(w))
        w, laser, enc_model = effects.world, effects.laser, effects.encoders
        if rate_laser is not None:  # an explicit rate wins over the profile's
            laser.rate = float(rate_laser)
    speed_o, friction_o, operator_var = _apply_overrides(overrides, laser, enc_model, ins_model)
    speed = speed_o if speed_o is not None else (effects.speed if effects and effects.speed else w.route.speed)
    # the operator's variability between trials: where the robot is put down and how fast it is driven
    rng_op = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed).spawn(6)[5]))
    jit = rng_op.normal(0.0, 1.0, size=4) * operator_var
    speed = float(min(0.7, speed * (1.0 + 0.03 * jit[3])))
    start_pose = (
        float(w.route.start[0] + 0.01 * jit[0]),
        float(w.route.start[1] + 0.01 * jit[1]),
        float(w.route.start[2] + math.radians(0.5) * jit[2]),
    )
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
    if duration_cap > MAX_DURATION_S:
        given = "duration" if duration is not None else f"world {w.name!r}: duration (or its route's length)"
        raise ConfigError(
            f"{given}: {duration_cap:g} s is longer than one simulation may record ({MAX_DURATION_S:g} s = "
            f"{MAX_DURATION_S / 3600:g} h); simulate shorter drives (several seeds) instead"
        )
    return _Trial(
        world=w,
        seed=seed,
        overrides=overrides,
        robot=robot,
        laser=laser,
        encoders=enc_model,
        imu=imu_model,
        ins=ins_model,
        speed=speed,
        start_pose=start_pose,
        floor_friction=friction_o if friction_o is not None else w.friction,
        duration_cap=duration_cap,
        stop_when_done=stop_when_done,
        laser_errors=effects.errors if effects else None,
        follower=dict(effects.follower) if effects else None,
        profile=effects.summary if effects else None,
    )


@dataclass
class _Recording:
    """What the physics loop records: per control tick (50 Hz) and per scan. The loop stores each tick's whole
    ``qpos``, ``qvel`` and ``sensordata`` rows (one copy each); :meth:`trimmed` takes the fields from them."""

    t: np.ndarray  #: (n,) tick stamps, s
    qpos: np.ndarray  #: (n, 7) the free joint: position and quaternion (w, x, y, z)
    qvel: np.ndarray  #: (n, 6) the free joint: linear velocity (world frame), angular velocity (body frame)
    wheel_pos: np.ndarray  #: (n, 4) wheel angles, rad
    wheel_vel: np.ndarray  #: (n, 4) wheel rates, rad/s
    imu_raw: np.ndarray  #: (n, 6) the gyro and accelerometer sensors
    contact_force: np.ndarray  #: (n,) robot vs wall/obstacle/mover: total normal force, N
    contact_geom: np.ndarray  #: (n,) the geom touched (first), -1 none
    contact_part: np.ndarray  #: (n,) which robot part: 1 body, 2 wheel, 3 both
    bump: np.ndarray  #: (n,) the bump under a wheel, -1 none
    scan_t: np.ndarray  #: (s,) scan stamps
    scan_dist: np.ndarray  #: (s, beams) ray distances, -1 no return
    scan_geom: np.ndarray  #: (s, beams) the geom each ray hit, -1 none
    scan_normal: np.ndarray  #: (s, beams, 3) surface normals of the hits (world)
    scan_laser: np.ndarray  #: (s, 12) laser position and orientation (world) at each scan
    raw_qpos: np.ndarray | None = None  #: (n, nq) each tick's qpos (the loop's buffer)
    raw_qvel: np.ndarray | None = None  #: (n, nv)
    raw_sensor: np.ndarray | None = None  #: (n, nsensordata)
    #: blocks of scans whose derived geometry the laser caster (sim.rays) computed while the physics went on,
    #: by their first scan: the view geometry (events.view_block) and the hit geometry (rays.hit_block, a
    #: profile's errors)
    view_done: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    hit_done: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    @classmethod
    def empty(cls, n_ticks: int, n_scans: int, beams: int, nq: int, nv: int, nsensor: int) -> _Recording:
        none = np.zeros((0, 0))
        return cls(
            t=np.zeros(n_ticks),
            qpos=none,
            qvel=none,
            wheel_pos=none,
            wheel_vel=none,
            imu_raw=none,
            contact_force=np.zeros(n_ticks),
            contact_geom=np.full(n_ticks, -1, dtype=np.int32),
            contact_part=np.zeros(n_ticks, dtype=np.int8),
            bump=np.full(n_ticks, -1, dtype=np.int32),
            scan_t=np.zeros(n_scans),
            # the scans' arrays are the laser caster's (sim.rays), set when the run starts
            scan_dist=none,
            scan_geom=none,
            scan_normal=none,
            scan_laser=none,
            raw_qpos=np.zeros((n_ticks, nq)),
            raw_qvel=np.zeros((n_ticks, nv)),
            raw_sensor=np.zeros((n_ticks, nsensor)),
        )

    def trimmed(self, n_ticks: int, n_scans: int, range_max: float, sm: Any, qadr: int, qv0: int) -> _Recording:
        """The first ``n_ticks`` ticks and the scans taken by the last of them, the fields taken from the raw
        rows (the free joint ``qadr``/``qv0``, the wheels of ``sm``); hits beyond the laser's range
        (mj_multiRay culls by bounding volumes only) become no return."""
        assert self.raw_qpos is not None and self.raw_qvel is not None and self.raw_sensor is not None
        t = self.t[:n_ticks]
        keep = self.scan_t[:n_scans] <= t[-1] + 1e-9
        ns = int(keep.sum())
        qp, qv = self.raw_qpos[:n_ticks], self.raw_qvel[:n_ticks]
        # contiguous copies, as the loop once filled them, so that every later computation sees the same layout
        c = np.ascontiguousarray
        out = _Recording(
            t,
            c(qp[:, qadr : qadr + 7]),
            c(qv[:, qv0 : qv0 + 6]),
            qp[:, sm.wheel_qpos],
            qv[:, sm.wheel_dof],
            c(self.raw_sensor[:n_ticks, :6]),
            self.contact_force[:n_ticks],
            self.contact_geom[:n_ticks],
            self.contact_part[:n_ticks],
            self.bump[:n_ticks],
            self.scan_t[:ns],
            self.scan_dist[:ns],
            self.scan_geom[:ns],
            self.scan_normal[:ns],
            self.scan_laser[:ns],
        )
        trim_far(out.scan_dist, out.scan_geom, range_max)
        out.view_done, out.hit_done = self.view_done, self.hit_done
        return out


class _Physics:
    """The MuJoCo model of a trial, settled on its wheels, and the loop that drives and records it."""

    def __init__(self, trial: _Trial) -> None:
        w, robot, laser = trial.world, trial.robot, trial.laser
        self.trial = trial
        self.sm = sm = compile_model(w, robot, laser, trial.floor_friction, TIMESTEP)
        self.m = m = sm.model
        self.d = d = mujoco.MjData(m)

        # initial state, settling
        x0, y0, th0 = trial.start_pose
        self.qadr = qadr = m.jnt_qposadr[0]
        self.qv0 = m.jnt_dofadr[0]
        d.qpos[qadr : qadr + 3] = (x0, y0, robot.wheel_radius + 0.002)
        d.qpos[qadr + 3 : qadr + 7] = (math.cos(th0 / 2), 0.0, 0.0, math.sin(th0 / 2))
        self.movers = _Movers(w)
        for i, mid in enumerate(sm.mover_mocap):
            mx, my, myaw = self.movers.at(i, 0.0)
            d.mocap_pos[mid, :2] = (mx, my)
            d.mocap_quat[mid] = (math.cos(myaw / 2), 0.0, 0.0, math.sin(myaw / 2))
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=int(round(SETTLE / TIMESTEP)))
        d.time = 0.0

        # schedule and buffers
        self.ctrl_dt = 1.0 / CONTROL_RATE
        self.sub = int(round(self.ctrl_dt / TIMESTEP))
        self.n_ticks = int(math.floor(trial.duration_cap * CONTROL_RATE + 1e-9)) + 1
        total_steps = (self.n_ticks - 1) * self.sub
        self.scan_period_steps = 1.0 / (laser.rate * TIMESTEP)
        # an interlaced scanner: the odd beams of each scan are cast this many physics steps after the even ones
        self.odd_steps = int(round(w.quirks.laser.interlace / TIMESTEP))
        # (physics step, scan index, beams) of the later casts still to make: an interlaced scanner's odd sweep,
        # the later parts of a scanner that sweeps its beams over sweep_time
        self.pending_late: list[tuple[int, int, slice]] = []
        self.sweep_parts = _sweep_parts(laser)
        self.n_scans_max = int(math.floor(total_steps / self.scan_period_steps + 1e-9)) + 1
        self.rec = _Recording.empty(self.n_ticks, self.n_scans_max, laser.beams, m.nq, m.nv, m.nsensordata)

        # the rays, in the laser's frame, cast by the laser caster beside the physics (navscope.sim.rays)
        nray = laser.beams
        ang = laser.angle_min + laser.angle_increment * np.arange(nray)
        self.local = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(nray)])
        self.geomgroup = np.ones(6, dtype=np.uint8)
        self.geomgroup[ROBOT_GROUP] = 0
        self.caster: RayCaster | InlineCaster | None = None
        self.block_end = _SCAN_BLOCK  #: the end of the next block of scans to hand to the caster when complete
        errors = trial.laser_errors
        self.hit_blocks = errors is not None and errors.active

        # what a contact between two geoms means: 1 robot vs wall/obstacle/mover, 2 wheel on a bump
        self.robot_geom = robot_geom = np.zeros(m.ngeom, dtype=np.int8)
        robot_geom[sm.chassis_geoms] = 1
        robot_geom[sm.wheel_geoms] = 2
        self.bump_index = bump_index = sm.bump_geom_index
        obstacle_mask = sm.obstacle_geom_mask
        is_robot = robot_geom > 0
        is_wheel = robot_geom == 2
        is_bump = bump_index >= 0
        self.pair_code = pair_code = np.zeros((m.ngeom, m.ngeom), dtype=np.int8)
        pair_code[np.ix_(is_robot, obstacle_mask)] = 1
        pair_code[np.ix_(obstacle_mask, is_robot)] = 1
        pair_code[np.ix_(is_wheel, is_bump)] = 2
        pair_code[np.ix_(is_bump, is_wheel)] = 2
        self.marked_pairs = {(int(a), int(b)) for a, b in zip(*np.nonzero(pair_code))}
        self.f6 = np.zeros(6)

        self.follower = RouteFollower(
            start=trial.start_pose,
            waypoints=list(w.route.waypoints),
            speed=trial.speed,
            tolerance=w.route.tolerance,
            push_time=w.route.push_time,
            seed=trial.seed,
            **(trial.follower or {}),
        )
        # the movers' poses, computed for a block of ticks at a time (_mover_block)
        self.mover_block: tuple[int, np.ndarray, np.ndarray] | None = None
        self.step = 0
        self.next_scan = 0
        self.next_scan_step = 0  #: the physics step of scan next_scan
        self.n_scans = 0

    def scan(self) -> None:
        """A scan at the current physics step (its even beams only, for an interlaced scanner): its cast is
        queued with the state now."""
        assert self.caster is not None
        n = self.n_scans
        self.rec.scan_t[n] = self.step * TIMESTEP
        self.caster.cast(self.d, n)
        late = [(self.step + off, n, part) for off, part in self.sweep_parts]
        if self.odd_steps:
            late.append((self.step + self.odd_steps, n, slice(1, None, 2)))
        for item in late:
            bisect.insort(self.pending_late, item, key=lambda x: (x[0], x[1]))
        self.n_scans += 1
        if self.n_scans >= self.block_end:
            self._queue_blocks()

    def _queue_blocks(self) -> None:
        """Hand each block of scans whose every cast is queued (an interlaced scanner's odd sweep may come
        after the next scans) to the caster, which derives its geometry after those casts."""
        assert self.caster is not None
        while self.n_scans >= self.block_end and all(p[1] >= self.block_end for p in self.pending_late):
            self.caster.block(self.block_end - _SCAN_BLOCK, self.block_end)
            self.block_end += _SCAN_BLOCK

    def record(self, k: int) -> None:
        """Tick k: the state, the wheels, the IMU sensors and the robot's contacts."""
        d, rec = self.d, self.rec
        rec.t[k] = self.step * TIMESTEP
        rec.raw_qpos[k] = d.qpos  # type: ignore[index]
        rec.raw_qvel[k] = d.qvel  # type: ignore[index]
        rec.raw_sensor[k] = d.sensordata  # type: ignore[index]
        ncon = d.ncon
        if not ncon:
            return
        geom = d.contact.geom[:ncon]
        # most ticks hold only the wheels on the floor: a set lookup per contact (a fancy index and any() of
        # numpy cost ten times as much on these few pairs)
        marked = self.marked_pairs
        for pair in map(tuple, geom.tolist()):
            if pair in marked:
                self._contacts(k, geom, self.pair_code[geom[:, 0], geom[:, 1]])
                return

    def _contacts(self, k: int, geom: np.ndarray, code: np.ndarray) -> None:
        """Tick k's contacts of the robot with walls, obstacles and movers (code 1), and of a wheel on a bump
        (code 2)."""
        m, d, rec = self.m, self.d, self.rec
        robot_geom = self.robot_geom
        hit = np.flatnonzero(code == 1)
        if hit.size:
            tot = 0.0
            part = 0
            for i in hit:
                mujoco.mj_contactForce(m, d, int(i), self.f6)
                tot += abs(self.f6[0])
                g1, g2 = int(geom[i, 0]), int(geom[i, 1])
                part |= int(robot_geom[g1] | robot_geom[g2])
            rec.contact_force[k] = tot
            g1, g2 = int(geom[hit[0], 0]), int(geom[hit[0], 1])
            rec.contact_geom[k] = g2 if robot_geom[g1] else g1
            rec.contact_part[k] = part
        on = np.flatnonzero(code == 2)
        if on.size:
            g1, g2 = int(geom[on[0], 0]), int(geom[on[0], 1])
            rec.bump[k] = max(self.bump_index[g1], self.bump_index[g2])

    def _mover_block(self, k: int) -> tuple[int, np.ndarray, np.ndarray]:
        """(first tick, mocap_pos rows, mocap_quat rows) of the block of ticks holding tick k: the movers at
        the ends of the ticks, every other mocap body as it is."""
        blk = self.mover_block
        if blk is not None and blk[0] <= k < blk[0] + blk[1].shape[0]:
            return blk
        k0 = k
        k1 = min(self.n_ticks, k0 + _MOVER_BLOCK)
        ticks = np.arange(k0, k1)
        t_end = (ticks - 1) * self.ctrl_dt + self.ctrl_dt
        pos = np.repeat(self.d.mocap_pos[None], len(ticks), axis=0)
        quat = np.repeat(self.d.mocap_quat[None], len(ticks), axis=0)
        for i, mid in enumerate(self.sm.mover_mocap):
            x, y, qw, qz = self.movers.poses(i, t_end)
            pos[:, mid, 0] = x
            pos[:, mid, 1] = y
            quat[:, mid] = 0.0
            quat[:, mid, 0] = qw
            quat[:, mid, 3] = qz
        self.mover_block = (k0, pos, quat)
        return self.mover_block

    def drive(self, k: int) -> None:
        """The controls for the ticks k-1 -> k: the route follower's wheel speeds, the movers' next poses."""
        d, qadr, ctrl_dt, robot = self.d, self.qadr, self.ctrl_dt, self.trial.robot
        t = (k - 1) * ctrl_dt
        # Python floats: the same doubles as numpy's scalars, and their arithmetic (the follower's) is the same
        # IEEE arithmetic at a fraction of the cost
        x, y, _, qw, qx, qy, qz = d.qpos[qadr : qadr + 7].tolist()
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        v, om = self.follower.command(t, x, y, yaw, ctrl_dt)
        r = robot.wheel_radius
        half_b = robot.effective_track / 2
        wmax = robot.top_speed / r
        wl = (v - om * half_b) / r
        wr = (v + om * half_b) / r
        big = max(abs(wl), abs(wr))
        if big > wmax:
            wl *= wmax / big
            wr *= wmax / big
        ctrl = d.ctrl
        ctrl[0] = wl
        ctrl[1] = wr
        ctrl[2] = wl
        ctrl[3] = wr
        if self.sm.mover_mocap:
            k0, pos, quat = self._mover_block(k)
            d.mocap_pos[:] = pos[k - k0]
            d.mocap_quat[:] = quat[k - k0]

    def advance(self, target: int) -> None:
        """Step the physics to step ``target``, queueing each scan and later cast due on the way at its step."""
        m, d = self.m, self.d
        pending = self.pending_late
        if self.next_scan_step > target and (not pending or pending[0][0] > target):
            # most ticks: no scan and no later cast due, the physics straight to the target
            if target > self.step:
                mujoco.mj_step(m, d, nstep=target - self.step)
                self.step = target
            return
        while True:
            s_step = int(round(self.next_scan * self.scan_period_steps))
            scan_due = s_step <= target and self.n_scans < self.n_scans_max
            odd_due = bool(pending) and pending[0][0] <= target
            if not (scan_due or odd_due):
                break
            if odd_due and (not scan_due or pending[0][0] <= s_step):
                o_step, i, beams = pending.pop(0)
                if o_step > self.step:
                    mujoco.mj_step(m, d, nstep=o_step - self.step)
                    self.step = o_step
                assert self.caster is not None
                self.caster.cast(d, i, beams)
                if self.n_scans >= self.block_end:
                    self._queue_blocks()
                continue
            if s_step > self.step:
                mujoco.mj_step(m, d, nstep=s_step - self.step)
                self.step = s_step
            self.scan()
            self.next_scan += 1
            self.next_scan_step = self._scan_step(self.next_scan)
        if target > self.step:
            mujoco.mj_step(m, d, nstep=target - self.step)
            self.step = target

    def _scan_step(self, i: int) -> int:
        """The physics step of scan i (beyond the end when the run has no scan i)."""
        if i >= self.n_scans_max:
            return 1 << 62
        return int(round(i * self.scan_period_steps))

    def run(self, report: Progress | None) -> _Recording:
        """Drive the route (to the time cap, or 2 s past the route's end) and return what was recorded."""
        laser, rec = self.trial.laser, self.rec
        self.caster = caster = make_caster(
            self.m, self.sm.laser_site, self.local, self.geomgroup, laser, self.n_scans_max, self.hit_blocks
        )
        out = caster.out
        rec.scan_dist, rec.scan_geom, rec.scan_normal, rec.scan_laser = out.dist, out.geom, out.normal, out.laser
        try:
            k_end = self._loop(report)
        except BaseException:
            caster.abort()
            raise
        caster.close()  # every queued cast and block made (and the caster's error raised) before they are read
        for a, b in caster.blocks:
            rec.view_done[a] = {k: v[a:b] for k, v in out.view.items()}
            if out.hit is not None:
                rec.hit_done[a] = (out.hit[0][a:b], out.hit[1][a:b])
        trimmed = rec.trimmed(k_end, self.n_scans, laser.cast_limit, self.sm, self.qadr, self.qv0)
        rec.raw_qpos = rec.raw_qvel = rec.raw_sensor = None
        return trimmed

    def _loop(self, report: Progress | None) -> int:
        """The ticks to the end of the run; returns the number of ticks recorded."""
        cap_s = int(round(self.trial.duration_cap))
        if report is not None:
            report("simulate", 0, cap_s)
        # the scan at t = 0 and the first record
        self.scan()
        self.next_scan = 1
        self.next_scan_step = self._scan_step(1)
        self.record(0)
        done_at = None
        k_end = self.n_ticks
        follower = self.follower
        for k in range(1, self.n_ticks):
            self.drive(k)
            self.advance(self.step + self.sub)
            self.record(k)
            if report is not None and k % int(CONTROL_RATE) == 0:
                report("simulate", min(int(round(k * self.ctrl_dt)), cap_s), cap_s)
            if self.trial.stop_when_done and follower.done:
                if done_at is None:
                    done_at = k
                elif k - done_at >= int(2.0 * CONTROL_RATE):
                    k_end = k + 1
                    break
        if report is not None:
            # the route may end before the time cap: the run is complete, so its progress ends full at its end
            end_s = int(round((k_end - 1) * self.ctrl_dt))
            report("simulate", end_s, end_s)
        return k_end


#: ticks of the movers' poses computed at a time (a few hundred kB per mover)
_MOVER_BLOCK = 4096


def simulate(
    world: Any,
    seed: int = 0,
    duration: float | None = None,
    rate_laser: float | None = None,
    overrides: dict | None = None,
    progress: Progress | None = None,
    profile: Any = None,
) -> Dataset:
    """Simulate ``world`` (a built-in name, a YAML path, YAML text or a World) and return the reference dataset.

    The same world, seed and parameters give the same arrays, bit for bit. ``progress("simulate", done,
    total)`` (:mod:`navscope.base.progress`) is called every simulated second, in whole simulated seconds; its
    last call, when the run ends (at the time cap or 2 s after the route's end), has ``done == total``.
    ``rate_laser``: the scan rate (Hz; default 10, or the profile's). ``profile``: a
    :class:`navscope.calibrate.Profile`, a profile file or the name of a shipped one (``intel``, ``fr079``):
    the robot, sensors and operator of a real log (:mod:`navscope.sim.profiled`).
    """
    report = checked_progress(progress, "simulate")
    trial = _trial(world, seed, duration, rate_laser, overrides, profile)
    physics = _Physics(trial)
    rec = physics.run(report)
    return _assemble(trial, physics.sm, physics.follower, rec)


def _ground_truth(rec: _Recording) -> tuple[PoseStream, np.ndarray, np.ndarray, np.ndarray]:
    """Ground truth (the body origin) with z, roll, pitch and body-frame velocities; also (roll, pitch, yaw),
    the body-frame linear and angular velocities."""
    QP, QV, T = rec.qpos, rec.qvel, rec.t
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
    return gt, rpy, v_body, w_body


def _encoders_and_odometry(
    trial: _Trial, rec: _Recording, rng: np.random.Generator
) -> tuple[Wheels, PoseStream, list, dict[str, Any], dict[str, Any]]:
    """The wheel encoders and the robot's own odometry with this robot's systematic errors: (wheels, odom,
    stalls, models["encoders"], models["odometry"])."""
    T, robot, enc_model = rec.t, trial.robot, trial.encoders
    pos, scale = sn.encoders(rec.wheel_pos, enc_model, rng)
    wvel = np.zeros_like(pos)
    if len(T) > 1:
        wvel[1:] = np.diff(pos, axis=0) / np.diff(T)[:, None]
    wheels = Wheels(T.copy(), pos, list(WHEELS), velocity=wvel)
    # drawn after the tick scales, so those stay as they were
    e_b, e_d = enc_model.draw_systematic(rng)
    track_cfg = robot.effective_track * (1.0 + e_b)
    r_odo = robot.wheel_radius * (1.0 + enc_model.distance_scale)
    odo = sn.encoder_odometry(pos, r_odo, track_cfg, e_d)
    odo = sn.odometry_noise(T, odo, enc_model.heading_noise, enc_model.distance_noise, enc_model.noise_span, rng)
    r_l, r_r = sn.side_radii(r_odo, e_d)
    left_v = 0.5 * (wvel[:, 0] + wvel[:, 2]) * r_l
    right_v = 0.5 * (wvel[:, 1] + wvel[:, 3]) * r_r
    odo_v = 0.5 * (left_v + right_v)
    odo_w = (right_v - left_v) / track_cfg
    oq = trial.world.quirks.odometry
    odo, odo_v, odo_w, stalls = sn.odometry_quirks(T, odo, odo_v, odo_w, oq)
    odom = PoseStream(T.copy(), odo, frame_id="odom", extra={"vx": odo_v, "wz": odo_w})
    encoders_meta = {
        **enc_model.to_dict(),
        "scale": scale.tolist(),
        "names": list(WHEELS),
        "E_b": 1.0 + e_b,
        "E_d": e_d,
        "track_error_drawn": e_b,
        "diameter_ratio_drawn": e_d,
        "configured_track": track_cfg,
        "effective_track": robot.effective_track,
    }
    odometry_meta = {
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
    }
    return wheels, odom, stalls, encoders_meta, odometry_meta


def _ins(
    trial: _Trial, rec: _Recording, rpy: np.ndarray, rng: np.random.Generator
) -> tuple[PoseStream, dict[str, Any]]:
    """The INS at its own ticks, from the true pose; and its drawn biases."""
    T, QP, ins_model = rec.t, rec.qpos, trial.ins
    every = max(1, int(round(CONTROL_RATE / ins_model.rate)))
    idx = np.arange(0, len(T), every)
    ins_p, ins_a, ins_bias = sn.ins(QP[idx, 0:3], rpy[idx], ins_model, rng)
    stream = PoseStream(
        T[idx].copy(),
        np.column_stack([ins_p[:, 0], ins_p[:, 1], ins_a[:, 2]]),
        frame_id="world",
        extra={"z": ins_p[:, 2], "roll": ins_a[:, 0], "pitch": ins_a[:, 1]},
    )
    return stream, ins_bias


def _events(
    trial: _Trial,
    sm: Any,
    rec: _Recording,
    gt: PoseStream,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    fault_spans: Any,
    stalls: list,
) -> list[Event]:
    """The event log, from the recorded physics (motion: rpy, body-frame linear and angular velocity), and
    the odometry's stalls (a logging artefact, an event of its own, not wheel slip), in time order."""
    T = rec.t
    events = ev.detect_events(trial.world, sm, trial.robot, trial.laser, rec, gt.poses, motion, fault_spans)
    oq = trial.world.quirks.odometry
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
    return events


def _laser_meta(trial: _Trial) -> dict[str, Any]:
    laser_meta = trial.laser.to_dict()
    odd_steps = int(round(trial.world.quirks.laser.interlace / TIMESTEP))
    laser_meta["interlace"] = {
        "sweeps": 2 if odd_steps else 1,
        "offset": odd_steps * TIMESTEP,
        "later": "odd beams" if odd_steps else None,
        "model": "each scan is two interleaved sweeps: the even beams at the scan's stamp, "
        "the odd beams cast 'offset' s later from where the laser is then",
    }
    return laser_meta


def _sweep_parts(laser: LaserModel) -> list[tuple[int, slice]]:
    """(physics steps after the scan's stamp, beams) of the later parts of a scanner that sweeps its beams over
    ``laser.sweep_time``: one part per physics step of the sweep (at most one per beam), the first cast at the
    stamp being the first part."""
    if laser.sweep_time <= 0:
        return []
    n = int(min(laser.beams, max(2, round(laser.sweep_time / TIMESTEP))))
    edges = np.linspace(0, laser.beams, n + 1).round().astype(int)
    return [
        (max(1, int(round(c * laser.sweep_time / n / TIMESTEP))), slice(int(edges[c]), int(edges[c + 1])))
        for c in range(1, n)
    ]


def _hit_geometry(trial: _Trial, rec: _Recording) -> tuple[np.ndarray, np.ndarray]:
    """(scans, beams) incidence of each ray (deg; 0 head-on) on the line through its neighbours' hits, the rule
    the calibration measures dropouts by (:func:`navscope.dataset.neighbour_incidence`; a ray whose neighbour
    hit nothing takes the hit's normal); and (scans, beams, 2) the hit points in the world (NaN: no hit).
    A full block the laser caster computed already (``rec.hit_done``) is taken as it is."""
    laser = trial.laser
    n = rec.scan_dist.shape[0]
    incidence = np.empty((n, laser.beams))
    xy = np.empty((n, laser.beams, 2))
    # in blocks of scans: the (scans, beams, 3) temporaries of an hour-long drive would take most of a GB
    for a in range(0, n, _SCAN_BLOCK):
        b = min(n, a + _SCAN_BLOCK)
        done = rec.hit_done.get(a) if b - a == _SCAN_BLOCK else None
        incidence[a:b], xy[a:b] = done or hit_block(
            laser, rec.scan_dist[a:b], rec.scan_normal[a:b], rec.scan_laser[a:b]
        )
    return incidence, xy


#: scans per block of the derived scan geometry (the view and hit geometry; a few MB of temporaries per
#: block): the blocks of events.view_geometry, so that the laser caster computes those very blocks
_SCAN_BLOCK = ev.VIEW_BLOCK


def _assemble(trial: _Trial, sm: Any, follower: RouteFollower, rec: _Recording) -> Dataset:
    """The dataset of a trial from what its physics recorded: the sensor models, the events and the meta-data."""
    w, laser = trial.world, trial.laser
    ss = np.random.SeedSequence(trial.seed)
    rng_laser, rng_enc, rng_imu, rng_ins, rng_fault = (np.random.Generator(np.random.PCG64(s)) for s in ss.spawn(5))

    gt, rpy, v_body, w_body = _ground_truth(rec)

    errors = trial.laser_errors
    incidence, hit_xy = _hit_geometry(trial, rec) if errors is not None and errors.active else (None, None)
    ranges = sn.laser_ranges(
        rec.scan_dist,
        laser.noise,
        laser.quantization,
        laser.range_max,
        rng_laser,
        errors,
        incidence,
        hit_xy,
        trial.seed,
    )
    fault_spans = sn.apply_laser_faults(rec.scan_t, ranges, w.faults, laser.range_max, rng_fault)
    scans = Scans(
        rec.scan_t.copy(),
        ranges,
        laser.angle_min,
        laser.angle_increment,
        laser.range_min,
        laser.range_max,
        frame_id="laser",
        time_increment=laser.sweep_time / max(laser.beams - 1, 1),
    )
    wheels, odom, stalls, encoders_meta, odometry_meta = _encoders_and_odometry(trial, rec, rng_enc)
    gyro, accel, imu_bias = sn.imu(rec.imu_raw[:, 0:3], rec.imu_raw[:, 3:6], trial.imu, rng_imu)
    imu_stream = Imu(rec.t.copy(), gyro, accel)
    ins_stream, ins_bias = _ins(trial, rec, rpy, rng_ins)
    events = _events(trial, sm, rec, gt, (rpy, v_body, w_body), fault_spans, stalls)

    models = {
        "robot": trial.robot.to_dict(),
        "laser": {**_laser_meta(trial), **({"errors": errors.to_dict()} if errors is not None else {})},
        "encoders": encoders_meta,
        "odometry": odometry_meta,
        "imu": {**trial.imu.to_dict(), **imu_bias},
        "ins": {**trial.ins.to_dict(), **ins_bias, "frame": "world (starts at the true pose)"},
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
        "seed": int(trial.seed),
        "version": navscope.__version__,
        "models": models,
        "physics": {
            "engine": "mujoco",
            "mujoco_version": mujoco.__version__,
            "timestep": TIMESTEP,
            "control_rate": CONTROL_RATE,
            "floor_friction": trial.floor_friction,
        },
        "route": {"speed": trial.speed, "start": [float(v) for v in follower.start], "waypoints": follower.summary()},
        "overrides": dict(trial.overrides or {}),
        "mjcf": sm.xml,
        **({"profile": trial.profile} if trial.profile else {}),
    }
    late = [
        f"world {w.name!r}: faults[{i}] at {f.at:g} s is after the simulated {trial.duration_cap:g} s: it does not "
        "happen in this dataset"
        for i, f in enumerate(w.faults)
        if f.at >= trial.duration_cap
    ]
    if late:  # an excerpt of a world (a short --duration) is valid; that its faults are missing is said
        meta["warnings"] = late
    return Dataset(
        scans=scans, odom=odom, wheels=wheels, imu=imu_stream, ins=ins_stream, ground_truth=gt, meta=meta, events=events
    )


def simulate_to_file(
    world: Any,
    seed: int = 0,
    out: str | Path | None = None,
    duration: float | None = None,
    rate_laser: float | None = None,
    progress: Progress | None = None,
    overrides: dict | None = None,
    profile: Any = None,
) -> Path:
    """Simulate and write the dataset with ``navscope.io.save`` (the format follows the extension of ``out``)."""
    if out is None:
        raise ConfigError("simulate_to_file: 'out' (the dataset file to write, e.g. run.mcap) is required")
    from navscope.io import check_output_format

    check_output_format(out)  # a format navscope does not write is refused before the simulation, not after
    ds = simulate(
        world,
        seed=seed,
        duration=duration,
        rate_laser=rate_laser,
        overrides=overrides,
        progress=progress,
        profile=profile,
    )
    from navscope.io import save

    return Path(save(ds, out))
