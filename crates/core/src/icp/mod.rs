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
//! - `trace`: the termination reasons [`Reason`] and the per-iteration record [`IterRecord`] (3.7, 3.8);
//! - `record`: the correspondences the matcher made, recorded on request ([`Record`], [`Correspondence`]).

mod associate;
mod diagnostics;
mod record;
mod solve;
mod trace;

pub use diagnostics::{Hypothesis, MatchResult, DIAGNOSTIC_COLUMNS, HYPOTHESES};
pub use record::{Correspondence, Record, CORRESPONDENCE_COLUMNS};
pub use trace::{IterRecord, Reason, ITERATION_COLUMNS, REASONS};

use std::time::Instant;

use crate::nn::NnIndex;
use crate::params::{Association, IcpParams, Threshold, Variant};
use crate::scan::{Scan, Surfaces};
use crate::se2::{wrap_angle, Pose2};
use crate::threshold::zhang_update_with;

use associate::{associate, Corr, NnCache, NO_CACHE};
use diagnostics::{diagnostics, mean_median};
use record::record_pairs;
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
    /// What the current match records, and the pairs recorded so far.
    record: Record,
    pairs: Vec<Correspondence>,
    /// Searches answered from the cache / run in full (for the benchmark and tests).
    pub cache_hits: u64,
    pub searches: u64,
}

impl Workspace {
    pub fn new() -> Self {
        Self::default()
    }
}

/// The first threshold of a variant: the static `dmax`, or Zhang's start from the data's resolution.
fn initial_dmax(variant: Variant, params: &IcpParams, data: &Scan, model: &Model) -> (f64, f64) {
    let res = if data.resolution > 0.0 {
        data.resolution
    } else {
        model.scan.resolution
    };
    let dmax = match variant.threshold {
        Threshold::Dist => params.dmax,
        Threshold::At => (params.dmax0_factor * res).max(params.dmax0_min),
    };
    (dmax, res)
}

/// Forget the nearest-neighbour answers of the last match: a new data scan or model.
fn reset_cache(ws: &mut Workspace, n: usize) {
    ws.hints.clear();
    ws.hints.resize(n, u32::MAX);
    ws.cache.clear();
    ws.cache.resize(n, NO_CACHE);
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
    let (dmax, _) = initial_dmax(variant, params, data, model);
    reset_cache(ws, data.len());
    ws.record = Record::None;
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
    match_scans_recorded(data, model, variant, params, guess, ws, Record::None)
}

/// [`match_scans`], recording the correspondences `record` asks for in `MatchResult::correspondences` (each
/// iteration's kept pairs, labelled by iteration, and the final association's, labelled 0).
pub fn match_scans_recorded(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    guess: Pose2,
    ws: &mut Workspace,
    record: Record,
) -> MatchResult {
    let t0 = Instant::now();
    let guess = if guess.is_finite() {
        guess
    } else {
        Pose2::IDENTITY
    };
    let (dmax0, res) = initial_dmax(variant, params, data, model);
    reset_cache(ws, data.len());
    ws.record = record;
    ws.pairs.clear();
    let mut lp = Loop {
        data,
        model,
        variant,
        params,
        guess,
        res,
        pose: guess,
        dmax: dmax0,
        trace: Vec::with_capacity(params.max_iterations.min(24)),
        history: vec![guess],
    };
    let min_pairs = params.min_pairs.max(3);
    let reason = if data.len() < min_pairs || model.scan.len() < min_pairs {
        Reason::TooFewCorrespondences
    } else {
        (1..=params.max_iterations as u32)
            .find_map(|it| lp.iterate(it, min_pairs, ws))
            .unwrap_or(Reason::MaxIterations)
    };
    let mut out = diagnostics(data, model, variant, params, lp.pose, lp.dmax, ws);
    out.guess = guess;
    out.reason = accepted(reason, &out, params);
    out.converged = out.reason == Reason::Converged;
    out.iterations = lp.trace.len() as u32;
    out.trace = lp.trace;
    out.correspondences = std::mem::take(&mut ws.pairs);
    ws.record = Record::None;
    out.time_us = t0.elapsed().as_secs_f64() * 1e6;
    out
}

/// Settled is not enough: enough of the data must be used, and the geometry must fix the pose.
fn accepted(reason: Reason, out: &MatchResult, params: &IcpParams) -> Reason {
    if reason != Reason::Converged {
        reason
    } else if (out.n_valid as f64) < params.min_valid_ratio * out.n_points as f64 {
        Reason::TooFewCorrespondences
    } else if out.condition.is_nan()
        || out.condition > params.max_condition
        || out.rotation_condition > params.max_rotation_condition
    {
        Reason::Degenerate
    } else {
        Reason::Converged
    }
}

/// The state of one match's loop: the estimate, the threshold, the trace and the poses visited.
struct Loop<'a> {
    data: &'a Scan,
    model: &'a Model,
    variant: Variant,
    params: &'a IcpParams,
    guess: Pose2,
    res: f64,
    pose: Pose2,
    dmax: f64,
    trace: Vec<IterRecord>,
    history: Vec<Pose2>,
}

impl Loop<'_> {
    /// One iteration: associate, update the threshold, solve, check; `Some(reason)` when the loop stops.
    fn iterate(&mut self, it: u32, min_pairs: usize, ws: &mut Workspace) -> Option<Reason> {
        let (p, variant) = (self.params, self.variant);
        let n_cand = associate(
            self.data,
            &self.pose,
            self.model,
            variant.assoc,
            p.interp_ends,
            self.dmax,
            ws,
        );
        let mut rec = IterRecord {
            iteration: it,
            n_candidates: n_cand as u32,
            n_valid: 0,
            dmax: self.dmax,
            mean_dist: f64::NAN,
            median_dist: f64::NAN,
            step: Pose2::IDENTITY,
            pose: self.pose,
        };
        if variant.threshold == Threshold::At {
            let (xb, xv) = (p.xi_bins, p.xi_valley_ratio);
            match zhang_update_with(&ws.dist, self.dmax, self.res, xb, xv, &mut ws.bins) {
                // never below a micrometre: on exactly matching points mu = sigma = 0 would otherwise
                // make the rule reject pairs on rounding alone
                Some(u) => self.dmax = u.dmax.max(DMAX_FLOOR),
                None => {
                    self.trace.push(rec);
                    return Some(Reason::TooFewCorrespondences);
                }
            }
        }
        let (n_valid, mean, med) = mean_median(&ws.dist, self.dmax, &mut ws.kept);
        (rec.n_valid, rec.dmax, rec.mean_dist, rec.median_dist) =
            (n_valid as u32, self.dmax, mean, med);
        record_pairs(
            ws,
            self.data,
            &self.model.scan,
            variant.assoc,
            it,
            self.dmax,
        );
        if n_valid < min_pairs {
            self.trace.push(rec);
            return Some(Reason::TooFewCorrespondences);
        }
        let pose = self.pose;
        let new_pose = match variant.assoc {
            Association::Nn | Association::Interp => {
                solve_point_to_point(self.data, &ws.corr, self.dmax)
            }
            Association::Plicp => {
                solve_point_to_line(&ws.tp, &ws.corr, self.dmax).map(|inc| inc.compose(&pose))
            }
        };
        let Some(new_pose) = new_pose else {
            self.trace.push(rec);
            return Some(Reason::TooFewCorrespondences);
        };
        let step = Pose2::new(
            new_pose.x - pose.x,
            new_pose.y - pose.y,
            wrap_angle(new_pose.theta - pose.theta),
        );
        (rec.step, rec.pose) = (step, new_pose);
        self.trace.push(rec);
        self.settle(new_pose, step)
    }

    /// After a step to `new_pose`: diverged (back to the guess), converged, oscillating, or on.
    fn settle(&mut self, new_pose: Pose2, step: Pose2) -> Option<Reason> {
        let (p, guess) = (self.params, self.guess);
        let off_t = ((new_pose.x - guess.x).powi(2) + (new_pose.y - guess.y).powi(2)).sqrt();
        let off_r = wrap_angle(new_pose.theta - guess.theta).abs();
        if !new_pose.is_finite() || off_t > p.max_correction_t || off_r > p.max_correction_theta {
            self.pose = guess;
            return Some(Reason::Diverged);
        }
        self.pose = new_pose;
        let small =
            |s: &Pose2| (s.x * s.x + s.y * s.y).sqrt() < p.eps_t && s.theta.abs() < p.eps_theta;
        if small(&step) {
            return Some(Reason::Converged);
        }
        // oscillation: the pose comes back to one it had two or more iterations ago
        let hl = self.history.len();
        let pose = self.pose;
        let back = hl >= 2
            && self.history[..hl - 1].iter().any(|h| {
                small(&Pose2::new(
                    pose.x - h.x,
                    pose.y - h.y,
                    wrap_angle(pose.theta - h.theta),
                ))
            });
        if back {
            // a limit cycle (the pair set flips at the threshold): settled when its steps are tiny
            let tiny = (step.x * step.x + step.y * step.y).sqrt() < 100.0 * p.eps_t
                && step.theta.abs() < 100.0 * p.eps_theta;
            return Some(if tiny {
                Reason::Converged
            } else {
                Reason::Oscillation
            });
        }
        self.history.push(pose);
        None
    }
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

    /// The recorded correspondences are the pairs the matcher kept: as many per iteration as its trace says
    /// it kept, as many at the end as the result's `n_valid`, each within the threshold, on valid rows, its
    /// distance the one the threshold judged; recording changes nothing else of the match, bit for bit.
    #[test]
    fn recorded_correspondences_are_the_kept_pairs() {
        let p = IcpParams::default();
        let model = Model::new(scan(3), &p);
        let data = scan(4);
        for v in crate::params::VARIANTS {
            let v = Variant::parse(v).unwrap();
            let g = Pose2::new(0.03, -0.02, 0.01);
            let plain = match_scans(&data, &model, v, &p, g, &mut Workspace::new());
            assert!(plain.correspondences.is_empty());
            let mut ws = Workspace::new();
            let fin = match_scans_recorded(&data, &model, v, &p, g, &mut ws, Record::Final);
            let all = match_scans_recorded(&data, &model, v, &p, g, &mut ws, Record::Iterations);
            for r in [&fin, &all] {
                assert_eq!(r.pose, plain.pose, "{v:?}");
                assert_eq!(
                    (r.reason, r.n_valid, r.trace.clone()),
                    (plain.reason, plain.n_valid, plain.trace.clone())
                );
            }
            let count = |r: &MatchResult, it: u32| {
                r.correspondences
                    .iter()
                    .filter(|c| c.iteration == it)
                    .count()
            };
            assert_eq!(count(&fin, 0), fin.n_valid as usize);
            assert_eq!(fin.correspondences.len(), fin.n_valid as usize);
            assert_eq!(count(&all, 0), all.n_valid as usize);
            for t in &all.trace {
                assert_eq!(
                    count(&all, t.iteration),
                    t.n_valid as usize,
                    "{v:?} iteration {}",
                    t.iteration
                );
            }
            let (s, c) = all.pose.theta.sin_cos();
            for k in all.correspondences.iter().filter(|k| k.iteration == 0) {
                assert!(k.dist <= all.dmax && k.dist.is_finite());
                assert!(data.rows.contains(&k.data_row) && model.scan.rows.contains(&k.model_row));
                let i = data.rows.iter().position(|&r| r == k.data_row).unwrap();
                let q = data.pts[i];
                let moved = [
                    c * q[0] - s * q[1] + all.pose.x,
                    s * q[0] + c * q[1] + all.pose.y,
                ];
                // the target is the point the distance is measured to (for plicp, the foot on the line)
                let d =
                    ((moved[0] - k.target[0]).powi(2) + (moved[1] - k.target[1]).powi(2)).sqrt();
                assert!((d - k.dist).abs() < 1e-9, "{v:?}: {d} against {}", k.dist);
            }
        }
        assert_eq!(Record::parse("iterations"), Some(Record::Iterations));
        assert_eq!(Record::parse("all"), None);
        assert!(Record::ALL
            .iter()
            .all(|r| Record::parse(r.name()) == Some(*r)));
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
