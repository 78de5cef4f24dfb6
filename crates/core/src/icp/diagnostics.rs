//! The per-match diagnostics (docs/algorithms.md section 4): the final association at the estimated pose,
//! the counts and residual (4.1), the normal matrix H from the model normals (4.2), its eigen-decomposition,
//! condition number and weak direction (4.3), the covariance (4.4); [`MatchResult`] that carries them with
//! the other meta-data (4.5), [`Hypothesis`] (the first guess a pair was matched from, 5.4) and the column
//! names of the per-pair diagnostics table.

use super::associate::{associate, dot, sub};
use super::record::record_pairs;
use super::{Correspondence, IterRecord, Model, Reason, Workspace};
use crate::linalg::{sym_eig3, M3};
use crate::params::{Association, IcpParams, Variant};
use crate::scan::Scan;
use crate::se2::Pose2;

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
    /// The rotation's condition number against the whole: eig2 times the rotation's entry of the scaled
    /// normal matrix's inverse (1 / its Schur complement: what the data fix of the rotation once the
    /// translation is free). Near `condition` when the weak direction is a rotation (a round room), near 1
    /// when it is a translation (a corridor); infinite when eig0 <= 0.
    pub rotation_condition: f64,
    /// The pre-rejection set at the final pose: the candidate pairs within the variant's static gate
    /// `max(params.dmax, dmax)`, before an adaptive threshold rejects any (for a `*-dist` variant, the kept
    /// pairs). Its size, mean distance (m; NaN without pairs) and the condition number of its own normal
    /// matrix (scaled by its own characteristic length): an inlier set much worse conditioned than this set
    /// is degenerate by the variant's own rejection, not by the scene.
    pub n_all: u32,
    pub residual_all: f64,
    pub condition_all: f64,
    /// The eigenvector of the smallest eigenvalue, in (x, y, L theta), model frame; largest component > 0.
    pub weak: [f64; 3],
    /// sigma^2 H^-1 with sigma^2 = sum r^2 / (K - 3) over point-to-line residuals (Bengtsson & Baerveldt).
    pub covariance: M3,
    pub trace: Vec<IterRecord>,
    /// The correspondences recorded on request ([`super::match_scans_recorded`]); empty otherwise.
    pub correspondences: Vec<Correspondence>,
    /// Wall time of the match (and of preparing its model, when counted by the caller), microseconds.
    pub time_us: f64,
    /// Which first guess this result was matched from, how many were matched, and how far apart the given
    /// guess and the constant-velocity prediction were (m, rad; 0 when only one was available).
    pub hypothesis: Hypothesis,
    pub hypotheses: u32,
    pub spread_t: f64,
    pub spread_theta: f64,
    /// How far the kept result lies from the results of the other hypotheses matched (the largest distance,
    /// m and rad; 0 when only one was matched): hypotheses that converge to different poses mean an
    /// ambiguous match even when the kept one looks good.
    pub hypothesis_diff_t: f64,
    pub hypothesis_diff_theta: f64,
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
pub const DIAGNOSTIC_COLUMNS: [&str; 43] = [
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
    "hypothesis_diff_t",
    "hypothesis_diff_theta",
    "dmax",
    "eig0",
    "eig1",
    "eig2",
    "condition",
    "rotation_condition",
    "n_all",
    "residual_all",
    "condition_all",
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

/// Number, mean and median of the distances `<= dmax`. The distances are non-negative (or NaN, never
/// kept), so their bit patterns order as the values do: the median is selected on integers.
pub(super) fn mean_median(d: &[f64], dmax: f64, kept: &mut Vec<u64>) -> (usize, f64, f64) {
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

/// The final association at `pose`, as wide as the diagnostics need it; returns the candidates and the
/// variant's static gate (the pre-rejection set is the candidates within it).
fn final_association(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    pose: Pose2,
    dmax: f64,
    ws: &mut Workspace,
) -> (usize, f64) {
    let (ends, inlier_radius) = (params.interp_ends, params.inlier_radius);
    let outer = if params.dmax.is_finite() && params.dmax > dmax {
        params.dmax
    } else {
        dmax
    };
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
            ends,
            outer.max(inlier_radius),
            ws,
        );
        data.len()
    } else {
        associate(data, &pose, model, variant.assoc, ends, f64::INFINITY, ws)
    };
    (n_cand, outer)
}

/// H = sum a^T a over the kept pairs of the association in `ws`, the sum of their squared point-to-line
/// residuals, their number and their characteristic length L (RMS range; 1 when undefined).
fn normal_matrix(
    data: &Scan,
    model: &Model,
    pose: Pose2,
    dmax: f64,
    ws: &Workspace,
) -> (M3, f64, usize, f64) {
    let mut h = [[0.0f64; 3]; 3];
    let (mut e, mut k, mut r2sum) = (0.0, 0usize, 0.0);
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
    let l = if k > 0 && r2sum > 0.0 {
        (r2sum / k as f64).sqrt()
    } else {
        1.0
    };
    (h, e, k, l)
}

/// The eigen-analysis of H with rotation scaled by `l`: eigenvalues, eigenvectors, the weak direction (largest
/// component > 0), the condition number, the rotation's condition number and the covariance
/// sigma^2 H^-1 (sigma^2 from `e` over `k` pairs).
fn eigen_analysis(h: &M3, l: f64, e: f64, k: usize) -> ([f64; 3], M3, [f64; 3], f64, f64, M3) {
    let sc = [1.0, 1.0, 1.0 / l];
    let mut hs = *h;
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
    // (hs^-1)_tt = sum_j v[2][j]^2 / w_j: the inverse of the rotation's information once x and y are free
    let rotation_condition = if w[0] > 0.0 {
        w[2] * (0..3).map(|j| v[2][j] * v[2][j] / w[j]).sum::<f64>()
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
    (w, v, weak, condition, rotation_condition, covariance)
}

/// The final association at `pose` and the diagnostics built from it.
pub(super) fn diagnostics(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    pose: Pose2,
    dmax: f64,
    ws: &mut Workspace,
) -> MatchResult {
    let (n_cand, outer) = final_association(data, model, variant, params, pose, dmax, ws);
    let (n_valid, residual, _) = if n_cand > 0 {
        mean_median(&ws.dist, dmax, &mut ws.kept)
    } else {
        (0, f64::NAN, f64::NAN)
    };
    if n_cand > 0 {
        record_pairs(ws, data, &model.scan, variant.assoc, 0, dmax);
    }
    let inliers = if n_cand > 0 {
        let inlier_radius = params.inlier_radius;
        ws.dist.iter().map(|&d| (d <= inlier_radius) as u32).sum()
    } else {
        0
    };
    let (h, e, k, l) = if n_cand > 0 {
        normal_matrix(data, model, pose, dmax, ws)
    } else {
        ([[0.0f64; 3]; 3], 0.0, 0, 1.0)
    };
    let (n_all, residual_all, condition_all) = if n_cand > 0 {
        pre_rejection(data, model, pose, outer, ws)
    } else {
        (0, f64::NAN, f64::INFINITY)
    };
    let (w, v, weak, condition, rotation_condition, covariance) = eigen_analysis(&h, l, e, k);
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
        rotation_condition,
        n_all,
        residual_all,
        condition_all,
        weak,
        covariance,
        trace: Vec::new(),
        correspondences: Vec::new(),
        time_us: 0.0,
        hypothesis: Hypothesis::Given,
        hypotheses: 1,
        spread_t: 0.0,
        spread_theta: 0.0,
        hypothesis_diff_t: 0.0,
        hypothesis_diff_theta: 0.0,
    }
}

/// Size, mean distance and condition number of the pre-rejection set: the associated pairs within `outer` at
/// `pose` (the association in `ws`), the normal matrix built as for the kept pairs and scaled by the set's
/// own characteristic length.
fn pre_rejection(
    data: &Scan,
    model: &Model,
    pose: Pose2,
    outer: f64,
    ws: &Workspace,
) -> (u32, f64, f64) {
    let (sn, c) = pose.theta.sin_cos();
    let mut h = [[0.0f64; 3]; 3];
    let (mut k, mut kh, mut dsum, mut r2sum) = (0usize, 0usize, 0.0, 0.0);
    for (i, cr) in ws.corr.iter().enumerate().take(data.len()) {
        if !(cr.ok && cr.d <= outer) {
            continue;
        }
        dsum += cr.d;
        k += 1;
        let nrm = model.surf.normals[cr.j as usize];
        if !nrm[0].is_finite() {
            continue;
        }
        kh += 1;
        let p = data.pts[i];
        let rp = [c * p[0] - sn * p[1], sn * p[0] + c * p[1]];
        let a = [nrm[0], nrm[1], nrm[0] * (-rp[1]) + nrm[1] * rp[0]];
        for r in 0..3 {
            for q in 0..3 {
                h[r][q] += a[r] * a[q];
            }
        }
        r2sum += dot(rp, rp);
    }
    if k == 0 {
        return (0, f64::NAN, f64::INFINITY);
    }
    let l = if kh > 0 && r2sum > 0.0 {
        (r2sum / kh as f64).sqrt()
    } else {
        1.0
    };
    let sc = [1.0, 1.0, 1.0 / l];
    for (r, row) in h.iter_mut().enumerate() {
        for (q, v) in row.iter_mut().enumerate() {
            *v *= sc[r] * sc[q];
        }
    }
    let (w, _) = sym_eig3(&h);
    let cond = if w[0] > 0.0 {
        w[2] / w[0]
    } else {
        f64::INFINITY
    };
    (k as u32, dsum / k as f64, cond)
}
