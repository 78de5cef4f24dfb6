//! The ICP loop (docs/algorithms.md section 3, 3.1): associate, weight (threshold), solve in closed form,
//! check convergence; record every iteration; then the per-match diagnostics. This module holds the loop
//! ([`match_scans`]), the prepared model scan ([`Model`]) and the reused buffers ([`Workspace`]), and
//! re-exports the public items of its parts, so that every `icp::X` path names them:
//!
//! - `associate`: the association of data points with the model and the cached nearest-neighbour search
//!   (3.2, 3.3);
//! - `solve`: the closed-form point-to-point and point-to-line solves (3.6);
//! - `diagnostics`: the final association's diagnostics, [`MatchResult`], [`Hypothesis`] and the column
//!   names of the per-pair table (4);
//! - `trace`: the termination reasons [`Reason`] and the per-iteration record [`IterRecord`] (3.7, 3.8).

mod associate;
mod diagnostics;
mod solve;
mod trace;

pub use diagnostics::{Hypothesis, MatchResult, DIAGNOSTIC_COLUMNS, HYPOTHESES};
pub use trace::{IterRecord, Reason, ITERATION_COLUMNS, REASONS};

use std::time::Instant;

use crate::nn::NnIndex;
use crate::params::{Association, IcpParams, Threshold, Variant};
use crate::scan::{Scan, Surfaces};
use crate::se2::{wrap_angle, Pose2};
use crate::threshold::zhang_update_with;

use associate::{associate, Corr, NnCache, NO_CACHE};
use diagnostics::{diagnostics, mean_median};
use solve::{solve_point_to_line, solve_point_to_point};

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
        let surf = Surfaces::new_swept(
            &scan,
            p.gap_min,
            p.gap_ratio,
            p.gap_holes,
            p.normal_window,
            p.sweeps,
        );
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
                p.gap_holes,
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
        self.surf.rebuild(
            &self.scan,
            p.gap_min,
            p.gap_ratio,
            p.gap_holes,
            p.normal_window,
        );
        self.index
            .rebuild(&self.scan.pts, Some(&self.scan.bearing), p.nn_search);
    }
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

impl Workspace {
    pub fn new() -> Self {
        Self::default()
    }
}

/// The diagnostics of `data` against `model` at `pose`, without iterating (the final association of a match
/// that ended there): counts, residual, inliers within `params.inlier_radius`, the normal matrix and its
/// covariance. `converged` is false and `iterations` 0.
pub fn diagnostics_at(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    pose: Pose2,
    ws: &mut Workspace,
) -> MatchResult {
    let res = if data.resolution > 0.0 {
        data.resolution
    } else {
        model.scan.resolution
    };
    let dmax = match variant.threshold {
        Threshold::Dist => params.dmax,
        Threshold::At => (params.dmax0_factor * res).max(params.dmax0_min),
    };
    ws.hints.clear();
    ws.hints.resize(data.len(), u32::MAX);
    ws.cache.clear();
    ws.cache.resize(data.len(), NO_CACHE);
    let mut out = diagnostics(data, model, variant, params, pose, dmax, ws);
    out.guess = pose;
    out.converged = false;
    out.reason = Reason::MaxIterations;
    out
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
            let n_cand = associate(
                data,
                &pose,
                model,
                variant.assoc,
                params.interp_ends,
                dmax,
                ws,
            );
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
    let mut out = diagnostics(data, model, variant, params, pose, dmax, ws);
    if reason == Reason::Converged {
        // settled is not enough: enough of the data must be used, and the geometry must fix the pose
        if (out.n_valid as f64) < params.min_valid_ratio * out.n_points as f64 {
            reason = Reason::TooFewCorrespondences;
        } else if out.condition.is_nan()
            || out.condition > params.max_condition
            || out.rotation_condition > params.max_rotation_condition
        {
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
#[cfg(test)]
mod tests {
    use super::*;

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

    /// The pre-rejection set holds the kept pairs and more: for a `*-dist` variant exactly the kept pairs
    /// (same count, mean distance and condition); for an adaptive one at least as many pairs, none nearer.
    #[test]
    fn pre_rejection_set_contains_the_kept_pairs() {
        let p = IcpParams::default();
        let model = Model::new(scan(1), &p);
        let data = scan(2);
        let mut ws = Workspace::new();
        for name in ["nn-at", "nn-dist", "interp-at", "interp-dist", "plicp-at"] {
            let v = Variant::parse(name).unwrap();
            let r = match_scans(&data, &model, v, &p, Pose2::new(0.03, -0.02, 0.01), &mut ws);
            assert!(r.n_valid <= r.n_all && r.n_all <= r.n_candidates, "{name}");
            assert!(r.residual_all >= r.residual - 1e-12, "{name}");
            assert!(
                r.condition_all.is_finite() && r.condition_all >= 1.0,
                "{name}"
            );
            if name.ends_with("-dist") {
                assert_eq!(r.n_all, r.n_valid, "{name}");
                assert!((r.residual_all - r.residual).abs() < 1e-12, "{name}");
                assert!(
                    (r.condition_all - r.condition).abs() <= 1e-9 * r.condition,
                    "{name}"
                );
            }
        }
    }

    pub(super) fn scan(seed: u64) -> Scan {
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

    /// A data scan converted without bearings ([`Scan::data_from_xy`]) gives the match of the full
    /// conversion, bit for bit, for every variant (also with NaN rows and interlaced models).
    #[test]
    fn data_scan_without_bearings_matches_identically() {
        let xy = |s: &Scan| {
            let mut v = vec![[f64::NAN; 2]; s.n_rows];
            for (p, &r) in s.pts.iter().zip(&s.rows) {
                v[r as usize] = *p;
            }
            v
        };
        for sweeps in [1, 2] {
            let p = IcpParams {
                sweeps,
                ..IcpParams::default()
            };
            let model = Model::new(Scan::from_xy(&xy(&scan(3))), &p);
            let d = xy(&scan(4));
            let (full, lean) = (Scan::from_xy(&d), Scan::data_from_xy(&d));
            assert_eq!((&full.pts, &full.rows), (&lean.pts, &lean.rows));
            assert_eq!(full.resolution.to_bits(), lean.resolution.to_bits());
            for v in crate::params::VARIANTS {
                let v = Variant::parse(v).unwrap();
                let g = Pose2::new(0.03, -0.02, 0.01);
                let a = match_scans(&full, &model, v, &p, g, &mut Workspace::new());
                let b = match_scans(&lean, &model, v, &p, g, &mut Workspace::new());
                let bits = |r: &MatchResult| {
                    let q = r.pose;
                    (
                        q.x.to_bits(),
                        q.y.to_bits(),
                        q.theta.to_bits(),
                        r.iterations,
                        r.n_valid,
                    )
                };
                assert_eq!(bits(&a), bits(&b), "{v:?} sweeps {sweeps}");
                assert_eq!(a.reason, b.reason);
                assert_eq!(a.covariance, b.covariance);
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
}
