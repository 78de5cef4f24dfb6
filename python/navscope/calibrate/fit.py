"""``navscope calibrate``: a profile (:mod:`navscope.sim.profile`) fitted from one log.

The statistics of :mod:`navscope.calibrate.stats` are measured on the whole log and on each of its halves;
the estimate is the whole log's, the spread half the difference between the halves'.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from navscope.calibrate.scene import scene_options
from navscope.calibrate.stats import LogStatistics, measure
from navscope.calibrate.truth import Truth, truth_of
from navscope.dataset import Dataset, PoseStream
from navscope.icp.interlace import estimate_interlace
from navscope.io import load
from navscope.sim.profile import (
    Estimate,
    LaserProfile,
    OdometryProfile,
    OperatorProfile,
    Profile,
    SceneProfile,
)

__all__ = ["Calibration", "calibrate", "refine_simulator", "split_halves", "load_log"]


class Calibration:
    """The fitted profile and the statistics it came from (the whole log, its two halves)."""

    def __init__(self, profile: Profile, whole: LogStatistics, halves: tuple[LogStatistics, LogStatistics]):
        self.profile = profile
        self.whole = whole
        self.halves = halves


def load_log(log: str | Path | Dataset, lenient: bool = False, topics: Any = None) -> tuple[Dataset, str]:
    if isinstance(log, Dataset):
        return log, str(log.meta.get("source", "dataset"))

    return load(log, lenient=lenient, topics=topics), str(log)


def _stream_part(s: PoseStream | None, t0: float, t1: float) -> PoseStream | None:
    if s is None:
        return None
    t = np.asarray(s.t, dtype=float)
    sel = (t >= t0) & (t <= t1)
    if sel.sum() < 2:
        return None
    return PoseStream(
        t[sel],
        np.asarray(s.poses)[sel],
        frame_id=s.frame_id,
        extra={k: np.asarray(v)[sel] for k, v in (s.extra or {}).items()},
    )


def split_halves(dataset: Dataset, truth: Truth) -> list[tuple[Dataset, Truth]]:
    """The log's first and second halves (by scan), each with its part of the odometry and of the truth."""
    scans = dataset.scans
    assert scans is not None
    n = len(scans)
    mid = n // 2
    out = []
    for a, b in ((0, mid), (mid, n)):
        sc = replace(
            scans,
            t=scans.t[a:b].copy(),
            ranges=scans.ranges[a:b].copy(),
            intensities=None if scans.intensities is None else scans.intensities[a:b].copy(),
        )
        t = sc.t
        lo, hi = float(np.min(t)), float(np.max(t))
        odom = dataset.odom
        if odom is not None and np.asarray(odom.t).shape == scans.t.shape and np.allclose(odom.t, scans.t, atol=1e-6):
            # one odometry sample per scan (a CARMEN log): the same slice, so file order is kept
            odom = PoseStream(odom.t[a:b].copy(), np.asarray(odom.poses)[a:b].copy(), frame_id=odom.frame_id)
        else:
            odom = _stream_part(odom, lo - 1.0, hi + 1.0)
        part = Dataset(
            scans=sc, odom=odom, ground_truth=_stream_part(dataset.ground_truth, lo - 1.0, hi + 1.0), meta=dataset.meta
        )
        tr = Truth(truth.rel[a : b - 1].copy(), truth.ok[a : b - 1].copy(), truth.kind, truth.source)
        out.append((part, tr))
    return out


def _est(whole: float | None, halves: tuple[float | None, float | None], note: str = "") -> Estimate:
    def ok(v: Any) -> bool:
        return v is not None and isinstance(v, (int, float)) and math.isfinite(float(v))

    if whole is None or not ok(whole):
        return Estimate(value=None, spread=None, note=note or "not measurable on this log")
    a, b = halves
    spread = abs(a - b) / 2.0 if a is not None and b is not None and ok(a) and ok(b) else None
    return Estimate(value=_round(whole), spread=None if spread is None else _round(spread), note=note)


def _round(v: float) -> float:
    """Six significant digits: what a profile file needs, and what a reader can read."""
    return float(f"{float(v):.6g}")


def _f(st: LogStatistics, section: str, key: str) -> float | None:
    v = st.fit.get(section, {}).get(key)
    return None if v is None else float(v)


def calibrate(
    log: str | Path | Dataset,
    reference: str | Path | None = None,
    name: str | None = None,
    lenient: bool = False,
    refine: bool = True,
    topics: Any = None,
) -> Calibration:
    """Fit a profile from ``log`` (a dataset or a file ``navscope.io.load`` reads). ``reference``: the run folder
    (or its reference/) built on this log; without it the log's ground truth, else vo-plicp-at stands in.
    ``refine``: then find the simulator settings that reproduce the odometry's systematic errors and the
    operator's speed (:func:`refine_simulator`). ``lenient``, ``topics``: as ``navscope.io.load`` takes them."""

    dataset, source = load_log(log, lenient, topics)
    truth = truth_of(dataset, reference)
    whole = measure(dataset, truth, source)
    h = tuple(measure(d, t, f"{source} (half {i + 1})") for i, (d, t) in enumerate(split_halves(dataset, truth)))
    halves: tuple[LogStatistics, LogStatistics] = (h[0], h[1])

    # why a whole section is missing, from the statistic that stands for it
    section_note = {
        "odometry": _note(whole, "odometry.distance_scale"),
        "noise": _note(whole, "laser.noise.sigma_mm"),
    }

    def est(section: str, key: str, scale: float = 1.0, note: str = "") -> Estimate:
        w = _f(whole, section, key)
        if w is None and not note:
            note = section_note["odometry"] if section == "odometry" else ""
            if key.startswith("noise_") or key in ("outlier_share", "mixed_pixel_share"):
                note = section_note["noise"]
        a, b = _f(halves[0], section, key), _f(halves[1], section, key)
        return _est(
            None if w is None else w * scale, (None if a is None else a * scale, None if b is None else b * scale), note
        )

    lz = whole.fit.get("laser", {})
    inter = estimate_interlace(dataset)
    interlace = Estimate(
        value=float(inter["offset_s"]) if inter.get("interlaced") else 0.0,
        spread=float(inter["offset_std_s"]) if inter.get("offset_std_s") is not None else None,
        note=str(inter.get("note") or ("two interleaved sweeps" if inter.get("interlaced") else "one sweep")),
    )
    table = lz.get("dropout_table", {})
    laser = LaserProfile(
        beams=Estimate(value=float(lz["beams"]), spread=0.0),
        fov_deg=Estimate(value=float(lz["fov_deg"]), spread=0.0),
        range_min_m=Estimate(value=float(lz["range_min_m"]), spread=0.0),
        range_max_m=Estimate(value=float(lz["range_max_m"]), spread=0.0),
        range_limit_m=est("laser", "max_range_seen_m"),
        rate_hz=est("laser", "rate_hz"),
        stamp_jitter_s=est("laser", "stamp_jitter_s"),
        interlace_s=interlace,
        sweep_time_s=est("laser", "sweep_time_s"),
        quantization_m=est("laser", "quantization_m"),
        noise_core_m=est("laser", "noise_core_m", note=_note(whole, "laser.noise.sigma_mm")),
        noise_tail_m=est("laser", "noise_tail_m"),
        noise_tail_share=est("laser", "noise_tail_share"),
        outlier_share=est("laser", "outlier_share"),
        mixed_pixel_share=est("laser", "mixed_pixel_share", note=_note(whole, "laser.mixed_pixel_share")),
        no_return_share=est("laser", "no_return_share"),
        dropout_share_overall=est("laser", "dropout_share_overall"),
        dropout_incidence_bands_deg=[float(v) for v in table.get("incidence_bands_deg", [])],
        dropout_range_bands_m=list(table.get("range_bands_m", [])),
        dropout_share=_pooled(table),
    )
    odo = OdometryProfile(
        rate_hz=est("odometry", "rate_hz"),
        distance_scale=est("odometry", "distance_scale"),
        drift_rad_per_m=est("odometry", "drift_rad_per_m"),
        turn_error=est("odometry", "turn_error"),
        heading_noise_rad=est("odometry", "heading_noise_rad"),
        distance_noise_m=est("odometry", "distance_noise_m"),
        span_s=float(whole.fit.get("odometry", {}).get("span_s", 0.2) or 0.2),
        stalls_per_km=est("odometry", "stalls_per_km"),
        stall_length_s=est("odometry", "stall_length_s"),
        time_offset_s=est("odometry", "time_offset_s", note=_note(whole, "odometry.time_offset_s")),
    )
    op = OperatorProfile(
        speed_p50_mps=est("operator", "speed_p50_mps"),
        speed_p90_mps=est("operator", "speed_p90_mps"),
        turn_rate_p95_rad_s=est("operator", "turn_rate_p95_rad_s"),
        in_place_turn_rate_rad_s=est("operator", "in_place_turn_rate_rad_s"),
        accel_p95_mps2=est("operator", "accel_p95_mps2"),
        stop_share=est("operator", "stop_share"),
    )
    scene = SceneProfile(straight_share=est("scene", "straight_share"), off_axis_share=est("scene", "off_axis_share"))
    profile = Profile(
        name=name or Path(source).stem,
        source=source,
        truth=truth.kind,
        laser=laser,
        odometry=odo,
        operator=op,
        scene=scene,
    )
    if refine:
        profile = refine_simulator(profile)
    return Calibration(profile, whole, halves)


#: the figures the refinement matches: (statistic, fit key, simulator setting)
REFINED = (
    ("odometry", "turn_error", "turn_error"),
    ("odometry", "drift_rad_per_m", "drift_rad_per_m"),
    ("odometry", "distance_scale", "distance_scale"),
)


def refine_simulator(profile: Profile, iterations: int = 3, seed: int = 1, duration: float = 300.0) -> Profile:
    """The simulator settings (``Profile.simulator``) that make a simulated drive show the profile's turn error,
    drift per metre, distance scale and median speed: simulate a benign generated office with the profile
    (its scene's clutter too), measure, correct each setting by the difference (the speed by the ratio), and
    again. A figure the profile lacks is left alone."""
    from navscope.sim import simulate
    from navscope.sim.generate import generate_world

    fit = scene_options(profile, seed, "office", benign=True, max_duration=duration)
    world = generate_world(
        seed, "office", benign=True, max_duration=duration, clutter=fit.clutter, off_axis=fit.off_axis
    )
    target = {key: getattr(profile.odometry, key).value for _, key, _ in REFINED}
    speed_target = profile.operator.speed_p50_mps.value
    settings: dict[str, Any] = {key: target[key] for key in target}
    speed_scale = 1.0
    residual: dict[str, float] = {}
    for _ in range(iterations):
        trial = profile.model_copy(
            update={
                "simulator": profile.simulator.model_copy(update={**settings, "speed_scale": speed_scale}),
            }
        )
        ds = simulate(world.world, seed=seed, duration=duration, profile=trial)
        st = measure(ds, truth_of(ds), "refinement drive")
        got = st.fit.get("odometry", {})
        residual = {}
        for _, key, setting in REFINED:
            t, g = target[key], got.get(key)
            if t is None or g is None or not math.isfinite(g):
                continue
            residual[key] = float(g - t)
            settings[setting] = float(settings[setting]) - (g - t)
        g_speed = st.fit.get("operator", {}).get("speed_p50_mps")
        if speed_target and g_speed and math.isfinite(g_speed) and g_speed > 0:
            residual["speed_p50_mps"] = float(g_speed - speed_target)
            speed_scale = min(4.0, max(0.25, speed_scale * speed_target / g_speed))
    sim = profile.simulator.model_copy(
        update={
            **{k: (None if v is None else _round(v)) for k, v in settings.items()},
            "speed_scale": _round(speed_scale),
            "refined_on": f"{world.world.name}, seed {seed}, {duration:g} s, {iterations} iterations",
            "residual": {k: _round(v) for k, v in residual.items()},
        }
    )
    return profile.model_copy(update={"simulator": sim})


def _note(st: LogStatistics, name: str) -> str:
    s = st.stats.get(name)
    return s.note if s is not None else ""


def _pooled(table: dict[str, Any], min_count: int = 500) -> list[list[float | None]]:
    """The dropout table with thin cells (fewer than ``min_count`` candidates) taken from their incidence
    band's pooled share, so that the simulator never draws from a handful of beams."""
    share = table.get("share") or []
    count = table.get("count") or []
    by_inc = table.get("by_incidence") or []
    out: list[list[float | None]] = []
    for i, row in enumerate(share):
        pooled = by_inc[i] if i < len(by_inc) and by_inc[i] is not None and math.isfinite(by_inc[i]) else None
        out.append([v if (v is not None and count[i][j] >= min_count) else pooled for j, v in enumerate(row)])
    return out
