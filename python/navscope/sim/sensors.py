"""Sensor models applied to what the physics produced: laser noise and faults, wheel encoders and the robot's
encoder odometry, IMU noise and bias, and the USARSim INS (docs/algorithms.md 6.4-6.7).

The physics loop records the exact quantities (ray distances, wheel angles, true poses, MuJoCo's gyro and
accelerometer); the models here corrupt them, vectorised, each from its own random stream, so that a change
of one sensor's parameter leaves the others (and the motion) untouched.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from navscope.trajectory import wrap_angle

__all__ = [
    "EncoderModel",
    "ImuModel",
    "InsModel",
    "LaserErrors",
    "laser_ranges",
    "odometry_noise",
    "apply_laser_faults",
    "encoders",
    "encoder_odometry",
    "side_radii",
    "imu",
    "ins",
    "odometry_quirks",
    "stall_starts",
]


@dataclass
class EncoderModel:
    """USARSim ``Encoder.uc``: ticks = floor((1 + e) * spin / resolution), e ~ U(-scale_error, scale_error)
    drawn once per run and wheel; and the Borenstein-type systematic errors of the robot's own odometry
    (docs/algorithms.md 6.5), drawn once per robot (seed) around fixed nominal values:

    * ``E_b`` (``track_error``): the track width the odometry is configured with differs from the
      physics-effective one, ``b_config = (1 + track_error) * b_effective``. Every skid-steer robot has it:
      its effective track width depends on the floor and the load, so a figure calibrated once (or the
      manufacturer's) is a few percent off. Nominal -4 % (configured narrower: turns are over-counted by about
      4 %, so the heading error grows with the amount turned), per robot N(-0.04, 0.01). (The physics'
      own effective track varies by about +-1.5 % with the turning speed, see ``RobotModel.effective_track``.)
    * ``E_d`` (``diameter_ratio``): the ratio of the right to the left wheel diameter the odometry does not
      know of (worn or unequally inflated tyres), Borenstein's E_d = D_R / D_L with the mean diameter kept;
      it makes a straight drive look like a slight curve, 2 (E_d - 1) / (E_d + 1) / b rad per metre. Nominal
      1.004, per robot N(1.004, 0.001) (UMBmark figures of uncalibrated robots are 1.001-1.005). The per-run
      tick scale errors (``scale_error``, per wheel) add a random side ratio of about +-0.2 % on top.

    The physics (MuJoCo) keeps equal wheels and its own contact mechanics; only the odometry's kinematic
    model is wrong, as on a real robot. ``systematic_spread = 0`` uses the nominal values exactly.
    """

    resolution: float = math.radians(1.0)  # rad per tick
    scale_error: float = 0.005
    rate: float = 50.0
    track_error: float = -0.04  # nominal E_b - 1
    track_error_spread: float = 0.01  # sigma of the per-robot draw
    diameter_ratio: float = 1.004  # nominal E_d = D_R / D_L
    diameter_ratio_spread: float = 0.001  # sigma of the per-robot draw
    systematic_spread: float = 1.0  # scale of both spreads (0: the nominal values exactly)
    distance_scale: float = 0.0  # the odometry's wheel radius is (1 + distance_scale) times the true one
    heading_noise: float = 0.0  # random heading error per span of noise_span s (rad)
    distance_noise: float = 0.0  # random distance error per span of noise_span s (m)
    noise_span: float = 0.2

    def draw_systematic(self, rng: np.random.Generator) -> tuple[float, float]:
        """This robot's (track_error, diameter_ratio), drawn around the nominal values."""
        z = rng.normal(0.0, 1.0, size=2) * self.systematic_spread
        e_b = self.track_error + self.track_error_spread * float(z[0])
        e_d = self.diameter_ratio + self.diameter_ratio_spread * float(z[1])
        return float(max(e_b, -0.5)), float(max(e_d, 0.5))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["model"] = (
            "ticks = floor((1 + e_wheel) * angle / resolution), e_wheel ~ U(-scale_error, scale_error) per "
            "run; odometry with Borenstein systematic errors: configured track = (1 + e_b) * effective "
            "track, wheel radii r_L = 2 r / (E_d + 1), r_R = 2 r E_d / (E_d + 1), "
            "e_b = E_b - 1 ~ N(track_error, track_error_spread), E_d ~ N(diameter_ratio, "
            "diameter_ratio_spread) per robot (seed)"
        )
        return d


@dataclass
class ImuModel:
    gyro_noise: float = 0.002  # rad/s, per sample
    gyro_bias: float = 0.001  # rad/s, sigma of the per-run bias
    accel_noise: float = 0.02  # m/s^2, per sample
    accel_bias: float = 0.03  # m/s^2, sigma of the per-run bias
    rate: float = 50.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["model"] = "MuJoCo gyro/accelerometer at the body origin + N(0, bias) per run + N(0, noise) per sample"
        return d


@dataclass
class InsModel:
    """USARSim ``INS.uc`` (Scrapper): errors proportional to the true increments, per-run drift biases."""

    rate: float = 5.0  # ScanInterval 0.2 s
    sigma: float = 0.05
    drifting: bool = True
    precision: float = 1000.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["model"] = (
            "per tick: angle += d_true * (1 + N(mu_rot, sigma)) per axis; position += dp_true + |dp_true| * "
            "N(mu_pos, sigma) per axis; mu_rot ~ U(-.5,.5)/precision^2, mu_pos ~ U(-.5,.5)/precision"
        )
        return d


@dataclass
class LaserErrors:
    """What a real scanner does beyond one Gaussian range noise (docs/algorithms.md 6.4; all off by default, a
    profile from a real log sets them, :mod:`navscope.sim.profiled`):

    * the noise is a mixture: ``tail_share`` of the readings have sigma ``tail_sigma`` instead of the core's;
    * ``outlier_share`` of the readings are off by 5-50 cm, either way;
    * a surface returns nothing with the probability ``dropout_share[i][j]`` of its incidence band ``i``
      (``dropout_incidence_bands_deg``) and range band ``j`` (``dropout_range_bands_m``, None: unbounded);
    * ``dark_share`` of the world's surfaces return nothing at all (glass, black): the surface in patches of
      ``DARK_PATCH_M`` x ``DARK_PATCH_M`` (fixed in the world, drawn per seed), so that the no returns come in
      blocks, as a real scanner's do, whatever the world's walls are made of;
    * at a depth edge (neighbouring rays whose distances differ by more than 0.3 m), with the probability
      ``mixed_pixel_share`` one of the two rays reads a mixture ``w d1 + (1 - w) d2``, ``w ~ U(0, 1)``.

    Stamp jitter is measured by the calibration but not simulated: a stamp off the scan's true time would make
    the ground truth at the stamp wrong, which no truth of a real log is.
    """

    tail_sigma: float = 0.0
    tail_share: float = 0.0
    outlier_share: float = 0.0
    mixed_pixel_share: float = 0.0
    dark_share: float = 0.0
    dropout_incidence_bands_deg: tuple[float, ...] = ()
    dropout_range_bands_m: tuple[float | None, ...] = ()
    dropout_share: tuple[tuple[float | None, ...], ...] = ()

    @property
    def active(self) -> bool:
        return bool(
            self.tail_share > 0
            or self.outlier_share > 0
            or self.mixed_pixel_share > 0
            or self.dark_share > 0
            or any(v for row in self.dropout_share for v in row)
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["model"] = (
            "per reading: sigma = tail_sigma with probability tail_share (else the core noise); an outlier of "
            "+-U(0.05, 0.5) m with probability outlier_share; dark_share of the surfaces return nothing; no return with dropout_share[incidence band][range "
            "band]; at depth edges (> 0.3 m) one ray of mixture w d1 + (1 - w) d2 with probability mixed_pixel_share"
        )
        return d


DARK_PATCH_M = 0.5


def _patch_uniform(xy: np.ndarray, seed: int) -> np.ndarray:
    """A uniform number in [0, 1) per world patch of DARK_PATCH_M (a hash of the patch and the seed), for each
    point of ``xy`` (..., 2); NaN points get 1 (never dark)."""
    ok = np.all(np.isfinite(xy), axis=-1)
    cell = np.floor(np.where(ok[..., None], xy, 0.0) / DARK_PATCH_M).astype(np.int64)
    h = (cell[..., 0] * 73856093) ^ (cell[..., 1] * 19349663) ^ (int(seed) * 83492791 + 12345)
    h = (h * 2654435761) & 0xFFFFFFFF
    h ^= h >> 16
    h = (h * 2246822519) & 0xFFFFFFFF
    h ^= h >> 13
    return np.where(ok, h.astype(np.float64) / 2**32, 1.0)


def _dropout_p(errors: LaserErrors, dist: np.ndarray, incidence_deg: np.ndarray) -> np.ndarray:
    p = np.zeros(dist.shape)
    inc_b = np.asarray(errors.dropout_incidence_bands_deg, dtype=float)
    rng_b = np.asarray([math.inf if v is None else v for v in errors.dropout_range_bands_m], dtype=float)
    if inc_b.size < 2 or rng_b.size < 2:
        return p
    i = np.clip(np.digitize(incidence_deg, inc_b[1:-1]), 0, inc_b.size - 2)
    j = np.clip(np.digitize(dist, rng_b[1:-1]), 0, rng_b.size - 2)
    table = np.array([[0.0 if v is None else float(v) for v in row] for row in errors.dropout_share], dtype=float)
    if table.shape != (inc_b.size - 1, rng_b.size - 1):
        raise ValueError(
            f"laser errors: dropout_share is {table.shape}, the bands make it {(inc_b.size - 1, rng_b.size - 1)}"
        )
    return table[i, j]


def laser_ranges(
    dist: np.ndarray,
    noise: float,
    quantization: float,
    range_max: float,
    rng: np.random.Generator,
    errors: LaserErrors | None = None,
    incidence_deg: np.ndarray | None = None,
    hit_xy: np.ndarray | None = None,
    seed: int = 0,
) -> np.ndarray:
    """Ray distances (-1 = no hit) to reported ranges: Gaussian noise, quantisation, no return = range_max.
    With ``errors`` (:class:`LaserErrors`, ``incidence_deg`` of each ray on what it hit), a real scanner's
    mixed pixels, dropouts, noise mixture and outliers too; without, the draws are those of one Gaussian."""
    r = dist.copy()
    hit = r >= 0
    if errors is not None and errors.active:
        if errors.mixed_pixel_share > 0 and r.shape[1] > 1:
            a, b = r[:, :-1], r[:, 1:]
            edge = (a >= 0) & (b >= 0) & (np.abs(a - b) > 0.3)
            mix = edge & (rng.random(edge.shape) < errors.mixed_pixel_share)
            w = rng.random(edge.shape)
            value = w * a + (1.0 - w) * b
            first = rng.random(edge.shape) < 0.5
            ii, jj = np.nonzero(mix)
            col = np.where(first[ii, jj], jj, jj + 1)
            r[ii, col] = value[ii, jj]
        if errors.dark_share > 0 and hit_xy is not None:
            hit = hit & ~(_patch_uniform(hit_xy, seed) < errors.dark_share)
        if incidence_deg is not None and any(v for row in errors.dropout_share for v in row):
            p = _dropout_p(errors, r, incidence_deg)
            drop = hit & (rng.random(r.shape) < p)
            hit = hit & ~drop
        sigma = np.full(r.shape, float(noise))
        if errors.tail_share > 0:
            sigma = np.where(rng.random(r.shape) < errors.tail_share, errors.tail_sigma, sigma)
        if noise > 0 or errors.tail_share > 0:
            r = r + rng.normal(0.0, 1.0, size=r.shape) * sigma
        if errors.outlier_share > 0:
            out = rng.random(r.shape) < errors.outlier_share
            off = rng.uniform(0.05, 0.5, size=r.shape) * np.where(rng.random(r.shape) < 0.5, -1.0, 1.0)
            r = np.where(out, r + off, r)
    elif noise > 0:
        r = r + rng.normal(0.0, noise, size=r.shape)
    if quantization > 0:
        r = np.round(r / quantization) * quantization
    r = np.where(hit, r, range_max)
    r = np.minimum(r, range_max)
    r = np.maximum(r, 0.0)
    return r


def odometry_noise(
    T: np.ndarray, odo: np.ndarray, heading_sigma: float, distance_sigma: float, span: float, rng: np.random.Generator
) -> np.ndarray:
    """The odometry's random error: each increment in which the wheels turned gets N(0, sigma * sqrt(dt /
    span)) on its heading and forward distance (sigmas per span of ``span`` s, as a profile states them); the
    poses are chained again."""
    n = len(T)
    if n < 2 or (heading_sigma <= 0 and distance_sigma <= 0):
        return odo
    dt = np.maximum(np.diff(T), 0.0)
    k = np.sqrt(dt / max(span, 1e-6))
    p = np.asarray(odo, dtype=float)
    d = p[1:, :2] - p[:-1, :2]
    c, s = np.cos(p[:-1, 2]), np.sin(p[:-1, 2])
    fx, fy = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    dth = wrap_angle(np.diff(p[:, 2]))
    k = k * ((np.abs(fx) + np.abs(fy) > 1e-9) | (np.abs(dth) > 1e-9))  # wheels that did not turn err not
    fx = fx + rng.normal(0.0, 1.0, n - 1) * distance_sigma * k
    dth = dth + rng.normal(0.0, 1.0, n - 1) * heading_sigma * k
    th = p[0, 2] + np.concatenate([[0.0], np.cumsum(dth)])
    c2, s2 = np.cos(th[:-1]), np.sin(th[:-1])
    out = np.empty_like(p)
    out[0] = p[0]
    out[1:, 0] = p[0, 0] + np.cumsum(c2 * fx - s2 * fy)
    out[1:, 1] = p[0, 1] + np.cumsum(s2 * fx + c2 * fy)
    out[:, 2] = wrap_angle(th)
    return out


def apply_laser_faults(
    t: np.ndarray, ranges: np.ndarray, faults, range_max: float, rng: np.random.Generator
) -> list[tuple[int, int]]:
    """Apply the world's laser faults in place; returns the (first, last+1) scan index range of each."""
    spans = []
    for f in faults:
        sel = np.flatnonzero((t >= f.at) & (t < f.at + f.duration))
        spans.append((int(sel[0]), int(sel[-1]) + 1) if sel.size else (0, 0))
        if not sel.size:
            continue
        if f.kind == "dropout":
            ranges[sel] = range_max
        elif f.kind == "freeze":
            src = sel[0] - 1 if sel[0] > 0 else sel[0]
            ranges[sel] = ranges[src]
        elif f.kind == "noise":
            sigma = f.magnitude if f.magnitude is not None else 0.05
            valid = ranges[sel] < range_max
            noisy = ranges[sel] + rng.normal(0.0, sigma, size=ranges[sel].shape)
            ranges[sel] = np.where(valid, np.clip(np.round(noisy, 2), 0.0, range_max), range_max)
        elif f.kind == "partial":
            frac = f.magnitude if f.magnitude is not None else 0.5
            lost = rng.random(ranges[sel].shape) < frac
            block = ranges[sel]
            block[lost] = range_max
            ranges[sel] = block
    return spans


def encoders(angles: np.ndarray, model: EncoderModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """True wheel angles (N, W) to reported positions (N, W, rad) and the per-wheel scale errors."""
    e = np.asarray(rng.uniform(-model.scale_error, model.scale_error, size=angles.shape[1]))
    rel = angles - angles[0]
    ticks = np.floor((1.0 + e) * rel / model.resolution)
    return ticks * model.resolution, e


def side_radii(radius: float, diameter_ratio: float = 1.0) -> tuple[float, float]:
    """Left and right wheel radii of an odometry model with Borenstein's E_d = D_R / D_L (mean kept)."""
    return 2.0 * radius / (diameter_ratio + 1.0), 2.0 * radius * diameter_ratio / (diameter_ratio + 1.0)


def encoder_odometry(positions: np.ndarray, radius: float, track: float, diameter_ratio: float = 1.0) -> np.ndarray:
    """Skid-steer dead reckoning from wheel positions (N, 4: fl, fr, rl, rr), starting at the origin.

    ``track`` is the track width the odometry is configured with and ``diameter_ratio`` the right/left wheel
    diameter ratio it assumes (Borenstein's E_d; 1 = equal wheels)."""
    r_l, r_r = side_radii(radius, diameter_ratio)
    left = 0.5 * (positions[:, 0] + positions[:, 2])
    right = 0.5 * (positions[:, 1] + positions[:, 3])
    dl = np.diff(left) * r_l
    dr = np.diff(right) * r_r
    ds = 0.5 * (dl + dr)
    dth = (dr - dl) / track
    th = np.concatenate([[0.0], np.cumsum(dth)])
    mid = th[:-1] + 0.5 * dth
    x = np.concatenate([[0.0], np.cumsum(ds * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(ds * np.sin(mid))])
    return np.column_stack([x, y, wrap_angle(th)])


def imu(
    gyro: np.ndarray, accel: np.ndarray, model: ImuModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, dict]:
    bg = rng.normal(0.0, model.gyro_bias, size=3)
    ba = rng.normal(0.0, model.accel_bias, size=3)
    g = gyro + bg + rng.normal(0.0, model.gyro_noise, size=gyro.shape)
    a = accel + ba + rng.normal(0.0, model.accel_noise, size=accel.shape)
    return g, a, {"gyro_bias": bg.tolist(), "accel_bias": ba.tolist()}


def ins(
    pos: np.ndarray, rpy: np.ndarray, model: InsModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The USARSim INS over true positions (N, 3) and roll/pitch/yaw (N, 3) sampled at its ticks."""
    if model.drifting:
        mu_rot = rng.uniform(-0.5, 0.5, size=3) / model.precision**2
        mu_pos = rng.uniform(-0.5, 0.5, size=3) / model.precision
    else:
        mu_rot = np.zeros(3)
        mu_pos = np.zeros(3)
    n = pos.shape[0]
    d_ang = wrap_angle(np.diff(rpy, axis=0))
    d_pos = np.diff(pos, axis=0)
    s = np.linalg.norm(d_pos, axis=1, keepdims=True)
    n_rot = rng.normal(mu_rot, model.sigma, size=(max(n - 1, 0), 3))
    n_pos = rng.normal(mu_pos, model.sigma, size=(max(n - 1, 0), 3))
    ang = np.vstack([rpy[:1], rpy[:1] + np.cumsum(d_ang + d_ang * n_rot, axis=0)])
    p = np.vstack([pos[:1], pos[:1] + np.cumsum(d_pos + s * n_pos, axis=0)])
    return p, wrap_angle(ang), {"mu_rot": mu_rot.tolist(), "mu_pos": mu_pos.tolist()}


def stall_starts(quirks, t_end: float) -> list[float]:
    """Start times of the odometry stalls of ``quirks`` (a world's ``quirks.odometry``) up to ``t_end``."""
    starts = [float(t) for t in quirks.stall_at if t <= t_end]
    if quirks.stall_every is not None:
        k = 1
        while k * quirks.stall_every <= t_end:
            starts.append(k * quirks.stall_every)
            k += 1
    return sorted(set(starts))


def odometry_quirks(
    T: np.ndarray, odo: np.ndarray, vx: np.ndarray, wz: np.ndarray, quirks
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[int, int, list[float]]]]:
    """The logged odometry of a robot with ``quirks`` (a world's ``quirks.odometry``): poses (N, 3) and
    velocities at the stamps ``T``, delayed by ``latency`` and frozen during each stall (the pose of the
    sample before, velocities 0) until the release, where the accumulated motion comes in one step.

    Returns the poses, velocities and, per stall, (first frozen sample, release sample, the released jump
    (dx, dy, dtheta) in the frozen pose's frame)."""
    odo = np.asarray(odo, dtype=float).copy()
    vx, wz = np.asarray(vx, dtype=float).copy(), np.asarray(wz, dtype=float).copy()
    n = len(T)
    if quirks.latency != 0 and n > 1:
        tq = np.clip(T - quirks.latency, T[0], T[-1])
        th = np.unwrap(odo[:, 2])
        odo = np.column_stack(
            [np.interp(tq, T, odo[:, 0]), np.interp(tq, T, odo[:, 1]), wrap_angle(np.interp(tq, T, th))]
        )
        vx, wz = np.interp(tq, T, vx), np.interp(tq, T, wz)
    stalls: list[tuple[int, int, list[float]]] = []
    if n < 2:
        return odo, vx, wz, stalls
    for t0 in stall_starts(quirks, float(T[-1])):
        a = int(np.searchsorted(T, t0 - 1e-9))
        if a < 1 or a >= n - 1 or (stalls and a < stalls[-1][1]):
            continue  # no sample before it to freeze at, none after it to release at, or inside the last one
        b = min(a + quirks.stall_samples, n - 1)
        held = odo[a - 1].copy()
        odo[a:b] = held
        vx[a:b] = 0.0
        wz[a:b] = 0.0
        c, sn = math.cos(held[2]), math.sin(held[2])
        d = odo[b] - held
        jump = [c * d[0] + sn * d[1], -sn * d[0] + c * d[1], float(wrap_angle(np.array([d[2]]))[0])]
        stalls.append((a, b, [float(v) for v in jump]))
    return odo, vx, wz, stalls
