//! Odometry over a whole log (scan k matched against scan k-1), and the streaming matcher for online use.

use std::time::Instant;

use crate::icp::{match_scans, MatchResult, Model, Workspace};
use crate::params::{IcpParams, Variant};
use crate::scan::Scan;
use crate::se2::Pose2;

/// Poses of every scan (the first at the identity) and the result of every pair (k-1, k).
#[derive(Clone, Debug)]
pub struct Odometry {
    pub poses: Vec<Pose2>,
    pub results: Vec<MatchResult>,
}

/// Match every scan against the one before it. `guesses[k-1]` is the initial relative pose of scan k in
/// the frame of scan k-1 (identity when absent). `time_us` of a pair includes preparing its model scan.
pub fn odometry(scans: &[Scan], variant: Variant, params: &IcpParams, guesses: Option<&[Pose2]>) -> Odometry {
    let mut ws = Workspace::new();
    let mut poses = Vec::with_capacity(scans.len());
    let mut results = Vec::with_capacity(scans.len().saturating_sub(1));
    if scans.is_empty() {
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
        let guess = guesses.and_then(|g| g.get(k - 1).copied()).unwrap_or(Pose2::IDENTITY);
        let mut r = match_scans(&scans[k], model, variant, params, guess, &mut ws);
        r.time_us += build_us;
        let prev = poses[k - 1];
        poses.push(prev.compose(&r.pose));
        results.push(r);
    }
    Odometry { poses, results }
}

/// Online odometry: one scan in, the pose of that scan and the meta-data of its match out.
#[derive(Debug)]
pub struct StreamMatcher {
    pub variant: Variant,
    pub params: IcpParams,
    prev: Option<Model>,
    pose: Pose2,
    count: usize,
    ws: Workspace,
}

impl StreamMatcher {
    pub fn new(variant: Variant, params: IcpParams) -> StreamMatcher {
        StreamMatcher { variant, params, prev: None, pose: Pose2::IDENTITY, count: 0, ws: Workspace::new() }
    }

    /// Add a scan; returns its match against the previous scan (None for the first scan).
    pub fn push(&mut self, scan: Scan, guess: Option<Pose2>) -> Option<MatchResult> {
        let t0 = Instant::now();
        let out = self.prev.as_ref().map(|model| {
            let mut r = match_scans(&scan, model, self.variant, &self.params, guess.unwrap_or(Pose2::IDENTITY), &mut self.ws);
            self.pose = self.pose.compose(&r.pose);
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

    /// Forget the previous scan and restart at the identity.
    pub fn reset(&mut self) {
        self.prev = None;
        self.pose = Pose2::IDENTITY;
        self.count = 0;
    }
}
