"""The MuJoCo model: a P2AT-class skid-steer robot in the world's walls, obstacles, floor patches, bumps and movers.

Everything physical (contacts, friction, wheel slip, climbing bumps, pushing against a wall) is MuJoCo's; this
module only writes the MJCF and keeps the ids the simulation loop needs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from navscope.sim.world import WALL_HEIGHT, WALL_THICKNESS, World

__all__ = ["RobotModel", "LaserModel", "build_mjcf", "SimModel", "WHEELS"]

WHEELS = ("front_left", "front_right", "rear_left", "rear_right")
# geom groups: 0 static world, 1 movers, 3 the robot (invisible to its own laser)
ROBOT_GROUP = 3
MOVER_GROUP = 1


@dataclass
class RobotModel:
    """Pioneer P2AT proportions (docs/algorithms.md 6.2): about 0.50 x 0.49 m, 12-14 kg, wheel radius 0.11 m."""

    length: float = 0.50  # bumper to bumper
    chassis_width: float = 0.29  # between the wheels
    chassis_height: float = 0.20
    ground_clearance: float = 0.06
    chassis_mass: float = 10.8
    wheel_radius: float = 0.11
    wheel_width: float = 0.09
    wheel_mass: float = 0.6
    wheelbase: float = 0.26  # front to rear axle (the bumpers reach past the wheels)
    track: float = 0.40  # left to right wheel centres (outer width 0.49 m)
    top_speed: float = 0.7  # m/s
    wheel_torque_limit: float = 6.0  # N m per wheel: above the traction limit, so blocked wheels slip
    wheel_kv: float = 10.0  # velocity servo gain, N m s / rad
    wheel_armature: float = 0.02  # reflected rotor inertia of motor and gearbox, kg m^2
    # the physics-effective track width of skid-steer kinematics (measured on the default floor, friction 0.8,
    # by turning in place in this model: 0.72-0.74 m for wheel surface speeds of 0.25-0.5 m/s; the geometric
    # track is 0.40 m, so chi = 1.8 as reported for skid-steer robots). The controller commands the wheels
    # with it; the robot's own odometry is configured a few percent off it (E_b, ``sensors.EncoderModel``)
    effective_track: float = 0.72

    @property
    def mass(self) -> float:
        return self.chassis_mass + 4 * self.wheel_mass

    def wheel_offsets(self) -> dict[str, tuple[float, float]]:
        a, b = self.wheelbase / 2, self.track / 2
        return {"front_left": (a, b), "front_right": (a, -b), "rear_left": (-a, b), "rear_right": (-a, -b)}

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mass"] = self.mass
        d["type"] = "P2AT-class skid-steer, 4 wheels"
        return d


@dataclass
class LaserModel:
    """A SICK LMS200 as USARSim modelled it (docs/algorithms.md 6.4), with Gaussian range noise."""

    beams: int = 181
    fov: float = math.pi
    range_min: float = 0.1
    range_max: float = 20.0
    noise: float = 0.005  # range sigma, m
    quantization: float = 0.01
    rate: float = 10.0
    mount: tuple[float, float, float] = (0.15, 0.0, 0.0)  # x, y, yaw in the body frame
    mount_height: float = (
        0.27  # above the body origin (the axle); 0.38 m above the floor, as a SICK on a P2AT's top plate
    )
    range_limit: float | None = None  # the farthest surface that returns (None: range_max); beyond, no return
    sweep_time: float = 0.0  # s from the first beam to the last (0: all at once); a Hokuyo URG sweeps over ~0.066

    @property
    def cast_limit(self) -> float:
        return self.range_max if self.range_limit is None else min(self.range_limit, self.range_max)

    @property
    def angle_min(self) -> float:
        return -self.fov / 2

    @property
    def angle_increment(self) -> float:
        return self.fov / (self.beams - 1)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mount"] = [float(v) for v in self.mount]
        d["angle_min"] = self.angle_min
        d["angle_increment"] = self.angle_increment
        d["no_return"] = "range_max"
        d["model"] = "MuJoCo ray casting from the laser's pose on the body; Gaussian noise, then quantisation"
        return d


def _f(*v: float) -> str:
    return " ".join(f"{x:.6g}" for x in v)


@dataclass
class SimModel:
    """The compiled model with the ids the loop needs."""

    model: mujoco.MjModel
    xml: str
    base_body: int
    laser_site: int
    wheel_qpos: np.ndarray  # qpos addresses of the 4 wheel hinges (WHEELS order)
    wheel_dof: np.ndarray
    chassis_geoms: np.ndarray  # geom ids of the robot body (not the wheels)
    wheel_geoms: np.ndarray
    obstacle_geom_mask: np.ndarray  # (ngeom,) bool: walls, obstacles, movers
    bump_geom_index: np.ndarray  # (ngeom,) int: bump number or -1
    mover_geom_index: np.ndarray  # (ngeom,) int: mover number or -1
    mover_mocap: list[int]
    geom_label: list[str] = field(default_factory=list)


def build_mjcf(world: World, robot: RobotModel, laser: LaserModel, floor_friction: float, timestep: float) -> str:
    """The MJCF text of a world with the robot in it."""
    parts: list[str] = []
    parts.append(f'<mujoco model="navscope-{world.name}">')
    parts.append(f'<option timestep="{timestep}" integrator="Euler" cone="pyramidal" gravity="0 0 -9.81"/>')
    parts.append('<compiler angle="radian"/>')
    parts.append('<size memory="8M"/>')
    parts.append("<asset>")
    for i, f in enumerate(world.floor):
        if f.polygon is not None:
            verts = []
            for x, y in f.polygon:
                verts += [x, y, -0.01, x, y, 0.002]
            parts.append(f'<mesh name="patch{i}" vertex="{_f(*verts)}"/>')
    parts.append("</asset>")
    parts.append("<worldbody>")
    parts += _floor_geoms(world, floor_friction)
    parts += _wall_and_obstacle_geoms(world)
    parts += _mover_bodies(world)
    parts += _robot_body(robot, laser)
    parts.append("</worldbody>")
    parts.append("<actuator>")
    for name in WHEELS:
        parts.append(
            f'<velocity name="{name}" joint="{name}" kv="{robot.wheel_kv:.6g}" forcelimited="true" '
            f'forcerange="{_f(-robot.wheel_torque_limit, robot.wheel_torque_limit)}"/>'
        )
    parts.append("</actuator>")
    parts.append("<sensor>")
    parts.append('<gyro name="gyro" site="imu"/>')
    parts.append('<accelerometer name="accel" site="imu"/>')
    parts.append("</sensor>")
    parts.append("</mujoco>")
    return "\n".join(parts)


def _floor_geoms(world: World, floor_friction: float) -> list[str]:
    parts: list[str] = []
    # the floor: higher priority than the wheels, so that its friction is the contact's
    parts.append(
        f'<geom name="floor" type="plane" size="0 0 1" friction="{floor_friction:.6g} 0.001 0.0001" priority="1" '
        f'condim="3" group="0"/>'
    )
    for i, f in enumerate(world.floor):
        if f.polygon is not None:
            parts.append(
                f'<geom name="patch{i}" type="mesh" mesh="patch{i}" friction="{f.friction:.6g} 0.001 0.0001" '
                f'priority="1" condim="3" group="0"/>'
            )
        else:
            b = f.bump
            assert b is not None  # the schema holds exactly one of polygon and bump
            R = (b.radius**2 + b.height**2) / (2 * b.height)
            parts.append(
                f'<geom name="bump{i}" type="sphere" size="{R:.6g}" pos="{_f(b.center[0], b.center[1], b.height - R)}" '
                f'friction="{floor_friction:.6g} 0.001 0.0001" priority="1" condim="3" group="0"/>'
            )
    return parts


def _wall_and_obstacle_geoms(world: World) -> list[str]:
    parts: list[str] = []
    k = 0
    half = WALL_THICKNESS / 2
    for li, line in enumerate(world.walls):
        for (x1, y1), (x2, y2) in zip(line[:-1], line[1:]):
            L = math.hypot(x2 - x1, y2 - y1)
            yaw = math.atan2(y2 - y1, x2 - x1)
            parts.append(
                f'<geom name="wall{li}_{k}" type="box" size="{_f(L / 2 + half, half, WALL_HEIGHT / 2)}" '
                f'pos="{_f((x1 + x2) / 2, (y1 + y2) / 2, WALL_HEIGHT / 2)}" euler="0 0 {yaw:.9g}" '
                f'friction="0.3 0.005 0.0001" group="0"/>'
            )
            k += 1
    for i, ob in enumerate(world.obstacles):
        if ob.box is not None:
            box = ob.box
            parts.append(
                f'<geom name="obstacle{i}" type="box" size="{_f(box.size[0] / 2, box.size[1] / 2, box.height / 2)}" '
                f'pos="{_f(box.center[0], box.center[1], box.height / 2)}" euler="0 0 {box.yaw:.9g}" friction="0.5 0.005 0.0001" '
                f'group="0"/>'
            )
        else:
            c = ob.cylinder
            assert c is not None  # the schema holds exactly one of box and cylinder
            parts.append(
                f'<geom name="obstacle{i}" type="cylinder" size="{_f(c.radius, c.height / 2)}" '
                f'pos="{_f(c.center[0], c.center[1], c.height / 2)}" friction="0.3 0.005 0.0001" group="0"/>'
            )
    return parts


def _mover_bodies(world: World) -> list[str]:
    """Each mover a mocap body at the start of its path."""
    parts: list[str] = []
    for i, mv in enumerate(world.movers):
        x0, y0 = mv.path[0]
        # the schema holds exactly one of cylinder (with a radius) and box (with a size)
        if mv.cylinder is not None and mv.cylinder.radius is not None:
            height = mv.cylinder.height
            g = f'type="cylinder" size="{_f(mv.cylinder.radius, height / 2)}"'
        elif mv.box is not None and mv.box.size is not None:
            height = mv.box.height
            g = f'type="box" size="{_f(mv.box.size[0] / 2, mv.box.size[1] / 2, height / 2)}"'
        else:
            raise AssertionError(f"mover {i}: neither a cylinder nor a box")
        parts.append(
            f'<body name="mover{i}" mocap="true" pos="{_f(x0, y0, height / 2)}">'
            f'<geom name="mover{i}" {g} friction="0.5 0.005 0.0001" group="{MOVER_GROUP}"/></body>'
        )
    return parts


def _robot_body(r: RobotModel, laser: LaserModel) -> list[str]:
    """The robot: body origin at the centre between the axles, at axle height."""
    parts: list[str] = []
    z0 = r.wheel_radius + 0.002
    cz = r.ground_clearance + r.chassis_height / 2 - r.wheel_radius
    parts.append(f'<body name="base" pos="0 0 {z0:.6g}">')
    parts.append("<freejoint/>")
    parts.append(
        f'<geom name="chassis" type="box" size="{_f(r.length / 2 - 0.03, r.chassis_width / 2, r.chassis_height / 2)}" '
        f'pos="0 0 {cz:.6g}" mass="{r.chassis_mass - 0.6:.6g}" friction="0.5 0.005 0.0001" group="{ROBOT_GROUP}"/>'
    )
    # bumpers front and rear, the parts that touch a wall first
    for nm, sx in (("bumper_front", 1), ("bumper_rear", -1)):
        parts.append(
            f'<geom name="{nm}" type="box" size="{_f(0.015, r.chassis_width / 2 + 0.05, 0.03)}" '
            f'pos="{_f(sx * (r.length / 2 - 0.015), 0, cz - 0.02)}" mass="0.3" friction="0.5 0.005 0.0001" '
            f'group="{ROBOT_GROUP}"/>'
        )
    lx, ly, lyaw = laser.mount
    parts.append(
        f'<geom name="laser_head" type="box" size="0.078 0.078 0.09" pos="{_f(lx, ly, laser.mount_height - 0.02)}" '
        f'mass="0.0001" contype="0" conaffinity="0" group="{ROBOT_GROUP}"/>'
    )
    parts.append(f'<site name="laser" pos="{_f(lx, ly, laser.mount_height)}" euler="0 0 {lyaw:.9g}"/>')
    parts.append('<site name="imu" pos="0 0 0"/>')
    for name, (wx, wy) in r.wheel_offsets().items():
        parts.append(f'<body name="wheel_{name}" pos="{_f(wx, wy, 0)}">')
        parts.append(
            f'<joint name="{name}" type="hinge" axis="0 1 0" damping="0.005" armature="{r.wheel_armature:.6g}"/>'
        )
        parts.append(
            f'<geom name="wheel_{name}" type="cylinder" size="{_f(r.wheel_radius, r.wheel_width / 2)}" '
            f'euler="{math.pi / 2:.9g} 0 0" mass="{r.wheel_mass:.6g}" condim="3" friction="1 0.001 0.0001" '
            f'group="{ROBOT_GROUP}"/>'
        )
        parts.append("</body>")
    parts.append("</body>")
    return parts


def compile_model(
    world: World, robot: RobotModel, laser: LaserModel, floor_friction: float, timestep: float
) -> SimModel:
    xml = build_mjcf(world, robot, laser, floor_friction, timestep)
    m = mujoco.MjModel.from_xml_string(xml)
    G = m.ngeom
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}" for g in range(G)]
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
    wheel_qpos = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in WHEELS])
    wheel_dof = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in WHEELS])
    chassis = np.array([g for g in range(G) if names[g] in ("chassis", "bumper_front", "bumper_rear")])
    wheels = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"wheel_{n}") for n in WHEELS])
    obstacle = np.array([n.startswith(("wall", "obstacle", "mover")) for n in names])
    bump_idx = np.array([int(n[4:]) if n.startswith("bump") and n[4:].isdigit() else -1 for n in names])
    mover_idx = np.array([int(n[5:]) if n.startswith("mover") and n[5:].isdigit() else -1 for n in names])
    mocap = [
        int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"mover{i}")])
        for i in range(len(world.movers))
    ]
    return SimModel(
        model=m,
        xml=xml,
        base_body=base,
        laser_site=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "laser"),
        wheel_qpos=wheel_qpos,
        wheel_dof=wheel_dof,
        chassis_geoms=chassis,
        wheel_geoms=wheels,
        obstacle_geom_mask=obstacle,
        bump_geom_index=bump_idx,
        mover_geom_index=mover_idx,
        mover_mocap=mocap,
        geom_label=names,
    )
