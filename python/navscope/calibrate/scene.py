"""Scenes as hard as a real log's: the clutter and off-axis share ``navscope world generate --profile`` gives a
generated world so that its scans have the straight and off-axis share of the profile's log.

The shares are those of :mod:`navscope.calibrate.stats` (the same estimator), measured on scans cast in 2D
from points along the world's route (the walls' centre lines, the obstacles' outlines; no physics, no noise:
milliseconds per world). The clutter is the smallest on a grid whose straight share reaches the profile's,
the off-axis share of the clutter then the smallest on a grid whose off-axis share reaches the profile's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navscope.calibrate.stats import LogStatistics, _scene
from navscope.dataset import Scans
from navscope.sim.profile import Profile
from navscope.sim.world import World

__all__ = ["SceneFit", "scene_shares", "scene_options"]

CLUTTER_GRID = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
OFF_AXIS_GRID = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


@dataclass(frozen=True)
class SceneFit:
    clutter: float  #: things per metre of route
    off_axis: float  #: their share at a random yaw
    straight_share: float  #: of the generated world with them (2D scans)
    off_axis_share: float
    target_straight: float | None
    target_off_axis: float | None


def _segments(world: World) -> np.ndarray:
    segs: list[tuple[float, float, float, float]] = []
    for line in world.walls:
        for a, b in zip(line[:-1], line[1:]):
            segs.append((a[0], a[1], b[0], b[1]))
    for ob in world.obstacles:
        if ob.box is not None:
            bx = ob.box
            c, s = math.cos(bx.yaw), math.sin(bx.yaw)
            hx, hy = bx.size[0] / 2, bx.size[1] / 2
            pts = [
                (bx.center[0] + c * x - s * y, bx.center[1] + s * x + c * y)
                for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
            ]
            for i in range(4):
                a, b = pts[i], pts[(i + 1) % 4]
                segs.append((a[0], a[1], b[0], b[1]))
        elif ob.cylinder is not None:
            cy = ob.cylinder
            n = 16
            for i in range(n):
                t0, t1 = 2 * math.pi * i / n, 2 * math.pi * (i + 1) / n
                segs.append(
                    (
                        cy.center[0] + cy.radius * math.cos(t0),
                        cy.center[1] + cy.radius * math.sin(t0),
                        cy.center[0] + cy.radius * math.cos(t1),
                        cy.center[1] + cy.radius * math.sin(t1),
                    )
                )
    return np.asarray(segs, dtype=float).reshape(-1, 4)


def _route_poses(world: World, step: float = 1.0) -> np.ndarray:
    pts = [tuple(world.route.start[:2])] + [tuple(p) for p in world.route.waypoints]
    out = []
    for a, b in zip(pts[:-1], pts[1:]):
        L = math.dist(a, b)
        if L < 1e-6:
            continue
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        for t in np.arange(0.0, L, step):
            out.append((a[0] + (b[0] - a[0]) * t / L, a[1] + (b[1] - a[1]) * t / L, yaw))
    return np.asarray(out, dtype=float).reshape(-1, 3)


def cast_scans(world: World, beams: int = 181, fov: float = math.pi, range_max: float = 20.0) -> Scans:
    """Noise-free 2D scans from points 1 m apart along the route, looking along it."""
    segs = _segments(world)
    poses = _route_poses(world)
    ang = -fov / 2 + fov / (beams - 1) * np.arange(beams)
    ranges = np.full((poses.shape[0], beams), range_max)
    p, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    for k, (x, y, yaw) in enumerate(poses):
        d = np.column_stack([np.cos(ang + yaw), np.sin(ang + yaw)])  # (B, 2)
        w = p - np.array([x, y])  # (S, 2)
        den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
            u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0.05) & (u >= 0) & (u <= 1)
        r = np.where(hit, t, np.inf).min(axis=1)
        ranges[k] = np.where(np.isfinite(r) & (r < range_max), r, range_max)
    return Scans(np.arange(poses.shape[0], dtype=float), ranges, -fov / 2, fov / (beams - 1), 0.05, range_max)


def scene_shares(world: World, beams: int = 181, fov: float = math.pi) -> tuple[float, float]:
    """(straight share, off-axis share) of the world's 2D scans, by the calibration's own estimator."""
    out = LogStatistics(source="scene", truth_kind="-")
    _scene(out, cast_scans(world, beams, fov))
    fit = out.fit.get("scene", {})
    return float(fit.get("straight_share", math.nan)), float(fit.get("off_axis_share", math.nan))


def scene_options(profile: Profile, seed: int, kind: str, benign: bool = False, max_duration: float = 90.0) -> SceneFit:
    """The clutter and off-axis share for ``world generate --profile`` (see the module's docstring)."""
    from navscope.sim.generate import generate_world

    target_s = profile.scene.straight_share.value
    target_o = profile.scene.off_axis_share.value
    beams = int(profile.laser.beams.get(181))
    fov = math.radians(profile.laser.fov_deg.get(180.0))

    def shares(clutter: float, off: float) -> tuple[float, float]:
        g = generate_world(seed, kind, benign=benign, max_duration=max_duration, clutter=clutter, off_axis=off)
        return scene_shares(g.world, beams, fov)

    clutter = 0.0
    s, o = shares(0.0, 0.5)
    if target_s is not None:
        for c in CLUTTER_GRID:
            s, o = shares(c, 0.5)
            clutter = c
            if s <= target_s:
                break
    off = 0.5
    if target_o is not None and clutter > 0:
        for a in OFF_AXIS_GRID:
            s, o = shares(clutter, a)
            off = a
            if o >= target_o:
                break
    return SceneFit(clutter, off, s, o, target_s, target_o)
