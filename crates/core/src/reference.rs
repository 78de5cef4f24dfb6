//! A per-pair reference built from the scans themselves (docs/algorithms.md section 9): a multi-scan graph.
//!
//! Each scan is matched against each of its next `neighbours` scans within `window` seconds ([`match_edges`],
//! batch over all edges, in parallel: one model per earlier scan serves all its later neighbours), and the
//! edges are solved as a robust SE(2) least squares ([`solve_graph`]: Gauss-Newton with Cauchy weights on a
//! banded normal matrix). The solve also returns, for every consecutive pair, the covariance of its relative
//! pose from the graph's own information (a banded inverse by the Takahashi recursion), so that a pair the
//! scans say little about (a corridor axis, a scan sequence that carries no motion) shows a large spread.
//!
//! Poses are laser poses; edge `(i, j)` measures the pose of scan `j` in the frame of scan `i`.

use std::thread;

use crate::error::{CoreError, Result};
use crate::icp::{diagnostics_at, match_scans, Model, Reason, Workspace};
use crate::linalg::M3;
use crate::params::{IcpParams, Variant};
use crate::scan::Scan;
use crate::se2::{wrap_angle, Pose2};

/// What became of one edge's match.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeStatus {
    /// Converged, enough points, close to its guess, with a finite covariance: used in the graph.
    Kept,
    /// The match did not converge (its reason says why).
    NotConverged,
    /// It kept fewer than `min_kept_ratio` of the data points.
    FewPoints,
    /// It moved further than `max_move_t` / `max_move_theta` from its guess.
    Moved,
    /// Its covariance is not finite or not positive definite.
    NoCovariance,
}

impl EdgeStatus {
    pub const ALL: [EdgeStatus; 5] = [
        EdgeStatus::Kept,
        EdgeStatus::NotConverged,
        EdgeStatus::FewPoints,
        EdgeStatus::Moved,
        EdgeStatus::NoCovariance,
    ];

    pub const fn name(&self) -> &'static str {
        match self {
            EdgeStatus::Kept => "kept",
            EdgeStatus::NotConverged => "not-converged",
            EdgeStatus::FewPoints => "few-points",
            EdgeStatus::Moved => "moved",
            EdgeStatus::NoCovariance => "no-covariance",
        }
    }
}

/// The names of the edge statuses, in the enum's order.
pub const EDGE_STATUSES: [&str; 5] = {
    let mut out = [""; 5];
    let mut i = 0;
    while i < EdgeStatus::ALL.len() {
        out[i] = EdgeStatus::ALL[i].name();
        i += 1;
    }
    out
};

/// How edges are judged and weighted.
#[derive(Clone, Copy, Debug)]
pub struct EdgeOptions {
    /// An edge is dropped when its match keeps fewer than this share of the data points.
    pub min_kept_ratio: f64,
    /// An edge is dropped when its match moved further than this from its guess (m, rad).
    pub max_move_t: f64,
    pub max_move_theta: f64,
    /// Edge covariance = `cov_scale` x the match covariance + diag(floor_t^2, floor_t^2, floor_theta^2).
    pub cov_scale: f64,
    pub cov_floor_t: f64,
    pub cov_floor_theta: f64,
    /// Worker threads (0: as many as the machine has).
    pub threads: usize,
}

impl Default for EdgeOptions {
    fn default() -> Self {
        EdgeOptions {
            min_kept_ratio: 0.3,
            max_move_t: 0.3,
            max_move_theta: 0.15,
            cov_scale: 4.0,
            cov_floor_t: 1e-3,
            cov_floor_theta: 0.01f64.to_radians(),
            threads: 0,
        }
    }
}

/// One matched edge: scan `j` (data) against scan `i` (model).
#[derive(Clone, Debug)]
pub struct EdgeMatch {
    pub i: u32,
    pub j: u32,
    pub guess: Pose2,
    pub pose: Pose2,
    pub reason: Reason,
    pub status: EdgeStatus,
    pub n_points: u32,
    pub n_valid: u32,
    pub residual: f64,
    pub condition: f64,
    /// The edge's information matrix (inverse of its covariance; zeros when not kept).
    pub info: M3,
    pub time_us: f64,
}

/// Index pairs `(i, j)`, `i < j <= i + neighbours`, `|t_j - t_i| <= window`, ordered by `i` then `j`.
pub fn neighbour_pairs(stamps: &[f64], neighbours: usize, window: f64) -> Vec<(u32, u32)> {
    let n = stamps.len();
    let mut out = Vec::with_capacity(n * neighbours);
    for i in 0..n {
        for j in (i + 1)..n.min(i + neighbours + 1) {
            if (stamps[j] - stamps[i]).abs() <= window {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

fn worker_count(threads: usize, work: usize) -> usize {
    let t = if threads == 0 {
        thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    t.clamp(1, work.max(1))
}

/// Split `pairs` (ordered by `i`) into at most `parts` contiguous runs of about equal length, never cutting
/// a run of equal `i` (one model serves all of them).
fn chunks(pairs: &[(u32, u32)], parts: usize) -> Vec<std::ops::Range<usize>> {
    let n = pairs.len();
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=parts {
        if start >= n {
            break;
        }
        let mut end = if k == parts {
            n
        } else {
            (n * k / parts).max(start + 1)
        };
        while end < n && end > 0 && pairs[end].0 == pairs[end - 1].0 {
            end += 1;
        }
        out.push(start..end);
        start = end;
    }
    out
}

fn inverse3(m: &M3) -> Option<M3> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if !(det.is_finite() && det > 0.0) {
        return None;
    }
    let c = |a: usize, b: usize, cc: usize, d: usize| m[a][b] * m[cc][d] - m[a][d] * m[cc][b];
    let inv = [
        [
            c(1, 1, 2, 2) / det,
            -c(0, 1, 2, 2) / det,
            c(0, 1, 1, 2) / det,
        ],
        [
            -c(1, 0, 2, 2) / det,
            c(0, 0, 2, 2) / det,
            -c(0, 0, 1, 2) / det,
        ],
        [
            c(1, 0, 2, 1) / det,
            -c(0, 0, 2, 1) / det,
            c(0, 0, 1, 1) / det,
        ],
    ];
    inv.iter().flatten().all(|v| v.is_finite()).then_some(inv)
}

/// The information of an edge from its match covariance, or None when that is unusable.
fn edge_info(cov: &M3, o: &EdgeOptions) -> Option<M3> {
    if !cov.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    let mut c = [[0.0; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            // symmetrised
            c[r][k] = o.cov_scale * 0.5 * (cov[r][k] + cov[k][r]);
        }
    }
    c[0][0] += o.cov_floor_t * o.cov_floor_t;
    c[1][1] += o.cov_floor_t * o.cov_floor_t;
    c[2][2] += o.cov_floor_theta * o.cov_floor_theta;
    inverse3(&c)
}

/// Match every pair `(i, j)` of `pairs` (ordered by `i`): scan `j` against scan `i`, from the guess
/// `poses[i]^-1 poses[j]`. Batch and parallel; the result keeps the order of `pairs`.
pub fn match_edges(
    scans: &[Scan],
    poses: &[Pose2],
    pairs: &[(u32, u32)],
    variant: Variant,
    params: &IcpParams,
    opts: &EdgeOptions,
) -> Result<Vec<EdgeMatch>> {
    check_edge_inputs(scans, poses, pairs)?;
    let parts = chunks(pairs, worker_count(opts.threads, pairs.len()));
    let run = |range: std::ops::Range<usize>| -> Vec<EdgeMatch> {
        let mut ws = Workspace::new();
        let mut model: Option<(u32, Model)> = None;
        let mut out = Vec::with_capacity(range.len());
        for &(i, j) in &pairs[range] {
            match model.as_mut() {
                Some((mi, _)) if *mi == i => {}
                Some((mi, m)) => {
                    m.rebuild(&scans[i as usize], params);
                    *mi = i;
                }
                None => model = Some((i, Model::new(scans[i as usize].clone(), params))),
            }
            let m = &model.as_ref().expect("model built").1;
            let guess = poses[i as usize].inverse().compose(&poses[j as usize]);
            out.push(match_edge(
                &scans[j as usize],
                m,
                (i, j),
                guess,
                variant,
                params,
                opts,
                &mut ws,
            ));
        }
        out
    };
    if parts.len() <= 1 {
        return Ok(parts.into_iter().flat_map(run).collect());
    }
    let results: Vec<Vec<EdgeMatch>> = thread::scope(|s| {
        let handles: Vec<_> = parts
            .into_iter()
            .map(|r| {
                let run = &run;
                s.spawn(move || run(r))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("an edge worker panicked"))
            .collect()
    });
    Ok(results.into_iter().flatten().collect())
}

/// The inputs of `match_edges`: one finite pose per scan, pairs sorted by their first index, each of two
/// different scans.
fn check_edge_inputs(scans: &[Scan], poses: &[Pose2], pairs: &[(u32, u32)]) -> Result<()> {
    if poses.len() != scans.len() {
        return Err(CoreError::Input(format!(
            "poses: {} poses for {} scans",
            poses.len(),
            scans.len()
        )));
    }
    if let Some(k) = poses.iter().position(|p| !p.is_finite()) {
        return Err(CoreError::Input(format!("poses: row {k} is not finite")));
    }
    for (k, w) in pairs.windows(2).enumerate() {
        if w[1].0 < w[0].0 {
            return Err(CoreError::Input(format!(
                "pairs: row {} is out of order (pairs must be sorted by their first index)",
                k + 1
            )));
        }
    }
    if let Some((k, &(i, j))) = pairs
        .iter()
        .enumerate()
        .find(|(_, &(i, j))| i as usize >= scans.len() || j as usize >= scans.len() || i == j)
    {
        return Err(CoreError::Input(format!(
            "pairs: row {k} = ({i}, {j}) is not a pair of two scans of the {} given",
            scans.len()
        )));
    }
    Ok(())
}

/// One edge: scan `data` matched against the prepared `model` from `guess`, and what the graph makes of it
/// (kept, or why not).
#[allow(clippy::too_many_arguments)]
fn match_edge(
    data: &Scan,
    model: &Model,
    (i, j): (u32, u32),
    guess: Pose2,
    variant: Variant,
    params: &IcpParams,
    opts: &EdgeOptions,
    ws: &mut Workspace,
) -> EdgeMatch {
    let t0 = std::time::Instant::now();
    let r = match_scans(data, model, variant, params, guess, ws);
    let moved_t = ((r.pose.x - guess.x).powi(2) + (r.pose.y - guess.y).powi(2)).sqrt();
    let moved_r = wrap_angle(r.pose.theta - guess.theta).abs();
    let info = edge_info(&r.covariance, opts);
    let status = if !r.converged {
        EdgeStatus::NotConverged
    } else if (r.n_valid as f64) < opts.min_kept_ratio * r.n_points as f64 {
        EdgeStatus::FewPoints
    } else if moved_t > opts.max_move_t || moved_r > opts.max_move_theta {
        EdgeStatus::Moved
    } else if info.is_none() {
        EdgeStatus::NoCovariance
    } else {
        EdgeStatus::Kept
    };
    EdgeMatch {
        i,
        j,
        guess,
        pose: r.pose,
        reason: r.reason,
        status,
        n_points: r.n_points,
        n_valid: r.n_valid,
        residual: r.residual,
        condition: r.condition,
        info: if status == EdgeStatus::Kept {
            info.expect("kept edges have information")
        } else {
            [[0.0; 3]; 3]
        },
        time_us: t0.elapsed().as_secs_f64() * 1e6,
    }
}

/// For each `(i, j)` with its relative pose `rel[k]` (scan `j` in the frame of scan `i`): how many of scan
/// `j`'s valid points lie within `radius` of scan `i` at that pose (to the line for `plicp`, the segment for
/// `interp`, the point for `nn`), and how many valid points it has. A check of a pose by the scans alone.
pub fn fit_shares(
    scans: &[Scan],
    pairs: &[(u32, u32)],
    rel: &[Pose2],
    variant: Variant,
    params: &IcpParams,
    radius: f64,
) -> Result<Vec<(u32, u32)>> {
    if rel.len() != pairs.len() {
        return Err(CoreError::Input(format!(
            "poses: {} for {} pairs",
            rel.len(),
            pairs.len()
        )));
    }
    if !(radius.is_finite() && radius > 0.0) {
        return Err(CoreError::Input(format!(
            "radius: {radius} must be a positive distance"
        )));
    }
    let mut p = params.clone();
    p.inlier_radius = radius;
    let mut ws = Workspace::new();
    let mut out = Vec::with_capacity(pairs.len());
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        if i >= scans.len() || j >= scans.len() {
            return Err(CoreError::Input(format!(
                "pairs: row {k} = ({i}, {j}) names a scan beyond the {} given",
                scans.len()
            )));
        }
        if !rel[k].is_finite() {
            out.push((0, scans[j].len() as u32));
            continue;
        }
        let m = Model::new(scans[i].clone(), &p);
        let r = diagnostics_at(&scans[j], &m, variant, &p, rel[k], &mut ws);
        out.push((r.inliers, r.n_points));
    }
    Ok(out)
}

/// One constraint of the graph: the pose of `j` in the frame of `i` is `z`, with information `info`.
#[derive(Clone, Copy, Debug)]
pub struct GraphEdge {
    pub i: usize,
    pub j: usize,
    pub z: Pose2,
    pub info: M3,
    /// Whether the robust weight applies (scan edges) or the constraint is taken as it is (priors).
    pub robust: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct GraphOptions {
    /// Cauchy scale in units of the edge's own standard deviation (Mahalanobis); <= 0: plain least squares.
    pub cauchy: f64,
    pub max_iterations: usize,
    /// Iterations that update the robust weights (then held for the rest of the solve).
    pub reweight: usize,
    /// Stop when at most one in a thousand consecutive pairs' relative poses moves by more than this (m, and
    /// rad) in an iteration.
    pub tol: f64,
}

impl Default for GraphOptions {
    fn default() -> Self {
        GraphOptions {
            cauchy: 2.0,
            max_iterations: 20,
            reweight: 5,
            tol: 1e-5,
        }
    }
}

#[derive(Clone, Debug)]
pub struct GraphSolution {
    pub poses: Vec<Pose2>,
    /// Final robust weight and squared Mahalanobis residual of every edge.
    pub weights: Vec<f64>,
    pub chi2: Vec<f64>,
    /// For every consecutive pair (k, k+1): the covariance of the pose of k+1 in the frame of k.
    pub pair_covariance: Vec<M3>,
    pub iterations: usize,
    pub converged: bool,
}

/// A symmetric positive definite matrix of size `n` with half-bandwidth `w`, lower band stored by row:
/// `a[r * (w + 1) + d]` is entry `(r, r - d)`.
struct Band {
    n: usize,
    w: usize,
    a: Vec<f64>,
}

impl Band {
    fn new(n: usize, w: usize) -> Band {
        Band {
            n,
            w,
            a: vec![0.0; n * (w + 1)],
        }
    }

    #[inline]
    fn at(&mut self, r: usize, c: usize) -> &mut f64 {
        debug_assert!(r >= c && r - c <= self.w);
        &mut self.a[r * (self.w + 1) + (r - c)]
    }

    #[inline]
    fn get(&self, r: usize, c: usize) -> f64 {
        let (r, c) = if r >= c { (r, c) } else { (c, r) };
        if r - c > self.w {
            return 0.0;
        }
        self.a[r * (self.w + 1) + (r - c)]
    }

    /// In place: the lower Cholesky factor L (A = L L^T). Err with the row where A is not positive definite.
    fn cholesky(&mut self) -> std::result::Result<(), usize> {
        let w = self.w;
        let s = w + 1;
        for r in 0..self.n {
            let r0 = r.saturating_sub(w);
            for c in r0..=r {
                let k0 = r0.max(c.saturating_sub(w));
                let mut v = self.a[r * s + (r - c)];
                for k in k0..c {
                    v -= self.a[r * s + (r - k)] * self.a[c * s + (c - k)];
                }
                if c == r {
                    if !(v > 0.0 && v.is_finite()) {
                        return Err(r);
                    }
                    self.a[r * s] = v.sqrt();
                } else {
                    self.a[r * s + (r - c)] = v / self.a[c * s];
                }
            }
        }
        Ok(())
    }

    /// Solve L L^T x = b with the factor in place.
    #[allow(clippy::needless_range_loop)] // the band's rows and the vector share one index
    fn solve(&self, b: &mut [f64]) {
        let (w, s) = (self.w, self.w + 1);
        for r in 0..self.n {
            let mut v = b[r];
            for k in r.saturating_sub(w)..r {
                v -= self.a[r * s + (r - k)] * b[k];
            }
            b[r] = v / self.a[r * s];
        }
        for r in (0..self.n).rev() {
            let mut v = b[r];
            for k in (r + 1)..self.n.min(r + w + 1) {
                v -= self.a[k * s + (k - r)] * b[k];
            }
            b[r] = v / self.a[r * s];
        }
    }

    /// The entries of A^-1 within the band (Takahashi's recursion on the factor), as a band of the same
    /// shape: `inv.get(r, c)` for `|r - c| <= w`.
    fn inverse_band(&self) -> Band {
        let (n, w, s) = (self.n, self.w, self.w + 1);
        let mut out = Band::new(n, w);
        for i in (0..n).rev() {
            let lii = self.a[i * s];
            let kmax = n.min(i + w + 1);
            for j in (i..kmax).rev() {
                let mut v = if i == j { 1.0 / lii } else { 0.0 };
                for k in (i + 1)..kmax {
                    // L(k, i) Sigma(k, j), both within the band
                    let lki = self.a[k * s + (k - i)];
                    if lki != 0.0 {
                        v -= lki * out.get(k, j);
                    }
                }
                *out.at(j, i) = v / lii;
            }
        }
        out
    }
}

/// Residual and Jacobians of `e = t2v(z^-1 (x_i^-1 x_j))` with respect to `x_i` and `x_j`.
fn linearise(xi: &Pose2, xj: &Pose2, z: &Pose2) -> ([f64; 3], M3, M3) {
    let (si, ci) = xi.theta.sin_cos();
    let (sz, cz) = z.theta.sin_cos();
    let (dx, dy) = (xj.x - xi.x, xj.y - xi.y);
    // a = R_i^T (t_j - t_i)
    let a = [ci * dx + si * dy, -si * dx + ci * dy];
    let (ax, ay) = (a[0] - z.x, a[1] - z.y);
    let e = [
        cz * ax + sz * ay,
        -sz * ax + cz * ay,
        wrap_angle(xj.theta - xi.theta - z.theta),
    ];
    // d a / d theta_i = dR_i^T/dtheta (t_j - t_i)
    let da = [-si * dx + ci * dy, -ci * dx - si * dy];
    // R_z^T applied to the columns
    let rz = |v: [f64; 2]| [cz * v[0] + sz * v[1], -sz * v[0] + cz * v[1]];
    let c0 = rz([-ci, si]); // d a / d x_i = -R_i^T e_x
    let c1 = rz([-si, -ci]);
    let c2 = rz(da);
    let ja = [
        [c0[0], c1[0], c2[0]],
        [c0[1], c1[1], c2[1]],
        [0.0, 0.0, -1.0],
    ];
    let d0 = rz([ci, -si]);
    let d1 = rz([si, ci]);
    let jb = [[d0[0], d1[0], 0.0], [d0[1], d1[1], 0.0], [0.0, 0.0, 1.0]];
    (e, ja, jb)
}

fn mahalanobis(e: &[f64; 3], info: &M3) -> f64 {
    let mut s = 0.0;
    for r in 0..3 {
        for c in 0..3 {
            s += e[r] * info[r][c] * e[c];
        }
    }
    s
}

/// `a^T m b` for 3x3 matrices.
fn at_m_b(a: &M3, m: &M3, b: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            let mut s = 0.0;
            for p in 0..3 {
                for q in 0..3 {
                    s += a[p][r] * m[p][q] * b[q][c];
                }
            }
            *v = s;
        }
    }
    out
}

/// Solve the pose graph from `init` (the first pose is held where it is). Edges with `j == i`, indices out
/// of range or non-finite values are refused. Every pose must be connected to the first through edges.
pub fn solve_graph(
    init: &[Pose2],
    edges: &[GraphEdge],
    opts: &GraphOptions,
) -> Result<GraphSolution> {
    let n = init.len();
    let span = check_graph(init, edges)?;
    let dim = 3 * n;
    let normal = Normal {
        edges,
        cauchy: opts.cauchy,
        dim,
        w: (3 * span + 2).min(dim.saturating_sub(1)),
    };
    let mut x = init.to_vec();
    let mut weights = vec![1.0; edges.len()];
    let mut iterations = 0;
    let mut converged = false;
    for it in 0..opts.max_iterations {
        iterations = it + 1;
        // iteratively reweighted for the first `reweight` iterations, then Gauss-Newton with the weights held,
        // which converges in a few steps where reweighting to the end creeps
        let (mut h, mut b) = normal.build(&x, &mut weights, true, it < opts.reweight);
        h.cholesky().map_err(not_connected)?;
        h.solve(&mut b);
        let before: Vec<Pose2> = x
            .windows(2)
            .map(|w| w[0].inverse().compose(&w[1]))
            .collect();
        for (k, p) in x.iter_mut().enumerate() {
            p.x -= b[3 * k];
            p.y -= b[3 * k + 1];
            p.theta = wrap_angle(p.theta - b[3 * k + 2]);
        }
        let (mut moving, finite) = pairs_moving(&x, &before, opts.tol);
        if n == 1 {
            moving = b.iter().any(|v| v.abs() > opts.tol) as usize;
        }
        if !(finite && b.iter().all(|v| v.is_finite())) {
            return Err(CoreError::Input(
                "graph: the solve diverged (non-finite step)".into(),
            ));
        }
        if moving <= (n - 1) / 1000 {
            converged = true;
            break;
        }
    }
    // the covariance at the solution, with the final weights
    let (mut h, _) = normal.build(&x, &mut weights, false, false);
    h.cholesky().map_err(not_connected)?;
    let cov = h.inverse_band();
    let chi2 = edges
        .iter()
        .map(|e| mahalanobis(&linearise(&x[e.i], &x[e.j], &e.z).0, &e.info))
        .collect();
    Ok(GraphSolution {
        pair_covariance: pair_covariances(&x, &cov),
        poses: x,
        weights,
        chi2,
        iterations,
        converged,
    })
}

/// The poses are finite and every edge ties two different ones of them with finite values; returns the
/// widest index span of an edge (the band of the normal matrix).
fn check_graph(init: &[Pose2], edges: &[GraphEdge]) -> Result<usize> {
    let n = init.len();
    if n == 0 {
        return Err(CoreError::Input("poses: the graph has no poses".into()));
    }
    if let Some(k) = init.iter().position(|p| !p.is_finite()) {
        return Err(CoreError::Input(format!("poses: row {k} is not finite")));
    }
    let mut span = 1usize;
    for (k, e) in edges.iter().enumerate() {
        if e.i >= n || e.j >= n || e.i == e.j {
            return Err(CoreError::Input(format!(
                "edges: row {k} = ({}, {}) is not a pair of two of the {n} poses",
                e.i, e.j
            )));
        }
        if !e.z.is_finite() || !e.info.iter().flatten().all(|v| v.is_finite()) {
            return Err(CoreError::Input(format!(
                "edges: row {k} has a non-finite measurement or information"
            )));
        }
        span = span.max(e.i.abs_diff(e.j));
    }
    Ok(span)
}

fn not_connected(row: usize) -> CoreError {
    CoreError::Input(format!(
        "graph: pose {} is not tied to the first pose by any chain of edges (the normal matrix is \
         singular there)",
        row / 3
    ))
}

/// The normal equations of the graph: `dim` unknowns in a band of half-width `w`.
struct Normal<'a> {
    edges: &'a [GraphEdge],
    cauchy: f64,
    dim: usize,
    w: usize,
}

impl Normal<'_> {
    /// H (lower band) and, with `with_b`, the gradient b at `x`; with `reweight` the robust weights are
    /// computed afresh from the edges' residuals first (Cauchy, for the robust edges). The gauge: the first
    /// pose held by a stiff prior (its covariance does not enter the pairs').
    fn build(
        &self,
        x: &[Pose2],
        weights: &mut [f64],
        with_b: bool,
        reweight: bool,
    ) -> (Band, Vec<f64>) {
        let anchor = 1e12;
        let mut h = Band::new(self.dim, self.w);
        let mut b = vec![0.0; if with_b { self.dim } else { 0 }];
        for (k, e) in self.edges.iter().enumerate() {
            let (r, ja, jb) = linearise(&x[e.i], &x[e.j], &e.z);
            if reweight {
                let s2 = mahalanobis(&r, &e.info);
                weights[k] = if e.robust && self.cauchy > 0.0 {
                    1.0 / (1.0 + s2 / (self.cauchy * self.cauchy))
                } else {
                    1.0
                };
            }
            let wt = weights[k];
            let mut om = e.info;
            for row in om.iter_mut() {
                for v in row.iter_mut() {
                    *v *= wt;
                }
            }
            add_edge_blocks(&mut h, e, &ja, &jb, &om);
            if with_b {
                for (blk, jac) in [(e.i, &ja), (e.j, &jb)] {
                    for c in 0..3 {
                        let mut s = 0.0;
                        for p in 0..3 {
                            for q in 0..3 {
                                s += jac[p][c] * om[p][q] * r[q];
                            }
                        }
                        b[3 * blk + c] += s;
                    }
                }
            }
        }
        for d in 0..3 {
            *h.at(d, d) += anchor;
        }
        (h, b)
    }
}

/// An edge's three blocks of J^T Omega J into the lower band of H.
fn add_edge_blocks(h: &mut Band, e: &GraphEdge, ja: &M3, jb: &M3, om: &M3) {
    let blocks = [
        (e.i, e.i, at_m_b(ja, om, ja)),
        (e.j, e.j, at_m_b(jb, om, jb)),
        (e.j, e.i, at_m_b(jb, om, ja)),
    ];
    for (p, q, m) in blocks {
        for (rr, row) in m.iter().enumerate() {
            for (cc, v) in row.iter().enumerate() {
                let (gr, gc) = (3 * p + rr, 3 * q + cc);
                if gr >= gc {
                    *h.at(gr, gc) += v;
                } else if p != q {
                    // the block lies above the diagonal (i > j): its transpose is the lower one
                    *h.at(gc, gr) += v;
                }
            }
        }
    }
}

/// How many consecutive pairs' relative poses moved by more than `tol` from `before`, and whether all are
/// finite. Converged when (all but one in a thousand of) the pairs stay: far along a long log the absolute
/// poses keep drifting by what the robust weights change, which says nothing about the pairs, and the few
/// pairs the scans barely tie settle slowly as their weights flip.
fn pairs_moving(x: &[Pose2], before: &[Pose2], tol: f64) -> (usize, bool) {
    let mut moving = 0usize;
    let mut finite = true;
    for (k, w) in x.windows(2).enumerate() {
        let r = w[0].inverse().compose(&w[1]);
        let o = &before[k];
        let d = (r.x - o.x)
            .abs()
            .max((r.y - o.y).abs())
            .max(wrap_angle(r.theta - o.theta).abs());
        finite &= d.is_finite();
        moving += (d > tol) as usize;
    }
    (moving, finite)
}

/// The covariance of each consecutive pair's relative pose (k + 1 in the frame of k) from the poses'
/// covariance: J cov J^T with the Jacobians at z = identity.
fn pair_covariances(x: &[Pose2], cov: &Band) -> Vec<M3> {
    let n = x.len();
    let mut out_all = Vec::with_capacity(n.saturating_sub(1));
    for k in 0..n.saturating_sub(1) {
        let (_, ja, jb) = linearise(&x[k], &x[k + 1], &Pose2::IDENTITY);
        let mut j6 = [[0.0; 6]; 3];
        for r in 0..3 {
            for c in 0..3 {
                j6[r][c] = ja[r][c];
                j6[r][c + 3] = jb[r][c];
            }
        }
        let base = 3 * k;
        let mut out = [[0.0; 3]; 3];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                let mut s = 0.0;
                for p in 0..6 {
                    if j6[r][p] == 0.0 {
                        continue;
                    }
                    for q in 0..6 {
                        s += j6[r][p] * cov.get(base + p, base + q) * j6[c][q];
                    }
                }
                *v = s;
            }
        }
        out_all.push(out);
    }
    out_all
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ident_info(s_t: f64, s_r: f64) -> M3 {
        [
            [1.0 / (s_t * s_t), 0.0, 0.0],
            [0.0, 1.0 / (s_t * s_t), 0.0],
            [0.0, 0.0, 1.0 / (s_r * s_r)],
        ]
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // dense and band indices side by side
    fn band_cholesky_solves_and_inverts() {
        // a random SPD band matrix, against dense Gaussian elimination
        let (n, w) = (12, 4);
        let mut b = Band::new(n, w);
        let mut dense = vec![vec![0.0; n]; n];
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / (1u64 << 31) as f64) - 0.5
        };
        for r in 0..n {
            for c in r.saturating_sub(w)..=r {
                let v = if r == c { 4.0 + rnd() } else { 0.3 * rnd() };
                *b.at(r, c) = v;
                dense[r][c] = v;
                dense[c][r] = v;
            }
        }
        let mut rhs: Vec<f64> = (0..n).map(|k| k as f64 - 3.0).collect();
        let orig = rhs.clone();
        b.cholesky().unwrap();
        b.solve(&mut rhs);
        for r in 0..n {
            let s: f64 = (0..n).map(|c| dense[r][c] * rhs[c]).sum();
            assert!((s - orig[r]).abs() < 1e-10, "row {r}: {s} vs {}", orig[r]);
        }
        let inv = b.inverse_band();
        // column by column: A e_c solved densely through the factor
        for c in 0..n {
            let mut e = vec![0.0; n];
            e[c] = 1.0;
            b.solve(&mut e);
            for r in 0..n {
                if r.abs_diff(c) <= w {
                    assert!((inv.get(r, c) - e[r]).abs() < 1e-12, "({r}, {c})");
                }
            }
        }
    }

    #[test]
    fn graph_recovers_a_chain_and_rejects_an_outlier() {
        // truth: a gentle arc; edges to the next 3 poses, one gross outlier
        let truth: Vec<Pose2> = (0..30)
            .map(|k| {
                let t = k as f64 * 0.1;
                Pose2::new(
                    t.cos() * 3.0,
                    t.sin() * 3.0,
                    t + std::f64::consts::FRAC_PI_2,
                )
            })
            .collect();
        let mut edges = Vec::new();
        for i in 0..truth.len() {
            for j in (i + 1)..truth.len().min(i + 4) {
                let mut z = truth[i].inverse().compose(&truth[j]);
                if i == 10 && j == 11 {
                    z.x += 0.5;
                    z.theta += 0.2;
                }
                edges.push(GraphEdge {
                    i,
                    j,
                    z,
                    info: ident_info(0.002, 0.002),
                    robust: true,
                });
            }
        }
        let init: Vec<Pose2> = truth
            .iter()
            .enumerate()
            .map(|(k, p)| Pose2::new(p.x + 0.01 * k as f64, p.y, p.theta + 0.003 * k as f64))
            .collect();
        let mut init = init;
        init[0] = truth[0];
        let sol = solve_graph(&init, &edges, &GraphOptions::default()).unwrap();
        assert!(sol.converged);
        for (p, t) in sol.poses.iter().zip(&truth) {
            assert!(
                (p.x - t.x).abs() < 1e-4 && (p.y - t.y).abs() < 1e-4,
                "{p:?} vs {t:?}"
            );
            assert!(wrap_angle(p.theta - t.theta).abs() < 1e-4);
        }
        let bad = edges.iter().position(|e| e.i == 10 && e.j == 11).unwrap();
        assert!(
            sol.weights[bad] < 1e-3,
            "outlier weight {}",
            sol.weights[bad]
        );
        assert_eq!(sol.pair_covariance.len(), truth.len() - 1);
    }

    #[test]
    fn a_pair_tied_weakly_shows_in_its_covariance() {
        // a chain where pair (5, 6) is seen only through a weak edge along x
        let n = 12;
        let mut edges = Vec::new();
        for i in 0..n - 1 {
            let mut info = ident_info(0.002, 0.001);
            if i == 5 {
                info[0][0] = 1.0; // 1 m along x
            }
            edges.push(GraphEdge {
                i,
                j: i + 1,
                z: Pose2::new(0.3, 0.0, 0.0),
                info,
                robust: false,
            });
        }
        let init: Vec<Pose2> = (0..n)
            .map(|k| Pose2::new(0.3 * k as f64, 0.0, 0.0))
            .collect();
        let sol = solve_graph(&init, &edges, &GraphOptions::default()).unwrap();
        let c = &sol.pair_covariance;
        assert!((c[5][0][0] - 1.0).abs() < 1e-6, "{}", c[5][0][0]);
        assert!((c[4][0][0] - 4e-6).abs() < 1e-9, "{}", c[4][0][0]);
        assert!((c[4][1][1] - 4e-6).abs() < 1e-9);
    }

    #[test]
    fn unconnected_pose_is_an_error_not_a_panic() {
        let init = vec![Pose2::IDENTITY; 3];
        let edges = vec![GraphEdge {
            i: 0,
            j: 1,
            z: Pose2::IDENTITY,
            info: ident_info(0.01, 0.01),
            robust: false,
        }];
        let err = solve_graph(&init, &edges, &GraphOptions::default()).unwrap_err();
        assert!(err.to_string().contains("pose 2"), "{err}");
    }

    #[test]
    fn neighbours_respect_count_and_window() {
        let t = [0.0, 0.5, 1.0, 1.5, 5.0];
        let p = neighbour_pairs(&t, 2, 1.0);
        assert_eq!(p, vec![(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)]);
    }

    #[test]
    fn chunks_keep_models_whole() {
        let pairs = vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (3, 4)];
        let c = chunks(&pairs, 3);
        let mut covered = 0;
        for r in &c {
            assert!(r.start == 0 || pairs[r.start].0 != pairs[r.start - 1].0);
            covered += r.len();
        }
        assert_eq!(covered, pairs.len());
    }
}
