//! The association of the transformed data points with the model (docs/algorithms.md 3.2): `nn` (the
//! nearest model point), `interp` (the closest point of the model polyline) and `plicp` (the line through
//! the nearest point and its neighbour on the same surface), within a gate that the threshold (3.4, 3.5)
//! cannot exceed; and the nearest-neighbour search behind it (3.3), answered from a per-point cache while
//! the triangle inequality proves the cached answer still right.

use super::{Model, Workspace};
use crate::params::{Association, InterpEnds};
use crate::scan::Scan;
use crate::se2::Pose2;

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Corr {
    pub(super) ok: bool,
    pub(super) j: u32,
    pub(super) target: [f64; 2],
    pub(super) normal: [f64; 2],
    pub(super) d: f64,
}

/// The last full nearest-neighbour search of one data point: where it was (`q`), its two nearest model
/// points `i1`, `i2` and the distance `s` below which no other model point lies (m). By the triangle
/// inequality, while the point has moved by `delta` and the nearer of `i1`, `i2` is closer than
/// `s - delta`, that one is still the nearest of all.
#[derive(Clone, Copy, Debug)]
pub(super) struct NnCache {
    q: [f64; 2],
    i1: u32,
    i2: u32,
    s: f64,
}

pub(super) const NO_CACHE: NnCache = NnCache {
    q: [f64::NAN, f64::NAN],
    i1: u32::MAX,
    i2: u32::MAX,
    s: f64::NEG_INFINITY,
};

#[inline]
pub(super) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
#[inline]
pub(super) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Associate every transformed data point with the model. Returns the number of candidates.
///
/// The nearest-neighbour search looks only within `gate` of the point (plus, for the segment associations,
/// the longest segment of the model): a pair farther than that could not pass the threshold (for `interp` and
/// `plicp`: it would extrapolate a segment by more than its own length), so it is no candidate. For `interp`,
/// `ends` says what becomes of a point whose projection falls past the free end of a model surface.
pub(super) fn associate(
    data: &Scan,
    pose: &Pose2,
    model: &Model,
    assoc: Association,
    ends: InterpEnds,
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
                    if let Some(x) = interp_pair(q, j, mp, link, ends) {
                        cr = x;
                    }
                }
                Association::Plicp => {
                    if let Some(x) = plicp_pair(q, j, mp, link) {
                        cr = x;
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

/// `interp`: the closest point of the model polyline at its point j to `q`: the projection onto each linked
/// segment (j-1, j) and (j, j+1), clamped to the segment, the nearer of the two; None when j has no linked
/// segment, or (`ends` = reject) when j is a free end of its surface (linked on one side only) and `q` lies
/// past it.
#[inline]
fn interp_pair(
    q: [f64; 2],
    j: usize,
    mp: &[[f64; 2]],
    link: &[bool],
    ends: InterpEnds,
) -> Option<Corr> {
    let m = mp.len();
    let q1 = mp[j];
    let mut best: Option<([f64; 2], f64)> = None;
    let left = j > 0 && link[j - 1];
    let right = j + 1 < m && link[j];
    let mut past_end = false;
    for (ok, q2) in [(left, j.wrapping_sub(1)), (right, j + 1)] {
        if !ok {
            continue;
        }
        let e = sub(mp[q2], q1);
        let ee = dot(e, e);
        if ee > 0.0 {
            let t = dot(sub(q, q1), e) / ee;
            past_end |= t < 0.0 && left != right;
            let t = t.clamp(0.0, 1.0);
            let qc = [q1[0] + t * e[0], q1[1] + t * e[1]];
            let r = sub(q, qc);
            let d2 = dot(r, r);
            if best.is_none_or(|b| d2 < b.1) {
                best = Some((qc, d2));
            }
        }
    }
    if past_end && ends == InterpEnds::Reject {
        return None;
    }
    best.map(|(qc, d2)| Corr {
        ok: true,
        j: j as u32,
        target: qc,
        normal: [0.0; 2],
        d: d2.sqrt(),
    })
}

/// `plicp`: the line through the model's point j and its neighbour along the scan, on the same surface, nearer
/// to `q`; the distance is `q`'s to that line. None when j has no linked neighbour (or the two coincide).
#[inline]
fn plicp_pair(q: [f64; 2], j: usize, mp: &[[f64; 2]], link: &[bool]) -> Option<Corr> {
    let m = mp.len();
    let q1 = mp[j];
    let left = j > 0 && link[j - 1];
    let right = j + 1 < m && link[j];
    let q2 = if left && right {
        let (a, b) = (mp[j - 1], mp[j + 1]);
        let da = dot(sub(q, a), sub(q, a));
        let db = dot(sub(q, b), sub(q, b));
        if da <= db {
            a
        } else {
            b
        }
    } else if left {
        mp[j - 1]
    } else if right {
        mp[j + 1]
    } else {
        return None;
    };
    let e = sub(q2, q1);
    let ee = dot(e, e);
    if ee <= 0.0 {
        return None;
    }
    let w = sub(q, q1);
    let l = ee.sqrt();
    let nrm = [-e[1] / l, e[0] / l];
    Some(Corr {
        ok: true,
        j: j as u32,
        target: q1,
        normal: nrm,
        d: dot(nrm, w).abs(),
    })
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

#[cfg(test)]
mod tests {
    use super::super::tests::scan;
    use super::*;
    use crate::nn::NnMethod;
    use crate::params::IcpParams;

    /// `interp`: a point past the free end of a model surface is paired with the end point (clamp) or left
    /// out (reject); a point over the surface, or past an end that continues on another linked segment
    /// (a corner), is the same either way.
    #[test]
    fn interp_ends_clamp_or_reject_the_points_past_a_free_end() {
        let wall: Vec<[f64; 2]> = (0..21).map(|k| [-1.0 + 0.1 * k as f64, 2.0]).collect();
        let mut corner = wall.clone();
        corner.extend((1..10).map(|k| [1.0, 2.0 - 0.1 * k as f64]));
        let p = IcpParams::default();
        let data = Scan::from_xy(&[[0.33, 1.98], [1.08, 2.03], [-1.05, 2.01]]);
        for (pts, past) in [(wall, [false, true, true]), (corner, [false, false, true])] {
            let model = Model::new(Scan::from_xy(&pts), &p);
            for ends in [InterpEnds::Clamp, InterpEnds::Reject] {
                let mut ws = Workspace::new();
                associate(
                    &data,
                    &Pose2::IDENTITY,
                    &model,
                    Association::Interp,
                    ends,
                    1.0,
                    &mut ws,
                );
                for (k, c) in ws.corr.iter().enumerate() {
                    assert_eq!(
                        c.ok,
                        !(past[k] && ends == InterpEnds::Reject),
                        "{ends:?} point {k}"
                    );
                }
                // clamped: the end point (1, 2) is the target of the point past it, at its distance
                let c = ws.corr[1];
                if c.ok && past[1] {
                    assert_eq!(c.target, [1.0, 2.0]);
                    assert!((c.d - (0.08f64.powi(2) + 0.03f64.powi(2)).sqrt()).abs() < 1e-12);
                }
            }
        }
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
                    let n1 = associate(
                        &data,
                        &pose,
                        &model,
                        assoc,
                        InterpEnds::Clamp,
                        gate,
                        &mut ws,
                    );
                    let mut fresh = Workspace::new();
                    fresh.hints.resize(data.len(), u32::MAX);
                    fresh.cache.resize(data.len(), NO_CACHE);
                    let n2 = associate(
                        &data,
                        &pose,
                        &model,
                        assoc,
                        InterpEnds::Clamp,
                        gate,
                        &mut fresh,
                    );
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
}
