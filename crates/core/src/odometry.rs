//! Odometry over a whole log (scan k matched against scan k-1), and the streaming matcher for online use.
//!
//! The first guess of each pair follows `IcpParams::guess_policy`: the given guess (`encoder`), the previous
//! pair's estimate (`constant-velocity`), zero motion (`none`), or `robust`: the given guess, and only when
//! it and the constant-velocity prediction differ by more than `hypothesis_t` (m) or `hypothesis_theta`
//! (rad), also the prediction and zero motion (a given increment that disagrees with the prediction is
//! suspect: logged odometry that stalls, then jumps). Of the hypotheses matched, the result kept is a
//! converged one if any, the one with the most data points within `inlier_radius` of the model (the given
//! guess's result is kept unless another has more than `hypothesis_margin` of the data points more), then
//! the smaller residual. A pair where none converged keeps `converged = false` with its reason (failed).
//! Without given guesses, `robust` is `constant-velocity` (there is no given increment to check). Its
//! prediction is the previous pair's estimate when that pair converged with at least half of its data points
//! within `inlier_radius` of the model; after a pair that did not, there is none (the given guess, or zero
//! motion, is used alone).

use std::time::Instant;

use crate::icp::{match_scans, Hypothesis, MatchResult, Model, Workspace};
use crate::localmap::MapMatcher;
use crate::params::{GuessPolicy, IcpParams, MapPolicy, Variant};
use crate::scan::Scan;
use crate::se2::{wrap_angle, Pose2};

/// Poses of every scan (the first at the identity) and the result of every pair (k-1, k).
#[derive(Clone, Debug)]
pub struct Odometry {
    pub poses: Vec<Pose2>,
    pub results: Vec<MatchResult>,
}

/// Whether `a` is better than `b` by the robust policy's criterion: converged first; then more inliers,
/// by more than `margin` data points when `b` is the given guess's result (it is kept unless clearly beaten);
/// then the smaller residual.
fn better(a: &MatchResult, b: &MatchResult, margin: f64) -> bool {
    if a.converged != b.converged {
        return a.converged;
    }
    let m = if b.hypothesis == Hypothesis::Given {
        margin
    } else {
        0.0
    };
    let (ai, bi) = (a.inliers as f64, b.inliers as f64);
    if ai > bi + m {
        return true;
    }
    if b.hypothesis == Hypothesis::Given || ai < bi {
        return false;
    }
    // NaN residuals (no pairs) lose
    a.residual < b.residual || (b.residual.is_nan() && !a.residual.is_nan())
}

pub(crate) fn close(a: &Pose2, b: &Pose2, p: &IcpParams) -> bool {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt() <= p.hypothesis_t
        && wrap_angle(a.theta - b.theta).abs() <= p.hypothesis_theta
}

/// Whether a pair's estimate may predict the next under the robust policy: it converged with at least half of
/// its data points within `inlier_radius` of the model. A prediction from a wrong match would carry its error
/// into the next pair.
pub(crate) fn trusted(r: &MatchResult) -> bool {
    r.converged && 2 * r.inliers >= r.n_points
}

/// Match one pair by the guess policy: `given` the pair's own guess (None: zero motion), `prev` the previous
/// pair's estimate (None for the first pair).
pub fn match_pair(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    given: Option<Pose2>,
    prev: Option<Pose2>,
    ws: &mut Workspace,
) -> MatchResult {
    match_pair_in(data, model, variant, params, given, prev, None, ws)
}

/// As [`match_pair`] against a model held in another frame than the previous scan's: `base` is the pose of
/// the previous scan in the model's frame (None: the model is the previous scan). Every hypothesis is an
/// increment from the previous scan, matched from `base * hypothesis`, and the result is expressed as the
/// increment again ([`crate::localmap::to_increment`]): pose, guess, trace, H, eigenvectors, weak direction
/// and covariance in the previous scan's frame, as for a chained pair.
#[allow(clippy::too_many_arguments)]
pub fn match_pair_in(
    data: &Scan,
    model: &Model,
    variant: Variant,
    params: &IcpParams,
    given: Option<Pose2>,
    prev: Option<Pose2>,
    base: Option<Pose2>,
    ws: &mut Workspace,
) -> MatchResult {
    let prev = prev.filter(|g| g.is_finite());
    let policy = match (params.guess_policy, given) {
        // nothing given to check: the prediction is the only informed guess
        (GuessPolicy::Robust, None) => GuessPolicy::ConstantVelocity,
        (p, _) => p,
    };
    let given = given.filter(|g| g.is_finite()).unwrap_or(Pose2::IDENTITY);
    let spread = |a: &Pose2, b: &Pose2| {
        (
            ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt(),
            wrap_angle(a.theta - b.theta).abs(),
        )
    };
    let (st, sth) = prev.map_or((0.0, 0.0), |c| spread(&given, &c));
    let one = |g: Pose2, h: Hypothesis, ws: &mut Workspace| {
        let mut r = match base {
            None => match_scans(data, model, variant, params, g, ws),
            Some(b) => {
                let mut r = match_scans(data, model, variant, params, b.compose(&g), ws);
                crate::localmap::to_increment(&mut r, &b);
                r
            }
        };
        r.hypothesis = h;
        (r.spread_t, r.spread_theta) = (st, sth);
        r
    };
    match policy {
        GuessPolicy::Encoder => one(given, Hypothesis::Given, ws),
        GuessPolicy::None => one(Pose2::IDENTITY, Hypothesis::Zero, ws),
        GuessPolicy::ConstantVelocity => match prev {
            Some(c) => one(c, Hypothesis::ConstantVelocity, ws),
            None if policy == params.guess_policy => one(given, Hypothesis::Given, ws),
            None => one(given, Hypothesis::Zero, ws),
        },
        GuessPolicy::Robust => {
            let Some(cv) = prev.filter(|c| !close(&given, c, params)) else {
                return one(given, Hypothesis::Given, ws);
            };
            let mut best = one(given, Hypothesis::Given, ws);
            let mut total = best.time_us;
            let mut tried = 1;
            let mut poses = vec![best.pose];
            let zero = Pose2::IDENTITY;
            let zero_new = !close(&zero, &given, params) && !close(&zero, &cv, params);
            let extra = [
                (cv, Hypothesis::ConstantVelocity, true),
                (zero, Hypothesis::Zero, zero_new),
            ];
            for (g, h, go) in extra {
                if !go {
                    continue;
                }
                let r = one(g, h, ws);
                total += r.time_us;
                tried += 1;
                poses.push(r.pose);
                if better(&r, &best, params.hypothesis_margin * r.n_points as f64) {
                    best = r;
                }
            }
            best.hypotheses = tried;
            best.time_us = total;
            for q in &poses {
                let (dt, dth) = spread(&best.pose, q);
                best.hypothesis_diff_t = best.hypothesis_diff_t.max(dt);
                best.hypothesis_diff_theta = best.hypothesis_diff_theta.max(dth);
            }
            best
        }
    }
}

/// Match every scan against the one before it. `guesses[k-1]` is the given guess of scan k in the frame
/// of scan k-1 (identity when absent); the guess policy of `params` decides what is matched from (see the
/// module doc). `time_us` of a pair includes preparing its model scan.
pub fn odometry(
    scans: &[Scan],
    variant: Variant,
    params: &IcpParams,
    guesses: Option<&[Pose2]>,
) -> Odometry {
    odometry_with(scans, variant, params, guesses, None)
}

/// As [`odometry`], with `previous` the estimate of the pair before the first (a log matched in blocks
/// keeps its constant-velocity prediction across block boundaries).
pub fn odometry_with(
    scans: &[Scan],
    variant: Variant,
    params: &IcpParams,
    guesses: Option<&[Pose2]>,
    previous: Option<Pose2>,
) -> Odometry {
    let mut ws = Workspace::new();
    let mut poses = Vec::with_capacity(scans.len());
    let mut results: Vec<MatchResult> = Vec::with_capacity(scans.len().saturating_sub(1));
    if scans.is_empty() {
        return Odometry { poses, results };
    }
    if params.map == MapPolicy::Local {
        let mut m = MapMatcher::with_previous(variant, params.clone(), previous);
        for (k, s) in scans.iter().enumerate() {
            let given = if k == 0 {
                None
            } else {
                guesses.and_then(|g| g.get(k - 1).copied())
            };
            if let Some(r) = m.push(s, given, &mut ws) {
                results.push(r);
            }
            poses.push(m.pose());
        }
        return Odometry { poses, results };
    }
    poses.push(Pose2::IDENTITY);
    let mut model: Option<Model> = None;
    for k in 1..scans.len() {
        let t0 = Instant::now();
        // one model's buffers serve the whole log
        let model = match model.as_mut() {
            Some(m) => {
                m.rebuild(&scans[k - 1], params);
                m
            }
            None => model.insert(Model::new(scans[k - 1].clone(), params)),
        };
        let build_us = t0.elapsed().as_secs_f64() * 1e6;
        let given = guesses.and_then(|g| g.get(k - 1).copied());
        let prev = match results.last() {
            Some(r) => (params.guess_policy != GuessPolicy::Robust || trusted(r)).then_some(r.pose),
            None => previous,
        };
        let mut r = match_pair(&scans[k], model, variant, params, given, prev, &mut ws);
        r.time_us += build_us;
        let last = poses[k - 1];
        poses.push(last.compose(&r.pose));
        results.push(r);
    }
    Odometry { poses, results }
}

/// Online odometry: one scan in, the pose of that scan and the meta-data of its match out.
#[derive(Debug)]
pub struct StreamMatcher {
    pub variant: Variant,
    pub params: IcpParams,
    /// With `map = "local"`: the map matcher every scan goes to.
    map: Option<MapMatcher>,
    prev: Option<Model>,
    pose: Pose2,
    last: Option<Pose2>,
    count: usize,
    ws: Workspace,
}

impl StreamMatcher {
    pub fn new(variant: Variant, params: IcpParams) -> StreamMatcher {
        let map =
            (params.map == MapPolicy::Local).then(|| MapMatcher::new(variant, params.clone()));
        StreamMatcher {
            variant,
            params,
            map,
            prev: None,
            pose: Pose2::IDENTITY,
            last: None,
            count: 0,
            ws: Workspace::new(),
        }
    }

    /// Add a scan; returns its match against the previous scan, or against the local map with
    /// `map = "local"` (None for the first scan). The guess policy applies as in [`odometry`].
    pub fn push(&mut self, scan: Scan, guess: Option<Pose2>) -> Option<MatchResult> {
        if let Some(m) = self.map.as_mut() {
            let r = m.push(&scan, guess, &mut self.ws);
            (self.pose, self.count) = (m.pose(), m.count());
            return r;
        }
        let t0 = Instant::now();
        let out = self.prev.as_ref().map(|model| {
            let mut r = match_pair(
                &scan,
                model,
                self.variant,
                &self.params,
                guess,
                self.last,
                &mut self.ws,
            );
            self.pose = self.pose.compose(&r.pose);
            self.last =
                (self.params.guess_policy != GuessPolicy::Robust || trusted(&r)).then_some(r.pose);
            r.time_us = 0.0;
            r
        });
        self.prev = Some(Model::new(scan, &self.params));
        self.count += 1;
        out.map(|mut r| {
            r.time_us = t0.elapsed().as_secs_f64() * 1e6;
            r
        })
    }

    /// Pose of the latest scan in the frame of the first.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Number of scans pushed so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Forget the previous scan (or the map) and restart at the identity.
    pub fn reset(&mut self) {
        if let Some(m) = self.map.as_mut() {
            m.reset();
        }
        self.prev = None;
        self.pose = Pose2::IDENTITY;
        self.last = None;
        self.count = 0;
    }
}
