"""World files (docs/architecture.md 3.3): the YAML schema, its validation and the built-in worlds.

A world is walls (polylines, each segment a wall 0.1 m thick), obstacles, floor patches (friction polygons and
bumps), movers (dynamic obstacles along a path), the route a teleoperator would drive and sensor faults.
Every error is a :class:`navscope.errors.ConfigError` whose message names the source, the key and what is
wrong. Checked before the physics sees a world: every number finite and within +-1e6 (``MAX_NUMBER``), every
coordinate and size within +-1000 m (``MAX_EXTENT``), the robot's start clear of walls and obstacles, no
waypoint inside a wall or an obstacle (behind a wall is allowed: the operator then pushes against it), floor
patches simple and convex polygons, faults of a positive finite duration.
"""

from __future__ import annotations

import math
import unicodedata
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from navscope.base import yamlsafe
from navscope.errors import ConfigError

__all__ = ["World", "load_world", "BUILTIN_WORLDS", "world_text", "WALL_THICKNESS", "WALL_HEIGHT"]

WALL_THICKNESS = 0.1
WALL_HEIGHT = 2.0
#: every coordinate and size of a world lies within +-MAX_EXTENT metres; every number within +-MAX_NUMBER
MAX_EXTENT = 1000.0
MAX_NUMBER = 1e6

#: the shipped worlds (python/navscope/sim/worlds/), each with its `navscope test` spec
BUILTIN_WORLDS: tuple[str, ...] = ("dm-mapping", "corridor", "round-room", "box-room", "slippery", "real-quirks")

Point = tuple[float, float]


def _has_bool(v: Any) -> bool:
    if isinstance(v, bool):
        return True
    return isinstance(v, (list, tuple)) and any(_has_bool(x) for x in v)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, v: Any, info: ValidationInfo) -> Any:
        """``friction: true`` is not 1.0: a boolean is taken only where the field is a boolean."""
        if _has_bool(v) and info.field_name is not None:
            ann = cls.model_fields[info.field_name].annotation
            if "bool" not in str(ann):
                raise ValueError(
                    f"expected a number, got the boolean {v!r}"
                    if isinstance(v, bool)
                    else f"expected numbers, got a boolean in {v!r}"
                )
        return v


def _finite(v: float, what: str) -> float:
    if not math.isfinite(v):
        raise ValueError(f"{what} must be a finite number")
    return v


class BoxShape(_Strict):
    center: Point
    size: tuple[float, float]
    yaw: float = 0.0
    height: float = 1.0

    @field_validator("size")
    @classmethod
    def _size(cls, v):
        if v[0] <= 0 or v[1] <= 0:
            raise ValueError("box size must be positive")
        return v

    @field_validator("height")
    @classmethod
    def _height(cls, v):
        if v <= 0:
            raise ValueError("height must be positive")
        return v


class CylinderShape(_Strict):
    center: Point
    radius: float
    height: float = 1.0

    @field_validator("radius", "height")
    @classmethod
    def _pos(cls, v):
        if v <= 0:
            raise ValueError("must be positive")
        return v


class Obstacle(_Strict):
    box: BoxShape | None = None
    cylinder: CylinderShape | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.box is None) == (self.cylinder is None):
            raise ValueError("an obstacle is exactly one of 'box' or 'cylinder'")
        return self


class Bump(_Strict):
    center: Point
    radius: float
    height: float

    @model_validator(mode="after")
    def _shape(self):
        if self.radius <= 0:
            raise ValueError("bump radius must be positive")
        if not (0 < self.height < self.radius):
            raise ValueError("bump height must be positive and smaller than its radius")
        if self.height > 0.1:
            raise ValueError(f"bump height {self.height} m is more than the 0.1 m a P2AT's wheels can climb")
        return self


class FloorPatch(_Strict):
    polygon: list[Point] | None = None
    friction: float | None = None
    bump: Bump | None = None

    @model_validator(mode="after")
    def _kind(self):
        if self.bump is not None:
            if self.polygon is not None or self.friction is not None:
                raise ValueError("a floor entry is either a 'bump' or a 'polygon' with 'friction', not both")
            return self
        if self.polygon is None:
            raise ValueError("a floor entry needs 'polygon' (with 'friction') or 'bump'")
        if self.friction is None:
            raise ValueError("a floor polygon needs 'friction'")
        if not (0 < self.friction <= 5):
            raise ValueError("friction must be in (0, 5]")
        if len(self.polygon) < 3:
            raise ValueError(f"a polygon needs at least 3 points, got {len(self.polygon)}")
        if abs(_signed_area(self.polygon)) < 1e-9:
            raise ValueError("the polygon has no area")
        return self


class MoverShape(_Strict):
    radius: float | None = None
    size: tuple[float, float] | None = None
    height: float = 1.7


class Mover(_Strict):
    cylinder: MoverShape | None = None
    box: MoverShape | None = None
    path: list[Point]
    speed: float
    loop: bool = False
    delay: float = 0.0

    @model_validator(mode="after")
    def _check(self):
        if (self.cylinder is None) == (self.box is None):
            raise ValueError("a mover is exactly one of 'cylinder' or 'box'")
        if self.cylinder is not None and (self.cylinder.radius is None or self.cylinder.radius <= 0):
            raise ValueError("a cylinder mover needs a positive 'radius'")
        if self.cylinder is not None and self.cylinder.size is not None:
            raise ValueError("a cylinder mover has a 'radius', not a 'size' (that is a box's)")
        if self.box is not None and (self.box.size is None or min(self.box.size) <= 0):
            raise ValueError("a box mover needs a positive 'size' [sx, sy]")
        if self.box is not None and self.box.radius is not None:
            raise ValueError("a box mover has a 'size' [sx, sy], not a 'radius' (that is a cylinder's)")
        shape = self.cylinder or self.box
        if shape is not None and not (0 < shape.height <= 10):
            raise ValueError(f"a mover's height must be in (0, 10] m, got {shape.height:g}")
        if len(self.path) < 2:
            raise ValueError(f"a mover path needs at least 2 points, got {len(self.path)}")
        if self.speed <= 0:
            raise ValueError("mover speed must be positive")
        if self.delay < 0:
            raise ValueError("delay must be >= 0")
        return self


class Route(_Strict):
    start: tuple[float, float, float]
    waypoints: list[Point]
    speed: float = 0.5
    tolerance: float = 0.3
    push_time: float = 4.0

    @field_validator("waypoints")
    @classmethod
    def _wps(cls, v):
        if len(v) < 1:
            raise ValueError("a route needs at least one waypoint")
        return v

    @field_validator("speed")
    @classmethod
    def _speed(cls, v):
        if not (0 < v <= 0.7):
            raise ValueError(f"{v} m/s is outside (0, 0.7], the P2AT's range")
        return v

    @field_validator("tolerance", "push_time")
    @classmethod
    def _positive(cls, v):
        if v <= 0:
            raise ValueError("must be positive")
        return v


FAULT_KINDS = ("dropout", "freeze", "noise", "partial")


class Fault(_Strict):
    sensor: Literal["laser"]
    at: float
    duration: float
    kind: Literal["dropout", "freeze", "noise", "partial"] = "dropout"
    magnitude: float | None = None

    @model_validator(mode="after")
    def _check(self):
        if self.at < 0:
            raise ValueError("'at' must be >= 0")
        if self.duration <= 0:
            raise ValueError("'duration' must be positive")
        if self.kind == "partial" and self.magnitude is not None and not (0 < self.magnitude <= 1):
            raise ValueError("a 'partial' fault's magnitude is the fraction of beams lost, in (0, 1]")
        if self.kind == "noise" and self.magnitude is not None and self.magnitude <= 0:
            raise ValueError("a 'noise' fault's magnitude is a range sigma in metres, > 0")
        return self


class OdometryQuirks(_Strict):
    """Logging artefacts of the robot's own odometry (real robots have them; off by default).

    ``latency``: the logged odometry lags the motion by this many seconds (the pose stamped t is the one at
    t - latency; negative: it leads, as on robots whose odometry is stamped when it is received). A stall freezes the logged pose for ``stall_samples`` odometry samples (50 Hz), then releases
    the accumulated motion in one jump; stalls start at the times ``stall_at`` and, with ``stall_every``, every
    that many seconds from ``stall_every`` on. Each stall is an ``odom_stall`` event.
    """

    latency: float = 0.0
    stall_at: list[float] = Field(default_factory=list)
    stall_every: float | None = None
    stall_samples: int = 0

    @model_validator(mode="after")
    def _check(self):
        if not (math.isfinite(self.latency) and -1.0 <= self.latency <= 1.0):
            raise ValueError("odometry.latency must be in [-1, 1] s (negative: the odometry leads)")
        if any(not (math.isfinite(t) and t >= 0.0) for t in self.stall_at):
            raise ValueError("odometry.stall_at: every time must be finite and >= 0")
        if self.stall_every is not None and not (math.isfinite(self.stall_every) and 0.1 <= self.stall_every <= 1e5):
            raise ValueError("odometry.stall_every must be in [0.1, 1e5] s")
        stalls = bool(self.stall_at) or self.stall_every is not None
        if stalls and not (1 <= self.stall_samples <= 500):
            raise ValueError("odometry.stall_samples must be in [1, 500] when stalls are set")
        if not stalls and self.stall_samples:
            raise ValueError("odometry.stall_samples needs stall_at or stall_every")
        return self


class LaserQuirks(_Strict):
    """``interlace``: the scanner takes each scan as two interleaved sweeps, the odd beams this many seconds
    after the even ones (0: one sweep; a SICK LMS at 0.5 deg: about 0.013 s), while the robot moves."""

    interlace: float = 0.0

    @model_validator(mode="after")
    def _check(self):
        if not (math.isfinite(self.interlace) and 0.0 <= self.interlace <= 0.05):
            raise ValueError("laser.interlace must be in [0, 0.05] s")
        return self


class Quirks(_Strict):
    """Sensor quirks of real robots, for testing where the truth is known (all off by default)."""

    odometry: OdometryQuirks = Field(default_factory=OdometryQuirks)
    laser: LaserQuirks = Field(default_factory=LaserQuirks)


class World(_Strict):
    """A validated world (docs/architecture.md 3.3). ``source`` is the YAML text it came from."""

    name: str
    description: str = ""
    walls: list[list[Point]] = Field(default_factory=list)
    obstacles: list[Obstacle] = Field(default_factory=list)
    floor: list[FloorPatch] = Field(default_factory=list)
    friction: float = 0.8
    movers: list[Mover] = Field(default_factory=list)
    route: Route
    faults: list[Fault] = Field(default_factory=list)
    duration: float | None = None
    quirks: Quirks = Field(default_factory=Quirks)

    @field_validator("friction")
    @classmethod
    def _fr(cls, v):
        if not (0 < v <= 5):
            raise ValueError("friction must be in (0, 5]")
        return v

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        """A world's name goes into the physics model, file metadata and pages: printable text, one line."""
        if not v.strip() or len(v) > 200 or any(unicodedata.category(ch).startswith("C") for ch in v):
            raise ValueError(f"must be 1 to 200 printable characters without control characters, got {v!r}")
        return v

    @field_validator("duration")
    @classmethod
    def _dur(cls, v):
        if v is not None and v <= 0:
            raise ValueError("duration must be positive")
        return v

    # the YAML text the world came from (kept out of the schema)
    _source: str = ""

    @property
    def source(self) -> str:
        return self._source

    def wall_segments(self) -> list[tuple[Point, Point]]:
        segs: list[tuple[Point, Point]] = []
        for line in self.walls:
            for a, b in zip(line[:-1], line[1:]):
                segs.append((a, b))
        return segs


# ----------------------------------------------------------------------------------------- geometry helpers
def _signed_area(poly) -> float:
    s = 0.0
    for (x1, y1), (x2, y2) in zip(poly, list(poly[1:]) + [poly[0]]):
        s += x1 * y2 - x2 * y1
    return 0.5 * s


def _seg_dist(p, a, b) -> float:
    ax, ay = a
    bx, by = b
    px, py = p
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / L2))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def _footprint(pose, half_l=0.25, half_w=0.245, n=5):
    """Sample points on the outline of the robot's footprint at pose (x, y, yaw)."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    pts = []
    for i in range(n):
        u = -1 + 2 * i / (n - 1)
        for lx, ly in ((u * half_l, -half_w), (u * half_l, half_w), (-half_l, u * half_w), (half_l, u * half_w)):
            pts.append((x + c * lx - s * ly, y + s * lx + c * ly))
    pts.append((x, y))
    return pts


def _inside_box(p, box: BoxShape, pad=0.0) -> bool:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    dx, dy = p[0] - box.center[0], p[1] - box.center[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return abs(lx) <= box.size[0] / 2 + pad and abs(ly) <= box.size[1] / 2 + pad


def _extra_checks(w: World) -> None:
    for i, line in enumerate(w.walls):
        if len(line) < 2:
            raise ConfigError(f"walls[{i}]: a polyline needs at least 2 points, got {len(line)}")
        for j, (a, b) in enumerate(zip(line[:-1], line[1:])):
            if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6:
                raise ConfigError(f"walls[{i}]: points {j} and {j + 1} coincide (a wall segment of zero length)")
    for i, m in enumerate(w.movers):
        for j, (a, b) in enumerate(zip(m.path[:-1], m.path[1:])):
            if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6:
                raise ConfigError(f"movers[{i}].path: points {j} and {j + 1} coincide")
    _check_extent(w)
    for i, f in enumerate(w.floor):
        if f.polygon is not None and not _is_simple(f.polygon):
            raise ConfigError(
                f"floor[{i}].polygon: its edges cross or touch each other (a patch is a simple "
                "polygon: list its corners once, in order around it)"
            )
        if f.polygon is not None and not _is_convex(f.polygon):
            raise ConfigError(f"floor[{i}].polygon: must be convex (split a concave patch into convex ones)")
    # the robot must start free: its footprint clear of walls and obstacles
    start = w.route.start
    fp = _footprint(start)
    half = WALL_THICKNESS / 2
    for i, line in enumerate(w.walls):
        for a, b in zip(line[:-1], line[1:]):
            d = min(_seg_dist(p, a, b) for p in fp)
            if d <= half or _seg_dist(start[:2], a, b) <= 0.25 + half:
                raise ConfigError(
                    f"route.start: the robot at ({start[0]:g}, {start[1]:g}) starts inside or against walls[{i}] "
                    f"(segment {list(a)} -> {list(b)} is {_seg_dist(start[:2], a, b):.2f} m from its centre)"
                )
    for i, ob in enumerate(w.obstacles):
        if ob.box is not None:
            hit = any(_inside_box(p, ob.box, pad=0.0) for p in fp)
        else:
            cy = ob.cylinder
            assert cy is not None  # an obstacle is exactly one of box or cylinder (validated)
            hit = any(math.hypot(p[0] - cy.center[0], p[1] - cy.center[1]) <= cy.radius for p in fp)
        if hit:
            raise ConfigError(f"route.start: the robot at ({start[0]:g}, {start[1]:g}) starts inside obstacles[{i}]")
    for i, m in enumerate(w.movers):  # a mover where the robot starts would trap it like a wall
        mx, my = (float(v) for v in m.path[0][:2])
        reach = m.cylinder.radius if m.cylinder is not None else math.hypot(*m.box.size) / 2  # type: ignore[union-attr,misc]
        d = min(math.hypot(p[0] - mx, p[1] - my) for p in [*fp, start[:2]])
        if d <= float(reach or 0.0):
            raise ConfigError(
                f"movers[{i}]: starts at ({mx:g}, {my:g}) on the robot at ({start[0]:g}, {start[1]:g}) "
                f"({d:.2f} m from it, the mover reaches {float(reach or 0.0):.2f} m); start the mover elsewhere "
                "on its path"
            )
    for k, wp in enumerate(w.route.waypoints):
        for i, line in enumerate(w.walls):
            for a, b in zip(line[:-1], line[1:]):
                if _seg_dist(wp, a, b) < half:
                    raise ConfigError(
                        f"route.waypoints[{k}]: ({wp[0]:g}, {wp[1]:g}) is inside walls[{i}] (segment "
                        f"{list(a)} -> {list(b)}); move it into free space (a waypoint behind a "
                        "wall is allowed)"
                    )
        for i, ob in enumerate(w.obstacles):
            cyl = ob.cylinder
            if (ob.box is not None and _inside_box(wp, ob.box)) or (
                cyl is not None and math.hypot(wp[0] - cyl.center[0], wp[1] - cyl.center[1]) <= cyl.radius
            ):
                raise ConfigError(
                    f"route.waypoints[{k}]: ({wp[0]:g}, {wp[1]:g}) is inside obstacles[{i}]; move it into free space"
                )
    for i, fault in enumerate(w.faults):
        if w.duration is not None and fault.at >= w.duration:
            raise ConfigError(f"faults[{i}].at: {fault.at} s is after the world's duration {w.duration} s")


def _check_extent(w: World) -> None:
    """Every coordinate and size within MAX_EXTENT metres (a world is a building, not a continent: the physics
    and the ray caster lose their precision far out)."""

    def pts(name: str, points) -> None:
        for j, p in enumerate(points):
            for v in p[:2]:
                if abs(v) > MAX_EXTENT:
                    raise ConfigError(f"{name}[{j}]: {v:g} m is outside the +-{MAX_EXTENT:g} m a world may span")

    for i, line in enumerate(w.walls):
        pts(f"walls[{i}]", line)
    for i, f in enumerate(w.floor):
        if f.polygon is not None:
            pts(f"floor[{i}].polygon", f.polygon)
        if f.bump is not None:
            pts(f"floor[{i}].bump.center", [f.bump.center])
    for i, ob in enumerate(w.obstacles):
        if ob.box is not None:
            pts(f"obstacles[{i}].box.center", [ob.box.center])
            pts(f"obstacles[{i}].box.size", [ob.box.size])
        elif ob.cylinder is not None:
            pts(f"obstacles[{i}].cylinder.center", [ob.cylinder.center])
            pts(f"obstacles[{i}].cylinder.radius", [(ob.cylinder.radius, 0.0)])
    for i, m in enumerate(w.movers):
        pts(f"movers[{i}].path", m.path)
    pts("route.start", [w.route.start[:2]])
    pts("route.waypoints", w.route.waypoints)


def _check_numbers(data: Any, origin: str, where: str = "") -> None:
    """Every number of a world is finite and within +-MAX_NUMBER (NaN start, 1e300 coordinates, a NaN fault
    duration: refused before the model or MuJoCo sees them); booleans are not taken for numbers."""
    if isinstance(data, dict):
        for k, v in data.items():
            _check_numbers(v, origin, f"{where}.{k}" if where else str(k))
    elif isinstance(data, (list, tuple)):
        for j, v in enumerate(data):
            _check_numbers(v, origin, f"{where}[{j}]")
    elif isinstance(data, float) or (isinstance(data, int) and not isinstance(data, bool)):
        if not math.isfinite(data):
            raise ConfigError(f"world {origin}: {where or '(top level)'}: {data} is not a finite number")
        if abs(data) > MAX_NUMBER:
            raise ConfigError(
                f"world {origin}: {where or '(top level)'}: {data:g} is out of range "
                f"(numbers of a world are within +-{MAX_NUMBER:g})"
            )


def _is_simple(poly) -> bool:
    """No repeated corner, and no two edges that are not neighbours meet."""
    n = len(poly)
    if len({(float(x), float(y)) for x, y in poly}) != n:
        return False
    edges = [(poly[i], poly[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            if _segments_meet(*edges[i], *edges[j]):
                return False
    return True


def _segments_meet(p1, p2, q1, q2) -> bool:
    def orient(a, b, c) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    def on(a, b, c) -> bool:
        return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(a[1], b[1])

    d1, d2, d3, d4 = orient(q1, q2, p1), orient(q1, q2, p2), orient(p1, p2, q1), orient(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 and d2 and d3 and d4:
        return True
    return (
        (d1 == 0 and on(q1, q2, p1))
        or (d2 == 0 and on(q1, q2, p2))
        or (d3 == 0 and on(p1, p2, q1))
        or (d4 == 0 and on(p1, p2, q2))
    )


def _is_convex(poly) -> bool:
    n = len(poly)
    sign = 0
    for i in range(n):
        (x1, y1), (x2, y2), (x3, y3) = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
        cr = (x2 - x1) * (y3 - y2) - (y2 - y1) * (x3 - x2)
        if abs(cr) < 1e-12:
            continue
        s = 1 if cr > 0 else -1
        if sign == 0:
            sign = s
        elif s != sign:
            return False
    return True


# ----------------------------------------------------------------------------------------- loading
def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _format_validation(exc: ValidationError, origin: str) -> str:
    lines = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            key = loc[-1] if loc else "?"
            parent = _loc(loc[:-1])
            msg = f"unknown key '{key}'" + (f" in {parent}" if loc[:-1] else "")
        elif err["type"] == "missing":
            msg = f"missing required key '{loc[-1]}'"
        elif msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        lines.append(f"{_loc(loc)}: {msg}")
    return f"world {origin}: " + "; ".join(lines)


def _pre_checks(data: dict, origin: str) -> None:
    """Checks with clearer messages than the generic type errors (run before pydantic)."""
    walls = data.get("walls")
    if isinstance(walls, list):
        for i, line in enumerate(walls):
            if isinstance(line, list) and len(line) < 2:
                raise ConfigError(f"world {origin}: walls[{i}]: a polyline needs at least 2 points, got {len(line)}")
            if isinstance(line, list):
                for j, p in enumerate(line):
                    if not (isinstance(p, (list, tuple)) and len(p) == 2):
                        raise ConfigError(f"world {origin}: walls[{i}][{j}]: a point is [x, y], got {p!r}")
    route = data.get("route")
    if isinstance(route, dict):
        st = route.get("start")
        if st is not None and not (isinstance(st, (list, tuple)) and len(st) == 3):
            raise ConfigError(f"world {origin}: route.start: must be [x, y, yaw], got {st!r}")


def parse_world(text: str, origin: str = "<text>") -> World:
    try:
        data = yamlsafe.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"world {origin}:{where}: not valid YAML: {problem}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"world {origin}: the top level must be a mapping with 'name', 'walls', 'route', ...")
    _check_numbers(data, origin)
    _pre_checks(data, origin)
    try:
        world = World.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_validation(exc, origin)) from None
    try:
        _extra_checks(world)
    except ConfigError as exc:
        raise ConfigError(f"world {origin}: {exc}") from None
    world._source = text
    return world


def world_text(name: str) -> str:
    """The YAML text of a built-in (or extra shipped) world."""
    if name not in BUILTIN_WORLDS:
        raise ConfigError(f"unknown built-in world '{name}' (built-in: {', '.join(BUILTIN_WORLDS)})")
    return resources.files("navscope.sim").joinpath("worlds").joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def load_world(x: Any) -> World:
    """A World from a built-in name, a YAML path, YAML text or a World (returned as is)."""
    if isinstance(x, World):
        if not x.source:  # built in code: keep a YAML text of it, so that a dataset still carries its world
            _check_numbers(x.model_dump(), f"'{x.name}' (in memory)")
            try:
                _extra_checks(x)
            except ConfigError as exc:
                raise ConfigError(f"world '{x.name}' (in memory): {exc}") from None
            x._source = yaml.safe_dump(x.model_dump(mode="json", exclude_defaults=True), sort_keys=False)
        return x
    if isinstance(x, Path):
        return _load_path(x)
    if not isinstance(x, str):
        raise ConfigError(f"world: expected a built-in name, a YAML path or YAML text, got {type(x).__name__}")
    if x in BUILTIN_WORLDS:
        return parse_world(world_text(x), origin=f"'{x}' (built-in)")
    if "\n" not in x and (x.endswith((".yaml", ".yml")) or Path(x).exists()):
        return _load_path(Path(x))
    if "\n" not in x and ":" not in x:
        raise ConfigError(
            f"world '{x}': neither a built-in world ({', '.join(BUILTIN_WORLDS)}) nor an existing YAML file"
        )
    return parse_world(x)


def _load_path(p: Path) -> World:
    if not p.exists():
        raise ConfigError(f"world file {p}: does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"world file {p}: cannot be read ({exc})") from None
    return parse_world(text, origin=str(p))
