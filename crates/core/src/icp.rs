//! The ICP loop: associate, weight (threshold), solve in closed form, check convergence; record every
//! iteration; then the per-match diagnostics (normal matrix H from model normals, its eigen-decomposition,
//! condition number, weak direction, covariance).

use std::time::Instant;

use crate::linalg::{sym_eig3, M3};
use crate::nn::NnIndex;
use crate::params::{Association, IcpParams, Threshold, Variant};
use crate::scan::{Scan, Surfaces};
use crate::se2::{wrap_angle, Pose2};
use crate::threshold::zhang_update_with;

/// Lower limit of the adaptive threshold (m), far below any range sensor's resolution.
pub const DMAX_FLOOR: f64 = 1e-6;

/// A model scan prepared for matching: its points, surface links, normals and nearest-neighbour index.
#[derive(Clone, Debug)]
pub struct Model {
    pub scan: Scan,
    pub surf: Surfaces,
    pub index: NnIndex,
}

impl Model {
    /// With `p.sweeps > 1` the model's points are held sweep by sweep ([`Scan::by_sweep_into`]), so that
    /// the segment and normal neighbours of a point come from its own sweep.
    pub fn new(scan: Scan, p: &IcpParams) -> Model {
        let scan = if p.sweeps > 1 {
            let mut s = Scan {
                pts: Vec::new(),
                rows: Vec::new(),
                n_rows: 0,
                resolution: 0.0,
                angle_step: 0.0,
                bearing: Vec::new(),
            };
            scan.by_sweep_into(p.sweeps, &mut s);
            s
        } else {
            scan
        };
        let surf = Surfaces::new_swept(&scan, p.gap_min, p.gap_ratio, p.normal_window, p.sweeps);
        let index = NnIndex::build_with_bearings(&scan.pts, Some(&scan.bearing), p.nn_search);
        Model { scan, surf, index }
    }

    /// Make this the model of `scan`, reusing the buffers of the previous one (same result as `new`).
    pub fn rebuild(&mut self, scan: &Scan, p: &IcpParams) {
        if p.sweeps > 1 {
            scan.by_sweep_into(p.sweeps, &mut self.scan);
            self.surf.rebuild_swept(
                &self.scan,
                p.gap_min,
                p.gap_ratio,
                p.normal_window,
                p.sweeps,
            );
            self.index
                .rebuild(&self.scan.pts, Some(&self.scan.bearing), p.nn_search);
            return;
        }
        // field by field, so that the vectors keep their allocations (a derived clone_from would not)
        let Scan {
            pts,
            rows,
            n_rows,
            resolution,
            angle_step,
            bearing,
        } = scan;
        let me = &mut self.scan;
        me.pts.clone_from(pts);
        me.rows.clone_from(rows);
        me.bearing.clone_from(bearing);
        (me.n_rows, me.resolution, me.angle_step) = (*n_rows, *resolution, *angle_step);
        self.surf
            .rebuild(&self.scan, p.gap_min, p.gap_ratio, p.normal_window);
        self.index
            .rebuild(&self.scan.pts, Some(&self.scan.bearing), p.nn_search);
    }
}

/// Why the loop stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    Converged,
    MaxIterations,
    TooFewCorrespondences,
    Oscillation,
    Diverged,
    /// The loop settled, but the geometry does not fix the pose: the normal matrix's condition number is
    /// above `max_condition` (e.g. all points identical or on one line).
    Degenerate,
}

impl Reason {
    /// Every reason, in the enum's order.
    pub const ALL: [Reason; 6] = [
        Reason::Converged,
        Reason::MaxIterations,
        Reason::TooFewCorrespondences,
        Reason::Oscillation,
        Reason::Diverged,
        Reason::Degenerate,
    ];

    pub const fn name(&self) -> &'static str {
        match self {
            Reason::Converged => "converged",
            Reason::MaxIterations => "max_iterations",
            Reason::TooFewCorrespondences => "too_few_correspondences",
            Reason::Oscillation => "oscillation",
            Reason::Diverged => "diverged",
            Reason::Degenerate => "degenerate",
        }
    }
}

/// One iteration of the loop, as recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterRecord {
    /// 1-based.
    pub iteration: u32,
    /// Data points with an association (for interp/plicp: whose model segment is on one surface).
    pub n_candidates: u32,
    /// Pairs the threshold kept.
    pub n_valid: u32,
    /// The threshold used for the weights of this iteration (m).
    pub dmax: f64,
    /// Mean and median distance of the kept pairs before the step (m).
    pub mean_dist: f64,
    pub median_dist: f64,
    /// The pose change of this iteration (new minus old, model frame; dtheta wrapped).
    pub step: Pose2,
    /// The pose after this iteration.
    pub pose: Pose2,
}

/// The outcome of one match, with its diagnostics.
#[derive(Clone, Debug)]
pub struct MatchResult {
    /// Maps data points into the model frame.
    pub pose: Pose2,
    pub guess: Pose2,
    pub converged: bool,
    pub reason: Reason,
    pub iterations: u32,
    /// Valid data points.
    pub n_points: u32,
    /// At the final pose: associated pairs and the pairs the final threshold keeps.
    pub n_candidates: u32,
    pub n_valid: u32,
    /// Mean distance of the kept pairs at the final pose (m); NaN without pairs.
    pub residual: f64,
    /// Data points within `inlier_radius` of the model at the final pose (point-to-point for `nn`, to the
    /// segment for `interp`, to the line for `plicp`): the robust policy's criterion.
    pub inliers: u32,
    /// Final threshold (m).
    pub dmax: f64,
    /// H = sum a^T a with rows a = [n^T, n^T (R p)^perp] over the kept pairs, physical units.
    pub hessian: M3,
    /// Characteristic length L (RMS range of the kept data points) that scales rotation for the eigen-analysis.
    pub char_len: f64,
    /// Eigenvalues (ascending) and eigenvectors (columns) of diag(1,1,1/L) H diag(1,1,1/L).
    pub eigenvalues: [f64; 3],
    pub eigenvectors: M3,
    /// eig2 / eig0 (infinite when eig0 <= 0).
    pub condition: f64,
    /// The eigenvector of the smallest eigenvalue, in (x, y, L theta), model frame; largest component > 0.
    pub weak: [f64; 3],
    /// sigma^2 H^-1 with sigma^2 = sum r^2 / (K - 3) over point-to-line residuals (Bengtsson & Baerveldt).
    pub covariance: M3,
    pub trace: Vec<IterRecord>,
    /// Wall time of the match (and of preparing its model, when counted by the caller), microseconds.
    pub time_us: f64,
    /// Which first guess this result was matched from, how many were matched, and how far apart the given
    /// guess and the constant-velocity prediction were (m, rad; 0 when only one was available).
    pub hypothesis: Hypothesis,
    pub hypotheses: u32,
    pub spread_t: f64,
    pub spread_theta: f64,
}

/// The first guess a pair was matched from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hypothesis {
    /// The guess given (encoder increment, or the pose passed to a single match).
    Given,
    /// The previous pair's estimate.
    ConstantVelocity,
    /// No motion.
    Zero,
}

impl Hypothesis {
    /// Every hypothesis, in the enum's order.
    pub const ALL: [Hypothesis; 3] = [
        Hypothesis::Given,
        Hypothesis::ConstantVelocity,
        Hypothesis::Zero,
    ];

    pub const fn name(&self) -> &'static str {
        match self {
            Hypothesis::Given => "encoder",
            Hypothesis::ConstantVelocity => "constant-velocity",
            Hypothesis::Zero => "zero",
        }
    }
}

/// The names of the stop reasons (`Reason::ALL`), in the termination enum's order.
pub const REASONS: [&str; 6] = {
    let mut out = [""; 6];
    let mut i = 0;
    while i < Reason::ALL.len() {
        out[i] = Reason::ALL[i].name();
        i += 1;
    }
    out
};

/// The names of the hypotheses a pair can be matched from (`Hypothesis::ALL`).
pub const HYPOTHESES: [&str; 3] = {
    let mut out = [""; 3];
    let mut i = 0;
    while i < Hypothesis::ALL.len() {
        out[i] = Hypothesis::ALL[i].name();
        i += 1;
    }
    out
};

/// The columns of an odometry's per-pair diagnostics table, in order (one row per `MatchResult`; the
/// bindings write them, `valid_ratio`, `rejection_ratio` and `inlier_ratio` derived from the counts, the
/// 3-vectors and the symmetric covariance spread over one column per component).
pub const DIAGNOSTIC_COLUMNS: [&str; 37] = [
    "pair",
    "converged",
    "reason",
    "iterations",
    "n_points",
    "n_candidates",
    "n_valid",
    "valid_ratio",
    "rejection_ratio",
    "residual",
    "inliers",
    "inlier_ratio",
    "hypothesis",
    "hypotheses",
    "spread_t",
    "spread_theta",
    "dmax",
    "eig0",
    "eig1",
    "eig2",
    "condition",
    "weak_x",
    "weak_y",
    "weak_theta",
    "cov_xx",
    "cov_xy",
    "cov_xt",
    "cov_yy",
    "cov_yt",
    "cov_tt",
    "dx",
    "dy",
    "dtheta",
    "guess_dx",
    "guess_dy",
    "guess_dtheta",
    "time_us",
];

/// The columns of the per-iteration table (`IterRecord`s joined to their pair by `pair`), in order.
pub const ITERATION_COLUMNS: [&str; 13] = [
    "pair",
    "iteration",
    "n_candidates",
    "n_valid",
    "dmax",
    "mean_dist",
    "median_dist",
    "step_dx",
    "step_dy",
    "step_dtheta",
    "x",
    "y",
    "theta",
];

#[derive(Clone, Copy, Debug, Default)]
struct Corr {
    ok: bool,
    j: u32,
    target: [f64; 2],
    normal: [f64; 2],
    d: f64,
}

/// Reusable buffers, so that a whole log allocates once.
#[derive(Default, Debug)]
pub struct Workspace {
    tp: Vec<[f64; 2]>,
    corr: Vec<Corr>,
    dist: Vec<f64>,
    kept: Vec<u64>,
    bins: Vec<usize>,
    hints: Vec<u32>,
    cache: Vec<NnCache>,
    /// Searches answered from the cache / run in full (for the benchmark and tests).
    pub cache_hits: u64,
    pub searches: u64,
}

/// The last full nearest-neighbour search of one data point: where it was (`q`), its two nearest model
/// points `i1`, `i2` and the distance `s` below which no other model point lies (m). By the triangle
/// inequality, while the point has moved by `delta` and the nearer of `i1`, `i2` is closer than
/// `s - delta`, that one is still the nearest of all.
#[derive(Clone, Copy, Debug)]
struct NnCache {
    q: [f64; 2],
    i1: u32,
    i2: u32,
    s: f64,
}

const NO_CACHE: NnCache = NnCache {
    q: [f64::NAN, f64::NAN],
    i1: u32::MAX,
    i2: u32::MAX,
    s: f64::NEG_INFINITY,
};

impl Workspace {
    pub fn new() -> Self {
        Self::default()
    }
}

#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Associate every transformed data point with the model. Returns the number of candidates.
///
/// The nearest-neighbour search looks only within `gate` of the point (plus, for the segment associations,
/// the longest segment of the model): a pair farther than that could not pass the threshold (for `interp` and
/// `plicp`: it would extrapolate a segment by more than its own length), so it is no candidate.
fn associate(
    data: &Scan,
    pose: &Pose2,
    model: &Model,
    assoc: Association,
    gate: f64,
    ws: &mut Workspace,
) -> usize {
    let radius = match assoc {
        Association::Nn => gate,
        _ => gate + model.surf.max_link,
    };
    // inclusive of the gate itself (a pair at exactly dmax is kept), also when the gate is 0
    let r2max = if radius.is_finite() {
        radius * radius * (1.0 + 1e-12) + f64::MIN_POSITIVE
    } else {
        f64::INFINITY
    };
    let n = data.len();
    // the buffers keep their length between calls of one match: written in place, no pushes
    ws.tp.resize(n, [0.0; 2]);
    ws.corr.resize(n, Corr::default());
    ws.dist.resize(n, 0.0);
    ws.hints.resize(n, u32::MAX);
    ws.cache.resize(n, NO_CACHE);
    let (s, c) = pose.theta.sin_cos();
    let mp = &model.scan.pts[..];
    let link = &model.surf.link[..mp.len()];
    let m = mp.len();
    let dist = &mut ws.dist[..n];
    let mut n_cand = 0;
    let mut prev_hint = u32::MAX;
    let (hits, searches) = (&mut ws.cache_hits, &mut ws.searches);
    let rows = data.pts[..n]
        .iter()
        .zip(ws.tp[..n].iter_mut())
        .zip(ws.corr[..n].iter_mut())
        .zip(ws.hints[..n].iter_mut())
        .zip(ws.cache[..n].iter_mut());
    for ((((p, tp), corr), hint), cache) in rows {
        let q = [c * p[0] - s * p[1] + pose.x, s * p[0] + c * p[1] + pose.y];
        *tp = q;
        let mut cr = Corr::default();
        if *hint == u32::MAX {
            // no answer of its own yet: start from the previous point's, usually a neighbour in bearing
            *hint = prev_hint;
        }
        let found = cached_nearest(model, q, radius, r2max, cache, hint, hits, searches);
        prev_hint = *hint;
        if let Some((j, d2)) = found {
            let j = j as usize;
            let q1 = mp[j];
            match assoc {
                Association::Nn => {
                    cr = Corr {
                        ok: true,
                        j: j as u32,
                        target: q1,
                        normal: [0.0; 2],
                        d: d2.sqrt(),
                    };
                }
                Association::Interp => {
                    // the closest point of the model polyline at j: the projection onto each linked segment
                    // (j-1, j) and (j, j+1), clamped to the segment, the nearer of the two
                    let mut best: Option<([f64; 2], f64)> = None;
                    for (ok, q2) in [
                        (j > 0 && link[j - 1], j.wrapping_sub(1)),
                        (j + 1 < m && link[j], j + 1),
                    ] {
                        if !ok {
                            continue;
                        }
                        let e = sub(mp[q2], q1);
                        let ee = dot(e, e);
                        if ee > 0.0 {
                            let t = (dot(sub(q, q1), e) / ee).clamp(0.0, 1.0);
                            let qc = [q1[0] + t * e[0], q1[1] + t * e[1]];
                            let r = sub(q, qc);
                            let d2 = dot(r, r);
                            if best.is_none_or(|b| d2 < b.1) {
                                best = Some((qc, d2));
                            }
                        }
                    }
                    if let Some((qc, d2)) = best {
                        cr = Corr {
                            ok: true,
                            j: j as u32,
                            target: qc,
                            normal: [0.0; 2],
                            d: d2.sqrt(),
                        };
                    }
                }
                Association::Plicp => {
                    // the neighbour along the scan, on the same surface, nearer to the data point
                    let left = j > 0 && link[j - 1];
                    let right = j + 1 < m && link[j];
                    let q2 = if left && right {
                        let (a, b) = (mp[j - 1], mp[j + 1]);
                        let da = dot(sub(q, a), sub(q, a));
                        let db = dot(sub(q, b), sub(q, b));
                        Some(if da <= db { a } else { b })
                    } else if left {
                        Some(mp[j - 1])
                    } else if right {
                        Some(mp[j + 1])
                    } else {
                        None
                    };
                    if let Some(q2) = q2 {
                        let e = sub(q2, q1);
                        let ee = dot(e, e);
                        if ee > 0.0 {
                            let w = sub(q, q1);
                            let l = ee.sqrt();
                            let nrm = [-e[1] / l, e[0] / l];
                            cr = Corr {
                                ok: true,
                                j: j as u32,
                                target: q1,
                                normal: nrm,
                                d: dot(nrm, w).abs(),
                            };
                        }
                    }
                }
            }
        }
        if cr.ok {
            dist[n_cand] = cr.d;
            n_cand += 1;
        }
        *corr = cr;
    }
    ws.dist.truncate(n_cand);
    n_cand
}

/// The nearest model point within `radius` of `q`, from the cache when the triangle inequality proves the
/// cached answer still right, else by a full search (which refreshes the cache). Exact either way.
#[inline]
#[allow(clippy::too_many_arguments)]
fn cached_nearest(
    model: &Model,
    q: [f64; 2],
    radius: f64,
    r2max: f64,
    c: &mut NnCache,
    hint: &mut u32,
    hits: &mut u64,
    searches: &mut u64,
) -> Option<(u32, f64)> {
    let delta = ((q[0] - c.q[0]).powi(2) + (q[1] - c.q[1]).powi(2)).sqrt();
    // NaN (no cache yet) fails every comparison below
    let lim = c.s - delta;
    if lim > 0.0 {
        if c.i1 == u32::MAX {
            if radius * (1.0 + 1e-12) < lim {
                *hits += 1;
                return None;
            }
        } else {
            let pts = &model.scan.pts;
            let m = pts[c.i1 as usize];
            let mut best = ((q[0] - m[0]).powi(2) + (q[1] - m[1]).powi(2), c.i1);
            if c.i2 != u32::MAX {
                let m = pts[c.i2 as usize];
                let d = (q[0] - m[0]).powi(2) + (q[1] - m[1]).powi(2);
                if d < best.0 {
                    best = (d, c.i2);
                }
            }
            if best.0 < lim * lim {
                *hits += 1;
                return if best.0 < r2max {
                    Some((best.1, best.0))
                } else {
                    None
                };
            }
        }
    }
    *searches += 1;
    let b = model.index.nearest2(q, r2max, hint);
    *c = NnCache {
        q,
        i1: b.i,
        i2: b.i2,
        s: b.d3.sqrt(),
    };
    b.found()
}

/// Weighted closed-form point-to-point fit (weights 0/1): the pose mapping `src` onto `dst`.
fn solve_point_to_point(data: &Scan, corr: &[Corr], dmax: f64) -> Option<Pose2> {
    let (mut n, mut px, mut py, mut mx, mut my) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, c) in corr.iter().enumerate() {
        if c.ok && c.d <= dmax {
            let p = data.pts[i];
            n += 1.0;
            px += p[0];
            py += p[1];
            mx += c.target[0];
            my += c.target[1];
        }
    }
    if n < 2.0 {
        return None;
    }
    px /= n;
    py /= n;
    mx /= n;
    my /= n;
    let (mut sxx, mut sxy, mut syx, mut syy) = (0.0, 0.0, 0.0, 0.0);
    for (i, c) in corr.iter().enumerate() {
        if c.ok && c.d <= dmax {
            let p = data.pts[i];
            let (ax, ay) = (p[0] - px, p[1] - py);
            let (bx, by) = (c.target[0] - mx, c.target[1] - my);
            sxx += ax * bx;
            sxy += ax * by;
            syx += ay * bx;
            syy += ay * by;
        }
    }
    let theta = (sxy - syx).atan2(sxx + syy);
    let (s, co) = theta.sin_cos();
    Some(Pose2::new(
        mx - (co * px - s * py),
        my - (s * px + co * py),
        theta,
    ))
}

/// Exact minimiser of the point-to-line cost sum (n^T (R p' + t - q))^2 for fixed segments, over the
/// increment (t, phi) applied to the already transformed points p' (Censi 2008 solves the same constrained
/// quadratic with a Lagrange multiplier and a quartic). Here t is eliminated in closed form, which leaves
/// a trigonometric polynomial of degree 2 in phi on the unit circle; its global minimum is bracketed by
/// sampling and polished by Newton's method to machine precision.
#[allow(clippy::needless_range_loop)] // index loops over a 4x4 matrix read as the algebra does
fn solve_point_to_line(tp: &[[f64; 2]], corr: &[Corr], dmax: f64) -> Option<Pose2> {
    let mut mm = [[0.0f64; 4]; 4];
    let mut v = [0.0f64; 4];
    let mut n = 0usize;
    for (i, c) in corr.iter().enumerate() {
        if !(c.ok && c.d <= dmax) {
            continue;
        }
        let p = tp[i];
        let nr = c.normal;
        let a = [
            nr[0],
            nr[1],
            nr[0] * p[0] + nr[1] * p[1],
            -nr[0] * p[1] + nr[1] * p[0],
        ];
        let b = dot(nr, c.target);
        for r in 0..4 {
            for k in r..4 {
                mm[r][k] += a[r] * a[k];
            }
            v[r] += b * a[r];
        }
        n += 1;
    }
    if n < 3 {
        return None;
    }
    for r in 0..4 {
        for k in 0..r {
            mm[r][k] = mm[k][r];
        }
    }
    // J(x) = x^T M x - 2 v^T x, x = (tx, ty, c, s); A, B, D blocks; g = -2 v
    let ridge = 1e-10 * (mm[0][0] + mm[1][1]).max(1e-300);
    let a = [[mm[0][0] + ridge, mm[0][1]], [mm[1][0], mm[1][1] + ridge]];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let ai = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    let b = [[mm[0][2], mm[0][3]], [mm[1][2], mm[1][3]]];
    let d = [[mm[2][2], mm[2][3]], [mm[3][2], mm[3][3]]];
    let g1 = [-2.0 * v[0], -2.0 * v[1]];
    let g2 = [-2.0 * v[2], -2.0 * v[3]];
    // AiB = A^-1 B, S = D - B^T A^-1 B, h = g2 - B^T A^-1 g1
    let mut aib = [[0.0; 2]; 2];
    for r in 0..2 {
        for k in 0..2 {
            aib[r][k] = ai[r][0] * b[0][k] + ai[r][1] * b[1][k];
        }
    }
    let mut s = [[0.0; 2]; 2];
    for r in 0..2 {
        for k in 0..2 {
            s[r][k] = d[r][k] - (b[0][r] * aib[0][k] + b[1][r] * aib[1][k]);
        }
    }
    let aig1 = [
        ai[0][0] * g1[0] + ai[0][1] * g1[1],
        ai[1][0] * g1[0] + ai[1][1] * g1[1],
    ];
    let h = [
        g2[0] - (b[0][0] * aig1[0] + b[1][0] * aig1[1]),
        g2[1] - (b[0][1] * aig1[0] + b[1][1] * aig1[1]),
    ];
    let s01 = 0.5 * (s[0][1] + s[1][0]);
    // f(phi) = s00 c^2 + 2 s01 c s + s11 s^2 + h0 c + h1 s
    let f = |c: f64, sn: f64| {
        s[0][0] * c * c + 2.0 * s01 * c * sn + s[1][1] * sn * sn + h[0] * c + h[1] * sn
    };
    const NS: usize = 48;
    let mut best_k = 0;
    let mut best_f = f64::INFINITY;
    for k in 0..NS {
        let phi = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / NS as f64;
        let (sn, c) = phi.sin_cos();
        let val = f(c, sn);
        if val < best_f {
            best_f = val;
            best_k = k;
        }
    }
    // also try phi = 0 (the increment is small once the loop has started): it is usually the best start
    let step = 2.0 * std::f64::consts::PI / NS as f64;
    let mut phi = -std::f64::consts::PI + step * best_k as f64;
    if f(1.0, 0.0) <= best_f {
        phi = 0.0;
    }
    let (lo, hi) = (phi - step, phi + step);
    let mut newton_ok = false;
    for _ in 0..30 {
        let (sn, c) = phi.sin_cos();
        let (s2, c2) = (2.0 * sn * c, c * c - sn * sn);
        let d1 = (s[1][1] - s[0][0]) * s2 + 2.0 * s01 * c2 - h[0] * sn + h[1] * c;
        let d2 = 2.0 * (s[1][1] - s[0][0]) * c2 - 4.0 * s01 * s2 - h[0] * c - h[1] * sn;
        if d2.is_nan() || d2 <= 0.0 {
            break;
        }
        let next = phi - d1 / d2;
        if !(next > lo && next < hi) {
            break;
        }
        let done = (next - phi).abs() <= 1e-15 * (1.0 + phi.abs());
        phi = next;
        if done {
            newton_ok = true;
            break;
        }
    }
    if !newton_ok {
        // golden-section search on the bracket (flat or non-convex neighbourhood)
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut bb) = (lo, hi);
        let fv = |x: f64| {
            let (sn, c) = x.sin_cos();
            f(c, sn)
        };
        let mut x1 = bb - g * (bb - a);
        let mut x2 = a + g * (bb - a);
        let (mut f1, mut f2) = (fv(x1), fv(x2));
        for _ in 0..80 {
            if f1 <= f2 {
                bb = x2;
                x2 = x1;
                f2 = f1;
                x1 = bb - g * (bb - a);
                f1 = fv(x1);
            } else {
                a = x1;
                x1 = x2;
                f1 = f2;
                x2 = a + g * (bb - a);
                f2 = fv(x2);
            }
        }
        phi = 0.5 * (a + bb);
    }
    let (sn, c) = phi.sin_cos();
    let rhs = [
        b[0][0] * c + b[0][1] * sn + 0.5 * g1[0],
        b[1][0] * c + b[1][1] * sn + 0.5 * g1[1],
    ];
    let t = [
        -(ai[0][0] * rhs[0] + ai[0][1] * rhs[1]),
        -(ai[1][0] * rhs[0] + ai[1][1] * rhs[1]),
    ];
    Some(Pose2::new(t[0], t[1], phi))
}

/// Number, mean and median of the distances `<= dmax`. The distances are non-negative (or NaN, never
/// kept), so their bit patterns order as the values do: the median is selected on integers.
fn mean_median(d: &[f64], dmax: f64, kept: &mut Vec<u64>) -> (usize, f64, f64) {
    kept.clear();
    kept.resize(d.len(), 0);
    let buf = &mut kept[..d.len()];
    // written without data-dependent branches: always store, advance only past a kept distance (adding
    // +0.0 for a rejected one leaves the sum unchanged)
    let (mut n, mut sum) = (0usize, 0.0f64);
    for &x in d {
        let keep = x <= dmax;
        buf[n.min(buf.len() - 1)] = x.to_bits();
        sum += if keep { x } else { 0.0 };
        n += keep as usize;
    }
    if n == 0 {
        return (0, f64::NAN, f64::NAN);
    }
    let buf = &mut buf[..n];
    let mean = sum / n as f64;
    let m = n / 2;
    let (lower, x, _) = buf.select_nth_unstable(m);
    let mut med = f64::from_bits(*x);
    if n % 2 == 0 {
        let lo = lower
            .iter()
            .copied()
            .max()
            .map_or(f64::NEG_INFINITY, f64::from_bits);
        med = 0.5 * (med + lo);
    }
    (n, mean, med)
}

fn nan3() -> M3 {
    [[f64::NAN; 3]; 3]
}

/// Match `data` against `model` from `guess`. Never panics on finite or non-finite input; a match that
/// cannot be made returns `converged = false` with its reason and a finite pose (the guess or last estimate).
pub fn match_scans(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    guess: Pose2,
    ws: &mut Workspace,
) -> MatchResult {
    let t0 = Instant::now();
    let guess = if guess.is_finite() {
        guess
    } else {
        Pose2::IDENTITY
    };
    let mut pose = guess;
    let mut trace: Vec<IterRecord> = Vec::with_capacity(params.max_iterations.min(24));
    let res = if data.resolution > 0.0 {
        data.resolution
    } else {
        model.scan.resolution
    };
    let mut dmax = match variant.threshold {
        Threshold::Dist => params.dmax,
        Threshold::At => (params.dmax0_factor * res).max(params.dmax0_min),
    };
    let mut reason = Reason::MaxIterations;
    let min_pairs = params.min_pairs.max(3);
    ws.hints.clear();
    ws.hints.resize(data.len(), u32::MAX);
    ws.cache.clear();
    ws.cache.resize(data.len(), NO_CACHE);
    let mut history: Vec<Pose2> = Vec::with_capacity(24);
    history.push(pose);
    if data.len() < min_pairs || model.scan.len() < min_pairs {
        reason = Reason::TooFewCorrespondences;
    } else {
        for it in 1..=params.max_iterations as u32 {
            let n_cand = associate(data, &pose, model, variant.assoc, dmax, ws);
            if variant.threshold == Threshold::At {
                match zhang_update_with(
                    &ws.dist,
                    dmax,
                    res,
                    params.xi_bins,
                    params.xi_valley_ratio,
                    &mut ws.bins,
                ) {
                    // never below a micrometre: on exactly matching points mu = sigma = 0 would otherwise
                    // make the rule reject pairs on rounding alone
                    Some(u) => dmax = u.dmax.max(DMAX_FLOOR),
                    None => {
                        trace.push(IterRecord {
                            iteration: it,
                            n_candidates: n_cand as u32,
                            n_valid: 0,
                            dmax,
                            mean_dist: f64::NAN,
                            median_dist: f64::NAN,
                            step: Pose2::IDENTITY,
                            pose,
                        });
                        reason = Reason::TooFewCorrespondences;
                        break;
                    }
                }
            }
            let (n_valid, mean, med) = mean_median(&ws.dist, dmax, &mut ws.kept);
            let mut rec = IterRecord {
                iteration: it,
                n_candidates: n_cand as u32,
                n_valid: n_valid as u32,
                dmax,
                mean_dist: mean,
                median_dist: med,
                step: Pose2::IDENTITY,
                pose,
            };
            if n_valid < min_pairs {
                trace.push(rec);
                reason = Reason::TooFewCorrespondences;
                break;
            }
            let new_pose = match variant.assoc {
                Association::Nn | Association::Interp => solve_point_to_point(data, &ws.corr, dmax),
                Association::Plicp => {
                    solve_point_to_line(&ws.tp, &ws.corr, dmax).map(|inc| inc.compose(&pose))
                }
            };
            let Some(new_pose) = new_pose else {
                trace.push(rec);
                reason = Reason::TooFewCorrespondences;
                break;
            };
            let step = Pose2::new(
                new_pose.x - pose.x,
                new_pose.y - pose.y,
                wrap_angle(new_pose.theta - pose.theta),
            );
            rec.step = step;
            rec.pose = new_pose;
            trace.push(rec);
            let off_t = ((new_pose.x - guess.x).powi(2) + (new_pose.y - guess.y).powi(2)).sqrt();
            let off_r = wrap_angle(new_pose.theta - guess.theta).abs();
            if !new_pose.is_finite()
                || off_t > params.max_correction_t
                || off_r > params.max_correction_theta
            {
                reason = Reason::Diverged;
                pose = guess;
                break;
            }
            pose = new_pose;
            let small = |s: &Pose2| {
                (s.x * s.x + s.y * s.y).sqrt() < params.eps_t && s.theta.abs() < params.eps_theta
            };
            if small(&step) {
                reason = Reason::Converged;
                break;
            }
            // oscillation: the pose comes back to one it had two or more iterations ago
            let hl = history.len();
            if hl >= 2 {
                let back = history[..hl - 1].iter().any(|h| {
                    small(&Pose2::new(
                        pose.x - h.x,
                        pose.y - h.y,
                        wrap_angle(pose.theta - h.theta),
                    ))
                });
                if back {
                    // a limit cycle (the pair set flips at the threshold): settled when its steps are tiny
                    let tiny = (step.x * step.x + step.y * step.y).sqrt() < 100.0 * params.eps_t
                        && step.theta.abs() < 100.0 * params.eps_theta;
                    reason = if tiny {
                        Reason::Converged
                    } else {
                        Reason::Oscillation
                    };
                    break;
                }
            }
            history.push(pose);
        }
    }
    let mut out = diagnostics(data, model, variant, pose, dmax, params.inlier_radius, ws);
    if reason == Reason::Converged {
        // settled is not enough: enough of the data must be used, and the geometry must fix the pose
        if (out.n_valid as f64) < params.min_valid_ratio * out.n_points as f64 {
            reason = Reason::TooFewCorrespondences;
        } else if out.condition.is_nan() || out.condition > params.max_condition {
            reason = Reason::Degenerate;
        }
    }
    out.guess = guess;
    out.converged = reason == Reason::Converged;
    out.reason = reason;
    out.iterations = trace.len() as u32;
    out.trace = trace;
    out.time_us = t0.elapsed().as_secs_f64() * 1e6;
    out
}

/// The final association at `pose` and the diagnostics built from it.
fn diagnostics(
    data: &Scan,
    model: &Model,
    variant: Variant,
    pose: Pose2,
    dmax: f64,
    inlier_radius: f64,
    ws: &mut Workspace,
) -> MatchResult {
    // unbounded search: every point with a (same-surface) model partner is a candidate, so that the
    // rejection ratio says how many of them the final threshold rejects, for every variant
    let n_cand = if data.is_empty() || model.scan.is_empty() {
        0
    } else if variant.assoc == Association::Nn {
        // every data point has a nearest model point, so all are candidates; only the pairs within dmax
        // are used below, and those a search bounded by dmax finds exactly (the far points' searches,
        // the costliest, are not needed)
        associate(
            data,
            &pose,
            model,
            variant.assoc,
            dmax.max(inlier_radius),
            ws,
        );
        data.len()
    } else {
        associate(data, &pose, model, variant.assoc, f64::INFINITY, ws)
    };
    let (n_valid, residual, _) = if n_cand > 0 {
        mean_median(&ws.dist, dmax, &mut ws.kept)
    } else {
        (0, f64::NAN, f64::NAN)
    };
    let inliers = if n_cand > 0 {
        ws.dist.iter().map(|&d| (d <= inlier_radius) as u32).sum()
    } else {
        0
    };
    let mut h = [[0.0f64; 3]; 3];
    let (mut e, mut k, mut r2sum) = (0.0, 0usize, 0.0);
    if n_cand > 0 {
        let (sn, c) = pose.theta.sin_cos();
        for (i, cr) in ws.corr.iter().enumerate() {
            if !(cr.ok && cr.d <= dmax) {
                continue;
            }
            let nrm = model.surf.normals[cr.j as usize];
            if !nrm[0].is_finite() {
                continue;
            }
            let p = data.pts[i];
            let rp = [c * p[0] - sn * p[1], sn * p[0] + c * p[1]];
            let a = [nrm[0], nrm[1], nrm[0] * (-rp[1]) + nrm[1] * rp[0]];
            for r in 0..3 {
                for q in 0..3 {
                    h[r][q] += a[r] * a[q];
                }
            }
            let res = dot(nrm, sub(ws.tp[i], model.scan.pts[cr.j as usize]));
            e += res * res;
            r2sum += dot(rp, rp);
            k += 1;
        }
    }
    let l = if k > 0 && r2sum > 0.0 {
        (r2sum / k as f64).sqrt()
    } else {
        1.0
    };
    let sc = [1.0, 1.0, 1.0 / l];
    let mut hs = h;
    for r in 0..3 {
        for q in 0..3 {
            hs[r][q] *= sc[r] * sc[q];
        }
    }
    let (w, v) = sym_eig3(&hs);
    let mut weak = [v[0][0], v[1][0], v[2][0]];
    let imax = (0..3)
        .max_by(|&a, &b| weak[a].abs().total_cmp(&weak[b].abs()))
        .unwrap_or(0);
    if weak[imax] < 0.0 {
        weak = [-weak[0], -weak[1], -weak[2]];
    }
    let condition = if w[0] > 0.0 {
        w[2] / w[0]
    } else {
        f64::INFINITY
    };
    let covariance = if k > 3 && w[0] > 0.0 {
        let sigma2 = e / (k - 3) as f64;
        let mut cv = [[0.0; 3]; 3];
        for r in 0..3 {
            for q in 0..3 {
                let mut acc = 0.0;
                for j in 0..3 {
                    acc += v[r][j] * v[q][j] / w[j];
                }
                cv[r][q] = sigma2 * acc * sc[r] * sc[q];
            }
        }
        cv
    } else {
        nan3()
    };
    MatchResult {
        pose,
        guess: Pose2::IDENTITY,
        converged: false,
        reason: Reason::MaxIterations,
        iterations: 0,
        n_points: data.len() as u32,
        n_candidates: n_cand as u32,
        n_valid: n_valid as u32,
        residual,
        inliers,
        dmax,
        hessian: h,
        char_len: l,
        eigenvalues: w,
        eigenvectors: v,
        condition,
        weak,
        covariance,
        trace: Vec::new(),
        time_us: 0.0,
        hypothesis: Hypothesis::Given,
        hypotheses: 1,
        spread_t: 0.0,
        spread_theta: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::NnMethod;

    /// A reason or hypothesis added to its enum must be added to `ALL` (the match has no wildcard), and
    /// `ALL` keeps the enum's order.
    #[test]
    fn name_lists_follow_the_enums() {
        for (i, r) in Reason::ALL.iter().enumerate() {
            let idx = match r {
                Reason::Converged
                | Reason::MaxIterations
                | Reason::TooFewCorrespondences
                | Reason::Oscillation
                | Reason::Diverged
                | Reason::Degenerate => *r as usize,
            };
            assert_eq!(idx, i);
            assert_eq!(REASONS[i], r.name());
        }
        for (i, h) in Hypothesis::ALL.iter().enumerate() {
            let idx = match h {
                Hypothesis::Given | Hypothesis::ConstantVelocity | Hypothesis::Zero => *h as usize,
            };
            assert_eq!(idx, i);
            assert_eq!(HYPOTHESES[i], h.name());
        }
        assert_eq!(REASONS[5], "degenerate");
        for cols in [&DIAGNOSTIC_COLUMNS[..], &ITERATION_COLUMNS[..]] {
            let mut c = cols.to_vec();
            c.sort_unstable();
            c.dedup();
            assert_eq!(c.len(), cols.len());
        }
    }

    fn scan(seed: u64) -> Scan {
        let mut st = seed;
        let mut rnd = move || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((st >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let r: Vec<f64> = (0..360)
            .map(|j| {
                if j % 50 == 7 {
                    f64::NAN
                } else {
                    2.0 + (j / 40) as f64 * 0.4 + 0.05 * rnd()
                }
            })
            .collect();
        Scan::from_polar(
            &r,
            -std::f64::consts::PI,
            std::f64::consts::PI / 180.0,
            0.0,
            30.0,
        )
        .unwrap()
    }

    /// The cached association equals a fresh one (cache cleared) at every pose of a converging sequence,
    /// for every association and search method, with gates that shrink and grow.
    #[test]
    fn cached_association_is_exact() {
        let data = scan(1);
        for method in [NnMethod::Angular, NnMethod::KdTree, NnMethod::Grid] {
            let p = IcpParams {
                nn_search: method,
                ..IcpParams::default()
            };
            let model = Model::new(scan(2), &p);
            for assoc in [Association::Nn, Association::Interp, Association::Plicp] {
                let mut ws = Workspace::new();
                ws.hints.resize(data.len(), u32::MAX);
                ws.cache.resize(data.len(), NO_CACHE);
                for k in 0..40 {
                    let f = 0.7f64.powi(k);
                    let pose = Pose2::new(0.08 * f, -0.05 * f, 0.03 * f * (k as f64).cos());
                    let gate = [0.3, 0.05, 0.5, 0.02, f64::INFINITY][k as usize % 5];
                    let n1 = associate(&data, &pose, &model, assoc, gate, &mut ws);
                    let mut fresh = Workspace::new();
                    fresh.hints.resize(data.len(), u32::MAX);
                    fresh.cache.resize(data.len(), NO_CACHE);
                    let n2 = associate(&data, &pose, &model, assoc, gate, &mut fresh);
                    assert_eq!(n1, n2, "{method:?} {assoc:?} step {k}");
                    for (a, b) in ws.corr.iter().zip(&fresh.corr) {
                        assert_eq!(a.ok, b.ok);
                        if a.ok {
                            assert_eq!(a.j, b.j, "{method:?} {assoc:?} step {k}");
                            assert!((a.d - b.d).abs() < 1e-15);
                        }
                    }
                }
                assert!(ws.cache_hits > 0, "the cache was never used");
            }
        }
    }

    /// A model rebuilt in place over another scan's buffers is the model built afresh, bit for bit.
    #[test]
    fn rebuilt_model_equals_a_new_one() {
        let p = IcpParams::default();
        let mut m = Model::new(scan(5), &p);
        for seed in [6u64, 7, 8] {
            let s = scan(seed);
            m.rebuild(&s, &p);
            let fresh = Model::new(s.clone(), &p);
            assert_eq!(m.scan.pts, fresh.scan.pts);
            assert_eq!(m.scan.bearing, fresh.scan.bearing);
            assert_eq!(
                (m.scan.rows.clone(), m.scan.n_rows),
                (fresh.scan.rows.clone(), fresh.scan.n_rows)
            );
            assert_eq!(m.surf.link, fresh.surf.link);
            assert_eq!(m.surf.max_link.to_bits(), fresh.surf.max_link.to_bits());
            let bits = |v: &[[f64; 2]]| {
                v.iter()
                    .map(|x| (x[0].to_bits(), x[1].to_bits()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&m.surf.normals), bits(&fresh.surf.normals));
            for k in 0..200 {
                let q = [-3.0 + 0.03 * k as f64, 2.5 - 0.02 * k as f64];
                assert_eq!(m.index.nearest(q), fresh.index.nearest(q));
            }
        }
    }

    #[test]
    fn point_to_line_solve_is_the_exact_minimiser() {
        // points on three non-parallel lines, moved by a known increment: the solve returns it exactly
        let truth = Pose2::new(0.12, -0.07, 0.2);
        let lines = [
            ([0.0, 3.0], [1.0, 0.0]),
            ([4.0, 0.0], [0.0, 1.0]),
            ([-2.0, -2.0], [0.6, -0.8]),
        ];
        let mut tp = Vec::new();
        let mut corr = Vec::new();
        let inv = truth.inverse();
        for (q, dir) in lines {
            for k in -5..=5 {
                let m = [
                    q[0] + 0.3 * k as f64 * dir[0],
                    q[1] + 0.3 * k as f64 * dir[1],
                ];
                // the data point is the model point moved back, then slid along its line
                let p = inv.apply([m[0] + 0.05 * dir[0], m[1] + 0.05 * dir[1]]);
                tp.push(p);
                corr.push(Corr {
                    ok: true,
                    j: 0,
                    target: m,
                    normal: [-dir[1], dir[0]],
                    d: 0.0,
                });
            }
        }
        // exact up to the 1e-10 relative ridge on the translation (which the ICP loop, solving for ever
        // smaller increments, removes)
        let inc = solve_point_to_line(&tp, &corr, 1.0).unwrap();
        assert!(
            (inc.x - truth.x).abs() < 1e-9 && (inc.y - truth.y).abs() < 1e-9,
            "{inc:?}"
        );
        assert!((inc.theta - truth.theta).abs() < 1e-9);
    }
}
