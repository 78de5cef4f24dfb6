//! Exact nearest-neighbour search over a model scan's points.
//!
//! Four interchangeable methods, all exact (tested against brute force): the scan's angular order
//! (`Angular`, the default: a 2D scan sorted by bearing lets a query walk outwards from its own bearing and
//! stop as soon as the distance to the ray of the next point exceeds the best distance), a kd-tree, a uniform
//! grid, and brute force. The benchmark `benchmarks/bench_match.py` compares them inside the full ICP loop.

use crate::error::{CoreError, Result};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NnMethod {
    Angular,
    KdTree,
    Grid,
    Brute,
}

impl NnMethod {
    pub fn parse(s: &str) -> Result<NnMethod> {
        match s {
            "angular" => Ok(NnMethod::Angular),
            "kdtree" => Ok(NnMethod::KdTree),
            "grid" => Ok(NnMethod::Grid),
            "brute" => Ok(NnMethod::Brute),
            _ => Err(CoreError::Param(format!(
                "nn_search: unknown method {s:?} (expected one of angular, kdtree, grid, brute)"
            ))),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            NnMethod::Angular => "angular",
            NnMethod::KdTree => "kdtree",
            NnMethod::Grid => "grid",
            NnMethod::Brute => "brute",
        }
    }
}

/// The two nearest points within a radius: `i` (u32::MAX when none) at squared distance `d1`, the second
/// `i2` at `d2`, and `d3`, a lower bound on the squared distance of every other point (the third nearest,
/// or the radius squared).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nn2 {
    pub i: u32,
    pub d1: f64,
    pub i2: u32,
    pub d2: f64,
    pub d3: f64,
}

impl Nn2 {
    #[inline]
    fn empty(r2max: f64) -> Nn2 {
        Nn2 {
            i: u32::MAX,
            d1: r2max,
            i2: u32::MAX,
            d2: r2max,
            d3: r2max,
        }
    }
    /// Insert a candidate at squared distance `d`. Written as selects, not branches: whether a point is
    /// among the nearest three is data-dependent and mispredicts often in the walks.
    #[inline]
    fn offer(&mut self, d: f64, i: u32) {
        let lt1 = d < self.d1;
        let lt2 = d < self.d2;
        let lt3 = d < self.d3;
        let d3 = if lt2 {
            self.d2
        } else if lt3 {
            d
        } else {
            self.d3
        };
        let d2 = if lt1 {
            self.d1
        } else if lt2 {
            d
        } else {
            self.d2
        };
        let i2 = if lt1 {
            self.i
        } else if lt2 {
            i
        } else {
            self.i2
        };
        let d1 = if lt1 { d } else { self.d1 };
        let i1 = if lt1 { i } else { self.i };
        self.d3 = d3;
        self.d2 = d2;
        self.i2 = i2;
        self.d1 = d1;
        self.i = i1;
    }
    #[inline]
    pub fn found(&self) -> Option<(u32, f64)> {
        if self.i == u32::MAX {
            None
        } else {
            Some((self.i, self.d1))
        }
    }
}

#[inline]
fn d2(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    dx * dx + dy * dy
}

/// A nearest-neighbour index over a point set; queries return (index into the points, squared distance).
#[derive(Clone, Debug)]
pub enum NnIndex {
    Angular(AngularIndex),
    KdTree(KdTree),
    Grid(Grid),
    Brute(Vec<[f64; 2]>),
}

impl NnIndex {
    pub fn build(pts: &[[f64; 2]], method: NnMethod) -> NnIndex {
        Self::build_with_bearings(pts, None, method)
    }

    /// As `build`, reusing known bearings of the points (e.g. beam angles) for the angular index.
    /// As `build_with_bearings`, reusing this index's buffers when it is of the same method.
    pub fn rebuild(&mut self, pts: &[[f64; 2]], bearings: Option<&[f64]>, method: NnMethod) {
        match (self, method) {
            (NnIndex::Angular(a), NnMethod::Angular) => a.rebuild(pts, bearings),
            (me, m) => *me = Self::build_with_bearings(pts, bearings, m),
        }
    }

    pub fn build_with_bearings(
        pts: &[[f64; 2]],
        bearings: Option<&[f64]>,
        method: NnMethod,
    ) -> NnIndex {
        match method {
            NnMethod::Angular => NnIndex::Angular(AngularIndex::with_bearings(pts, bearings)),
            NnMethod::KdTree => NnIndex::KdTree(KdTree::new(pts)),
            NnMethod::Grid => NnIndex::Grid(Grid::new(pts)),
            NnMethod::Brute => NnIndex::Brute(pts.to_vec()),
        }
    }

    /// As `nearest`, with a hint carried between calls for the same query point or from one query to the next
    /// in bearing (the angular index starts its walk by stepping from where the previous walk started, which
    /// saves the bearing computation; the answer does not depend on the hint). `u32::MAX`: no hint.
    /// The nearest point strictly within squared distance `r2max` (None when there is none).
    #[inline]
    pub fn nearest_hint(&self, q: [f64; 2], r2max: f64, hint: &mut u32) -> Option<(u32, f64)> {
        self.nearest2(q, r2max, hint).found()
    }

    /// The two nearest points within squared distance `r2max` (see [`Nn2`]).
    #[inline]
    pub fn nearest2(&self, q: [f64; 2], r2max: f64, hint: &mut u32) -> Nn2 {
        match self {
            NnIndex::Angular(a) => a.nearest2(q, r2max, hint),
            NnIndex::KdTree(t) => t.nearest2(q, r2max),
            NnIndex::Grid(g) => g.nearest2(q, r2max),
            NnIndex::Brute(p) => brute2(p, q, r2max),
        }
    }

    #[inline]
    pub fn nearest(&self, q: [f64; 2]) -> Option<(u32, f64)> {
        let mut h = u32::MAX;
        self.nearest_hint(q, f64::INFINITY, &mut h)
    }
}

#[cfg(test)]
fn brute(p: &[[f64; 2]], q: [f64; 2]) -> Option<(u32, f64)> {
    brute_within(p, q, f64::INFINITY)
}

#[cfg(test)]
fn brute_within(p: &[[f64; 2]], q: [f64; 2], r2max: f64) -> Option<(u32, f64)> {
    brute2(p, q, r2max).found()
}

fn brute2(p: &[[f64; 2]], q: [f64; 2], r2max: f64) -> Nn2 {
    let mut b = Nn2::empty(r2max);
    for (i, &m) in p.iter().enumerate() {
        b.offer(d2(m, q), i as u32);
    }
    b
}

// ------------------------------------------------------------------------------------------- angular order
/// Points sorted by bearing around the scan origin.
///
/// For a query `q` at range `r` and a model point at bearing difference `delta`, the distance is at least
/// `r sin(delta)` when `delta < pi/2` (the distance from `q` to that point's ray), and at least `r` otherwise.
/// The bound grows with `|delta|`, so walking up and down in bearing from `q`'s own bearing can stop at the
/// first point whose bound exceeds the best distance. Only when no point lies within `r` of `q` does the
/// search fall back to a full pass. The bound needs only the cross and dot products with the points' unit
/// bearings, no trigonometry per step.
#[derive(Clone, Debug)]
pub struct AngularIndex {
    ang: Vec<f64>,
    ids: Vec<u32>,
    /// per sorted position: x, y and the unit bearing vector (one cache line holds two points)
    pu: Vec<[f64; 4]>,
    /// bucket b (of `lut.len() - 1` over [-pi, pi]) -> first sorted position with bearing >= its lower edge
    lut: Vec<u32>,
    /// points at the origin (no bearing): always checked
    origin: Vec<u32>,
    all: Vec<[f64; 2]>,
    /// scratch of the last build (bearing, point), kept for the next
    order: Vec<(f64, u32)>,
}

impl AngularIndex {
    pub fn new(pts: &[[f64; 2]]) -> AngularIndex {
        Self::with_bearings(pts, None)
    }

    /// `bearings[i]` must equal `atan2(pts[i].y, pts[i].x)` up to rounding, when given.
    pub fn with_bearings(pts: &[[f64; 2]], bearings: Option<&[f64]>) -> AngularIndex {
        let mut ix = AngularIndex {
            ang: Vec::new(),
            ids: Vec::new(),
            pu: Vec::new(),
            lut: Vec::new(),
            origin: Vec::new(),
            all: Vec::new(),
            order: Vec::new(),
        };
        ix.rebuild(pts, bearings);
        ix
    }

    /// As `with_bearings`, in place: the buffers of a previous scan are reused.
    pub fn rebuild(&mut self, pts: &[[f64; 2]], bearings: Option<&[f64]>) {
        let order = &mut self.order;
        order.clear();
        self.origin.clear();
        for (i, p) in pts.iter().enumerate() {
            if p[0] == 0.0 && p[1] == 0.0 {
                self.origin.push(i as u32);
            } else {
                let b = match bearings {
                    Some(b) if b.len() == pts.len() => b[i],
                    _ => p[1].atan2(p[0]),
                };
                order.push((b, i as u32));
            }
        }
        // a polar scan comes sorted by bearing already (a stable sort would leave it as it is)
        if !order.is_sorted_by(|a, b| a.0.total_cmp(&b.0).is_le()) {
            order.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        self.ang.clear();
        self.ang.extend(order.iter().map(|o| o.0));
        self.ids.clear();
        self.ids.extend(order.iter().map(|o| o.1));
        self.pu.clear();
        self.pu.extend(self.ids.iter().map(|&i| {
            let p = pts[i as usize];
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            [p[0], p[1], p[0] / r, p[1] / r]
        }));
        let ang = &self.ang;
        let nb = (2 * ang.len()).max(1);
        let w = 2.0 * std::f64::consts::PI / nb as f64;
        let lut = &mut self.lut;
        lut.clear();
        lut.reserve(nb + 1);
        let mut k = 0usize;
        for b in 0..=nb {
            let lo = -std::f64::consts::PI + b as f64 * w;
            while k < ang.len() && ang[k] < lo {
                k += 1;
            }
            lut.push(k as u32);
        }
        self.all.clear();
        self.all.extend_from_slice(pts);
    }

    #[inline]
    fn start(&self, phi: f64) -> usize {
        let nb = self.lut.len() - 1;
        let w = 2.0 * std::f64::consts::PI / nb as f64;
        let b = (((phi + std::f64::consts::PI) / w) as usize).min(nb - 1);
        let mut k = self.lut[b] as usize;
        while k < self.ang.len() && self.ang[k] < phi {
            k += 1;
        }
        k
    }

    pub fn nearest(&self, q: [f64; 2]) -> Option<(u32, f64)> {
        let mut h = u32::MAX;
        self.nearest_from(q, f64::INFINITY, &mut h)
    }

    /// The first sorted position at or after the bearing of `q`, found by stepping from `hint` with exact
    /// cross-product tests; None when the hint is not close (then the bearing is computed).
    #[inline]
    fn start_from(&self, q: [f64; 2], hint: usize) -> Option<usize> {
        let n = self.ang.len();
        let after = |k: usize| {
            let u = self.pu[k];
            q[0] * u[3] - q[1] * u[2] >= 0.0 && q[0] * u[2] + q[1] * u[3] > 0.0
        };
        let before = |k: usize| {
            let u = self.pu[k];
            q[0] * u[3] - q[1] * u[2] < 0.0 && q[0] * u[2] + q[1] * u[3] > 0.0
        };
        let mut k = hint;
        if after(k) {
            for _ in 0..16 {
                let p = if k == 0 { n - 1 } else { k - 1 };
                if !after(p) {
                    return if before(p) { Some(k) } else { None };
                }
                k = p;
            }
            None
        } else if before(k) {
            for _ in 0..16 {
                k = if k + 1 == n { 0 } else { k + 1 };
                if after(k) {
                    return Some(k);
                }
                if !before(k) {
                    return None;
                }
            }
            None
        } else {
            None
        }
    }

    /// Nearest point; `hint` (a sorted position, `u32::MAX` for none) is read as the start and updated to this
    /// walk's start: the next query of the same point, or of the next point in bearing, lies within a step or
    /// two of it (a point's own nearest neighbour can lie several positions away from its bearing).
    pub fn nearest_from(&self, q: [f64; 2], r2max: f64, hint: &mut u32) -> Option<(u32, f64)> {
        self.nearest2(q, r2max, hint).found()
    }

    /// The two nearest points within `r2max`; the walks stop on the second-nearest distance.
    pub fn nearest2(&self, q: [f64; 2], r2max: f64, hint: &mut u32) -> Nn2 {
        let n = self.ang.len();
        let mut b = Nn2::empty(r2max);
        for &i in &self.origin {
            b.offer(d2(self.all[i as usize], q), i);
        }
        let r2 = q[0] * q[0] + q[1] * q[1];
        if n == 0 {
            return b;
        }
        if r2 == 0.0 {
            *hint = u32::MAX;
            return brute2(&self.all, q, r2max);
        }
        let hinted = if (*hint as usize) < n && n > 2 {
            self.start_from(q, *hint as usize)
        } else {
            None
        };
        let s = match hinted {
            Some(s) => s,
            None => self.start(q[1].atan2(q[0])),
        };
        let tol = 1e-12 * r2.sqrt();
        // walk up in bearing: window while cross >= 0 and dot > 0
        let mut k = if s == n { 0 } else { s };
        for _ in 0..n {
            let u = self.pu[k];
            let cross = q[0] * u[3] - q[1] * u[2];
            let dot = q[0] * u[2] + q[1] * u[3];
            // rounding can make a point at exactly the query's bearing look "below": tolerate it here
            if dot.is_nan() || dot <= 0.0 || cross < -tol {
                break;
            }
            let c = cross.max(0.0);
            if c * c >= b.d3 {
                break;
            }
            let d = (u[0] - q[0]) * (u[0] - q[0]) + (u[1] - q[1]) * (u[1] - q[1]);
            b.offer(d, self.ids[k]);
            k += 1;
            if k == n {
                k = 0;
            }
        }
        // walk down
        let mut k = if s == 0 { n - 1 } else { s - 1 };
        for _ in 0..n {
            let u = self.pu[k];
            let cross = q[0] * u[3] - q[1] * u[2];
            let dot = q[0] * u[2] + q[1] * u[3];
            if dot.is_nan() || dot <= 0.0 || cross > tol {
                break;
            }
            let c = cross.min(0.0);
            if c * c >= b.d3 {
                break;
            }
            let d = (u[0] - q[0]) * (u[0] - q[0]) + (u[1] - q[1]) * (u[1] - q[1]);
            b.offer(d, self.ids[k]);
            k = if k == 0 { n - 1 } else { k - 1 };
        }
        if b.d3 > r2 {
            // the half-plane window did not settle the distances below |q|: points behind may be nearer
            *hint = u32::MAX;
            return brute2(&self.all, q, r2max);
        }
        // the next search of this point, or of the next one in bearing, starts here
        *hint = if s == n { 0 } else { s as u32 };
        b
    }
}

// ------------------------------------------------------------------------------------------------ kd-tree
/// A 2D kd-tree over a permutation of the points: median split on the wider axis, leaves of up to 8 points.
#[derive(Clone, Debug)]
pub struct KdTree {
    xy: Vec<[f64; 2]>,
    ids: Vec<u32>,
    nodes: Vec<KdNode>,
}

#[derive(Clone, Copy, Debug)]
struct KdNode {
    /// leaf: [lo, hi) range into xy; inner: children indices
    lo: u32,
    hi: u32,
    axis: u8, // 2 = leaf
    split: f64,
    left: u32,
    right: u32,
}

const KD_LEAF: usize = 8;

impl KdTree {
    pub fn new(pts: &[[f64; 2]]) -> KdTree {
        let mut items: Vec<([f64; 2], u32)> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (*p, i as u32))
            .collect();
        let mut nodes = Vec::with_capacity(2 * pts.len() / KD_LEAF + 2);
        if !items.is_empty() {
            Self::build(&mut items, 0, &mut nodes);
        }
        KdTree {
            xy: items.iter().map(|t| t.0).collect(),
            ids: items.iter().map(|t| t.1).collect(),
            nodes,
        }
    }

    fn build(items: &mut [([f64; 2], u32)], offset: usize, nodes: &mut Vec<KdNode>) -> u32 {
        let me = nodes.len() as u32;
        if items.len() <= KD_LEAF {
            nodes.push(KdNode {
                lo: offset as u32,
                hi: (offset + items.len()) as u32,
                axis: 2,
                split: 0.0,
                left: 0,
                right: 0,
            });
            return me;
        }
        let (mut lx, mut hx, mut ly, mut hy) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (p, _) in items.iter() {
            lx = lx.min(p[0]);
            hx = hx.max(p[0]);
            ly = ly.min(p[1]);
            hy = hy.max(p[1]);
        }
        let axis = if hx - lx >= hy - ly { 0 } else { 1 };
        let mid = items.len() / 2;
        items.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
        let split = items[mid].0[axis];
        nodes.push(KdNode {
            lo: 0,
            hi: 0,
            axis: axis as u8,
            split,
            left: 0,
            right: 0,
        });
        let (l, r) = items.split_at_mut(mid);
        let left = Self::build(l, offset, nodes);
        let right = Self::build(r, offset + mid, nodes);
        nodes[me as usize].left = left;
        nodes[me as usize].right = right;
        me
    }

    pub fn nearest(&self, q: [f64; 2]) -> Option<(u32, f64)> {
        self.nearest_within(q, f64::INFINITY)
    }

    pub fn nearest_within(&self, q: [f64; 2], r2max: f64) -> Option<(u32, f64)> {
        self.nearest2(q, r2max).found()
    }

    pub fn nearest2(&self, q: [f64; 2], r2max: f64) -> Nn2 {
        let mut b = Nn2::empty(r2max);
        if self.nodes.is_empty() {
            return b;
        }
        let mut stack: [(u32, f64); 64] = [(0, 0.0); 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (ni, bound) = stack[sp];
            if bound >= b.d3 {
                continue;
            }
            let node = self.nodes[ni as usize];
            if node.axis == 2 {
                for k in node.lo as usize..node.hi as usize {
                    b.offer(d2(self.xy[k], q), self.ids[k]);
                }
                continue;
            }
            let diff = q[node.axis as usize] - node.split;
            let (near, far) = if diff < 0.0 {
                (node.left, node.right)
            } else {
                (node.right, node.left)
            };
            // far first on the stack so that near is popped first
            stack[sp] = (far, diff * diff);
            stack[sp + 1] = (near, 0.0);
            sp += 2;
        }
        b
    }
}

// --------------------------------------------------------------------------------------------------- grid
/// A uniform grid (cells in CSR layout) searched in rings of cells around the query's cell.
#[derive(Clone, Debug)]
pub struct Grid {
    x0: f64,
    y0: f64,
    h: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    xy: Vec<[f64; 2]>,
    ids: Vec<u32>,
}

impl Grid {
    pub fn new(pts: &[[f64; 2]]) -> Grid {
        let n = pts.len().max(1);
        let (mut lx, mut hx, mut ly, mut hy) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in pts {
            lx = lx.min(p[0]);
            hx = hx.max(p[0]);
            ly = ly.min(p[1]);
            hy = hy.max(p[1]);
        }
        if pts.is_empty() {
            return Grid {
                x0: 0.0,
                y0: 0.0,
                h: 1.0,
                nx: 1,
                ny: 1,
                start: vec![0, 0],
                xy: vec![],
                ids: vec![],
            };
        }
        let (wx, wy) = ((hx - lx).max(1e-9), (hy - ly).max(1e-9));
        // points of a scan lie on curves: aim at about one point per occupied cell, capped at 4n cells
        let mut h = (wx + wy) / n as f64;
        let max_cells = 4.0 * n as f64;
        if (wx / h + 1.0) * (wy / h + 1.0) > max_cells {
            h = ((wx * wy) / max_cells).sqrt().max(h);
            while (wx / h + 1.0) * (wy / h + 1.0) > max_cells {
                h *= 1.1;
            }
        }
        let nx = (wx / h) as usize + 1;
        let ny = (wy / h) as usize + 1;
        let cell = |p: &[f64; 2]| -> usize {
            let cx = (((p[0] - lx) / h) as usize).min(nx - 1);
            let cy = (((p[1] - ly) / h) as usize).min(ny - 1);
            cy * nx + cx
        };
        let mut count = vec![0u32; nx * ny + 1];
        for p in pts {
            count[cell(p) + 1] += 1;
        }
        for c in 0..nx * ny {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut xy = vec![[0.0; 2]; pts.len()];
        let mut ids = vec![0u32; pts.len()];
        for (i, p) in pts.iter().enumerate() {
            let c = cell(p);
            let k = fill[c] as usize;
            fill[c] += 1;
            xy[k] = *p;
            ids[k] = i as u32;
        }
        Grid {
            x0: lx,
            y0: ly,
            h,
            nx,
            ny,
            start: count,
            xy,
            ids,
        }
    }

    pub fn nearest(&self, q: [f64; 2]) -> Option<(u32, f64)> {
        self.nearest_within(q, f64::INFINITY)
    }

    pub fn nearest_within(&self, q: [f64; 2], r2max: f64) -> Option<(u32, f64)> {
        self.nearest2(q, r2max).found()
    }

    pub fn nearest2(&self, q: [f64; 2], r2max: f64) -> Nn2 {
        let mut b = Nn2::empty(r2max);
        if self.xy.is_empty() {
            return b;
        }
        let fx = ((q[0] - self.x0) / self.h).floor();
        let fy = ((q[1] - self.y0) / self.h).floor();
        let cx = fx.clamp(0.0, (self.nx - 1) as f64) as i64;
        let cy = fy.clamp(0.0, (self.ny - 1) as f64) as i64;
        let rmax = self.nx.max(self.ny) as i64;
        let scan_cell = |x: i64, y: i64, b: &mut Nn2| {
            if x < 0 || y < 0 || x >= self.nx as i64 || y >= self.ny as i64 {
                return;
            }
            let c = y as usize * self.nx + x as usize;
            for k in self.start[c] as usize..self.start[c + 1] as usize {
                b.offer(d2(self.xy[k], q), self.ids[k]);
            }
        };
        for r in 0..=rmax {
            if r == 0 {
                scan_cell(cx, cy, &mut b);
            } else {
                for x in cx - r..=cx + r {
                    scan_cell(x, cy - r, &mut b);
                    scan_cell(x, cy + r, &mut b);
                }
                for y in cy - r + 1..cy + r {
                    scan_cell(cx - r, y, &mut b);
                    scan_cell(cx + r, y, &mut b);
                }
            }
            // everything beyond ring r is at least r*h away (the query projected into the grid lies in cell c)
            let lb = r as f64 * self.h;
            if b.d3 <= lb * lb {
                break;
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scan_like(n: usize, seed: u64) -> Vec<[f64; 2]> {
        // a polygonal room-like scan with some clutter, deterministic
        let mut s = seed;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64)
        };
        (0..n)
            .map(|j| {
                let a = -2.0 + 4.0 * j as f64 / n as f64;
                let r = 2.0 + 3.0 * rnd() * if j % 7 == 0 { 1.0 } else { 0.2 };
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn methods_agree_with_brute_force() {
        for seed in 0..5 {
            let pts = scan_like(300, seed);
            let idx: Vec<NnIndex> = [NnMethod::Angular, NnMethod::KdTree, NnMethod::Grid]
                .iter()
                .map(|m| NnIndex::build(&pts, *m))
                .collect();
            let mut s = seed + 100;
            for _ in 0..2000 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = ((s >> 11) as f64) / ((1u64 << 53) as f64);
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let v = ((s >> 11) as f64) / ((1u64 << 53) as f64);
                let q = [-8.0 + 16.0 * u, -8.0 + 16.0 * v];
                let (_, bd) = brute(&pts, q).unwrap();
                for ix in &idx {
                    let (i, d) = ix.nearest(q).unwrap();
                    assert!((d - bd).abs() <= 1e-12 * (1.0 + bd), "{ix:?} {q:?}");
                    assert!((d2(pts[i as usize], q) - d).abs() <= 1e-12 * (1.0 + d));
                }
            }
        }
    }

    #[test]
    fn queries_on_model_points_and_duplicates() {
        // polar-like scan with repeated ranges (equal bearings never occur, equal points do)
        let mut pts: Vec<[f64; 2]> = (0..180)
            .map(|j| {
                let a = -std::f64::consts::FRAC_PI_2 + j as f64 * 1f64.to_radians();
                let r = 1.0 + 0.01 * (j / 7) as f64;
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        pts.push(pts[10]);
        for m in [NnMethod::Angular, NnMethod::KdTree, NnMethod::Grid] {
            let ix = NnIndex::build(&pts, m);
            for (k, q) in pts.iter().enumerate() {
                let (i, d) = ix.nearest(*q).unwrap();
                assert!(d == 0.0, "{m:?} query {k} found {i} at {d}");
            }
        }
    }

    #[test]
    fn bounded_search_and_hints() {
        let pts = scan_like(400, 7);
        let idx: Vec<NnIndex> = [
            NnMethod::Angular,
            NnMethod::KdTree,
            NnMethod::Grid,
            NnMethod::Brute,
        ]
        .iter()
        .map(|m| NnIndex::build(&pts, *m))
        .collect();
        let mut hints = vec![u32::MAX; pts.len()];
        // queries: the model points shifted a little, twice (the second pass uses the hints of the first)
        for pass in 0..3 {
            for (k, p) in pts.iter().enumerate() {
                let q = [
                    p[0] + 0.03 * (pass as f64) - 0.02,
                    p[1] - 0.05 + 0.02 * (k % 5) as f64,
                ];
                for r in [0.01f64, 0.1, 1.0, f64::INFINITY] {
                    let want = brute_within(&pts, q, r * r).map(|x| x.1);
                    for ix in &idx {
                        let got = ix.nearest_hint(q, r * r, &mut hints[k]).map(|x| x.1);
                        match (want, got) {
                            (None, None) => {}
                            (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-12, "{ix:?}"),
                            _ => panic!("{want:?} vs {got:?} r={r}"),
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn second_nearest_is_a_true_bound() {
        let pts = scan_like(300, 3);
        for m in [
            NnMethod::Angular,
            NnMethod::KdTree,
            NnMethod::Grid,
            NnMethod::Brute,
        ] {
            let ix = NnIndex::build(&pts, m);
            let mut h = u32::MAX;
            for k in 0..500 {
                let q = [-6.0 + 0.024 * k as f64, 4.0 - 0.017 * k as f64];
                for r2max in [0.04, 1.0, f64::INFINITY] {
                    let b = ix.nearest2(q, r2max, &mut h);
                    let mut ds: Vec<f64> = pts.iter().map(|p| d2(*p, q)).collect();
                    ds.sort_by(|a, b| a.total_cmp(b));
                    let want = |k: usize| if ds[k] < r2max { ds[k] } else { r2max };
                    assert!((b.d1 - want(0)).abs() <= 1e-12, "{m:?} {k} {b:?}");
                    assert!(
                        (b.d2 - want(1)).abs() <= 1e-12 && (b.d3 - want(2)).abs() <= 1e-12,
                        "{m:?} {k} {b:?}"
                    );
                    if b.i2 != u32::MAX {
                        assert!((d2(pts[b.i2 as usize], q) - b.d2).abs() <= 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn empty_and_origin() {
        for m in [
            NnMethod::Angular,
            NnMethod::KdTree,
            NnMethod::Grid,
            NnMethod::Brute,
        ] {
            assert!(NnIndex::build(&[], m).nearest([1.0, 0.0]).is_none());
            let ix = NnIndex::build(&[[0.0, 0.0], [1.0, 1.0]], m);
            assert_eq!(ix.nearest([0.1, 0.0]).unwrap().0, 0);
            assert_eq!(ix.nearest([0.0, 0.0]).unwrap().0, 0);
        }
    }

    proptest! {
        #[test]
        fn angular_exact_on_full_circle(n in 3usize..200, qx in -10.0f64..10.0, qy in -10.0f64..10.0, r0 in 0.5f64..5.0) {
            let pts: Vec<[f64;2]> = (0..n).map(|j| {
                let a = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
                let r = r0 + (j % 5) as f64 * 0.3;
                [r * a.cos(), r * a.sin()]
            }).collect();
            let ix = AngularIndex::new(&pts);
            let (_, d) = ix.nearest([qx, qy]).unwrap();
            let (_, bd) = brute(&pts, [qx, qy]).unwrap();
            prop_assert!((d - bd).abs() <= 1e-12 * (1.0 + bd));
        }
    }
}
