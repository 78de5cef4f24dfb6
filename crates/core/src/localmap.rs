//! Odometry against a local map of keyframes (`map = "local"`, docs/algorithms.md section 5.5).
//!
//! A scan becomes a keyframe when the robot has moved farther than `keyframe_distance` or turned more than
//! `keyframe_angle` since the last keyframe (the first scan is one). A keyframe keeps its points in its own
//! sensor frame with the surface links and normals of its own scan ([`Surfaces`]: the point-to-line and
//! interpolating associations keep using real neighbours along one scan, never points of two scans sorted
//! together), and its pose in the frame of the first scan. The stored keyframes are bounded in number
//! (`map_capacity`, the one farthest from the robot dropped first); none is dropped for its age, so that a
//! robot coming back to a place matches against what it mapped there before.
//!
//! At every new keyframe the model is chosen again: the stored keyframes whose pose lies within `map_radius`
//! of the robot's, at most `map_keyframes` of them (the nearest), their points laid end to end in the frame of
//! the new keyframe, each keyframe's last link cut, and one nearest-neighbour index built over them. Between
//! keyframes the model does not change, so a match costs its search over a larger point set only.
//!
//! Each scan is matched against the model from the guesses of the guess policy, which are increments from the
//! previous scan as in chained odometry ([`crate::odometry::match_pair_in`]); the result is expressed in the
//! previous scan's frame ([`to_increment`]), so that every field of [`MatchResult`] and of its trace reads as
//! for a chained pair.
//!
//! Those matches make the map track, on which keyframes are placed. The pose given out follows the chained
//! match against the previous scan and is pulled `map_gain` of the way to the map track at every scan
//! ([`MapMatcher::push`]): locally the smoothness of consecutive scans, over a path the map's bound on the drift.

use std::time::Instant;

use crate::icp::{MatchResult, Model, Workspace};
use crate::linalg::M3;
use crate::nn::{NnIndex, NnMethod};
use crate::odometry::{close, match_pair, match_pair_in, trusted};
use crate::params::{GuessPolicy, IcpParams, Variant};
use crate::scan::{Scan, Surfaces};
use crate::se2::{wrap_angle, Pose2};

/// One keyframe: a scan's points in its own frame, its surfaces, and its pose.
#[derive(Clone, Debug)]
pub struct Keyframe {
    /// Index of the scan (0-based, in the order pushed).
    pub scan: usize,
    /// Pose of the keyframe's sensor in the frame of the first scan.
    pub pose: Pose2,
    /// Valid points in the keyframe's own frame (sweep by sweep for an interlaced scanner).
    pub pts: Vec<[f64; 2]>,
    rows: Vec<u32>,
    link: Vec<bool>,
    normals: Vec<[f64; 2]>,
    max_link: f64,
    resolution: f64,
    angle_step: f64,
}

impl Keyframe {
    fn new(scan: &Scan, index: usize, pose: Pose2, p: &IcpParams) -> Keyframe {
        let mut own = Scan {
            pts: Vec::new(),
            rows: Vec::new(),
            n_rows: 0,
            resolution: 0.0,
            angle_step: 0.0,
            bearing: Vec::new(),
        };
        let s = if p.sweeps > 1 {
            scan.by_sweep_into(p.sweeps, &mut own);
            &own
        } else {
            scan
        };
        let surf = Surfaces::new_swept(
            s,
            p.gap_min,
            p.gap_ratio,
            p.gap_holes,
            p.normal_window,
            p.sweeps,
        );
        Keyframe {
            scan: index,
            pose,
            pts: s.pts.clone(),
            rows: s.rows.clone(),
            link: surf.link,
            normals: surf.normals,
            max_link: surf.max_link,
            resolution: s.resolution,
            angle_step: s.angle_step,
        }
    }

    fn len(&self) -> usize {
        self.pts.len()
    }
}

fn dist(a: &Pose2, b: &Pose2) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

/// The nearest-neighbour search of a map's model: the angular walk assumes one viewpoint for all points (a
/// merged map has many, and the walk would cross every keyframe's points at a bearing), so `angular` is
/// served by the uniform grid; any other method is used as chosen.
pub fn map_search(p: &IcpParams) -> NnMethod {
    match p.nn_search {
        NnMethod::Angular => NnMethod::Grid,
        m => m,
    }
}

/// The cells of `map_spacing` (m) over the model's points (none when it is 0): a cell holding points of one
/// keyframe takes none of a keyframe after it (farther from the robot). At most 4 million cells (coarser
/// beyond).
struct Thinning {
    x0: f64,
    y0: f64,
    h: f64,
    nx: usize,
    ny: usize,
}

impl Thinning {
    fn new(moved: &[(usize, Vec<[f64; 2]>, f64, f64)], spacing: f64) -> Thinning {
        let mut t = Thinning {
            x0: f64::INFINITY,
            y0: f64::INFINITY,
            h: spacing,
            nx: 0,
            ny: 0,
        };
        let (mut hx, mut hy) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for q in moved.iter().flat_map(|m| m.1.iter()) {
            t.x0 = t.x0.min(q[0]);
            t.y0 = t.y0.min(q[1]);
            hx = hx.max(q[0]);
            hy = hy.max(q[1]);
        }
        if spacing > 0.0 && t.x0.is_finite() {
            while ((hx - t.x0) / t.h + 1.0) * ((hy - t.y0) / t.h + 1.0) > 4e6 {
                t.h *= 1.5;
            }
            t.nx = ((hx - t.x0) / t.h) as usize + 1;
            t.ny = ((hy - t.y0) / t.h) as usize + 1;
        }
        t
    }

    fn cells(&self) -> usize {
        self.nx * self.ny
    }

    fn cell(&self, q: &[f64; 2]) -> usize {
        let cx = (((q[0] - self.x0) / self.h) as usize).min(self.nx - 1);
        let cy = (((q[1] - self.y0) / self.h) as usize).min(self.ny - 1);
        cy * self.nx + cx
    }
}

/// The local map: the stored keyframes, and the model made of those near the robot.
#[derive(Clone, Debug, Default)]
pub struct LocalMap {
    keyframes: Vec<Keyframe>,
    /// Indices into `keyframes` of the model's keyframes, nearest first.
    active: Vec<usize>,
    /// Pose of the model's frame (the newest keyframe) in the frame of the first scan.
    anchor: Pose2,
    model: Option<Model>,
    /// The newest keyframe's pose (the keyframe rule measures from it).
    last: Option<Pose2>,
}

impl LocalMap {
    pub fn new() -> LocalMap {
        LocalMap::default()
    }

    /// The stored keyframes (in the order inserted, less those dropped).
    pub fn keyframes(&self) -> &[Keyframe] {
        &self.keyframes
    }

    /// Scan indices of the model's keyframes, nearest to the robot first.
    pub fn active_scans(&self) -> Vec<usize> {
        self.active
            .iter()
            .map(|&i| self.keyframes[i].scan)
            .collect()
    }

    /// The model (None before the first keyframe) and the pose of its frame.
    pub fn model(&self) -> Option<(&Model, Pose2)> {
        self.model.as_ref().map(|m| (m, self.anchor))
    }

    /// Whether a scan at `pose` is a keyframe by the rule of `p`.
    pub fn is_keyframe(&self, pose: &Pose2, p: &IcpParams) -> bool {
        match &self.last {
            None => true,
            Some(l) => {
                dist(l, pose) > p.keyframe_distance
                    || wrap_angle(pose.theta - l.theta).abs() > p.keyframe_angle
            }
        }
    }

    /// Add `scan` (the `index`-th) at `pose` as a keyframe, drop the farthest beyond the capacity, and choose
    /// and build the model around it.
    pub fn insert(&mut self, scan: &Scan, index: usize, pose: Pose2, p: &IcpParams) {
        self.keyframes.push(Keyframe::new(scan, index, pose, p));
        self.last = Some(pose);
        while self.keyframes.len() > p.map_capacity.max(1) {
            // the newest (at the robot) is never the farthest unless it is alone
            let far = (0..self.keyframes.len() - 1).max_by(|&a, &b| {
                dist(&self.keyframes[a].pose, &pose)
                    .total_cmp(&dist(&self.keyframes[b].pose, &pose))
            });
            match far {
                Some(i) => {
                    self.keyframes.remove(i);
                }
                None => break,
            }
        }
        let newest = self.keyframes.len() - 1;
        let mut near: Vec<(f64, usize)> = self
            .keyframes
            .iter()
            .enumerate()
            .filter_map(|(i, k)| {
                let d = dist(&k.pose, &pose);
                (i == newest || d <= p.map_radius)
                    .then_some((if i == newest { -1.0 } else { d }, i))
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
        near.truncate(p.map_keyframes.max(1));
        self.active = near.into_iter().map(|x| x.1).collect();
        self.anchor = pose;
        self.build(p);
    }

    fn build(&mut self, p: &IcpParams) {
        let n: usize = self.active.iter().map(|&i| self.keyframes[i].len()).sum();
        let mut pts = Vec::with_capacity(n);
        let mut rows = Vec::with_capacity(n);
        let mut link = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(n);
        let mut max_link = 0.0f64;
        let inv = self.anchor.inverse();
        // the keyframes' points in the model frame
        let moved: Vec<(usize, Vec<[f64; 2]>, f64, f64)> = self
            .active
            .iter()
            .map(|&i| {
                let kf = &self.keyframes[i];
                let t = inv.compose(&kf.pose);
                let (s, c) = t.theta.sin_cos();
                (i, kf.pts.iter().map(|q| t.apply(*q)).collect(), s, c)
            })
            .collect();
        let thin = Thinning::new(&moved, p.map_spacing);
        let mut occupied = vec![false; thin.cells()];
        let mut mine: Vec<usize> = Vec::new();
        for (i, v, s, c) in &moved {
            let kf = &self.keyframes[*i];
            let start = pts.len();
            let mut prev_kept = false;
            mine.clear();
            for (k, q) in v.iter().enumerate() {
                // map_spacing: a cell already holding a nearer keyframe's points takes none of this one's
                let covered = thin.cells() > 0 && {
                    let ci = thin.cell(q);
                    mine.push(ci);
                    occupied[ci]
                };
                if covered {
                    // no link across a dropped point
                    if prev_kept {
                        if let Some(l) = link.last_mut() {
                            *l = false;
                        }
                    }
                    prev_kept = false;
                    continue;
                }
                let w = kf.normals[k];
                pts.push(*q);
                normals.push([c * w[0] - s * w[1], s * w[0] + c * w[1]]);
                link.push(kf.link[k]);
                rows.push(kf.rows[k]);
                prev_kept = true;
            }
            for &ci in &mine {
                occupied[ci] = true;
            }
            // one keyframe's last point is no neighbour of the next keyframe's first
            if pts.len() > start {
                if let Some(l) = link.last_mut() {
                    *l = false;
                }
            }
            max_link = max_link.max(kf.max_link);
        }
        let method = map_search(p);
        let bearing: Vec<f64> = if method == NnMethod::Angular {
            pts.iter().map(|q| q[1].atan2(q[0])).collect()
        } else {
            Vec::new()
        };
        let newest = self.keyframes.last();
        let scan = Scan {
            n_rows: pts.len(),
            resolution: newest.map_or(0.0, |k| k.resolution),
            angle_step: newest.map_or(0.0, |k| k.angle_step),
            pts,
            rows,
            bearing,
        };
        let index = NnIndex::build_with_bearings(&scan.pts, Some(&scan.bearing), method);
        self.model = Some(Model {
            scan,
            surf: Surfaces::from_parts(link, normals, max_link),
            index,
        });
    }
}

/// `J M J^T` with `J = diag(R, 1)`, `R` the rotation by `(s, c)`.
fn rotate_m3(m: &M3, s: f64, c: f64) -> M3 {
    let j = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    let mut jm = [[0.0; 3]; 3];
    for r in 0..3 {
        for q in 0..3 {
            jm[r][q] = (0..3).map(|k| j[r][k] * m[k][q]).sum();
        }
    }
    let mut out = [[0.0; 3]; 3];
    for r in 0..3 {
        for q in 0..3 {
            out[r][q] = (0..3).map(|k| jm[r][k] * j[q][k]).sum();
        }
    }
    out
}

/// Express a match made in a model frame as the increment from the previous scan, `base` being the previous
/// scan's pose in the model frame: every pose `X` becomes `inverse(base) * X`, a change of frame whose
/// Jacobian `J = diag(R(-base.theta), 1)` is orthogonal, so steps and vectors rotate, H and the covariance
/// become `J M J^T`, the eigenvectors `J V` (eigenvalues and condition number unchanged), and the weak
/// direction `J w` (its largest component made positive again, as the diagnostics give it).
pub fn to_increment(r: &mut MatchResult, base: &Pose2) {
    let inv = base.inverse();
    let (s, c) = inv.theta.sin_cos();
    let rot = |x: f64, y: f64| (c * x - s * y, s * x + c * y);
    r.pose = inv.compose(&r.pose);
    r.guess = inv.compose(&r.guess);
    for rec in &mut r.trace {
        rec.pose = inv.compose(&rec.pose);
        let (x, y) = rot(rec.step.x, rec.step.y);
        rec.step = Pose2::new(x, y, rec.step.theta);
    }
    r.hessian = rotate_m3(&r.hessian, s, c);
    r.covariance = rotate_m3(&r.covariance, s, c);
    let [v0, v1, _] = r.eigenvectors;
    for (q, (a, b)) in v0.iter().zip(&v1).enumerate() {
        let (x, y) = rot(*a, *b);
        r.eigenvectors[0][q] = x;
        r.eigenvectors[1][q] = y;
    }
    let (x, y) = rot(r.weak[0], r.weak[1]);
    let mut weak = [x, y, r.weak[2]];
    let imax = (0..3)
        .max_by(|&a, &b| weak[a].abs().total_cmp(&weak[b].abs()))
        .unwrap_or(0);
    if weak[imax] < 0.0 {
        weak = [-weak[0], -weak[1], -weak[2]];
    }
    r.weak = weak;
}

/// Online odometry against a local map: one scan in, its match against the map out (as the increment from
/// the previous scan), the map updated.
#[derive(Clone, Debug)]
pub struct MapMatcher {
    pub variant: Variant,
    pub params: IcpParams,
    pub map: LocalMap,
    /// The map track: the pose at which keyframes are placed.
    track: Pose2,
    /// The estimate given out: the chained motion pulled `map_gain` of the way to the map track.
    pose: Pose2,
    last: Option<Pose2>,
    count: usize,
    /// The previous scan, matched against when the map match is in doubt.
    prev: Option<Scan>,
    prev_model: Option<Model>,
}

/// One scan's match on the map: the map's model, the map frame's `base` (the current pose in the frame of
/// the map's anchor), the pair's guesses.
struct Attempt<'a> {
    scan: &'a Scan,
    model: &'a Model,
    variant: Variant,
    params: &'a IcpParams,
    guess: Option<Pose2>,
    last: Option<Pose2>,
    base: Pose2,
}

/// The previous scan's model, rebuilt in place (its buffers kept across scans).
fn previous_model<'m>(prev: &Scan, slot: &'m mut Option<Model>, p: &IcpParams) -> &'m Model {
    match slot {
        Some(m) => {
            m.rebuild(prev, p);
            m
        }
        None => slot.insert(Model::new(prev.clone(), p)),
    }
}

/// `a` moved by the share `w` of the way to `b` (translation and rotation; the angle the short way round).
fn toward(a: &Pose2, b: &Pose2, w: f64) -> Pose2 {
    Pose2::new(
        a.x + w * (b.x - a.x),
        a.y + w * (b.y - a.y),
        wrap_angle(a.theta + w * wrap_angle(b.theta - a.theta)),
    )
}

impl Attempt<'_> {
    /// The motion decided on the previous scan as in chained odometry, then refined on the map from there;
    /// the refinement kept when it is trusted and within hypothesis_t / hypothesis_theta of the chained
    /// estimate (within `gate` when the gate raised the doubt). `first` is the map's own match when there
    /// was one (its time counts); the map's match is one more hypothesis of the result. Returns the result
    /// and the chained match.
    fn on_previous(
        &self,
        prev: &Scan,
        prev_model: &mut Option<Model>,
        first: Option<MatchResult>,
        gate: Option<&IcpParams>,
        ws: &mut Workspace,
    ) -> (MatchResult, MatchResult) {
        let p = self.params;
        let pm = previous_model(prev, prev_model, p);
        let c = match_pair(self.scan, pm, self.variant, p, self.guess, self.last, ws);
        let single = IcpParams {
            guess_policy: GuessPolicy::Encoder,
            ..p.clone()
        };
        let mut m = match_pair_in(
            self.scan,
            self.model,
            self.variant,
            &single,
            Some(c.pose),
            None,
            Some(self.base),
            ws,
        );
        let keep_map = trusted(&m) && close(&m.pose, &c.pose, gate.unwrap_or(p));
        let spent = first.map_or(0.0, |r| r.time_us) + c.time_us + m.time_us;
        let m_pose = m.pose;
        let mut r = if keep_map {
            m.guess = c.guess;
            m
        } else {
            c.clone()
        };
        (r.hypothesis, r.hypotheses) = (c.hypothesis, c.hypotheses + 1);
        (r.spread_t, r.spread_theta) = (c.spread_t, c.spread_theta);
        // how far the kept result lies from the others
        let (dt, dth) = (
            ((m_pose.x - c.pose.x).powi(2) + (m_pose.y - c.pose.y).powi(2)).sqrt(),
            crate::se2::wrap_angle(m_pose.theta - c.pose.theta).abs(),
        );
        r.hypothesis_diff_t = c.hypothesis_diff_t.max(dt);
        r.hypothesis_diff_theta = c.hypothesis_diff_theta.max(dth);
        r.time_us = spent;
        (r, c)
    }
}

impl MapMatcher {
    pub fn new(variant: Variant, params: IcpParams) -> MapMatcher {
        MapMatcher {
            variant,
            params,
            map: LocalMap::new(),
            track: Pose2::IDENTITY,
            pose: Pose2::IDENTITY,
            last: None,
            count: 0,
            prev: None,
            prev_model: None,
        }
    }

    /// As [`MapMatcher::new`], with `previous` the estimate of the pair before the first scan pushed (its
    /// constant-velocity prediction).
    pub fn with_previous(
        variant: Variant,
        params: IcpParams,
        previous: Option<Pose2>,
    ) -> MapMatcher {
        let mut m = MapMatcher::new(variant, params);
        m.last = previous;
        m
    }

    /// Add a scan with its given guess (the increment from the previous scan; None: zero motion); returns its
    /// match (None for the first scan). `time_us` includes the map's update after the match.
    pub fn push(
        &mut self,
        scan: &Scan,
        guess: Option<Pose2>,
        ws: &mut Workspace,
    ) -> Option<MatchResult> {
        let t0 = Instant::now();
        let index = self.count;
        self.count += 1;
        let Some((mut r, c)) = self.match_on_map(scan, guess, ws) else {
            self.map.insert(scan, index, self.track, &self.params);
            self.prev = Some(scan.clone());
            return None;
        };
        self.prev = Some(scan.clone());
        self.track = self.track.compose(&r.pose);
        self.last =
            (self.params.guess_policy != GuessPolicy::Robust || trusted(&r)).then_some(r.pose);
        if self.map.is_keyframe(&self.track, &self.params) {
            self.map.insert(scan, index, self.track, &self.params);
        }
        let motion = match &c {
            Some(c) if trusted(c) => &c.pose,
            _ => &r.pose,
        };
        let out = toward(
            &self.pose.compose(motion),
            &self.track,
            self.params.map_gain,
        );
        r.pose = self.pose.inverse().compose(&out);
        self.pose = out;
        r.time_us = t0.elapsed().as_secs_f64() * 1e6;
        Some(r)
    }

    /// The scan's match on the map and the chained match on the previous scan when one was made (needed for
    /// the output unless map_gain is 1); None while the map is empty.
    fn match_on_map(
        &mut self,
        scan: &Scan,
        guess: Option<Pose2>,
        ws: &mut Workspace,
    ) -> Option<(MatchResult, Option<MatchResult>)> {
        let (model, anchor) = self.map.model()?;
        let base = anchor.inverse().compose(&self.track);
        let p = &self.params;
        // the robust policy's guesses disagree (it would match every hypothesis): decided on the previous scan
        // below without matching them on the map first
        let cv = self.last.filter(|c| c.is_finite());
        let given = guess.map(|g| if g.is_finite() { g } else { Pose2::IDENTITY });
        let disagree = p.guess_policy == GuessPolicy::Robust
            && given.is_some_and(|g| cv.is_some_and(|c| !close(&g, &c, p)));
        let first = (!disagree).then(|| {
            match_pair_in(
                scan,
                model,
                self.variant,
                p,
                guess,
                self.last,
                Some(base),
                ws,
            )
        });
        // the match is in doubt when the guesses disagreed (robust policy), when it keeps fewer than half of the
        // points within inlier_radius, or when it moved the estimate farther than map_gate_t / map_gate_theta
        // from the first guess: the motion is then decided on the previous scan as in chained odometry (a
        // dense map has inliers near every wall, which tells hypotheses apart less well, and a map can hold an
        // estimate back along a corridor), and refined on the map from there; the refinement is kept when it
        // is trusted and within hypothesis_t / hypothesis_theta of the chained estimate (within the map gate
        // when the gate raised the doubt)
        let gate = IcpParams {
            hypothesis_t: p.map_gate_t,
            hypothesis_theta: p.map_gate_theta,
            ..p.clone()
        };
        let start = guess.or(self.last).unwrap_or(Pose2::IDENTITY);
        let moved = first
            .as_ref()
            .is_some_and(|r| !close(&r.pose, &start, &gate));
        let prev = self
            .prev
            .as_ref()
            .expect("a previous scan when the map has a model");
        let (r, chained) = match first {
            Some(r) if trusted(&r) && !moved => (r, None),
            first => {
                let attempt = Attempt {
                    scan,
                    model,
                    variant: self.variant,
                    params: p,
                    guess,
                    last: self.last,
                    base,
                };
                let (r, c) = attempt.on_previous(
                    prev,
                    &mut self.prev_model,
                    first,
                    moved.then_some(&gate),
                    ws,
                );
                (r, Some(c))
            }
        };
        // the estimate given out follows the chained motion, pulled map_gain of the way to the map track
        let c = match chained {
            Some(c) => Some(c),
            // map_gain 1 gives out the map track itself: no chained match needed
            None if p.map_gain < 1.0 => {
                let pm = previous_model(prev, &mut self.prev_model, p);
                Some(match_pair(scan, pm, self.variant, p, guess, self.last, ws))
            }
            None => None,
        };
        Some((r, c))
    }

    /// Pose of the latest scan in the frame of the first (the estimate given out).
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Number of scans pushed so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Forget the map and restart at the identity.
    pub fn reset(&mut self) {
        self.map = LocalMap::new();
        self.track = Pose2::IDENTITY;
        self.pose = Pose2::IDENTITY;
        self.last = None;
        self.count = 0;
        self.prev = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::icp::match_scans;
    use crate::odometry::odometry;

    /// A closed room of 8 x 6 m with a pillar, seen by a 360-beam scanner at `pose` (ray casting).
    fn room_scan(pose: Pose2) -> Scan {
        let walls: Vec<([f64; 2], [f64; 2])> = vec![
            ([-4.0, -3.0], [4.0, -3.0]),
            ([4.0, -3.0], [4.0, 3.0]),
            ([4.0, 3.0], [-4.0, 3.0]),
            ([-4.0, 3.0], [-4.0, -3.0]),
            ([1.0, 0.5], [1.6, 0.5]),
            ([1.6, 0.5], [1.6, 1.3]),
            ([1.6, 1.3], [1.0, 1.3]),
            ([1.0, 1.3], [1.0, 0.5]),
        ];
        let n = 360;
        let step = 2.0 * std::f64::consts::PI / n as f64;
        let ranges: Vec<f64> = (0..n)
            .map(|j| {
                let a = pose.theta - std::f64::consts::PI + step * j as f64;
                let d = [a.cos(), a.sin()];
                let mut best = f64::INFINITY;
                for (p, q) in &walls {
                    let e = [q[0] - p[0], q[1] - p[1]];
                    let w = [p[0] - pose.x, p[1] - pose.y];
                    let den = d[0] * e[1] - d[1] * e[0];
                    if den.abs() < 1e-12 {
                        continue;
                    }
                    let t = (w[0] * e[1] - w[1] * e[0]) / den;
                    let u = (w[0] * d[1] - w[1] * d[0]) / den;
                    if t > 0.0 && (0.0..=1.0).contains(&u) {
                        best = best.min(t);
                    }
                }
                best
            })
            .collect();
        Scan::from_polar(&ranges, -std::f64::consts::PI, step, 0.05, 30.0).unwrap()
    }

    fn local() -> IcpParams {
        IcpParams {
            map: crate::params::MapPolicy::Local,
            keyframe_distance: 0.3,
            keyframe_angle: 0.25,
            map_radius: 1.0,
            map_keyframes: 3,
            map_capacity: 6,
            map_spacing: 0.0,
            ..IcpParams::default()
        }
    }

    /// A path out and back along x: poses every 0.1 m, then the same way back.
    fn path() -> Vec<Pose2> {
        let mut v: Vec<Pose2> = (0..=20)
            .map(|k| Pose2::new(-2.0 + 0.1 * k as f64, -1.0, 0.0))
            .collect();
        let back: Vec<Pose2> = v.iter().rev().skip(1).copied().collect();
        v.extend(back);
        v
    }

    /// The keyframe rule: a keyframe at the first scan, then whenever the robot has moved more than
    /// keyframe_distance (or turned more than keyframe_angle) since the last one, and not otherwise.
    #[test]
    fn keyframe_rule() {
        let p = local();
        let mut m = LocalMap::new();
        let s = room_scan(Pose2::IDENTITY);
        assert!(m.is_keyframe(&Pose2::IDENTITY, &p));
        m.insert(&s, 0, Pose2::IDENTITY, &p);
        assert!(!m.is_keyframe(&Pose2::new(0.29, 0.0, 0.0), &p));
        assert!(m.is_keyframe(&Pose2::new(0.31, 0.0, 0.0), &p));
        assert!(!m.is_keyframe(&Pose2::new(0.0, 0.0, 0.24), &p));
        assert!(m.is_keyframe(&Pose2::new(0.0, 0.0, -0.26), &p));
        m.insert(&s, 1, Pose2::new(0.31, 0.0, 0.0), &p);
        // measured from the newest keyframe
        assert!(!m.is_keyframe(&Pose2::new(0.5, 0.0, 0.0), &p));
    }

    /// The model holds the keyframes within map_radius of the robot, at most map_keyframes of them, the
    /// stored ones at most map_capacity (the farthest dropped); each keyframe's surfaces are its own (the
    /// links between two keyframes cut).
    #[test]
    fn radius_and_memory_bounds() {
        let p = local();
        let mut m = LocalMap::new();
        for k in 0..10 {
            let pose = Pose2::new(-2.0 + 0.4 * k as f64, -1.0, 0.0);
            m.insert(&room_scan(pose), k, pose, &p);
            let (model, anchor) = m.model().unwrap();
            assert_eq!(anchor, pose);
            for (i, kf) in m.keyframes().iter().enumerate() {
                let _ = i;
                let d = dist(&kf.pose, &pose);
                let in_model = m.active_scans().contains(&kf.scan);
                assert!(!in_model || d <= p.map_radius, "scan {} at {d} m", kf.scan);
            }
            assert!(m.active_scans().len() <= p.map_keyframes);
            assert_eq!(
                m.active_scans()[0],
                k,
                "the newest keyframe is in the model"
            );
            assert!(m.keyframes().len() <= p.map_capacity);
            let n: usize = m
                .active_scans()
                .iter()
                .map(|s| m.keyframes().iter().find(|k| k.scan == *s).unwrap().len())
                .sum();
            assert_eq!(model.scan.len(), n);
            // the last point of each keyframe is not linked to the next one's first
            let mut at = 0;
            for s in m.active_scans() {
                at += m.keyframes().iter().find(|k| k.scan == s).unwrap().len();
                assert!(!model.surf.link[at - 1]);
            }
        }
        // ten keyframes 0.4 m apart, capacity 6: the four farthest from the robot (the first four) dropped
        let kept: Vec<usize> = m.keyframes().iter().map(|k| k.scan).collect();
        assert_eq!(kept, vec![4, 5, 6, 7, 8, 9]);
        // radius 1 m around x = 1.6: keyframes at 1.2 and 0.8 (and 1.6 itself); 0.4 is 1.2 m away
        assert_eq!(m.active_scans(), vec![9, 8, 7]);
    }

    /// map_spacing: overlapping keyframes leave fewer points in the model, every kept point of the newest
    /// keyframe stays (it is the nearest), and no linked segment spans a dropped point.
    #[test]
    fn spacing_thins_the_overlap() {
        let p0 = local();
        let p = IcpParams {
            map_spacing: 0.05,
            ..local()
        };
        let (mut full, mut thin) = (LocalMap::new(), LocalMap::new());
        for k in 0..4 {
            let pose = Pose2::new(-2.0 + 0.2 * k as f64, -1.0, 0.05 * k as f64);
            let s = room_scan(pose);
            full.insert(&s, k, pose, &p0);
            thin.insert(&s, k, pose, &p);
        }
        let (mf, _) = full.model().unwrap();
        let (mt, _) = thin.model().unwrap();
        let newest = thin.keyframes().last().unwrap().len();
        assert!(mt.scan.len() < mf.scan.len() && mt.scan.len() >= newest);
        assert_eq!(&mt.scan.pts[..newest], &mf.scan.pts[..newest]);
        for (k, l) in mt.surf.link.iter().enumerate() {
            if *l {
                let d = ((mt.scan.pts[k + 1][0] - mt.scan.pts[k][0]).powi(2)
                    + (mt.scan.pts[k + 1][1] - mt.scan.pts[k][1]).powi(2))
                .sqrt();
                assert!(d <= mt.surf.max_link + 1e-12, "link {k} spans {d} m");
            }
        }
    }

    /// A robot driving out and back: on the way back the model holds the keyframes of the way out (kept
    /// across the revisit, not dropped for their age), and the odometry follows the path.
    #[test]
    fn revisit_keeps_the_map() {
        let p = IcpParams {
            map_capacity: 100,
            map_keyframes: 10,
            ..local()
        };
        let v = crate::params::Variant::parse("plicp-at").unwrap();
        let poses = path();
        let mut mm = MapMatcher::new(v, p.clone());
        let mut ws = Workspace::new();
        for (k, q) in poses.iter().enumerate() {
            let s = room_scan(*q);
            let r = mm.push(&s, None, &mut ws);
            if let Some(r) = r {
                assert!(r.converged, "scan {k}: {:?}", r.reason);
            }
            if k == poses.len() - 1 {
                // back at the start: the model's keyframes include those from the way out
                let act = mm.map.active_scans();
                assert!(act.iter().any(|&s| s <= 3), "{act:?}");
            }
        }
        let end = mm.pose();
        let truth = poses[0].inverse().compose(poses.last().unwrap());
        assert!(dist(&end, &truth) < 0.02, "{end:?}");
        // odometry() with the map gives the same poses as the streaming matcher
        let scans: Vec<Scan> = poses.iter().map(|q| room_scan(*q)).collect();
        let o = odometry(&scans, v, &p, None);
        assert_eq!(o.poses.len(), scans.len());
        assert!(dist(o.poses.last().unwrap(), &end) < 1e-12);
    }

    /// The estimate given out follows the chained motion and is pulled map_gain of the way to the map
    /// track: with map_gain 0 it is chained odometry (the same poses as without a map), with map_gain 1 it is
    /// the map track (every keyframe sits at the pose given out for its scan), and with a share between the
    /// two it ends between them.
    #[test]
    fn map_gain_blends_the_chain_and_the_map() {
        let v = crate::params::Variant::parse("plicp-at").unwrap();
        let base = IcpParams {
            guess_policy: GuessPolicy::Encoder,
            ..local()
        };
        let poses = path();
        let scans: Vec<Scan> = poses.iter().map(|q| room_scan(*q)).collect();
        // a guess that is off by a steady bias, as a wheel odometry would be
        let guesses: Vec<Pose2> = poses
            .windows(2)
            .map(|w| {
                w[0].inverse()
                    .compose(&w[1])
                    .compose(&Pose2::new(0.01, -0.005, 0.004))
            })
            .collect();
        let run = |gain: f64| {
            let p = IcpParams {
                map_gain: gain,
                ..base.clone()
            };
            let mut mm = MapMatcher::new(v, p);
            let mut ws = Workspace::new();
            let mut out = vec![Pose2::IDENTITY];
            for (k, s) in scans.iter().enumerate() {
                if mm
                    .push(s, (k > 0).then(|| guesses[k - 1]), &mut ws)
                    .is_some()
                {
                    out.push(mm.pose());
                }
            }
            (out, mm)
        };
        let chained_params = IcpParams {
            map: crate::params::MapPolicy::None,
            ..base.clone()
        };
        let chained = odometry(&scans, v, &chained_params, Some(&guesses));
        let (g0, _) = run(0.0);
        for (a, b) in g0.iter().zip(&chained.poses) {
            assert!(
                dist(a, b) < 1e-9 && (a.theta - b.theta).abs() < 1e-9,
                "{a:?} {b:?}"
            );
        }
        let (g1, m1) = run(1.0);
        for kf in m1.map.keyframes() {
            let q = g1[kf.scan];
            assert!(dist(&kf.pose, &q) < 1e-12 && (kf.pose.theta - q.theta).abs() < 1e-12);
        }
        let (gh, _) = run(0.5);
        let (a, b, h) = (g0.last().unwrap(), g1.last().unwrap(), gh.last().unwrap());
        let (lo, hi) = (a.x.min(b.x) - 1e-3, a.x.max(b.x) + 1e-3);
        assert!(h.x >= lo && h.x <= hi, "{a:?} {b:?} {h:?}");
    }

    /// A match made in another frame and expressed as an increment equals the match made in the previous
    /// scan's frame: same pose, trace, eigenvalues; H, covariance and the weak direction rotated.
    #[test]
    fn increment_frame_is_the_chained_frame() {
        let p = IcpParams::default();
        let v = crate::params::Variant::parse("plicp-at").unwrap();
        let a = room_scan(Pose2::new(-1.0, -1.0, 0.1));
        let b = room_scan(Pose2::new(-0.9, -1.05, 0.13));
        let model = Model::new(a.clone(), &p);
        let g = Pose2::new(0.08, -0.03, 0.02);
        let direct = match_scans(&b, &model, v, &p, g, &mut Workspace::new());
        // the same model scan placed in a frame where the previous scan sits at `base`
        let base = Pose2::new(0.7, -0.4, 0.9);
        let moved = Scan::from_xy(&a.pts.iter().map(|q| base.apply(*q)).collect::<Vec<_>>());
        let mut surf = Surfaces::new(&a, p.gap_min, p.gap_ratio, p.gap_holes, p.normal_window);
        let (s, c) = base.theta.sin_cos();
        for nrm in &mut surf.normals {
            *nrm = [c * nrm[0] - s * nrm[1], s * nrm[0] + c * nrm[1]];
        }
        let index = NnIndex::build(&moved.pts, NnMethod::KdTree);
        let framed = Model {
            scan: moved,
            surf,
            index,
        };
        let mut r = match_scans(&b, &framed, v, &p, base.compose(&g), &mut Workspace::new());
        to_increment(&mut r, &base);
        let close = |x: f64, y: f64| (x - y).abs() < 1e-7;
        assert!(close(r.pose.x, direct.pose.x) && close(r.pose.y, direct.pose.y));
        assert!(close(r.pose.theta, direct.pose.theta));
        assert!(close(r.guess.x, g.x) && close(r.guess.theta, g.theta));
        assert_eq!(r.iterations, direct.iterations);
        for (x, y) in r.trace.iter().zip(&direct.trace) {
            assert!(close(x.pose.x, y.pose.x) && close(x.step.y, y.step.y));
        }
        for i in 0..3 {
            assert!(
                close(r.weak[i], direct.weak[i]),
                "{:?} {:?}",
                r.weak,
                direct.weak
            );
            assert!((r.eigenvalues[i] / direct.eigenvalues[i] - 1.0).abs() < 1e-6);
            for j in 0..3 {
                let tol = 1e-6 * direct.hessian[i][j].abs().max(1.0);
                assert!((r.hessian[i][j] - direct.hessian[i][j]).abs() < tol);
                let tc = 1e-6 * direct.covariance[i][j].abs().max(1e-12);
                assert!((r.covariance[i][j] - direct.covariance[i][j]).abs() < tc);
            }
        }
    }
}
