"""Random worlds for the testbed: ``navscope world generate --seed N [--kind KIND] --out W.yaml``.

A generated world is a grid of cells joined along a random spanning tree (a depth-first maze whose runs keep
their direction with a kind-dependent probability), and a route that visits the cells in the tree's
depth-first order (returning through the cells it came by), at most ``max_duration`` simulated seconds
long. Kinds:

* ``office``: rooms of 4-6 x 4-5 m; walls between all rooms, a doorway of 1.2-1.5 m where the tree joins two
  rooms (the route passes it square on, with a waypoint 0.8 m before and after); desks and cabinets along
  the room walls.
* ``warehouse``: one hall; where the tree does not join two 3 m cells, a shelving unit (boxes with gaps)
  stands between them instead of a wall; pallets in the aisles' corners.
* ``maze``: 3 m cells, a wall on every side the tree does not open; pillars in some cells.
* ``corridor-rich``: 2.4 m cells whose runs keep their direction (probability 0.85): long, bare corridors
  where the geometry cannot fix the position along the axis.

Any kind may get clutter (``clutter`` things per metre of route: boxes and posts within 2.5 m of it, some at
a random yaw), which ``world generate --profile`` sets to match a real log's straight and off-axis share.

Unless ``benign``, a world also gets some of: a slippery floor patch and a bump field on the route, a
person crossing the route, laser faults (dropout, freeze, noise, partial) and a deliberate wall hit (a
waypoint 0.4 m behind a wall of a room on the route: the robot pushes against it, then goes on). A benign
world has none of these: no contact, no faults.

Every world is validated with the testbed's schema (:func:`navscope.sim.world.parse_world`) and its route is
checked to be collision-free (:func:`route_clearance`): every segment of the route stays at least the
robot's half-width (0.245 m) plus a margin (``margin``, 0.25 m) clear of every wall (plus its half
thickness) and obstacle, except the segments into and out of the deliberate wall hit. Same seed and
options = the same world, text for text.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from navscope.errors import ConfigError
from navscope.sim.world import WALL_THICKNESS, World, parse_world

__all__ = [
    "KINDS",
    "generate_world",
    "generate_world_text",
    "write_world",
    "route_clearance",
    "GeneratedWorld",
    "ROBOT_HALF_WIDTH",
]

KINDS = ("office", "warehouse", "maze", "corridor-rich")
ROBOT_HALF_WIDTH = 0.245
FEATURES = ("slippery", "bumps", "mover", "faults", "contact")

Pt = tuple[float, float]


@dataclass
class GeneratedWorld:
    """A generated world: its mapping (the YAML document), the validated World and the route's clearance."""

    data: dict[str, Any]
    world: World
    text: str
    clearance: float
    wall_hit: int | None  # index in route.waypoints of the deliberate wall hit, if any


# ------------------------------------------------------------------------------------------ geometry
def _seg_seg(a: Pt, b: Pt, c: Pt, d: Pt) -> float:
    """Distance between segments ab and cd."""

    def cross(o: Pt, p: Pt, q: Pt) -> float:
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    d1, d2, d3, d4 = cross(c, d, a), cross(c, d, b), cross(a, b, c), cross(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(_pt_seg(a, c, d), _pt_seg(b, c, d), _pt_seg(c, a, b), _pt_seg(d, a, b))


def _pt_seg(p: Pt, a: Pt, b: Pt) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / L2))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def _box_corners(center: Pt, size: tuple[float, float], yaw: float) -> list[Pt]:
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = size[0] / 2, size[1] / 2
    return [
        (center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
    ]


def _inside_poly(p: Pt, poly: list[Pt]) -> bool:
    sign = 0
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        cr = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        s = 1 if cr > 0 else -1
        if sign == 0:
            sign = s
        elif s != sign:
            return False
    return True


def _seg_box(a: Pt, b: Pt, corners: list[Pt]) -> float:
    if _inside_poly(a, corners) or _inside_poly(b, corners):
        return 0.0
    return min(_seg_seg(a, b, corners[i], corners[(i + 1) % 4]) for i in range(4))


def route_clearance(world: World, skip: set[int] | None = None) -> tuple[float, str]:
    """The smallest clearance (m) between the route's segments (start -> waypoints) and the walls' faces
    (wall centre line minus half the thickness) and obstacles, and what it is to. ``skip``: indices of
    segments not to check (segment i ends at waypoint i)."""
    start = world.route.start
    pts: list[Pt] = [(start[0], start[1]), *world.route.waypoints]
    best, what = math.inf, "nothing"
    walls = world.wall_segments()
    for i in range(len(pts) - 1):
        if skip and i in skip:
            continue
        a, b = pts[i], pts[i + 1]
        for c, d in walls:
            dist = _seg_seg(a, b, c, d) - WALL_THICKNESS / 2
            if dist < best:
                best, what = dist, f"route segment {i} and wall segment {list(c)} -> {list(d)}"
        for k, ob in enumerate(world.obstacles):
            if ob.box is not None:
                dist = _seg_box(a, b, _box_corners(ob.box.center, ob.box.size, ob.box.yaw))
            else:
                assert ob.cylinder is not None
                dist = _pt_seg(ob.cylinder.center, a, b) - ob.cylinder.radius
            if dist < best:
                best, what = dist, f"route segment {i} and obstacles[{k}]"
    return best, what


# ------------------------------------------------------------------------------------------ layout
@dataclass
class _Kind:
    cw: tuple[float, float]
    ch: tuple[float, float]
    nx: tuple[int, int]
    ny: tuple[int, int]
    straight: float
    door: tuple[float, float] | None  # doorway width range; None = the whole side open
    walls_inside: bool


_KINDS = {
    "office": _Kind((4.0, 6.0), (4.0, 5.0), (3, 4), (2, 3), 0.5, (1.2, 1.5), True),
    "warehouse": _Kind((3.0, 3.0), (3.0, 3.0), (5, 7), (3, 5), 0.6, None, False),
    "maze": _Kind((3.0, 3.0), (3.0, 3.0), (4, 6), (3, 5), 0.3, None, True),
    "corridor-rich": _Kind((2.4, 2.4), (2.4, 2.4), (6, 9), (3, 5), 0.85, None, True),
}


def _r(v: float) -> float:
    return round(float(v), 3)


def _spanning_tree(rng: random.Random, nx: int, ny: int, start: tuple[int, int], straight: float):
    """A depth-first maze over the grid; returns (edges as frozensets of cells, the depth-first visit with
    backtracking as a list of cells)."""
    seen = {start}
    stack = [start]
    edges: set[frozenset] = set()
    walk = [start]
    last_dir: dict[tuple[int, int], tuple[int, int]] = {}
    while stack:
        c = stack[-1]
        nbrs = [(c[0] + dx, c[1] + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        nbrs = [n for n in nbrs if 0 <= n[0] < nx and 0 <= n[1] < ny and n not in seen]
        if not nbrs:
            stack.pop()
            if stack:
                walk.append(stack[-1])
            continue
        d = last_dir.get(c)
        ahead = (c[0] + d[0], c[1] + d[1]) if d else None
        n = ahead if ahead in nbrs and rng.random() < straight else rng.choice(nbrs)
        last_dir[n] = (n[0] - c[0], n[1] - c[1])
        edges.add(frozenset((c, n)))
        seen.add(n)
        stack.append(n)
        walk.append(n)
    return edges, walk


def generate_world(
    seed: int,
    kind: str = "office",
    benign: bool = False,
    max_duration: float = 90.0,
    margin: float = 0.25,
    features: tuple[str, ...] | None = None,
    clutter: float = 0.0,
    off_axis: float = 0.0,
) -> GeneratedWorld:
    """A random world (see the module docstring). ``features``: which of ``FEATURES`` a non-benign world may
    get (default: all, each drawn with its own probability; a wall hit and at least one other always).
    ``clutter``: small things standing about, per metre of route; ``off_axis``: the share of them turned at a
    random yaw (a profile's scene, :func:`navscope.calibrate.scene.scene_options`)."""
    if not (0.0 <= clutter <= 10.0 and math.isfinite(clutter)):
        raise ConfigError(f"world generate: clutter {clutter} must be in [0, 10] things per metre of route")
    if not (0.0 <= off_axis <= 1.0):
        raise ConfigError(f"world generate: off_axis {off_axis} must be a share in [0, 1]")
    if kind not in KINDS:
        raise ConfigError(f"world generate: unknown kind {kind!r} (kinds: {', '.join(KINDS)})")
    if max_duration <= 10:
        raise ConfigError(f"world generate: max_duration {max_duration} s is too short (more than 10 s)")
    feats = tuple(features) if features is not None else FEATURES
    bad = [f for f in feats if f not in FEATURES]
    if bad:
        raise ConfigError(f"world generate: unknown feature(s) {', '.join(bad)} (features: {', '.join(FEATURES)})")
    rng = random.Random(f"navscope-world-{kind}-{seed}")
    for _ in range(50):
        try:
            return _generate(rng, seed, kind, benign, max_duration, margin, feats, clutter, off_axis)
        except _Retry:
            continue
    raise ConfigError(f"world generate: no valid {kind} world for seed {seed} in 50 attempts")


class _Retry(Exception):
    pass


def _clutter(
    seed: int,
    kind: str,
    per_m: float,
    off_axis: float,
    segs: list[tuple[Pt, Pt]],
    xs: list[float],
    ys: list[float],
    clear: float,
) -> list[dict]:
    """Small things standing about (chairs, bins, boxes, posts): about ``per_m`` per metre of route, within
    2.5 m of it and clear of it, ``off_axis`` of them at a random yaw (the rest square to the walls). Drawn
    from their own random stream, so that a world without clutter is the one it was."""
    rng = random.Random(f"navscope-clutter-{kind}-{seed}")
    length = sum(math.dist(a, b) for a, b in segs)
    want = int(round(per_m * length))
    out: list[dict] = []
    W, H = xs[-1], ys[-1]
    for _ in range(want * 20):
        if len(out) >= want:
            break
        a, b = segs[rng.randrange(len(segs))]
        t = rng.random()
        px, py = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
        ang = rng.uniform(-math.pi, math.pi)
        dist = rng.uniform(clear + 0.15, 2.5)
        cx, cy = _r(px + dist * math.cos(ang)), _r(py + dist * math.sin(ang))
        if not (0.2 < cx < W - 0.2 and 0.2 < cy < H - 0.2):
            continue
        # every draw made whatever is kept, so that the same seed puts the same things in the same places for
        # any off_axis share (only their yaw differs)
        is_box = rng.random() < 0.65
        sx, sy, r = _r(rng.uniform(0.2, 0.6)), _r(rng.uniform(0.2, 0.5)), _r(rng.uniform(0.05, 0.25))
        turned, yaw_any, yaw_square = rng.random() < off_axis, rng.uniform(-math.pi / 2, math.pi / 2), rng.random()
        if is_box:
            yaw = _r(yaw_any) if turned else (0.0 if yaw_square < 0.5 else _r(math.pi / 2))
            corners = _box_corners((cx, cy), (sx, sy), yaw)
            if all(_seg_box(p, q, corners) >= clear for p, q in segs):
                out.append({"box": {"center": [cx, cy], "size": [sx, sy], "yaw": yaw, "height": 0.8}})
        else:
            if all(_pt_seg((cx, cy), p, q) - r >= clear for p, q in segs):
                out.append({"cylinder": {"center": [cx, cy], "radius": r, "height": 0.8}})
    return out


@dataclass(frozen=True)
class _Grid:
    """The cells of a generated world: column edges ``xs``, row edges ``ys``."""

    xs: list[float]
    ys: list[float]

    @property
    def nx(self) -> int:
        return len(self.xs) - 1

    @property
    def ny(self) -> int:
        return len(self.ys) - 1

    def centre(self, c: tuple[int, int]) -> Pt:
        xs, ys = self.xs, self.ys
        return (_r((xs[c[0]] + xs[c[0] + 1]) / 2), _r((ys[c[1]] + ys[c[1] + 1]) / 2))


def _grid(rng: random.Random, K: _Kind) -> _Grid:
    nx, ny = rng.randint(*K.nx), rng.randint(*K.ny)
    cw = [_r(rng.uniform(*K.cw)) for _ in range(nx)]
    ch = [_r(rng.uniform(*K.ch)) for _ in range(ny)]
    xs = [0.0]
    for w in cw:
        xs.append(_r(xs[-1] + w))
    ys = [0.0]
    for cell_h in ch:
        ys.append(_r(ys[-1] + cell_h))
    return _Grid(xs, ys)


@dataclass
class _Layout:
    """What the interior sides of the cells became: wall polylines, obstacles (a warehouse's shelving) and the
    doors' pre- and post-door waypoints, keyed by the edge of the spanning tree they open."""

    walls: list[list[list[float]]]
    obstacles: list[dict]
    doors: dict[frozenset, tuple[Pt, Pt]]


def _door(rng: random.Random, K: _Kind, g: _Grid, a: Pt, b: Pt, n: tuple[int, int], lay: _Layout, e: frozenset) -> None:
    """A door in the side a-b between two cells joined by the tree: two wall pieces and its waypoints."""
    L = math.hypot(b[0] - a[0], b[1] - a[1])
    ux, uy = (b[0] - a[0]) / L, (b[1] - a[1]) / L
    assert K.door is not None
    dw = rng.uniform(*K.door)
    off = rng.uniform(-(L / 2 - dw / 2 - 0.4), L / 2 - dw / 2 - 0.4)
    mid = (a[0] + ux * (L / 2 + off), a[1] + uy * (L / 2 + off))
    p1 = [_r(mid[0] - ux * dw / 2), _r(mid[1] - uy * dw / 2)]
    p2 = [_r(mid[0] + ux * dw / 2), _r(mid[1] + uy * dw / 2)]
    lay.walls.append([[_r(a[0]), _r(a[1])], p1])
    lay.walls.append([p2, [_r(b[0]), _r(b[1])]])
    nxv, nyv = uy, -ux  # normal, pointing from the lower cell towards n
    cn = g.centre(n)
    if (nxv * (cn[0] - mid[0]) + nyv * (cn[1] - mid[1])) < 0:
        nxv, nyv = -nxv, -nyv
    pre = (_r(mid[0] - nxv * 0.8), _r(mid[1] - nyv * 0.8))
    post = (_r(mid[0] + nxv * 0.8), _r(mid[1] + nyv * 0.8))
    lay.doors[e] = (pre, post)


def _shelving(a: Pt, b: Pt, vertical: bool) -> list[dict]:
    """A warehouse's shelving unit along the side a-b, in sections with gaps."""
    L = math.hypot(b[0] - a[0], b[1] - a[1])
    ux, uy = (b[0] - a[0]) / L, (b[1] - a[1]) / L
    nsec = max(1, int((L - 0.6) // 1.3))
    secl = (L - 0.6 - 0.3 * (nsec - 1)) / nsec
    out = []
    for s_ in range(nsec):
        c0 = 0.3 + s_ * (secl + 0.3) + secl / 2
        cx, cy = a[0] + ux * c0, a[1] + uy * c0
        yaw = math.pi / 2 if vertical else 0.0
        out.append({"box": {"center": [_r(cx), _r(cy)], "size": [_r(secl), 0.4], "yaw": _r(yaw), "height": 1.5}})
    return out


def _interior(rng: random.Random, K: _Kind, g: _Grid, edges: set) -> _Layout:
    """The outer wall and every interior side: a vertical side between (i, j) and (i + 1, j), a horizontal one
    between (i, j) and (i, j + 1); a door where the tree joins the cells, a wall (or shelving) elsewhere."""
    xs, ys = g.xs, g.ys
    W, H = xs[-1], ys[-1]
    lay = _Layout([[[0.0, 0.0], [W, 0.0], [W, H], [0.0, H], [0.0, 0.0]]], [], {})
    for i in range(g.nx):
        for j in range(g.ny):
            for di, dj in ((1, 0), (0, 1)):
                n = (i + di, j + dj)
                if n[0] >= g.nx or n[1] >= g.ny:
                    continue
                e = frozenset(((i, j), n))
                if di:  # vertical side at x = xs[i + 1], from ys[j] to ys[j + 1]
                    a, b = (xs[i + 1], ys[j]), (xs[i + 1], ys[j + 1])
                else:
                    a, b = (xs[i], ys[j + 1]), (xs[i + 1], ys[j + 1])
                if e in edges:
                    if K.door is not None and K.walls_inside:
                        _door(rng, K, g, a, b, n, lay, e)
                elif K.walls_inside:
                    lay.walls.append([[_r(a[0]), _r(a[1])], [_r(b[0]), _r(b[1])]])
                else:
                    lay.obstacles.extend(_shelving(a, b, vertical=bool(di)))
    return lay


@dataclass
class _Route:
    """The depth-first walk cut to fit the duration: its waypoints, the cells it visits and its estimated
    time."""

    points: list[Pt]
    cells: list[tuple[int, int]]
    t_est: float


def _route(g: _Grid, walk: list, doors: dict, speed: float, max_duration: float) -> _Route:
    points: list[Pt] = []
    t_est = 0.0
    prev_cell = walk[0]
    cur = g.centre(prev_cell)
    visited = [prev_cell]
    heading: float | None = None
    for c in walk[1:]:
        seg: list[Pt] = []
        d = doors.get(frozenset((prev_cell, c)))
        if d is not None:
            pre, post = d
            # the door's waypoints are stored from the lower cell towards the higher; walk either way
            if math.dist(pre, g.centre(prev_cell)) > math.dist(post, g.centre(prev_cell)):
                pre, post = post, pre
            seg = [pre, post]
        seg.append(g.centre(c))
        dt = 0.0
        p = cur
        h: float | None = heading
        for q in seg:
            hq = math.atan2(q[1] - p[1], q[0] - p[0])
            if h is not None:
                dt += abs((hq - h + math.pi) % (2 * math.pi) - math.pi) / 0.6
            dt += math.dist(p, q) / speed
            h = hq
            p = q
        if t_est + dt > max_duration - 12.0:
            break
        t_est += dt
        heading = h
        points.extend(seg)
        cur = g.centre(c)
        prev_cell = c
        visited.append(c)
    return _Route(points, visited, t_est)


def _furniture(rng: random.Random, kind: str, g: _Grid, segs: list[tuple[Pt, Pt]], clear: float) -> list[dict]:
    """Furniture, pillars or pallets inside the cells, kept clear of the route."""
    n_obs = {
        "office": rng.randint(4, 8),
        "warehouse": rng.randint(2, 5),
        "maze": rng.randint(2, 5),
        "corridor-rich": rng.randint(0, 2),
    }[kind]
    out: list[dict] = []
    for _ in range(n_obs * 6):
        if n_obs <= 0:
            break
        c = (rng.randrange(g.nx), rng.randrange(g.ny))
        x0, x1, y0, y1 = g.xs[c[0]], g.xs[c[0] + 1], g.ys[c[1]], g.ys[c[1] + 1]
        if rng.random() < 0.6:
            sx, sy = _r(rng.uniform(0.4, 1.2)), _r(rng.uniform(0.3, 0.7))
            yaw = _r(rng.choice([0.0, math.pi / 2, rng.uniform(-0.4, 0.4)]))
            cx, cy = _r(rng.uniform(x0 + 0.5, x1 - 0.5)), _r(rng.uniform(y0 + 0.5, y1 - 0.5))
            corners = _box_corners((cx, cy), (sx, sy), yaw)
            ok = all(_seg_box(a, b, corners) >= clear for a, b in segs)
            ok = ok and all(x0 + 0.15 < px < x1 - 0.15 and y0 + 0.15 < py < y1 - 0.15 for px, py in corners)
            ob = {"box": {"center": [cx, cy], "size": [sx, sy], "yaw": yaw, "height": 1.0}}
        else:
            r = _r(rng.uniform(0.15, 0.3))
            cx, cy = _r(rng.uniform(x0 + 0.5, x1 - 0.5)), _r(rng.uniform(y0 + 0.5, y1 - 0.5))
            ok = all(_pt_seg((cx, cy), a, b) - r >= clear for a, b in segs)
            ob = {"cylinder": {"center": [cx, cy], "radius": r, "height": 1.0}}
        if ok:
            out.append(ob)
            n_obs -= 1
    return out


@dataclass
class _Features:
    """The hazards of a world that is not benign: floor patches and bumps, movers, laser faults, the wall hit."""

    chosen: list[str] = field(default_factory=list)
    floor: list[dict] = field(default_factory=list)
    movers: list[dict] = field(default_factory=list)
    faults: list[dict] = field(default_factory=list)
    wall_hit: int | None = None


def _slippery_patch(rng: random.Random, a: Pt, b: Pt) -> dict:
    m = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    hw = rng.uniform(0.6, 1.0)
    corners = [(-hw, -hw), (hw, -hw), (hw, hw), (-hw, hw)]
    return {"polygon": [[_r(m[0] + dx), _r(m[1] + dy)] for dx, dy in corners], "friction": _r(rng.uniform(0.15, 0.3))}


def _bumps_on(rng: random.Random, a: Pt, b: Pt) -> list[dict]:
    nb = rng.randint(2, 3)
    out = []
    for j in range(nb):
        frac = (j + 1) / (nb + 1)
        centre = [_r(a[0] + frac * (b[0] - a[0])), _r(a[1] + frac * (b[1] - a[1]))]
        out.append(
            {"bump": {"center": centre, "radius": _r(rng.uniform(0.25, 0.35)), "height": _r(rng.uniform(0.015, 0.03))}}
        )
    return out


def _mover_across(rng: random.Random, a: Pt, b: Pt) -> dict:
    """A person walking to and fro across the route segment a-b, 1 m either side of it."""
    m = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    L = math.dist(a, b)
    nxv, nyv = -(b[1] - a[1]) / L, (b[0] - a[0]) / L
    path = [[_r(m[0] - nxv), _r(m[1] - nyv)], [_r(m[0] + nxv), _r(m[1] + nyv)]]
    return {"cylinder": {"radius": 0.2, "height": 1.7}, "path": path, "speed": _r(rng.uniform(0.3, 0.5)), "loop": True}


def _laser_faults(rng: random.Random, duration: float) -> list[dict]:
    out = []
    for _ in range(rng.randint(1, 2)):
        at = _r(rng.uniform(8.0, max(9.0, duration - 8.0)))
        fk = rng.choice(["dropout", "freeze", "noise", "partial"])
        f: dict[str, Any] = {"sensor": "laser", "at": at, "duration": _r(rng.uniform(0.8, 1.5)), "kind": fk}
        if fk == "noise":
            f["magnitude"] = _r(rng.uniform(0.05, 0.15))
        if fk == "partial":
            f["magnitude"] = _r(rng.uniform(0.6, 0.9))
        out.append(f)
    return out


def _features(rng: random.Random, feats: tuple[str, ...], segs: list[tuple[Pt, Pt]], duration: float) -> _Features:
    """Each feature drawn with probability 0.6 (at least one; contact always when asked), placed on a long
    segment of the route; the wall hit is added by the caller (it changes the route)."""
    out = _Features()
    others = [f for f in feats if f != "contact"]
    out.chosen = [f for f in others if rng.random() < 0.6]
    if not out.chosen and others:
        out.chosen = [rng.choice(others)]
    if "contact" in feats:
        out.chosen.append("contact")
    long_segs = [k for k, (a, b) in enumerate(segs) if math.dist(a, b) >= 1.6]
    if "slippery" in out.chosen and long_segs:
        out.floor.append(_slippery_patch(rng, *segs[rng.choice(long_segs)]))
    if "bumps" in out.chosen and long_segs:
        out.floor.extend(_bumps_on(rng, *segs[rng.choice(long_segs)]))
    if "mover" in out.chosen and long_segs:
        out.movers.append(_mover_across(rng, *segs[rng.choice(long_segs)]))
    if "faults" in out.chosen:
        out.faults.extend(_laser_faults(rng, duration))
    return out


def _generate(
    rng: random.Random,
    seed: int,
    kind: str,
    benign: bool,
    max_duration: float,
    margin: float,
    feats: tuple[str, ...],
    clutter: float = 0.0,
    off_axis: float = 0.0,
) -> GeneratedWorld:
    """One draw of a world (the random draws in a fixed order, so that a seed gives one world); raises _Retry
    when the draw does not make a drivable world."""
    K = _KINDS[kind]
    g = _grid(rng, K)
    start_cell = (0, rng.randrange(g.ny))
    edges, walk = _spanning_tree(rng, g.nx, g.ny, start_cell, K.straight)
    speed = _r(rng.uniform(0.4, 0.6))
    clear = ROBOT_HALF_WIDTH + margin
    lay = _interior(rng, K, g, edges)
    route = _route(g, walk, lay.doors, speed, max_duration)
    if len(route.points) < 3:
        raise _Retry()
    start = g.centre(walk[0])
    yaw0 = math.atan2(route.points[0][1] - start[1], route.points[0][0] - start[0])
    pts = [start] + route.points
    segs = list(zip(pts[:-1], pts[1:]))
    obstacles = lay.obstacles + _furniture(rng, kind, g, segs, clear)
    if clutter > 0:
        obstacles.extend(_clutter(seed, kind, clutter, off_axis, segs, g.xs, g.ys, clear))
    duration = _r(min(max_duration, route.t_est + 8.0))
    fx = _Features() if benign else _features(rng, feats, segs, duration)
    if "contact" in fx.chosen:
        fx.wall_hit = _add_wall_hit(rng, route.points, route.cells, g, edges, K)
        if fx.wall_hit is None:
            raise _Retry()
        duration = _r(min(max_duration, duration + 10.0))
    desc = f"Generated {kind} world, seed {seed}: {g.nx} x {g.ny} cells, " + (
        "benign (no contact, no faults)" if benign else f"with {', '.join(fx.chosen) or 'nothing'}"
    )
    data: dict[str, Any] = {"name": f"gen-{kind}-{seed}", "description": desc, "walls": lay.walls}
    for key, items in (("obstacles", obstacles), ("floor", fx.floor), ("movers", fx.movers)):
        if items:
            data[key] = items
    data["route"] = {
        "start": [start[0], start[1], _r(yaw0)],
        "waypoints": [[p[0], p[1]] for p in route.points],
        "speed": speed,
    }
    if fx.faults:
        data["faults"] = sorted(fx.faults, key=lambda f: f["at"])
    data["duration"] = duration
    return _checked(data, kind, seed, fx, clear)


def _checked(data: dict[str, Any], kind: str, seed: int, fx: _Features, clear: float) -> GeneratedWorld:
    """The world's text and parsed form, refused (_Retry) when the route passes closer than ``clear`` to
    anything, or a mover's path to a wall."""
    header = f"# {data['description']}\n"
    if fx.wall_hit is not None:
        header += (
            f"# route.waypoints[{fx.wall_hit}] is a deliberate wall hit (0.4 m behind a wall): the robot pushes "
            "against it, then goes on\n"
        )
    text = header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=118)
    world = parse_world(text, origin=f"generated {kind} seed {seed}")
    skip = {fx.wall_hit, fx.wall_hit + 1} if fx.wall_hit is not None else None
    cl, _what = route_clearance(world, skip)
    if cl < clear:
        raise _Retry()
    for mv in fx.movers:  # the person walks clear of walls and obstacles too
        a, b = tuple(mv["path"][0]), tuple(mv["path"][1])
        if any(_seg_seg(a, b, c, d) < 0.3 for c, d in world.wall_segments()):
            raise _Retry()
    return GeneratedWorld(data, world, text, cl, fx.wall_hit)


def _add_wall_hit(rng: random.Random, route_pts: list[Pt], visited: list, g: _Grid, edges: set, K: _Kind) -> int | None:
    """Insert, after the route reaches a visited cell's centre, a waypoint 0.4 m behind one of its closed
    sides and the centre again; returns the wall-hit waypoint's index."""
    xs, ys, nx, ny, centre = g.xs, g.ys, g.nx, g.ny, g.centre
    cand = []
    for c in visited[1:]:
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (c[0] + dx, c[1] + dy)
            outer = not (0 <= n[0] < nx and 0 <= n[1] < ny)
            closed = outer or (frozenset((c, n)) not in edges and K.walls_inside)
            if closed:
                cand.append((c, dx, dy))
    if not cand:
        return None
    rng.shuffle(cand)
    for c, dx, dy in cand:
        ctr = centre(c)
        idx = next((k for k, p in enumerate(route_pts) if p == ctr), None)
        if idx is None:
            continue
        if dx:
            x = xs[c[0] + 1] + 0.4 if dx > 0 else xs[c[0]] - 0.4
            hit = (_r(x), ctr[1])
        else:
            y = ys[c[1] + 1] + 0.4 if dy > 0 else ys[c[1]] - 0.4
            hit = (ctr[0], _r(y))
        route_pts[idx + 1 : idx + 1] = [hit, ctr]
        return idx + 1
    return None


def generate_world_text(seed: int, kind: str = "office", **kw: Any) -> str:
    """The YAML text of :func:`generate_world`."""
    return generate_world(seed, kind, **kw).text


def write_world(out: str | Path, seed: int, kind: str = "office", **kw: Any) -> Path:
    """Generate a world and write its YAML to ``out``; returns the path."""
    g = generate_world(seed, kind, **kw)
    out = Path(out)
    if out.parent and not out.parent.exists():
        raise ConfigError(f"world generate: the folder of {out} does not exist")
    out.write_text(g.text, encoding="utf-8")
    return out
