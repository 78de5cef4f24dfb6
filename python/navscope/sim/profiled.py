"""What a profile (:mod:`navscope.sim.profile`, fitted from a real log) changes in a simulation.

The profile's estimates become the laser's geometry, rate and errors (:class:`navscope.sim.sensors.LaserErrors`),
the odometry's systematic and random errors, stalls and time offset, and the operator's speed, turn rate,
acceleration and pauses. A parameter the profile leaves ``null`` keeps the simulator's default; a world's own
quirks (an interlace, stalls, a latency it sets) win over the profile's.

The mapping from a measured statistic to a model parameter (docs/algorithms.md 10.3):

* heading error per radian turned ``e_t`` -> configured track = effective track / (1 + e_t);
* heading drift per metre ``d`` -> wheel diameter ratio ``E_d = (1 + d b / 2) / (1 - d b / 2)`` (b: the
  configured track), the inverse of the drift ``2 (E_d - 1) / (E_d + 1) / b`` of docs/algorithms.md 6.5;
* distance scale ``s`` -> the odometry's wheel radius is ``(1 + s)`` times the true one;
* mixed pixels: the share ``m`` of edge beams the estimator sees moving is ``p / (2 - p)`` for a per-edge
  mixing probability ``p`` (one of an edge's two triplets keeps still sides), so ``p = 2 m / (1 + m)``;
* outliers: the estimator's share beyond 5 cm is twice the per-reading probability (either reading);
* stalls per km ``k`` at the operator's speed ``v``: one every ``1000 / (k v)`` s;
* the in-scan sweep time: each scan cast in parts, one per 4 ms physics step of the sweep, each from where
  the laser then is (`LaserModel.sweep_time`), its beams' spacing in time in ``Scans.time_increment``;
* the refined settings (``Profile.simulator``) replace the measured turn error, drift and distance scale,
  and scale the speed, where the calibration found that the physics adds to them;
* speed: each leg of the route at a speed drawn log-normal with the log's median and p90 (capped at 0.7 m/s);
* no returns ``n`` beyond the dropouts ``d``: that share ``n - d`` of the world's surfaces (geoms, drawn per
  seed) return nothing, as glass and black surfaces do, in blocks;
* turn rate p95 ``w``: in-place turns at ``w``, and while driving a weave of RMS ``0.7 w / 1.96`` (a sum of
  three sinusoids of periods 3.1, 4.7 and 7.3 s with random phases: near Gaussian);
* stop share ``f``: a pause of ``f / (1 - f)`` times the drive's expected duration, spread over the waypoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from navscope.sim import sensors as sn
from navscope.sim.model import LaserModel, RobotModel
from navscope.sim.profile import Profile
from navscope.sim.world import World

__all__ = ["ProfileEffects", "apply_profile"]

CONTROL_RATE = 50.0


@dataclass(frozen=True)
class ProfileEffects:
    """The settings a profile gives one trial (see the module's docstring)."""

    laser: LaserModel
    errors: sn.LaserErrors
    encoders: sn.EncoderModel
    world: World
    speed: float | None
    follower: dict[str, float]
    summary: dict[str, Any]


def _clamp(v: float, lo: float, hi: float) -> float:
    return max(lo, min(hi, v))


def _laser(profile: Profile, laser: LaserModel) -> tuple[LaserModel, sn.LaserErrors]:
    lp = profile.laser
    laser2 = replace(
        laser,
        beams=max(3, int(round(lp.beams.get(laser.beams)))),
        fov=_clamp(math.radians(lp.fov_deg.get(math.degrees(laser.fov))), 0.1, 2 * math.pi),
        range_min=max(0.0, lp.range_min_m.get(laser.range_min)),
        range_max=_clamp(lp.range_max_m.get(laser.range_max), 1.0, 200.0),
        range_limit=None if lp.range_limit_m.value is None else _clamp(lp.range_limit_m.value, 1.0, 200.0),
        noise=_clamp(lp.noise_core_m.get(laser.noise), 0.0, 0.2),
        quantization=_clamp(lp.quantization_m.get(laser.quantization), 0.0, 0.1),
        rate=_clamp(lp.rate_hz.get(laser.rate), 0.5, CONTROL_RATE),
    )
    # a sweeping scanner (a Hokuyo URG: 66 ms from the first beam to the last), within one scan period
    laser2 = replace(laser2, sweep_time=_clamp(lp.sweep_time_s.get(0.0), 0.0, 0.9 / laser2.rate))
    mixed = lp.mixed_pixel_share.get(0.0)
    # surfaces that return nothing (glass, black, too far): what the log's no returns leave after its dropouts
    dark = max(0.0, lp.no_return_share.get(0.0) - lp.dropout_share_overall.get(0.0))
    errors = sn.LaserErrors(
        tail_sigma=_clamp(lp.noise_tail_m.get(0.0), 0.0, 0.5),
        tail_share=_clamp(lp.noise_tail_share.get(0.0), 0.0, 1.0),
        outlier_share=_clamp(lp.outlier_share.get(0.0), 0.0, 0.5),
        mixed_pixel_share=_clamp(2.0 * mixed / (1.0 + mixed), 0.0, 1.0),
        dark_share=_clamp(dark, 0.0, 0.5),
        dropout_incidence_bands_deg=tuple(lp.dropout_incidence_bands_deg),
        dropout_range_bands_m=tuple(lp.dropout_range_bands_m),
        dropout_share=tuple(tuple(row) for row in lp.dropout_share),
    )
    return laser2, errors


def _encoders(profile: Profile, enc: sn.EncoderModel, robot: RobotModel) -> sn.EncoderModel:
    """This one robot's systematic errors (no per-seed draw around them) and its random noise."""
    od, sim = profile.odometry, profile.simulator
    turn_error = sim.turn_error if sim.turn_error is not None else od.turn_error.value
    drift = sim.drift_rad_per_m if sim.drift_rad_per_m is not None else od.drift_rad_per_m.value
    scale = sim.distance_scale if sim.distance_scale is not None else od.distance_scale.get(0.0)
    enc2 = replace(enc)
    if turn_error is not None:
        enc2 = replace(enc2, track_error=_clamp(1.0 / (1.0 + turn_error) - 1.0, -0.4, 0.4), track_error_spread=0.0)
    track_cfg = robot.effective_track * (1.0 + enc2.track_error)
    if drift is not None:
        x = drift * track_cfg / 2.0
        enc2 = replace(enc2, diameter_ratio=_clamp((1.0 + x) / (1.0 - x), 0.8, 1.25), diameter_ratio_spread=0.0)
    return replace(
        enc2,
        distance_scale=_clamp(scale, -0.3, 0.3),
        heading_noise=max(0.0, od.heading_noise_rad.get(0.0)),
        distance_noise=max(0.0, od.distance_noise_m.get(0.0)),
        noise_span=od.span_s,
    )


def _operator(profile: Profile, world: World, route_length: float) -> tuple[float | None, dict[str, float]]:
    """The commanded speed and the route follower's settings."""
    op = profile.operator
    speed = None
    follower: dict[str, float] = {}
    p50, p90 = op.speed_p50_mps.value, op.speed_p90_mps.value
    if p50 is not None:
        speed = _clamp(p50 * profile.simulator.speed_scale, 0.05, 0.7)
        if p90 is not None and p90 > p50:
            # the operator drives each leg at its own speed, log-normal with the log's median and p90
            follower["speed_log_sigma"] = _clamp(math.log(p90 / p50) / 1.2816, 0.0, 1.5)
    if op.turn_rate_p95_rad_s.value is not None:
        follower["turn_rate"] = _clamp(op.turn_rate_p95_rad_s.value, 0.1, 1.5)
        follower["max_yaw_rate"] = max(1.0, follower["turn_rate"])
        # steering while driving: a near-Gaussian rate whose p95 (1.96 RMS) is 0.7 of the log's p95 turn rate
        # (the in-place turns and the route's own turns make up the rest)
        follower["weave_rate"] = 0.7 * follower["turn_rate"] / 1.96
    if op.in_place_turn_rate_rad_s.value is not None and (op.turn_rate_p95_rad_s.value or 0) > 0:
        # an operator who turns in place at the corners (the log shows such turns): the follower does too,
        # from 20 deg off its heading on instead of 55
        follower["turn_enter"] = math.radians(20.0)
    if op.accel_p95_mps2.value is not None:
        follower["accel"] = _clamp(op.accel_p95_mps2.value, 0.1, 2.0)
    stop = op.stop_share.value
    if stop is not None and 0 < stop < 0.9:
        v = speed if speed is not None else world.route.speed
        drive_s = route_length / max(v, 0.05) * 1.3  # slower in the turns
        follower["pause_s"] = _clamp(stop / (1.0 - stop) * drive_s / max(1, len(world.route.waypoints)), 0.0, 60.0)
    return speed, follower


def _quirks(profile: Profile, world: World, speed: float | None) -> World:
    """The world with the profile's interlace, odometry offset and stalls where it sets none of its own."""
    lp, od = profile.laser, profile.odometry
    q = world.quirks
    lq, oq = q.laser, q.odometry
    inter = lp.interlace_s.get(0.0)
    if lq.interlace == 0.0 and inter > 0:
        lq = lq.model_copy(update={"interlace": _clamp(inter, 0.0, 0.05)})
    if oq.latency == 0.0 and od.time_offset_s.value is not None:
        oq = oq.model_copy(update={"latency": _clamp(od.time_offset_s.value, -1.0, 1.0)})
    per_km, length = od.stalls_per_km.value, od.stall_length_s.value
    if not oq.stall_at and oq.stall_every is None and per_km and length and per_km > 0:
        v = speed if speed is not None else world.route.speed
        every = 1000.0 / (per_km * max(0.5 * v, 0.05))  # the mean speed is about half the commanded one
        oq = oq.model_copy(
            update={
                "stall_every": _clamp(every, 0.1, 1e5),
                "stall_samples": int(_clamp(round(length * CONTROL_RATE), 1, 500)),
            }
        )
    return world.model_copy(update={"quirks": q.model_copy(update={"laser": lq, "odometry": oq})})


def apply_profile(
    profile: Profile, world: World, laser: LaserModel, enc: sn.EncoderModel, robot: RobotModel, route_length: float
) -> ProfileEffects:
    laser2, errors = _laser(profile, laser)
    enc2 = _encoders(profile, enc, robot)
    speed, follower = _operator(profile, world, route_length)
    world2 = _quirks(profile, world, speed)
    summary = {
        "profile": profile.name,
        "source": profile.source,
        "laser_errors": errors.to_dict(),
        "speed": speed,
        "follower": follower,
        "interlace": world2.quirks.laser.interlace,
        "latency": world2.quirks.odometry.latency,
        "stall_every": world2.quirks.odometry.stall_every,
    }
    return ProfileEffects(laser2, errors, enc2, world2, speed, follower, summary)
