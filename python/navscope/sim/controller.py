"""The route follower: a stand-in for a teleoperator driving the waypoints.

Pure pursuit along the polyline start -> waypoints with a look-ahead point, turning in place when the target is
far off the heading, smooth (rate-limited) commands. The operator sees the true pose (as a teleoperator sees the
robot) and notices when it stops making progress: a waypoint behind a wall makes the robot push against it
for ``push_time`` seconds, then it backs off and the route goes on.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

__all__ = ["RouteFollower"]

DRIVE, TURN, BACKOFF, DONE = "drive", "turn", "backoff", "done"


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class WaypointLog:
    index: int
    x: float
    y: float
    reached: bool = False
    t_reached: float | None = None
    min_distance: float = math.inf
    gave_up: bool = False
    t_gave_up: float | None = None


@dataclass
class RouteFollower:
    start: tuple[float, float, float]
    waypoints: list[tuple[float, float]]
    speed: float
    tolerance: float = 0.3
    push_time: float = 4.0
    lookahead: float = 0.6
    turn_rate: float = 0.8  # rad/s when turning in place
    max_yaw_rate: float = 1.0
    accel: float = 0.6  # m/s^2
    yaw_accel: float = 2.0  # rad/s^2
    turn_enter: float = math.radians(55)
    turn_exit: float = math.radians(12)
    backoff_time: float = 1.5
    backoff_speed: float = 0.2
    pause_s: float = 0.0  # the operator stops this long at each waypoint reached (a profile's stop share)
    speed_log_sigma: float = 0.0  # each leg at speed * exp(N(0, sigma)), capped at 0.7 m/s (a profile's operator)
    weave_rate: float = 0.0  # rad/s: an operator who steers as he drives (a profile's turn rate), RMS
    weave_periods: tuple[float, ...] = (3.1, 4.7, 7.3)  # s: incommensurate, so that the sum is bell-shaped
    seed: int = 0
    mode: str = DRIVE
    index: int = 0
    log: list[WaypointLog] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.log = [WaypointLog(i, float(x), float(y)) for i, (x, y) in enumerate(self.waypoints)]
        self._v = 0.0
        self._w = 0.0
        self._best = math.inf  # best distance to the current waypoint
        self._t_best = 0.0
        self._t_mode = 0.0
        self._t_wp = 0.0
        self._pause_until = -math.inf
        self._pause_pending = False
        self._rng = random.Random(self.seed)
        self._weave_phase = [self._rng.uniform(0.0, 2.0 * math.pi) for _ in self.weave_periods]
        self._leg_speed = self._draw_speed()

    def _draw_speed(self) -> float:
        if self.speed_log_sigma <= 0:
            return self.speed
        return max(0.05, min(0.7, self.speed * math.exp(self._rng.gauss(0.0, self.speed_log_sigma))))

    @property
    def done(self) -> bool:
        return self.mode == DONE

    def _segment_start(self) -> tuple[float, float]:
        if self.index == 0:
            return (self.start[0], self.start[1])
        return self.waypoints[self.index - 1]

    def _advance(self, t: float) -> None:
        self.index += 1
        self._leg_speed = self._draw_speed()
        self._best = math.inf
        self._t_best = t
        self._t_wp = t
        if self.index >= len(self.waypoints):
            self.mode = DONE
            self._t_mode = t

    def command(self, t: float, x: float, y: float, yaw: float, dt: float) -> tuple[float, float]:
        """Forward speed (m/s) and yaw rate (rad/s) to command at time ``t`` for the true pose."""
        v_cmd, w_cmd = self._target(t, x, y, yaw)
        dv = self.accel * dt
        dw = self.yaw_accel * dt
        self._v += max(-dv, min(dv, v_cmd - self._v))
        self._w += max(-dw, min(dw, w_cmd - self._w))
        return self._v, self._w

    def _target(self, t: float, x: float, y: float, yaw: float) -> tuple[float, float]:
        if self.mode == DONE:
            return 0.0, 0.0
        if self._pause_pending:
            # the operator stops, then waits pause_s from the moment the robot stands still
            self._t_best = t  # a pause is not a lack of progress
            if abs(self._v) < 0.01 and abs(self._w) < 0.01:
                self._pause_pending = False
                self._pause_until = t + self.pause_s
            return 0.0, 0.0
        if t < self._pause_until:
            self._t_best = t
            return 0.0, 0.0
        if self.mode == BACKOFF:
            if t - self._t_mode < self.backoff_time:
                return -self.backoff_speed, 0.0
            self.mode = DRIVE
            self._t_mode = t
            self._advance(t)
            if self.mode == DONE:
                return 0.0, 0.0
        gx, gy = self.waypoints[self.index]
        dist = math.hypot(gx - x, gy - y)
        wl = self.log[self.index]
        wl.min_distance = min(wl.min_distance, dist)
        if dist < self.tolerance:
            wl.reached = True
            wl.t_reached = t
            self._advance(t)
            if self.pause_s > 0 and self.mode != DONE:
                self._pause_pending = True
                return 0.0, 0.0
            if self.mode == DONE:
                return 0.0, 0.0
            gx, gy = self.waypoints[self.index]
            dist = math.hypot(gx - x, gy - y)
        # progress watch: no closer by 5 cm within push_time while driving -> blocked, give up
        if dist < self._best - 0.05:
            self._best = dist
            self._t_best = t
        elif self.mode == DRIVE and t - self._t_best > self.push_time:
            wl = self.log[self.index]
            wl.gave_up = True
            wl.t_gave_up = t
            self.mode = BACKOFF
            self._t_mode = t
            return -self.backoff_speed, 0.0
        # look-ahead point on the segment towards the waypoint
        sx, sy = self._segment_start()
        ex, ey = gx - sx, gy - sy
        L2 = ex * ex + ey * ey
        if L2 > 1e-9:
            s = max(0.0, min(1.0, ((x - sx) * ex + (y - sy) * ey) / L2))
            L = math.sqrt(L2)
            s2 = min(1.0, s + self.lookahead / L)
            px, py = sx + s2 * ex, sy + s2 * ey
        else:
            px, py = gx, gy
        if dist < self.lookahead:
            px, py = gx, gy
        alpha = _wrap(math.atan2(py - y, px - x) - yaw)
        if self.mode == TURN:
            if abs(alpha) < self.turn_exit:
                self.mode = DRIVE
                self._t_mode = t
                self._t_best = t  # turning is not a lack of progress
            else:
                self._t_best = t
                return 0.0, math.copysign(self.turn_rate, alpha) * min(1.0, abs(alpha) / 0.3 + 0.3)
        if abs(alpha) > self.turn_enter:
            self.mode = TURN
            self._t_mode = t
            self._t_best = t
            return 0.0, math.copysign(self.turn_rate, alpha)
        v = self._leg_speed * max(0.35, math.cos(alpha))
        if self.index == len(self.waypoints) - 1:
            v = min(v, max(0.1, 0.8 * dist))
        Ld = max(0.2, math.hypot(px - x, py - y))
        w = 2.0 * v * math.sin(alpha) / Ld
        if self.weave_rate > 0:
            # a sum of sinusoids of incommensurate periods and random phases, of RMS weave_rate: near Gaussian,
            # as a hand on a joystick is, rather than a sinusoid's arcsine spread of rates
            amp = self.weave_rate * math.sqrt(2.0 / len(self.weave_periods))
            w += amp * sum(
                math.sin(2.0 * math.pi * t / period + phase)
                for period, phase in zip(self.weave_periods, self._weave_phase)
            )
        w = max(-self.max_yaw_rate, min(self.max_yaw_rate, w))
        return v, w

    def summary(self) -> list[dict]:
        return [
            {
                "index": w.index,
                "waypoint": [w.x, w.y],
                "reached": w.reached,
                "t_reached": w.t_reached,
                "min_distance": None if math.isinf(w.min_distance) else round(w.min_distance, 4),
                "gave_up": w.gave_up,
                "t_gave_up": w.t_gave_up,
            }
            for w in self.log
        ]
